//! Four runs advanced in lock-step, one per SIMD lane: the batch engine's fast path.
//!
//! One run's sample is one long chain of dependent operations, so the scalar simulator
//! leaves most of the core's arithmetic units idle. Four independent runs in the lanes of
//! `wide::f64x4` fill them. This module is the *same equations in the same order* as the
//! scalar path ([`crate::simulator`], [`crate::controllers`], [`crate::singularity`],
//! [`crate::plant`]), written on lanes: every lane's arithmetic is bit-identical to the scalar
//! run of its scenario (tested), so a batch equals the same runs done one by one.
//!
//! It covers the paper's model: ideal unicycles, exact sensing, no disturbance, the paper's
//! laws ([`eligible`]); four runs go together when they share the sample count, period,
//! substeps and reference shape ([`compatible`]). Everything else runs scalar.
//! Each lane's samples go through the scalar [`MetricsAccumulator`], so metrics are those of
//! the scalar path by construction. A lane whose run stops early (coincident front points, a
//! non-finite input) is masked: its later samples are not observed.

use std::f64::consts::{PI, TAU};

use wide::f64x4;

use crate::error::Error;
use crate::kinematics::Vec2;
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::relative_state::check_distance;
use crate::scenario::{DisturbanceKind, Law, PlantKind, Scenario};
use crate::sensing::PoseSensor;
use crate::simulator::check_inputs;

/// Runs per lock-step group.
pub const LANES: usize = 4;

type V = f64x4;

/// Whether a scenario's run can go through the lock-step path.
pub fn eligible(s: &Scenario) -> bool {
    s.plant.kind == PlantKind::Kinematic
        && PoseSensor::is_exact(&s.measurement)
        && s.disturbance.leader.kind == DisturbanceKind::None
        && s.disturbance.follower.kind == DisturbanceKind::None
        && s.leader.law == Law::Paper
        && s.follower.law == Law::Paper
}

/// Whether two eligible runs can share a group: the loop's shape must be the same.
pub fn compatible(a: &Scenario, b: &Scenario) -> bool {
    a.n_samples() == b.n_samples()
        && a.sim.ts.to_bits() == b.sim.ts.to_bits()
        && a.sim.substeps == b.sim.substeps
        && a.reference.kind == b.reference.kind
}

/// Lane-wise helpers with the scalar path's exact semantics.
#[inline]
fn lanes(f: impl Fn(usize) -> f64) -> V {
    V::new([f(0), f(1), f(2), f(3)])
}

/// [`crate::relative_state::wrap_angle`] on lanes.
#[inline]
fn wrap(a: V) -> V {
    let (pi, tau) = (V::splat(PI), V::splat(TAU));
    let in_range = a.simd_gt(-pi) & a.simd_le(pi);
    let r = a - tau * ((a + pi) / tau).floor();
    let r = r.simd_le(-pi).select(r + tau, r.simd_gt(pi).select(r - tau, r));
    in_range.select(a, r)
}

/// [`crate::controllers::sign`] on lanes (sign(0) = 0).
#[inline]
fn sign(x: V) -> V {
    let zero = V::ZERO;
    x.simd_gt(zero).select(V::ONE, x.simd_lt(zero).select(-V::ONE, zero))
}

/// A 2-vector on lanes.
#[derive(Clone, Copy)]
struct V2(V, V);

/// Lane j of the result is `f(j)`, per component.
#[inline]
fn v2(f: impl Fn(usize) -> [f64; 2]) -> V2 {
    V2(lanes(|j| f(j)[0]), lanes(|j| f(j)[1]))
}

/// One controller's gains and integrators on lanes.
#[derive(Clone, Copy)]
struct Surface {
    beta: V2,
    lambda: V2,
    m: V2,
    z: V2,
    nu: V2,
}

impl Surface {
    fn new(beta: V2, lambda: V2, m: V2) -> Self {
        Surface { beta, lambda, m, z: V2(V::ZERO, V::ZERO), nu: V2(V::ZERO, V::ZERO) }
    }

