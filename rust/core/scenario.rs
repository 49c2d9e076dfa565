//! The scenario: every parameter of one closed-loop run, with the file format's key names.
//!
//! This file is the schema's one statement of the facts: each section below declares every
//! key once (type, default, rule, unit, meaning) through `section!` (`crate::schema`);
//! [`SECTIONS`] places the sections in the file and [`RULES`] adds the rules across keys.
//! The Python package, its dataclasses and `docs/scenario.md` all follow from these (the
//! bindings export them, and tests fail on any difference). [`Scenario::validate`] checks
//! every rule in the core, so no input from anywhere can make the core panic.

use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::{Error, Result};
use crate::formation::{self, Overrides, RobotSpec};
use crate::schema::{
    self, AnySection, COINCIDENT_DISTANCE, CrossRule, Facts, LeafMut, Level, Rule, SectionAt, Value, choice, fmt_float,
    section,
};

/// The most samples a full record may hold (about 3 GB of arrays).
pub const MAX_RECORD_SAMPLES: u64 = 10_000_000;
/// The most samples a metrics-only run may take.
pub const MAX_RUN_SAMPLES: u64 = 1_000_000_000;
/// The most RK4 substeps per sample.
pub const MAX_SUBSTEPS: u32 = 1000;

const PAPER_HEADING: f64 = std::f64::consts::FRAC_PI_2;

use Rule::{Finite, Fraction, NonNegative, OpenUnit, Positive};

section! {
    /// `[robot]`: geometry shared by every robot.
    pub struct RobotParams {
        l: f64 = 0.11, Positive, "m", "distance from the axle midpoint to the controlled front point";
        wheel_radius: f64 = 0.03, Positive, "m", "wheel radius";
        wheelbase: f64 = 0.2, Positive, "m", "distance between the wheels (not given by the paper: an assumption)";
        body_radius: f64 = 0.1, Positive, "m", "radius of a robot's body around its axle midpoint: two robots closer than twice it collide";
    }
}

choice! {
    /// The shape of the leader's reference.
    pub enum ReferenceKind {
        /// chi*(t) = center + radius (cos(omega t), sin(omega t))
        Circle = "circle",
        /// chi*(t) = center + radius (sin(omega t), sin(omega t) cos(omega t)) (Gerono)
        FigureEight = "figure-eight",
    }
}

section! {
    /// `[reference]`: the leader's desired front-point trajectory.
    pub struct ReferenceSpec {
        kind: ReferenceKind = ReferenceKind::Circle, Rule::Choice, "", "the path: a circle or a figure-eight (lemniscate of Gerono)";
        radius: f64 = 0.5, Positive, "m", "size of the path";
        center: [f64; 2] = [0.0, 0.0], Finite, "m", "centre of the path";
        omega: f64 = 0.2, Finite, "rad/s", "angular rate of the path's parameter (not given by the paper: an assumption)";
    }
}

section! {
    /// `[formation]`: eta* = (d*, alpha*).
    pub struct FormationSpec {
        d_star: f64 = 0.3, Positive, "m", "desired distance between the front points";
        alpha_star: f64 = PAPER_HEADING, Finite, "rad", "desired heading angle (wrapped to (-pi, pi] by the controller)";
    }
}

