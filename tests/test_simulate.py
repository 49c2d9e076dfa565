"""Tests of lfsmc.simulate: the closed loop against the independent reference model, the
sample order of docs/model.md, convergence, metrics, the record file, and early stops.

Tolerances (stated per test): agreement with tests/reference_model.py is asked to 1e-9
absolute on every recorded array over 60 s (observed ~4e-14: both compute the same flops
in nearly the same order; the margin is for libm's last-ulp differences in sin/cos and
atan2, amplified by the closed loop over 12 000 samples).
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import lfsmc
from lfsmc import METRIC_NAMES, RECORD_FIELDS, Scenario, ScenarioError, SimulationResult, physics
from lfsmc import _lfsmc as core

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference_model as ref
from metrics_compare import formation_metrics, same_metrics

EPS = np.finfo(float).eps
REF_TOL = 1e-9  # absolute, every array, whole run


# ----------------------------------------------------------------------------- scenarios


def second_circle() -> Scenario:
    """Another circle: off-centre, larger, clockwise, coarser ts, other gains and formation
    (alpha* = -pi/2); the start keeps |det B| >= 0.22, so the exact inverse of the reference
    and the policy coincide on every sample."""
    return Scenario.from_dict(
        {
            "reference": {"center": [1.0, -0.5], "radius": 0.8, "omega": -0.15},
            "formation": {"d_star": 0.4, "alpha_star": -math.pi / 2},
            "leader": {"pose": [1.6, -0.2, -2.0], "beta": [3.0, 2.0], "lambda": [5.0, 2.5], "m": [0.02, 0.005]},
            "follower": {"pose": [1.23, 0.01, -1.92], "beta": [1.5, 2.5], "lambda": [2.5, 3.5], "m": [0.005, 0.02]},
            "sim": {"ts": 0.01, "t_final": 40.0},
        }
    )


def figure_eight() -> Scenario:
    """The figure-eight reference chi*(t) = r (sin wt, sin wt cos wt), r = 1 m, w = 0.15 rad/s,
    from a start that keeps |det B| >= 0.29."""
    return Scenario.from_dict(
        {
            "reference": {"kind": "figure-eight", "radius": 1.0, "omega": 0.15},
            "leader": {"pose": [0.1, -0.1, 0.5]},
            "follower": {"pose": [-0.32, -0.42, 1.46]},
        }
    )


def crossing_start() -> Scenario:
    """The follower starts 0.4 m *ahead* of the leader on the same heading: alpha_0 = pi and
    det B = 1 - l/d > 0, while at the formation (alpha* = pi/2) det B = -l/d < 0, so the
    transient must cross det B = 0 (at d > l the bearing +-acos(-l/d), about +-1.95 rad)."""
    return Scenario.paper().with_value("follower.pose", [0.5, 0.2, math.pi / 2])


def meeting_start() -> Scenario:
    """A run whose front points meet mid-run: the follower's gains are negligible (it stays
    put to ~1e-11 m) and the leader's reference is the fixed point (omega = 0) at the
    follower's front point; with M_L = 0 the leader's loop is linear and drives chi_L onto
    chi* = chi_F exponentially, so d falls below 1e-9 m (about t = 10 s)."""
    paper = Scenario.paper()
    l = paper.robot.l
    x, y, theta = paper.follower.pose
    chi_f = (x + l * math.cos(theta), y + l * math.sin(theta))
    return Scenario.from_dict(
        {
            "reference": {"omega": 0.0, "radius": 0.5, "center": [chi_f[0] - 0.5, chi_f[1]]},
            "leader": {"m": [0.0, 0.0]},
            "follower": {"beta": [1e-12, 1e-12], "lambda": [1e-12, 1e-12], "m": [0.0, 0.0]},
            "sim": {"t_final": 30.0},
        }
    )


@pytest.fixture(scope="module")
def paper_run() -> SimulationResult:
    return lfsmc.simulate(Scenario.paper())


@pytest.fixture(scope="module")
def crossing_run() -> SimulationResult:
    return lfsmc.simulate(crossing_start())


@pytest.fixture(scope="module")
def meeting_run() -> SimulationResult:
    return lfsmc.simulate(meeting_start())


def wrap(a: np.ndarray) -> np.ndarray:
    """The core's own wrap, elementwise."""
    return np.array([core.wrap_angle(float(v)) for v in np.ravel(a)]).reshape(np.shape(a))


