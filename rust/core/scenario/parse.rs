//! The one walker from a [`Value`] (a file's tables, a Python dict) to a [`Scenario`]: the
//! structure first (sections, keys, in the order given), then every value's type, length and
//! rule in file order, each section followed by its rules across keys, last the rules on the
//! whole scenario; the first [`Refusal`] is returned. Also the same checks on a typed
//! scenario ([`check`]).

use crate::scenario::limits::MAX_ROBOTS;
use crate::scenario::robots;
use crate::scenario::rules::{RULES, n_samples, value_refusal};
use crate::scenario::schema::{
    AnySection, LeafMut, LeafRef, Overrides, Refusal, Section, Value, check_leaf, json_string, set_leaf, show,
};
use crate::scenario::sections::{
    FollowerSpec, LeaderSpec, PER_ROBOT_SECTIONS, PerRobot, RobotSpec, SECTIONS, Scenario, is_container, section_named,
};

/// How much [`parse`] checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Sections, keys, types and lengths only (the rules are [`check`]'s); what
    /// `Scenario::from_json` does.
    Types,
    /// Also every key's rule and the rules across the keys of one section (what
    /// `Scenario::validate` checks), key by key in file order.
    Values,
    /// Also the rules on the whole scenario (the front points at t = 0).
    Start,
}

/// Builds a scenario from a table shaped like the file; missing keys take their defaults.
///
/// The first refusal found is returned: first the structure, in the order given (not a
/// table, an unknown or repeated section or key); then, section by section and key by key in
/// file order, a value of the wrong type or length or one that breaks its rule (from
/// [`Level::Values`]), each section followed by its rules across keys; last, from
/// [`Level::Start`], the rules on the whole scenario.
///
/// # Errors
/// The [`Refusal`], one line naming the key and the rule.
pub fn parse(value: &Value, level: Level) -> Result<Scenario, Refusal> {
    let parts = structure(value)?;
    let mut s = Scenario::default();
    for (section, table) in SECTIONS.iter().zip(parts.tables) {
        if let Some(table) = table {
            fill(&mut s, *section, table, section.path(), level)?;
        }
        if level >= Level::Values {
            cross_rules(&s, section.path())?;
        }
    }
    if let Some(robots) = parts.robots {
        s.robots = parse_robots(robots, level)?;
        s.disturbance.robots = parse_robot_tables(&s.robots, &parts.robot_tables, "disturbance", level)?;
        s.robot_measurements = parse_robot_tables(&s.robots, &parts.robot_tables, "measurement", level)?;
        s.robot_links = parse_robot_tables(&s.robots, &parts.robot_tables, "link", level)?;
        s.robot_sensors = parse_robot_tables(&s.robots, &parts.robot_tables, "sensor", level)?;
        if level >= Level::Values {
            check_own_tables(&s)?;
        }
    }
    if level >= Level::Start {
        check_start(&s)?;
    }
    Ok(s)
}

/// [`parse`] of JSON text.
///
/// # Errors
/// Invalid JSON, or [`parse`]'s refusal.
pub fn parse_json(text: &str, level: Level) -> Result<Scenario, Refusal> {
    parse(&Value::from_json(text)?, level)
}

/// Checks one section's table (what the Python section classes do on construction): its keys,
/// their types and rules, and the section's rules across keys; messages name the keys under
/// `label` (a path of the same kind of section: `disturbance`, say, for a section class used
/// alone). Returns the default scenario with that section filled in.
///
/// # Errors
/// `section` names no section, or the first [`Refusal`] as [`parse`] orders them.
pub fn parse_section(section: &str, table: &Value, label: &str) -> Result<Scenario, Refusal> {
    let sec = section_named(section).ok_or_else(|| Refusal::new(json_string(section), "names no section"))?;
    check_keys(sec, table, label)?;
    let mut s = Scenario::default();
    fill(&mut s, sec, table, label, Level::Values)?;
    cross_rules(&s, section)?;
    Ok(s)
}

