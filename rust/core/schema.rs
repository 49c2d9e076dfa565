//! The scenario schema: every key of the scenario file (type, default, unit, rule, meaning)
//! and every rule across keys, stated once; whatever reads or checks a scenario, from a file,
//! from Python or from a sweep, goes through this module, so all of them refuse a value with
//! the same one line.
//!
//! The facts live in `scenario.rs`: each section struct is declared with `section!`, which
//! generates the struct, its `Default` and its [`Section::FIELDS`] from one line a key;
//! [`crate::scenario::SECTIONS`] puts the sections under their dotted paths and
//! [`crate::scenario::RULES`] lists the rules across keys. This module is the machinery:
//! - [`Value`], a loosely typed tree (what JSON text or Python objects are);
//! - [`parse`] and [`parse_section`], the one walker from a [`Value`] to a [`Scenario`] or the
//!   first [`Refusal`]: an unknown section or key, a wrong type or length, a broken rule;
//! - [`check`], every rule on a typed [`Scenario`] (what `Scenario::validate` runs);
//! - [`lookup`], dotted keys such as `follower.lambda[0]` (`Scenario::set`, the bindings);
//! - [`show`] and [`fmt_float`], how values appear in messages (numbers as Python's `repr`).

use std::fmt;

use serde::de::{Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};

use crate::formation::{self, MAX_ROBOTS, Overrides, RobotSpec};
use crate::scenario::{DisturbanceSpec, MAX_RUN_SAMPLES, RULES, SECTIONS, Scenario};

/// Front points closer than this (in metres) count as coincident (the rule on the initial poses).
pub use crate::model::relative_state::COINCIDENT_DISTANCE;

// ------------------------------------------------------------------------- the facts

/// What a key holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// one `f64`
    Float,
    /// `[f64; N]`, written as a list of N numbers
    Vector(usize),
    /// an unsigned integer whose type holds at most `max` (`u32`, `u64`)
    Int { max: u64 },
    /// a string, one of these names
    Choice(&'static [&'static str]),
    /// `true` or `false`
    Bool,
}

impl Kind {
    /// The kind's name in the exported schema: `float`, `vector`, `int` or `choice`.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Float => "float",
            Kind::Vector(_) => "vector",
            Kind::Int { .. } => "int",
            Kind::Choice(_) => "choice",
            Kind::Bool => "bool",
        }
    }
}

/// The rule a key's value (each component of a vector) must follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// any finite number
    Finite,
    /// finite and > 0
    Positive,
    /// finite and >= 0
    NonNegative,
    /// finite, > 0 and < 1
    OpenUnit,
    /// finite, > 0 and <= 1
    Fraction,
    /// an integer in `min..=max`
    Integer { min: u64, max: u64 },
    /// one of the kind's names
    Choice,
    /// `true` or `false`
    Boolean,
    /// a pose (x, y, theta): finite, and the heading within [`MAX_HEADING`] (headings are
    /// integrated unwrapped: far out, a sample's turn falls below their rounding)
    Pose,
}

/// The largest |theta| [rad] of a pose at t = 0: the core's sin and cos are accurate to
/// 1.6e6 rad (`crate::math`), and at 1e16 rad a sample's turn is below the heading's rounding.
pub const MAX_HEADING: f64 = 1e6;

impl Rule {
    /// Whether a number passes a numeric rule (the integer and choice rules pass every one).
    pub fn holds(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Rule::Finite | Rule::Integer { .. } | Rule::Choice | Rule::Boolean | Rule::Pose => true,
                Rule::Positive => x > 0.0,
                Rule::NonNegative => x >= 0.0,
                Rule::OpenUnit => x > 0.0 && x < 1.0,
                Rule::Fraction => x > 0.0 && x <= 1.0,
            }
    }

    /// What the value "must be" in a message (`> 0`, `an integer >= 1 and <= 1000`, ...).
    pub fn text(self, kind: Kind) -> String {
        match self {
            Rule::Finite | Rule::Pose => "a finite number".into(),
            Rule::Positive => "> 0".into(),
            Rule::NonNegative => ">= 0".into(),
            Rule::OpenUnit => "> 0 and < 1".into(),
            Rule::Fraction => "> 0 and <= 1".into(),
            Rule::Integer { min, max } => format!("an integer >= {min} and {}", upper_bound(max)),
            Rule::Choice => match kind {
                Kind::Choice(names) => format!("one of {}", quoted_list(names, ", ")),
                _ => "one of its choices".into(),
            },
            Rule::Boolean => "true or false".into(),
        }
    }

    /// The rule in the docs' words (`> 0`, `finite`, `"a" | "b"`, `integer >= 1 and <= 1000`).
    pub fn doc(self, kind: Kind) -> String {
        match self {
            Rule::Finite => "finite".into(),
            Rule::Pose => format!("finite, heading |theta| <= {}", python_g(MAX_HEADING)),
            Rule::Integer { min, max } => format!("integer >= {min} and {}", upper_bound(max)),
            Rule::Choice => match kind {
                Kind::Choice(names) => quoted_list(names, " | "),
                _ => self.text(kind),
            },
            Rule::Boolean => "true | false".into(),
            _ => self.text(kind),
        }
    }
}

/// `<= 1000`, or `< 2**32` where the bound is a type's maximum 2^k - 1.
fn upper_bound(max: u64) -> String {
    let next = u128::from(max) + 1;
    if next.is_power_of_two() && next >= 1 << 16 {
        format!("< 2**{}", next.trailing_zeros())
    } else {
        format!("<= {max}")
    }
}

fn quoted_list(names: &[&str], separator: &str) -> String {
    names.iter().map(|n| json_string(n)).collect::<Vec<_>>().join(separator)
}

/// Whether `rule` fits a key of `kind` (checked for every key at compile time by `section!`).
pub const fn fits(kind: Kind, rule: Rule) -> bool {
    match (kind, rule) {
        (Kind::Float | Kind::Vector(_), Rule::Finite)
        | (Kind::Float | Kind::Vector(_), Rule::Positive)
        | (Kind::Float | Kind::Vector(_), Rule::NonNegative)
        | (Kind::Float | Kind::Vector(_), Rule::OpenUnit)
        | (Kind::Float | Kind::Vector(_), Rule::Fraction)
        | (Kind::Choice(_), Rule::Choice)
        | (Kind::Bool, Rule::Boolean)
        | (Kind::Vector(3), Rule::Pose) => true,
        (Kind::Int { max: type_max }, Rule::Integer { min, max }) => min <= max && max <= type_max,
        _ => false,
    }
}

/// One key's facts, as its section declares them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Facts {
    /// the key's name in its section (`beta`)
    pub name: &'static str,
    pub kind: Kind,
    pub rule: Rule,
    /// the unit (`m`, `rad/s`, `1/s`), empty where the doc says it (poses) or there is none
    pub unit: &'static str,
    /// what the key means, one line
    pub doc: &'static str,
}

