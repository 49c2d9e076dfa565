//! A formation of robots as a run sets it up: the scenario's `[[robots]]` (or the pair), a
//! tree of leader-follower pairs (docs/formations.md), with every robot's keys resolved.
//! Each follower keeps its own leader's front point at (d*, alpha*) with the two-robot law
//! of the paper, edge by edge; the root tracks `[reference]`.
//!
//! A robot's table gives its name, its leader (none for the root), its pose and, for a
//! follower, its (d*, alpha*) (`[formation]`'s where not given); every other key of
//! `[leader]` (the root) or `[follower]` (a follower) may be given too and overrides that
//! section's value for this robot alone. Overrides are resolved when a run is set up
//! ([`Scenario::formation`]), so a sweep over `follower.lambda[0]` reaches every follower
//! that does not set its own. `[disturbance.NAME]` does the same over `[disturbance.leader]`
//! (the root) or `[disturbance.follower]` (the followers), `[measurement.NAME]` over
//! `[measurement]`, `[link.NAME]` over `[link]` and `[sensor.NAME]` over `[sensor]`.
//!
//! A scenario without `[[robots]]` is the paper's pair: the leader (the root, robot 0) and
//! the follower (robot 1), named `leader` and `follower`.

use crate::error::{Error, Result};
use crate::scenario::robots::check_tree;
use crate::scenario::sections::own_over;
use crate::scenario::{
    ControllerKeys, DisturbanceSpec, FollowerSpec, LeaderSpec, LinkSpec, MeasurementSpec, Scenario, SensorSpec,
};

// ------------------------------------------------------------------------ plan

/// A robot's controller with every key resolved.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerPlan {
    Root(LeaderSpec),
    Follower { spec: FollowerSpec, d_star: f64, alpha_star: f64 },
}

/// One robot as a run sets it up.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotPlan {
    pub name: String,
    /// the index of its leader (`None` for the root)
    pub leader: Option<usize>,
    /// hops from the root (0 for the root)
    pub depth: usize,
    pub pose: [f64; 3],
    pub controller: ControllerPlan,
    pub disturbance: DisturbanceSpec,
    /// what its law sees of the poses (its sensor, the latency)
    pub measurement: MeasurementSpec,
    /// what it receives from its leader (unused for the root)
    pub link: LinkSpec,
    /// how it measures its leader (unused for the root)
    pub sensor: SensorSpec,
}

/// Every robot of a run, in the scenario's order, and the tree order in which their inputs
/// are computed (the root first, every follower after its leader).
#[derive(Debug, Clone, PartialEq)]
pub struct FormationPlan {
    pub robots: Vec<RobotPlan>,
    pub order: Vec<usize>,
}

impl FormationPlan {
    /// The tree alone (what is the same in every lane of a lock-step group).
    pub fn tree(&self) -> Tree {
        Tree {
            names: self.robots.iter().map(|r| r.name.clone()).collect(),
            leaders: self.robots.iter().map(|r| r.leader).collect(),
            depths: self.robots.iter().map(|r| r.depth).collect(),
            order: self.order.clone(),
        }
    }
}

/// The robots' names, leaders and depths, in the scenario's order, and the tree order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tree {
    pub names: Vec<String>,
    pub leaders: Vec<Option<usize>>,
    pub depths: Vec<usize>,
    pub order: Vec<usize>,
}

impl Tree {
    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The index of the root.
    pub fn root(&self) -> usize {
        self.order[0]
    }

    /// The index of the first follower in the scenario's order (the record's `follower`).
    pub fn first_follower(&self) -> usize {
        self.leaders.iter().position(Option::is_some).unwrap_or(0)
    }
}

impl Scenario {
    /// Every robot with its keys resolved (docs/formations.md).
    ///
    /// # Errors
    /// A broken rule of the tree ([`check_tree`]), for a scenario that was not validated.
    pub fn formation(&self) -> Result<FormationPlan> {
        if self.is_pair() {
            return Ok(self.pair_plan());
        }
        let (order, leaders) = check_tree(&self.robots).map_err(Error::from)?;
        let mut depth = vec![0; self.robots.len()];
        for &i in &order {
            if let Some(p) = leaders[i] {
                depth[i] = depth[p] + 1;
            }
        }
        let robots = self
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| RobotPlan {
                name: r.name.clone(),
                leader: leaders[i],
                depth: depth[i],
                pose: r.pose,
                controller: match &r.controller {
                    ControllerKeys::Root(o) => ControllerPlan::Root(o.over(&self.leader)),
                    ControllerKeys::Follower(o) => ControllerPlan::Follower {
                        spec: o.over(&self.follower),
                        d_star: r.d_star.unwrap_or(self.formation.d_star),
                        alpha_star: r.alpha_star.unwrap_or(self.formation.alpha_star),
                    },
                },
                disturbance: own_over(
                    &self.disturbance.robots,
                    &r.name,
                    if leaders[i].is_none() { &self.disturbance.leader } else { &self.disturbance.follower },
                ),
                measurement: own_over(&self.robot_measurements, &r.name, &self.measurement),
                link: own_over(&self.robot_links, &r.name, &self.link),
                sensor: own_over(&self.robot_sensors, &r.name, &self.sensor),
            })
            .collect();
        Ok(FormationPlan { robots, order })
    }

    fn pair_plan(&self) -> FormationPlan {
        let leader = RobotPlan {
            name: "leader".into(),
            leader: None,
            depth: 0,
            pose: self.leader.pose,
            controller: ControllerPlan::Root(self.leader.clone()),
            disturbance: self.disturbance.leader.clone(),
            measurement: self.measurement.clone(),
            link: self.link.clone(),
            sensor: self.sensor.clone(),
        };
        let follower = RobotPlan {
            name: "follower".into(),
            leader: Some(0),
            depth: 1,
            pose: self.follower.pose,
            controller: ControllerPlan::Follower {
                spec: self.follower.clone(),
                d_star: self.formation.d_star,
                alpha_star: self.formation.alpha_star,
            },
            disturbance: self.disturbance.follower.clone(),
            measurement: self.measurement.clone(),
            link: self.link.clone(),
            sensor: self.sensor.clone(),
        };
        FormationPlan { robots: vec![leader, follower], order: vec![0, 1] }
    }
}
