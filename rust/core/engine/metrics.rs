//! Streaming metrics of a run (docs/metrics.md), computed sample by sample so a
//! metrics-only run needs no record and constant memory, in every lane at once.
//!
//! Every robot has its own metrics ([`RobotMetrics`]): the root those of its tracking error
//! |chi_L - chi*|, each follower those of its (e_d, e_alpha) to its own leader, and both
//! their inputs' peaks, effort and chattering. The run's [`Metrics`] hold the root's and, for
//! the followers, the worst follower's (for the paper's pair: the follower's), and the
//! formation's own: the smallest distance between two robots, collision, string stability.
//!
//! - The *tail window* is samples k >= k_tail = floor((1 - tail_fraction) (N - 1)).
//! - `rms_*` are root-mean-squares over the tail window of e_d = d - d* [m],
//!   e_alpha = wrap(alpha - alpha*) [rad] and |chi_L - chi*| [m].
//! - `settling_time_*` [s] is the time of the first sample after the last one outside the
//!   band (0 if never outside; +inf if the last sample is outside).
//! - `converged`: the run completed and every error stays inside its band over the whole
//!   tail window.
//! - peaks are max |.| over the whole run; `peak_wheel_speed_*` [rad/s] is the largest wheel
//!   speed a commanded input asks for, max (|v| + |omega| b/2) / r (b = wheelbase, r = wheel
//!   radius), whatever the plant: above `plant.free_speed` the motors cannot follow.
//!
//! Counts and sample indices are kept as f64 in the lanes (exact below 2^53).

use crate::engine::simulator::{Observer, RobotSample, Sample};
use crate::engine::spectrum::high_frequency_fraction;
use crate::formation::Tree;
use crate::lane::{MAX_LANES, Mask, Real};
use crate::math::wrap_angle;
use crate::model::kinematics::{V2, norm, select2};
use crate::model::onboard::RangeBearing;
use crate::model::sensing::PoseSensor;
use crate::scenario::Scenario;

/// How a metric's value becomes a number of a sweep's table: counts and flags as f64.
trait MetricValue {
    fn to_f64(self) -> f64;
}

impl MetricValue for f64 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

impl MetricValue for u64 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl MetricValue for bool {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(u8::from(self))
    }
}

/// Which robots a robot metric is defined for (NaN, or 0 for a count, for the others).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// the root's tracking error only
    Root,
    /// a follower's (d, alpha) only
    Follower,
    /// every robot
    Both,
}

impl Role {
    /// Whether a robot that is the root (`root`), or a follower, has the metric.
    pub fn applies(self, root: bool) -> bool {
        match self {
            Role::Root => root,
            Role::Follower => !root,
            Role::Both => true,
        }
    }
}