def max_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))))


# ----------------------------------------------------------------- against the reference


@pytest.mark.parametrize(
    "scenario",
    [
        pytest.param(Scenario.paper(), id="paper-60s"),
        pytest.param(Scenario.paper().with_value("sim.substeps", 3).with_value("sim.t_final", 20.0), id="substeps-3"),
        pytest.param(second_circle(), id="second-circle"),
        pytest.param(figure_eight(), id="figure-eight"),
    ],
)
def test_agrees_with_the_reference_model_on_every_array(scenario):
    run = lfsmc.simulate(scenario)
    expected = ref.simulate_reference(scenario.to_dict())
    assert run.completed
    # the reference records every field but the flags of the singularity policy (it has
    # none: exact B^-1) and of the safety filter (off with the paper's law)
    assert set(RECORD_FIELDS) == set(expected) | {"singular", "safety_active", "safety_infeasible"}
    assert not run.safety_active.any() and not run.safety_infeasible.any()
    n = scenario.n_samples()
    for name in RECORD_FIELDS:
        assert run[name].shape[0] == n, name
    assert not run.singular.any() and np.min(np.abs(run.det_b)) > 0.2  # exact inverse throughout
    for name, values in expected.items():
        assert run[name].shape == values.shape, name
        assert max_abs_diff(run[name], values) <= REF_TOL, name


# ------------------------------------------------------------------------- sample order


