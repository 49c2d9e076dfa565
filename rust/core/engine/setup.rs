//! Setting up the closed loop of [`crate::engine::simulator`] from scenarios: each robot's
//! controller (its family, gains, law and the law's limit, governor and crossing term, from
//! its resolved keys), its safety filter, sensors, disturbance and plant, one scenario per
//! lane; and which scenarios can share a lock-step group ([`compatible`]).
//!
//! The step API (`lfsmc.control`) builds its controllers with the same functions
//! ([`leader_controller`], [`follower_controller`], [`robot_setup`]),
//! so a controller stepped from outside is the simulator's.

use crate::engine::simulator::{Robot, RobotLaw, RobotSample, Seen, Simulation};
use crate::error::Result;
use crate::formation::{ControllerPlan, FormationPlan};
use crate::lane::{MAX_LANES, Real};
use crate::model::controllers::{FollowerController, Gains, InputLimit, LeaderController, SlidingSurface};
use crate::model::delay::DelayLine;
use crate::model::disturbance::Disturbance;
use crate::model::estimator::RelativeEkf;
use crate::model::governor::Governor;
use crate::model::kinematics::{Heading, Pose, V2};
use crate::model::link::Link;
use crate::model::onboard::RangeBearing;
use crate::model::plant::StageScratch;
use crate::model::reference::Reference;
use crate::model::relative_state::RelativeState;
use crate::model::safety::SafetyFilter;
use crate::model::sensing::PoseSensor;
use crate::model::wheels::{WheelDrive, WheelStages};
use crate::random::{disturbance_stream, link_stream, onboard_stream, sensing_stream, stream};
use crate::scenario::rules::delay_samples;
use crate::scenario::{Estimator, FollowerSpec, Law, LeaderSpec, PlantKind, SafetyMode, Scenario};

/// The wheels' limit a law works against (docs/robustness.md): r w_max with
/// w_max = speed_margin * plant.free_speed; None for the laws that have no use for it.
fn input_limit<R: Real>(s: &[&Scenario], law: Law, speed_margin: &[f64]) -> Option<InputLimit<R>> {
    (law.bounds_input() || law.anti_windup()).then(|| InputLimit {
        rim_speed: R::from_lanes(|j| speed_margin[j] * s[j].plant.free_speed * s[j].robot.wheel_radius),
        half_wheelbase: R::from_lanes(|j| 0.5 * s[j].robot.wheelbase),
        bound: law.bounds_input(),
        anti_windup: law.anti_windup(),
    })
}

/// Robot i's resolved (`safety`, `law`, `speed_margin`) of a formation plan.
fn safety_keys(plan: &FormationPlan, i: usize) -> (SafetyMode, Law, f64) {
    match &plan.robots[i].controller {
        ControllerPlan::Root(spec) => (spec.safety, spec.law, spec.speed_margin),
        ControllerPlan::Follower { spec, .. } => (spec.safety, spec.law, spec.speed_margin),
    }
}

/// Robot i's safety filter, one formation plan per lane, whether its keys turn it on or
/// not: `[safety]`, `robot.body_radius` and the wheels' limit of its law (`speed_margin`).
fn safety_filter_of<R: Real>(s: &[&Scenario], plans: &[FormationPlan], i: usize) -> SafetyFilter<R> {
    SafetyFilter {
        distance_sq: R::from_lanes(|j| {
            let distance = 2.0 * s[j].robot.body_radius + s[j].safety.margin;
            distance * distance
        }),
        half_gamma: R::from_lanes(|j| 0.5 * s[j].safety.gamma),
        rim_speed: R::from_lanes(|j| safety_keys(&plans[j], i).2 * s[j].plant.free_speed * s[j].robot.wheel_radius),
        half_wheelbase: R::from_lanes(|j| 0.5 * s[j].robot.wheelbase),
        turn: R::from_lanes(|j| s[j].safety.turn),
    }
}

