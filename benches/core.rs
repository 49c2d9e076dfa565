//! Criterion benchmarks of the pure core, one group per topic:
//! `kinematics` (front point, relative state), `inverse` (B^-1 regular and near-singular),
//! `controllers` (one step each), `plant` (one RK4 step of the loop's plant), `run` (a 60 s paper run with full
//! record and metrics only, beside a hand-written std-only loop of the same run),
//! `batch` (1,000 paper runs and 200 wheel-level robust runs, metrics only, on both
//! instruction-set path the CPU has; throughput in run-samples per second), `formation`
//! (a column of R = 2, 10, 100, 1,000 robots, 60 s; throughput in follower-samples per second),
//! `networks` (the paper's run with feed-forward, ideal, with measurement latency and input
//! delay, with a lossy, jittery link, with both, with an onboard range-bearing sensor, and
//! with its EKF: one run, and 200 in lanes on every instruction-set path; docs/model.md,
//! "Latency and links", "Onboard sensing" and "The estimator").
//!
//! `cargo bench` runs them; CI only compiles them (`cargo bench --no-run`).

#![allow(clippy::disallowed_methods)] // the std-only reference loop uses the library's trig on purpose

use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use lfsmc_core::engine::dispatch;
use lfsmc_core::model::controllers::{ControllerKind, FollowerController, Gains, LeaderController, SlidingSurface};
use lfsmc_core::model::kinematics::{Heading, Pose, Vec2, front_point};
use lfsmc_core::model::plant::{StageScratch, advance_unicycles};
use lfsmc_core::model::relative_state::{RelativeState, relative_state};
use lfsmc_core::model::singularity::damped_b_inverse;
use lfsmc_core::scenario::RobotSpec;
use lfsmc_core::scenario::{Estimator, Law, PlantKind, SafetyMode, SensorKind};
use lfsmc_core::{Batch, Scenario, run_metrics, simulate};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const L: f64 = 0.11;
const SEED: u64 = 20261213;

fn poses(n: usize) -> Vec<Pose> {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    (0..n)
        .map(|_| Pose::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-3.0..3.0)))
        .collect()
}

fn front(p: Pose) -> Vec2 {
    front_point(p, L, Heading::of(p.theta))
}

fn kinematics(c: &mut Criterion) {
    let ps = poses(1024);
    let mut g = c.benchmark_group("kinematics");
    g.throughput(Throughput::Elements(ps.len() as u64));
    g.bench_function("front_point", |b| {
        b.iter(|| ps.iter().map(|&p| front(black_box(p))).fold(Vec2::zeros(), |a, x| a + x))
    });
    g.bench_function("relative_state", |b| {
        b.iter(|| {
            ps.windows(2)
                .map(|w| {
                    relative_state(front(black_box(w[0])), front(black_box(w[1])), w[1].theta, Heading::of(w[1].theta))
                })
                .fold(0.0, |a, r| a + r.d + r.alpha)
        })
    });
    g.finish();
}

fn inverse(c: &mut Criterion) {
    let mut g = c.benchmark_group("inverse");
    let d = 0.3;
    let singular_alpha = (-L / d).acos();
    for (name, alpha) in [("regular", FRAC_PI_2), ("near_singular", singular_alpha + 1e-3)] {
        let (s, co) = f64::sin_cos(alpha);
        g.bench_function(name, |b| b.iter(|| damped_b_inverse(black_box(s), black_box(co), black_box(d), L, 0.05)));
    }
    g.finish();
}

fn controllers(c: &mut Criterion) {
    let gains = Gains::paper(Vec2::new(2.0, 3.0), Vec2::new(2.0, 3.0), Vec2::new(0.01, 0.01));
    let surface = SlidingSurface::new(ControllerKind::Paper, gains);
    let mut g = c.benchmark_group("controllers");
    let mut leader = LeaderController::new(surface, L);
    g.bench_function("leader_step", |b| {
        b.iter(|| {
            let pose = black_box(Pose::new(0.5, -0.2, 1.5));
            leader.step(pose, Heading::of(pose.theta), black_box(Vec2::new(0.5, 0.0)), Vec2::zeros(), 0.005)
        })
    });
    let mut follower = FollowerController::new(surface, L, 0.3, FRAC_PI_2, 0.05);
    g.bench_function("follower_step", |b| {
        b.iter(|| follower.step(black_box(RelativeState::new(0.31, 1.5)), Vec2::zeros(), 0.005))
    });
    g.finish();
}

