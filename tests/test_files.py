"""lfsmc._files and lfsmc._signals: atomic writes, the output lock, checked paths, deferred
Ctrl-C. Failures are injected at every step of a write; the property is always the same:
the target holds the old content or the new one, whole, and nothing else is left behind."""

from __future__ import annotations

import errno
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lfsmc import _files
from lfsmc._files import OutputLock, atomic_write, checked_path, figure_format, lock_path, write_bytes
from lfsmc._signals import DeferredInterrupt
from lfsmc.errors import FileError, OutputBusyError

ONE_DIR = settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


class Boom(Exception):
    pass


STEPS = ("body", "fsync", "replace")


@ONE_DIR
@given(
    old=st.none() | st.binary(max_size=300),
    new=st.binary(max_size=3000),
    step=st.sampled_from(STEPS),
    at=st.integers(0, 3000),
    kind=st.sampled_from(["oserror", "interrupt", "other"]),
)
def test_a_failed_write_leaves_the_old_file_and_no_temporary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, old: bytes | None, new: bytes, step: str, at: int, kind: str
) -> None:
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    target = folder / "out.bin"
    if old is not None:
        target.write_bytes(old)

    def fail() -> None:
        if kind == "oserror":
            raise OSError(errno.ENOSPC, "No space left on device")
        raise KeyboardInterrupt if kind == "interrupt" else Boom()

    with monkeypatch.context() as m:
        if step == "fsync":
            m.setattr(os, "fsync", lambda fd: fail())
        if step == "replace":
            m.setattr(os, "replace", lambda a, b: fail())
        with pytest.raises((FileError, KeyboardInterrupt, Boom)) as info, atomic_write(target) as fh:
            fh.write(new[: at if step == "body" else None])
            if step == "body":
                fail()
    if kind == "oserror":
        message = str(info.value)
        assert isinstance(info.value, OSError) and "\n" not in message
        assert message.startswith(f"{target}: cannot write (No space left on device); ")
        assert message.endswith("the previous file is unchanged" if old is not None else "nothing was written")
    else:
        assert not isinstance(info.value, FileError)  # a KeyboardInterrupt stays one
    assert (target.read_bytes() if target.exists() else None) == old
    assert leftovers(folder) == []


@ONE_DIR
@given(contents=st.lists(st.binary(max_size=2000), min_size=1, max_size=4))
def test_successive_writes_leave_the_last_content_only(tmp_path: Path, contents: list[bytes]) -> None:
    target = tmp_path / "file.dat"
    for data in contents:
        write_bytes(target, data)
        assert target.read_bytes() == data
    assert leftovers(tmp_path) == []


def test_a_new_file_gets_the_default_permissions(tmp_path: Path) -> None:
    plain = tmp_path / "plain"
    plain.write_bytes(b"x")
    write_bytes(tmp_path / "atomic", b"x")
    assert (tmp_path / "atomic").stat().st_mode == plain.stat().st_mode


def test_writing_into_a_missing_folder_or_over_a_folder_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(
        FileError, match=r"missing/x\.npz: cannot write \(No such file or directory\); nothing was written$"
    ):
        write_bytes(tmp_path / "missing" / "x.npz", b"")
    (tmp_path / "dir.npz").mkdir()
    with pytest.raises(FileError, match="is a folder"):
        write_bytes(tmp_path / "dir.npz", b"")


def test_concurrent_writers_of_one_file_leave_one_whole_content(tmp_path: Path) -> None:
    target = tmp_path / "same.bin"
    payloads = [bytes([i]) * 200_000 for i in range(6)]
    threads = [threading.Thread(target=write_bytes, args=(target, p)) for p in payloads]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert target.read_bytes() in payloads
    assert leftovers(tmp_path) == []


def test_non_utf8_and_empty_paths_are_refused_before_anything_is_written(tmp_path: Path) -> None:
    bad = os.fsdecode(os.fsencode(str(tmp_path)) + b"/\xff\xfe.npz")
    with pytest.raises(FileError, match=r"--out: .*\\xff\\xfe\.npz: the path is not valid UTF-8"):
        checked_path(bad, "--out")
    with pytest.raises(FileError, match="not valid UTF-8"):
        write_bytes(bad, b"x")
    with pytest.raises(FileError, match="--out: an empty path"):
        checked_path("", "--out")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "name, ok", [("f.png", True), ("f.PDF", True), ("f.svg", True), ("f", False), ("f.xyz", False), ("f.png.", False)]
)
def test_a_figure_format_comes_from_a_suffix_matplotlib_writes(name: str, ok: bool) -> None:
    if ok:
        assert figure_format(name) == name.rsplit(".", 1)[1].lower()
    else:
        with pytest.raises(FileError, match=r"--out: .*the figure's format comes from its suffix, one of .*\.png"):
            figure_format(name)


