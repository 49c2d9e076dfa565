//! The controllers outside lfsmc's own loop (docs/integration.md): a scenario's leader and
//! follower controllers as objects that take a measurement and return a command, one `step`
//! per sample, stepped by whoever runs the loop (a robot, another simulator, a python-control
//! model). They are the core's [`LeaderController`] and [`FollowerController`], built by the
//! same functions as the simulator's and advanced by their own `step`: nothing of a law is
//! computed here. This module only converts, validates (before a step, so a refused input
//! leaves the integrators untouched) and remembers what the last step computed.
//!
//! A step never hands out a command that is not finite: its arguments are checked against
//! the model's bounds (finite numbers; headings and the reference's phase within
//! [`MAX_HEADING`], where sin and cos keep their meaning), and the step is computed on a
//! copy of the controller, kept only where its command and its advanced integrators are
//! finite. Otherwise the refusal names the argument that made them so (the state, `dt`, the
//! measurement), and nothing changes. `step(..., commit=False)` holds the step until
//! `commit_step()`, so that a formation checks every robot's step before it changes any.
//!
//! Also here, for the adapters: the core's RK4 unicycle plant of the simulator
//! ([`advance_unicycles`]) and the core's metrics of a record made elsewhere
//! ([`record_metrics`]).

use lfsmc_core::engine::metrics::MetricsAccumulator;
use lfsmc_core::engine::record::{FIELDS, ROW, offsets};
use lfsmc_core::engine::setup::{RobotSetup, follower_controller, leader_controller, robot_setup};
use lfsmc_core::engine::simulator::{Observer, RobotLaw, RobotSample, Sample};
use lfsmc_core::math::wrap_angle;
use lfsmc_core::model::controllers::{ControlStep, FollowerController, LeaderController};
use lfsmc_core::model::governor::{DIRECT, LONG, UNDER};
use lfsmc_core::model::kinematics::{Heading, Pose, V2, Vec2, front_point};
use lfsmc_core::model::plant::{StageScratch, advance_unicycles as core_advance_unicycles};
use lfsmc_core::model::reference::Reference;
use lfsmc_core::model::relative_state::{COINCIDENT_DISTANCE, RelativeState, leader_term, relative_state};
use lfsmc_core::model::safety::{SafetyFilter, SafetyFlags, shield};
use lfsmc_core::model::wheels::wheel_speeds as core_wheel_speeds;
use lfsmc_core::scenario::MAX_HEADING;
use lfsmc_core::scenario::MAX_SUBSTEPS;
use lfsmc_core::scenario::schema::fmt_float;
use lfsmc_core::{Error, Scenario};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{ScenarioError, to_py};
use crate::scenario::PyScenario;

/// The one-line refusal of an argument: `name: must be rule (got value)`.
fn refuse(name: &str, rule: &str, got: &Bound<'_, PyAny>) -> PyErr {
    ScenarioError::new_err(format!("{name}: must be {rule} (got {})", crate::scenario::show(got)))
}

/// A finite number.
fn number(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    match obj.extract::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(refuse(name, "a finite number", obj)),
    }
}

/// N finite numbers: a sequence of N numbers, or a float64 numpy array of shape (N,) or
/// (N, 1) (IR-SIM's state column).
fn numbers<const N: usize>(obj: &Bound<'_, PyAny>, name: &str, what: &str) -> PyResult<[f64; N]> {
    let values = if let Ok(array) = obj.cast::<PyArrayDyn<f64>>() {
        let shape = array.shape();
        let fits = matches!(shape, [n] if *n == N) || matches!(shape, [n, 1] if *n == N);
        let read = array.try_readonly().ok().filter(|_| fits);
        read.and_then(|r| r.as_array().iter().copied().collect::<Vec<_>>().try_into().ok())
    } else {
        obj.extract::<[f64; N]>().ok()
    };
    match values {
        Some(v) if v.iter().all(|x| x.is_finite()) => Ok(v),
        Some(v) => {
            let i = v.iter().position(|x| !x.is_finite()).unwrap_or(0);
            Err(ScenarioError::new_err(format!("{name}[{i}]: must be finite (got {})", python_repr(v[i]))))
        }
        None => Err(refuse(name, &format!("{N} finite numbers ({what})"), obj)),
    }
}

/// A non-finite float as Python writes it (nan, inf, -inf), others as Rust's `{:?}`.
fn python_repr(x: f64) -> String {
    match x {
        x if x.is_nan() => "nan".into(),
        f64::INFINITY => "inf".into(),
        f64::NEG_INFINITY => "-inf".into(),
        x => format!("{x:?}"),
    }
}

/// A measured pose: three finite numbers, the heading within the model's bound on angles.
fn pose_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Pose> {
    let pose = numbers::<3>(obj, name, "x [m], y [m], theta [rad]")?;
    if pose[2].abs() > MAX_HEADING {
        return Err(ScenarioError::new_err(format!(
            "{name}[2]: must be a heading within +-{MAX_HEADING:e} rad, the model's bound on angles (got {})",
            python_repr(pose[2])
        )));
    }
    Ok(Pose::from_array(pose))
}

