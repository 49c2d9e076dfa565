//! The wheel-level plant of the paper's experiment (section 4): the commanded (v, omega)
//! becomes two wheel-speed set points; each wheel has a discrete PI speed loop at the sample
//! rate with anti-windup by back-calculation, driving a DC gearmotor through a saturated
//! voltage; the PI loop sees the wheel speed through a quantised encoder; the actual wheel
//! speeds give the body velocity that drives the unicycle.
//!
//! Motor model (per wheel, at the gearbox output, armature inductance neglected):
//!
//! ```text
//!   i = (V - k_e w) / R,     J w' = k_t i - b w
//!   R = V_nom / I_stall,  k_t = tau_stall / I_stall,
//!   k_e = (V_nom - R I_free) / w_free,  b = k_t I_free / w_free
//! ```
//!
//! The PI loop acts on the rim-speed error r (w* - w_meas) [m/s] and outputs volts (the
//! units of the paper's kp = 6, ki = 60 are not stated; on rad/s the loop would be unstable
//! at 5 ms sampling, see docs/experiment.md):
//!
//! ```text
//!   e = r (w* - w_meas);  V_u = kp e + I;  V = clamp(V_u, -V_nom, V_nom)
//!   I <- I + Ts (ki e + (V - V_u) / Tt)
//! ```

use std::f64::consts::TAU;

use crate::lane::Real;
use crate::math::floor;
use crate::model::kinematics::{Heading, Pose, V2, unicycle_rate};
use crate::scenario::{PlantSpec, RobotParams};

/// The motor constants derived from the datasheet figures (see module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorConstants<R = f64> {
    /// armature resistance [Ohm]
    pub resistance: R,
    /// torque constant at the output [N m / A]
    pub k_t: R,
    /// back-EMF constant at the output [V s / rad]
    pub k_e: R,
    /// viscous friction at the output [N m s / rad]
    pub friction: R,
    /// inertia reflected to the wheel [kg m^2]
    pub inertia: R,
}

/// Lane j of a value taken from lane j's plant spec.
#[inline(always)]
fn gather<R: Real>(specs: &[&PlantSpec], f: impl Fn(&PlantSpec) -> f64) -> R {
    R::from_lanes(|j| f(specs[j]))
}

impl<R: Real> MotorConstants<R> {
    /// One plant spec per lane.
    pub fn from_specs(p: &[&PlantSpec]) -> Self {
        let (voltage, stall_current) = (gather::<R>(p, |p| p.voltage), gather::<R>(p, |p| p.stall_current));
        let (free_current, free_speed) = (gather::<R>(p, |p| p.free_current), gather::<R>(p, |p| p.free_speed));
        let resistance = voltage / stall_current;
        let k_t = gather::<R>(p, |p| p.stall_torque) / stall_current;
        MotorConstants {
            resistance,
            k_t,
            k_e: (voltage - resistance * free_current) / free_speed,
            friction: k_t * free_current / free_speed,
            inertia: gather(p, |p| p.wheel_inertia),
        }
    }

    /// w' [rad/s^2] under voltage V at wheel speed w.
    #[inline(always)]
    pub fn acceleration(&self, voltage: R, w: R) -> R {
        (self.k_t * (voltage - self.k_e * w) / self.resistance - self.friction * w) / self.inertia
    }
}

/// A discrete PI speed loop with anti-windup by back-calculation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiLoop<R = f64> {
    pub kp: R,
    pub ki: R,
    pub tt: R,
    /// the output limit [V]
    pub limit: R,
    /// the integrator's state [V]
    pub integral: R,
}

impl<R: Real> PiLoop<R> {
    /// One sample: error -> saturated output; the integrator is pulled back by (V - V_u)/Tt
    /// while the output saturates, so it cannot wind up.
    #[inline(always)]
    pub fn step(&mut self, error: R, ts: R) -> R {
        let unsaturated = self.kp * error + self.integral;
        let out = unsaturated.clamp(-self.limit, self.limit);
        self.integral += ts * (self.ki * error + (out - unsaturated) / self.tt);
        out
    }
}

/// An incremental encoder: counts = floor(angle * counts_per_rev / 2 pi).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder<R = f64> {
    /// counts per wheel revolution (encoder counts per motor revolution x gear ratio)
    pub counts_per_rev: R,
    pub last_count: R,
}

impl<R: Real> Encoder<R> {
    /// The count for a wheel angle [rad].
    #[inline(always)]
    pub fn count(&self, angle: R) -> R {
        floor(angle * self.counts_per_rev / R::splat(TAU))
    }

