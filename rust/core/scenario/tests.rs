//! The scenario's schema, walker, writer and keys, tested together.

use super::keys::{Key, key, keys, lookup};
use super::limits::MAX_RUN_SAMPLES;
use super::parse::{Level, check, parse, parse_json, parse_section};
use super::rules::{RULES, too_many_samples};
use super::schema::{Kind, LeafRef, Rule, Value, fits, fmt_float, show};
use super::sections::{Scenario, section_named};

#[test]
fn floats_print_as_python_repr() {
    for (x, text) in [
        (-1.0, "-1.0"),
        (0.0, "0.0"),
        (-0.0, "-0.0"),
        (0.11, "0.11"),
        (1e-7, "1e-07"),
        (1e-4, "0.0001"),
        (1e-5, "1e-05"),
        (0.000675, "0.000675"),
        (1e16, "1e+16"),
        (1234567890123456.0, "1234567890123456.0"),
        (1.5e16, "1.5e+16"),
        (1e22, "1e+22"),
        (std::f64::consts::FRAC_PI_2, "1.5707963267948966"),
        (5e-324, "5e-324"),
        (f64::MAX, "1.7976931348623157e+308"),
        (f64::INFINITY, "inf"),
        (f64::NEG_INFINITY, "-inf"),
        (f64::NAN, "nan"),
        (123.456, "123.456"),
        (100.0, "100.0"),
        (0.1 + 0.2, "0.30000000000000004"),
    ] {
        assert_eq!(fmt_float(x), text);
    }
}

