"""The paper's experiment (docs/experiment.md) through full runs of the core.

Every band asserted here is the one docs/experiment.md states, with the value measured on
the reference build beside it in a comment. The Rust unit tests (rust/core/model/wheels.rs,
sensing.rs, disturbance.rs) test each model piece alone; these tests check what the pieces
do inside the closed loop.
"""

import json
import math

import numpy as np
import pytest

from lfsmc import RECORD_FIELDS, Scenario, SimulationResult, simulate
from lfsmc.cli import main
from lfsmc.physics import achieved_velocity, wheel_setpoints
from lfsmc.plot import RUN_FIGURES
from lfsmc.reproduce import DATA_FILES, experiment_metrics

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

#: The constant follower disturbance of the robustness tests: (v [m/s], omega [rad/s]),
#: about half the follower's steady (v, omega) ~ (0.04 m/s, 0.2 rad/s) on its circle.
W_FOLLOWER = (0.02, 0.1)


@pytest.fixture(scope="module")
def experiment():
    return simulate(Scenario.experiment())


def tail(result):
    """The metrics' tail window (docs/metrics.md): samples k >= floor((1 - f)(N - 1))."""
    n = len(result.t)
    return slice(math.floor((1.0 - result.scenario.metrics.tail_fraction) * (n - 1)), None)


def with_disturbance(s, who, kind, amplitude, **keys):
    s = s.with_value(f"disturbance.{who}.kind", kind).with_value(f"disturbance.{who}.amplitude", list(amplitude))
    for key, value in keys.items():
        s = s.with_value(f"disturbance.{who}.{key}", value)
    return s


def b_matrix(alpha, d, l):
    """docs/model.md's B(alpha, d)."""
    return np.array([[math.cos(alpha), -l * math.sin(alpha)], [-math.sin(alpha) / d, -1.0 - l / d * math.cos(alpha)]])


def records_equal(a, b):
    return all(a[name].tobytes() == b[name].tobytes() for name in RECORD_FIELDS)


# ------------------------------------------------------------------ the scenario itself


def test_experiment_scenario_is_the_papers_setup():
    s = Scenario.experiment()
    # section 4 of the paper
    assert (s.robot.l, s.robot.wheel_radius) == (0.11, 0.03)
    assert (s.reference.kind, s.reference.radius) == ("circle", 0.5)
    assert (s.formation.d_star, s.formation.alpha_star) == (0.3, math.pi / 2)
    assert (s.follower.beta, s.follower.lambda_, s.follower.m) == ((2.0, 3.0), (2.0, 3.0), (0.01, 0.01))
    assert (s.leader.beta, s.leader.lambda_, s.leader.m) == ((4.0, 3.0), (4.0, 3.0), (0.01, 0.01))
    assert s.sim.ts == 0.005
    p = s.plant
    assert (p.kind, p.kp, p.ki, p.tt, p.voltage, p.gear_ratio, p.encoder_cpr) == (
        "wheels",
        6.0,
        60.0,
        0.1,
        12.0,
        19.0,
        64,
    )
    assert s.measurement.position_resolution == 0.0005
    # the ideal everywhere else: no noise, no disturbance
    assert (s.measurement.position_noise, s.measurement.heading_noise) == (0.0, 0.0)
    assert s.disturbance.leader.kind == s.disturbance.follower.kind == "none"


# ----------------------------------------------------------------- it converges (bands)


def test_experiment_converges_within_the_documented_bands(experiment):
    m = experiment.metrics()
    assert experiment.completed and m["converged"]
    # settling (docs/experiment.md: d < 10 s, alpha < 8 s, leader < 4 s; measured 6.82, 4.36, 2.18)
    assert m["settling_time_d"] < 10.0
    assert m["settling_time_alpha"] < 8.0
    assert m["settling_time_leader"] < 4.0
    # the tail ripple (measured 6.8 mm, 5.3 mrad, 2.4 mm; rms 4.1 mm, 2.0 mrad, 1.3 mm)
    assert m["max_abs_e_d_tail"] < 0.010
    assert m["max_abs_e_alpha_tail"] < 0.010
    assert m["max_e_leader_tail"] < 0.004
    assert m["rms_e_d"] < 0.006 and m["rms_e_alpha"] < 0.004 and m["rms_e_leader"] < 0.002
    # ... oscillates around zero: the tail means are far below the ripple (measured 3e-6 m, -1.2e-4 rad)
    k = tail(experiment)
    assert abs(experiment.e_eta[k, 0].mean()) < 5e-4
    assert abs(experiment.e_eta[k, 1].mean()) < 1e-3


