"""Every input checked before work starts, with the same bounds everywhere (issue 25, points 3
and 6): output paths before a run; tune and compare budgets bounded like sweep runs;
held-out sets and GIFs by the memory they would take; IR-SIM's object counts; --epoch-ns to
what the format holds; frame counts; jitter and spacing to what the geometry holds; a
component index of any length; a host label of any length; JSON of any depth; numbers at
the ends of the float range. Each refusal is one line and exit 2 (stderr holds nothing
else: library warnings are silenced), or the input works.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import lfsmc
from in_process import cli
from lfsmc import Scenario, ScenarioError, SimulationResult
from lfsmc.cli import main
from lfsmc.sweep.spec import MAX_RUNS
from lfsmc.tune import evaluate as evaluate_module
from lfsmc.tune.spec import MAX_GENERATION_RUNS

pytest.importorskip("cma")


TUNE = """
[sweep]
base = "base.toml"
seed = 1
samples = 2
[random]
"follower.pose[0]" = { uniform = [0.0, 0.2] }
[tune]
generations = GENERATIONS
population = POPULATION
heldout_samples = HELDOUT
[tune.gains]
GAINS
[cost]
weights = { rms_e_d = 1.0 }
"""

GAIN = '"follower.lambda[{i}]" = {{ bounds = [0.5, 8.0] }}'


def tune_text(generations: int = 2, population: int = 4, heldout: int = 2, gains: int = 2) -> str:
    return (
        TUNE.replace("GENERATIONS", str(generations))
        .replace("POPULATION", str(population))
        .replace("HELDOUT", str(heldout))
        .replace("GAINS", "\n".join(GAIN.format(i=i) for i in range(gains)))
    )


COMPARE = """
[sweep]
base = "base.toml"
seed = 1
samples = 2
[random]
"follower.pose[0]" = { uniform = [0.0, 0.2] }
[compare]
generations = 2
population = 4
heldout_samples = HELDOUT
[cost]
weights = { rms_e_d = 1.0 }
[controllers.one-gain]
"follower.controller" = "proportional"
[controllers.one-gain.tune]
"follower.k[0]" = { bounds = [0.2, 20.0] }
[conditions.nominal]
"""


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    s = Scenario.paper().with_value("sim.t_final", 1.0)
    s.write_toml(tmp_path / "base.toml")
    (tmp_path / "tune.toml").write_text(tune_text())
    (tmp_path / "compare.toml").write_text(COMPARE.replace("HELDOUT", "2"))
    lfsmc.simulate(s).save(tmp_path / "run.npz")
    return tmp_path


@pytest.fixture
def no_engine(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any run started fails the test: a refusal must come before the work."""
    monkeypatch.setattr(evaluate_module, "call_engine", lambda *a: pytest.fail("the engine was called"))
    monkeypatch.setattr(lfsmc._lfsmc, "run_batch", lambda *a, **k: pytest.fail("the engine was called"))
    monkeypatch.setattr(lfsmc._lfsmc, "simulate", lambda *a: pytest.fail("a run started"))


# ---------------------------------------------------------------- output paths


@pytest.mark.parametrize(
    "args, needle",
    [
        (["tune", "tune.toml", "--out", "adir"], "--out: adir: is a folder"),  # reproduction
        (["tune", "tune.toml", "--out", "t.toml", "--report", "afile"], "--report: afile: is a file, not a folder"),
        (["tune", "tune.toml", "--out", "nowhere/t.toml"], "--out: nowhere/t.toml: no such folder"),
        (["compare", "compare.toml", "--out", "afile"], "--out: afile: is a file, not a folder"),  # reproduction
        (["compare", "compare.toml", "--out", "nowhere/out"], "--out: nowhere/out: no such folder"),
        (["simulate", "base.toml", "--out", "nowhere/x.npz"], "--out: nowhere/x.npz: no such folder"),
        (["export", "run.npz", "--out", "adir"], "--out: adir: is a folder"),
    ],
)
def test_output_paths_are_checked_before_the_run(
    folder: Path, capsys: pytest.CaptureFixture, no_engine: None, args: list[str], needle: str
) -> None:
    (folder / "adir").mkdir()
    (folder / "afile").write_text("mine\n")
    code, err = cli(capsys, *args)
    assert code == 2 and needle in err, err
    assert (folder / "afile").read_text() == "mine\n" and list((folder / "adir").iterdir()) == []


