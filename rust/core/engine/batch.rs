//! The batch engine: many runs of one base scenario, each with its own values of a few
//! dotted keys and its own seed, on all cores (rayon), returning per-run metrics only, so
//! memory stays flat whatever the number of runs and their duration.
//!
//! Runs go in groups of eight: on the AVX-512 path eight compatible runs ([`compatible`])
//! advance in the lanes of one [`Simulation<F64x8>`]; otherwise (or where they are not all
//! valid and compatible) each four compatible runs advance in the lanes of one
//! [`Simulation<F64x4>`], and any other run alone. All are the same code, so a run's
//! metrics are the same bits whichever way it ran.
//!
//! Determinism: run i depends only on (base, values of row i, seeds[i]); threads only
//! decide *when* it runs, never what it computes, and results are written to slot i.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use crate::engine::dispatch;
use crate::engine::metrics::{Metrics, MetricsAccumulator};
use crate::engine::setup::compatible;
use crate::engine::simulator::Simulation;
use crate::error::{Error, Result};
use crate::lane::{F64x4, F64x8, Real};
use crate::scenario::{MAX_RUN_SAMPLES, Scenario};

/// Runs per group: one group of eight lanes, or two of four ([`Batch::run_group`]).
pub const LANES: usize = 8;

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
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `values`.
    pub fn check(&self) -> Result<()> {
        if self.values.len() != self.keys.len() * self.seeds.len() {
            return Err(Error::invalid(
                "values",
                format!("must hold {} x {} numbers (got {})", self.seeds.len(), self.keys.len(), self.values.len()),
            ));
        }
        Ok(())
    }

    /// The scenario of run `i`.
    ///
    /// # Errors
    /// A key that names no numeric field, or a value it cannot take.
    pub fn scenario(&self, i: usize) -> Result<Scenario> {
        let mut s = self.base.clone();
        let row = &self.values[i * self.keys.len()..(i + 1) * self.keys.len()];
        for (key, &v) in self.keys.iter().zip(row) {
            s.set(key, v)?;
        }
        s.sim.seed = self.seeds[i];
        Ok(s)
    }

    /// Runs `start..end`, a group of at most [`LANES`] runs: in the lanes of one
    /// [`F64x8`] where the loop runs on 512-bit vectors ([`dispatch::wide`]) and all eight
    /// are valid and compatible, else in fours in the lanes of an [`F64x4`] where those
    /// four are, else one by one; every run asks `cancel` as it goes.
    pub fn run_group(&self, start: usize, end: usize, cancel: &dyn Fn() -> bool) -> Vec<RunSummary> {
        let scenarios: Vec<Result<Scenario>> = (start..end).map(|i| self.scenario(i)).collect();
        if dispatch::wide()
            && let Some(results) = in_lanes::<F64x8>(&scenarios, cancel)
        {
            return results;
        }
        let mut out = Vec::with_capacity(scenarios.len());
        for four in scenarios.chunks(F64x4::LANES) {
            match in_lanes::<F64x4>(four, cancel) {
                Some(results) => out.extend(results),
                None => out.extend(four.iter().map(|s| {
                    RunSummary::from(s.as_ref().map_err(Clone::clone).and_then(|s| run_metrics_until(s, cancel)))
                })),
            }
        }
        out
    }

    /// Runs number `i` to its metrics.
    pub fn run_one(&self, i: usize) -> RunSummary {
        RunSummary::from(self.scenario(i).and_then(|s| run_metrics(&s)))
    }

    /// Runs all, `threads` wide (0 = all cores), in blocks, while the calling thread asks
    /// `cancel` about every [`POLL_SECONDS`] whether to stop (so `cancel` may be a check
    /// for signals that only the main thread can make). Returns the summaries of the runs
    /// done, in run order: all of them, or, when cancelled, every run before the first one
    /// the stop interrupted (runs stop within [`crate::engine::simulator::CANCEL_INTERVAL`]
    /// samples; none is cut short and reported as finished).
    ///
    /// Blocks are sized by time: the first holds one lock-step group ([`LANES`] runs) per
    /// thread, each next one as many groups as the last took about [`BLOCK_SECONDS`] to
    /// finish (at most [`MAX_RUNS_PER_THREAD`] groups per thread). Block sizes never change
    /// a result: run i depends only on its own row and seed.
    ///
    /// # Errors
    /// Badly shaped inputs ([`Self::check`]), or a thread pool that cannot start.
    pub fn run(&self, threads: usize, cancel: &mut dyn FnMut() -> bool) -> Result<Vec<RunSummary>> {
        self.check()?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .stack_size(WORKER_STACK)
            .build()
            .map_err(|e| Error::invalid("workers", format!("could not start the thread pool: {e}")))?;
        let stop = AtomicBool::new(false);
        let stopped = || stop.load(Ordering::Relaxed);
        // a block is a whole number of lock-step groups per thread
        let width = LANES * pool.current_num_threads().max(1);
        let mut block = width;
        let mut out = Vec::with_capacity(self.len());
        let mut start = 0;
        while start < self.len() && !stopped() {
            let end = (start + block).min(self.len());
            let began = std::time::Instant::now();
            let groups = (start..end).step_by(LANES).collect::<Vec<_>>();
            let caller = std::thread::current();
            let done: Vec<RunSummary> = std::thread::scope(|scope| {
                let worker = scope.spawn(|| {
                    let done = pool.install(|| {
                        groups
                            .into_par_iter()
                            .flat_map_iter(|g| self.run_group(g, (g + LANES).min(end), &stopped))
                            .collect::<Vec<_>>()
                    });
                    caller.unpark(); // the block is done: no need to wait out the poll
                    done
                });
                while !worker.is_finished() {
                    std::thread::park_timeout(std::time::Duration::from_secs_f64(POLL_SECONDS));
                    if !stopped() && cancel() {
                        stop.store(true, Ordering::Relaxed);
                    }
                }
                // a panic in the pool is a bug: carried on to the caller (the bindings make it
                // one line and exit 70), never read as a batch that ended with no runs
                worker.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            });
            let finished = done.iter().position(RunSummary::interrupted).unwrap_or(done.len());
            out.extend(done.into_iter().take(finished));
            block = next_block(block, began.elapsed().as_secs_f64(), width);
            start = end;
            if start < self.len() && !stopped() && cancel() {
                stop.store(true, Ordering::Relaxed);
            }
        }
        Ok(out)
    }
}

