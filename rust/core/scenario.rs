//! The scenario: every parameter of one closed-loop run, with the file format's key names
//! (docs/scenario.md). The bindings hand it over as JSON; [`Scenario::validate`] checks every
//! rule again in the core, so no input from anywhere can make the core panic.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The most samples a full record may hold (about 3 GB of arrays).
pub const MAX_RECORD_SAMPLES: u64 = 10_000_000;
/// The most samples a metrics-only run may take.
pub const MAX_RUN_SAMPLES: u64 = 1_000_000_000;
/// The most RK4 substeps per sample.
pub const MAX_SUBSTEPS: u32 = 1000;

/// `[robot]`: geometry shared by both robots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// front-point distance l [m]
    pub l: f64,
    /// [m]
    pub wheel_radius: f64,
    /// distance between the wheels [m]
    pub wheelbase: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        RobotParams { l: 0.11, wheel_radius: 0.03, wheelbase: 0.2 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceKind {
    Circle,
    FigureEight,
}

/// `[reference]`: the leader's desired front-point trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceSpec {
    pub kind: ReferenceKind,
    /// [m]
    pub radius: f64,
    /// [m]
    pub center: [f64; 2],
    /// [rad/s]
    pub omega: f64,
}

impl Default for ReferenceSpec {
    fn default() -> Self {
        ReferenceSpec { kind: ReferenceKind::Circle, radius: 0.5, center: [0.0, 0.0], omega: 0.2 }
    }
}

/// `[formation]`: eta* = (d*, alpha*).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FormationSpec {
    /// [m]
    pub d_star: f64,
    /// [rad]
    pub alpha_star: f64,
}

impl Default for FormationSpec {
    fn default() -> Self {
        FormationSpec { d_star: 0.3, alpha_star: std::f64::consts::FRAC_PI_2 }
    }
}

/// Which control law a robot runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Law {
    /// exactly the paper's law
    Paper,
    /// the paper's law with u scaled into the wheels' limit (one factor: keeps the curvature)
    Limit,
    /// the paper's law with conditional integration of z and nu against the wheels' limit
    AntiWindup,
    /// the follower's law on a governed target that steers around the singular bearing
    /// (for the leader: the paper's law)
    Governor,
    /// the follower's law with the producible part of its input kept in the singularity
    /// band, so that it crosses the singular bearing (for the leader: the paper's law)
    Crossing,
    /// all of the above (docs/robustness.md)
    Robust,
}

impl Law {
    /// Whether the law scales u into the wheels' limit.
    pub fn bounds_input(self) -> bool {
        matches!(self, Law::Limit | Law::Robust)
    }

    /// Whether the law holds its integrators while u is over the wheels' limit.
    pub fn anti_windup(self) -> bool {
        matches!(self, Law::AntiWindup | Law::Robust)
    }

    /// Whether the (follower's) law runs on a governed target.
    pub fn governs(self) -> bool {
        matches!(self, Law::Governor | Law::Robust)
    }

    /// Whether the (follower's) law keeps the producible part of its input in the band.
    pub fn crosses(self) -> bool {
        matches!(self, Law::Crossing | Law::Robust)
    }
}

/// `[leader]`: initial pose, gains, law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LeaderSpec {
    /// x [m], y [m], theta [rad] of the axle midpoint at t = 0
    pub pose: [f64; 3],
    pub beta: [f64; 2],
    pub lambda: [f64; 2],
    pub m: [f64; 2],
    pub law: Law,
    /// the fraction of `plant.free_speed` the law variants may ask of a wheel, in (0, 1]
    pub speed_margin: f64,
}

impl Default for LeaderSpec {
    fn default() -> Self {
        LeaderSpec {
            pose: [0.5, -0.2, std::f64::consts::FRAC_PI_2],
            beta: [4.0, 3.0],
            lambda: [4.0, 3.0],
            m: [0.01, 0.01],
            law: Law::Paper,
            speed_margin: 0.9,
        }
    }
}

/// `[follower]`: initial pose, gains, law, singularity threshold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FollowerSpec {
    pub pose: [f64; 3],
    pub beta: [f64; 2],
    pub lambda: [f64; 2],
    pub m: [f64; 2],
    pub law: Law,
    /// |det B| below which the singularity policy acts
    pub singular_threshold: f64,
    /// the fraction of `plant.free_speed` the law variants may ask of a wheel, in (0, 1]
    pub speed_margin: f64,
}

