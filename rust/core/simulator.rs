//! The closed loop of MODEL.md's sample order. One sample k, at t_k = k Ts:
//! 1. measure poses; compute chi, d, alpha, e, e_L;
//! 2. sigma_k = e_k + beta z_k; u_k from sigma_k and nu_k;
//! 3. z_{k+1} = z_k + Ts e_k; nu_{k+1} = nu_k + Ts M sign(sigma_k);
//! 4. advance both robots from t_k to t_{k+1} with u_k held (RK4, `substeps` steps).
//!
//! Every sample is handed to an [`Observer`] (a full [`crate::record::Record`], the streaming
//! [`crate::metrics::MetricsAccumulator`], or both), so the record and the metrics come from
//! one and the same loop.

use crate::controllers::{ControlStep, FollowerController, FollowerStep, InputLimit, LeaderController, SmcGains};
use crate::disturbance::Disturbance;
use crate::error::{Error, Result};
use crate::governor::Governor;
use crate::kinematics::{Pose, Vec2, front_point, front_point_sc};
use crate::math::sin_cos4;
use crate::plant::{Drive, RobotPlant, advance_unicycle_pair};
use crate::random::{Stream, stream};
use crate::reference::Reference;
use crate::relative_state::{RelativeState, relative_state, relative_state_sc, wrap_angle};
use crate::scenario::{Law, PlantKind, ReferenceKind, Scenario};
use crate::sensing::PoseSensor;
use crate::wheels::WheelDrive;

/// Everything known at one sample k. Poses, front points, d, alpha and the errors `e_leader`
/// and `e_eta` are the *true* ones; `leader`/`follower` steps hold what each controller
/// computed from its measurements (identical with exact sensing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub k: u64,
    /// t_k [s]
    pub t: f64,
    pub leader_pose: Pose,
    pub follower_pose: Pose,
    /// chi*(t_k) [m]
    pub reference: Vec2,
    pub leader_front: Vec2,
    pub follower_front: Vec2,
    /// true (d [m], alpha [rad])
    pub relative: RelativeState,
    /// true chi_L - chi* [m]
    pub e_leader: Vec2,
    /// true (d - d*, wrap(alpha - alpha*))
    pub e_eta: Vec2,
    pub leader: ControlStep,
    pub follower: FollowerStep,
}

/// Receives every sample of a run, in order.
pub trait Observer {
    fn observe(&mut self, sample: &Sample);
}

impl<A: Observer, B: Observer> Observer for (A, B) {
    #[inline]
    fn observe(&mut self, sample: &Sample) {
        self.0.observe(sample);
        self.1.observe(sample);
    }
}

/// How a run ended: `samples` observed, and the error that stopped it early, if any.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub samples: u64,
    pub error: Option<Error>,
}

/// The wheels' limit a law works against (docs/robustness.md): r w_max with
/// w_max = speed_margin * plant.free_speed; None for the laws that have no use for it.
fn input_limit(s: &Scenario, law: Law, speed_margin: f64) -> Option<InputLimit> {
    (law.bounds_input() || law.anti_windup()).then(|| InputLimit {
        rim_speed: speed_margin * s.plant.free_speed * s.robot.wheel_radius,
        half_wheelbase: 0.5 * s.robot.wheelbase,
        bound: law.bounds_input(),
        anti_windup: law.anti_windup(),
    })
}

/// Both inputs must be finite for the run to go on (t [s] is for the message).
///
/// # Errors
/// [`Error::NonFinite`] naming the robot whose input is not.
#[inline]
pub fn check_inputs(u_leader: Vec2, u_follower: Vec2, t: f64) -> Result<()> {
    if !(u_leader[0].is_finite() && u_leader[1].is_finite()) {
        return Err(Error::NonFinite { quantity: "the leader's input", t });
    }
    if !(u_follower[0].is_finite() && u_follower[1].is_finite()) {
        return Err(Error::NonFinite { quantity: "the follower's input", t });
    }
    Ok(())
}

