//! The closed loop and what observes it: [`simulator`] (one generic sample loop),
//! [`metrics`] and [`record`] (its observers), [`batch`] (many runs on all cores, four per
//! lock-step group) and [`dispatch`] (the instruction-set path and the build identifier).

pub mod batch;
pub mod dispatch;
pub mod metrics;
pub mod probe;
pub mod record;
pub mod simulator;
pub mod spectrum;
