//! Which instruction set the loop runs on, chosen once at run time, and the build identifier.
//!
//! Builds target baseline x86-64 (SSE2), so a wheel runs on any x86-64 CPU. The closed loop
//! ([`Simulation::run`], with everything it calls inlined) is also compiled with AVX and
//! AVX2 enabled, and with AVX-512, and [`run`] picks the widest copy the CPU has (see
//! [`preferred`]): the four lanes of [`crate::lane::F64x4`] then fill one 256-bit register
//! instead of two 128-bit ones, and on the AVX-512 path batches run eight runs in the lanes
//! of [`crate::lane::F64x8`], one 512-bit register ([`wide`]). Every copy does the same
//! correctly rounded IEEE operations in the same order (the model has no fused
//! multiply-add and no library transcendental, [`crate::math`]), and a lane never sees
//! another, so the path changes the speed, never a bit of a result (tested).

use std::sync::atomic::{AtomicU8, Ordering};

use crate::engine::simulator::{Observer, Outcome, Simulation};
use crate::error::{Error, Result};
use crate::lane::Real;

/// The revision of the numerics: bumped whenever a change of the model or of its arithmetic
/// can change a result's bits, so that outputs of different numerics are never mixed.
pub const NUMERICS: u32 = 1;

/// What the numbers of this build depend on: the version and the numerics revision (not the
/// CPU, nor the [`SimdPath`]). Recorded in every run file and sweep table, and part of the
/// digest `--resume` compares.
pub fn build_id() -> String {
    format!(
        "lfsmc {} (numerics {NUMERICS}: IEEE-754 binary64, no FMA, own sin/cos/atan2/ln)",
        env!("CARGO_PKG_VERSION")
    )
}

/// An instruction-set path of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimdPath {
    /// SSE2 only: every x86-64 CPU (and every other target)
    Baseline,
    /// AVX and AVX2
    Avx2,
    /// AVX-512 (F, VL, DQ, BW): batches in groups of eight lanes on 512-bit vectors
    Avx512,
}

impl SimdPath {
    /// The name used by `LFSMC_SIMD` and the Python API: "baseline", "avx2" or "avx512".
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Baseline => "baseline",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
        }
    }

    /// The path of a name.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for another name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "baseline" => Ok(SimdPath::Baseline),
            "avx2" => Ok(SimdPath::Avx2),
            "avx512" => Ok(SimdPath::Avx512),
            _ => Err(Error::invalid("simd", format!("must be \"baseline\", \"avx2\" or \"avx512\" (got {name:?})"))),
        }
    }
}

/// 0: not chosen yet; else 1 + the path's index.
static CHOSEN: AtomicU8 = AtomicU8::new(0);

/// Whether this CPU can run `path`.
pub fn supported(path: SimdPath) -> bool {
    match path {
        SimdPath::Baseline => true,
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx2 => is_x86_feature_detected!("avx") && is_x86_feature_detected!("avx2"),
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx512 => {
            supported(SimdPath::Avx2)
                && is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx512vl")
                && is_x86_feature_detected!("avx512dq")
                && is_x86_feature_detected!("avx512bw")
        }
        #[cfg(not(target_arch = "x86_64"))]
        SimdPath::Avx2 | SimdPath::Avx512 => false,
    }
}

/// The path runs take: [`preferred`], unless the environment variable `LFSMC_SIMD`
/// (`baseline`, `avx2`, `avx512`) or [`set_path`] says otherwise.
pub fn path() -> SimdPath {
    match CHOSEN.load(Ordering::Relaxed) {
        1 => SimdPath::Baseline,
        2 => SimdPath::Avx2,
        3 => SimdPath::Avx512,
        _ => {
            let forced = std::env::var("LFSMC_SIMD").ok().and_then(|name| SimdPath::from_name(&name).ok());
            let path = match forced {
                Some(path) if supported(path) => path,
                _ => preferred(),
            };
            store(path);
            path
        }
    }
}

