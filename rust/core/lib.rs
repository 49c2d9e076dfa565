//! # lfsmc-core
//!
//! Leader-follower formation control of two differential-drive robots with the
//! second-order sliding-mode laws of the paper (`shared/spec/paper.md`, checked and
//! corrected in `shared/spec/MODEL.md`), as plain Rust: no Python in here.
//!
//! One module per concept:
//! - [`kinematics`]: the unicycle and its front point (eqs. 1-5);
//! - [`relative_state`]: (d, alpha) and the matrices A, B of their kinematics (eqs. 7-13);
//! - [`singularity`]: the policy for B^-1 near cos alpha = -l/d;
//! - [`controllers`]: the leader's and the follower's sliding-mode controllers (eqs. 19-34);
//! - [`plant`], [`wheels`]: RK4 plants with inputs held between samples;
//! - [`sensing`], [`disturbance`], [`random`]: what the experiment adds around the loop;
//! - [`simulator`]: the closed loop of MODEL.md's sample order; [`record`], [`metrics`]
//!   observe it; [`batch`] runs many of them on all cores.
//!
//! ```
//! use lfsmc_core::{Scenario, simulate};
//! let mut s = Scenario::default();          // the paper scenario
//! s.sim.t_final = 1.0;
//! let run = simulate(&s).unwrap();
//! assert_eq!(run.record.len, 201);
//! assert!(run.outcome.error.is_none());
//! ```

pub mod batch;
pub mod controllers;
pub mod crossing;
pub mod disturbance;
pub mod error;
pub mod governor;
pub mod kinematics;
pub mod lockstep;
pub mod math;
pub mod metrics;
pub mod plant;
pub mod random;
pub mod record;
pub mod reference;
pub mod relative_state;
pub mod scenario;
pub mod schema;
pub mod sensing;
pub mod simulator;
pub mod singularity;
pub mod wheels;

pub use batch::{Batch, RunSummary, run_metrics};
pub use error::{Error, Result};
pub use metrics::{METRIC_NAMES, Metrics, MetricsAccumulator};
pub use record::Record;
pub use scenario::Scenario;
pub use simulator::{Observer, Outcome, Sample, Simulation};

/// A simulated run with its full record.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub record: Record,
    pub metrics: Metrics,
    pub outcome: Outcome,
}

/// Simulates a scenario, recording every sample.
///
/// # Errors
/// An invalid scenario, or one whose record would exceed
/// [`scenario::MAX_RECORD_SAMPLES`]. A run that stops early (coincident front points, a
/// non-finite value) is not an error: its [`Outcome`] says why, and the record holds every
/// sample before it.
pub fn simulate(scenario: &Scenario) -> Result<Run> {
    let mut sim = Simulation::new(scenario)?;
    let n = sim.n_samples();
    if n > scenario::MAX_RECORD_SAMPLES {
        return Err(Error::invalid(
            "sim.t_final",
            format!(
                "a full record of {n} samples would not fit in memory (at most {}); sweeps compute metrics only",
                scenario::MAX_RECORD_SAMPLES
            ),
        ));
    }
    let mut observer = (Record::with_capacity(n as usize), MetricsAccumulator::for_scenario(scenario));
    let outcome = sim.run(&mut observer);
    let metrics = observer.1.finish(outcome.error.is_none());
    Ok(Run { record: observer.0, metrics, outcome })
}