impl Default for FollowerSpec {
    fn default() -> Self {
        FollowerSpec {
            pose: [0.1, -0.4, std::f64::consts::FRAC_PI_2],
            beta: [2.0, 3.0],
            lambda: [2.0, 3.0],
            m: [0.01, 0.01],
            law: Law::Paper,
            singular_threshold: 0.05,
            speed_margin: 0.9,
        }
    }
}

/// `[sim]`: sampling and duration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSpec {
    /// sampling period Ts [s]
    pub ts: f64,
    /// RK4 steps per sample
    pub substeps: u32,
    /// [s]
    pub t_final: f64,
    /// the seed of every random stream of the run
    pub seed: u64,
}

impl Default for SimSpec {
    fn default() -> Self {
        SimSpec { ts: 0.005, substeps: 1, t_final: 60.0, seed: 0 }
    }
}

/// `[metrics]`: how a run is judged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSpec {
    /// the tail window is the last `tail_fraction` of the samples
    pub tail_fraction: f64,
    /// [m]
    pub band_d: f64,
    /// [rad]
    pub band_alpha: f64,
    /// [m]
    pub band_leader: f64,
}

impl Default for MetricsSpec {
    fn default() -> Self {
        MetricsSpec { tail_fraction: 0.25, band_d: 0.01, band_alpha: 0.05, band_leader: 0.01 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    Kinematic,
    Wheels,
}

/// `[plant]`: the robots below their controllers (the wheel keys matter for `wheels`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    pub kind: PlantKind,
    /// PI proportional gain on the rim-speed error r (w* - w) [V s/m]
    pub kp: f64,
    /// PI integral gain [V/m]
    pub ki: f64,
    /// anti-windup back-calculation time constant [s]
    pub tt: f64,
    /// supply voltage [V]
    pub voltage: f64,
    /// motor revolutions per wheel revolution
    pub gear_ratio: f64,
    /// encoder counts per motor revolution
    pub encoder_cpr: u32,
    /// at the gearbox output [N m]
    pub stall_torque: f64,
    /// [A]
    pub stall_current: f64,
    /// no-load output speed at `voltage` [rad/s]
    pub free_speed: f64,
    /// [A]
    pub free_current: f64,
    /// inertia reflected to one wheel [kg m^2]
    pub wheel_inertia: f64,
}

impl Default for PlantSpec {
    fn default() -> Self {
        PlantSpec {
            kind: PlantKind::Kinematic,
            kp: 6.0,
            ki: 60.0,
            tt: 0.1,
            voltage: 12.0,
            gear_ratio: 19.0,
            encoder_cpr: 64,
            stall_torque: 0.834,
            stall_current: 5.5,
            free_speed: 55.5,
            free_current: 0.2,
            wheel_inertia: 6.75e-4,
        }
    }
}

/// `[measurement]`: what the controllers see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MeasurementSpec {
    /// [m], 0 = exact
    pub position_resolution: f64,
    /// [rad], 0 = exact
    pub heading_resolution: f64,
    /// std [m]
    pub position_noise: f64,
    /// std [rad]
    pub heading_noise: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    None,
    Constant,
    Sine,
    BoundedRandom,
}

/// `[disturbance.leader]` / `[disturbance.follower]`: additive on (v [m/s], omega [rad/s]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    pub kind: DisturbanceKind,
    pub amplitude: [f64; 2],
    /// [rad/s]
    pub frequency: [f64; 2],
    /// [rad]
    pub phase: [f64; 2],
    /// [s]
    pub hold: f64,
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        DisturbanceSpec {
            kind: DisturbanceKind::None,
            amplitude: [0.0; 2],
            frequency: [0.0; 2],
            phase: [0.0; 2],
            hold: 0.1,
        }
    }
}

/// `[disturbance]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpecs {
    pub leader: DisturbanceSpec,
    pub follower: DisturbanceSpec,
}

/// One closed-loop run's every parameter; `Scenario::default()` is the paper scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    pub robot: RobotParams,
    pub reference: ReferenceSpec,
    pub formation: FormationSpec,
    pub leader: LeaderSpec,
    pub follower: FollowerSpec,
    pub sim: SimSpec,
    pub metrics: MetricsSpec,
    pub plant: PlantSpec,
    pub measurement: MeasurementSpec,
    pub disturbance: DisturbanceSpecs,
}

