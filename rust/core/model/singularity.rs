//! The singularity policy of the follower's law u_F = B^-1 (Lambda sigma + nu) (eq. 23).
//!
//! B is singular where cos alpha = -l/d (docs/model.md), and a transient that crosses that
//! bearing makes the exact law unbounded. The policy here is a *determinant-damped inverse*:
//!
//! ```text
//!   |det B| >= delta:  B^-1            = adj(B) / det B                  (exact, eq. 23)
//!   |det B| <  delta:  B^-1_delta      = adj(B) * det B / delta^2
//! ```
//!
//! that is, 1/det is replaced by det/delta^2 inside the threshold. Properties (tested):
//! - above the threshold it *is* the exact inverse, so runs that stay away from the singular
//!   set agree with any exact implementation to round-off;
//! - it is continuous in (alpha, d), also across det B = 0 (no sign jump when the follower
//!   crosses the singular bearing), and at |det B| = delta it meets the exact inverse;
//! - its gain is bounded: |1/det| <= 1/delta, so u_F stays finite and bounded by
//!   |adj(B)| |Lambda sigma + nu| / delta;
//! - on the singular set itself it commands u_F = 0: the follower waits while the leader's
//!   motion (or its own drift) carries alpha off the singular bearing. The price: within the
//!   band the sliding variable is not driven as the law intends and the integrators of e and
//!   nu keep integrating (see docs/singularity.md).

use crate::lane::{Mask, Real};
use crate::model::kinematics::M2;
use crate::model::relative_state::scaled_adjugate_b;

/// What the policy computed at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecouplingInverse<R: Real = f64> {
    /// the matrix that multiplies (Lambda sigma + nu)
    pub matrix: M2<R>,
    /// det B = -(cos alpha + l/d) at this sample (recorded at every sample)
    pub det_b: R,
    /// lanes where |det B| < delta, i.e. the damped inverse replaced the exact one
    pub engaged: R::Mask,
}

/// B^-1 under the determinant-damped policy with threshold `delta` > 0 on |det B|.
///
/// `d` must be positive (the caller has refused coincident front points).
#[inline(always)]
pub fn damped_b_inverse<R: Real>(sin_alpha: R, cos_alpha: R, d: R, l: R, delta: R) -> DecouplingInverse<R> {
    let (adj_scaled, det_scaled) = scaled_adjugate_b(sin_alpha, cos_alpha, d, l);
    let det_b = det_scaled / d;
    let engaged = det_b.abs().lt(delta);
    // exact: adj / det; damped: adj(B) det(B) / delta^2 = (adj_scaled / d) (det_scaled / d)
    // / delta^2, written as adj_scaled times one gain; inside the band d > l / (1 + delta),
    // so d^2 delta^2 is far from zero
    let exact = R::one() / det_scaled;
    let gain = if engaged.any() { R::select(engaged, det_scaled / (d * d * delta * delta), exact) } else { exact };
    let matrix = adj_scaled.map(|a| a * gain);
    DecouplingInverse { matrix, det_b, engaged }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;
    use crate::lane::{F64x4, Mask};
    use crate::math::sin_cos;
    use crate::model::kinematics::Mat2;
    use crate::model::relative_state::{b_inverse, b_matrix, det_b};

    const L: f64 = 0.11;
    const DELTA: f64 = 0.05;

    fn inv(alpha: f64, d: f64) -> DecouplingInverse {
        let (s, c) = sin_cos(alpha);
        damped_b_inverse(s, c, d, L, DELTA)
    }

    #[test]
    fn exact_above_threshold() {
        for (alpha, d) in [(std::f64::consts::FRAC_PI_2, 0.3), (0.2, 0.05), (-2.5, 0.8), (2.0, 0.11)] {
            let (p, (s, c)) = (inv(alpha, d), sin_cos(alpha));
            assert!(!p.engaged);
            assert_eq!(p.det_b, det_b(s, c, d, L));
            assert!((p.det_b + (c + L / d)).abs() < 1e-15);
            let exact = b_inverse(s, c, d, L).unwrap();
            assert!((p.matrix - exact).abs().max() <= 1e-15 * exact.abs().max());
            assert!((b_matrix(s, c, d, L) * p.matrix - Mat2::identity()).abs().max() < 1e-12);
        }
    }

    #[test]
    fn continuous_and_bounded_across_the_singular_bearing() {
        let d = 0.3;
        let alpha_s = (-L / d).acos();
        let mut prev = inv(alpha_s - 0.2, d).matrix;
        let n = 20000;
        for k in 1..=n {
            let alpha = alpha_s - 0.2 + 0.4 * k as f64 / n as f64;
            let p = inv(alpha, d);
            assert!(p.matrix.iter().all(|v| v.is_finite()));
            // |gain| <= 1/delta times the largest adj(B) entry bound max(1 + l/d, 1/d)
            assert!(p.matrix.abs().max() <= (1.0 + L / d).max(1.0 / d) / DELTA + 1e-12);
            // no jumps: Lipschitz in alpha with a constant of order |adj| / delta^2 (a sign
            // jump of the gain at det = 0 would be 2 |adj| / delta, a thousand times more)
            let step = 0.4 / n as f64;
            let lipschitz = 2.0 * (1.0 + L / d).max(1.0 / d) / (DELTA * DELTA);
            assert!((p.matrix - prev).abs().max() <= lipschitz * step, "jump at alpha {alpha}");
            prev = p.matrix;
        }
        assert!(inv(alpha_s, d).matrix.abs().max() < 1e-12);
    }

    #[test]
    fn lanes_take_each_branch_per_lane() {
        let alphas = [1.0, (-L / 0.3f64).acos(), -2.5, (-L / 0.3f64).acos() + 0.01];
        let ds = [0.3, 0.3, 0.8, 0.3];
        let (s, c) = sin_cos(F64x4(alphas));
        let lanes = damped_b_inverse(s, c, F64x4(ds), F64x4::splat(L), F64x4::splat(DELTA));
        for j in 0..4 {
            let one = inv(alphas[j], ds[j]);
            assert_eq!(lanes.engaged.lane(j), one.engaged, "lane {j}");
            assert_eq!(lanes.det_b.0[j].to_bits(), one.det_b.to_bits());
            for (a, b) in lanes.matrix.iter().zip(one.matrix.iter()) {
                assert_eq!(a.0[j].to_bits(), b.to_bits());
            }
        }
        assert!(lanes.engaged.any() && !lanes.engaged.all());
    }
}
