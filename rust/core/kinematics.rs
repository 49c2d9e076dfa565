//! Unicycle kinematics and the front point (paper eqs. 1-5).
//!
//! Poses are those of the axle midpoint: x [m], y [m], theta [rad] (unwrapped, as integrated).
//! Inputs are u = (v [m/s], omega [rad/s]).

use nalgebra::{Matrix2, Vector2};

/// A 2-vector: positions [m], inputs (v, omega), errors, sliding variables.
pub type Vec2 = Vector2<f64>;
/// A 2x2 matrix (nalgebra stores it column-major; constructors below are row-major).
pub type Mat2 = Matrix2<f64>;

/// The pose of a robot's axle midpoint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// [m]
    pub x: f64,
    /// [m]
    pub y: f64,
    /// heading [rad], not wrapped (it grows without bound as a robot circles)
    pub theta: f64,
}

impl Pose {
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose { x, y, theta }
    }

    pub fn from_array(a: [f64; 3]) -> Self {
        Pose::new(a[0], a[1], a[2])
    }

    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.theta]
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// `self + h * rate`, componentwise (the RK4 stages).
    #[inline]
    pub fn add_scaled(self, rate: Pose, h: f64) -> Pose {
        Pose::new(self.x + h * rate.x, self.y + h * rate.y, self.theta + h * rate.theta)
    }
}

/// Eq. (1): the unicycle's rate (x', y', theta') = (v cos theta, v sin theta, omega).
#[inline]
pub fn unicycle_rate(pose: Pose, u: Vec2) -> Pose {
    let (s, c) = pose.theta.sin_cos();
    Pose::new(u[0] * c, u[0] * s, u[1])
}

/// Eq. (3): the front point chi = (x + l cos theta, y + l sin theta) [m].
#[inline]
pub fn front_point(pose: Pose, l: f64) -> Vec2 {
    let (s, c) = pose.theta.sin_cos();
    front_point_sc(pose, l, s, c)
}

/// Eq. (3) with sin/cos of theta already at hand (the simulator computes them once a sample).
#[inline]
pub fn front_point_sc(pose: Pose, l: f64, sin_theta: f64, cos_theta: f64) -> Vec2 {
    Vec2::new(pose.x + l * cos_theta, pose.y + l * sin_theta)
}

/// Eq. (5): the decoupling matrix A_l(theta) = [[cos, -l sin], [sin, l cos]], chi' = A_l u (eq. 4).
#[inline]
pub fn a_l(theta: f64, l: f64) -> Mat2 {
    let (s, c) = theta.sin_cos();
    Mat2::new(c, -l * s, s, l * c)
}

/// A_l(theta)^-1 = [[cos, sin], [-sin/l, cos/l]]; det A_l = l > 0, so it always exists.
#[inline]
pub fn a_l_inv(theta: f64, l: f64) -> Mat2 {
    let (s, c) = theta.sin_cos();
    a_l_inv_sc(l, s, c)
}

/// A_l^-1 with sin/cos of theta at hand.
#[inline]
pub fn a_l_inv_sc(l: f64, sin_theta: f64, cos_theta: f64) -> Mat2 {
    Mat2::new(cos_theta, sin_theta, -sin_theta / l, cos_theta / l)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_l_inverse_is_inverse_and_det_is_l() {
        for k in 0..50 {
            let theta = -7.0 + 0.29 * k as f64;
            let l = 0.05 + 0.01 * k as f64;
            let prod = a_l(theta, l) * a_l_inv(theta, l);
            assert!((prod - Mat2::identity()).abs().max() < 1e-14, "{prod}");
            assert!((a_l(theta, l).determinant() - l).abs() < 1e-15);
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
        let fd = (front_point(flow(h), l) - front_point(flow(-h), l)) / (2.0 * h);
        let analytic = a_l(pose.theta, l) * u;
        assert!((fd - analytic).norm() < 1e-9, "fd {fd} analytic {analytic}");
    }
}