/// The stack of a batch's worker threads [bytes]: the loop of a lock-step group is one
/// function with everything inlined, and an unoptimized build keeps every temporary of it
/// on the stack (eight lanes: more than the 2 MiB a thread gets by default). Reserved, not
/// committed: only what is touched takes memory.
pub const WORKER_STACK: usize = 64 << 20;

/// How often the calling thread of [`Batch::run`] asks whether to stop [s].
pub const POLL_SECONDS: f64 = 0.02;

impl RunSummary {
    /// Whether a stop request cut the run short (it is not a result).
    pub fn interrupted(&self) -> bool {
        matches!(self.error, Some(Error::Interrupted { .. }))
    }
}

/// The time a block of runs should take [s]: `cancel` is asked about this often.
pub const BLOCK_SECONDS: f64 = 0.1;

/// The most lock-step groups per thread in one block (bounds the block when runs are very
/// short).
pub const MAX_RUNS_PER_THREAD: usize = 64;

/// The size of the next block, given the last one's size and duration [s], for `width`
/// slots (groups x threads): about [`BLOCK_SECONDS`] of work, a whole number of runs per
/// slot, at least one and at most [`MAX_RUNS_PER_THREAD`] per slot.
fn next_block(last: usize, seconds: f64, width: usize) -> usize {
    let per_thread = last as f64 / width as f64;
    let target = if seconds > 0.0 { per_thread * BLOCK_SECONDS / seconds } else { f64::INFINITY };
    // grow at most 4x a block, so one unusually fast block cannot overshoot
    let runs = target.min(4.0 * per_thread).clamp(1.0, MAX_RUNS_PER_THREAD as f64);
    width * runs.floor() as usize
}

/// One metrics-only run: the metrics of the samples run, and what stopped it early, if
/// anything.
///
/// # Errors
/// An invalid scenario (nothing ran).
pub fn run_metrics(scenario: &Scenario) -> Result<(Metrics, Option<Error>)> {
    run_metrics_until(scenario, &|| false)
}

/// [`run_metrics`], asking `cancel` every [`crate::engine::simulator::CANCEL_INTERVAL`]
/// samples whether to stop (the stop is then [`Error::Interrupted`]).
///
/// # Errors
/// An invalid scenario (nothing ran).
pub fn run_metrics_until(scenario: &Scenario, cancel: &dyn Fn() -> bool) -> Result<(Metrics, Option<Error>)> {
    let mut sim = Simulation::<f64>::new(&[scenario])?;
    debug_assert!(sim.n_samples(0) <= MAX_RUN_SAMPLES);
    let mut acc = MetricsAccumulator::new(sim.tree(), &[scenario]);
    let outcome = dispatch::run(&mut sim, &mut acc, cancel).remove(0);
    Ok((acc.finish(0, outcome.error.is_none()), outcome.error))
}

/// `R::LANES` runs in the lanes of one `Simulation<R>`, if they are that many, all valid
/// and all compatible ([`compatible`]); their summaries in lane order.
fn in_lanes<R: Real>(scenarios: &[Result<Scenario>], cancel: &dyn Fn() -> bool) -> Option<Vec<RunSummary>> {
    let valid: Vec<&Scenario> = scenarios.iter().filter_map(|s| s.as_ref().ok()).collect();
    if valid.len() != R::LANES || scenarios.len() != R::LANES || !valid.iter().all(|s| compatible(valid[0], s)) {
        return None;
    }
    let results = run_metrics_lanes::<R>(&valid, cancel).ok()?;
    Some(results.into_iter().map(|r| RunSummary::from(Ok(r))).collect())
}

