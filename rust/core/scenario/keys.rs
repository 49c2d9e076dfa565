//! Dotted keys: `follower.lambda[0]` (a key of a section, a component of a vector),
//! `robots.f1.d_star`, `disturbance.f1.kind`, `measurement.f1.latency` and `link.f1.loss` (a
//! robot of `[[robots]]`). Every reader and
//! writer of single values goes through [`Scenario::resolve`], so all of them accept and
//! refuse the same keys with the same line:
//! - [`Scenario::get`]: the value a run uses (a robot's own, else its role's section's);
//! - [`Scenario::with_value`]: a new scenario with any value set (a number, a string, a
//!   list, a bool), written through the scenario's table and read back by the one walker, so
//!   it is refused exactly as a file giving that value would be;
//! - [`Scenario::set`]: a number set in place, as a sweep sets its values run by run.

use crate::error::{Error, Result};
use crate::scenario::limits::MAX_FLOAT_SEED;
use crate::scenario::parse::{self, Level};
use crate::scenario::schema::{
    AnySection, Facts, Kind, LeafMut, LeafRef, Overrides, Refusal, Value, json_string, show,
};
use crate::scenario::sections::{
    DisturbanceSpec, FollowerSpec, FormationSpec, LeaderSpec, LinkSpec, MeasurementSpec, PerRobot, SECTIONS, Scenario,
    SensorSpec, is_section_path, section_named,
};
use crate::scenario::write;

/// One key of the scenario: a section and a key of it.
#[derive(Clone, Copy)]
pub struct Key {
    pub section: &'static dyn AnySection<Scenario>,
    pub index: usize,
    pub facts: Facts,
}

impl Key {
    /// The dotted key, `follower.beta`.
    pub fn path(&self) -> String {
        format!("{}.{}", self.section.path(), self.facts.name)
    }

    /// The key's value in `s`.
    pub fn get<'a>(&self, s: &'a Scenario) -> Option<LeafRef<'a>> {
        self.section.leaf(s, self.index)
    }

    /// The key's value in `s`, to write.
    pub fn get_mut<'a>(&self, s: &'a mut Scenario) -> Option<LeafMut<'a>> {
        self.section.leaf_mut(s, self.index)
    }
}

/// Every key, in file order.
pub fn keys() -> impl Iterator<Item = Key> {
    SECTIONS.iter().flat_map(|&section| {
        section.facts().iter().enumerate().map(move |(index, facts)| Key { section, index, facts: *facts })
    })
}

/// The key at dotted `path` (no index).
pub fn key(path: &str) -> Option<Key> {
    let (section, name) = path.rsplit_once('.')?;
    let section = section_named(section)?;
    let facts = section.facts();
    let index = facts.iter().position(|f| f.name == name)?;
    Some(Key { section, index, facts: facts[index] })
}

/// Resolves a dotted key of a section with an optional component index:
/// `"follower.lambda[0]"` gives the key `follower.lambda` and `Some(0)`, `"leader.pose"` the
/// key and `None`.
///
/// # Errors
/// What is wrong with the key (the caller puts the key in front): it names no key, names a
/// section, gives a scalar an index, or an index out of range.
pub fn lookup(dotted: &str) -> std::result::Result<(Key, Option<usize>), String> {
    let (path, index) = split_index(dotted)?;
    if is_section_path(path) {
        return Err("names a section, not a scenario field".into());
    }
    let key = key(path).ok_or(NO_FIELD)?;
    Ok((key, component(path, index, key.facts.kind)?))
}

const NO_FIELD: &str = "names no scenario field";

/// A dotted key's path and component index: `"a.b[2]"` gives `("a.b", Some(Some(2)))`; an
/// index that is negative or beyond `usize` is `Some(None)` (out of range whatever the length).
///
/// # Errors
/// The index is not a decimal integer.
pub fn split_index(dotted: &str) -> std::result::Result<(&str, Option<Option<usize>>), String> {
    match dotted.strip_suffix(']').and_then(|k| k.rsplit_once('[')) {
        Some((path, digits)) => Ok((path, Some(index_of(digits).ok_or(NO_FIELD)?))),
        None => Ok((dotted, None)),
    }
}

