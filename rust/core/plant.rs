//! The plant between samples: each robot's input is held (zero-order hold) over
//! [t_k, t_k+1) and its state integrated by classical RK4 in `substeps` equal steps.
//!
//! [`Drive`] is what a robot is made of below the controller: the ideal unicycle (the
//! paper's kinematic model) or the wheel-level model of the experiment (crate::wheels).

use crate::kinematics::{Pose, Vec2, unicycle_rate};
use crate::wheels::WheelDrive;

/// One classical RK4 step of eq. (1) over `h` [s] with the input u held.
#[inline]
pub fn rk4_unicycle(pose: Pose, u: Vec2, h: f64) -> Pose {
    let k1 = unicycle_rate(pose, u);
    let k2 = unicycle_rate(pose.add_scaled(k1, 0.5 * h), u);
    let k3 = unicycle_rate(pose.add_scaled(k2, 0.5 * h), u);
    let k4 = unicycle_rate(pose.add_scaled(k3, h), u);
    let h6 = h / 6.0;
    Pose::new(
        pose.x + h6 * (k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x),
        pose.y + h6 * (k1.y + 2.0 * k2.y + 2.0 * k3.y + k4.y),
        pose.theta + h6 * (k1.theta + 2.0 * k2.theta + 2.0 * k3.theta + k4.theta),
    )
}

/// Advances an ideal unicycle over one sample of `ts` [s] with u held, in `substeps` RK4 steps.
#[inline]
pub fn advance_unicycle(mut pose: Pose, u: Vec2, ts: f64, substeps: u32) -> Pose {
    let h = ts / f64::from(substeps);
    for _ in 0..substeps {
        pose = rk4_unicycle(pose, u, h);
    }
    pose
}

/// A robot below its controller: pose plus whatever drives it.
#[derive(Debug, Clone, PartialEq)]
pub enum Drive {
    /// The commanded (v, omega) is the body velocity (the paper's model).
    Kinematic,
    /// Wheel-speed PI loops, DC motors and encoders (the experiment's robots).
    Wheels(WheelDrive),
}

/// One robot's plant: its true pose and its drive.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotPlant {
    pub pose: Pose,
    pub drive: Drive,
}

impl RobotPlant {
    /// Applies the commanded u = (v, omega) plus the additive body-velocity disturbance w
    /// over one sample [t_k, t_k+1) and advances the true pose.
    #[inline]
    pub fn advance(&mut self, u_command: Vec2, w: Vec2, ts: f64, substeps: u32) {
        match &mut self.drive {
            Drive::Kinematic => {
                self.pose = advance_unicycle(self.pose, u_command + w, ts, substeps)
            }
            Drive::Wheels(wheels) => {
                self.pose = wheels.advance(self.pose, u_command, w, ts, substeps)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact flow of eq. (1) for constant u with omega != 0: an arc.
    fn arc(p: Pose, u: Vec2, t: f64) -> Pose {
        let th = p.theta + u[1] * t;
        Pose::new(
            p.x + u[0] / u[1] * (th.sin() - p.theta.sin()),
            p.y - u[0] / u[1] * (th.cos() - p.theta.cos()),
            th,
        )
    }

    #[test]
    fn rk4_is_fourth_order_on_an_arc() {
        let p = Pose::new(0.1, 0.2, 0.3);
        let u = Vec2::new(0.4, 2.0);
        let t = 1.0;
        let err = |n: u32| {
            let q = advance_unicycle(p, u, t, n);
            let e = arc(p, u, t);
            ((q.x - e.x).powi(2) + (q.y - e.y).powi(2)).sqrt()
        };
        let (e1, e2) = (err(10), err(20));
        let order = (e1 / e2).log2();
        assert!(
            (3.8..4.2).contains(&order),
            "observed order {order} ({e1:e}, {e2:e})"
        );
        // heading is integrated exactly (omega is constant)
        assert!((advance_unicycle(p, u, t, 7).theta - (p.theta + u[1] * t)).abs() < 1e-14);
    }

    #[test]
    fn straight_line_is_exact() {
        let p = Pose::new(0.0, 0.0, 0.5);
        let q = advance_unicycle(p, Vec2::new(2.0, 0.0), 0.25, 3);
        assert!(
            (q.x - 0.5 * 0.5f64.cos()).abs() < 1e-15 && (q.y - 0.5 * 0.5f64.sin()).abs() < 1e-15
        );
    }
}
