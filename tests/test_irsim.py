"""lfsmc's controllers in IR-SIM (lfsmc.adapters.irsim, docs/integration.md): the paper's
formation converges in IR-SIM's own loop, the record is lfsmc's, each refusal of what would
silently break the law, and the external mode (lfsmc's loop, IR-SIM's world)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

import lfsmc
from lfsmc import _lfsmc
from lfsmc.adapters import irsim as adapter

ROOT = Path(__file__).resolve().parents[1]
WORLD = ROOT / "studies" / "irsim" / "paper_world.yaml"
PAPER = lfsmc.Scenario.paper()


def world(tmp_path: Path, text: str | None = None, **replace: str) -> Path:
    """The example world with lines replaced (``old=new`` pairs as keyword arguments
    ``name=(old, new)``), or ``text`` itself."""
    body = WORLD.read_text() if text is None else text
    for old, new in replace.values():
        assert old in body, old
        body = body.replace(old, new)
    path = tmp_path / "world.yaml"
    path.write_text(body)
    return path


@pytest.fixture(scope="module")
def paper_run() -> lfsmc.SimulationResult:
    return adapter.run(adapter.make(WORLD), PAPER, t_final=30.0)


def test_the_papers_formation_converges_in_irsims_loop(paper_run):
    run = paper_run
    assert run.completed and len(run.t) == 6001
    tail = run.t >= run.t[-1] - 10.0
    assert np.abs(run.e_eta[tail, 0]).max() < 0.01
    assert np.abs(run.e_eta[tail, 1]).max() < 0.02
    assert run.metrics()["converged"]
    assert plt.get_fignums() == []  # headless: no figure, no window


def test_irsim_integrates_by_forward_euler_and_the_record_is_lfsmcs(paper_run):
    """The poses are IR-SIM's: x_k+1 = x_k + Ts v_k cos theta_k (forward Euler), not lfsmc's
    RK4; the rest of the record is the controllers' view of them."""
    run, ts = paper_run, PAPER.sim.ts
    for pose, u in ((run.leader, run.u_leader), (run.follower, run.u_follower)):
        step = pose[1:] - pose[:-1]
        assert np.abs(step[:, 0] - ts * u[:-1, 0] * np.cos(pose[:-1, 2])).max() < 1e-12
        assert np.abs(step[:, 1] - ts * u[:-1, 0] * np.sin(pose[:-1, 2])).max() < 1e-12
        assert np.abs(step[:, 2] - ts * u[:-1, 1]).max() < 1e-12  # unwrapped
    own = lfsmc.simulate(PAPER.with_value("sim.t_final", 30.0))
    assert 1e-6 < np.abs(run.follower - own.follower).max() < 0.05  # not lfsmc's run, close to it
    for k in (0, 1234, 6000):
        assert (run.d[k], run.alpha[k]) == _lfsmc.relative_state(run.leader[k], run.follower[k], PAPER.robot.l)
    assert np.array_equal(run.measured_leader, run.leader) and np.array_equal(run.t, np.arange(6001) * PAPER.sim.ts)


def test_the_record_saves_loads_and_its_metrics_are_the_cores(paper_run, tmp_path):
    paper_run.save(tmp_path / "irsim.npz")
    back = lfsmc.SimulationResult.load(tmp_path / "irsim.npz")
    assert back.scenario == PAPER.with_value("sim.t_final", 30.0)
    assert np.array_equal(back.follower, paper_run.follower)
    table = np.column_stack(
        [paper_run.arrays[n].reshape(len(paper_run.t), -1).astype(float) for n in lfsmc.RECORD_FIELDS]
    )
    assert _lfsmc.record_metrics(back.scenario.core, table, True)["rms_e_d"] == back.metrics()["rms_e_d"]


def test_the_robots_start_at_the_scenarios_poses(tmp_path):
    moved = world(tmp_path, a=("state: [0.1, -0.4, 1.5707963267948966]", "state: [0.0, 0.0, 0.0]"))
    s = PAPER.with_value("follower.pose", [0.2, -0.5, 1.0])
    run = adapter.run(adapter.make(moved), s, t_final=0.01)
    assert tuple(run.follower[0]) == (0.2, -0.5, 1.0) and run.scenario.follower.pose == (0.2, -0.5, 1.0)


def test_on_step_sees_the_environment_after_each_step():
    seen = []
    adapter.run(adapter.make(WORLD), PAPER, t_final=0.05, on_step=lambda k, t, env: seen.append((k, t)))
    assert seen == [(k, k * PAPER.sim.ts) for k in range(10)]  # 11 samples, 10 steps


