"""Readers bounded like writers (issue 25, point 4), and a formation's every robot in an MCAP
log.

- every entry of a run file, ``robots.*`` and the texts included, is checked from its header
  before anything is read: a forged shape (a zip bomb's promise) is one line, no allocation;
- a FIFO or a device in place of any file lfsmc reads (a run, a scenario, a sweep file, a
  sweep's manifest and records, a part, an IR-SIM world, a checkpoint) is refused in one line
  at once, never waited on, and a lock taken is released;
- formation trees are walked without recursion: a 1,024-robot column (the documented range
  is 2 to 1,024) simulates, loads, plots, animates and exports;
- ``lfsmc export`` writes every robot of a formation, Foxglove and ROS 2, its values the
  record's.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import lfsmc
from lfsmc import Scenario, ScenarioError, SimulationResult, _lfsmc
from lfsmc.cli import main
from lfsmc.formation import formation
from lfsmc.simulate import _FLAGS, ROBOT_RECORD_FIELDS

CLI = [sys.executable, "-m", "lfsmc.cli"]


def run_cli(args: list[Any], cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    """The command in a child (a read that blocks would hang this process), with a deadline."""
    return subprocess.run([*CLI, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def one_line(proc: subprocess.CompletedProcess, code: int = 2) -> str:
    assert proc.returncode == code and "Traceback" not in proc.stderr, (proc.returncode, proc.stderr)
    assert proc.stderr.count("\n") == 1, proc.stderr
    return proc.stderr


@pytest.fixture(scope="module")
def wedge(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SimulationResult]:
    """A 5-robot wedge (a tree of depth 2), 0.3 s."""
    s = formation("wedge", 5, 0.5).with_value("sim.t_final", 0.3)
    run = lfsmc.simulate(s)
    path = tmp_path_factory.mktemp("wedge") / "wedge.npz"
    run.save(path)
    return path, run


# ---------------------------------------------------------------- forged headers


def forge(source: Path, target: Path, member: str, descr: str, shape: tuple[int, ...]) -> None:
    """``target``: ``source`` with ``member`` claiming ``shape`` of ``descr`` and holding a
    few bytes (what a zip bomb promises before it is inflated)."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == member:
                buf = io.BytesIO()
                np.lib.format.write_array_header_2_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
                data = buf.getvalue() + b"\0" * 64
            zout.writestr(item.filename, data)


ROBOT_ENTRIES = [f"robots.{k}" for k in ROBOT_RECORD_FIELDS]


@pytest.mark.parametrize("entry", ROBOT_ENTRIES)
def test_a_robots_array_that_promises_gigabytes_is_refused_from_its_header(
    tmp_path: Path, wedge: Any, monkeypatch: pytest.MonkeyPatch, entry: str
) -> None:
    """Reproduction: a zip bomb in the robots.* arrays took 1.4 GB before it was refused (the
    record's own arrays were checked from their headers, these were not)."""
    path, run = wedge
    n = len(run.t)
    width = {f"robots.{name}": w for name, _, w in _lfsmc.ROBOT_RECORD_FIELDS}[entry]
    shape = (10**7, 1024) + ((width,) if width > 1 else ())
    descr = "|b1" if entry.removeprefix("robots.") in _FLAGS else "<f8"
    target = tmp_path / "bomb.npz"
    forge(path, target, f"{entry}.npy", descr, shape)

    def no_read(*a: Any, **k: Any) -> Any:
        raise AssertionError("an array was read before its header was checked")

    monkeypatch.setattr(np.lib.format, "read_array", no_read)
    with pytest.raises(ScenarioError) as info:
        SimulationResult.load(target)
    message = str(info.value)
    assert message.startswith(f"{target}: {entry}: ") and "more than a record holds" in message, message
    assert n < 10**7