    /// The measured speed [rad/s] over the last sample: counts since the last call.
    #[inline(always)]
    pub fn measure(&mut self, angle: R, ts: R) -> R {
        let now = self.count(angle);
        let speed = (now - self.last_count) * R::splat(TAU) / (self.counts_per_rev * ts);
        self.last_count = now;
        speed
    }
}

/// Both wheels of one robot, right then left.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelDrive<R = f64> {
    pub motor: MotorConstants<R>,
    pub pi: [PiLoop<R>; 2],
    pub encoder: [Encoder<R>; 2],
    /// true wheel speeds [rad/s]
    pub speed: [R; 2],
    /// true wheel angles [rad]
    pub angle: [R; 2],
    /// the voltages applied over the current sample [V]
    pub voltage: [R; 2],
    pub wheel_radius: R,
    pub wheelbase: R,
}

/// The continuous state integrated between samples.
#[derive(Debug, Clone, Copy)]
struct WheelState<R> {
    pose: Pose<R>,
    speed: [R; 2],
    angle: [R; 2],
}

impl<R: Real> WheelState<R> {
    #[inline(always)]
    fn add_scaled(&self, r: &WheelState<R>, h: R) -> WheelState<R> {
        WheelState {
            pose: self.pose.add_scaled(r.pose, h),
            speed: [self.speed[0] + h * r.speed[0], self.speed[1] + h * r.speed[1]],
            angle: [self.angle[0] + h * r.angle[0], self.angle[1] + h * r.angle[1]],
        }
    }
}

impl<R: Real> WheelDrive<R> {
    /// A robot at rest with zeroed loops and encoders; one plant spec and robot per lane.
    pub fn new(plants: &[&PlantSpec], robots: &[&RobotParams]) -> Self {
        let pi = PiLoop {
            kp: gather(plants, |p| p.kp),
            ki: gather(plants, |p| p.ki),
            tt: gather(plants, |p| p.tt),
            limit: gather(plants, |p| p.voltage),
            integral: R::zero(),
        };
        let counts_per_rev = gather(plants, |p| f64::from(p.encoder_cpr) * p.gear_ratio);
        let encoder = Encoder { counts_per_rev, last_count: R::zero() };
        WheelDrive {
            motor: MotorConstants::from_specs(plants),
            pi: [pi; 2],
            encoder: [encoder; 2],
            speed: [R::zero(); 2],
            angle: [R::zero(); 2],
            voltage: [R::zero(); 2],
            wheel_radius: R::from_lanes(|j| robots[j].wheel_radius),
            wheelbase: R::from_lanes(|j| robots[j].wheelbase),
        }
    }

    /// (v, omega) -> (w_right, w_left) wheel speeds [rad/s].
    #[inline(always)]
    pub fn wheel_speeds(&self, u: V2<R>) -> [R; 2] {
        wheel_speeds(u, self.wheel_radius, self.wheelbase)
    }

    /// (w_right, w_left) -> body (v, omega).
    #[inline(always)]
    pub fn body_velocity(&self, w: [R; 2]) -> V2<R> {
        let r = self.wheel_radius;
        V2::new(R::splat(0.5) * r * (w[0] + w[1]), r * (w[0] - w[1]) / self.wheelbase)
    }

    /// One sample: PI loops on the encoder speeds compute the voltages, then the motors and
    /// the unicycle are integrated together by RK4 with the voltages and the body-velocity
    /// disturbance `w` held.
    #[inline(always)]
    pub fn advance(&mut self, pose: Pose<R>, u_command: V2<R>, w: V2<R>, ts: R, substeps: u32) -> Pose<R> {
        let mut poses = [pose];
        let mut scratch = [WheelStages::default()];
        advance_all(
            std::slice::from_mut(self),
            &mut poses,
            &[Heading::of(pose.theta)],
            &[u_command],
            &[w],
            ts,
            substeps,
            &mut scratch,
        );
        poses[0]
    }

    /// The PI loops' step at the sample: the voltages for `u_command`, from the encoders.
    #[inline(always)]
    fn set_voltages(&mut self, u_command: V2<R>, ts: R) {
        let set = self.wheel_speeds(u_command);
        for (i, set_point) in set.into_iter().enumerate() {
            let measured = self.encoder[i].measure(self.angle[i], ts);
            self.voltage[i] = self.pi[i].step(self.wheel_radius * (set_point - measured), ts);
        }
    }