/// What the first pass finds: every section's table (by [`SECTIONS`]' order), the
/// `[[robots]]` array and the robots' own tables (`[disturbance.NAME]`, `[link.NAME]`, ...),
/// each as (section, name, table).
struct Parts<'a> {
    tables: Vec<Option<&'a Value>>,
    robots: Option<&'a Value>,
    robot_tables: Vec<(&'static str, &'a str, &'a Value)>,
}

/// The first pass: the structure, or the first structural refusal in the order given.
fn structure(root: &Value) -> Result<Parts<'_>, Refusal> {
    let mut parts = Parts { tables: vec![None; SECTIONS.len()], robots: None, robot_tables: Vec::new() };
    let entries = table_entries(root, "scenario")?;
    sections_of(entries, "", &mut parts)?;
    if parts.robots.is_none()
        && let Some((section, name, _)) = parts.robot_tables.first()
    {
        return Err(Refusal::new("", format!("unknown section {}", json_string(&format!("{section}.{name}")))));
    }
    Ok(parts)
}

fn sections_of<'a>(entries: &'a [(Value, Value)], prefix: &str, parts: &mut Parts<'a>) -> Result<(), Refusal> {
    for (name, table) in entries {
        let Value::Str(name) = name else {
            return Err(Refusal::new("", format!("unknown section {}", show(name))));
        };
        let path = if prefix.is_empty() { name.clone() } else { format!("{prefix}.{name}") };
        if let Some(i) = SECTIONS.iter().position(|s| s.path() == path) {
            check_keys(SECTIONS[i], table, &path)?;
            if parts.tables[i].replace(table).is_some() {
                return Err(Refusal::new("", format!("duplicate section {}", json_string(&path))));
            }
            if let Some(section) = PER_ROBOT_SECTIONS.iter().find(|p| **p == path) {
                for (name, table) in robot_entries(SECTIONS[i], table) {
                    table_entries(table, &format!("{path}.{name}"))?;
                    parts.robot_tables.push((section, name, table));
                }
            }
        } else if is_container(&path) {
            sections_of(table_entries(table, &path)?, &path, parts)?;
        } else if path == "robots" {
            parts.robots = Some(table);
        } else if prefix == "disturbance" {
            // a robot's, if a robot has the name (known once [[robots]] is read)
            table_entries(table, &path)?;
            parts.robot_tables.push(("disturbance", name, table));
        } else {
            return Err(Refusal::new("", format!("unknown section {}", json_string(&path))));
        }
    }
    Ok(())
}

/// `[[robots]]`: every robot's table, then the rules of the tree (docs/formations.md).
fn parse_robots(value: &Value, level: Level) -> Result<Vec<RobotSpec>, Refusal> {
    let Value::List(items) = value else {
        return Err(Refusal::new("robots", format!("must be an array of tables (got {})", show(value))));
    };
    if items.len() > MAX_ROBOTS {
        return Err(Refusal::new("robots", format!("must hold at most {MAX_ROBOTS} robots (got {})", items.len())));
    }
    let mut robots = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        robots.push(parse_robot(item, i, level)?);
    }
    robots::check_tree(&robots)?;
    Ok(robots)
}

