//! A follower's extended Kalman filter on (d, alpha) (`[sensor] estimator = "ekf"`;
//! docs/model.md, "The estimator"): it predicts with eq. 13 over one sample,
//!
//! ```text
//! x_{j+1} = x_j + Ts g(x_j),   g = A(phi, d) u_L - B(alpha, d) u_F,
//! phi = alpha - theta_F + theta_L,
//! ```
//!
//! with the input the follower applied at sample j, its leader's input as it received it and
//! both headings as its law saw them, and its Jacobian
//!
//! ```text
//! F = I + Ts [[0, h], [-h / d^2, -g_1 / d]],
//! h = -v_L sin phi - l w_L cos phi + v_F sin alpha + l w_F cos alpha = d g_1 / d alpha,
//! ```
//!
//! (g_2 = h / d + w_F). A follower without feed-forward receives no u_L: its filter predicts
//! with u_L = 0, as if its leader stood still, and only Q stands for the leader's motion (in
//! formation A u_L and B u_F nearly cancel, so there holding the newest measurement does
//! better: docs/model.md). Q = diag((q_d Ts)^2, (q_alpha Ts)^2); it updates with a range and a
//! bearing measurement, H = I, R = diag(r_d^2, r_alpha^2), the bearing's innovation wrapped,
//! P in Joseph form. Latency m: the filter is kept at sample k - m (the time of the
//! measurements that arrive now), the inputs of the m samples since in a ring, and the
//! estimate the law uses is its mean predicted through them. Before the first measurement
//! the law sees the target, as without the filter; the first measurement starts it (x = z,
//! P = R).
//!
//! One [`RelativeEkf`] per lane, in f64, like the sensor it filters.

use std::collections::VecDeque;

use nalgebra::{Matrix2, Vector2};

use crate::math::wrap_angle;
use crate::model::kinematics::{Heading, mul};
use crate::model::relative_state::{RelativeState, a_matrix, b_matrix};
use crate::scenario::SensorSpec;
use crate::scenario::rules::delay_samples;

/// What moved (d, alpha) over one sample, as the follower knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// the input it applied (v [m/s], omega [rad/s])
    pub u_follower: [f64; 2],
    /// its leader's input as it received it (zero without feed-forward)
    pub u_leader: [f64; 2],
    /// its heading and its leader's as its law saw them [rad]
    pub theta_follower: f64,
    pub theta_leader: f64,
}

/// The filter's mean and covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Belief {
    x: Vector2<f64>,
    p: Matrix2<f64>,
}

/// One run's filter of one follower's onboard measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct RelativeEkf {
    ts: f64,
    l: f64,
    latency: usize,
    q: Matrix2<f64>,
    r: Matrix2<f64>,
    target: (f64, f64),
    /// the belief at sample k - latency, once a measurement came
    belief: Option<Belief>,
    /// the motions of the samples since the belief's (at most latency + 1), oldest first
    motions: VecDeque<Motion>,
    /// the sample before's motion but for the input applied then (see [`RelativeEkf::at_sample`])
    pending: Option<Motion>,
}

/// One sample of eq. 13 from `x`: the mean moved by Ts g(x), and F.
fn predict_step(x: Vector2<f64>, m: &Motion, ts: f64, l: f64) -> (Vector2<f64>, Matrix2<f64>) {
    let (d, alpha) = (x[0], x[1]);
    let rel = RelativeState::new(d, alpha);
    let u_l = Vector2::new(m.u_leader[0], m.u_leader[1]);
    let u_f = Vector2::new(m.u_follower[0], m.u_follower[1]);
    let phi = Heading::of(alpha - m.theta_follower + m.theta_leader);
    // relative_rate's g = A u_L - B u_F, with phi's sine and cosine computed once for g and h
    let g = mul(a_matrix(phi, d, l), u_l) - mul(b_matrix(rel.sin_alpha, rel.cos_alpha, d, l), u_f);
    let h = -u_l[0] * phi.sin - l * u_l[1] * phi.cos + u_f[0] * rel.sin_alpha + l * u_f[1] * rel.cos_alpha;
    let jacobian = Matrix2::new(0.0, h, -h / (d * d), -g[0] / d);
    let mut next = x + g * ts;
    next[1] = wrap_angle(next[1]);
    (next, Matrix2::identity() + jacobian * ts)
}

