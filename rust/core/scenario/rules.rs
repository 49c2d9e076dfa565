//! The rules across keys of the scenario, in the order they are checked (each right after
//! its section's keys; those of the whole scenario last).

use std::f64::consts::TAU;

use crate::model::kinematics::{Heading, Pose, front_point};
use crate::model::relative_state::COINCIDENT_DISTANCE;
use crate::scenario::limits::{MAX_DELAY_ENTRIES, MAX_RUN_SAMPLES, WHOLE_SAMPLES_TOLERANCE};
use crate::scenario::schema::{CrossRule, fmt_float};
use crate::scenario::sections::Scenario;

/// Every rule across keys, in the order they are checked (each after its scope's keys).
pub static RULES: &[CrossRule<Scenario>] = &[
    CrossRule {
        scope: "sim",
        keys: &["sim.t_final", "sim.ts"],
        doc: "round(t_final / ts) + 1 <= MAX_RUN_SAMPLES",
        broken: |s| too_many_samples(s.sim.ts, s.sim.t_final),
    },
    CrossRule {
        scope: "link",
        keys: &["link.rate"],
        doc: "0, or a rate that divides the sampling rate 1 / sim.ts (the leader sends every (1 / (rate ts))-th sample)",
        broken: |s| value_refusal("link.rate", s, s.link.rate),
    },
    CrossRule {
        scope: "sensor",
        keys: &["sensor.fov"],
        doc: "at most 2 pi (the whole circle)",
        broken: |s| value_refusal("sensor.fov", s, s.sensor.fov),
    },
    CrossRule {
        scope: "sensor",
        keys: &["sensor.rate"],
        doc: "0, or a rate that divides the sampling rate 1 / sim.ts (a measurement every (1 / (rate ts))-th sample)",
        broken: |s| value_refusal("sensor.rate", s, s.sensor.rate),
    },
    CrossRule {
        scope: "plant",
        keys: &["plant.stall_current", "plant.free_current"],
        doc: "stall_current > free_current",
        broken: |s| {
            let p = &s.plant;
            (p.stall_current <= p.free_current).then(|| {
                format!(
                    "stall_current must be > free_current (got {} <= {})",
                    fmt_float(p.stall_current),
                    fmt_float(p.free_current)
                )
            })
        },
    },
    CrossRule {
        scope: "plant",
        keys: &["plant.free_current", "plant.stall_current", "plant.voltage"],
        // In exact arithmetic the rule above; in floats the product can round up to voltage
        // when the currents are an ulp apart: a zero back-EMF constant
        // k_e = (voltage - (voltage / stall_current) * free_current) / free_speed.
        doc: "a positive back-EMF constant: voltage / stall_current * free_current < voltage, in this order of operations",
        broken: |s| {
            let p = &s.plant;
            (p.voltage / p.stall_current * p.free_current >= p.voltage).then(|| {
                "the back-EMF constant would be <= 0 (free_current * voltage / stall_current must be < voltage)".into()
            })
        },
    },
    CrossRule {
        scope: "",
        keys: &["leader.pose", "follower.pose", "robot.l"],
        doc: "the front points (x + l cos theta, y + l sin theta) at t = 0 and their distance are finite",
        broken: |s| {
            (s.is_pair() && !initial_distance(s).is_finite())
                .then(|| "the front points (x + l cos theta, y + l sin theta) overflow".into())
        },
    },
    CrossRule {
        scope: "",
        keys: &["leader.pose", "follower.pose"],
        doc: "the front points at t = 0 are at least COINCIDENT_DISTANCE [m] apart (with [[robots]]: those of every robot and its leader, robots.NAME.pose)",
        broken: |s| {
            let d = initial_distance(s);
            (s.is_pair() && d < COINCIDENT_DISTANCE).then(|| {
                format!(
                    "the front points coincide (d = {}, must be >= {}): the relative state (d, alpha) is undefined",
                    fmt_float(d),
                    fmt_float(COINCIDENT_DISTANCE)
                )
            })
        },
    },
    CrossRule {
        scope: "",
        keys: &["robot.input_delay"],
        doc: "a whole multiple of sim.ts, at most sim.t_final, and (input_delay / ts) x robots <= MAX_DELAY_ENTRIES",
        broken: |s| value_refusal("robot.input_delay", s, s.robot.input_delay),
    },
    CrossRule {
        scope: "",
        keys: &["measurement.latency"],
        doc: "a whole multiple of sim.ts, at most sim.t_final, and (latency / ts) x robots <= MAX_DELAY_ENTRIES",
        broken: |s| value_refusal("measurement.latency", s, s.measurement.latency),
    },
    CrossRule {
        scope: "",
        keys: &["link.latency"],
        doc: "a whole multiple of sim.ts, at most sim.t_final, and (latency / ts) x robots <= MAX_DELAY_ENTRIES",
        broken: |s| value_refusal("link.latency", s, s.link.latency),
    },
    CrossRule {
        scope: "",
        keys: &["link.jitter"],
        doc: "a whole multiple of sim.ts, at most sim.t_final, and (jitter / ts) x robots <= MAX_DELAY_ENTRIES",
        broken: |s| value_refusal("link.jitter", s, s.link.jitter),
    },
    CrossRule {
        scope: "",
        keys: &["sensor.latency"],
        doc: "a whole multiple of sim.ts, at most sim.t_final, and (latency / ts) x robots <= MAX_DELAY_ENTRIES",
        broken: |s| value_refusal("sensor.latency", s, s.sensor.latency),
    },
];