# ------------------------------------------------------------------------------- lock


def test_atomic_path_replaces_the_target_only_when_the_block_ends_well(tmp_path: Path) -> None:
    target = tmp_path / "run.gif"
    target.write_bytes(b"old")
    with _files.atomic_path(target) as tmp:
        # next to the target, with its suffix (a writer picks the format from it)
        assert tmp.parent == tmp_path and tmp.name.startswith(".run.gif.") and tmp.suffix == ".gif"
        tmp.write_bytes(b"new")
        assert target.read_bytes() == b"old"
    assert target.read_bytes() == b"new" and sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]
    with pytest.raises(Boom), _files.atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise Boom
    assert target.read_bytes() == b"new" and sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]
    # a writer that left no file: an error, nothing replaced
    with pytest.raises(FileError, match="run.gif: cannot write"), _files.atomic_path(target) as tmp:
        tmp.unlink()
    assert target.read_bytes() == b"new" and sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]
    with pytest.raises(FileError, match="is a folder"), _files.atomic_path(tmp_path):
        pass


def test_a_second_lock_on_an_output_is_refused_naming_the_holder(tmp_path: Path) -> None:
    out = tmp_path / "r.parquet"
    with OutputLock(out):
        holder = lock_path(out).read_text()
        assert holder.startswith(f"pid {os.getpid()} on {socket.gethostname()} since ")
        with pytest.raises(OutputBusyError) as info:
            OutputLock(out).acquire()
        message = str(info.value)
        assert "\n" not in message and message.startswith(f"{out}: is being written by another lfsmc process (pid ")
        assert f"lock file {lock_path(out)}" in message
    assert not lock_path(out).exists()  # released: the file is removed
    with OutputLock(out):  # and can be taken again
        pass


def test_a_lock_file_left_by_a_killed_process_does_not_block(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    lock_path(out).write_text("pid 1 on elsewhere since long ago\n")  # nobody holds a flock on it
    with OutputLock(out) as lock:
        assert lock.fd is not None
        assert lock_path(out).read_text().startswith(f"pid {os.getpid()} ")


def test_the_lock_is_released_when_its_holder_dies(tmp_path: Path) -> None:
    out = tmp_path / "r.parquet"
    code = (
        "import os, signal, sys; from lfsmc._files import OutputLock; "
        "OutputLock(sys.argv[1]).acquire(); os.kill(os.getpid(), signal.SIGKILL)"
    )
    proc = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL and lock_path(out).exists()  # a killed holder leaves its file
    with OutputLock(out):
        pass


# ------------------------------------------------------------------- deferred Ctrl-C


def test_a_deferred_interrupt_is_recorded_and_raised_where_asked() -> None:
    with DeferredInterrupt() as stop:
        signal.raise_signal(signal.SIGINT)  # would raise KeyboardInterrupt right here
        assert stop() is True
        with pytest.raises(KeyboardInterrupt):
            stop.check()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(KeyboardInterrupt):
        signal.raise_signal(signal.SIGINT)


def test_a_deferred_interrupt_leaves_a_programs_own_handler_alone() -> None:
    seen = []
    previous = signal.signal(signal.SIGINT, lambda *a: seen.append(1))
    try:
        with DeferredInterrupt() as stop:
            signal.raise_signal(signal.SIGINT)
        assert seen == [1] and not stop()
    finally:
        signal.signal(signal.SIGINT, previous)


def test_every_writer_goes_through_atomic_write() -> None:
    """No module of the package opens a file for writing but _files (the writers of
    numpy, pyarrow and matplotlib are handed atomic_write's file object)."""
    import re

    root = Path(_files.__file__).parent
    pattern = re.compile(
        r"open\([^)]*[\"'][wa]b?[\"']|\.write_text\(|\.write_bytes\(|savefig\([^f]|pq\.write_table\([^,]+,(?!\s*sink)"
    )
    offenders = []
    for path in root.rglob("*.py"):
        if path.name == "_files.py":
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if pattern.search(line) and "records" not in line:
                offenders.append(f"{path.relative_to(root)}:{number}: {line.strip()}")
    assert offenders == []