    /// sigma = e + beta z; Lambda sigma + nu (eqs. 19, 23 / 28, 32).
    #[inline]
    fn sigma_and_virtual_input(&self, e: V2) -> (V2, V2) {
        let sigma = V2(e.0 + self.beta.0 * self.z.0, e.1 + self.beta.1 * self.z.1);
        let v = V2(self.lambda.0 * sigma.0 + self.nu.0, self.lambda.1 * sigma.1 + self.nu.1);
        (sigma, v)
    }

    /// z <- z + Ts e; nu <- nu + Ts M sign(sigma).
    #[inline]
    fn advance(&mut self, e: V2, sigma: V2, ts: V) {
        self.z = V2(self.z.0 + ts * e.0, self.z.1 + ts * e.1);
        self.nu = V2(self.nu.0 + ts * (self.m.0 * sign(sigma.0)), self.nu.1 + ts * (self.m.1 * sign(sigma.1)));
    }
}

/// Poses of one robot in four runs.
#[derive(Clone, Copy)]
struct Poses {
    x: V,
    y: V,
    theta: V,
}

/// One RK4 step of eq. (1) on lanes, given the stage trigonometry
/// ([`crate::plant::rk4_unicycle_with`]).
#[inline]
fn rk4(p: Poses, v: V, w: V, h: V, start: (V, V), mid: (V, V), end: (V, V)) -> Poses {
    let two = V::splat(2.0);
    let h6 = h / V::splat(6.0);
    let (k1x, k1y) = (v * start.1, v * start.0);
    let (k2x, k2y) = (v * mid.1, v * mid.0);
    let (k4x, k4y) = (v * end.1, v * end.0);
    Poses {
        x: p.x + h6 * (k1x + two * k2x + two * k2x + k4x),
        y: p.y + h6 * (k1y + two * k2y + two * k2y + k4y),
        theta: p.theta + h6 * (w + two * w + two * w + w),
    }
}

