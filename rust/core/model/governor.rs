//! The reference governor of the follower's "governor" and "robust" laws
//! (docs/robustness.md): each sample it replaces the true target r = (d*, alpha*) by a
//! governed target g = (d_g, alpha_g) that the law can reach *without crossing the singular
//! set* cos alpha = -l/d, whenever the follower is on the target's side of that set.
//!
//! Write q(d, a) = cos a + l/d = -det B(a, d). The set q = 0 splits the (d, alpha) plane in
//! two sides; for d < l, q > 0 at every alpha (B is never singular there). Let s = sign q(r)
//! be the target's side and m the margin (`margin`, on |det B|). Each sample, from the
//! measured eta = (d, alpha):
//!
//! 1. **Direct** (g = r, the paper's law exactly) when the follower is not on the target's
//!    side with margin (s q(eta) < m: a crossing cannot be avoided, the singularity
//!    strategy of the law handles it), or when the straight segment from eta to r in
//!    (d, unwrapped alpha), alpha taking the short way round, keeps s q >= m.
//! 2. Otherwise **Long**: if the segment to r with alpha going the *other* way round keeps
//!    s q >= m, g is the point of that segment `lookahead` [rad] of alpha ahead of eta (so
//!    that wrap(alpha - alpha_g) takes the intended direction).
//! 3. Otherwise **Under** (only where s = +1): pass below the tip of the set, where d < l:
//!    g = (d_u, alpha) until d <= l/(1 + m), then g = (d_u, alpha +- lookahead) towards
//!    alpha* the short way, with d_u = l/(1 + 2m); every point with d <= l/(1 + m) has
//!    q >= m whatever alpha.
//!
//! Hysteresis: out of Direct, the short segment must keep s q >= 2m to return to Direct, and
//! Under is kept until then. Every g the governor returns is r itself or a point whose
//! segment from eta was checked (s q(g) >= m): it never commands a target on the singular
//! set or inside its margin. Where the true target itself is inside the margin
//! (|q(r)| < m) the governor is idle (always Direct).
//!
//! The mode is a number per lane ([`DIRECT`], [`LONG`], [`UNDER`]) and every branch above is
//! a mask, so four runs share one evaluation.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use crate::lane::{Mask, Real};
use crate::math::{ceil, cos, floor, wrap_angle};
use crate::model::relative_state::RelativeState;

/// The governed target is r.
pub const DIRECT: f64 = 0.0;
/// alpha the long way round.
pub const LONG: f64 = 1.0;
/// below the tip of the singular set, d < l.
pub const UNDER: f64 = 2.0;

/// q(d, a) = cos a + l/d = -det B.
#[inline(always)]
pub fn q<R: Real>(l: R, d: R, alpha: R) -> R {
    cos(alpha) + l / d
}

/// The governor's state and parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Governor<R = f64> {
    /// front-point distance l [m]
    pub l: R,
    /// the true target d* [m]
    pub d_star: R,
    /// the true target alpha* [rad], wrapped
    pub alpha_star: R,
    /// margin m on |det B| kept by the governed target and its path, > 0
    pub margin: R,
    /// largest |alpha_g - alpha| while detouring [rad], in (0, pi)
    pub lookahead: R,
    /// [`DIRECT`], [`LONG`] or [`UNDER`] per lane
    pub mode: R,
}

/// The governed target of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target<R = f64> {
    /// d_g [m]
    pub d: R,
    /// alpha_g [rad], wrapped
    pub alpha: R,
    /// [`DIRECT`], [`LONG`] or [`UNDER`] per lane
    pub mode: R,
}

impl<R: Real> Governor<R> {
    pub fn new(l: R, d_star: R, alpha_star: R, margin: R, lookahead: R) -> Self {
        Governor { l, d_star, alpha_star: wrap_angle(alpha_star), margin, lookahead, mode: R::splat(DIRECT) }
    }

    /// The distance of the Under detour, l / (1 + 2m).
    #[inline(always)]
    pub fn d_under(&self) -> R {
        self.l / (R::one() + R::splat(2.0) * self.margin)
    }

