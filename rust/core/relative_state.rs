//! The relative state between follower and leader, eta = (d, alpha) (paper eqs. 7-8), and
//! the matrices of its kinematics eta' = A u_L - B u_F (eq. 13 as corrected in MODEL.md).

use std::f64::consts::{PI, TAU};

use crate::error::{Error, Result};
use crate::kinematics::{Mat2, Vec2};

/// Front points closer than this [m] count as coincident: (d, alpha) is undefined there.
pub const COINCIDENT_DISTANCE: f64 = 1e-9;

/// Wraps an angle to (-pi, pi].
///
/// Angles already in range are returned unchanged (bit for bit), so wrapping never adds
/// round-off to the usual case. Others (a heading that has turned many times) are reduced by
/// a whole number of turns computed with floor, which is much cheaper than `rem_euclid`'s
/// fmod in the hot loop and differs from it by round-off only.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let r = a - TAU * ((a + PI) / TAU).floor(); // [-pi, pi) up to round-off
    if r <= -PI {
        r + TAU
    } else if r > PI {
        r - TAU
    } else {
        r
    }
}

/// eta = (d, alpha) and what the controllers reuse from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeState {
    /// distance between the front points [m] (eq. 7)
    pub d: f64,
    /// heading angle alpha = wrap(theta_F - atan2(dy, dx)) [rad] (eq. 8)
    pub alpha: f64,
    /// sin alpha (from the geometry, see [`relative_state_sc`])
    pub sin_alpha: f64,
    /// cos alpha
    pub cos_alpha: f64,
}

impl RelativeState {
    /// (d, alpha) given directly; sin/cos computed from alpha.
    pub fn new(d: f64, alpha: f64) -> Self {
        let (sin_alpha, cos_alpha) = alpha.sin_cos();
        RelativeState { d, alpha, sin_alpha, cos_alpha }
    }
}

/// Whether (d, alpha) is defined at distance d [m]: a NaN distance is non-finite, one
/// below [`COINCIDENT_DISTANCE`] means coincident front points (`t` [s] is for the message).
///
/// # Errors
/// [`Error::NonFinite`] or [`Error::CoincidentFrontPoints`].
#[inline]
pub fn check_distance(d: f64, t: f64) -> Result<()> {
    if d.is_nan() {
        return Err(Error::NonFinite { quantity: "the distance between the front points", t });
    }
    if d < COINCIDENT_DISTANCE {
        return Err(Error::CoincidentFrontPoints { t, d });
    }
    Ok(())
}

/// Eqs. (7)-(8): (d, alpha) from the two front points and the follower's heading.
///
/// # Errors
/// [`Error::CoincidentFrontPoints`] where d < [`COINCIDENT_DISTANCE`] (`t` is for the message).
#[inline]
pub fn relative_state(chi_leader: Vec2, chi_follower: Vec2, theta_follower: f64, t: f64) -> Result<RelativeState> {
    let (s, c) = theta_follower.sin_cos();
    relative_state_sc(chi_leader, chi_follower, theta_follower, s, c, t)
}

/// [`relative_state`] with sin/cos of theta_F at hand. sin/cos of alpha come from the
/// geometry rather than more trigonometry: with beta = atan2(dy, dx), cos beta = dx/d and
/// sin beta = dy/d, so alpha = theta_F - beta gives
/// sin alpha = sin theta_F cos beta - cos theta_F sin beta and
/// cos alpha = cos theta_F cos beta + sin theta_F sin beta.
#[inline]
pub fn relative_state_sc(
    chi_leader: Vec2,
    chi_follower: Vec2,
    theta_follower: f64,
    sin_theta: f64,
    cos_theta: f64,
    t: f64,
) -> Result<RelativeState> {
    let dx = chi_leader[0] - chi_follower[0];
    let dy = chi_leader[1] - chi_follower[1];
    let d = (dx * dx + dy * dy).sqrt();
    check_distance(d, t)?;
    let (cos_beta, sin_beta) = (dx / d, dy / d);
    Ok(RelativeState {
        d,
        alpha: wrap_angle(theta_follower - crate::math::atan2(dy, dx)),
        sin_alpha: sin_theta * cos_beta - cos_theta * sin_beta,
        cos_alpha: cos_theta * cos_beta + sin_theta * sin_beta,
    })
}

/// Eq. (13)'s A(phi, d) with phi = alpha - theta_F + theta_L (its (2,1) entry without the
/// paper's misprinted factor l).
pub fn a_matrix(phi: f64, d: f64, l: f64) -> Mat2 {
    let (s, c) = phi.sin_cos();
    Mat2::new(c, -l * s, -s / d, -(l / d) * c)
}

/// Eq. (13)'s B(alpha, d) = [[cos a, -l sin a], [-sin(a)/d, -1 - (l/d) cos a]].
pub fn b_matrix(alpha: f64, d: f64, l: f64) -> Mat2 {
    let (s, c) = alpha.sin_cos();
    Mat2::new(c, -l * s, -s / d, -1.0 - (l / d) * c)
}

