//! A formation of robots: the scenario's `[[robots]]`, a tree of leader-follower pairs
//! (docs/formations.md). Each follower keeps its own leader's front point at (d*, alpha*)
//! with the two-robot law of the paper, edge by edge; the root tracks `[reference]`.
//!
//! A robot's table gives its name, its leader (none for the root), its pose and, for a
//! follower, its (d*, alpha*) (`[formation]`'s where not given); every other key of
//! `[leader]` (the root) or `[follower]` (a follower) may be given too and overrides that
//! section's value for this robot alone. Overrides are resolved when a run is set up
//! ([`Scenario::formation`]), so a sweep over `follower.lambda[0]` reaches every follower
//! that does not set its own. `[disturbance.NAME]` does the same over `[disturbance.leader]`
//! (the root) or `[disturbance.follower]` (the followers).
//!
//! A scenario without `[[robots]]` is the paper's pair: the leader (the root, robot 0) and
//! the follower (robot 1), named `leader` and `follower`.

use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::error::{Error, Result};
use crate::model::kinematics::{Heading, Pose, front_point};
use crate::model::relative_state::COINCIDENT_DISTANCE;
use crate::scenario::{DisturbanceSpec, FollowerSpec, FormationSpec, LeaderSpec, Scenario};
use crate::schema::{self, Facts, LeafMut, LeafRef, Refusal, Section, fmt_float, json_string};

/// The most robots of a formation (bounds what a scenario file can make the core allocate).
pub const MAX_ROBOTS: usize = 1024;

// ------------------------------------------------------------------- overrides

/// Values given for some keys of section `S`; the other keys take a default section's
/// values when the robot is set up ([`Overrides::over`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Overrides<S> {
    values: S,
    given: Vec<bool>,
}

impl<S: Section + Clone> Default for Overrides<S> {
    fn default() -> Self {
        Overrides { values: S::default(), given: vec![false; S::FIELDS.len()] }
    }
}

impl<S: Section + Clone> Overrides<S> {
    /// Whether no key is given.
    pub fn is_empty(&self) -> bool {
        !self.given.contains(&true)
    }

    /// Every given key's facts and value, in the section's order.
    pub fn given(&self) -> impl Iterator<Item = (&'static Facts, LeafRef<'_>)> {
        S::FIELDS.iter().zip(&self.given).filter(|(_, given)| **given).map(|(f, _)| (&f.facts, (f.get)(&self.values)))
    }

    /// The facts of key `name`, if the section has it.
    pub fn facts(name: &str) -> Option<&'static Facts> {
        S::FIELDS.iter().map(|f| &f.facts).find(|f| f.name == name)
    }

    /// Key `name`'s slot, to write; it counts as given from now on.
    pub fn slot(&mut self, name: &str) -> Option<LeafMut<'_>> {
        let i = S::FIELDS.iter().position(|f| f.facts.name == name)?;
        if !self.given[i] {
            // a component set alone starts from the section's default, as in a file
            copy_leaf((S::FIELDS[i].get)(&S::default()), (S::FIELDS[i].get_mut)(&mut self.values));
            self.given[i] = true;
        }
        Some((S::FIELDS[i].get_mut)(&mut self.values))
    }

    /// `defaults` with the given keys replaced.
    pub fn over(&self, defaults: &S) -> S {
        let mut out = defaults.clone();
        for (field, _) in S::FIELDS.iter().zip(&self.given).filter(|(_, given)| **given) {
            copy_leaf((field.get)(&self.values), (field.get_mut)(&mut out));
        }
        out
    }
}

/// Writes a value read from one section into the same key of another.
fn copy_leaf(from: LeafRef<'_>, to: LeafMut<'_>) {
    match (from, to) {
        (LeafRef::Float(x), LeafMut::Float(y)) => *y = x,
        (LeafRef::Vector(xs), LeafMut::Vector(ys)) => ys.copy_from_slice(xs),
        (LeafRef::Int(n), LeafMut::U64(m)) => *m = n,
        (LeafRef::Int(n), LeafMut::U32(m)) => *m = u32::try_from(n).unwrap_or(u32::MAX),
        (LeafRef::Choice(i), LeafMut::Choice(slot)) => slot.set_index(i),
        (LeafRef::Bool(b), LeafMut::Bool(c)) => *c = b,
        _ => {}
    }
}

