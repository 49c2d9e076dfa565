"""Formations of N robots (issue 11, docs/formations.md): the rules of ``[[robots]]``, the
pair written both ways, the independent numpy model of a tree of pairs, the shapes of
``lfsmc.formation`` and ``lfsmc formation``, and sweeps over a formation.

Runs are short (a few seconds of simulated time) so that the file runs in well under a
minute on two cores.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import lfsmc
import reference_model as ref
from lfsmc import METRIC_NAMES, Scenario, ScenarioError
from lfsmc.formation import DEFAULT_ANGLE, SHAPES, edges, formation, slots, to_toml
from lfsmc.sweep import SweepSpec, sweep
from metrics_compare import same_metrics

CLI = [sys.executable, "-m", "lfsmc.cli"]

L = 0.11  # robot.l of the paper


def robot(name: str, pose: str, leader: str | None = None, extra: str = "") -> str:
    text = f'[[robots]]\nname = "{name}"\npose = {pose}\n'
    if leader is not None:
        text += f'leader = "{leader}"\n'
    return text + extra


def lfsmc_cli(*args: object, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*CLI, *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        env={**os.environ, "PYTHONWARNINGS": "default"},
    )


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc
    assert "Traceback" not in proc.stderr and proc.stdout == "", proc
    assert proc.stderr.endswith("\n") and proc.stderr.count("\n") == 1, repr(proc.stderr)
    return proc.stderr.strip()


# -------------------------------------------------------------- the rules of [[robots]]

A, B = "[0.0, 0.0, 0.0]", "[-0.3, 0.0, 0.0]"


@pytest.mark.parametrize(
    "text, message",
    [
        (robot("a", A) + robot("b", B, "zz"), 'robots.b.leader: names no robot ("zz")'),
        (
            robot("a", A) + robot("b", B),
            'robots.b.leader: missing: "a" is the root already (exactly one robot has no leader)',
        ),
        # with no root every robot has a leader, so following them always closes a cycle
        (robot("a", A, "b") + robot("b", B, "a"), "robots.a.leader: a cycle: a -> b -> a"),
        (
            robot("a", A) + robot("b", B, "c") + robot("c", "[-0.6, 0.0, 0.0]", "b"),
            "robots.b.leader: a cycle: b -> c -> b",
        ),
        (robot("a", A) + robot("b", B, "b"), "robots.b.leader: a cycle: b -> b"),
        (robot("a", A) + robot("a", B, "a"), 'robots[1].name: duplicate name "a": robots[0] has it'),
        (
            robot("a", A) + robot("b", A, "a"),
            "robots.b.pose, robots.a.pose: the front points coincide (d = 0.0, must be >= 1e-09): "
            "the relative state (d, alpha) is undefined",
        ),
        # another pose, the same front point: (0, 0, 0) and (0.22, 0, pi) both have it at (0.11, 0)
        (
            robot("a", A) + robot("b", f"[0.22, 0.0, {math.pi}]", "a"),
            "robots.b.pose, robots.a.pose: the front points coincide",
        ),
        (
            robot("a b", A) + robot("b", B, "a b"),
            'robots[0].name: must be one or more of A-Z, a-z, 0-9, _ and - (got "a b")',
        ),
        (robot("", A) + robot("b", B, ""), 'robots[0].name: must be one or more of A-Z, a-z, 0-9, _ and - (got "")'),
        (
            robot("a", A, extra="singular_threshold = 0.1\n") + robot("b", B, "a"),
            "robots.a.singular_threshold: a follower's key: the root (no leader) has none",
        ),
        (
            robot("a", A, extra="d_star = 0.2\n") + robot("b", B, "a"),
            "robots.a.d_star: the root (no leader) has no formation target",
        ),
        (robot("a", A) + robot("b", B, "a", "frob = 1\n"), 'robots.b: unknown key "frob"'),
        (robot("a", A), "robots: must hold at least 2 and at most 1024 robots (got 1)"),
        (robot("a", A) + robot("b", B, "a", "d_star = -1\n"), "robots.b.d_star: must be > 0 (got -1.0)"),
        (robot("a", A) + robot("b", B, "a", "beta = [1, -1]\n"), "robots.b.beta[1]: must be > 0 (got -1.0)"),
        ("[[robots]]\npose = [0, 0, 0]\n" + robot("b", B, "a"), 'robots[0]: missing key "name"'),
        ('[[robots]]\nname = "a"\n' + robot("b", B, "a"), 'robots.a: missing key "pose"'),
        (
            robot("a", A) + '[[robots]]\nname = "b"\npose = [-0.3, 0, 0]\nleader = 3\n',
            "robots[1].leader: must be a string (got 3)",
        ),
        (
            robot("a", A) + robot("b", B, "a") + '[disturbance.zz]\nkind = "sine"\n',
            'unknown section "disturbance.zz" (no robot has that name)',
        ),
    ],
    ids=[
        "unknown leader",
        "two roots",
        "no root",
        "cycle",
        "own leader",
        "duplicate name",
        "coincident",
        "coincident, other pose",
        "bad name",
        "empty name",
        "follower key on the root",
        "target on the root",
        "unknown key",
        "one robot",
        "bad target",
        "bad override",
        "no name",
        "no pose",
        "leader not a string",
        "disturbance of no robot",
    ],
)
def test_every_rule_of_the_tree_is_one_line_naming_the_robot_and_key(tmp_path, text, message):
    with pytest.raises(ScenarioError) as caught:
        Scenario.from_toml_string(text)
    assert str(caught.value).startswith(message), str(caught.value)
    # the same line from the command line, exit 2
    file = tmp_path / "bad.toml"
    file.write_text(text, encoding="utf-8")
    line = one_line_error(lfsmc_cli("simulate", file, "--out", tmp_path / "x.npz"))
    assert message in line and not (tmp_path / "x.npz").exists()


# ------------------------------------------------------- the pair written both ways

PAIR = """
[sim]
t_final = 4.0
seed = 11
[plant]
kind = "wheels"
[measurement]
position_noise = 0.0005
heading_resolution = 0.001
[leader]
pose = [0.4, -0.3, 1.2]
[disturbance.leader]
kind = "constant"
amplitude = [0.01, 0.02]
"""

PAIR_AS_PAIR = (
    PAIR
    + """
