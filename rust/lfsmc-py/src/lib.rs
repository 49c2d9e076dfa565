//! `lfsmc._lfsmc`: the thin binding layer over `lfsmc-core`. It converts (Python objects to
//! the core's scenario once, [`scenario::PyScenario`]; numpy arrays out) and releases the GIL
//! around every run. Nothing numeric happens here.

mod control;
mod errors;
mod panics;
mod scenario;

use lfsmc_core::Batch;
use lfsmc_core::engine::dispatch::{self, SimdPath};
use lfsmc_core::engine::metrics::{ROBOT_METRIC_NAMES, robot_metric_applies};
use lfsmc_core::engine::record::{FIELDS, ROBOT_FIELDS, ROBOT_ROW, ROW, Record, offsets};
use lfsmc_core::formation::Tree;
use lfsmc_core::math;
use lfsmc_core::model::kinematics::{self, Heading, Mat2, Pose, Vec2};
use lfsmc_core::model::{relative_state as rs, singularity};
use lfsmc_core::{Error, METRIC_NAMES, Metrics, Scenario};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::panic::PanicException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use errors::to_py;
use scenario::PyScenario;
use std::sync::atomic::{AtomicU64, Ordering};

fn mat2<'py>(py: Python<'py>, m: Mat2) -> Bound<'py, PyArray2<f64>> {
    // nalgebra is column-major; numpy's default is row-major: write rows explicitly.
    let rows = vec![vec![m[(0, 0)], m[(0, 1)]], vec![m[(1, 0)], m[(1, 1)]]];
    PyArray2::from_vec2(py, &rows).expect("2x2 rows have equal lengths")
}

/// A run's metrics as a dict (NaN where a metric is undefined or was not asked for).
fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in METRIC_NAMES.iter().zip(m.values()) {
        d.set_item(*name, value)?;
    }
    d.set_item("converged", m.converged)?;
    d.set_item("collision", m.collision)?;
    d.set_item("samples", m.samples)?;
    d.set_item("singular_samples", m.singular_samples)?;
    Ok(d)
}

/// Each robot's metrics (the names of its role, `robot_metric_applies`), in the
/// scenario's order.
fn robot_metrics_list<'py>(py: Python<'py>, m: &Metrics, tree: &Tree) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for (r, leader) in m.robots.iter().zip(&tree.leaders) {
        let d = PyDict::new(py);
        for (name, value) in ROBOT_METRIC_NAMES.iter().zip(r.values()) {
            if robot_metric_applies(name, leader.is_none()) {
                d.set_item(*name, value)?;
            }
        }
        d.set_item("converged", r.converged)?;
        if leader.is_some() {
            d.set_item("singular_samples", r.singular_samples)?;
        }
        list.append(d)?;
    }
    Ok(list)
}

/// The formation's facts of a run: ``names``, ``leader_index`` (-1 for the root),
/// ``depth``, ``robot_metrics`` (a dict a robot) and ``robots``, the (N, R, ROBOT_ROW)
/// record of a formation of ``[[robots]]`` (None for the pair: its arrays are the row's).
fn formation_dict<'py>(
    py: Python<'py>,
    tree: &Tree,
    metrics: &Metrics,
    record: Option<Record>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("names", tree.names.clone())?;
    d.set_item("leader_index", tree.leaders.iter().map(|l| l.map_or(-1, |p| p as i64)).collect::<Vec<_>>())?;
    d.set_item("depth", tree.depths.clone())?;
    d.set_item("robot_metrics", robot_metrics_list(py, metrics, tree)?)?;
    let robots = match record {
        Some(r) if r.n_robots > 0 => Some(r.robots.into_pyarray(py).reshape([r.len, r.n_robots, ROBOT_ROW])?),
        _ => None,
    };
    d.set_item("robots", robots)?;
    Ok(d)
}

/// Whether a signal (Ctrl-C) is pending; for a detached run on the main thread, which
/// asks every few thousand samples (the pending KeyboardInterrupt is raised again by
/// [`interrupted`] once the run has stopped).
fn signalled() -> bool {
    Python::attach(|py| py.check_signals().is_err())
}

/// A run that a signal stopped raises KeyboardInterrupt (nothing of it is a result); so
/// does a run that a signal reached after its last check (raised here, not at some later
/// point of the caller's Python code).
fn interrupted(py: Python<'_>, stop: &Option<Error>) -> PyResult<()> {
    match stop {
        Some(e @ Error::Interrupted { .. }) => Err(to_py(e.clone())),
        _ => py.check_signals(),
    }
}

