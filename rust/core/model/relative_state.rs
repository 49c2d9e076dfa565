//! The relative state between a follower and its leader, eta = (d, alpha) (paper eqs. 7-8),
//! and the matrices of its kinematics eta' = A u_L - B u_F (eq. 13 as corrected in
//! docs/model.md).

use crate::lane::Real;
use crate::math::{atan2, sin_cos, wrap_angle};
use crate::model::kinematics::{Heading, M2, Mat2, V2, mul};

/// Front points closer than this [m] count as coincident: (d, alpha) is undefined there.
pub const COINCIDENT_DISTANCE: f64 = 1e-9;

/// eta = (d, alpha) and what the controllers reuse from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeState<R = f64> {
    /// distance between the front points [m] (eq. 7)
    pub d: R,
    /// heading angle alpha = wrap(theta_F - atan2(dy, dx)) [rad] (eq. 8)
    pub alpha: R,
    /// sin alpha (from the geometry, see [`relative_state`])
    pub sin_alpha: R,
    /// cos alpha
    pub cos_alpha: R,
}

impl<R: Real> RelativeState<R> {
    /// (d, alpha) given directly; sin/cos computed from alpha.
    #[inline(always)]
    pub fn new(d: R, alpha: R) -> Self {
        let (sin_alpha, cos_alpha) = sin_cos(alpha);
        RelativeState { d, alpha, sin_alpha, cos_alpha }
    }

    /// Lanes where (d, alpha) is undefined: d NaN or below [`COINCIDENT_DISTANCE`].
    #[inline(always)]
    pub fn undefined(&self) -> R::Mask {
        self.d.is_nan() | self.d.lt(R::splat(COINCIDENT_DISTANCE))
    }
}

/// Eqs. (7)-(8): (d, alpha) from the two front points and the follower's heading theta_F
/// (its sin/cos at hand). sin/cos of alpha come from the geometry rather than more
/// trigonometry: with beta = atan2(dy, dx), cos beta = dx/d and sin beta = dy/d, so
/// alpha = theta_F - beta gives sin alpha = sin theta_F cos beta - cos theta_F sin beta and
/// cos alpha = cos theta_F cos beta + sin theta_F sin beta.
///
/// Where the front points coincide d is 0 and the rest NaN: the caller checks
/// [`RelativeState::undefined`] before using it.
#[inline(always)]
pub fn relative_state<R: Real>(
    chi_leader: V2<R>,
    chi_follower: V2<R>,
    theta_follower: R,
    heading: Heading<R>,
) -> RelativeState<R> {
    let dx = chi_leader[0] - chi_follower[0];
    let dy = chi_leader[1] - chi_follower[1];
    let d = (dx * dx + dy * dy).sqrt();
    let inverse = R::one() / d;
    let (cos_beta, sin_beta) = (dx * inverse, dy * inverse);
    RelativeState {
        d,
        alpha: wrap_angle(theta_follower - atan2(dy, dx)),
        sin_alpha: heading.sin * cos_beta - heading.cos * sin_beta,
        cos_alpha: heading.cos * cos_beta + heading.sin * sin_beta,
    }
}

/// Eq. (13)'s A(phi, d) = [[cos phi, -l sin phi], [-sin(phi)/d, -(l/d) cos phi]] from sin/cos
/// of phi = alpha - theta_F + theta_L (its (2,1) entry without the paper's misprinted factor
/// l).
#[inline(always)]
pub fn a_matrix<R: Real>(phi: Heading<R>, d: R, l: R) -> M2<R> {
    let (s, c) = (phi.sin, phi.cos);
    M2::new(c, -(l * s), -s / d, -(l / d) * c)
}

