"""Writes that respect the file system (issue 25, point 1): nothing outside the output a user
named is ever modified.

- a lock file is created with O_EXCL | O_NOFOLLOW: a link, a hard link, a FIFO, a folder or
  a foreign file of its name is refused in one line and left as it was; one an lfsmc process
  left when it died is taken over with a note;
- an output that names anything but a regular file or a new name (a FIFO, a device, a
  symbolic link, a dangling link, a folder) is refused in one line, exit 2, before any work,
  and the node is still there, unchanged;
- every sibling lfsmc makes (temporary files, locks, parts folders, checkpoints) fits
  NAME_MAX for every legal output name;
- a set of outputs written together is all new or all as it was.
"""

from __future__ import annotations

import errno
import os
import socket
import stat
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lfsmc
from in_process import cli
from lfsmc import Scenario
from lfsmc._files import (
    NotARegularFile,
    OutputLock,
    beside,
    hidden_sibling,
    lock_path,
    name_max,
    read_regular,
    write_bytes,
    write_text,
    written_together,
)
from lfsmc.cli import main
from lfsmc.errors import FileError, OutputBusyError

FIXTURES_OK = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]

SWEEP = """
[sweep]
base = "base.toml"
seed = 1
samples = 3
[random]
"follower.pose[0]" = { uniform = [0.0, 0.2] }
"""


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder with a short scenario, a sweep file of it and a run of it."""
    monkeypatch.chdir(tmp_path)
    s = Scenario.paper().with_value("sim.t_final", 0.5)
    s.write_toml(tmp_path / "base.toml")
    (tmp_path / "sweep.toml").write_text(SWEEP)
    lfsmc.simulate(s).save(tmp_path / "run.npz")
    return tmp_path


def snapshot(path: Path) -> tuple[Any, ...]:
    """What a node is: its kind, inode, and, for a regular file or a link, its content."""
    st_ = os.lstat(path)
    content = (
        path.read_bytes() if stat.S_ISREG(st_.st_mode) else os.readlink(path) if stat.S_ISLNK(st_.st_mode) else None
    )
    return stat.S_IFMT(st_.st_mode), st_.st_ino, content


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name or p.name.startswith("."))


# --------------------------------------------------------------------------- locks


@pytest.mark.parametrize("kind", ["symlink", "dangling-symlink", "hardlink", "fifo", "folder", "foreign-file"])
def test_a_lock_name_that_is_not_an_lfsmc_lock_is_refused_and_left_alone(
    folder: Path, capsys: pytest.CaptureFixture, kind: str
) -> None:
    """Reproduction: lk.csv.lock a symlink to precious.txt, `lfsmc sweep ... --out lk.csv`
    exited 0 and precious.txt held the lock's text."""
    precious = folder / "precious.txt"
    precious.write_text("someone's data\n")
    lock = folder / "lk.csv.lock"
    if kind == "symlink":
        lock.symlink_to("precious.txt")
    elif kind == "dangling-symlink":
        lock.symlink_to("nowhere.txt")
    elif kind == "hardlink":
        os.link(precious, lock)
    elif kind == "fifo":
        os.mkfifo(lock)
    elif kind == "folder":
        lock.mkdir()
    else:
        lock.write_text("my notes, not a lock\n")
    before = snapshot(lock), precious.read_bytes()
    code, err = cli(capsys, "sweep", "sweep.toml", "--out", "lk.csv")
    assert code == 2 and "lk.csv.lock: is " in err and "not an lfsmc lock file" in err, err
    assert (snapshot(lock), precious.read_bytes()) == before
    assert not (folder / "nowhere.txt").exists() and not (folder / "lk.csv").exists()
    assert not (folder / "lk.csv.parts").exists()