/// Loads numpy's C API at import. rust-numpy loads it on first use and panics when that
/// fails, which it does when a Ctrl-C is pending at that moment (after a long first run):
/// loaded here, any pending signal is an ordinary KeyboardInterrupt of the import.
fn load_numpy(py: Python<'_>) -> PyResult<()> {
    py.import("numpy")?;
    py.check_signals()?;
    match panics::quietly(|| PyArray1::<f64>::zeros(py, 0, false).len()) {
        Some(_) => Ok(()),
        None => Err(PyKeyboardInterrupt::new_err("interrupted while numpy's C API was loaded")),
    }
}

/// How a run ended: `None` when it completed, else `(kind, message)`.
type Stop = Option<(&'static str, String)>;

/// A 2-D float array handed to Python.
type Table<'py> = Bound<'py, PyArray2<f64>>;

/// A 1-D float array handed to Python.
type Column<'py> = Bound<'py, PyArray1<f64>>;

/// `run_batch`'s result: metrics, robot metrics, kinds, messages, interrupted.
type BatchResult<'py> = (Table<'py>, Bound<'py, PyArray3<f64>>, Vec<&'static str>, Vec<String>, bool);

/// How a run ended early: `None`, or `(kind, message)`.
fn stop_reason(err: &Option<Error>) -> Stop {
    err.as_ref().map(|e| (errors::kind(e), e.to_string()))
}

/// Runs one scenario with its full record.
///
/// Returns ``(table, metrics, stop, formation)``: the (N, ROW) record, one row per sample,
/// whose columns hold the fields of ``RECORD_FIELDS`` (name, offset, width); the metrics
/// dict; ``None`` or ``(kind, message)`` when the run stopped early (the record then holds
/// the samples before the stop); the formation's facts and arrays (``formation_dict``).
#[pyfunction]
fn simulate<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
) -> PyResult<(Table<'py>, Bound<'py, PyDict>, Stop, Bound<'py, PyDict>)> {
    let scenario = &scenario.get().inner;
    let run = py.detach(|| lfsmc_core::simulate_until(scenario, &signalled)).map_err(to_py)?;
    interrupted(py, &run.outcome.error)?;
    let tree = scenario.formation().map_err(to_py)?.tree();
    let mut record = run.record;
    let n = record.len;
    let table = std::mem::take(&mut record.data).into_pyarray(py).reshape([n, ROW])?;
    let formation = formation_dict(py, &tree, &run.metrics, Some(record))?;
    Ok((table, metrics_dict(py, &run.metrics)?, stop_reason(&run.outcome.error), formation))
}

/// Runs one scenario to its metrics only (no record; any duration up to 1e9 samples).
///
/// Returns ``(metrics, stop, formation)`` as :func:`simulate` does (``formation["robots"]``
/// is None).
#[pyfunction]
fn run_metrics<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
) -> PyResult<(Bound<'py, PyDict>, Stop, Bound<'py, PyDict>)> {
    let scenario = &scenario.get().inner;
    let (metrics, stop) = py.detach(|| lfsmc_core::run_metrics_until(scenario, &signalled)).map_err(to_py)?;
    interrupted(py, &stop)?;
    let tree = scenario.formation().map_err(to_py)?.tree();
    Ok((metrics_dict(py, &metrics)?, stop_reason(&stop), formation_dict(py, &tree, &metrics, None)?))
}

