//! [`Refusal`]: why a value or a table is refused, as one line.

use std::fmt;

use super::Facts;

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

    pub(crate) fn must_be(key: &str, facts: &Facts, got: &str) -> Self {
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
