"""Ctrl-C, SIGKILL, full disks, panics and concurrent processes, as users meet them.

Subprocess tests start the command with SIGINT restored to its default (a background child
of a non-interactive shell starts with it ignored). Moments are drawn by hypothesis; several
children run at once per example, each in its own folder, to keep the wall time short.

The properties: Ctrl-C is exit 130 with one line, never a panic or a traceback; whatever
moment a process is killed at, the previous output is readable and complete; every run a
sweep finished is kept; a resumed sweep writes the bytes of an uninterrupted one.
"""

from __future__ import annotations

import gc
import os
import resource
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
from lfsmc import Scenario, SimulationResult
from lfsmc.sweep import sweep
from signals import wait_for_guard

CLI = [sys.executable, "-m", "lfsmc.cli"]
SLOW_OK = settings(
    max_examples=2, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
#: The sweep commands' tests: one example of three children (three moments) each.
ONE_OK = settings(SLOW_OK, max_examples=1)
#: Earliest moment a test sends a signal [s], after the child's start-up guard is up (before
#: it, the interpreter's own start-up is Python's: signals.wait_for_guard).
EARLIEST = 0.0


def _restore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args: list[Any], cwd: Path, **kwargs: Any) -> subprocess.Popen:
    return subprocess.Popen(
        [*CLI, *map(str, args)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=kwargs.pop("preexec_fn", _restore_sigint),
        **kwargs,
    )


def run(args: list[Any], cwd: Path, **kwargs: Any) -> subprocess.CompletedProcess:
    proc = start(args, cwd, **kwargs)
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def clean(stderr: str, lines: int = 1) -> None:
    for bad in ("Traceback", "panicked", "PanicException", "Exception ignored", "RUST_BACKTRACE"):
        assert bad not in stderr, stderr
    assert stderr.count("\n") <= lines and (not stderr or stderr.endswith("\n")), repr(stderr)


def signal_all(children: list[tuple[subprocess.Popen, float]], signum: int) -> list[tuple[int, str, float]]:
    """Sends each child ``signum`` at its moment after its start-up guard is up (a loaded
    machine can take a second to get there); (exit code, stderr, seconds to exit) each."""
    due = sorted(((wait_for_guard(proc) + at, i) for i, (proc, at) in enumerate(children)))
    for when, i in due:
        proc = children[i][0]
        time.sleep(max(0.0, when - time.monotonic()))
        proc.send_signal(signum)
        proc.sent = time.monotonic()  # type: ignore[attr-defined]
    out = []
    for proc, _ in children:
        _, err = proc.communicate(timeout=120)
        out.append((proc.returncode, err, time.monotonic() - proc.sent))  # type: ignore[attr-defined]
    return out


def scenario_file(folder: Path, t_final: float) -> Path:
    path = folder / f"t{t_final:g}.toml"
    Scenario.paper().with_value("sim.t_final", t_final).write_toml(path)
    return path


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


# ------------------------------------------------------------------- single runs


@SLOW_OK
@given(moments=st.lists(st.floats(EARLIEST, 1.6), min_size=3, max_size=3))
def test_ctrl_c_during_the_first_simulate_of_a_process(tmp_path: Path, moments: list[float]) -> None:
    """A 4-million-sample run (its save would take tens of seconds): Ctrl-C in the imports,
    the run or the save is exit 130 with one line; the previous --out is untouched."""
    old = lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 1.0))
    children = []
    for i, at in enumerate(moments):
        folder = tmp_path / f"c{time.monotonic_ns()}-{i}"
        folder.mkdir()
        old.save(folder / "run.npz")
        long = scenario_file(folder, 20000.0)
        proc = start(["simulate", long, "--out", "run.npz"], folder)
        proc.folder = folder  # type: ignore[attr-defined]
        children.append((proc, at))
    for (code, err, seconds), (proc, _) in zip(signal_all(children, signal.SIGINT), children):
        assert code == 130 and err == "lfsmc: interrupted\n", (code, err)
        assert seconds < 5.0
        folder = proc.folder  # type: ignore[attr-defined]
        back = SimulationResult.load(folder / "run.npz")
        assert len(back.t) == len(old.t) and back.metrics() == old.metrics()
        assert temporaries(folder) == []


