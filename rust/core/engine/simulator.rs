//! The closed loop of docs/model.md's sample order, for a tree of robots (the paper's two:
//! the leader, the root, tracks chi*(t); the follower keeps its leader at (d*, alpha*)).
//! One sample k, at t_k = k Ts:
//! 1. measure every pose (the laws see those of sample k - n with `measurement.latency`
//!    n Ts); compute the front points, each follower's (d, alpha) to its leader, the errors;
//! 2. sigma_k = e_k + beta z_k; u_k from sigma_k and nu_k (robots in tree order, so that a
//!    follower's feed-forward sees the input its leader applies at the same sample, through
//!    the `[link]` where it is not ideal); the input applied is u_k, or u_{k-n} with
//!    `robot.input_delay` n Ts (zero before);
//! 3. the integrators advance: z_{k+1} = z_k + Ts e_k; nu_{k+1} = nu_k + Ts M sign(sigma_k);
//! 4. every robot advances from t_k to t_{k+1} with its applied input held (RK4,
//!    `substeps` steps).
//!
//! The loop is generic over the lane type: `Simulation<f64>` is one run, `Simulation<F64x4>`
//! (`Simulation<F64x8>`) four (eight) runs in lock-step, by the same code. Where lanes
//! diverge (a run stops early, or has fewer samples), masks decide; a stopped lane keeps
//! its final state and its observers stop folding it. Every sample is handed to an [`Observer`] (a full
//! [`crate::engine::record::Record`], the streaming
//! [`crate::engine::metrics::MetricsAccumulator`], or both), so the record and the metrics
//! come from one and the same loop.
//!
//! This module is the loop alone: [`crate::engine::setup`] builds a [`Simulation`] from
//! scenarios (`Simulation::new`) and the controllers it steps.

use crate::error::Error;
use crate::formation::Tree;
use crate::lane::{MAX_LANES, Mask, Real};
use crate::math::sin_cos_many;
use crate::model::controllers::{FollowerController, LeaderController};
use crate::model::delay::{DelayLine, LaneWise};
use crate::model::disturbance::Disturbance;
use crate::model::estimator::{Motion, RelativeEkf};
use crate::model::kinematics::{Heading, Pose, V2, front_point, is_finite2};
use crate::model::link::Link;
use crate::model::onboard::RangeBearing;
use crate::model::plant::{StageScratch, advance_unicycles};
use crate::model::reference::Reference;
use crate::model::relative_state::{COINCIDENT_DISTANCE, RelativeState, leader_term, relative_state};
use crate::model::safety::{SafetyFilter, shield};
use crate::model::sensing::{PoseSensor, measure};
use crate::model::wheels::{WheelDrive, WheelStages, advance_all as advance_wheels};

/// What one robot did at one sample, in every lane. Poses, front points and the errors are
/// the *true* ones; u, sigma, nu, det_b are what its controller computed from its
/// measurements (identical with exact sensing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotSample<R: Real> {
    pub pose: Pose<R>,
    /// the pose its controller saw (the true one with exact sensing)
    pub measured: Pose<R>,
    /// chi [m]
    pub front: V2<R>,
    /// the root: chi - chi* [m]; a follower: (d - d*, wrap(alpha - alpha*)) [m, rad]
    pub e: V2<R>,
    /// u_k = (v [m/s], omega [rad/s]), held over [t_k, t_k+1)
    pub u: V2<R>,
    pub sigma: V2<R>,
    /// nu_k, the value used at k
    pub nu: V2<R>,
    /// a follower's true distance to its leader's front point [m] (NaN for the root)
    pub d: R,
    /// a follower's true alpha [rad] (NaN for the root)
    pub alpha: R,
    /// det B the follower's controller saw (NaN for the root)
    pub det_b: R,
    /// lanes where the follower's singularity policy acted (never for the root)
    pub singular: R::Mask,
    /// lanes where the safety filter changed the law's command (docs/safety.md)
    pub safety_active: R::Mask,
    /// lanes where no command met every barrier within the wheels' limit: the robot braked
    pub safety_infeasible: R::Mask,
    /// a follower with feed-forward: its leader's input u_L [m/s, rad/s] as its law used it
    /// (received through `[link]`, held or extrapolated; zero before the first message);
    /// zero for the root and for a follower without feed-forward
    pub u_received: V2<R>,
    /// lanes where a message of its leader arrived at this sample (every sample with an
    /// ideal link; never without feed-forward)
    pub link_received: R::Mask,
    /// a follower's d [m] and alpha [rad] as its law used them (from the measured poses, or
    /// its onboard sensor's; NaN for the root)
    pub measured_d: R,
    pub measured_alpha: R,
    /// lanes where its law got a new measurement at this sample: every sample with motion
    /// capture (the root's too); with an onboard sensor, where one reached it (`[sensor]`)
    pub measurement_valid: R::Mask,
}