# ------------------------------------------------------------------- refusals


def refused(path: Path, scenario: lfsmc.Scenario = PAPER, **kwargs) -> str:
    with pytest.raises(lfsmc.ScenarioError) as info:
        adapter.run(adapter.make(path, **kwargs), scenario, t_final=30.0)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_a_step_time_other_than_ts_is_refused(tmp_path):
    message = refused(world(tmp_path, a=("step_time: 0.005", "step_time: 0.01")))
    assert message == (
        "world.step_time: must equal the scenario's sim.ts = 0.005 s, the period the controllers' "
        "integrators advance by (got 0.01)"
    )


def test_irsims_default_velocity_limits_are_refused(tmp_path):
    """IR-SIM's defaults, +-1 m/s and +-1 rad/s, would clip the follower's transient."""
    text = "\n".join(line for line in WORLD.read_text().splitlines() if "vel_m" not in line)
    message = refused(world(tmp_path, text))
    assert message.startswith(
        'world robot "follower" (follower): vel_max[1] = 1.0 rad/s would clip the law\'s omega, '
        "which asks up to 1.729 rad/s in lfsmc's own run of this scenario"
    )


def test_a_vel_min_that_clips_is_refused(tmp_path):
    """The follower backs up at first (v down to -0.43 m/s)."""
    body = WORLD.read_text()
    head, tail = body.split("  - name: follower")
    path = world(
        tmp_path, head + "  - name: follower" + tail.replace("vel_min: [-1.4985, -14.985]", "vel_min: [-0.2, -14.985]")
    )
    assert refused(path).startswith(
        'world robot "follower" (follower): vel_min[0] = -0.2 m/s would clip the law\'s v, '
        "which asks down to -0.4259 m/s"
    )


def test_a_vel_max_on_v_that_clips_is_refused(tmp_path):
    path = world(
        tmp_path,
        a=(
            "vel_max: [1.4985, 14.985]\n    vel_min: [-1.4985, -14.985]\n  - name: follower",
            "vel_max: [0.2, 14.985]\n    vel_min: [-1.4985, -14.985]\n  - name: follower",
        ),
    )
    assert refused(path).startswith('world robot "leader" (leader): vel_max[0] = 0.2 m/s would clip the law\'s v')


def test_a_finite_acceleration_limit_that_clips_is_refused(tmp_path):
    path = world(
        tmp_path,
        a=(
            "vel_min: [-1.4985, -14.985]\n  - name: follower",
            "vel_min: [-1.4985, -14.985]\n    acce: [10.0, 100.0]\n  - name: follower",
        ),
    )
    message = refused(path)
    assert message.startswith(
        'world robot "leader" (leader): acce[0] = 10.0 m/s/s would clip the law\'s change of v, '
        "which asks up to 54 m/s/s"
    )


@pytest.mark.parametrize(
    "mode,reason",
    [
        ("stop", " (IR-SIM's default): a robot that touches another object stops dead"),
        ("unobstructed_obstacles", ": a robot that touches an obstacle stops dead"),
        ("contact", ": it caps each robot's acceleration at friction * gravity"),
    ],
)
def test_collision_modes_that_stop_or_push_robots_are_refused(tmp_path, mode, reason):
    message = refused(world(tmp_path, a=("collision_mode: unobstructed", f"collision_mode: {mode}")))
    assert message.startswith(f'world.collision_mode: must not be "{mode}"{reason}')
    assert message.endswith(f'use "unobstructed" (got "{mode}")')


def test_a_world_without_a_collision_mode_is_irsims_stop_and_refused(tmp_path):
    text = "\n".join(line for line in WORLD.read_text().splitlines() if "collision_mode" not in line)
    assert refused(world(tmp_path, text)).startswith('world.collision_mode: must not be "stop" (IR-SIM\'s default)')


def test_robots_that_are_not_differential_drives_are_refused(tmp_path):
    path = world(
        tmp_path,
        a=(
            "kinematics: {name: diff}\n    shape: {name: circle, radius: 0.1}\n    state: [0.1",
            "kinematics: {name: omni}\n    shape: {name: circle, radius: 0.1}\n    state: [0.1",
        ),
    )
    assert refused(path) == "world robot \"follower\": kinematics must be diff, a differential drive (got 'omni')"


def test_a_world_with_one_robot_is_refused(tmp_path):
    text = WORLD.read_text().split("  - name: follower")[0]
    assert refused(world(tmp_path, text)) == "world: must have two robots, the leader and the follower (got 1)"


