"""The safety filter of docs/safety.md: the filter's properties on random states, its place in
the loop (bit-identical where it never acts, the integrators held where it does), its
record and metrics, and a CI-sized run of the study (the full 10,000 starts are
studies/safety.py's)."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lfsmc
from lfsmc import _lfsmc
from lfsmc.control import SafetyFilter
from lfsmc.errors import ScenarioError

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("robustness_study", ROOT / "studies" / "robustness.py")
study = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(study)

PAIR = lfsmc.Scenario.paper()
ROBUST = PAIR.with_value("leader.law", "robust").with_value("follower.law", "robust")
DISTANCE = 2 * PAIR.robot.body_radius + PAIR.safety.margin
GAMMA = PAIR.safety.gamma
TURN = PAIR.safety.turn
RIM = PAIR.follower.speed_margin * PAIR.plant.free_speed * PAIR.robot.wheel_radius
HALF_B = 0.5 * PAIR.robot.wheelbase


def with_safety(s: lfsmc.Scenario, mode: str) -> lfsmc.Scenario:
    return s.with_value("leader.safety", mode).with_value("follower.safety", mode)


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def same_record(a: lfsmc.SimulationResult, b: lfsmc.SimulationResult) -> bool:
    return all(np.array_equal(bits(a.arrays[k]), bits(b.arrays[k])) for k in a.arrays if a.arrays[k].dtype != bool)


# ------------------------------------------------------------------ the filter alone

coordinate = st.floats(-1.0, 1.0, allow_nan=False)
heading = st.floats(-4.0, 4.0, allow_nan=False)
pose = st.tuples(coordinate, coordinate, heading)
command = st.tuples(st.floats(-1.2, 1.2), st.floats(-8.0, 8.0))


def interval(own, others) -> tuple[float, float, bool, float, float]:
    """An independent statement of the constraints a_j v >= b_j: the interval of v they
    leave (lo, hi), whether one of them cannot hold for any v (a_j = 0 < b_j), and the side
    of the heading (> 0: left) of the robots that set lo and hi."""
    lo, hi, impossible, side_lo, side_hi = -math.inf, math.inf, False, 0.0, 0.0
    e = (math.cos(own[2]), math.sin(own[2]))
    for other in others:
        gap = (own[0] - other[0], own[1] - other[1])
        h = gap[0] * gap[0] + gap[1] * gap[1] - DISTANCE**2
        a, b = 2.0 * (gap[0] * e[0] + gap[1] * e[1]), -0.5 * GAMMA * h
        bound = b / a if a != 0 and abs(b) < abs(a) * 1e300 else math.copysign(math.inf, b) * math.copysign(1, a)
        side = e[0] * -gap[1] - e[1] * -gap[0]  # e x (p_other - p_own)
        if a > 0 and bound > lo:
            lo, side_lo = bound, side
        elif a < 0 and bound < hi:
            hi, side_hi = bound, side
        elif a == 0 and b > 0:
            impossible = True
    return lo, hi, impossible, side_lo, side_hi


def turned(u, v, side) -> float:
    """The deadlock-resolution turn of docs/safety.md: away from the neighbour that holds
    the robot back (dead ahead counts as on the left), ``turn`` x the speed taken away, on
    top of the law's omega, within what the wheels leave at speed v (or the law's own
    omega where that is already more)."""
    cut = u[0] - v
    away = -TURN * cut if side >= 0 else TURN * cut
    limit = max(max(RIM - abs(v), 0.0) / HALF_B, abs(u[1]))
    return min(max(u[1] + away, -limit), limit)


@settings(max_examples=400, deadline=None)
@given(own=pose, u=command, others=st.lists(pose, min_size=1, max_size=6))
def test_the_filtered_command_is_the_closest_safe_one(own, u, others):
    """Finite always; the law's command bit for bit when no constraint is active; otherwise
    the clamp of v into the constraints' interval intersected with the wheels' limit (the
    least-squares closest command), which meets every barrier condition, and omega turned
    away from the neighbour that sets the bound (the deadlock resolution) within the
    wheels' limit; brake (v = 0, the law's omega) only where that intersection is empty."""
    f = SafetyFilter(ROBUST, "follower")
    out, active, infeasible = f.filter(own, u, np.array(others))
    assert np.isfinite(out).all()
    lo, hi, impossible, side_lo, side_hi = interval(own, others)
    inside = lo <= u[0] <= hi and not impossible
    # the core and this statement may disagree only within round-off of the bounds
    tol = 1e-9 * (1 + abs(u[0]) + min(abs(lo), 1e9) + min(abs(hi), 1e9))
    near_bound = min(abs(u[0] - lo), abs(u[0] - hi)) < tol
    if not active:
        assert inside or near_bound
        assert out[0] == u[0] and not infeasible
        return
    assert not inside or near_bound
    reach = max(0.0, RIM - abs(u[1]) * HALF_B)
    lo_w, hi_w = max(lo, -reach), min(hi, reach)
    if infeasible:
        assert out[0] == 0.0 and out[1] == u[1]
        assert impossible or lo_w > hi_w - tol
        return
    assert not impossible and lo_w <= hi_w + tol
    assert abs(out[0]) <= reach * (1 + 1e-12)  # a changed command is within the wheels' limit
    assert out[0] == pytest.approx(min(max(u[0], lo_w), hi_w), rel=1e-9, abs=1e-12)
    side = side_hi if out[0] < u[0] else side_lo
    if abs(side) > 1e-9 and abs(out[0] - u[0]) > tol:  # which side is unambiguous
        assert out[1] == pytest.approx(turned(u, out[0], side), rel=1e-9, abs=1e-9)
    # within the wheels' limit, unless the law itself asked for more
    assert abs(out[0]) + abs(out[1]) * HALF_B <= max(RIM, abs(out[0]) + abs(u[1]) * HALF_B) * (1 + 1e-12)
    for other in others:  # the barrier condition a_j v >= b_j, to round-off
        gap = np.array(own[:2]) - np.array(other[:2])
        a = 2.0 * (gap @ np.array([math.cos(own[2]), math.sin(own[2])]))
        b = -0.5 * GAMMA * (gap @ gap - DISTANCE**2)
        assert a * out[0] >= b - 1e-9 * (1 + abs(a * out[0]) + abs(b))


@settings(max_examples=200, deadline=None)
@given(own=pose, u=command, others=st.lists(pose, min_size=1, max_size=4))
def test_far_from_every_robot_the_command_passes_untouched(own, u, others):
    """With every other robot more than the distance the barrier needs to stop in away (h
    large against |a v| / (gamma / 2)), no constraint is active: the same bits."""
    far = [(o[0] + 40.0, o[1] - 40.0, o[2]) for o in others]
    out, active, infeasible = SafetyFilter(ROBUST, "follower").filter(own, u, np.array(far))
    assert not active and not infeasible
    assert bits(out).tolist() == bits(np.array(u)).tolist()


def test_bad_input_is_refused_in_one_line():
    f = SafetyFilter(ROBUST, "leader")
    with pytest.raises(ScenarioError, match=r"^others: must have shape \(M, 3\)"):
        f.filter([0, 0, 0], [0.1, 0], [[1.0, 2.0]])
    with pytest.raises(ScenarioError, match=r"^others\[0, 1\]: must be finite \(got nan\)"):
        f.filter([0, 0, 0], [0.1, 0], [[1.0, math.nan, 0.0]])
    with pytest.raises(ScenarioError, match=r"^u\[0\]: must be finite"):
        f.filter([0, 0, 0], [math.inf, 0], [[1.0, 1.0, 0.0]])
    with pytest.raises(ScenarioError, match=r"^name: must name a robot of the scenario, \"leader\", \"follower\""):
        SafetyFilter(ROBUST, "f9")


def test_auto_is_on_with_the_robust_law_only():
    assert SafetyFilter(ROBUST, "follower").enabled and SafetyFilter(ROBUST).enabled
    assert not SafetyFilter(PAIR, "follower").enabled
    assert SafetyFilter(PAIR.with_value("follower.safety", "on"), "follower").enabled
    assert not SafetyFilter(ROBUST.with_value("follower.safety", "off"), "follower").enabled


# ------------------------------------------------------------------ in the loop


def test_where_the_filter_never_acts_the_run_is_the_laws_bit_for_bit():
    """The robust law on the paper's scenario never brings the robots near: with the filter
    on (the default) it is the law without it, every array and metric."""
    on, off = lfsmc.simulate(ROBUST), lfsmc.simulate(with_safety(ROBUST, "off"))
    assert on.metrics()["safety_samples"] == 0 and not on.safety_active.any()
    assert same_record(on, off)
    m_on, m_off = on.metrics(), off.metrics()
    assert all(m_on[k] == m_off[k] or (m_on[k] != m_on[k] and m_off[k] != m_off[k]) for k in m_on)
    # and the paper's law has no filter: auto is off
    assert not lfsmc.simulate(PAIR.with_value("sim.t_final", 5.0)).safety_active.any()


def close_start() -> lfsmc.Scenario:
    """A start that drives the follower at the leader's body: the filter must act."""
    s = with_safety(PAIR, "on").with_value("plant.kind", "wheels").with_value("sim.t_final", 20.0)
    return s.with_value("leader.pose", [0.5, 0.0, math.pi / 2]).with_value("follower.pose", [0.5, -0.45, math.pi / 2])


