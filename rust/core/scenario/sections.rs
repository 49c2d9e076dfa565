//! The facts of the scenario file, stated once: each section struct declares every key
//! (type, default, rule, unit, meaning) through `section!`; [`SECTIONS`] places the sections
//! under their dotted paths; [`Scenario`] holds them with `[[robots]]`. The rules across keys
//! are `crate::scenario::rules`. The Python package's section classes and `docs/scenario.md`
//! are generated from these (the bindings export them as `lfsmc._lfsmc.SCHEMA`).

use crate::scenario::limits::MAX_SUBSTEPS;
use crate::scenario::schema::{
    AnySection, Facts, LeafMut, LeafRef, Overrides, Rule, Section, SectionAt, choice, section,
};

use std::f64::consts::TAU;

const PAPER_HEADING: f64 = std::f64::consts::FRAC_PI_2;

use Rule::{Finite, Fraction, NonNegative, OpenUnit, Positive, Probability};

section! {
    /// `[robot]`: geometry shared by every robot.
    pub struct RobotParams {
        l: f64 = 0.11, Positive, "m", "distance from the axle midpoint to the controlled front point";
        wheel_radius: f64 = 0.03, Positive, "m", "wheel radius";
        wheelbase: f64 = 0.2, Positive, "m", "distance between the wheels (not given by the paper: an assumption)";
        body_radius: f64 = 0.1, Positive, "m", "radius of a robot's body around its axle midpoint: two robots closer than twice it collide";
        input_delay: f64 = 0.0, NonNegative, "s", "actuation delay, a whole multiple of sim.ts: the command computed at sample k drives the robot from sample k + input_delay / ts on (zero before)";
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
        latency: f64 = 0.0, NonNegative, "s", "age of the poses every law sees, a whole multiple of sim.ts: at sample k the measurement of sample k - latency / ts (of sample 0 before)";
    }
}

choice! {
    /// What a follower uses of its leader's input between two received messages.
    pub enum Predict {
        /// the last received input
        Hold = "hold",
        /// the line through the last two received inputs, at their send times
        Extrapolate = "extrapolate",
    }
}

section! {
    /// `[link]`: what a follower receives from its leader over the network (the leader's
    /// input u_L, for feed-forward); all at their defaults = an ideal link.
    pub struct LinkSpec {
        latency: f64 = 0.0, NonNegative, "s", "delay of every message, a whole multiple of sim.ts: the feed-forward at sample k uses u_L of sample k - latency / ts (zero before)";
        jitter: f64 = 0.0, NonNegative, "s", "largest extra delay, a whole multiple of sim.ts: each message waits a further j ts, j uniform in 0 .. jitter / ts, and never arrives before an older one";
        loss: f64 = 0.0, Probability, "", "probability that a message is lost (in the good state of the burst model)";
        p_good_bad: f64 = 0.0, Probability, "", "Gilbert-Elliott burst model: probability, per message, that the link goes from good to bad (0 = no bursts)";
        p_bad_good: f64 = 1.0, Probability, "", "Gilbert-Elliott: probability, per message, that the link goes from bad back to good";
        loss_bad: f64 = 1.0, Probability, "", "Gilbert-Elliott: probability that a message is lost in the bad state";
        rate: f64 = 0.0, NonNegative, "Hz", "messages the leader sends per second, 0 = one per sample; must divide the sampling rate 1 / sim.ts";
        predict: Predict = Predict::Hold, Rule::Choice, "", "between messages: hold the last received input, or extrapolate the last two";
    }
}

choice! {
    /// Where a follower's law takes its (d, alpha) from.
    pub enum SensorKind {
        /// the measured poses of `[measurement]` (motion capture)
        Mocap = "mocap",
        /// its own range-bearing sensor of its leader's front point
        Onboard = "onboard",
    }
}

