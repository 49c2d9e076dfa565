//! A follower's onboard range-bearing sensor (`[sensor]`, `kind = "onboard"`; docs/model.md,
//! "Onboard sensing"): it measures (d, alpha) of eqs. 7-8 directly, the range and the
//! bearing of its leader's front point seen from its own, every `interval`-th sample, with
//! Gaussian noise on each, only where the leader is in view (|wrap(alpha - axis)| <= fov / 2
//! and d <= max_range) and not dropped; a measurement reaches the law `latency` samples
//! later. Between measurements the law holds the last one it got; before the first it sees
//! the formation target (d*, alpha*), so that it stands still without feed-forward.
//!
//! One [`RangeBearing`] per lane (a run's draws come from its own stream, whatever lane it
//! occupies): three draws a measuring sample (two normals and the dropout's uniform), in view
//! or not, so a draw never depends on the path. The queue in flight is sized at setup.

use std::collections::VecDeque;
use std::f64::consts::PI;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::math::wrap_angle;
use crate::random::{standard_normal_pair, unit_interval};
use crate::scenario::rules::{delay_samples, message_interval};
use crate::scenario::{SensorKind, SensorSpec};

/// What the law uses at a sample, and whether a new measurement reached it then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// range [m] (held, or d* before the first measurement)
    pub d: f64,
    /// bearing [rad] (held, or alpha* before the first measurement)
    pub alpha: f64,
    /// whether a new measurement reached the law at this sample
    pub fresh: bool,
}

/// One run's range-bearing sensor of one follower.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeBearing {
    range_noise: f64,
    bearing_noise: f64,
    axis: f64,
    half_fov: f64,
    max_range: f64,
    dropout: f64,
    interval: u64,
    latency: u64,
    rng: ChaCha8Rng,
    /// (arrives, d, alpha) of the measurements in flight, oldest first
    in_flight: VecDeque<(u64, f64, f64)>,
    held: (f64, f64),
}

impl RangeBearing {
    /// Whether `spec` asks for an onboard sensor.
    pub fn is_onboard(spec: &SensorSpec) -> bool {
        spec.kind == SensorKind::Onboard
    }

    /// The sensor of `spec` at sampling period `ts` [s] (the rules hold: whole samples), for
    /// a follower whose target is (`d_star`, `alpha_star`).
    pub fn new(spec: &SensorSpec, ts: f64, target: (f64, f64), rng: ChaCha8Rng) -> Self {
        let (interval, latency) = (message_interval(spec.rate, ts), delay_samples(spec.latency, ts));
        RangeBearing {
            range_noise: spec.range_noise,
            bearing_noise: spec.bearing_noise,
            axis: spec.axis,
            half_fov: spec.fov / 2.0,
            max_range: spec.max_range,
            dropout: spec.dropout,
            interval,
            latency,
            rng,
            // one measurement a measuring sample, each in flight for `latency` samples
            in_flight: VecDeque::with_capacity((latency / interval + 2) as usize),
            held: target,
        }
    }

    /// Whether a leader at (`d`, `alpha`) is in view (before the dropout).
    pub fn in_view(&self, d: f64, alpha: f64) -> bool {
        let off_axis = wrap_angle(alpha - self.axis).abs();
        // the whole circle sees every bearing, pi itself included, whatever wrap gives
        (self.half_fov >= PI || off_axis <= self.half_fov) && (self.max_range == 0.0 || d <= self.max_range)
    }

