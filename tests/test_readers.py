"""Every reader checks what it reads: run files, sweep tables, a sweep's manifest and parts.

Corrupt, truncated, forged and foreign inputs are generated (hypothesis); each must end in
one line naming the file and the rule, or, where the damage changed nothing that is read,
in the same result as the intact file. A resume recomputes any bad part and writes the very
bytes of an uninterrupted sweep."""

from __future__ import annotations

import contextlib
import io
import json
import math
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import lfsmc
from lfsmc import RECORD_FIELDS, Scenario, ScenarioError, SimulationResult
from lfsmc.sweep import read_results, sweep
from lfsmc.sweep.storage import RECORDS

FIXTURES_OK = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]


def tmpdir(root: Path) -> Path:
    return Path(tempfile.mkdtemp(dir=root))


def one_line(exc: BaseException) -> str:
    message = str(exc)
    assert "\n" not in message and message.strip() == message and message, repr(message)
    return message


# ----------------------------------------------------------------------- run files


@pytest.fixture(scope="module")
def run_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SimulationResult]:
    path = tmp_path_factory.mktemp("run") / "run.npz"
    result = lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 2.0))
    result.save(path)
    return path, result


def same_run(a: SimulationResult, b: SimulationResult) -> bool:
    return (
        a.scenario == b.scenario
        and a.metrics() == b.metrics()
        and a.stop == b.stop
        and all(np.array_equal(a[n], b[n]) and a[n].dtype == b[n].dtype for n in RECORD_FIELDS)
    )


def load_or_refuse(path: Path, original: SimulationResult) -> None:
    """The property of every damaged run file."""
    try:
        back = SimulationResult.load(path)
    except ScenarioError as exc:
        assert one_line(exc).startswith(f"{path}: "), str(exc)
        return
    assert same_run(back, original)


@settings(max_examples=60, suppress_health_check=FIXTURES_OK)
@given(data=st.data())
def test_a_damaged_run_file_is_refused_in_one_line_or_reads_the_same(
    tmp_path: Path, run_file: Any, data: st.DataObject
) -> None:
    path, original = run_file
    raw = path.read_bytes()
    kind = data.draw(st.sampled_from(["truncate", "flip", "random", "empty"]), label="kind")
    if kind == "truncate":
        damaged = raw[: data.draw(st.integers(0, len(raw) - 1), label="length")]
    elif kind == "flip":
        at = data.draw(st.integers(0, len(raw) - 1), label="at")
        damaged = raw[:at] + bytes([raw[at] ^ data.draw(st.integers(1, 255), label="xor")]) + raw[at + 1 :]
    elif kind == "random":
        damaged = data.draw(st.binary(max_size=2000), label="bytes")
    else:
        damaged = b""
    target = tmpdir(tmp_path) / "damaged.npz"
    target.write_bytes(damaged)
    load_or_refuse(target, original)


ENTRIES = st.sampled_from([*RECORD_FIELDS, "scenario_toml", "metrics_json", "stop_json", "format", "build"])
JSON = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=8,
)
FORGED = st.one_of(
    st.just("missing"),
    st.tuples(st.sampled_from(["f8", "f4", "i8", "bool", "U3"]), st.lists(st.integers(0, 5), max_size=3)),
    JSON.map(json.dumps),
    st.text(max_size=30),
)


@settings(max_examples=80, suppress_health_check=FIXTURES_OK)
@given(entry=ENTRIES, forged=FORGED)
def test_a_forged_entry_is_refused_in_one_line_naming_it(
    tmp_path: Path, run_file: Any, entry: str, forged: Any
) -> None:
    path, original = run_file
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    if forged == "missing":
        arrays.pop(entry)
    elif isinstance(forged, tuple):
        dtype, shape = forged
        arrays[entry] = np.zeros(shape, dtype=dtype)
    else:
        arrays[entry] = np.array(forged)
    target = tmpdir(tmp_path) / "forged.npz"
    np.savez(target, **arrays)
    load_or_refuse(target, original)


def test_a_forged_shape_is_refused_from_the_header_without_reading_the_data(tmp_path: Path, run_file: Any) -> None:
    path, _ = run_file
    target = tmp_path / "huge.npz"
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(target, "w") as out:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "d.npy":  # claims 10^12 samples, holds a few bytes
                header = np.lib.format.header_data_from_array_1_0(np.zeros(1))
                header["shape"] = (10**12,)
                buf = io.BytesIO()
                np.lib.format.write_array_header_1_0(buf, header)
                data = buf.getvalue() + b"\0" * 64
            out.writestr(item, data)
    with pytest.raises(ScenarioError, match=r"huge\.npz: d: 1000000000000 samples, more than a record holds"):
        SimulationResult.load(target)