impl<S: Section + Clone> Serialize for Overrides<S> {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> std::result::Result<Z::Ok, Z::Error> {
        let mut map = serializer.serialize_map(None)?;
        for (facts, value) in self.given() {
            map.serialize_entry(facts.name, &Leaf(value, facts))?;
        }
        map.end()
    }
}

/// A key's value as the file writes it.
struct Leaf<'a>(LeafRef<'a>, &'static Facts);

impl Serialize for Leaf<'_> {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> std::result::Result<Z::Ok, Z::Error> {
        match (self.0, self.1.kind) {
            (LeafRef::Float(x), _) => serializer.serialize_f64(x),
            (LeafRef::Vector(xs), _) => xs.serialize(serializer),
            (LeafRef::Int(n), _) => serializer.serialize_u64(n),
            (LeafRef::Choice(i), schema::Kind::Choice(names)) => {
                serializer.serialize_str(names.get(i).copied().unwrap_or_default())
            }
            (LeafRef::Choice(_), _) => serializer.serialize_str(""),
            (LeafRef::Bool(b), _) => serializer.serialize_bool(b),
        }
    }
}

// ---------------------------------------------------------------------- robots

/// The keys of a robot's controller that its table gives, over `[leader]` for the root and
/// `[follower]` for a follower.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerKeys {
    Root(Overrides<LeaderSpec>),
    Follower(Overrides<FollowerSpec>),
}

impl ControllerKeys {
    /// Key `name`'s slot (it counts as given from now on), if this robot's role has it.
    pub fn slot(&mut self, name: &str) -> Option<LeafMut<'_>> {
        match self {
            ControllerKeys::Root(o) => o.slot(name),
            ControllerKeys::Follower(o) => o.slot(name),
        }
    }

    /// The facts of key `name` for this role, if it has it.
    pub fn facts(&self, name: &str) -> Option<&'static Facts> {
        match self {
            ControllerKeys::Root(_) => Overrides::<LeaderSpec>::facts(name),
            ControllerKeys::Follower(_) => Overrides::<FollowerSpec>::facts(name),
        }
    }

    /// Every given key's facts and value.
    pub fn given(&self) -> Vec<(&'static Facts, LeafRef<'_>)> {
        match self {
            ControllerKeys::Root(o) => o.given().collect(),
            ControllerKeys::Follower(o) => o.given().collect(),
        }
    }
}

/// One robot of `[[robots]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// unique, of `A-Z a-z 0-9 _ -`
    pub name: String,
    /// the robot whose front point this one keeps at (d*, alpha*); `None` for the root
    pub leader: Option<String>,
    /// x [m], y [m], theta [rad] of the axle midpoint at t = 0
    pub pose: [f64; 3],
    /// a follower's d* [m] (`formation.d_star` where not given)
    pub d_star: Option<f64>,
    /// a follower's alpha* [rad] (`formation.alpha_star` where not given)
    pub alpha_star: Option<f64>,
    pub controller: ControllerKeys,
}

impl RobotSpec {
    /// A robot with no key of its controller given.
    pub fn new(name: &str, leader: Option<&str>, pose: [f64; 3]) -> Self {
        RobotSpec {
            name: name.to_owned(),
            leader: leader.map(str::to_owned),
            pose,
            d_star: None,
            alpha_star: None,
            controller: if leader.is_some() {
                ControllerKeys::Follower(Overrides::default())
            } else {
                ControllerKeys::Root(Overrides::default())
            },
        }
    }
}

