//! The scenario: every parameter of one closed-loop run, with the file format's key names
//! (docs/scenario.md), and the one way into and out of it.
//!
//! - [`sections`]: the facts, stated once: every section's keys (type, default, rule, unit,
//!   meaning) and the [`Scenario`] that holds them; [`rules`]: the rules across keys;
//!   [`limits`]: every limit;
//! - [`schema`]: the machinery the facts are declared with, the loosely typed [`Value`] tree
//!   files and Python objects arrive as, and the one-line [`Refusal`];
//! - [`parse`]: a [`Value`] to a [`Scenario`] (the one walker: every key, type and rule, first
//!   refusal in file order), and the checks of a typed scenario; [`write`]: a [`Scenario`] to
//!   a [`Value`] (the one writer; reading it back gives the same scenario);
//! - [`keys`]: dotted keys (`follower.lambda[0]`, `robots.f1.d_star`), read ([`Scenario::get`])
//!   and set ([`Scenario::with_value`] for any value, [`Scenario::set`] for a sweep's numbers);
//! - [`robots`]: the rules of `[[robots]]`.
//!
//! A scenario that passed [`Scenario::validate`] and [`Scenario::validate_start`] keeps every
//! rule, so nothing the engine is handed from anywhere can make it panic.

pub mod keys;
pub mod limits;
pub mod parse;
pub mod robots;
pub mod rules;
pub mod schema;
pub mod sections;
pub mod write;

#[cfg(test)]
mod tests;

pub use limits::{
    MAX_DELAY_ENTRIES, MAX_FLOAT_SEED, MAX_HEADING, MAX_RECORD_SAMPLES, MAX_ROBOTS, MAX_RUN_SAMPLES, MAX_SUBSTEPS,
};
pub use parse::Level;
pub use rules::{RULES, n_samples};
pub use schema::{Refusal, Value};
pub use sections::*;