[follower]
pose = [0.1, -0.5, 1.9]
lambda = [2.5, 3.5]
[formation]
d_star = 0.35
alpha_star = 1.4
[disturbance.follower]
kind = "sine"
amplitude = [0.02, 0.05]
frequency = [1.0, 2.0]
"""
)

PAIR_AS_ROBOTS = (
    PAIR
    + """
[[robots]]
name = "lead"
pose = [0.4, -0.3, 1.2]

[[robots]]
name = "f1"
leader = "lead"
pose = [0.1, -0.5, 1.9]
lambda = [2.5, 3.5]
d_star = 0.35
alpha_star = 1.4

[disturbance.f1]
kind = "sine"
amplitude = [0.02, 0.05]
frequency = [1.0, 2.0]
"""
)


def test_the_pair_written_both_ways_gives_the_same_bits():
    """Wheels plant, noisy and quantised sensing, a disturbance on each robot, a follower
    gain, target and disturbance given per robot: every array of the pair's record, the
    robots' arrays and every metric have the same bits."""
    pair = lfsmc.simulate(Scenario.from_toml_string(PAIR_AS_PAIR))
    robots = lfsmc.simulate(Scenario.from_toml_string(PAIR_AS_ROBOTS))
    assert pair.completed and robots.completed
    assert pair.robots.d[1, 1] != pair.robots.d[0, 1]  # it moves
    for key, value in pair.arrays.items():
        assert np.array_equal(value, robots.arrays[key], equal_nan=True), key
    for key in ("poses", "fronts", "u", "d", "alpha", "e_eta", "det_b", "reference"):
        assert np.array_equal(getattr(pair.robots, key), getattr(robots.robots, key), equal_nan=True), key
    assert same_metrics(pair.metrics(), robots.metrics())
    assert same_metrics(pair.robot_metrics()["follower"], robots.robot_metrics()["f1"])
    assert same_metrics(pair.robot_metrics()["leader"], robots.robot_metrics()["lead"])