/// The index that decimal `digits` (`-?[0-9]+`) give: `None` where it is negative or beyond
/// `usize` (out of range whatever the length); an outer `None` where they are not digits.
fn index_of(digits: &str) -> Option<Option<usize>> {
    let (negative, body) = match digits.strip_prefix('-') {
        Some(body) => (true, body),
        None => (false, digits),
    };
    if body.is_empty() || !body.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some(if negative { None } else { body.parse::<usize>().ok() })
}

/// The component index a key of `kind` takes: none for a whole value, one in range for a
/// vector's component.
///
/// # Errors
/// An index out of range, or one given for a scalar.
pub fn component(path: &str, index: Option<Option<usize>>, kind: Kind) -> std::result::Result<Option<usize>, String> {
    match (index, kind) {
        (None, _) => Ok(None),
        (Some(i), Kind::Vector(n)) => match i {
            Some(i) if i < n => Ok(Some(i)),
            _ => Err(format!("component index out of range (length {n})")),
        },
        (Some(_), _) => Err(format!("{path} is a scalar, it takes no component index")),
    }
}

// ------------------------------------------------------------------- robots' keys

/// Which table of a robot a key names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotTable {
    /// its table in `[[robots]]`: `robots.NAME.KEY`
    Robots,
    /// its `[disturbance.NAME]`: `disturbance.NAME.KEY`
    Disturbance,
    /// its `[measurement.NAME]`: `measurement.NAME.KEY`
    Measurement,
    /// its `[link.NAME]`: `link.NAME.KEY`
    Link,
    /// its `[sensor.NAME]`: `sensor.NAME.KEY`
    Sensor,
}

impl RobotTable {
    /// Every table, each with the first part of its keys.
    const ALL: [(RobotTable, &'static str); 5] = [
        (RobotTable::Robots, "robots"),
        (RobotTable::Disturbance, "disturbance"),
        (RobotTable::Measurement, "measurement"),
        (RobotTable::Link, "link"),
        (RobotTable::Sensor, "sensor"),
    ];

    /// The first part of its keys (`robots`, `disturbance`, `measurement`, `link`).
    pub fn prefix(self) -> &'static str {
        RobotTable::ALL.iter().find(|(t, _)| *t == self).map_or("", |(_, p)| p)
    }
}

/// What a robot's key is of the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotField {
    /// `pose`
    Pose,
    /// `d_star` or `alpha_star` (a follower's, over `[formation]`)
    Target,
    /// a key of its role's section (`[leader]` for the root, `[follower]` for a follower)
    Controller,
    /// a key of its role's disturbance (`[disturbance.leader]` or `[disturbance.follower]`)
    Disturbance,
    /// a key of `[measurement]`
    Measurement,
    /// a key of `[link]`
    Link,
    /// a key of `[sensor]`
    Sensor,
}

/// A dotted key, resolved.
#[derive(Clone, Copy)]
pub enum Target<'a> {
    /// a key of a section
    Section { key: Key, index: Option<usize> },
    /// a key of robot `robot` (its index in `[[robots]]`)
    Robot {
        robot: usize,
        table: RobotTable,
        field: RobotField,
        name: &'a str,
        facts: &'static Facts,
        index: Option<usize>,
    },
}