@pytest.mark.parametrize(
    "entry, descr, shape, needle",
    [
        ("robots.poses", "<f8", (10, 5), "must be a float64 array of shape (N, R, 3)"),
        ("robots.d", "<i8", (10, 5), "must be a float64 array of shape (N, R)"),
        ("robots.safety_active", "<f8", (10, 5), "must be a bool array"),
        ("robots.poses", "<f8", (10, 2000, 3), "10 samples of 2000 robots, more than a record holds"),
        ("robots.names", "<U100000", (5,), "must be (R,) names of at most 1024 characters"),
        ("robots.names", "<U4", (5000,), "R <= 1024"),
        ("robots.leader_index", "<f8", (5,), "must be (R,) integers"),
        ("robots.depth", "<i8", (10**9,), "R <= 1024"),
        ("scenario_toml", "<U100000000", (), "scenario_toml: must be a text of at most"),
        ("robot_metrics_json", "<U4", (10**9,), "robot_metrics_json: must be a text"),
        ("build", "<f8", (), "build: must be a text"),
    ],
)
def test_every_entry_is_bounded_from_its_header(
    tmp_path: Path, wedge: Any, entry: str, descr: str, shape: tuple[int, ...], needle: str
) -> None:
    path, _ = wedge
    target = tmp_path / "forged.npz"
    forge(path, target, f"{entry}.npy", descr, shape)
    with pytest.raises(ScenarioError) as info:
        SimulationResult.load(target)
    assert str(info.value).startswith(f"{target}: {entry}: ") and needle in str(info.value), str(info.value)


def test_the_cli_refuses_a_bomb_in_one_line(tmp_path: Path, wedge: Any) -> None:
    path, _ = wedge
    forge(path, tmp_path / "bomb.npz", "robots.poses.npy", "<f8", (10**7, 1024, 3))
    for args in (
        ["plot", "bomb.npz", "--out", "figs"],
        ["animate", "bomb.npz", "--out", "a.gif"],
        ["export", "bomb.npz", "--out", "x.mcap"],
    ):
        assert "robots.poses: 10000000 samples of 1024 robots" in one_line(run_cli(args, tmp_path))


# ---------------------------------------------------------- FIFOs and devices


@pytest.fixture
def sweep_folder(tmp_path: Path) -> Path:
    Scenario.paper().with_value("sim.t_final", 0.5).write_toml(tmp_path / "base.toml")
    (tmp_path / "s.toml").write_text(
        '[sweep]\nbase = "base.toml"\nseed = 1\nsamples = 6\n[random]\n"follower.pose[0]" = { uniform = [0.0, 0.2] }\n'
    )
    return tmp_path


def interrupted_sweep(folder: Path) -> None:
    """A sweep of s.toml to r.parquet that stopped with its parts on disk."""
    from lfsmc.sweep import load_sweep
    from lfsmc.sweep.executors import execute
    from lfsmc.sweep.storage import DiskSink

    spec = load_sweep(folder / "s.toml")
    with DiskSink(spec, folder / "r.parquet", False) as disk:
        execute(spec, disk, workers=1, chunk_size=3, executor=None, progress=False)


@pytest.mark.parametrize("name", ["manifest.json", "parts.jsonl"])
def test_a_fifo_in_a_parts_folder_is_refused_and_the_lock_released(sweep_folder: Path, name: str) -> None:
    """Reproduction: a FIFO in place of a sweep's parts.jsonl or manifest.json hung --resume
    for ever, holding the lock."""
    interrupted_sweep(sweep_folder)
    parts = sweep_folder / "r.parquet.parts"
    (parts / name).unlink()
    os.mkfifo(parts / name)
    err = one_line(run_cli(["sweep", "s.toml", "--out", "r.parquet", "--resume"], sweep_folder, timeout=60))
    assert "cannot be read (is a FIFO, not a regular file)" in err and name in err, err
    assert not (sweep_folder / "r.parquet.lock").exists()