/// det B = -(cos alpha + l/d); zero exactly on the singular set cos alpha = -l/d.
#[inline]
pub fn det_b(alpha: f64, d: f64, l: f64) -> f64 {
    -(alpha.cos() + l / d)
}

/// d * adj(B) and d * det B, from sin/cos of alpha.
///
/// Scaling by d keeps both finite as d -> 0, where adj(B) and det B each grow like 1/d but
/// their ratio B^-1 stays bounded.
#[inline]
pub fn scaled_adjugate_b(sin_alpha: f64, cos_alpha: f64, d: f64, l: f64) -> (Mat2, f64) {
    let adj = Mat2::new(-d - l * cos_alpha, l * d * sin_alpha, sin_alpha, d * cos_alpha);
    (adj, -(d * cos_alpha + l))
}

/// The exact B^-1 = adj(B) / det B (MODEL.md), or `None` on the singular set.
pub fn b_inverse(alpha: f64, d: f64, l: f64) -> Option<Mat2> {
    let (s, c) = alpha.sin_cos();
    let (adj, det_scaled) = scaled_adjugate_b(s, c, d, l);
    (det_scaled != 0.0).then(|| adj / det_scaled)
}

/// Eq. (13): eta' = (d', alpha') = A u_L - B u_F.
pub fn relative_rate(
    rel: RelativeState,
    theta_leader: f64,
    theta_follower: f64,
    u_leader: Vec2,
    u_follower: Vec2,
    l: f64,
) -> Vec2 {
    let phi = rel.alpha - theta_follower + theta_leader;
    a_matrix(phi, rel.d, l) * u_leader - b_matrix(rel.alpha, rel.d, l) * u_follower
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{Pose, front_point};

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        for k in -2000..2000 {
            let a = k as f64 * 0.0173;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{a} -> {w} is not a whole number of turns away");
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(3.0 * PI), PI);
        assert_eq!(wrap_angle(0.3), 0.3);
    }

    #[test]
    fn b_inverse_inverts_and_det_matches_closed_form() {
        let l = 0.11;
        for i in 0..40 {
            for j in 0..40 {
                let alpha = -PI + (i as f64 + 0.5) * TAU / 40.0;
                let d = 0.02 + 0.03 * j as f64;
                let b = b_matrix(alpha, d, l);
                assert!((b.determinant() - det_b(alpha, d, l)).abs() < 1e-12);
                if det_b(alpha, d, l).abs() > 1e-6 {
                    let inv = b_inverse(alpha, d, l).unwrap();
                    let err = (b * inv - Mat2::identity()).abs().max();
                    assert!(err < 1e-9 / det_b(alpha, d, l).abs(), "alpha {alpha} d {d}: {err}");
                }
            }
        }
    }

    #[test]
    fn relative_rate_matches_finite_differences() {
        // eq. (13) against central differences of eqs. (7)-(8) along eq. (1).
        let l = 0.11;
        let (u_l, u_f) = (Vec2::new(0.2, 0.5), Vec2::new(-0.1, 1.3));
        let pl = Pose::new(0.4, 0.3, 1.1);
        let pf = Pose::new(0.1, -0.2, -2.0);
        let eta = |h: f64| {
            // the plant's own RK4 in micro-steps: exact to far below the difference's error
            let steps = 100;
            let (mut a, mut b) = (pl, pf);
            for _ in 0..steps {
                a = crate::plant::rk4_unicycle(a, u_l, h / steps as f64);
                b = crate::plant::rk4_unicycle(b, u_f, h / steps as f64);
            }
            relative_state(front_point(a, l), front_point(b, l), b.theta, 0.0).unwrap()
        };
        let h = 1e-5;
        let (p, m) = (eta(h), eta(-h));
        let fd = Vec2::new((p.d - m.d) / (2.0 * h), wrap_angle(p.alpha - m.alpha) / (2.0 * h));
        let rel = relative_state(front_point(pl, l), front_point(pf, l), pf.theta, 0.0).unwrap();
        let analytic = relative_rate(rel, pl.theta, pf.theta, u_l, u_f, l);
        assert!((fd - analytic).norm() < 1e-7, "fd {fd} analytic {analytic}");
    }

    #[test]
    fn geometric_sin_cos_of_alpha_match_the_trigonometric_ones() {
        for k in 0..500 {
            let chi_l = Vec2::new((k as f64 * 0.37).sin(), (k as f64 * 0.11).cos());
            let chi_f = Vec2::new(0.2, -0.1);
            let theta = -20.0 + 0.08 * k as f64;
            let r = relative_state(chi_l, chi_f, theta, 0.0).unwrap();
            assert!((r.sin_alpha - r.alpha.sin()).abs() < 1e-14);
            assert!((r.cos_alpha - r.alpha.cos()).abs() < 1e-14);
        }
    }

    #[test]
    fn coincident_front_points_are_an_error() {
        let chi = Vec2::new(0.3, 0.4);
        let err = relative_state(chi, chi, 0.0, 1.5).unwrap_err();
        assert!(matches!(err, Error::CoincidentFrontPoints { .. }));
        assert!(err.to_string().contains("coincide"));
    }
}
