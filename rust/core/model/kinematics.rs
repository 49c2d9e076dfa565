//! Unicycle kinematics and the front point (paper eqs. 1-5; docs/model.md).
//!
//! Poses are those of the axle midpoint: x [m], y [m], theta [rad] (unwrapped, as integrated).
//! Inputs are u = (v [m/s], omega [rad/s]). Everything is generic over the lane type
//! ([`Real`]); sin/cos of a heading are computed once a sample ([`Heading`]) and passed in.

use nalgebra::{Matrix2, Vector2};

use crate::lane::Real;
use crate::math::sin_cos;

/// A 2-vector per lane: positions [m], inputs (v, omega), errors, sliding variables.
pub type V2<R> = Vector2<R>;
/// A 2x2 matrix per lane (nalgebra stores it column-major; `Matrix2::new` takes rows).
pub type M2<R> = Matrix2<R>;
/// One run's 2-vector.
pub type Vec2 = V2<f64>;
/// One run's 2x2 matrix.
pub type Mat2 = M2<f64>;

/// The pose of a robot's axle midpoint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose<R = f64> {
    /// [m]
    pub x: R,
    /// [m]
    pub y: R,
    /// heading [rad], not wrapped (it grows without bound as a robot circles)
    pub theta: R,
}

impl<R: Real> Pose<R> {
    pub const fn new(x: R, y: R, theta: R) -> Self {
        Pose { x, y, theta }
    }

    /// Lane j is `f(j)` = [x, y, theta].
    #[inline(always)]
    pub fn from_lanes(f: impl Fn(usize) -> [f64; 3]) -> Self {
        Pose::new(R::from_lanes(|j| f(j)[0]), R::from_lanes(|j| f(j)[1]), R::from_lanes(|j| f(j)[2]))
    }

    /// Lane j as [x, y, theta].
    #[inline(always)]
    pub fn lane(self, j: usize) -> [f64; 3] {
        [self.x.lane(j), self.y.lane(j), self.theta.lane(j)]
    }

    /// `self + h * rate`, componentwise (the RK4 stages).
    #[inline(always)]
    pub fn add_scaled(self, rate: Pose<R>, h: R) -> Pose<R> {
        Pose::new(self.x + h * rate.x, self.y + h * rate.y, self.theta + h * rate.theta)
    }

    /// `yes` in the lanes of `mask`, else `no`.
    #[inline(always)]
    pub fn select(mask: R::Mask, yes: Pose<R>, no: Pose<R>) -> Pose<R> {
        Pose::new(R::select(mask, yes.x, no.x), R::select(mask, yes.y, no.y), R::select(mask, yes.theta, no.theta))
    }

    /// Lanes whose three coordinates are finite.
    #[inline(always)]
    pub fn is_finite(self) -> R::Mask {
        self.x.is_finite() & self.y.is_finite() & self.theta.is_finite()
    }
}

impl Pose<f64> {
    pub fn from_array(a: [f64; 3]) -> Self {
        Pose::new(a[0], a[1], a[2])
    }

    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.theta]
    }
}

/// sin and cos of a heading, computed once and shared by everything that needs them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heading<R = f64> {
    pub sin: R,
    pub cos: R,
}

impl<R: Real> Heading<R> {
    /// The heading of angle theta [rad].
    #[inline(always)]
    pub fn of(theta: R) -> Self {
        let (sin, cos) = sin_cos(theta);
        Heading { sin, cos }
    }

    #[inline(always)]
    pub fn from_pair((sin, cos): (R, R)) -> Self {
        Heading { sin, cos }
    }
}

/// Eq. (1): the unicycle's rate (x', y', theta') = (v cos theta, v sin theta, omega).
#[inline(always)]
pub fn unicycle_rate<R: Real>(heading: Heading<R>, u: V2<R>) -> Pose<R> {
    Pose::new(u[0] * heading.cos, u[0] * heading.sin, u[1])
}

/// Eq. (3): the front point chi = (x + l cos theta, y + l sin theta) [m].
#[inline(always)]
pub fn front_point<R: Real>(pose: Pose<R>, l: R, heading: Heading<R>) -> V2<R> {
    V2::new(pose.x + l * heading.cos, pose.y + l * heading.sin)
}

/// Eq. (5): the decoupling matrix A_l(theta) = [[cos, -l sin], [sin, l cos]], chi' = A_l u (eq. 4).
#[inline(always)]
pub fn a_l<R: Real>(l: R, heading: Heading<R>) -> M2<R> {
    let (s, c) = (heading.sin, heading.cos);
    M2::new(c, -(l * s), s, l * c)
}