fn finite2(v: Vec2) -> bool {
    v[0].is_finite() && v[1].is_finite()
}

fn show2(v: Vec2) -> String {
    format!("[{}, {}]", fmt_float(v[0]), fmt_float(v[1]))
}

/// The refusal of a step whose command, advanced integrators or next command (from them, at
/// the same measurement) would not be finite, naming the argument that made them so:
/// `state` where the command from the same measurement with the integrators at zero is
/// finite (`zero_state`), `dt` where only the advance overflows, else `measured` (the
/// measurement's arguments).
fn non_finite(u: Vec2, z: Vec2, nu: Vec2, state: (Vec2, Vec2), zero_state: Vec2, dt: f64, measured: &str) -> PyErr {
    let text = if !finite2(u) && finite2(zero_state) {
        format!(
            "state: the integrators z = {}, nu = {} give a command that is not finite ({}) at this measurement: set a \
             smaller state or reset()",
            show2(state.0),
            show2(state.1),
            show2(u)
        )
    } else if !finite2(u) {
        format!("{measured}: give a command that is not finite ({}) with these gains", show2(u))
    } else {
        format!(
            "dt: must keep the integrators and the next command finite (got {} s: z would be {}, nu {})",
            fmt_float(dt),
            show2(z),
            show2(nu)
        )
    };
    ScenarioError::new_err(format!("{text}; the state is unchanged"))
}

fn input_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec2> {
    numbers::<2>(obj, name, "v [m/s], omega [rad/s]").map(Vec2::from)
}

/// The period the integrators advance by: `dt` [s] (finite, >= 0), or the scenario's Ts.
fn period(dt: Option<&Bound<'_, PyAny>>, ts: f64) -> PyResult<f64> {
    match dt {
        None => Ok(ts),
        Some(obj) if obj.is_none() => Ok(ts),
        Some(obj) => match obj.extract::<f64>() {
            Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
            _ => Err(refuse("dt", "a finite number >= 0 [s]", obj)),
        },
    }
}

/// Every robot's law and safety filter of a scenario, from its one check (`robot_setup`).
fn setup_of(s: &Scenario) -> PyResult<RobotSetup> {
    robot_setup(s).map_err(to_py)
}

/// `robot`, refused with one line where the scenario has fewer robots.
fn robot_index(robots: usize, robot: usize) -> PyResult<usize> {
    if robot >= robots {
        return Err(ScenarioError::new_err(format!(
            "robot: must be the index of a robot of the scenario, 0 to {} (got {robot})",
            robots - 1
        )));
    }
    Ok(robot)
}

/// Robot `robot`'s law (in the scenario's order).
fn robot_law(setup: &RobotSetup, robot: usize) -> PyResult<RobotLaw<f64>> {
    Ok(setup.laws[robot_index(setup.laws.len(), robot)?].clone())
}

/// Robot `robot`'s safety filter where the scenario turns it on.
fn enabled_filter(setup: &RobotSetup, robot: usize) -> Option<SafetyFilter<f64>> {
    setup.filters.get(robot).and_then(|&(filter, on)| on.then_some(filter))
}

/// The other robots' measured poses: M rows of (x, y, theta), finite.
fn poses_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Pose>> {
    let rows: Vec<[f64; 3]> =
        obj.extract().map_err(|_| refuse(name, "rows of 3 finite numbers (x [m], y [m], theta [rad])", obj))?;
    for (i, row) in rows.iter().enumerate() {
        if let Some(c) = row.iter().position(|x| !x.is_finite()) {
            return Err(ScenarioError::new_err(format!(
                "{name}[{i}, {c}]: must be finite (got {})",
                python_repr(row[c])
            )));
        }
    }
    Ok(rows.into_iter().map(Pose::from_array).collect())
}

/// A last step's `safety_active` and `safety_infeasible`.
fn safety_items(d: &Bound<'_, PyDict>, (active, infeasible): SafetyFlags<f64>) -> PyResult<()> {
    d.set_item("safety_active", active)?;
    d.set_item("safety_infeasible", infeasible)
}