/// Runs a batch: the base scenario with, for run i, ``values[i, j]`` set at ``keys[j]`` and
/// seed ``seeds[i]``, on ``threads`` threads (0 = all cores), the GIL released.
///
/// Returns ``(metrics, robot_metrics, kinds, messages, interrupted)``: a (runs,
/// len(METRIC_NAMES)) float array (NaN rows for runs that never started), a (runs, R,
/// len(ROBOT_METRIC_NAMES)) one of every robot's metrics (R = 0 for the pair: its robots'
/// metrics are the run's), one kind per run ("" for a completed run, else "invalid",
/// "coincident", "non-finite"), the messages ("" where none), and whether Ctrl-C (or
/// :func:`request_stop`) stopped the batch (then only the first rows are there).
#[pyfunction]
#[pyo3(signature = (base, keys, values, seeds, threads = 0))]
fn run_batch<'py>(
    py: Python<'py>,
    base: &Bound<'py, PyScenario>,
    keys: Vec<String>,
    values: PyReadonlyArray2<'py, f64>,
    seeds: PyReadonlyArray1<'py, u64>,
    threads: usize,
) -> PyResult<BatchResult<'py>> {
    let base = &base.get().inner;
    let n_robots = if base.is_pair() { 0 } else { base.robots.len() };
    let values = values.as_array();
    if values.ncols() != keys.len() || values.nrows() != seeds.len()? {
        return Err(errors::ScenarioError::new_err(format!(
            "values: must have shape (runs, keys) = ({}, {}) (got {:?})",
            seeds.len()?,
            keys.len(),
            values.shape()
        )));
    }
    // owned copies: nothing borrowed from Python crosses into the detached region
    let values: Vec<f64> = values.iter().copied().collect();
    let seeds: Vec<u64> = seeds.as_array().iter().copied().collect();
    let epoch = STOP_REQUESTS.load(Ordering::SeqCst);
    let mut interrupted = false;
    let summaries = py.detach(|| {
        let batch = Batch { base, keys: &keys, values: &values, seeds: &seeds };
        batch.run(threads, &mut || {
            // the signal handler runs in check_signals: Python's raises, a recording one asks
            // for the stop through request_stop
            interrupted =
                Python::attach(|py| py.check_signals().is_err()) || STOP_REQUESTS.load(Ordering::SeqCst) != epoch;
            interrupted
        })
    });
    let summaries = summaries.map_err(to_py)?;
    if !interrupted && summaries.len() != seeds.len() {
        // the engine's threads stopped without a stop request: one panicked (its hook has
        // printed the panic); never hand on a batch with runs missing as a finished one
        return Err(PyErr::new::<PanicException, _>(format!(
            "the batch engine returned {} of {} runs (a worker thread panicked)",
            summaries.len(),
            seeds.len()
        )));
    }
    let (width, robot_width) = (METRIC_NAMES.len(), ROBOT_METRIC_NAMES.len());
    let mut table = Vec::with_capacity(summaries.len() * width);
    let mut robot_table = Vec::with_capacity(summaries.len() * n_robots * robot_width);
    let (mut kinds, mut messages) = (Vec::with_capacity(summaries.len()), Vec::with_capacity(summaries.len()));
    for s in &summaries {
        match &s.metrics {
            Some(m) => {
                table.extend_from_slice(&m.values());
                if n_robots > 0 {
                    robot_table.extend(m.robots.iter().flat_map(|r| r.values()));
                }
            }
            None => {
                table.extend(std::iter::repeat_n(f64::NAN, width));
                robot_table.extend(std::iter::repeat_n(f64::NAN, n_robots * robot_width));
            }
        }
        let (kind, message) = stop_reason(&s.error).unwrap_or(("", String::new()));
        kinds.push(kind);
        messages.push(message);
    }
    let table = table.into_pyarray(py).reshape([summaries.len(), width])?;
    let robot_table = robot_table.into_pyarray(py).reshape([summaries.len(), n_robots, robot_width])?;
    Ok((table, robot_table, kinds, messages, interrupted))
}

fn pose(p: [f64; 3]) -> Pose {
    Pose::from_array(p)
}

fn front(p: Pose, l: f64) -> Vec2 {
    kinematics::front_point(p, l, Heading::of(p.theta))
}

/// (d, alpha) of two poses, or CoincidentFrontPointsError.
fn relative(pl: Pose, pf: Pose, l: f64) -> PyResult<rs::RelativeState> {
    let r = rs::relative_state(front(pl, l), front(pf, l), pf.theta, Heading::of(pf.theta));
    if r.undefined() {
        return Err(to_py(Error::CoincidentFrontPoints { t: 0.0, d: r.d }));
    }
    Ok(r)
}

/// Eq. (3): the front point (x + l cos theta, y + l sin theta) [m] of pose (x, y, theta).
#[pyfunction]
fn front_point<'py>(py: Python<'py>, pose_xyt: [f64; 3], l: f64) -> Bound<'py, PyArray1<f64>> {
    front(pose(pose_xyt), l).as_slice().to_vec().into_pyarray(py)
}

/// Eqs. (7)-(8): (d [m], alpha [rad]) of a leader and a follower pose.
///
/// Raises CoincidentFrontPointsError where the front points coincide.
#[pyfunction]
fn relative_state(leader_pose: [f64; 3], follower_pose: [f64; 3], l: f64) -> PyResult<(f64, f64)> {
    let r = relative(pose(leader_pose), pose(follower_pose), l)?;
    Ok((r.d, r.alpha))
}