/// Why value `x` of a delay, rate or angle key breaks its rule across keys, if it does: a
/// delay in whole samples within the run and the ring limit ([`delay_refusal`]), a rate that
/// divides the sampling rate ([`rate_refusal`]), a field of view of at most the circle. One statement of these rules for the sections'
/// keys and for the robots' own (`[link.f1] latency`).
pub fn value_refusal(key: &str, s: &Scenario, x: f64) -> Option<String> {
    match key {
        "link.rate" | "sensor.rate" => rate_refusal(x, s.sim.ts),
        "robot.input_delay" | "measurement.latency" | "link.latency" | "link.jitter" | "sensor.latency" => {
            delay_refusal(s, x)
        }
        "sensor.fov" => (x > TAU).then(|| format!("must be at most 2 pi = {} (got {})", fmt_float(TAU), fmt_float(x))),
        _ => None,
    }
}

/// The whole number of samples of a delay that the rules accept (`seconds / ts`, rounded).
pub fn delay_samples(seconds: f64, ts: f64) -> u64 {
    (seconds / ts).round() as u64
}

/// The samples between two messages of a link at `rate` [Hz] (1 for `rate = 0`, one a sample).
pub fn message_interval(rate: f64, ts: f64) -> u64 {
    if rate == 0.0 { 1 } else { (1.0 / (rate * ts)).round() as u64 }
}

/// Whether `ratio` is within [`WHOLE_SAMPLES_TOLERANCE`] of a whole number.
fn is_whole(ratio: f64) -> bool {
    (ratio - ratio.round()).abs() <= WHOLE_SAMPLES_TOLERANCE * ratio.round().max(1.0)
}

/// A number as a message shows it, to ten significant digits (`0.01`, not `0.010000000000000002`).
fn tidy(x: f64) -> String {
    fmt_float(format!("{x:.9e}").parse().unwrap_or(x))
}