/// One robot's table: its name, leader and pose, and the keys of its controller.
fn parse_robot(value: &Value, i: usize, level: Level) -> Result<RobotSpec, Refusal> {
    let at = format!("robots[{i}]");
    let entries = table_entries(value, &at)?;
    let text = |key: &str, what: &Value| match what {
        Value::Str(t) => Ok(t.clone()),
        other => Err(Refusal::new(format!("{at}.{key}"), format!("must be a string (got {})", show(other)))),
    };
    let name = match value.entry("name") {
        Some(v) => text("name", v)?,
        None => return Err(Refusal::new(at, "missing key \"name\"")),
    };
    if !robots::is_robot_name(&name) {
        return Err(Refusal::new(
            format!("{at}.name"),
            format!("must be one or more of A-Z, a-z, 0-9, _ and - (got {})", json_string(&name)),
        ));
    }
    let at = format!("robots.{name}");
    let leader = value.entry("leader").map(|v| text("leader", v)).transpose()?;
    let mut robot = RobotSpec::new(&name, leader.as_deref(), [0.0; 3]);
    let rules = level >= Level::Values;
    for (k, (key, item)) in entries.iter().enumerate() {
        let Value::Str(key) = key else { return Err(Refusal::new(at, format!("unknown key {}", show(key)))) };
        if entries[..k].iter().any(|(other, _)| matches!(other, Value::Str(o) if o == key)) {
            return Err(Refusal::new(at, format!("duplicate key {}", json_string(key))));
        }
        let dotted = format!("{at}.{key}");
        match key.as_str() {
            "name" | "leader" => {}
            "pose" | "d_star" | "alpha_star" => {
                if robot.leader.is_none() && key != "pose" {
                    return Err(Refusal::new(dotted, "the root (no leader) has no formation target"));
                }
                let facts = robots::own_facts(key).ok_or_else(|| Refusal::new(&at, "unknown key"))?;
                let mut x = 0.0;
                let slot = match key.as_str() {
                    "pose" => LeafMut::Vector(&mut robot.pose),
                    _ => LeafMut::Float(&mut x),
                };
                set_leaf(slot, facts, &dotted, item, rules)?;
                match key.as_str() {
                    "d_star" => robot.d_star = Some(x),
                    "alpha_star" => robot.alpha_star = Some(x),
                    _ => {}
                }
            }
            _ => {
                let Some(facts) = robot.controller.facts(key) else {
                    return Err(unknown_robot_key(&at, key, robot.leader.is_none()));
                };
                // the file gives the whole value: the slot's start does not matter
                if let Some(slot) = robot.controller.slot(key, &LeaderSpec::default(), &FollowerSpec::default()) {
                    set_leaf(slot, facts, &dotted, item, rules)?;
                }
            }
        }
    }
    if value.entry("pose").is_none() {
        return Err(Refusal::new(at, "missing key \"pose\""));
    }
    Ok(robot)
}

/// The refusal of a key a robot's table may not have (a follower's key on the root says so).
fn unknown_robot_key(at: &str, key: &str, root: bool) -> Refusal {
    let follower_key = Overrides::<FollowerSpec>::facts(key).is_some();
    if root && follower_key {
        Refusal::new(format!("{at}.{key}"), "a follower's key: the root (no leader) has none")
    } else {
        Refusal::new(at, format!("unknown key {}", json_string(key)))
    }
}

/// The tables `[SECTION.NAME]` of the robots named so (`section`'s own keys of each).
fn parse_robot_tables<S: Section + Clone>(
    robots: &[RobotSpec],
    tables: &[(&'static str, &str, &Value)],
    section: &str,
    level: Level,
) -> Result<PerRobot<S>, Refusal> {
    let mut out: PerRobot<S> = Vec::new();
    for (_, name, table) in tables.iter().filter(|(s, _, _)| *s == section) {
        let path = format!("{section}.{name}");
        if !robots.iter().any(|r| r.name == *name) {
            return Err(Refusal::new("", format!("unknown section {} (no robot has that name)", json_string(&path))));
        }
        let mut o = Overrides::<S>::default();
        let Value::Table(entries) = table else { continue };
        for (k, (key, item)) in entries.iter().enumerate() {
            let known = matches!(key, Value::Str(n) if Overrides::<S>::facts(n).is_some());
            if !known {
                return Err(Refusal::new(path, format!("unknown key {}", show(key))));
            }
            if entries[..k].iter().any(|(other, _)| other == key) {
                return Err(Refusal::new(path, format!("duplicate key {}", show(key))));
            }
            let Value::Str(key) = key else { continue };
            if let (Some(facts), Some(slot)) = (Overrides::<S>::facts(key), o.slot(key, &S::default())) {
                set_leaf(slot, facts, &format!("{path}.{key}"), item, level >= Level::Values)?;
            }
        }
        out.push(((*name).to_owned(), o));
    }
    Ok(out)
}

fn table_entries<'a>(value: &'a Value, label: &str) -> Result<&'a [(Value, Value)], Refusal> {
    match value {
        Value::Table(entries) => Ok(entries),
        other => Err(Refusal::new(label, format!("must be a table (got {})", show(other)))),
    }
}