def test_the_pair_written_both_ways_gives_the_same_sweep_table(tmp_path):
    """The lock-step batch (8 runs a lane group, 2 threads): the same starts drawn by the
    same seeds give the same metrics, column by column."""
    (tmp_path / "pair.toml").write_text(PAIR_AS_PAIR, encoding="utf-8")
    (tmp_path / "robots.toml").write_text(PAIR_AS_ROBOTS, encoding="utf-8")
    spec = """
[sweep]
base = "{base}"
seed = 3
samples = 12
[grid]
"{who}.lambda[0]" = [2.0, 4.0]
[random]
"{who}.pose[0]" = {{ uniform = [-0.2, 0.3] }}
"""
    pair = sweep(
        SweepSpec.from_toml_string(spec.format(base="pair.toml", who="follower"), base_dir=tmp_path), workers=2
    )
    robots = sweep(
        SweepSpec.from_toml_string(spec.format(base="robots.toml", who="robots.f1"), base_dir=tmp_path), workers=2
    )
    assert len(pair) == len(robots) == 24 and pair["status"].isin(["ok", "not-converged"]).all()
    assert pair["status"].tolist() == robots["status"].tolist()
    assert np.array_equal(pair["follower.pose[0]"].to_numpy(), robots["robots.f1.pose[0]"].to_numpy())
    assert pair["rms_e_d"].nunique() > 1  # the starts differ
    for name in METRIC_NAMES:
        assert np.array_equal(pair[name].to_numpy(), robots[name].to_numpy(), equal_nan=True), name
    # a robot's own columns are its role's metrics of the pair
    assert np.array_equal(robots["rms_e_d.f1"].to_numpy(), pair["rms_e_d"].to_numpy())
    assert np.array_equal(robots["rms_e_leader.lead"].to_numpy(), pair["rms_e_leader"].to_numpy())


# --------------------------------------------------- the independent numpy model


def _max_diffs(run: lfsmc.SimulationResult, expected: dict) -> dict[str, float]:
    r = run.robots
    out = {}
    for key in ("poses", "fronts", "u", "d", "alpha", "e_eta", "reference"):
        got, want = getattr(r, key), expected[key]
        assert got.shape == want.shape, key
        assert np.array_equal(np.isnan(got), np.isnan(want)), key
        out[key] = float(np.nanmax(np.abs(got - want)))
    return out


@pytest.mark.parametrize(
    "scenario",
    [
        # a 5-robot wedge, jittered so that every edge has a transient
        formation("wedge", 5, 0.3, jitter=0.06, seed=2).with_value("sim.t_final", 12.0),
        # a 4-robot chain, one follower with feed-forward of its leader's input, one with its own gains
        formation("column", 4, 0.3, jitter=0.05, seed=5)
        .with_value("sim.t_final", 12.0)
        .with_value("robots.f2.feedforward", True)
        .with_value("robots.f3.lambda[0]", 3.0),
    ],
    ids=["wedge-5", "chain-4"],
)
def test_the_core_agrees_with_the_numpy_model_of_a_tree(scenario):
    run = lfsmc.simulate(scenario)
    expected = ref.simulate_reference_tree(scenario.to_dict())
    assert list(expected["names"]) == list(run.robots.names)
    assert np.array_equal(expected["leader_index"], run.robots.leader_index)
    diffs = _max_diffs(run, expected)
    assert max(diffs.values()) < 1e-9, diffs
    # the errors are not trivially zero: every follower has a transient
    assert np.all(np.nanmax(np.abs(run.robots.e_eta[:, 1:, 0]), axis=0) > 1e-3)
    assert np.nanmin(np.abs(run.robots.det_b)) > scenario.follower.singular_threshold  # the exact law throughout


# --------------------------------------------------------------------- the shapes


def start_of(scenario: Scenario) -> lfsmc.SimulationResult:
    return lfsmc.simulate(scenario.with_value("sim.t_final", scenario.sim.ts))


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("n", [2, 3, 7, 12])
def test_every_follower_starts_at_its_target(shape, n):
    """No jitter: at t = 0 each follower's measured (d, alpha) is (d*, alpha*) to 1e-12, and
    its front point sits at d* (-cos alpha*, sin alpha*) in its leader's frame (computed
    here from the poses), every robot with the root's heading."""
    spacing = 0.35
    s = formation(shape, n, spacing)
    r = start_of(s).robots
    assert r.names == tuple(e.name for e in edges(shape, n, spacing))
    assert np.all(r.poses[0, :, 2] == s.leader.pose[2])
    theta = s.leader.pose[2]
    fronts = r.poses[0, :, :2] + L * np.array([math.cos(theta), math.sin(theta)])
    to_frame = np.array([[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]])
    for i, spec in enumerate(s.robots):
        if spec.leader is None:
            assert spec.pose == s.leader.pose
            continue
        assert spec.d_star == spacing
        assert abs(r.d[0, i] - spec.d_star) < 1e-12 and abs(r.alpha[0, i] - spec.alpha_star) < 1e-12
        p = r.leader_index[i]
        offset = to_frame @ (fronts[i] - fronts[p])
        want = spec.d_star * np.array([-math.cos(spec.alpha_star), math.sin(spec.alpha_star)])
        np.testing.assert_allclose(offset, want, rtol=0, atol=1e-12)