/// A closed-loop run set up from a scenario.
#[derive(Debug, Clone)]
pub struct Simulation {
    l: f64,
    ts: f64,
    substeps: u32,
    n_samples: u64,
    d_star: f64,
    alpha_star: f64,
    reference: Reference,
    leader: RobotPlant,
    follower: RobotPlant,
    leader_ctl: LeaderController,
    follower_ctl: FollowerController,
    exact_sensing: bool,
    sensors: [PoseSensor; 2],
    disturbances: [Disturbance; 2],
    /// sin/cos of both true headings at the current sample, reused by the RK4's first stage
    sin_cos: [(f64, f64); 2],
}

impl Simulation {
    /// Validates the scenario and sets up the run at t = 0 (z_0 = nu_0 = 0).
    ///
    /// # Errors
    /// The first broken rule of the scenario, or coincident initial front points.
    pub fn new(s: &Scenario) -> Result<Self> {
        s.validate()?;
        let l = s.robot.l;
        let gains = |beta: [f64; 2], lambda: [f64; 2], m: [f64; 2]| SmcGains {
            beta: Vec2::from(beta),
            lambda: Vec2::from(lambda),
            m: Vec2::from(m),
        };
        let drive = || match s.plant.kind {
            PlantKind::Kinematic => Drive::Kinematic,
            PlantKind::Wheels => Drive::Wheels(WheelDrive::new(&s.plant, &s.robot)),
        };
        let center = Vec2::from(s.reference.center);
        let (radius, omega) = (s.reference.radius, s.reference.omega);
        let reference = match s.reference.kind {
            ReferenceKind::Circle => Reference::Circle { center, radius, omega },
            ReferenceKind::FigureEight => Reference::FigureEight { center, radius, omega },
        };
        let seed = s.sim.seed;
        let sim = Simulation {
            l,
            ts: s.sim.ts,
            substeps: s.sim.substeps,
            n_samples: s.n_samples(),
            d_star: s.formation.d_star,
            alpha_star: s.formation.alpha_star,
            reference,
            leader: RobotPlant { pose: Pose::from_array(s.leader.pose), drive: drive() },
            follower: RobotPlant { pose: Pose::from_array(s.follower.pose), drive: drive() },
            leader_ctl: LeaderController::new(gains(s.leader.beta, s.leader.lambda, s.leader.m), l)
                .with_limit(input_limit(s, s.leader.law, s.leader.speed_margin)),
            follower_ctl: FollowerController::new(
                gains(s.follower.beta, s.follower.lambda, s.follower.m),
                l,
                s.formation.d_star,
                s.formation.alpha_star,
                s.follower.singular_threshold,
            )
            .with_limit(input_limit(s, s.follower.law, s.follower.speed_margin))
            .with_governor(s.follower.law.governs().then(|| {
                Governor::new(l, s.formation.d_star, s.formation.alpha_star, s.follower.singular_threshold, 1.0)
            }))
            .with_crossing(s.follower.law.crosses()),
            exact_sensing: PoseSensor::is_exact(&s.measurement),
            sensors: [
                PoseSensor::new(s.measurement.clone(), stream(seed, Stream::LeaderSensing)),
                PoseSensor::new(s.measurement.clone(), stream(seed, Stream::FollowerSensing)),
            ],
            disturbances: [
                Disturbance::new(s.disturbance.leader.clone(), stream(seed, Stream::LeaderDisturbance)),
                Disturbance::new(s.disturbance.follower.clone(), stream(seed, Stream::FollowerDisturbance)),
            ],
            sin_cos: [(0.0, 1.0); 2],
        };
        sim.initial_relative_state().map_err(|_| {
            Error::invalid(
                "leader.pose, follower.pose",
                "the front points coincide at t = 0 (d = 0): the relative state is undefined",
            )
        })?;
        Ok(sim)
    }

    /// N = round(t_final / ts) + 1.
    pub fn n_samples(&self) -> u64 {
        self.n_samples
    }

