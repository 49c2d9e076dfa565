"""lfsmc.control, the step API (docs/integration.md): the controllers stepped from outside
give lfsmc's own inputs bit for bit, refuse bad input without touching their state, and
keep the contract of dt, reset and the state."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lfsmc
from lfsmc import _lfsmc
from lfsmc.control import Follower, Formation, Leader, StepInfo
from metrics_compare import same_metrics
from wedge import WEDGE_ROBOTS, wedge

PAPER = lfsmc.Scenario.paper()


def _noisy_experiment() -> lfsmc.Scenario:
    """The paper's experiment (wheels, motion-capture quantisation) with noise on the poses
    and a disturbance on both robots."""
    s = lfsmc.Scenario.experiment().with_value("sim.t_final", 30.0)
    for key, value in {
        "measurement.position_noise": 0.0005,
        "measurement.heading_noise": 0.002,
        "disturbance.leader.kind": "sine",
        "disturbance.leader.amplitude": [0.02, 0.05],
        "disturbance.leader.frequency": [1.0, 2.0],
        "disturbance.follower.kind": "bounded-random",
        "disturbance.follower.amplitude": [0.03, 0.1],
    }.items():
        s = s.with_value(key, value)
    return s


def _robust_hard_start() -> lfsmc.Scenario:
    """law = "robust" on the wheels plant from a start that saturates both robots' wheels
    and takes the follower through the singularity band."""
    s = lfsmc.Scenario.experiment().with_value("sim.t_final", 30.0)
    for key, value in {
        "leader.law": "robust",
        "follower.law": "robust",
        "leader.pose": [1.5, 0.8, 0.0],
        "follower.pose": [1.5, -1.0, 0.0],
    }.items():
        s = s.with_value(key, value)
    return s


def _feedforward() -> lfsmc.Scenario:
    return (
        PAPER.with_value("leader.feedforward", True)
        .with_value("follower.feedforward", True)
        .with_value("sim.t_final", 20.0)
    )


def _replay(run: lfsmc.SimulationResult, formation: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Every sample's commands from stepping fresh controllers with the poses the run's
    controllers saw."""
    n = len(run.t)
    u_l, u_f = np.empty((n, 2)), np.empty((n, 2))
    measured_l, measured_f = run.measured_leader, run.measured_follower
    if formation:
        f = Formation.from_scenario(run.scenario)
        for k in range(n):
            u_l[k], u_f[k] = f.step(float(run.t[k]), np.stack([measured_l[k], measured_f[k]]))
        return u_l, u_f
    lead, fol = Leader.from_scenario(run.scenario), Follower.from_scenario(run.scenario)
    for k in range(n):
        t = float(run.t[k])
        u_l[k] = lead.step(t, tuple(measured_l[k]))
        u_f[k] = fol.step(t, tuple(measured_f[k]), tuple(measured_l[k]), u_leader=u_l[k])
    return u_l, u_f


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.uint64)


@pytest.mark.parametrize(
    "make",
    [lambda: PAPER, _noisy_experiment, _robust_hard_start, _feedforward],
    ids=["paper", "experiment-noise-disturbances", "robust", "feedforward"],
)
def test_stepping_the_recorded_measurements_gives_the_recorded_inputs_bit_for_bit(make):
    run = lfsmc.simulate(make())
    assert run.completed
    u_l, u_f = _replay(run)
    assert np.array_equal(bits(u_l), bits(run.u_leader))
    assert np.array_equal(bits(u_f), bits(run.u_follower))


def test_the_robust_case_exercises_the_variants():
    """The robust replay is not the paper's law in disguise: the wheels' limit scales both
    robots' inputs and the follower meets the singularity band."""
    run = lfsmc.simulate(_robust_hard_start())
    m = run.metrics()
    rim_limit = 0.9 * 55.5 * 0.03
    for who in ("u_leader", "u_follower"):
        u = run.arrays[who]
        assert (np.abs(u[:, 0]) + 0.1 * np.abs(u[:, 1])).max() == pytest.approx(rim_limit, rel=1e-12)
    assert m["singular_samples"] > 10 and m["converged"]