/// Robot i's safety filter if its resolved keys turn it on (`safety`, with its law).
fn safety_filter<R: Real>(s: &[&Scenario], plans: &[FormationPlan], i: usize) -> Option<SafetyFilter<R>> {
    let (mode, law, _) = safety_keys(&plans[0], i);
    mode.filters(law).then(|| safety_filter_of(s, plans, i))
}

/// Lane j is `f(item j)`.
fn gather<T: ?Sized, R: Real>(s: &[&T], f: impl Fn(&T) -> f64) -> R {
    R::from_lanes(|j| f(s[j]))
}

fn gather2<T: ?Sized, R: Real>(s: &[&T], f: impl Fn(&T) -> [f64; 2]) -> V2<R> {
    V2::new(R::from_lanes(|j| f(s[j])[0]), R::from_lanes(|j| f(s[j])[1]))
}

/// A robot's controller family and gains, one section per lane (`[leader]`, `[follower]` or
/// a robot's resolved keys: the same names).
macro_rules! surface {
    ($specs:expr) => {{
        let s = $specs;
        let gains = Gains {
            beta: gather2(s, |s| s.beta),
            lambda: gather2(s, |s| s.lambda),
            m: gather2(s, |s| s.m),
            k1: gather2(s, |s| s.k1),
            k2: gather2(s, |s| s.k2),
            k: gather2(s, |s| s.k),
            k_sw: gather2(s, |s| s.k_sw),
            boundary_layer: gather2(s, |s| s.boundary_layer),
        };
        SlidingSurface::new(s[0].controller, gains)
    }};
}

/// The root's controller, one scenario and its resolved `[leader]` keys per lane (its
/// family, gains, feed-forward, law and the law's limit).
fn root_controller<R: Real>(s: &[&Scenario], specs: &[&LeaderSpec]) -> LeaderController<R> {
    let margins: Vec<f64> = specs.iter().map(|p| p.speed_margin).collect();
    LeaderController::new(surface!(specs), gather(s, |s| s.robot.l))
        .with_limit(input_limit(s, specs[0].law, &margins))
        .with_feedforward(specs[0].feedforward)
}

/// A follower's controller, one scenario, its resolved `[follower]` keys and its
/// (d*, alpha*) per lane (its family, gains, target, singularity threshold, feed-forward, law
/// and the law's limit, governor and crossing term).
fn pair_controller<R: Real>(s: &[&Scenario], specs: &[&FollowerSpec], target: &[(f64, f64)]) -> FollowerController<R> {
    let law = specs[0].law;
    let l = gather(s, |s| s.robot.l);
    let (d_star, alpha_star) = (R::from_lanes(|j| target[j].0), R::from_lanes(|j| target[j].1));
    let threshold = gather(specs, |p| p.singular_threshold);
    let margins: Vec<f64> = specs.iter().map(|p| p.speed_margin).collect();
    FollowerController::new(surface!(specs), l, d_star, alpha_star, threshold)
        .with_limit(input_limit(s, law, &margins))
        .with_governor(law.governs().then(|| Governor::new(l, d_star, alpha_star, threshold, R::one())))
        .with_crossing(law.crosses())
        .with_feedforward(specs[0].feedforward)
}

/// The leader's controller of one two-robot scenario per lane (`[leader]`).
pub fn leader_controller<R: Real>(s: &[&Scenario]) -> LeaderController<R> {
    root_controller(s, &s.iter().map(|s| &s.leader).collect::<Vec<_>>())
}

/// The follower's controller of one two-robot scenario per lane (`[follower]`, `[formation]`).
pub fn follower_controller<R: Real>(s: &[&Scenario]) -> FollowerController<R> {
    let specs: Vec<_> = s.iter().map(|s| &s.follower).collect();
    let target: Vec<_> = s.iter().map(|s| (s.formation.d_star, s.formation.alpha_star)).collect();
    pair_controller(s, &specs, &target)
}

