//! The plant between samples: each robot's input is held (zero-order hold) over
//! [t_k, t_k+1) and its state integrated by classical RK4 in `substeps` equal steps.
//!
//! [`Drive`] is what a robot is made of below the controller: the ideal unicycle (the
//! paper's kinematic model) or the wheel-level model of the experiment (crate::wheels).

use crate::kinematics::{Pose, Vec2, unicycle_rate};
use crate::math::sin_cos4;
use crate::wheels::WheelDrive;

/// sin and cos of the headings at which one RK4 step of eq. (1) evaluates the rate.
///
/// With omega held over the step the stage headings are known before the step starts:
/// theta (stage 1), theta + h/2 omega (stages 2 and 3 share it, since k2.theta = omega) and
/// theta + h omega (stage 4). Knowing them up front lets the simulator evaluate the
/// trigonometry of both robots in one vectorised call ([`crate::math::sin_cos4`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageTrig {
    pub start: (f64, f64),
    pub mid: (f64, f64),
    pub end: (f64, f64),
}

/// The headings of stages 2-3 and 4 of an RK4 step of `h` [s] (the same expressions as the
/// stages of [`rk4_unicycle`] compute, so the same bits).
#[inline]
pub fn stage_headings(theta: f64, omega: f64, h: f64) -> (f64, f64) {
    (theta + 0.5 * h * omega, theta + h * omega)
}

/// The stage trigonometry of [`rk4_unicycle`] by the standard library's sin/cos.
#[inline]
pub fn stage_trig(pose: Pose, u: Vec2, h: f64) -> StageTrig {
    let (mid, end) = stage_headings(pose.theta, u[1], h);
    StageTrig { start: pose.theta.sin_cos(), mid: mid.sin_cos(), end: end.sin_cos() }
}

/// One classical RK4 step of eq. (1) over `h` [s] with the input u held.
#[inline]
pub fn rk4_unicycle(pose: Pose, u: Vec2, h: f64) -> Pose {
    let k1 = unicycle_rate(pose, u);
    let k2 = unicycle_rate(pose.add_scaled(k1, 0.5 * h), u);
    let k3 = unicycle_rate(pose.add_scaled(k2, 0.5 * h), u);
    let k4 = unicycle_rate(pose.add_scaled(k3, h), u);
    rk4_combine(pose, h, [k1, k2, k3, k4])
}

/// [`rk4_unicycle`] with the stage trigonometry given: the same four stages of eq. (1).
#[inline]
pub fn rk4_unicycle_with(pose: Pose, u: Vec2, h: f64, trig: StageTrig) -> Pose {
    let rate = |(s, c): (f64, f64)| Pose::new(u[0] * c, u[0] * s, u[1]);
    let k2 = rate(trig.mid);
    rk4_combine(pose, h, [rate(trig.start), k2, k2, rate(trig.end)])
}

#[inline]
fn rk4_combine(pose: Pose, h: f64, [k1, k2, k3, k4]: [Pose; 4]) -> Pose {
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
        pose = rk4_unicycle_with(pose, u, h, stage_trig(pose, u, h));
    }
    pose
}

/// Advances two ideal unicycles (the leader and the follower) over one sample together,
/// evaluating both robots' stage trigonometry in vectorised calls. `start` holds sin/cos of
/// both current headings (the simulator has them from the sample's front points).
#[inline]
pub fn advance_unicycle_pair(
    poses: [Pose; 2],
    u: [Vec2; 2],
    ts: f64,
    substeps: u32,
    start: [(f64, f64); 2],
) -> [Pose; 2] {
    let h = ts / f64::from(substeps);
    let [mut a, mut b] = poses;
    let mut start = start;
    for step in 0..substeps {
        if step > 0 {
            let (s, c) = sin_cos4([a.theta, b.theta, 0.0, 0.0]);
            start = [(s[0], c[0]), (s[1], c[1])];
        }
        let (a_mid, a_end) = stage_headings(a.theta, u[0][1], h);
        let (b_mid, b_end) = stage_headings(b.theta, u[1][1], h);
        let (s, c) = sin_cos4([a_mid, b_mid, a_end, b_end]);
        a = rk4_unicycle_with(a, u[0], h, StageTrig { start: start[0], mid: (s[0], c[0]), end: (s[2], c[2]) });
        b = rk4_unicycle_with(b, u[1], h, StageTrig { start: start[1], mid: (s[1], c[1]), end: (s[3], c[3]) });
    }
    [a, b]
}

/// A robot below its controller: pose plus whatever drives it.
// The wheel variant is large, but a Drive is built once per run and never moved in the loop.
#[allow(clippy::large_enum_variant)]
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
            Drive::Kinematic => self.pose = advance_unicycle(self.pose, u_command + w, ts, substeps),
            Drive::Wheels(wheels) => self.pose = wheels.advance(self.pose, u_command, w, ts, substeps),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact flow of eq. (1) for constant u with omega != 0: an arc.
    fn arc(p: Pose, u: Vec2, t: f64) -> Pose {
        let th = p.theta + u[1] * t;
        Pose::new(p.x + u[0] / u[1] * (th.sin() - p.theta.sin()), p.y - u[0] / u[1] * (th.cos() - p.theta.cos()), th)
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
        assert!((3.8..4.2).contains(&order), "observed order {order} ({e1:e}, {e2:e})");
        // heading is integrated exactly (omega is constant)
        assert!((advance_unicycle(p, u, t, 7).theta - (p.theta + u[1] * t)).abs() < 1e-14);
    }

    #[test]
    fn rk4_with_stage_trig_is_bit_identical_to_plain_rk4() {
        for k in 0..200 {
            let p = Pose::new(0.01 * k as f64, -0.3, -9.0 + 0.1 * k as f64);
            let u = Vec2::new(0.3 - 0.002 * k as f64, 1.7 - 0.02 * k as f64);
            assert_eq!(rk4_unicycle_with(p, u, 0.005, stage_trig(p, u, 0.005)), rk4_unicycle(p, u, 0.005));
        }
    }

    #[test]
    fn pair_advance_matches_single_advance_to_round_off() {
        let (a, b) = (Pose::new(0.5, -0.2, 1.5), Pose::new(0.1, -0.4, 40.0));
        let (ua, ub) = (Vec2::new(0.3, 0.8), Vec2::new(-0.2, -2.0));
        for substeps in [1, 3] {
            let pair = advance_unicycle_pair([a, b], [ua, ub], 0.005, substeps, [a.theta.sin_cos(), b.theta.sin_cos()]);
            for (p, q) in
                pair.iter().zip([advance_unicycle(a, ua, 0.005, substeps), advance_unicycle(b, ub, 0.005, substeps)])
            {
                assert!((p.x - q.x).abs() < 1e-15 && (p.y - q.y).abs() < 1e-15 && p.theta == q.theta);
            }
        }
    }

    #[test]
    fn straight_line_is_exact() {
        let p = Pose::new(0.0, 0.0, 0.5);
        let q = advance_unicycle(p, Vec2::new(2.0, 0.0), 0.25, 3);
        assert!((q.x - 0.5 * 0.5f64.cos()).abs() < 1e-15 && (q.y - 0.5 * 0.5f64.sin()).abs() < 1e-15);
    }
}