def test_ctrl_c_stops_a_metrics_only_run_within_a_second(tmp_path: Path) -> None:
    code = (
        "import sys, lfsmc\n"
        "s = lfsmc.Scenario.paper().with_value('sim.t_final', 4e6)\n"  # 8e8 samples: minutes
        "print('ready', flush=True)\n"
        "try:\n    lfsmc.run_metrics(s)\nexcept KeyboardInterrupt:\n    sys.exit(130)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_restore_sigint,
    )
    assert proc.stdout is not None and proc.stdout.readline() == "ready\n"
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    sent = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and time.monotonic() - sent < 1.5, err


def test_ctrl_c_while_lfsmc_is_imported_is_one_line(tmp_path: Path) -> None:
    """A Ctrl-C that arrives while the command imports lfsmc (here: sent by the process to
    itself, during the import) is handed to main: exit 130, one line, nothing done."""
    code = (
        "import os, signal, sys\n"
        "sys.orig_argv[:] = [sys.executable, '-m', 'lfsmc.cli']\n"  # as the command starts
        "import lfsmc._signals\n"
        "os.kill(os.getpid(), signal.SIGINT)\n"
        "import lfsmc.cli\n"
        "sys.exit(lfsmc.cli.main(['scenario', 'paper']))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, preexec_fn=_restore_sigint
    )
    assert (proc.returncode, proc.stdout, proc.stderr) == (130, "", "lfsmc: interrupted\n")


@SLOW_OK
@given(moments=st.lists(st.floats(0.2, 2.8), min_size=3, max_size=3))
def test_sigkill_during_simulate_leaves_a_whole_previous_or_new_file(tmp_path: Path, moments: list[float]) -> None:
    old = lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 1.0))
    children = []
    for i, at in enumerate(moments):
        folder = tmp_path / f"k{time.monotonic_ns()}-{i}"
        folder.mkdir()
        old.save(folder / "run.npz")
        proc = start(["simulate", scenario_file(folder, 1000.0), "--out", "run.npz"], folder)
        proc.folder = folder  # type: ignore[attr-defined]
        children.append((proc, at))
    for (code, _, _), (proc, _) in zip(signal_all(children, signal.SIGKILL), children):
        folder = proc.folder  # type: ignore[attr-defined]
        back = SimulationResult.load(folder / "run.npz")  # whole, whichever it is
        if len(back.t) != len(old.t):
            assert code in (0, -signal.SIGKILL) and len(back.t) == 200_001 and back.completed


def test_two_simulates_to_one_file_leave_one_whole_run(tmp_path: Path) -> None:
    paths = [scenario_file(tmp_path, t) for t in (30.0, 31.0, 32.0)]
    children = [start(["simulate", p, "--out", "same.npz"], tmp_path) for p in paths]
    for proc in children:
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
    back = SimulationResult.load(tmp_path / "same.npz")
    assert back.scenario.sim.t_final in (30.0, 31.0, 32.0) and back.completed
    assert temporaries(tmp_path) == []


def _full_disk(limit: int) -> Any:
    def limited() -> None:
        _restore_sigint()
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails (EFBIG) instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return limited


def test_a_full_disk_during_simulate_names_the_file_and_keeps_the_old_one(tmp_path: Path) -> None:
    old = lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 1.0))
    old.save(tmp_path / "run.npz")
    proc = run(["simulate", "paper", "--out", "run.npz"], tmp_path, preexec_fn=_full_disk(200_000))
    assert proc.returncode == 2
    clean(proc.stderr)
    assert proc.stderr == "lfsmc: error: run.npz: cannot write (File too large); the previous file is unchanged\n"
    assert SimulationResult.load(tmp_path / "run.npz").metrics() == old.metrics()
    assert temporaries(tmp_path) == []


# ------------------------------------------------------------------------ panics