/// Accumulates the first broken rule (checks run in file order).
struct Checker(Result<()>);

impl Checker {
    fn rule(&mut self, ok: bool, key: impl FnOnce() -> String, rule: impl FnOnce() -> String) {
        if self.0.is_ok() && !ok {
            self.0 = Err(Error::invalid(key(), rule()));
        }
    }

    fn finite(&mut self, key: &str, v: f64) {
        self.rule(v.is_finite(), || key.to_owned(), || format!("must be a finite number (got {v})"));
    }

    fn positive(&mut self, key: &str, v: f64) {
        self.finite(key, v);
        self.rule(v > 0.0, || key.to_owned(), || format!("must be > 0 (got {v})"));
    }

    fn non_negative(&mut self, key: &str, v: f64) {
        self.finite(key, v);
        self.rule(v >= 0.0, || key.to_owned(), || format!("must be >= 0 (got {v})"));
    }

    fn each(&mut self, key: &str, vs: &[f64], f: fn(&mut Self, &str, f64)) {
        for (i, &v) in vs.iter().enumerate() {
            f(self, &format!("{key}[{i}]"), v);
        }
    }
}

impl Scenario {
    /// Parses the JSON the bindings send (the TOML file's structure).
    ///
    /// # Errors
    /// [`Error::Parse`] for text that is not such a scenario.
    pub fn from_json(text: &str) -> Result<Scenario> {
        serde_json::from_str(text).map_err(|e| Error::Parse(e.to_string()))
    }

    /// The number of samples N = round(t_final / ts) + 1.
    pub fn n_samples(&self) -> u64 {
        (self.sim.t_final / self.sim.ts).round() as u64 + 1
    }

    /// Checks every rule of docs/scenario.md; the error names the first key that breaks one.
    /// Coincident initial front points are checked by the simulator (they need kinematics).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first key that breaks a rule.
    pub fn validate(&self) -> Result<()> {
        let mut c = Checker(Ok(()));
        c.positive("robot.l", self.robot.l);
        c.positive("robot.wheel_radius", self.robot.wheel_radius);
        c.positive("robot.wheelbase", self.robot.wheelbase);
        c.positive("reference.radius", self.reference.radius);
        c.each("reference.center", &self.reference.center, Checker::finite);
        c.finite("reference.omega", self.reference.omega);
        c.positive("formation.d_star", self.formation.d_star);
        c.finite("formation.alpha_star", self.formation.alpha_star);
        for (name, pose, beta, lambda, m) in [
            ("leader", &self.leader.pose, &self.leader.beta, &self.leader.lambda, &self.leader.m),
            ("follower", &self.follower.pose, &self.follower.beta, &self.follower.lambda, &self.follower.m),
        ] {
            c.each(&format!("{name}.pose"), pose, Checker::finite);
            c.each(&format!("{name}.beta"), beta, Checker::positive);
            c.each(&format!("{name}.lambda"), lambda, Checker::positive);
            c.each(&format!("{name}.m"), m, Checker::non_negative);
        }
        let th = self.follower.singular_threshold;
        c.positive("follower.singular_threshold", th);
        c.rule(th < 1.0, || "follower.singular_threshold".into(), || format!("must be < 1 (got {th})"));
        for (key, v) in
            [("leader.speed_margin", self.leader.speed_margin), ("follower.speed_margin", self.follower.speed_margin)]
        {
            c.positive(key, v);
            c.rule(v <= 1.0, || key.into(), || format!("must be <= 1 (got {v})"));
        }
        self.validate_sim(&mut c);
        self.validate_metrics(&mut c);
        self.validate_plant(&mut c);
        let m = &self.measurement;
        c.non_negative("measurement.position_resolution", m.position_resolution);
        c.non_negative("measurement.heading_resolution", m.heading_resolution);
        c.non_negative("measurement.position_noise", m.position_noise);
        c.non_negative("measurement.heading_noise", m.heading_noise);
        for (name, d) in
            [("disturbance.leader", &self.disturbance.leader), ("disturbance.follower", &self.disturbance.follower)]
        {
            c.each(&format!("{name}.amplitude"), &d.amplitude, Checker::non_negative);
            c.each(&format!("{name}.frequency"), &d.frequency, Checker::non_negative);
            c.each(&format!("{name}.phase"), &d.phase, Checker::finite);
            c.positive(&format!("{name}.hold"), d.hold);
        }
        c.0
    }

