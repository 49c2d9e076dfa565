"""Latency, input delay and the leader-follower link (docs/model.md, "Latency and links").

The deterministic semantics (measurement latency, input delay, the link's latency and rate,
hold and extrapolate) against the independent model of tests/reference_model.py to 1e-9;
the random parts (loss, bursts, jitter) by their invariants; the defaults unchanged.
"""

from __future__ import annotations

import numpy as np
import pytest

import lfsmc
import lfsmc.formation
import reference_model as ref
from lanes import assert_lanes_are_runs_alone
from lfsmc import RECORD_FIELDS, Scenario, ScenarioError

REF_TOL = 1e-9  # absolute, every array, whole run (as tests/test_simulate.py)


def with_values(values: dict[str, object], t_final: float = 20.0) -> Scenario:
    s = Scenario.paper().with_value("sim.t_final", t_final)
    for key, value in values.items():
        s = s.with_value(key, value)
    return s


CASES = {
    "measurement-latency": {"measurement.latency": 0.05},
    "input-delay": {"robot.input_delay": 0.02},
    "link-latency-feedforward": {"follower.feedforward": True, "link.latency": 0.03},
    "link-rate-hold": {"follower.feedforward": True, "link.latency": 0.01, "link.rate": 50.0},
    "link-rate-extrapolate": {
        "follower.feedforward": True,
        "link.latency": 0.015,
        "link.rate": 40.0,
        "link.predict": "extrapolate",
    },
    "everything": {
        "leader.feedforward": True,
        "follower.feedforward": True,
        "measurement.latency": 0.025,
        "robot.input_delay": 0.01,
        "link.latency": 0.02,
        "link.rate": 100.0,
        "sim.substeps": 2,
    },
}


@pytest.mark.parametrize("values", CASES.values(), ids=CASES.keys())
def test_delays_agree_with_the_independent_model_on_every_array(values):
    s = with_values(values)
    run = lfsmc.simulate(s)
    expected = ref.simulate_reference(s.to_dict())
    assert run.completed
    assert set(RECORD_FIELDS) == set(expected) | {"singular", "safety_active", "safety_infeasible"}
    assert not run.singular.any()
    for name, want in expected.items():
        assert run[name].shape == want.shape, name
        assert np.max(np.abs(run[name] - want)) <= REF_TOL, (name, np.max(np.abs(run[name] - want)))


def test_a_latency_changes_the_run_and_the_laws_see_the_poses_of_n_samples_ago():
    n = 10
    run = lfsmc.simulate(with_values({"measurement.latency": n * 0.005}))
    for robot in ("leader", "follower"):
        seen, true = run[f"measured_{robot}"], run[robot]
        assert np.array_equal(seen[n:], true[:-n])
        assert np.array_equal(seen[:n], np.repeat(true[:1], n, axis=0))
    paper = lfsmc.simulate(with_values({}))
    assert not np.array_equal(run.u_follower, paper.u_follower)


def test_explicit_defaults_are_bit_identical_to_the_paper_run():
    defaults = {
        "measurement.latency": 0.0,
        "robot.input_delay": 0.0,
        "link.latency": 0.0,
        "link.jitter": 0.0,
        "link.loss": 0.0,
        "link.p_good_bad": 0.0,
        "link.rate": 0.0,
        "link.predict": "extrapolate",  # without loss, rate or latency there is nothing to predict
        "follower.feedforward": True,
    }
    a = lfsmc.simulate(with_values(defaults, 10.0))
    b = lfsmc.simulate(with_values({"follower.feedforward": True}, 10.0))
    for name in RECORD_FIELDS:
        assert np.array_equal(a[name], b[name], equal_nan=True), name


def test_a_link_that_loses_every_message_is_no_feedforward():
    lost = lfsmc.simulate(with_values({"follower.feedforward": True, "link.loss": 1.0}, 10.0))
    without = lfsmc.simulate(with_values({}, 10.0))
    for name in RECORD_FIELDS:
        assert np.array_equal(lost[name], without[name], equal_nan=True), name


def test_random_links_are_a_function_of_the_seed_and_move_the_run():
    values = {"follower.feedforward": True, "link.loss": 0.3, "link.jitter": 0.02, "link.p_good_bad": 0.05}
    a, b = (lfsmc.simulate(with_values(values, 10.0)) for _ in range(2))
    assert np.array_equal(a.u_follower, b.u_follower)
    other = lfsmc.simulate(with_values(values, 10.0).with_value("sim.seed", 1))
    assert not np.array_equal(a.u_follower, other.u_follower)
    assert a.completed and other.completed