PANIC = (
    "import sys, lfsmc.cli as cli\n"
    "from lfsmc import _lfsmc\n"
    "cli._cmd_scenario = lambda args: _lfsmc._panic_for_tests('boom:\\nan invariant broke')\n"
    "sys.exit(cli.main(['scenario', 'paper']))\n"
)


def test_a_rust_panic_is_one_line_and_exit_70() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", PANIC],
        capture_output=True,
        text=True,
        timeout=60,
        env={k: v for k, v in os.environ.items() if k != "LFSMC_BACKTRACE"},
    )
    assert proc.returncode == 70
    clean(proc.stderr)
    assert proc.stderr.startswith("lfsmc: internal error: boom: an invariant broke (at rust/lfsmc-py/src/lib.rs:")
    assert proc.stderr.endswith("; please report it (LFSMC_BACKTRACE=1 shows a backtrace)\n")


def test_lfsmc_backtrace_keeps_the_default_hook_and_the_traceback() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", PANIC],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "LFSMC_BACKTRACE": "1"},
    )
    assert proc.returncode != 0 and "panicked at" in proc.stderr and "PanicException" in proc.stderr


def test_any_other_unexpected_error_is_one_line_and_exit_70() -> None:
    code = (
        "import sys, lfsmc.cli as cli\n"
        "def bug(args):\n    return {}['missing']\n"
        "cli._cmd_scenario = bug\n"
        "sys.exit(cli.main(['scenario', 'paper']))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        env={k: v for k, v in os.environ.items() if k != "LFSMC_BACKTRACE"},
    )
    assert proc.returncode == 70
    clean(proc.stderr)
    assert (
        proc.stderr
        == "lfsmc: internal error: KeyError: 'missing'; please report it (LFSMC_BACKTRACE=1 shows a traceback)\n"
    )


# ------------------------------------------------------------------------ sweeps

ENGINE = lfsmc._lfsmc.run_batch
SPEC = {
    "sweep": {"base": Scenario.paper().with_value("sim.t_final", 200.0), "seed": 11, "samples": 48},
    "random": {"follower.pose[0]": {"uniform": [-0.3, 0.3]}},
}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, bytes]:
    out = tmp_path_factory.mktemp("ref") / "r.parquet"
    return sweep(SPEC, out=out, workers=1), Bytes(out.read_bytes())


def saved_rows_are_right(parts: Path, frame: Any) -> int:
    """Every row on disk equals the uninterrupted sweep's; returns how many there are."""
    import pandas as pd

    files = sorted(parts.glob("runs-*.parquet"))
    if not files:
        return 0
    saved = pd.concat([pd.read_parquet(f) for f in files])
    pd.testing.assert_frame_equal(saved, frame.loc[saved.index])
    return len(saved)


def resume_gives_the_reference(out: Path, reference: tuple[Any, bytes]) -> None:
    sweep(SPEC, out=out, resume=True, workers=1, chunk_size=5)
    assert out.read_bytes() == reference[1]
    assert sorted(p.name for p in out.parent.iterdir()) == [out.name]


@pytest.mark.parametrize("moment", ["after the engine returned", "during the write of the part"])
def test_ctrl_c_after_a_chunks_last_poll_keeps_the_chunk(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, reference: tuple[Any, bytes], moment: str
) -> None:
    """The issue's example: the signal lands when the engine has finished the chunk (after
    its last poll) or while the part is written; the chunk is kept whole, then
    KeyboardInterrupt."""
    from lfsmc.sweep import storage

    if moment == "after the engine returned":

        def late(*args: Any) -> Any:
            result = ENGINE(*args)
            if late.calls == 1:  # type: ignore[attr-defined]
                signal.raise_signal(signal.SIGINT)  # before: KeyboardInterrupt right here
            late.calls += 1  # type: ignore[attr-defined]
            return result

        late.calls = 0  # type: ignore[attr-defined]
        monkeypatch.setattr(lfsmc._lfsmc, "run_batch", late)
    else:
        real_write = storage.DiskSink.write

        def write(self: Any, a: int, b: int, table: Any) -> None:
            if a > 0:
                signal.raise_signal(signal.SIGINT)
            real_write(self, a, b, table)

        monkeypatch.setattr(storage.DiskSink, "write", write)
    out = tmp_path / "r.parquet"
    with pytest.raises(KeyboardInterrupt):
        sweep(SPEC, out=out, workers=1, chunk_size=12)
    monkeypatch.undo()
    assert saved_rows_are_right(tmp_path / "r.parquet.parts", reference[0]) == 24  # two whole chunks
    resume_gives_the_reference(out, reference)


