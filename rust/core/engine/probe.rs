//! One controller step of four runs, computed in the four lanes of one group and one run at
//! a time: what the property tests compare bit for bit (tests/test_determinism.py drives it with
//! random states through the bindings; the tests below with a fixed set).

use crate::engine::setup::{follower_controller, leader_controller};
use crate::lane::{F64x4, Mask, Real};
use crate::model::controllers::{ControlStep, FollowerController, LeaderController};
use crate::model::kinematics::{Heading, Pose, V2};
use crate::model::relative_state::RelativeState;
use crate::scenario::Scenario;

/// The state a step starts from, for one run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProbeState {
    /// the follower: (d [m], alpha [rad], unused); the leader: its pose (x, y, theta)
    pub measured: [f64; 3],
    /// the integrators z and nu before the step
    pub z: [f64; 2],
    pub nu: [f64; 2],
    /// the follower's governor mode (0 direct, 1 long, 2 under)
    pub mode: f64,
    /// the leader: chi*(t) [m] and chi*'(t) [m/s]; the follower: A(phi, d) u_L
    pub reference: [f64; 2],
    pub reference_rate: [f64; 2],
}

/// What a step gave, for one run: u, sigma, nu_k (used), z and nu after the step, det B,
/// the singular flag (0/1) and the governor's mode after the step (NaN for the leader).
pub type ProbeOutput = [f64; 13];

/// Which controller to step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Leader,
    Follower,
}

fn lanes2(f: impl Fn(usize) -> [f64; 2]) -> V2<F64x4> {
    V2::new(F64x4::from_lanes(|j| f(j)[0]), F64x4::from_lanes(|j| f(j)[1]))
}

fn output<R: Real>(
    j: usize,
    c: &ControlStep<R>,
    z: V2<R>,
    nu: V2<R>,
    det_b: R,
    singular: R::Mask,
    mode: f64,
) -> ProbeOutput {
    let l = |v: R| v.lane(j);
    [
        l(c.u[0]),
        l(c.u[1]),
        l(c.sigma[0]),
        l(c.sigma[1]),
        l(c.nu[0]),
        l(c.nu[1]),
        l(z[0]),
        l(z[1]),
        l(nu[0]),
        l(nu[1]),
        l(det_b),
        f64::from(u8::from(singular.lane(j))),
        mode,
    ]
}

fn leader_step<R: Real>(c: &mut LeaderController<R>, pose: Pose<R>, chi: V2<R>, rate: V2<R>, ts: R) -> ControlStep<R> {
    c.step(pose, Heading::of(pose.theta), chi, rate, ts)
}

fn follower_step<R: Real>(
    c: &mut FollowerController<R>,
    d: R,
    alpha: R,
    term: V2<R>,
    ts: R,
) -> (ControlStep<R>, R, R::Mask) {
    let step = c.step(RelativeState::new(d, alpha), term, ts);
    (step.control, step.det_b, step.singular)
}