/// Four compatible, eligible runs to their metrics. `scenarios` must have been validated
/// (they come from [`crate::simulator::Simulation::new`]'s checks in the batch engine).
pub fn run_metrics4(s: [&Scenario; LANES]) -> [(Metrics, Option<Error>); LANES] {
    let n = s[0].n_samples();
    let ts_s = s[0].sim.ts;
    let substeps = s[0].sim.substeps;
    let ts = V::splat(ts_s);
    let h = V::splat(ts_s / f64::from(substeps));
    let half_h = V::splat(0.5) * h;
    let figure_eight = s[0].reference.kind == crate::scenario::ReferenceKind::FigureEight;

    let l = lanes(|j| s[j].robot.l);
    let d_star = lanes(|j| s[j].formation.d_star);
    let alpha_star = lanes(|j| s[j].formation.alpha_star);
    let delta = lanes(|j| s[j].follower.singular_threshold);
    let (cx, cy) = (lanes(|j| s[j].reference.center[0]), lanes(|j| s[j].reference.center[1]));
    let radius = lanes(|j| s[j].reference.radius);
    let omega_ref = lanes(|j| s[j].reference.omega);
    let mut leader_ctl = Surface::new(v2(|j| s[j].leader.beta), v2(|j| s[j].leader.lambda), v2(|j| s[j].leader.m));
    let mut follower_ctl =
        Surface::new(v2(|j| s[j].follower.beta), v2(|j| s[j].follower.lambda), v2(|j| s[j].follower.m));
    let pose = |p: fn(&Scenario) -> [f64; 3]| Poses {
        x: lanes(|j| p(s[j])[0]),
        y: lanes(|j| p(s[j])[1]),
        theta: lanes(|j| p(s[j])[2]),
    };
    let mut lp = pose(|s| s.leader.pose);
    let mut fp = pose(|s| s.follower.pose);

    let mut metrics = LaneMetrics::new(s.map(MetricsAccumulator::for_scenario));
    let mut stop: [Option<Error>; LANES] = [None, None, None, None];
    let mut live: u32 = (1 << LANES) - 1;

    for k in 0..n {
        let t_s = k as f64 * ts_s;
        let t = V::splat(t_s);
        // step 1: front points (eq. 3), relative state (eqs. 7-8), reference
        let (sl, cl) = lp.theta.sin_cos();
        let (sf, cf) = fp.theta.sin_cos();
        let (sp, cp) = (omega_ref * t).sin_cos();
        let lf = V2(lp.x + l * cl, lp.y + l * sl);
        let ff = V2(fp.x + l * cf, fp.y + l * sf);
        let (dx, dy) = (lf.0 - ff.0, lf.1 - ff.1);
        let d = (dx * dx + dy * dy).sqrt();
        let alpha = wrap(fp.theta - dy.atan2(dx));
        let (cos_beta, sin_beta) = (dx / d, dy / d);
        let sin_alpha = sf * cos_beta - cf * sin_beta;
        let cos_alpha = cf * cos_beta + sf * sin_beta;
        let reference = if figure_eight {
            V2(cx + radius * sp, cy + radius * (sp * cp))
        } else {
            V2(cx + radius * cp, cy + radius * sp)
        };

        // steps 2-3, the leader (eq. 32): u = -A_l^-1 (Lambda sigma + nu)
        let e_l = V2(lf.0 - reference.0, lf.1 - reference.1);
        let (sigma_l, vl) = leader_ctl.sigma_and_virtual_input(e_l);
        let u_l = V2(-(cl * vl.0 + sl * vl.1), -((-sl / l) * vl.0 + (cl / l) * vl.1));
        leader_ctl.advance(e_l, sigma_l, ts);

        // steps 2-3, the follower (eq. 23) with the damped inverse (crate::singularity)
        let e_f = V2(d - d_star, wrap(alpha - alpha_star));
        let (sigma_f, vf) = follower_ctl.sigma_and_virtual_input(e_f);
        let adj = [-d - l * cos_alpha, l * d * sin_alpha, sin_alpha, d * cos_alpha];
        let det_scaled = -(d * cos_alpha + l);
        let det_b = det_scaled / d;
        let exact = det_b.abs().simd_ge(delta);
        let gain = det_scaled / (d * d * delta * delta);
        let m = adj.map(|a| exact.select(a / det_scaled, a * gain));
        let u_f = V2(m[0] * vf.0 + m[1] * vf.1, m[2] * vf.0 + m[3] * vf.1);
        follower_ctl.advance(e_f, sigma_f, ts);

        // lanes whose run stops at this sample (the scalar loop's checks, in its order)
        let (da, ul, uf) = (d.to_array(), [u_l.0.to_array(), u_l.1.to_array()], [u_f.0.to_array(), u_f.1.to_array()]);
        for j in 0..LANES {
            if stop[j].is_some() {
                continue;
            }
            let (u_leader, u_follower) = (Vec2::new(ul[0][j], ul[1][j]), Vec2::new(uf[0][j], uf[1][j]));
            stop[j] = check_distance(da[j], t_s).and_then(|()| check_inputs(u_leader, u_follower, t_s)).err();
            if stop[j].is_some() {
                live &= !(1 << j);
            }
        }
        metrics.observe(k, t_s, live, LaneSample { e_eta: e_f, e_leader: e_l, det_b, exact, d, u_l, u_f });
        if live == 0 || k + 1 == n {
            break;
        }

        // step 4: both robots with u_k held (+ a zero disturbance, as the scalar path adds)
        let (vl, wl) = (u_l.0 + V::ZERO, u_l.1 + V::ZERO);
        let (vf, wf) = (u_f.0 + V::ZERO, u_f.1 + V::ZERO);
        let (mut start_l, mut start_f) = ((sl, cl), (sf, cf));
        for step in 0..substeps {
            if step > 0 {
                start_l = lp.theta.sin_cos();
                start_f = fp.theta.sin_cos();
            }
            let (mid_l, mid_f) = ((lp.theta + half_h * wl).sin_cos(), (fp.theta + half_h * wf).sin_cos());
            let (end_l, end_f) = ((lp.theta + h * wl).sin_cos(), (fp.theta + h * wf).sin_cos());
            lp = rk4(lp, vl, wl, h, start_l, mid_l, end_l);
            fp = rk4(fp, vf, wf, h, start_f, mid_f, end_f);
        }
    }
    let acc = metrics.into_accumulators();
    std::array::from_fn(|j| match stop[j].take() {
        Some(e) => (acc[j].finish(false), Some(e)),
        None => (acc[j].finish(true), None),
    })
}