    fn validate_sim(&self, c: &mut Checker) {
        c.positive("sim.ts", self.sim.ts);
        c.positive("sim.t_final", self.sim.t_final);
        let s = self.sim.substeps;
        c.rule(
            (1..=MAX_SUBSTEPS).contains(&s),
            || "sim.substeps".into(),
            || format!("must be an integer in 1..={MAX_SUBSTEPS} (got {s})"),
        );
        if c.0.is_ok() {
            let ratio = self.sim.t_final / self.sim.ts;
            c.rule(
                ratio.is_finite() && ratio.round() + 1.0 <= MAX_RUN_SAMPLES as f64,
                || "sim.t_final".into(),
                || {
                    format!(
                        "round(t_final / ts) + 1 samples must be at most {MAX_RUN_SAMPLES} (got {:.3e})",
                        ratio.round() + 1.0
                    )
                },
            );
        }
    }

    fn validate_metrics(&self, c: &mut Checker) {
        let f = self.metrics.tail_fraction;
        c.positive("metrics.tail_fraction", f);
        c.rule(f <= 1.0, || "metrics.tail_fraction".into(), || format!("must be <= 1 (got {f})"));
        c.positive("metrics.band_d", self.metrics.band_d);
        c.positive("metrics.band_alpha", self.metrics.band_alpha);
        c.positive("metrics.band_leader", self.metrics.band_leader);
    }

    fn validate_plant(&self, c: &mut Checker) {
        let p = &self.plant;
        for (key, v) in [
            ("plant.kp", p.kp),
            ("plant.ki", p.ki),
            ("plant.tt", p.tt),
            ("plant.voltage", p.voltage),
            ("plant.gear_ratio", p.gear_ratio),
            ("plant.stall_torque", p.stall_torque),
            ("plant.stall_current", p.stall_current),
            ("plant.free_speed", p.free_speed),
            ("plant.free_current", p.free_current),
            ("plant.wheel_inertia", p.wheel_inertia),
        ] {
            c.positive(key, v);
        }
        c.rule(
            p.encoder_cpr >= 1,
            || "plant.encoder_cpr".into(),
            || format!("must be an integer >= 1 (got {})", p.encoder_cpr),
        );
        c.rule(
            p.voltage / p.stall_current * p.free_current < p.voltage,
            || "plant.free_current".into(),
            || {
                "must leave a positive back-EMF constant (voltage - R * free_current > 0, R = voltage / stall_current)"
                    .into()
            },
        );
        c.rule(
            p.stall_current > p.free_current,
            || "plant.stall_current".into(),
            || format!("must be > plant.free_current (got {} <= {})", p.stall_current, p.free_current),
        );
    }