/// A(phi, d) u_L (eq. 13): what the leader's input does to (d, alpha), from the follower's
/// (d, alpha) and both headings [rad]; the follower's feed-forward adds it to its virtual
/// input.
#[inline(always)]
pub fn leader_term<R: Real>(rel: RelativeState<R>, theta_follower: R, theta_leader: R, u_leader: V2<R>, l: R) -> V2<R> {
    let phi = Heading::of(rel.alpha - theta_follower + theta_leader);
    mul(a_matrix(phi, rel.d, l), u_leader)
}

/// Eq. (13)'s B(alpha, d) times d, from sin/cos of alpha:
/// d B = [[d cos alpha, -l d sin alpha], [-sin alpha, -d - l cos alpha]].
///
/// This is B as the code states it, once: B's entries grow like 1/d as d -> 0 where d B's
/// stay finite, so the law's inverse is taken from d B ([`scaled_adjugate_b`]), and B itself
/// is d B / d ([`b_matrix`]).
#[inline(always)]
pub fn scaled_b<R: Real>(sin_alpha: R, cos_alpha: R, d: R, l: R) -> M2<R> {
    M2::new(d * cos_alpha, -(l * d * sin_alpha), -sin_alpha, -d - l * cos_alpha)
}

/// d adj(B) and d det B = -(d cos alpha + l), both from [`scaled_b`], from sin/cos of alpha.
///
/// adj(d B) = d adj(B) takes its entries by swapping and negating d B's (exact); and since
/// det(d B) = d^2 det B = -d (d cos alpha + l) (sin^2 + cos^2 = 1), d det B is -(d B_11 + l).
/// Scaling by d keeps both finite as d -> 0, where adj(B) and det B each grow like 1/d but
/// their ratio B^-1 stays bounded.
#[inline(always)]
pub fn scaled_adjugate_b<R: Real>(sin_alpha: R, cos_alpha: R, d: R, l: R) -> (M2<R>, R) {
    let db = scaled_b(sin_alpha, cos_alpha, d, l);
    let adj = M2::new(db[(1, 1)], -db[(0, 1)], -db[(1, 0)], db[(0, 0)]);
    (adj, -(db[(0, 0)] + l))
}

/// Eq. (13)'s B(alpha, d) = [[cos a, -l sin a], [-sin(a)/d, -1 - (l/d) cos a]], from sin/cos
/// of alpha: [`scaled_b`] divided by d (so within a rounding or two of the closed form, not
/// its bits).
#[inline(always)]
pub fn b_matrix<R: Real>(sin_alpha: R, cos_alpha: R, d: R, l: R) -> M2<R> {
    scaled_b(sin_alpha, cos_alpha, d, l).map(|x| x / d)
}

/// det B = -(cos alpha + l/d), as the singularity policy computes it: d det B of
/// [`scaled_adjugate_b`] divided by d. Zero exactly where d cos alpha = -l.
#[inline(always)]
pub fn det_b<R: Real>(sin_alpha: R, cos_alpha: R, d: R, l: R) -> R {
    scaled_adjugate_b(sin_alpha, cos_alpha, d, l).1 / d
}

/// The exact B^-1 = adj(B) / det B (docs/model.md), from sin/cos of alpha, or `None` on the
/// singular set.
pub fn b_inverse(sin_alpha: f64, cos_alpha: f64, d: f64, l: f64) -> Option<Mat2> {
    let (adj, det_scaled) = scaled_adjugate_b(sin_alpha, cos_alpha, d, l);
    // adj times 1/det, as the singularity policy computes it above its threshold
    (det_scaled != 0.0).then(|| adj * (1.0 / det_scaled))
}

/// Eq. (13): eta' = (d', alpha') = A u_L - B u_F, from the follower's (d, alpha) (with sin/cos
/// of alpha), both headings [rad] and both inputs.
#[inline(always)]
pub fn relative_rate<R: Real>(
    rel: RelativeState<R>,
    theta_leader: R,
    theta_follower: R,
    u_leader: V2<R>,
    u_follower: V2<R>,
    l: R,
) -> V2<R> {
    let b = b_matrix(rel.sin_alpha, rel.cos_alpha, rel.d, l);
    leader_term(rel, theta_follower, theta_leader, u_leader, l) - mul(b, u_follower)
}