def test_the_record_keeps_what_the_feedforward_received():
    """Loss with a latency of m samples and no jitter: where a message arrived, it is the
    leader's input of m samples before; where none did, the last one, held; the share
    received is 1 - loss within a 5-sigma band."""
    m, loss = 4, 0.3
    values = {"follower.feedforward": True, "link.latency": m * 0.005, "link.loss": loss}
    run = lfsmc.simulate(with_values(values, 20.0))
    got, fresh, sent = run.u_leader_received, run.link_received, run.u_leader
    assert fresh.dtype == bool and not fresh[:m].any() and not got[:m].any()
    assert np.array_equal(got[fresh], sent[np.flatnonzero(fresh) - m])
    first = np.flatnonzero(fresh)[0]
    for k in np.flatnonzero(~fresh[first:]) + first:
        assert np.array_equal(got[k], got[k - 1]), k
    share, n = fresh[m:].mean(), len(fresh) - m
    assert abs(share - (1 - loss)) <= 5 * np.sqrt(loss * (1 - loss) / n), share
    # the robots' arrays of the pair say the same, the root's empty
    robots = run.robots
    assert np.array_equal(robots.u_received[:, 1], got) and np.array_equal(robots.link_received[:, 1], fresh)
    assert not robots.u_received[:, 0].any() and not robots.link_received[:, 0].any()


def test_an_ideal_link_delivers_every_input_and_no_feedforward_receives_nothing():
    fed = lfsmc.simulate(with_values({"follower.feedforward": True}, 5.0))
    assert np.array_equal(fed.u_leader_received, fed.u_leader) and fed.link_received.all()
    plain = lfsmc.simulate(with_values({}, 5.0))
    assert not plain.u_leader_received.any() and not plain.link_received.any()


@pytest.mark.parametrize("feedforward", [False, True])
def test_a_run_file_written_before_links_reads_with_its_ideal_links(tmp_path, feedforward):
    """A file without the link arrays (lfsmc before [link]) reads with what its ideal links
    gave: the same arrays as the run that wrote it, for the pair and for a formation."""
    for name, s in {
        "pair": with_values({"follower.feedforward": feedforward}, 2.0),
        "column": lfsmc.formation.formation("column", 3, 0.5)
        .with_value("sim.t_final", 2.0)
        .with_value("follower.feedforward", feedforward),
    }.items():
        run = lfsmc.simulate(s)
        assert run.link_received.any() == feedforward
        run.save(tmp_path / "new.npz")
        with np.load(tmp_path / "new.npz") as npz:
            assert {"link_received", "robots.u_received"} <= set(npz.files)
            kept = {k: npz[k] for k in npz.files if "received" not in k}  # the link arrays dropped
        np.savez(tmp_path / "old.npz", **kept)
        old = lfsmc.SimulationResult.load(tmp_path / "old.npz")
        for key in ("u_leader_received", "link_received"):
            assert np.array_equal(old[key], run[key]), (name, key)
        for key in ("u_received", "link_received"):
            assert np.array_equal(getattr(old.robots, key), getattr(run.robots, key)), (name, key)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        (
            "measurement.latency",
            0.012,
            "measurement.latency: must be a whole multiple of sim.ts = 0.005 (got 0.012; the nearest are 0.01 and 0.015)",
        ),
        (
            "robot.input_delay",
            30.0,
            "robot.input_delay: must be at most sim.t_final = 20.0 (got 30.0: longer than the run)",
        ),
        ("link.loss", 1.5, "link.loss: must be >= 0 and <= 1 (got 1.5)"),
        ("link.rate", 30.0, "link.rate: must divide the sampling rate 1 / sim.ts = 200.0"),
        ("link.predict", "guess", 'link.predict: must be one of "hold", "extrapolate"'),
    ],
)
def test_bad_delays_are_refused_naming_the_key_and_the_rule(key, value, message):
    with pytest.raises(ScenarioError) as caught:
        with_values({key: value})
    assert str(caught.value).startswith(message), str(caught.value)


# ----------------------------------------- a robot's own [measurement.NAME] and [link.NAME]