    fn initial_relative_state(&self) -> Result<RelativeState> {
        let (lp, fp) = (self.leader.pose, self.follower.pose);
        relative_state(front_point(lp, self.l), front_point(fp, self.l), fp.theta, 0.0)
    }

    /// Runs samples k = 0 .. N-1 (the plant is not advanced past the last one), handing each
    /// to `observer`. A run that meets coincident front points or a non-finite value stops
    /// there; the samples before it have been observed and the outcome says why.
    pub fn run<O: Observer>(&mut self, observer: &mut O) -> Outcome {
        for k in 0..self.n_samples {
            let sample = match self.sample(k) {
                Ok(sample) => sample,
                Err(error) => {
                    return Outcome { samples: k, error: Some(error) };
                }
            };
            observer.observe(&sample);
            if k + 1 < self.n_samples {
                self.advance_plants(&sample);
            }
        }
        Outcome { samples: self.n_samples, error: None }
    }

    /// Steps 1-3 of sample k.
    #[inline]
    fn sample(&mut self, k: u64) -> Result<Sample> {
        let t = k as f64 * self.ts;
        let (lp, fp) = (self.leader.pose, self.follower.pose);
        // both headings and the reference phase in one vectorised call (crate::math)
        let (s, c) = sin_cos4([lp.theta, fp.theta, self.reference.phase(t), 0.0]);
        let ((sl, cl), (sf, cf)) = ((s[0], c[0]), (s[1], c[1]));
        self.sin_cos = [(sl, cl), (sf, cf)];
        let leader_front = front_point_sc(lp, self.l, sl, cl);
        let follower_front = front_point_sc(fp, self.l, sf, cf);
        let relative = relative_state_sc(leader_front, follower_front, fp.theta, sf, cf, t)?;
        let reference = self.reference.position_sc(s[2], c[2]);

        let (leader, follower) = if self.exact_sensing {
            (self.leader_ctl.step_sc(lp, sl, cl, reference, self.ts), self.follower_ctl.step(relative, self.ts))
        } else {
            let (ml, mf) = (self.sensors[0].measure(lp), self.sensors[1].measure(fp));
            // each measured heading's sin/cos once, for its front point and what follows
            let ((sml, cml), (smf, cmf)) = (ml.theta.sin_cos(), mf.theta.sin_cos());
            let (mlf, mff) = (front_point_sc(ml, self.l, sml, cml), front_point_sc(mf, self.l, smf, cmf));
            let measured = relative_state_sc(mlf, mff, mf.theta, smf, cmf, t)?;
            (self.leader_ctl.step_sc(ml, sml, cml, reference, self.ts), self.follower_ctl.step(measured, self.ts))
        };
        check_inputs(leader.u, follower.control.u, t)?;
        Ok(Sample {
            k,
            t,
            leader_pose: lp,
            follower_pose: fp,
            reference,
            leader_front,
            follower_front,
            relative,
            e_leader: leader_front - reference,
            e_eta: Vec2::new(relative.d - self.d_star, wrap_angle(relative.alpha - self.alpha_star)),
            leader,
            follower,
        })
    }

    /// Step 4: both robots from t_k to t_k+1 with u_k (and w(t_k)) held.
    #[inline]
    fn advance_plants(&mut self, s: &Sample) {
        let (wl, wf) = (self.disturbances[0].value(s.t), self.disturbances[1].value(s.t));
        let (ul, uf) = (s.leader.u, s.follower.control.u);
        if let (Drive::Kinematic, Drive::Kinematic) = (&self.leader.drive, &self.follower.drive) {
            let poses = [self.leader.pose, self.follower.pose];
            [self.leader.pose, self.follower.pose] =
                advance_unicycle_pair(poses, [ul + wl, uf + wf], self.ts, self.substeps, self.sin_cos);
        } else {
            self.leader.advance(ul, wl, self.ts, self.substeps);
            self.follower.advance(uf, wf, self.ts, self.substeps);
        }
    }
}
