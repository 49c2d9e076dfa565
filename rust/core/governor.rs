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

use std::f64::consts::{PI, TAU};

use crate::relative_state::{RelativeState, wrap_angle};

/// q(d, a) = cos a + l/d = -det B.
#[inline]
pub fn q(l: f64, d: f64, alpha: f64) -> f64 {
    alpha.cos() + l / d
}

/// Which path the governed target is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// g = r
    Direct,
    /// alpha the long way round
    Long,
    /// below the tip of the singular set, d < l
    Under,
}

/// The governor's state and parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Governor {
    /// front-point distance l [m]
    pub l: f64,
    /// the true target d* [m]
    pub d_star: f64,
    /// the true target alpha* [rad], wrapped
    pub alpha_star: f64,
    /// margin m on |det B| kept by the governed target and its path, > 0
    pub margin: f64,
    /// largest |alpha_g - alpha| while detouring [rad], in (0, pi)
    pub lookahead: f64,
    pub mode: Mode,
}

/// The governed target of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// d_g [m]
    pub d: f64,
    /// alpha_g [rad], wrapped
    pub alpha: f64,
    pub mode: Mode,
}

impl Governor {
    pub fn new(l: f64, d_star: f64, alpha_star: f64, margin: f64, lookahead: f64) -> Self {
        Governor { l, d_star, alpha_star: wrap_angle(alpha_star), margin, lookahead, mode: Mode::Direct }
    }

    /// The distance of the Under detour, l / (1 + 2m).
    pub fn d_under(&self) -> f64 {
        self.l / (1.0 + 2.0 * self.margin)
    }

    /// Whether s q >= `margin` along the straight segment (d0, a0) -> (d1, a1), checked at
    /// points at most 0.02 rad of alpha and 0.01 of l/d apart (both ends included).
    pub fn segment_clear(&self, side: f64, margin: f64, (d0, a0): (f64, f64), (d1, a1): (f64, f64)) -> bool {
        let l = self.l;
        // quick accept: alpha stays within [-pi/2, pi/2] (cos >= 0) on the + side
        if side > 0.0 && l / d0.max(d1) >= margin {
            let (lo, hi) = (a0.min(a1), a0.max(a1));
            let shift = TAU * ((lo + PI) / TAU).floor();
            if lo - shift >= -0.5 * PI && hi - shift <= 0.5 * PI {
                return true;
            }
        }
        let steps = ((a1 - a0).abs() / 0.02 + (l / d0 - l / d1).abs() / 0.01).ceil().clamp(1.0, 2000.0) as usize;
        (0..=steps).all(|i| {
            let t = i as f64 / steps as f64;
            side * q(l, d0 + t * (d1 - d0), a0 + t * (a1 - a0)) >= margin
        })
    }

    /// One sample: the governed target for the measured (d, alpha).
    pub fn target(&mut self, rel: RelativeState) -> Target {
        let (l, m) = (self.l, self.margin);
        let (d, a) = (rel.d, rel.alpha);
        let r = (self.d_star, self.alpha_star);
        let direct = Target { d: r.0, alpha: r.1, mode: Mode::Direct };
        let q_r = q(l, r.0, r.1);
        let side = if q_r >= 0.0 { 1.0 } else { -1.0 };
        if q_r.abs() < m || side * q(l, d, a) < m {
            self.mode = Mode::Direct;
            return direct;
        }
        let delta = wrap_angle(r.1 - a); // the short way, in (-pi, pi]
        let needed = if self.mode == Mode::Direct { m } else { 2.0 * m };
        if self.segment_clear(side, needed, (d, a), (r.0, a + delta)) {
            self.mode = Mode::Direct;
            return direct;
        }
        let sign = if delta >= 0.0 { 1.0 } else { -1.0 };
        if self.mode != Mode::Under {
            let long = delta - sign * TAU;
            if self.segment_clear(side, m, (d, a), (r.0, a + long)) {
                let t = (self.lookahead / long.abs()).min(1.0);
                let g = (d + t * (r.0 - d), wrap_angle(a + t * long));
                if side * q(l, g.0, g.1) >= m {
                    self.mode = Mode::Long;
                    return Target { d: g.0, alpha: g.1, mode: Mode::Long };
                }
            }
        }
        if side < 0.0 {
            // no region without a singular bearing on this side: go straight
            self.mode = Mode::Direct;
            return direct;
        }
        self.mode = Mode::Under;
        let d_u = self.d_under();
        let swing = if d <= l / (1.0 + m) { sign * delta.abs().min(self.lookahead) } else { 0.0 };
        Target { d: d_u, alpha: wrap_angle(a + swing), mode: Mode::Under }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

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
        assert_eq!((t.d, t.alpha, t.mode), (0.3, FRAC_PI_2, Mode::Direct));
    }

    #[test]
    fn long_way_round_when_the_short_path_crosses() {
        let mut g = governor();
        // alpha = -1.8 at d = 0.3: front side (q = cos(-1.8) + 0.367 = 0.14); the short way
        // to pi/2 goes through -pi (q = -0.63): the long way through 0 is taken
        let t = g.target(RelativeState::new(0.3, -1.8));
        assert_eq!(t.mode, Mode::Long);
        assert!((t.alpha - (-0.8)).abs() < 1e-12, "alpha_g = {}", t.alpha);
        assert!(q(L, t.d, t.alpha) >= 0.05);
    }

    #[test]
    fn under_the_tip_when_neither_way_is_clear() {
        let mut g = governor();
        // d = 0.12, alpha = 2.6: q = cos 2.6 + 0.917 = 0.06 (front side, just); the short
        // way (alpha down to pi/2 while d grows to 0.3) meets the singular bearing, the long
        // way passes alpha = pi at d > l/(1 + m)
        let rel = RelativeState::new(0.12, 2.6);
        let t = g.target(rel);
        assert_eq!(t.mode, Mode::Under);
        assert_eq!(t.d, g.d_under());
        assert_eq!(t.alpha, 2.6); // first reduce d
        let t = g.target(RelativeState::new(0.1, 2.6));
        assert_eq!(t.mode, Mode::Under);
        assert!((t.alpha - 1.6).abs() < 1e-12, "alpha_g = {}", t.alpha); // then swing alpha at d_u
    }

    #[test]
    fn back_side_states_go_direct() {
        let mut g = governor();
        // alpha = pi, d = 0.5: q = -1 + 0.22 < 0, a crossing cannot be avoided
        let t = g.target(RelativeState::new(0.5, PI));
        assert_eq!(t.mode, Mode::Direct);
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
                if t.mode == Mode::Direct {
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
}