def test_noisy_measurements_differ_from_the_truth():
    """The experiment case feeds what the controllers saw, not the true poses."""
    run = lfsmc.simulate(_noisy_experiment())
    assert np.abs(run.measured_leader - run.leader).max() > 1e-4


def test_the_formation_steps_every_robot_as_the_two_controllers_do():
    run = lfsmc.simulate(_feedforward())
    u_l, u_f = _replay(run, formation=True)
    assert np.array_equal(bits(u_l), bits(run.u_leader)) and np.array_equal(bits(u_f), bits(run.u_follower))


def test_the_last_step_is_the_record_of_the_sample():
    run = lfsmc.simulate(PAPER.with_value("sim.t_final", 2.0))
    lead, fol = Leader.from_scenario(PAPER), Follower.from_scenario(PAPER)
    assert lead.last is None and fol.last is None
    for k in range(len(run.t)):
        t = float(run.t[k])
        lead.step(t, run.measured_leader[k])
        fol.step(t, run.measured_follower[k], run.measured_leader[k])
    a, b = lead.last, fol.last
    assert isinstance(a, StepInfo) and isinstance(b, StepInfo)
    k = len(run.t) - 1
    assert np.array_equal(a.sigma, run.sigma_leader[k]) and np.array_equal(a.nu, run.nu_leader[k])
    assert np.array_equal(a.e, run.e_leader[k]) and np.array_equal(a.reference, run.reference[k])
    assert np.array_equal(a.front, run.leader_front[k])
    assert np.array_equal(b.sigma, run.sigma_follower[k]) and np.array_equal(b.nu, run.nu_follower[k])
    assert (b.d, b.alpha, b.det_b, b.singular) == (run.d[k], run.alpha[k], run.det_b[k], bool(run.singular[k]))
    assert np.array_equal(b.front, run.follower_front[k]) and np.array_equal(b.leader_front, run.leader_front[k])
    assert np.array_equal(fol.formation_error(b.d, b.alpha), run.e_eta[k])
    assert a.t == b.t == run.t[k] and a.dt == b.dt == PAPER.sim.ts


# ------------------------------------------------------------------ the contract


POSE_L, POSE_F = (0.5, -0.2, 1.5), (0.1, -0.4, 1.7)


def _stepped(n: int = 50) -> tuple[Leader, Follower]:
    lead, fol = Leader.from_scenario(PAPER), Follower.from_scenario(PAPER)
    for k in range(n):
        t = k * PAPER.sim.ts
        lead.step(t, POSE_L)
        fol.step(t, POSE_F, POSE_L)
    return lead, fol


def test_dt_is_what_the_integrators_advance_by():
    lead, fol = _stepped()
    for c, args in ((lead, (POSE_L,)), (fol, (POSE_F, POSE_L))):
        before = c.state
        u = c.step(0.3, *args, dt=0.0123)
        last = c.last
        # the command comes from the integrators before the step; then z += dt e
        assert np.array_equal(c.state["z"], before["z"] + 0.0123 * last.e)
        assert np.array_equal(last.nu, before["nu"]) and np.array_equal(last.u, u)
        # the paper's nu: nu += dt M sign(sigma)
        m = np.array(PAPER.leader.m if c is lead else PAPER.follower.m)
        assert np.array_equal(c.state["nu"], before["nu"] + 0.0123 * (m * np.sign(last.sigma)))


def test_dt_zero_computes_without_advancing_and_a_skipped_sample_is_one_longer_step():
    lead, _ = _stepped()
    before = lead.state
    u0 = lead.step(0.3, POSE_L, dt=0.0)
    assert all(np.array_equal(lead.state[k], before[k]) for k in before)
    # the same command with the default period; then one step of 2 Ts
    assert np.array_equal(lead.step(0.3, POSE_L), u0)
    lead.state = before
    lead.step(0.3, POSE_L, dt=2 * PAPER.sim.ts)
    assert np.array_equal(lead.state["z"], before["z"] + 2 * PAPER.sim.ts * lead.last.e)


