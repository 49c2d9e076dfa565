//! The run's random streams. Every stream is a ChaCha8 generator keyed by the run's seed and
//! a fixed stream number, so what one stream draws never depends on another, on thread
//! order, or on how many samples another part of the model skipped.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The fixed stream numbers of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    LeaderSensing = 0,
    FollowerSensing = 1,
    LeaderDisturbance = 2,
    FollowerDisturbance = 3,
}

/// The generator of `stream` for the run seeded by `seed`.
pub fn stream(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}

/// A uniform draw in [0, 1) from 53 random bits.
#[inline]
pub fn unit_interval(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}
