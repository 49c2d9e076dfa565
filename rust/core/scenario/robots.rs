//! The rules of `[[robots]]` (docs/formations.md): robot names, the tree (one root, every
//! leader a robot, no cycle), each robot's own values, and the start of every
//! leader-follower pair.

use crate::model::relative_state::COINCIDENT_DISTANCE;
use crate::scenario::limits::MAX_ROBOTS;
use crate::scenario::rules::front_distance;
use crate::scenario::schema::{Facts, LeafRef, Overrides, Refusal, check_leaf, fmt_float, json_string};
use crate::scenario::sections::{FormationSpec, LeaderSpec, RobotSpec, Scenario};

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
pub fn check_tree(robots: &[RobotSpec]) -> Result<(Vec<usize>, Vec<Option<usize>>), Refusal> {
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
pub fn check_values(robots: &[RobotSpec]) -> Result<(), Refusal> {
    for (i, r) in robots.iter().enumerate() {
        let at = label(robots, i);
        let own = [
            ("pose", Some(LeafRef::Vector(&r.pose))),
            ("d_star", r.d_star.map(LeafRef::Float)),
            ("alpha_star", r.alpha_star.map(LeafRef::Float)),
        ];
        for (name, value) in own {
            if let (Some(value), Some(facts)) = (value, own_facts(name)) {
                check_leaf(&format!("{at}.{name}"), facts, value)?;
            }
        }
        for (facts, value) in r.controller.given() {
            check_leaf(&format!("{at}.{}", facts.name), facts, value)?;
        }
    }
    Ok(())
}

/// Checks the start of every leader-follower pair: their front points at t = 0 are finite
/// and at least [`COINCIDENT_DISTANCE`] apart.
///
/// # Errors
/// The first pair that breaks it, naming both robots' poses.
pub fn check_start(s: &Scenario) -> Result<(), Refusal> {
    let (_, leaders) = check_tree(&s.robots)?;
    for (i, r) in s.robots.iter().enumerate() {
        let Some(p) = leaders[i] else { continue };
        let d = front_distance(s.robot.l, s.robots[p].pose, r.pose);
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