impl Serialize for RobotSpec {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> std::result::Result<Z::Ok, Z::Error> {
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("name", &self.name)?;
        if let Some(leader) = &self.leader {
            map.serialize_entry("leader", leader)?;
        }
        map.serialize_entry("pose", &self.pose)?;
        if let Some(d) = self.d_star {
            map.serialize_entry("d_star", &d)?;
        }
        if let Some(a) = self.alpha_star {
            map.serialize_entry("alpha_star", &a)?;
        }
        for (facts, value) in self.controller.given() {
            map.serialize_entry(facts.name, &Leaf(value, facts))?;
        }
        map.end()
    }
}

/// Whether `name` may name a robot: one or more of `A-Z a-z 0-9 _ -`.
pub fn is_robot_name(name: &str) -> bool {
    !name.is_empty() && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// The facts of a robot's own keys: pose (of `[leader]`), d_star and alpha_star (of
/// `[formation]`).
pub fn own_facts(name: &str) -> Option<&'static Facts> {
    match name {
        "pose" => Overrides::<LeaderSpec>::facts("pose"),
        "d_star" | "alpha_star" => Overrides::<FormationSpec>::facts(name),
        _ => None,
    }
}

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
    /// Whether the scenario is the paper's pair (no `[[robots]]`).
    pub fn is_pair(&self) -> bool {
        self.robots.is_empty()
    }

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
                disturbance: self.disturbance_of(&r.name, leaders[i].is_none()),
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
        };
        FormationPlan { robots: vec![leader, follower], order: vec![0, 1] }
    }

    /// Robot `name`'s disturbance: `[disturbance.NAME]` over the root's or the followers'.
    fn disturbance_of(&self, name: &str, root: bool) -> DisturbanceSpec {
        let defaults = if root { &self.disturbance.leader } else { &self.disturbance.follower };
        match self.disturbance.robots.iter().find(|(n, _)| n == name) {
            Some((_, o)) => o.over(defaults),
            None => defaults.clone(),
        }
    }
}

// ----------------------------------------------------------------------- rules

/// The label of robot i in messages: `robots.NAME` (`robots[i]` before it has a valid name).
pub fn label(robots: &[RobotSpec], i: usize) -> String {
    match robots.get(i) {
        Some(r) if is_robot_name(&r.name) => format!("robots.{}", r.name),
        _ => format!("robots[{i}]"),
    }
}

/// Checks the tree: at least two and at most [`MAX_ROBOTS`] robots, unique names, exactly
/// one root, every leader a robot, no cycle. Returns the tree order (the root first, each
/// robot after its leader; ties in the scenario's order) and each robot's leader index.
///
/// # Errors
/// The first broken rule, one line naming the robot and its key.
pub fn check_tree(robots: &[RobotSpec]) -> std::result::Result<(Vec<usize>, Vec<Option<usize>>), Refusal> {
    if robots.len() < 2 || robots.len() > MAX_ROBOTS {
        return Err(Refusal::new(
            "robots",
            format!("must hold at least 2 and at most {MAX_ROBOTS} robots (got {})", robots.len()),
        ));
    }
    for (i, r) in robots.iter().enumerate() {
        if !is_robot_name(&r.name) {
            return Err(Refusal::new(
                format!("robots[{i}].name"),
                format!("must be one or more of A-Z, a-z, 0-9, _ and - (got {})", json_string(&r.name)),
            ));
        }
        if let Some(j) = robots[..i].iter().position(|other| other.name == r.name) {
            return Err(Refusal::new(
                format!("robots[{i}].name"),
                format!("duplicate name {}: robots[{j}] has it", json_string(&r.name)),
            ));
        }
    }
    let mut leaders = vec![None; robots.len()];
    let mut root: Option<usize> = None;
    for (i, r) in robots.iter().enumerate() {
        match &r.leader {
            None => {
                if let Some(first) = root {
                    return Err(Refusal::new(
                        format!("{}.leader", label(robots, i)),
                        format!(
                            "missing: {} is the root already (exactly one robot has no leader)",
                            json_string(&robots[first].name)
                        ),
                    ));
                }
                root = Some(i);
            }
            Some(name) => {
                let j = robots.iter().position(|other| &other.name == name).ok_or_else(|| {
                    Refusal::new(
                        format!("{}.leader", label(robots, i)),
                        format!("names no robot ({})", json_string(name)),
                    )
                })?;
                leaders[i] = Some(j);
            }
        }
    }
    for i in 0..robots.len() {
        if let Some(path) = cycle_from(&leaders, i) {
            let names: Vec<&str> = path.iter().map(|&k| robots[k].name.as_str()).collect();
            return Err(Refusal::new(
                format!("{}.leader", label(robots, i)),
                format!("a cycle: {}", names.join(" -> ")),
            ));
        }
    }
    let Some(root) = root else {
        return Err(Refusal::new("robots", "no root: exactly one robot must have no leader"));
    };
    Ok((tree_order(&leaders, root), leaders))
}