/// The widest path the CPU supports: it was the fastest on the CPUs the project was
/// benchmarked on (AVX-512 with eight lanes: 1.6x AVX2 on the paper's batch, 1.3x on the
/// wheel-level one, docs/benchmarks.md). Every path gives the same bits.
pub fn preferred() -> SimdPath {
    widest()
}

/// Whether batches run in groups of eight lanes ([`crate::lane::F64x8`], one 512-bit
/// register a value) rather than four: on the AVX-512 path.
pub fn wide() -> bool {
    path() == SimdPath::Avx512
}

/// The widest path the CPU supports.
pub fn widest() -> SimdPath {
    [SimdPath::Avx512, SimdPath::Avx2].into_iter().find(|&p| supported(p)).unwrap_or(SimdPath::Baseline)
}

/// Every path this CPU supports, narrowest first.
pub fn available() -> Vec<SimdPath> {
    [SimdPath::Baseline, SimdPath::Avx2, SimdPath::Avx512].into_iter().filter(|&p| supported(p)).collect()
}

fn store(path: SimdPath) {
    let code = match path {
        SimdPath::Baseline => 1,
        SimdPath::Avx2 => 2,
        SimdPath::Avx512 => 3,
    };
    CHOSEN.store(code, Ordering::Relaxed);
}

/// Makes every later run take `path` (for comparisons of the paths, and for benchmarks).
///
/// # Errors
/// [`Error::InvalidParameter`] when the CPU cannot run it.
pub fn set_path(path: SimdPath) -> Result<()> {
    if !supported(path) {
        return Err(Error::invalid("simd", format!("this CPU cannot run the {} path", path.name())));
    }
    store(path);
    Ok(())
}

/// Runs a simulation to its end (or until `cancel` says so) on the chosen path.
pub fn run<R: Real, O: Observer<R>>(
    sim: &mut Simulation<R>,
    observer: &mut O,
    cancel: &dyn Fn() -> bool,
) -> Vec<Outcome> {
    #[cfg(target_arch = "x86_64")]
    match path() {
        // SAFETY: path() is Avx2 only where the CPU has AVX and AVX2 (`supported`).
        SimdPath::Avx2 => return unsafe { run_avx2(sim, observer, cancel) },
        // SAFETY: and Avx512 only where it has AVX-512 F, VL, DQ and BW too.
        SimdPath::Avx512 => return unsafe { run_avx512(sim, observer, cancel) },
        SimdPath::Baseline => {}
    }
    sim.run(observer, cancel)
}

// The two copies below are the same function by design: `#[target_feature]` fixes a
// function's instruction set when it is compiled, so each path needs a function of its own
// (their bodies are one call of the generic loop; only the attribute differs).

/// [`Simulation::run`] compiled with AVX and AVX2 (it is `#[inline(always)]`, and so is
/// everything it calls in the loop, so all of it is compiled here with these features).
///
/// # Safety
/// The CPU must support AVX and AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2")]
unsafe fn run_avx2<R: Real, O: Observer<R>>(
    sim: &mut Simulation<R>,
    observer: &mut O,
    cancel: &dyn Fn() -> bool,
) -> Vec<Outcome> {
    sim.run(observer, cancel)
}

/// [`Simulation::run`] compiled with AVX-512 (F, VL, DQ, BW) besides AVX2: an
/// [`crate::lane::F64x8`] in one 512-bit register, an [`crate::lane::F64x4`] in a 256-bit one
/// with 32 registers instead of 16.
///
/// # Safety
/// The CPU must support AVX, AVX2 and AVX-512 F, VL, DQ and BW.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,avx512f,avx512vl,avx512dq,avx512bw")]
unsafe fn run_avx512<R: Real, O: Observer<R>>(
    sim: &mut Simulation<R>,
    observer: &mut O,
    cancel: &dyn Fn() -> bool,
) -> Vec<Outcome> {
    sim.run(observer, cancel)
}
