//! # lfsmc-core
//!
//! Leader-follower formation control of differential-drive robots with the second-order
//! sliding-mode laws of the paper, as plain Rust: no Python in here. `docs/model.md` states
//! the model (the paper's equations, corrected where they are misprinted) and maps each
//! equation to the item below that implements it.
//!
//! Every equation is written once, generic over the lane type of [`lane`]: `f64` is one run,
//! [`lane::F64x4`] and [`lane::F64x8`] four or eight runs in lock-step, by the same code and
//! to the same bits. The
//! arithmetic is correctly rounded IEEE-754 only, with the project's own polynomials for
//! sin/cos/atan2/ln ([`math`]), so results are the same bits on every x86-64 CPU and build
//! (docs/determinism.md).
//!
//! - [`lane`], [`math`]: the lane types and the elementary functions;
//! - [`model`]: kinematics and the front point (eqs. 1-5), the relative state and A, B
//!   (eqs. 7-13), the singularity policy, the controllers (eqs. 19-34) and their robust
//!   variants, the plants (RK4 unicycle, wheel-level drive), sensing, disturbances;
//! - [`engine`]: the closed loop in the sample order of docs/model.md, its record and
//!   metrics, the batch engine on all cores, the instruction-set dispatch;
//! - [`scenario`]: every parameter of a run, its schema, the one way in and out; [`formation`]:
//!   a run's robots with their keys resolved; [`error`]: the one error type.
//!
//! ```
//! use lfsmc_core::{Scenario, simulate};
//! let mut s = Scenario::default();          // the paper scenario
//! s.sim.t_final = 1.0;
//! let run = simulate(&s).unwrap();
//! assert_eq!(run.record.len, 201);
//! assert!(run.outcome.error.is_none());
//! ```

pub mod engine;
pub mod error;
pub mod formation;
pub mod lane;
pub mod math;
pub mod model;
pub mod random;
pub mod scenario;

pub use engine::batch::{Batch, RunSummary, run_metrics, run_metrics_until};
pub use engine::dispatch::{SimdPath, build_id};
pub use engine::metrics::{METRIC_NAMES, Metrics, MetricsAccumulator};
pub use engine::record::Record;
pub use engine::simulator::{Observer, Outcome, Sample, Simulation};
pub use error::{Error, Result};
pub use scenario::Scenario;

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
    simulate_until(scenario, &|| false)
}

/// [`simulate`], asking `cancel` every [`engine::simulator::CANCEL_INTERVAL`] samples
/// whether to stop; a run stopped so ends with [`Error::Interrupted`] in its outcome, its
/// record holding every sample before.
///
/// # Errors
/// As [`simulate`].
pub fn simulate_until(scenario: &Scenario, cancel: &dyn Fn() -> bool) -> Result<Run> {
    let mut sim = Simulation::<f64>::new(&[scenario])?;
    let n = sim.n_samples(0);
    let (robots, pair) = (sim.tree().len(), scenario.is_pair());
    if n > scenario::MAX_RECORD_SAMPLES || Record::values(n, robots, pair) > engine::record::MAX_RECORD_VALUES {
        let most = if pair {
            scenario::MAX_RECORD_SAMPLES
        } else {
            scenario::MAX_RECORD_SAMPLES.min(engine::record::MAX_RECORD_VALUES / Record::values(1, robots, pair))
        };
        return Err(Error::invalid(
            "sim.t_final",
            format!(
                "a full record of {n} samples would not fit in memory (at most {most}{}); sweeps compute metrics only",
                if pair { String::new() } else { format!(" for {robots} robots") }
            ),
        ));
    }
    let mut observer = (Record::new(sim.tree(), pair, n as usize), MetricsAccumulator::new(sim.tree(), &[scenario]));
    let outcome = engine::dispatch::run(&mut sim, &mut observer, cancel).remove(0);
    let metrics = observer.1.finish(0, outcome.error.is_none());
    Ok(Run { record: observer.0, metrics, outcome })
}