    /// The state's rate, `heading` the (cos, sin) of `s.pose.theta`.
    #[inline(always)]
    fn rate(&self, s: &WheelState<R>, heading: Heading<R>, w: V2<R>) -> WheelState<R> {
        let body = self.body_velocity(s.speed) + w;
        WheelState {
            pose: unicycle_rate(heading, body),
            speed: [
                self.motor.acceleration(self.voltage[0], s.speed[0]),
                self.motor.acceleration(self.voltage[1], s.speed[1]),
            ],
            angle: s.speed,
        }
    }
}

/// One robot's RK4 scratch: its state and the four stage rates.
#[derive(Debug, Clone, Copy)]
pub struct WheelStages<R> {
    state: WheelState<R>,
    k: [WheelState<R>; 4],
}

impl<R: Real> Default for WheelStages<R> {
    fn default() -> Self {
        let zero = WheelState {
            pose: Pose::new(R::zero(), R::zero(), R::zero()),
            speed: [R::zero(); 2],
            angle: [R::zero(); 2],
        };
        WheelStages { state: zero, k: [zero; 4] }
    }
}

/// One sample of every robot's wheels ([`WheelDrive::advance`] robot by robot): robot i's
/// `drives[i]` from `poses[i]` (whose (cos, sin) of theta is `headings[i]`, so the first
/// stage does not compute it again) under `commands[i]` and the disturbance `w[i]`;
/// `poses` receives the poses at the next sample. The robots' RK4 steps are independent
/// chains of dependent operations; taking them stage by stage across the robots, rather
/// than robot by robot, lets the CPU overlap them. Each robot's operations and their order
/// are its own advance's, so the bits are (tested).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn advance_all<R: Real>(
    drives: &mut [WheelDrive<R>],
    poses: &mut [Pose<R>],
    headings: &[Heading<R>],
    commands: &[V2<R>],
    w: &[V2<R>],
    ts: R,
    substeps: u32,
    scratch: &mut [WheelStages<R>],
) {
    for ((drive, &u), (stages, &pose)) in drives.iter_mut().zip(commands).zip(scratch.iter_mut().zip(poses.iter())) {
        drive.set_voltages(u, ts);
        stages.state = WheelState { pose, speed: drive.speed, angle: drive.angle };
    }
    let h = ts / R::splat(f64::from(substeps));
    for step in 0..substeps {
        rk4_all(drives, scratch, (step == 0).then_some(headings), w, h);
    }
    for ((drive, stages), pose) in drives.iter_mut().zip(scratch.iter()).zip(poses.iter_mut()) {
        drive.speed = stages.state.speed;
        drive.angle = stages.state.angle;
        *pose = stages.state.pose;
    }
}

/// One RK4 step of h [s] of every robot's state in `scratch`, stage by stage across the
/// robots; `first`: the (cos, sin) of each state's theta, where known.
#[inline(always)]
fn rk4_all<R: Real>(
    drives: &[WheelDrive<R>],
    scratch: &mut [WheelStages<R>],
    first: Option<&[Heading<R>]>,
    w: &[V2<R>],
    h: R,
) {
    let half = R::splat(0.5) * h;
    for (i, (drive, stages)) in drives.iter().zip(scratch.iter_mut()).enumerate() {
        let heading = first.map_or_else(|| Heading::of(stages.state.pose.theta), |f| f[i]);
        stages.k[0] = drive.rate(&stages.state, heading, w[i]);
    }
    for (stage, step) in [(1, half), (2, half), (3, h)] {
        for (i, (drive, stages)) in drives.iter().zip(scratch.iter_mut()).enumerate() {
            let x = stages.state.add_scaled(&stages.k[stage - 1], step);
            stages.k[stage] = drive.rate(&x, Heading::of(x.pose.theta), w[i]);
        }
    }
    let (sixth, third) = (h / R::splat(6.0), h / R::splat(3.0));
    for stages in scratch.iter_mut() {
        let (s, k) = (stages.state, &stages.k);
        stages.state =
            s.add_scaled(&k[0], sixth).add_scaled(&k[1], third).add_scaled(&k[2], third).add_scaled(&k[3], sixth);
    }
}