choice! {
    /// Which control law a robot runs.
    pub enum Law {
        /// exactly the paper's law
        Paper = "paper",
        /// the paper's law with u scaled into the wheels' limit (one factor: keeps the curvature)
        Limit = "limit",
        /// the paper's law with conditional integration of z and nu against the wheels' limit
        AntiWindup = "anti-windup",
        /// the follower's law on a governed target that steers around the singular bearing
        /// (for the leader: the paper's law)
        Governor = "governor",
        /// the follower's law with the producible part of its input kept in the singularity
        /// band, so that it crosses the singular bearing (for the leader: the paper's law)
        Crossing = "crossing",
        /// all of the above (docs/robustness.md)
        Robust = "robust",
    }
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

choice! {
    /// Whether a robot's command goes through the safety filter (docs/safety.md).
    pub enum SafetyMode {
        /// on with `law = "robust"`, off with every other law
        Auto = "auto",
        On = "on",
        Off = "off",
    }
}

impl SafetyMode {
    /// Whether a robot on `law` filters its command.
    pub fn filters(self, law: Law) -> bool {
        match self {
            SafetyMode::Auto => law == Law::Robust,
            SafetyMode::On => true,
            SafetyMode::Off => false,
        }
    }
}

choice! {
    /// A robot's controller family (docs/comparison.md): w is the virtual input its
    /// decoupling matrix maps to u, s its error (e_L, resp. e), per channel.
    pub enum ControllerKind {
        /// the paper's: w = Lambda (e + beta z) + nu, z+ = z + Ts e, nu+ = nu + Ts M sign(sigma)
        Paper = "paper",
        /// w = k1 |s|^(1/2) sign(s) + v, v+ = v + Ts k2 sign(s)
        SuperTwisting = "super-twisting",
        /// w = k s + k_sw sat(s / boundary_layer)
        FirstOrderSmc = "first-order-smc",
        /// w = k s
        Proportional = "proportional",
    }
}

section! {
    /// `[leader]`: initial pose, gains, law.
    pub struct LeaderSpec {
        pose: [f64; 3] = [0.5, -0.2, PAPER_HEADING], Rule::Pose, "m, m, rad", "x, y, theta of the axle midpoint at t = 0";
        beta: [f64; 2] = [4.0, 3.0], Positive, "1/s", "integral gains";
        lambda: [f64; 2] = [4.0, 3.0], Positive, "1/s", "proportional gains";
        m: [f64; 2] = [0.01, 0.01], NonNegative, "m/s^2, rad/s^2", "sliding-mode (nu) gains";
        law: Law = Law::Paper, Rule::Choice, "", "control law (docs/robustness.md)";
        speed_margin: f64 = 0.9, Fraction, "", "fraction of plant.free_speed the law variants may ask of a wheel";
        controller: ControllerKind = ControllerKind::Paper, Rule::Choice, "", "controller family (docs/comparison.md)";
        k1: [f64; 2] = [1.0, 1.0], Positive, "m^(1/2)/s", "super-twisting: the gain of |s|^(1/2) sign(s)";
        k2: [f64; 2] = [1.0, 1.0], Positive, "m/s^2", "super-twisting: the gain of the integrated sign(s)";
        k: [f64; 2] = [1.0, 1.0], Positive, "1/s", "first-order-smc and proportional: the linear gain";
        k_sw: [f64; 2] = [0.1, 0.1], NonNegative, "m/s", "first-order-smc: the switching gain";
        boundary_layer: [f64; 2] = [0.01, 0.01], Positive, "m", "first-order-smc: the width of the boundary layer";
        feedforward: bool = false, Rule::Boolean, "", "add A_l^-1 chi*'(t_k), the reference velocity, to u";
        safety: SafetyMode = SafetyMode::Auto, Rule::Choice, "", "the safety filter on the command (docs/safety.md): \"on\", \"off\", or \"auto\" (on with law = \"robust\")";
    }
}

section! {
    /// `[follower]`: initial pose, gains, law, singularity threshold.
    pub struct FollowerSpec {
        pose: [f64; 3] = [0.1, -0.4, PAPER_HEADING], Rule::Pose, "m, m, rad", "x, y, theta of the axle midpoint at t = 0";
        beta: [f64; 2] = [2.0, 3.0], Positive, "1/s", "integral gains";
        lambda: [f64; 2] = [2.0, 3.0], Positive, "1/s", "proportional gains";
        m: [f64; 2] = [0.01, 0.01], NonNegative, "m/s^2, rad/s^2", "sliding-mode (nu) gains";
        law: Law = Law::Paper, Rule::Choice, "", "control law (docs/robustness.md)";
        singular_threshold: f64 = 0.05, OpenUnit, "", "|det B| below which the singularity policy acts";
        speed_margin: f64 = 0.9, Fraction, "", "fraction of plant.free_speed the law variants may ask of a wheel";
        controller: ControllerKind = ControllerKind::Paper, Rule::Choice, "", "controller family (docs/comparison.md)";
        k1: [f64; 2] = [1.0, 1.0], Positive, "m^(1/2)/s, rad^(1/2)/s", "super-twisting: the gain of |s|^(1/2) sign(s)";
        k2: [f64; 2] = [1.0, 1.0], Positive, "m/s^2, rad/s^2", "super-twisting: the gain of the integrated sign(s)";
        k: [f64; 2] = [1.0, 1.0], Positive, "1/s", "first-order-smc and proportional: the linear gain";
        k_sw: [f64; 2] = [0.1, 0.1], NonNegative, "m/s, rad/s", "first-order-smc: the switching gain";
        boundary_layer: [f64; 2] = [0.01, 0.01], Positive, "m, rad", "first-order-smc: the width of the boundary layer";
        feedforward: bool = false, Rule::Boolean, "", "add A(phi, d) u_L, the leader's input of the same sample (communicated), to w";
        safety: SafetyMode = SafetyMode::Auto, Rule::Choice, "", "the safety filter on the command (docs/safety.md): \"on\", \"off\", or \"auto\" (on with law = \"robust\")";
    }
}

section! {
    /// `[sim]`: sampling, duration, randomness.
    pub struct SimSpec {
        ts: f64 = 0.005, Positive, "s", "controller sampling period";
        substeps: u32 = 1, Rule::Integer { min: 1, max: MAX_SUBSTEPS as u64 }, "", "RK4 steps of the plant per sample";
        t_final: f64 = 60.0, Positive, "s", "duration; the samples are k = 0 .. round(t_final / ts)";
        seed: u64 = 0, Rule::Integer { min: 0, max: u64::MAX }, "", "the seed of every random stream of the run";
    }
}

section! {
    /// `[metrics]`: how a run is judged.
    pub struct MetricsSpec {
        tail_fraction: f64 = 0.25, Fraction, "", "the tail window is the last tail_fraction of the samples";
        band_d: f64 = 0.01, Positive, "m", "band on |d - d*|";
        band_alpha: f64 = 0.05, Positive, "rad", "band on |alpha - alpha*|";
        band_leader: f64 = 0.01, Positive, "m", "band on |chi_L - chi*|";
        spectrum: bool = false, Rule::Boolean, "", "compute chatter_hf_* (an FFT of the tail's inputs; NaN when false)";
    }
}

choice! {
    /// The robots' plant.
    pub enum PlantKind {
        /// ideal unicycles
        Kinematic = "kinematic",
        /// PI wheel loops, DC motors, encoders
        Wheels = "wheels",
    }
}

section! {
    /// `[plant]`: the robots below their controllers (the wheel keys matter for `wheels`).
    pub struct PlantSpec {
        kind: PlantKind = PlantKind::Kinematic, Rule::Choice, "", "ideal unicycles, or wheels driven by PI loops, DC motors and encoders";
        kp: f64 = 6.0, Positive, "V s/m", "PI proportional gain on the rim-speed error r (w* - w) (paper)";
        ki: f64 = 60.0, Positive, "V/m", "PI integral gain (paper; units: see docs/experiment.md)";
        tt: f64 = 0.1, Positive, "s", "anti-windup back-calculation time constant (paper)";
        voltage: f64 = 12.0, Positive, "V", "supply voltage; the PI output is saturated to +-voltage";
        gear_ratio: f64 = 19.0, Positive, "", "motor revolutions per wheel revolution (paper: 1:19)";
        encoder_cpr: u32 = 64, Rule::Integer { min: 1, max: u32::MAX as u64 }, "", "encoder counts per motor revolution (paper)";
        stall_torque: f64 = 0.834, Positive, "N m", "stall torque at the gearbox output (Pololu #4751: 8.5 kg cm)";
        stall_current: f64 = 5.5, Positive, "A", "stall current (Pololu #4751)";
        free_speed: f64 = 55.5, Positive, "rad/s", "no-load speed at the output at plant.voltage (Pololu #4751: 530 RPM)";
        free_current: f64 = 0.2, Positive, "A", "no-load current (Pololu #4751)";
        wheel_inertia: f64 = 6.75e-4, Positive, "kg m^2", "inertia reflected to one wheel (assumption: 1.5 kg robot, m r^2 / 2)";
    }
}

section! {
    /// `[measurement]`: what the controllers see.
    pub struct MeasurementSpec {
        position_resolution: f64 = 0.0, NonNegative, "m", "motion-capture quantisation step of x and y, 0 = none (experiment: 0.0005)";
        heading_resolution: f64 = 0.0, NonNegative, "rad", "quantisation step of theta, 0 = none";
        position_noise: f64 = 0.0, NonNegative, "m", "standard deviation of Gaussian noise on x and y";
        heading_noise: f64 = 0.0, NonNegative, "rad", "standard deviation of Gaussian noise on theta";
    }
}

section! {
    /// `[safety]`: the safety filter of the robots that have it on (docs/safety.md).
    pub struct SafetySpec {
        margin: f64 = 0.05, NonNegative, "m", "the filter keeps axle midpoints 2 robot.body_radius + margin apart";
        gamma: f64 = 20.0, Positive, "1/s", "decay rate of the barrier: h' >= -gamma h, h = |p_i - p_j|^2 - (2 body_radius + margin)^2";
        turn: f64 = 30.0, NonNegative, "1/m", "deadlock resolution: a robot the filter slows turns away from the neighbour at turn x the speed taken away, 0 = none";
    }
}

choice! {
    /// The shape of a disturbance.
    pub enum DisturbanceKind {
        None = "none",
        Constant = "constant",
        Sine = "sine",
        BoundedRandom = "bounded-random",
    }
}

section! {
    /// `[disturbance.leader]` / `[disturbance.follower]`: additive on (v [m/s], omega [rad/s]).
    pub struct DisturbanceSpec {
        kind: DisturbanceKind = DisturbanceKind::None, Rule::Choice, "", "w = 0, amplitude, amplitude sin(frequency t + phase), or uniform in +-amplitude a hold";
        amplitude: [f64; 2] = [0.0, 0.0], NonNegative, "m/s, rad/s", "amplitude on v and on omega";
        frequency: [f64; 2] = [0.0, 0.0], NonNegative, "rad/s", "angular frequency (sine)";
        phase: [f64; 2] = [0.0, 0.0], Finite, "rad", "phase (sine)";
        hold: f64 = 0.1, Positive, "s", "time each random value is held (bounded-random)";
    }
}

/// `[disturbance]`: the root's and the followers' (`leader`, `follower`), and those of
/// robots of `[[robots]]` that give their own (`[disturbance.NAME]`, over their role's).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DisturbanceSpecs {
    pub leader: DisturbanceSpec,
    pub follower: DisturbanceSpec,
    pub robots: Vec<(String, Overrides<DisturbanceSpec>)>,
}