@pytest.mark.parametrize("substeps", [1, 3])
def test_the_sample_order_of_model_md(paper_run, substeps):
    """Sample k holds the state at t_k, sigma_k = e_k + beta z_k with z_k = Ts sum_{j<k} e_j,
    nu_k (before its update), u_k computed from sigma_k and nu_k, and u_k is held: pose[k+1]
    is `substeps` RK4 steps of pose[k] under u[k]. Tolerances: exact where the same flops are
    done (t, e, nu), else round-off of a few flops on O(1) values (1e-12)."""
    s = (
        Scenario.paper()
        if substeps == 1
        else Scenario.paper().with_value("sim.substeps", substeps).with_value("sim.t_final", 10.0)
    )
    run = paper_run if substeps == 1 else lfsmc.simulate(s)
    ts, l = s.sim.ts, s.robot.l
    n = s.n_samples()
    assert np.array_equal(run.t, np.arange(n) * ts)

    # sample 0: z_0 = nu_0 = 0, so sigma_0 = e_0 and nu_0 = 0
    assert np.array_equal(run.sigma_follower[0], run.e_eta[0])
    assert np.array_equal(run.sigma_leader[0], run.e_leader[0])
    assert not run.nu_follower[0].any() and not run.nu_leader[0].any()

    # step 1: front points, (d, alpha), the errors, from the recorded poses
    for pose, front in ((run.leader, run.leader_front), (run.follower, run.follower_front)):
        chi = pose[:, :2] + l * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
        assert max_abs_diff(front, chi) <= 1e-14
    dx, dy = (run.leader_front - run.follower_front).T
    assert max_abs_diff(run.d, np.hypot(dx, dy)) <= 1e-14
    assert max_abs_diff(wrap(run.alpha - (run.follower[:, 2] - np.arctan2(dy, dx))), 0.0) <= 1e-12
    assert np.all((run.alpha > -np.pi) & (run.alpha <= np.pi))
    assert np.array_equal(run.e_eta[:, 0], run.d - s.formation.d_star)
    assert np.array_equal(run.e_eta[:, 1], wrap(run.alpha - s.formation.alpha_star))
    assert np.array_equal(run.e_leader, run.leader_front - run.reference)
    w, c, r = s.reference.omega, np.asarray(s.reference.center), s.reference.radius
    circle = c + r * np.stack([np.cos(w * run.t), np.sin(w * run.t)], axis=1)
    assert max_abs_diff(run.reference, circle) <= 1e-15

    # step 2: sigma_k = e_k + beta z_k, z_k the discrete integral of e up to k - 1
    for e, sigma, spec in ((run.e_eta, run.sigma_follower, s.follower), (run.e_leader, run.sigma_leader, s.leader)):
        z = np.vstack([np.zeros(2), np.cumsum(ts * e, axis=0)[:-1]])
        assert max_abs_diff(sigma, e + np.asarray(spec.beta) * z) <= 1e-12

    # step 3: nu_{k+1} = nu_k + Ts M sign(sigma_k), sign(0) = 0
    for nu, sigma, spec in (
        (run.nu_follower, run.sigma_follower, s.follower),
        (run.nu_leader, run.sigma_leader, s.leader),
    ):
        assert max_abs_diff(nu[1:], nu[:-1] + ts * np.asarray(spec.m) * np.sign(sigma[:-1])) <= 1e-16

    # step 2 again: u_k from sigma_k and nu_k (the values *at* k)
    v_l = np.asarray(s.leader.lambda_) * run.sigma_leader + run.nu_leader
    th = run.leader[:, 2]
    a_l_inv_v = np.stack(
        [np.cos(th) * v_l[:, 0] + np.sin(th) * v_l[:, 1], (-np.sin(th) * v_l[:, 0] + np.cos(th) * v_l[:, 1]) / l],
        axis=1,
    )
    assert max_abs_diff(run.u_leader, -a_l_inv_v) <= 1e-13
    v_f = np.asarray(s.follower.lambda_) * run.sigma_follower + run.nu_follower
    ca, sa = np.cos(run.alpha), np.sin(run.alpha)
    b_u = np.stack(
        [
            ca * run.u_follower[:, 0] - l * sa * run.u_follower[:, 1],
            -sa / run.d * run.u_follower[:, 0] - (1 + l / run.d * ca) * run.u_follower[:, 1],
        ],
        axis=1,
    )
    assert max_abs_diff(b_u, v_f) <= 1e-12  # B u_F = Lambda sigma + nu: the exact law here

    # step 4: u_k held over [t_k, t_k+1), `substeps` RK4 steps of ts / substeps
    h = ts / substeps
    for pose, u in ((run.follower, run.u_follower), (run.leader, run.u_leader)):
        stepped, with_next_input = [], []
        for k in range(0, n - 1, max(1, (n - 1) // 400)):  # ~400 samples spread over the run
            p, q = pose[k].copy(), pose[k].copy()
            for _ in range(substeps):
                p = ref.rk4_step(p, u[k], h)
                q = ref.rk4_step(q, u[k + 1], h)
            stepped.append(max_abs_diff(p, pose[k + 1]))
            with_next_input.append(max_abs_diff(q, pose[k + 1]))
        assert max(stepped) <= 1e-13
        assert max(with_next_input) > 1e-9  # the check can tell u_k from u_k+1


# -------------------------------------------------------------------------- convergence


def assert_formation_holds(run: SimulationResult, window: float) -> None:
    """The documented bands over the last `window` seconds: |d - d*| < 5e-3 m,
    |wrap(alpha - alpha*)| < 1e-2 rad, the leader's front point within 1e-2 m of the circle
    and of chi*(t). The d band is wide enough for the steady ~2.7e-3 m offset: chi*' is not
    fed forward (the paper's law), so nu and the integrators only absorb it with a lag."""
    s = run.scenario
    tail = run.t >= run.t[-1] - window - 1e-9
    assert tail.sum() == round(window / s.sim.ts) + 1
    assert np.max(np.abs(run.d[tail] - s.formation.d_star)) < 5e-3
    assert np.max(np.abs(wrap(run.alpha[tail] - s.formation.alpha_star))) < 1e-2
    radial = np.hypot(*(run.leader_front[tail] - np.asarray(s.reference.center)).T) - s.reference.radius
    assert np.max(np.abs(radial)) < 1e-2
    assert np.max(np.hypot(*run.e_leader[tail].T)) < 1e-2


def test_the_paper_scenario_converges(paper_run):
    assert paper_run.completed
    assert_formation_holds(paper_run, window=10.0)
    # where it starts is outside every band: the test watches a transient die out
    assert abs(paper_run.d[0] - 0.3) > 5e-2 or abs(paper_run.alpha[0] - np.pi / 2) > 1e-1


def test_the_formation_still_holds_after_many_laps():
    """600 s: nearly 20 laps of the circle (theta_L gains > 100 rad, recorded unwrapped);
    alpha is wrapped before use, so the formation holds over the last 60 s as well."""
    run = lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 600.0))
    assert run.completed and len(run.t) == 120_001
    assert run.leader[-1, 2] - run.leader[0, 2] > 2 * np.pi * 18
    assert run.follower[-1, 2] - run.follower[0, 2] > 2 * np.pi * 18
    assert_formation_holds(run, window=60.0)
    assert run.metrics()["converged"]