def test_the_initial_transient_saturates_the_followers_wheels(experiment):
    """The default initial poses (an assumption) make the follower ask for more than its
    motors' no-load speed for about 0.3 s and bring alpha within a hair of the singular
    bearing; docs/experiment.md documents both."""
    limit = experiment.scenario.plant.free_speed
    w = np.abs(wheel_setpoints(experiment, "follower")).max(axis=1)
    over = np.flatnonzero(w > limit)
    assert 20 <= over.size <= 200  # measured 64 samples (0.32 s)
    assert experiment.t[over].min() > 0.3 and experiment.t[over].max() < 2.0  # measured 0.565 .. 1.175 s
    assert w.max() > 1.1 * limit  # measured 67.7 rad/s against 55.5
    # the leader's wheels never saturate (measured peak 12.4 rad/s)
    assert np.abs(wheel_setpoints(experiment, "leader")).max() < 0.5 * limit
    # the same poses on the ideal unicycles need at most 37.6 rad/s: the wheel lag causes it
    ideal = simulate(Scenario.experiment().with_value("plant.kind", "kinematic"))
    assert np.abs(wheel_setpoints(ideal, "follower")).max() < limit
    # the near-singular transient (measured min |det B| = 0.0517, threshold 0.05)
    m = experiment.metrics()
    assert 0.03 < m["min_abs_det_b"] < 0.1
    assert ideal.metrics()["min_abs_det_b"] > 0.25  # measured 0.314


def test_achieved_velocity_follows_the_command_after_the_transient(experiment):
    """The PI wheel loops make the body velocity track the command to within a few encoder
    counts once the transient is over (v: 0.03 m/s per count per sample at the rim)."""
    k = tail(experiment)
    for who in ("leader", "follower"):
        got = achieved_velocity(experiment, who)[k][:-1]
        cmd = experiment[f"u_{who}"][k][:-1]
        rms = np.sqrt(np.mean((got - cmd) ** 2, axis=0))
        assert rms[0] < 0.02 and rms[1] < 0.1, (who, rms)  # measured <= 0.009 m/s, 0.03 rad/s


def test_gains_on_rad_per_s_would_make_the_wheel_loops_chatter(experiment):
    """kp = 6, ki = 60 on the wheel-speed error in rad/s is kp = 6/r, ki = 60/r on the rim
    speed: the wheel loops then limit-cycle rail to rail and the body velocity no longer
    follows the command (docs/experiment.md, "PI gain units")."""
    r = experiment.scenario.robot.wheel_radius
    rad = simulate(Scenario.experiment().with_value("plant.kp", 6.0 / r).with_value("plant.ki", 60.0 / r))
    assert rad.completed
    k = tail(rad)

    def tracking(run):
        got = achieved_velocity(run, "follower")[k][:-1]
        return np.sqrt(np.mean((got[:, 1] - run.u_follower[k][:-1, 1]) ** 2))

    assert tracking(rad) > 10 * tracking(experiment)  # measured 0.58 against 0.027 rad/s
    # the formation survives, with a ripple in alpha several times the experiment's
    # (measured 36 against 5.3 mrad; whether it stays inside the 0.05 rad band is round-off luck)
    assert rad.metrics()["max_abs_e_alpha_tail"] > 3 * experiment.metrics()["max_abs_e_alpha_tail"]


def test_wheel_ripple_is_the_nu_relay_amplified_by_the_wheel_lag(experiment):
    """The steady ripple of d comes from nu's relay (M sign sigma), not from the missing
    feedforward: with M = 0 on both robots it all but vanishes; the wheel lag makes it larger
    than on ideal unicycles. The leader's own lag is the missing feedforward: M = 0 keeps it."""
    zero = Scenario.experiment().with_value("leader.m", [0.0, 0.0]).with_value("follower.m", [0.0, 0.0])
    no_nu = simulate(zero).metrics()
    m = experiment.metrics()
    assert no_nu["max_abs_e_d_tail"] < 0.05 * m["max_abs_e_d_tail"]  # measured 9e-5 against 6.8e-3 m
    assert 0.5 < no_nu["max_e_leader_tail"] / m["max_e_leader_tail"] < 1.5  # measured 2.24 against 2.43 mm
    ideal = simulate(Scenario.experiment().with_value("plant.kind", "kinematic")).metrics()
    assert m["max_abs_e_d_tail"] > 1.5 * ideal["max_abs_e_d_tail"]  # measured 6.8 against 2.6 mm