    /// In the lanes of `active`: whether s q >= `margin` along the straight segment
    /// (d0, a0) -> (d1, a1), checked at points at most 0.02 rad of alpha and 0.01 of l/d
    /// apart (both ends included). Other lanes: false.
    #[inline(always)]
    pub fn segment_clear(&self, active: R::Mask, side: R, margin: R, (d0, a0): (R, R), (d1, a1): (R, R)) -> R::Mask {
        let (l, s) = (self.l, R::splat);
        // quick accept: alpha stays within [-pi/2, pi/2] (cos >= 0) on the + side
        let (lo, hi) = (a0.min(a1), a0.max(a1));
        let shift = s(TAU) * floor((lo + s(PI)) / s(TAU));
        let quick = side.gt(R::zero())
            & (l / d0.max(d1)).ge(margin)
            & (lo - shift).ge(s(-FRAC_PI_2))
            & (hi - shift).le(s(FRAC_PI_2));
        let mut clear = active & !quick;
        if !clear.any() {
            return active & quick;
        }
        let steps = ceil((a1 - a0).abs() / s(0.02) + (l / d0 - l / d1).abs() / s(0.01)).clamp(s(1.0), s(2000.0));
        let steps = R::select(steps.is_nan(), R::zero(), steps); // as `as usize` maps NaN
        let last = (0..R::LANES).filter(|&j| clear.lane(j)).map(|j| steps.lane(j)).fold(0.0, f64::max) as u32;
        for i in 0..=last {
            let at = s(f64::from(i));
            let checking = clear & at.le(steps);
            if !checking.any() {
                break;
            }
            let t = at / steps;
            let pass = (side * q(l, d0 + t * (d1 - d0), a0 + t * (a1 - a0))).ge(margin);
            clear = clear & (pass | !checking);
        }
        (active & quick) | clear
    }