def test_the_filter_keeps_the_bodies_apart_and_the_record_says_where_it_acted():
    off = lfsmc.simulate(with_safety(close_start(), "off"))
    on = lfsmc.simulate(close_start())
    assert off.metrics()["collision"], "the start must collide without the filter for this test to mean anything"
    m = on.metrics()
    assert not m["collision"] and m["min_pair_distance"] >= 2 * PAIR.robot.body_radius
    active = on.safety_active
    assert active.any() and m["safety_samples"] == int(active.any(axis=1).sum())
    assert m["safety_infeasible_samples"] == int(on.safety_infeasible.any(axis=1).sum())
    robots = on.robot_metrics()
    assert [robots[n]["safety_samples"] for n in ("leader", "follower")] == active.sum(axis=0).tolist()
    np.testing.assert_array_equal(on.robots.safety_active, active)
    # where it did not act, the commands are the law's: identical to the run without the
    # filter up to the first sample it acted at
    first = int(np.argmax(active.any(axis=1)))
    assert np.array_equal(bits(on.u_follower[:first]), bits(off.u_follower[:first]))


def test_while_the_filter_acts_the_integrators_only_unwind():
    """docs/safety.md: at a sample where the filter changed the follower's command, each
    component of nu moves only if its step makes the virtual input's component |w_i|
    smaller (w = Lambda sigma + nu: the paper's family), as under the anti-windup variant."""
    run = lfsmc.simulate(close_start())
    lam = np.array(PAIR.follower.lambda_)
    w = lam * run.sigma_follower + run.nu_follower
    dnu = np.diff(run.nu_follower, axis=0)
    held = run.safety_active[:-1, 1]
    assert held.sum() > 10
    moved = dnu[held] != 0.0
    assert np.all((dnu[held] * w[:-1][held] < 0) | ~moved)
    # and elsewhere nu does advance by Ts M sign(sigma)
    assert np.any(dnu[~held] != 0.0)