/// What the metrics need of one sample, on lanes.
struct LaneSample {
    e_eta: V2,
    e_leader: V2,
    det_b: V,
    /// lanes where the exact inverse was used (a mask; the others engaged the policy)
    exact: V,
    d: V,
    u_l: V2,
    u_f: V2,
}

/// A lane mask from the low bits of `bits`.
#[inline]
fn mask(bits: u32) -> V {
    lanes(|j| if bits & (1 << j) != 0 { f64::from_bits(u64::MAX) } else { 0.0 })
}

/// [`MetricsAccumulator::observe`] on lanes: the same updates in the same order, each lane
/// folding only its live samples; at the end the lanes go back into the scalar accumulators,
/// whose `finish` makes the metrics.
struct LaneMetrics {
    acc: [MetricsAccumulator; LANES],
    bands: [V; 3],
    k_tail: [u64; LANES],
    sum_sq: [V; 3],
    tail_max: [V; 3],
    finals: [V; 3],
    min_abs_det_b: V,
    min_d: V,
    peaks: [V; 4],
    /// wheel radius and half the wheelbase, per lane; the peak wheel speeds asked for
    wheel_radius: V,
    half_wheelbase: V,
    peak_wheel_speeds: [V; 2],
    singular_samples: [u64; LANES],
    tail_count: [u64; LANES],
    last_outside: [[Option<u64>; LANES]; 3],
    samples: [u64; LANES],
    t_end: [f64; LANES],
}

impl LaneMetrics {
    fn new(acc: [MetricsAccumulator; LANES]) -> Self {
        let band = |i: usize| lanes(|j| acc[j].settling[i].band);
        LaneMetrics {
            bands: [band(0), band(1), band(2)],
            k_tail: std::array::from_fn(|j| acc[j].k_tail),
            sum_sq: [V::ZERO; 3],
            tail_max: [V::ZERO; 3],
            finals: [V::ZERO; 3],
            min_abs_det_b: V::splat(f64::INFINITY),
            min_d: V::splat(f64::INFINITY),
            peaks: [V::ZERO; 4],
            wheel_radius: lanes(|j| acc[j].wheel_radius),
            half_wheelbase: lanes(|j| acc[j].half_wheelbase),
            peak_wheel_speeds: [V::ZERO; 2],
            singular_samples: [0; LANES],
            tail_count: [0; LANES],
            last_outside: [[None; LANES]; 3],
            samples: [0; LANES],
            t_end: [0.0; LANES],
            acc,
        }
    }