/// A key of section struct `S`: its facts and how to reach its value.
pub struct Field<S> {
    pub facts: Facts,
    pub get: fn(&S) -> LeafRef<'_>,
    pub get_mut: fn(&mut S) -> LeafMut<'_>,
}

/// A section struct: `section!` implements it.
pub trait Section: Default + 'static {
    /// Every key of the section, in file order.
    const FIELDS: &'static [Field<Self>];
}

/// A value of a key, read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LeafRef<'a> {
    Float(f64),
    Vector(&'a [f64]),
    Int(u64),
    /// the index of the name in the kind's choices
    Choice(usize),
    Bool(bool),
}

/// A value of a key, to write.
pub enum LeafMut<'a> {
    Float(&'a mut f64),
    Vector(&'a mut [f64]),
    U32(&'a mut u32),
    U64(&'a mut u64),
    Choice(&'a mut dyn ChoiceSlot),
    Bool(&'a mut bool),
}

/// The types a key may have: `f64`, `[f64; N]`, `u32`, `u64`, `bool` and the `choice!` enums.
pub trait Leaf {
    const KIND: Kind;
    fn leaf(&self) -> LeafRef<'_>;
    fn leaf_mut(&mut self) -> LeafMut<'_>;
}

impl Leaf for f64 {
    const KIND: Kind = Kind::Float;
    fn leaf(&self) -> LeafRef<'_> {
        LeafRef::Float(*self)
    }
    fn leaf_mut(&mut self) -> LeafMut<'_> {
        LeafMut::Float(self)
    }
}

impl<const N: usize> Leaf for [f64; N] {
    const KIND: Kind = Kind::Vector(N);
    fn leaf(&self) -> LeafRef<'_> {
        LeafRef::Vector(self)
    }
    fn leaf_mut(&mut self) -> LeafMut<'_> {
        LeafMut::Vector(self)
    }
}

impl Leaf for u32 {
    const KIND: Kind = Kind::Int { max: u32::MAX as u64 };
    fn leaf(&self) -> LeafRef<'_> {
        LeafRef::Int(u64::from(*self))
    }
    fn leaf_mut(&mut self) -> LeafMut<'_> {
        LeafMut::U32(self)
    }
}

impl Leaf for bool {
    const KIND: Kind = Kind::Bool;
    fn leaf(&self) -> LeafRef<'_> {
        LeafRef::Bool(*self)
    }
    fn leaf_mut(&mut self) -> LeafMut<'_> {
        LeafMut::Bool(self)
    }
}

impl Leaf for u64 {
    const KIND: Kind = Kind::Int { max: u64::MAX };
    fn leaf(&self) -> LeafRef<'_> {
        LeafRef::Int(*self)
    }
    fn leaf_mut(&mut self) -> LeafMut<'_> {
        LeafMut::U64(self)
    }
}

/// A `choice!` enum, set by the index of its name.
pub trait ChoiceSlot {
    /// Sets the variant of index `i` in the choices (an index out of range changes nothing).
    fn set_index(&mut self, i: usize);
}

/// Declares a section struct of the scenario, one line a key:
/// `name: type = default, rule, "unit", "doc";`. Generates the struct (the doc becomes each
/// field's rustdoc), its `Default` and its [`Section::FIELDS`]; a rule that does not fit the
/// type is a compile error.
macro_rules! section {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $field:ident: $ty:ty = $default:expr, $rule:expr, $unit:literal, $doc:literal; )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize)]
        pub struct $name {
            $( #[doc = $doc] pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }

        impl $crate::schema::Section for $name {
            const FIELDS: &'static [$crate::schema::Field<Self>] = &[
                $( $crate::schema::Field {
                    facts: $crate::schema::Facts {
                        name: stringify!($field),
                        kind: <$ty as $crate::schema::Leaf>::KIND,
                        rule: const {
                            assert!(
                                $crate::schema::fits(<$ty as $crate::schema::Leaf>::KIND, $rule),
                                concat!("the rule of ", stringify!($name), ".", stringify!($field), " does not fit its type"),
                            );
                            $rule
                        },
                        unit: $unit,
                        doc: $doc,
                    },
                    get: |s| $crate::schema::Leaf::leaf(&s.$field),
                    get_mut: |s| $crate::schema::Leaf::leaf_mut(&mut s.$field),
                }, )*
            ];
        }
    };
}
pub(crate) use section;

/// Declares an enum of string choices: each variant with its file name, stated once (serde
/// and the schema both take it from here).
macro_rules! choice {
    (
        $(#[$meta:meta])*
        pub enum $name:ident { $( $(#[$vmeta:meta])* $variant:ident = $text:literal, )* }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
        pub enum $name {
            $( $(#[$vmeta])* #[serde(rename = $text)] $variant, )*
        }

        impl $name {
            /// The file's names of the variants, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($text),*];
            const ALL: &'static [$name] = &[$($name::$variant),*];

            /// The file's name of the variant.
            pub fn name(self) -> &'static str {
                Self::NAMES.get(self as usize).copied().unwrap_or_default()
            }
        }

        impl $crate::schema::Leaf for $name {
            const KIND: $crate::schema::Kind = $crate::schema::Kind::Choice($name::NAMES);
            fn leaf(&self) -> $crate::schema::LeafRef<'_> {
                $crate::schema::LeafRef::Choice(*self as usize)
            }
            fn leaf_mut(&mut self) -> $crate::schema::LeafMut<'_> {
                $crate::schema::LeafMut::Choice(self)
            }
        }

        impl $crate::schema::ChoiceSlot for $name {
            fn set_index(&mut self, i: usize) {
                if let Some(v) = Self::ALL.get(i) {
                    *self = *v;
                }
            }
        }
    };
}
pub(crate) use choice;

/// A section under its dotted path in the scenario (`disturbance.leader`).
pub struct SectionAt<S: 'static> {
    pub path: &'static str,
    /// what the section is, one line
    pub doc: &'static str,
    pub get: fn(&Scenario) -> &S,
    pub get_mut: fn(&mut Scenario) -> &mut S,
}

/// A section of any type (what [`crate::scenario::SECTIONS`] lists).
pub trait AnySection: Sync {
    fn path(&self) -> &'static str;
    fn doc(&self) -> &'static str;
    /// The facts of every key, in file order.
    fn facts(&self) -> Vec<Facts>;
    /// The value of key `i` (`None` past the last key).
    fn leaf<'a>(&self, s: &'a Scenario, i: usize) -> Option<LeafRef<'a>>;
    fn leaf_mut<'a>(&self, s: &'a mut Scenario, i: usize) -> Option<LeafMut<'a>>;
}

