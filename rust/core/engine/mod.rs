//! The closed loop and what observes it: [`simulator`] (one generic sample loop), [`setup`]
//! (the loop and its controllers built from scenarios), [`metrics`] and [`record`] (its
//! observers), [`batch`] (many runs on all cores, four or eight per lock-step group),
//! [`dispatch`] (the instruction-set path and the build identifier), [`probe`] (one
//! controller step in lanes and alone, for the property tests) and [`spectrum`] (the
//! chattering metric's transform).

pub mod batch;
pub mod dispatch;
pub mod metrics;
pub mod probe;
pub mod record;
pub mod setup;
pub mod simulator;
pub mod spectrum;
