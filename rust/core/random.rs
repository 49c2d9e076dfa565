//! The run's random streams. Every stream is a ChaCha8 generator keyed by the run's seed and
//! a fixed stream number, so what one stream draws never depends on another, on thread
//! order, on which lane of a lock-step group the run occupies, or on how many samples
//! another part of the model skipped.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::math::ln;

/// The stream of robot `robot`'s pose sensor: 0 and 1 for the first two robots (the paper's
/// leader and follower), then 4, 6, 8, ...
pub fn sensing_stream(robot: usize) -> u64 {
    if robot < 2 { robot as u64 } else { 2 * robot as u64 }
}

/// The stream of robot `robot`'s disturbance: 2 and 3 for the first two robots, then 5, 7, ...
pub fn disturbance_stream(robot: usize) -> u64 {
    if robot < 2 { 2 + robot as u64 } else { 2 * robot as u64 + 1 }
}

/// The stream of the link to robot `robot` from its leader (`[link]`): 2^32 + robot, apart
/// from every sensor's and disturbance's.
pub fn link_stream(robot: usize) -> u64 {
    (1 << 32) + robot as u64
}

/// The stream of follower `robot`'s onboard sensor of its leader (`[sensor]`): 2^33 + robot,
/// apart from every other stream.
pub fn onboard_stream(robot: usize) -> u64 {
    (1 << 33) + robot as u64
}

/// The generator of stream number `stream` for the run seeded by `seed`.
pub fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A uniform draw in [0, 1) from 53 random bits.
#[inline]
pub fn unit_interval(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Two independent standard normal draws (Marsaglia's polar method). It needs only
/// correctly rounded arithmetic and the project's own [`ln`], so the draws are the same bits
/// on every CPU (a library's exp/ln, which the ziggurat method uses, are not).
pub fn standard_normal_pair(rng: &mut ChaCha8Rng) -> (f64, f64) {
    loop {
        let u = 2.0 * unit_interval(rng.next_u64()) - 1.0;
        let v = 2.0 * unit_interval(rng.next_u64()) - 1.0;
        let s = u * u + v * v;
        if s < 1.0 && s > 0.0 {
            let factor = (-2.0 * ln(s) / s).sqrt();
            return (u * factor, v * factor);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_of_different_robots_differ() {
        let numbers: Vec<u64> = (0..1024)
            .flat_map(|r| [sensing_stream(r), disturbance_stream(r), link_stream(r), onboard_stream(r)])
            .collect();
        let mut unique = numbers.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), numbers.len());
        assert_eq!((sensing_stream(0), sensing_stream(1), disturbance_stream(0), disturbance_stream(1)), (0, 1, 2, 3));
    }

    #[test]
    fn normal_draws_have_the_moments_of_a_standard_normal() {
        let mut rng = stream(3, 0);
        let n = 200_000;
        let (mut m1, mut m2, mut m4, mut tail) = (0.0, 0.0, 0.0, 0);
        for _ in 0..n / 2 {
            let (a, b) = standard_normal_pair(&mut rng);
            for x in [a, b] {
                m1 += x;
                m2 += x * x;
                m4 += x * x * x * x;
                tail += usize::from(x.abs() > 1.959_963_985);
            }
        }
        let nf = n as f64;
        // 200,000 draws: these bands are several standard errors wide
        assert!((m1 / nf).abs() < 0.01, "mean {}", m1 / nf);
        assert!((m2 / nf - 1.0).abs() < 0.01, "variance {}", m2 / nf);
        assert!((m4 / nf - 3.0).abs() < 0.06, "fourth moment {}", m4 / nf);
        assert!((tail as f64 / nf - 0.05).abs() < 0.003, "two-sided 5% tail {}", tail as f64 / nf);
    }
}