/// Whether entry `name: value` of a section's table is a robot's own table (`[link.f1]`):
/// a table under a name that is none of the section's keys, in a section of
/// [`PER_ROBOT_SECTIONS`].
fn is_robot_entry(section: &dyn AnySection<Scenario>, name: &Value, value: &Value) -> bool {
    PER_ROBOT_SECTIONS.contains(&section.path())
        && matches!((name, value), (Value::Str(n), Value::Table(_)) if !section.facts().iter().any(|f| f.name == n))
}

/// The robots' own tables in a section's table (see [`is_robot_entry`]), as (name, table).
fn robot_entries<'a>(
    section: &dyn AnySection<Scenario>,
    table: &'a Value,
) -> impl Iterator<Item = (&'a str, &'a Value)> {
    let entries = match table {
        Value::Table(entries) => entries.as_slice(),
        _ => &[],
    };
    entries.iter().filter(move |(n, v)| is_robot_entry(section, n, v)).filter_map(|(n, v)| match n {
        Value::Str(n) => Some((n.as_str(), v)),
        _ => None,
    })
}

/// Every key of a section's table is one of its keys, given once (beside the robots' own
/// tables a section of [`PER_ROBOT_SECTIONS`] may hold).
fn check_keys(section: &dyn AnySection<Scenario>, table: &Value, label: &str) -> Result<(), Refusal> {
    let facts = section.facts();
    let entries = table_entries(table, label)?;
    for (i, (name, value)) in entries.iter().enumerate() {
        let known = matches!(name, Value::Str(n) if facts.iter().any(|f| f.name == n));
        if !known && !is_robot_entry(section, name, value) {
            return Err(Refusal::new(label, format!("unknown key {}", show(name))));
        }
        if entries[..i].iter().any(|(k, _)| k == name) {
            return Err(Refusal::new(label, format!("duplicate key {}", show(name))));
        }
    }
    Ok(())
}

/// Sets every key the table gives, in file order (the table's keys are known).
fn fill(
    s: &mut Scenario,
    section: &dyn AnySection<Scenario>,
    table: &Value,
    label: &str,
    level: Level,
) -> Result<(), Refusal> {
    for (i, facts) in section.facts().iter().enumerate() {
        let (Some(value), Some(slot)) = (table.entry(facts.name), section.leaf_mut(s, i)) else { continue };
        let key = format!("{label}.{}", facts.name);
        set_leaf(slot, facts, &key, value, level >= Level::Values)?;
    }
    Ok(())
}

// ------------------------------------------------------------- a typed scenario

/// Checks every key's rule of a typed scenario, each section followed by its rules across
/// keys, and with [`Level::Start`] the rules on the whole scenario (the first broken one).
///
/// # Errors
/// The first [`Refusal`], in file order.
pub fn check(s: &Scenario, level: Level) -> Result<(), Refusal> {
    for section in SECTIONS {
        for (i, facts) in section.facts().iter().enumerate() {
            if let Some(value) = section.leaf(s, i) {
                check_leaf(&format!("{}.{}", section.path(), facts.name), facts, value)?;
            }
        }
        cross_rules(s, section.path())?;
    }
    if !s.robots.is_empty() {
        robots::check_values(&s.robots)?;
        robots::check_tree(&s.robots)?;
        check_own_tables(s)?;
    }
    if level >= Level::Start {
        check_start(s)?;
    }
    Ok(())
}

