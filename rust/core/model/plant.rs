//! The plant between samples: each robot's input is held (zero-order hold) over
//! [t_k, t_k+1) and its state integrated by classical RK4 in `substeps` equal steps.
//!
//! This is the ideal unicycle (the paper's kinematic model), every robot advanced together
//! by [`advance_unicycles`], the one RK4 of eq. (1) that the loop, the step API and the
//! tests call; the wheel-level model of the experiment is `rust/core/model/wheels.rs`.

use crate::lane::{Mask, Real};
use crate::math::{sin_cos_many, sin_cos_small};
use crate::model::kinematics::{Heading, Pose, V2, unicycle_rate};

/// The headings of stages 2-3 and 4 of an RK4 step of `h` [s] of eq. (1) with omega held:
/// theta + h/2 omega (stages 2 and 3 share it, since k2.theta = omega) and theta + h omega.
/// Knowing them before the step lets the simulator evaluate the trigonometry of every robot
/// in one call.
#[inline(always)]
pub fn stage_headings<R: Real>(theta: R, omega: R, h: R) -> (R, R) {
    (theta + R::splat(0.5) * h * omega, theta + h * omega)
}

/// One classical RK4 step of eq. (1) over `h` [s] with the input u held, given the
/// headings' sin/cos at the start, the middle and the end of the step.
#[inline(always)]
pub fn rk4_unicycle_with<R: Real>(
    pose: Pose<R>,
    u: V2<R>,
    h: R,
    start: Heading<R>,
    mid: Heading<R>,
    end: Heading<R>,
) -> Pose<R> {
    let k1 = unicycle_rate(start, u);
    let k2 = unicycle_rate(mid, u);
    let k4 = unicycle_rate(end, u);
    let two = R::splat(2.0);
    let h6 = h / R::splat(6.0);
    Pose::new(
        pose.x + h6 * (k1.x + two * k2.x + two * k2.x + k4.x),
        pose.y + h6 * (k1.y + two * k2.y + two * k2.y + k4.y),
        pose.theta + h6 * (k1.theta + two * k2.theta + two * k2.theta + k4.theta),
    )
}

/// Scratch space of [`advance_unicycles`], allocated once per run.
#[derive(Debug, Clone)]
pub struct StageScratch<R> {
    angles: Vec<R>,
    trig: Vec<(R, R)>,
}

impl<R> Default for StageScratch<R> {
    fn default() -> Self {
        StageScratch { angles: Vec::new(), trig: Vec::new() }
    }
}

/// The headings of an RK4 step's middle (theta + delta) and end (theta + 2 delta) stages,
/// delta = h omega / 2, from the start's: rotated by delta and 2 delta, whose sin/cos come
/// from the small-angle kernels (`delta` must be within pi/4: one wheel turn per 4 steps).
#[inline(always)]
fn rotated<R: Real>(start: Heading<R>, delta: R) -> (Heading<R>, Heading<R>) {
    let (sd, cd) = sin_cos_small(delta);
    let two = R::splat(2.0);
    let (s2, c2) = (two * sd * cd, R::one() - two * sd * sd);
    let turn = |(s, c): (R, R)| Heading { sin: start.sin * c + start.cos * s, cos: start.cos * c - start.sin * s };
    (turn((sd, cd)), turn((s2, c2)))
}

