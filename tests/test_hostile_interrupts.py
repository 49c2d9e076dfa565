"""Every long command interruptible without loss (issue 25, point 2).

- ``lfsmc tune`` and ``lfsmc compare`` write their outputs aside and move them into place
  together only when complete: interrupted at any moment, the previous result is as it was
  (every file of it), and ``--resume`` continues from the last finished generation or
  held-out evaluation and writes the uninterrupted run's bytes;
- SIGTERM is an orderly stop like SIGINT: exit 143 with one line, no temporary file, what
  finished kept;
- from the moment lfsmc's first line runs, SIGINT and SIGTERM give their exit code and one
  line, never a traceback (before it the interpreter's own start-up is Python's:
  tests/signals.py);
- a second Ctrl-C during the cleanup of the first (two SIGINTs 0.5 ms apart) changes nothing;
- a sweep interrupted after its output is in place says so (it is complete), not "resume".
"""

from __future__ import annotations

import importlib
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lfsmc
from lfsmc import Scenario
from lfsmc.cli import main
from signals import wait_for_guard

CLI = [sys.executable, "-m", "lfsmc.cli"]
SLOW = settings(
    max_examples=2, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
ONE = settings(SLOW, max_examples=1)
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}
SAID = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args: list[Any], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [*CLI, *map(str, args)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )


def finish(proc: subprocess.Popen) -> tuple[int, str]:
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err


def clean(err: str) -> None:
    for bad in ("Traceback", "panicked", "Exception ignored", "Warning"):
        assert bad not in err, err
    assert err.count("\n") <= 1 and (not err or err.endswith("\n")), repr(err)


def leftovers(folder: Path) -> list[str]:
    """Temporary files and hidden work folders lfsmc left (a checkpoint is not one)."""
    return sorted(
        p.name
        for p in folder.rglob("*")
        if p.name.endswith(".tmp")
        or p.name.startswith(".")
        and ("-new-" in p.name or ".new-" in p.name or "trash" in p.name or ".tmp" in p.name)
    )


class Files(dict[str, bytes]):
    """A folder's files (name -> bytes), shown by their names only: Hypothesis writes the
    arguments of a failing example, and the bytes of a report run to hundreds of kB."""

    def __repr__(self) -> str:
        return f"Files({sorted(self)})"


