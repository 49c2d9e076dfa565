//! The same bits whichever way a run is computed (docs/determinism.md): in a lane of a
//! lock-step group or alone, on every instruction-set path the CPU has and as recorded on
//! the paths of another, for every law, plant, sensing and disturbance.

use lfsmc_core::engine::dispatch::{self, SimdPath};
use lfsmc_core::engine::record::{FIELDS, ROW, offsets};
use lfsmc_core::scenario::{DisturbanceKind, Law, PlantKind};
use lfsmc_core::{Batch, RunSummary, Scenario, simulate};

/// A wheel-level run with noise, quantisation, and disturbances on both robots.
fn rough(law: Law) -> Scenario {
    let mut s = Scenario::default();
    s.plant.kind = PlantKind::Wheels;
    (s.leader.law, s.follower.law) = (law, law);
    s.measurement.position_resolution = 5e-4;
    s.measurement.position_noise = 1e-3;
    s.measurement.heading_noise = 2e-3;
    s.disturbance.leader.kind = DisturbanceKind::Sine;
    s.disturbance.leader.amplitude = [0.01, 0.05];
    s.disturbance.leader.frequency = [0.5, 5.0];
    s.disturbance.follower.kind = DisturbanceKind::BoundedRandom;
    s.disturbance.follower.amplitude = [0.02, 0.1];
    s.sim.t_final = 10.0;
    s.sim.seed = 7;
    s
}

/// Twelve runs of `base` from other follower starts (eight and four lanes on the AVX-512
/// path, three groups of four on the others).
fn batch_rows(base: &Scenario) -> (Vec<String>, Vec<f64>, Vec<u64>) {
    let keys = vec!["follower.pose[0]".to_string(), "follower.pose[2]".to_string(), "formation.alpha_star".to_string()];
    let mut values = Vec::new();
    for i in 0..12 {
        let f = i as f64;
        values.extend([base.follower.pose[0] + 0.07 * f - 0.4, 1.5 - 0.5 * f, 1.2 + 0.2 * (f % 4.0)]);
    }
    (keys, values, (0..12).map(|i| 100 + i).collect())
}

/// A batch's runs as bits: each one's metrics (None where it never started) and its stop.
type Rows = Vec<(Option<[u64; lfsmc_core::METRIC_NAMES.len()]>, Option<String>)>;

fn bits(summaries: &[RunSummary]) -> Rows {
    summaries
        .iter()
        .map(|s| (s.metrics.as_ref().map(|m| m.values().map(f64::to_bits)), s.error.as_ref().map(ToString::to_string)))
        .collect()
}

#[test]
fn lanes_give_each_run_its_own_bits_for_every_law_plant_sensing_and_disturbance() {
    for law in [Law::Paper, Law::Limit, Law::AntiWindup, Law::Governor, Law::Crossing, Law::Robust] {
        for (plant, rough_run) in
            [(PlantKind::Kinematic, false), (PlantKind::Kinematic, true), (PlantKind::Wheels, true)]
        {
            let mut base = if rough_run { rough(law) } else { Scenario::default() };
            (base.leader.law, base.follower.law, base.plant.kind, base.sim.t_final) = (law, law, plant, 8.0);
            let (keys, values, seeds) = batch_rows(&base);
            let batch = Batch { base: &base, keys: &keys, values: &values, seeds: &seeds };
            let together = batch.run(2, &mut || false).unwrap();
            let alone: Vec<RunSummary> = (0..batch.len()).map(|i| batch.run_one(i)).collect();
            assert_eq!(bits(&together), bits(&alone), "{law:?}, {plant:?}, rough {rough_run}");
        }
    }
}