def test_a_batch_of_filtered_runs_is_the_single_runs_bit_for_bit():
    poses = study.draw_starts(8)
    base = study.base_scenario("robust", "wheels", safety="on").with_value("sim.t_final", 10.0)
    seeds = np.zeros(len(poses), dtype=np.uint64)
    for threads in (1, 2):
        table, *_ = _lfsmc.run_batch(base.core, study.KEYS, np.ascontiguousarray(poses), seeds, threads)
        for row, p in zip(table, poses, strict=True):
            s = base.with_value("leader.pose", list(p[:3])).with_value("follower.pose", list(p[3:]))
            single = lfsmc.simulate(s).metrics()
            expected = np.array([float(single[n]) for n in lfsmc.METRIC_NAMES])
            assert np.array_equal(bits(row), bits(expected))
    assert table[:, lfsmc.METRIC_NAMES.index("safety_samples")].max() > 0


def test_in_a_formation_every_robot_filters_against_every_other():
    from lfsmc.formation import formation

    s = formation("wedge", 5, 0.5, jitter=0.12, seed=3)
    s = with_safety(s, "on").with_value("sim.t_final", 20.0)
    run = lfsmc.simulate(s)
    m, robots = run.metrics(), run.robot_metrics()
    assert not m["collision"]
    assert m["safety_samples"] == int(run.robots.safety_active.any(axis=1).sum())
    assert [robots[n]["safety_samples"] for n in run.robots.names] == run.robots.safety_active.sum(axis=0).tolist()