def test_the_shapes_have_their_geometry():
    s, a = 0.3, DEFAULT_ANGLE
    column = slots(edges("column", 5, s))
    np.testing.assert_allclose(column, [[-k * s, 0.0] for k in range(5)], atol=1e-15)
    line = slots(edges("line", 5, s))  # f3 f1 lead f2 f4, left to right
    np.testing.assert_allclose(line, [[0, 0], [0, s], [0, -s], [0, 2 * s], [0, -2 * s]], atol=1e-15)
    wedge = slots(edges("wedge", 5, s))
    back, side = s * math.cos(a), s * math.sin(a)
    np.testing.assert_allclose(
        wedge, [[0, 0], [-back, side], [-back, -side], [-2 * back, 2 * side], [-2 * back, -2 * side]], atol=1e-15
    )
    diamond = edges("diamond", 4, s)
    assert [(e.name, e.leader) for e in diamond] == [("lead", None), ("f1", "lead"), ("f2", "lead"), ("f3", "f2")]
    np.testing.assert_allclose(slots(diamond)[3], [-2 * back, 0.0], atol=1e-15)  # the rear, on the axis
    depths = {shape: int(start_of(formation(shape, 9, s)).robots.depth.max()) for shape in SHAPES}
    assert depths == {"column": 8, "line": 4, "wedge": 4, "diamond": 4}


def test_an_edge_in_the_singularity_band_is_refused():
    """|cos alpha* + l/d*| < follower.singular_threshold (docs/singularity.md): the bearing
    acos(-l/d*) and its neighbourhood; just outside the band the shape is accepted, and the
    band is the base's threshold."""
    s = 0.3
    singular = math.acos(-L / s)  # 1.946 rad
    for shape in ("wedge", "diamond"):
        with pytest.raises(ScenarioError) as caught:
            formation(shape, 5, s, angle=singular)
        message = str(caught.value)
        assert message.startswith(
            f"{shape}: the edge lead -> f1 (d* = 0.3 m, alpha* = {singular!r} rad) lies in "
            "the singularity band: |det B*| = |cos alpha* + l/d*|"
        ), message
        assert "< follower.singular_threshold = 0.05" in message and "\n" not in message
    near = math.acos(0.04 - L / s)  # |det B*| = 0.04 < 0.05
    with pytest.raises(ScenarioError, match="singularity band"):
        formation("wedge", 3, s, angle=near)
    assert (
        len(
            formation("wedge", 3, s, angle=near, base=Scenario().with_value("follower.singular_threshold", 0.03)).robots
        )
        == 3
    )
    outside = math.acos(0.06 - L / s)  # |det B*| = 0.06
    assert formation("wedge", 3, s, angle=outside).robots[1].alpha_star == outside


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: formation("ring", 3, 0.3), 'shape: must be one of column, line, wedge, diamond (got "ring")'),
        (lambda: formation("column", 1, 0.3), "n: must be an integer >= 2 and <= 1024 (got 1)"),
        (lambda: formation("column", 2.0, 0.3), "n: must be an integer >= 2 and <= 1024 (got 2.0)"),
        (lambda: formation("column", 3, 0.0), "spacing: must be a finite number > 0 [m] (got 0.0)"),
        (lambda: formation("column", 3, math.inf), "spacing: must be a finite number > 0 [m] (got inf)"),
        (
            lambda: formation("line", 3, 0.3, angle=1.0),
            "angle: only wedge and diamond take an angle (line was given 1.0)",
        ),
        (lambda: formation("wedge", 3, 0.3, angle=math.pi), "angle: must be a number > 0 and < pi [rad]"),
        (lambda: formation("wedge", 3, 0.3, jitter=-0.1), "jitter: must be a finite number >= 0 [m] (got -0.1)"),
        (lambda: formation("wedge", 3, 0.3, seed=-1), "seed: must be an integer >= 0 and < 2**64 (got -1)"),
        (
            lambda: formation("column", 3, 0.15),
            "column: the slots of lead and f1 are 0.15 m apart, closer than 2 robot.body_radius = 0.2 m",
        ),
        (lambda: formation("wedge", 3, 0.3, angle=0.2), "wedge: the slots of f1 and f2 are 0.1192 m apart"),
        (lambda: formation("diamond", 4, 0.3, angle=math.pi / 2), "diamond: the slots of lead and f3 are"),
        (lambda: formation("column", 3, 0.3, base="paper"), 'base: must be a Scenario (got "paper")'),
    ],
    ids=[
        "shape",
        "n",
        "n float",
        "spacing",
        "spacing inf",
        "angle of a line",
        "angle range",
        "jitter",
        "seed",
        "too close",
        "arms too close",
        "diamond folded",
        "base",
    ],
)
def test_bad_shape_arguments_are_one_line(call, message):
    with pytest.raises(ScenarioError) as caught:
        call()
    assert str(caught.value).startswith(message) and "\n" not in str(caught.value), str(caught.value)