impl RelativeEkf {
    /// The filter of `spec` for a follower with robot.l = `l` [m] and target (d*, alpha*),
    /// at sampling period `ts` [s].
    pub fn new(spec: &SensorSpec, ts: f64, l: f64, target: (f64, f64)) -> Self {
        let latency = delay_samples(spec.latency, ts) as usize;
        let [q_d, q_alpha] = spec.ekf_process_sd;
        RelativeEkf {
            ts,
            l,
            latency,
            q: Matrix2::new((q_d * ts).powi(2), 0.0, 0.0, (q_alpha * ts).powi(2)),
            r: Matrix2::new(spec.ekf_range_sd.powi(2), 0.0, 0.0, spec.ekf_bearing_sd.powi(2)),
            target,
            belief: None,
            motions: VecDeque::with_capacity(latency + 2),
            pending: None,
        }
    }

    /// One sample, as the loop calls it before the law: [`moved`](Self::moved) for the sample
    /// before, completed with the input applied then (`applied_before`, known only after that
    /// sample's law), then [`estimate`](Self::estimate); `now` is this sample's motion but
    /// for its input (its leader's input and both headings), kept for the next call.
    pub fn at_sample(&mut self, applied_before: [f64; 2], now: Motion, measurement: Option<(f64, f64)>) -> (f64, f64) {
        if let Some(before) = self.pending.replace(now) {
            self.moved(Motion { u_follower: applied_before, ..before });
        }
        self.estimate(measurement)
    }

    /// The estimate the law uses at this sample, given the measurement (d, alpha) that
    /// reached it now, if one did (taken `latency` samples ago).
    pub fn estimate(&mut self, measurement: Option<(f64, f64)>) -> (f64, f64) {
        // the belief moves on to the time of what arrives now
        while self.motions.len() > self.latency {
            let (Some(b), Some(m)) = (self.belief, self.motions.front().copied()) else { break };
            self.motions.pop_front();
            self.belief = Some(self.predicted(b, &m));
        }
        if let Some((d, alpha)) = measurement {
            let z = Vector2::new(d, alpha);
            self.belief = Some(match self.belief {
                None => {
                    // the motions before the first measurement's time are of no use
                    while self.motions.len() > self.latency {
                        self.motions.pop_front();
                    }
                    Belief { x: z, p: self.r }
                }
                Some(b) => self.updated(b, z),
            });
        }
        let Some(b) = self.belief else { return self.target };
        let x = self.motions.iter().fold(b.x, |x, m| self.step(x, m).0);
        (x[0], x[1])
    }

    /// Records what moved (d, alpha) over this sample (after the law and the link).
    pub fn moved(&mut self, motion: Motion) {
        self.motions.push_back(motion);
        if self.belief.is_none() && self.motions.len() > self.latency {
            self.motions.pop_front();
        }
    }

    /// One sample of eq. 13 ([`predict_step`]) at its period and robot.l.
    fn step(&self, x: Vector2<f64>, m: &Motion) -> (Vector2<f64>, Matrix2<f64>) {
        predict_step(x, m, self.ts, self.l)
    }

    fn predicted(&self, b: Belief, m: &Motion) -> Belief {
        let (x, f) = self.step(b.x, m);
        Belief { x, p: f * b.p * f.transpose() + self.q }
    }

    fn updated(&self, b: Belief, z: Vector2<f64>) -> Belief {
        let mut innovation = z - b.x;
        innovation[1] = wrap_angle(innovation[1]);
        // P + R is positive definite (R is, P stays so): its inverse exists
        let Some(s_inverse) = (b.p + self.r).try_inverse() else { return b };
        let gain = b.p * s_inverse;
        let mut x = b.x + gain * innovation;
        x[1] = wrap_angle(x[1]);
        let i_k = Matrix2::identity() - gain;
        Belief { x, p: i_k * b.p * i_k.transpose() + gain * self.r * gain.transpose() }
    }
}