/// Eqs. (7)-(8) for many pairs: (d [m], alpha [rad]) of ``leader[i]`` and ``follower[i]``
/// (poses (n, 3): x, y, theta) with front-point distance ``l[i]`` [m], as the closed loop
/// computes its sample 0 (the same bits as a record's d[0], alpha[0]). Where the front points
/// coincide d is 0 (no error here: a table of starts reports that run's own stop).
///
/// Raises ScenarioError for arrays of other shapes.
#[pyfunction]
fn relative_states<'py>(
    py: Python<'py>,
    leader: PyReadonlyArray2<'py, f64>,
    follower: PyReadonlyArray2<'py, f64>,
    l: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Column<'py>, Column<'py>)> {
    let (leader, follower, l) = (leader.as_array(), follower.as_array(), l.as_array());
    let n = l.len();
    if leader.shape() != [n, 3] || follower.shape() != [n, 3] {
        return Err(errors::ScenarioError::new_err(format!(
            "leader, follower, l: must have shapes (n, 3), (n, 3) and (n,) (got {:?}, {:?} and {:?})",
            leader.shape(),
            follower.shape(),
            l.shape()
        )));
    }
    let rows = |a: numpy::ndarray::ArrayView2<'_, f64>| -> Vec<Pose> {
        a.rows().into_iter().map(|r| Pose::new(r[0], r[1], r[2])).collect()
    };
    let (leader, follower, l) = (rows(leader), rows(follower), l.to_vec());
    let (d, alpha): (Vec<f64>, Vec<f64>) = py.detach(|| {
        leader
            .iter()
            .zip(&follower)
            .zip(&l)
            .map(|((&pl, &pf), &l)| {
                let heading = Heading::of(pf.theta);
                let r = rs::relative_state(front(pl, l), kinematics::front_point(pf, l, heading), pf.theta, heading);
                (r.d, r.alpha)
            })
            .unzip()
    });
    Ok((d.into_pyarray(py), alpha.into_pyarray(py)))
}

/// Eq. (13): (d', alpha') = A u_L - B u_F for two poses and inputs (v [m/s], omega [rad/s]).
#[pyfunction]
fn relative_rate<'py>(
    py: Python<'py>,
    leader_pose: [f64; 3],
    follower_pose: [f64; 3],
    u_leader: [f64; 2],
    u_follower: [f64; 2],
    l: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (pl, pf) = (pose(leader_pose), pose(follower_pose));
    let r = relative(pl, pf, l)?;
    let rate = rs::relative_rate(r, pl.theta, pf.theta, Vec2::from(u_leader), Vec2::from(u_follower), l);
    Ok(rate.as_slice().to_vec().into_pyarray(py))
}

/// The wrapped angle in (-pi, pi].
#[pyfunction]
fn wrap_angle(a: f64) -> f64 {
    math::wrap_angle(a)
}

/// Eq. (5): A_l(theta) (2x2).
#[pyfunction]
fn a_l<'py>(py: Python<'py>, theta: f64, l: f64) -> Bound<'py, PyArray2<f64>> {
    mat2(py, kinematics::a_l(l, Heading::of(theta)))
}

/// A_l(theta)^-1 (2x2).
#[pyfunction]
fn a_l_inv<'py>(py: Python<'py>, theta: f64, l: f64) -> Bound<'py, PyArray2<f64>> {
    mat2(py, kinematics::a_l_inv(l, Heading::of(theta)))
}

/// sin and cos of an angle a user gives, by the platform's libm, as numpy computes them (the
/// helpers at a given angle below; the closed loop never calls them, and the core takes sin
/// and cos as arguments, so it stays free of the platform's trigonometry).
#[allow(clippy::disallowed_methods)]
fn platform_heading(angle: f64) -> Heading {
    let (sin, cos) = angle.sin_cos();
    Heading { sin, cos }
}

/// Eq. (13)'s A(phi, d) (2x2), phi = alpha - theta_F + theta_L.
#[pyfunction]
fn a_matrix<'py>(py: Python<'py>, phi: f64, d: f64, l: f64) -> Bound<'py, PyArray2<f64>> {
    mat2(py, rs::a_matrix(platform_heading(phi), d, l))
}