impl<S: Section> AnySection for SectionAt<S> {
    fn path(&self) -> &'static str {
        self.path
    }
    fn doc(&self) -> &'static str {
        self.doc
    }
    fn facts(&self) -> Vec<Facts> {
        S::FIELDS.iter().map(|f| f.facts).collect()
    }
    fn leaf<'a>(&self, s: &'a Scenario, i: usize) -> Option<LeafRef<'a>> {
        S::FIELDS.get(i).map(|f| (f.get)((self.get)(s)))
    }
    fn leaf_mut<'a>(&self, s: &'a mut Scenario, i: usize) -> Option<LeafMut<'a>> {
        S::FIELDS.get(i).map(|f| (f.get_mut)((self.get_mut)(s)))
    }
}

/// A rule across keys.
pub struct CrossRule {
    /// The section whose values it reads, checked right after that section's keys; `""`
    /// for the whole scenario, checked last (only by [`Level::Start`] checks).
    pub scope: &'static str,
    /// The keys a broken rule names, in its message's order.
    pub keys: &'static [&'static str],
    /// The rule in the docs' words.
    pub doc: &'static str,
    /// `Some(what is wrong)` where the scenario breaks it (its keys' own rules hold).
    pub broken: fn(&Scenario) -> Option<String>,
}

// ------------------------------------------------------------------------- the keys

/// One key of the scenario: a section and a key of it.
#[derive(Clone, Copy)]
pub struct Key {
    pub section: &'static dyn AnySection,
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
        section.facts().into_iter().enumerate().map(move |(index, facts)| Key { section, index, facts })
    })
}

fn section_named(path: &str) -> Option<&'static dyn AnySection> {
    SECTIONS.iter().copied().find(|s| s.path() == path)
}

/// Whether `path` holds sections rather than keys (`disturbance`).
fn is_container(path: &str) -> bool {
    SECTIONS.iter().any(|s| s.path().strip_prefix(path).is_some_and(|rest| rest.starts_with('.')))
}

fn is_section_path(path: &str) -> bool {
    section_named(path).is_some() || is_container(path)
}

/// The key at dotted `path` (no index).
pub fn key(path: &str) -> Option<Key> {
    let (section, name) = path.rsplit_once('.')?;
    let section = section_named(section)?;
    let facts = section.facts();
    let index = facts.iter().position(|f| f.name == name)?;
    Some(Key { section, index, facts: facts[index] })
}

/// Resolves a dotted key with an optional component index: `"follower.lambda[0]"` gives the
/// key `follower.lambda` and `Some(0)`, `"leader.pose"` the key and `None`.
///
/// # Errors
/// What is wrong with the key (the caller puts the key in front): it names no key, names a
/// section, gives a scalar an index, or an index out of range.
pub fn lookup(dotted: &str) -> Result<(Key, Option<usize>), String> {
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
pub fn split_index(dotted: &str) -> Result<(&str, Option<Option<usize>>), String> {
    match dotted.strip_suffix(']').and_then(|k| k.rsplit_once('[')) {
        Some((path, digits)) => {
            let (negative, body) = match digits.strip_prefix('-') {
                Some(body) => (true, body),
                None => (false, digits),
            };
            if body.is_empty() || !body.bytes().all(|b| b.is_ascii_digit()) {
                return Err(NO_FIELD.into());
            }
            Ok((path, Some(if negative { None } else { body.parse::<usize>().ok() })))
        }
        None => Ok((dotted, None)),
    }
}

/// The component index a key of `kind` takes: none for a whole value, one in range for a
/// vector's component.
///
/// # Errors
/// An index out of range, or one given for a scalar.
pub fn component(path: &str, index: Option<Option<usize>>, kind: Kind) -> Result<Option<usize>, String> {
    match (index, kind) {
        (None, _) => Ok(None),
        (Some(i), Kind::Vector(n)) => match i {
            Some(i) if i < n => Ok(Some(i)),
            _ => Err(format!("component index out of range (length {n})")),
        },
        (Some(_), _) => Err(format!("{path} is a scalar, it takes no component index")),
    }
}

// ------------------------------------------------------------------------ refusals

/// Why a scenario is refused: one line, `"{key}: {rule}"` (only `rule` where no key is to
/// blame, as for an unknown section).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// The dotted key, the keys of a rule across keys (`plant.stall_current,
    /// plant.free_current`), the table of an unknown key, or empty.
    pub key: String,
    pub rule: String,
}

impl Refusal {
    pub fn new(key: impl Into<String>, rule: impl Into<String>) -> Self {
        Refusal { key: key.into(), rule: rule.into() }
    }

    fn must_be(key: &str, facts: &Facts, got: &str) -> Self {
        Refusal::new(key, format!("must be {} (got {got})", facts.rule.text(facts.kind)))
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() { f.write_str(&self.rule) } else { write!(f, "{}: {}", self.key, self.rule) }
    }
}

impl std::error::Error for Refusal {}

impl From<Refusal> for crate::Error {
    fn from(r: Refusal) -> Self {
        if r.key.is_empty() {
            crate::Error::Parse(r.rule)
        } else {
            crate::Error::InvalidParameter { key: r.key, rule: r.rule }
        }
    }
}

// -------------------------------------------------------------------------- values

/// A loosely typed value: what a JSON text or a Python object holds, before the schema
/// gives it a type. Floats keep NaN and infinities (so that they can be refused by key).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Null,
    Bool(bool),
    Int(i128),
    /// An integer beyond `i128`: its decimal text and its nearest float, where there is one.
    BigInt {
        text: String,
        float: Option<f64>,
    },
    Float(f64),
    Str(String),
    List(Vec<Value>),
    /// Entries in the order given; keys are strings but for odd inputs.
    Table(Vec<(Value, Value)>),
    /// Anything else, as its text (the bindings pass Python's `repr`).
    Other(String),
}

impl Value {
    /// Parses JSON text (floats bit-exact: serde_json's `float_roundtrip`). Integers beyond
    /// the 64-bit range come as floats, as serde_json reads them.
    ///
    /// # Errors
    /// The text is not JSON: `scenario: invalid JSON: ...`.
    pub fn from_json(text: &str) -> Result<Value, Refusal> {
        serde_json::from_str(text).map_err(|e| Refusal::new("scenario", format!("invalid JSON: {e}")))
    }

    fn entry(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Table(entries) => {
                entries.iter().find(|(k, _)| matches!(k, Value::Str(s) if s == name)).map(|(_, v)| v)
            }
            _ => None,
        }
    }
}

impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(ValueVisitor)
    }
}

struct ValueVisitor;