fn pair(py: Python<'_>, v: Vec2) -> Bound<'_, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

/// What a leader's step computed.
#[derive(Debug, Clone, Copy)]
struct LeaderLast {
    safety: SafetyFlags<f64>,
    t: f64,
    dt: f64,
    reference: Vec2,
    front: Vec2,
    control: ControlStep,
}

/// The leader's controller of a scenario, stepped from outside: ``step(t, pose)`` returns
/// u_k = (v, omega) from the measured pose and chi*(t), then its integrators advance by
/// ``dt`` (the scenario's Ts unless given).
#[pyclass(name = "LeaderController", module = "lfsmc._lfsmc", subclass)]
#[derive(Debug, Clone)]
pub struct PyLeader {
    controller: LeaderController,
    initial: LeaderController,
    /// its safety filter, where the scenario turns it on
    safety: Option<SafetyFilter<f64>>,
    reference: Reference,
    ts: f64,
    wheel_radius: f64,
    wheelbase: f64,
    last: Option<LeaderLast>,
    /// a step made with ``commit=False``, until ``commit_step`` or ``discard_step``
    pending: Option<(LeaderController, LeaderLast)>,
}

#[pymethods]
impl PyLeader {
    /// The leader's controller of a scenario (``lfsmc._lfsmc.Scenario``), at t = 0
    /// (z = nu = 0): the pair's leader, or with ``robot`` (an index in the scenario's order)
    /// that robot's, which must be the root. Raises ScenarioError for an invalid scenario.
    #[new]
    #[pyo3(signature = (scenario, robot = None))]
    fn new(scenario: &Bound<'_, PyScenario>, robot: Option<usize>) -> PyResult<Self> {
        let s = &scenario.get().inner;
        let setup = setup_of(s)?;
        let safety = enabled_filter(&setup, robot.unwrap_or(0));
        let controller = match robot {
            None => leader_controller::<f64>(&[s]),
            Some(i) => match robot_law(&setup, i)? {
                RobotLaw::Root(c) => c,
                RobotLaw::Follower { .. } => {
                    return Err(ScenarioError::new_err(format!(
                        "robot: must be the root of the formation (got {i}, a follower)"
                    )));
                }
            },
        };
        let r = &s.reference;
        let reference = Reference { kind: r.kind, center: Vec2::from(r.center), radius: r.radius, omega: r.omega };
        Ok(PyLeader {
            controller,
            initial: controller,
            safety,
            reference,
            ts: s.sim.ts,
            wheel_radius: s.robot.wheel_radius,
            wheelbase: s.robot.wheelbase,
            last: None,
            pending: None,
        })
    }

    /// One sample: u_k = (v [m/s], omega [rad/s]) from the measured pose (x, y, theta) at t
    /// [s]; then z and nu advance by ``dt`` [s] (default: the scenario's Ts; 0 computes
    /// without advancing). Where the scenario turns the robot's safety filter on, ``others``
    /// (the other robots' measured poses, M rows of x, y, theta) filters the command as
    /// lfsmc's loop does, the integrators held while it acts; without ``others`` the law's
    /// command is returned. Raises ScenarioError (the state untouched) for a malformed or
    /// non-finite argument, a t whose reference phase omega t lies beyond +-MAX_HEADING, and
    /// a step whose command or advanced integrators would not be finite (naming the
    /// argument that makes them so). With ``commit=False`` the step is held, not made, until
    /// :meth:`commit_step` (:meth:`discard_step` drops it).
    #[pyo3(signature = (t, pose, dt = None, others = None, commit = true))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        pose: &Bound<'py, PyAny>,
        dt: Option<&Bound<'py, PyAny>>,
        others: Option<&Bound<'py, PyAny>>,
        commit: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.pending = None;
        let t = self.time(t)?;
        let pose = pose_arg(pose, "pose")?;
        let dt = period(dt, self.ts)?;
        let others = match others.filter(|o| !o.is_none()) {
            Some(o) => poses_arg(o, "others")?,
            None => Vec::new(),
        };
        let heading = Heading::of(pose.theta);
        let (chi_star, rate) = self.reference_at(t);
        let mut safety = (false, false);
        let guard = shield(self.safety, pose, heading, others.iter().copied(), usize::MAX, &mut safety);
        let mut trial = self.controller;
        let control = trial.step_shielded(pose, heading, chi_star, rate, dt, guard);
        let (z, nu) = (trial.surface.z, trial.surface.nu);
        let mut probe = trial; // the next command, from the advanced state at this measurement
        let next = probe.step(pose, heading, chi_star, rate, 0.0).u;
        if !(finite2(control.u) && finite2(z) && finite2(nu) && finite2(next)) {
            let mut zero = self.controller;
            (zero.surface.z, zero.surface.nu) = (Vec2::zeros(), Vec2::zeros());
            let at_zero = zero.step(pose, heading, chi_star, rate, 0.0).u;
            let state = (self.controller.surface.z, self.controller.surface.nu);
            return Err(non_finite(control.u, z, nu, state, at_zero, dt, "t, pose"));
        }
        let front = front_point(pose, self.controller.l, heading);
        let last = LeaderLast { safety, t, dt, reference: chi_star, front, control };
        if commit {
            (self.controller, self.last) = (trial, Some(last));
        } else {
            self.pending = Some((trial, last));
        }
        Ok(pair(py, control.u))
    }

    /// Makes the step held by ``step(..., commit=False)``; ScenarioError where none is held.
    fn commit_step(&mut self) -> PyResult<()> {
        commit_held(&mut self.pending, &mut self.controller, &mut self.last)
    }

    /// Drops the step held by ``step(..., commit=False)``, if any.
    fn discard_step(&mut self) {
        self.pending = None;
    }

    /// chi*(t) [m], the reference the step at t tracks.
    fn reference<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t = self.time(t)?;
        Ok(pair(py, self.reference_at(t).0))
    }

    /// Back to the state at t = 0: z = nu = 0, no last step.
    fn reset(&mut self) {
        self.controller = self.initial;
        (self.last, self.pending) = (None, None);
    }

    /// The integrators: ``{"z": (2,), "nu": (2,)}`` (copies).
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, self.controller.surface.z, self.controller.surface.nu, None)
    }

    /// Sets the integrators from a dict as :meth:`get_state` returns; raises ScenarioError
    /// (the state untouched) for a missing key or a non-finite value.
    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let (z, nu, _) = parse_state(state, false)?;
        (self.controller.surface.z, self.controller.surface.nu) = (z, nu);
        self.pending = None;
        Ok(())
    }

    /// What the last step computed, as a dict (None before the first step): t, dt, e
    /// (chi_L - chi*), sigma, nu (nu_k, the value used), u, reference (chi*), front (chi_L).
    fn last_step<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(last) = &self.last else { return Ok(None) };
        let d = control_dict(py, last.t, last.dt, &last.control)?;
        d.set_item("reference", pair(py, last.reference))?;
        d.set_item("front", pair(py, last.front))?;
        safety_items(&d, last.safety)?;
        Ok(Some(d))
    }

    /// (right, left) wheel speeds [rad/s] of an input (v, omega) for the scenario's
    /// wheel_radius and wheelbase.
    fn wheel_speeds<'py>(&self, py: Python<'py>, u: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let u = input_arg(u, "u")?;
        Ok(PyArray1::from_slice(py, &core_wheel_speeds(u, self.wheel_radius, self.wheelbase)))
    }

    /// The scenario's sampling period Ts [s].
    #[getter]
    fn ts(&self) -> f64 {
        self.ts
    }

    /// Whether the law adds A_l^-1 chi*' (leader.feedforward).
    #[getter]
    fn feedforward(&self) -> bool {
        self.controller.feedforward
    }
}