/// The filter's two-by-two at a glance, for tests: whether `m` is symmetric positive definite.
#[cfg(test)]
fn positive_definite(m: &Matrix2<f64>) -> bool {
    (m[(0, 1)] - m[(1, 0)]).abs() <= 1e-12 * m.norm() && m[(0, 0)] > 0.0 && m.determinant() > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::sin_cos;
    use crate::scenario::{Estimator, SensorKind};

    fn spec(latency: f64) -> SensorSpec {
        SensorSpec { kind: SensorKind::Onboard, estimator: Estimator::Ekf, latency, ..SensorSpec::default() }
    }

    fn motion(k: usize) -> Motion {
        let t = k as f64 * 0.01;
        Motion {
            u_follower: [0.2 + 0.05 * sin_cos(t).0, 0.3 * sin_cos(2.0 * t).1],
            u_leader: [0.25, 0.1],
            theta_follower: 0.4 + 0.1 * t,
            theta_leader: 0.9 - 0.05 * t,
        }
    }

    #[test]
    fn the_step_is_eq_13_as_relative_rate_states_it() {
        for k in 0..40 {
            let m = motion(k);
            let x = Vector2::new(0.2 + 0.01 * k as f64, -2.5 + 0.13 * k as f64);
            let rel = RelativeState::new(x[0], x[1]);
            let u = |v: [f64; 2]| Vector2::new(v[0], v[1]);
            let g = crate::model::relative_state::relative_rate(
                rel,
                m.theta_leader,
                m.theta_follower,
                u(m.u_leader),
                u(m.u_follower),
                0.11,
            );
            let (next, _) = predict_step(x, &m, 0.01, 0.11);
            assert_eq!(next[0], x[0] + g[0] * 0.01);
            assert_eq!(next[1], wrap_angle(x[1] + g[1] * 0.01));
        }
    }

    #[test]
    fn the_jacobian_is_the_finite_difference_of_the_step() {
        for k in 0..40 {
            let m = motion(k);
            let x = Vector2::new(0.2 + 0.01 * k as f64, -2.5 + 0.13 * k as f64);
            let (_, f) = predict_step(x, &m, 0.01, 0.11);
            for j in 0..2 {
                let step = if j == 0 { 1e-6 } else { 1e-7 };
                let mut up = x;
                let mut down = x;
                up[j] += step;
                down[j] -= step;
                let (a, b) = (predict_step(up, &m, 0.01, 0.11).0, predict_step(down, &m, 0.01, 0.11).0);
                let mut diff = a - b;
                diff[1] = wrap_angle(diff[1]);
                for i in 0..2 {
                    let numeric = diff[i] / (2.0 * step);
                    assert!((numeric - f[(i, j)]).abs() < 1e-6, "k {k}: F[{i}][{j}] {} vs {numeric}", f[(i, j)]);
                }
            }
        }
    }

    #[test]
    fn exact_measurements_of_a_still_pair_are_kept_and_the_covariance_stays_positive() {
        // both still: eq. 13 moves nothing, so every estimate is the measured (d, alpha)
        let still = Motion { u_follower: [0.0; 2], u_leader: [0.0; 2], theta_follower: 0.3, theta_leader: 0.5 };
        for latency in [0.0, 0.03] {
            let mut ekf = RelativeEkf::new(&spec(latency), 0.01, 0.11, (0.3, 1.5));
            assert_eq!(ekf.estimate(None), (0.3, 1.5)); // the target before the first
            for k in 0..50 {
                let measured = (k % 3 == 0).then_some((0.42, -1.1));
                let (d, alpha) = ekf.estimate(measured);
                if k > 0 {
                    assert!((d - 0.42).abs() < 1e-15 && (alpha + 1.1).abs() < 1e-15, "{k}: {d} {alpha}");
                }
                ekf.moved(still);
                if let Some(b) = ekf.belief {
                    assert!(positive_definite(&b.p), "{k}: {}", b.p);
                }
            }
        }
    }

    #[test]
    fn the_estimate_is_the_belief_predicted_through_the_latency() {
        let mut ekf = RelativeEkf::new(&spec(0.03), 0.01, 0.11, (0.3, 1.5));
        for k in 0..3 {
            ekf.moved(motion(k));
        }
        // the first measurement, of sample 0, arrives at sample 3: the law gets it moved on
        // through the motions of samples 0, 1 and 2
        let (d, alpha) = ekf.estimate(Some((0.5, 0.7)));
        let mut x = Vector2::new(0.5, 0.7);
        for k in 0..3 {
            x = predict_step(x, &motion(k), 0.01, 0.11).0;
        }
        assert_eq!((d, alpha), (x[0], x[1]));
        assert_eq!(ekf.motions.len(), 3);
    }
}
