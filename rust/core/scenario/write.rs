//! The one writer: a [`Scenario`] as the file's tables ([`table`]), every section and key in
//! file order, `[[robots]]` with the keys each robot gives, and each robot's
//! `[disturbance.NAME]`, `[measurement.NAME]` and `[link.NAME]`. Reading the table back ([`crate::scenario::parse::parse`]) gives the
//! same scenario, bit for bit (floats are kept as they are; a file writer prints them as
//! Python's `repr`, which reads back exactly).

use crate::scenario::schema::{Kind, LeafRef, Section, Value};
use crate::scenario::sections::{PerRobot, RobotSpec, SECTIONS, Scenario};

/// A key's value as the file holds it: vectors as lists, choices as their names.
pub fn leaf(value: LeafRef<'_>, kind: Kind) -> Value {
    match (value, kind) {
        (LeafRef::Float(x), _) => Value::Float(x),
        (LeafRef::Vector(xs), _) => Value::List(xs.iter().map(|&x| Value::Float(x)).collect()),
        (LeafRef::Int(n), _) => Value::Int(i128::from(n)),
        (LeafRef::Choice(i), Kind::Choice(names)) => Value::Str(names.get(i).copied().unwrap_or_default().to_owned()),
        (LeafRef::Choice(_), _) => Value::Str(String::new()),
        (LeafRef::Bool(b), _) => Value::Bool(b),
        (LeafRef::Text(s), _) => Value::Str(s.to_owned()),
        (LeafRef::Points(points), _) => {
            Value::List(points.iter().map(|p| Value::List(vec![Value::Float(p[0]), Value::Float(p[1])])).collect())
        }
    }
}

fn entry(name: &str, value: Value) -> (Value, Value) {
    (Value::Str(name.to_owned()), value)
}

/// The table of the section at `path` (`disturbance.leader`) inside `root`, made on the way.
fn table_at<'v>(root: &'v mut Vec<(Value, Value)>, path: &str) -> &'v mut Vec<(Value, Value)> {
    let mut at = root;
    for part in path.split('.') {
        let i = match at.iter().position(|(k, _)| matches!(k, Value::Str(s) if s == part)) {
            Some(i) => i,
            None => {
                at.push(entry(part, Value::Table(Vec::new())));
                at.len() - 1
            }
        };
        let Value::Table(inner) = &mut at[i].1 else { unreachable!("sections are tables") };
        at = inner;
    }
    at
}

/// One robot's table in `[[robots]]`: name, leader, pose, its target where it gives one, and
/// every key of its role's section that it gives.
fn robot_table(r: &RobotSpec) -> Value {
    let mut entries = vec![entry("name", Value::Str(r.name.clone()))];
    if let Some(leader) = &r.leader {
        entries.push(entry("leader", Value::Str(leader.clone())));
    }
    entries.push(entry("pose", Value::List(r.pose.iter().map(|&x| Value::Float(x)).collect())));
    for (name, value) in [("d_star", r.d_star), ("alpha_star", r.alpha_star)] {
        if let Some(x) = value {
            entries.push(entry(name, Value::Float(x)));
        }
    }
    entries.extend(r.controller.given().into_iter().map(|(facts, v)| entry(facts.name, leaf(v, facts.kind))));
    Value::Table(entries)
}

/// The robots' own tables of a section, each under its name inside the section's table.
fn robot_tables<S: Section + Clone>(root: &mut Vec<(Value, Value)>, path: &str, per: &PerRobot<S>) {
    let at = table_at(root, path);
    for (name, o) in per {
        let given = o.given().map(|(facts, v)| entry(facts.name, leaf(v, facts.kind))).collect();
        at.push(entry(name, Value::Table(given)));
    }
}

/// The whole scenario as the file's tables: every section and key; `robots` (last, as TOML
/// writes arrays of tables after tables) and the robots' own tables (`disturbance.NAME`,
/// `measurement.NAME`, `link.NAME`) only where the scenario has them.
pub fn table(s: &Scenario) -> Value {
    let mut root = Vec::new();
    for section in SECTIONS {
        let entries = (0..section.facts().len())
            .filter_map(|i| {
                let facts = &section.facts()[i];
                section.leaf(s, i).map(|v| entry(facts.name, leaf(v, facts.kind)))
            })
            .collect();
        *table_at(&mut root, section.path()) = entries;
    }
    if !s.robots.is_empty() {
        robot_tables(&mut root, "disturbance", &s.disturbance.robots);
        robot_tables(&mut root, "measurement", &s.robot_measurements);
        robot_tables(&mut root, "link", &s.robot_links);
        robot_tables(&mut root, "sensor", &s.robot_sensors);
        root.push(entry("robots", Value::List(s.robots.iter().map(robot_table).collect())));
    }
    Value::Table(root)
}

impl Scenario {
    /// The scenario as the file's tables (the one writer; see [`table`]).
    pub fn to_value(&self) -> Value {
        table(self)
    }
}