/// Eq. (13)'s B(alpha, d) (2x2).
#[pyfunction]
fn b_matrix<'py>(py: Python<'py>, alpha: f64, d: f64, l: f64) -> Bound<'py, PyArray2<f64>> {
    let h = platform_heading(alpha);
    mat2(py, rs::b_matrix(h.sin, h.cos, d, l))
}

/// det B = -(cos alpha + l/d).
#[pyfunction]
fn det_b(alpha: f64, d: f64, l: f64) -> f64 {
    let h = platform_heading(alpha);
    rs::det_b(h.sin, h.cos, d, l)
}

/// The exact B^-1, or None on the singular set.
#[pyfunction]
fn b_inverse<'py>(py: Python<'py>, alpha: f64, d: f64, l: f64) -> Option<Bound<'py, PyArray2<f64>>> {
    let h = platform_heading(alpha);
    rs::b_inverse(h.sin, h.cos, d, l).map(|m| mat2(py, m))
}

/// The singularity policy's B^-1 (docs/singularity.md): ``(matrix, det_b, engaged)``.
///
/// Raises ScenarioError unless d > 0 and 0 < threshold < 1.
#[pyfunction]
fn damped_b_inverse<'py>(
    py: Python<'py>,
    alpha: f64,
    d: f64,
    l: f64,
    threshold: f64,
) -> PyResult<(Bound<'py, PyArray2<f64>>, f64, bool)> {
    if !(d >= rs::COINCIDENT_DISTANCE && d.is_finite()) {
        return Err(to_py(Error::invalid(
            "d",
            format!("must be a finite number >= {:e} (got {d})", rs::COINCIDENT_DISTANCE),
        )));
    }
    if !(threshold > 0.0 && threshold < 1.0) {
        return Err(to_py(Error::invalid("threshold", format!("must be in (0, 1) (got {threshold})"))));
    }
    let h = platform_heading(alpha);
    let p = singularity::damped_b_inverse(h.sin, h.cos, d, l, threshold);
    Ok((mat2(py, p.matrix), p.det_b, p.engaged))
}

/// The instruction-set path runs take: "avx512", "avx2" or "baseline" (docs/determinism.md:
/// the path changes the speed, never a bit of a result).
#[pyfunction]
fn simd_path() -> &'static str {
    dispatch::path().name()
}

/// The paths this CPU can run, narrowest first.
#[pyfunction]
fn simd_paths() -> Vec<&'static str> {
    dispatch::available().into_iter().map(SimdPath::name).collect()
}

/// Makes every later run take the path `name` ("avx512", "avx2" or "baseline"); for
/// comparisons and benchmarks. Raises ScenarioError for an unknown name or a path this CPU
/// cannot run.
#[pyfunction]
fn set_simd_path(name: &str) -> PyResult<()> {
    dispatch::set_path(SimdPath::from_name(name).map_err(to_py)?).map_err(to_py)
}

/// One controller step of four runs in the lanes of one group and one run at a time (for
/// the property tests that compare them bit for bit).
///
/// ``role`` is "leader" or "follower"; ``scenarios`` four scenarios that share their
/// laws; ``states`` a (4, 12) array per run: the measurement (leader: x, y, theta;
/// follower: d, alpha, unused), z (2), nu (2), the governor's mode, then (leader) chi* (2)
/// and chi*' (2), or (follower) A(phi, d) u_L (2) and two unused. Returns two (4, 13)
/// arrays, lanes then alone: u (2), sigma (2), nu_k (2), z and nu after the step (4),
/// det B, singular (0/1), the governor's mode after the step.
#[pyfunction]
fn step_lanes<'py>(
    py: Python<'py>,
    role: &str,
    scenarios: [Bound<'py, PyScenario>; 4],
    states: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Table<'py>, Table<'py>)> {
    use lfsmc_core::engine::probe::{ProbeState, Role, step_both};
    let role = match role {
        "leader" => Role::Leader,
        "follower" => Role::Follower,
        _ => return Err(to_py(Error::invalid("role", format!("must be \"leader\" or \"follower\" (got {role:?})")))),
    };
    let scenarios: Vec<&Scenario> = scenarios.iter().map(|s| &s.get().inner).collect();
    let laws = |s: &Scenario| (s.leader.law, s.follower.law);
    if scenarios.iter().any(|s| laws(s) != laws(scenarios[0])) {
        return Err(to_py(Error::invalid("scenarios", "the four scenarios must share their laws")));
    }
    let states = states.as_array();
    if states.shape() != [4, 12] {
        return Err(to_py(Error::invalid("states", format!("must have shape (4, 12) (got {:?})", states.shape()))));
    }
    let probe: [ProbeState; 4] = std::array::from_fn(|j| {
        let r = |i: usize| states[[j, i]];
        ProbeState {
            measured: [r(0), r(1), r(2)],
            z: [r(3), r(4)],
            nu: [r(5), r(6)],
            mode: r(7),
            reference: [r(8), r(9)],
            reference_rate: [r(10), r(11)],
        }
    });
    let group = [scenarios[0], scenarios[1], scenarios[2], scenarios[3]];
    let (lanes, alone) = step_both(role, group, &probe);
    let table = |rows: [[f64; 13]; 4]| PyArray2::from_vec2(py, rows.map(|r| r.to_vec()).as_ref());
    Ok((table(lanes)?, table(alone)?))
}