/// FNV-1a over 64-bit words (little-endian bytes).
fn fnv1a(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        for byte in w.to_le_bytes() {
            h = (h ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// What [`every_instruction_set_path_gives_the_same_bits`] computes on a path: a wheel-level,
/// noisy, disturbed robust run's record and metrics, and a batch of twelve such runs.
type PathBits = (Vec<u64>, lfsmc_core::Metrics, Rows);

fn fingerprint((record, metrics, table): &PathBits) -> u64 {
    let kept = recorded_metrics();
    let rows = table.iter().flat_map(|(m, e)| {
        let values = m.map_or([u64::MAX; lfsmc_core::METRIC_NAMES.len()], |v| v);
        values.into_iter().take(kept).chain([u64::from(e.is_some())])
    });
    let metrics = metrics.values().into_iter().take(kept).map(f64::to_bits);
    fnv1a(record.iter().copied().chain(metrics).chain(rows))
}

/// How many of the run's metrics the recorded fingerprint covers: those before
/// `estimation_error_rms_d` (the estimation errors, appended after it was recorded; the
/// paths' agreement above covers them).
fn recorded_metrics() -> usize {
    lfsmc_core::METRIC_NAMES.iter().position(|&n| n == "estimation_error_rms_d").expect("a metric")
}

/// The bits of a record's columns that the recorded fingerprint covers: those of the fields
/// before `u_leader_received` (the link's fields, appended to the row after it was recorded).
fn recorded_columns(data: &[f64]) -> Vec<u64> {
    let first_new = FIELDS.iter().position(|&(name, _)| name == "u_leader_received").expect("a record field");
    let kept = offsets()[first_new];
    data.chunks(ROW).flat_map(|row| row[..kept].iter().map(|v| v.to_bits())).collect()
}

/// The fingerprint of [`PathBits`] as recorded on an AMD EPYC with the baseline and AVX2
/// paths (both gave it) by a debug and by a release build. It changes only with the numerics
/// (`dispatch::NUMERICS`, bumped for any change of a result's bits): record it again then.
const RECORDED: u64 = 0x1f69_5cb6_4b83_0c8e;

#[test]
fn every_instruction_set_path_gives_the_same_bits() {
    let runs = |path| -> PathBits {
        dispatch::set_path(path).unwrap();
        let s = rough(Law::Robust);
        let run = simulate(&s).unwrap();
        let (keys, values, seeds) = batch_rows(&s);
        let table = Batch { base: &s, keys: &keys, values: &values, seeds: &seeds }.run(2, &mut || false).unwrap();
        (recorded_columns(&run.record.data), run.metrics, bits(&table))
    };
    let baseline = runs(SimdPath::Baseline);
    assert!(!baseline.0.is_empty());
    // every other path this CPU has gives the baseline's bits ...
    let paths = dispatch::available();
    for &path in &paths[1..] {
        assert_eq!(runs(path), baseline, "{} against baseline", path.name());
    }
    dispatch::set_path(dispatch::preferred()).unwrap();
    // ... and they are the bits recorded on other paths and builds, so that a CPU with one
    // path compares it with something it did not compute itself
    let names: Vec<&str> = paths.iter().map(|p| p.name()).collect();
    assert_eq!(
        fingerprint(&baseline),
        RECORDED,
        "the paths of this CPU ({names:?}) agree with each other but not with the recorded fingerprint {RECORDED:#018x}"
    );
}

#[test]
fn lanes_with_different_delays_and_links_give_each_run_its_own_bits() {
    for plant in [PlantKind::Kinematic, PlantKind::Wheels] {
        let mut base = rough(Law::Robust);
        (base.plant.kind, base.sim.t_final, base.follower.feedforward) = (plant, 6.0, true);
        let keys: Vec<String> = [
            "measurement.latency",
            "robot.input_delay",
            "link.latency",
            "link.jitter",
            "link.loss",
            "link.p_good_bad",
            "link.rate",
            "follower.pose[0]",
        ]
        .map(String::from)
        .to_vec();
        let mut values = Vec::new();
        for i in 0..12 {
            // lanes of one group with and without each delay (ts = 0.005)
            let f = f64::from(i);
            let rate = [0.0, 100.0, 50.0, 40.0][i as usize % 4];
            let (latency, delay) = (0.005 * f64::from(i % 3 * 4), 0.005 * f64::from(i % 2 * 3));
            let (link, jitter, loss, bursts) =
                (0.005 * f64::from(i % 4), 0.005 * f64::from(i % 3), 0.1 * f64::from(i % 2), 0.02 * f64::from(i % 3));
            values.extend([latency, delay, link, jitter, loss, bursts, rate, base.follower.pose[0] + 0.03 * f]);
        }
        let seeds: Vec<u64> = (0..12).map(|i| 300 + i).collect();
        let batch = Batch { base: &base, keys: &keys, values: &values, seeds: &seeds };
        let together = batch.run(2, &mut || false).unwrap();
        let alone: Vec<RunSummary> = (0..batch.len()).map(|i| batch.run_one(i)).collect();
        assert!(together.iter().all(|s| s.error.is_none()), "{plant:?}");
        assert_eq!(bits(&together), bits(&alone), "{plant:?}");
    }
}