def test_the_study_on_200_starts():
    """docs/safety.md's headline on its first 200 starts (the full study: 10,000): with the
    filter, no run that starts with the bodies apart collides; at least 99% reach the
    formation (the full study: 99.98%); no run stops or turns non-finite."""
    poses = study.draw_starts(200)
    apart = np.hypot(*(poses[:, :2] - poses[:, 3:5]).T) >= 2 * PAIR.robot.body_radius
    cols = study.run_law("robust", poses, safety="on")
    assert (cols["collision"][apart] == 0).all()
    assert cols["success"][apart].mean() >= 0.99
    assert all(kind == "" for kind in cols["kind"])
    without = study.run_law("robust", poses, safety="off")
    assert (without["collision"][apart] == 1).sum() > 20  # what the filter prevents


def test_the_step_api_filters_as_the_loop_does_bit_for_bit():
    """Stepping Leader, Follower and Formation with the recorded measured poses of a robust
    run where the filter acts (the others' poses given) returns the recorded inputs bit for
    bit, and their last step says where the filter acted."""
    from lfsmc.control import Follower, Formation, Leader

    s = close_start().with_value("leader.law", "robust").with_value("follower.law", "robust")
    s = with_safety(s, "auto").with_value("sim.t_final", 8.0)
    run = lfsmc.simulate(s)
    assert run.safety_active.any(axis=0).all(), "both filters must act for this test to mean anything"
    lead, fol, both = Leader.from_scenario(s), Follower.from_scenario(s), Formation.from_scenario(s)
    ml, mf = run.measured_leader, run.measured_follower
    n = len(run.t)
    u_l, u_f, flags, u_both = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2), dtype=bool), np.empty((n, 2, 2))
    for k in range(n):
        t = float(run.t[k])
        u_l[k] = lead.step(t, ml[k], others=[mf[k]])
        u_f[k] = fol.step(t, mf[k], ml[k])  # the pair's follower: the leader is every other robot
        flags[k] = (lead.last.safety_active, fol.last.safety_active)
        u_both[k] = both.step(t, np.stack([ml[k], mf[k]]))
    for got, want in (
        (u_l, run.u_leader),
        (u_f, run.u_follower),
        (u_both[:, 0], run.u_leader),
        (u_both[:, 1], run.u_follower),
    ):
        assert np.array_equal(bits(got), bits(want))
    np.testing.assert_array_equal(flags, run.safety_active)
    # without the others' poses the leader steps its law alone: other commands where it acted
    alone = Leader.from_scenario(s)
    k = int(np.argmax(run.safety_active[:, 0]))
    for j in range(k + 1):
        u = alone.step(float(run.t[j]), ml[j])
    assert not np.array_equal(u, run.u_leader[k])
    with pytest.raises(ScenarioError, match=r"^others\[0, 1\]: must be finite \(got nan\)"):
        lead.step(0.0, ml[0], others=[[0.0, math.nan, 0.0]])
