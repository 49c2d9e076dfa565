"""The command line of the integrations, run as a user runs it: ``lfsmc irsim`` and
``lfsmc export``, their outputs, and bad input as one line with a non-zero exit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import lfsmc
from test_cli import assert_one_line_error, lfsmc_cli

ROOT = Path(__file__).resolve().parents[1]
WORLD = ROOT / "studies" / "irsim" / "paper_world.yaml"


def test_irsim_writes_a_run_that_plot_and_export_read(tmp_path):
    out = tmp_path / "irsim.npz"
    proc = lfsmc_cli("irsim", WORLD, "paper", "--out", out, "--t-final", "3")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"wrote {out}: 601 samples (IR-SIM 2.") and "'s loop)" in proc.stdout
    assert proc.stderr == ""
    run = lfsmc.SimulationResult.load(out)
    assert run.completed and run.scenario.sim.t_final == 3.0
    figures = lfsmc_cli("plot", out, "--out", tmp_path / "figures")
    assert figures.returncode == 0, figures.stderr
    assert len(list((tmp_path / "figures").glob("*.png"))) == 5
    for extra in ([], ["--ros2"]):
        mcap = tmp_path / f"run{len(extra)}.mcap"
        proc = lfsmc_cli("export", out, "--out", mcap, *extra)
        assert proc.returncode == 0 and mcap.stat().st_size > 0, proc.stderr
        assert "ROS 2 messages" in proc.stdout if extra else "Foxglove JSON schemas" in proc.stdout


def test_irsim_external_runs_lfsmcs_loop(tmp_path):
    out = tmp_path / "external.npz"
    proc = lfsmc_cli("irsim", WORLD, "experiment", "--out", out, "--t-final", "2", "--external")
    assert proc.returncode == 0, proc.stderr
    assert "lfsmc's loop, IR-SIM" in proc.stdout and "no collisions" in proc.stdout
    own = lfsmc.simulate(lfsmc.Scenario.experiment().with_value("sim.t_final", 2.0))
    assert np.array_equal(lfsmc.SimulationResult.load(out).follower, own.follower)


@pytest.mark.parametrize(
    "edit,needles",
    [
        (("step_time: 0.005", "step_time: 0.02"), ["world.step_time: must equal the scenario's sim.ts"]),
        (("collision_mode: unobstructed", "collision_mode: stop"), ['world.collision_mode: must not be "stop"']),
        (("vel_max: [1.4985, 14.985]", "vel_max: [1.0, 1.0]"), ["vel_max[1] = 1.0 rad/s would clip"]),
    ],
)
def test_irsim_refusals_are_one_line_exit_2(tmp_path, edit, needles):
    world = tmp_path / "world.yaml"
    world.write_text(WORLD.read_text().replace(*edit))
    proc = lfsmc_cli("irsim", world, "paper", "--out", tmp_path / "x.npz")
    assert proc.returncode == 2
    assert_one_line_error(proc, *needles)
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize(
    "args,needles",
    [
        (["irsim", "no-such.yaml", "paper", "--out", "x.npz"], ["no-such.yaml: no such world file"]),
        (["irsim", str(WORLD), "experiment", "--out", "x.npz"], ['plant.kind: must be "kinematic"']),
        (["irsim", str(WORLD), "paper", "--out", "x.npz", "--t-final", "-1"], ["sim.t_final: must be > 0"]),
        (["irsim", str(WORLD), "paper", "--out", "x.npz", "--t-final", "soon"], ["--t-final", "invalid float"]),
        (["export", "no-such.npz", "--out", "x.mcap"], ["no-such.npz"]),
    ],
)
def test_bad_integration_arguments_are_one_line(tmp_path, args, needles):
    proc = lfsmc_cli(*args, cwd=tmp_path)
    assert proc.returncode == 2
    assert_one_line_error(proc, *needles)


def test_export_refuses_a_bad_epoch_and_writes_nothing(tmp_path):
    run = tmp_path / "run.npz"
    lfsmc.simulate(lfsmc.Scenario.paper().with_value("sim.t_final", 0.1)).save(run)
    proc = lfsmc_cli("export", run, "--out", tmp_path / "x.mcap", "--epoch-ns", "-5")
    assert proc.returncode == 2
    assert_one_line_error(proc, "--epoch-ns: must be an integer >= 0")
    assert list(tmp_path.glob("x.mcap*")) == []