choice! {
    /// What a follower's law makes of its onboard measurements.
    pub enum Estimator {
        /// the newest measurement, held
        None = "none",
        /// an extended Kalman filter on (d, alpha) with eq. 13 (docs/model.md, "The estimator")
        Ekf = "ekf",
    }
}

section! {
    /// `[sensor]`: how a follower measures (d, alpha), its leader's front point seen from its
    /// own (docs/model.md, "Onboard sensing"); all at their defaults = motion capture.
    pub struct SensorSpec {
        kind: SensorKind = SensorKind::Mocap, Rule::Choice, "", "mocap: (d, alpha) from the measured poses of [measurement]; onboard: range d and bearing alpha from the follower's own sensor, with the keys below";
        range_noise: f64 = 0.0, NonNegative, "m", "standard deviation of Gaussian noise on the range d (onboard)";
        bearing_noise: f64 = 0.0, NonNegative, "rad", "standard deviation of Gaussian noise on the bearing alpha (onboard)";
        axis: f64 = 0.0, Finite, "rad", "the middle of the field of view, as an alpha: 0 straight ahead, pi/2 to the right (the paper's formation) (onboard)";
        fov: f64 = TAU, Positive, "rad", "width of the field of view, at most 2 pi: the leader is seen where |wrap(alpha - axis)| <= fov / 2 (onboard)";
        max_range: f64 = 0.0, NonNegative, "m", "the farthest range seen, 0 = no limit (onboard)";
        dropout: f64 = 0.0, Probability, "", "probability that a measurement in view is lost (onboard)";
        rate: f64 = 0.0, NonNegative, "Hz", "measurements per second, 0 = one per sample; must divide the sampling rate 1 / sim.ts (onboard)";
        latency: f64 = 0.0, NonNegative, "s", "age of a measurement when the law gets it, a whole multiple of sim.ts (onboard)";
        estimator: Estimator = Estimator::None, Rule::Choice, "", "none: the law uses the newest measurement, held; ekf: an extended Kalman filter's estimate, predicted with eq. 13 across the latency and between measurements (onboard)";
        ekf_range_sd: f64 = 0.005, Positive, "m", "the filter's standard deviation of a range measurement (its R; ekf)";
        ekf_bearing_sd: f64 = 0.01, Positive, "rad", "the filter's standard deviation of a bearing measurement (its R; ekf)";
        ekf_process_sd: [f64; 2] = [0.05, 0.2], NonNegative, "m/s, rad/s", "the filter's standard deviation of the rates of d and alpha that eq. 13 leaves out, held over a sample (its Q; ekf)";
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

/// The robots of `[[robots]]` that give their own keys of a section, over the section's
/// values (`[disturbance.NAME]`, `[measurement.NAME]`, `[link.NAME]`), in file order.
pub type PerRobot<S> = Vec<(String, Overrides<S>)>;

/// Robot `name`'s values of a section: its own keys (`per`) over `defaults`.
pub fn own_over<S: Section + Clone>(per: &PerRobot<S>, name: &str, defaults: &S) -> S {
    match per.iter().find(|(n, _)| n == name) {
        Some((_, o)) => o.over(defaults),
        None => defaults.clone(),
    }
}

/// The sections whose table may also hold tables of robots of `[[robots]]`
/// (`[measurement.f1]` over `[measurement]`, `[link.f1]` over `[link]`, `[sensor.f1]` over
/// `[sensor]`); `[disturbance]`
/// holds them beside `leader` and `follower`.
pub const PER_ROBOT_SECTIONS: &[&str] = &["measurement", "link", "sensor"];

/// `[disturbance]`: the root's and the followers' (`leader`, `follower`), and those of
/// robots of `[[robots]]` that give their own (`[disturbance.NAME]`, over their role's).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DisturbanceSpecs {
    pub leader: DisturbanceSpec,
    pub follower: DisturbanceSpec,
    pub robots: PerRobot<DisturbanceSpec>,
}

/// One closed-loop run's every parameter; `Scenario::default()` is the paper scenario.
#[derive(Debug, Clone, PartialEq, Default)]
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
    pub link: LinkSpec,
    pub sensor: SensorSpec,
    pub safety: SafetySpec,
    pub disturbance: DisturbanceSpecs,
    /// `[measurement.NAME]`: a robot's own keys of `[measurement]` (its sensor and latency)
    pub robot_measurements: PerRobot<MeasurementSpec>,
    /// `[link.NAME]`: a robot's own keys of `[link]` (what it receives from its leader)
    pub robot_links: PerRobot<LinkSpec>,
    /// `[sensor.NAME]`: a follower's own keys of `[sensor]` (how it measures its leader)
    pub robot_sensors: PerRobot<SensorSpec>,
    /// `[[robots]]`: a formation of any size (docs/formations.md); empty for the pair of
    /// `[leader]` and `[follower]`
    pub robots: Vec<RobotSpec>,
}