def test_a_record_that_disagrees_with_its_scenario_is_refused(tmp_path: Path, run_file: Any) -> None:
    path, original = run_file
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    cut = {k: (v[:100] if k in RECORD_FIELDS else v) for k, v in arrays.items()}  # no stop, but cut short
    np.savez(tmp_path / "cut.npz", **cut)
    with pytest.raises(ScenarioError, match=r"cut\.npz: t: 100 samples, but the scenario's run has 401 and stop_json"):
        SimulationResult.load(tmp_path / "cut.npz")
    times = dict(arrays, t=arrays["t"] * 2)
    np.savez(tmp_path / "times.npz", **times)
    with pytest.raises(ScenarioError, match=r"times\.npz: t: must be k \* sim\.ts"):
        SimulationResult.load(tmp_path / "times.npz")


def test_a_run_with_one_sample_plots_and_one_with_none_is_refused(tmp_path: Path) -> None:
    from lfsmc.plot import plot_run

    stopped = lfsmc.simulate(Scenario.paper().with_value("leader.lambda", [1e308, 1e308]))
    assert stopped.stop is not None and len(stopped.t) == 1  # non-finite after the first sample
    stopped.save(tmp_path / "one.npz")
    assert len(plot_run(SimulationResult.load(tmp_path / "one.npz"), tmp_path / "figs")) == 5
    empty = SimulationResult(
        stopped.scenario,
        {k: v[:0] for k, v in stopped.arrays.items()},
        {**stopped.metrics(), "samples": 0},
        stopped.stop,
    )
    empty.save(tmp_path / "none.npz")
    back = SimulationResult.load(tmp_path / "none.npz")
    with pytest.raises(ScenarioError, match=r"^the run has no samples \(it stopped at t = 0: .*\): nothing to plot$"):
        plot_run(back, tmp_path / "figs")


# ----------------------------------------------------------------------- sweep tables

SMALL = {
    "sweep": {"base": Scenario.paper().with_value("sim.t_final", 1.0), "seed": 5, "samples": 40},
    "grid": {"formation.d_star": [0.2, 0.3, 0.4]},
    "random": {"follower.pose[0]": {"uniform": [-0.3, 0.3]}},
}


class _Fixture(dict):
    """A fixture's dict with a short repr: hypothesis writes the arguments of every example
    it reports, and the table's repr is long enough to warn about (an error here)."""

    def __repr__(self) -> str:
        return f"<fixture: {', '.join(self)}>"


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The small sweep's reference output, and a parts folder of all but its last runs."""
    root = tmp_path_factory.mktemp("small")
    out = root / "ref.parquet"
    frame = sweep(SMALL, out=out, chunk_size=16)
    interrupted = root / "cut.parquet"
    real = lfsmc._lfsmc.run_batch
    calls = {"n": 0}

    def stop_at_the_last(base_json, keys, values, seeds, threads=0):  # the 8th chunk of 8
        calls["n"] += 1
        m, r, k, msg, _ = real(base_json, keys, values, seeds, threads)
        return (m[:3], r[:3], k[:3], msg[:3], True) if calls["n"] == 8 else (m, r, k, msg, False)

    lfsmc._lfsmc.run_batch = stop_at_the_last
    try:
        with pytest.raises(KeyboardInterrupt):
            sweep(SMALL, out=interrupted, chunk_size=16)
    finally:
        lfsmc._lfsmc.run_batch = real
    parts = root / "cut.parquet.parts"
    assert len(list(parts.glob("runs-*.parquet"))) == 8
    return _Fixture(frame=frame, bytes=out.read_bytes(), parts=parts)


def resumed(parts: Path, root: Path) -> tuple[bytes, list[str]]:
    """Copies a parts folder, resumes it; (the output's bytes, the notes on stderr)."""
    folder = tmpdir(root)
    shutil.copytree(parts, folder / "r.parquet.parts")
    notes = io.StringIO()
    with contextlib.redirect_stderr(notes):
        sweep(SMALL, out=folder / "r.parquet", resume=True, chunk_size=7)
    assert not (folder / "r.parquet.parts").exists()
    return (folder / "r.parquet").read_bytes(), notes.getvalue().splitlines()