/// Robot i's controller, one formation plan per lane.
fn robot_law_of<R: Real>(s: &[&Scenario], plans: &[FormationPlan], i: usize) -> RobotLaw<R> {
    let robot = |j: usize| &plans[j].robots[i];
    match (&robot(0).controller, robot(0).leader) {
        (ControllerPlan::Follower { .. }, Some(leader)) => {
            let mut specs = Vec::with_capacity(s.len());
            let mut target = Vec::with_capacity(s.len());
            for j in 0..s.len() {
                if let ControllerPlan::Follower { spec, d_star, alpha_star } = &robot(j).controller {
                    specs.push(spec);
                    target.push((*d_star, *alpha_star));
                }
            }
            RobotLaw::Follower { leader, controller: pair_controller(s, &specs, &target) }
        }
        _ => {
            let specs: Vec<&LeaderSpec> = (0..s.len())
                .filter_map(|j| match &robot(j).controller {
                    ControllerPlan::Root(spec) => Some(spec),
                    ControllerPlan::Follower { .. } => None,
                })
                .collect();
            RobotLaw::Root(root_controller(s, &specs))
        }
    }
}

/// Every robot's controller and safety filter of one scenario, in the scenario's order (the
/// pair: the leader, then the follower), as the simulator sets them up: for a step API that
/// drives robots outside lfsmc's loop.
#[derive(Debug, Clone)]
pub struct RobotSetup {
    /// Robot i's law, its overrides resolved.
    pub laws: Vec<RobotLaw<f64>>,
    /// Robot i's safety filter, whether the robot has it on or not, and whether it does
    /// (`safety`, with its law).
    pub filters: Vec<(SafetyFilter<f64>, bool)>,
}

/// [`RobotSetup`] of a scenario, which is checked once, here, as [`Simulation::new`] checks
/// it.
///
/// # Errors
/// The first broken rule of the scenario.
pub fn robot_setup(s: &Scenario) -> Result<RobotSetup> {
    check(s)?;
    let plans = [s.formation()?];
    let robots = 0..plans[0].robots.len();
    let filter = |i: usize| {
        let (mode, law, _) = safety_keys(&plans[0], i);
        (safety_filter_of(&[s], &plans, i), mode.filters(law))
    };
    Ok(RobotSetup {
        laws: robots.clone().map(|i| robot_law_of(&[s], &plans, i)).collect(),
        filters: robots.map(filter).collect(),
    })
}

/// Checks a scenario as [`Simulation::new`] does: every rule of the schema, those on the
/// start included.
///
/// # Errors
/// The first broken rule.
pub fn check(s: &Scenario) -> Result<()> {
    s.validate()?;
    s.validate_start()
}