/// A_l(theta)^-1 w = (cos w0 + sin w1, (cos w1 - sin w0) / l), one division: the inverse
/// of eq. (5) as the leader's law (eq. 32) applies it. det A_l = l > 0, so it always exists.
#[inline(always)]
pub fn a_l_inv_times<R: Real>(l: R, heading: Heading<R>, w: V2<R>) -> V2<R> {
    let (s, c) = (heading.sin, heading.cos);
    V2::new(c * w[0] + s * w[1], (c * w[1] - s * w[0]) / l)
}

/// A_l(theta)^-1 = [[cos, sin], [-sin/l, cos/l]]: the columns of [`a_l_inv_times`] on the
/// unit vectors (exact: a product with 1 or 0 and a sum with 0 round nothing).
#[inline(always)]
pub fn a_l_inv<R: Real>(l: R, heading: Heading<R>) -> M2<R> {
    let (e0, e1) = (V2::new(R::one(), R::zero()), V2::new(R::zero(), R::one()));
    M2::from_columns(&[a_l_inv_times(l, heading, e0), a_l_inv_times(l, heading, e1)])
}

/// The product m v of a 2x2 matrix and a 2-vector, row by row: (m00 v0 + m01 v1, ...).
#[inline(always)]
pub fn mul<R: Real>(m: M2<R>, v: V2<R>) -> V2<R> {
    V2::new(m[(0, 0)] * v[0] + m[(0, 1)] * v[1], m[(1, 0)] * v[0] + m[(1, 1)] * v[1])
}

/// `yes` in the lanes of `mask`, else `no`, per component.
#[inline(always)]
pub fn select2<R: Real>(mask: R::Mask, yes: V2<R>, no: V2<R>) -> V2<R> {
    V2::new(R::select(mask, yes[0], no[0]), R::select(mask, yes[1], no[1]))
}

/// The Euclidean norm sqrt(v0^2 + v1^2).
#[inline(always)]
pub fn norm<R: Real>(v: V2<R>) -> R {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// Lanes where both components are finite.
#[inline(always)]
pub fn is_finite2<R: Real>(v: V2<R>) -> R::Mask {
    v[0].is_finite() & v[1].is_finite()
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    #[test]
    fn a_l_inverse_is_inverse_and_det_is_l() {
        for k in 0..50 {
            let theta = -7.0 + 0.29 * k as f64;
            let l = 0.05 + 0.01 * k as f64;
            let h = Heading::of(theta);
            let prod = a_l(l, h) * a_l_inv(l, h);
            assert!((prod - Mat2::identity()).abs().max() < 1e-14, "{prod}");
            assert!((a_l(l, h).determinant() - l).abs() < 1e-15);
        }
    }

    #[test]
    fn a_l_inverse_is_the_closed_form() {
        for k in 0..50 {
            let (theta, l) = (-3.0 + 0.13 * k as f64, 0.11);
            let (h, (s, c)) = (Heading::of(theta), theta.sin_cos());
            let closed = Mat2::new(c, s, -s / l, c / l);
            assert!((a_l_inv(l, h) - closed).abs().max() <= 2.0 * f64::EPSILON / l, "{theta}");
        }
    }

    #[test]
    fn a_l_inverse_times_a_vector_is_the_matrix_product() {
        for k in 0..50 {
            let (h, w) = (Heading::of(-3.0 + 0.13 * k as f64), Vec2::new(0.3 - 0.02 * k as f64, 1.1));
            assert!((a_l_inv_times(0.11, h, w) - a_l_inv(0.11, h) * w).norm() < 1e-13);
        }
    }

    #[test]
    fn front_point_velocity_matches_finite_difference() {
        // chi' = A_l(theta) u (eq. 4): check against a central difference of eq. (3)
        // along the exact flow of eq. (1) for constant u (an arc).
        let u = Vec2::new(0.3, -0.7);
        let l = 0.11;
        let pose = Pose::new(0.2, -0.1, 2.4);
        let h = 1e-6;
        let flow = |t: f64| {
            let th = pose.theta + u[1] * t;
            Pose::new(
                pose.x + u[0] / u[1] * (th.sin() - pose.theta.sin()),
                pose.y - u[0] / u[1] * (th.cos() - pose.theta.cos()),
                th,
            )
        };
        let chi = |p: Pose| front_point(p, l, Heading::of(p.theta));
        let fd = (chi(flow(h)) - chi(flow(-h))) / (2.0 * h);
        let analytic = mul(a_l(l, Heading::of(pose.theta)), u);
        assert!((fd - analytic).norm() < 1e-9, "fd {fd} analytic {analytic}");
    }
}