def test_reset_is_a_fresh_controller_and_the_state_warm_starts():
    lead, fol = _stepped()
    saved = lead.state, fol.state
    cont = (lead.step(0.5, POSE_L), fol.step(0.5, POSE_F, POSE_L))
    lead.reset(), fol.reset()
    assert lead.last is None and fol.last is None
    fresh_l, fresh_f = Leader.from_scenario(PAPER), Follower.from_scenario(PAPER)
    assert np.array_equal(lead.step(0.0, POSE_L), fresh_l.step(0.0, POSE_L))
    assert np.array_equal(fol.step(0.0, POSE_F, POSE_L), fresh_f.step(0.0, POSE_F, POSE_L))
    warm_l, warm_f = Leader.from_scenario(PAPER), Follower.from_scenario(PAPER)
    warm_l.state, warm_f.state = saved
    assert np.array_equal(warm_l.step(0.5, POSE_L), cont[0])
    assert np.array_equal(warm_f.step(0.5, POSE_F, POSE_L), cont[1])


def test_the_governors_mode_is_part_of_the_state():
    s = PAPER.with_value("follower.law", "governor")
    fol = Follower.from_scenario(s)
    assert fol.state["mode"] == 0.0
    st = fol.state
    st["mode"] = 1.0
    fol.state = st
    assert fol.state["mode"] == 1.0
    with pytest.raises(lfsmc.ScenarioError, match=r'^state\["mode"\]: must be 0 \(direct\), 1 \(long\) or 2'):
        fol.state = {**st, "mode": 3.0}
    with pytest.raises(lfsmc.ScenarioError, match='"mode"'):
        fol.state = {"z": [0, 0], "nu": [0, 0]}
    assert fol.state["mode"] == 1.0


BAD_STEPS = [
    ("t", lambda c: c.step(float("nan"), POSE_L), r"^t: must be a finite number \(got nan\)$"),
    ("t", lambda c: c.step("now", POSE_L), r'^t: must be a finite number \(got "now"\)$'),
    ("pose", lambda c: c.step(0.1, (0.0, 0.0)), r"^pose: must be 3 finite numbers \(x \[m\], y \[m\], theta \[rad\]\)"),
    ("pose", lambda c: c.step(0.1, (0.0, float("inf"), 0.0)), r"^pose\[1\]: must be finite \(got inf\)$"),
    ("pose", lambda c: c.step(0.1, "xyz"), r"^pose: must be 3 finite numbers"),
    ("pose", lambda c: c.step(0.1, np.zeros((1, 3))), r"^pose: must be 3 finite numbers"),
    ("dt", lambda c: c.step(0.1, POSE_L, dt=-0.005), r"^dt: must be a finite number >= 0 \[s\] \(got -0.005\)$"),
    ("dt", lambda c: c.step(0.1, POSE_L, dt=float("inf")), r"^dt: must be a finite number >= 0"),
]


@pytest.mark.parametrize("name,bad,message", BAD_STEPS, ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD_STEPS)])
def test_a_bad_leader_argument_is_one_line_and_leaves_the_state_untouched(name, bad, message):
    lead, _ = _stepped()
    state, last = lead.state, lead.last
    with pytest.raises(lfsmc.ScenarioError, match=message) as info:
        bad(lead)
    assert isinstance(info.value, ValueError) and "\n" not in str(info.value)
    assert all(np.array_equal(lead.state[k], state[k]) for k in state)
    assert _same_last(lead.last, last)


def _same_last(a: StepInfo | None, b: StepInfo | None) -> bool:
    assert a is not None and b is not None
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("t", "dt", "e", "sigma", "nu", "u"))