def test_a_fifo_or_a_link_in_place_of_a_part_is_computed_again(sweep_folder: Path) -> None:
    interrupted_sweep(sweep_folder)
    parts = sweep_folder / "r.parquet.parts"
    first, second = sorted(parts.glob("runs-*.parquet"))
    first.unlink()
    os.mkfifo(first)
    elsewhere = sweep_folder / "elsewhere.parquet"
    second.rename(elsewhere)
    second.symlink_to(elsewhere)
    proc = run_cli(["sweep", "s.toml", "--out", "r.parquet", "--resume"], sweep_folder, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("is not a regular file") == 2, proc.stderr
    assert elsewhere.exists()  # the link's target is not lfsmc's to remove
    reference = lfsmc.sweep(sweep_folder / "s.toml")
    assert (
        lfsmc.read_results(sweep_folder / "r.parquet")
        .drop(columns=["message"])
        .equals(reference.drop(columns=["message"]))
    )


@pytest.mark.parametrize("what", ["run", "scenario", "sweep-file", "tune-file", "world"])
@pytest.mark.parametrize("node", ["fifo", "device"])
def test_a_fifo_or_a_device_as_an_input_is_refused_at_once(sweep_folder: Path, what: str, node: str) -> None:
    path = sweep_folder / f"input-{what}"
    if node == "fifo":
        os.mkfifo(path)
    else:
        path = Path("/dev/zero")  # never ends
    args = {
        "run": ["plot", path, "--out", "figs"],
        "scenario": ["simulate", path, "--out", "x.npz"],
        "sweep-file": ["sweep", path, "--out", "x.parquet"],
        "tune-file": ["tune", path, "--out", "x.toml"],
        "world": ["irsim", path, "base.toml", "--out", "x.npz"],
    }[what]
    if what == "world":
        pytest.importorskip("irsim")
    err = one_line(run_cli(args, sweep_folder, timeout=60))
    assert "not a regular file" in err or "no such world file" in err, err


def test_a_fifo_in_a_tune_checkpoint_is_refused(sweep_folder: Path) -> None:
    pytest.importorskip("cma")
    (sweep_folder / "t.toml").write_text(
        '[sweep]\nbase = "base.toml"\nseed = 1\nsamples = 2\n[random]\n"follower.pose[0]" = { uniform = [0.0, 0.2] }\n'
        '[tune]\ngenerations = 1\npopulation = 2\n[tune.gains]\n"follower.lambda[0]" = { bounds = [0.5, 8.0] }\n'
        "[cost]\nweights = { rms_e_d = 1.0 }\n"
    )
    from lfsmc.tune import load_tune
    from lfsmc.tune.checkpoint import Checkpoint, tune_digest

    with Checkpoint(sweep_folder / "x.toml", "tune", tune_digest(load_tune(sweep_folder / "t.toml")), False):
        pass
    manifest = sweep_folder / "x.toml.checkpoint" / "manifest.json"
    manifest.unlink()
    os.mkfifo(manifest)
    err = one_line(run_cli(["tune", "t.toml", "--out", "x.toml", "--resume"], sweep_folder, timeout=60))
    assert "manifest.json cannot be read (is a FIFO" in err, err


# ----------------------------------------------------------- deep JSON on disk


def test_a_manifest_nested_deep_is_refused_and_a_deep_record_is_dropped(sweep_folder: Path) -> None:
    interrupted_sweep(sweep_folder)
    parts = sweep_folder / "r.parquet.parts"
    records = (parts / "parts.jsonl").read_text().splitlines()
    deep = "[" * 2000 + "]" * 2000  # beyond Python's own recursion limit, within the file's size bound
    (parts / "parts.jsonl").write_text("\n".join([deep, *records[1:]]) + "\n")
    proc = run_cli(["sweep", "s.toml", "--out", "r.parquet", "--resume"], sweep_folder)
    assert proc.returncode == 0 and "is not in parts.jsonl" in proc.stderr, proc.stderr  # that part: again
    (sweep_folder / "r.parquet").unlink()
    interrupted_sweep(sweep_folder)
    (parts / "parts.jsonl").write_text("[" * 100_000 + "]" * 100_000)  # beyond any record's size
    err = one_line(run_cli(["sweep", "s.toml", "--out", "r.parquet", "--resume"], sweep_folder))
    assert "parts.jsonl cannot be read (200000 bytes, more than the 6144 such a file may have)" in err, err
    (parts / "parts.jsonl").write_text("")
    (parts / "manifest.json").write_text("[" * 20_000 + "]" * 20_000)
    err = one_line(run_cli(["sweep", "s.toml", "--out", "r.parquet", "--resume"], sweep_folder))
    assert "manifest.json: not JSON (nested 20000 deep, more than 64)" in err, err


# ------------------------------------------------------------- 1,024 robots


@pytest.fixture(scope="module")
def column(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SimulationResult]:
    s = formation("column", 1024, 0.5)
    s = s.with_value("sim.t_final", s.sim.ts)  # two samples: the point is the tree, not the run
    run = lfsmc.simulate(s)
    path = tmp_path_factory.mktemp("column") / "c1024.npz"
    run.save(path)
    return path, run


def test_a_1024_robot_column_reads_back(column: Any) -> None:
    """Reproduction: a valid 1,000-robot column was saved, but every reader failed with a
    RecursionError (exit 70)."""
    path, run = column
    back = SimulationResult.load(path)
    r = back.robots
    assert len(r.names) == 1024 and r.depth.tolist() == list(range(1024))
    assert r.leader_index.tolist() == [-1, *range(1023)]
    assert np.array_equal(r.poses, run.robots.poses) and back.robot_metrics() == run.robot_metrics()


@pytest.mark.parametrize(
    "command",
    [
        ["plot", "{run}", "--out", "{dir}/figs"],
        ["animate", "{run}", "--out", "{dir}/c.gif", "--fps", "0.01", "--dpi", "20"],
        ["export", "{run}", "--out", "{dir}/c.mcap"],
        ["export", "{run}", "--out", "{dir}/c.mcap", "--ros2"],
    ],
    ids=["plot", "animate", "export", "export-ros2"],
)
def test_a_1024_robot_column_plots_animates_and_exports(column: Any, tmp_path: Path, command: list[str]) -> None:
    # one command a test, so that pytest-xdist's workers share them (each takes seconds)
    pytest.importorskip("mcap_ros2")
    path, run = column
    assert main([a.format(run=path, dir=tmp_path) for a in command]) == 0, command
    if command[0] != "export":
        return
    from lfsmc.export import topics

    ros2 = "--ros2" in command
    counts = channel_counts(tmp_path / "c.mcap")
    assert set(counts) == set(topics(run, ros2=ros2))
    if ros2:
        assert len(counts) == 1 + 2 * 1024 + 3 * 1023
        assert set(counts.values()) == {len(run.t)}  # every topic, every sample
    else:
        assert len(counts) == 1 + 3 * 1024 + 1023


def channel_counts(path: Path) -> dict[str, int]:
    """Every topic of an MCAP file and its message count, from the file's summary."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    return {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}


# ----------------------------------------------------- export: every robot


def read_topics(path: Path, ros2: bool = False) -> dict[str, list[Any]]:
    from mcap.reader import make_reader

    out: dict[str, list[Any]] = {}
    with open(path, "rb") as fh:
        if ros2:
            from mcap_ros2.decoder import DecoderFactory

            items = make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(log_time_order=False)
            for _, channel, _, decoded in items:
                out.setdefault(channel.topic, []).append(decoded)
        else:
            import json

            for _, channel, message in make_reader(fh).iter_messages(log_time_order=False):
                out.setdefault(channel.topic, []).append(json.loads(message.data))
    return out


def test_export_writes_every_robot_of_a_formation_foxglove(wedge: Any, tmp_path: Path) -> None:
    """Reproduction: `lfsmc export` of a formation wrote the root and the first follower only."""
    pytest.importorskip("mcap")
    from lfsmc.export import export_mcap, topics

    _, run = wedge
    counts = export_mcap(run, tmp_path / "w.mcap")
    messages = read_topics(tmp_path / "w.mcap")
    r, n = run.robots, len(run.t)
    assert set(messages) == set(topics(run)) == set(counts)
    for i, name in enumerate(r.names):
        poses = [[m["translation"]["x"], m["translation"]["y"]] for m in messages[f"/{name}/transform"]]
        assert poses == r.poses[:, i, :2].tolist() and {
            m["child_frame_id"] for m in messages[f"/{name}/transform"]
        } == {name}
        assert [[m["v"], m["omega"]] for m in messages[f"/{name}/control"]] == r.u[:, i].tolist()
        if r.leader_index[i] >= 0:
            assert [m["d"] for m in messages[f"/{name}/formation"]] == r.d[:, i].tolist()
            assert [[m["e_d"], m["e_alpha"]] for m in messages[f"/{name}/formation"]] == r.e_eta[:, i].tolist()
        else:
            assert f"/{name}/formation" not in messages
        assert len(messages[f"/{name}/transform"]) == n == counts[f"/{name}/transform"]


def test_export_writes_every_robot_of_a_formation_ros2(wedge: Any, tmp_path: Path) -> None:
    pytest.importorskip("mcap_ros2")
    from lfsmc.export import export_mcap, topics

    _, run = wedge
    export_mcap(run, tmp_path / "w.mcap", ros2=True)
    messages = read_topics(tmp_path / "w.mcap", ros2=True)
    r = run.robots
    assert set(messages) == set(topics(run, ros2=True))
    assert [t.child_frame_id for t in messages["/tf"][3].transforms] == list(r.names)
    for i, name in enumerate(r.names):
        assert [[p.pose.position.x, p.pose.position.y] for p in messages[f"/{name}/pose"]] == r.poses[:, i, :2].tolist()
        assert [[c.twist.linear.x, c.twist.angular.z] for c in messages[f"/{name}/cmd_vel"]] == r.u[:, i].tolist()
        if r.leader_index[i] >= 0:
            assert [m.data for m in messages[f"/{name}/formation/det_b"]] == r.det_b[:, i].tolist()


def test_export_maps_names_ros2_cannot_take(tmp_path: Path) -> None:
    pytest.importorskip("mcap_ros2")
    from lfsmc.export import export_mcap, topics

    s = Scenario.from_toml_string(
        Scenario.paper().to_toml()
        + """
[[robots]]
name = "lead-1"
pose = [0.5, -0.2, 1.5707963267948966]
[[robots]]
name = "2nd"
leader = "lead-1"
pose = [0.1, -0.4, 1.5707963267948966]
"""
    ).with_value("sim.t_final", 0.05)
    run = lfsmc.simulate(s)
    assert "/lead_1/pose" in topics(run, ros2=True) and "/r2nd/formation/d" in topics(run, ros2=True)
    assert "/lead-1/transform" in topics(run)  # Foxglove takes any name
    export_mcap(run, tmp_path / "x.mcap", ros2=True)
    tf = read_topics(tmp_path / "x.mcap", ros2=True)["/tf"][0]
    assert [t.child_frame_id for t in tf.transforms] == ["lead-1", "2nd"]  # frames keep the names


def test_a_robot_named_like_the_reference_is_refused(tmp_path: Path) -> None:
    pytest.importorskip("mcap")
    from lfsmc.export import export_mcap

    s = Scenario.from_toml_string(
        Scenario.paper().to_toml()
        + """
[[robots]]
name = "reference"
pose = [0.5, -0.2, 1.5707963267948966]
[[robots]]
name = "b"
leader = "reference"
pose = [0.1, -0.4, 1.5707963267948966]
"""
    ).with_value("sim.t_final", 0.05)
    with pytest.raises(ScenarioError, match=r"^robots\.reference: is the name of the reference's frame"):
        export_mcap(lfsmc.simulate(s), tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()
