"""The step API never hands a robot a non-finite command (issue 25, point 5).

Whatever the arguments (t, dt, poses, the leader's input) and whatever the state set, a step
either returns a finite command (and leaves finite integrators from which the next command
at the same measurement is finite too) or raises an lfsmc error that names the argument and
the rule, the controller's state and its ``last`` untouched. ``Formation.step`` computes and
checks every robot's step before it changes any.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lfsmc
from lfsmc.control import Follower, Formation, Leader
from lfsmc.formation import formation
from lfsmc.scenario import MAX_HEADING

PAPER = lfsmc.Scenario.paper()
POSE_L = (0.5, -0.2, math.pi / 2)
POSE_F = (0.1, -0.4, math.pi / 2)


def frozen(c: Any) -> tuple[Any, ...]:
    """A controller's state and last step, comparable."""
    state = {k: np.asarray(v).tolist() for k, v in c.state.items()}
    last = c.last
    last = (
        None
        if last is None
        else tuple(np.asarray(getattr(last, f)).tolist() for f in ("t", "dt", "e", "sigma", "nu", "u"))
    )
    return repr(state), repr(last)


def warmed() -> tuple[Leader, Follower]:
    lead, fol = Leader.from_scenario(PAPER), Follower.from_scenario(PAPER)
    for k in range(3):
        lead.step(k * 0.005, POSE_L)
        fol.step(k * 0.005, POSE_F, POSE_L)
    return lead, fol


# ------------------------------------------------------------------ reproductions


def test_a_time_beyond_the_reference_phase_bound_is_refused():
    """Reproduction: Leader.step(1e200, pose) returned [inf, nan]."""
    lead, _ = warmed()
    before = frozen(lead)
    with pytest.raises(
        lfsmc.ScenarioError,
        match=r"^t: must be within \+-5e6 s, so that the reference's phase omega "
        r"t stays within \+-1e6 rad \(omega = 0.2 rad/s\)",
    ) as info:
        lead.step(1e200, POSE_L)
    assert isinstance(info.value, ValueError) and frozen(lead) == before
    with pytest.raises(lfsmc.ScenarioError, match=r"^t: must be within"):
        lead.reference(-1e7)
    assert np.isfinite(lead.step(4.9e6, POSE_L)).all()  # within the bound: a command


def test_a_period_that_overflows_the_integrators_is_refused():
    """Reproduction: Follower.step(..., dt=1e308) returned a command and left z at 1e307, whose
    next command is not finite."""
    _, fol = warmed()
    before = frozen(fol)
    with pytest.raises(
        lfsmc.ScenarioError,
        match=r"^dt: must keep the integrators and the next command finite "
        r"\(got 1e\+308 s: z would be \[",
    ) as info:
        fol.step(0.015, POSE_F, POSE_L, dt=1e308)
    assert "; the state is unchanged" in str(info.value) and frozen(fol) == before


def test_a_state_beyond_what_the_model_holds_is_refused_at_the_step():
    """Reproduction: a state of 1e308 gave [nan, -inf], and the integrators stayed at inf."""
    for make, step in (
        (lambda: Follower.from_scenario(PAPER), lambda c: c.step(0.0, POSE_F, POSE_L)),
        (lambda: Leader.from_scenario(PAPER), lambda c: c.step(0.0, POSE_L)),
    ):
        c = make()
        c.state = {"z": [1e308, 1e308], "nu": [1e308, 1e308]}
        before = frozen(c)
        with pytest.raises(
            lfsmc.ScenarioError,
            match=r"^state: the integrators z = \[1e\+308, 1e\+308\], nu = "
            r"\[1e\+308, 1e\+308\] give a command that is not finite",
        ):
            step(c)
        assert frozen(c) == before
        c.reset()  # the way out the message names
        assert np.isfinite(step(c)).all()