impl PyLeader {
    /// A time t [s]: finite, with the reference's phase omega t within +-MAX_HEADING (the
    /// model's bound on angles: sin and cos of larger ones lose their meaning).
    fn time(&self, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
        let t = number(obj, "t")?;
        let omega = self.reference.omega.abs();
        if omega * t.abs() > MAX_HEADING {
            let most = MAX_HEADING / omega;
            return Err(refuse(
                "t",
                &format!(
                    "within +-{most:e} s, so that the reference's phase omega t stays within +-{MAX_HEADING:e} rad \
                     (omega = {} rad/s), the model's bound on angles",
                    fmt_float(self.reference.omega)
                ),
                obj,
            ));
        }
        Ok(t)
    }

    /// chi*(t) and, with feed-forward, chi*'(t) (else 0), as the simulator computes them.
    fn reference_at(&self, t: f64) -> (Vec2, Vec2) {
        let phase = Heading::of(self.reference.phase(t));
        let rate = if self.controller.feedforward { self.reference.velocity(phase) } else { Vec2::zeros() };
        (self.reference.position(phase), rate)
    }
}

/// What a follower's step computed.
#[derive(Debug, Clone, Copy)]
struct FollowerLast {
    safety: SafetyFlags<f64>,
    t: f64,
    dt: f64,
    rel: RelativeState,
    fronts: Option<(Vec2, Vec2)>,
    control: ControlStep,
    det_b: f64,
    singular: bool,
}

/// The follower's controller of a scenario, stepped from outside: ``step(t, follower_pose,
/// leader_pose)`` returns u_k from the measured (d, alpha), then its integrators advance by
/// ``dt``.
#[pyclass(name = "FollowerController", module = "lfsmc._lfsmc", subclass)]
#[derive(Debug, Clone)]
pub struct PyFollower {
    controller: FollowerController,
    initial: FollowerController,
    /// its safety filter, where the scenario turns it on
    safety: Option<SafetyFilter<f64>>,
    ts: f64,
    wheel_radius: f64,
    wheelbase: f64,
    last: Option<FollowerLast>,
    /// a step made with ``commit=False``, until ``commit_step`` or ``discard_step``
    pending: Option<(FollowerController, FollowerLast)>,
}

#[pymethods]
impl PyFollower {
    /// The follower's controller of a scenario (``lfsmc._lfsmc.Scenario``), at t = 0 (z = nu = 0, the governor,
    /// if any, in its direct mode): the pair's follower, or with ``robot`` (an index in the
    /// scenario's order) that robot's, which must have a leader. Raises ScenarioError for an
    /// invalid scenario.
    #[new]
    #[pyo3(signature = (scenario, robot = None))]
    fn new(scenario: &Bound<'_, PyScenario>, robot: Option<usize>) -> PyResult<Self> {
        let s = &scenario.get().inner;
        let setup = setup_of(s)?;
        let safety = enabled_filter(&setup, robot.unwrap_or(1));
        let controller = match robot {
            None => follower_controller::<f64>(&[s]),
            Some(i) => match robot_law(&setup, i)? {
                RobotLaw::Follower { controller, .. } => controller,
                RobotLaw::Root(_) => {
                    return Err(ScenarioError::new_err(format!(
                        "robot: must be a follower of the formation (got {i}, the root)"
                    )));
                }
            },
        };
        Ok(PyFollower {
            controller,
            initial: controller,
            safety,
            ts: s.sim.ts,
            wheel_radius: s.robot.wheel_radius,
            wheelbase: s.robot.wheelbase,
            last: None,
            pending: None,
        })
    }