/// One step of `role`'s controller for four runs (their scenarios must share the law) from
/// `states`: (in the lanes of one group, one run at a time).
pub fn step_both(
    role: Role,
    scenarios: [&Scenario; 4],
    states: &[ProbeState; 4],
) -> ([ProbeOutput; 4], [ProbeOutput; 4]) {
    let ts = F64x4::from_lanes(|j| scenarios[j].sim.ts);
    let mut lanes = [[0.0; 13]; 4];
    let mut alone = [[0.0; 13]; 4];
    match role {
        Role::Leader => {
            let mut c = leader_controller::<F64x4>(&scenarios);
            c.surface.z = lanes2(|j| states[j].z);
            c.surface.nu = lanes2(|j| states[j].nu);
            let pose = Pose::from_lanes(|j| states[j].measured);
            let step =
                leader_step(&mut c, pose, lanes2(|j| states[j].reference), lanes2(|j| states[j].reference_rate), ts);
            for (j, (out, state)) in lanes.iter_mut().zip(states).enumerate() {
                *out =
                    output(j, &step, c.surface.z, c.surface.nu, F64x4::splat(f64::NAN), Mask::splat(false), f64::NAN);
                let mut one = leader_controller::<f64>(&[scenarios[j]]);
                (one.surface.z, one.surface.nu) = (V2::from(state.z), V2::from(state.nu));
                let pose = Pose::from_array(state.measured);
                let step =
                    leader_step(&mut one, pose, V2::from(state.reference), V2::from(state.reference_rate), ts.lane(j));
                alone[j] = output(0, &step, one.surface.z, one.surface.nu, f64::NAN, false, f64::NAN);
            }
        }
        Role::Follower => {
            let mut c = follower_controller::<F64x4>(&scenarios);
            c.surface.z = lanes2(|j| states[j].z);
            c.surface.nu = lanes2(|j| states[j].nu);
            if let Some(g) = c.governor.as_mut() {
                g.mode = F64x4::from_lanes(|j| states[j].mode);
            }
            let (d, alpha) =
                (F64x4::from_lanes(|j| states[j].measured[0]), F64x4::from_lanes(|j| states[j].measured[1]));
            let (step, det_b, singular) = follower_step(&mut c, d, alpha, lanes2(|j| states[j].reference), ts);
            for (j, (out, state)) in lanes.iter_mut().zip(states).enumerate() {
                let mode = c.governor.map_or(f64::NAN, |g| g.mode.lane(j));
                *out = output(j, &step, c.surface.z, c.surface.nu, det_b, singular, mode);
                let mut one = follower_controller::<f64>(&[scenarios[j]]);
                (one.surface.z, one.surface.nu) = (V2::from(state.z), V2::from(state.nu));
                if let Some(g) = one.governor.as_mut() {
                    g.mode = state.mode;
                }
                let [d, alpha, _] = state.measured;
                let (step, det_b, singular) = follower_step(&mut one, d, alpha, V2::from(state.reference), ts.lane(j));
                let mode = one.governor.map_or(f64::NAN, |g| g.mode);
                alone[j] = output(0, &step, one.surface.z, one.surface.nu, det_b, singular, mode);
            }
        }
    }
    (lanes, alone)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // acos places a state next to the singular bearing
mod tests {
    use super::*;
    use crate::scenario::Law;

    #[test]
    fn every_law_gives_the_same_bits_in_lanes_and_alone() {
        let laws = [Law::Paper, Law::Limit, Law::AntiWindup, Law::Governor, Law::Crossing, Law::Robust];
        let singular = (-0.11f64 / 0.3).acos();
        let follower_states = [[0.3, 1.2, 0.0], [0.3, singular + 1e-3, 0.0], [0.12, 2.6, 0.0], [0.9, -1.8, 0.0]];
        for law in laws {
            let scenarios: Vec<Scenario> = (0..4)
                .map(|j| {
                    let mut s = Scenario::default();
                    (s.leader.law, s.follower.law) = (law, law);
                    s.follower.lambda = [2.0 + j as f64, 30.0];
                    s
                })
                .collect();
            let group = [&scenarios[0], &scenarios[1], &scenarios[2], &scenarios[3]];
            let states: [ProbeState; 4] = std::array::from_fn(|j| ProbeState {
                measured: follower_states[j],
                z: [0.4 * j as f64 - 0.5, 0.1],
                nu: [0.02, -0.3 * j as f64],
                mode: (j % 3) as f64,
                reference: [0.01 * j as f64, -0.02],
                reference_rate: [0.0; 2],
            });
            let (a, b) = step_both(Role::Follower, group, &states);
            assert_eq!(a.map(|o| o.map(f64::to_bits)), b.map(|o| o.map(f64::to_bits)), "follower, {law:?}");
            let leader_states: [ProbeState; 4] = std::array::from_fn(|j| ProbeState {
                measured: [20.0 * j as f64, -0.3, 1.0 + j as f64],
                reference: [0.5, 0.1],
                reference_rate: [0.1, -0.02],
                ..states[j]
            });
            let (a, b) = step_both(Role::Leader, group, &leader_states);
            assert_eq!(a.map(|o| o.map(f64::to_bits)), b.map(|o| o.map(f64::to_bits)), "leader, {law:?}");
        }
    }
}