# ------------------------------------------------------------------------------ metrics


def high_frequency_share(u: np.ndarray, ts: float, cutoff: float = 20.0) -> float:
    """docs/metrics.md's chatter_hf: the share of the power of (v, omega), each with its
    mean removed, above `cutoff` [Hz], from numpy's one-sided FFT over the whole window."""
    x = u - u.mean(axis=0)
    power = np.abs(np.fft.rfft(x, axis=0)) ** 2
    n = len(x)
    weight = np.full(power.shape[0], 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    power = (power * weight[:, None]).sum(axis=1)
    above = np.fft.rfftfreq(n, ts) > cutoff
    return float(power[above].sum() / power.sum())


def recomputed_metrics(run: SimulationResult) -> dict[str, float]:
    """docs/metrics.md, from the arrays: tail window k >= floor((1 - tail_fraction) (N - 1))."""
    spec = run.scenario.metrics
    n, ts = len(run.t), run.scenario.sim.ts
    k_tail = math.floor((1.0 - spec.tail_fraction) * (n - 1))
    e_d, e_a, e_l = run.e_eta[:, 0], run.e_eta[:, 1], np.hypot(*run.e_leader.T)
    robot = run.scenario.robot

    def wheel_speed(u: np.ndarray) -> np.ndarray:
        """The faster wheel's speed [rad/s] each input asks for: (|v| + |omega| b/2) / r."""
        return (np.abs(u[:, 0]) + np.abs(u[:, 1]) * (0.5 * robot.wheelbase)) / robot.wheel_radius

    def settling(err: np.ndarray, band: float) -> float:
        outside = np.nonzero(np.abs(err) > band)[0]
        if outside.size == 0:
            return 0.0
        return math.inf if outside[-1] == n - 1 else (outside[-1] + 1) * ts

    tail = slice(k_tail, None)
    out = {
        "rms_e_d": math.sqrt(np.mean(e_d[tail] ** 2)),
        "rms_e_alpha": math.sqrt(np.mean(e_a[tail] ** 2)),
        "rms_e_leader": math.sqrt(np.mean(e_l[tail] ** 2)),
        "max_abs_e_d_tail": np.max(np.abs(e_d[tail])),
        "max_abs_e_alpha_tail": np.max(np.abs(e_a[tail])),
        "max_e_leader_tail": np.max(e_l[tail]),
        "settling_time_d": settling(e_d, spec.band_d),
        "settling_time_alpha": settling(e_a, spec.band_alpha),
        "settling_time_leader": settling(e_l, spec.band_leader),
        "final_e_d": e_d[-1],
        "final_e_alpha": e_a[-1],
        "final_e_leader": e_l[-1],
        "min_abs_det_b": np.min(np.abs(run.det_b)),
        "singular_samples": int(run.singular.sum()),
        "min_d": np.min(run.d),
        "peak_v_leader": np.max(np.abs(run.u_leader[:, 0])),
        "peak_omega_leader": np.max(np.abs(run.u_leader[:, 1])),
        "peak_v_follower": np.max(np.abs(run.u_follower[:, 0])),
        "peak_omega_follower": np.max(np.abs(run.u_follower[:, 1])),
        "peak_wheel_speed_leader": np.max(wheel_speed(run.u_leader)),
        "peak_wheel_speed_follower": np.max(wheel_speed(run.u_follower)),
        "samples": n,
        "t_end": run.t[-1],
        "ripple_e_d": np.ptp(e_d[tail]),
        "ripple_e_alpha": np.ptp(e_a[tail]),
        # what the law used against the truth, over every sample (exact: 0)
        "estimation_error_rms_d": math.sqrt(np.mean((run.measured_d - run.d) ** 2)),
        "estimation_error_rms_alpha": math.sqrt(np.mean(np.angle(np.exp(1j * (run.measured_alpha - run.alpha))) ** 2)),
    }
    tail_seconds = (n - 1 - k_tail) * ts
    for who in ("leader", "follower"):
        u = run[f"u_{who}"]
        wheels = physics.wheel_setpoints(run, who)
        out[f"effort_{who}"] = np.sum(u**2) * ts
        out[f"chatter_tv_{who}"] = np.sum(np.abs(np.diff(u[tail], axis=0))) / tail_seconds
        out[f"chatter_tv_wheels_{who}"] = np.sum(np.abs(np.diff(wheels[tail], axis=0))) / tail_seconds
        out[f"chatter_hf_{who}"] = high_frequency_share(u[tail], ts) if spec.spectrum else math.nan
    out["converged"] = bool(
        out["max_abs_e_d_tail"] <= spec.band_d
        and out["max_abs_e_alpha_tail"] <= spec.band_alpha
        and out["max_e_leader_tail"] <= spec.band_leader
    )
    return out | formation_metrics(run)


@pytest.mark.parametrize("variant", ["paper", "tail-0.37", "crossing", "spectrum"])
def test_metrics_are_those_of_the_arrays(paper_run, crossing_run, variant):
    """Every documented metric recomputed from the record: exact where it is a max/min/count
    or a sample's value, 1e-12 relative for the RMS (summation order), 1e-14 for |e_L|."""
    if variant == "paper":
        run = paper_run
    elif variant == "crossing":
        run = crossing_run
    elif variant == "spectrum":  # the FFT metric, on the wheel-level plant (its inputs chatter)
        run = lfsmc.simulate(Scenario.experiment().with_value("metrics.spectrum", True).with_value("sim.t_final", 20.0))
        assert 0.0 < run.metrics()["chatter_hf_follower"] < 1.0
    else:  # another tail fraction and an N whose tail boundary is not a round number
        run = lfsmc.simulate(Scenario.paper().with_value("metrics.tail_fraction", 0.37).with_value("sim.t_final", 33.3))
    m = run.metrics()
    assert set(m) == set(METRIC_NAMES)
    assert isinstance(m["converged"], bool) and isinstance(m["samples"], int)
    expected = recomputed_metrics(run)
    assert set(expected) == set(METRIC_NAMES)
    for name, value in expected.items():
        if name.startswith(("rms_", "effort_", "chatter_")):  # sums: their summation order
            assert m[name] == pytest.approx(value, rel=1e-12, nan_ok=True), name
        else:
            assert m[name] == pytest.approx(value, rel=1e-14, abs=0, nan_ok=True), name
    assert m["min_abs_det_b"] == np.min(np.abs(run.det_b))
    if variant == "paper":
        assert m["converged"] is True and m["singular_samples"] == 0
        assert 0.0 < m["settling_time_d"] < 15.0  # it starts outside the band and settles


def test_run_metrics_gives_the_metrics_of_simulate(paper_run, meeting_run):
    for run in (paper_run, meeting_run):
        metrics, stop = lfsmc.run_metrics(run.scenario)
        assert same_metrics(metrics, run.metrics())
        assert stop == run.stop


@pytest.mark.parametrize("which", ["paper", "crossing"])
def test_det_b_recorded_at_every_sample(paper_run, crossing_run, which):
    """det_b[k] = -(cos alpha_k + l / d_k) at every sample (round-off: 8 eps (1 + l/d))."""
    run = paper_run if which == "paper" else crossing_run
    l = run.scenario.robot.l
    formula = -(np.cos(run.alpha) + l / run.d)
    assert np.all(np.abs(run.det_b - formula) <= 8 * EPS * (1 + l / run.d))


# -------------------------------------------------------------------- files, determinism


@pytest.mark.parametrize("which", ["paper", "meeting"])
def test_npz_round_trip(tmp_path, paper_run, meeting_run, which):
    """save then load: every array bit for bit (same dtype and shape), the scenario, the
    metrics (an early stop's +inf settling times included) and the stop reason."""
    run = paper_run if which == "paper" else meeting_run
    path = tmp_path / "run.npz"
    run.save(path)
    back = SimulationResult.load(path)
    assert set(back.arrays) == set(RECORD_FIELDS)
    for name in RECORD_FIELDS:
        a, b = run[name], back[name]
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes(), name
    assert back.scenario == run.scenario
    assert same_metrics(back.metrics(), run.metrics())
    assert back.stop == run.stop
    if which == "meeting":
        assert math.isinf(back.metrics()["settling_time_d"])


def test_two_runs_are_bit_identical(paper_run):
    again = lfsmc.simulate(Scenario.paper())
    for name in RECORD_FIELDS:
        assert np.ascontiguousarray(again[name]).tobytes() == np.ascontiguousarray(paper_run[name]).tobytes(), name
    assert same_metrics(again.metrics(), paper_run.metrics())


# ------------------------------------------------------------------- singular crossing


def test_a_run_that_crosses_the_singular_bearing(crossing_run):
    """The follower must cross det B = 0: the run completes with finite, bounded inputs, the
    policy acts (singular True) exactly on the samples with |det B| < delta, u_F is the
    policy's matrix times (Lambda sigma + nu) on every sample, and the formation is reached."""
    run = crossing_run
    s = run.scenario
    l, delta = s.robot.l, s.follower.singular_threshold
    assert run.completed
    assert run.det_b[0] > 0 and run.det_b[-1] < 0  # it did cross det B = 0
    assert run.singular.any()
    assert np.array_equal(run.singular, np.abs(run.det_b) < delta)
    assert np.all(np.isfinite(run.u_follower)) and np.all(np.isfinite(run.u_leader))
    v = np.asarray(s.follower.lambda_) * run.sigma_follower + run.nu_follower
    for k in range(len(run.t)):
        matrix, det, engaged = core.damped_b_inverse(run.alpha[k], run.d[k], l, delta)
        assert engaged == run.singular[k]
        expected = np.asarray(matrix) @ v[k]
        bound = max(1 + l / run.d[k], 1 / run.d[k]) / delta * np.sum(np.abs(v[k]))
        assert np.all(np.abs(run.u_follower[k]) <= bound * (1 + 1e-12))
        assert max_abs_diff(run.u_follower[k], expected) <= 1e-10 * (1 + bound)
    m = run.metrics()
    assert m["singular_samples"] > 0 and m["min_abs_det_b"] < delta
    assert m["converged"]


# -------------------------------------------------------------------------- early stops


def test_a_run_whose_front_points_meet_stops_and_keeps_the_samples_before(meeting_run):
    run = meeting_run
    n_full = run.scenario.n_samples()
    assert run.stop is not None and run.stop[0] == "coincident"
    assert "coincide" in run.stop[1]
    n = len(run.t)
    assert 0 < n < n_full
    for name in RECORD_FIELDS:
        assert run[name].shape[0] == n, name
    # every kept sample is a valid one, and d was closing in on zero
    assert np.all(run.d >= 1e-9) and run.d[-1] < 1e-8 and run.d[0] > 0.1
    d_stop = float(re.search(r"d = ([0-9.e+-]+) m", run.stop[1]).group(1))
    assert d_stop < 1e-9
    t_stop = float(re.search(r"t = ([0-9.e+-]+) s", run.stop[1]).group(1))
    assert t_stop == pytest.approx(n * run.scenario.sim.ts)
    # the kept samples are exactly those of a run cut short before the meeting
    short = lfsmc.simulate(run.scenario.with_value("sim.t_final", 9.0))
    assert short.completed
    k = len(short.t)
    for name in RECORD_FIELDS:
        assert np.array_equal(run[name][:k], short[name]), name
    m = run.metrics()
    assert m["samples"] == n and m["t_end"] == run.t[-1] and m["converged"] is False
    assert not run.completed


def test_a_record_too_large_is_refused_naming_sim_t_final():
    too_long = Scenario.paper().with_value("sim.t_final", 1e5)  # 2e7 + 1 samples > 1e7
    assert too_long.n_samples() > lfsmc.scenario.MAX_RECORD_SAMPLES
    with pytest.raises(ScenarioError, match=r"^sim\.t_final"):
        lfsmc.simulate(too_long)
    # the core refuses it too, before allocating anything
    with pytest.raises(ScenarioError, match=r"^sim\.t_final"):
        core.simulate(too_long.core)


def test_a_formation_run_saves_and_loads(tmp_path):
    """A formation's arrays hold its robots.* already: each is written once and read back."""
    from wedge import wedge

    run = lfsmc.simulate(wedge(1.0))
    run.save(tmp_path / "w.npz")
    back = lfsmc.SimulationResult.load(tmp_path / "w.npz")
    assert back.robots.names == run.robots.names
    for name in ("poses", "u", "e_eta"):
        assert np.array_equal(getattr(back.robots, name), getattr(run.robots, name), equal_nan=True)
    for name, metrics in run.robot_metrics().items():
        got = back.robot_metrics()[name]
        assert got.keys() == metrics.keys()
        assert np.array_equal(
            np.array(list(got.values()), dtype=float), np.array(list(metrics.values()), dtype=float), equal_nan=True
        )