/// Checks every key the robots' own tables give (`[disturbance.NAME]`, `[measurement.NAME]`,
/// `[link.NAME]`, `[sensor.NAME]`): its rule, and the rule on its value that the section's
/// key has across keys (a latency in whole samples, a rate that divides the sampling rate:
/// [`value_refusal`]).
fn check_own_tables(s: &Scenario) -> Result<(), Refusal> {
    check_robot_tables(s, "disturbance", &s.disturbance.robots)?;
    check_robot_tables(s, "measurement", &s.robot_measurements)?;
    check_robot_tables(s, "link", &s.robot_links)?;
    check_robot_tables(s, "sensor", &s.robot_sensors)
}

/// [`check_own_tables`] of one section's robots' tables.
fn check_robot_tables<S: Section + Clone>(s: &Scenario, section: &str, per: &PerRobot<S>) -> Result<(), Refusal> {
    for (name, o) in per {
        for (facts, value) in o.given() {
            let key = format!("{section}.{name}.{}", facts.name);
            check_leaf(&key, facts, value)?;
            if let LeafRef::Float(x) = value
                && let Some(what) = value_refusal(&format!("{section}.{}", facts.name), s, x)
            {
                return Err(Refusal::new(key, what));
            }
        }
    }
    Ok(())
}

/// Checks the rules on the whole scenario only (the front points at t = 0: of the two
/// robots, or of every leader-follower pair of `[[robots]]`).
///
/// # Errors
/// The first broken one's [`Refusal`].
pub fn check_start(s: &Scenario) -> Result<(), Refusal> {
    cross_rules(s, "")?;
    if s.robots.is_empty() { Ok(()) } else { robots::check_start(s) }
}

fn cross_rules(s: &Scenario, scope: &str) -> Result<(), Refusal> {
    for rule in RULES.iter().filter(|r| r.scope == scope) {
        if let Some(what) = (rule.broken)(s) {
            return Err(Refusal::new(rule.keys.join(", "), what));
        }
    }
    Ok(())
}

impl Scenario {
    /// A scenario from a table shaped like the file (missing keys take their defaults),
    /// checked by every rule: [`parse`] at [`Level::Start`].
    ///
    /// # Errors
    /// The first [`Refusal`], one line naming the key and the rule.
    pub fn from_value(table: &Value) -> Result<Scenario, Refusal> {
        parse(table, Level::Start)
    }

    /// Parses JSON text with the file's structure: sections, keys, types and lengths, through
    /// the schema; missing keys take their defaults. The rules are [`Scenario::validate`]'s.
    ///
    /// # Errors
    /// [`crate::Error::Parse`] with the schema's one line (`robot: unknown key "foo"`,
    /// `sim.ts: must be a finite number (got "fast")`), or invalid JSON.
    pub fn from_json(text: &str) -> crate::Result<Scenario> {
        parse_json(text, Level::Types).map_err(|r| crate::Error::Parse(r.to_string()))
    }

    /// The number of samples N = round(t_final / ts) + 1.
    pub fn n_samples(&self) -> u64 {
        n_samples(self.sim.ts, self.sim.t_final)
    }

    /// Checks every key's rule and every rule across the keys of a section (docs/scenario.md).
    /// The rules on the initial front points are [`Scenario::validate_start`]'s.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] naming the first key (in file order) that breaks a
    /// rule.
    pub fn validate(&self) -> crate::Result<()> {
        check(self, Level::Values).map_err(crate::Error::from)
    }

    /// Checks the rules on the whole scenario (the front points at t = 0 are finite and at
    /// least `COINCIDENT_DISTANCE` apart); for a scenario that passes [`Scenario::validate`].
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] naming the poses (`leader.pose, follower.pose: ...`).
    pub fn validate_start(&self) -> crate::Result<()> {
        check_start(self).map_err(crate::Error::from)
    }
}