impl<R: Real> RobotSample<R> {
    pub(crate) fn empty() -> Self {
        let nan = R::splat(f64::NAN);
        RobotSample {
            pose: Pose::new(nan, nan, nan),
            measured: Pose::new(nan, nan, nan),
            front: V2::new(nan, nan),
            e: V2::new(nan, nan),
            u: V2::zeros(),
            sigma: V2::zeros(),
            nu: V2::zeros(),
            d: nan,
            alpha: nan,
            det_b: nan,
            singular: R::Mask::splat(false),
            safety_active: R::Mask::splat(false),
            safety_infeasible: R::Mask::splat(false),
            u_received: V2::zeros(),
            link_received: R::Mask::splat(false),
            measured_d: nan,
            measured_alpha: nan,
            measurement_valid: R::Mask::splat(true),
        }
    }
}

/// Everything known at one sample k.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a, R: Real> {
    pub k: u64,
    /// t_k [s]
    pub t: R,
    /// chi*(t_k) [m]
    pub reference: V2<R>,
    /// in tree order: the root first, every follower after its leader
    pub robots: &'a [RobotSample<R>],
}

/// Receives every sample of a run, in order, with the lanes still running.
pub trait Observer<R: Real> {
    fn observe(&mut self, sample: &Sample<'_, R>, live: R::Mask);
}

impl<R: Real, A: Observer<R>, B: Observer<R>> Observer<R> for (A, B) {
    #[inline(always)]
    fn observe(&mut self, sample: &Sample<'_, R>, live: R::Mask) {
        self.0.observe(sample, live);
        self.1.observe(sample, live);
    }
}

/// A run asks whether to stop every this many samples (about a millisecond of one run).
pub const CANCEL_INTERVAL: u64 = 8192;

/// How one run ended: `samples` observed, and the error that stopped it early, if any.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub samples: u64,
    pub error: Option<Error>,
}

/// A robot's controller and where it takes its error from.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotLaw<R: Real> {
    /// the root: tracks chi*(t)
    Root(LeaderController<R>),
    /// keeps `leader`'s front point at (d*, alpha*)
    Follower { leader: usize, controller: FollowerController<R> },
}

/// One robot of the loop: its law, filter, pose, sensors and disturbance (fields visible to
/// [`crate::engine::setup`], which builds them).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Robot<R: Real> {
    /// the possessive used in messages ("the leader's", "robot f1's")
    pub(super) possessive: String,
    pub(super) law: RobotLaw<R>,
    /// the safety filter on its command, if it has one on
    pub(super) safety: Option<SafetyFilter<R>>,
    pub(super) pose: Pose<R>,
    /// one per lane; empty where every lane senses exactly
    pub(super) sensors: Vec<PoseSensor>,
    /// what its law saw (pose, heading, front point), for the measurement latency (None
    /// where every lane's is 0)
    pub(super) latency: Option<DelayLine<Seen<R>>>,
    /// its commands, for the input delay (None where every lane's is 0)
    pub(super) input_delay: Option<DelayLine<V2<R>>>,
    /// a follower with feed-forward: the link from its leader, one per lane (empty where
    /// every lane's is ideal)
    pub(super) links: Vec<Link>,
    /// a follower with an onboard sensor of its leader (`[sensor]`), one per lane (empty
    /// with motion capture)
    pub(super) onboard: Vec<RangeBearing>,
    /// its filter of the onboard measurements, one per lane (empty without one)
    pub(super) ekf: Vec<RelativeEkf>,
    pub(super) disturbance: Disturbance<R>,
}