def test_a_lock_left_by_a_dead_lfsmc_process_is_taken_over_with_a_note(
    folder: Path, capsys: pytest.CaptureFixture
) -> None:
    lock_path(folder / "lk.csv").write_text("pid 999999 on somewhere since 2020-01-01T00:00:00+00:00\n")
    code = main(["sweep", "sweep.toml", "--out", "lk.csv"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert err.startswith("lfsmc: ") and "left by pid 999999 on somewhere" in err and "taken over" in err
    assert err.count("\n") == 1 and not lock_path(folder / "lk.csv").exists()


def test_a_held_lock_is_still_refused_naming_its_holder(folder: Path) -> None:
    with OutputLock(folder / "x.csv"), pytest.raises(OutputBusyError, match=r"pid \d+ on"):
        OutputLock(folder / "x.csv").acquire()


def test_a_lock_never_truncates_nor_follows(tmp_path: Path) -> None:
    """The lock's own calls: even a lock file replaced by a link after it was made is not
    written through (release removes only its own file)."""
    out = tmp_path / "o.parquet"
    lock = OutputLock(out).acquire()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep\n")
    os.unlink(lock.path)
    lock.path.symlink_to(victim)  # someone swaps the file under the lock
    lock.release()
    assert victim.read_text() == "keep\n" and lock.path.is_symlink()  # not ours: left


# ------------------------------------------------------------------------ outputs


NODES = ["fifo", "symlink", "dangling-symlink", "socket", "folder"]


def make_node(path: Path, kind: str, target: Path) -> None:
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "symlink":
        target.write_bytes(b"the link's target\n")
        path.symlink_to(target.name)
    elif kind == "dangling-symlink":
        path.symlink_to(target.name)
    elif kind == "socket":
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(path))
        sock.close()
    else:
        path.mkdir()


COMMANDS = {
    "simulate": lambda out: ["simulate", "base.toml", "--out", out],
    "sweep": lambda out: ["sweep", "sweep.toml", "--out", out],
    "export": lambda out: ["export", "run.npz", "--out", out],
    "animate": lambda out: ["animate", "run.npz", "--out", out, "--fps", "2", "--dpi", "20"],
    "plot-sweep": lambda out: ["plot-sweep", "table.csv", "--x", "follower.pose[0]", "--out", out],
}
SUFFIX = {"simulate": ".npz", "sweep": ".csv", "export": ".mcap", "animate": ".gif", "plot-sweep": ".png"}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("kind", NODES)
def test_an_output_that_is_not_a_regular_file_is_refused_before_any_work(
    folder: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch, command: str, kind: str
) -> None:
    """Reproductions: --out naming a FIFO replaced the node with a regular file; a
    symlinked --out was replaced by a file and its target never written."""
    if command == "plot-sweep":
        lfsmc.sweep("sweep.toml").reset_index().to_csv(folder / "table.csv", index=False)
    out = folder / f"out{SUFFIX[command]}"
    target = folder / f"target{SUFFIX[command]}"
    make_node(out, kind, target)
    before = snapshot(out), target.read_bytes() if target.exists() else None
    monkeypatch.setattr(lfsmc._lfsmc, "simulate", lambda *a: pytest.fail("a run started"))
    monkeypatch.setattr(lfsmc._lfsmc, "run_batch", lambda *a, **k: pytest.fail("a sweep started"))
    code, err = cli(capsys, *COMMANDS[command](out.name))
    assert code == 2 and err.startswith("lfsmc: error: ") and "out" in err, err
    assert (snapshot(out), target.read_bytes() if target.exists() else None) == before
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]


@pytest.mark.skipif(not os.path.exists("/dev/null") or not os.path.exists("/dev/full"), reason="needs /dev")
@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
def test_a_device_is_never_replaced(folder: Path, capsys: pytest.CaptureFixture, device: str) -> None:
    """Reproduction: as root, --out /dev/full replaced the device with a regular file (and
    /dev/null would be replaced for the whole system). Root or not, it is refused."""
    before = os.lstat(device)
    code, err = cli(capsys, "simulate", "base.toml", "--out", device)
    assert code == 2 and "is a character device, not a regular file" in err, err
    after = os.lstat(device)
    assert stat.S_ISCHR(after.st_mode) and (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)


def test_the_api_writers_refuse_a_node_too(tmp_path: Path) -> None:
    fifo = tmp_path / "f.npz"
    os.mkfifo(fifo)
    run = lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 0.1))
    with pytest.raises(FileError, match="is a FIFO, not a regular file"):
        run.save(fifo)
    with pytest.raises(FileError, match="is a FIFO"):
        write_text(fifo, "x")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and sorted(p.name for p in tmp_path.iterdir()) == ["f.npz"]


