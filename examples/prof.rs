fn main() {
    let s = lfsmc_core::Scenario::default();
    for _ in 0..20 { std::hint::black_box(lfsmc_core::run_metrics(&s).unwrap()); }
}
