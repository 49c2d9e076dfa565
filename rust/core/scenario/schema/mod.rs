//! The schema's machinery, generic over the table it describes: what a key holds
//! ([`Kind`]), the rule its value follows ([`Rule`]), its [`Facts`], the section structs
//! (the `section!` and `choice!` macros declare them, one line a key), sections under
//! dotted paths ([`SectionAt`]) and rules across keys ([`CrossRule`]); the loosely typed
//! [`Value`] tree that files and Python objects arrive as; one key's value read from it and
//! checked ([`leaf`]); [`Refusal`], the one line a bad value gets; and [`Overrides`], the
//! keys a robot of `[[robots]]` gives over its role's section.
//!
//! Nothing here knows the scenario's sections: those are `crate::scenario::sections`.

pub mod leaf;
pub mod overrides;
pub mod refusal;
pub mod value;

pub use leaf::{check_leaf, set_leaf};
pub use overrides::Overrides;
pub use refusal::Refusal;
pub use value::{Value, fmt_float, json_string, python_g, show};

use crate::scenario::limits::MAX_HEADING;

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
    /// a string that a [`TextRule`] checks (a name, a topic)
    Text,
    /// a list of points `[x, y]` of any length the rule allows (`Vec<[f64; 2]>`)
    Points,
}

impl Kind {
    /// The kind's name in the exported schema: `float`, `vector`, `int`, `choice`, `bool`,
    /// `text` or `points`.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Float => "float",
            Kind::Vector(_) => "vector",
            Kind::Int { .. } => "int",
            Kind::Choice(_) => "choice",
            Kind::Bool => "bool",
            Kind::Text => "text",
            Kind::Points => "points",
        }
    }
}

/// The rule of a text key: what it must be, in a message and in the docs, and the check.
#[derive(Debug)]
pub struct TextRule {
    /// what the value "must be" in a message (`a ROS 2 name: ...`)
    pub must_be: &'static str,
    /// the rule in the docs' words
    pub doc: &'static str,
    /// whether a string keeps the rule (it is at most [`MAX_TEXT`] bytes long already)
    pub holds: fn(&str) -> bool,
}

/// Rules compare by what they say (a `const` rule has no one address to compare).
impl PartialEq for TextRule {
    fn eq(&self, other: &Self) -> bool {
        self.must_be == other.must_be && self.doc == other.doc
    }
}

impl Eq for TextRule {}

/// The longest text value, in bytes (what a file can make a key hold).
pub const MAX_TEXT: usize = 1024;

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
    /// finite, >= 0 and <= 1
    Probability,
    /// an integer in `min..=max`
    Integer { min: u64, max: u64 },
    /// one of the kind's names
    Choice,
    /// `true` or `false`
    Boolean,
    /// a pose (x, y, theta): finite, and the heading within [`MAX_HEADING`] (headings are
    /// integrated unwrapped: far out, a sample's turn falls below their rounding)
    Pose,
    /// a text that keeps a rule (and is at most [`MAX_TEXT`] bytes long)
    Text(&'static TextRule),
    /// `min..=max` points, every coordinate finite
    Points { min: usize, max: usize },
}