/// (v, omega) -> (w_right, w_left) = ((v + omega b/2) / r, (v - omega b/2) / r) [rad/s] for
/// wheels of radius r [m] a wheelbase b [m] apart.
#[inline(always)]
pub fn wheel_speeds<R: Real>(u: V2<R>, wheel_radius: R, wheelbase: R) -> [R; 2] {
    let half = R::splat(0.5) * wheelbase * u[1];
    [(u[0] + half) / wheel_radius, (u[0] - half) / wheel_radius]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lane::F64x4;
    use crate::model::kinematics::Vec2;

    fn drive() -> WheelDrive {
        WheelDrive::new(&[&PlantSpec::default()], &[&RobotParams::default()])
    }

    #[test]
    fn motor_constants_reproduce_the_datasheet_points() {
        let p = PlantSpec::default();
        let m = MotorConstants::<f64>::from_specs(&[&p]);
        // stall: w = 0 draws I_stall and gives tau_stall
        assert!((p.voltage / m.resistance - p.stall_current).abs() < 1e-12);
        assert!((m.k_t * p.voltage / m.resistance - p.stall_torque).abs() < 1e-12);
        // free run: zero acceleration at w_free, drawing I_free
        assert!(m.acceleration(p.voltage, p.free_speed).abs() < 1e-9);
        let i_free = (p.voltage - m.k_e * p.free_speed) / m.resistance;
        assert!((i_free - p.free_current).abs() < 1e-12);
    }

    #[test]
    fn wheel_speed_conversion_round_trips() {
        let d = drive();
        let u = Vec2::new(0.12, -0.8);
        assert!((d.body_velocity(d.wheel_speeds(u)) - u).norm() < 1e-15);
    }

    #[test]
    fn encoder_counts_are_floor_of_angle() {
        let mut e = Encoder { counts_per_rev: 64.0 * 19.0, last_count: 0.0 };
        assert_eq!(e.count(TAU), 1216.0);
        assert_eq!(e.count(TAU * 10.5 / 1216.0), 10.0);
        assert_eq!(e.count(-1e-12), -1.0);
        // a speed of exactly 3 counts per sample is measured as such
        let ts = 0.005;
        let step = 3.0 * TAU / 1216.0;
        e.measure(0.5 * TAU / 1216.0, ts);
        let s = e.measure(0.5 * TAU / 1216.0 + step, ts);
        assert!((s - step / ts).abs() < 1e-9);
    }

    #[test]
    fn pi_does_not_wind_up_while_saturated_and_recovers() {
        let mut pi = PiLoop { kp: 6.0, ki: 60.0, tt: 0.1, limit: 12.0, integral: 0.0 };
        let ts = 0.005;
        // 10 s of an error that asks for far more than 12 V
        for _ in 0..2000 {
            assert_eq!(pi.step(5.0, ts), 12.0);
        }
        // back-calculation holds I near its equilibrium V_lim - kp e + Tt ki e = 12 - 30 + 30
        assert!((pi.integral - (12.0 - 6.0 * 5.0 + 0.1 * 60.0 * 5.0)).abs() < 1e-6, "I = {}", pi.integral);
        // the error reverses: the output leaves saturation within a few samples (no windup)
        let mut k = 0;
        while pi.step(-0.1, ts) >= 12.0 {
            k += 1;
            assert!(k < 5, "still saturated after {k} samples");
        }
        // without anti-windup the integral would have grown to ki * e * 10 s = 3000 V
        assert!(pi.integral < 20.0);
    }

    /// Runs one robot's wheels for 3 s on a constant command with the given PI gains; returns
    /// (the range of the voltages and the rms wheel-speed error [rad/s] over the last second).
    fn hold_command(kp: f64, ki: f64) -> ((f64, f64), f64) {
        let plant = PlantSpec { kp, ki, ..PlantSpec::default() };
        let mut d = WheelDrive::new(&[&plant], &[&RobotParams::default()]);
        let u = Vec2::new(0.15, 0.0);
        let set = d.wheel_speeds(u)[0];
        let mut pose = Pose::default();
        let (mut lo, mut hi, mut sq, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0.0);
        for k in 0..600 {
            pose = d.advance(pose, u, Vec2::zeros(), 0.005, 1);
            if k >= 400 {
                lo = lo.min(d.voltage[0]);
                hi = hi.max(d.voltage[0]);
                sq += (d.speed[0] - set).powi(2);
                n += 1.0;
            }
        }
        ((lo, hi), (sq / n).sqrt())
    }

    #[test]
    fn paper_gains_are_stable_on_rim_speed_and_chatter_on_rad_per_s() {
        // kp = 6, ki = 60 on the rim-speed error r (w* - w) [m/s] (this module's reading):
        // the loop settles, the voltage only dithers by the encoder's one-count steps
        let ((lo, hi), rms) = hold_command(6.0, 60.0);
        assert!(hi - lo < 1.0 && hi < 11.0, "voltage range [{lo}, {hi}]");
        assert!(rms < 1.0, "rms speed error {rms} rad/s");
        // the same numbers on the wheel-speed error w* - w [rad/s], i.e. kp = 6 / r,
        // ki = 60 / r on the rim-speed error: the linear loop is unstable at 5 ms
        // (docs/experiment.md) and the saturation turns it into a rail-to-rail limit cycle
        let r = RobotParams::default().wheel_radius;
        let ((lo, hi), rms) = hold_command(6.0 / r, 60.0 / r);
        assert!(lo <= -12.0 && hi >= 12.0, "voltage range [{lo}, {hi}]");
        assert!(rms > 2.0, "rms speed error {rms} rad/s");
    }

    #[test]
    fn wheels_track_a_constant_command() {
        let mut d = drive();
        let mut pose = Pose::default();
        let u = Vec2::new(0.2, 0.5);
        for _ in 0..400 {
            pose = d.advance(pose, u, Vec2::zeros(), 0.005, 1);
        }
        let body = d.body_velocity(d.speed);
        // within one encoder count per sample of the set points (speed resolution ~1 rad/s)
        assert!((body[0] - u[0]).abs() < 0.02, "v = {}", body[0]);
        assert!((body[1] - u[1]).abs() < 0.2, "omega = {}", body[1]);
    }

    #[test]
    fn four_lanes_are_four_drives() {
        let plants: Vec<PlantSpec> = (0..4).map(|j| PlantSpec { kp: 4.0 + j as f64, ..PlantSpec::default() }).collect();
        let robot = RobotParams::default();
        let mut lanes = WheelDrive::<F64x4>::new(&plants.iter().collect::<Vec<_>>(), &[&robot; 4]);
        let mut alone: Vec<WheelDrive> = plants.iter().map(|p| WheelDrive::new(&[p], &[&robot])).collect();
        let mut pose = Pose::<F64x4>::from_lanes(|j| [0.0, 0.1 * j as f64, 0.3 * j as f64]);
        let mut poses: Vec<Pose> = (0..4).map(|j| Pose::from_array(pose.lane(j))).collect();
        for k in 0..300 {
            let u = V2::new(F64x4([0.2, -0.1, 0.3, 0.0]), F64x4::splat(0.5 * (k as f64 * 0.01)));
            pose = lanes.advance(pose, u, V2::zeros(), F64x4::splat(0.005), 2);
            for j in 0..4 {
                poses[j] = alone[j].advance(poses[j], Vec2::new(u[0].0[j], u[1].0[j]), Vec2::zeros(), 0.005, 2);
                assert_eq!(
                    pose.lane(j).map(f64::to_bits),
                    poses[j].to_array().map(f64::to_bits),
                    "lane {j} sample {k}"
                );
            }
        }
    }

    #[test]
    fn robots_advanced_together_are_robots_advanced_alone() {
        // three robots with other gains, commands and disturbances, 2 substeps: the
        // interleaved stages give each robot the bits of its own advance
        let plants: Vec<PlantSpec> = (0..3).map(|i| PlantSpec { kp: 5.0 + i as f64, ..PlantSpec::default() }).collect();
        let robot = RobotParams::default();
        let mut together: Vec<WheelDrive> = plants.iter().map(|p| WheelDrive::new(&[p], &[&robot])).collect();
        let mut alone = together.clone();
        let mut poses: Vec<Pose> = (0..3).map(|i| Pose::new(0.2 * i as f64, -0.1, 1.0 - i as f64)).collect();
        let mut single = poses.clone();
        let mut scratch = vec![WheelStages::default(); 3];
        for k in 0..200 {
            let u: Vec<Vec2> = (0..3).map(|i| Vec2::new(0.1 * i as f64 - 0.05, 0.4 - 0.003 * k as f64)).collect();
            let w: Vec<Vec2> = (0..3).map(|i| Vec2::new(0.01 * i as f64, -0.02)).collect();
            let headings: Vec<Heading> = poses.iter().map(|p| Heading::of(p.theta)).collect();
            advance_all(&mut together, &mut poses, &headings, &u, &w, 0.005, 2, &mut scratch);
            for i in 0..3 {
                single[i] = alone[i].advance(single[i], u[i], w[i], 0.005, 2);
                assert_eq!(
                    poses[i].to_array().map(f64::to_bits),
                    single[i].to_array().map(f64::to_bits),
                    "robot {i} sample {k}"
                );
            }
        }
        assert_eq!(together, alone);
    }
}