/// What a robot's controller works from at a sample (the measured pose, its heading, its
/// front point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Seen<R: Real> {
    pub(super) pose: Pose<R>,
    pub(super) heading: Heading<R>,
    pub(super) front: V2<R>,
}

impl<R: Real> LaneWise for Seen<R> {
    #[inline(always)]
    fn gather(f: impl Fn(usize) -> Self) -> Self {
        Seen {
            pose: Pose::gather(|j| f(j).pose),
            heading: Heading {
                sin: R::from_lanes(|j| f(j).heading.sin.lane(j)),
                cos: R::from_lanes(|j| f(j).heading.cos.lane(j)),
            },
            front: V2::gather(|j| f(j).front),
        }
    }
}

/// A closed loop set up from one scenario per lane (`Simulation::new`, in
/// [`crate::engine::setup`]).
#[derive(Debug, Clone)]
pub struct Simulation<R: Real> {
    pub(super) l: R,
    pub(super) ts: R,
    pub(super) substeps: u32,
    pub(super) n_samples: [u64; MAX_LANES],
    pub(super) reference: Reference<R>,
    pub(super) robots: Vec<Robot<R>>,
    pub(super) tree: Tree,
    /// whether every robot is an ideal unicycle (then their RK4 trigonometry goes together)
    pub(super) kinematic: bool,
    /// whether some lane's sensing is not exact
    pub(super) sensing: bool,
    /// whether some lane's laws see poses of an earlier sample (`measurement.latency`)
    pub(super) delayed: bool,
    pub(super) samples: Vec<RobotSample<R>>,
    pub(super) seen: Vec<Seen<R>>,
    pub(super) angles: Vec<R>,
    pub(super) trig: Vec<(R, R)>,
    pub(super) headings: Vec<Heading<R>>,
    /// each follower's (true, measured) relative state at this sample
    pub(super) relatives: Vec<(RelativeState<R>, RelativeState<R>)>,
    pub(super) poses: Vec<Pose<R>>,
    pub(super) inputs: Vec<V2<R>>,
    pub(super) disturbances: Vec<V2<R>>,
    pub(super) stage: StageScratch<R>,
    /// each robot's wheels, PI loops and encoders (empty on the kinematic plant)
    pub(super) wheels: Vec<WheelDrive<R>>,
    pub(super) wheel_stages: Vec<WheelStages<R>>,
    /// each robot's input applied over [t_k, t_k+1): u_k, or an earlier one with an input delay
    pub(super) applied: Vec<V2<R>>,
}

impl<R: Real> Simulation<R> {
    /// The robots' names, leaders and depths (the same in every lane).
    pub fn tree(&self) -> &Tree {
        &self.tree
    }

    /// N = round(t_final / ts) + 1 of lane j.
    pub fn n_samples(&self, j: usize) -> u64 {
        self.n_samples[j]
    }

    /// Runs samples k = 0 .. N-1 of every lane (the plant is not advanced past a lane's
    /// last one), handing each to `observer`. A lane that meets coincident front points or
    /// a non-finite value stops there: the samples before it have been observed and its
    /// outcome says why. `cancel` is asked every [`CANCEL_INTERVAL`] samples; when it says
    /// so, every lane still running stops with [`Error::Interrupted`]. Returns one outcome
    /// per lane.
    #[inline(always)]
    pub fn run<O: Observer<R>>(&mut self, observer: &mut O, cancel: &dyn Fn() -> bool) -> Vec<Outcome> {
        let mut outcomes: Vec<Outcome> =
            (0..R::LANES).map(|j| Outcome { samples: self.n_samples[j], error: None }).collect();
        let mut live = R::Mask::from_lanes(|j| self.n_samples[j] > 0);
        let last = self.n_samples[..R::LANES].iter().copied().max().unwrap_or(0);
        for k in 0..last {
            let t = R::splat(k as f64) * self.ts;
            if k % CANCEL_INTERVAL == CANCEL_INTERVAL - 1 && cancel() {
                for (j, outcome) in outcomes.iter_mut().enumerate() {
                    if live.lane(j) {
                        *outcome = Outcome { samples: k, error: Some(Error::Interrupted { t: t.lane(j) }) };
                    }
                }
                break;
            }
            let reference = self.sample(k, t);
            let stopped = live & self.stops();
            if stopped.any() {
                for (j, outcome) in outcomes.iter_mut().enumerate() {
                    if stopped.lane(j) {
                        *outcome = Outcome { samples: k, error: Some(self.error(j, t.lane(j))) };
                    }
                }
                live = live & !stopped;
            }
            if !live.any() {
                break;
            }
            observer.observe(&Sample { k, t, reference, robots: &self.samples }, live);
            live = live & R::Mask::from_lanes(|j| k + 1 < self.n_samples[j]);
            if !live.any() {
                break;
            }
            self.advance(t, live);
        }
        outcomes
    }