# ---------------------------------------------------------------------- disturbances


@pytest.fixture(scope="module")
def disturbed():
    """The experiment with W_FOLLOWER on the follower, with the paper's M and with M = 0, and
    the same two without the disturbance (the baselines of nu and sigma)."""
    base = Scenario.experiment()
    dist = with_disturbance(base, "follower", "constant", W_FOLLOWER)
    no_m = [0.0, 0.0]
    return {
        "base": simulate(base),
        "dist": simulate(dist),
        "base_m0": simulate(base.with_value("follower.m", no_m)),
        "dist_m0": simulate(dist.with_value("follower.m", no_m)),
    }


def test_constant_follower_disturbance_is_absorbed_by_nu(disturbed):
    run, base = disturbed["dist"], disturbed["base"]
    m = run.metrics()
    assert run.completed and m["converged"]
    assert m["settling_time_d"] < 15.0 and m["settling_time_alpha"] < 10.0  # measured 10.6, 5.6
    k = tail(run)
    assert abs(run.e_eta[k, 0].mean()) < 5e-4 and abs(run.e_eta[k, 1].mean()) < 1e-3
    # on the sliding surface (sigma ~ 0), nu carries the disturbance's image in the error
    # dynamics: sigma' = -Lambda sigma - nu + Psi, Psi gains -B(alpha*, d*) w
    s = run.scenario
    expected = -b_matrix(s.formation.alpha_star, s.formation.d_star, s.robot.l) @ np.array(W_FOLLOWER)
    shift = run.nu_follower[k].mean(axis=0) - base.nu_follower[k].mean(axis=0)
    np.testing.assert_allclose(shift, expected, rtol=0.05)  # measured (0.0110, 0.1665) vs (0.0110, 0.1667)
    assert np.all(np.abs(run.sigma_follower[k].mean(axis=0)) < 1e-3)


def test_with_m_zero_the_integral_absorbs_it_and_sigma_stays_off_zero(disturbed):
    run, base = disturbed["dist_m0"], disturbed["base_m0"]
    m = run.metrics()
    assert run.completed and m["converged"]
    k = tail(run)
    # the error still goes to zero: sigma = e + beta z holds the integral
    assert abs(run.e_eta[k, 0].mean()) < 5e-4 and abs(run.e_eta[k, 1].mean()) < 1e-3
    assert not np.any(run.nu_follower)
    # the difference: sigma settles at Lambda^-1 Psi instead of 0
    s = run.scenario
    expected = -b_matrix(s.formation.alpha_star, s.formation.d_star, s.robot.l) @ np.array(W_FOLLOWER)
    lam = np.array(s.follower.lambda_)
    shift = lam * (run.sigma_follower[k].mean(axis=0) - base.sigma_follower[k].mean(axis=0))
    np.testing.assert_allclose(shift, expected, rtol=0.05)
    # ... and without nu's relay the ripple is far smaller (measured 1.4 against 7.6 mm)
    assert m["max_abs_e_d_tail"] < 0.4 * disturbed["dist"].metrics()["max_abs_e_d_tail"]


def test_without_integral_and_nu_a_steady_offset_remains():
    """beta -> 0 (it must be > 0) and M = 0 leave the proportional law alone: a steady
    offset; beta -> 0 with the paper's M: nu alone absorbs it."""
    dist = with_disturbance(Scenario.experiment(), "follower", "constant", W_FOLLOWER)
    tiny = [1e-9, 1e-9]
    p_only = simulate(dist.with_value("follower.beta", tiny).with_value("follower.m", [0.0, 0.0]))
    k = tail(p_only)
    assert not p_only.metrics()["converged"]
    assert abs(p_only.e_eta[k, 1].mean()) > 0.03  # measured -0.054 rad
    nu_only = simulate(dist.with_value("follower.beta", tiny))
    assert nu_only.metrics()["converged"]
    assert abs(nu_only.e_eta[k, 0].mean()) < 5e-4 and abs(nu_only.e_eta[k, 1].mean()) < 1e-3


