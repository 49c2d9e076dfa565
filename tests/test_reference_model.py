"""Tests OF tests/reference_model.py itself (no lfsmc needed).

The reference is what lfsmc is held to, so it must stand on its own: eq. (13) against the
plant, the determinant of B, the sampled-data order, and the paper scenario's behaviour.
The last tests hold the benchmark kernels (benches/closed_loop_*.py) to the reference.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

# The reference is a plain module next to this file, not part of any package; make it
# importable whatever pytest's import mode is.
TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))
import reference_model as ref  # noqa: E402

BENCHES = TESTS.parent / "benches"


def _bench_module(name: str):
    """Import benches/<name>.py (benches/ is not a package); its siblings become importable."""
    if str(BENCHES) not in sys.path:
        sys.path.insert(0, str(BENCHES))
    spec = importlib.util.spec_from_file_location(name, BENCHES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def paper_run():
    return ref.simulate_reference(ref.paper_params())


# --------------------------------------------------------------------------------------
# building blocks
# --------------------------------------------------------------------------------------


def test_wrap_range_and_branch():
    a = np.linspace(-50.0, 50.0, 100_001)
    w = ref.wrap(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    # wrap(a) - a is a multiple of 2 pi
    turns = (w - a) / (2 * np.pi)
    assert np.max(np.abs(turns - np.round(turns))) < 1e-12
    assert ref.wrap(np.pi) == np.pi and ref.wrap(-np.pi) == np.pi
    assert ref.wrap(3 * np.pi) == pytest.approx(np.pi)


def _exact_flow(pose, u, t):
    """Eq. (1)'s exact solution from `pose` for time t with u = (v, omega) held (an arc)."""
    x, y, th = pose
    v, w = u
    if abs(w) < 1e-12:
        return np.array([x + v * t * np.cos(th), y + v * t * np.sin(th), th])
    th_t = th + w * t
    return np.array([x + v / w * (np.sin(th_t) - np.sin(th)), y - v / w * (np.cos(th_t) - np.cos(th)), th_t])


def _eta(leader_pose, follower_pose, l):
    return ref.relative_state(ref.front_point(leader_pose, l), ref.front_point(follower_pose, l), follower_pose[2])


def test_relative_rate_matches_finite_differences_of_the_flow():
    # eq. (13) against a central difference of (d, alpha) along the exact flow of eq. (1).
    # h = 1e-5: truncation ~ h^2/6 |eta'''| <~ 1e-8 for d >= 0.1, round-off ~ eps/h ~ 1e-10;
    # tolerance 1e-6 abs + 1e-6 rel leaves margin yet catches any wrong entry or sign.
    rng = np.random.default_rng(20240613)
    h = 1e-5
    checked = 0
    while checked < 300:
        l = rng.uniform(0.05, 0.2)
        leader = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-10, 10)])  # theta unwrapped
        follower = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-10, 10)])
        u_l = np.array([rng.uniform(-1, 1), rng.uniform(-2, 2)])
        u_f = np.array([rng.uniform(-1, 1), rng.uniform(-2, 2)])
        d0, _ = _eta(leader, follower, l)
        if d0 < 0.1:  # away from d = 0, where (d, alpha) is undefined
            continue
        d_p, a_p = _eta(_exact_flow(leader, u_l, h), _exact_flow(follower, u_f, h), l)
        d_m, a_m = _eta(_exact_flow(leader, u_l, -h), _exact_flow(follower, u_f, -h), l)
        fd = np.array([(d_p - d_m) / (2 * h), ref.wrap(a_p - a_m) / (2 * h)])  # alpha is wrapped
        analytic = ref.relative_rate(leader, follower, u_l, u_f, l)
        np.testing.assert_allclose(analytic, fd, rtol=1e-6, atol=1e-6)
        checked += 1


def test_det_b_formula():
    rng = np.random.default_rng(7)
    for _ in range(500):
        alpha, d, l = rng.uniform(-4, 4), rng.uniform(0.02, 2.0), rng.uniform(0.05, 0.2)
        expected = -(np.cos(alpha) + l / d)
        assert np.linalg.det(ref.matrix_b(alpha, d, l)) == pytest.approx(expected, rel=1e-12, abs=1e-14)


def test_det_b_vanishes_on_the_singular_bearing():
    # docs/model.md: for d > l, B is singular at alpha = +-acos(-l/d) (paper: +-1.946 rad).
    l, d = 0.11, 0.3
    alpha = np.arccos(-l / d)
    assert alpha == pytest.approx(1.946, abs=1e-3)
    for a in (alpha, -alpha):
        assert abs(np.linalg.det(ref.matrix_b(a, d, l))) < 1e-15


