//! Integration tests of the pure core (no Python): the paper scenario's closed loop, the
//! record's shape, determinism, the scenario's parsing, validation and dotted keys, an
//! early stop, and the batch engine.

// the standard library's functions are an independent reference here
#![allow(clippy::disallowed_methods)]

use std::f64::consts::{FRAC_PI_2, PI};

use lfsmc_core::engine::record::FIELDS;
use lfsmc_core::math::wrap_angle;
use lfsmc_core::{Batch, Error, Observer, Run, Sample, Scenario, Simulation, run_metrics, simulate};

/// Field `name` of every sample of a run's record.
fn series<'a>(run: &'a Run, name: &str) -> Vec<&'a [f64]> {
    (0..run.record.len)
        .map(|k| run.record.get(name, k).unwrap_or_else(|| panic!("no field {name} at sample {k}")))
        .collect()
}

fn scalar(run: &Run, name: &str) -> Vec<f64> {
    series(run, name).into_iter().map(|v| v[0]).collect()
}

fn paper(t_final: f64) -> Scenario {
    let mut s = Scenario::default();
    s.sim.t_final = t_final;
    s
}

/// The documented bands over the last `window` seconds: |d - d*| < 5e-3 m (the steady
/// ~2.7e-3 m comes from chi*' not being fed forward), |wrap(alpha - alpha*)| < 1e-2 rad, the
/// leader's front point within 1e-2 m of the circle.
fn assert_formation_holds(run: &Run, s: &Scenario, window: f64) {
    let t = scalar(run, "t");
    let (d, alpha) = (scalar(run, "d"), scalar(run, "alpha"));
    let front = series(run, "leader_front");
    let t_end = *t.last().unwrap();
    let mut tail = 0;
    for k in 0..run.record.len {
        if t[k] < t_end - window - 1e-9 {
            continue;
        }
        tail += 1;
        let e_d = (d[k] - s.formation.d_star).abs();
        let e_a = wrap_angle(alpha[k] - s.formation.alpha_star).abs();
        let c = s.reference.center;
        let radial = ((front[k][0] - c[0]).hypot(front[k][1] - c[1]) - s.reference.radius).abs();
        assert!(e_d < 5e-3, "|d - d*| = {e_d} at t = {}", t[k]);
        assert!(e_a < 1e-2, "|alpha - alpha*| = {e_a} at t = {}", t[k]);
        assert!(radial < 1e-2, "leader {radial} m off the circle at t = {}", t[k]);
    }
    assert_eq!(tail, (window / s.sim.ts).round() as usize + 1);
}

#[test]
fn the_paper_scenario_converges() {
    let s = Scenario::default();
    let run = simulate(&s).unwrap();
    assert!(run.outcome.error.is_none());
    assert_eq!(run.outcome.samples, 12_001);
    assert_formation_holds(&run, &s, 10.0);
    assert!(run.metrics.converged);
    assert_eq!(run.metrics.singular_samples, 0);
    // it starts well outside the bands: a transient did die out
    let d0 = scalar(&run, "d")[0];
    assert!((d0 - 0.3).abs() > 0.05, "d0 = {d0}");
}

#[test]
fn the_formation_holds_after_many_laps() {
    let s = paper(600.0);
    let run = simulate(&s).unwrap();
    assert!(run.outcome.error.is_none());
    let theta_l = series(&run, "leader");
    assert!(theta_l.last().unwrap()[2] - theta_l[0][2] > 18.0 * 2.0 * PI, "not many laps");
    assert_formation_holds(&run, &s, 60.0);
    assert!(run.metrics.converged);
}

#[test]
fn the_record_has_n_rows_of_every_field() {
    // N = round(t_final / ts) + 1, also where t_final / ts is not a whole number
    for (t_final, n) in [(1.0, 201), (1.0026, 202), (1.0024, 201), (0.005, 2), (0.002, 1)] {
        let run = simulate(&paper(t_final)).unwrap();
        assert_eq!(run.record.len, n, "t_final = {t_final}");
        assert_eq!(run.outcome.samples, n as u64);
        assert_eq!(run.metrics.samples, n as u64);
        let row: usize = FIELDS.iter().map(|&(_, w)| w).sum();
        assert_eq!(run.record.data.len(), row * n);
        for &(name, width) in FIELDS.iter() {
            for k in 0..n {
                assert_eq!(run.record.get(name, k).unwrap().len(), width, "{name}");
            }
            assert!(run.record.get(name, n).is_none(), "{name} past the end");
        }
        for (k, t) in scalar(&run, "t").into_iter().enumerate() {
            assert_eq!(t, k as f64 * 0.005);
        }
    }
    assert!(simulate(&paper(1.0)).unwrap().record.get("no_such_field", 0).is_none());
}