@pytest.mark.parametrize(
    "key,value,message",
    [
        ("plant.kind", "wheels", 'plant.kind: must be "kinematic" in IR-SIM\'s loop'),
        ("measurement.position_resolution", 0.0005, "measurement.position_resolution: must be 0 in IR-SIM's loop"),
        ("disturbance.follower.kind", "sine", 'disturbance.follower.kind: must be "none" in IR-SIM\'s loop'),
        ("measurement.latency", 0.01, "measurement.latency: must be 0 in IR-SIM's loop"),
        ("link.loss", 0.1, "link.loss: must be 0 in IR-SIM's loop"),
    ],
)
def test_what_irsims_loop_would_drop_from_the_scenario_is_refused(key, value, message):
    assert refused(WORLD, PAPER.with_value(key, value)).startswith(message)


def test_the_step_modes_must_match_the_function():
    assert refused(WORLD, external=True) == (
        'world.step_mode: must be "internal" for IR-SIM\'s loop (run_external is lfsmc\'s loop) (got "external")'
    )
    with pytest.raises(lfsmc.ScenarioError, match=r'^world.step_mode: must be "external"'):
        adapter.run_external(adapter.make(WORLD), PAPER)


def test_unreadable_worlds_are_one_line(tmp_path):
    with pytest.raises(lfsmc.ScenarioError, match=r"no-such.yaml: no such world file$"):
        adapter.make(tmp_path / "no-such.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("world: [1, 2\n")
    with pytest.raises(lfsmc.ScenarioError, match=r"bad.yaml: IR-SIM cannot load the world \(") as info:
        adapter.make(bad)
    assert "\n" not in str(info.value)


def test_a_command_outside_the_limits_at_run_time_ends_the_run(tmp_path, monkeypatch):
    """Should IR-SIM's run ask more than lfsmc's predicted it would, the run stops there
    rather than let IR-SIM clip: here the prediction is made to miss it."""
    text = "\n".join(line for line in WORLD.read_text().splitlines() if "vel_m" not in line)
    monkeypatch.setattr(
        adapter, "_predicted_commands", lambda s: {"leader": np.zeros((1, 2)), "follower": np.zeros((1, 2))}
    )
    run = adapter.run(adapter.make(world(tmp_path, text)), PAPER, t_final=30.0)
    assert run.stop is not None and run.stop[0] == "limits"
    assert 'is outside IR-SIM\'s velocity range of robot "follower"' in run.stop[1]
    k = len(run.t) - 1
    assert abs(run.u_follower[k, 1]) > 1.0 and (np.abs(run.u_follower[:k]) <= 1.0).all()
    assert not run.metrics()["converged"]


# ---------------------------------------------------------------- external mode


def test_external_mode_is_lfsmcs_run_and_irsim_reports_collisions(tmp_path):
    """lfsmc's wheel-level plant moves the robots through an obstacle placed on the
    leader's path; IR-SIM, which only draws and detects, reports the contact."""
    s = lfsmc.Scenario.experiment().with_value("sim.t_final", 12.0)
    own = lfsmc.simulate(s)
    k_hit = int(round(8.0 / s.sim.ts))
    ox, oy = own.leader[k_hit, :2]
    text = WORLD.read_text() + (
        f"\nobstacle:\n  - shape: {{name: circle, radius: 0.05}}\n    state: [{float(ox)!r}, {float(oy)!r}, 0.0]\n"
    )
    steps = []
    ext = adapter.run_external(
        adapter.make(world(tmp_path, text), external=True), s, on_step=lambda k, t, env: steps.append(k)
    )
    assert all(np.array_equal(ext.result.arrays[n], own.arrays[n]) for n in lfsmc.RECORD_FIELDS)
    assert steps == list(range(len(own.t)))
    distance = np.hypot(own.leader[:, 0] - ox, own.leader[:, 1] - oy)
    reach = 0.1 + 0.05
    assert ext.collisions[k_hit, 0]
    assert ext.collisions[distance < reach - 0.002, 0].all()
    assert not ext.collisions[distance > reach + 0.002, 0].any()
    assert ext.first_collision is not None and ext.first_collision < 8.0
    assert not adapter.run_external(adapter.make(WORLD, external=True), s).collisions.any()


def test_the_installed_irsim_has_the_external_mode():
    assert tuple(int(p) for p in adapter.version().split(".")[:2]) >= (2, 12)
    assert math.isfinite(adapter.make(WORLD, external=True).step_time)