def files(folder: Path, *names: str) -> Files:
    out = Files()
    for name in names:
        path = folder / name
        if path.is_dir():
            out |= {str(p.relative_to(folder)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}
        elif path.exists():
            out[name] = path.read_bytes()
    return out


# ------------------------------------------------------------------------ tune


def tune_folder(root: Path, name: str) -> Path:
    """tests/test_tune.py's tuning file (long.toml, 8 generations) and a shorter one."""
    from test_tune import TUNE, write

    folder = root / name
    folder.mkdir()
    write(folder, TUNE.replace("generations = 4", "generations = 8"), "long.toml")
    write(folder, TUNE.replace("generations = 4", "generations = 2"), "short-tune.toml")
    return folder


def signal_at(children: list[tuple[subprocess.Popen, float]], signum: int) -> None:
    """Sends each child ``signum`` at its moment (time.monotonic())."""
    for proc, when in sorted(children, key=lambda c: c[1]):
        time.sleep(max(0.0, when - time.monotonic()))
        proc.send_signal(signum)


def whole_then_resumed(
    folder: Path,
    outputs: tuple[str, ...],
    before: dict[str, bytes],
    reference: dict[str, bytes],
    ended: tuple[int, str],
    signum: int,
    command: list[str],
) -> None:
    """What a signal may leave of a command's outputs (``outputs[0]`` names its checkpoint):
    all new, as the uninterrupted run's ``reference``, or every file as it was ``before``,
    never a mix; from the latter ``command --resume`` finishes to the reference, leaving no
    checkpoint and no temporary file."""
    code, err = ended
    checkpoint = folder / f"{outputs[0]}.checkpoint"
    if code == 0 or "was written: it is complete" in err:  # it finished first, or the signal came in the renames
        assert files(folder, *outputs) == reference
        assert code in (0, CODES[signum]) and not checkpoint.exists()
        return
    assert code == CODES[signum] and err.startswith(f"lfsmc: {SAID[signum]}"), (code, err)
    now = files(folder, *outputs)
    if now == reference and not checkpoint.exists():
        return  # the signal came once the outputs were in place (the summary line, the exit): all new
    assert now == before  # every file as it was, never a mix
    resumed = subprocess.run([*CLI, *command, "--resume"], cwd=folder, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert files(folder, *outputs) == reference
    assert not checkpoint.exists() and leftovers(folder) == []


@pytest.fixture(scope="module")
def tune_reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    pytest.importorskip("cma")
    folder = tune_folder(tmp_path_factory.mktemp("tune"), "ref")
    assert main(["tune", str(folder / "long.toml"), "--out", str(folder / "keep.toml")]) == 0
    return files(folder, "keep.toml", "keep-report")


@SLOW
@given(moments=st.lists(st.floats(0.0, 4.0), min_size=2, max_size=2), signum=st.sampled_from(list(CODES)))
def test_an_interrupted_tune_leaves_the_previous_result_and_resumes(
    tmp_path: Path, tune_reference: dict[str, bytes], moments: list[float], signum: int
) -> None:
    """Reproduction: a finished tune in keep.toml, rerun longer and interrupted, left keep.toml
    with the start gains (cost nan) and a report mixing old and new files."""
    children = []
    for i, at in enumerate(moments):
        folder = tune_folder(tmp_path, f"t{time.monotonic_ns()}-{i}")
        assert main(["tune", str(folder / "short-tune.toml"), "--out", str(folder / "keep.toml")]) == 0
        before = files(folder, "keep.toml", "keep-report")
        proc = start(["tune", "long.toml", "--out", "keep.toml"], folder)
        children.append((proc, folder, before, wait_for_guard(proc) + at))
    signal_at([(c[0], c[3]) for c in children], signum)
    for proc, folder, before, _ in children:
        code, err = finish(proc)
        clean(err)
        assert leftovers(folder) == []
        whole_then_resumed(
            folder, ("keep.toml", "keep-report"), before, tune_reference, (code, err), signum,
            ["tune", "long.toml", "--out", "keep.toml"],
        )  # fmt: skip


def test_ctrl_c_while_the_outputs_move_into_place_moves_them_all(
    tmp_path: Path, tune_reference: dict[str, bytes], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """Ctrl-C during the renames of the tuned file and its report waits for the last one: the
    result is all new (then exit 130), never half new."""
    folder = tune_folder(tmp_path, "moves")
    real = os.replace
    calls = []

    def replace_and_interrupt(a: Any, b: Any) -> None:
        if Path(b) == folder / "keep.toml":  # the first of the moves: the tuned file, then its report
            signal.raise_signal(signal.SIGINT)
        real(a, b)
        calls.append(Path(b))

    monkeypatch.setattr(os, "replace", replace_and_interrupt)
    code = main(["tune", str(folder / "long.toml"), "--out", str(folder / "keep.toml")])
    assert code == 130 and capsys.readouterr().err.count("\n") == 1
    assert files(folder, "keep.toml", "keep-report") == tune_reference
    assert {p.name for p in calls[calls.index(folder / "keep.toml") :]} >= {
        "keep.toml",
        "history.csv",
        "cost.png",
        "report.csv",
        "report.md",
    }


# --------------------------------------------------------------------- compare


COMPARE = """
[sweep]
base = "short.toml"
seed = 1
samples = 6
[random]
"follower.pose[0]" = { uniform = [0.0, 0.2] }
[compare]
generations = 4
population = 6
heldout_seed = 2
heldout_samples = 6
[cost]
weights = { rms_e_d = 1.0 }
[controllers.paper]
"follower.controller" = "paper"
[controllers.paper.tune]
"follower.lambda[0]" = { bounds = [0.2, 20.0] }
"follower.lambda[1]" = { bounds = [0.2, 20.0] }
[controllers.proportional]
"follower.controller" = "proportional"
[controllers.proportional.tune]
"follower.k[0]" = { bounds = [0.2, 20.0] }
[conditions.nominal]
[conditions.noisy]
"measurement.position_noise" = 0.002
"""


def compare_folder(root: Path, name: str) -> Path:
    folder = root / name
    folder.mkdir()
    Scenario.paper().with_value("sim.t_final", 4.0).write_toml(folder / "short.toml")
    (folder / "c.toml").write_text(COMPARE)
    (folder / "old.toml").write_text(COMPARE.replace("generations = 4", "generations = 1"))
    return folder


@pytest.fixture(scope="module")
def compare_reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    pytest.importorskip("cma")
    folder = compare_folder(tmp_path_factory.mktemp("compare"), "ref")
    assert main(["compare", str(folder / "c.toml"), "--out", str(folder / "out")]) == 0
    return files(folder, "out")


@ONE
@given(moments=st.lists(st.floats(0.0, 5.0), min_size=3, max_size=3))
def test_an_interrupted_comparison_leaves_the_previous_folder_and_resumes(
    tmp_path: Path, compare_reference: dict[str, bytes], moments: list[float]
) -> None:
    """Reproduction: an interrupted compare left new tables beside old figures and old tuned
    files, with nothing saying so."""
    children = []
    for i, at in enumerate(moments):
        folder = compare_folder(tmp_path, f"c{time.monotonic_ns()}-{i}")
        assert main(["compare", str(folder / "old.toml"), "--out", str(folder / "out")]) == 0
        before = files(folder, "out")
        proc = start(["compare", "c.toml", "--out", "out"], folder)
        children.append((proc, folder, before, wait_for_guard(proc) + at))
    signal_at([(c[0], c[3]) for c in children], signal.SIGINT)
    for proc, folder, before, _ in children:
        code, err = finish(proc)
        clean(err)
        assert leftovers(folder) == []
        whole_then_resumed(
            folder, ("out",), before, compare_reference, (code, err), signal.SIGINT,
            ["compare", "c.toml", "--out", "out"],
        )  # fmt: skip


def test_compare_resume_takes_the_finished_work_from_the_checkpoint(
    tmp_path: Path, compare_reference: dict[str, bytes], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Interrupted in the held-out evaluations: the resume runs no tuning again and only the
    cells that were not finished."""
    from lfsmc.tune import evaluate as evaluate_module

    folder = compare_folder(tmp_path, "cells")
    real = evaluate_module.call_engine
    calls = 0
    tunings = 2 * 4  # two tuned controllers x 4 generations: an engine call each

    def interrupted(*args: Any) -> Any:
        nonlocal calls
        calls += 1
        if calls == tunings + 3:  # the third held-out cell
            raise KeyboardInterrupt
        return real(*args)

    with monkeypatch.context() as m:
        m.setattr(evaluate_module, "call_engine", interrupted)
        assert main(["compare", str(folder / "c.toml"), "--out", str(folder / "out")]) == 130
    assert not (folder / "out").exists()
    calls = 0
    with monkeypatch.context() as m:
        m.setattr(evaluate_module, "call_engine", interrupted)
        assert main(["compare", str(folder / "c.toml"), "--out", str(folder / "out"), "--resume"]) == 0
    assert calls == 3 * 2 - 2  # 3 controllers x 2 conditions, two of them already done
    assert files(folder, "out") == compare_reference


def test_a_changed_file_cannot_resume_its_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    from lfsmc.tune import evaluate as evaluate_module

    folder = compare_folder(tmp_path, "changed")

    def interrupt(*args: Any) -> Any:
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(evaluate_module, "call_engine", interrupt)
        assert main(["compare", str(folder / "c.toml"), "--out", str(folder / "out")]) == 130
    (folder / "c.toml").write_text(COMPARE.replace("samples = 6\n[random]", "samples = 7\n[random]"))
    capsys.readouterr()
    assert main(["compare", str(folder / "c.toml"), "--out", str(folder / "out"), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "was made by a different compare file" in err and "rm -r" in err, err


# ----------------------------------------------------------------- SIGTERM


@SLOW
@given(moments=st.lists(st.floats(0.0, 2.0), min_size=3, max_size=3))
def test_sigterm_during_a_run_or_its_save_leaves_no_temporary(tmp_path: Path, moments: list[float]) -> None:
    """Reproduction: SIGTERM during a save left a .tmp (the docs said only SIGKILL does)."""
    old = lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 1.0))
    children = []
    for i, at in enumerate(moments):
        folder = tmp_path / f"s{time.monotonic_ns()}-{i}"
        folder.mkdir()
        old.save(folder / "run.npz")
        Scenario.paper().with_value("sim.t_final", 8000.0).write_toml(folder / "long.toml")
        proc = start(["simulate", "long.toml", "--out", "run.npz"], folder)
        children.append((proc, folder, wait_for_guard(proc) + at))
    signal_at([(c[0], c[2]) for c in children], signal.SIGTERM)
    for proc, folder, _ in children:
        code, err = finish(proc)
        clean(err)
        assert leftovers(folder) == []
        back = lfsmc.SimulationResult.load(folder / "run.npz")
        if code == 0:
            assert len(back.t) == 1_600_001
        else:
            assert (code, err) == (143, "lfsmc: terminated\n")
            assert len(back.t) == len(old.t)  # the previous file, whole


SWEEP = """
[sweep]
base = "base.toml"
seed = 4
samples = 3000
[random]
"follower.pose[0]" = { uniform = [-0.4, 0.4] }
"""


def sweep_folder(root: Path, name: str) -> Path:
    folder = root / name
    folder.mkdir()
    (folder / "s.toml").write_text(SWEEP)
    Scenario.paper().with_value("sim.t_final", 1.0).write_toml(folder / "base.toml")
    return folder


@pytest.fixture(scope="module")
def sweep_reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    out = {}
    for suffix in (".parquet", ".csv"):
        folder = sweep_folder(tmp_path_factory.mktemp("sweep"), "ref")
        assert main(["sweep", str(folder / "s.toml"), "--out", str(folder / f"r{suffix}")]) == 0
        out[suffix] = (folder / f"r{suffix}").read_bytes()
    return out


@ONE
@given(moments=st.lists(st.floats(0.0, 1.5), min_size=3, max_size=3))
def test_sigterm_on_a_sweep_keeps_what_finished_and_resumes(
    tmp_path: Path, sweep_reference: dict[str, bytes], moments: list[float]
) -> None:
    children = []
    for i, at in enumerate(moments):
        folder = sweep_folder(tmp_path, f"w{time.monotonic_ns()}-{i}")
        proc = start(["sweep", "s.toml", "--out", "r.parquet", "--workers", "1"], folder)
        children.append((proc, folder, wait_for_guard(proc) + at))
    signal_at([(c[0], c[2]) for c in children], signal.SIGTERM)
    for proc, folder, _ in children:
        code, err = finish(proc)
        clean(err)
        assert code in (0, 143), (code, err)
        if code == 143:
            assert err.startswith("lfsmc: terminated"), err
        again = subprocess.run(
            [*CLI, "sweep", "s.toml", "--out", "r.parquet", "--resume"],
            cwd=folder,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert again.returncode == 0, again.stderr
        assert (folder / "r.parquet").read_bytes() == sweep_reference[".parquet"]


# ------------------------------------------------- the first moments of a command


def command_folder(root: Path) -> Path:
    folder = root / f"f{time.monotonic_ns()}"
    folder.mkdir()
    Scenario.paper().with_value("sim.t_final", 0.5).write_toml(folder / "s.toml")
    (folder / "w.toml").write_text(
        '[sweep]\nbase = "s.toml"\nseed = 1\nsamples = 20\n[random]\n"follower.pose[0]" = { uniform = [0.0, 0.2] }\n'
    )
    return folder


COMMANDS = [
    ["scenario", "paper"],
    ["simulate", "s.toml", "--out", "r.npz"],
    ["sweep", "w.toml", "--out", "r.csv"],
    ["formation", "wedge", "--n", "5", "--spacing", "0.5"],
]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(at=st.floats(0.0, 0.08), signum=st.sampled_from(list(CODES)), command=st.sampled_from(COMMANDS))
def test_a_signal_from_lfsmcs_first_moment_is_one_line(
    tmp_path: Path, at: float, signum: int, command: list[str]
) -> None:
    """Reproduction: SIGINT in the first 15-45 ms of any command printed a traceback from the
    console script's imports. From lfsmc's first line on (the guard: tests/signals.py), any
    moment gives the exit code and one line, or the command finishes."""
    folder = command_folder(tmp_path)
    for argv in ([*CLI, *command], [str(Path(sys.executable).parent / "lfsmc"), *command]):
        if not Path(argv[0]).exists():
            continue
        proc = subprocess.Popen(
            argv, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint
        )
        time.sleep(max(0.0, wait_for_guard(proc) + at - time.monotonic()))
        proc.send_signal(signum)
        code, err = finish(proc)
        clean(err)
        assert code == 0 or (code == CODES[signum] and err.startswith(f"lfsmc: {SAID[signum]}")), (code, err)
        assert leftovers(folder) == []


def test_a_signal_ignored_by_the_parent_stays_ignored(tmp_path: Path) -> None:
    """A background job of a non-interactive shell starts with SIGINT ignored: lfsmc does not
    take it over (the user did not ask for Ctrl-C there)."""
    folder = command_folder(tmp_path)
    proc = subprocess.Popen(
        [*CLI, "sweep", "w.toml", "--out", "r.csv"],
        cwd=folder,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    wait_for_guard(proc)
    proc.send_signal(signal.SIGINT)
    code, err = finish(proc)
    assert code == 0 and err == "", err


# ------------------------------------------------------------ double Ctrl-C


def test_two_sigints_half_a_millisecond_apart_in_the_final_assembly(
    tmp_path: Path, sweep_reference: dict[str, bytes], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """Reproduction: two SIGINTs 0.5 ms apart in a sweep's final assembly gave "Bad file
    descriptor", exit 2, two lines.

    The command runs as the ``lfsmc`` process would (``is_cli_process``), so that a second
    signal that comes after it has answered is ignored as the command ignores it, rather
    than raised in the test's own process: the first signal interrupts the wait for the
    sending thread, which may sleep past the command's end on a loaded machine."""
    from lfsmc import _signals
    from lfsmc.sweep import storage

    folder = sweep_folder(tmp_path, "double")
    real = storage._TableStream.write
    parts = 0
    senders: list[threading.Thread] = []

    def write(self: Any, table: Any) -> None:
        nonlocal parts
        parts += 1
        if parts == 2:  # the second part being streamed into the output

            def twice() -> None:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.0005)
                os.kill(os.getpid(), signal.SIGINT)

            senders.append(threading.Thread(target=twice))
            senders[0].start()
            senders[0].join()
        real(self, table)

    monkeypatch.setattr(storage._TableStream, "write", write)
    monkeypatch.setattr(_signals, "is_cli_process", lambda: True)
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = main(["sweep", str(folder / "s.toml"), "--out", str(folder / "r.parquet"), "--chunk-size", "500"])
        for sender in senders:
            sender.join()
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    monkeypatch.setattr(_signals, "is_cli_process", _signals._startup.is_cli_process)
    err = capsys.readouterr().err
    assert code == 130 and err.count("\n") == 1 and "all 3000 runs are saved" in err and "--resume" in err, err
    assert leftovers(folder) == [] and not (folder / "r.parquet").exists()
    monkeypatch.setattr(storage._TableStream, "write", real)
    assert main(["sweep", str(folder / "s.toml"), "--out", str(folder / "r.parquet"), "--resume"]) == 0
    assert (folder / "r.parquet").read_bytes() == sweep_reference[".parquet"]


def test_a_csv_sweep_interrupted_while_its_parts_are_removed_is_complete(
    tmp_path: Path, sweep_reference: dict[str, bytes], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """Reproduction: a CSV sweep interrupted while its parts were being removed said "run
    with --resume", and the resume computed everything again."""
    from lfsmc.sweep import storage

    folder = sweep_folder(tmp_path, "csv")
    real = shutil.rmtree

    def interrupted_rmtree(path: Any, ignore_errors: bool = False) -> None:
        if "trash" not in str(path):
            return real(path, ignore_errors=ignore_errors)
        raise KeyboardInterrupt

    monkeypatch.setattr(storage.shutil, "rmtree", interrupted_rmtree)
    code = main(["sweep", str(folder / "s.toml"), "--out", str(folder / "r.csv")])
    err = capsys.readouterr().err
    assert code == 130 and "after" in err and "r.csv was written: all 3000 runs are in it" in err, err
    assert "--resume" not in err
    assert (folder / "r.csv").read_bytes() == sweep_reference[".csv"]
    monkeypatch.setattr(storage.shutil, "rmtree", real)
    assert main(["sweep", str(folder / "s.toml"), "--out", str(folder / "other.csv")]) == 0
    assert [p.name for p in folder.iterdir() if "trash" in p.name]  # another output's sweep leaves it ...
    assert main(["sweep", str(folder / "s.toml"), "--out", str(folder / "r.csv")]) == 0
    assert not [p.name for p in folder.iterdir() if "trash" in p.name]  # ... the next of this one removes it


def test_a_signal_in_the_renames_of_a_tune_says_the_output_is_complete(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A signal held while the outputs are renamed into place is raised after them: the
    line must say the output is complete (not "unchanged", not "resume"), and it is."""
    pytest.importorskip("cma")
    from lfsmc.tune.checkpoint import Checkpoint

    folder = tune_folder(tmp_path, "renames")
    clean_out = folder / "clean.toml"
    assert main(["tune", str(folder / "short-tune.toml"), "--out", str(clean_out)]) == 0
    real = Checkpoint.retire

    def signalled(self: Checkpoint) -> None:
        os.kill(os.getpid(), signal.SIGINT)  # lands inside the renames' critical section
        real(self)

    monkeypatch.setattr(Checkpoint, "retire", signalled)
    capsys.readouterr()
    out = folder / "keep.toml"
    assert main(["tune", str(folder / "short-tune.toml"), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert err == f"lfsmc: interrupted after {out} was written: it is complete\n", err
    assert out.read_bytes() == clean_out.read_bytes()
    assert (folder / "keep-report" / "report.md").exists() and not (folder / "keep.toml.checkpoint").exists()
    assert leftovers(folder) == []


# --------------------------------------------------------- imports and Python's exit


def test_a_signal_during_a_commands_imports_waits_for_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """Reproduction: Ctrl-C while ``lfsmc tune`` imported cma and scipy ended it with exit 70
    (numpy's "multiarray failed to import"), or was swallowed by cma's bare ``except:`` and
    the tune ran to the end. The command's libraries are imported with the signal held:
    every one is in, then the command stops with 130 and one line, before any work."""
    from lfsmc import cli as cli_module

    folder = tune_folder(tmp_path, "imports")
    before = sorted(folder.iterdir())
    real = importlib.import_module
    imported = []

    def import_and_interrupt(name: str, package: str | None = None) -> Any:
        signal.raise_signal(signal.SIGINT)
        module = real(name, package)
        imported.append(name)
        return module

    monkeypatch.setattr(importlib, "import_module", import_and_interrupt)
    code = main(["tune", str(folder / "long.toml"), "--out", str(folder / "keep.toml")])
    assert code == 130 and capsys.readouterr().err == "lfsmc: interrupted\n"
    libraries = cli_module.build_parser().parse_args(["tune", "t.toml", "--out", "o.toml"]).libraries
    assert {n for n in libraries if n != cli_module.FIGURES} <= set(imported) and "cma" in imported
    assert sorted(folder.iterdir()) == before


CAUGHT_IN_EXEC = """
import sys
from lfsmc import _signals
try:
    exec("raise KeyboardInterrupt")  # as namedtuple's eval or scipy's exec meet a Ctrl-C
except KeyboardInterrupt:
    pass
if sys.argv[1] == "forget":
    _signals.forget_unhandled_interrupt()
raise SystemExit(130)
"""


@pytest.mark.parametrize(("forget", "code"), [("forget", 130), ("keep", -signal.SIGINT)])
def test_an_interrupt_handled_after_an_exec_exits_with_the_commands_code(
    tmp_path: Path, forget: str, code: int
) -> None:
    """Reproduction: a Ctrl-C that lfsmc handled (its one line printed) after it had passed
    through an ``exec`` of a string ended the process by SIGINT, not with exit 130: CPython
    remembers it as unhandled. ``keep`` shows the interpreter's behaviour the command undoes.
    The program runs with ``-m``, as ``python -m lfsmc.cli`` does (``-c`` exits otherwise)."""
    (tmp_path / "caught_in_exec.py").write_text(CAUGHT_IN_EXEC)
    ended = subprocess.run(
        [sys.executable, "-m", "caught_in_exec", forget], cwd=tmp_path, capture_output=True, text=True
    )
    assert (ended.returncode, ended.stderr) == (code, "")