/// The cycle that robot `start` begins, if following its leaders comes back to it.
fn cycle_from(leaders: &[Option<usize>], start: usize) -> Option<Vec<usize>> {
    let mut path = vec![start];
    let mut at = leaders[start]?;
    while path.len() <= leaders.len() {
        path.push(at);
        if at == start {
            return Some(path);
        }
        at = leaders[at]?;
    }
    None
}

/// The root, then breadth first: each robot's followers in the scenario's order.
fn tree_order(leaders: &[Option<usize>], root: usize) -> Vec<usize> {
    let mut order = vec![root];
    let mut next = 0;
    while next < order.len() {
        let p = order[next];
        order.extend((0..leaders.len()).filter(|&i| leaders[i] == Some(p)));
        next += 1;
    }
    order
}

/// Checks every value a robot's table gives against its key's rule, in the scenario's order.
///
/// # Errors
/// The first broken rule, `robots.NAME.KEY: must be ...`.
pub fn check_values(robots: &[RobotSpec]) -> std::result::Result<(), Refusal> {
    for (i, r) in robots.iter().enumerate() {
        let at = label(robots, i);
        let own = [
            ("pose", Some(LeafRef::Vector(&r.pose))),
            ("d_star", r.d_star.map(LeafRef::Float)),
            ("alpha_star", r.alpha_star.map(LeafRef::Float)),
        ];
        for (name, value) in own {
            if let (Some(value), Some(facts)) = (value, own_facts(name)) {
                schema::check_leaf(&format!("{at}.{name}"), facts, value)?;
            }
        }
        for (facts, value) in r.controller.given() {
            schema::check_leaf(&format!("{at}.{}", facts.name), facts, value)?;
        }
    }
    Ok(())
}

/// Checks the start of every leader-follower pair: their front points at t = 0 are finite
/// and at least [`COINCIDENT_DISTANCE`] apart.
///
/// # Errors
/// The first pair that breaks it, naming both robots' poses.
pub fn check_start(s: &Scenario) -> std::result::Result<(), Refusal> {
    let (_, leaders) = check_tree(&s.robots)?;
    let front = |p: [f64; 3]| front_point(Pose::from_array(p), s.robot.l, Heading::of(p[2]));
    for (i, r) in s.robots.iter().enumerate() {
        let Some(p) = leaders[i] else { continue };
        let (a, b) = (front(s.robots[p].pose), front(r.pose));
        let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
        let d = (dx * dx + dy * dy).sqrt();
        let keys = format!("{}.pose, {}.pose", label(&s.robots, i), label(&s.robots, p));
        if !d.is_finite() {
            return Err(Refusal::new(keys, "the front points (x + l cos theta, y + l sin theta) overflow"));
        }
        if d < COINCIDENT_DISTANCE {
            return Err(Refusal::new(
                keys,
                format!(
                    "the front points coincide (d = {}, must be >= {}): the relative state (d, alpha) is undefined",
                    fmt_float(d),
                    fmt_float(COINCIDENT_DISTANCE)
                ),
            ));
        }
    }
    Ok(())
}