def test_resume_writes_the_bytes_of_an_uninterrupted_sweep(tmp_path: Path, small: dict[str, Any]) -> None:
    data, notes = resumed(small["parts"], tmp_path)
    assert data == small["bytes"] and notes == []
    csv_whole, csv_cut = tmp_path / "a.csv", tmp_path / "b.csv"
    sweep(SMALL, out=csv_whole)
    shutil.copytree(small["parts"], tmp_path / "b.csv.parts")
    manifest = json.loads((tmp_path / "b.csv.parts" / "manifest.json").read_text())
    assert manifest["runs"] == 120
    sweep(SMALL, out=csv_cut, resume=True, workers=1)
    assert csv_cut.read_bytes() == csv_whole.read_bytes()


DAMAGE = st.sampled_from(["truncate", "garbage", "flip", "unrecorded", "delete", "torn record", "foreign"])


@settings(max_examples=12, suppress_health_check=FIXTURES_OK, deadline=None)
@given(
    damages=st.lists(
        st.tuples(st.integers(0, 7), DAMAGE, st.integers(0, 10**9)), min_size=1, max_size=3, unique_by=lambda d: d[0]
    )
)
@example(damages=[(2, "torn record", 0), (5, "torn record", 0)])  # a tear after a tear
def test_resume_recomputes_every_bad_part_and_names_it(
    tmp_path: Path, small: dict[str, Any], damages: list[tuple[int, str, int]]
) -> None:
    folder = tmpdir(tmp_path)
    parts = folder / "parts"
    shutil.copytree(small["parts"], parts)
    names = sorted(p.name for p in parts.glob("runs-*.parquet"))
    expect_named = set()
    for index, kind, seed in damages:
        part = parts / names[index]
        raw = part.read_bytes()
        if kind == "truncate":
            part.write_bytes(raw[: seed % len(raw)])
        elif kind == "garbage":
            part.write_bytes(np.random.default_rng(seed).bytes(1 + seed % 3000))
        elif kind == "flip":
            at = seed % len(raw)
            part.write_bytes(raw[:at] + bytes([raw[at] ^ 0x5A]) + raw[at + 1 :])
        elif kind == "unrecorded":
            lines = (parts / RECORDS).read_text().splitlines(keepends=True)
            (parts / RECORDS).write_text("".join(x for x in lines if names[index] not in x))
        elif kind == "delete":
            part.unlink()
        elif kind == "torn record":
            text = (parts / RECORDS).read_text()
            if names[index] in text:  # an earlier tear may have cut this line already
                (parts / RECORDS).write_text(text[: text.index(names[index]) + 5])  # this line and all after
        else:  # another sweep's part under this name (recorded as itself)
            other = pd.read_parquet(part).assign(rms_e_d=1.0)
            other.to_parquet(part)
        if kind != "delete":
            expect_named.add(names[index])
    data, notes = resumed(parts, folder)
    assert data == small["bytes"]
    named = {n for n in names if any(n in line for line in notes)}
    assert expect_named <= named  # a torn record also unrecords the parts after it
    for line in notes:
        assert line.startswith("lfsmc: ") and "are computed again" in line, line


MANIFEST_VALUES = st.one_of(
    JSON,
    st.fixed_dictionaries({"format": JSON, "digest": JSON, "runs": JSON, "lfsmc": JSON}),
    st.binary(max_size=40),
)


@settings(max_examples=40, suppress_health_check=FIXTURES_OK, deadline=None)
@given(value=MANIFEST_VALUES)
def test_a_mangled_manifest_is_refused_in_one_line_with_the_way_out(
    tmp_path: Path, small: dict[str, Any], value: Any
) -> None:
    folder = tmpdir(tmp_path)
    parts = folder / "r.parquet.parts"
    shutil.copytree(small["parts"], parts)
    raw = value if isinstance(value, bytes) else json.dumps(value).encode()
    (parts / "manifest.json").write_bytes(raw)
    before = sorted(p.name for p in parts.iterdir())
    with pytest.raises(ScenarioError) as info:
        sweep(SMALL, out=folder / "r.parquet", resume=True)
    message = one_line(info.value)
    assert message.startswith(str(parts)), message
    assert "rm -r" in message or "remove the folder to start over" in message
    assert sorted(p.name for p in parts.iterdir()) == before  # nothing was touched
    assert not (folder / "r.parquet").exists()