/// Why a delay of `seconds` breaks the delay rules, if it does: a whole multiple of sim.ts
/// (the message names the nearest two), at most the run's length, within the ring limit.
/// A rule on the whole scenario, checked last, since it reads `[sim]` and the number of
/// robots (`[robot]` comes before `[sim]`, `[[robots]]` after every section); silent while
/// `sim`'s keys are not valid, whose own rules speak.
fn delay_refusal(s: &Scenario, seconds: f64) -> Option<String> {
    let (ts, t_final) = (s.sim.ts, s.sim.t_final);
    if seconds == 0.0 || !(ts > 0.0 && ts.is_finite() && t_final > 0.0 && t_final.is_finite()) {
        return None;
    }
    let ratio = seconds / ts;
    if !is_whole(ratio) {
        let (below, above) = (ratio.floor() * ts, ratio.ceil() * ts);
        return Some(format!(
            "must be a whole multiple of sim.ts = {} (got {}; the nearest are {} and {})",
            fmt_float(ts),
            fmt_float(seconds),
            tidy(below),
            tidy(above)
        ));
    }
    let n = ratio.round();
    if n > (t_final / ts).round() {
        return Some(format!(
            "must be at most sim.t_final = {} (got {}: longer than the run)",
            fmt_float(t_final),
            fmt_float(seconds)
        ));
    }
    let robots = s.robots.len().max(2) as f64;
    (n * robots > MAX_DELAY_ENTRIES as f64).then(|| {
        format!(
            "must be at most {} samples with {} robots ((delay / ts) x robots <= {MAX_DELAY_ENTRIES}; got {} samples)",
            MAX_DELAY_ENTRIES / robots as u64,
            robots,
            n
        )
    })
}

/// Why `rate` [Hz] does not divide the sampling rate 1 / ts, if it does not (the message names
/// the nearest rates that do).
fn rate_refusal(rate: f64, ts: f64) -> Option<String> {
    if rate == 0.0 || !(ts > 0.0 && ts.is_finite()) {
        return None;
    }
    let sampling = 1.0 / ts;
    let interval = sampling / rate;
    if interval < 1.0 - WHOLE_SAMPLES_TOLERANCE {
        return Some(format!(
            "must be at most the sampling rate 1 / sim.ts = {} (got {})",
            tidy(sampling),
            fmt_float(rate)
        ));
    }
    (!is_whole(interval)).then(|| {
        let (faster, slower) = (sampling / interval.floor(), sampling / interval.ceil());
        format!(
            "must divide the sampling rate 1 / sim.ts = {} (got {}; the nearest that do are {} and {})",
            tidy(sampling),
            fmt_float(rate),
            tidy(faster),
            tidy(slower)
        )
    })
}

/// N = round(t_final / ts) + 1, halves away from zero (saturating: a ratio beyond `u64` gives
/// `u64::MAX`).
pub fn n_samples(ts: f64, t_final: f64) -> u64 {
    ((t_final / ts).round() as u64).saturating_add(1)
}

/// The sample-count rule of `sim`: round(t_final / ts) + 1 <= [`MAX_RUN_SAMPLES`].
pub(crate) fn too_many_samples(ts: f64, t_final: f64) -> Option<String> {
    let rounded = (t_final / ts).round();
    if rounded.is_finite() && rounded + 1.0 <= MAX_RUN_SAMPLES as f64 {
        return None;
    }
    let samples = if !rounded.is_finite() {
        fmt_float(rounded)
    } else if rounded < u64::MAX as f64 {
        (rounded as u64 as u128 + 1).to_string()
    } else {
        // an even integer from 2^64 on: its exact digits end in an even digit, so + 1 is
        // that digit + 1
        let mut digits = format!("{rounded:.0}").into_bytes();
        if let Some(last) = digits.last_mut() {
            *last += 1;
        }
        String::from_utf8(digits).unwrap_or_default()
    };
    Some(format!("the run would have {samples} samples (round(t_final / ts) + 1), more than {MAX_RUN_SAMPLES}"))
}

/// The distance between the front points (eq. 3) of two poses at t = 0, computed as the
/// simulator computes it (eq. 7), so that a start the rules accept is one the loop can run.
pub(crate) fn front_distance(l: f64, leader: [f64; 3], follower: [f64; 3]) -> f64 {
    let front = |p: [f64; 3]| front_point(Pose::from_array(p), l, Heading::of(p[2]));
    let (a, b) = (front(leader), front(follower));
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

/// The pair's front-point distance at t = 0.
fn initial_distance(s: &Scenario) -> f64 {
    front_distance(s.robot.l, s.leader.pose, s.follower.pose)
}
