//! The "crossing" strategy of the follower's law for the singular bearing
//! (docs/robustness.md): inside the band |det B| < delta, damp only the direction that B
//! cannot produce, and deliver the rest of the virtual input w = Lambda sigma + nu in full.
//!
//! The paper's policy (crate::model::singularity) multiplies the whole inverse by
//! kappa = det(B)^2 / delta^2, so on the singular set the follower stops (u = 0) even where
//! w asks for a motion it *can* make. At the set B has rank one: in the follower's frame the
//! leader's front point sits level with the follower's axle, the follower cannot move it
//! sideways, but it can move it along its own heading, which is exactly across the set.
//!
//! With velocities in m/s on both sides, the normalised matrix
//!
//! ```text
//!   B_n = diag(1, d) B diag(1, 1/l) = [[ cos a,  -sin a       ],
//!                                      [ -sin a, -d/l - cos a ]]
//! ```
//!
//! is symmetric (input (v, l omega), output (d', d alpha')). Its eigenvalues are
//! lambda_{1,2} = -d/(2l) -+ r with r = sqrt((cos a + d/(2l))^2 + sin^2 a); lambda_1, the
//! larger in magnitude, has |lambda_1| >= 1 everywhere, and lambda_2 = 0 on the set. With
//! P_1 the orthogonal projector on lambda_1's eigenvector x, B_n^-1 = P_1/lambda_1 +
//! P_2/lambda_2, and inside the band
//!
//! ```text
//!   B_n^-1_cross = P_1/lambda_1 + kappa P_2/lambda_2 = kappa B_n^-1 + (1 - kappa) P_1/lambda_1
//!   B^-1_cross   = B^-1_delta + (1 - kappa) diag(1, 1/l) (P_1/lambda_1) diag(1, d)
//! ```
//!
//! where B^-1_delta = kappa B^-1 is the paper's damped inverse. So:
//! - at |det B| = delta (kappa = 1) it is the exact inverse: continuous with the outside,
//!   and outside the band the law is the paper's (this term is not even computed);
//! - the lambda_1 part of w is delivered in full, the lambda_2 part is damped by kappa;
//!   on the set B u = P_1 w (in the normalised metric): the best motion B allows;
//! - the extra term is bounded by |w_n| / |lambda_1| <= |w_n| (w_n = (w_1, d w_2)).

use crate::lane::Real;
use crate::model::kinematics::{M2, V2};
use crate::model::relative_state::RelativeState;

/// lambda_1 and its eigenvector x (not normalised) of B_n at (d, alpha).
#[inline(always)]
fn producible_direction<R: Real>(rel: RelativeState<R>, l: R) -> (V2<R>, R) {
    let (s, c, d) = (rel.sin_alpha, rel.cos_alpha, rel.d);
    let half = R::splat(0.5);
    let h = c + half * d / l;
    let r = (h * h + s * s).sqrt();
    // from whichever row of (B_n - lambda_1 I) x = 0 is better conditioned: (s, h + r) or
    // (r - h, s); never both components zero
    let first = h.ge(R::zero());
    let x = V2::new(R::select(first, s, r - h), R::select(first, h + r, s));
    (x, -(half * d / l) - r)
}

/// The term added to the damped inverse's input inside the band:
/// (1 - kappa) diag(1, 1/l) (P_1 / lambda_1) diag(1, d) w, kappa = det_b^2 / delta^2.
///
/// Only meaningful where the damped inverse is engaged (|det_b| < delta).
#[inline(always)]
pub fn range_term<R: Real>(rel: RelativeState<R>, l: R, det_b: R, delta: R, w: V2<R>) -> V2<R> {
    let (x, lambda_1) = producible_direction(rel, l);
    let kappa = (det_b / delta) * (det_b / delta);
    let norm_squared = x[0] * x[0] + x[1] * x[1];
    let along = (x[0] * w[0] + x[1] * rel.d * w[1]) / (norm_squared * lambda_1);
    let scale = (R::one() - kappa) * along;
    V2::new(scale * x[0], scale * (x[1] / l))
}