@pytest.mark.parametrize(
    "bad,exc,message",
    [
        (
            lambda c: c.step(0.1, POSE_F, (0.0, float("nan"), 0.0)),
            lfsmc.ScenarioError,
            r"^leader_pose\[1\]: must be finite",
        ),
        (lambda c: c.step(0.1, [1, 2, 3, 4], POSE_L), lfsmc.ScenarioError, r"^follower_pose: must be 3 finite numbers"),
        (lambda c: c.step(0.1, POSE_F, POSE_L, dt="x"), lfsmc.ScenarioError, r"^dt: must be"),
        (
            lambda c: c.step(0.1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
            lfsmc.CoincidentFrontPointsError,
            "coincide at t = 0.1 s",
        ),
        (lambda c: c.step_relative(0.1, 0.0, 1.0), lfsmc.ScenarioError, r"^d: must be a distance >= 1e-9"),
        (lambda c: c.step_relative(0.1, 0.3, float("nan")), lfsmc.ScenarioError, r"^alpha: must be a finite number"),
    ],
)
def test_a_bad_follower_argument_leaves_the_state_untouched(bad, exc, message):
    _, fol = _stepped()
    state = fol.state
    with pytest.raises(exc, match=message):
        bad(fol)
    assert all(np.array_equal(fol.state[k], state[k]) for k in state)


def test_feedforward_requires_the_leaders_input():
    fol = Follower.from_scenario(_feedforward())
    with pytest.raises(lfsmc.ScenarioError, match=r"^u_leader: required with follower.feedforward = true"):
        fol.step(0.0, POSE_F, POSE_L)
    with pytest.raises(lfsmc.ScenarioError, match=r"^u_leader\[0\]: must be finite"):
        fol.step(0.0, POSE_F, POSE_L, u_leader=(float("nan"), 0.0))
    with pytest.raises(lfsmc.ScenarioError, match=r"^leader_term: required"):
        fol.step_relative(0.0, 0.3, 1.0)
    assert fol.last is None and not np.any(fol.state["z"])
    # without feed-forward, the leader's input is not used
    plain = Follower.from_scenario(PAPER)
    assert np.array_equal(
        plain.step(0.0, POSE_F, POSE_L, u_leader=(9.0, 9.0)), Follower.from_scenario(PAPER).step(0.0, POSE_F, POSE_L)
    )


def test_step_relative_is_the_law_on_d_and_alpha():
    """From (d, alpha) directly: B(alpha, d) u = Lambda sigma (nu_0 = 0), eq. (23)."""
    fol = Follower.from_scenario(PAPER)
    u = fol.step_relative(0.0, 0.45, 1.2)
    b = _lfsmc.b_matrix(1.2, 0.45, PAPER.robot.l)
    lam = np.array(PAPER.follower.lambda_)
    assert b @ u == pytest.approx(lam * fol.last.sigma, abs=1e-13)
    assert fol.last.d == 0.45 and fol.last.front is None


def test_the_pairs_follower_is_named_follower():
    with pytest.raises(
        lfsmc.ScenarioError, match=r'^name: must name a follower of the scenario, "follower" \(got "f1"\)$'
    ):
        Follower.from_scenario(PAPER, "f1")
    with pytest.raises(
        lfsmc.ScenarioError, match=r'^name: must name a follower of the scenario \("leader" is the root'
    ):
        Follower.from_scenario(PAPER, "leader")
    fol, lead = Follower.from_scenario(PAPER), Leader.from_scenario(PAPER)
    assert (fol.name, fol.leader, lead.name) == ("follower", "leader", "leader")


def test_wheel_speeds_are_right_then_left():
    lead = Leader.from_scenario(PAPER)
    r, b = PAPER.robot.wheel_radius, PAPER.robot.wheelbase
    right, left = lead.wheel_speeds((0.3, 2.0))
    assert right == pytest.approx((0.3 + 2.0 * b / 2) / r) and left == pytest.approx((0.3 - 2.0 * b / 2) / r)
    f = Formation.from_scenario(PAPER)
    assert f.wheel_speeds([[0.3, 2.0], [0.1, -1.0]]).shape == (2, 2)
    with pytest.raises(lfsmc.ScenarioError, match=r"^u\[1\]: must be finite"):
        lead.wheel_speeds((0.3, math.nan))


def test_from_scenario_takes_a_path_and_none(tmp_path):
    path = tmp_path / "s.toml"
    PAPER.with_value("sim.ts", 0.01).write_toml(path)
    assert Leader.from_scenario(path).ts == 0.01 and Follower.from_scenario(None).ts == PAPER.sim.ts
    with pytest.raises(lfsmc.ScenarioError, match="follower.beta"):
        _lfsmc.FollowerController(_lfsmc.Scenario.from_table({"follower": {"beta": [2.0, -3.0]}}))


# ------------------------------------------------------------------- formation


def test_a_refused_formation_step_changes_nothing():
    f = Formation.from_scenario(PAPER)
    f.step(0.0, [POSE_L, POSE_F])
    state = f.state
    for poses, exc, message in [
        (np.zeros((3, 3)), lfsmc.ScenarioError, r"^poses: must have shape \(2, 3\)"),
        ([POSE_L, (0.1, math.nan, 0.0)], lfsmc.ScenarioError, r"^poses\[1, 1\]: must be finite"),
        (
            [POSE_L, POSE_L],
            lfsmc.CoincidentFrontPointsError,
            r"^poses: the front points of the follower \(row 1\) and the leader \(row 0\) coincide",
        ),
        ("poses", lfsmc.ScenarioError, r"^poses: must be"),
    ]:
        with pytest.raises(exc, match=message):
            f.step(0.005, poses)
    with pytest.raises(lfsmc.ScenarioError, match=r"^dt: must be"):
        f.step(0.005, [POSE_L, POSE_F], dt=-1.0)
    with pytest.raises(lfsmc.ScenarioError, match=r"^t: must be"):
        f.step(math.inf, [POSE_L, POSE_F])
    assert all(np.array_equal(f.state[n][k], state[n][k]) for n in state for k in state[n])
    with pytest.raises(lfsmc.ScenarioError, match="missing 'follower'"):
        f.state = {"leader": state["leader"]}
    f.reset()
    assert f.last == {"leader": None, "follower": None}
    assert f.names == ("leader", "follower") and f.parents == (None, 0)


# ----------------------------------------------------------- N-robot formations


def _replay_robots(run: lfsmc.SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """Every sample's (R, 2) commands of a formation's run, from a fresh Formation and from
    fresh per-robot controllers, stepped with the run's poses (exact sensing: what the
    controllers saw)."""
    r = run.robots
    f = Formation.from_scenario(run.scenario)
    assert f.names == r.names and f.parents == tuple(None if p < 0 else int(p) for p in r.leader_index)
    together = np.array([f.step(float(t), r.poses[k]) for k, t in enumerate(r.t)])
    lead = Leader.from_scenario(run.scenario)
    root = r.names.index(lead.name)
    fols = {i: Follower.from_scenario(run.scenario, n) for i, n in enumerate(r.names) if i != root}
    alone = np.empty_like(together)
    for k, t in enumerate(r.t):
        alone[k, root] = lead.step(float(t), r.poses[k, root])
        for i in f.order[1:]:
            p = r.names.index(fols[i].leader)
            alone[k, i] = fols[i].step(float(t), r.poses[k, i], r.poses[k, p], u_leader=alone[k, p])
    return together, alone


def _reordered_wedge(t_final: float) -> lfsmc.Scenario:
    """The wedge with its robots listed f3, f4, lead, f1, f2: the root is not first and two
    followers come before their leaders."""
    blocks = WEDGE_ROBOTS.strip().split("\n\n")
    base = PAPER.with_value("sim.t_final", t_final).to_toml()
    return lfsmc.Scenario.from_toml_string(base + "\n" + "\n\n".join(blocks[3:] + blocks[:3]))


@pytest.mark.parametrize("make", [lambda: wedge(5.0), lambda: _reordered_wedge(3.0)], ids=["wedge", "reordered"])
def test_stepping_a_formations_recorded_poses_gives_its_recorded_inputs_bit_for_bit(make):
    run = lfsmc.simulate(make())
    assert run.completed and len(run.robots.names) == 5
    together, alone = _replay_robots(run)
    assert np.array_equal(bits(together), bits(run.robots.u))
    assert np.array_equal(bits(alone), bits(run.robots.u))


def test_the_reordered_wedge_steps_the_root_first_and_leaders_before_followers():
    f = Formation.from_scenario(_reordered_wedge(1.0))
    assert f.names == ("f3", "f4", "lead", "f1", "f2") and f.parents == (3, 4, None, 2, 2)
    assert f.order == (2, 3, 4, 0, 1)


def test_each_robot_has_its_own_keys_and_leader():
    s = wedge()
    f1, f3, f4 = (Follower.from_scenario(s, n) for n in ("f1", "f3", "f4"))
    assert (f1.leader, f3.leader, f4.leader) == ("lead", "f1", "f2")
    assert not f1.feedforward and f4.feedforward  # f4 sets feedforward = true for itself
    assert f1.formation_error(0.35, 0.7) == pytest.approx([0.0, 0.0])  # its own (d*, alpha*)
    assert Follower.from_scenario(s, "f2").formation_error(0.35, 0.7) == pytest.approx([0.0, 1.4])
    # the same measurement, f3's lambda against f1's: another command
    u1 = f1.step(0.0, (0.0, -0.3, 1.5), (0.3, 0.0, 1.5))
    u3 = f3.step(0.0, (0.0, -0.3, 1.5), (0.3, 0.0, 1.5))
    assert not np.array_equal(u1, u3)
    assert Leader.from_scenario(s).name == "lead"
    with pytest.raises(lfsmc.ScenarioError, match="u_leader: required"):
        f4.step(0.0, (0.0, -0.3, 1.5), (0.3, 0.0, 1.5))


@pytest.mark.parametrize(
    "name, message",
    [
        ("f9", r'^name: must name a follower of the scenario, "f1", "f2", "f3", "f4" \(got "f9"\)$'),
        (
            "lead",
            r'^name: must name a follower of the scenario \("lead" is the root: its controller is Leader.from_scenario\)$',
        ),
        (3, r'^name: must name a follower of the scenario, "f1", "f2", "f3", "f4" \(got 3\)$'),
    ],
)
def test_a_follower_that_is_not_one_is_refused_with_one_line(name, message):
    with pytest.raises(lfsmc.ScenarioError, match=message):
        Follower.from_scenario(wedge(), name)


def test_the_binding_refuses_a_robot_of_another_role_or_out_of_range():
    core = wedge().core
    with pytest.raises(lfsmc.ScenarioError, match=r"^robot: must be a follower of the formation \(got 0, the root\)$"):
        _lfsmc.FollowerController(core, 0)
    with pytest.raises(lfsmc.ScenarioError, match=r"^robot: must be the root of the formation \(got 2, a follower\)$"):
        _lfsmc.LeaderController(core, 2)
    with pytest.raises(
        lfsmc.ScenarioError, match=r"^robot: must be the index of a robot of the scenario, 0 to 4 \(got 5\)$"
    ):
        _lfsmc.FollowerController(core, 5)


def test_a_refused_step_of_a_wedge_changes_nothing():
    s = wedge()
    f = Formation.from_scenario(s)
    poses = np.array([r.pose for r in s.robots])
    f.step(0.0, poses)
    state = f.state
    last = f.last
    bad = poses.copy()
    bad[3, 2] = math.inf
    coincident = poses.copy()
    coincident[4] = coincident[2]
    for given, exc, message in [
        (
            poses[:2],
            lfsmc.ScenarioError,
            r"^poses: must have shape \(5, 3\), one pose \(x, y, theta\) a robot \(got \(2, 3\)\)$",
        ),
        (poses.T, lfsmc.ScenarioError, r"^poses: must have shape \(5, 3\)"),
        (bad, lfsmc.ScenarioError, r"^poses\[3, 2\]: must be finite \(got inf\)$"),
        (
            coincident,
            lfsmc.CoincidentFrontPointsError,
            r"^poses: the front points of the f4 \(row 4\) and the f2 \(row 2\) coincide",
        ),
    ]:
        with pytest.raises(exc, match=message):
            f.step(0.005, given)
    with pytest.raises(lfsmc.ScenarioError, match=r"^t: must be a finite number"):
        f.step(math.nan, poses)
    after = f.state
    assert all(np.array_equal(after[n][k], state[n][k]) for n in state for k in state[n])
    assert {n: (i.t, i.u.tolist()) for n, i in f.last.items()} == {n: (i.t, i.u.tolist()) for n, i in last.items()}
    assert f.wheel_speeds(np.zeros((5, 2))).shape == (5, 2)
    with pytest.raises(lfsmc.ScenarioError, match=r"^commands: must have shape \(5, 2\)"):
        f.wheel_speeds(np.zeros((2, 2)))


def test_a_formation_that_is_not_a_tree_is_refused():
    lead, fol = Leader.from_scenario(PAPER), Follower.from_scenario(PAPER)
    for parents in [(None, None), (1, 0), (None, 2), (0, None, 1)]:
        controllers = [lead, fol, fol][: len(parents)]
        with pytest.raises(lfsmc.ScenarioError, match=r"^parents: must be a tree"):
            Formation(PAPER, controllers, ("a", "b", "c")[: len(parents)], parents)
    with pytest.raises(lfsmc.ScenarioError, match=r"^controllers\[0\]: must be a Leader"):
        Formation(PAPER, [fol, lead], ("a", "b"), (None, 0))


# ---------------------------------------------------------- the adapters' helpers


@pytest.mark.parametrize(
    "make",
    [
        lambda: PAPER,
        lambda: PAPER.with_value("metrics.spectrum", True),
        _noisy_experiment,
        lambda: PAPER.with_value("sim.t_final", 0.005),
    ],
)
def test_record_metrics_of_a_simulated_record_are_its_metrics(make):
    run = lfsmc.simulate(make())
    table = np.column_stack([run.arrays[name].reshape(len(run.t), -1).astype(float) for name in lfsmc.RECORD_FIELDS])
    again = _lfsmc.record_metrics(run.scenario.core, table, True)
    assert same_metrics(again, run.metrics())


def test_record_metrics_refuses_a_table_of_another_shape():
    with pytest.raises(lfsmc.ScenarioError, match=r"^table: must have 1 to 12001 rows"):
        _lfsmc.record_metrics(PAPER.core, np.zeros((3, 5)), True)


@pytest.mark.parametrize("substeps", [1, 3])
def test_advance_unicycles_is_lfsmcs_kinematic_plant_bit_for_bit(substeps):
    run = lfsmc.simulate(PAPER.with_value("sim.substeps", substeps).with_value("sim.t_final", 10.0))
    poses = np.stack([run.leader[0], run.follower[0]])
    for k in range(len(run.t) - 1):
        poses = _lfsmc.advance_unicycles(poses, np.stack([run.u_leader[k], run.u_follower[k]]), PAPER.sim.ts, substeps)
        assert np.array_equal(bits(poses), bits(np.stack([run.leader[k + 1], run.follower[k + 1]]))), k
    with pytest.raises(lfsmc.ScenarioError, match=r"^poses, inputs: must have shapes"):
        _lfsmc.advance_unicycles(np.zeros((2, 3)), np.zeros((1, 2)), 0.005)
    with pytest.raises(lfsmc.ScenarioError, match=r"^ts: must be > 0"):
        _lfsmc.advance_unicycles(np.zeros((2, 3)), np.zeros((2, 2)), 0.0)
