//! Streaming metrics of a run (docs/metrics.md), computed sample by sample so a
//! metrics-only run needs no record and constant memory, in every lane at once.
//!
//! - The *tail window* is samples k >= k_tail = floor((1 - tail_fraction) (N - 1)).
//! - `rms_*` are root-mean-squares over the tail window of e_d = d - d* [m],
//!   e_alpha = wrap(alpha - alpha*) [rad] and |chi_L - chi*| [m].
//! - `settling_time_*` [s] is the time of the first sample after the last one outside the
//!   band (0 if never outside; +inf if the last sample is outside).
//! - `converged`: the run completed and all three errors stay inside their bands over the
//!   whole tail window.
//! - peaks are max |.| over the whole run; `peak_wheel_speed_*` [rad/s] is the largest wheel
//!   speed a commanded input asks for, max (|v| + |omega| b/2) / r (b = wheelbase, r = wheel
//!   radius), whatever the plant: above `plant.free_speed` the motors cannot follow.
//!
//! Counts and sample indices are kept as f64 in the lanes (exact below 2^53).

use crate::engine::simulator::{Observer, RobotSample, Sample};
use crate::engine::spectrum::high_frequency_fraction;
use crate::lane::{MAX_LANES, Mask, Real};
use crate::model::kinematics::{V2, norm, select2};
use crate::scenario::Scenario;

/// The names of [`Metrics::values`], in order (the columns of a sweep's table).
pub const METRIC_NAMES: [&str; 34] = [
    "rms_e_d",
    "rms_e_alpha",
    "rms_e_leader",
    "max_abs_e_d_tail",
    "max_abs_e_alpha_tail",
    "max_e_leader_tail",
    "settling_time_d",
    "settling_time_alpha",
    "settling_time_leader",
    "final_e_d",
    "final_e_alpha",
    "final_e_leader",
    "min_abs_det_b",
    "singular_samples",
    "min_d",
    "peak_v_leader",
    "peak_omega_leader",
    "peak_v_follower",
    "peak_omega_follower",
    "peak_wheel_speed_leader",
    "peak_wheel_speed_follower",
    "samples",
    "t_end",
    "converged",
    "ripple_e_d",
    "ripple_e_alpha",
    "effort_leader",
    "effort_follower",
    "chatter_tv_leader",
    "chatter_tv_follower",
    "chatter_tv_wheels_leader",
    "chatter_tv_wheels_follower",
    "chatter_hf_leader",
    "chatter_hf_follower",
];

/// A run's metrics (units in the module docs). Two are equal when every value has the same
/// bits (so NaN, an undefined metric, equals NaN).
#[derive(Debug, Clone, Copy, Default)]
pub struct Metrics {
    pub rms_e_d: f64,
    pub rms_e_alpha: f64,
    pub rms_e_leader: f64,
    pub max_abs_e_d_tail: f64,
    pub max_abs_e_alpha_tail: f64,
    pub max_e_leader_tail: f64,
    pub settling_time_d: f64,
    pub settling_time_alpha: f64,
    pub settling_time_leader: f64,
    pub final_e_d: f64,
    pub final_e_alpha: f64,
    pub final_e_leader: f64,
    pub min_abs_det_b: f64,
    pub singular_samples: u64,
    pub min_d: f64,
    pub peak_v_leader: f64,
    pub peak_omega_leader: f64,
    pub peak_v_follower: f64,
    pub peak_omega_follower: f64,
    /// [rad/s]
    pub peak_wheel_speed_leader: f64,
    /// [rad/s]
    pub peak_wheel_speed_follower: f64,
    pub samples: u64,
    pub t_end: f64,
    pub converged: bool,
    /// max - min of e_d over the tail [m]
    pub ripple_e_d: f64,
    /// max - min of e_alpha over the tail [rad]
    pub ripple_e_alpha: f64,
    /// sum of (v^2 + omega^2) Ts over every sample [m^2/s + rad^2/s]
    pub effort_leader: f64,
    pub effort_follower: f64,
    /// total variation of (v, omega) over the tail per second of tail
    pub chatter_tv_leader: f64,
    pub chatter_tv_follower: f64,
    /// the same of the wheel-speed set points (right, left) [rad/s^2]
    pub chatter_tv_wheels_leader: f64,
    pub chatter_tv_wheels_follower: f64,
    /// the share of the tail's input power above [`CHATTER_CUTOFF`] (`metrics.spectrum`)
    pub chatter_hf_leader: f64,
    pub chatter_hf_follower: f64,
}

/// The frequency above which input power counts as chattering [Hz].
pub const CHATTER_CUTOFF: f64 = 20.0;

