//! The rules across keys of the scenario, in the order they are checked (each right after
//! its section's keys; those of the whole scenario last).

use crate::model::kinematics::{Heading, Pose, front_point};
use crate::model::relative_state::COINCIDENT_DISTANCE;
use crate::scenario::limits::MAX_RUN_SAMPLES;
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
];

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