    /// Sets one numeric value by its dotted key (`"follower.lambda[0]"`, `"sim.t_final"`),
    /// as sweeps do; integer keys take integral values. Validation is the caller's next step.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a key that names no numeric field, a bad component
    /// index, or a value an integer key cannot take.
    pub fn set(&mut self, key: &str, value: f64) -> Result<()> {
        let (path, index) = split_index(key)?;
        match self.numeric_field(path) {
            Some(Field::Scalar(f)) if index.is_none() => *f = value,
            Some(Field::Vector(v)) => match index {
                Some(i) if i < v.len() => v[i] = value,
                Some(_) => {
                    return Err(Error::invalid(key, format!("component index out of range (length {})", v.len())));
                }
                None => {
                    return Err(Error::invalid(key, "is a vector: pick a component with [i]"));
                }
            },
            Some(Field::Count(f)) if index.is_none() => {
                if !(value.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&value)) {
                    return Err(Error::invalid(key, format!("must be a non-negative integer (got {value})")));
                }
                *f = value as u32;
            }
            Some(Field::Seed(f)) if index.is_none() => {
                // f64 holds integers exactly only up to 2^53: larger seeds cannot come this way.
                if !(value.fract() == 0.0 && (0.0..=9_007_199_254_740_992.0).contains(&value)) {
                    return Err(Error::invalid(key, format!("must be an integer in 0..=2^53 (got {value})")));
                }
                *f = value as u64;
            }
            Some(_) => {
                return Err(Error::invalid(key, "is a scalar: it takes no component index"));
            }
            None => return Err(Error::invalid(key, "names no numeric scenario field")),
        }
        Ok(())
    }

    fn numeric_field(&mut self, path: &str) -> Option<Field<'_>> {
        use Field::{Scalar as S, Vector as V};
        let (section, name) = path.split_once('.')?;
        Some(match (section, name) {
            ("robot", "l") => S(&mut self.robot.l),
            ("robot", "wheel_radius") => S(&mut self.robot.wheel_radius),
            ("robot", "wheelbase") => S(&mut self.robot.wheelbase),
            ("reference", "radius") => S(&mut self.reference.radius),
            ("reference", "center") => V(&mut self.reference.center),
            ("reference", "omega") => S(&mut self.reference.omega),
            ("formation", "d_star") => S(&mut self.formation.d_star),
            ("formation", "alpha_star") => S(&mut self.formation.alpha_star),
            ("leader", "pose") => V(&mut self.leader.pose),
            ("leader", "beta") => V(&mut self.leader.beta),
            ("leader", "lambda") => V(&mut self.leader.lambda),
            ("leader", "m") => V(&mut self.leader.m),
            ("follower", "pose") => V(&mut self.follower.pose),
            ("follower", "beta") => V(&mut self.follower.beta),
            ("follower", "lambda") => V(&mut self.follower.lambda),
            ("follower", "m") => V(&mut self.follower.m),
            ("follower", "singular_threshold") => S(&mut self.follower.singular_threshold),
            ("leader", "speed_margin") => S(&mut self.leader.speed_margin),
            ("follower", "speed_margin") => S(&mut self.follower.speed_margin),
            ("sim", "ts") => S(&mut self.sim.ts),
            ("sim", "t_final") => S(&mut self.sim.t_final),
            ("sim", "substeps") => Field::Count(&mut self.sim.substeps),
            ("sim", "seed") => Field::Seed(&mut self.sim.seed),
            ("metrics", "tail_fraction") => S(&mut self.metrics.tail_fraction),
            ("metrics", "band_d") => S(&mut self.metrics.band_d),
            ("metrics", "band_alpha") => S(&mut self.metrics.band_alpha),
            ("metrics", "band_leader") => S(&mut self.metrics.band_leader),
            ("plant", "kp") => S(&mut self.plant.kp),
            ("plant", "ki") => S(&mut self.plant.ki),
            ("plant", "tt") => S(&mut self.plant.tt),
            ("plant", "voltage") => S(&mut self.plant.voltage),
            ("plant", "gear_ratio") => S(&mut self.plant.gear_ratio),
            ("plant", "encoder_cpr") => Field::Count(&mut self.plant.encoder_cpr),
            ("plant", "stall_torque") => S(&mut self.plant.stall_torque),
            ("plant", "stall_current") => S(&mut self.plant.stall_current),
            ("plant", "free_speed") => S(&mut self.plant.free_speed),
            ("plant", "free_current") => S(&mut self.plant.free_current),
            ("plant", "wheel_inertia") => S(&mut self.plant.wheel_inertia),
            ("measurement", "position_resolution") => S(&mut self.measurement.position_resolution),
            ("measurement", "heading_resolution") => S(&mut self.measurement.heading_resolution),
            ("measurement", "position_noise") => S(&mut self.measurement.position_noise),
            ("measurement", "heading_noise") => S(&mut self.measurement.heading_noise),
            ("disturbance", rest) => {
                let (robot, name) = rest.split_once('.')?;
                let d = match robot {
                    "leader" => &mut self.disturbance.leader,
                    "follower" => &mut self.disturbance.follower,
                    _ => return None,
                };
                match name {
                    "amplitude" => V(&mut d.amplitude),
                    "frequency" => V(&mut d.frequency),
                    "phase" => V(&mut d.phase),
                    "hold" => S(&mut d.hold),
                    _ => return None,
                }
            }
            _ => return None,
        })
    }
}

enum Field<'a> {
    Scalar(&'a mut f64),
    Vector(&'a mut [f64]),
    Count(&'a mut u32),
    Seed(&'a mut u64),
}

/// `"follower.pose[2]"` -> (`"follower.pose"`, Some(2)).
fn split_index(key: &str) -> Result<(&str, Option<usize>)> {
    match key.strip_suffix(']').and_then(|k| k.rsplit_once('[')) {
        Some((path, idx)) => {
            let i = idx
                .parse::<usize>()
                .map_err(|_| Error::invalid(key, "the component index must be a non-negative integer"))?;
            Ok((path, Some(i)))
        }
        None => Ok((key, None)),
    }
}