    /// Steps 1-3 of sample k at t: fills `self.samples`; returns chi*(t).
    #[inline(always)]
    fn sample(&mut self, k: u64, t: R) -> V2<R> {
        let n = self.robots.len();
        // every heading and the reference phase in one call
        for (angle, robot) in self.angles.iter_mut().zip(&self.robots) {
            *angle = robot.pose.theta;
        }
        self.angles[n] = self.reference.phase(t);
        sin_cos_many(&self.angles, &mut self.trig);
        let phase = Heading::from_pair(self.trig[n]);
        let reference = self.reference.position(phase);
        for i in 0..n {
            let (pose, heading) = (self.robots[i].pose, Heading::from_pair(self.trig[i]));
            self.headings[i] = heading;
            self.seen[i] = Seen { pose, heading, front: front_point(pose, self.l, heading) };
            self.samples[i].pose = pose;
            self.samples[i].front = self.seen[i].front;
        }
        if self.sensing {
            for (robot, seen) in self.robots.iter_mut().zip(self.seen.iter_mut()) {
                seen.pose = measure(&mut robot.sensors, robot.pose);
            }
            self.see_measured();
        }
        if self.delayed {
            // what a law saw n samples ago, heading and front point included (computed then
            // by the same functions, so the same bits as computing them again now)
            for (robot, seen) in self.robots.iter_mut().zip(self.seen.iter_mut()) {
                if let Some(line) = &mut robot.latency {
                    line.push(k, *seen);
                    *seen = line.held(k);
                }
            }
        }
        for (sample, seen) in self.samples.iter_mut().zip(&self.seen) {
            sample.measured = seen.pose;
        }
        for order in 0..n {
            let i = self.tree.order[order];
            self.control(i, k, reference, phase);
        }
        reference
    }

    /// Every robot's heading and front point from its measured pose.
    #[inline(always)]
    fn see_measured(&mut self) {
        for (angle, seen) in self.angles.iter_mut().zip(&self.seen) {
            *angle = seen.pose.theta;
        }
        let n = self.robots.len();
        sin_cos_many(&self.angles[..n], &mut self.trig[..n]);
        for (seen, &pair) in self.seen.iter_mut().zip(&self.trig[..n]) {
            seen.heading = Heading::from_pair(pair);
            seen.front = front_point(seen.pose, self.l, seen.heading);
        }
    }

    /// What follower i knows at sample k of its leader p's input: the input p applies,
    /// through the link (`[link]`) where it is not ideal; and the lanes where a message
    /// arrived.
    #[inline(always)]
    fn leader_input(&mut self, i: usize, p: usize, k: u64) -> (V2<R>, R::Mask) {
        let sent = self.applied[p];
        let links = &mut self.robots[i].links;
        if links.is_empty() {
            return (sent, R::Mask::splat(true));
        }
        let mut got = [[0.0; 2]; MAX_LANES];
        let mut fresh = [false; MAX_LANES];
        for (j, link) in links.iter_mut().enumerate().take(R::LANES) {
            let received = link.step(k, [sent[0].lane(j), sent[1].lane(j)]);
            (got[j], fresh[j]) = (received.u, received.fresh);
        }
        (V2::new(R::from_lanes(|j| got[j][0]), R::from_lanes(|j| got[j][1])), R::Mask::from_lanes(|j| fresh[j]))
    }