def test_the_jitter_is_seeded_and_bounded():
    plain = formation("diamond", 9, 0.4)
    a = formation("diamond", 9, 0.4, jitter=0.05, seed=7)
    assert a == formation("diamond", 9, 0.4, jitter=0.05, seed=7)
    assert a != formation("diamond", 9, 0.4, jitter=0.05, seed=8)
    assert a.robots[0] == plain.robots[0]  # the root stays at the base's pose
    moved = np.array([r.pose for r in a.robots]) - np.array([r.pose for r in plain.robots])
    assert np.all(np.abs(moved[1:, :2]) <= 0.05) and np.all(moved[1:, :2] != 0) and np.all(moved[:, 2] == 0)
    assert [(r.name, r.leader, r.d_star, r.alpha_star) for r in a.robots] == [
        (r.name, r.leader, r.d_star, r.alpha_star) for r in plain.robots
    ]


def test_a_base_keeps_its_sections_and_loses_its_robots():
    base = Scenario.experiment().with_value("disturbance.leader.kind", "sine")
    first = formation("column", 3, 0.3, base=base)
    again = formation("line", 2, 0.3, base=first)
    assert again.plant == base.plant and again.measurement == base.measurement and again.disturbance == base.disturbance
    assert [r.name for r in again.robots] == ["lead", "f1"] and again.robots[1].alpha_star == math.pi / 2
    assert Scenario.from_toml_string(to_toml("line", 2, 0.3, base=first)) == again


# --------------------------------------------------------------------- the command line


def test_the_cli_prints_a_formation_that_simulates(tmp_path):
    proc = lfsmc_cli(
        "formation",
        "wedge",
        "--n",
        5,
        "--spacing",
        0.3,
        "--angle",
        0.6,
        "--jitter",
        0.02,
        "--seed",
        4,
        "--base",
        "experiment",
    )
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    expected = formation("wedge", 5, 0.3, angle=0.6, jitter=0.02, seed=4, base=Scenario.experiment())
    assert Scenario.from_toml_string(proc.stdout) == expected
    file = tmp_path / "f.toml"
    file.write_text(proc.stdout.replace("t_final = 60.0", "t_final = 3.0"), encoding="utf-8")
    run = lfsmc_cli("simulate", file, "--out", tmp_path / "run.npz")
    assert run.returncode == 0, run.stderr
    loaded = lfsmc.SimulationResult.load(tmp_path / "run.npz")
    direct = lfsmc.simulate(expected.with_value("sim.t_final", 3.0))
    assert loaded.robots.names == ("lead", "f1", "f2", "f3", "f4")
    assert np.array_equal(loaded.robots.poses, direct.robots.poses)
    assert same_metrics(loaded.robot_metrics()["f3"], direct.robot_metrics()["f3"])