impl PartialEq for Metrics {
    fn eq(&self, other: &Self) -> bool {
        self.values().map(f64::to_bits) == other.values().map(f64::to_bits)
    }
}

impl Metrics {
    /// The values in the order of [`METRIC_NAMES`] (counts and flags as f64).
    pub fn values(&self) -> [f64; 34] {
        [
            self.rms_e_d,
            self.rms_e_alpha,
            self.rms_e_leader,
            self.max_abs_e_d_tail,
            self.max_abs_e_alpha_tail,
            self.max_e_leader_tail,
            self.settling_time_d,
            self.settling_time_alpha,
            self.settling_time_leader,
            self.final_e_d,
            self.final_e_alpha,
            self.final_e_leader,
            self.min_abs_det_b,
            self.singular_samples as f64,
            self.min_d,
            self.peak_v_leader,
            self.peak_omega_leader,
            self.peak_v_follower,
            self.peak_omega_follower,
            self.peak_wheel_speed_leader,
            self.peak_wheel_speed_follower,
            self.samples as f64,
            self.t_end,
            f64::from(u8::from(self.converged)),
            self.ripple_e_d,
            self.ripple_e_alpha,
            self.effort_leader,
            self.effort_follower,
            self.chatter_tv_leader,
            self.chatter_tv_follower,
            self.chatter_tv_wheels_leader,
            self.chatter_tv_wheels_follower,
            self.chatter_hf_leader,
            self.chatter_hf_follower,
        ]
    }
}

/// Folds samples into [`Metrics`], one run per lane.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsAccumulator<R: Real> {
    ts: [f64; MAX_LANES],
    n_samples: [u64; MAX_LANES],
    k_tail: R,
    /// Ts per lane [s]
    period: R,
    wheel_radius: R,
    half_wheelbase: R,
    bands: [R; 3],
    tail_count: R,
    sum_sq: [R; 3],
    tail_max: [R; 3],
    finals: [R; 3],
    /// the index of the last sample outside each band, -1 if none
    last_outside: [R; 3],
    min_abs_det_b: R,
    singular_samples: R,
    min_d: R,
    /// |v_L|, |omega_L|, |v_F|, |omega_F|
    peaks: [R; 4],
    /// leader, follower: the largest rim speed |v| + |omega| b/2 asked for [m/s]
    peak_wheel_speeds: [R; 2],
    samples: R,
    t_end: R,
    /// min and max of e_d and e_alpha over the tail
    tail_low: [R; 2],
    tail_high: [R; 2],
    /// leader, follower: sum of |u|^2 Ts
    effort: [R; 2],
    /// leader, follower: the previous tail sample's input and rim speeds v +- omega b/2
    previous: [(V2<R>, [R; 2]); 2],
    /// leader, follower: the total variation over the tail of u, and of the set points
    variation: [R; 2],
    wheel_variation: [R; 2],
    /// per lane, with `metrics.spectrum`: the tail's (v_L, omega_L, v_F, omega_F)
    tails: Option<Vec<[Vec<f64>; 4]>>,
}

impl<R: Real> MetricsAccumulator<R> {
    /// For one run per lane (its `[metrics]`, period, sample count and wheel geometry).
    pub fn for_scenarios(s: &[&Scenario]) -> Self {
        let lanes = |f: &dyn Fn(&Scenario) -> f64| R::from_lanes(|j| f(s[j]));
        let mut ts = [0.0; MAX_LANES];
        let mut n_samples = [0; MAX_LANES];
        for (j, scenario) in s.iter().enumerate() {
            ts[j] = scenario.sim.ts;
            n_samples[j] = scenario.n_samples();
        }
        let k_tail = |s: &Scenario| ((1.0 - s.metrics.tail_fraction) * (s.n_samples() - 1) as f64).floor();
        let infinity = R::splat(f64::INFINITY);
        MetricsAccumulator {
            ts,
            n_samples,
            k_tail: lanes(&k_tail),
            period: lanes(&|s| s.sim.ts),
            wheel_radius: lanes(&|s| s.robot.wheel_radius),
            half_wheelbase: lanes(&|s| 0.5 * s.robot.wheelbase),
            bands: [lanes(&|s| s.metrics.band_d), lanes(&|s| s.metrics.band_alpha), lanes(&|s| s.metrics.band_leader)],
            tail_count: R::zero(),
            sum_sq: [R::zero(); 3],
            tail_max: [R::zero(); 3],
            finals: [R::zero(); 3],
            last_outside: [-R::one(); 3],
            min_abs_det_b: infinity,
            singular_samples: R::zero(),
            min_d: infinity,
            peaks: [R::zero(); 4],
            peak_wheel_speeds: [R::zero(); 2],
            samples: R::zero(),
            t_end: R::zero(),
            tail_low: [infinity; 2],
            tail_high: [-infinity; 2],
            effort: [R::zero(); 2],
            previous: [(V2::zeros(), [R::zero(); 2]); 2],
            variation: [R::zero(); 2],
            wheel_variation: [R::zero(); 2],
            tails: s[0]
                .metrics
                .spectrum
                .then(|| s.iter().map(|s| std::array::from_fn(|_| Vec::with_capacity(tail_capacity(s)))).collect()),
        }
    }