/// `(table, robot name, key, index text)` of a key shaped like a robot's
/// (`robots.NAME.KEY[i]`, `disturbance.NAME.KEY[i]` with NAME not `leader` or `follower`,
/// `measurement.NAME.KEY`, `link.NAME.KEY`).
fn robot_key_parts(dotted: &str) -> Option<(RobotTable, &str, &str, Option<&str>)> {
    let (table, rest) = RobotTable::ALL
        .iter()
        .find_map(|(table, prefix)| Some((*table, dotted.strip_prefix(prefix)?.strip_prefix('.')?)))?;
    let (name, rest) = rest.split_once('.')?;
    let plain = |s: &str| !s.is_empty() && !s.contains(['.', '[', ']']);
    let (field, index) = match rest.split_once('[') {
        Some((field, index)) => (field, Some(index.strip_suffix(']').filter(|i| !i.contains(']'))?)),
        None => (rest, None),
    };
    let leader_or_follower = table == RobotTable::Disturbance && matches!(name, "leader" | "follower");
    (plain(name) && plain(field) && !leader_or_follower).then_some((table, name, field, index))
}

/// The facts of the key `field` of a robot's table in its role's section.
fn robot_facts(table: RobotTable, field: &str, root: bool) -> Option<(RobotField, &'static Facts)> {
    let of = |kind: RobotField, facts: Option<&'static Facts>| facts.map(|f| (kind, f));
    match (table, field) {
        (RobotTable::Disturbance, _) => of(RobotField::Disturbance, Overrides::<DisturbanceSpec>::facts(field)),
        (RobotTable::Measurement, _) => of(RobotField::Measurement, Overrides::<MeasurementSpec>::facts(field)),
        (RobotTable::Link, _) => of(RobotField::Link, Overrides::<LinkSpec>::facts(field)),
        (RobotTable::Sensor, _) => of(RobotField::Sensor, Overrides::<SensorSpec>::facts(field)),
        (RobotTable::Robots, "pose") => of(RobotField::Pose, Overrides::<LeaderSpec>::facts("pose")),
        (RobotTable::Robots, "d_star" | "alpha_star") => {
            of(RobotField::Target, Overrides::<FormationSpec>::facts(field))
        }
        (RobotTable::Robots, _) if root => of(RobotField::Controller, Overrides::<LeaderSpec>::facts(field)),
        (RobotTable::Robots, _) => of(RobotField::Controller, Overrides::<FollowerSpec>::facts(field)),
    }
}