    /// Robot i's controller at sample k (its leader's input is already in `applied`), its
    /// command through its safety filter, if it has one, against every robot's measured
    /// pose; then the input it applies (`robot.input_delay`).
    #[inline(always)]
    fn control(&mut self, i: usize, k: u64, reference: V2<R>, phase: Heading<R>) {
        let (ts, l) = (self.ts, self.l);
        let seen = self.seen[i];
        let (leader_u, link_received) = match self.robots[i].law {
            RobotLaw::Follower { leader, ref controller } if controller.feedforward => self.leader_input(i, leader, k),
            _ => (V2::zeros(), R::Mask::splat(false)),
        };
        (self.samples[i].u_received, self.samples[i].link_received) = (leader_u, link_received);
        let inexact = self.sensing || self.delayed;
        let robot = &mut self.robots[i];
        let mut flags = (R::Mask::splat(false), R::Mask::splat(false));
        let everyone = self.seen.iter().map(|s| s.pose);
        let shield = shield(robot.safety, seen.pose, seen.heading, everyone, i, &mut flags);
        match &mut robot.law {
            RobotLaw::Root(c) => {
                let rate = if c.feedforward { self.reference.velocity(phase) } else { V2::zeros() };
                let step = c.step_shielded(seen.pose, seen.heading, reference, rate, ts, shield);
                let s = &mut self.samples[i];
                (s.e, s.u, s.sigma, s.nu) = (s.front - reference, step.u, step.sigma, step.nu);
            }
            RobotLaw::Follower { leader, controller } => {
                let p = *leader;
                let by = self.seen[p];
                let from_poses = relative_state(by.front, seen.front, seen.pose.theta, seen.heading);
                let truth = if inexact {
                    let own = &self.samples[i];
                    relative_state(self.samples[p].front, own.front, own.pose.theta, self.headings[i])
                } else {
                    from_poses
                };
                let measured = if robot.onboard.is_empty() {
                    from_poses
                } else {
                    let motion = (self.applied[i], leader_u, (seen.pose.theta, by.pose.theta));
                    let (reading, fresh) = onboard_reading(&mut robot.onboard, &mut robot.ekf, k, truth, motion);
                    self.samples[i].measurement_valid = fresh;
                    reading
                };
                let leader_term = if controller.feedforward {
                    leader_term(measured, seen.pose.theta, by.pose.theta, leader_u, l)
                } else {
                    V2::zeros()
                };
                let step = controller.step_shielded(measured, leader_term, ts, shield);
                let e = controller.error(truth);
                let s = &mut self.samples[i];
                (s.e, s.u, s.sigma, s.nu) = (e, step.control.u, step.control.sigma, step.control.nu);
                (s.d, s.alpha, s.det_b, s.singular) = (truth.d, truth.alpha, step.det_b, step.singular);
                (s.measured_d, s.measured_alpha) = (measured.d, measured.alpha);
                self.relatives[i] = (truth, measured);
            }
        }
        (self.samples[i].safety_active, self.samples[i].safety_infeasible) = flags;
        let u = self.samples[i].u;
        self.applied[i] = match &mut robot.input_delay {
            None => u,
            Some(line) => {
                line.push(k, u);
                line.delayed(k, V2::zeros())
            }
        };
    }

    /// The lanes whose run cannot go on at this sample: a follower's (d, alpha), true or
    /// measured, is undefined, or an input is not finite.
    #[inline(always)]
    fn stops(&self) -> R::Mask {
        let mut stop = R::Mask::splat(false);
        for (robot, (truth, measured)) in self.robots.iter().zip(&self.relatives) {
            if matches!(robot.law, RobotLaw::Follower { .. }) {
                stop = stop | truth.undefined() | measured.undefined();
            }
        }
        for s in &self.samples {
            stop = stop | !is_finite2(s.u);
        }
        stop
    }