# a Ctrl-C that lands inside a library's loop can leave an iterator for the garbage collector
# to close, which Python reports as a ResourceWarning; not what this test is about
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(at=st.floats(0.0, 0.6), chunk=st.sampled_from([4, 12, 48]), workers=st.sampled_from([1, 2]))
def test_ctrl_c_at_any_moment_of_a_sweep_keeps_what_finished(
    tmp_path: Path, reference: tuple[Any, bytes], at: float, chunk: int, workers: int
) -> None:
    """A real SIGINT from another thread at a random moment (in the engine's blocks, between
    chunks, in a write): every row on disk is right, and a resume gives the same bytes."""
    folder = tmp_path / f"s{time.monotonic_ns()}"
    folder.mkdir()
    out = folder / "r.parquet"
    timer = threading.Timer(at, signal.raise_signal, args=(signal.SIGINT,))
    finished = False
    try:
        try:
            timer.start()
            sweep(SPEC, out=out, workers=workers, chunk_size=chunk)
            finished = True
        finally:
            timer.cancel()
            timer.join()
            for _ in range(100):  # backward jumps: a signal the timer sent is handled here, if at all
                pass
    except KeyboardInterrupt:  # from the sweep, or a signal after it returned (then it finished)
        pass
    gc.collect()  # what the interrupt left to the collector is reported here (and ignored), not in a later test
    if finished:
        assert out.read_bytes() == reference[1]
        return
    saved_rows_are_right(folder / "r.parquet.parts", reference[0])
    resume_gives_the_reference(out, reference)


SWEEP_FILE = """
[sweep]
base = "base.toml"
seed = 4
samples = 4000
[random]
"follower.pose[0]" = { uniform = [-0.4, 0.4] }
"""


def sweep_folder(root: Path, name: str, reference: bytes | None = None) -> Path:
    folder = root / name
    folder.mkdir()
    (folder / "s.toml").write_text(SWEEP_FILE)
    Scenario.paper().with_value("sim.t_final", 1.0).write_toml(folder / "base.toml")
    if reference is not None:
        (folder / "r.parquet").write_bytes(reference)
    return folder


class Bytes(bytes):
    """A file's bytes that hypothesis does not print whole in a failure's report."""

    def __repr__(self) -> str:
        return f"<{len(self)} bytes>"