impl<'de> Visitor<'de> for ValueVisitor {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::Int(i128::from(v)))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::Int(i128::from(v)))
    }
    fn visit_i128<E>(self, v: i128) -> Result<Value, E> {
        Ok(Value::Int(v))
    }
    fn visit_u128<E>(self, v: u128) -> Result<Value, E> {
        Ok(i128::try_from(v).map_or_else(|_| Value::BigInt { text: v.to_string(), float: Some(v as f64) }, Value::Int))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        Ok(Value::Float(v))
    }
    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::Str(v.to_owned()))
    }
    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::Str(v))
    }
    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        Value::deserialize(d)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(v) = seq.next_element()? {
            items.push(v);
        }
        Ok(Value::List(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut entries = Vec::new();
        while let Some((k, v)) = map.next_entry::<String, Value>()? {
            entries.push((Value::Str(k), v));
        }
        Ok(Value::Table(entries))
    }
}

/// How a [`Value`] of any key looks in a message: one line of at most 80 characters, numbers
/// as Python's `repr` writes them ([`fmt_float`]), strings in double quotes (JSON), `true`,
/// `false` and `null` as in TOML and JSON, lists `[1, 2.5]`, tables `{"l": 0.11}`.
pub fn show(value: &Value) -> String {
    let mut text = String::new();
    write_value(&mut text, value);
    let text = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if text.chars().count() <= 80 { text } else { text.chars().take(77).chain("...".chars()).collect() }
}

fn write_value(out: &mut String, value: &Value) {
    match value {
        Value::Null => out.push_str("null"),
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Value::Int(i) => out.push_str(&i.to_string()),
        Value::BigInt { text, .. } | Value::Other(text) => out.push_str(text),
        Value::Float(x) => out.push_str(&fmt_float(*x)),
        Value::Str(s) => out.push_str(&json_string(s)),
        Value::List(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                write_value(out, item);
            }
            out.push(']');
        }
        Value::Table(entries) => {
            out.push('{');
            for (i, (k, v)) in entries.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                write_value(out, k);
                out.push_str(": ");
                write_value(out, v);
            }
            out.push('}');
        }
    }
}

/// A string in double quotes with JSON's escapes (non-ASCII kept).
pub fn json_string(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| format!("{s:?}"))
}

/// A float as Python's `repr` writes it: the shortest digits that read back to the same
/// float, `1.0` rather than `1`, exponents below 1e-4 and from 1e16 on (`1e-05`, `1e+16`),
/// `inf`, `-inf`, `nan`.
pub fn fmt_float(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    if x == 0.0 {
        return if x.is_sign_negative() { "-0.0" } else { "0.0" }.into();
    }
    // Rust's `{:e}` gives the shortest round-trip digits too: only the layout differs.
    let exp_form = format!("{:e}", x.abs());
    let (mantissa, exponent) = exp_form.split_once('e').unwrap_or((&exp_form, "0"));
    let exponent: i32 = exponent.parse().unwrap_or(0);
    let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
    let sign = if x < 0.0 { "-" } else { "" };
    let point = exponent + 1; // digits before the decimal point
    let n = digits.len() as i32;
    let body = if !(-4 < point && point <= 16) {
        let (first, rest) = digits.split_at(1);
        let fraction = if rest.is_empty() { String::new() } else { format!(".{rest}") };
        format!("{first}{fraction}e{}{:02}", if exponent < 0 { '-' } else { '+' }, exponent.abs())
    } else if point <= 0 {
        format!("0.{}{digits}", "0".repeat((-point) as usize))
    } else if point >= n {
        format!("{digits}{}.0", "0".repeat((point - n) as usize))
    } else {
        let (whole, fraction) = digits.split_at(point as usize);
        format!("{whole}.{fraction}")
    };
    format!("{sign}{body}")
}

// ------------------------------------------------------------------------ the walker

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
        s.disturbance.robots = parse_robot_disturbances(&s.robots, &parts.disturbances, level)?;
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
/// `[[robots]]` array and the `[disturbance.NAME]` tables of robots.
struct Parts<'a> {
    tables: Vec<Option<&'a Value>>,
    robots: Option<&'a Value>,
    disturbances: Vec<(&'a str, &'a Value)>,
}