/// Pi = diag(1, 1/d) P_1 diag(1, d): the projection, in (d, alpha) coordinates, on the
/// motion B delivers in full inside the band (lambda_1's direction in the normalised
/// metric). The anti-windup of the "robust" law advances z and nu by Pi times their step
/// there (docs/robustness.md).
#[inline(always)]
pub fn producible_projection<R: Real>(rel: RelativeState<R>, l: R) -> M2<R> {
    let (x, _) = producible_direction(rel, l);
    let d = rel.d;
    let n = x[0] * x[0] + x[1] * x[1];
    let (p00, p01, p11) = (x[0] * x[0] / n, x[0] * x[1] / n, x[1] * x[1] / n);
    M2::new(p00, d * p01, p01 / d, p11)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;
    use crate::math::sin_cos;
    use crate::model::kinematics::{Mat2, Vec2, mul};
    use crate::model::relative_state::{b_inverse, b_matrix};
    use crate::model::singularity::damped_b_inverse;

    // the paper's l and a threshold of the policy, as the singularity policy's tests take
    // them (their preambles are alike: each module's tests stand on their own)
    const L: f64 = 0.11;
    const DELTA: f64 = 0.05;

    fn u_cross(rel: RelativeState, w: Vec2) -> Vec2 {
        let inv = damped_b_inverse(rel.sin_alpha, rel.cos_alpha, rel.d, L, DELTA);
        assert!(inv.engaged);
        mul(inv.matrix, w) + range_term(rel, L, inv.det_b, DELTA, w)
    }

    /// B at (d, alpha), from its sin/cos of alpha.
    fn b_of(rel: RelativeState) -> Mat2 {
        b_matrix(rel.sin_alpha, rel.cos_alpha, rel.d, L)
    }

    fn normalised(rel: RelativeState) -> Mat2 {
        Mat2::new(1.0, 0.0, 0.0, rel.d) * b_of(rel) * Mat2::new(1.0, 0.0, 0.0, 1.0 / L)
    }

    #[test]
    fn normalised_b_is_symmetric_with_the_stated_eigenvalues() {
        for (d, a) in [(0.3, 1.9), (0.12, 3.0), (1.2, -1.7), (0.5, 0.4)] {
            let rel = RelativeState::new(d, a);
            let bn = normalised(rel);
            assert!((bn[(0, 1)] - bn[(1, 0)]).abs() < 1e-14);
            let (s, c) = sin_cos(a);
            let h = c + 0.5 * d / L;
            let r = h.hypot(s);
            for lambda in [-0.5 * d / L - r, -0.5 * d / L + r] {
                assert!((bn - Mat2::identity() * lambda).determinant().abs() < 1e-9);
            }
            assert!((0.5 * d / L + r) >= 1.0);
        }
    }

    #[test]
    fn on_the_set_b_u_is_the_producible_part_of_w() {
        for d in [0.12, 0.3, 0.8] {
            let a = (-L / d).acos();
            let rel = RelativeState::new(d, a);
            let b = b_of(rel);
            let dn = Mat2::new(1.0, 0.0, 0.0, d);
            // a w that B can produce (B times something) is delivered exactly
            let w = b * Vec2::new(0.3, -1.0);
            assert!((b * u_cross(rel, w) - w).norm() < 1e-9 * w.norm());
            // any w: in the normalised metric the residual is orthogonal to what is produced
            for w in [Vec2::new(0.4, -0.7), Vec2::new(-1.0, 0.2), Vec2::new(0.0, 1.0)] {
                let u = u_cross(rel, w);
                let produced = dn * (b * u);
                let residual = dn * w - produced;
                assert!(residual.dot(&produced).abs() < 1e-9, "{residual:?} {produced:?}");
            }
        }
    }

    #[test]
    fn meets_the_exact_inverse_at_the_band_edge() {
        let d = 0.3;
        let a = (-(L / d) + DELTA * (1.0 - 1e-12)).acos(); // just inside, det B = -(cos a + l/d)
        let rel = RelativeState::new(d, a);
        let inv = damped_b_inverse(rel.sin_alpha, rel.cos_alpha, d, L, DELTA);
        assert!(inv.engaged);
        let w = Vec2::new(0.2, 0.3);
        let exact = b_inverse(rel.sin_alpha, rel.cos_alpha, d, L).unwrap() * w;
        assert!((u_cross(rel, w) - exact).norm() < 1e-8 * exact.norm());
    }

    #[test]
    fn gain_is_bounded_in_the_band() {
        let mut worst: f64 = 0.0;
        for i in 0..2000 {
            let d = 0.1 + 1.4 * (i as f64 / 2000.0);
            if L / d > 1.0 + DELTA {
                continue;
            }
            for k in -20..=20 {
                let q = DELTA * k as f64 / 21.0; // cos a + l/d inside the band
                let c = q - L / d;
                if c.abs() > 1.0 {
                    continue;
                }
                let rel = RelativeState::new(d, c.acos());
                let w = Vec2::new(1.0, 0.0);
                let inv = damped_b_inverse(rel.sin_alpha, rel.cos_alpha, d, L, DELTA);
                let extra = range_term(rel, L, inv.det_b, DELTA, w);
                worst = worst.max(Vec2::new(extra[0], L * extra[1]).norm());
            }
        }
        assert!(worst <= 1.0 + 1e-12, "largest |(v, l omega)| per unit w: {worst}");
    }

    #[test]
    fn the_projection_keeps_exactly_what_b_delivers_on_the_set() {
        for d in [0.12, 0.3, 0.8] {
            let a = (-L / d).acos();
            let rel = RelativeState::new(d, a);
            let pi = producible_projection(rel, L);
            assert!((pi * pi - pi).norm() < 1e-12); // a projection
            // its range is B's: a w that B produces is kept, and Pi w is delivered in full
            let w = b_of(rel) * Vec2::new(-0.2, 0.9);
            assert!((pi * w - w).norm() < 1e-12 * w.norm());
            let v = Vec2::new(0.3, 0.4);
            let pv = pi * v;
            assert!((b_of(rel) * u_cross(rel, pv) - pv).norm() < 1e-9);
        }
    }
}