impl Serialize for DisturbanceSpecs {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(2 + self.robots.len()))?;
        map.serialize_entry("leader", &self.leader)?;
        map.serialize_entry("follower", &self.follower)?;
        for (name, o) in &self.robots {
            map.serialize_entry(name, o)?;
        }
        map.end()
    }
}

/// One closed-loop run's every parameter; `Scenario::default()` is the paper scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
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
    pub safety: SafetySpec,
    pub disturbance: DisturbanceSpecs,
    /// `[[robots]]`: a formation of any size (docs/formations.md); empty for the pair of
    /// `[leader]` and `[follower]`
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub robots: Vec<RobotSpec>,
}

/// Every section under its dotted path, in file order.
pub static SECTIONS: &[&dyn AnySection] = &[
    &SectionAt::<RobotParams> {
        path: "robot",
        doc: "geometry shared by both robots",
        get: |s| &s.robot,
        get_mut: |s| &mut s.robot,
    },
    &SectionAt::<ReferenceSpec> {
        path: "reference",
        doc: "the leader's desired front-point trajectory chi*(t)",
        get: |s| &s.reference,
        get_mut: |s| &mut s.reference,
    },
    &SectionAt::<FormationSpec> {
        path: "formation",
        doc: "the desired relative position eta* = (d*, alpha*) of the follower's front point",
        get: |s| &s.formation,
        get_mut: |s| &mut s.formation,
    },
    &SectionAt::<LeaderSpec> {
        path: "leader",
        doc: "the leader's initial pose and controller",
        get: |s| &s.leader,
        get_mut: |s| &mut s.leader,
    },
    &SectionAt::<FollowerSpec> {
        path: "follower",
        doc: "the follower's initial pose and formation controller",
        get: |s| &s.follower,
        get_mut: |s| &mut s.follower,
    },
    &SectionAt::<SimSpec> {
        path: "sim",
        doc: "time discretisation and randomness of a run",
        get: |s| &s.sim,
        get_mut: |s| &mut s.sim,
    },
    &SectionAt::<MetricsSpec> {
        path: "metrics",
        doc: "how metrics() judges a run (docs/metrics.md)",
        get: |s| &s.metrics,
        get_mut: |s| &mut s.metrics,
    },
    &SectionAt::<PlantSpec> {
        path: "plant",
        doc: "the robots below their controllers; the wheel keys matter for kind = \"wheels\"",
        get: |s| &s.plant,
        get_mut: |s| &mut s.plant,
    },
    &SectionAt::<MeasurementSpec> {
        path: "measurement",
        doc: "what the controllers see of the poses; all zero = exact poses",
        get: |s| &s.measurement,
        get_mut: |s| &mut s.measurement,
    },
    &SectionAt::<SafetySpec> {
        path: "safety",
        doc: "the safety filter of every robot that has it on: distance and decay rate",
        get: |s| &s.safety,
        get_mut: |s| &mut s.safety,
    },
    &SectionAt::<DisturbanceSpec> {
        path: "disturbance.leader",
        doc: "additive on the leader's (v [m/s], omega [rad/s])",
        get: |s| &s.disturbance.leader,
        get_mut: |s| &mut s.disturbance.leader,
    },
    &SectionAt::<DisturbanceSpec> {
        path: "disturbance.follower",
        doc: "additive on the follower's (v [m/s], omega [rad/s])",
        get: |s| &s.disturbance.follower,
        get_mut: |s| &mut s.disturbance.follower,
    },
];