fn plant(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant");
    // one robot, one RK4 step of one sample, from the start heading the sample computed
    let (start, mut scratch) = (Heading::of(0.3), StageScratch::default());
    g.bench_function("rk4_step", |b| {
        b.iter(|| {
            let mut pose = [black_box(Pose::new(0.1, 0.2, 0.3))];
            advance_unicycles(&mut pose, &[black_box(Vec2::new(0.2, 0.4))], 0.005, 1, &mut [start], &mut scratch);
            pose[0]
        })
    });
    g.finish();
}

/// The paper scenario's run as anyone would write it with the standard library alone: the
/// same equations and sample order, std's sin/cos/atan2, writing 33 values a sample into a
/// freshly allocated record (the reference of docs/benchmarks.md's single-run comparison).
fn std_only_paper_run(s: &Scenario) -> Vec<f64> {
    let n = s.n_samples() as usize;
    let (ts, l) = (s.sim.ts, s.robot.l);
    let (d_star, alpha_star) = (s.formation.d_star, s.formation.alpha_star);
    let (bl, ll, ml) = (s.leader.beta, s.leader.lambda, s.leader.m);
    let (bf, lf, mf) = (s.follower.beta, s.follower.lambda, s.follower.m);
    let (mut pl, mut pf) = (s.leader.pose, s.follower.pose);
    let (mut zl, mut nl, mut zf, mut nf) = ([0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
    let sign = |x: f64| {
        if x > 0.0 {
            1.0
        } else if x < 0.0 {
            -1.0
        } else {
            0.0
        }
    };
    let wrap = |a: f64| a - std::f64::consts::TAU * ((a + std::f64::consts::PI) / std::f64::consts::TAU).floor();
    let mut record = Vec::with_capacity(33 * n);
    for k in 0..n {
        let t = k as f64 * ts;
        let ((sl, cl), (sf, cf)) = (pl[2].sin_cos(), pf[2].sin_cos());
        let (sp, cp) = (s.reference.omega * t).sin_cos();
        let chi_star =
            [s.reference.center[0] + s.reference.radius * cp, s.reference.center[1] + s.reference.radius * sp];
        let (chl, chf) = ([pl[0] + l * cl, pl[1] + l * sl], [pf[0] + l * cf, pf[1] + l * sf]);
        let (dx, dy) = (chl[0] - chf[0], chl[1] - chf[1]);
        let d = dx.hypot(dy);
        let alpha = wrap(pf[2] - dy.atan2(dx));
        // leader: u = -A_l^-1 (Lambda sigma + nu)
        let el = [chl[0] - chi_star[0], chl[1] - chi_star[1]];
        let sgl = [el[0] + bl[0] * zl[0], el[1] + bl[1] * zl[1]];
        let wl = [ll[0] * sgl[0] + nl[0], ll[1] * sgl[1] + nl[1]];
        let ul = [-(cl * wl[0] + sl * wl[1]), -((-sl / l) * wl[0] + (cl / l) * wl[1])];
        // follower: u = B^-1 (Lambda sigma + nu) with the damped inverse
        let ef = [d - d_star, wrap(alpha - alpha_star)];
        let sgf = [ef[0] + bf[0] * zf[0], ef[1] + bf[1] * zf[1]];
        let wf = [lf[0] * sgf[0] + nf[0], lf[1] * sgf[1] + nf[1]];
        let (sa, ca) = alpha.sin_cos();
        let det = -(ca + l / d);
        let gain = if det.abs() >= s.follower.singular_threshold {
            1.0 / det
        } else {
            det / s.follower.singular_threshold.powi(2)
        };
        let uf = [gain * ((-1.0 - l / d * ca) * wf[0] + l * sa * wf[1]), gain * (sa / d * wf[0] + ca * wf[1])];
        for i in 0..2 {
            zl[i] += ts * el[i];
            nl[i] += ts * ml[i] * sign(sgl[i]);
            zf[i] += ts * ef[i];
            nf[i] += ts * mf[i] * sign(sgf[i]);
        }
        record.extend_from_slice(&[
            t,
            pl[0],
            pl[1],
            pl[2],
            pf[0],
            pf[1],
            pf[2],
            chi_star[0],
            chi_star[1],
            chl[0],
            chl[1],
            chf[0],
            chf[1],
            d,
            alpha,
            el[0],
            el[1],
            ef[0],
            ef[1],
            ul[0],
            ul[1],
            uf[0],
            uf[1],
            sgl[0],
            sgl[1],
            sgf[0],
            sgf[1],
            nl[0],
            nl[1],
            nf[0],
            nf[1],
            det,
            f64::from(u8::from(det.abs() < s.follower.singular_threshold)),
        ]);
        // RK4 of both unicycles over one sample
        for (p, u) in [(&mut pl, ul), (&mut pf, uf)] {
            let rate = |th: f64| [u[0] * th.cos(), u[0] * th.sin()];
            let (k1, k2, k4) = (rate(p[2]), rate(p[2] + 0.5 * ts * u[1]), rate(p[2] + ts * u[1]));
            p[0] += ts / 6.0 * (k1[0] + 4.0 * k2[0] + k4[0]);
            p[1] += ts / 6.0 * (k1[1] + 4.0 * k2[1] + k4[1]);
            p[2] += ts * u[1];
        }
    }
    record
}

fn run(c: &mut Criterion) {
    let s = Scenario::default();
    let mut g = c.benchmark_group("run");
    g.throughput(Throughput::Elements(s.n_samples()));
    g.bench_function("paper_60s_full_record", |b| b.iter(|| simulate(black_box(&s)).unwrap()));
    g.bench_function("paper_60s_metrics_only", |b| b.iter(|| run_metrics(black_box(&s)).unwrap()));
    g.bench_function("paper_60s_std_only_loop", |b| b.iter(|| std_only_paper_run(black_box(&s))));
    g.finish();
}

/// `runs` runs of `base` with the follower's start spread over 10 cm.
fn batch_of(base: &Scenario, runs: usize) -> (Vec<String>, Vec<f64>, Vec<u64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let values = (0..runs).map(|_| base.follower.pose[0] + rng.random_range(-0.05..0.05)).collect();
    (vec!["follower.pose[0]".to_string()], values, (0..runs as u64).collect())
}

fn batch(c: &mut Criterion) {
    let paper = Scenario::default();
    let mut robust = Scenario::default();
    robust.plant.kind = PlantKind::Wheels;
    robust.leader.law = Law::Robust;
    robust.follower.law = Law::Robust;
    robust.sim.t_final = 30.0;
    // the robust law alone: the safety filter (on by default with it) off, for its cost
    let mut unfiltered = robust.clone();
    (unfiltered.leader.safety, unfiltered.follower.safety) = (SafetyMode::Off, SafetyMode::Off);
    let mut g = c.benchmark_group("batch");
    g.sample_size(10);
    for (name, base, runs) in [
        ("paper_1000_runs", &paper, 1000),
        ("wheels_robust_200_runs", &robust, 200),
        ("wheels_robust_unfiltered_200_runs", &unfiltered, 200),
    ] {
        let (keys, values, seeds) = batch_of(base, runs);
        let batch = Batch { base, keys: &keys, values: &values, seeds: &seeds };
        g.throughput(Throughput::Elements(runs as u64 * base.n_samples()));
        for path in dispatch::available() {
            dispatch::set_path(path).unwrap();
            for threads in [1, 2] {
                g.bench_with_input(BenchmarkId::new(format!("{name}/{}", path.name()), threads), &threads, |b, &t| {
                    b.iter(|| batch.run(t, &mut || false).unwrap())
                });
            }
        }
    }
    dispatch::set_path(dispatch::preferred()).unwrap();
    g.finish();
}

/// A column of `robots` robots 0.3 m apart (each behind the one before, alpha* = 0) on a
/// circle of 20 m, the paper's laws: the issue-11 speed target's scenario.
fn column(robots: usize) -> Scenario {
    let mut s = Scenario::default();
    (s.reference.radius, s.reference.omega) = (20.0, 0.01);
    s.robots = (0..robots)
        .map(|i| {
            let leader = (i > 0).then(|| format!("r{}", i - 1));
            let mut r = RobotSpec::new(&format!("r{i}"), leader.as_deref(), [20.0, -0.2 - 0.3 * i as f64, FRAC_PI_2]);
            if i > 0 {
                (r.d_star, r.alpha_star) = (Some(0.3), Some(0.0));
            }
            r
        })
        .collect();
    s
}

/// Formations of R robots, 60 s at 5 ms: a run's cost against R (per robot-sample).
fn formation(c: &mut Criterion) {
    let mut g = c.benchmark_group("formation");
    g.sample_size(10);
    for robots in [2, 10, 100, 1000] {
        if robots == 1000 {
            // about a second a run: ten runs, one a sample, instead of criterion's 55
            g.sampling_mode(SamplingMode::Flat).measurement_time(Duration::from_secs(10));
        }
        let s = column(robots);
        g.throughput(Throughput::Elements(s.n_samples() * (robots as u64 - 1)));
        g.bench_with_input(BenchmarkId::new("column_60s_metrics_only", robots), &s, |b, s| {
            b.iter(|| run_metrics(black_box(s)).unwrap())
        });
    }
    g.finish();
}

/// The paper's scenario with the follower's feed-forward (what a link carries), and the same
/// with a 50 ms measurement latency and a 10 ms input delay (`delays`), with a link of
/// 20 ms, up to 10 ms of jitter, 5% loss and bursts (`link`), with both (`delayed`), and
/// with a noisy onboard sensor at 50 Hz, 10 ms late, 5% dropped (`onboard`), and the same
/// filtered by the EKF (`ekf`): the cost of each model against none.
fn networks(c: &mut Criterion) {
    let mut ideal = Scenario::default();
    ideal.follower.feedforward = true;
    let mut delays = ideal.clone();
    (delays.measurement.latency, delays.robot.input_delay) = (0.05, 0.01);
    let mut link = ideal.clone();
    (link.link.latency, link.link.jitter, link.link.loss, link.link.p_good_bad) = (0.02, 0.01, 0.05, 0.01);
    let mut delayed = delays.clone();
    delayed.link = link.link.clone();
    let mut onboard = ideal.clone();
    let sensor = &mut onboard.sensor;
    (sensor.kind, sensor.range_noise, sensor.bearing_noise) = (SensorKind::Onboard, 0.002, 0.01);
    (sensor.rate, sensor.latency, sensor.dropout) = (50.0, 0.01, 0.05);
    let mut ekf = onboard.clone();
    ekf.sensor.estimator = Estimator::Ekf;
    let mut g = c.benchmark_group("networks");
    g.sample_size(10);
    let models = [
        ("ideal", &ideal),
        ("delays", &delays),
        ("link", &link),
        ("delayed", &delayed),
        ("onboard", &onboard),
        ("ekf", &ekf),
    ];
    for (name, s) in models {
        g.throughput(Throughput::Elements(s.n_samples()));
        g.bench_function(format!("paper_60s_metrics_only/{name}"), |b| b.iter(|| run_metrics(black_box(s)).unwrap()));
        let (keys, values, seeds) = batch_of(s, 200);
        let batch = Batch { base: s, keys: &keys, values: &values, seeds: &seeds };
        g.throughput(Throughput::Elements(200 * s.n_samples()));
        for path in dispatch::available() {
            dispatch::set_path(path).unwrap();
            g.bench_function(format!("paper_200_runs/{name}/{}", path.name()), |b| {
                b.iter(|| batch.run(1, &mut || false).unwrap())
            });
        }
        dispatch::set_path(dispatch::preferred()).unwrap();
    }
    g.finish();
}

criterion_group!(benches, kinematics, inverse, controllers, plant, run, batch, formation, networks);
criterion_main!(benches);