    /// One sample from the measured poses (x, y, theta) of the follower and its leader at
    /// t [s]: (d, alpha) of their front points, u_k = (v, omega); then the integrators
    /// advance by ``dt`` [s] (default Ts). ``u_leader``, the leader's input of this sample,
    /// is required with follower.feedforward (and ignored without). Raises ScenarioError for
    /// a malformed argument, CoincidentFrontPointsError where (d, alpha) is undefined; the
    /// state untouched. Where the scenario turns the robot's safety filter on, the command
    /// is filtered against ``others`` (every other robot's measured pose, M rows of x, y,
    /// theta; default: the leader's alone, all there is of the pair; empty: the law alone),
    /// as lfsmc's loop does. A step whose command or advanced integrators would not be
    /// finite is refused (ScenarioError naming the argument). ``commit=False`` holds the
    /// step until :meth:`commit_step`, as the leader's.
    #[pyo3(signature = (t, follower_pose, leader_pose, dt = None, u_leader = None, others = None, commit = true))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        follower_pose: &Bound<'py, PyAny>,
        leader_pose: &Bound<'py, PyAny>,
        dt: Option<&Bound<'py, PyAny>>,
        u_leader: Option<&Bound<'py, PyAny>>,
        others: Option<&Bound<'py, PyAny>>,
        commit: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.pending = None;
        let t = number(t, "t")?;
        let own = pose_arg(follower_pose, "follower_pose")?;
        let by = pose_arg(leader_pose, "leader_pose")?;
        let dt = period(dt, self.ts)?;
        let u_leader = self.communicated(u_leader, "u_leader")?;
        let l = self.controller.l;
        let (heading, leader_heading) = (Heading::of(own.theta), Heading::of(by.theta));
        let (front, leader_front) = (front_point(own, l, heading), front_point(by, l, leader_heading));
        let rel = relative_state(leader_front, front, own.theta, heading);
        defined(&rel, t)?;
        let term = u_leader.map_or(Vec2::zeros(), |u| leader_term(rel, own.theta, by.theta, u, l));
        let others = match others.filter(|o| !o.is_none()) {
            Some(o) => poses_arg(o, "others")?,
            None => vec![by],
        };
        let measured =
            if u_leader.is_some() { "follower_pose, leader_pose, u_leader" } else { "follower_pose, leader_pose" };
        let step = Step { t, dt, rel, fronts: Some((front, leader_front)), term, measured };
        Ok(pair(py, self.advance(step, Some((own, &others)), commit)?))
    }

    /// One sample from a measured (d [m], alpha [rad]) directly (sin/cos of alpha computed
    /// from alpha, so its last bits can differ from :meth:`step`'s, which takes them from the
    /// geometry). ``leader_term``, A(phi, d) u_L, is required with follower.feedforward.
    #[pyo3(signature = (t, d, alpha, dt = None, leader_term = None, commit = true))]
    #[allow(clippy::too_many_arguments)]
    fn step_relative<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        d: &Bound<'py, PyAny>,
        alpha: &Bound<'py, PyAny>,
        dt: Option<&Bound<'py, PyAny>>,
        leader_term: Option<&Bound<'py, PyAny>>,
        commit: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.pending = None;
        let t = number(t, "t")?;
        let d_value = number(d, "d")?;
        if d_value < COINCIDENT_DISTANCE {
            return Err(refuse("d", &format!("a distance >= {COINCIDENT_DISTANCE:e} [m]"), d));
        }
        let alpha_obj = alpha;
        let alpha = number(alpha, "alpha")?;
        if alpha.abs() > MAX_HEADING {
            return Err(refuse(
                "alpha",
                &format!("an angle within +-{MAX_HEADING:e} rad, the model's bound on angles"),
                alpha_obj,
            ));
        }
        let dt = period(dt, self.ts)?;
        let given = self.communicated(leader_term, "leader_term")?;
        let measured = if given.is_some() { "d, alpha, leader_term" } else { "d, alpha" };
        let rel = RelativeState::new(d_value, alpha);
        let step = Step { t, dt, rel, fronts: None, term: given.unwrap_or(Vec2::zeros()), measured };
        Ok(pair(py, self.advance(step, None, commit)?))
    }

    /// Makes the step held by ``step(..., commit=False)``; ScenarioError where none is held.
    fn commit_step(&mut self) -> PyResult<()> {
        commit_held(&mut self.pending, &mut self.controller, &mut self.last)
    }

    /// Drops the step held by ``step(..., commit=False)``, if any.
    fn discard_step(&mut self) {
        self.pending = None;
    }

    /// Back to the state at t = 0: z = nu = 0, the governor direct, no last step.
    fn reset(&mut self) {
        self.controller = self.initial;
        (self.last, self.pending) = (None, None);
    }

    /// The integrators: ``{"z": (2,), "nu": (2,)}``, and ``"mode"`` (0 direct, 1 long, 2
    /// under) for a law with a governor.
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.controller;
        state_dict(py, c.surface.z, c.surface.nu, c.governor.map(|g| g.mode))
    }

    /// Sets the integrators (and the governor's mode) from a dict as :meth:`get_state`
    /// returns; raises ScenarioError (the state untouched) for a missing key or a bad value.
    fn set_state(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let (z, nu, mode) = parse_state(state, self.controller.governor.is_some())?;
        (self.controller.surface.z, self.controller.surface.nu) = (z, nu);
        if let (Some(g), Some(mode)) = (self.controller.governor.as_mut(), mode) {
            g.mode = mode;
        }
        self.pending = None;
        Ok(())
    }

    /// What the last step computed, as a dict (None before the first step): t, dt, d, alpha
    /// (measured), e (against the law's target: the governed one under a governor), sigma,
    /// nu (nu_k, the value used), u, det_b, singular (the singularity policy acted), and,
    /// from poses, front and leader_front.
    fn last_step<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(last) = &self.last else { return Ok(None) };
        let d = control_dict(py, last.t, last.dt, &last.control)?;
        d.set_item("d", last.rel.d)?;
        d.set_item("alpha", last.rel.alpha)?;
        d.set_item("det_b", last.det_b)?;
        d.set_item("singular", last.singular)?;
        safety_items(&d, last.safety)?;
        if let Some((front, leader_front)) = last.fronts {
            d.set_item("front", pair(py, front))?;
            d.set_item("leader_front", pair(py, leader_front))?;
        }
        Ok(Some(d))
    }

    /// (d - d*, wrap(alpha - alpha*)) of a (d, alpha): the formation error against the true
    /// target, as the record's e_eta.
    fn formation_error<'py>(
        &self,
        py: Python<'py>,
        d: &Bound<'py, PyAny>,
        alpha: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (d, alpha) = (number(d, "d")?, number(alpha, "alpha")?);
        let c = &self.controller;
        Ok(pair(py, Vec2::new(d - c.d_star, wrap_angle(alpha - c.alpha_star))))
    }

    /// (right, left) wheel speeds [rad/s] of an input (v, omega).
    fn wheel_speeds<'py>(&self, py: Python<'py>, u: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let u = input_arg(u, "u")?;
        Ok(PyArray1::from_slice(py, &core_wheel_speeds(u, self.wheel_radius, self.wheelbase)))
    }

    /// The scenario's sampling period Ts [s].
    #[getter]
    fn ts(&self) -> f64 {
        self.ts
    }

    /// Whether the law adds A(phi, d) u_L (follower.feedforward): step needs u_leader.
    #[getter]
    fn feedforward(&self) -> bool {
        self.controller.feedforward
    }
}