/// Every section under its dotted path, in file order.
pub static SECTIONS: &[&dyn AnySection<Scenario>] = &[
    &SectionAt::<Scenario, RobotParams> {
        path: "robot",
        doc: "geometry shared by both robots",
        get: |s| &s.robot,
        get_mut: |s| &mut s.robot,
    },
    &SectionAt::<Scenario, ReferenceSpec> {
        path: "reference",
        doc: "the leader's desired front-point trajectory chi*(t)",
        get: |s| &s.reference,
        get_mut: |s| &mut s.reference,
    },
    &SectionAt::<Scenario, FormationSpec> {
        path: "formation",
        doc: "the desired relative position eta* = (d*, alpha*) of the follower's front point",
        get: |s| &s.formation,
        get_mut: |s| &mut s.formation,
    },
    &SectionAt::<Scenario, LeaderSpec> {
        path: "leader",
        doc: "the leader's initial pose and controller",
        get: |s| &s.leader,
        get_mut: |s| &mut s.leader,
    },
    &SectionAt::<Scenario, FollowerSpec> {
        path: "follower",
        doc: "the follower's initial pose and formation controller",
        get: |s| &s.follower,
        get_mut: |s| &mut s.follower,
    },
    &SectionAt::<Scenario, SimSpec> {
        path: "sim",
        doc: "time discretisation and randomness of a run",
        get: |s| &s.sim,
        get_mut: |s| &mut s.sim,
    },
    &SectionAt::<Scenario, MetricsSpec> {
        path: "metrics",
        doc: "how metrics() judges a run (docs/metrics.md)",
        get: |s| &s.metrics,
        get_mut: |s| &mut s.metrics,
    },
    &SectionAt::<Scenario, PlantSpec> {
        path: "plant",
        doc: "the robots below their controllers; the wheel keys matter for kind = \"wheels\"",
        get: |s| &s.plant,
        get_mut: |s| &mut s.plant,
    },
    &SectionAt::<Scenario, MeasurementSpec> {
        path: "measurement",
        doc: "what the controllers see of the poses; all zero = exact poses",
        get: |s| &s.measurement,
        get_mut: |s| &mut s.measurement,
    },
    &SectionAt::<Scenario, LinkSpec> {
        path: "link",
        doc: "what a follower receives from its leader over the network (u_L for feed-forward); the defaults are an ideal link",
        get: |s| &s.link,
        get_mut: |s| &mut s.link,
    },
    &SectionAt::<Scenario, SensorSpec> {
        path: "sensor",
        doc: "how a follower measures (d, alpha): from the poses (motion capture), or with its own range-bearing sensor",
        get: |s| &s.sensor,
        get_mut: |s| &mut s.sensor,
    },
    &SectionAt::<Scenario, SafetySpec> {
        path: "safety",
        doc: "the safety filter of every robot that has it on: distance and decay rate",
        get: |s| &s.safety,
        get_mut: |s| &mut s.safety,
    },
    &SectionAt::<Scenario, DisturbanceSpec> {
        path: "disturbance.leader",
        doc: "additive on the leader's (v [m/s], omega [rad/s])",
        get: |s| &s.disturbance.leader,
        get_mut: |s| &mut s.disturbance.leader,
    },
    &SectionAt::<Scenario, DisturbanceSpec> {
        path: "disturbance.follower",
        doc: "additive on the follower's (v [m/s], omega [rad/s])",
        get: |s| &s.disturbance.follower,
        get_mut: |s| &mut s.disturbance.follower,
    },
];