impl<R: Real> Simulation<R> {
    /// Sets up one run per lane at t = 0 (z_0 = nu_0 = 0). The scenarios must share the
    /// structure that is the same in every lane: plant kind, laws, disturbance kinds,
    /// reference shape and substeps (the batch groups them so; see [`compatible`]).
    ///
    /// # Errors
    /// The first broken rule of a scenario, or coincident initial front points.
    ///
    /// # Panics
    /// Unless there is one scenario per lane and they are [`compatible`] (callers group
    /// them; a mistake there is a bug, not an input).
    pub fn new(s: &[&Scenario]) -> Result<Self> {
        assert_eq!(s.len(), R::LANES, "one scenario per lane");
        for scenario in s {
            check(scenario)?;
        }
        for scenario in &s[1..] {
            assert!(compatible(s[0], scenario), "incompatible scenarios in one lock-step group");
        }
        let plans = s.iter().map(|s| s.formation()).collect::<Result<Vec<_>>>()?;
        let first = s[0];
        let l = gather(s, |s| s.robot.l);
        let n_robots = plans[0].robots.len();
        let sensing = plans.iter().any(|p| p.robots.iter().any(|r| !PoseSensor::is_exact(&r.measurement)));
        let sensors = |robot: usize| -> Vec<PoseSensor> {
            if !sensing {
                return Vec::new();
            }
            s.iter()
                .zip(&plans)
                .map(|(s, p)| {
                    PoseSensor::new(p.robots[robot].measurement.clone(), stream(s.sim.seed, sensing_stream(robot)))
                })
                .collect()
        };
        let nothing = Seen {
            pose: Pose::new(R::zero(), R::zero(), R::zero()),
            heading: Heading { sin: R::zero(), cos: R::one() },
            front: V2::zeros(),
        };
        let latency: Vec<_> =
            (0..n_robots).map(|robot| delay_line(s, |j| plans[j].robots[robot].measurement.latency, nothing)).collect();
        let input_delay = delay_line(s, |j| s[j].robot.input_delay, V2::zeros());
        let links = |robot: usize| -> Vec<Link> {
            let feedforward = matches!(&plans[0].robots[robot].controller,
                ControllerPlan::Follower { spec, .. } if spec.feedforward);
            if !feedforward || plans.iter().all(|p| Link::is_ideal(&p.robots[robot].link)) {
                return Vec::new();
            }
            s.iter()
                .zip(&plans)
                .map(|(s, p)| Link::new(&p.robots[robot].link, s.sim.ts, stream(s.sim.seed, link_stream(robot))))
                .collect()
        };
        // a follower's onboard sensor and its filter, one per lane (both empty with motion
        // capture; the filter's empty without one)
        let onboard = |robot: usize| -> (Vec<RangeBearing>, Vec<RelativeEkf>) {
            let mut out = (Vec::new(), Vec::new());
            for (s, p) in s.iter().zip(&plans) {
                let plan = &p.robots[robot];
                let ControllerPlan::Follower { d_star, alpha_star, .. } = plan.controller else { continue };
                if !RangeBearing::is_onboard(&plan.sensor) {
                    continue;
                }
                let (ts, target) = (s.sim.ts, (d_star, alpha_star));
                out.0.push(RangeBearing::new(&plan.sensor, ts, target, stream(s.sim.seed, onboard_stream(robot))));
                if plan.sensor.estimator == Estimator::Ekf {
                    out.1.push(RelativeEkf::new(&plan.sensor, ts, s.robot.l, target));
                }
            }
            out
        };
        let disturbance = |robot: usize| {
            let specs: Vec<_> = plans.iter().map(|p| &p.robots[robot].disturbance).collect();
            Disturbance::new(&specs, s.iter().map(|s| stream(s.sim.seed, disturbance_stream(robot))).collect())
        };
        let tree = plans[0].tree();
        let pair = first.is_pair();
        let robots: Vec<Robot<R>> = (0..tree.len())
            .map(|i| {
                let (onboard, ekf) = onboard(i);
                Robot {
                    possessive: if pair {
                        format!("the {}'s", tree.names[i])
                    } else {
                        format!("robot {}'s", tree.names[i])
                    },
                    law: robot_law_of(s, &plans, i),
                    safety: safety_filter(s, &plans, i),
                    pose: Pose::from_lanes(|j| plans[j].robots[i].pose),
                    sensors: sensors(i),
                    latency: latency[i].clone(),
                    input_delay: input_delay.clone(),
                    links: links(i),
                    onboard,
                    ekf,
                    disturbance: disturbance(i),
                }
            })
            .collect();
        let reference = Reference {
            kind: first.reference.kind,
            center: gather2(s, |s| s.reference.center),
            radius: gather(s, |s| s.reference.radius),
            omega: gather(s, |s| s.reference.omega),
        };
        let n = robots.len();
        let wheels = match first.plant.kind {
            PlantKind::Kinematic => Vec::new(),
            PlantKind::Wheels => {
                let plants: Vec<_> = s.iter().map(|s| &s.plant).collect();
                let params: Vec<_> = s.iter().map(|s| &s.robot).collect();
                (0..n).map(|_| WheelDrive::new(&plants, &params)).collect()
            }
        };
        let mut n_samples = [0; MAX_LANES];
        for (j, scenario) in s.iter().enumerate() {
            n_samples[j] = scenario.n_samples();
        }
        let zero_seen = Seen {
            pose: Pose::new(R::zero(), R::zero(), R::zero()),
            heading: Heading { sin: R::zero(), cos: R::one() },
            front: V2::zeros(),
        };
        Ok(Simulation {
            l,
            ts: gather(s, |s| s.sim.ts),
            substeps: first.sim.substeps,
            n_samples,
            reference,
            kinematic: first.plant.kind == PlantKind::Kinematic,
            sensing,
            delayed: latency.iter().any(Option::is_some),
            robots,
            tree,
            samples: vec![RobotSample::empty(); n],
            seen: vec![zero_seen; n],
            angles: vec![R::zero(); n + 1],
            trig: vec![(R::zero(), R::one()); n + 1],
            headings: vec![zero_seen.heading; n],
            relatives: vec![(RelativeState::new(R::one(), R::zero()), RelativeState::new(R::one(), R::zero())); n],
            poses: vec![zero_seen.pose; n],
            inputs: vec![V2::zeros(); n],
            disturbances: vec![V2::zeros(); n],
            stage: StageScratch::default(),
            wheels,
            wheel_stages: vec![WheelStages::default(); n],
            applied: vec![V2::zeros(); n],
        })
    }
}