/// A metrics struct and its table, declared once: each row is a metric's doc, name, type
/// (f64, or u64 for counts and bool for flags, both f64 in a table) and unit (as
/// docs/metrics.md writes it; a test checks that every metric is documented there with its
/// unit) and, for a robot's metrics, the [`Role`] it applies to. From the rows follow the
/// struct's fields in order, `$names` (the order of `values()`, a sweep table's columns),
/// `$units`, `$roles` and `values()`.
macro_rules! metric_table {
    // a robot's table: every row names its role (root, follower or both)
    (
        $(#[$meta:meta])*
        pub struct $table:ident, names $names:ident, units $units:ident, roles $roles:ident {
            $( $(#[doc = $doc:literal])+ $field:ident: $ty:ident [$unit:literal] $role:ident, )+
        }
    ) => {
        metric_table! { $(#[$meta])* pub struct $table, names $names, units $units { $( $(#[doc = $doc])+ $field: $ty [$unit], )+ } }

        #[doc = concat!("The robots each of [`", stringify!($names), "`] applies to.")]
        pub const $roles: [Role; $names.len()] = [$(metric_table!(@role $role)),+];
    };
    (
        $(#[$meta:meta])*
        pub struct $table:ident, names $names:ident, units $units:ident {
            $( $(#[doc = $doc:literal])+ $field:ident: $ty:ident [$unit:literal], )+
        }
        $( also { $( $(#[doc = $also_doc:literal])* pub $also:ident: $also_ty:ty, )+ } )?
    ) => {
        $(#[$meta])*
        pub struct $table {
            $( $(#[doc = $doc])+ #[doc = concat!("\n\n[", $unit, "]")] pub $field: $ty, )+
            $( $( $(#[doc = $also_doc])* pub $also: $also_ty, )+ )?
        }

        #[doc = concat!("The names of [`", stringify!($table), "::values`], in order (the columns of a sweep's table).")]
        pub const $names: [&str; [$(stringify!($field)),+].len()] = [$(stringify!($field)),+];

        #[doc = concat!("The units of [`", stringify!($names), "`], as docs/metrics.md writes them.")]
        pub const $units: [&str; $names.len()] = [$($unit),+];

        impl $table {
            #[doc = concat!("The values in the order of [`", stringify!($names), "`] (counts and flags as f64).")]
            pub fn values(&self) -> [f64; $names.len()] {
                [$(MetricValue::to_f64(self.$field)),+]
            }
        }
    };
    (@role root) => { Role::Root };
    (@role follower) => { Role::Follower };
    (@role both) => { Role::Both };
}

metric_table! {
    /// One robot's metrics (docs/metrics.md); NaN where a metric is not its role's.
    #[derive(Debug, Clone, Copy, Default)]
    pub struct RobotMetrics, names ROBOT_METRIC_NAMES, units ROBOT_METRIC_UNITS, roles ROBOT_METRIC_ROLES {
        /// root-mean-square of e_d = d - d* over the tail window
        rms_e_d: f64 ["m"] follower,
        /// root-mean-square of e_alpha = wrap(alpha - alpha*) over the tail window
        rms_e_alpha: f64 ["rad"] follower,
        /// root-mean-square of |chi_L - chi*| over the tail window
        rms_e_leader: f64 ["m"] root,
        /// the largest |e_d| over the tail window
        max_abs_e_d_tail: f64 ["m"] follower,
        /// the largest |e_alpha| over the tail window
        max_abs_e_alpha_tail: f64 ["rad"] follower,
        /// the largest |chi_L - chi*| over the tail window
        max_e_leader_tail: f64 ["m"] root,
        /// the time of the first sample after the last one with |e_d| outside its band
        settling_time_d: f64 ["s"] follower,
        /// the time of the first sample after the last one with |e_alpha| outside its band
        settling_time_alpha: f64 ["s"] follower,
        /// the time of the first sample after the last one with |chi_L - chi*| outside its band
        settling_time_leader: f64 ["s"] root,
        /// e_d at the last sample
        final_e_d: f64 ["m"] follower,
        /// e_alpha at the last sample
        final_e_alpha: f64 ["rad"] follower,
        /// |chi_L - chi*| at the last sample
        final_e_leader: f64 ["m"] root,
        /// max - min of e_d over the tail window
        ripple_e_d: f64 ["m"] follower,
        /// max - min of e_alpha over the tail window
        ripple_e_alpha: f64 ["rad"] follower,
        /// the smallest distance to its leader's front point
        min_d: f64 ["m"] follower,
        /// the smallest |det B| its law met
        min_abs_det_b: f64 ["-"] follower,
        /// samples at which its singularity policy acted
        singular_samples: u64 ["count"] follower,
        /// the largest |v| commanded
        peak_v: f64 ["m/s"] both,
        /// the largest |omega| commanded
        peak_omega: f64 ["rad/s"] both,
        /// the largest wheel speed a commanded input asks for, (|v| + |omega| b/2) / r
        peak_wheel_speed: f64 ["rad/s"] both,
        /// sum of (v^2 + omega^2) Ts over every sample
        effort: f64 ["m^2/s + rad^2/s"] both,
        /// total variation of (v, omega) over the tail per second of tail
        chatter_tv: f64 ["(m/s + rad/s)/s"] both,
        /// the same of the wheel-speed set points (right, left)
        chatter_tv_wheels: f64 ["rad/s^2"] both,
        /// the share of the tail's input power above [`CHATTER_CUTOFF`] (`metrics.spectrum`)
        chatter_hf: f64 ["-"] both,
        /// it completed and every error of its role stays inside its band over the tail
        converged: bool ["bool"] both,
        /// max_tail |e_d| over its leader's (NaN for the root and the root's followers)
        amplification: f64 ["-"] follower,
        /// samples at which its safety filter changed its command
        safety_samples: u64 ["count"] both,
        /// samples at which no command met its barriers within the wheels' limit (it braked)
        safety_infeasible_samples: u64 ["count"] both,
        /// root-mean-square over every sample of d as its law used it (measured, held or
        /// estimated: `[sensor]`) minus the true d
        estimation_error_rms_d: f64 ["m"] follower,
        /// the same of wrap(alpha used - alpha)
        estimation_error_rms_alpha: f64 ["rad"] follower,
    }
}

/// Whether robot metric `name` is defined for the root (`root`) or for a follower: the
/// `*_leader` errors are the root's, the (d, alpha) ones a follower's, the rest both's
/// ([`ROBOT_METRIC_ROLES`]).
pub fn robot_metric_applies(name: &str, root: bool) -> bool {
    ROBOT_METRIC_NAMES.iter().position(|n| *n == name).is_some_and(|i| ROBOT_METRIC_ROLES[i].applies(root))
}

metric_table! {
    /// A run's metrics (docs/metrics.md): the root's, the worst follower's, and the
    /// formation's. Two are equal when every value has the same bits (so NaN, an undefined
    /// metric, equals NaN).
    #[derive(Debug, Clone, Default)]
    pub struct Metrics, names METRIC_NAMES, units METRIC_UNITS {
        /// root-mean-square of e_d = d - d* over the tail window (the worst follower's)
        rms_e_d: f64 ["m"],
        /// root-mean-square of e_alpha = wrap(alpha - alpha*) over the tail window
        rms_e_alpha: f64 ["rad"],
        /// root-mean-square of the root's |chi_L - chi*| over the tail window
        rms_e_leader: f64 ["m"],
        /// the largest |e_d| over the tail window
        max_abs_e_d_tail: f64 ["m"],
        /// the largest |e_alpha| over the tail window
        max_abs_e_alpha_tail: f64 ["rad"],
        /// the largest |chi_L - chi*| over the tail window
        max_e_leader_tail: f64 ["m"],
        /// the time of the first sample after the last one with |e_d| outside `band_d`
        settling_time_d: f64 ["s"],
        /// the time of the first sample after the last one with |e_alpha| outside `band_alpha`
        settling_time_alpha: f64 ["s"],
        /// the time of the first sample after the last one outside `band_leader`
        settling_time_leader: f64 ["s"],
        /// e_d at the last sample
        final_e_d: f64 ["m"],
        /// e_alpha at the last sample
        final_e_alpha: f64 ["rad"],
        /// |chi_L - chi*| at the last sample
        final_e_leader: f64 ["m"],
        /// the smallest |det B| met by a follower's law
        min_abs_det_b: f64 ["-"],
        /// samples at which a follower's singularity policy acted
        singular_samples: u64 ["count"],
        /// the smallest distance between a follower's and its leader's front points
        min_d: f64 ["m"],
        /// the root's largest |v|
        peak_v_leader: f64 ["m/s"],
        /// the root's largest |omega|
        peak_omega_leader: f64 ["rad/s"],
        /// the followers' largest |v|
        peak_v_follower: f64 ["m/s"],
        /// the followers' largest |omega|
        peak_omega_follower: f64 ["rad/s"],
        /// the largest wheel speed the root's commanded input asks for
        peak_wheel_speed_leader: f64 ["rad/s"],
        /// the largest wheel speed a follower's commanded input asks for
        peak_wheel_speed_follower: f64 ["rad/s"],
        /// samples run
        samples: u64 ["count"],
        /// the time of the last sample run
        t_end: f64 ["s"],
        /// the run completed and every error stays inside its band over the tail window
        converged: bool ["bool"],
        /// max - min of e_d over the tail
        ripple_e_d: f64 ["m"],
        /// max - min of e_alpha over the tail
        ripple_e_alpha: f64 ["rad"],
        /// the root's sum of (v^2 + omega^2) Ts over every sample
        effort_leader: f64 ["m^2/s + rad^2/s"],
        /// the followers' largest effort
        effort_follower: f64 ["m^2/s + rad^2/s"],
        /// total variation of the root's (v, omega) over the tail per second of tail
        chatter_tv_leader: f64 ["(m/s + rad/s)/s"],
        /// the followers' largest total variation of (v, omega)
        chatter_tv_follower: f64 ["(m/s + rad/s)/s"],
        /// the same of the root's wheel-speed set points (right, left)
        chatter_tv_wheels_leader: f64 ["rad/s^2"],
        /// the same of the followers' wheel-speed set points
        chatter_tv_wheels_follower: f64 ["rad/s^2"],
        /// the share of the root's tail input power above [`CHATTER_CUTOFF`] (`metrics.spectrum`)
        chatter_hf_leader: f64 ["-"],
        /// the followers' largest share of tail input power above [`CHATTER_CUTOFF`]
        chatter_hf_follower: f64 ["-"],
        /// the smallest distance between the axle midpoints of two robots over the run
        min_pair_distance: f64 ["m"],
        /// min_pair_distance < 2 robot.body_radius
        collision: bool ["bool"],
        /// the largest [`RobotMetrics::amplification`] (NaN with no robot two hops from the root)
        amplification: f64 ["-"],
        /// max_tail |e_d| of the deepest robots over that of the root's followers (the largest
        /// of each depth; NaN with no robot two hops from the root)
        amplification_total: f64 ["-"],
        /// samples at which some robot's safety filter changed its command
        safety_samples: u64 ["count"],
        /// samples at which some robot's safety filter found no safe command and braked
        safety_infeasible_samples: u64 ["count"],
        /// the followers' largest [`RobotMetrics::estimation_error_rms_d`]
        estimation_error_rms_d: f64 ["m"],
        /// the followers' largest [`RobotMetrics::estimation_error_rms_alpha`]
        estimation_error_rms_alpha: f64 ["rad"],
    }
    also {
        /// every robot's, in the scenario's order
        pub robots: Vec<RobotMetrics>,
    }
}

/// The frequency above which input power counts as chattering [Hz].
pub const CHATTER_CUTOFF: f64 = 20.0;

impl PartialEq for Metrics {
    fn eq(&self, other: &Self) -> bool {
        let bits = |m: &Metrics| -> Vec<u64> {
            m.values().into_iter().chain(m.robots.iter().flat_map(|r| r.values())).map(f64::to_bits).collect()
        };
        self.robots.len() == other.robots.len() && bits(self) == bits(other)
    }
}

/// One robot's running sums and extremes, in every lane.
#[derive(Debug, Clone, PartialEq)]
struct Track<R: Real> {
    root: bool,
    /// the error channels: the root's |chi_L - chi*| (one); a follower's e_d and e_alpha
    channels: usize,
    bands: [R; 2],
    sum_sq: [R; 2],
    tail_max: [R; 2],
    finals: [R; 2],
    /// the index of the last sample outside each band, -1 if none
    last_outside: [R; 2],
    /// min and max of each error over the tail
    tail_low: [R; 2],
    tail_high: [R; 2],
    min_abs_det_b: R,
    singular_samples: R,
    /// samples at which the safety filter acted, and found no safe command
    safety_samples: R,
    infeasible_samples: R,
    min_d: R,
    /// |v|, |omega|
    peaks: [R; 2],
    /// the largest rim speed |v| + |omega| b/2 asked for [m/s]
    peak_rim: R,
    /// sum of |u|^2 Ts
    effort: R,
    /// the previous tail sample's input and rim speeds v +- omega b/2
    previous: (V2<R>, [R; 2]),
    /// the total variation over the tail of u, and of the set points
    variation: R,
    wheel_variation: R,
    /// whether some lane's law may see other than the true (d, alpha) (else the estimation
    /// error is 0 and its sums are skipped), and the sums of its squares over every sample
    estimating: bool,
    estimation_sq: [R; 2],
}

/// Whether a run's laws may see other than the truth: noise, resolution or latency of the
/// poses, or an onboard sensor (its own tables' included).
fn may_misjudge(s: &Scenario) -> bool {
    let m = &s.measurement;
    let exact = |m: &crate::scenario::MeasurementSpec| PoseSensor::is_exact(m) && m.latency == 0.0;
    !exact(m) || !s.robot_measurements.is_empty() || RangeBearing::is_onboard(&s.sensor) || !s.robot_sensors.is_empty()
}

impl<R: Real> Track<R> {
    fn new(root: bool, s: &[&Scenario]) -> Self {
        let lanes = |f: &dyn Fn(&Scenario) -> f64| R::from_lanes(|j| f(s[j]));
        let infinity = R::splat(f64::INFINITY);
        let bands = if root {
            [lanes(&|s| s.metrics.band_leader), R::zero()]
        } else {
            [lanes(&|s| s.metrics.band_d), lanes(&|s| s.metrics.band_alpha)]
        };
        Track {
            root,
            channels: if root { 1 } else { 2 },
            bands,
            sum_sq: [R::zero(); 2],
            tail_max: [R::zero(); 2],
            finals: [R::zero(); 2],
            last_outside: [-R::one(); 2],
            tail_low: [infinity; 2],
            tail_high: [-infinity; 2],
            min_abs_det_b: infinity,
            singular_samples: R::zero(),
            safety_samples: R::zero(),
            infeasible_samples: R::zero(),
            min_d: infinity,
            peaks: [R::zero(); 2],
            peak_rim: R::zero(),
            effort: R::zero(),
            previous: (V2::zeros(), [R::zero(); 2]),
            variation: R::zero(),
            wheel_variation: R::zero(),
            estimating: !root && s.iter().any(|s| may_misjudge(s)),
            estimation_sq: [R::zero(); 2],
        }
    }

    /// The errors this robot is judged by at a sample.
    #[inline(always)]
    fn errors(&self, robot: &RobotSample<R>) -> [R; 2] {
        if self.root { [norm(robot.e), R::zero()] } else { [robot.e[0], robot.e[1]] }
    }

    #[inline(always)]
    fn observe(&mut self, robot: &RobotSample<R>, errors: [R; 2], k: R, live: R::Mask, period: R, half_wheelbase: R) {
        for (i, &err) in errors.iter().enumerate().take(self.channels) {
            self.last_outside[i] = R::select(live & err.abs().gt(self.bands[i]), k, self.last_outside[i]);
            self.finals[i] = R::select(live, err, self.finals[i]);
        }
        if !self.root {
            self.min_abs_det_b = R::select(live, self.min_abs_det_b.min(robot.det_b.abs()), self.min_abs_det_b);
            self.singular_samples += R::one().keep(live & robot.singular);
            self.min_d = R::select(live, self.min_d.min(robot.d), self.min_d);
        }
        if self.estimating {
            let errors = [robot.measured_d - robot.d, wrap_angle(robot.measured_alpha - robot.alpha)];
            for (sum, e) in self.estimation_sq.iter_mut().zip(errors) {
                *sum = R::select(live, *sum + e * e, *sum);
            }
        }
        self.safety_samples += R::one().keep(live & robot.safety_active);
        self.infeasible_samples += R::one().keep(live & robot.safety_infeasible);
        let u = robot.u;
        for (peak, u) in self.peaks.iter_mut().zip([u[0], u[1]]) {
            *peak = R::select(live, peak.max(u.abs()), *peak);
        }
        // the faster wheel's rim speed; divided by r at the end (max commutes with it)
        let rim = u[0].abs() + u[1].abs() * half_wheelbase;
        self.peak_rim = R::select(live, self.peak_rim.max(rim), self.peak_rim);
        self.effort = R::select(live, self.effort + (u[0] * u[0] + u[1] * u[1]) * period, self.effort);
    }

    /// The tail window's part of [`Track::observe`] (the lanes of `tail`; `pair` where the
    /// previous sample was in the tail too).
    #[inline(always)]
    fn observe_tail(&mut self, u: V2<R>, errors: [R; 2], tail: R::Mask, pair: R::Mask, half_wheelbase: R) {
        for (i, &err) in errors.iter().enumerate().take(self.channels) {
            self.sum_sq[i] = R::select(tail, self.sum_sq[i] + err * err, self.sum_sq[i]);
            self.tail_max[i] = R::select(tail, self.tail_max[i].max(err.abs()), self.tail_max[i]);
            self.tail_low[i] = R::select(tail, self.tail_low[i].min(err), self.tail_low[i]);
            self.tail_high[i] = R::select(tail, self.tail_high[i].max(err), self.tail_high[i]);
        }
        // the set points' variation in rim speed (m/s), divided by r at the end
        let rims = [u[0] + half_wheelbase * u[1], u[0] - half_wheelbase * u[1]];
        let (last_u, last_rims) = self.previous;
        let step = (u[0] - last_u[0]).abs() + (u[1] - last_u[1]).abs();
        let rim_step = (rims[0] - last_rims[0]).abs() + (rims[1] - last_rims[1]).abs();
        self.variation = R::select(pair, self.variation + step, self.variation);
        self.wheel_variation = R::select(pair, self.wheel_variation + rim_step, self.wheel_variation);
        self.previous = (select2(tail, u, last_u), [0, 1].map(|w| R::select(tail, rims[w], last_rims[w])));
    }
}

/// What [`Track::finish`] needs of the whole run in lane j.
struct Finish<'a> {
    j: usize,
    ts: f64,
    tail_count: u64,
    k_tail: u64,
    /// the last sample of a completed run, 0 for one that stopped early
    last: u64,
    wheel_radius: f64,
    /// the time between the tail's first and last samples, (tail_count - 1) Ts [s]
    tail_seconds: f64,
    /// the robot's tail inputs (v, omega), with `metrics.spectrum`
    tail_inputs: Option<&'a [Vec<f64>; 2]>,
    /// the samples run
    samples: u64,
}

impl<R: Real> Track<R> {
    /// The index of the last sample outside channel i's band.
    fn outside(&self, i: usize, j: usize) -> Option<u64> {
        let k = self.last_outside[i].lane(j);
        (k >= 0.0).then_some(k as u64)
    }

    fn settled(&self, f: &Finish<'_>) -> bool {
        (0..self.channels).all(|i| self.outside(i, f.j).is_none_or(|k| k < f.k_tail))
    }

    fn finish(&self, f: &Finish<'_>, completed: bool) -> RobotMetrics {
        let lane = |v: R| v.lane(f.j);
        // a run that stopped before its tail window has no tail to judge: NaN, not a perfect 0
        let tail = |x: f64| if f.tail_count > 0 { x } else { f64::NAN };
        let rms = |i: usize| tail((lane(self.sum_sq[i]) / f.tail_count.max(1) as f64).sqrt());
        let settling = |i: usize| match self.outside(i, f.j) {
            None if f.last > 0 => 0.0,
            None => f64::INFINITY,
            Some(k) if k >= f.last => f64::INFINITY,
            Some(k) => (k + 1) as f64 * f.ts,
        };
        let ripple = |i: usize| {
            if f.tail_count > 0 { lane(self.tail_high[i]) - lane(self.tail_low[i]) } else { f64::NAN }
        };
        let nan = f64::NAN;
        let mut m = RobotMetrics {
            rms_e_d: nan,
            rms_e_alpha: nan,
            rms_e_leader: nan,
            max_abs_e_d_tail: nan,
            max_abs_e_alpha_tail: nan,
            max_e_leader_tail: nan,
            settling_time_d: nan,
            settling_time_alpha: nan,
            settling_time_leader: nan,
            final_e_d: nan,
            final_e_alpha: nan,
            final_e_leader: nan,
            ripple_e_d: nan,
            ripple_e_alpha: nan,
            min_d: nan,
            min_abs_det_b: nan,
            singular_samples: 0,
            peak_v: lane(self.peaks[0]),
            peak_omega: lane(self.peaks[1]),
            peak_wheel_speed: lane(self.peak_rim) / f.wheel_radius,
            effort: lane(self.effort),
            chatter_tv: if f.tail_count > 1 { lane(self.variation) / f.tail_seconds } else { nan },
            chatter_tv_wheels: if f.tail_count > 1 {
                lane(self.wheel_variation) / f.tail_seconds / f.wheel_radius
            } else {
                nan
            },
            chatter_hf: f.tail_inputs.map_or(nan, |t| high_frequency_fraction(&[&t[0], &t[1]], f.ts, CHATTER_CUTOFF)),
            converged: completed && f.tail_count > 0 && self.settled(f),
            amplification: nan,
            safety_samples: lane(self.safety_samples) as u64,
            safety_infeasible_samples: lane(self.infeasible_samples) as u64,
            estimation_error_rms_d: nan,
            estimation_error_rms_alpha: nan,
        };
        if self.root {
            (m.rms_e_leader, m.max_e_leader_tail) = (rms(0), tail(lane(self.tail_max[0])));
            (m.settling_time_leader, m.final_e_leader) = (settling(0), lane(self.finals[0]));
        } else {
            (m.rms_e_d, m.rms_e_alpha) = (rms(0), rms(1));
            (m.max_abs_e_d_tail, m.max_abs_e_alpha_tail) = (tail(lane(self.tail_max[0])), tail(lane(self.tail_max[1])));
            (m.settling_time_d, m.settling_time_alpha) = (settling(0), settling(1));
            (m.final_e_d, m.final_e_alpha) = (lane(self.finals[0]), lane(self.finals[1]));
            (m.ripple_e_d, m.ripple_e_alpha) = (ripple(0), ripple(1));
            (m.min_d, m.min_abs_det_b) = (lane(self.min_d), lane(self.min_abs_det_b));
            m.singular_samples = lane(self.singular_samples) as u64;
            let estimation = |i: usize| (lane(self.estimation_sq[i]) / f.samples.max(1) as f64).sqrt();
            (m.estimation_error_rms_d, m.estimation_error_rms_alpha) = (estimation(0), estimation(1));
        }
        m
    }
}

/// Folds samples into [`Metrics`], one run per lane.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsAccumulator<R: Real> {
    tree: Tree,
    ts: [f64; MAX_LANES],
    n_samples: [u64; MAX_LANES],
    k_tail: R,
    /// Ts per lane [s]
    period: R,
    wheel_radius: R,
    half_wheelbase: R,
    /// (2 body_radius)^2 per lane [m^2]
    collision_sq: R,
    tail_count: R,
    samples: R,
    t_end: R,
    /// the smallest squared distance between two robots' axle midpoints so far [m^2]
    min_pair_sq: R,
    pairs: ClosestPair,
    /// samples at which some robot's safety filter acted, and braked
    safety_samples: R,
    infeasible_samples: R,
    tracks: Vec<Track<R>>,
    /// the errors of each robot at the current sample
    errors: Vec<[R; 2]>,
    /// per lane, with `metrics.spectrum`: each robot's tail (v, omega)
    tails: Option<Vec<Vec<[Vec<f64>; 2]>>>,
}

impl<R: Real> MetricsAccumulator<R> {
    /// For one run per lane (its `[metrics]`, period, sample count and geometry) of a
    /// formation `tree` (the simulation's: [`crate::Simulation::tree`]).
    pub fn new(tree: &Tree, s: &[&Scenario]) -> Self {
        let lanes = |f: &dyn Fn(&Scenario) -> f64| R::from_lanes(|j| f(s[j]));
        let mut ts = [0.0; MAX_LANES];
        let mut n_samples = [0; MAX_LANES];
        for (j, scenario) in s.iter().enumerate() {
            ts[j] = scenario.sim.ts;
            n_samples[j] = scenario.n_samples();
        }
        let k_tail = |s: &Scenario| ((1.0 - s.metrics.tail_fraction) * (s.n_samples() - 1) as f64).floor();
        let n = tree.len();
        MetricsAccumulator {
            tree: tree.clone(),
            ts,
            n_samples,
            k_tail: lanes(&k_tail),
            period: lanes(&|s| s.sim.ts),
            wheel_radius: lanes(&|s| s.robot.wheel_radius),
            half_wheelbase: lanes(&|s| 0.5 * s.robot.wheelbase),
            collision_sq: lanes(&|s| (2.0 * s.robot.body_radius) * (2.0 * s.robot.body_radius)),
            tail_count: R::zero(),
            samples: R::zero(),
            t_end: R::zero(),
            min_pair_sq: R::splat(f64::INFINITY),
            pairs: ClosestPair::new(n, R::LANES),
            safety_samples: R::zero(),
            infeasible_samples: R::zero(),
            tracks: tree.leaders.iter().map(|l| Track::new(l.is_none(), s)).collect(),
            errors: vec![[R::zero(); 2]; n],
            tails: s[0].metrics.spectrum.then(|| {
                s.iter()
                    .map(|s| (0..n).map(|_| std::array::from_fn(|_| Vec::with_capacity(tail_capacity(s, n)))).collect())
                    .collect()
            }),
        }
    }

    /// Lane j's metrics of the samples seen; `completed` is false for a run that stopped
    /// early (it then never counts as converged).
    pub fn finish(&self, j: usize, completed: bool) -> Metrics {
        let lane = |v: R| v.lane(j);
        let tail_count = lane(self.tail_count) as u64;
        let f = |i: usize| Finish {
            j,
            ts: self.ts[j],
            tail_count,
            k_tail: lane(self.k_tail) as u64,
            last: if completed { self.n_samples[j] - 1 } else { 0 },
            wheel_radius: lane(self.wheel_radius),
            tail_seconds: (tail_count.max(2) - 1) as f64 * self.ts[j],
            tail_inputs: self.tails.as_ref().map(|t| &t[j][i]),
            samples: lane(self.samples) as u64,
        };
        let mut robots: Vec<RobotMetrics> =
            self.tracks.iter().enumerate().map(|(i, track)| track.finish(&f(i), completed)).collect();
        for i in 0..robots.len() {
            if let Some(p) = self.tree.leaders[i].filter(|&p| self.tree.leaders[p].is_some()) {
                robots[i].amplification = robots[i].max_abs_e_d_tail / robots[p].max_abs_e_d_tail;
            }
        }
        let min_pair_distance = lane(self.min_pair_sq).sqrt();
        let root = robots[self.tree.root()];
        let followers: Vec<&RobotMetrics> =
            robots.iter().zip(&self.tree.leaders).filter(|(_, l)| l.is_some()).map(|(r, _)| r).collect();
        let worst_of = |f: fn(&RobotMetrics) -> f64| worst(followers.iter().map(|r| f(r)));
        let least_of = |f: fn(&RobotMetrics) -> f64| least(followers.iter().map(|r| f(r)));
        let last = followers.iter().copied().reduce(|a, b| if b.final_e_d.abs() > a.final_e_d.abs() { b } else { a });
        let last_alpha =
            followers.iter().copied().reduce(|a, b| if b.final_e_alpha.abs() > a.final_e_alpha.abs() { b } else { a });
        Metrics {
            rms_e_d: worst_of(|r| r.rms_e_d),
            rms_e_alpha: worst_of(|r| r.rms_e_alpha),
            rms_e_leader: root.rms_e_leader,
            max_abs_e_d_tail: worst_of(|r| r.max_abs_e_d_tail),
            max_abs_e_alpha_tail: worst_of(|r| r.max_abs_e_alpha_tail),
            max_e_leader_tail: root.max_e_leader_tail,
            settling_time_d: worst_of(|r| r.settling_time_d),
            settling_time_alpha: worst_of(|r| r.settling_time_alpha),
            settling_time_leader: root.settling_time_leader,
            final_e_d: last.map_or(f64::NAN, |r| r.final_e_d),
            final_e_alpha: last_alpha.map_or(f64::NAN, |r| r.final_e_alpha),
            final_e_leader: root.final_e_leader,
            min_abs_det_b: least_of(|r| r.min_abs_det_b),
            singular_samples: followers.iter().map(|r| r.singular_samples).max().unwrap_or(0),
            min_d: least_of(|r| r.min_d),
            peak_v_leader: root.peak_v,
            peak_omega_leader: root.peak_omega,
            peak_v_follower: worst_of(|r| r.peak_v),
            peak_omega_follower: worst_of(|r| r.peak_omega),
            peak_wheel_speed_leader: root.peak_wheel_speed,
            peak_wheel_speed_follower: worst_of(|r| r.peak_wheel_speed),
            samples: lane(self.samples) as u64,
            t_end: lane(self.t_end),
            converged: robots.iter().all(|r| r.converged),
            ripple_e_d: worst_of(|r| r.ripple_e_d),
            ripple_e_alpha: worst_of(|r| r.ripple_e_alpha),
            effort_leader: root.effort,
            effort_follower: worst_of(|r| r.effort),
            chatter_tv_leader: root.chatter_tv,
            chatter_tv_follower: worst_of(|r| r.chatter_tv),
            chatter_tv_wheels_leader: root.chatter_tv_wheels,
            chatter_tv_wheels_follower: worst_of(|r| r.chatter_tv_wheels),
            chatter_hf_leader: root.chatter_hf,
            chatter_hf_follower: worst_of(|r| r.chatter_hf),
            min_pair_distance,
            collision: lane(self.min_pair_sq) < lane(self.collision_sq),
            amplification: worst(robots.iter().map(|r| r.amplification).filter(|a| !a.is_nan())),
            amplification_total: self.amplification_total(&robots),
            safety_samples: lane(self.safety_samples) as u64,
            safety_infeasible_samples: lane(self.infeasible_samples) as u64,
            estimation_error_rms_d: worst_of(|r| r.estimation_error_rms_d),
            estimation_error_rms_alpha: worst_of(|r| r.estimation_error_rms_alpha),
            robots,
        }
    }

    /// max_tail |e_d| at the deepest level over that at depth 1 (the largest of each).
    fn amplification_total(&self, robots: &[RobotMetrics]) -> f64 {
        let deepest = self.tree.depths.iter().copied().max().unwrap_or(0);
        if deepest < 2 {
            return f64::NAN;
        }
        let at = |depth: usize| {
            worst(robots.iter().zip(&self.tree.depths).filter(|(_, d)| **d == depth).map(|(r, _)| r.max_abs_e_d_tail))
        };
        at(deepest) / at(1)
    }
}

/// The largest of `values` (a NaN gives way to any number; NaN when there is none).
fn worst(values: impl Iterator<Item = f64>) -> f64 {
    values.reduce(|a, b| if b > a || a.is_nan() { b } else { a }).unwrap_or(f64::NAN)
}

/// The smallest of `values` (a NaN gives way to any number; NaN when there is none).
fn least(values: impl Iterator<Item = f64>) -> f64 {
    values.reduce(|a, b| if b < a || a.is_nan() { b } else { a }).unwrap_or(f64::NAN)
}

/// Room for the tail of a run's inputs (a run of more tail samples grows the buffer).
fn tail_capacity(s: &Scenario, robots: usize) -> usize {
    let n = s.n_samples();
    let k_tail = ((1.0 - s.metrics.tail_fraction) * (n - 1) as f64).floor() as u64;
    usize::try_from(n.saturating_sub(k_tail)).unwrap_or(0).min((1 << 21) / robots.max(1))
}

impl<R: Real> Observer<R> for MetricsAccumulator<R> {
    #[inline(always)]
    fn observe(&mut self, s: &Sample<'_, R>, live: R::Mask) {
        let k = R::splat(s.k as f64);
        let (mut active, mut infeasible) = (R::Mask::splat(false), R::Mask::splat(false));
        for ((track, robot), errors) in self.tracks.iter_mut().zip(s.robots).zip(self.errors.iter_mut()) {
            *errors = track.errors(robot);
            track.observe(robot, *errors, k, live, self.period, self.half_wheelbase);
            (active, infeasible) = (active | robot.safety_active, infeasible | robot.safety_infeasible);
        }
        self.safety_samples += R::one().keep(live & active);
        self.infeasible_samples += R::one().keep(live & infeasible);
        let closest = self.pairs.closest(s.robots, self.min_pair_sq, live);
        self.min_pair_sq = R::select(live, closest, self.min_pair_sq);
        self.samples = R::select(live, k + R::one(), self.samples);
        self.t_end = R::select(live, s.t, self.t_end);
        let tail = live & k.ge(self.k_tail);
        if tail.any() {
            self.observe_tail(s.robots, k, tail);
        }
    }
}

impl<R: Real> MetricsAccumulator<R> {
    /// The tail window's part of [`Observer::observe`] (the lanes of `tail`).
    #[inline(always)]
    fn observe_tail(&mut self, robots: &[RobotSample<R>], k: R, tail: R::Mask) {
        self.tail_count += R::one().keep(tail);
        // pairs of consecutive samples both in the tail
        let pair = tail & k.gt(self.k_tail);
        for ((track, robot), errors) in self.tracks.iter_mut().zip(robots).zip(&self.errors) {
            track.observe_tail(robot.u, *errors, tail, pair, self.half_wheelbase);
        }
        if let Some(tails) = &mut self.tails {
            for (j, lanes) in tails.iter_mut().enumerate() {
                if tail.lane(j) {
                    for (buffers, robot) in lanes.iter_mut().zip(robots) {
                        buffers[0].push(robot.u[0].lane(j));
                        buffers[1].push(robot.u[1].lane(j));
                    }
                }
            }
        }
    }
}

/// Up to this many robots, every pair is measured at every sample (in all lanes at once);
/// beyond, [`ClosestPair`] sweeps along an axis.
const ALL_PAIRS_UP_TO: usize = 8;

/// The smallest squared distance between two robots' axle midpoints at a sample, below the
/// run's smallest so far (the bound): every pair for a few robots; for many, a sweep along
/// the axis of larger spread over robots sorted on it, which looks only at pairs closer on
/// the axis than the bound. A cell filter ([`CellFilter`]) first keeps the robots that have
/// another robot in their cell or a neighbouring one; when that is at most half of them, the
/// sweep sorts just those, afresh. Why: the bound soon falls far below the robots' spacing,
/// and a formation that spreads reorders its robots every sample, so the insertion sort it
/// replaces made about 470 moves a sample for 100 robots (17,000 for 1,000) with a
/// mispredicted branch for each robot, while the filter's two branch-free passes cost the
/// same whatever the order. With more kept (a compact formation, a bound still large) every
/// robot is sorted by insertion from its last order, as before (robots move little then).
/// The result is the same minimum, bit for bit, as over every pair: each pair's distance is
/// the same expression, and the pairs skipped are farther apart than the bound.
#[derive(Debug, Clone, PartialEq)]
struct ClosestPair {
    /// per lane: the robots sorted along the axis at the last sample that sorted them all
    order: Vec<Vec<usize>>,
    /// scratch: this sample's positions in one lane
    xy: Vec<[f64; 2]>,
    filter: CellFilter,
}

impl ClosestPair {
    fn new(robots: usize, lanes: usize) -> Self {
        let sweep = robots > ALL_PAIRS_UP_TO;
        ClosestPair {
            order: if sweep { vec![(0..robots).collect(); lanes] } else { Vec::new() },
            xy: if sweep { vec![[0.0; 2]; robots] } else { Vec::new() },
            filter: CellFilter::new(if sweep { robots } else { 0 }),
        }
    }

    /// The smaller of `bound` and this sample's smallest squared distance [m^2], in the
    /// lanes of `live` (the others keep `bound`).
    #[inline(always)]
    fn closest<R: Real>(&mut self, robots: &[RobotSample<R>], bound: R, live: R::Mask) -> R {
        if self.order.is_empty() {
            return every_pair(robots, bound);
        }
        let mut out = [0.0; MAX_LANES];
        for (j, slot) in out.iter_mut().enumerate().take(R::LANES) {
            *slot = bound.lane(j);
            if live.lane(j) {
                for (p, r) in self.xy.iter_mut().zip(robots) {
                    *p = [r.pose.x.lane(j), r.pose.y.lane(j)];
                }
                *slot = self.sweep(j, *slot);
            }
        }
        R::from_lanes(|j| out[j])
    }

    /// Lane j's smallest squared distance over `self.xy`, below `best`.
    fn sweep(&mut self, j: usize, best: f64) -> f64 {
        if best == 0.0 {
            return best; // no distance is below 0
        }
        let xy = &self.xy;
        let spread = |a: usize| {
            let (lo, hi) =
                xy.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[a]), hi.max(p[a])));
            hi - lo
        };
        let axis = usize::from(spread(1) > spread(0));
        if let Some(kept) = self.filter.kept(xy, axis, reach(best)) {
            kept.sort_unstable_by(|&a, &b| xy[a][axis].total_cmp(&xy[b][axis]));
            return sweep_sorted(xy, axis, kept, best);
        }
        let order = &mut self.order[j];
        insertion_sort(order, |i| xy[i][axis]);
        sweep_sorted(xy, axis, order, best)
    }
}

/// A pair this far apart on an axis is farther apart than sqrt(best): the margin covers the
/// rounding of the square root and of the squares.
fn reach(best: f64) -> f64 {
    best.sqrt() * (1.0 + 1e-9)
}

/// The smaller of `best` and the smallest squared distance of the pairs of `order` (sorted
/// along `axis`, NaN last) closer than sqrt(best) on the axis.
fn sweep_sorted(xy: &[[f64; 2]], axis: usize, order: &[usize], mut best: f64) -> f64 {
    let mut limit = reach(best);
    for (k, &a) in order.iter().enumerate() {
        for &b in &order[k + 1..] {
            let gap = xy[b][axis] - xy[a][axis];
            // NaN positions sort last: past one, every pair is NaN (no distance at all)
            if gap >= limit || gap.is_nan() {
                break;
            }
            let (dx, dy) = (xy[a][0] - xy[b][0], xy[a][1] - xy[b][1]);
            let d2 = dx * dx + dy * dy;
            if d2 < best {
                best = d2;
                limit = reach(best);
            }
        }
    }
    best
}

/// Sorts `order` by `key` (stable; fast when it is nearly sorted already). A NaN key sorts
/// last.
fn insertion_sort(order: &mut [usize], key: impl Fn(usize) -> f64) {
    let before = |a: f64, b: f64| a < b || (b.is_nan() && !a.is_nan());
    for i in 1..order.len() {
        let mut k = i;
        while k > 0 && before(key(order[k]), key(order[k - 1])) {
            order.swap(k, k - 1);
            k -= 1;
        }
    }
}

/// The robots that may be closer than `limit` to another on an axis, found without sorting:
/// the axis cut into cells of w, the power of two at or above `limit`, each cell a bit of a
/// table of 64 per robot (cell index modulo the table's size). Two robots whose computed gap
/// is below `limit` are less than w apart, so they lie in the same cell or in neighbouring
/// ones (x / w is exact for a power of two, and truncation puts no two values less than 1
/// apart more than one cell apart): both are kept. A robot alone in its cell with both
/// neighbours empty is not, nor one whose coordinate is not finite (no distance to it is).
/// Two branch-free passes over the robots, whatever their order; robots of other cells that
/// share a bit are kept too (the sweep then skips them).
#[derive(Debug, Clone, PartialEq)]
struct CellFilter {
    /// bit h: some robot's cell is h (modulo the table); `twice`: at least two are
    once: Vec<u64>,
    twice: Vec<u64>,
    /// scratch: each robot's bit, and the robots kept
    bits: Vec<usize>,
    kept: Vec<usize>,
}

impl CellFilter {
    /// Bits per robot: about one robot in twenty shares a bit, or a neighbour's, by chance.
    const BITS_PER_ROBOT: usize = 64;

    fn new(robots: usize) -> Self {
        let words = (robots * Self::BITS_PER_ROBOT).next_power_of_two().div_ceil(64);
        CellFilter { once: vec![0; words], twice: vec![0; words], bits: vec![0; robots], kept: vec![0; robots] }
    }

    /// The robots of `xy` to sweep for pairs closer than `limit` on `axis`, when they are at
    /// most half (else every robot is swept, in the order kept from the sample before).
    fn kept(&mut self, xy: &[[f64; 2]], axis: usize, limit: f64) -> Option<&mut [usize]> {
        // within this range x / w is exact for every coordinate that does not overflow
        if !(1e-300..1e300).contains(&limit) {
            return None;
        }
        let unit = (1u64 << 52) - 1;
        let inv = 1.0 / f64::from_bits((limit.to_bits() + unit) & !unit);
        let mask = self.once.len() * 64 - 1;
        self.once.fill(0);
        self.twice.fill(0);
        for (bit, p) in self.bits.iter_mut().zip(xy) {
            // saturating for coordinates beyond i64 (those robots share a cell), NaN to 0
            *bit = (p[axis] * inv) as i64 as usize & mask;
            let (word, one) = (*bit / 64, 1u64 << (*bit % 64));
            self.twice[word] |= self.once[word] & one;
            self.once[word] |= one;
        }
        let set = |table: &[u64], bit: usize| (table[bit / 64] >> (bit % 64)) & 1 == 1;
        let mut n = 0;
        for (i, (&bit, p)) in self.bits.iter().zip(xy).enumerate() {
            // `|`, not `||`: no branch to mispredict
            let near =
                set(&self.twice, bit) | set(&self.once, bit.wrapping_sub(1) & mask) | set(&self.once, (bit + 1) & mask);
            self.kept[n] = i;
            n += usize::from(near & p[axis].is_finite());
        }
        (2 * n <= xy.len()).then(|| &mut self.kept[..n])
    }
}

/// The smaller of `bound` and the smallest squared distance between two robots' axle
/// midpoints at this sample [m^2], over every pair.
#[inline(always)]
fn every_pair<R: Real>(robots: &[RobotSample<R>], bound: R) -> R {
    let mut best = bound;
    for (i, a) in robots.iter().enumerate() {
        for b in &robots[i + 1..] {
            let (dx, dy) = (a.pose.x - b.pose.x, a.pose.y - b.pose.y);
            best = best.min(dx * dx + dy * dy);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::{stream, unit_interval};
    use rand::Rng;

    fn unit(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
        unit_interval(rng.next_u64())
    }

    fn robots_at(xy: &[[f64; 2]]) -> Vec<RobotSample<f64>> {
        xy.iter()
            .map(|p| {
                let mut r = RobotSample::empty();
                (r.pose.x, r.pose.y) = (p[0], p[1]);
                r
            })
            .collect()
    }

    /// docs/metrics.md's tables: every row's names (in backticks) and units (one for all of
    /// the row's names, or one each).
    fn documented_units() -> std::collections::HashMap<String, String> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/metrics.md");
        let page = std::fs::read_to_string(path).expect("docs/metrics.md");
        let mut units = std::collections::HashMap::new();
        for line in page.lines().filter(|l| l.starts_with("| `")) {
            let cells: Vec<&str> = line.trim_start_matches("| ").split(" | ").collect();
            let names: Vec<&str> = cells[0].split(", ").map(|n| n.trim_matches('`')).collect();
            let row_units: Vec<&str> = cells[1].split(", ").collect();
            assert!(row_units.len() == 1 || row_units.len() == names.len(), "docs/metrics.md: {line}");
            for (i, name) in names.iter().enumerate() {
                let unit = row_units[if row_units.len() == 1 { 0 } else { i }];
                assert!(units.insert(name.to_string(), unit.to_string()).is_none(), "{name} twice in docs/metrics.md");
            }
        }
        units
    }

    #[test]
    fn every_metric_is_documented_with_its_unit() {
        let documented = documented_units();
        let tables = METRIC_NAMES.iter().zip(METRIC_UNITS).chain(ROBOT_METRIC_NAMES.iter().zip(ROBOT_METRIC_UNITS));
        for (name, unit) in tables {
            assert_eq!(documented.get(*name).map(String::as_str), Some(unit), "{name} in docs/metrics.md");
        }
        // and the page names no metric the core does not have
        for name in documented.keys() {
            assert!(METRIC_NAMES.contains(&name.as_str()) || ROBOT_METRIC_NAMES.contains(&name.as_str()), "{name}");
        }
    }

    #[test]
    fn the_tables_give_values_in_the_order_of_their_names() {
        // values() puts each field at its name's place (counts and flags as numbers)
        let mut r = RobotMetrics::default();
        (r.rms_e_d, r.rms_e_leader, r.singular_samples, r.converged) = (0.0, 2.0, 16, true);
        (r.peak_v, r.safety_infeasible_samples) = (17.0, 27);
        let v = r.values();
        let named = [("rms_e_d", 0.0), ("rms_e_leader", 2.0), ("singular_samples", 16.0), ("peak_v", 17.0)];
        for (name, want) in named.into_iter().chain([("converged", 1.0), ("safety_infeasible_samples", 27.0)]) {
            assert_eq!(v[ROBOT_METRIC_NAMES.iter().position(|n| *n == name).unwrap()], want, "{name}");
        }
        let m = Metrics { samples: 12001, t_end: 60.0, collision: true, ..Metrics::default() };
        let at = |name: &str| m.values()[METRIC_NAMES.iter().position(|n| *n == name).unwrap()];
        assert_eq!((at("samples"), at("t_end"), at("collision"), at("converged")), (12001.0, 60.0, 1.0, 0.0));
        assert!(robot_metric_applies("rms_e_leader", true) && !robot_metric_applies("rms_e_leader", false));
        assert!(robot_metric_applies("min_d", false) && !robot_metric_applies("min_d", true));
        assert!(robot_metric_applies("effort", true) && robot_metric_applies("effort", false));
        assert!(!robot_metric_applies("no_such_metric", true));
    }

    #[test]
    fn the_sweep_finds_the_minimum_of_every_pair_bit_for_bit() {
        let mut rng = stream(7, 0);
        for trial in 0..200 {
            let n = 9 + trial % 60;
            let mut pairs = ClosestPair::new(n, 1);
            let (mut best_sweep, mut best_all) = (f64::INFINITY, f64::INFINITY);
            // a column, a line, a cloud, and ties on the axis, moving over a few samples
            let mut xy: Vec<[f64; 2]> = (0..n)
                .map(|i| match trial % 4 {
                    0 => [1e-3 * unit(&mut rng), 0.3 * i as f64],
                    1 => [0.3 * i as f64, 0.0],
                    2 => [unit(&mut rng), unit(&mut rng)],
                    _ => [(i % 3) as f64, unit(&mut rng)],
                })
                .collect();
            for _ in 0..5 {
                let robots = robots_at(&xy);
                best_sweep = pairs.closest(&robots, best_sweep, true);
                best_all = every_pair(&robots, best_all);
                assert_eq!(best_sweep.to_bits(), best_all.to_bits(), "trial {trial}");
                for p in &mut xy {
                    p[0] += 0.05 * (unit(&mut rng) - 0.5);
                    p[1] += 0.05 * (unit(&mut rng) - 0.5);
                }
            }
        }
    }

    /// Robots in one of the sweep's hard cases: a random cloud of size `scale`, a column
    /// (every x equal), near-coincident pairs far apart, coincident robots, coordinates
    /// around 1e12 or beyond i64's cells, signed zeros and cell edges, and robots at NaN or
    /// infinity among others.
    fn configuration(kind: usize, n: usize, scale: f64, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<[f64; 2]> {
        let mut u = || unit(rng) - 0.5;
        (0..n)
            .map(|i| match kind {
                0 => [scale * u(), scale * u()],
                1 => [3.0, 0.3 * i as f64 + 1e-9 * u()],
                2 => {
                    let base = [scale * 1e4 * u(), scale * 1e4 * u()];
                    [base[0] + (i % 2) as f64 * 1e-5 * scale, base[1]]
                }
                3 => [(i % 4) as f64, (i % 3) as f64],
                4 => [1e12 + scale * u(), -1e12 + scale * u()],
                5 => [1e300 * u(), 1e17 * u()],
                6 => [if i % 2 == 0 { 0.0 } else { -0.0 } + scale * (i / 3) as f64 * 0.5f64.powi(20), (i % 5) as f64],
                _ => match i % 7 {
                    0 => [f64::NAN, u()],
                    1 => [u(), f64::NAN],
                    2 => [f64::INFINITY, u()],
                    3 => [f64::NEG_INFINITY, f64::INFINITY],
                    _ => [scale * u(), scale * u()],
                },
            })
            .collect()
    }

    #[test]
    fn the_closest_pair_is_every_pairs_minimum_bit_for_bit_whatever_the_churn() {
        let mut rng = stream(27, 0);
        for (trial, n) in [2, 3, 9, 10, 17, 64, 100, 1000].into_iter().cycle().take(8 * 24).enumerate() {
            let (kind, scale): (usize, f64) = (trial % 8, [1e-6, 1e-2, 1.0, 1e3, 1e6][trial % 5]);
            let mut pairs = ClosestPair::new(n, 1);
            // from no bound, and from a bound below most pairs (the cell filter from the start)
            let start = if trial % 3 == 0 { f64::INFINITY } else { (scale * 1e-3).powi(2) };
            let (mut best_pairs, mut best_all) = (start, start);
            let mut xy = configuration(kind, n, scale, &mut rng);
            for sample in 0..4 {
                let robots = robots_at(&xy);
                best_pairs = pairs.closest(&robots, best_pairs, true);
                best_all = every_pair(&robots, best_all);
                assert_eq!(best_pairs.to_bits(), best_all.to_bits(), "n {n} kind {kind} scale {scale} sample {sample}");
                // churn: every robot jumps, or the formation is drawn again in a new order
                if sample % 2 == 0 {
                    xy = configuration(kind, n, scale, &mut rng);
                    xy.rotate_left(n / 3);
                } else {
                    for p in &mut xy {
                        (p[0], p[1]) =
                            (p[0] + scale * (unit(&mut rng) - 0.5), p[1] + 0.1 * scale * (unit(&mut rng) - 0.5));
                    }
                }
            }
        }
    }

    #[test]
    fn the_cell_filter_keeps_both_robots_of_every_pair_closer_than_its_limit() {
        let mut rng = stream(27, 1);
        for trial in 0..400 {
            let n = [9, 30, 200][trial % 3];
            let scale: f64 = [1e-6, 1.0, 1e3, 1e6][trial % 4];
            let mut xy = configuration(trial % 8, n, scale, &mut rng);
            // robots on a cell's edges: multiples of a power of two and their neighbours
            let w = 0.5f64.powi(trial as i32 % 40 - 10);
            for (i, p) in xy.iter_mut().enumerate().take(n / 3) {
                p[0] = [w * (i / 2) as f64, (w * (i / 2) as f64).next_down(), -w * (i / 2) as f64][i % 3];
            }
            let limit = [w, w * 0.75, w * (1.0 - 1e-12)][trial % 3];
            let mut filter = CellFilter::new(n);
            let Some(kept) = filter.kept(&xy, 0, limit) else { continue };
            let kept: std::collections::HashSet<usize> = kept.iter().copied().collect();
            for a in 0..n {
                for b in a + 1..n {
                    if (xy[b][0] - xy[a][0]).abs() < limit {
                        assert!(kept.contains(&a) && kept.contains(&b), "trial {trial}: {:?} {:?}", xy[a], xy[b]);
                    }
                }
            }
        }
    }

    #[test]
    fn the_closest_pair_in_lanes_is_each_lanes_alone_bit_for_bit() {
        use crate::lane::{F64x8, M64x8};
        let mut rng = stream(27, 2);
        let n = 40;
        let (mut lanes, mut alone) = (ClosestPair::new(n, 8), vec![ClosestPair::new(n, 1); 8]);
        let (mut best, mut best_alone) = (F64x8::splat(f64::INFINITY), [f64::INFINITY; 8]);
        for sample in 0..6 {
            let xy: Vec<Vec<[f64; 2]>> = (0..8).map(|j| configuration(j, n, 10.0, &mut rng)).collect();
            let robots: Vec<RobotSample<F64x8>> = (0..n)
                .map(|i| {
                    let mut r = RobotSample::empty();
                    (r.pose.x, r.pose.y) = (F64x8::from_lanes(|j| xy[j][i][0]), F64x8::from_lanes(|j| xy[j][i][1]));
                    r
                })
                .collect();
            // lane 3 stops after two samples: it keeps its bound
            let live = M64x8::from_lanes(|j| j != 3 || sample < 2);
            best = lanes.closest(&robots, best, live);
            for j in (0..8).filter(|&j| live.lane(j)) {
                best_alone[j] = alone[j].closest(&robots_at(&xy[j]), best_alone[j], true);
            }
            for (j, want) in best_alone.iter().enumerate() {
                assert_eq!(best.lane(j).to_bits(), want.to_bits(), "lane {j} sample {sample}");
            }
        }
    }
}