/// The section at dotted `path`, if one is there.
pub fn section_named(path: &str) -> Option<&'static dyn AnySection<Scenario>> {
    SECTIONS.iter().copied().find(|s| s.path() == path)
}

/// Whether `path` holds sections rather than keys (`disturbance`).
pub fn is_container(path: &str) -> bool {
    SECTIONS.iter().any(|s| s.path().strip_prefix(path).is_some_and(|rest| rest.starts_with('.')))
}

pub fn is_section_path(path: &str) -> bool {
    section_named(path).is_some() || is_container(path)
}

// ------------------------------------------------------------------------ [[robots]]

/// The keys of a robot's controller that its table gives, over `[leader]` for the root and
/// `[follower]` for a follower.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerKeys {
    Root(Overrides<LeaderSpec>),
    Follower(Overrides<FollowerSpec>),
}

impl ControllerKeys {
    /// Key `name`'s slot (it counts as given from now on), if this robot's role has it; a
    /// key not given before starts from the role's section (`leader` for the root,
    /// `follower` for a follower).
    pub fn slot(&mut self, name: &str, leader: &LeaderSpec, follower: &FollowerSpec) -> Option<LeafMut<'_>> {
        match self {
            ControllerKeys::Root(o) => o.slot(name, leader),
            ControllerKeys::Follower(o) => o.slot(name, follower),
        }
    }

    /// The facts of key `name` for this role, if it has it.
    pub fn facts(&self, name: &str) -> Option<&'static Facts> {
        match self {
            ControllerKeys::Root(_) => Overrides::<LeaderSpec>::facts(name),
            ControllerKeys::Follower(_) => Overrides::<FollowerSpec>::facts(name),
        }
    }

    /// Every given key's facts and value.
    pub fn given(&self) -> Vec<(&'static Facts, LeafRef<'_>)> {
        match self {
            ControllerKeys::Root(o) => o.given().collect(),
            ControllerKeys::Follower(o) => o.given().collect(),
        }
    }
}

/// One robot of `[[robots]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// unique, of `A-Z a-z 0-9 _ -`
    pub name: String,
    /// the robot whose front point this one keeps at (d*, alpha*); `None` for the root
    pub leader: Option<String>,
    /// x [m], y [m], theta [rad] of the axle midpoint at t = 0
    pub pose: [f64; 3],
    /// a follower's d* [m] (`formation.d_star` where not given)
    pub d_star: Option<f64>,
    /// a follower's alpha* [rad] (`formation.alpha_star` where not given)
    pub alpha_star: Option<f64>,
    pub controller: ControllerKeys,
}

impl RobotSpec {
    /// A robot with no key of its controller given.
    pub fn new(name: &str, leader: Option<&str>, pose: [f64; 3]) -> Self {
        RobotSpec {
            name: name.to_owned(),
            leader: leader.map(str::to_owned),
            pose,
            d_star: None,
            alpha_star: None,
            controller: if leader.is_some() {
                ControllerKeys::Follower(Overrides::default())
            } else {
                ControllerKeys::Root(Overrides::default())
            },
        }
    }
}

impl Scenario {
    /// Whether the scenario is the paper's pair (no `[[robots]]`).
    pub fn is_pair(&self) -> bool {
        self.robots.is_empty()
    }
}
