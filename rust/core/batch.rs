//! The batch engine: many runs of one base scenario, each with its own values of a few
//! dotted keys and its own seed, on all cores (rayon), returning per-run metrics only, so
//! memory stays flat whatever the number of runs and their duration.
//!
//! Determinism: run i depends only on (base, values of row i, seeds[i]); threads only
//! decide *when* it runs, never what it computes, and results are written to slot i.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::scenario::{MAX_RUN_SAMPLES, Scenario};
use crate::simulator::Simulation;

/// The result of one run of a batch.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// `None` where the run's scenario was invalid (it never started)
    pub metrics: Option<Metrics>,
    /// why the run did not complete: an invalid scenario, coincident front points, a
    /// non-finite value
    pub error: Option<Error>,
}

/// Many runs: `values` is row-major (runs x keys), `seeds` has one seed per run.
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    pub base: &'a Scenario,
    pub keys: &'a [String],
    pub values: &'a [f64],
    pub seeds: &'a [u64],
}

impl Batch<'_> {
    /// The number of runs.
    pub fn len(&self) -> usize {
        self.seeds.len()
    }

    pub fn is_empty(&self) -> bool {
        self.seeds.is_empty()
    }

    /// Checks the shapes: `values` holds `keys.len()` values for every seed.
    pub fn check(&self) -> Result<()> {
        if self.values.len() != self.keys.len() * self.seeds.len() {
            return Err(Error::invalid(
                "values",
                format!(
                    "must hold {} x {} numbers (got {})",
                    self.seeds.len(),
                    self.keys.len(),
                    self.values.len()
                ),
            ));
        }
        Ok(())
    }

    /// The scenario of run `i`.
    pub fn scenario(&self, i: usize) -> Result<Scenario> {
        let mut s = self.base.clone();
        let row = &self.values[i * self.keys.len()..(i + 1) * self.keys.len()];
        for (key, &v) in self.keys.iter().zip(row) {
            s.set(key, v)?;
        }
        s.sim.seed = self.seeds[i];
        Ok(s)
    }

    /// Runs number `i` to its metrics.
    pub fn run_one(&self, i: usize) -> RunSummary {
        match self.scenario(i).and_then(|s| run_metrics(&s)) {
            Ok((metrics, error)) => RunSummary {
                metrics: Some(metrics),
                error,
            },
            Err(error) => RunSummary {
                metrics: None,
                error: Some(error),
            },
        }
    }

    /// Runs all, `threads` wide (0 = all cores), in blocks; after each block `cancel` is
    /// asked whether to stop. Returns the summaries of the runs done, in run order (all of
    /// them unless cancelled: then a prefix).
    pub fn run(&self, threads: usize, cancel: &mut dyn FnMut() -> bool) -> Result<Vec<RunSummary>> {
        self.check()?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| {
                Error::invalid("workers", format!("could not start the thread pool: {e}"))
            })?;
        let block = 8 * pool.current_num_threads();
        let mut out = Vec::with_capacity(self.len());
        for start in (0..self.len()).step_by(block.max(1)) {
            let end = (start + block).min(self.len());
            pool.install(|| out.par_extend((start..end).into_par_iter().map(|i| self.run_one(i))));
            if end < self.len() && cancel() {
                break;
            }
        }
        Ok(out)
    }
}

/// One metrics-only run: the metrics of the samples run, and what stopped it early, if
/// anything.
///
/// # Errors
/// An invalid scenario (nothing ran).
pub fn run_metrics(scenario: &Scenario) -> Result<(Metrics, Option<Error>)> {
    let mut sim = Simulation::new(scenario)?;
    debug_assert!(sim.n_samples() <= MAX_RUN_SAMPLES);
    let mut acc = MetricsAccumulator::new(&scenario.metrics, sim.n_samples(), scenario.sim.ts);
    let outcome = sim.run(&mut acc);
    Ok((acc.finish(outcome.error.is_none()), outcome.error))
}