def chain_with_own_delays() -> Scenario:
    """A 4-robot column, f2 and f3 with feed-forward: f1's pose 4 samples late, f3's 10
    (over the section's 2); f2's link 6 samples late at 50 Hz, f3's over [link] (latency 2,
    extrapolated) at 40 Hz; the input delay [robot]'s."""
    s = lfsmc.formation.formation("column", 4, 0.3, jitter=0.05, seed=5).with_value("sim.t_final", 12.0)
    for key, value in {
        "robots.f2.feedforward": True,
        "robots.f3.feedforward": True,
        "measurement.latency": 0.01,
        "measurement.f1.latency": 0.02,
        "measurement.f3.latency": 0.05,
        "link.latency": 0.01,
        "link.predict": "extrapolate",
        "link.f2.latency": 0.03,
        "link.f2.rate": 50.0,
        "link.f2.predict": "hold",
        "link.f3.rate": 40.0,
        "robot.input_delay": 0.01,
    }.items():
        s = s.with_value(key, value)
    return s


def test_a_robots_own_delays_agree_with_the_independent_model_of_a_tree():
    """Each robot's pose reaches every law with its own latency; each follower receives
    its leader's input over its own link: the core and tests/reference_model.py's tree
    model to 1e-9 on every array."""
    from test_formations import _max_diffs

    s = chain_with_own_delays()
    run = lfsmc.simulate(s)
    expected = ref.simulate_reference_tree(s.to_dict())
    diffs = _max_diffs(run, expected)
    assert max(diffs.values()) < 1e-9, diffs
    # each own value moves the run: without it the model differs by far more than the tolerance
    for key in ("measurement.f3.latency", "link.f2.latency", "link.f3.rate"):
        plain = ref.simulate_reference_tree(
            s.with_value(key, s.get(key.replace(key.split(".")[1] + ".", "", 1))).to_dict()
        )
        assert np.nanmax(np.abs(plain["u"] - run.robots.u)) > 1e-6, key


def test_a_robots_own_table_moves_that_robot_alone():
    """f3's own link is f3's: the robots before it in the column run bit for bit as without
    it, f3 does not; a table that repeats the section changes no bit."""
    s = chain_with_own_delays()
    t = s.with_value("link.f3.latency", 0.04)
    a, b = lfsmc.simulate(s).robots, lfsmc.simulate(t).robots
    assert np.array_equal(a.poses[:, :3], b.poses[:, :3]) and np.array_equal(a.u[:, :3], b.u[:, :3])
    assert not np.array_equal(a.u[:, 3], b.u[:, 3])
    same = s.with_value("link.f1.latency", s.link.latency).with_value("measurement.f2.latency", 0.01)
    assert same != s and np.array_equal(lfsmc.simulate(same).robots.u, a.u)


def test_a_robots_own_delays_are_named_where_a_simulator_cannot_model_them():
    from lfsmc.scenario import delays_of

    s = chain_with_own_delays()
    assert list(delays_of(s)) == [
        "measurement.latency",
        "robot.input_delay",
        "link.latency",
        "measurement.f1.latency",
        "link.f2.latency",
        "link.f2.rate",
        "measurement.f3.latency",
        "link.f3.rate",
    ]


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("link.f1.latency", 0.012, "link.f1.latency: must be a whole multiple of sim.ts = 0.005"),
        ("measurement.f2.latency", -0.005, "measurement.f2.latency: must be >= 0 (got -0.005)"),
        ("link.f2.rate", 30.0, "link.f2.rate: must divide the sampling rate 1 / sim.ts = 200.0"),
        ("link.f3.loss", 2.0, "link.f3.loss: must be >= 0 and <= 1 (got 2.0)"),
        ("link.zz.loss", 0.1, '"link.zz.loss": names no scenario field'),
    ],
)
def test_a_robots_bad_own_delays_are_refused_naming_the_robots_key(key, value, message):
    with pytest.raises(ScenarioError) as caught:
        chain_with_own_delays().with_value(key, value)
    assert str(caught.value).startswith(message), str(caught.value)


def test_a_sweep_over_robots_own_delays_is_the_same_in_lanes_and_alone(tmp_path):
    """Runs that differ in robots' own latencies, rates and losses share a lock-step group."""
    assert_lanes_are_runs_alone(
        tmp_path,
        chain_with_own_delays().with_value("sim.t_final", 3.0),
        grid='"link.f3.latency" = [0.0, 0.02]\n"measurement.f1.latency" = [0.0, 0.015]',
        random='"link.f2.loss" = { uniform = [0.0, 0.5] }',
    )
