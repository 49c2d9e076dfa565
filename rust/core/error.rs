//! The core's error type: every fallible operation returns [`Error`]; the bindings map each
//! variant to one Python exception class in one place (`rust/lfsmc-py/src/errors.rs`).

use thiserror::Error as ThisError;

/// Everything that can go wrong in the core. Messages are one line that names the key or
/// the quantity and the rule it breaks, because they reach users verbatim.
#[derive(Debug, Clone, PartialEq, ThisError)]
#[non_exhaustive]
pub enum Error {
    /// A scenario value breaks a rule; `key` is the dotted scenario key.
    #[error("{key}: {rule}")]
    InvalidParameter { key: String, rule: String },

    /// The two front points coincide (d below [`crate::model::relative_state::COINCIDENT_DISTANCE`]):
    /// the relative state (d, alpha) is undefined there.
    #[error("the front points coincide at t = {t} s (d = {d:e} m): the relative state is undefined")]
    CoincidentFrontPoints { t: f64, d: f64 },

    /// A state or input became NaN or infinite (for instance through a diverging run).
    #[error("{quantity} became non-finite at t = {t} s")]
    NonFinite { quantity: String, t: f64 },

    /// The caller asked the run to stop (Ctrl-C): the samples before `t` were observed.
    #[error("interrupted at t = {t} s")]
    Interrupted { t: f64 },

    /// The scenario text could not be parsed (the bindings pass JSON).
    #[error("scenario: {0}")]
    Parse(String),
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(key: impl Into<String>, rule: impl Into<String>) -> Self {
        Error::InvalidParameter { key: key.into(), rule: rule.into() }
    }
}

/// The core's result type.
pub type Result<T> = std::result::Result<T, Error>;