/// How many times [`request_stop`] was called: a batch stops when it changes.
static STOP_REQUESTS: AtomicU64 = AtomicU64::new(0);

/// Asks every batch running now (``run_batch``, on any thread) to stop at its next poll, as
/// Ctrl-C does: for a SIGINT handler that records the signal instead of raising (the sweeps'
/// ``lfsmc._signals.DeferredInterrupt``), so that a batch stops within tens of milliseconds
/// while no KeyboardInterrupt can land between the batch's return and the write of its runs.
#[pyfunction]
fn request_stop() {
    STOP_REQUESTS.fetch_add(1, Ordering::SeqCst);
}

/// Panics with ``message``: for the tests of what a Rust panic looks like to a user (one
/// line on stderr, ``PanicException``, exit code 70 from the CLI).
#[pyfunction]
fn _panic_for_tests(message: &str) {
    panic!("{message}");
}

/// The compiled core of lfsmc (see the `lfsmc` package for the user-facing API).
#[pymodule]
mod _lfsmc {
    #[pymodule_export]
    use super::control::{PyFollower, PyLeader, PySafetyFilter, advance_unicycles, record_metrics};
    #[pymodule_export]
    use super::scenario::{PyScenario, check_section, n_samples, show};
    #[pymodule_export]
    use super::{
        _panic_for_tests, a_l, a_l_inv, a_matrix, b_inverse, b_matrix, damped_b_inverse, det_b, front_point,
        relative_rate, relative_state, relative_states, request_stop, run_batch, run_metrics, set_simd_path, simd_path,
        simd_paths, simulate, step_lanes, wrap_angle,
    };
    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        super::load_numpy(m.py())?;
        super::panics::install();
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("METRIC_NAMES", lfsmc_core::METRIC_NAMES.to_vec())?;
        m.add("ROBOT_METRIC_NAMES", super::ROBOT_METRIC_NAMES.to_vec())?;
        // each metric's unit, from the core's metric tables (docs/metrics.md's spelling)
        let units = |names: &[&'static str], units: &[&'static str]| -> Vec<(&'static str, &'static str)> {
            names.iter().copied().zip(units.iter().copied()).collect()
        };
        m.add("METRIC_UNITS", units(&lfsmc_core::METRIC_NAMES, &lfsmc_core::engine::metrics::METRIC_UNITS))?;
        m.add(
            "ROBOT_METRIC_UNITS",
            units(&super::ROBOT_METRIC_NAMES, &lfsmc_core::engine::metrics::ROBOT_METRIC_UNITS),
        )?;
        for (name, root) in [("ROOT_METRIC_NAMES", true), ("FOLLOWER_METRIC_NAMES", false)] {
            let names: Vec<&str> =
                super::ROBOT_METRIC_NAMES.iter().copied().filter(|n| super::robot_metric_applies(n, root)).collect();
            m.add(name, names)?;
        }
        m.add("MAX_RECORD_VALUES", lfsmc_core::engine::record::MAX_RECORD_VALUES)?;
        m.add(
            "RECORD_FIELDS",
            super::FIELDS.iter().zip(super::offsets()).map(|(&(n, w), o)| (n, o, w)).collect::<Vec<_>>(),
        )?;
        let mut offset = 0;
        let mut robot_fields = Vec::new();
        for &(n, w) in &super::ROBOT_FIELDS {
            robot_fields.push((n, offset, w));
            offset += w;
        }
        m.add("ROBOT_RECORD_FIELDS", robot_fields)?;
        super::scenario::add_exports(m)?;
        m.add("BUILD", lfsmc_core::build_id())?;
        Ok(())
    }
}