    #[inline]
    fn observe(&mut self, k: u64, t: f64, live: u32, s: LaneSample) {
        if live == 0 {
            return;
        }
        let live_mask = mask(live);
        let tail_bits = (0..LANES).fold(0u32, |b, j| b | (u32::from(k >= self.k_tail[j]) << j)) & live;
        let tail = mask(tail_bits);
        // |e_L| as nalgebra's norm computes it: sqrt(e0 e0 + e1 e1)
        let el = (s.e_leader.0 * s.e_leader.0 + s.e_leader.1 * s.e_leader.1).sqrt();
        let errs = [s.e_eta.0, s.e_eta.1, el];
        for (i, err) in errs.into_iter().enumerate() {
            let outside = err.abs().simd_gt(self.bands[i]).to_bitmask() & live;
            for j in 0..LANES {
                if outside & (1 << j) != 0 {
                    self.last_outside[i][j] = Some(k);
                }
            }
            self.sum_sq[i] = tail.select(self.sum_sq[i] + err * err, self.sum_sq[i]);
            self.tail_max[i] = tail.select(self.tail_max[i].max(err.abs()), self.tail_max[i]);
            self.finals[i] = live_mask.select(err, self.finals[i]);
        }
        self.min_abs_det_b = live_mask.select(self.min_abs_det_b.min(s.det_b.abs()), self.min_abs_det_b);
        self.min_d = live_mask.select(self.min_d.min(s.d), self.min_d);
        for (peak, u) in self.peaks.iter_mut().zip([s.u_l.0, s.u_l.1, s.u_f.0, s.u_f.1]) {
            *peak = live_mask.select(peak.max(u.abs()), *peak);
        }
        for (peak, u) in self.peak_wheel_speeds.iter_mut().zip([s.u_l, s.u_f]) {
            let speed = (u.0.abs() + u.1.abs() * self.half_wheelbase) / self.wheel_radius;
            *peak = live_mask.select(peak.max(speed), *peak);
        }
        let singular = !s.exact.to_bitmask() & live;
        for j in 0..LANES {
            if live & (1 << j) != 0 {
                self.singular_samples[j] += u64::from(singular & (1 << j) != 0);
                self.tail_count[j] += u64::from(tail_bits & (1 << j) != 0);
                self.samples[j] = k + 1;
                self.t_end[j] = t;
            }
        }
    }

