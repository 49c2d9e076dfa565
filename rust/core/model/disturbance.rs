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

use crate::lane::{MAX_LANES, Real};
use crate::math::{floor, sin};
use crate::model::kinematics::V2;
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
    floor(x + 1e-12 * x.abs().max(1.0)) as i64
}

/// One robot's disturbance source, one run per lane (the kind is the same in every lane).
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance<R = f64> {
    kind: DisturbanceKind,
    amplitude: V2<R>,
    frequency: V2<R>,
    phase: V2<R>,
    hold: R,
    /// one generator per lane (bounded-random only)
    rngs: Vec<ChaCha8Rng>,
    interval: [Option<i64>; MAX_LANES],
    held: [[f64; 2]; MAX_LANES],
}

impl<R: Real> Disturbance<R> {
    /// One spec and one generator per lane; the specs share their kind.
    pub fn new(specs: &[&DisturbanceSpec], rngs: Vec<ChaCha8Rng>) -> Self {
        let v2 = |f: fn(&DisturbanceSpec) -> [f64; 2]| {
            V2::new(R::from_lanes(|j| f(specs[j])[0]), R::from_lanes(|j| f(specs[j])[1]))
        };
        Disturbance {
            kind: specs[0].kind,
            amplitude: v2(|s| s.amplitude),
            frequency: v2(|s| s.frequency),
            phase: v2(|s| s.phase),
            hold: R::from_lanes(|j| specs[j].hold),
            rngs,
            interval: [None; MAX_LANES],
            held: [[0.0; 2]; MAX_LANES],
        }
    }

    /// Whether it is zero at every t.
    pub fn is_none(&self) -> bool {
        self.kind == DisturbanceKind::None
    }

    /// w(t_k).
    #[inline(always)]
    pub fn value(&mut self, t: R) -> V2<R> {
        let a = self.amplitude;
        match self.kind {
            DisturbanceKind::None => V2::zeros(),
            DisturbanceKind::Constant => a,
            DisturbanceKind::Sine => V2::new(
                a[0] * sin(self.frequency[0] * t + self.phase[0]),
                a[1] * sin(self.frequency[1] * t + self.phase[1]),
            ),
            DisturbanceKind::BoundedRandom => {
                for j in 0..R::LANES {
                    let interval = interval_index(t.lane(j), self.hold.lane(j));
                    if self.interval[j] != Some(interval) {
                        self.held[j] = draw(&mut self.rngs[j], interval, [a[0].lane(j), a[1].lane(j)]);
                        self.interval[j] = Some(interval);
                    }
                }
                let held = self.held;
                V2::new(R::from_lanes(|j| held[j][0]), R::from_lanes(|j| held[j][1]))
            }
        }
    }
}

/// Interval `interval`'s value, uniform in [-a_i, a_i), from the generator positioned there.
fn draw(rng: &mut ChaCha8Rng, interval: i64, a: [f64; 2]) -> [f64; 2] {
    rng.set_word_pos(interval.max(0) as u128 * WORDS_PER_INTERVAL);
    let (u0, u1) = (unit_interval(rng.next_u64()), unit_interval(rng.next_u64()));
    [a[0] * (2.0 * u0 - 1.0), a[1] * (2.0 * u1 - 1.0)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lane::F64x4;
    use crate::random::stream;

    fn spec(kind: DisturbanceKind) -> DisturbanceSpec {
        DisturbanceSpec { kind, amplitude: [0.05, 0.2], frequency: [1.0, 3.0], phase: [0.3, -1.0], hold: 0.1 }
    }

    fn one(kind: DisturbanceKind, seed: u64) -> Disturbance {
        Disturbance::new(&[&spec(kind)], vec![stream(seed, 3)])
    }

    #[test]
    fn every_kind_respects_its_bound() {
        for kind in [DisturbanceKind::Constant, DisturbanceKind::Sine, DisturbanceKind::BoundedRandom] {
            let mut d = one(kind, 3);
            for k in 0..20000 {
                let w = d.value(k as f64 * 0.005);
                assert!(w[0].abs() <= 0.05 && w[1].abs() <= 0.2, "{kind:?} at {k}: {w}");
            }
        }
        assert_eq!(one(DisturbanceKind::None, 3).value(1.0), V2::zeros());
    }

    #[test]
    fn a_hold_of_n_samples_gives_runs_of_exactly_n_samples() {
        // hold = 0.1 s at Ts = 0.005 s: blocks of 20 samples, boundaries on k = 20 j
        let mut d = one(DisturbanceKind::BoundedRandom, 5);
        let values: Vec<_> = (0..200_000).map(|k| d.value(k as f64 * 0.005)).collect();
        for (j, block) in values.chunks(20).enumerate() {
            assert!(block.iter().all(|w| *w == block[0]), "block {j} is not constant");
            if j > 0 {
                assert_ne!(block[0], values[20 * j - 1], "no new value at block {j}");
            }
        }
    }

    #[test]
    fn bounded_random_is_piecewise_constant_seeded_and_fills_its_range() {
        let (mut a, mut b, mut c) = (
            one(DisturbanceKind::BoundedRandom, 11),
            one(DisturbanceKind::BoundedRandom, 11),
            one(DisturbanceKind::BoundedRandom, 12),
        );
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

    #[test]
    fn lanes_draw_from_their_own_runs() {
        for kind in [DisturbanceKind::Sine, DisturbanceKind::BoundedRandom] {
            let specs: Vec<DisturbanceSpec> =
                (0..4).map(|j| DisturbanceSpec { hold: 0.05 + 0.03 * j as f64, ..spec(kind) }).collect();
            let refs: Vec<&DisturbanceSpec> = specs.iter().collect();
            let mut lanes = Disturbance::<F64x4>::new(&refs, (0..4).map(|j| stream(j, 3)).collect());
            let mut alone: Vec<Disturbance> =
                (0..4).map(|j| Disturbance::new(&[refs[j]], vec![stream(j as u64, 3)])).collect();
            for k in 0..3000 {
                let t = k as f64 * 0.005;
                let w = lanes.value(F64x4::splat(t));
                for (j, d) in alone.iter_mut().enumerate() {
                    let v = d.value(t);
                    assert_eq!([w[0].0[j], w[1].0[j]].map(f64::to_bits), [v[0], v[1]].map(f64::to_bits));
                }
            }
        }
    }
}