def test_a_formation_checks_every_robot_before_it_changes_any():
    """Reproduction: a Formation raised only after the root's state was poisoned (z = -inf)."""
    f = Formation.from_scenario(PAPER)
    f.step(0.0, [POSE_L, POSE_F])
    before = {n: frozen(c) for n, c in zip(f.names, f.controllers)}
    with pytest.raises(lfsmc.ScenarioError, match=r"^t: must be within"):
        f.step(1e200, [POSE_L, POSE_F])
    assert {n: frozen(c) for n, c in zip(f.names, f.controllers)} == before
    # a follower whose step is refused: the root, stepped first, is not changed either
    f.state = {"leader": f.state["leader"], "follower": {"z": [1e308, 1e308], "nu": [1e308, 1e308]}}
    before = {n: frozen(c) for n, c in zip(f.names, f.controllers)}
    with pytest.raises(lfsmc.ScenarioError, match=r"^the follower \(row 1\): state: the integrators"):
        f.step(0.005, [POSE_L, POSE_F])
    assert {n: frozen(c) for n, c in zip(f.names, f.controllers)} == before


def test_a_wedge_refuses_a_deep_follower_without_touching_its_leaders():
    s = formation("wedge", 5, 0.5)
    f = Formation.from_scenario(s)
    poses = np.array([r.pose for r in s.robots])
    f.step(0.0, poses)
    last = f.order[-1]
    state = f.state
    state[f.names[last]] = {"z": [1e308, -1e308], "nu": [0.0, 0.0]}
    f.state = state
    before = [frozen(c) for c in f.controllers]
    with pytest.raises(lfsmc.ScenarioError, match=rf"^the {f.names[last]} \(row {last}\): state:"):
        f.step(0.005, poses)
    assert [frozen(c) for c in f.controllers] == before


# ------------------------------------------------------------------- the rules


@pytest.mark.parametrize("theta", [MAX_HEADING * 1.0000001, -1e300])
def test_headings_beyond_the_models_bound_are_refused_everywhere(theta: float):
    lead, fol = warmed()
    with pytest.raises(lfsmc.ScenarioError, match=r"^pose\[2\]: must be a heading within \+-1e6 rad"):
        lead.step(0.0, (0.5, -0.2, theta))
    with pytest.raises(lfsmc.ScenarioError, match=r"^leader_pose\[2\]: must be a heading"):
        fol.step(0.0, POSE_F, (0.5, -0.2, theta))
    with pytest.raises(lfsmc.ScenarioError, match=r"^alpha: must be an angle within"):
        fol.step_relative(0.0, 0.3, theta)
    with pytest.raises(lfsmc.ScenarioError, match=r"^poses\[0, 2\]: must be a heading within"):
        Formation.from_scenario(PAPER).step(0.0, [(0.5, -0.2, theta), POSE_F])
    with pytest.raises(lfsmc.ScenarioError, match=r"^pose\[2\]: must be a heading"):
        lfsmc.control.SafetyFilter(PAPER).filter((0.0, 0.0, theta), (0.1, 0.0), [POSE_F])


def test_positions_whose_distance_overflows_are_refused_naming_the_measurement():
    _, fol = warmed()
    before = frozen(fol)
    with pytest.raises(lfsmc.ScenarioError, match=r"^follower_pose, leader_pose: give a command that is not finite"):
        fol.step(0.0, (-1e308, 0.0, 0.0), (1e308, 0.0, 0.0))
    assert frozen(fol) == before


def test_a_leaders_input_that_overflows_is_named():
    s = PAPER.with_value("follower.feedforward", True)
    fol = Follower.from_scenario(s)
    with pytest.raises(lfsmc.ScenarioError, match=r"^follower_pose, leader_pose, u_leader: give a command"):
        fol.step(0.0, POSE_F, POSE_L, u_leader=(1e308, 1e308))
    assert fol.last is None


def test_commit_false_holds_the_step_until_committed():
    lead = Leader.from_scenario(PAPER)
    u = lead.step(0.0, POSE_L, commit=False)
    assert lead.last is None and not np.any(lead.state["z"])
    lead.commit_step()
    assert np.array_equal(lead.last.u, u) and np.any(lead.state["z"])
    with pytest.raises(lfsmc.ScenarioError, match=r"^commit_step: no step is held"):
        lead.commit_step()
    lead.step(0.005, POSE_L, commit=False)
    lead.discard_step()
    assert lead.last.t == 0.0
    again = Leader.from_scenario(PAPER)
    again.step(0.0, POSE_L)
    assert frozen(again) == frozen(lead)