impl PyFollower {
    /// The communicated value of a feed-forward law (required there), or None without one.
    fn communicated(&self, value: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<Vec2>> {
        let value = value.filter(|v| !v.is_none());
        match (self.controller.feedforward, value) {
            (false, _) => Ok(None),
            (true, Some(v)) => Ok(Some(numbers::<2>(v, name, "a 2-vector")?.into())),
            (true, None) => Err(ScenarioError::new_err(format!(
                "{name}: required with follower.feedforward = true (the leader's input of this sample)"
            ))),
        }
    }

    /// The step from (d, alpha), its command through the safety filter against `poses`
    /// (its own, the others'), where given and the filter is on; made on a copy, kept (or,
    /// without `commit`, held) only where its command and its integrators are finite.
    fn advance(&mut self, s: Step<'_>, poses: Option<(Pose, &[Pose])>, commit: bool) -> PyResult<Vec2> {
        let mut safety = (false, false);
        let (own, others) = poses.unwrap_or((Pose::new(0.0, 0.0, 0.0), &[]));
        let guard = shield(self.safety, own, Heading::of(own.theta), others.iter().copied(), usize::MAX, &mut safety);
        let mut trial = self.controller;
        let step = trial.step_shielded(s.rel, s.term, s.dt, guard);
        let (u, z, nu) = (step.control.u, trial.surface.z, trial.surface.nu);
        let mut probe = trial; // the next command, from the advanced state at this measurement
        let next = probe.step(s.rel, s.term, 0.0).control.u;
        if !(finite2(u) && finite2(z) && finite2(nu) && finite2(next)) {
            let mut zero = self.controller;
            (zero.surface.z, zero.surface.nu) = (Vec2::zeros(), Vec2::zeros());
            let at_zero = zero.step(s.rel, s.term, 0.0).control.u;
            let state = (self.controller.surface.z, self.controller.surface.nu);
            return Err(non_finite(u, z, nu, state, at_zero, s.dt, s.measured));
        }
        let last = FollowerLast {
            safety,
            t: s.t,
            dt: s.dt,
            rel: s.rel,
            fronts: s.fronts,
            control: step.control,
            det_b: step.det_b,
            singular: step.singular,
        };
        if commit {
            (self.controller, self.last) = (trial, Some(last));
        } else {
            self.pending = Some((trial, last));
        }
        Ok(u)
    }
}

/// A follower's step as checked: what [`PyFollower::advance`] computes from, and the names
/// of the arguments that measured it (for a refusal).
struct Step<'a> {
    t: f64,
    dt: f64,
    rel: RelativeState,
    fronts: Option<(Vec2, Vec2)>,
    term: Vec2,
    measured: &'a str,
}