@pytest.fixture(scope="module")
def cli_reference(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    folder = sweep_folder(tmp_path_factory.mktemp("cli"), "ref")
    proc = run(["sweep", "s.toml", "--out", "r.parquet"], folder)
    assert proc.returncode == 0, proc.stderr
    return Bytes((folder / "r.parquet").read_bytes())


@ONE_OK
@given(moments=st.lists(st.floats(EARLIEST, 1.4), min_size=3, max_size=3))
def test_ctrl_c_on_the_sweep_command_at_random_moments(
    tmp_path: Path, cli_reference: bytes, moments: list[float]
) -> None:
    children = []
    for i, at in enumerate(moments):
        folder = sweep_folder(tmp_path, f"i{time.monotonic_ns()}-{i}")
        proc = start(["sweep", "s.toml", "--out", "r.parquet", "--workers", "1"], folder)
        proc.folder = folder  # type: ignore[attr-defined]
        children.append((proc, at))
    results = signal_all(children, signal.SIGINT)
    resumes = []
    for (proc, _), (code, err, seconds) in zip(children, results):
        clean(err)
        assert code in (0, 130) and seconds < 3.0, (code, err)
        if code == 130:  # before the sweep began (nothing to say), or with what it saved
            assert (
                err == "lfsmc: interrupted\n"
                or (err.startswith("lfsmc: interrupted: ") and "--resume" in err)
                or (err.startswith("lfsmc: interrupted after r.parquet was written"))
            ), err
        again = start(["sweep", "s.toml", "--out", "r.parquet", "--resume"], proc.folder)  # type: ignore[attr-defined]
        again.folder = proc.folder  # type: ignore[attr-defined]
        resumes.append(again)
    for again in resumes:
        _, err = again.communicate(timeout=120)
        assert again.returncode == 0, err
        assert (again.folder / "r.parquet").read_bytes() == cli_reference  # type: ignore[attr-defined]


@ONE_OK
@given(moments=st.lists(st.floats(0.2, 1.6), min_size=3, max_size=3))
def test_sigkill_during_a_sweep_leaves_the_previous_output_whole(
    tmp_path: Path, cli_reference: bytes, moments: list[float]
) -> None:
    """The same sweep rerun over its complete output, killed at random moments (computing,
    writing parts, assembling, removing the parts): the output is always the whole previous
    file; --resume (which the lock of a dead process does not block) finishes and cleans up."""
    children = []
    for i, at in enumerate(moments):
        folder = sweep_folder(tmp_path, f"k{time.monotonic_ns()}-{i}", cli_reference)
        proc = start(["sweep", "s.toml", "--out", "r.parquet"], folder)
        proc.folder = folder  # type: ignore[attr-defined]
        children.append((proc, at))
    signal_all(children, signal.SIGKILL)
    resumes = []
    for proc, _ in children:
        folder = proc.folder  # type: ignore[attr-defined]
        assert (folder / "r.parquet").read_bytes() == cli_reference
        again = start(["sweep", "s.toml", "--out", "r.parquet", "--resume"], folder)
        again.folder = folder  # type: ignore[attr-defined]
        resumes.append(again)
    for again in resumes:
        _, err = again.communicate(timeout=120)
        assert again.returncode == 0, err
        folder = again.folder  # type: ignore[attr-defined]
        assert (folder / "r.parquet").read_bytes() == cli_reference
        assert sorted(p.name for p in folder.iterdir()) == ["base.toml", "r.parquet", "s.toml"]


def test_a_second_process_on_the_same_output_is_refused_naming_the_first(tmp_path: Path, cli_reference: bytes) -> None:
    folder = sweep_folder(tmp_path, "lock")
    first = start(["sweep", "s.toml", "--out", "r.parquet", "--workers", "1"], folder)
    deadline = time.monotonic() + 60
    while not (folder / "r.parquet.lock").exists() and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    first.send_signal(signal.SIGSTOP)  # holding its lock until both are refused, however slow they start
    try:
        second = run(["sweep", "s.toml", "--out", "r.parquet", "--resume"], folder)
        third = run(["sweep", "s.toml", "--out", "r.parquet"], folder)
    finally:
        first.send_signal(signal.SIGCONT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 0, err
    for proc in (second, third):
        assert proc.returncode == 75, proc.stderr
        clean(proc.stderr)
        assert proc.stderr.startswith(
            f"lfsmc: error: r.parquet: is being written by another lfsmc process (pid {first.pid} on "
        )
    assert (folder / "r.parquet").read_bytes() == cli_reference
    assert not (folder / "r.parquet.lock").exists()


def test_a_full_disk_during_a_sweep_keeps_the_parts_for_resume(tmp_path: Path, cli_reference: bytes) -> None:
    folder = sweep_folder(tmp_path, "full")
    proc = run(["sweep", "s.toml", "--out", "r.parquet"], folder, preexec_fn=_full_disk(400_000))
    assert proc.returncode == 2
    clean(proc.stderr)
    assert proc.stderr.startswith("lfsmc: error: ") and "cannot write (File too large)" in proc.stderr, proc.stderr
    assert not (folder / "r.parquet").exists() and (folder / "r.parquet.parts").is_dir()
    again = run(["sweep", "s.toml", "--out", "r.parquet", "--resume"], folder)
    assert again.returncode == 0, again.stderr
    assert (folder / "r.parquet").read_bytes() == cli_reference