    /// One sample: the governed target for the measured (d, alpha).
    #[inline(always)]
    pub fn target(&mut self, rel: RelativeState<R>) -> Target<R> {
        let (l, m, s) = (self.l, self.margin, R::splat);
        let (d, a) = (rel.d, rel.alpha);
        let (rd, ra) = (self.d_star, self.alpha_star);
        let q_r = q(l, rd, ra);
        let side = R::select(q_r.ge(R::zero()), R::one(), -R::one());
        let idle = q_r.abs().lt(m) | (side * q(l, d, a)).lt(m);
        let delta = wrap_angle(ra - a); // the short way, in (-pi, pi]
        let was_direct = self.mode.eq_lanes(s(DIRECT));
        let needed = R::select(was_direct, m, s(2.0) * m);
        let direct = idle | self.segment_clear(!idle, side, needed, (d, a), (rd, a + delta));
        if direct.all() {
            self.mode = s(DIRECT);
            return Target { d: rd, alpha: ra, mode: self.mode };
        }
        let sign = R::select(delta.ge(R::zero()), R::one(), -R::one());
        // Long, where not Under already
        let try_long = !direct & !self.mode.eq_lanes(s(UNDER));
        let long = delta - sign * s(TAU);
        let mut long_ok = R::Mask::splat(false);
        let (mut d_long, mut a_long) = (rd, ra);
        if try_long.any() {
            let clear = self.segment_clear(try_long, side, m, (d, a), (rd, a + long));
            let t = (self.lookahead / long.abs()).min(R::one());
            (d_long, a_long) = (d + t * (rd - d), wrap_angle(a + t * long));
            long_ok = clear & (side * q(l, d_long, a_long)).ge(m);
        }
        // no region without a singular bearing on the back side: go straight
        let back = !direct & !long_ok & side.lt(R::zero());
        let under = !direct & !long_ok & !back;
        let d_u = self.d_under();
        let near = d.le(l / (R::one() + m));
        let swing = (sign * delta.abs().min(self.lookahead)).keep(near);
        let a_under = wrap_angle(a + swing);
        self.mode = R::select(long_ok, s(LONG), R::select(under, s(UNDER), s(DIRECT)));
        Target {
            d: R::select(long_ok, d_long, R::select(under, d_u, rd)),
            alpha: R::select(long_ok, a_long, R::select(under, a_under, ra)),
            mode: self.mode,
        }
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;
    use crate::lane::F64x4;

    const L: f64 = 0.11;

    fn governor() -> Governor {
        Governor::new(L, 0.3, FRAC_PI_2, 0.05, 1.0)
    }

    /// A small deterministic generator (no dependency on the run's random streams).
    fn lcg(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn direct_when_the_short_path_is_clear() {
        let mut g = governor();
        // the paper's start: alpha = 1.107, d = 0.447 -> straight to pi/2, no crossing
        let t = g.target(RelativeState::new(0.447, 1.107));
        assert_eq!((t.d, t.alpha, t.mode), (0.3, FRAC_PI_2, DIRECT));
    }

    #[test]
    fn long_way_round_when_the_short_path_crosses() {
        let mut g = governor();
        // alpha = -1.8 at d = 0.3: front side (q = cos(-1.8) + 0.367 = 0.14); the short way
        // to pi/2 goes through -pi (q = -0.63): the long way through 0 is taken
        let t = g.target(RelativeState::new(0.3, -1.8));
        assert_eq!(t.mode, LONG);
        assert!((t.alpha - (-0.8)).abs() < 1e-12, "alpha_g = {}", t.alpha);
        assert!(q(L, t.d, t.alpha) >= 0.05);
    }

    #[test]
    fn under_the_tip_when_neither_way_is_clear() {
        let mut g = governor();
        // d = 0.12, alpha = 2.6: q = cos 2.6 + 0.917 = 0.06 (front side, just); the short
        // way (alpha down to pi/2 while d grows to 0.3) meets the singular bearing, the long
        // way passes alpha = pi at d > l/(1 + m)
        let t = g.target(RelativeState::new(0.12, 2.6));
        assert_eq!(t.mode, UNDER);
        assert_eq!(t.d, g.d_under());
        assert_eq!(t.alpha, 2.6); // first reduce d
        let t = g.target(RelativeState::new(0.1, 2.6));
        assert_eq!(t.mode, UNDER);
        assert!((t.alpha - 1.6).abs() < 1e-12, "alpha_g = {}", t.alpha); // then swing alpha at d_u
    }

    #[test]
    fn back_side_states_go_direct() {
        let mut g = governor();
        // alpha = pi, d = 0.5: q = -1 + 0.22 < 0, a crossing cannot be avoided
        assert_eq!(g.target(RelativeState::new(0.5, PI)).mode, DIRECT);
    }

    #[test]
    fn never_commands_a_target_on_the_singular_set() {
        for (d_star, alpha_star) in [(0.3, FRAC_PI_2), (0.5, 1.2), (0.2, -2.0), (1.0, 0.0), (0.3, 2.5)] {
            let mut g = Governor::new(L, d_star, alpha_star, 0.05, 1.0);
            let clear_target = q(L, d_star, alpha_star).abs() >= 0.05;
            let mut seed = 7u64;
            for _ in 0..20_000 {
                let d = 0.001 + 1.5 * lcg(&mut seed);
                let a = wrap_angle(TAU * lcg(&mut seed));
                let t = g.target(RelativeState::new(d, a));
                if t.mode == DIRECT {
                    assert_eq!((t.d, t.alpha), (d_star, wrap_angle(alpha_star)));
                } else {
                    assert!(clear_target);
                    assert!(q(L, t.d, t.alpha).abs() >= 0.05, "g = ({}, {}) at ({d}, {a})", t.d, t.alpha);
                    assert!(t.d > 0.0 && t.alpha.is_finite());
                }
                if clear_target {
                    assert!(q(L, t.d, t.alpha).abs() >= 0.05);
                }
            }
        }
    }

    #[test]
    fn four_lanes_are_four_governors() {
        // random walks of four governors, one per lane, against four scalar ones
        let mut seed = 11u64;
        let mut lanes = Governor::new(
            F64x4::splat(L),
            F64x4::splat(0.3),
            F64x4::splat(FRAC_PI_2),
            F64x4::splat(0.05),
            F64x4::splat(1.0),
        );
        let mut alone = [governor(); 4];
        let (mut d, mut a) = ([0.3; 4], [-1.8, 2.6, 0.4, 3.0]);
        for _ in 0..5000 {
            for j in 0..4 {
                d[j] = (d[j] + 0.02 * (lcg(&mut seed) - 0.5)).clamp(0.05, 1.2);
                a[j] = wrap_angle(a[j] + 0.1 * (lcg(&mut seed) - 0.5));
            }
            let t = lanes.target(RelativeState::new(F64x4(d), F64x4(a)));
            for j in 0..4 {
                let one = alone[j].target(RelativeState::new(d[j], a[j]));
                assert_eq!(
                    [t.d.0[j], t.alpha.0[j], t.mode.0[j]].map(f64::to_bits),
                    [one.d, one.alpha, one.mode].map(f64::to_bits)
                );
            }
        }
    }
}
