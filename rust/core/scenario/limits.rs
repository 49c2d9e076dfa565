//! Every limit a scenario is held to, in one place: what a file can make the core allocate or
//! compute, and where the model's arithmetic stops being meaningful.

/// The most samples a full record may hold (about 3 GB of arrays).
pub const MAX_RECORD_SAMPLES: u64 = 10_000_000;
/// The most samples a metrics-only run may take.
pub const MAX_RUN_SAMPLES: u64 = 1_000_000_000;
/// The most RK4 substeps per sample.
pub const MAX_SUBSTEPS: u32 = 1000;
/// The most robots of a formation (bounds what a scenario file can make the core allocate).
pub const MAX_ROBOTS: usize = 1024;
/// The largest |theta| [rad] of a pose at t = 0: the core's sin and cos are accurate to
/// 1.6e6 rad (`crate::math`), and at 1e16 rad a sample's turn is below the heading's rounding.
pub const MAX_HEADING: f64 = 1e6;
/// The largest seed a float holds exactly with every smaller one (2^53): sweeps carry their
/// values as floats, so a seed set from one is refused beyond it.
pub const MAX_FLOAT_SEED: f64 = 9_007_199_254_740_992.0;
/// The most delay-line entries a scenario can make the core hold: the samples of a delay
/// (`latency / ts`) times the robots, for each delay. The measurement latency's ring holds
/// what a law saw (pose, heading, front point: 56 bytes a run, 448 for a lock-step group of
/// eight lanes), so a group's ring stays under 120 MB, one run's under 15 MB; for the pair
/// that is 2^17 samples, 11 minutes of latency at the paper's 5 ms.
pub const MAX_DELAY_ENTRIES: u64 = 1 << 18;
/// How far from a whole number of samples a delay may be, relative to it (the rounding of
/// `latency / ts` for latencies written in decimal).
pub const WHOLE_SAMPLES_TOLERANCE: f64 = 1e-9;