# --------------------------------------------------------------- any argument


WIDE = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.sampled_from(
    [0.0, 1e-300, 1e-9, 0.005, 1.0, 1e6, 1e150, 1e154, 1e200, 1e300, 1.7976931348623157e308]
)
SIGNED = st.builds(lambda x, s: x * s, WIDE, st.sampled_from([1.0, -1.0]))


@settings(max_examples=300, deadline=None)
@given(
    t=SIGNED,
    dt=SIGNED,
    pose=st.tuples(SIGNED, SIGNED, SIGNED),
    z=st.tuples(SIGNED, SIGNED),
    nu=st.tuples(SIGNED, SIGNED),
    law=st.sampled_from(["paper", "robust"]),
)
def test_a_leaders_step_is_finite_or_refused_and_changes_nothing(t, dt, pose, z, nu, law):
    lead = Leader.from_scenario(PAPER.with_value("leader.law", law))
    try:
        lead.state = {"z": z, "nu": nu}
    except lfsmc.ScenarioError:
        return  # not finite: refused where it is set
    before = frozen(lead)
    try:
        u = lead.step(t, pose, dt)
    except lfsmc.LfsmcError as exc:
        assert "\n" not in str(exc) and str(exc).split(":")[0] in (
            "t",
            "pose",
            "pose[0]",
            "pose[1]",
            "pose[2]",
            "dt",
            "state",
            "t, pose",
        ), str(exc)
        assert frozen(lead) == before
        return
    assert np.isfinite(u).all() and np.isfinite(lead.state["z"]).all() and np.isfinite(lead.state["nu"]).all()
    assert np.isfinite(lead.step(t, pose, 0.0)).all()  # the next command at the same measurement


@settings(max_examples=300, deadline=None)
@given(
    t=SIGNED,
    dt=SIGNED,
    own=st.tuples(SIGNED, SIGNED, SIGNED),
    by=st.tuples(SIGNED, SIGNED, SIGNED),
    z=st.tuples(SIGNED, SIGNED),
    nu=st.tuples(SIGNED, SIGNED),
    u_leader=st.tuples(SIGNED, SIGNED),
    law=st.sampled_from(["paper", "robust", "governor"]),
    feedforward=st.booleans(),
)
def test_a_followers_step_is_finite_or_refused_and_changes_nothing(t, dt, own, by, z, nu, u_leader, law, feedforward):
    s = PAPER.with_value("follower.law", law).with_value("follower.feedforward", feedforward)
    fol = Follower.from_scenario(s)
    state = {"z": z, "nu": nu} | ({"mode": 0.0} if "mode" in fol.state else {})
    try:
        fol.state = state
    except lfsmc.ScenarioError:
        return
    before = frozen(fol)
    try:
        u = fol.step(t, own, by, dt, u_leader=u_leader)
    except lfsmc.LfsmcError as exc:
        assert "\n" not in str(exc)
        assert frozen(fol) == before
        return
    assert np.isfinite(u).all() and np.isfinite(fol.state["z"]).all() and np.isfinite(fol.state["nu"]).all()
    assert np.isfinite(fol.step(t, own, by, 0.0, u_leader=u_leader)).all()


@settings(max_examples=150, deadline=None)
@given(
    t=SIGNED,
    dt=SIGNED,
    poses=st.lists(st.tuples(SIGNED, SIGNED, SIGNED), min_size=2, max_size=2),
    z=st.tuples(SIGNED, SIGNED),
)
def test_a_formations_step_is_finite_or_refused_and_changes_no_robot(t, dt, poses, z):
    f = Formation.from_scenario(PAPER)
    f.step(0.0, [POSE_L, POSE_F])
    try:
        f.state = {"leader": f.state["leader"], "follower": {"z": z, "nu": [0.0, 0.0]}}
    except lfsmc.ScenarioError:
        return
    before = [frozen(c) for c in f.controllers]
    try:
        u = f.step(t, poses, dt)
    except lfsmc.LfsmcError as exc:
        assert "\n" not in str(exc)
        assert [frozen(c) for c in f.controllers] == before
        return
    assert np.isfinite(u).all()