    /// Sample k: measures the true (`d`, `alpha`) where k is a measuring sample, and gives
    /// what reaches the law now.
    pub fn step(&mut self, k: u64, d: f64, alpha: f64) -> Reading {
        if k.is_multiple_of(self.interval) {
            let (n_range, n_bearing) = standard_normal_pair(&mut self.rng);
            let kept = unit_interval(self.rng.next_u64()) >= self.dropout;
            if kept && self.in_view(d, alpha) {
                // a range is a distance: noise that would make it negative folds back
                let range = (d + self.range_noise * n_range).abs();
                let bearing = wrap_angle(alpha + self.bearing_noise * n_bearing);
                self.in_flight.push_back((k + self.latency, range, bearing));
            }
        }
        let mut fresh = false;
        while let Some(&(arrives, range, bearing)) = self.in_flight.front() {
            if arrives > k {
                break;
            }
            self.in_flight.pop_front();
            (self.held, fresh) = ((range, bearing), true);
        }
        Reading { d: self.held.0, alpha: self.held.1, fresh }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::stream;

    fn spec(edit: impl FnOnce(&mut SensorSpec)) -> SensorSpec {
        let mut s = SensorSpec { kind: SensorKind::Onboard, ..SensorSpec::default() };
        edit(&mut s);
        s
    }

    #[test]
    fn without_noise_limits_or_delay_it_reads_the_truth_every_sample() {
        let mut sensor = RangeBearing::new(&spec(|_| {}), 0.01, (0.3, 1.0), stream(0, 1));
        for k in 0..50 {
            let (d, alpha) = (0.2 + 0.01 * k as f64, -3.0 + 0.12 * k as f64);
            assert_eq!(sensor.step(k, d, alpha), Reading { d, alpha, fresh: true });
        }
    }

    #[test]
    fn latency_and_rate_deliver_each_measurement_late_and_hold_it() {
        // ts 0.01: a measurement every 4th sample, 3 samples late
        let mut sensor =
            RangeBearing::new(&spec(|s| (s.rate, s.latency) = (25.0, 0.03)), 0.01, (0.3, 1.0), stream(0, 1));
        for k in 0..40u64 {
            let reading = sensor.step(k, k as f64, 0.0);
            let newest = if k >= 3 { Some((k - 3) / 4 * 4) } else { None };
            assert_eq!(reading.d, newest.map_or(0.3, |s| s as f64), "k {k}");
            assert_eq!(reading.fresh, k >= 3 && (k - 3) % 4 == 0, "k {k}");
        }
    }

    #[test]
    fn out_of_view_or_range_there_is_no_measurement() {
        let half_pi = std::f64::consts::FRAC_PI_2;
        let s = spec(|s| (s.axis, s.fov, s.max_range) = (half_pi, 1.0, 2.0));
        let mut sensor = RangeBearing::new(&s, 0.01, (0.3, half_pi), stream(0, 1));
        assert!(sensor.step(0, 1.0, half_pi + 0.49).fresh);
        let held = sensor.step(1, 1.0, half_pi + 0.51); // outside the 1 rad wide view
        assert_eq!(held, Reading { d: 1.0, alpha: half_pi + 0.49, fresh: false });
        assert!(!sensor.step(2, 2.01, half_pi).fresh); // beyond the range
        assert!(sensor.step(3, 2.0, half_pi - 0.5).fresh);
        // the whole circle sees behind too, across the wrap
        let mut all = RangeBearing::new(&spec(|_| {}), 0.01, (0.3, 0.0), stream(0, 1));
        assert!(all.step(0, 1.0, PI).fresh && all.step(1, 1.0, -PI + 1e-12).fresh);
    }

    #[test]
    fn noise_and_dropout_have_their_moments_and_follow_the_seed() {
        let s = spec(|s| (s.range_noise, s.bearing_noise, s.dropout) = (0.01, 0.02, 0.25));
        let mut sensor = RangeBearing::new(&s, 0.01, (0.3, 1.0), stream(7, 3));
        let (n, mut got, mut range, mut bearing) = (40_000u64, 0u64, Vec::new(), Vec::new());
        for k in 0..n {
            let r = sensor.step(k, 1.0, 0.5);
            if r.fresh {
                got += 1;
                range.push(r.d - 1.0);
                bearing.push(r.alpha - 0.5);
            }
        }
        let kept = got as f64 / n as f64;
        // binomial: 0.75 +- 4 standard deviations (0.0022)
        assert!((kept - 0.75).abs() < 0.009, "{kept}");
        let moments = |x: &[f64]| {
            let mean = x.iter().sum::<f64>() / x.len() as f64;
            (mean, (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64).sqrt())
        };
        let ((m_r, s_r), (m_b, s_b)) = (moments(&range), moments(&bearing));
        assert!(m_r.abs() < 4.0 * 0.01 / (got as f64).sqrt() && (s_r / 0.01 - 1.0).abs() < 0.02, "{m_r} {s_r}");
        assert!(m_b.abs() < 4.0 * 0.02 / (got as f64).sqrt() && (s_b / 0.02 - 1.0).abs() < 0.02, "{m_b} {s_b}");
        // the same seed, the same draws; another, others
        let run = |seed| {
            let mut x = RangeBearing::new(&s, 0.01, (0.3, 1.0), stream(seed, 3));
            (0..100).map(|k| x.step(k, 1.0, 0.5)).collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }
}