@pytest.mark.parametrize("kind", ["constant", "sine", "bounded-random"])
def test_disturbances_in_a_full_run_stay_within_their_bound(kind):
    """On ideal unicycles the achieved body velocity is the command plus the disturbance, so
    the disturbance a run applied can be read back from its poses."""
    amp = (0.03, 0.2)
    s = with_disturbance(
        Scenario.paper().with_value("sim.t_final", 10.0), "follower", kind, amp, frequency=[2.0, 3.0], hold=0.1
    )
    run = simulate(s)
    w = (achieved_velocity(run, "follower") - run.u_follower)[:-1]
    eps = 1e-9
    assert np.all(np.abs(w[:, 0]) <= amp[0] + eps) and np.all(np.abs(w[:, 1]) <= amp[1] + eps)
    if kind == "constant":
        np.testing.assert_allclose(w, np.broadcast_to(amp, w.shape), atol=eps)
    if kind == "bounded-random":
        # piecewise constant over hold = 0.1 s = 20 samples, and it fills its range
        blocks = w[: 20 * (len(w) // 20)].reshape(-1, 20, 2)
        assert np.all(np.ptp(blocks, axis=1) < 1e-9)
        assert np.abs(w[:, 1]).max() > 0.9 * amp[1]
    # the leader is untouched
    lw = (achieved_velocity(run, "leader") - run.u_leader)[:-1]
    assert np.abs(lw).max() < eps


# ------------------------------------------------------------------------ determinism


def test_a_run_is_a_pure_function_of_its_scenario(tmp_path):
    s = with_disturbance(Scenario.experiment(), "follower", "bounded-random", (0.02, 0.1))
    s = with_disturbance(s, "leader", "bounded-random", (0.01, 0.05), hold=0.05)
    s = s.with_value("measurement.position_noise", 0.0005).with_value("measurement.heading_noise", 0.005)
    s = s.with_value("sim.seed", 7).with_value("sim.t_final", 10.0)
    a, b = simulate(s), simulate(s)
    assert records_equal(a, b)
    # the same file gives the same record, bit for bit
    path = tmp_path / "s.toml"
    s.write_toml(path)
    assert records_equal(a, simulate(path))
    # ... and so does the saved run
    a.save(tmp_path / "a.npz")
    assert records_equal(a, SimulationResult.load(tmp_path / "a.npz"))
    # another seed, another run
    c = simulate(s.with_value("sim.seed", 8))
    assert not np.array_equal(a.follower, c.follower)
    assert not np.array_equal(a.leader, c.leader)


# -------------------------------------------------------------------------- reproduce


def test_reproduce_writes_all_its_files_and_they_load(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for word in ("rms e_d", "settling time d", "converged", "yes"):
        assert word in printed
    for name in (*DATA_FILES, *RUN_FIGURES):
        assert (out / name).is_file(), name
        assert name in printed
    # the exact scenario that produced them
    scenario = Scenario.from_toml(out / "scenario.toml")
    assert scenario == Scenario.experiment()
    saved = SimulationResult.load(out / "run.npz")
    assert saved.scenario == scenario
    fresh = simulate(scenario)
    assert records_equal(saved, fresh)
    # metrics.json: strict JSON (no NaN/inf), the run's metrics
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert metrics == json.loads(json.dumps(experiment_metrics(fresh)))
    for key in (
        "rms_e_d",
        "rms_e_alpha",
        "rms_e_leader",
        "settling_time_d",
        "settling_time_alpha",
        "settling_time_leader",
        "peak_v_leader",
        "peak_omega_leader",
        "peak_v_follower",
        "peak_omega_follower",
        "peak_wheel_setpoint_follower",
        "saturated_samples_follower",
    ):
        assert isinstance(metrics[key], (int, float)), key
    assert metrics["converged"] is True
    for name in RUN_FIGURES:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 20_000, name


def test_metrics_json_writes_null_for_never_settled():
    # a proportional-only follower (beta -> 0, M = 0) keeps a steady alpha offset of about
    # 0.11 rad, outside the 0.05 rad band to the end
    s = Scenario.experiment().with_value("follower.beta", [1e-9, 1e-9]).with_value("follower.m", [0.0, 0.0])
    metrics = experiment_metrics(simulate(s))
    assert metrics["settling_time_alpha"] is None and metrics["converged"] is False
    text = json.dumps(metrics, allow_nan=False)
    assert "null" in text