impl Rule {
    /// Whether a number passes a numeric rule (the integer and choice rules pass every one).
    pub fn holds(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Rule::Finite
                | Rule::Integer { .. }
                | Rule::Choice
                | Rule::Boolean
                | Rule::Pose
                | Rule::Text(_)
                | Rule::Points { .. } => true,
                Rule::Positive => x > 0.0,
                Rule::NonNegative => x >= 0.0,
                Rule::OpenUnit => x > 0.0 && x < 1.0,
                Rule::Fraction => x > 0.0 && x <= 1.0,
                Rule::Probability => (0.0..=1.0).contains(&x),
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
            Rule::Probability => ">= 0 and <= 1".into(),
            Rule::Integer { min, max } => format!("an integer >= {min} and {}", upper_bound(max)),
            Rule::Choice => match kind {
                Kind::Choice(names) => format!("one of {}", quoted_list(names, ", ")),
                _ => "one of its choices".into(),
            },
            Rule::Boolean => "true or false".into(),
            Rule::Text(rule) => rule.must_be.into(),
            Rule::Points { min, max } => format!("a list of {min} to {max} points [x, y], finite"),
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
            Rule::Text(rule) => rule.doc.into(),
            Rule::Points { min, max } => format!("{min} to {max} points [x, y], finite"),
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
        | (Kind::Float | Kind::Vector(_), Rule::Probability)
        | (Kind::Choice(_), Rule::Choice)
        | (Kind::Bool, Rule::Boolean)
        | (Kind::Vector(3), Rule::Pose)
        | (Kind::Text, Rule::Text(_)) => true,
        (Kind::Points, Rule::Points { min, max }) => min <= max,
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

/// How to reach key i's value in section struct `S` (its facts are `S::FACTS[i]`).
pub struct Field<S> {
    pub get: fn(&S) -> LeafRef<'_>,
    pub get_mut: fn(&mut S) -> LeafMut<'_>,
}

/// A section struct: `section!` implements it.
pub trait Section: Default + 'static {
    /// Every key of the section, in file order.
    const FACTS: &'static [Facts];
    /// How to reach each key's value, in the order of [`Section::FACTS`].
    const FIELDS: &'static [Field<Self>];

    /// The index and facts of key `name`, if the section has it.
    fn find(name: &str) -> Option<(usize, &'static Facts)> {
        Self::FACTS.iter().enumerate().find(|(_, f)| f.name == name)
    }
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
    Text(&'a str),
    Points(&'a [[f64; 2]]),
}

/// A value of a key, to write.
pub enum LeafMut<'a> {
    Float(&'a mut f64),
    Vector(&'a mut [f64]),
    U32(&'a mut u32),
    U64(&'a mut u64),
    Choice(&'a mut dyn ChoiceSlot),
    Bool(&'a mut bool),
    Text(&'a mut String),
    Points(&'a mut Vec<[f64; 2]>),
}

/// The types a key may have: `f64`, `[f64; N]`, `u32`, `u64`, `bool`, `String`,
/// `Vec<[f64; 2]>` and the `choice!` enums.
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

impl Leaf for String {
    const KIND: Kind = Kind::Text;
    fn leaf(&self) -> LeafRef<'_> {
        LeafRef::Text(self)
    }
    fn leaf_mut(&mut self) -> LeafMut<'_> {
        LeafMut::Text(self)
    }
}

impl Leaf for Vec<[f64; 2]> {
    const KIND: Kind = Kind::Points;
    fn leaf(&self) -> LeafRef<'_> {
        LeafRef::Points(self)
    }
    fn leaf_mut(&mut self) -> LeafMut<'_> {
        LeafMut::Points(self)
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
        #[derive(Debug, Clone, PartialEq)]
        pub struct $name {
            $( #[doc = $doc] pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }

        impl $crate::scenario::schema::Section for $name {
            const FACTS: &'static [$crate::scenario::schema::Facts] = &[
                $( $crate::scenario::schema::Facts {
                    name: stringify!($field),
                    kind: <$ty as $crate::scenario::schema::Leaf>::KIND,
                    rule: const {
                        assert!(
                            $crate::scenario::schema::fits(<$ty as $crate::scenario::schema::Leaf>::KIND, $rule),
                            concat!("the rule of ", stringify!($name), ".", stringify!($field), " does not fit its type"),
                        );
                        $rule
                    },
                    unit: $unit,
                    doc: $doc,
                }, )*
            ];
            const FIELDS: &'static [$crate::scenario::schema::Field<Self>] = &[
                $( $crate::scenario::schema::Field {
                    get: |s| $crate::scenario::schema::Leaf::leaf(&s.$field),
                    get_mut: |s| $crate::scenario::schema::Leaf::leaf_mut(&mut s.$field),
                }, )*
            ];
        }
    };
}
pub(crate) use section;

/// Declares an enum of string choices: each variant with its file name, stated once.
macro_rules! choice {
    (
        $(#[$meta:meta])*
        pub enum $name:ident { $( $(#[$vmeta:meta])* $variant:ident = $text:literal, )* }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $name {
            $( $(#[$vmeta])* $variant, )*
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

        impl $crate::scenario::schema::Leaf for $name {
            const KIND: $crate::scenario::schema::Kind = $crate::scenario::schema::Kind::Choice($name::NAMES);
            fn leaf(&self) -> $crate::scenario::schema::LeafRef<'_> {
                $crate::scenario::schema::LeafRef::Choice(*self as usize)
            }
            fn leaf_mut(&mut self) -> $crate::scenario::schema::LeafMut<'_> {
                $crate::scenario::schema::LeafMut::Choice(self)
            }
        }

        impl $crate::scenario::schema::ChoiceSlot for $name {
            fn set_index(&mut self, i: usize) {
                if let Some(v) = Self::ALL.get(i) {
                    *self = *v;
                }
            }
        }
    };
}
pub(crate) use choice;

/// A section of type `S` under its dotted path in a table of type `T` (the scenario: its
/// `disturbance.leader`, say).
pub struct SectionAt<T: 'static, S: 'static> {
    pub path: &'static str,
    /// what the section is, one line
    pub doc: &'static str,
    pub get: fn(&T) -> &S,
    pub get_mut: fn(&mut T) -> &mut S,
}

/// A section of any type in a table of type `T` (what the scenario's `SECTIONS` lists).
pub trait AnySection<T>: Sync {
    fn path(&self) -> &'static str;
    fn doc(&self) -> &'static str;
    /// The facts of every key, in file order.
    fn facts(&self) -> &'static [Facts];
    /// The value of key `i` (`None` past the last key).
    fn leaf<'a>(&self, s: &'a T, i: usize) -> Option<LeafRef<'a>>;
    fn leaf_mut<'a>(&self, s: &'a mut T, i: usize) -> Option<LeafMut<'a>>;
}

impl<T, S: Section> AnySection<T> for SectionAt<T, S> {
    fn path(&self) -> &'static str {
        self.path
    }
    fn doc(&self) -> &'static str {
        self.doc
    }
    fn facts(&self) -> &'static [Facts] {
        S::FACTS
    }
    fn leaf<'a>(&self, s: &'a T, i: usize) -> Option<LeafRef<'a>> {
        S::FIELDS.get(i).map(|f| (f.get)((self.get)(s)))
    }
    fn leaf_mut<'a>(&self, s: &'a mut T, i: usize) -> Option<LeafMut<'a>> {
        S::FIELDS.get(i).map(|f| (f.get_mut)((self.get_mut)(s)))
    }
}

/// A rule across keys of a table of type `T`.
pub struct CrossRule<T> {
    /// The section whose values it reads, checked right after that section's keys; `""`
    /// for the whole table, checked last (only by checks of the start).
    pub scope: &'static str,
    /// The keys a broken rule names, in its message's order.
    pub keys: &'static [&'static str],
    /// The rule in the docs' words.
    pub doc: &'static str,
    /// `Some(what is wrong)` where the table breaks it (its keys' own rules hold).
    pub broken: fn(&T) -> Option<String>,
}