/// `R::LANES` compatible runs ([`compatible`]) in the lanes of one lock-step group, to
/// their metrics and early stops, in lane order.
///
/// # Errors
/// The first invalid scenario (nothing ran).
pub fn run_metrics_lanes<R: Real>(
    scenarios: &[&Scenario],
    cancel: &dyn Fn() -> bool,
) -> Result<Vec<(Metrics, Option<Error>)>> {
    let mut sim = Simulation::<R>::new(scenarios)?;
    let mut acc = MetricsAccumulator::new(sim.tree(), scenarios);
    let outcomes = dispatch::run(&mut sim, &mut acc, cancel);
    Ok(outcomes.into_iter().enumerate().map(|(j, o)| (acc.finish(j, o.error.is_none()), o.error)).collect())
}

impl From<Result<(Metrics, Option<Error>)>> for RunSummary {
    /// A run's metrics and early stop, or the error that kept it from starting.
    fn from(run: Result<(Metrics, Option<Error>)>) -> Self {
        match run {
            Ok((metrics, error)) => RunSummary { metrics: Some(metrics), error },
            Err(error) => RunSummary { metrics: None, error: Some(error) },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn short_paper() -> Scenario {
        let mut s = Scenario::default();
        s.sim.t_final = 0.5;
        s
    }

    fn batch_values(n: usize) -> (Vec<String>, Vec<f64>, Vec<u64>) {
        let keys = vec!["formation.d_star".to_string(), "follower.lambda[0]".to_string()];
        let mut values = Vec::new();
        for i in 0..n {
            values.push(0.2 + 0.01 * i as f64);
            values.push(if i == 3 { -1.0 } else { 1.0 + 0.1 * i as f64 });
        }
        (keys, values, (0..n as u64).map(|i| 1000 + i).collect())
    }

    /// `f` of a batch of `n` runs of `base`, with the rows of [`batch_values`].
    fn with_batch<T>(base: &Scenario, n: usize, f: impl FnOnce(Batch<'_>) -> T) -> T {
        let (keys, values, seeds) = batch_values(n);
        f(Batch { base, keys: &keys, values: &values, seeds: &seeds })
    }

    #[test]
    fn threads_do_not_change_results_and_bad_rows_stay_rows() {
        with_batch(&short_paper(), 20, |batch| {
            let one = batch.run(1, &mut || false).unwrap();
            let three = batch.run(3, &mut || false).unwrap();
            assert_eq!(one.len(), 20);
            assert_eq!(one, three);
            assert!(one[3].metrics.is_none() && one[3].error.is_some(), "lambda < 0 is invalid");
            assert!(one.iter().enumerate().all(|(i, s)| i == 3 || s.error.is_none()));
            // each run alone gives the same summary as inside the batch (runs 4-7 went in lanes)
            for i in [1, 5, 7, 13] {
                assert_eq!(batch.run_one(i), one[i]);
            }
        });
    }

    #[test]
    fn cancel_returns_a_prefix_of_finished_runs() {
        with_batch(&short_paper(), 40, |batch| {
            let all = batch.run(2, &mut || false).unwrap();
            let part = batch.run(2, &mut || true).unwrap();
            assert!(part.len() <= 2 * LANES, "the first block holds one lock-step group per thread");
            assert_eq!(part[..], all[..part.len()]);
            assert!(part.iter().all(|s| !s.interrupted()));
        });
    }

    #[test]
    fn a_stop_interrupts_long_runs_within_their_samples() {
        // eight runs of 1e5 s (2e7 samples each, minutes of work): a stop asked at the
        // third poll ends the batch (were it ignored, the test would run for minutes), and
        // no run cut short is reported as finished; a run polls every CANCEL_INTERVAL
        // samples (the run alone below), so it stops within that many
        let mut base = short_paper();
        base.sim.t_final = 1e5;
        with_batch(&base, 8, |batch| {
            let mut polls = 0;
            let part = batch
                .run(2, &mut || {
                    polls += 1;
                    polls > 2
                })
                .unwrap();
            assert!(part.iter().all(|s| !s.interrupted()));
            assert!(part.len() < 8);
            let alone = run_metrics_until(&batch.scenario(0).unwrap(), &|| true).unwrap();
            assert!(matches!(alone.1, Some(Error::Interrupted { .. })), "{:?}", alone.1);
            assert_eq!(alone.0.samples, crate::engine::simulator::CANCEL_INTERVAL - 1);
        });
    }

    #[test]
    fn shapes_are_checked() {
        let base = short_paper();
        let keys = vec!["formation.d_star".to_string()];
        let batch = Batch { base: &base, keys: &keys, values: &[0.3], seeds: &[1, 2] };
        assert!(batch.run(1, &mut || false).is_err());
    }

    #[test]
    fn blocks_aim_at_a_tenth_of_a_second() {
        assert_eq!(next_block(4, 0.1, 4), 4);
        assert_eq!(next_block(4, 0.001, 4), 16, "growth is at most 4x");
        assert_eq!(next_block(4, 10.0, 4), 4, "at least one run per thread");
        assert_eq!(next_block(256, 0.0, 4), 4 * MAX_RUNS_PER_THREAD);
        assert_eq!(next_block(8, 0.1, 4), 8);
    }
}