    /// Why lane j stopped at t [s]: the first broken condition, in the order of [`Self::stops`].
    fn error(&self, j: usize, t: f64) -> Error {
        let followers =
            || self.robots.iter().zip(&self.relatives).filter(|(r, _)| matches!(r.law, RobotLaw::Follower { .. }));
        let distance = |d: f64| {
            if d.is_nan() {
                Some(Error::NonFinite { quantity: "the distance between the front points".into(), t })
            } else if d < COINCIDENT_DISTANCE {
                Some(Error::CoincidentFrontPoints { t, d })
            } else {
                None
            }
        };
        followers()
            .find_map(|(_, (truth, _))| distance(truth.d.lane(j)))
            .or_else(|| followers().find_map(|(_, (_, measured))| distance(measured.d.lane(j))))
            .or_else(|| {
                self.robots.iter().zip(&self.samples).find_map(|(robot, s)| {
                    let u = [s.u[0].lane(j), s.u[1].lane(j)];
                    (!(u[0].is_finite() && u[1].is_finite()))
                        .then(|| Error::NonFinite { quantity: format!("{} input", robot.possessive), t })
                })
            })
            .unwrap_or(Error::NonFinite { quantity: "a value".into(), t })
    }

    /// Step 4: every robot from t_k to t_k+1 with u_k (and its disturbance w(t_k)) held; the
    /// lanes not in `live` keep their poses.
    #[inline(always)]
    fn advance(&mut self, t: R, live: R::Mask) {
        let n = self.robots.len();
        for i in 0..n {
            let robot = &mut self.robots[i];
            let w = robot.disturbance.value(t);
            self.poses[i] = robot.pose;
            self.disturbances[i] = w;
            self.inputs[i] = self.applied[i] + w;
        }
        if self.kinematic {
            advance_unicycles(
                &mut self.poses,
                &self.inputs,
                self.ts,
                self.substeps,
                &mut self.headings,
                &mut self.stage,
            );
        } else {
            advance_wheels(
                &mut self.wheels,
                &mut self.poses,
                &self.headings,
                &self.applied,
                &self.disturbances,
                self.ts,
                self.substeps,
                &mut self.wheel_stages,
            );
        }
        let frozen = !live.all();
        for (robot, &pose) in self.robots.iter_mut().zip(&self.poses) {
            robot.pose = if frozen { Pose::select(live, pose, robot.pose) } else { pose };
        }
    }
}

/// A follower's onboard sensor at sample k and, with one, its filter: what its law uses (the
/// held measurement or the filter's estimate; the target before the first measurement) and
/// the lanes where a new measurement reached it. `motion` is what the filter needs of what
/// moved (d, alpha): the input applied at the sample before (`applied` still holds it), this
/// sample's leader input as received and both headings as the law sees them. Kept out of
/// line: inlined, or with a call after the law, the motion-capture loop on AVX-512 ran 5-10%
/// slower (criterion, networks/paper_200_runs/ideal).
#[inline(never)]
fn onboard_reading<R: Real>(
    sensors: &mut [RangeBearing],
    filters: &mut [RelativeEkf],
    k: u64,
    truth: RelativeState<R>,
    motion: (V2<R>, V2<R>, (R, R)),
) -> (RelativeState<R>, R::Mask) {
    let (applied_before, leader_u, (theta_f, theta_l)) = motion;
    let mut got = [(0.0, 0.0); MAX_LANES];
    let mut fresh = [false; MAX_LANES];
    for (j, sensor) in sensors.iter_mut().enumerate().take(R::LANES) {
        let reading = sensor.step(k, truth.d.lane(j), truth.alpha.lane(j));
        got[j] = (reading.d, reading.alpha);
        fresh[j] = reading.fresh;
        if let Some(ekf) = filters.get_mut(j) {
            let now = Motion {
                u_follower: [0.0; 2], // applied after the law: given at the next sample
                u_leader: [leader_u[0].lane(j), leader_u[1].lane(j)],
                theta_follower: theta_f.lane(j),
                theta_leader: theta_l.lane(j),
            };
            let before = [applied_before[0].lane(j), applied_before[1].lane(j)];
            got[j] = ekf.at_sample(before, now, reading.fresh.then_some(got[j]));
        }
    }
    (RelativeState::new(R::from_lanes(|j| got[j].0), R::from_lanes(|j| got[j].1)), R::Mask::from_lanes(|j| fresh[j]))
}