    /// Lane j's metrics of the samples seen; `completed` is false for a run that stopped
    /// early (it then never counts as converged).
    pub fn finish(&self, j: usize, completed: bool) -> Metrics {
        let lane = |v: R| v.lane(j);
        let tail_count = lane(self.tail_count) as u64;
        let n = tail_count.max(1) as f64;
        let rms = |i: usize| (lane(self.sum_sq[i]) / n).sqrt();
        // a run that stopped early has not settled, whatever its last samples showed
        let last = if completed { self.n_samples[j] - 1 } else { 0 };
        let outside = |i: usize| {
            let k = lane(self.last_outside[i]);
            (k >= 0.0).then_some(k as u64)
        };
        let settling = |i: usize| match outside(i) {
            None if last > 0 => 0.0,
            None => f64::INFINITY,
            Some(k) if k >= last => f64::INFINITY,
            Some(k) => (k + 1) as f64 * self.ts[j],
        };
        let k_tail = lane(self.k_tail) as u64;
        let settled = (0..3).all(|i| outside(i).is_none_or(|k| k < k_tail));
        let ripple =
            |i: usize| if tail_count > 0 { lane(self.tail_high[i]) - lane(self.tail_low[i]) } else { f64::NAN };
        // a total variation over the tail's consecutive samples, per second of tail
        let per_second =
            |v: R| if tail_count > 1 { lane(v) / ((tail_count - 1) as f64 * self.ts[j]) } else { f64::NAN };
        let high_frequency = |robot: usize| match &self.tails {
            Some(tails) => {
                let t = &tails[j];
                high_frequency_fraction(&[&t[2 * robot], &t[2 * robot + 1]], self.ts[j], CHATTER_CUTOFF)
            }
            None => f64::NAN,
        };
        Metrics {
            rms_e_d: rms(0),
            rms_e_alpha: rms(1),
            rms_e_leader: rms(2),
            max_abs_e_d_tail: lane(self.tail_max[0]),
            max_abs_e_alpha_tail: lane(self.tail_max[1]),
            max_e_leader_tail: lane(self.tail_max[2]),
            settling_time_d: settling(0),
            settling_time_alpha: settling(1),
            settling_time_leader: settling(2),
            final_e_d: lane(self.finals[0]),
            final_e_alpha: lane(self.finals[1]),
            final_e_leader: lane(self.finals[2]),
            min_abs_det_b: lane(self.min_abs_det_b),
            singular_samples: lane(self.singular_samples) as u64,
            min_d: lane(self.min_d),
            peak_v_leader: lane(self.peaks[0]),
            peak_omega_leader: lane(self.peaks[1]),
            peak_v_follower: lane(self.peaks[2]),
            peak_omega_follower: lane(self.peaks[3]),
            peak_wheel_speed_leader: lane(self.peak_wheel_speeds[0]) / lane(self.wheel_radius),
            peak_wheel_speed_follower: lane(self.peak_wheel_speeds[1]) / lane(self.wheel_radius),
            samples: lane(self.samples) as u64,
            t_end: lane(self.t_end),
            converged: completed && tail_count > 0 && settled,
            ripple_e_d: ripple(0),
            ripple_e_alpha: ripple(1),
            effort_leader: lane(self.effort[0]),
            effort_follower: lane(self.effort[1]),
            chatter_tv_leader: per_second(self.variation[0]),
            chatter_tv_follower: per_second(self.variation[1]),
            chatter_tv_wheels_leader: per_second(self.wheel_variation[0]) / lane(self.wheel_radius),
            chatter_tv_wheels_follower: per_second(self.wheel_variation[1]) / lane(self.wheel_radius),
            chatter_hf_leader: high_frequency(0),
            chatter_hf_follower: high_frequency(1),
        }
    }
}

