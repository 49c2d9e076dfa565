//! Prints a fingerprint of a wheel-level, noisy, disturbed run's record and of a batch's
//! metrics: FNV-1a over their bits. `scripts/cross-target-check` builds this for baseline
//! x86-64, for x86-64-v3 and for the CPU it runs on, and compares (docs/determinism.md).

use lfsmc_core::scenario::{DisturbanceKind, Law, PlantKind};
use lfsmc_core::{Batch, Scenario, build_id, simulate};

fn fnv1a(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        for byte in w.to_le_bytes() {
            h = (h ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn main() {
    let mut s = Scenario::default();
    s.plant.kind = PlantKind::Wheels;
    (s.leader.law, s.follower.law) = (Law::Robust, Law::Robust);
    s.measurement.position_resolution = 5e-4;
    s.measurement.position_noise = 1e-3;
    s.disturbance.follower.kind = DisturbanceKind::BoundedRandom;
    s.disturbance.follower.amplitude = [0.02, 0.1];
    s.disturbance.leader.kind = DisturbanceKind::Sine;
    s.disturbance.leader.amplitude = [0.01, 0.05];
    s.disturbance.leader.frequency = [0.5, 5.0];
    s.sim.t_final = 20.0;
    let run = simulate(&s).expect("a valid scenario");
    let keys = vec!["follower.pose[0]".to_string(), "follower.pose[2]".to_string()];
    let values: Vec<f64> = (0..32).flat_map(|i| [0.1 + 0.02 * f64::from(i), -3.0 + 0.2 * f64::from(i)]).collect();
    let seeds: Vec<u64> = (0..32).collect();
    let table = Batch { base: &s, keys: &keys, values: &values, seeds: &seeds }.run(1, &mut || false).expect("a batch");
    let metrics = table
        .iter()
        .flat_map(|r| r.metrics.as_ref().map(|m| m.values()).unwrap_or([f64::NAN; lfsmc_core::METRIC_NAMES.len()]))
        .map(f64::to_bits);
    println!(
        "{} record {:016x} batch {:016x}",
        build_id(),
        fnv1a(run.record.data.iter().map(|v| v.to_bits())),
        fnv1a(metrics)
    );
}