@pytest.mark.parametrize("command", ["reproduce", "plot"])
def test_folder_outputs_must_be_folders(
    folder: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    """(tune's --report and compare's --out: tests/test_hostile_inputs.py)"""
    (folder / "afile").write_text("mine\n")
    monkeypatch.setattr(lfsmc._lfsmc, "simulate", lambda *a: pytest.fail("a run started"))
    args = {"reproduce": ["reproduce", "--out", "afile"], "plot": ["plot", "run.npz", "--out", "afile"]}[command]
    code, err = cli(capsys, *args)
    assert code == 2 and "--out: afile: is a file, not a folder" in err, err
    assert (folder / "afile").read_text() == "mine\n"


# ------------------------------------------------------------------- NAME_MAX


NAMES = st.text(
    st.characters(min_codepoint=0x21, max_codepoint=0x2FF, blacklist_characters="/\\"), min_size=1, max_size=255
).filter(lambda n: n not in (".", "..") and len(n.encode()) <= 255)


@settings(max_examples=80, deadline=None, suppress_health_check=FIXTURES_OK)
@given(name=NAMES)
def test_every_sibling_fits_name_max_for_every_legal_name(tmp_path: Path, name: str) -> None:
    """A temporary file, a lock, a parts folder, a checkpoint, a hidden work folder: each is
    a legal name beside any legal output name, distinct from the output's."""
    limit = name_max(tmp_path)
    out = tmp_path / name
    for sibling in (
        lock_path(out),
        beside(out, ".parts"),
        beside(out, ".checkpoint"),
        hidden_sibling(out, "parts.trash-0123abcd"),
        hidden_sibling(out, "0123abcd.tmp.mp4"),
    ):
        assert 0 < len(sibling.name.encode()) <= limit and sibling.name != name and sibling.parent == tmp_path
    write_bytes(out, b"data")  # a temporary file of its own beside it, renamed
    with OutputLock(out):
        pass
    assert out.read_bytes() == b"data"
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != name) == []
    out.unlink()


def test_a_sweep_to_a_name_of_255_bytes_runs_and_resumes(folder: Path, capsys: pytest.CaptureFixture) -> None:
    name = "r" * 251 + ".csv"
    code, err = cli(capsys, "sweep", "sweep.toml", "--out", name)
    assert code == 0, err
    assert len((folder / name).read_text().splitlines()) == 4
    code, err = cli(capsys, "sweep", "sweep.toml", "--out", name, "--resume")
    assert code == 0, err


def test_a_name_longer_than_name_max_is_one_line(folder: Path, capsys: pytest.CaptureFixture) -> None:
    code, err = cli(capsys, "simulate", "base.toml", "--out", "r" * 300 + ".npz")
    assert code == 2 and "File name too long" in err, err


# ------------------------------------------------------------------- together


@pytest.mark.parametrize("fail_at", [0, 1, 2, None])
def test_outputs_written_together_are_all_new_or_all_old(tmp_path: Path, fail_at: int | None) -> None:
    old = {f"f{i}.txt": f"old {i}\n" for i in range(3)}
    for n, text in old.items():
        (tmp_path / n).write_text(text)

    class Boom(Exception):
        pass

    try:
        with written_together():
            for i in range(3):
                if i == fail_at:
                    raise Boom
                write_text(tmp_path / f"f{i}.txt", f"new {i}\n")
    except Boom:
        pass
    now = {p.name: p.read_text() for p in tmp_path.iterdir()}
    if fail_at is None:
        assert now == {f"f{i}.txt": f"new {i}\n" for i in range(3)}
    else:
        assert now == old  # no temporary file left either


def test_folders_made_for_outputs_that_never_came_are_removed(tmp_path: Path) -> None:
    from lfsmc._files import make_folder

    with pytest.raises(KeyboardInterrupt), written_together():
        make_folder(tmp_path / "a" / "b")
        write_text(tmp_path / "a" / "b" / "x.txt", "x")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------- readers


@pytest.mark.parametrize("kind", ["fifo", "folder", "device"])
def test_read_regular_refuses_what_would_block_or_never_end(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "x"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    else:
        path = Path("/dev/zero")
    with pytest.raises(NotARegularFile) as info:
        read_regular(path)
    assert info.value.errno == errno.EINVAL and "not a regular file" in info.value.strerror


def test_read_regular_bounds_the_size(tmp_path: Path) -> None:
    path = tmp_path / "big"
    path.write_bytes(np.zeros(1000, np.uint8).tobytes())
    assert len(read_regular(path, 1000)) == 1000
    with pytest.raises(NotARegularFile, match="more than the 999"):
        read_regular(path, 999)
