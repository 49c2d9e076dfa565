//! Streaming metrics of a run (docs/metrics.md), computed sample by sample so a
//! metrics-only run needs no record and constant memory.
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

use crate::kinematics::Vec2;
use crate::scenario::{MetricsSpec, Scenario};
use crate::simulator::{Observer, Sample};

/// The names of [`Metrics::values`], in order (the columns of a sweep's table).
pub const METRIC_NAMES: [&str; 24] = [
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
];

/// A run's metrics (units in the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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
}

impl Metrics {
    /// The values in the order of [`METRIC_NAMES`] (counts and flags as f64).
    pub fn values(&self) -> [f64; 24] {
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
        ]
    }
}

/// Tracks the last sample outside a band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Settling {
    pub(crate) band: f64,
    pub(crate) last_outside: Option<u64>,
}

impl Settling {
    #[inline]
    fn update(&mut self, k: u64, err: f64) {
        if err.abs() > self.band {
            self.last_outside = Some(k);
        }
    }

    /// The settling time given the run's last sample index and ts.
    fn time(&self, last: u64, ts: f64) -> f64 {
        match self.last_outside {
            None if last > 0 => 0.0,
            None => f64::INFINITY,
            Some(k) if k >= last => f64::INFINITY,
            Some(k) => (k + 1) as f64 * ts,
        }
    }

    fn settled_by(&self, k_tail: u64) -> bool {
        self.last_outside.is_none_or(|k| k < k_tail)
    }
}

/// Folds samples into [`Metrics`].
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsAccumulator {
    ts: f64,
    n_samples: u64,
    pub(crate) wheel_radius: f64,
    pub(crate) half_wheelbase: f64,
    // the lock-step engine (crate::lockstep) folds its lanes into these same fields
    pub(crate) k_tail: u64,
    pub(crate) tail_count: u64,
    pub(crate) sum_sq: [f64; 3],
    pub(crate) settling: [Settling; 3],
    pub(crate) m: Metrics,
}

impl MetricsAccumulator {
    /// For a run of `scenario` (its `[metrics]`, period and wheel geometry).
    pub fn for_scenario(scenario: &Scenario) -> Self {
        let r = &scenario.robot;
        MetricsAccumulator::new(&scenario.metrics, scenario.n_samples(), scenario.sim.ts, r.wheel_radius, r.wheelbase)
    }

    /// For a run of `n_samples` samples of period `ts` [s], robots with wheels of radius
    /// `wheel_radius` [m] `wheelbase` [m] apart.
    pub fn new(spec: &MetricsSpec, n_samples: u64, ts: f64, wheel_radius: f64, wheelbase: f64) -> Self {
        let k_tail = ((1.0 - spec.tail_fraction) * (n_samples - 1) as f64).floor() as u64;
        let band = |band| Settling { band, last_outside: None };
        MetricsAccumulator {
            ts,
            n_samples,
            wheel_radius,
            half_wheelbase: 0.5 * wheelbase,
            k_tail,
            tail_count: 0,
            sum_sq: [0.0; 3],
            settling: [band(spec.band_d), band(spec.band_alpha), band(spec.band_leader)],
            m: Metrics { min_abs_det_b: f64::INFINITY, min_d: f64::INFINITY, ..Metrics::default() },
        }
    }

    /// The metrics of the samples seen; `completed` is false for a run that stopped early
    /// (it then never counts as converged).
    pub fn finish(&self, completed: bool) -> Metrics {
        let mut m = self.m;
        let n = self.tail_count.max(1) as f64;
        m.rms_e_d = (self.sum_sq[0] / n).sqrt();
        m.rms_e_alpha = (self.sum_sq[1] / n).sqrt();
        m.rms_e_leader = (self.sum_sq[2] / n).sqrt();
        // a run that stopped early has not settled, whatever its last samples showed
        let last = if completed { self.n_samples - 1 } else { 0 };
        m.settling_time_d = self.settling[0].time(last, self.ts);
        m.settling_time_alpha = self.settling[1].time(last, self.ts);
        m.settling_time_leader = self.settling[2].time(last, self.ts);
        m.converged = completed && self.tail_count > 0 && self.settling.iter().all(|s| s.settled_by(self.k_tail));
        m
    }
}

impl Observer for MetricsAccumulator {
    #[inline]
    fn observe(&mut self, s: &Sample) {
        let (ed, ea, el) = (s.e_eta[0], s.e_eta[1], s.e_leader.norm());
        for (settling, err) in self.settling.iter_mut().zip([ed, ea, el]) {
            settling.update(s.k, err);
        }
        let m = &mut self.m;
        if s.k >= self.k_tail {
            self.tail_count += 1;
            self.sum_sq[0] += ed * ed;
            self.sum_sq[1] += ea * ea;
            self.sum_sq[2] += el * el;
            m.max_abs_e_d_tail = m.max_abs_e_d_tail.max(ed.abs());
            m.max_abs_e_alpha_tail = m.max_abs_e_alpha_tail.max(ea.abs());
            m.max_e_leader_tail = m.max_e_leader_tail.max(el);
        }
        (m.final_e_d, m.final_e_alpha, m.final_e_leader) = (ed, ea, el);
        m.min_abs_det_b = m.min_abs_det_b.min(s.follower.det_b.abs());
        m.singular_samples += u64::from(s.follower.singular);
        m.min_d = m.min_d.min(s.relative.d);
        let (ul, uf) = (s.leader.u, s.follower.control.u);
        m.peak_v_leader = m.peak_v_leader.max(ul[0].abs());
        m.peak_omega_leader = m.peak_omega_leader.max(ul[1].abs());
        m.peak_v_follower = m.peak_v_follower.max(uf[0].abs());
        m.peak_omega_follower = m.peak_omega_follower.max(uf[1].abs());
        let wheel_speed = |u: Vec2| (u[0].abs() + u[1].abs() * self.half_wheelbase) / self.wheel_radius;
        m.peak_wheel_speed_leader = m.peak_wheel_speed_leader.max(wheel_speed(ul));
        m.peak_wheel_speed_follower = m.peak_wheel_speed_follower.max(wheel_speed(uf));
        m.samples = s.k + 1;
        m.t_end = s.t;
    }
}