def test_irsim_checks_its_output_before_the_run(
    folder: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Reproduction: `irsim --out` a folder failed only after the whole run."""
    from lfsmc.adapters import irsim

    monkeypatch.setattr(irsim, "make", lambda *a, **k: pytest.fail("IR-SIM was started"))
    (folder / "adir").mkdir()
    code, err = cli(capsys, "irsim", "world.yaml", "base.toml", "--out", "adir")
    assert code == 2 and "--out: adir: is a folder" in err, err


# -------------------------------------------------------------------- budgets


def test_a_held_out_set_beyond_memory_is_refused_before_anything(
    folder: Path, capsys: pytest.CaptureFixture, no_engine: None
) -> None:
    """Reproduction: heldout_samples = 1000000000 passed the sweep's run limit and ended in
    a MemoryError (here: the kernel's OOM killer)."""
    (folder / "tune.toml").write_text(tune_text(heldout=1_000_000_000))
    code, err = cli(capsys, "tune", "tune.toml", "--out", "t.toml")
    assert code == 2 and "tune.heldout_samples: a held-out set of 1000000000 runs, more than" in err, err
    (folder / "compare.toml").write_text(COMPARE.replace("HELDOUT", "1000000000"))
    code, err = cli(capsys, "compare", "compare.toml", "--out", "out")
    assert code == 2 and "compare.heldout_samples" in err, err
    assert sorted(p.name for p in folder.iterdir()) == ["base.toml", "compare.toml", "run.npz", "tune.toml"]


@pytest.mark.parametrize(
    "generations, population, ok",
    [
        (MAX_RUNS // (2 * 4), 4, True),  # exactly the sweep's bound: accepted (not run here)
        (MAX_RUNS // (2 * 4) + 1, 4, False),
        (10**12, 2, False),
    ],
)
def test_tune_budgets_are_bounded_like_sweep_runs(folder: Path, generations: int, population: int, ok: bool) -> None:
    from lfsmc.tune import TuneSpec

    text = tune_text(generations, population)
    if ok:
        assert TuneSpec.from_toml_string(text).budget.generations == generations
    else:
        with pytest.raises(
            ScenarioError,
            match=rf"tune: {generations} generations x \d+ runs = \d+ runs, more than "
            rf"{MAX_RUNS}",
        ):
            TuneSpec.from_toml_string(text)


def test_a_generation_beyond_one_engine_call_is_refused(folder: Path) -> None:
    from lfsmc.tune import TuneSpec

    text = tune_text(population=MAX_GENERATION_RUNS // 2 + 1)
    with pytest.raises(ScenarioError, match="runs a generation, more than"):
        TuneSpec.from_toml_string(text)


def test_compare_budgets_are_bounded_like_sweep_runs(folder: Path) -> None:
    from lfsmc.compare import CompareSpec

    conditions = "\n".join(f"[conditions.c{i}]" for i in range(60))
    text = COMPARE.replace("HELDOUT", str(MAX_GENERATION_RUNS // 2)).replace("[conditions.nominal]", conditions)
    with pytest.raises(ScenarioError, match=rf"compare: \d+ tuning runs \+ \d+ held-out runs .* more than {MAX_RUNS}"):
        CompareSpec.from_toml_string(text)


@pytest.mark.parametrize("command", ["tune", "compare"])
def test_a_single_gain_tunes(folder: Path, capsys: pytest.CaptureFixture, command: str) -> None:
    """Reproduction: a single gain died after the first generation (cma's "not yet
    initialized (dimension needed)"), every generation's work lost. The case: 8 generations
    of 4 candidates, where CMA-ES's step outgrows its cap."""
    (folder / "tune.toml").write_text(tune_text(generations=8, population=4, gains=1))
    (folder / "compare.toml").write_text(COMPARE.replace("HELDOUT", "2").replace("generations = 2", "generations = 8"))
    args = ["tune", "tune.toml", "--out", "t.toml"] if command == "tune" else ["compare", "compare.toml", "--out", "o"]
    code, err = cli(capsys, *args)
    assert code == 0, err
    first = (folder / "t.toml").read_bytes() if command == "tune" else (folder / "o" / "comparison.csv").read_bytes()
    code, err = cli(capsys, *args)  # and determinism holds in one dimension too
    assert code == 0, err
    again = (folder / "t.toml").read_bytes() if command == "tune" else (folder / "o" / "comparison.csv").read_bytes()
    assert again == first
    if command == "tune":
        tuned = Scenario.from_toml(folder / "t.toml").follower.lambda_[0]
        assert 0.5 <= tuned <= 8.0


# ----------------------------------------------------------------------- IR-SIM


WORLD = """
world: {height: 2.4, width: 2.4, offset: [-1.2, -1.2], step_time: 0.005, sample_time: 0.05,
        collision_mode: unobstructed}
robot:
  - name: leader
    kinematics: {name: diff}
    shape: {name: circle, radius: 0.1}
    state: [0.5, -0.2, 1.57]
  - name: follower
    kinematics: {name: diff}
    shape: {name: circle, radius: 0.1}
    state: [0.1, -0.4, 1.57]
    EXTRA
"""


@pytest.mark.parametrize(
    "extra, needle",
    [
        ("number: 20000000", "robot: 20000001 robots, more than 1024"),  # reproduction: it hung
        ("number: 1024", "robot: 1025 robots, more than 1024"),
        ("number: -1", "robot[1].number: must be an integer >= 0 (got -1)"),
        ('number: "many"', 'robot[1].number: must be an integer >= 0 (got "many")'),
        ("number: 2.5", "robot[1].number: must be an integer >= 0 (got 2.5)"),
    ],
)
def test_irsim_world_counts_are_bounded_before_irsim_reads_them(
    folder: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch, extra: str, needle: str
) -> None:
    pytest.importorskip("irsim")
    import irsim

    monkeypatch.setattr(irsim, "make", lambda *a, **k: pytest.fail("IR-SIM was asked to build it"))
    (folder / "world.yaml").write_text(WORLD.replace("EXTRA", extra))
    code, err = cli(capsys, "irsim", "world.yaml", "base.toml", "--out", "x.npz")
    assert code == 2 and needle in err, err


def test_irsim_obstacles_are_bounded_too(folder: Path, capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("irsim")
    world = WORLD.replace("EXTRA", "") + "obstacle:\n  - number: 20000\n    shape: {name: circle, radius: 0.01}\n"
    (folder / "world.yaml").write_text(world)
    code, err = cli(capsys, "irsim", "world.yaml", "base.toml", "--out", "x.npz")
    assert code == 2 and "20002 robots and obstacles, more than 10000" in err, err


# ---------------------------------------------------------------- export's epoch


def test_an_epoch_beyond_ros2s_time_is_one_line(folder: Path, capsys: pytest.CaptureFixture) -> None:
    """Reproduction: --epoch-ns 2147483648000000000 was accepted (< 2^62), then the struct of
    builtin_interfaces/Time overflowed: exit 70."""
    pytest.importorskip("mcap_ros2")
    code, err = cli(capsys, "export", "run.npz", "--out", "x.mcap", "--ros2", "--epoch-ns", "2147483648000000000")
    assert code == 2 and "--epoch-ns: must be an integer >= 0 [ns] at most" in err and "int32 seconds" in err, err
    assert not (folder / "x.mcap").exists()


@pytest.mark.parametrize("ros2", [True, False])
def test_the_largest_epoch_a_format_holds_works_and_one_more_does_not(folder: Path, ros2: bool) -> None:
    pytest.importorskip("mcap_ros2")
    from mcap.reader import make_reader

    from lfsmc.export import MAX_STAMP_NS, export_mcap

    run = SimulationResult.load(folder / "run.npz")
    last = round(float(run.t[-1]) * 1e9)
    most = MAX_STAMP_NS["ros2" if ros2 else "foxglove"] - last
    export_mcap(run, folder / "x.mcap", ros2=ros2, epoch_ns=most)
    with open(folder / "x.mcap", "rb") as fh:
        stamps = [m.log_time for _, _, m in make_reader(fh).iter_messages()]
    assert max(stamps) == most + last
    with pytest.raises(ScenarioError, match=r"^epoch_ns: must be an integer >= 0 \[ns\] at most"):
        export_mcap(run, folder / "y.mcap", ros2=ros2, epoch_ns=most + 1)
    assert not (folder / "y.mcap").exists()


# -------------------------------------------------------------------- animation


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--speed", "1e-320"], "--fps, --speed: the animation would have inf frames"),  # reproduction: exit 70
        (["--speed", "5e-324"], "--fps, --speed: the animation would have inf frames"),
        (["--speed", "1e-300"], "frames (round(fps * 1 s / speed) + 1), more than 20000"),
        (["--fps", "0.001"], "--fps: must be a number >= 0.01 and <= 100 [frames/s] (got 0.001)"),  # reproduction
        (["--fps", "1e-300"], "--fps: must be a number >= 0.01"),
        (["--fps", "100", "--speed", "0.001"], "the animation would have 100001 frames"),
    ],
)
def test_animation_options_are_bounded_before_drawing(
    folder: Path, capsys: pytest.CaptureFixture, args: list[str], needle: str
) -> None:
    code, err = cli(capsys, "animate", "run.npz", "--out", "a.gif", *args)
    assert code == 2 and needle in err, err
    assert not (folder / "a.gif").exists()


def test_the_lowest_frame_rate_animates(folder: Path, capsys: pytest.CaptureFixture) -> None:
    code, err = cli(capsys, "animate", "run.npz", "--out", "a.gif", "--fps", "0.01", "--dpi", "20")
    assert code == 0, err
    from PIL import Image

    with Image.open(folder / "a.gif") as im:
        assert im.n_frames == 1


# --------------------------------------------------------------------- formation


@pytest.mark.parametrize(
    "args, ok",
    [
        (["--jitter", "1e308"], False),  # reproduction: an OverflowError, exit 70
        (["--jitter", "1e151"], False),
        (["--spacing", "1e300"], False),
        (["--spacing", "1e148", "--n", "1024"], False),
        (["--jitter", "1e140"], True),
    ],
)
def test_jitter_and_spacing_within_what_the_geometry_holds(
    capsys: pytest.CaptureFixture, args: list[str], ok: bool
) -> None:
    base = ["formation", "column", "--n", "3", "--spacing", "0.5"]
    code = main(base + args)
    out, err = capsys.readouterr()
    assert "Traceback" not in err and err.count("\n") <= 1, err
    if ok:
        assert code == 0 and Scenario.from_toml_string(out).robots
    else:
        assert code == 2 and "--spacing, --jitter: the formation would reach" in err and "1e+150 m" in err, err


# ------------------------------------------------------------------ long indices


DIGITS = "1" * 5000


@pytest.mark.parametrize("index", [DIGITS, "-" + DIGITS, "9" * 10])
def test_an_index_of_any_length_through_a_robot_key_is_one_line(index: str) -> None:
    """Reproduction: a 5,000-digit index through robots.f1.pose[...] ended in Python's
    "Exceeds the limit (4300 digits)" ValueError, exit 70 (the sweep's own digit bound did not
    cover this path). The core's refusal names the key as given (the whole index): one line."""
    s = lfsmc.formation.formation("column", 3, 0.5)
    key = f"robots.f1.pose[{index}]"
    for call in (lambda: s.get(key), lambda: s.with_value(key, 0.1)):
        with pytest.raises(ScenarioError) as info:
            call()
        message = str(info.value)
        assert "component index out of range (length 3)" in message and "\n" not in message, message


def test_a_long_robot_index_in_a_sweep_and_a_tune_file_is_one_line(folder: Path, capsys: pytest.CaptureFixture) -> None:
    lfsmc.formation.formation("column", 3, 0.5).with_value("sim.t_final", 0.5).write_toml(folder / "col.toml")
    (folder / "deep.toml").write_text(f'[sweep]\nbase = "col.toml"\n[grid]\n"robots.f1.pose[{DIGITS}]" = [0.1]\n')
    code, err = cli(capsys, "sweep", "deep.toml", "--out", "d.parquet")
    assert code == 2 and "component index out of range" in err and err.count("\n") == 1, err
    text = (
        tune_text()
        .replace('"follower.lambda[0]"', f'"robots.f1.pose[{DIGITS}]"')
        .replace('base = "base.toml"', 'base = "col.toml"')
    )
    (folder / "t.toml").write_text(text)
    code, err = cli(capsys, "tune", "t.toml", "--out", "x.toml")
    assert code == 2 and "component index out of range" in err and err.count("\n") == 1, err


# ------------------------------------------------------------ scheduler labels


@pytest.mark.parametrize(
    "host, needle",
    [
        ("a" * 300, "a host name has at most 253 characters, each of its labels"),  # reproduction: idna's UnicodeError
        ("a" * 64, "each of its labels (between the dots) at most 63"),
        (".".join(["a" * 60] * 5), "at most 253 characters"),
    ],
)
def test_a_scheduler_host_too_long_for_dns_is_one_line(
    folder: Path, capsys: pytest.CaptureFixture, host: str, needle: str
) -> None:
    (folder / "s.toml").write_text('[sweep]\nbase = "base.toml"\n')
    code, err = cli(capsys, "sweep", "s.toml", "--out", "x.parquet", "--scheduler", f"tcp://{host}:8786")
    assert code == 2 and needle in err, err


# ---------------------------------------------------------------- deep JSON


def forged_run(folder: Path, **texts: str) -> Path:
    entries = dict(np.load(folder / "run.npz"))
    entries |= {k: np.array(v) for k, v in texts.items()}
    path = folder / "forged.npz"
    np.savez(path, **entries)
    return path


@pytest.mark.parametrize("entry", ["robot_metrics_json", "metrics_json", "stop_json"])
@pytest.mark.parametrize("depth", [100_000, 65])
def test_json_nested_deep_is_one_line(folder: Path, capsys: pytest.CaptureFixture, entry: str, depth: int) -> None:
    """Reproduction: a robot_metrics_json nested 100,000 deep ended in a RecursionError,
    exit 70."""
    path = forged_run(folder, **{entry: "[" * depth + "]" * depth})
    for args in (["plot", path, "--out", "figs"], ["export", path, "--out", "x.mcap"]):
        code, err = cli(capsys, *args)
        assert code == 2 and f"{entry}: " in err and f"nested {depth} deep, more than 64" in err, err


@pytest.mark.parametrize(
    "metrics, needle",
    [
        ([{"rms_e_leader": "xyz"}, {}], "robot_metrics_json: rms_e_leader must be a number (got 'xyz')"),
        ([{"nosuch": 1.0}, {}], "robot_metrics_json: 'nosuch': not a metric"),
        ([1, 2], "robot_metrics_json: must be a JSON list of one object of metrics a robot"),
        ({"a": 1}, "robot_metrics_json: must be a JSON list"),
    ],
)
def test_robot_metrics_are_checked_like_the_runs(folder: Path, metrics: Any, needle: str) -> None:
    path = forged_run(folder, robot_metrics_json=json.dumps(metrics))
    with pytest.raises(ScenarioError, match="^" + str(path)) as info:
        SimulationResult.load(path)
    assert needle in str(info.value)


# ------------------------------------------------------- the float range's ends


@pytest.mark.parametrize("suffix", [".png", ".eps"])
def test_plot_sweep_on_a_metric_spanning_the_float_range(
    folder: Path, capsys: pytest.CaptureFixture, suffix: str
) -> None:
    """Reproduction: a metric alternating 1e-300 and 1e300 printed numpy's and matplotlib's
    overflow warnings beside the result (and PostScript its note on transparency)."""
    (folder / "s.toml").write_text(
        '[sweep]\nbase = "base.toml"\nseed = 1\nsamples = 8\n[random]\n"follower.pose[0]" = { uniform = [0.0, 0.2] }\n'
    )
    table = lfsmc.sweep(folder / "s.toml")
    table["rms_e_d"] = np.where(np.arange(len(table)) % 2, 1e300, 1e-300)
    table.reset_index().to_csv(folder / "alt.csv", index=False)
    code, err = cli(
        capsys, "plot-sweep", "alt.csv", "--x", "follower.pose[0]", "--metric", "rms_e_d", "--out", f"a{suffix}"
    )
    assert code == 0 and err == "", err
    assert (folder / f"a{suffix}").stat().st_size > 0


def test_library_warnings_never_reach_the_command_line(
    folder: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    import logging
    import warnings

    from lfsmc import cli as cli_module

    def noisy(args: Any) -> int:
        warnings.warn("a library's warning", RuntimeWarning, stacklevel=2)
        logging.getLogger("matplotlib").warning("a library's log record")
        np.float64(1e300) * np.float64(1e300)
        return 0

    monkeypatch.setattr(cli_module, "_cmd_scenario", noisy)
    parser = cli_module.build_parser
    monkeypatch.setattr(cli_module, "build_parser", lambda: _with_handler(parser(), noisy))
    code, err = cli(capsys, "scenario", "paper")
    assert code == 0 and err == ""


def _with_handler(parser: Any, handler: Any) -> Any:
    for action in parser._subparsers._group_actions:
        action.choices["scenario"].set_defaults(handler=handler)
    return parser