impl Scenario {
    /// Resolves a dotted key: a key of a section, or of a robot of `[[robots]]`.
    ///
    /// # Errors
    /// The one line of a key that names nothing: `"follower.lamda[0]": names no scenario
    /// field`, `robots.zz: names no robot ("zz")`, `robots.f1.nosuch: names no key of this
    /// robot`, `robots.a.d_star: the root (no leader) has no formation target`, a component
    /// index out of range or given to a scalar.
    pub fn resolve<'k>(&self, dotted: &'k str) -> std::result::Result<Target<'k>, Refusal> {
        let Some((table, name, field, index)) = robot_key_parts(dotted) else {
            let (key, index) = lookup(dotted).map_err(|rule| Refusal::new(show(&Value::Str(dotted.into())), rule))?;
            return Ok(Target::Section { key, index });
        };
        if table != RobotTable::Robots && !self.robots.iter().any(|r| r.name == name) {
            return Err(Refusal::new(show(&Value::Str(dotted.into())), NO_FIELD));
        }
        let robot =
            self.robots.iter().position(|r| r.name == name).ok_or_else(|| {
                Refusal::new(format!("robots.{name}"), format!("names no robot ({})", json_string(name)))
            })?;
        let root = self.robots[robot].leader.is_none();
        if table == RobotTable::Robots && matches!(field, "d_star" | "alpha_star") && root {
            return Err(Refusal::new(dotted, "the root (no leader) has no formation target"));
        }
        let (kind, facts) =
            robot_facts(table, field, root).ok_or_else(|| Refusal::new(dotted, "names no key of this robot"))?;
        let index = match (index, facts.kind) {
            (None, _) => None,
            (Some(_), Kind::Vector(n)) => {
                let i = index.and_then(index_of).ok_or_else(|| Refusal::new(dotted, NO_FIELD))?;
                Some(
                    i.filter(|&i| i < n)
                        .ok_or_else(|| Refusal::new(dotted, format!("component index out of range (length {n})")))?,
                )
            }
            (Some(_), _) => {
                return Err(Refusal::new(
                    dotted,
                    format!("{}.{name}.{field} is a scalar, it takes no component index", table.prefix()),
                ));
            }
        };
        Ok(Target::Robot { robot, table, field: kind, name: facts.name, facts, index })
    }

    /// The value at a dotted key: of a section (`"sim.ts"`, `"leader.pose[2]"`), or the one a
    /// robot's run uses (`"robots.f1.lambda[0]"`: its own, else its role's section's; also
    /// `"disturbance.f1.kind"`). Vectors come as lists of floats, choices as strings.
    ///
    /// # Errors
    /// As [`Scenario::resolve`].
    pub fn get(&self, dotted: &str) -> std::result::Result<Value, Refusal> {
        let (value, index) = match self.resolve(dotted)? {
            Target::Section { key, index } => (key.get(self).map(|v| write::leaf(v, key.facts.kind)), index),
            Target::Robot { robot, field, name, facts, index, .. } => {
                (Some(self.robot_value(robot, field, name, facts)), index)
            }
        };
        let value = value.unwrap_or(Value::Null);
        Ok(match (index, value) {
            (Some(i), Value::List(items)) => items.get(i).cloned().unwrap_or(Value::Null),
            (_, value) => value,
        })
    }

    /// The value robot `robot`'s run uses for a key of it: its own where its table gives it,
    /// else its role's section's.
    fn robot_value(&self, robot: usize, field: RobotField, name: &str, facts: &'static Facts) -> Value {
        let r = &self.robots[robot];
        let root = r.leader.is_none();
        let own = |given: Vec<(&'static Facts, LeafRef<'_>)>| {
            given.into_iter().find(|(f, _)| f.name == name).map(|(f, v)| write::leaf(v, f.kind))
        };
        let section =
            |path: &str| key(&format!("{path}.{name}")).and_then(|k| k.get(self).map(|v| write::leaf(v, facts.kind)));
        let value = match field {
            RobotField::Pose => Some(write::leaf(LeafRef::Vector(&r.pose), facts.kind)),
            RobotField::Target => match name {
                "d_star" => r.d_star.map(Value::Float),
                _ => r.alpha_star.map(Value::Float),
            }
            .or_else(|| section("formation")),
            RobotField::Controller => {
                own(r.controller.given()).or_else(|| section(if root { "leader" } else { "follower" }))
            }
            RobotField::Disturbance => own_leaf(&self.disturbance.robots, &r.name, name)
                .or_else(|| section(if root { "disturbance.leader" } else { "disturbance.follower" })),
            RobotField::Measurement => {
                own_leaf(&self.robot_measurements, &r.name, name).or_else(|| section("measurement"))
            }
            RobotField::Link => own_leaf(&self.robot_links, &r.name, name).or_else(|| section("link")),
            RobotField::Sensor => own_leaf(&self.robot_sensors, &r.name, name).or_else(|| section("sensor")),
        };
        value.unwrap_or(Value::Null)
    }

    /// A new scenario with the dotted key set to `value`, checked by every rule (a robot's
    /// key becomes its own: `robots.f1.lambda[0]` sets `lambda` in f1's table, its other
    /// component the value f1's run uses). The value is written into the scenario's table
    /// and the table read back by the one walker, so it is refused exactly as a file giving
    /// it would be.
    ///
    /// # Errors
    /// As [`Scenario::resolve`], or the walker's refusal of the new table.
    pub fn with_value(&self, dotted: &str, value: Value) -> std::result::Result<Scenario, Refusal> {
        let target = self.resolve(dotted)?;
        let mut table = write::table(self);
        match target {
            Target::Section { key, index } => {
                let mut at = &mut table;
                for part in key.section.path().split('.') {
                    at = entry_mut(at, part);
                }
                put(entry_mut(at, key.facts.name), index, value);
            }
            Target::Robot { robot, table: which, field, name, facts, index } => {
                let current = self.robot_value(robot, field, name, facts);
                let robot_name = &self.robots[robot].name;
                let at = match which {
                    RobotTable::Robots => match entry_mut(&mut table, "robots") {
                        Value::List(items) => &mut items[robot],
                        other => other,
                    },
                    other => entry_mut(entry_mut(&mut table, other.prefix()), robot_name),
                };
                let slot = entry_mut(at, name);
                *slot = current;
                put(slot, index, value);
            }
        }
        parse::parse(&table, Level::Start)
    }

    /// Sets one number by its dotted key (`"follower.lambda[0]"`, `"sim.t_final"`,
    /// `"robots.f1.d_star"`), as sweeps do run by run; integer keys take integral values (the
    /// seed at most 2^53, a float's exact range). Validation is the caller's next step.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`]: the key names nothing ([`Scenario::resolve`]), names a
    /// vector without a component or a scalar with one, or is an integer key given a fraction
    /// or a value beyond its type. The scenario is then unchanged.
    pub fn set(&mut self, dotted: &str, value: f64) -> Result<()> {
        match self.resolve(dotted).map_err(Error::from)? {
            Target::Section { key, index } => set_number(key.get_mut(self), &key.facts, dotted, index, value),
            Target::Robot { robot, field, name, facts, index, .. } => {
                let (leader, follower) = (&self.leader, &self.follower);
                let r = &mut self.robots[robot];
                let root = r.leader.is_none();
                match field {
                    RobotField::Pose => set_number(Some(LeafMut::Vector(&mut r.pose)), facts, dotted, index, value),
                    RobotField::Target => {
                        let target = if name == "d_star" { &mut r.d_star } else { &mut r.alpha_star };
                        let mut x = target.unwrap_or(f64::NAN);
                        set_number(Some(LeafMut::Float(&mut x)), facts, dotted, index, value)?;
                        *target = Some(x);
                        Ok(())
                    }
                    RobotField::Controller => {
                        // written into a copy: a refused value leaves the robot as it was
                        let mut keys = r.controller.clone();
                        set_number(keys.slot(name, leader, follower), facts, dotted, index, value)?;
                        r.controller = keys;
                        Ok(())
                    }
                    RobotField::Disturbance => {
                        let role = if root { &self.disturbance.leader } else { &self.disturbance.follower };
                        let set = |o: &mut Overrides<_>| set_number(o.slot(name, role), facts, dotted, index, value);
                        set_own(&mut self.disturbance.robots, &r.name, set)
                    }
                    RobotField::Measurement => {
                        let section = &self.measurement;
                        let set = |o: &mut Overrides<_>| set_number(o.slot(name, section), facts, dotted, index, value);
                        set_own(&mut self.robot_measurements, &r.name, set)
                    }
                    RobotField::Link => {
                        let section = &self.link;
                        let set = |o: &mut Overrides<_>| set_number(o.slot(name, section), facts, dotted, index, value);
                        set_own(&mut self.robot_links, &r.name, set)
                    }
                    RobotField::Sensor => {
                        let section = &self.sensor;
                        let set = |o: &mut Overrides<_>| set_number(o.slot(name, section), facts, dotted, index, value);
                        set_own(&mut self.robot_sensors, &r.name, set)
                    }
                }
            }
        }
    }
}

