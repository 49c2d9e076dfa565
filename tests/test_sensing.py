"""A follower's onboard range-bearing sensor and its filter (docs/model.md, "Onboard
sensing", "The estimator").

The deterministic part (field of view, range, rate, latency, the hold, the target before
the first measurement, the EKF's prediction and updates) against the independent model of
tests/reference_model.py to 1e-9; the noise and the dropouts by their moments; what the
filter buys; the defaults unchanged; lanes and seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import lfsmc
import lfsmc.formation
import reference_model as ref
from lanes import assert_lanes_are_runs_alone
from lfsmc import RECORD_FIELDS, Scenario, ScenarioError
from lfsmc.scenario import CONTROLLERS, LAWS
from test_networks import with_values

REF_TOL = 1e-9  # absolute, every array, whole run (as tests/test_networks.py)


ONBOARD = {"sensor.kind": "onboard"}
# the paper's formation keeps the leader to the follower's right (alpha* = pi/2): a camera
# looking right, 1.2 rad wide, 0.8 m deep. From (-0.6, -0.6) at heading 2.4 rad the leader
# is out of range until its circle brings it near (sample 2648): the follower stands still
# till then, and no pose on the way meets the singular set (the model has no policy there).
SIDE_CAMERA = ONBOARD | {"sensor.axis": math.pi / 2, "sensor.fov": 1.2, "sensor.max_range": 0.8}
CASES = {
    "every-sample": ONBOARD,
    "rate-latency": ONBOARD | {"sensor.rate": 40.0, "sensor.latency": 0.02},
    "side-camera": SIDE_CAMERA | {"follower.pose": [-0.6, -0.6, 2.4]},
    "narrow-view-feedforward": ONBOARD
    | {
        "sensor.axis": 1.3,
        "sensor.fov": 1.0,
        "sensor.rate": 50.0,
        "sensor.latency": 0.01,
        "follower.feedforward": True,
    },
    "with-motion-capture-latency": ONBOARD | {"measurement.latency": 0.015, "sensor.latency": 0.01},
    # the estimator: predicted across 6 samples of latency and between measurements
    "ekf-rate-latency": ONBOARD | {"sensor.estimator": "ekf", "sensor.rate": 20.0, "sensor.latency": 0.03},
    "ekf-feedforward": ONBOARD
    | {"sensor.estimator": "ekf", "sensor.rate": 50.0, "sensor.latency": 0.02, "follower.feedforward": True},
    "ekf-side-camera": SIDE_CAMERA
    | {"follower.pose": [-0.6, -0.6, 2.4], "sensor.estimator": "ekf", "sensor.rate": 40.0, "sensor.latency": 0.01},
}


@pytest.mark.parametrize("values", CASES.values(), ids=CASES.keys())
def test_onboard_sensing_agrees_with_the_independent_model_on_every_array(values):
    s = with_values(values)
    run = lfsmc.simulate(s)
    expected = ref.simulate_reference(s.to_dict())
    assert run.completed and not run.singular.any()  # the model has no singularity policy
    assert set(RECORD_FIELDS) == set(expected) | {"singular", "safety_active", "safety_infeasible"}
    for name, want in expected.items():
        got = run[name].astype(float)
        assert np.max(np.abs(got - want)) <= REF_TOL, (name, np.max(np.abs(got - want)))


def test_the_side_camera_sees_the_leader_only_in_its_view_and_holds_between():
    s = with_values(CASES["side-camera"])
    run = lfsmc.simulate(s)
    assert not run.singular.any()
    valid = run.measurement_valid
    assert not valid[0] and valid.any() and not valid.all()  # out of range at first, then in
    first = int(np.argmax(valid))
    # before the first measurement the law sees the target: it stands still
    assert np.all(run.measured_d[:first] == s.formation.d_star)
    assert np.all(run.measured_alpha[:first] == s.formation.alpha_star)
    assert np.all(run.u_follower[:first] == 0.0)
    # where a measurement came it is the truth (no noise, no latency); else the last one
    assert np.array_equal(run.measured_d[valid], run.d[valid])
    last = np.maximum.accumulate(np.where(valid, np.arange(len(valid)), 0))
    assert np.array_equal(run.measured_d[first:], run.d[last[first:]])
    in_view = np.abs(np.angle(np.exp(1j * (run.alpha - math.pi / 2)))) <= 0.6
    assert np.array_equal(valid, in_view & (run.d <= 0.8))


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_follower_that_never_sees_its_leader_stands_still(law, controller):
    """docs/model.md: before its first measurement a follower's law sees its target (e = 0);
    every law and controller then commands nothing, so it stays where it started."""
    s = with_values(ONBOARD | {"sensor.axis": -math.pi / 2, "sensor.fov": 0.1}, t_final=5.0)
    s = s.with_value("follower.law", law).with_value("follower.controller", controller)
    run = lfsmc.simulate(s)
    assert not run.measurement_valid.any()
    assert np.all(run.u_follower == 0.0) and np.all(run.follower == run.follower[0])


def test_noise_and_dropout_have_their_moments():
    s = with_values(
        ONBOARD | {"sensor.range_noise": 0.004, "sensor.bearing_noise": 0.01, "sensor.dropout": 0.3}, t_final=60.0
    )
    run = lfsmc.simulate(s)
    n = len(run.t)
    fresh = run.measurement_valid
    kept = fresh.mean()
    assert abs(kept - 0.7) < 4 * math.sqrt(0.21 / n), kept  # binomial, 4 standard deviations
    range_error = run.measured_d[fresh] - run.d[fresh]
    bearing_error = np.angle(np.exp(1j * (run.measured_alpha[fresh] - run.alpha[fresh])))
    for error, sigma in ((range_error, 0.004), (bearing_error, 0.01)):
        m = len(error)
        assert abs(error.mean()) < 4 * sigma / math.sqrt(m)
        assert abs(error.std() / sigma - 1) < 4 / math.sqrt(2 * m)  # the std's standard error
    assert run.completed and run.metrics()["rms_e_d"] < 0.05


NOISY = ONBOARD | {"sensor.range_noise": 0.005, "sensor.bearing_noise": 0.02, "sensor.rate": 20.0}


def estimation_error(run: lfsmc.SimulationResult) -> tuple[float, float]:
    """RMS of (d, alpha) as the law used them against the truth, after the first quarter."""
    k = len(run.t) // 4
    d = run.measured_d[k:] - run.d[k:]
    alpha = np.angle(np.exp(1j * (run.measured_alpha[k:] - run.alpha[k:])))
    return float(np.sqrt(np.mean(d**2))), float(np.sqrt(np.mean(alpha**2)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_with_its_leaders_input_the_filter_beats_holding_the_newest_measurement(seed):
    """A noisy sensor at 20 Hz, 50 ms late, feed-forward (the leader's input over the link):
    the EKF's estimate is nearer the truth than the held measurement, in d and in alpha, on
    each seed, and the formation is kept closer."""
    base = NOISY | {"sensor.latency": 0.05, "sensor.ekf_bearing_sd": 0.02, "follower.feedforward": True}
    held, filtered = (
        lfsmc.simulate(with_values(base | {"sensor.estimator": e, "sim.seed": seed}, t_final=60.0))
        for e in ("none", "ekf")
    )
    (held_d, held_alpha), (ekf_d, ekf_alpha) = estimation_error(held), estimation_error(filtered)
    assert ekf_d < 0.5 * held_d and ekf_alpha < 0.5 * held_alpha, (held_d, ekf_d, held_alpha, ekf_alpha)
    assert filtered.metrics()["rms_e_alpha"] < held.metrics()["rms_e_alpha"]


def test_the_draws_are_the_seeds_and_move_the_run():
    s = with_values(ONBOARD | {"sensor.range_noise": 0.003, "sensor.dropout": 0.2}, t_final=5.0)
    a, b = lfsmc.simulate(s), lfsmc.simulate(s)
    c = lfsmc.simulate(s.with_value("sim.seed", 1))
    assert np.array_equal(a.u_follower, b.u_follower) and np.array_equal(a.measurement_valid, b.measurement_valid)
    assert not np.array_equal(a.u_follower, c.u_follower)


def test_motion_capture_ignores_the_onboard_keys_bit_for_bit():
    paper = lfsmc.simulate(with_values({}))
    keys = {"sensor.fov": 0.5, "sensor.range_noise": 0.1, "sensor.dropout": 0.9, "sensor.latency": 0.5}
    keys |= {"sensor.estimator": "ekf", "sensor.ekf_process_sd": [1.0, 1.0]}
    run = lfsmc.simulate(with_values(keys))
    for name in RECORD_FIELDS:
        assert np.array_equal(run[name], paper[name], equal_nan=True), name
    assert run.measurement_valid.all()
    assert np.array_equal(run.measured_d, run.d) and np.array_equal(run.measured_alpha, run.alpha)


def column_with_sensors() -> Scenario:
    """A 4-robot column: f1 with a noiseless onboard sensor at 50 Hz, f2 with motion capture,
    f3 with feed-forward and its own camera, 2 samples late, filtered by the EKF."""
    s = lfsmc.formation.formation("column", 4, 0.3, jitter=0.05, seed=5).with_value("sim.t_final", 12.0)
    for key, value in {
        "robots.f3.feedforward": True,
        "sensor.f1.kind": "onboard",
        "sensor.f1.rate": 50.0,
        "sensor.f3.kind": "onboard",
        "sensor.f3.fov": 2.0,
        "sensor.f3.latency": 0.01,
        "sensor.f3.estimator": "ekf",
    }.items():
        s = s.with_value(key, value)
    return s


def test_a_formations_own_sensors_agree_with_the_independent_model_of_a_tree():
    from test_formations import _max_diffs

    s = column_with_sensors()
    run = lfsmc.simulate(s)
    expected = ref.simulate_reference_tree(s.to_dict())
    diffs = _max_diffs(run, expected)
    for key in ("measured_d", "measured_alpha"):
        got, want = getattr(run.robots, key), expected[key]
        assert np.array_equal(np.isnan(got), np.isnan(want)), key
        diffs[key] = float(np.nanmax(np.abs(got - want)))
    assert np.array_equal(run.robots.measurement_valid, expected["measurement_valid"])
    assert max(diffs.values()) < 1e-9, diffs
    valid = run.robots.measurement_valid
    assert valid[:, 0].all() and valid[:, 2].all()  # the root, and f2 on motion capture
    assert valid[:, 1].mean() == pytest.approx(0.25, abs=0.01)  # f1 at 50 Hz of 200


def test_a_sweep_over_sensor_keys_is_the_same_in_lanes_and_alone(tmp_path):
    assert_lanes_are_runs_alone(
        tmp_path,
        column_with_sensors().with_value("sim.t_final", 3.0),
        grid='"sensor.f3.fov" = [1.0, 3.0]\n"sensor.f1.latency" = [0.0, 0.02]',
        random='"sensor.f1.range_noise" = { uniform = [0.0, 0.01] }\n"sensor.f3.dropout" = { uniform = [0.0, 0.5] }',
    )


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("sensor.kind", "camera", 'sensor.kind: must be one of "mocap", "onboard"'),
        ("sensor.fov", 7.0, "sensor.fov: must be at most 2 pi = 6.283185307179586 (got 7.0)"),
        ("sensor.fov", 0.0, "sensor.fov: must be > 0 (got 0.0)"),
        ("sensor.range_noise", -0.1, "sensor.range_noise: must be >= 0"),
        ("sensor.dropout", 1.5, "sensor.dropout: must be >= 0 and <= 1 (got 1.5)"),
        ("sensor.rate", 30.0, "sensor.rate: must divide the sampling rate 1 / sim.ts = 200.0"),
        ("sensor.latency", 0.012, "sensor.latency: must be a whole multiple of sim.ts = 0.005"),
        ("sensor.max_range", math.inf, "sensor.max_range: must be"),
        ("sensor.estimator", "kalman", 'sensor.estimator: must be one of "none", "ekf"'),
        ("sensor.ekf_range_sd", 0.0, "sensor.ekf_range_sd: must be > 0 (got 0.0)"),
        ("sensor.ekf_process_sd", [0.1, -0.1], "sensor.ekf_process_sd[1]: must be >= 0"),
    ],
)
def test_bad_sensor_keys_are_refused_naming_the_key_and_the_rule(key, value, message):
    with pytest.raises(ScenarioError) as caught:
        with_values({key: value})
    assert str(caught.value).startswith(message), str(caught.value)


def test_a_robots_bad_own_sensor_is_refused_naming_its_key():
    with pytest.raises(ScenarioError) as caught:
        column_with_sensors().with_value("sensor.f3.fov", 6.5)
    assert str(caught.value) == "sensor.f3.fov: must be at most 2 pi = 6.283185307179586 (got 6.5)"
    with pytest.raises(ScenarioError) as caught:
        column_with_sensors().with_value("sensor.f3.ekf_bearing_sd", 0.0)
    assert str(caught.value) == "sensor.f3.ekf_bearing_sd: must be > 0 (got 0.0)"


def test_a_run_file_written_before_sensors_reads_as_motion_capture(tmp_path):
    run = lfsmc.simulate(with_values({}, t_final=1.0))
    run.save(tmp_path / "run.npz")
    with np.load(tmp_path / "run.npz") as npz:
        old = {k: npz[k] for k in npz.files if k not in ("measured_d", "measured_alpha", "measurement_valid")}
    np.savez(tmp_path / "old.npz", **old)
    back = lfsmc.SimulationResult.load(tmp_path / "old.npz")
    assert back.measurement_valid.all() and np.isnan(back.measured_d).all()
    assert np.array_equal(back.u_follower, run.u_follower)


def test_the_estimation_error_is_the_rms_of_what_the_law_used_against_the_truth():
    """estimation_error_rms_d and _alpha (docs/metrics.md) over every sample of the record,
    the run's the worst follower's; 0 with exact motion capture."""
    for values in (NOISY | {"sensor.latency": 0.02}, NOISY | {"sensor.estimator": "ekf", "follower.feedforward": True}):
        run = lfsmc.simulate(with_values(values, t_final=10.0))
        d = run.measured_d - run.d
        alpha = np.angle(np.exp(1j * (run.measured_alpha - run.alpha)))
        m = run.metrics()
        assert m["estimation_error_rms_d"] == pytest.approx(np.sqrt(np.mean(d**2)), rel=1e-12)
        assert m["estimation_error_rms_alpha"] == pytest.approx(np.sqrt(np.mean(alpha**2)), rel=1e-12)
        assert m["estimation_error_rms_d"] > 0
    paper = lfsmc.simulate(with_values({}, t_final=2.0)).metrics()
    assert paper["estimation_error_rms_d"] == 0.0 == paper["estimation_error_rms_alpha"]
    run = lfsmc.simulate(column_with_sensors())
    robots = run.robot_metrics()
    assert robots["f2"]["estimation_error_rms_d"] == 0.0  # motion capture, exact
    assert robots["f3"]["estimation_error_rms_d"] > 0.0  # filtered across 2 samples of latency
    assert run.metrics()["estimation_error_rms_d"] == max(
        robots[n]["estimation_error_rms_d"] for n in ("f1", "f2", "f3")
    )