/// The first pass: the structure, or the first structural refusal in the order given.
fn structure(root: &Value) -> Result<Parts<'_>, Refusal> {
    let mut parts = Parts { tables: vec![None; SECTIONS.len()], robots: None, disturbances: Vec::new() };
    let entries = table_entries(root, "scenario")?;
    sections_of(entries, "", &mut parts)?;
    if parts.robots.is_none()
        && let Some((name, _)) = parts.disturbances.first()
    {
        return Err(Refusal::new("", format!("unknown section {}", json_string(&format!("disturbance.{name}")))));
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
        } else if is_container(&path) {
            sections_of(table_entries(table, &path)?, &path, parts)?;
        } else if path == "robots" {
            parts.robots = Some(table);
        } else if prefix == "disturbance" {
            // a robot's, if a robot has the name (known once [[robots]] is read)
            table_entries(table, &path)?;
            parts.disturbances.push((name, table));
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
    formation::check_tree(&robots)?;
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
    if !formation::is_robot_name(&name) {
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
                let facts = formation::own_facts(key).ok_or_else(|| Refusal::new(&at, "unknown key"))?;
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
                if let Some(slot) = robot.controller.slot(key) {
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
    let follower_key = Overrides::<crate::scenario::FollowerSpec>::facts(key).is_some();
    if root && follower_key {
        Refusal::new(format!("{at}.{key}"), "a follower's key: the root (no leader) has none")
    } else {
        Refusal::new(at, format!("unknown key {}", json_string(key)))
    }
}

/// `[disturbance.NAME]` of each robot named so, over the default of its role.
fn parse_robot_disturbances(
    robots: &[RobotSpec],
    tables: &[(&str, &Value)],
    level: Level,
) -> Result<Vec<(String, Overrides<DisturbanceSpec>)>, Refusal> {
    let mut out: Vec<(String, Overrides<DisturbanceSpec>)> = Vec::with_capacity(tables.len());
    for (name, table) in tables {
        let path = format!("disturbance.{name}");
        if !robots.iter().any(|r| r.name == *name) {
            return Err(Refusal::new("", format!("unknown section {} (no robot has that name)", json_string(&path))));
        }
        let mut o = Overrides::<DisturbanceSpec>::default();
        let Value::Table(entries) = table else { continue };
        for (k, (key, item)) in entries.iter().enumerate() {
            let known = matches!(key, Value::Str(n) if Overrides::<DisturbanceSpec>::facts(n).is_some());
            if !known {
                return Err(Refusal::new(path, format!("unknown key {}", show(key))));
            }
            if entries[..k].iter().any(|(other, _)| other == key) {
                return Err(Refusal::new(path, format!("duplicate key {}", show(key))));
            }
            let Value::Str(key) = key else { continue };
            if let (Some(facts), Some(slot)) = (Overrides::<DisturbanceSpec>::facts(key), o.slot(key)) {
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

/// Every key of a section's table is one of its keys, given once.
fn check_keys(section: &dyn AnySection, table: &Value, label: &str) -> Result<(), Refusal> {
    let facts = section.facts();
    let entries = table_entries(table, label)?;
    for (i, (name, _)) in entries.iter().enumerate() {
        let known = matches!(name, Value::Str(n) if facts.iter().any(|f| f.name == n));
        if !known {
            return Err(Refusal::new(label, format!("unknown key {}", show(name))));
        }
        if entries[..i].iter().any(|(k, _)| k == name) {
            return Err(Refusal::new(label, format!("duplicate key {}", show(name))));
        }
    }
    Ok(())
}

/// Sets every key the table gives, in file order (the table's keys are known).
fn fill(s: &mut Scenario, section: &dyn AnySection, table: &Value, label: &str, level: Level) -> Result<(), Refusal> {
    for (i, facts) in section.facts().iter().enumerate() {
        let (Some(value), Some(slot)) = (table.entry(facts.name), section.leaf_mut(s, i)) else { continue };
        let key = format!("{label}.{}", facts.name);
        set_leaf(slot, facts, &key, value, level >= Level::Values)?;
    }
    Ok(())
}

fn set_leaf(slot: LeafMut<'_>, facts: &Facts, key: &str, value: &Value, rules: bool) -> Result<(), Refusal> {
    match slot {
        LeafMut::Float(x) => *x = float(facts, key, value, rules)?,
        LeafMut::Vector(xs) => {
            let Value::List(items) = value else {
                let n = xs.len();
                return Err(Refusal::new(key, format!("must be a list of {n} numbers (got {})", show(value))));
            };
            if items.len() != xs.len() {
                return Err(Refusal::new(key, format!("must have {} components (got {})", xs.len(), items.len())));
            }
            for (i, (x, item)) in xs.iter_mut().zip(items).enumerate() {
                *x = float(facts, &format!("{key}[{i}]"), item, rules)?;
                if rules {
                    check_heading(key, facts.rule, i, *x)?;
                }
            }
        }
        LeafMut::U32(n) => {
            *n = u32::try_from(integer(facts, key, value, rules)?).map_err(|_| bad(facts, key, value))?
        }
        LeafMut::U64(n) => *n = integer(facts, key, value, rules)?,
        LeafMut::Choice(slot) => match (facts.kind, value) {
            (Kind::Choice(names), Value::Str(name)) if names.contains(&name.as_str()) => {
                slot.set_index(names.iter().position(|n| n == name).unwrap_or_default());
            }
            _ => return Err(bad(facts, key, value)),
        },
        LeafMut::Bool(b) => match value {
            Value::Bool(v) => *b = *v,
            _ => return Err(bad(facts, key, value)),
        },
    }
    Ok(())
}

fn bad(facts: &Facts, key: &str, value: &Value) -> Refusal {
    Refusal::must_be(key, facts, &show(value))
}

/// A number for a float key: an int or a float (not a bool), checked by the rule if `rules`.
fn float(facts: &Facts, key: &str, value: &Value, rules: bool) -> Result<f64, Refusal> {
    let x = match value {
        Value::Int(i) => *i as f64,
        Value::BigInt { float: Some(x), .. } | Value::Float(x) => *x,
        other => return Err(Refusal::new(key, format!("must be a finite number (got {})", show(other)))),
    };
    if rules {
        check_float(key, facts.rule, x)?;
    }
    Ok(x)
}

/// An integer in its type's range (floats and bools refused), and in the rule's if `rules`.
fn integer(facts: &Facts, key: &str, value: &Value, rules: bool) -> Result<u64, Refusal> {
    let Value::Int(i) = value else { return Err(bad(facts, key, value)) };
    let n = u64::try_from(*i).map_err(|_| bad(facts, key, value))?;
    let type_max = match facts.kind {
        Kind::Int { max } => max,
        _ => u64::MAX,
    };
    if n > type_max {
        return Err(bad(facts, key, value));
    }
    if rules {
        check_int(key, facts, n)?;
    }
    Ok(n)
}

fn check_float(key: &str, rule: Rule, x: f64) -> Result<(), Refusal> {
    if !x.is_finite() {
        return Err(Refusal::new(key, format!("must be a finite number (got {})", fmt_float(x))));
    }
    if !rule.holds(x) {
        return Err(Refusal::new(key, format!("must be {} (got {})", rule.text(Kind::Float), fmt_float(x))));
    }
    Ok(())
}

/// A pose's heading (component 2 of a [`Rule::Pose`] vector) within [`MAX_HEADING`].
fn check_heading(key: &str, rule: Rule, component: usize, x: f64) -> Result<(), Refusal> {
    if rule == Rule::Pose && component == 2 && x.abs() > MAX_HEADING {
        return Err(Refusal::new(
            format!("{key}[2]"),
            format!(
                "must be a heading with |theta| <= {} rad (headings are not wrapped) (got {})",
                python_g(MAX_HEADING),
                fmt_float(x)
            ),
        ));
    }
    Ok(())
}

/// 1e6 as Python's `{:g}` writes it (`1e+06`), as the messages always said.
fn python_g(x: f64) -> String {
    let text = format!("{x:e}");
    match text.split_once('e') {
        Some((mantissa, exponent)) => {
            let e: i32 = exponent.parse().unwrap_or(0);
            format!("{mantissa}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
        }
        None => text,
    }
}

fn check_int(key: &str, facts: &Facts, n: u64) -> Result<(), Refusal> {
    match facts.rule {
        Rule::Integer { min, max } if !(min..=max).contains(&n) => Err(Refusal::must_be(key, facts, &n.to_string())),
        _ => Ok(()),
    }
}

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
        formation::check_values(&s.robots)?;
        formation::check_tree(&s.robots)?;
        for (name, o) in &s.disturbance.robots {
            for (facts, value) in o.given() {
                check_leaf(&format!("disturbance.{name}.{}", facts.name), facts, value)?;
            }
        }
    }
    if level >= Level::Start {
        check_start(s)?;
    }
    Ok(())
}

/// Checks one value against its key's rule (each component of a vector); `key` names it.
///
/// # Errors
/// The [`Refusal`] naming `key` (`key[i]` for a component).
pub fn check_leaf(key: &str, facts: &Facts, value: LeafRef<'_>) -> Result<(), Refusal> {
    match value {
        LeafRef::Float(x) => check_float(key, facts.rule, x),
        LeafRef::Vector(xs) => xs.iter().enumerate().try_for_each(|(j, &x)| {
            check_float(&format!("{key}[{j}]"), facts.rule, x)?;
            check_heading(key, facts.rule, j, x)
        }),
        LeafRef::Int(n) => check_int(key, facts, n),
        LeafRef::Choice(_) | LeafRef::Bool(_) => Ok(()),
    }
}

/// Checks the rules on the whole scenario only (the front points at t = 0: of the two
/// robots, or of every leader-follower pair of `[[robots]]`).
///
/// # Errors
/// The first broken one's [`Refusal`].
pub fn check_start(s: &Scenario) -> Result<(), Refusal> {
    cross_rules(s, "")?;
    if s.robots.is_empty() { Ok(()) } else { formation::check_start(s) }
}

fn cross_rules(s: &Scenario, scope: &str) -> Result<(), Refusal> {
    for rule in RULES.iter().filter(|r| r.scope == scope) {
        if let Some(what) = (rule.broken)(s) {
            return Err(Refusal::new(rule.keys.join(", "), what));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- rules across keys

/// N = round(t_final / ts) + 1, halves away from zero (saturating: a ratio beyond `u64` gives
/// `u64::MAX`).
pub fn n_samples(ts: f64, t_final: f64) -> u64 {
    ((t_final / ts).round() as u64).saturating_add(1)
}

/// The sample-count rule of `sim`: round(t_final / ts) + 1 <= [`MAX_RUN_SAMPLES`].
pub(crate) fn too_many_samples(ts: f64, t_final: f64) -> Option<String> {
    let rounded = (t_final / ts).round();
    if rounded.is_finite() && rounded + 1.0 <= MAX_RUN_SAMPLES as f64 {
        return None;
    }
    let samples = if !rounded.is_finite() {
        fmt_float(rounded)
    } else if rounded < u64::MAX as f64 {
        (rounded as u64 as u128 + 1).to_string()
    } else {
        // an even integer from 2^64 on: its exact digits end in an even digit, so + 1 is
        // that digit + 1
        let mut digits = format!("{rounded:.0}").into_bytes();
        if let Some(last) = digits.last_mut() {
            *last += 1;
        }
        String::from_utf8(digits).unwrap_or_default()
    };
    Some(format!("the run would have {samples} samples (round(t_final / ts) + 1), more than {MAX_RUN_SAMPLES}"))
}

/// The distance between the robots' front points at t = 0, computed as the simulator
/// computes it (eqs. 3 and 7), so that a start this rule accepts is one the loop can run.
pub(crate) fn initial_distance(s: &Scenario) -> f64 {
    use crate::model::kinematics::{Heading, Pose, front_point};
    let front = |p: [f64; 3]| front_point(Pose::from_array(p), s.robot.l, Heading::of(p[2]));
    let (a, b) = (front(s.leader.pose), front(s.follower.pose));
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_print_as_python_repr() {
        for (x, text) in [
            (-1.0, "-1.0"),
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (0.11, "0.11"),
            (1e-7, "1e-07"),
            (1e-4, "0.0001"),
            (1e-5, "1e-05"),
            (0.000675, "0.000675"),
            (1e16, "1e+16"),
            (1234567890123456.0, "1234567890123456.0"),
            (1.5e16, "1.5e+16"),
            (1e22, "1e+22"),
            (std::f64::consts::FRAC_PI_2, "1.5707963267948966"),
            (5e-324, "5e-324"),
            (f64::MAX, "1.7976931348623157e+308"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
            (f64::NAN, "nan"),
            (123.456, "123.456"),
            (100.0, "100.0"),
            (0.1 + 0.2, "0.30000000000000004"),
        ] {
            assert_eq!(fmt_float(x), text);
        }
    }

    #[test]
    fn values_show_on_one_bounded_line() {
        let list = Value::List(vec![Value::Int(1), Value::Float(2.5), Value::Str("a\nb".into()), Value::Bool(true)]);
        assert_eq!(show(&list), r#"[1, 2.5, "a\nb", true]"#);
        let table = Value::Table(vec![(Value::Str("l".into()), Value::Float(0.11))]);
        assert_eq!(show(&table), r#"{"l": 0.11}"#);
        assert_eq!(show(&Value::Other("Robot(\n  l=1)".into())), "Robot( l=1)");
        let long = show(&Value::Str("x".repeat(200)));
        assert_eq!(long.chars().count(), 80);
        assert!(long.ends_with("..."));
        assert_eq!(show(&Value::Str("é".into())), "\"é\"");
    }

    #[test]
    fn rule_texts() {
        let int = Kind::Int { max: u32::MAX.into() };
        assert_eq!(Rule::Integer { min: 1, max: 1000 }.text(int), "an integer >= 1 and <= 1000");
        assert_eq!(Rule::Integer { min: 1, max: u32::MAX.into() }.text(int), "an integer >= 1 and < 2**32");
        assert_eq!(Rule::Integer { min: 0, max: u64::MAX }.text(int), "an integer >= 0 and < 2**64");
        assert_eq!(Rule::Choice.text(Kind::Choice(&["a", "b"])), r#"one of "a", "b""#);
        assert_eq!(Rule::Choice.doc(Kind::Choice(&["a", "b"])), r#""a" | "b""#);
        assert!(!fits(Kind::Float, Rule::Choice));
        assert!(!fits(Kind::Int { max: 10 }, Rule::Integer { min: 0, max: 11 }));
        assert!(fits(Kind::Vector(2), Rule::Positive));
    }

    #[test]
    fn samples_beyond_u64_are_exact() {
        let text = too_many_samples(1.0, 1e20).unwrap();
        assert!(text.contains(" 100000000000000000001 samples"), "{text}");
        assert!(too_many_samples(1.0, f64::MAX).unwrap().contains("179769313486231570"));
        assert!(too_many_samples(5e-324, 1.0).unwrap().contains("inf samples"));
        assert!(too_many_samples(1.0, (MAX_RUN_SAMPLES - 1) as f64).is_none());
        assert_eq!(
            too_many_samples(1.0, MAX_RUN_SAMPLES as f64).unwrap(),
            format!("the run would have 1000000001 samples (round(t_final / ts) + 1), more than {MAX_RUN_SAMPLES}")
        );
    }

    /// Flattens an ordered table into (dotted key, value) pairs in order.
    fn flatten(prefix: &str, value: &Value, out: &mut Vec<(String, Value)>) {
        match value {
            Value::Table(entries) => {
                for (k, v) in entries {
                    let Value::Str(k) = k else { panic!("{k:?}") };
                    let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    flatten(&path, v, out);
                }
            }
            _ => out.push((prefix.to_owned(), value.clone())),
        }
    }

    fn default_table() -> Value {
        Value::from_json(&serde_json::to_string(&Scenario::default()).unwrap()).unwrap()
    }

    fn leaf_value(leaf: LeafRef<'_>, kind: Kind) -> Value {
        match (leaf, kind) {
            (LeafRef::Float(x), _) => Value::Float(x),
            (LeafRef::Vector(xs), _) => Value::List(xs.iter().map(|&x| Value::Float(x)).collect()),
            (LeafRef::Int(n), _) => Value::Int(i128::from(n)),
            (LeafRef::Choice(i), Kind::Choice(names)) => Value::Str(names[i].to_owned()),
            (LeafRef::Choice(_), _) => panic!("a choice of a kind without names"),
            (LeafRef::Bool(b), _) => Value::Bool(b),
        }
    }

    #[test]
    fn the_table_is_the_structs() {
        // serde's view of the structs (their fields, order, defaults) is the table's
        let mut serialized = Vec::new();
        flatten("", &default_table(), &mut serialized);
        let s = Scenario::default();
        let table: Vec<(String, Value)> =
            keys().map(|k| (k.path(), leaf_value(k.get(&s).unwrap(), k.facts.kind))).collect();
        assert_eq!(serialized, table);
        let mut paths: Vec<String> = keys().map(|k| k.path()).collect();
        paths.dedup();
        assert_eq!(paths.len(), keys().count(), "keys are unique");
        for k in keys() {
            assert!(fits(k.facts.kind, k.facts.rule), "{}", k.path());
            assert!(!k.facts.doc.is_empty() && !k.facts.doc.contains('\n'), "{}", k.path());
            assert_eq!(key(&k.path()).map(|found| found.facts), Some(k.facts));
        }
    }

    #[test]
    fn every_default_parses_as_itself_and_keeps_every_rule() {
        assert_eq!(check(&Scenario::default(), Level::Start), Ok(()));
        assert_eq!(parse(&default_table(), Level::Start), Ok(Scenario::default()));
        assert_eq!(parse(&Value::Table(vec![]), Level::Start), Ok(Scenario::default()));
        // each key alone, given its default value
        let s = Scenario::default();
        for k in keys() {
            let value = leaf_value(k.get(&s).unwrap(), k.facts.kind);
            let table = Value::Table(vec![(Value::Str(k.facts.name.into()), value)]);
            assert_eq!(
                parse_section(k.section.path(), &table, k.section.path()),
                Ok(Scenario::default()),
                "{}",
                k.path()
            );
        }
    }

    #[test]
    fn the_rules_across_keys_name_keys_of_the_table() {
        for rule in RULES {
            assert!(rule.scope.is_empty() || section_named(rule.scope).is_some(), "{}", rule.scope);
            for k in rule.keys {
                assert!(key(k).is_some(), "{k}");
                assert!(rule.scope.is_empty() || k.starts_with(&format!("{}.", rule.scope)), "{k}");
            }
            assert!((rule.broken)(&Scenario::default()).is_none(), "{}", rule.doc);
        }
    }

    /// Every number of the scenario, one dotted key a scalar or a component.
    fn numeric_keys() -> Vec<(Key, String)> {
        let mut out = Vec::new();
        for k in keys() {
            match k.facts.kind {
                Kind::Vector(n) => out.extend((0..n).map(|i| (k, format!("{}[{i}]", k.path())))),
                Kind::Float | Kind::Int { .. } => out.push((k, k.path())),
                Kind::Choice(_) | Kind::Bool => {}
            }
        }
        out
    }

    #[test]
    fn set_reaches_every_number_and_only_it() {
        let base = Scenario::default();
        let leaves = |s: &Scenario| keys().map(|k| leaf_value(k.get(s).unwrap(), k.facts.kind)).collect::<Vec<_>>();
        for (k, dotted) in numeric_keys() {
            let mut s = base.clone();
            s.set(&dotted, 7.0).unwrap();
            let (before, after) = (leaves(&base), leaves(&s));
            let changed: Vec<usize> = (0..before.len()).filter(|&i| before[i] != after[i]).collect();
            let position = keys().position(|other| other.path() == k.path()).unwrap();
            assert_eq!(changed, [position], "{dotted}");
            match k.get(&s).unwrap() {
                LeafRef::Float(x) => assert_eq!(x, 7.0),
                LeafRef::Vector(xs) => assert!(xs.contains(&7.0)),
                LeafRef::Int(n) => assert_eq!(n, 7),
                LeafRef::Choice(_) | LeafRef::Bool(_) => unreachable!(),
            }
        }
        // the choices cannot be set from numbers; the message lists them
        let err = Scenario::default().set("plant.kind", 1.0).unwrap_err();
        assert_eq!(err.to_string(), r#"plant.kind: takes one of "kinematic", "wheels", not a number"#);
    }

    /// The line a bad `value` at dotted key `dotted` gets from the walker.
    fn walker_line(dotted: &str, value: Value) -> String {
        let (k, index) = lookup(dotted).unwrap();
        let value = match (index, k.get(&Scenario::default()).unwrap()) {
            (Some(i), LeafRef::Vector(xs)) => {
                let mut items: Vec<Value> = xs.iter().map(|&x| Value::Float(x)).collect();
                items[i] = value;
                Value::List(items)
            }
            _ => value,
        };
        let section = Value::Table(vec![(Value::Str(k.facts.name.into()), value)]);
        let mut root = section;
        let mut path = k.section.path();
        while let Some((parent, name)) = path.rsplit_once('.') {
            root = Value::Table(vec![(Value::Str(name.into()), root)]);
            path = parent;
        }
        root = Value::Table(vec![(Value::Str(path.into()), root)]);
        parse(&root, Level::Start).unwrap_err().to_string()
    }

    #[test]
    fn the_walker_and_set_with_validate_refuse_alike() {
        for (k, dotted) in numeric_keys() {
            let bad: Vec<f64> = match k.facts.rule {
                Rule::Finite => vec![f64::NAN, f64::INFINITY],
                Rule::Pose if dotted.ends_with("[2]") => vec![f64::NAN, 1e300, -1.5e6],
                Rule::Pose => vec![f64::NAN, f64::INFINITY],
                Rule::Positive => vec![0.0, -1.0, -1e-300, f64::NEG_INFINITY],
                Rule::NonNegative => vec![-0.01, -1.0, f64::NAN],
                Rule::OpenUnit | Rule::Fraction => vec![0.0, 1.5, -2.0],
                Rule::Integer { min, max } => {
                    let mut bad = vec![2.5, -1.0, 1e300];
                    if min > 0 {
                        bad.push((min - 1) as f64);
                    }
                    if max < u64::from(u32::MAX) {
                        bad.push((max + 1) as f64);
                    }
                    bad
                }
                Rule::Choice | Rule::Boolean => vec![],
            };
            for x in bad {
                let mut s = Scenario::default();
                let from_set = match s.set(&dotted, x) {
                    Ok(()) => s.validate().unwrap_err().to_string(),
                    Err(e) => e.to_string(),
                };
                if dotted == "sim.seed" {
                    // a float seed is refused by set in its own words (sweeps carry floats)
                    assert!(from_set.starts_with("sim.seed: must be an integer >= 0"), "{from_set}");
                    continue;
                }
                // an integer key's integral values come as integers from files
                let value = if x.fract() == 0.0 && matches!(k.facts.kind, Kind::Int { .. }) && x.abs() < 1e30 {
                    Value::Int(x as i128)
                } else {
                    Value::Float(x)
                };
                assert_eq!(walker_line(&dotted, value), from_set, "{dotted} = {x}");
                assert!(from_set.starts_with(&format!("{dotted}: must be ")), "{from_set}");
            }
        }
    }

    fn json_line(text: &str) -> String {
        parse_json(text, Level::Start).unwrap_err().to_string()
    }

    #[test]
    fn refusals_read_as_the_python_package_always_wrote_them() {
        for (text, line) in [
            (r#"{"simm": {}}"#, r#"unknown section "simm""#),
            (r#"{"disturbance": {"middle": {}}}"#, r#"unknown section "disturbance.middle""#),
            (r#"{"follower": {"lamda": [1, 1]}}"#, r#"follower: unknown key "lamda""#),
            (r#"{"robot": 3}"#, "robot: must be a table (got 3)"),
            ("[1, 2]", "scenario: must be a table (got [1, 2])"),
            (r#"{"robot": {"l": "0.11"}}"#, r#"robot.l: must be a finite number (got "0.11")"#),
            (r#"{"formation": {"d_star": true}}"#, "formation.d_star: must be a finite number (got true)"),
            (r#"{"sim": {"substeps": 2.0}}"#, "sim.substeps: must be an integer >= 1 and <= 1000 (got 2.0)"),
            (r#"{"sim": {"seed": -1}}"#, "sim.seed: must be an integer >= 0 and < 2**64 (got -1)"),
            (
                r#"{"plant": {"encoder_cpr": 4294967296}}"#,
                "plant.encoder_cpr: must be an integer >= 1 and < 2**32 (got 4294967296)",
            ),
            (r#"{"leader": {"pose": [1, 2]}}"#, "leader.pose: must have 3 components (got 2)"),
            (
                r#"{"follower": {"pose": [0, 0, -2e6]}}"#,
                "follower.pose[2]: must be a heading with |theta| <= 1e+06 rad (headings are not wrapped) (got -2000000.0)",
            ),
            (r#"{"leader": {"beta": 4.0}}"#, "leader.beta: must be a list of 2 numbers (got 4.0)"),
            (r#"{"follower": {"beta": [2, -1]}}"#, "follower.beta[1]: must be > 0 (got -1.0)"),
            (r#"{"robot": {"l": -1e-7}}"#, "robot.l: must be > 0 (got -1e-07)"),
            (
                r#"{"reference": {"kind": "square"}}"#,
                r#"reference.kind: must be one of "circle", "figure-eight" (got "square")"#,
            ),
            (r#"{"metrics": {"tail_fraction": 1.5}}"#, "metrics.tail_fraction: must be > 0 and <= 1 (got 1.5)"),
            (
                r#"{"follower": {"singular_threshold": 1}}"#,
                "follower.singular_threshold: must be > 0 and < 1 (got 1.0)",
            ),
            (r#"{"robot": {"l": 0.1, "l": 0.2}}"#, r#"robot: duplicate key "l""#),
            (
                r#"{"plant": {"stall_current": 0.1, "free_current": 0.2}}"#,
                "plant.stall_current, plant.free_current: stall_current must be > free_current (got 0.1 <= 0.2)",
            ),
            (
                r#"{"sim": {"ts": 1e-3, "t_final": 1e7}}"#,
                "sim.t_final, sim.ts: the run would have 10000000001 samples (round(t_final / ts) + 1), more than 1000000000",
            ),
            (
                r#"{"follower": {"pose": [0.5, -0.2, 1.5707963267948966]}}"#,
                "leader.pose, follower.pose: the front points coincide (d = 0.0, must be >= 1e-09): the relative state (d, alpha) is undefined",
            ),
            (
                r#"{"robot": {"l": 1e308}, "leader": {"pose": [1e308, 0, 0]}}"#,
                "leader.pose, follower.pose, robot.l: the front points (x + l cos theta, y + l sin theta) overflow",
            ),
            ("not json", "scenario: invalid JSON: expected ident at line 1 column 2"),
        ] {
            assert_eq!(json_line(text), line, "{text}");
        }
        // structure first (in the order given), then values in file order
        assert_eq!(json_line(r#"{"sim": {"ts": -1}, "simm": {}}"#), r#"unknown section "simm""#);
        assert_eq!(json_line(r#"{"sim": {"ts": -1}, "robot": {"l": -1}}"#), "robot.l: must be > 0 (got -1.0)");
        // the plant's rules come with the plant, the front points last
        let text = r#"{"measurement": {"heading_noise": -1}, "plant": {"stall_current": 0.1}}"#;
        assert!(json_line(text).starts_with("plant.stall_current, plant.free_current:"));
        // JSON has no integers beyond 64 bits: serde_json reads them as floats
        assert_eq!(
            json_line(r#"{"sim": {"seed": 18446744073709551616}}"#),
            "sim.seed: must be an integer >= 0 and < 2**64 (got 1.8446744073709552e+19)"
        );
    }

    #[test]
    fn a_section_checked_alone_names_its_keys_under_the_label() {
        let table = Value::Table(vec![(Value::Str("hold".into()), Value::Int(0))]);
        let err = parse_section("disturbance.leader", &table, "disturbance").unwrap_err();
        assert_eq!(err.to_string(), "disturbance.hold: must be > 0 (got 0.0)");
        let plant = Value::Table(vec![(Value::Str("stall_current".into()), Value::Float(0.1))]);
        assert!(parse_section("plant", &plant, "plant").unwrap_err().to_string().contains("stall_current must be >"));
        assert!(parse_section("nosuch", &plant, "x").is_err());
    }

    #[test]
    fn dotted_keys() {
        let ok = |k: &str| lookup(k).map(|(key, i)| (key.path(), i));
        assert_eq!(ok("follower.lambda[1]"), Ok(("follower.lambda".into(), Some(1))));
        assert_eq!(ok("leader.pose"), Ok(("leader.pose".into(), None)));
        assert_eq!(ok("disturbance.follower.hold"), Ok(("disturbance.follower.hold".into(), None)));
        for (k, rule) in [
            ("follower.lamda[0]", "names no scenario field"),
            ("sim.ts.x", "names no scenario field"),
            ("", "names no scenario field"),
            ("follower.lambda[x]", "names no scenario field"),
            ("follower.lambda[+1]", "names no scenario field"),
            ("robot", "names a section, not a scenario field"),
            ("disturbance", "names a section, not a scenario field"),
            ("disturbance.leader", "names a section, not a scenario field"),
            ("robot[0]", "names a section, not a scenario field"),
            ("follower.pose[3]", "component index out of range (length 3)"),
            ("leader.beta[-1]", "component index out of range (length 2)"),
            ("leader.beta[99999999999999999999999]", "component index out of range (length 2)"),
            ("sim.ts[0]", "sim.ts is a scalar, it takes no component index"),
        ] {
            assert_eq!(ok(k).unwrap_err(), rule, "{k}");
        }
    }
}
