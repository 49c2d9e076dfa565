//! Criterion benchmarks of the pure core, one group per topic:
//! `kinematics` (front point, relative state), `inverse` (B^-1 regular and near-singular),
//! `controllers` (one step each), `plant` (one RK4 step), `run` (a 60 s paper run with full
//! record, and metrics only), `batch` (1,000 paper runs, metrics only; throughput in
//! run-samples per second).
//!
//! `cargo bench` runs them; CI only compiles them (`cargo bench --no-run`).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use lfsmc_core::batch::{Batch, run_metrics};
use lfsmc_core::controllers::{FollowerController, LeaderController, SmcGains};
use lfsmc_core::kinematics::{Pose, Vec2, front_point};
use lfsmc_core::plant::rk4_unicycle;
use lfsmc_core::relative_state::{RelativeState, relative_state};
use lfsmc_core::singularity::damped_b_inverse;
use lfsmc_core::{Scenario, simulate};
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

fn kinematics(c: &mut Criterion) {
    let ps = poses(1024);
    let mut g = c.benchmark_group("kinematics");
    g.throughput(Throughput::Elements(ps.len() as u64));
    g.bench_function("front_point", |b| {
        b.iter(|| ps.iter().map(|&p| front_point(black_box(p), L)).fold(Vec2::zeros(), |a, x| a + x))
    });
    g.bench_function("relative_state", |b| {
        b.iter(|| {
            ps.windows(2)
                .filter_map(|w| {
                    relative_state(front_point(black_box(w[0]), L), front_point(black_box(w[1]), L), w[1].theta, 0.0)
                        .ok()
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
    for (name, alpha) in [("regular", std::f64::consts::FRAC_PI_2), ("near_singular", singular_alpha + 1e-3)] {
        let (s, co) = f64::sin_cos(alpha);
        g.bench_function(name, |b| b.iter(|| damped_b_inverse(black_box(s), black_box(co), black_box(d), L, 0.05)));
    }
    g.finish();
}

fn controllers(c: &mut Criterion) {
    let gains = SmcGains { beta: Vec2::new(2.0, 3.0), lambda: Vec2::new(2.0, 3.0), m: Vec2::new(0.01, 0.01) };
    let mut g = c.benchmark_group("controllers");
    let mut leader = LeaderController::new(gains, L);
    g.bench_function("leader_step", |b| {
        b.iter(|| leader.step(black_box(Pose::new(0.5, -0.2, 1.5)), black_box(Vec2::new(0.5, 0.0)), 0.005))
    });
    let mut follower = FollowerController::new(gains, L, 0.3, std::f64::consts::FRAC_PI_2, 0.05);
    g.bench_function("follower_step", |b| b.iter(|| follower.step(black_box(RelativeState::new(0.31, 1.5)), 0.005)));
    g.finish();
}

fn plant(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant");
    g.bench_function("rk4_step", |b| {
        b.iter(|| rk4_unicycle(black_box(Pose::new(0.1, 0.2, 0.3)), black_box(Vec2::new(0.2, 0.4)), 0.005))
    });
    g.finish();
}

fn run(c: &mut Criterion) {
    let s = Scenario::default();
    let mut g = c.benchmark_group("run");
    g.throughput(Throughput::Elements(s.n_samples()));
    g.bench_function("paper_60s_full_record", |b| b.iter(|| simulate(black_box(&s)).unwrap()));
    g.bench_function("paper_60s_metrics_only", |b| b.iter(|| run_metrics(black_box(&s)).unwrap()));
    g.finish();
}

fn batch(c: &mut Criterion) {
    let s = Scenario::default();
    let runs = 1000;
    let keys = vec!["follower.pose[0]".to_string()];
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let values: Vec<f64> = (0..runs).map(|_| 0.1 + rng.random_range(-0.05..0.05)).collect();
    let seeds: Vec<u64> = (0..runs as u64).collect();
    let batch = Batch { base: &s, keys: &keys, values: &values, seeds: &seeds };
    let mut g = c.benchmark_group("batch");
    g.sample_size(10);
    g.throughput(Throughput::Elements(runs as u64 * s.n_samples()));
    for threads in [1, 2] {
        g.bench_with_input(BenchmarkId::new("paper_1000_runs_metrics", threads), &threads, |b, &t| {
            b.iter(|| batch.run(t, &mut || false).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, kinematics, inverse, controllers, plant, run, batch);
criterion_main!(benches);