/// Room for the tail of a run's inputs (a run of more tail samples grows the buffer).
fn tail_capacity(s: &Scenario) -> usize {
    let n = s.n_samples();
    let k_tail = ((1.0 - s.metrics.tail_fraction) * (n - 1) as f64).floor() as u64;
    usize::try_from(n.saturating_sub(k_tail)).unwrap_or(0).min(1 << 20)
}

impl<R: Real> Observer<R> for MetricsAccumulator<R> {
    #[inline(always)]
    fn observe(&mut self, s: &Sample<'_, R>, live: R::Mask) {
        let (leader, follower) = (&s.robots[0], &s.robots[1]);
        let k = R::splat(s.k as f64);
        let errors = [follower.e[0], follower.e[1], norm(leader.e)];
        for (i, err) in errors.into_iter().enumerate() {
            self.last_outside[i] = R::select(live & err.abs().gt(self.bands[i]), k, self.last_outside[i]);
            self.finals[i] = R::select(live, err, self.finals[i]);
        }
        self.min_abs_det_b = R::select(live, self.min_abs_det_b.min(follower.det_b.abs()), self.min_abs_det_b);
        self.singular_samples += R::one().keep(live & follower.singular);
        self.min_d = R::select(live, self.min_d.min(follower.d), self.min_d);
        let inputs = [leader.u[0], leader.u[1], follower.u[0], follower.u[1]];
        for (peak, u) in self.peaks.iter_mut().zip(inputs) {
            *peak = R::select(live, peak.max(u.abs()), *peak);
        }
        for (i, robot) in [leader, follower].into_iter().enumerate() {
            let u = robot.u;
            // the faster wheel's rim speed; divided by r at the end (max commutes with it)
            let rim = u[0].abs() + u[1].abs() * self.half_wheelbase;
            self.peak_wheel_speeds[i] = R::select(live, self.peak_wheel_speeds[i].max(rim), self.peak_wheel_speeds[i]);
            self.effort[i] =
                R::select(live, self.effort[i] + (u[0] * u[0] + u[1] * u[1]) * self.period, self.effort[i]);
        }
        self.samples = R::select(live, k + R::one(), self.samples);
        self.t_end = R::select(live, s.t, self.t_end);
        let tail = live & k.ge(self.k_tail);
        if tail.any() {
            self.observe_tail(leader, follower, errors, k, tail);
        }
    }
}

impl<R: Real> MetricsAccumulator<R> {
    /// The tail window's part of [`Observer::observe`] (the lanes of `tail`).
    #[inline(always)]
    fn observe_tail(
        &mut self,
        leader: &RobotSample<R>,
        follower: &RobotSample<R>,
        errors: [R; 3],
        k: R,
        tail: R::Mask,
    ) {
        for (i, err) in errors.into_iter().enumerate() {
            self.sum_sq[i] = R::select(tail, self.sum_sq[i] + err * err, self.sum_sq[i]);
            self.tail_max[i] = R::select(tail, self.tail_max[i].max(err.abs()), self.tail_max[i]);
        }
        self.tail_count += R::one().keep(tail);
        for ((low, high), err) in self.tail_low.iter_mut().zip(&mut self.tail_high).zip(errors) {
            *low = R::select(tail, low.min(err), *low);
            *high = R::select(tail, high.max(err), *high);
        }
        // pairs of consecutive samples both in the tail; the set points' variation in rim
        // speed (m/s), divided by r at the end
        let pair = tail & k.gt(self.k_tail);
        for (i, robot) in [leader, follower].into_iter().enumerate() {
            let u = robot.u;
            let rims = [u[0] + self.half_wheelbase * u[1], u[0] - self.half_wheelbase * u[1]];
            let (last_u, last_rims) = self.previous[i];
            let step = (u[0] - last_u[0]).abs() + (u[1] - last_u[1]).abs();
            let rim_step = (rims[0] - last_rims[0]).abs() + (rims[1] - last_rims[1]).abs();
            self.variation[i] = R::select(pair, self.variation[i] + step, self.variation[i]);
            self.wheel_variation[i] = R::select(pair, self.wheel_variation[i] + rim_step, self.wheel_variation[i]);
            self.previous[i] = (select2(tail, u, last_u), [0, 1].map(|w| R::select(tail, rims[w], last_rims[w])));
        }
        if let Some(tails) = &mut self.tails {
            for (j, buffers) in tails.iter_mut().enumerate() {
                if tail.lane(j) {
                    let channels = [leader.u[0], leader.u[1], follower.u[0], follower.u[1]];
                    for (buffer, value) in buffers.iter_mut().zip(channels) {
                        buffer.push(value.lane(j));
                    }
                }
            }
        }
    }
}