    fn into_accumulators(self) -> [MetricsAccumulator; LANES] {
        let mut acc = self.acc;
        let a = |v: V| v.to_array();
        let (sum_sq, tail_max, finals, peaks) =
            (self.sum_sq.map(a), self.tail_max.map(a), self.finals.map(a), self.peaks.map(a));
        let (min_det, min_d) = (a(self.min_abs_det_b), a(self.min_d));
        let wheel = self.peak_wheel_speeds.map(a);
        for (j, acc) in acc.iter_mut().enumerate() {
            acc.tail_count = self.tail_count[j];
            acc.sum_sq = [sum_sq[0][j], sum_sq[1][j], sum_sq[2][j]];
            for i in 0..3 {
                acc.settling[i].last_outside = self.last_outside[i][j];
            }
            let m = &mut acc.m;
            (m.max_abs_e_d_tail, m.max_abs_e_alpha_tail, m.max_e_leader_tail) =
                (tail_max[0][j], tail_max[1][j], tail_max[2][j]);
            (m.final_e_d, m.final_e_alpha, m.final_e_leader) = (finals[0][j], finals[1][j], finals[2][j]);
            (m.min_abs_det_b, m.min_d) = (min_det[j], min_d[j]);
            (m.peak_v_leader, m.peak_omega_leader) = (peaks[0][j], peaks[1][j]);
            (m.peak_v_follower, m.peak_omega_follower) = (peaks[2][j], peaks[3][j]);
            (m.peak_wheel_speed_leader, m.peak_wheel_speed_follower) = (wheel[0][j], wheel[1][j]);
            m.singular_samples = self.singular_samples[j];
            m.samples = self.samples[j];
            m.t_end = self.t_end[j];
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::run_metrics;
    use crate::scenario::ReferenceKind;

    /// Four different paper-like runs: other starts, gains, formations, references.
    fn group(kind: ReferenceKind, substeps: u32, t_final: f64) -> [Scenario; LANES] {
        std::array::from_fn(|j| {
            let mut s = Scenario::default();
            let f = j as f64;
            s.sim.t_final = t_final;
            s.sim.substeps = substeps;
            s.reference.kind = kind;
            s.reference.omega = 0.2 + 0.05 * f;
            s.reference.center = [0.1 * f, -0.05 * f];
            s.follower.pose = [0.1 - 0.3 * f, -0.4 + 0.25 * f, 1.2 + 0.7 * f];
            s.leader.pose[2] += 0.4 * f;
            s.follower.lambda = [2.0 + f, 3.0];
            s.formation.alpha_star = std::f64::consts::FRAC_PI_2 - 0.3 * f;
            s.follower.singular_threshold = 0.05 + 0.02 * f;
            s
        })
    }

    fn assert_bit_identical(group: &[Scenario; LANES]) {
        let fast = run_metrics4(std::array::from_fn(|j| &group[j]));
        for (j, (metrics, error)) in fast.iter().enumerate() {
            let (scalar, scalar_error) = run_metrics(&group[j]).unwrap();
            assert_eq!(metrics.values().map(f64::to_bits), scalar.values().map(f64::to_bits), "lane {j}");
            assert_eq!(error, &scalar_error, "lane {j}");
        }
    }

    #[test]
    fn lanes_are_bit_identical_to_scalar_runs() {
        for kind in [ReferenceKind::Circle, ReferenceKind::FigureEight] {
            for substeps in [1, 3] {
                assert_bit_identical(&group(kind, substeps, 30.0));
            }
        }
    }

    #[test]
    fn runs_through_the_singular_set_are_bit_identical() {
        // followers placed ahead of and beside the leader cross the singular bearing
        let mut g = group(ReferenceKind::Circle, 1, 20.0);
        g[1].follower.pose = [0.5, 0.25, std::f64::consts::FRAC_PI_2];
        g[2].follower.pose = [0.9, -0.1, -1.0];
        let mut crossed = false;
        for s in &g {
            crossed |= run_metrics(s).unwrap().0.singular_samples > 0;
        }
        assert!(crossed, "no lane met the singular set: the test does not test the damped branch");
        assert_bit_identical(&g);
    }

    #[test]
    fn a_lane_that_stops_early_is_masked_and_the_others_go_on() {
        // lane 2: the follower (negligible gains) stays put and the leader's reference is a
        // fixed point on the follower's front point: with M_L = 0 the leader drives its front
        // point onto it exponentially, so d falls below 1e-9 m near t = 10 s
        let mut g = group(ReferenceKind::Circle, 1, 20.0);
        let s = &mut g[2];
        s.follower.pose = Scenario::default().follower.pose;
        let [x, y, theta] = s.follower.pose;
        s.reference.omega = 0.0;
        s.reference.radius = 0.5;
        s.reference.center = [x + s.robot.l * theta.cos() - 0.5, y + s.robot.l * theta.sin()];
        s.leader.m = [0.0; 2];
        s.follower.beta = [1e-12; 2];
        s.follower.lambda = [1e-12; 2];
        s.follower.m = [0.0; 2];
        let (_, stop) = run_metrics(&g[2]).unwrap();
        assert!(matches!(stop, Some(Error::CoincidentFrontPoints { .. })), "{stop:?}");
        assert_bit_identical(&g);
    }

    #[test]
    fn eligibility_excludes_what_the_lanes_do_not_model() {
        let mut s = Scenario::default();
        assert!(eligible(&s));
        s.plant.kind = PlantKind::Wheels;
        assert!(!eligible(&s));
        let mut s = Scenario::default();
        s.measurement.position_noise = 1e-3;
        assert!(!eligible(&s));
        let mut s = Scenario::default();
        s.disturbance.follower.kind = DisturbanceKind::Constant;
        assert!(!eligible(&s));
        let (a, mut b) = (Scenario::default(), Scenario::default());
        b.sim.substeps = 2;
        assert!(!compatible(&a, &b));
    }
}