/// A held step made: the controller and the last step it computed take its values.
fn commit_held<C, L>(pending: &mut Option<(C, L)>, controller: &mut C, last: &mut Option<L>) -> PyResult<()> {
    let (c, l) = pending
        .take()
        .ok_or_else(|| ScenarioError::new_err("commit_step: no step is held (step(..., commit=False) holds one)"))?;
    (*controller, *last) = (c, Some(l));
    Ok(())
}

/// CoincidentFrontPointsError where (d, alpha) is undefined.
fn defined(rel: &RelativeState, t: f64) -> PyResult<()> {
    if rel.undefined() {
        return Err(to_py(Error::CoincidentFrontPoints { t, d: rel.d }));
    }
    Ok(())
}

fn state_dict<'py>(py: Python<'py>, z: Vec2, nu: Vec2, mode: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("z", pair(py, z))?;
    d.set_item("nu", pair(py, nu))?;
    if let Some(mode) = mode {
        d.set_item("mode", mode)?;
    }
    Ok(d)
}

/// (z, nu, mode) from a state dict; `mode` is required where the law has a governor.
fn parse_state(state: &Bound<'_, PyAny>, governed: bool) -> PyResult<(Vec2, Vec2, Option<f64>)> {
    let get = |key: &str| -> PyResult<Bound<'_, PyAny>> {
        state.get_item(key).map_err(|_| {
            ScenarioError::new_err(format!("state: must be a mapping with the key {key:?} (as get_state() returns)"))
        })
    };
    let z = numbers::<2>(&get("z")?, "state[\"z\"]", "z")?;
    let nu = numbers::<2>(&get("nu")?, "state[\"nu\"]", "nu")?;
    let mode = if governed {
        let obj = get("mode")?;
        let m = obj.extract::<f64>().ok().filter(|m| [DIRECT, LONG, UNDER].contains(m));
        Some(m.ok_or_else(|| refuse("state[\"mode\"]", "0 (direct), 1 (long) or 2 (under)", &obj))?)
    } else {
        None
    };
    Ok((z.into(), nu.into(), mode))
}

fn control_dict<'py>(py: Python<'py>, t: f64, dt: f64, c: &ControlStep) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", t)?;
    d.set_item("dt", dt)?;
    d.set_item("e", pair(py, c.e))?;
    d.set_item("sigma", pair(py, c.sigma))?;
    d.set_item("nu", pair(py, c.nu))?;
    d.set_item("u", pair(py, c.u))?;
    Ok(d)
}

/// The simulator's kinematic plant over one sample: every unicycle ``poses[i]`` (x, y,
/// theta) with ``inputs[i]`` (v, omega) held for ``ts`` [s], in ``substeps`` RK4 steps,
/// all robots together as lfsmc's loop advances them (the same bits). Returns the (n, 3)
/// poses at the end of the sample.
#[pyfunction]
#[pyo3(signature = (poses, inputs, ts, substeps = 1))]
pub fn advance_unicycles<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    inputs: PyReadonlyArray2<'py, f64>,
    ts: f64,
    substeps: u32,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (p, u) = (poses.as_array(), inputs.as_array());
    let n = p.nrows();
    if p.ncols() != 3 || u.shape() != [n, 2] {
        return Err(ScenarioError::new_err(format!(
            "poses, inputs: must have shapes (n, 3) and (n, 2) (got {:?} and {:?})",
            p.shape(),
            u.shape()
        )));
    }
    if !(ts.is_finite() && ts > 0.0) {
        return Err(to_py(Error::invalid("ts", format!("must be > 0 and finite (got {ts:?})"))));
    }
    if !(1..=MAX_SUBSTEPS).contains(&substeps) {
        return Err(to_py(Error::invalid("substeps", format!("must be >= 1 and <= {MAX_SUBSTEPS} (got {substeps})"))));
    }
    let mut poses: Vec<Pose> = p.rows().into_iter().map(|r| Pose::new(r[0], r[1], r[2])).collect();
    let inputs: Vec<V2<f64>> = u.rows().into_iter().map(|r| Vec2::new(r[0], r[1])).collect();
    let mut start: Vec<Heading> = poses.iter().map(|p| Heading::of(p.theta)).collect();
    core_advance_unicycles(&mut poses, &inputs, ts, substeps, &mut start, &mut StageScratch::default());
    let out: Vec<f64> = poses.iter().flat_map(|p| p.to_array()).collect();
    out.into_pyarray(py).reshape([n, 3])
}