/// Advances several ideal unicycles over one sample together: `poses[i]` with `inputs[i]`
/// held, in `substeps` RK4 steps of ts / substeps. `start` holds sin/cos of the current
/// headings (the simulator has them from the sample) and is overwritten. The stage
/// headings are the start's rotated by h omega / 2 and h omega (no reduction of large
/// angles); where a step turns by more than pi/2, and for every step after the first, the
/// trigonometry is evaluated in full, for every robot in one call.
#[inline(always)]
pub fn advance_unicycles<R: Real>(
    poses: &mut [Pose<R>],
    inputs: &[V2<R>],
    ts: R,
    substeps: u32,
    start: &mut [Heading<R>],
    scratch: &mut StageScratch<R>,
) {
    let n = poses.len();
    let h = ts / R::splat(f64::from(substeps));
    let half = R::splat(0.5) * h;
    scratch.angles.resize(2 * n, R::zero());
    scratch.trig.resize(2 * n, (R::zero(), R::one()));
    for step in 0..substeps {
        if step > 0 {
            for (angle, pose) in scratch.angles.iter_mut().zip(poses.iter()) {
                *angle = pose.theta;
            }
            sin_cos_many(&scratch.angles[..n], &mut scratch.trig[..n]);
            for (s, &pair) in start.iter_mut().zip(&scratch.trig[..n]) {
                *s = Heading::from_pair(pair);
            }
        }
        // the choice is made robot by robot and lane by lane, so that a robot's bits never
        // depend on another robot's input or on another run in the same lanes
        let large = |u: &V2<R>| !(half * u[1]).abs().le(R::splat(std::f64::consts::FRAC_PI_4));
        let any_large = inputs.iter().any(|u| large(u).any());
        if any_large {
            for (i, (pose, u)) in poses.iter().zip(inputs).enumerate() {
                (scratch.angles[i], scratch.angles[n + i]) = stage_headings(pose.theta, u[1], h);
            }
            sin_cos_many(&scratch.angles, &mut scratch.trig);
        }
        for (i, (pose, u)) in poses.iter_mut().zip(inputs).enumerate() {
            let (mut mid, mut end) = rotated(start[i], half * u[1]);
            let full = large(u);
            if any_large && full.any() {
                let (m, e) = (Heading::from_pair(scratch.trig[i]), Heading::from_pair(scratch.trig[n + i]));
                mid = Heading { sin: R::select(full, m.sin, mid.sin), cos: R::select(full, m.cos, mid.cos) };
                end = Heading { sin: R::select(full, e.sin, end.sin), cos: R::select(full, e.cos, end.cos) };
            }
            *pose = rk4_unicycle_with(*pose, *u, h, start[i], mid, end);
        }
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;
    use crate::lane::F64x4;
    use crate::model::kinematics::Vec2;

    /// The exact flow of eq. (1) for constant u with omega != 0: an arc.
    fn arc(p: Pose, u: Vec2, t: f64) -> Pose {
        let th = p.theta + u[1] * t;
        Pose::new(p.x + u[0] / u[1] * (th.sin() - p.theta.sin()), p.y - u[0] / u[1] * (th.cos() - p.theta.cos()), th)
    }

    /// One robot over `ts` [s] in `substeps` steps, through [`advance_unicycles`].
    fn advance(pose: Pose, u: Vec2, ts: f64, substeps: u32) -> Pose {
        let mut one = [pose];
        advance_unicycles(&mut one, &[u], ts, substeps, &mut [Heading::of(pose.theta)], &mut StageScratch::default());
        one[0]
    }

    /// A classical RK4 step of eq. (1) written out with the standard library's sin/cos at
    /// each stage (no rotation of the start heading): the reference the plant is checked by.
    fn textbook_rk4(p: Pose, u: Vec2, h: f64) -> Pose {
        let rate = |theta: f64| [u[0] * theta.cos(), u[0] * theta.sin(), u[1]];
        let k1 = rate(p.theta);
        let k2 = rate(p.theta + 0.5 * h * k1[2]);
        let k3 = rate(p.theta + 0.5 * h * k2[2]);
        let k4 = rate(p.theta + h * k3[2]);
        let step = |i: usize| h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        Pose::new(p.x + step(0), p.y + step(1), p.theta + step(2))
    }

    #[test]
    fn rk4_is_fourth_order_on_an_arc() {
        let p = Pose::new(0.1, 0.2, 0.3);
        let u = Vec2::new(0.4, 2.0);
        let t = 1.0;
        let err = |n: u32| {
            let q = advance(p, u, t, n);
            let e = arc(p, u, t);
            ((q.x - e.x).powi(2) + (q.y - e.y).powi(2)).sqrt()
        };
        let (e1, e2) = (err(10), err(20));
        let order = (e1 / e2).log2();
        assert!((3.8..4.2).contains(&order), "observed order {order} ({e1:e}, {e2:e})");
        // heading is integrated exactly (omega is constant)
        assert!((advance(p, u, t, 7).theta - (p.theta + u[1] * t)).abs() < 1e-14);
    }

    #[test]
    fn the_rotated_stage_headings_are_the_textbook_rk4() {
        // small turns take the rotation of the start heading, large ones (over pi/2 a step)
        // the full trigonometry: both are the classical step to round-off
        for (pose, u) in [
            (Pose::new(0.5, -0.2, 1.5), Vec2::new(0.3, 0.8)),
            (Pose::new(0.1, -0.4, 40.0), Vec2::new(-0.2, -2.0)),
            (Pose::new(-0.3, 0.2, -2.0), Vec2::new(0.1, 0.0)),
            (Pose::new(0.1, -0.4, 0.3), Vec2::new(0.1, 700.0)),
        ] {
            for substeps in [1, 3] {
                let (mut direct, h) = (pose, 0.005 / f64::from(substeps));
                for _ in 0..substeps {
                    direct = textbook_rk4(direct, u, h);
                }
                let q = advance(pose, u, 0.005, substeps);
                assert!((q.x - direct.x).abs() < 1e-16 && (q.y - direct.y).abs() < 1e-16, "{pose:?} {u}");
                assert!((q.theta - direct.theta).abs() <= 1e-15 * direct.theta.abs().max(1.0), "{pose:?} {u}");
            }
        }
    }

    #[test]
    fn many_robots_at_once_are_one_robot_at_a_time() {
        let a = Pose::new(0.5, -0.2, 1.5);
        let b = Pose::new(0.1, -0.4, 40.0);
        let c = Pose::new(-0.3, 0.2, -2.0);
        let inputs = [Vec2::new(0.3, 0.8), Vec2::new(-0.2, -2.0), Vec2::new(0.1, 0.0)];
        for substeps in [1, 3] {
            let mut poses = [a, b, c];
            let mut start = poses.map(|p| Heading::of(p.theta));
            advance_unicycles(&mut poses, &inputs, 0.005, substeps, &mut start, &mut StageScratch::default());
            for (p, (q, u)) in poses.iter().zip([a, b, c].iter().zip(inputs)) {
                assert_eq!(
                    p.to_array().map(f64::to_bits),
                    advance(*q, u, 0.005, substeps).to_array().map(f64::to_bits)
                );
            }
        }
        // and four lanes of one robot are four robots
        let lanes = Pose::<F64x4>::from_lanes(|j| [0.1 * j as f64, -0.3, -9.0 + j as f64]);
        let u = V2::new(F64x4([0.3, 0.1, -0.2, 0.0]), F64x4([1.7, 0.0, -3.0, 0.2]));
        let mut p = [lanes];
        let mut start = [Heading::of(lanes.theta)];
        advance_unicycles(&mut p, &[u], F64x4::splat(0.005), 2, &mut start, &mut StageScratch::default());
        for j in 0..4 {
            let one = advance(Pose::from_array(lanes.lane(j)), Vec2::new(u[0].0[j], u[1].0[j]), 0.005, 2);
            assert_eq!(p[0].lane(j).map(f64::to_bits), one.to_array().map(f64::to_bits));
        }
    }

    #[test]
    fn a_robot_that_turns_fast_changes_no_other_robots_bits() {
        // one robot turning by more than pi/2 in a step takes the full trigonometry; the
        // others (and, in lanes, the other runs) keep theirs, bit for bit
        let (a, b) = (Pose::new(0.5, -0.2, 1.5), Pose::new(0.1, -0.4, 0.3));
        let (slow, fast) = (Vec2::new(0.3, 0.8), Vec2::new(0.1, 700.0));
        let alone = |p: Pose, u: Vec2| advance(p, u, 0.005, 1).to_array().map(f64::to_bits);
        let mut both = [a, b];
        let mut start = both.map(|p| Heading::of(p.theta));
        advance_unicycles(&mut both, &[slow, fast], 0.005, 1, &mut start, &mut StageScratch::default());
        assert_eq!(both[0].to_array().map(f64::to_bits), alone(a, slow));
        assert_eq!(both[1].to_array().map(f64::to_bits), alone(b, fast));
        let lanes = Pose::<F64x4>::from_lanes(|j| if j == 2 { b.to_array() } else { a.to_array() });
        let u = V2::new(F64x4([0.3, 0.3, 0.1, 0.3]), F64x4([0.8, 0.8, 700.0, 0.8]));
        let mut p = [lanes];
        advance_unicycles(
            &mut p,
            &[u],
            F64x4::splat(0.005),
            1,
            &mut [Heading::of(lanes.theta)],
            &mut StageScratch::default(),
        );
        for j in 0..4 {
            let (q, w) = if j == 2 { (b, fast) } else { (a, slow) };
            assert_eq!(p[0].lane(j).map(f64::to_bits), alone(q, w), "lane {j}");
        }
    }

    #[test]
    fn straight_line_is_exact() {
        let p = Pose::new(0.0, 0.0, 0.5);
        let q = advance(p, Vec2::new(2.0, 0.0), 0.25, 3);
        let h = Heading::of(0.5);
        assert!((q.x - 0.5 * h.cos).abs() < 1e-15 && (q.y - 0.5 * h.sin).abs() < 1e-15);
    }
}