#[test]
fn values_show_on_one_bounded_line() {
    let list = Value::List(vec![Value::Int(1), Value::Float(2.5), Value::Str("a\nb".into()), Value::Bool(true)]);
    assert_eq!(show(&list), r#"[1, 2.5, "a\nb", true]"#);
    let table = Value::Table(vec![(Value::Str("l".into()), Value::Float(0.11))]);
    assert_eq!(show(&table), r#"{"l": 0.11}"#);
    assert_eq!(show(&Value::Other("Robot(\n  l=1)".into())), "Robot( l=1)");
    let long = show(&Value::Str("x".repeat(200)));
    assert_eq!(long.chars().count(), 80);
    assert!(long.ends_with("..."));
    assert_eq!(show(&Value::Str("é".into())), "\"é\"");
}

#[test]
fn rule_texts() {
    let int = Kind::Int { max: u32::MAX.into() };
    assert_eq!(Rule::Integer { min: 1, max: 1000 }.text(int), "an integer >= 1 and <= 1000");
    assert_eq!(Rule::Integer { min: 1, max: u32::MAX.into() }.text(int), "an integer >= 1 and < 2**32");
    assert_eq!(Rule::Integer { min: 0, max: u64::MAX }.text(int), "an integer >= 0 and < 2**64");
    assert_eq!(Rule::Choice.text(Kind::Choice(&["a", "b"])), r#"one of "a", "b""#);
    assert_eq!(Rule::Choice.doc(Kind::Choice(&["a", "b"])), r#""a" | "b""#);
    assert!(!fits(Kind::Float, Rule::Choice));
    assert!(!fits(Kind::Int { max: 10 }, Rule::Integer { min: 0, max: 11 }));
    assert!(fits(Kind::Vector(2), Rule::Positive));
}

#[test]
fn samples_beyond_u64_are_exact() {
    let text = too_many_samples(1.0, 1e20).unwrap();
    assert!(text.contains(" 100000000000000000001 samples"), "{text}");
    assert!(too_many_samples(1.0, f64::MAX).unwrap().contains("179769313486231570"));
    assert!(too_many_samples(5e-324, 1.0).unwrap().contains("inf samples"));
    assert!(too_many_samples(1.0, (MAX_RUN_SAMPLES - 1) as f64).is_none());
    assert_eq!(
        too_many_samples(1.0, MAX_RUN_SAMPLES as f64).unwrap(),
        format!("the run would have 1000000001 samples (round(t_final / ts) + 1), more than {MAX_RUN_SAMPLES}")
    );
}

/// Flattens an ordered table into (dotted key, value) pairs in order.
fn flatten(prefix: &str, value: &Value, out: &mut Vec<(String, Value)>) {
    match value {
        Value::Table(entries) => {
            for (k, v) in entries {
                let Value::Str(k) = k else { panic!("{k:?}") };
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&path, v, out);
            }
        }
        _ => out.push((prefix.to_owned(), value.clone())),
    }
}

fn default_table() -> Value {
    Scenario::default().to_value()
}

fn leaf_value(leaf: LeafRef<'_>, kind: Kind) -> Value {
    match (leaf, kind) {
        (LeafRef::Float(x), _) => Value::Float(x),
        (LeafRef::Vector(xs), _) => Value::List(xs.iter().map(|&x| Value::Float(x)).collect()),
        (LeafRef::Int(n), _) => Value::Int(i128::from(n)),
        (LeafRef::Choice(i), Kind::Choice(names)) => Value::Str(names[i].to_owned()),
        (LeafRef::Choice(_), _) => panic!("a choice of a kind without names"),
        (LeafRef::Bool(b), _) => Value::Bool(b),
        (LeafRef::Text(_) | LeafRef::Points(_), _) => super::write::leaf(leaf, kind),
    }
}

#[test]
fn the_table_is_the_structs() {
    // serde's view of the structs (their fields, order, defaults) is the table's
    let mut serialized = Vec::new();
    flatten("", &default_table(), &mut serialized);
    let s = Scenario::default();
    let table: Vec<(String, Value)> =
        keys().map(|k| (k.path(), leaf_value(k.get(&s).unwrap(), k.facts.kind))).collect();
    assert_eq!(serialized, table);
    let mut paths: Vec<String> = keys().map(|k| k.path()).collect();
    paths.dedup();
    assert_eq!(paths.len(), keys().count(), "keys are unique");
    for k in keys() {
        assert!(fits(k.facts.kind, k.facts.rule), "{}", k.path());
        assert!(!k.facts.doc.is_empty() && !k.facts.doc.contains('\n'), "{}", k.path());
        assert_eq!(key(&k.path()).map(|found| found.facts), Some(k.facts));
    }
}

#[test]
fn every_default_parses_as_itself_and_keeps_every_rule() {
    assert_eq!(check(&Scenario::default(), Level::Start), Ok(()));
    assert_eq!(parse(&default_table(), Level::Start), Ok(Scenario::default()));
    assert_eq!(parse(&Value::Table(vec![]), Level::Start), Ok(Scenario::default()));
    // each key alone, given its default value
    let s = Scenario::default();
    for k in keys() {
        let value = leaf_value(k.get(&s).unwrap(), k.facts.kind);
        let table = Value::Table(vec![(Value::Str(k.facts.name.into()), value)]);
        assert_eq!(parse_section(k.section.path(), &table, k.section.path()), Ok(Scenario::default()), "{}", k.path());
    }
}

#[test]
fn the_rules_across_keys_name_keys_of_the_table() {
    for rule in RULES {
        assert!(rule.scope.is_empty() || section_named(rule.scope).is_some(), "{}", rule.scope);
        for k in rule.keys {
            assert!(key(k).is_some(), "{k}");
            assert!(rule.scope.is_empty() || k.starts_with(&format!("{}.", rule.scope)), "{k}");
        }
        assert!((rule.broken)(&Scenario::default()).is_none(), "{}", rule.doc);
    }
}

/// Every number of the scenario, one dotted key a scalar or a component.
fn numeric_keys() -> Vec<(Key, String)> {
    let mut out = Vec::new();
    for k in keys() {
        match k.facts.kind {
            Kind::Vector(n) => out.extend((0..n).map(|i| (k, format!("{}[{i}]", k.path())))),
            Kind::Float | Kind::Int { .. } => out.push((k, k.path())),
            Kind::Choice(_) | Kind::Bool | Kind::Text | Kind::Points => {}
        }
    }
    out
}

#[test]
fn set_reaches_every_number_and_only_it() {
    let base = Scenario::default();
    let leaves = |s: &Scenario| keys().map(|k| leaf_value(k.get(s).unwrap(), k.facts.kind)).collect::<Vec<_>>();
    for (k, dotted) in numeric_keys() {
        let mut s = base.clone();
        s.set(&dotted, 7.0).unwrap();
        let (before, after) = (leaves(&base), leaves(&s));
        let changed: Vec<usize> = (0..before.len()).filter(|&i| before[i] != after[i]).collect();
        let position = keys().position(|other| other.path() == k.path()).unwrap();
        assert_eq!(changed, [position], "{dotted}");
        match k.get(&s).unwrap() {
            LeafRef::Float(x) => assert_eq!(x, 7.0),
            LeafRef::Vector(xs) => assert!(xs.contains(&7.0)),
            LeafRef::Int(n) => assert_eq!(n, 7),
            LeafRef::Choice(_) | LeafRef::Bool(_) | LeafRef::Text(_) | LeafRef::Points(_) => unreachable!(),
        }
    }
    // the choices cannot be set from numbers; the message lists them
    let err = Scenario::default().set("plant.kind", 1.0).unwrap_err();
    assert_eq!(err.to_string(), r#"plant.kind: takes one of "kinematic", "wheels", not a number"#);
}

/// The line a bad `value` at dotted key `dotted` gets from the walker.
fn walker_line(dotted: &str, value: Value) -> String {
    let (k, index) = lookup(dotted).unwrap();
    let value = match (index, k.get(&Scenario::default()).unwrap()) {
        (Some(i), LeafRef::Vector(xs)) => {
            let mut items: Vec<Value> = xs.iter().map(|&x| Value::Float(x)).collect();
            items[i] = value;
            Value::List(items)
        }
        _ => value,
    };
    let section = Value::Table(vec![(Value::Str(k.facts.name.into()), value)]);
    let mut root = section;
    let mut path = k.section.path();
    while let Some((parent, name)) = path.rsplit_once('.') {
        root = Value::Table(vec![(Value::Str(name.into()), root)]);
        path = parent;
    }
    root = Value::Table(vec![(Value::Str(path.into()), root)]);
    parse(&root, Level::Start).unwrap_err().to_string()
}

#[test]
fn the_walker_and_set_with_validate_refuse_alike() {
    for (k, dotted) in numeric_keys() {
        let bad: Vec<f64> = match k.facts.rule {
            Rule::Finite => vec![f64::NAN, f64::INFINITY],
            Rule::Pose if dotted.ends_with("[2]") => vec![f64::NAN, 1e300, -1.5e6],
            Rule::Pose => vec![f64::NAN, f64::INFINITY],
            Rule::Positive => vec![0.0, -1.0, -1e-300, f64::NEG_INFINITY],
            Rule::NonNegative => vec![-0.01, -1.0, f64::NAN],
            Rule::OpenUnit | Rule::Fraction => vec![0.0, 1.5, -2.0],
            Rule::Probability => vec![-1e-9, 1.5, f64::NAN],
            Rule::Integer { min, max } => {
                let mut bad = vec![2.5, -1.0, 1e300];
                if min > 0 {
                    bad.push((min - 1) as f64);
                }
                if max < u64::from(u32::MAX) {
                    bad.push((max + 1) as f64);
                }
                bad
            }
            Rule::Choice | Rule::Boolean | Rule::Text(_) | Rule::Points { .. } => vec![],
        };
        for x in bad {
            let mut s = Scenario::default();
            let from_set = match s.set(&dotted, x) {
                Ok(()) => s.validate().unwrap_err().to_string(),
                Err(e) => e.to_string(),
            };
            if dotted == "sim.seed" {
                // a float seed is refused by set in its own words (sweeps carry floats)
                assert!(from_set.starts_with("sim.seed: must be an integer >= 0"), "{from_set}");
                continue;
            }
            // an integer key's integral values come as integers from files
            let value = if x.fract() == 0.0 && matches!(k.facts.kind, Kind::Int { .. }) && x.abs() < 1e30 {
                Value::Int(x as i128)
            } else {
                Value::Float(x)
            };
            assert_eq!(walker_line(&dotted, value), from_set, "{dotted} = {x}");
            assert!(from_set.starts_with(&format!("{dotted}: must be ")), "{from_set}");
        }
    }
}

fn json_line(text: &str) -> String {
    parse_json(text, Level::Start).unwrap_err().to_string()
}

#[test]
fn refusals_read_as_the_python_package_always_wrote_them() {
    for (text, line) in [
        (r#"{"simm": {}}"#, r#"unknown section "simm""#),
        (r#"{"disturbance": {"middle": {}}}"#, r#"unknown section "disturbance.middle""#),
        (r#"{"follower": {"lamda": [1, 1]}}"#, r#"follower: unknown key "lamda""#),
        (r#"{"robot": 3}"#, "robot: must be a table (got 3)"),
        ("[1, 2]", "scenario: must be a table (got [1, 2])"),
        (r#"{"robot": {"l": "0.11"}}"#, r#"robot.l: must be a finite number (got "0.11")"#),
        (r#"{"formation": {"d_star": true}}"#, "formation.d_star: must be a finite number (got true)"),
        (r#"{"sim": {"substeps": 2.0}}"#, "sim.substeps: must be an integer >= 1 and <= 1000 (got 2.0)"),
        (r#"{"sim": {"seed": -1}}"#, "sim.seed: must be an integer >= 0 and < 2**64 (got -1)"),
        (
            r#"{"plant": {"encoder_cpr": 4294967296}}"#,
            "plant.encoder_cpr: must be an integer >= 1 and < 2**32 (got 4294967296)",
        ),
        (r#"{"leader": {"pose": [1, 2]}}"#, "leader.pose: must have 3 components (got 2)"),
        (
            r#"{"follower": {"pose": [0, 0, -2e6]}}"#,
            "follower.pose[2]: must be a heading with |theta| <= 1e+06 rad (headings are not wrapped) (got -2000000.0)",
        ),
        (r#"{"leader": {"beta": 4.0}}"#, "leader.beta: must be a list of 2 numbers (got 4.0)"),
        (r#"{"follower": {"beta": [2, -1]}}"#, "follower.beta[1]: must be > 0 (got -1.0)"),
        (r#"{"robot": {"l": -1e-7}}"#, "robot.l: must be > 0 (got -1e-07)"),
        (
            r#"{"reference": {"kind": "square"}}"#,
            r#"reference.kind: must be one of "circle", "figure-eight" (got "square")"#,
        ),
        (r#"{"metrics": {"tail_fraction": 1.5}}"#, "metrics.tail_fraction: must be > 0 and <= 1 (got 1.5)"),
        (r#"{"follower": {"singular_threshold": 1}}"#, "follower.singular_threshold: must be > 0 and < 1 (got 1.0)"),
        (r#"{"robot": {"l": 0.1, "l": 0.2}}"#, r#"robot: duplicate key "l""#),
        (
            r#"{"plant": {"stall_current": 0.1, "free_current": 0.2}}"#,
            "plant.stall_current, plant.free_current: stall_current must be > free_current (got 0.1 <= 0.2)",
        ),
        (
            r#"{"sim": {"ts": 1e-3, "t_final": 1e7}}"#,
            "sim.t_final, sim.ts: the run would have 10000000001 samples (round(t_final / ts) + 1), more than 1000000000",
        ),
        (
            r#"{"follower": {"pose": [0.5, -0.2, 1.5707963267948966]}}"#,
            "leader.pose, follower.pose: the front points coincide (d = 0.0, must be >= 1e-09): the relative state (d, alpha) is undefined",
        ),
        (
            r#"{"robot": {"l": 1e308}, "leader": {"pose": [1e308, 0, 0]}}"#,
            "leader.pose, follower.pose, robot.l: the front points (x + l cos theta, y + l sin theta) overflow",
        ),
        ("not json", "scenario: invalid JSON: expected ident at line 1 column 2"),
    ] {
        assert_eq!(json_line(text), line, "{text}");
    }
    // structure first (in the order given), then values in file order
    assert_eq!(json_line(r#"{"sim": {"ts": -1}, "simm": {}}"#), r#"unknown section "simm""#);
    assert_eq!(json_line(r#"{"sim": {"ts": -1}, "robot": {"l": -1}}"#), "robot.l: must be > 0 (got -1.0)");
    // the plant's rules come with the plant, the front points last
    let text = r#"{"measurement": {"heading_noise": -1}, "plant": {"stall_current": 0.1}}"#;
    assert!(json_line(text).starts_with("plant.stall_current, plant.free_current:"));
    // JSON has no integers beyond 64 bits: serde_json reads them as floats
    assert_eq!(
        json_line(r#"{"sim": {"seed": 18446744073709551616}}"#),
        "sim.seed: must be an integer >= 0 and < 2**64 (got 1.8446744073709552e+19)"
    );
}

#[test]
fn a_section_checked_alone_names_its_keys_under_the_label() {
    let table = Value::Table(vec![(Value::Str("hold".into()), Value::Int(0))]);
    let err = parse_section("disturbance.leader", &table, "disturbance").unwrap_err();
    assert_eq!(err.to_string(), "disturbance.hold: must be > 0 (got 0.0)");
    let plant = Value::Table(vec![(Value::Str("stall_current".into()), Value::Float(0.1))]);
    assert!(parse_section("plant", &plant, "plant").unwrap_err().to_string().contains("stall_current must be >"));
    assert!(parse_section("nosuch", &plant, "x").is_err());
}

#[test]
fn dotted_keys() {
    let ok = |k: &str| lookup(k).map(|(key, i)| (key.path(), i));
    assert_eq!(ok("follower.lambda[1]"), Ok(("follower.lambda".into(), Some(1))));
    assert_eq!(ok("leader.pose"), Ok(("leader.pose".into(), None)));
    assert_eq!(ok("disturbance.follower.hold"), Ok(("disturbance.follower.hold".into(), None)));
    for (k, rule) in [
        ("follower.lamda[0]", "names no scenario field"),
        ("sim.ts.x", "names no scenario field"),
        ("", "names no scenario field"),
        ("follower.lambda[x]", "names no scenario field"),
        ("follower.lambda[+1]", "names no scenario field"),
        ("robot", "names a section, not a scenario field"),
        ("disturbance", "names a section, not a scenario field"),
        ("disturbance.leader", "names a section, not a scenario field"),
        ("robot[0]", "names a section, not a scenario field"),
        ("follower.pose[3]", "component index out of range (length 3)"),
        ("leader.beta[-1]", "component index out of range (length 2)"),
        ("leader.beta[99999999999999999999999]", "component index out of range (length 2)"),
        ("sim.ts[0]", "sim.ts is a scalar, it takes no component index"),
    ] {
        assert_eq!(ok(k).unwrap_err(), rule, "{k}");
    }
}

// --------------------------------------------------------- the writer and the keys

const WEDGE: &str = r#"{
    "follower": {"lambda": [2.5, 3.0]},
    "robots": [
        {"name": "lead", "pose": [0, 0, 0], "law": "robust"},
        {"name": "f1", "leader": "lead", "pose": [-0.5, 0, 0], "d_star": 0.4, "beta": [1.0, 2.0]},
        {"name": "f2", "leader": "f1", "pose": [-1.0, 0, 0]}
    ],
    "disturbance": {"f2": {"kind": "sine", "amplitude": [0.1, 0.0]}}
}"#;

fn wedge() -> Scenario {
    parse_json(WEDGE, Level::Start).unwrap()
}

#[test]
fn the_writer_reads_back_as_the_same_scenario() {
    for s in [Scenario::default(), wedge()] {
        assert_eq!(parse(&s.to_value(), Level::Start), Ok(s.clone()));
    }
    // a robot's table holds only what it gives
    let Value::Table(root) = wedge().to_value() else { panic!("a table") };
    let (_, Value::List(robots)) = root.last().unwrap() else { panic!("robots last") };
    assert_eq!(show(&robots[0]), r#"{"name": "lead", "pose": [0.0, 0.0, 0.0], "law": "robust"}"#);
    assert_eq!(show(&robots[2]), r#"{"name": "f2", "leader": "f1", "pose": [-1.0, 0.0, 0.0]}"#);
}

#[test]
fn get_gives_what_a_run_uses() {
    let s = wedge();
    let f = |k: &str| show(&s.get(k).unwrap());
    assert_eq!(f("follower.lambda[0]"), "2.5");
    assert_eq!(f("robots.f2.lambda"), "[2.5, 3.0]"); // its role's section
    assert_eq!(f("robots.f1.beta[1]"), "2.0"); // its own
    assert_eq!(f("robots.f2.d_star"), "0.3"); // [formation]'s
    assert_eq!(f("robots.lead.law"), r#""robust""#);
    assert_eq!(f("disturbance.f2.kind"), r#""sine""#);
    assert_eq!(f("disturbance.f1.kind"), r#""none""#);
    assert_eq!(f("robots.f1.pose[0]"), "-0.5");
}

#[test]
fn keys_that_name_nothing_are_refused_in_one_line() {
    let s = wedge();
    for (key, line) in [
        ("follower.lamda[0]", r#""follower.lamda[0]": names no scenario field"#),
        ("robot", r#""robot": names a section, not a scenario field"#),
        ("robots.zz.beta[0]", r#"robots.zz: names no robot ("zz")"#),
        ("robots.f1.nosuch", "robots.f1.nosuch: names no key of this robot"),
        ("robots.lead.d_star", "robots.lead.d_star: the root (no leader) has no formation target"),
        ("robots.lead.singular_threshold", "robots.lead.singular_threshold: names no key of this robot"),
        ("robots.f1.pose[3]", "robots.f1.pose[3]: component index out of range (length 3)"),
        ("robots.f1.pose[-1]", "robots.f1.pose[-1]: component index out of range (length 3)"),
        ("robots.f1.pose[+1]", "robots.f1.pose[+1]: names no scenario field"),
        ("robots.f1.law[0]", "robots.f1.law[0]: robots.f1.law is a scalar, it takes no component index"),
        ("disturbance.zz.kind", r#""disturbance.zz.kind": names no scenario field"#),
        (
            "disturbance.f1.hold[0]",
            "disturbance.f1.hold[0]: disturbance.f1.hold is a scalar, it takes no component index",
        ),
    ] {
        assert_eq!(s.get(key).unwrap_err().to_string(), line, "{key}");
        assert_eq!(s.with_value(key, Value::Float(1.0)).unwrap_err().to_string(), line, "{key}");
        let mut t = s.clone();
        assert_eq!(t.set(key, 1.0).unwrap_err().to_string(), line, "{key}");
        assert_eq!(t, s, "{key}: unchanged");
    }
}

#[test]
fn with_value_is_the_file_giving_that_value() {
    let s = wedge();
    // a section's key
    let t = s.with_value("sim.ts", Value::Float(0.01)).unwrap();
    assert_eq!(t.sim.ts, 0.01);
    assert_eq!(
        s.with_value("plant.kind", Value::Float(1.0)).unwrap_err().to_string(),
        r#"plant.kind: must be one of "kinematic", "wheels" (got 1.0)"#
    );
    // a robot's component: its other component is the one its run used
    let t = s.with_value("robots.f2.lambda[1]", Value::Float(9.0)).unwrap();
    assert_eq!(show(&t.get("robots.f2.lambda").unwrap()), "[2.5, 9.0]");
    assert_eq!(t.follower.lambda, [2.5, 3.0]);
    // a robot's disturbance table is made where it had none
    let t = s.with_value("disturbance.f1.hold", Value::Float(0.5)).unwrap();
    assert_eq!(show(&t.get("disturbance.f1.hold").unwrap()), "0.5");
    assert_eq!(
        s.with_value("disturbance.f1.hold", Value::Float(0.0)).unwrap_err().to_string(),
        "disturbance.f1.hold: must be > 0 (got 0.0)"
    );
    assert_eq!(
        s.with_value("robots.f1.lambda[0]", Value::Float(-3.0)).unwrap_err().to_string(),
        "robots.f1.lambda[0]: must be > 0 (got -3.0)"
    );
    // set agrees with with_value on numbers
    for (key, x) in
        [("robots.f2.lambda[1]", 9.0), ("robots.f1.d_star", 0.7), ("disturbance.f1.hold", 0.5), ("sim.ts", 0.01)]
    {
        let mut t = s.clone();
        t.set(key, x).unwrap();
        assert_eq!(t, s.with_value(key, Value::Float(x)).unwrap(), "{key}");
    }
}

// ------------------------------------------------------- text and points keys

use super::schema::{Facts, LeafMut, MAX_TEXT, Section, TextRule, check_leaf, section, set_leaf};

const LETTERS: TextRule = TextRule {
    must_be: "one or more letters",
    doc: "letters",
    holds: |s| !s.is_empty() && s.chars().all(char::is_alphabetic),
};

section! {
    /// A section with a text and a points key, for the tests of their leaves.
    pub struct Shapes {
        label: String = String::from("a"), Rule::Text(&LETTERS), "", "a label";
        path: Vec<[f64; 2]> = Vec::new(), Rule::Points { min: 2, max: 4 }, "m", "a path";
    }
}

fn set_shape(i: usize, value: Value) -> Result<Shapes, String> {
    let mut s = Shapes::default();
    let facts: &Facts = &Shapes::FACTS[i];
    let slot: LeafMut<'_> = (Shapes::FIELDS[i].get_mut)(&mut s);
    set_leaf(slot, facts, &format!("shapes.{}", facts.name), &value, true).map_err(|r| r.to_string())?;
    Ok(s)
}

fn list(items: Vec<Value>) -> Value {
    Value::List(items)
}

fn point(x: f64, y: f64) -> Value {
    list(vec![Value::Float(x), Value::Float(y)])
}

#[test]
fn a_text_key_takes_a_string_that_keeps_its_rule() {
    assert_eq!(set_shape(0, Value::Str("abc".into())).unwrap().label, "abc");
    assert_eq!(
        set_shape(0, Value::Str("a1".into())).unwrap_err(),
        r#"shapes.label: must be one or more letters (got "a1")"#
    );
    assert_eq!(set_shape(0, Value::Float(1.0)).unwrap_err(), "shapes.label: must be one or more letters (got 1.0)");
    let long = "a".repeat(MAX_TEXT + 1);
    assert_eq!(
        set_shape(0, Value::Str(long)).unwrap_err(),
        format!("shapes.label: must be at most {MAX_TEXT} bytes long (got 1025)")
    );
    assert_eq!(
        check_leaf("shapes.label", &Shapes::FACTS[0], LeafRef::Text("")).unwrap_err().to_string(),
        r#"shapes.label: must be one or more letters (got "")"#
    );
    assert!(fits(Kind::Text, Rule::Text(&LETTERS)) && !fits(Kind::Float, Rule::Text(&LETTERS)));
}

#[test]
fn a_points_key_takes_a_bounded_list_of_finite_pairs() {
    let got = set_shape(1, list(vec![point(0.0, 1.0), list(vec![Value::Int(2), Value::Float(3.5)])])).unwrap();
    assert_eq!(got.path, vec![[0.0, 1.0], [2.0, 3.5]]);
    for (value, line) in [
        (list(vec![point(0.0, 0.0)]), "shapes.path: must have 2 to 4 points (got 1)"),
        (list(vec![point(0.0, 0.0); 5]), "shapes.path: must have 2 to 4 points (got 5)"),
        (Value::Float(1.0), "shapes.path: must be a list of points [x, y] (got 1.0)"),
        (list(vec![point(0.0, 0.0), Value::Float(2.0)]), "shapes.path[1]: must be a point [x, y] (got 2.0)"),
        (
            list(vec![point(0.0, 0.0), list(vec![Value::Float(1.0)])]),
            "shapes.path[1]: must be a point [x, y] (got [1.0])",
        ),
        (list(vec![point(0.0, 0.0), point(1.0, f64::NAN)]), "shapes.path[1][1]: must be a finite number (got nan)"),
        (
            list(vec![point(0.0, 0.0), list(vec![Value::Str("x".into()), Value::Float(1.0)])]),
            r#"shapes.path[1][0]: must be a finite number (got "x")"#,
        ),
    ] {
        assert_eq!(set_shape(1, value).unwrap_err(), line);
    }
    // the writer's form reads back
    let written = super::write::leaf(LeafRef::Points(&got.path), Kind::Points);
    assert_eq!(set_shape(1, written).unwrap().path, got.path);
    assert!(check_leaf("shapes.path", &Shapes::FACTS[1], LeafRef::Points(&[[0.0, 0.0]])).is_err());
}

/// The first refusal of the default scenario with `key` set to `x`, or "" where it passes.
fn refusal_with(key: &str, x: f64) -> String {
    let mut s = Scenario::default();
    s.set(key, x).unwrap();
    check(&s, Level::Start).err().map(|r| r.to_string()).unwrap_or_default()
}

#[test]
fn delays_are_whole_samples_within_the_run_and_rates_divide_the_sampling_rate() {
    // ts = 0.005, t_final = 60: whole multiples up to the run's length pass
    for key in ["measurement.latency", "robot.input_delay", "link.latency", "link.jitter"] {
        for x in [0.0, 0.005, 0.015, 0.1, 0.3, 60.0] {
            assert_eq!(refusal_with(key, x), "", "{key} = {x}");
        }
        assert_eq!(
            refusal_with(key, 0.012),
            format!("{key}: must be a whole multiple of sim.ts = 0.005 (got 0.012; the nearest are 0.01 and 0.015)")
        );
        assert_eq!(
            refusal_with(key, 60.005),
            format!("{key}: must be at most sim.t_final = 60.0 (got 60.005: longer than the run)")
        );
        assert_eq!(refusal_with(key, -0.005), format!("{key}: must be >= 0 (got -0.005)"));
        assert!(refusal_with(key, f64::NAN).starts_with(&format!("{key}: must be")));
    }
    // [robot] comes before [sim] in the file: its delay is held to the run the file sets
    assert_eq!(
        json_line(r#"{"robot": {"input_delay": 30.0}, "sim": {"t_final": 20.0}}"#),
        "robot.input_delay: must be at most sim.t_final = 20.0 (got 30.0: longer than the run)"
    );
    // a ring of (delay / ts) x robots entries at most: the pair holds 2^17 samples
    let mut long = Scenario::default();
    (long.sim.t_final, long.sim.ts, long.measurement.latency) = (1e4, 0.001, 131.073);
    let refused = check(&long, Level::Start).unwrap_err().to_string();
    assert!(refused.starts_with("measurement.latency: must be at most 131072 samples with 2 robots"), "{refused}");
    // rates: 0 (every sample) or one that divides 200 Hz
    for rate in [0.0, 200.0, 100.0, 50.0, 40.0, 0.5, 1.0 / 60.0] {
        assert_eq!(refusal_with("link.rate", rate), "", "rate {rate}");
    }
    assert_eq!(
        refusal_with("link.rate", 30.0),
        "link.rate: must divide the sampling rate 1 / sim.ts = 200.0 (got 30.0; the nearest that do are 33.33333333 and 28.57142857)"
    );
    assert_eq!(
        refusal_with("link.rate", 250.0),
        "link.rate: must be at most the sampling rate 1 / sim.ts = 200.0 (got 250.0)"
    );
    for key in ["link.loss", "link.p_good_bad", "link.p_bad_good", "link.loss_bad"] {
        assert_eq!(refusal_with(key, 0.0), "");
        assert_eq!(refusal_with(key, 1.0), "");
        assert_eq!(refusal_with(key, 1.5), format!("{key}: must be >= 0 and <= 1 (got 1.5)"));
    }
}

// ----------------------------------------- a robot's own [measurement.NAME], [link.NAME]

/// The wedge with f1's own latency and link, f2's own sensor noise.
fn wedge_with_own_links() -> Scenario {
    let text = WEDGE.replace(
        r#""disturbance": "#,
        r#""measurement": {"latency": 0.01, "f2": {"position_noise": 0.002}},
        "link": {"latency": 0.02, "f1": {"latency": 0.05, "loss": 0.1}},
        "disturbance": "#,
    );
    parse_json(&text, Level::Start).unwrap()
}

#[test]
fn a_robots_own_measurement_and_link_are_over_the_sections() {
    let s = wedge_with_own_links();
    assert_eq!(parse(&s.to_value(), Level::Start), Ok(s.clone()));
    let f = |k: &str| show(&s.get(k).unwrap());
    assert_eq!(f("link.f1.latency"), "0.05"); // its own
    assert_eq!(f("link.f2.latency"), "0.02"); // [link]'s
    assert_eq!(f("link.f1.jitter"), "0.0");
    assert_eq!(f("measurement.f1.latency"), "0.01");
    assert_eq!(f("measurement.f2.position_noise"), "0.002");
    assert_eq!(f("link.latency"), "0.02"); // the section's key is still the section's
    let plan = s.formation().unwrap();
    let (f1, f2) = (&plan.robots[1], &plan.robots[2]);
    assert_eq!((f1.link.latency, f1.link.loss, f2.link.latency, f2.link.loss), (0.05, 0.1, 0.02, 0.0));
    assert_eq!((f1.measurement.position_noise, f2.measurement.position_noise), (0.0, 0.002));
    assert_eq!((f1.measurement.latency, f2.measurement.latency), (0.01, 0.01));
    // set and with_value agree, and make a table where the robot had none
    for (key, x) in [("link.f2.loss", 0.25), ("measurement.f1.latency", 0.03), ("link.f1.latency", 0.0)] {
        let mut t = s.clone();
        t.set(key, x).unwrap();
        assert_eq!(t, s.with_value(key, Value::Float(x)).unwrap(), "{key}");
        assert_eq!(show(&t.get(key).unwrap()), show(&Value::Float(x)), "{key}");
        assert_eq!(parse(&t.to_value(), Level::Start), Ok(t.clone()), "{key}");
    }
}

#[test]
fn a_robots_own_measurement_and_link_keep_the_sections_rules() {
    let s = wedge_with_own_links();
    for (key, x, line) in [
        (
            "link.f1.latency",
            0.012,
            "link.f1.latency: must be a whole multiple of sim.ts = 0.005 (got 0.012; the nearest are 0.01 and 0.015)",
        ),
        (
            "measurement.f2.latency",
            61.0,
            "measurement.f2.latency: must be at most sim.t_final = 60.0 (got 61.0: longer than the run)",
        ),
        (
            "link.f2.rate",
            30.0,
            "link.f2.rate: must divide the sampling rate 1 / sim.ts = 200.0 (got 30.0; the nearest that do are 33.33333333 and 28.57142857)",
        ),
        ("link.f2.loss", 1.5, "link.f2.loss: must be >= 0 and <= 1 (got 1.5)"),
        ("measurement.f1.heading_noise", -1.0, "measurement.f1.heading_noise: must be >= 0 (got -1.0)"),
    ] {
        assert_eq!(s.with_value(key, Value::Float(x)).unwrap_err().to_string(), line, "{key}");
        let mut t = s.clone();
        t.set(key, x).unwrap();
        assert_eq!(check(&t, Level::Start).unwrap_err().to_string(), line, "{key}");
    }
    for (key, line) in [
        ("link.zz.latency", r#""link.zz.latency": names no scenario field"#),
        ("link.f1.nosuch", "link.f1.nosuch: names no key of this robot"),
        (
            "measurement.f1.latency[0]",
            "measurement.f1.latency[0]: measurement.f1.latency is a scalar, it takes no component index",
        ),
    ] {
        assert_eq!(s.get(key).unwrap_err().to_string(), line, "{key}");
    }
    for (text, line) in [
        (r#"{"link": {"f1": {"latency": 0.05}}}"#, r#"unknown section "link.f1""#),
        (
            r#"{"robots": [{"name": "a", "pose": [0, 0, 0]}, {"name": "b", "leader": "a", "pose": [-1, 0, 0]}], "link": {"zz": {"loss": 0.1}}}"#,
            r#"unknown section "link.zz" (no robot has that name)"#,
        ),
        (
            r#"{"robots": [{"name": "a", "pose": [0, 0, 0]}, {"name": "b", "leader": "a", "pose": [-1, 0, 0]}], "measurement": {"b": {"frob": 1}}}"#,
            r#"measurement.b: unknown key "frob""#,
        ),
        (
            r#"{"robots": [{"name": "a", "pose": [0, 0, 0]}, {"name": "b", "leader": "a", "pose": [-1, 0, 0]}], "link": {"b": 3}}"#,
            r#"link: unknown key "b""#,
        ),
    ] {
        assert_eq!(json_line(text), line, "{text}");
    }
}