/// The core's metrics (``metrics()``, docs/metrics.md) of a record made outside lfsmc's loop:
/// ``table`` is (N, ROW) with the columns of ``RECORD_FIELDS``, one row per sample k of the
/// scenario's run; ``completed`` says whether every sample was run. The samples go through
/// the same accumulator as a simulated run's.
#[pyfunction]
pub fn record_metrics<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
    table: PyReadonlyArray2<'py, f64>,
    completed: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let s = &scenario.get().inner;
    let table = table.as_array();
    let rows = table.nrows() as u64;
    if table.ncols() != ROW || rows == 0 || rows > s.n_samples() {
        return Err(ScenarioError::new_err(format!(
            "table: must have 1 to {} rows (the scenario's samples) of {ROW} columns (got {:?})",
            s.n_samples(),
            table.shape()
        )));
    }
    let column = |name: &str| {
        let i = FIELDS.iter().position(|&(n, _)| n == name).expect("a record field");
        offsets()[i]
    };
    let at = |row: &[f64], name: &str| -> Vec2 {
        let c = column(name);
        Vec2::new(row[c], row[c + 1])
    };
    let pose = |row: &[f64], name: &str| {
        let c = column(name);
        Pose::new(row[c], row[c + 1], row[c + 2])
    };
    if !s.is_pair() {
        return Err(ScenarioError::new_err(
            "scenario: record_metrics takes the record of the pair ([leader], [follower]), not of [[robots]]",
        ));
    }
    let tree = s.formation().map_err(to_py)?.tree();
    let mut metrics = MetricsAccumulator::<f64>::new(&tree, &[s]);
    let nan = f64::NAN;
    for (k, row) in table.rows().into_iter().enumerate() {
        let row = row.to_vec();
        let leader = RobotSample {
            pose: pose(&row, "leader"),
            measured: pose(&row, "measured_leader"),
            front: at(&row, "leader_front"),
            e: at(&row, "e_leader"),
            u: at(&row, "u_leader"),
            sigma: at(&row, "sigma_leader"),
            nu: at(&row, "nu_leader"),
            d: nan,
            alpha: nan,
            det_b: nan,
            singular: false,
            safety_active: row[column("safety_active")] != 0.0,
            safety_infeasible: row[column("safety_infeasible")] != 0.0,
            u_received: V2::zeros(),
            link_received: false,
            measured_d: nan,
            measured_alpha: nan,
            measurement_valid: true,
        };
        let follower = RobotSample {
            pose: pose(&row, "follower"),
            measured: pose(&row, "measured_follower"),
            front: at(&row, "follower_front"),
            e: at(&row, "e_eta"),
            u: at(&row, "u_follower"),
            sigma: at(&row, "sigma_follower"),
            nu: at(&row, "nu_follower"),
            d: row[column("d")],
            alpha: row[column("alpha")],
            det_b: row[column("det_b")],
            singular: row[column("singular")] != 0.0,
            safety_active: row[column("safety_active") + 1] != 0.0,
            safety_infeasible: row[column("safety_infeasible") + 1] != 0.0,
            u_received: at(&row, "u_leader_received"),
            link_received: row[column("link_received")] != 0.0,
            measured_d: row[column("measured_d")],
            measured_alpha: row[column("measured_alpha")],
            measurement_valid: row[column("measurement_valid")] != 0.0,
        };
        let robots = [leader, follower];
        let sample = Sample { k: k as u64, t: row[column("t")], reference: at(&row, "reference"), robots: &robots };
        metrics.observe(&sample, true);
    }
    crate::metrics_dict(py, &metrics.finish(0, completed))
}

/// A robot's safety filter of a scenario (docs/safety.md), for a loop outside lfsmc's:
/// ``filter(pose, u, others)`` returns the command closest to ``u`` that keeps the barrier
/// condition against every pose of ``others`` within the wheels' limit, and what it did. It
/// is the simulator's filter of that robot ([`robot_setup`]), whether the robot has
/// it on in the scenario or not (``enabled`` says).
#[pyclass(name = "SafetyFilter", module = "lfsmc._lfsmc", frozen)]
pub struct PySafetyFilter {
    filter: SafetyFilter<f64>,
    enabled: bool,
}

#[pymethods]
impl PySafetyFilter {
    #[new]
    #[pyo3(signature = (scenario, robot))]
    fn new(scenario: &Bound<'_, PyScenario>, robot: usize) -> PyResult<Self> {
        let setup = setup_of(&scenario.get().inner)?;
        let (filter, enabled) = setup.filters[robot_index(setup.filters.len(), robot)?];
        Ok(PySafetyFilter { filter, enabled })
    }

    /// Whether the scenario turns this robot's filter on (``safety``, with its law).
    #[getter]
    fn enabled(&self) -> bool {
        self.enabled
    }

    /// ``(u, active, infeasible)``: the filtered (v, omega), whether it differs from ``u``,
    /// whether no command met every barrier within the limit (then v = 0: brake).
    fn filter<'py>(
        &self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        others: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, bool, bool)> {
        let own = pose_arg(pose, "pose")?;
        let u = input_arg(u, "u")?;
        let others = poses_arg(others, "others")?;
        let out = self.filter.filter(own, Heading::of(own.theta), u, others, usize::MAX);
        Ok((pair(py, out.u), out.active, out.infeasible))
    }
}