/// A delay line for the delay `seconds(j)` [s] of each lane j (of one robot), or None where
/// every lane's is 0 (then the loop skips it: the defaults run as without delays, bit for bit).
fn delay_line<T: crate::model::delay::LaneWise>(
    s: &[&Scenario],
    seconds: impl Fn(usize) -> f64,
    fill: T,
) -> Option<DelayLine<T>> {
    let samples: Vec<u64> = s.iter().enumerate().map(|(j, s)| delay_samples(seconds(j), s.sim.ts)).collect();
    samples.iter().any(|&n| n > 0).then(|| DelayLine::new(&samples, fill))
}

/// Whether two scenarios can share a lock-step group: everything that is structure rather
/// than a number per lane must agree (sweeps vary strings only between groups): the tree of
/// robots and, robot by robot, its law, controller family, feed-forward and disturbance kind.
pub fn compatible(a: &Scenario, b: &Scenario) -> bool {
    let global = a.sim.substeps == b.sim.substeps
        && a.plant.kind == b.plant.kind
        && a.reference.kind == b.reference.kind
        && a.metrics.spectrum == b.metrics.spectrum
        && a.robots.len() == b.robots.len();
    if !global {
        return false;
    }
    let (Ok(pa), Ok(pb)) = (a.formation(), b.formation()) else { return false };
    pa.order == pb.order
        && pa.robots.iter().zip(&pb.robots).all(|(x, y)| {
            x.name == y.name
                && x.leader == y.leader
                && x.disturbance.kind == y.disturbance.kind
                && (x.sensor.kind, x.sensor.estimator) == (y.sensor.kind, y.sensor.estimator)
                && {
                    match (&x.controller, &y.controller) {
                        (ControllerPlan::Root(p), ControllerPlan::Root(q)) => {
                            (p.law, p.controller, p.feedforward, p.safety.filters(p.law))
                                == (q.law, q.controller, q.feedforward, q.safety.filters(q.law))
                        }
                        (ControllerPlan::Follower { spec: p, .. }, ControllerPlan::Follower { spec: q, .. }) => {
                            (p.law, p.controller, p.feedforward, p.safety.filters(p.law))
                                == (q.law, q.controller, q.feedforward, q.safety.filters(q.law))
                        }
                        _ => false,
                    }
                }
        })
}