def test_front_point_rate_is_a_l_times_u():
    # eq. (4): chi' = A_l(theta) u, along the exact flow.
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(50):
        pose = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-10, 10)])
        u = np.array([rng.uniform(-1, 1), rng.uniform(-2, 2)])
        l = rng.uniform(0.05, 0.2)
        fd = (ref.front_point(_exact_flow(pose, u, h), l) - ref.front_point(_exact_flow(pose, u, -h), l)) / (2 * h)
        np.testing.assert_allclose(ref.matrix_a_l(pose[2], l) @ u, fd, rtol=1e-8, atol=1e-8)


# --------------------------------------------------------------------------------------
# the sampled-data order of one sample (docs/model.md), read back from the record
# --------------------------------------------------------------------------------------


def test_record_shapes_and_times():
    rec = ref.simulate_reference(ref.paper_params(sim={"t_final": 0.1}))
    n = 21  # round(0.1 / 0.005) + 1
    assert rec["t"].shape == (n,) and rec["t"][-1] == pytest.approx(0.1)
    for key in ("leader", "follower"):
        assert rec[key].shape == (n, 3)
    for key in ("d", "alpha", "det_b"):
        assert rec[key].shape == (n,)
    for key in (
        "reference",
        "leader_front",
        "follower_front",
        "e_leader",
        "e_eta",
        "u_leader",
        "u_follower",
        "sigma_leader",
        "sigma_follower",
        "nu_leader",
        "nu_follower",
    ):
        assert rec[key].shape == (n, 2)
        assert np.all(np.isfinite(rec[key]))