/// Robot `name`'s own keys of a section, if its table gives any.
fn own_of<'a, S>(per: &'a PerRobot<S>, name: &str) -> Option<&'a Overrides<S>> {
    per.iter().find(|(n, _)| n == name).map(|(_, o)| o)
}

/// Key `key` as robot `robot`'s own table of a section gives it, if it does.
fn own_leaf<S: crate::scenario::schema::Section + Clone>(per: &PerRobot<S>, robot: &str, key: &str) -> Option<Value> {
    own_of(per, robot)?.given().find(|(f, _)| f.name == key).map(|(f, v)| write::leaf(v, f.kind))
}

/// Changes robot `robot`'s own table of a section (`per`; made where it had none) by `set`,
/// which writes into a copy: a refused value leaves the table as it was.
fn set_own<S: crate::scenario::schema::Section + Clone>(
    per: &mut PerRobot<S>,
    robot: &str,
    set: impl FnOnce(&mut Overrides<S>) -> Result<()>,
) -> Result<()> {
    let mut keys = own_of(per, robot).cloned().unwrap_or_default();
    set(&mut keys)?;
    match per.iter_mut().find(|(n, _)| n == robot) {
        Some((_, o)) => *o = keys,
        None => per.push((robot.to_owned(), keys)),
    }
    Ok(())
}