def test_a_parts_folder_without_its_manifest_cannot_appear(
    tmp_path: Path, small: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The folder is made aside with its manifest and renamed: a sweep killed while it made
    it leaves a hidden .NAME.parts.new-* folder, which the next sweep of that output removes."""
    from lfsmc.sweep import storage

    def killed(*args: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(storage.os, "rename", killed)
    with pytest.raises(KeyboardInterrupt):
        sweep(SMALL, out=tmp_path / "r.parquet")
    monkeypatch.undo()
    assert not (tmp_path / "r.parquet.parts").exists()
    (tmp_path / ".r.parquet.parts.new-deadbeef").mkdir()  # as a SIGKILL would leave it
    (tmp_path / ".r.parquet.0123abcd.tmp").write_bytes(b"half a file")
    sweep(SMALL, out=tmp_path / "r.parquet")
    assert (tmp_path / "r.parquet").read_bytes() == small["bytes"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.parquet"]


def test_an_interrupted_assembly_keeps_the_parts_and_leaves_no_temporary(
    tmp_path: Path, small: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    from lfsmc.sweep import storage

    folder = tmp_path / "a"
    shutil.copytree(small["parts"], folder / "r.parquet.parts")
    real = storage._TableStream.write
    calls = {"n": 0}

    def interrupted(self: Any, table: Any) -> None:
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        real(self, table)

    monkeypatch.setattr(storage._TableStream, "write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sweep(SMALL, out=folder / "r.parquet", resume=True)
    monkeypatch.undo()
    assert sorted(p.name for p in folder.iterdir()) == ["r.parquet.parts"]  # no output, no .tmp, no lock
    with pytest.raises(ScenarioError, match="--resume"):
        sweep(SMALL, out=folder / "r.parquet")  # a plain run still refuses to throw the parts away
    sweep(SMALL, out=folder / "r.parquet", resume=True)
    assert (folder / "r.parquet").read_bytes() == small["bytes"]

    # interrupted while the parts folder is removed: the output is complete; the rest goes next time
    folder = tmp_path / "b"
    shutil.copytree(small["parts"], folder / "r.parquet.parts")
    real_rmtree = shutil.rmtree

    def rmtree(path: Any, *args: Any, **kwargs: Any) -> None:
        if ".trash-" in str(path):
            raise KeyboardInterrupt
        real_rmtree(path, *args, **kwargs)

    monkeypatch.setattr(storage.shutil, "rmtree", rmtree)
    with pytest.raises(KeyboardInterrupt):
        sweep(SMALL, out=folder / "r.parquet", resume=True)
    monkeypatch.undo()
    assert (folder / "r.parquet").read_bytes() == small["bytes"] and not (folder / "r.parquet.parts").exists()
    assert [p.name for p in folder.iterdir() if ".trash-" in p.name]
    sweep(SMALL, out=folder / "r.parquet", resume=True)  # computes nothing, clears the rest
    assert sorted(p.name for p in folder.iterdir()) == ["r.parquet"]


BAD_TABLES = {
    "empty.csv": (b"", "is empty, not a sweep table"),
    "header.csv": (b"run,seed,d0,alpha0,status\n", "holds no runs"),
    "foreign.csv": (b"a,b\n1,2\n", "no run column"),
    "nostatus.csv": (b"run,seed,d0,alpha0\n0,1,0.1,0.2\n", "no status column"),
    "status.csv": (b"run,seed,d0,alpha0,status\n0,1,0.1,0.2,great\n", "status: must be one of converged"),
    "runs.csv": (
        b"run,seed,d0,alpha0,status\n0,1,0.1,0.2,converged\n0,1,0.1,0.2,converged\n",
        "run: must hold distinct",
    ),
    "negative.csv": (b"run,seed,d0,alpha0,status\n-1,1,0.1,0.2,converged\n", "run: must hold distinct"),
    "binary.csv": (b"\xff\xfe\x00garbage\x00\n\x01", "cannot read the sweep table"),
    "garbage.parquet": (b"PAR1 not really", "cannot read the sweep table"),
    "empty.parquet": (b"", "cannot read the sweep table"),
}


@pytest.mark.parametrize("name", sorted(BAD_TABLES))
def test_a_bad_sweep_table_is_refused_in_one_line(tmp_path: Path, name: str) -> None:
    data, needle = BAD_TABLES[name]
    (tmp_path / name).write_bytes(data)
    with pytest.raises(ScenarioError) as info:
        read_results(tmp_path / name)
    message = one_line(info.value)
    assert message.startswith(f"{tmp_path / name}: ") and needle in message, message


def test_a_foreign_parquet_and_a_folder_are_refused(tmp_path: Path) -> None:
    pd.DataFrame({"x": [1, 2]}).to_parquet(tmp_path / "foreign.parquet")
    with pytest.raises(ScenarioError, match=r"foreign\.parquet: not a sweep table of lfsmc \(no run column\)$"):
        read_results(tmp_path / "foreign.parquet")
    (tmp_path / "dir.parquet").mkdir()
    with pytest.raises(ScenarioError, match="is a folder"):
        read_results(tmp_path / "dir.parquet")


def test_plot_sweep_refuses_nothing_to_draw_and_an_unknown_format(tmp_path: Path, small: dict[str, Any]) -> None:
    from lfsmc.errors import FileError
    from lfsmc.plot import plot_sweep, plot_sweep_file

    frame = small["frame"].assign(rms_e_d=math.nan)
    with pytest.raises(ScenarioError, match="metric 'rms_e_d': no run of the table has a finite value"):
        plot_sweep(frame, x="formation.d_star", metric="rms_e_d")
    with pytest.raises(ScenarioError, match="x 'd0': the column holds no value"):
        plot_sweep(small["frame"].assign(d0=math.nan), x="d0", metric="success")
    for out in ("fig", "fig.xyz"):
        with pytest.raises(FileError, match="the figure's format comes from its suffix"):
            plot_sweep_file(tmp_path / "missing.parquet", x="formation.d_star", out=tmp_path / out)
    (tmp_path / "r.parquet").write_bytes(small["bytes"])
    svg = plot_sweep_file(tmp_path / "r.parquet", x="formation.d_star", out=tmp_path / "fig.svg")
    assert svg.read_bytes().lstrip().startswith(b"<?xml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.svg", "r.parquet"]


def test_row_groups_do_not_follow_the_chunks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """More runs than a row group: uninterrupted with the default chunks, and interrupted
    then resumed with other chunk sizes, give the same bytes (docs/studies.md)."""
    import pyarrow.parquet as pq

    from lfsmc.sweep.storage import ROW_GROUP

    spec = {
        "sweep": {"base": Scenario.paper().with_value("sim.t_final", 0.05), "samples": 3100},
        "random": {"follower.pose[1]": {"uniform": [-0.5, -0.3]}},
    }
    whole = tmp_path / "whole.parquet"
    sweep(spec, out=whole)
    groups = [pq.ParquetFile(whole).metadata.row_group(i).num_rows for i in range(pq.ParquetFile(whole).num_row_groups)]
    assert groups == [ROW_GROUP, 3100 - ROW_GROUP]
    real = lfsmc._lfsmc.run_batch
    calls = {"n": 0}

    def second_call_stopped(base_json, keys, values, seeds, threads=0):
        calls["n"] += 1
        m, r, k, msg, _ = real(base_json, keys, values, seeds, threads)
        return (m[:123], r[:123], k[:123], msg[:123], True) if calls["n"] == 2 else (m, r, k, msg, False)

    monkeypatch.setattr(lfsmc._lfsmc, "run_batch", second_call_stopped)
    cut = tmp_path / "cut.parquet"
    with pytest.raises(KeyboardInterrupt):
        sweep(spec, out=cut, chunk_size=777)
    monkeypatch.undo()
    sweep(spec, out=cut, resume=True, chunk_size=1000, workers=1)
    assert cut.read_bytes() == whole.read_bytes()


def test_the_readers_refusals_are_the_clis_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, run_file: Any
) -> None:
    from lfsmc.cli import main

    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "empty.csv").write_bytes(b"")
    (tmp_path / "cut.npz").write_bytes(run_file[0].read_bytes()[:3000])
    for args, needle in (
        (["plot", tmp_path / "empty.npz", "--out", tmp_path / "f"], "empty.npz: cannot read the run file"),
        (["plot", tmp_path / "cut.npz", "--out", tmp_path / "f"], "cut.npz: cannot read the run file"),
        (["plot-sweep", tmp_path / "empty.csv", "--x", "d0", "--out", tmp_path / "f.png"], "empty.csv: is empty"),
        (["plot-sweep", tmp_path / "empty.csv", "--x", "d0", "--out", tmp_path / "f.nope"], "suffix"),
    ):
        assert main([str(a) for a in args]) == 2
        err = capsys.readouterr().err
        assert err.startswith("lfsmc: error: ") and err.count("\n") == 1 and needle in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.npz", "empty.csv", "empty.npz"]