@pytest.mark.parametrize("substeps", [1, 3])
def test_sample_order(substeps):
    p = ref.paper_params(sim={"t_final": 0.5, "substeps": substeps})
    rec = ref.simulate_reference(p)
    ts, l = p["sim"]["ts"], p["robot"]["l"]
    # Integrators start at zero and are advanced after use: sigma_k = e_k + beta z_k with
    # z_k = Ts sum_{j<k} e_j, and nu_k = Ts M sum_{j<k} sign(sigma_j).
    for side, e_key, robot in (("leader", "e_leader", "leader"), ("follower", "e_eta", "follower")):
        beta, m = np.array(p[robot]["beta"]), np.array(p[robot]["m"])
        e, sigma, nu = rec[e_key], rec[f"sigma_{side}"], rec[f"nu_{side}"]
        z = ts * np.vstack([np.zeros(2), np.cumsum(e, axis=0)[:-1]])
        np.testing.assert_allclose(sigma, e + beta * z, rtol=0, atol=1e-15)
        nu_expected = ts * m * np.vstack([np.zeros(2), np.cumsum(np.sign(sigma), axis=0)[:-1]])
        np.testing.assert_allclose(nu, nu_expected, rtol=0, atol=1e-15)
    # Inputs are the laws evaluated on sample k's quantities.
    for k in (0, 7, len(rec["t"]) - 1):  # the last sample's input is computed too
        lam_l, lam_f = np.array(p["leader"]["lambda"]), np.array(p["follower"]["lambda"])
        u_l = -np.linalg.solve(
            ref.matrix_a_l(rec["leader"][k, 2], l), lam_l * rec["sigma_leader"][k] + rec["nu_leader"][k]
        )
        u_f = np.linalg.solve(
            ref.matrix_b(rec["alpha"][k], rec["d"][k], l), lam_f * rec["sigma_follower"][k] + rec["nu_follower"][k]
        )
        np.testing.assert_allclose(rec["u_leader"][k], u_l, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(rec["u_follower"][k], u_f, rtol=1e-12, atol=1e-15)
    # The plant moves from sample k to k+1 under u_k held, by `substeps` RK4 steps.
    h = ts / substeps
    for k in (0, 5, len(rec["t"]) - 2):
        for robot in ("leader", "follower"):
            pose = rec[robot][k]
            for _ in range(substeps):
                pose = ref.rk4_step(pose, rec[f"u_{robot}"][k], h)
            np.testing.assert_allclose(rec[robot][k + 1], pose, rtol=0, atol=1e-15)
    # The recorded det B is that of the matrix the follower law used.
    np.testing.assert_allclose(rec["det_b"], -(np.cos(rec["alpha"]) + l / rec["d"]), rtol=1e-12)
    # Errors and front points follow eqs. (3), (7), (8) and chi*(t).
    np.testing.assert_allclose(rec["e_leader"], rec["leader_front"] - rec["reference"], atol=1e-15)
    assert np.all(rec["alpha"] > -np.pi) and np.all(rec["alpha"] <= np.pi)


# --------------------------------------------------------------------------------------
# the paper scenario
# --------------------------------------------------------------------------------------


def test_paper_scenario_converges(paper_run):
    rec = paper_run
    tail = rec["t"] >= rec["t"][-1] - 10.0  # the last 10 s of 60 s
    d_err = np.abs(rec["d"][tail] - 0.3)
    alpha_err = np.abs(ref.wrap(rec["alpha"][tail] - np.pi / 2))
    leader_err = np.hypot(*(rec["leader_front"][tail] - rec["reference"][tail]).T)
    # The steady state is a periodic band, not a point: chi*' = R omega is not fed forward
    # and rotates at R omega^2 = 0.02 m/s^2 > M = 0.01, so nu cannot cancel it and the PI
    # part leaves ~|s / (s^2 + Lambda s + Lambda beta)| R omega ~ 2.5e-3 m (measured:
    # |d - d*| <= 2.7e-3, |alpha - alpha*| <= 2.2e-3, |chi_L - chi*| <= 2.5e-3, stable from
    # 10 s to 200 s). Hence 5e-3 for d, not 1e-3.
    assert d_err.max() < 5e-3
    assert alpha_err.max() < 1e-2
    assert leader_err.max() < 1e-2
    # The paper's run never comes near the singular set of B (docs: threshold 0.05).
    assert np.min(np.abs(rec["det_b"])) > 0.3
    # theta is recorded unwrapped: the robots have made about two turns (omega t = 12 rad).
    assert rec["leader"][-1, 2] > 2 * np.pi


def test_unknown_or_non_ideal_settings_are_refused():
    with pytest.raises(ValueError):
        ref.simulate_reference({"sim": {"tfinal": 1.0}})
    with pytest.raises(ValueError):
        ref.simulate_reference({"plant": {"kind": "wheels"}})
    with pytest.raises(ValueError):
        ref.simulate_reference({"disturbance": {"leader": {"kind": "constant"}}})


# --------------------------------------------------------------------------------------
# the benchmark kernels against the reference
# --------------------------------------------------------------------------------------


def _max_abs_diff(a: dict, b: dict) -> dict[str, float]:
    # the benchmark kernels sense exactly and record no measured poses, and have no link
    # and no onboard sensor
    return {
        key: float(np.max(np.abs(np.asarray(a[key]) - np.asarray(b[key]))))
        for key in b
        if not key.startswith("measured_") and key not in ("u_leader_received", "link_received", "measurement_valid")
    }


def test_numpy_kernels_match_reference():
    loop = _bench_module("closed_loop_numpy")
    p = ref.paper_params(sim={"t_final": 10.0})
    expected = ref.simulate_reference(p)
    diffs = _max_abs_diff(loop.simulate_numpy_loop(p), expected)
    assert max(diffs.values()) < 1e-12, diffs
    leader, follower = loop.final_states_numpy_batch(p, [0.0, 0.01])
    np.testing.assert_allclose(leader[0], expected["leader"][-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(follower[0], expected["follower"][-1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("substeps", [1, 3])
def test_numba_single_run_matches_reference(paper_run, substeps):
    pytest.importorskip("numba", reason='needs numba: pip install ".[bench]" (.[test] installs it)')
    numba_loop = _bench_module("closed_loop_numba")
    if substeps == 1:
        p, expected = ref.paper_params(), paper_run  # the full 60 s paper run
    else:
        p = ref.paper_params(sim={"t_final": 10.0, "substeps": substeps})
        expected = ref.simulate_reference(p)
    diffs = _max_abs_diff(numba_loop.simulate_numba(p), expected)
    assert max(diffs.values()) < 1e-12, diffs


def test_batch_kernels_agree_run_by_run():
    pytest.importorskip("numba", reason='needs numba: pip install ".[bench]" (.[test] installs it)')
    loop = _bench_module("closed_loop_numpy")
    numba_loop = _bench_module("closed_loop_numba")
    p = ref.paper_params(sim={"t_final": 5.0})
    offsets = np.random.default_rng(1).uniform(-0.05, 0.05, 6)
    leader_np, follower_np = loop.final_states_numpy_batch(p, offsets)
    leader_nb, follower_nb = numba_loop.final_states_numba_batch(p, offsets)
    np.testing.assert_allclose(leader_nb, leader_np, rtol=0, atol=1e-12)
    np.testing.assert_allclose(follower_nb, follower_np, rtol=0, atol=1e-12)
    # and a batch run equals the single run started from the same pose
    single = numba_loop.simulate_numba(
        ref.paper_params(sim={"t_final": 5.0}, follower={"pose": [0.1 + offsets[2], -0.4, np.pi / 2]})
    )
    np.testing.assert_allclose(follower_nb[2], single["follower"][-1], rtol=0, atol=1e-12)
