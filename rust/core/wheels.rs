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

use crate::kinematics::{Pose, Vec2, unicycle_rate};
use crate::scenario::{PlantSpec, RobotParams};

/// The motor constants derived from the datasheet figures (see module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorConstants {
    /// armature resistance [Ohm]
    pub resistance: f64,
    /// torque constant at the output [N m / A]
    pub k_t: f64,
    /// back-EMF constant at the output [V s / rad]
    pub k_e: f64,
    /// viscous friction at the output [N m s / rad]
    pub friction: f64,
    /// inertia reflected to the wheel [kg m^2]
    pub inertia: f64,
}

impl MotorConstants {
    pub fn from_spec(p: &PlantSpec) -> Self {
        let resistance = p.voltage / p.stall_current;
        let k_t = p.stall_torque / p.stall_current;
        MotorConstants {
            resistance,
            k_t,
            k_e: (p.voltage - resistance * p.free_current) / p.free_speed,
            friction: k_t * p.free_current / p.free_speed,
            inertia: p.wheel_inertia,
        }
    }

    /// w' [rad/s^2] under voltage V at wheel speed w.
    #[inline]
    pub fn acceleration(&self, voltage: f64, w: f64) -> f64 {
        (self.k_t * (voltage - self.k_e * w) / self.resistance - self.friction * w) / self.inertia
    }
}

/// A discrete PI speed loop with anti-windup by back-calculation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiLoop {
    pub kp: f64,
    pub ki: f64,
    pub tt: f64,
    /// the output limit [V]
    pub limit: f64,
    /// the integrator's state [V]
    pub integral: f64,
}

impl PiLoop {
    /// One sample: error -> saturated output; the integrator is pulled back by (V - V_u)/Tt
    /// while the output saturates, so it cannot wind up.
    #[inline]
    pub fn step(&mut self, error: f64, ts: f64) -> f64 {
        let unsaturated = self.kp * error + self.integral;
        let out = unsaturated.clamp(-self.limit, self.limit);
        self.integral += ts * (self.ki * error + (out - unsaturated) / self.tt);
        out
    }
}

/// An incremental encoder: counts = floor(angle * counts_per_rev / 2 pi).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    /// counts per wheel revolution (encoder counts per motor revolution x gear ratio)
    pub counts_per_rev: f64,
    pub last_count: f64,
}

impl Encoder {
    /// The count for a wheel angle [rad].
    #[inline]
    pub fn count(&self, angle: f64) -> f64 {
        (angle * self.counts_per_rev / TAU).floor()
    }

    /// The measured speed [rad/s] over the last sample: counts since the last call.
    #[inline]
    pub fn measure(&mut self, angle: f64, ts: f64) -> f64 {
        let now = self.count(angle);
        let speed = (now - self.last_count) * TAU / (self.counts_per_rev * ts);
        self.last_count = now;
        speed
    }
}

/// Both wheels of one robot, right then left.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelDrive {
    pub motor: MotorConstants,
    pub pi: [PiLoop; 2],
    pub encoder: [Encoder; 2],
    /// true wheel speeds [rad/s]
    pub speed: [f64; 2],
    /// true wheel angles [rad]
    pub angle: [f64; 2],
    /// the voltages applied over the current sample [V]
    pub voltage: [f64; 2],
    pub wheel_radius: f64,
    pub wheelbase: f64,
}

impl WheelDrive {
    /// A robot at rest with zeroed loops and encoders.
    pub fn new(plant: &PlantSpec, robot: &RobotParams) -> Self {
        let pi = PiLoop { kp: plant.kp, ki: plant.ki, tt: plant.tt, limit: plant.voltage, integral: 0.0 };
        let encoder = Encoder { counts_per_rev: f64::from(plant.encoder_cpr) * plant.gear_ratio, last_count: 0.0 };
        WheelDrive {
            motor: MotorConstants::from_spec(plant),
            pi: [pi; 2],
            encoder: [encoder; 2],
            speed: [0.0; 2],
            angle: [0.0; 2],
            voltage: [0.0; 2],
            wheel_radius: robot.wheel_radius,
            wheelbase: robot.wheelbase,
        }
    }

    /// (v, omega) -> (w_right, w_left) wheel speeds [rad/s].
    #[inline]
    pub fn wheel_speeds(&self, u: Vec2) -> [f64; 2] {
        let half = 0.5 * self.wheelbase * u[1];
        [(u[0] + half) / self.wheel_radius, (u[0] - half) / self.wheel_radius]
    }

    /// (w_right, w_left) -> body (v, omega).
    #[inline]
    pub fn body_velocity(&self, w: [f64; 2]) -> Vec2 {
        let r = self.wheel_radius;
        Vec2::new(0.5 * r * (w[0] + w[1]), r * (w[0] - w[1]) / self.wheelbase)
    }

    /// One sample: PI loops on the encoder speeds compute the voltages, then the motors and
    /// the unicycle are integrated together by RK4 with the voltages and w held.
    pub fn advance(&mut self, pose: Pose, u_command: Vec2, w: Vec2, ts: f64, substeps: u32) -> Pose {
        let set = self.wheel_speeds(u_command);
        for (i, set_point) in set.into_iter().enumerate() {
            let measured = self.encoder[i].measure(self.angle[i], ts);
            self.voltage[i] = self.pi[i].step(self.wheel_radius * (set_point - measured), ts);
        }
        let h = ts / f64::from(substeps);
        let mut state = WheelState { pose, speed: self.speed, angle: self.angle };
        for _ in 0..substeps {
            state = self.rk4(state, w, h);
        }
        self.speed = state.speed;
        self.angle = state.angle;
        state.pose
    }

    fn rate(&self, s: &WheelState, w: Vec2) -> WheelState {
        let body = self.body_velocity(s.speed) + w;
        WheelState {
            pose: unicycle_rate(s.pose, body),
            speed: [
                self.motor.acceleration(self.voltage[0], s.speed[0]),
                self.motor.acceleration(self.voltage[1], s.speed[1]),
            ],
            angle: s.speed,
        }
    }

    fn rk4(&self, s: WheelState, w: Vec2, h: f64) -> WheelState {
        let k1 = self.rate(&s, w);
        let k2 = self.rate(&s.add_scaled(&k1, 0.5 * h), w);
        let k3 = self.rate(&s.add_scaled(&k2, 0.5 * h), w);
        let k4 = self.rate(&s.add_scaled(&k3, h), w);
        s.add_scaled(&k1, h / 6.0).add_scaled(&k2, h / 3.0).add_scaled(&k3, h / 3.0).add_scaled(&k4, h / 6.0)
    }
}

/// The continuous state integrated between samples.
#[derive(Debug, Clone, Copy)]
struct WheelState {
    pose: Pose,
    speed: [f64; 2],
    angle: [f64; 2],
}

impl WheelState {
    fn add_scaled(&self, r: &WheelState, h: f64) -> WheelState {
        WheelState {
            pose: self.pose.add_scaled(r.pose, h),
            speed: [self.speed[0] + h * r.speed[0], self.speed[1] + h * r.speed[1]],
            angle: [self.angle[0] + h * r.angle[0], self.angle[1] + h * r.angle[1]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive() -> WheelDrive {
        WheelDrive::new(&PlantSpec::default(), &RobotParams::default())
    }

    #[test]
    fn motor_constants_reproduce_the_datasheet_points() {
        let p = PlantSpec::default();
        let m = MotorConstants::from_spec(&p);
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
        let mut d = WheelDrive::new(&plant, &RobotParams::default());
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
}