/// The entry `name` of a table (added, as null, where it is missing; a non-table is made one).
fn entry_mut<'v>(table: &'v mut Value, name: &str) -> &'v mut Value {
    if !matches!(table, Value::Table(_)) {
        *table = Value::Table(Vec::new());
    }
    let Value::Table(entries) = table else { unreachable!("made a table above") };
    let at = match entries.iter().position(|(k, _)| matches!(k, Value::Str(s) if s == name)) {
        Some(at) => at,
        None => {
            entries.push((Value::Str(name.to_owned()), Value::Null));
            entries.len() - 1
        }
    };
    &mut entries[at].1
}

/// `value` into `slot`, or into its component `index`.
fn put(slot: &mut Value, index: Option<usize>, value: Value) {
    match (index, slot) {
        (Some(i), Value::List(items)) if i < items.len() => items[i] = value,
        (_, slot) => *slot = value,
    }
}

/// A float given for an integer key, as a message shows it (`-1`, not `-1.0`, where integral).
fn as_number(value: f64) -> Value {
    if value.is_finite() && value.fract() == 0.0 && value.abs() < 1.7e38 {
        Value::Int(value as i128)
    } else {
        Value::Float(value)
    }
}

/// Writes `value` into a key's slot (component `index` of a vector), as [`Scenario::set`]
/// does: integer keys take integral values in their type's range (the seed at most 2^53).
fn set_number(slot: Option<LeafMut<'_>>, facts: &Facts, key: &str, index: Option<usize>, value: f64) -> Result<()> {
    let must_be = |text: String| Error::invalid(key, format!("must be {text} (got {})", show(&as_number(value))));
    let integral = |max: f64| (value.fract() == 0.0 && (0.0..=max).contains(&value)).then_some(value);
    match (slot, index) {
        (Some(LeafMut::Float(x)), None) => *x = value,
        (Some(LeafMut::Vector(xs)), Some(i)) => {
            let n = xs.len();
            *xs.get_mut(i)
                .ok_or_else(|| Error::invalid(key, format!("component index out of range (length {n})")))? = value;
        }
        (Some(LeafMut::Vector(_)), None) => {
            return Err(Error::invalid(key, "is a vector: pick a component with [i]"));
        }
        (Some(LeafMut::U32(n)), None) => {
            *n = integral(f64::from(u32::MAX)).ok_or_else(|| must_be(facts.rule.text(facts.kind)))? as u32;
        }
        (Some(LeafMut::U64(n)), None) => {
            *n = integral(MAX_FLOAT_SEED)
                .ok_or_else(|| must_be("an integer >= 0 and <= 2**53 when set from a float".into()))?
                as u64;
        }
        (Some(LeafMut::Bool(_)), None) => {
            return Err(Error::invalid(key, "takes true or false, not a number"));
        }
        (Some(LeafMut::Text(_)), None) => return Err(Error::invalid(key, "takes a text, not a number")),
        (Some(LeafMut::Points(_)), None) => {
            return Err(Error::invalid(key, "takes a list of points [x, y], not a number"));
        }
        (Some(LeafMut::Choice(_)), None) => {
            return Err(Error::invalid(
                key,
                format!("takes one of {}, not a number", facts.rule.doc(facts.kind).replace(" | ", ", ")),
            ));
        }
        _ => return Err(Error::invalid(key, "names no numeric scenario field")),
    }
    Ok(())
}