#[test]
fn two_runs_are_bit_identical() {
    let s = Scenario::default();
    let (a, b) = (simulate(&s).unwrap(), simulate(&s).unwrap());
    assert_eq!(a.record.len, b.record.len);
    assert!(a.record.data.iter().zip(&b.record.data).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(a.metrics, b.metrics);
    assert_eq!(a.outcome, b.outcome);
    // the record and the metrics-only loop are the same loop
    let (metrics, stop) = run_metrics(&s).unwrap();
    assert_eq!(metrics, a.metrics);
    assert!(stop.is_none());
}

// ----------------------------------------------------------------------------- scenario

#[test]
fn json_parse_rejects_unknown_fields_and_fills_defaults() {
    for text in [
        r#"{"robot": {"l": 0.11, "foo": 1}}"#,
        r#"{"robto": {"l": 0.11}}"#,
        r#"{"disturbance": {"leeder": {}}}"#,
        r#"{"sim": {"ts": "fast"}}"#,
        r#"{"leader": {"pose": [0.0, 1.0]}}"#,
        r#"{"sim": {"substeps": -1}}"#,
        r#"{"reference": {"kind": "square"}}"#,
        "not json",
    ] {
        match Scenario::from_json(text) {
            Err(Error::Parse(msg)) => assert!(!msg.is_empty()),
            other => panic!("{text}: {other:?}"),
        }
    }
    let Err(Error::Parse(msg)) = Scenario::from_json(r#"{"robot": {"l": 0.11, "foo": 1}}"#) else { unreachable!() };
    assert!(msg.contains("foo"), "{msg}");
    let s = Scenario::from_json(r#"{"sim": {"t_final": 2.0}, "follower": {"lambda": [1.0, 5.0]}}"#).unwrap();
    let mut expected = paper(2.0);
    expected.follower.lambda = [1.0, 5.0];
    assert_eq!(s, expected);
    assert_eq!(Scenario::from_json("{}").unwrap(), Scenario::default());
}

fn invalid_key(result: lfsmc_core::Result<impl std::fmt::Debug>) -> String {
    match result {
        Err(Error::InvalidParameter { key, rule }) => {
            assert!(!rule.is_empty());
            key
        }
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

/// A dotted key and a way to break the value at that key.
type Breakage = (&'static str, fn(&mut Scenario));

#[test]
fn validate_rejects_nan_and_bad_gains_naming_the_key() {
    assert!(Scenario::default().validate().is_ok());
    let cases: [Breakage; 10] = [
        ("follower.beta[1]", |s| s.follower.beta[1] = -1.0),
        ("leader.lambda[0]", |s| s.leader.lambda[0] = f64::NAN),
        ("leader.lambda[1]", |s| s.leader.lambda[1] = 0.0),
        ("follower.m[0]", |s| s.follower.m[0] = -0.01),
        ("leader.m[1]", |s| s.leader.m[1] = f64::NAN),
        ("robot.l", |s| s.robot.l = f64::NAN),
        ("sim.ts", |s| s.sim.ts = f64::INFINITY),
        ("formation.d_star", |s| s.formation.d_star = -0.3),
        ("leader.pose[2]", |s| s.leader.pose[2] = f64::NAN),
        ("sim.substeps", |s| s.sim.substeps = 0),
    ];
    for (key, break_it) in cases {
        let mut s = Scenario::default();
        break_it(&mut s);
        assert_eq!(invalid_key(s.validate()), key);
        let err = Simulation::<f64>::new(&[&s]).unwrap_err();
        assert!(err.to_string().starts_with(key), "{err}");
        assert_eq!(invalid_key(simulate(&s)), key);
    }
    // coincident initial front points: refused by the simulator, naming both poses
    let mut s = Scenario::default();
    s.follower.pose = s.leader.pose;
    assert!(s.validate().is_ok());
    assert_eq!(invalid_key(Simulation::<f64>::new(&[&s])), "leader.pose, follower.pose");
    // a record too large for memory: refused by simulate naming sim.t_final
    assert_eq!(invalid_key(simulate(&paper(1e5))), "sim.t_final");
}

#[test]
fn set_takes_dotted_keys() {
    let mut s = Scenario::default();
    s.set("follower.lambda[0]", 7.5).unwrap();
    assert_eq!(s.follower.lambda, [7.5, 3.0]);
    s.set("sim.seed", 42.0).unwrap();
    assert_eq!(s.sim.seed, 42);
    s.set("sim.substeps", 3.0).unwrap();
    assert_eq!(s.sim.substeps, 3);
    s.set("disturbance.follower.amplitude[1]", 0.2).unwrap();
    assert_eq!(s.disturbance.follower.amplitude, [0.0, 0.2]);
    s.set("formation.d_star", 0.4).unwrap();
    assert_eq!(s.formation.d_star, 0.4);

    let before = s.clone();
    for (key, value) in [
        ("follower.lambda[2]", 1.0),  // index out of range
        ("follower.lambda", 1.0),     // a vector needs an index
        ("robot.l[0]", 1.0),          // a scalar takes none
        ("follower.lambda[x]", 1.0),  // not an index
        ("follower.lambdas[0]", 1.0), // unknown key
        ("robot.foo", 1.0),           // unknown key
        ("nosection", 1.0),           // not dotted
        ("disturbance.nobody.hold", 1.0),
        ("sim.seed", 1.5), // integer keys take integers
        ("sim.seed", -1.0),
        ("sim.substeps", 0.5),
    ] {
        // the key as a message shows it: quoted where the key itself is what is wrong
        let named = invalid_key(s.set(key, value));
        assert!(named == key || named == format!("\"{key}\""), "{key} = {value}: named {named}");
    }
    assert_eq!(s, before, "a refused set changes nothing");
    // set does not validate: the caller's next step does
    s.set("follower.beta[0]", -1.0).unwrap();
    assert_eq!(invalid_key(s.validate()), "follower.beta[0]");
}

// --------------------------------------------------------------------------- early stop

/// The front points meet mid-run: the follower's gains are negligible (it stays put to
/// ~1e-11 m), and the leader's reference is the fixed point (omega = 0) at the follower's
/// front point; with M_L = 0 its loop is linear and drives chi_L onto chi_F exponentially,
/// so d falls below 1e-9 m at about t = 10 s.
fn meeting() -> Scenario {
    let mut s = paper(30.0);
    let [x, y, theta] = s.follower.pose;
    let chi_f = [x + s.robot.l * theta.cos(), y + s.robot.l * theta.sin()];
    s.reference.omega = 0.0;
    s.reference.radius = 0.5;
    s.reference.center = [chi_f[0] - 0.5, chi_f[1]];
    s.leader.m = [0.0, 0.0];
    s.follower.beta = [1e-12, 1e-12];
    s.follower.lambda = [1e-12, 1e-12];
    s.follower.m = [0.0, 0.0];
    s
}

#[derive(Default)]
struct Watch {
    samples: u64,
    last_d: f64,
    last_k: Option<u64>,
}

impl Observer<f64> for Watch {
    fn observe(&mut self, s: &Sample<'_, f64>, live: bool) {
        assert!(live, "a single run's samples are all live");
        assert_eq!(s.k, self.last_k.map_or(0, |k| k + 1), "samples come in order");
        self.last_k = Some(s.k);
        self.samples += 1;
        self.last_d = s.robots[1].d;
    }
}

#[test]
fn front_points_meeting_mid_run_stop_it_early() {
    let s = meeting();
    let mut sim = Simulation::<f64>::new(&[&s]).unwrap();
    let n = sim.n_samples(0);
    let mut watch = Watch::default();
    let outcome = sim.run(&mut watch, &|| false).remove(0);
    match outcome.error {
        Some(Error::CoincidentFrontPoints { t, d }) => {
            assert!(d < 1e-9, "d = {d}");
            assert_eq!(t, outcome.samples as f64 * s.sim.ts);
        }
        ref other => panic!("expected CoincidentFrontPoints, got {other:?}"),
    }
    assert!(outcome.samples > 0 && outcome.samples < n, "{} of {n}", outcome.samples);
    assert_eq!(watch.samples, outcome.samples, "every sample before the stop was observed");
    assert!(watch.last_d >= 1e-9 && watch.last_d < 1e-8);

    // simulate keeps the samples before the stop, and they are those of a shorter run
    let run = simulate(&s).unwrap();
    assert_eq!(run.outcome, outcome);
    assert_eq!(run.record.len as u64, outcome.samples);
    assert_eq!(run.metrics.samples, outcome.samples);
    assert!(!run.metrics.converged);
    assert!(run.metrics.settling_time_d.is_infinite());
    let mut short = s.clone();
    short.sim.t_final = 9.0;
    let short = simulate(&short).unwrap();
    assert!(short.outcome.error.is_none());
    let prefix = short.record.data.len();
    assert!(prefix < run.record.data.len());
    assert_eq!(run.record.data[..prefix], short.record.data[..]);
    // and run_metrics reports the same stop
    let (metrics, stop) = run_metrics(&s).unwrap();
    assert_eq!(metrics, run.metrics);
    assert_eq!(stop, outcome.error);
}

// -------------------------------------------------------------------------------- batch

#[test]
fn batch_results_do_not_depend_on_threads_and_bad_rows_stay_rows() {
    let base = paper(3.0);
    let keys =
        vec!["follower.lambda[0]".to_string(), "formation.d_star".to_string(), "formation.alpha_star".to_string()];
    let runs = 37; // more than the first block (one group of eight per thread)
    let mut values = Vec::new();
    for i in 0..runs {
        let lambda0 = if i == 4 { -2.0 } else { 1.0 + 0.25 * i as f64 };
        values.extend([lambda0, 0.2 + 0.02 * i as f64, FRAC_PI_2 + 0.05 * i as f64]);
    }
    let seeds: Vec<u64> = (0..runs as u64).map(|i| 7 + 3 * i).collect();
    let batch = Batch { base: &base, keys: &keys, values: &values, seeds: &seeds };
    let one = batch.run(1, &mut || false).unwrap();
    let two = batch.run(2, &mut || false).unwrap();
    assert_eq!(one.len(), runs);
    assert_eq!(one, two);
    for (i, summary) in one.iter().enumerate() {
        if i == 4 {
            assert!(summary.metrics.is_none());
            match &summary.error {
                Some(Error::InvalidParameter { key, .. }) => assert_eq!(key, "follower.lambda[0]"),
                other => panic!("row 4: {other:?}"),
            }
            continue;
        }
        // every other row ran, to the metrics of its own scenario run alone
        assert!(summary.error.is_none(), "row {i}: {:?}", summary.error);
        let s = batch.scenario(i).unwrap();
        assert_eq!(s.sim.seed, seeds[i]);
        assert_eq!(s.follower.lambda[0], values[3 * i]);
        let (metrics, stop) = run_metrics(&s).unwrap();
        assert!(stop.is_none());
        assert_eq!(metrics.samples, 601);
        assert_eq!(summary.metrics, Some(metrics));
    }
    // rows differ: the batch does not hand out one run's result to all
    assert_ne!(one[0].metrics, one[1].metrics);

    // a shape mismatch is refused before anything runs
    let short = Batch { values: &values[..values.len() - 1], ..batch };
    assert_eq!(invalid_key(short.run(1, &mut || false)), "values");

    // cancelling after the first block gives a prefix of the full result
    let part = batch.run(2, &mut || true).unwrap();
    assert!(!part.is_empty() && part.len() < runs);
    assert_eq!(part[..], one[..part.len()]);
}

/// The bindings hand scenarios over as JSON: every float must parse back bit for bit, or a
/// run from Python would differ from the same run in a sweep (serde_json needs its
/// `float_roundtrip` feature for that).
#[test]
fn json_floats_round_trip_exactly() {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    for _ in 0..20_000 {
        // a xorshift walk over bit patterns of finite doubles of all magnitudes
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let v = f64::from_bits(x);
        if !v.is_finite() {
            continue;
        }
        let text = format!("{{\"formation\": {{\"alpha_star\": {v:?}}}}}");
        let s = Scenario::from_json(&text).unwrap();
        assert_eq!(s.formation.alpha_star.to_bits(), v.to_bits(), "{text}");
    }
}
