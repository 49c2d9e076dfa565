//! Bounded additive disturbances on a robot's (v [m/s], omega [rad/s]), evaluated once per
//! sample at t_k and held over the sample like the input. Bounds, per component i:
//! - `none`: w = 0;
//! - `constant`: w_i = amplitude_i (so |w_i| = amplitude_i);
//! - `sine`: w_i = amplitude_i sin(frequency_i t + phase_i), |w_i| <= amplitude_i;
//! - `bounded-random`: piecewise constant on [j hold, (j+1) hold), uniform in
//!   [-amplitude_i, amplitude_i), so |w_i| <= amplitude_i. The value of interval j is a
//!   function of (seed, j) alone (the generator is positioned at j), whatever the sampling.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::kinematics::Vec2;
use crate::random::unit_interval;
use crate::scenario::{DisturbanceKind, DisturbanceSpec};

/// ChaCha words used by one interval's draw (two u64).
const WORDS_PER_INTERVAL: u128 = 4;

/// The interval j = floor(t / hold) that t lies in, tolerant of round-off: t_k = k Ts is
/// rarely exact, and 1060 * 0.005 / 0.1 evaluates to 52.99999999999999, so a bare floor would
/// end interval 52 one sample late. A relative tolerance of 1e-12 (far above the few ulps of
/// t / hold, far below one sample of any sane hold) puts every boundary that falls on a
/// sample on that sample: a hold of n samples gives runs of exactly n equal values.
#[inline]
fn interval_index(t: f64, hold: f64) -> i64 {
    let x = t / hold;
    (x + 1e-12 * x.abs().max(1.0)).floor() as i64
}

/// One robot's disturbance source.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    spec: DisturbanceSpec,
    rng: ChaCha8Rng,
    interval: Option<i64>,
    held: Vec2,
}

impl Disturbance {
    pub fn new(spec: DisturbanceSpec, rng: ChaCha8Rng) -> Self {
        Disturbance { spec, rng, interval: None, held: Vec2::zeros() }
    }

    /// w(t_k).
    #[inline]
    pub fn value(&mut self, t: f64) -> Vec2 {
        let s = &self.spec;
        let a = Vec2::new(s.amplitude[0], s.amplitude[1]);
        match s.kind {
            DisturbanceKind::None => Vec2::zeros(),
            DisturbanceKind::Constant => a,
            DisturbanceKind::Sine => Vec2::new(
                a[0] * (s.frequency[0] * t + s.phase[0]).sin(),
                a[1] * (s.frequency[1] * t + s.phase[1]).sin(),
            ),
            DisturbanceKind::BoundedRandom => {
                let j = interval_index(t, s.hold);
                if self.interval != Some(j) {
                    self.held = self.draw(j, a);
                    self.interval = Some(j);
                }
                self.held
            }
        }
    }

    fn draw(&mut self, interval: i64, a: Vec2) -> Vec2 {
        self.rng.set_word_pos(interval.max(0) as u128 * WORDS_PER_INTERVAL);
        let (u0, u1) = (unit_interval(self.rng.next_u64()), unit_interval(self.rng.next_u64()));
        Vec2::new(a[0] * (2.0 * u0 - 1.0), a[1] * (2.0 * u1 - 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::{Stream, stream};

    fn spec(kind: DisturbanceKind) -> DisturbanceSpec {
        DisturbanceSpec { kind, amplitude: [0.05, 0.2], frequency: [1.0, 3.0], phase: [0.3, -1.0], hold: 0.1 }
    }

    #[test]
    fn every_kind_respects_its_bound() {
        for kind in [DisturbanceKind::Constant, DisturbanceKind::Sine, DisturbanceKind::BoundedRandom] {
            let mut d = Disturbance::new(spec(kind), stream(3, Stream::FollowerDisturbance));
            for k in 0..20000 {
                let w = d.value(k as f64 * 0.005);
                assert!(w[0].abs() <= 0.05 && w[1].abs() <= 0.2, "{kind:?} at {k}: {w}");
            }
        }
        assert_eq!(
            Disturbance::new(spec(DisturbanceKind::None), stream(3, Stream::LeaderDisturbance)).value(1.0),
            Vec2::zeros()
        );
    }

    #[test]
    fn a_hold_of_n_samples_gives_runs_of_exactly_n_samples() {
        // hold = 0.1 s at Ts = 0.005 s: blocks of 20 samples, boundaries on k = 20 j
        let mut d = Disturbance::new(spec(DisturbanceKind::BoundedRandom), stream(5, Stream::FollowerDisturbance));
        let values: Vec<Vec2> = (0..200_000).map(|k| d.value(k as f64 * 0.005)).collect();
        for (j, block) in values.chunks(20).enumerate() {
            assert!(block.iter().all(|w| *w == block[0]), "block {j} is not constant");
            if j > 0 {
                assert_ne!(block[0], values[20 * j - 1], "no new value at block {j}");
            }
        }
    }

    #[test]
    fn bounded_random_is_piecewise_constant_seeded_and_fills_its_range() {
        let mut a = Disturbance::new(spec(DisturbanceKind::BoundedRandom), stream(11, Stream::LeaderDisturbance));
        let mut b = Disturbance::new(spec(DisturbanceKind::BoundedRandom), stream(11, Stream::LeaderDisturbance));
        let mut c = Disturbance::new(spec(DisturbanceKind::BoundedRandom), stream(12, Stream::LeaderDisturbance));
        assert_eq!(a.value(0.0), a.value(0.099));
        assert_ne!(a.value(0.0), a.value(0.1));
        // a function of (seed, interval): sampling b coarsely and out of order changes nothing
        assert_eq!(a.value(5.03), b.value(5.07));
        assert_eq!(a.value(0.25), b.value(0.2));
        assert_ne!(a.value(3.0), c.value(3.0));
        let (mut lo, mut hi) = (0.0f64, 0.0f64);
        for j in 0..2000 {
            let w = a.value(j as f64 * 0.1 + 0.05);
            lo = lo.min(w[1]);
            hi = hi.max(w[1]);
        }
        assert!(lo < -0.19 && hi > 0.19, "range [{lo}, {hi}]");
    }
}
