use std::time::Instant;
fn main() {
    let s = lfsmc_core::Scenario::default();
    let mut best_m = f64::INFINITY; let mut best_r = f64::INFINITY;
    for _ in 0..300 {
        let t = Instant::now(); let _ = std::hint::black_box(lfsmc_core::run_metrics(&s).unwrap()); best_m = best_m.min(t.elapsed().as_secs_f64());
        let t = Instant::now(); let _ = std::hint::black_box(lfsmc_core::simulate(&s).unwrap()); best_r = best_r.min(t.elapsed().as_secs_f64());
    }
    let n = s.n_samples() as f64;
    println!("metrics-only {:.1} ns/sample, full record {:.1} ns/sample", best_m / n * 1e9, best_r / n * 1e9);
}