/// Every rule across keys, in the order they are checked (each after its scope's keys).
pub static RULES: &[CrossRule] = &[
    CrossRule {
        scope: "sim",
        keys: &["sim.t_final", "sim.ts"],
        doc: "round(t_final / ts) + 1 <= MAX_RUN_SAMPLES",
        broken: |s| schema::too_many_samples(s.sim.ts, s.sim.t_final),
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
            (s.is_pair() && !schema::initial_distance(s).is_finite())
                .then(|| "the front points (x + l cos theta, y + l sin theta) overflow".into())
        },
    },
    CrossRule {
        scope: "",
        keys: &["leader.pose", "follower.pose"],
        doc: "the front points at t = 0 are at least COINCIDENT_DISTANCE [m] apart (with [[robots]]: those of every robot and its leader, robots.NAME.pose)",
        broken: |s| {
            let d = schema::initial_distance(s);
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

/// A float given for an integer key, as a message shows it (`-1`, not `-1.0`, where integral).
fn as_number(value: f64) -> Value {
    if value.is_finite() && value.fract() == 0.0 && value.abs() < 1.7e38 {
        Value::Int(value as i128)
    } else {
        Value::Float(value)
    }
}

/// The largest seed a float holds exactly with every smaller one: 2^53.
const MAX_FLOAT_SEED: f64 = 9_007_199_254_740_992.0;

impl Scenario {
    /// Parses the JSON the bindings send (the TOML file's structure): sections, keys, types
    /// and lengths, through the schema; missing keys take their defaults. The rules are
    /// [`Scenario::validate`]'s.
    ///
    /// # Errors
    /// [`Error::Parse`] with the schema's one line (`robot: unknown key "foo"`,
    /// `sim.ts: must be a finite number (got "fast")`), or invalid JSON.
    pub fn from_json(text: &str) -> Result<Scenario> {
        schema::parse_json(text, Level::Types).map_err(|r| Error::Parse(r.to_string()))
    }

    /// The number of samples N = round(t_final / ts) + 1.
    pub fn n_samples(&self) -> u64 {
        schema::n_samples(self.sim.ts, self.sim.t_final)
    }

    /// Checks every key's rule and every rule across the keys of a section (docs/scenario.md).
    /// The rules on the initial front points are [`Scenario::validate_start`]'s.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first key (in file order) that breaks a rule.
    pub fn validate(&self) -> Result<()> {
        schema::check(self, Level::Values).map_err(Error::from)
    }

    /// Checks the rules on the whole scenario (the front points at t = 0 are finite and at
    /// least [`COINCIDENT_DISTANCE`] apart); for a scenario that passes [`Scenario::validate`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the poses (`leader.pose, follower.pose: ...`).
    pub fn validate_start(&self) -> Result<()> {
        schema::check_start(self).map_err(Error::from)
    }

    /// Sets one numeric value by its dotted key (`"follower.lambda[0]"`, `"sim.t_final"`), as
    /// sweeps do; integer keys take integral values (the seed at most 2^53, a float's exact
    /// range). Validation is the caller's next step.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `key`: it names no number of the scenario, names a
    /// vector without a component or a scalar with one, or is an integer key given a
    /// fraction or a value beyond its type. The scenario is then unchanged.
    pub fn set(&mut self, key: &str, value: f64) -> Result<()> {
        if let Some(rest) = key.strip_prefix("robots.") {
            return self.set_robot_key(key, rest, value);
        }
        if let Some(rest) = key.strip_prefix("disturbance.")
            && let Some((name, _)) = rest.split_once('.')
            && !matches!(name, "leader" | "follower")
        {
            return self.set_robot_disturbance(key, name, value);
        }
        let (k, index) = schema::lookup(key).map_err(|rule| Error::invalid(key, rule))?;
        set_number(k.get_mut(self), &k.facts, key, index, value)
    }

    /// [`Scenario::set`] of `robots.NAME.KEY[i]` (`rest` is `NAME.KEY[i]`).
    fn set_robot_key(&mut self, key: &str, rest: &str, value: f64) -> Result<()> {
        let (name, field) = rest.split_once('.').unwrap_or((rest, ""));
        let (field, index) = schema::split_index(field).map_err(|rule| Error::invalid(key, rule))?;
        let robot = self
            .robots
            .iter_mut()
            .find(|r| r.name == name)
            .ok_or_else(|| Error::invalid(key, format!("names no robot ({})", schema::json_string(name))))?;
        let root = robot.leader.is_none();
        let target = match field {
            "d_star" => Some(&mut robot.d_star),
            "alpha_star" => Some(&mut robot.alpha_star),
            _ => None,
        };
        if let Some(target) = target {
            if root {
                return Err(Error::invalid(key, "the root (no leader) has no formation target"));
            }
            let facts = formation::own_facts(field).ok_or_else(|| Error::invalid(key, "names no robot key"))?;
            let index = schema::component(field, index, facts.kind).map_err(|rule| Error::invalid(key, rule))?;
            let mut x = target.unwrap_or(f64::NAN);
            set_number(Some(LeafMut::Float(&mut x)), facts, key, index, value)?;
            *target = Some(x);
            return Ok(());
        }
        let (facts, slot) = match field {
            "pose" => (formation::own_facts("pose"), Some(LeafMut::Vector(&mut robot.pose))),
            _ => {
                let facts = robot.controller.facts(field);
                (facts, facts.and_then(|_| robot.controller.slot(field)))
            }
        };
        let facts = facts.ok_or_else(|| Error::invalid(key, "names no key of this robot"))?;
        let index = schema::component(field, index, facts.kind).map_err(|rule| Error::invalid(key, rule))?;
        set_number(slot, facts, key, index, value)
    }

    /// [`Scenario::set`] of `disturbance.NAME.KEY[i]` for robot NAME of `[[robots]]`.
    fn set_robot_disturbance(&mut self, key: &str, name: &str, value: f64) -> Result<()> {
        if !self.robots.iter().any(|r| r.name == name) {
            return Err(Error::invalid(key, "names no scenario field"));
        }
        let field = &key["disturbance.".len() + name.len() + 1..];
        let (field, index) = schema::split_index(field).map_err(|rule| Error::invalid(key, rule))?;
        let facts =
            Overrides::<DisturbanceSpec>::facts(field).ok_or_else(|| Error::invalid(key, "names no scenario field"))?;
        let index = schema::component(field, index, facts.kind).map_err(|rule| Error::invalid(key, rule))?;
        let at = match self.disturbance.robots.iter().position(|(n, _)| n == name) {
            Some(at) => at,
            None => {
                self.disturbance.robots.push((name.to_owned(), Overrides::default()));
                self.disturbance.robots.len() - 1
            }
        };
        set_number(self.disturbance.robots[at].1.slot(field), facts, key, index, value)
    }
}

/// Writes `value` into a key's slot (component `index` of a vector), as [`Scenario::set`]
/// does: integer keys take integral values in their type's range (the seed at most 2^53).
fn set_number(slot: Option<LeafMut<'_>>, facts: &Facts, key: &str, index: Option<usize>, value: f64) -> Result<()> {
    let must_be =
        |text: String| Error::invalid(key, format!("must be {text} (got {})", schema::show(&as_number(value))));
    let integral = |max: f64| (value.fract() == 0.0 && (0.0..=max).contains(&value)).then_some(value);
    match (slot, index) {
        (Some(LeafMut::Float(x)), None) => *x = value,
        (Some(LeafMut::Vector(xs)), Some(i)) => {
            let n = xs.len();
            *xs.get_mut(i)
                .ok_or_else(|| Error::invalid(key, format!("component index out of range (length {n})")))? = value;
        }
        (Some(LeafMut::Vector(_)), None) => {
            return Err(Error::invalid(key, "is a vector: pick a component with [i]"));
        }
        (Some(LeafMut::U32(n)), None) => {
            *n = integral(f64::from(u32::MAX)).ok_or_else(|| must_be(facts.rule.text(facts.kind)))? as u32;
        }
        (Some(LeafMut::U64(n)), None) => {
            *n = integral(MAX_FLOAT_SEED)
                .ok_or_else(|| must_be("an integer >= 0 and <= 2**53 when set from a float".into()))?
                as u64;
        }
        (Some(LeafMut::Bool(_)), None) => {
            return Err(Error::invalid(key, "takes true or false, not a number"));
        }
        (Some(LeafMut::Choice(_)), None) => {
            return Err(Error::invalid(
                key,
                format!("takes one of {}, not a number", facts.rule.doc(facts.kind).replace(" | ", ", ")),
            ));
        }
        _ => return Err(Error::invalid(key, "names no numeric scenario field")),
    }
    Ok(())
}

/// serde reads a scenario through the schema too (as [`Scenario::from_json`] does).
impl<'de> Deserialize<'de> for Scenario {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let value = Value::deserialize(deserializer)?;
        schema::parse(&value, Level::Types).map_err(serde::de::Error::custom)
    }
}