@pytest.mark.parametrize(
    "args, needle",
    [
        (["wedge", "--n", "5", "--spacing", "0.3", "--angle", repr(math.acos(-L / 0.3))], "singularity band"),
        (["column", "--n", "1", "--spacing", "0.3"], "--n: must be an integer >= 2"),
        (["line", "--n", "3", "--spacing", "0.3", "--angle", "1"], "--angle: only wedge and diamond"),
        (["column", "--n", "3", "--spacing", "-1"], "--spacing: must be a finite number > 0"),
        (["ring", "--n", "3", "--spacing", "0.3"], "invalid choice: 'ring'"),
        (["column", "--spacing", "0.3"], "--n"),
        (["column", "--n", "3", "--spacing", "0.3", "--base", "nosuch.toml"], "nosuch.toml: no such file"),
    ],
    ids=["singular", "n", "angle of a line", "spacing", "shape", "no --n", "base"],
)
def test_bad_cli_formation_input_is_one_line_and_exit_2(tmp_path, args, needle):
    line = one_line_error(lfsmc_cli("formation", *args, cwd=tmp_path))
    assert needle in line, line


# --------------------------------------------------------------- sweeps over a formation


def test_a_sweep_over_a_formation_is_the_same_for_1_and_2_workers(tmp_path):
    base = formation("wedge", 5, 0.3).with_value("sim.t_final", 3.0)
    base.write_toml(tmp_path / "wedge.toml")
    off = base.get("robots.f3.pose[0]") - base.get("robots.f1.pose[0]")  # f3's slot, from f1's
    spec = SweepSpec.from_toml_string(
        f"""
[sweep]
base = "wedge.toml"
seed = 9
samples = 10
[grid]
"robots.f1.d_star" = [0.25, 0.3, 0.4]
[random]
"robots.f3.pose[0]" = {{ uniform = [{off - 0.05!r}, {off + 0.05!r}], relative_to = "robots.f1.pose[0]" }}
"robots.f4.pose[1]" = {{ uniform = [-0.1, 0.1] }}
""",
        base_dir=tmp_path,
    )
    one = sweep(spec, workers=1)
    two = sweep(spec, workers=2, chunk_size=7)
    pd.testing.assert_frame_equal(one, two)
    assert len(one) == 30 and "amplification.f3" in one and "rms_e_d.f1" in one
    assert set(one["robots.f1.d_star"]) == {0.25, 0.3, 0.4}
    # every row is the run of its scenario: the first one, recomputed alone
    row = one.iloc[0]
    alone = (
        base.with_value("robots.f1.d_star", row["robots.f1.d_star"])
        .with_value("robots.f3.pose[0]", row["robots.f3.pose[0]"])
        .with_value("robots.f4.pose[1]", row["robots.f4.pose[1]"])
    )
    alone = alone.with_value("sim.seed", int(row["seed"]))
    metrics, _ = lfsmc.run_metrics(alone)
    assert metrics["rms_e_d"] == row["rms_e_d"] and metrics["min_pair_distance"] == row["min_pair_distance"]


def test_a_formation_run_saves_and_loads_with_every_array(tmp_path):
    """The .npz of a [[robots]] run holds each robots.* array once and loads back equal."""
    run = lfsmc.simulate(formation("diamond", 4, 0.3, jitter=0.03, seed=1).with_value("sim.t_final", 1.0))
    run.save(tmp_path / "run.npz")
    back = lfsmc.SimulationResult.load(tmp_path / "run.npz")
    assert back.arrays.keys() == run.arrays.keys() and any(k.startswith("robots.") for k in run.arrays)
    for key, value in run.arrays.items():
        assert np.array_equal(back.arrays[key], value, equal_nan=True), key
    assert back.robots.names == run.robots.names and np.array_equal(back.robots.depth, run.robots.depth)
    assert all(same_metrics(back.robot_metrics()[n], m) for n, m in run.robot_metrics().items())


# -------------------------------------------------------------------------- the docs


def test_the_example_of_docs_scenario_md_loads_and_runs():
    """docs/scenario.md's [[robots]] example is a valid scenario whose per-robot keys arrive."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text(encoding="utf-8")
    block = text.split("## Formations of N robots")[1].split("```\n")[1]
    s = Scenario.from_toml_string(block)
    assert [(r.name, r.leader) for r in s.robots] == [("lead", None), ("f1", "lead")]
    assert s.get("robots.f1.lambda[0]") == 3.0 and s.get("robots.f1.feedforward") is True
    assert s.get("disturbance.f1.kind") == "sine" and s.get("disturbance.lead.kind") == "none"
    assert s.get("link.f1.latency") == 0.05 and s.get("measurement.f1.latency") == 0.02
    assert s.get("measurement.lead.latency") == 0.0 == s.get("link.lead.loss")
    assert lfsmc.simulate(s.with_value("sim.t_final", 0.5)).completed
