"""Tests of the ``lfsmc`` command line, run as a user runs it: a separate process.

Every bad input must end with a non-zero exit code, exactly one line on stderr that names
the offending key (or file, or argument), no traceback, and no output file.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lfsmc
from lfsmc import RECORD_FIELDS, Scenario
from metrics_compare import same_metrics

CLI = [sys.executable, "-m", "lfsmc.cli"]


def lfsmc_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*CLI, *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        env={**os.environ, "PYTHONWARNINGS": "default"},
    )


def assert_one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> str:
    assert proc.returncode != 0, proc
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr
    assert proc.stderr.endswith("\n") and proc.stderr.count("\n") == 1, repr(proc.stderr)
    line = proc.stderr.strip()
    for needle in needles:
        assert needle in line, (needle, line)
    return line


# ------------------------------------------------------------------------ good inputs


@pytest.mark.parametrize("name, expected", [("paper", Scenario.paper()), ("experiment", Scenario.experiment())])
def test_scenario_prints_toml_that_reads_back(name, expected):
    proc = lfsmc_cli("scenario", name)
    assert proc.returncode == 0 and proc.stderr == ""
    assert Scenario.from_toml_string(proc.stdout) == expected


def test_simulate_writes_the_arrays_of_lfsmc_simulate(tmp_path):
    scenario = Scenario.paper().with_value("sim.t_final", 8.0).with_value("follower.pose", [0.0, -0.5, 1.0])
    file = tmp_path / "short.toml"
    scenario.write_toml(file)
    out = tmp_path / "RUN.npz"
    proc = lfsmc_cli("simulate", file, "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and "wrote" in proc.stdout
    expected = lfsmc.simulate(scenario)
    with np.load(out, allow_pickle=False) as npz:
        for name in RECORD_FIELDS:
            assert np.array_equal(npz[name], expected[name]), name
            assert npz[name].dtype == expected[name].dtype, name
    back = lfsmc.SimulationResult.load(out)
    assert back.scenario == scenario and same_metrics(back.metrics(), expected.metrics())


def test_the_console_script_runs_the_same_main():
    script = shutil.which("lfsmc", path=str(Path(sys.executable).parent))
    if script is None:
        pytest.skip("the lfsmc console script is not installed next to this interpreter")
    proc = subprocess.run([script, "scenario", "paper"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert Scenario.from_toml_string(proc.stdout) == Scenario.paper()


def test_an_early_stop_exits_3_with_one_line_and_keeps_the_samples(tmp_path):
    """The front points meet mid-run (the construction of test_simulate.meeting_start): exit
    code 3, one line on stderr, the samples before the stop saved."""
    paper = Scenario.paper()
    x, y, theta = paper.follower.pose
    l = paper.robot.l
    scenario = Scenario.from_dict(
        {
            "reference": {"omega": 0.0, "radius": 0.5, "center": [x + l * np.cos(theta) - 0.5, y + l * np.sin(theta)]},
            "leader": {"m": [0.0, 0.0]},
            "follower": {"beta": [1e-12, 1e-12], "lambda": [1e-12, 1e-12], "m": [0.0, 0.0]},
            "sim": {"t_final": 30.0},
        }
    )
    file, out = tmp_path / "meet.toml", tmp_path / "meet.npz"
    scenario.write_toml(file)
    proc = lfsmc_cli("simulate", file, "--out", out)
    assert proc.returncode == 3
    assert_one_line_error(proc, "coincide")
    saved = lfsmc.SimulationResult.load(out)
    assert saved.stop is not None and saved.stop[0] == "coincident"
    assert 0 < len(saved.t) < scenario.n_samples()


# ------------------------------------------------------------------------- bad inputs

BAD_FILES = {
    "unknown key": ("[robot]\nl = 0.11\nfoo = 1\n", ["robot", "foo"]),
    "typo section": ("[robto]\nl = 0.11\n", ["robto"]),
    "unknown subsection": ('[disturbance.leeder]\nkind = "none"\n', ["disturbance.leeder"]),
    "wrong type": ('[robot]\nl = "long"\n', ["robot.l"]),
    "bool for a number": ("[robot]\nl = true\n", ["robot.l"]),
    "section not a table": ("robot = 1\n", ["robot"]),
    "wrong vector length": ("[leader]\npose = [0.5, -0.2]\n", ["leader.pose"]),
    "string in a vector": ('[leader]\npose = [0.5, "x", 0.0]\n', ["leader.pose[1]"]),
    "nan": ("[robot]\nl = nan\n", ["robot.l"]),
    "nan in a vector": ("[follower]\nbeta = [2.0, nan]\n", ["follower.beta[1]"]),
    "inf": ("[sim]\nts = inf\n", ["sim.ts"]),
    "-inf": ("[reference]\nomega = -inf\n", ["reference.omega"]),
    "overflow to inf": ("[robot]\nl = 1e400\n", ["robot.l"]),
    "l = 0": ("[robot]\nl = 0.0\n", ["robot.l"]),
    "l < 0": ("[robot]\nl = -0.11\n", ["robot.l"]),
    "ts = 0": ("[sim]\nts = 0.0\n", ["sim.ts"]),
    "ts < 0": ("[sim]\nts = -0.005\n", ["sim.ts"]),
    "t_final = 0": ("[sim]\nt_final = 0.0\n", ["sim.t_final"]),
    "t_final < 0": ("[sim]\nt_final = -60.0\n", ["sim.t_final"]),
    "d_star = 0": ("[formation]\nd_star = 0.0\n", ["formation.d_star"]),
    "d_star < 0": ("[formation]\nd_star = -0.3\n", ["formation.d_star"]),
    "beta < 0": ("[follower]\nbeta = [-2.0, 3.0]\n", ["follower.beta[0]"]),
    "lambda = 0": ("[leader]\nlambda = [4.0, 0.0]\n", ["leader.lambda[1]"]),
    "m < 0": ("[leader]\nm = [-0.01, 0.01]\n", ["leader.m[0]"]),
    "threshold = 0": ("[follower]\nsingular_threshold = 0.0\n", ["follower.singular_threshold"]),
    "substeps = 0": ("[sim]\nsubsteps = 0\n", ["sim.substeps"]),
    "substeps not an integer": ("[sim]\nsubsteps = 1.5\n", ["sim.substeps"]),
    "negative seed": ("[sim]\nseed = -1\n", ["sim.seed"]),
    "record too large": ("[sim]\nts = 0.005\nt_final = 1e5\n", ["sim.t_final"]),
    "run too long": ("[sim]\nts = 1e-300\nt_final = 1.0\n", ["sim.t_final"]),
    "coincident front points": (
        "[leader]\npose = [0.0, 0.0, 0.0]\n[follower]\npose = [0.0, 0.0, 0.0]\n",
        ["leader.pose", "follower.pose", "coincide"],
    ),
    "coincident front points, other headings": (
        "[leader]\npose = [0.11, 0.0, 3.141592653589793]\n[follower]\npose = [-0.11, 0.0, 0.0]\n",
        ["leader.pose", "follower.pose", "coincide"],
    ),
    "invalid TOML": ("[robot\nl = 0.11\n", ["invalid TOML"]),
    "duplicate key": ("[robot]\nl = 0.11\nl = 0.12\n", ["invalid TOML"]),
    "unknown reference kind": ('[reference]\nkind = "square"\n', ["reference.kind"]),
}


@pytest.mark.parametrize("text, needles", list(BAD_FILES.values()), ids=list(BAD_FILES))
def test_a_bad_scenario_file_is_one_line_naming_the_key(tmp_path, text, needles):
    file, out = tmp_path / "bad.toml", tmp_path / "out.npz"
    file.write_text(text, encoding="utf-8")
    proc = lfsmc_cli("simulate", file, "--out", out)
    assert proc.returncode == 2
    assert_one_line_error(proc, *needles)
    assert not out.exists() and not Path(str(out) + ".npz").exists()


def test_a_file_that_is_not_utf8(tmp_path):
    file = tmp_path / "bin.toml"
    file.write_bytes(b"\xff\xfe[robot]\n")
    assert_one_line_error(lfsmc_cli("simulate", file, "--out", tmp_path / "o.npz"), str(file), "invalid TOML")


def test_a_missing_file(tmp_path):
    missing = tmp_path / "nope.toml"
    proc = lfsmc_cli("simulate", missing, "--out", tmp_path / "o.npz")
    assert proc.returncode == 2
    assert_one_line_error(proc, str(missing), "no such file")


def test_an_unwritable_output(tmp_path):
    proc = lfsmc_cli("simulate", "paper", "--out", tmp_path / "no" / "such" / "dir" / "o.npz")
    assert_one_line_error(proc, "o.npz")


@pytest.mark.parametrize(
    "args, needles",
    [
        (["frobnicate"], ["frobnicate"]),
        ([], ["command"]),
        (["simulate"], ["scenario", "--out"]),
        (["simulate", "paper"], ["--out"]),
        (["scenario"], ["name"]),
        (["scenario", "nosuch"], ["nosuch"]),
        (["simulate", "paper", "--out", "x.npz", "--bogus"], ["--bogus"]),
    ],
    ids=[
        "unknown subcommand",
        "no subcommand",
        "simulate without args",
        "simulate without --out",
        "scenario without a name",
        "unknown built-in scenario",
        "unknown option",
    ],
)
def test_usage_errors_are_one_line(tmp_path, args, needles):
    proc = lfsmc_cli(*args, cwd=tmp_path)
    assert proc.returncode == 2
    assert_one_line_error(proc, *needles)
    assert proc.stdout == ""
    assert not (tmp_path / "x.npz").exists()