/// `yes` in the lanes of `mask`, else `no`.
#[inline(always)]
pub fn select_relative<R: Real>(mask: R::Mask, yes: RelativeState<R>, no: RelativeState<R>) -> RelativeState<R> {
    RelativeState {
        d: R::select(mask, yes.d, no.d),
        alpha: R::select(mask, yes.alpha, no.alpha),
        sin_alpha: R::select(mask, yes.sin_alpha, no.sin_alpha),
        cos_alpha: R::select(mask, yes.cos_alpha, no.cos_alpha),
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use std::f64::consts::{PI, TAU};

    use super::*;
    use crate::lane::F64x4;
    use crate::model::kinematics::{Pose, Vec2, front_point};
    use crate::model::plant::{StageScratch, advance_unicycles};

    fn rel_of(chi_l: Vec2, chi_f: Vec2, theta: f64) -> RelativeState {
        relative_state(chi_l, chi_f, theta, Heading::of(theta))
    }

    /// B's closed form of docs/model.md, with the standard library's sin/cos.
    fn b_closed_form(alpha: f64, d: f64, l: f64) -> Mat2 {
        let (s, c) = alpha.sin_cos();
        Mat2::new(c, -l * s, -s / d, -1.0 - (l / d) * c)
    }

    #[test]
    fn b_inverse_inverts_and_det_matches_closed_form() {
        let l = 0.11;
        for i in 0..40 {
            for j in 0..40 {
                let alpha = -PI + (i as f64 + 0.5) * TAU / 40.0;
                let d = 0.02 + 0.03 * j as f64;
                let (s, c) = alpha.sin_cos();
                let b = b_matrix(s, c, d, l);
                // d B / d is the closed form to a few roundings of entries up to 1 + l/d
                let scale = 1.0 + l / d;
                assert!((b - b_closed_form(alpha, d, l)).abs().max() <= 4.0 * f64::EPSILON * scale, "{alpha} {d}");
                assert!((b.determinant() - det_b(s, c, d, l)).abs() < 1e-12);
                assert!((det_b(s, c, d, l) + (c + l / d)).abs() <= 2.0 * f64::EPSILON * scale);
                if det_b(s, c, d, l).abs() > 1e-6 {
                    let inv = b_inverse(s, c, d, l).unwrap();
                    let err = (b * inv - Mat2::identity()).abs().max();
                    assert!(err < 1e-9 / det_b(s, c, d, l).abs(), "alpha {alpha} d {d}: {err}");
                }
            }
        }
    }

    #[test]
    fn b_is_a_at_alpha_less_one_in_its_last_entry() {
        // eq. (13): B(alpha, d) = A(alpha, d) - [[0, 0], [0, 1]] (the follower's own turn
        // rate enters alpha' once more): two functions, one check of both
        for k in 0..200 {
            let (alpha, d, l) = (-3.1 + 0.031 * k as f64, 0.05 + 0.01 * k as f64, 0.11);
            let (s, c) = alpha.sin_cos();
            let a = a_matrix(Heading { sin: s, cos: c }, d, l);
            let b = b_matrix(s, c, d, l);
            let gap = a - b - Mat2::new(0.0, 0.0, 0.0, 1.0);
            assert!(gap.abs().max() <= 4.0 * f64::EPSILON * (1.0 + l / d), "alpha {alpha} d {d}: {gap}");
        }
    }

    #[test]
    fn the_leader_term_is_a_times_u_and_lanes_are_runs() {
        let rel = RelativeState::new(0.4, 1.2);
        let (theta_f, theta_l, u) = (0.3, -2.0, Vec2::new(0.25, -0.8));
        let phi = Heading::of(rel.alpha - theta_f + theta_l);
        assert_eq!(leader_term(rel, theta_f, theta_l, u, 0.11), mul(a_matrix(phi, rel.d, 0.11), u));
        let lanes = RelativeState::new(F64x4([0.4, 0.2, 1.5, 0.05]), F64x4([1.2, -3.0, 0.0, 2.5]));
        let (tf, tl) = (F64x4([0.3, 9.0, -1.0, 0.0]), F64x4([-2.0, 0.1, 0.2, 40.0]));
        let ul = V2::new(F64x4([0.25, 0.0, -1.0, 0.3]), F64x4([-0.8, 2.0, 0.1, 0.0]));
        let uf = V2::new(F64x4([0.1, 0.2, 0.3, 0.4]), F64x4([1.0, -1.0, 0.5, 0.0]));
        let rate = relative_rate(lanes, tl, tf, ul, uf, F64x4::splat(0.11));
        for j in 0..4 {
            let one = RelativeState::new(lanes.d.0[j], lanes.alpha.0[j]);
            let (ul, uf) = (Vec2::new(ul[0].0[j], ul[1].0[j]), Vec2::new(uf[0].0[j], uf[1].0[j]));
            let alone = relative_rate(one, tl.0[j], tf.0[j], ul, uf, 0.11);
            assert_eq!([rate[0].0[j].to_bits(), rate[1].0[j].to_bits()], [alone[0].to_bits(), alone[1].to_bits()]);
        }
    }

    #[test]
    fn relative_rate_matches_finite_differences() {
        // eq. (13) against central differences of eqs. (7)-(8) along eq. (1).
        let l = 0.11;
        let (u_l, u_f) = (Vec2::new(0.2, 0.5), Vec2::new(-0.1, 1.3));
        let pl = Pose::new(0.4, 0.3, 1.1);
        let pf = Pose::new(0.1, -0.2, -2.0);
        let chi = |p: Pose| front_point(p, l, Heading::of(p.theta));
        let eta = |h: f64| {
            // the plant's own RK4 in 100 micro-steps: exact to far below the difference's error
            let mut poses = [pl, pf];
            let mut start = poses.map(|p| Heading::of(p.theta));
            advance_unicycles(&mut poses, &[u_l, u_f], h, 100, &mut start, &mut StageScratch::default());
            rel_of(chi(poses[0]), chi(poses[1]), poses[1].theta)
        };
        let h = 1e-5;
        let (p, m) = (eta(h), eta(-h));
        let fd = Vec2::new((p.d - m.d) / (2.0 * h), wrap_angle(p.alpha - m.alpha) / (2.0 * h));
        let rel = rel_of(chi(pl), chi(pf), pf.theta);
        let analytic = relative_rate(rel, pl.theta, pf.theta, u_l, u_f, l);
        assert!((fd - analytic).norm() < 1e-7, "fd {fd} analytic {analytic}");
    }

    #[test]
    fn geometric_sin_cos_of_alpha_match_the_trigonometric_ones() {
        for k in 0..500 {
            let chi_l = Vec2::new((k as f64 * 0.37).sin(), (k as f64 * 0.11).cos());
            let chi_f = Vec2::new(0.2, -0.1);
            let theta = -20.0 + 0.08 * k as f64;
            let r = rel_of(chi_l, chi_f, theta);
            assert!((r.sin_alpha - r.alpha.sin()).abs() < 1e-14);
            assert!((r.cos_alpha - r.alpha.cos()).abs() < 1e-14);
        }
    }

    #[test]
    fn coincident_front_points_are_undefined() {
        let chi = Vec2::new(0.3, 0.4);
        assert!(rel_of(chi, chi, 0.0).undefined());
        assert!(rel_of(chi, chi + Vec2::new(1e-10, 0.0), 0.0).undefined());
        assert!(!rel_of(chi, chi + Vec2::new(1e-8, 0.0), 0.0).undefined());
        assert!(rel_of(chi, Vec2::new(f64::NAN, 0.0), 0.0).undefined());
    }
}
