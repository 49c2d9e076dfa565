"""Every input bounded and checked before anything is written (arguments, sweep files, TOML
depth, addresses, paths), and numbers that cannot look better than they are (an empty tail
window is NaN; a heading at t = 0 is bounded)."""

from __future__ import annotations

import json
import math
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lfsmc
from in_process import cli
from lfsmc import Scenario, ScenarioError, SimulationResult
from lfsmc.cli import _ADDRESS, main
from lfsmc.scenario import MAX_HEADING
from lfsmc.sweep import SweepSpec, sweep

CLI = [sys.executable, "-m", "lfsmc.cli"]
FIXTURES_OK = [HealthCheck.function_scoped_fixture]


def nothing_written(folder: Path, *keep: str) -> None:
    assert sorted(p.name for p in folder.iterdir()) == sorted(keep)


def write_sweep(folder: Path, text: str) -> Path:
    path = folder / "s.toml"
    path.write_text(text)
    return path


# ------------------------------------------------------------------ the arguments


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--workers", "0"], "--workers: must be an integer >= 1 and < 1025 (got 0)"),
        (["--workers", "1025"], "--workers: must be an integer >= 1 and < 1025 (got 1025)"),
        (["--workers", str(2**32)], f"--workers: must be an integer >= 1 and < 1025 (got {2**32})"),
        (["--chunk-size", "0"], "--chunk-size: must be an integer >= 1 and < 2501 (got 0)"),
        (["--chunk-size", "100000"], "--chunk-size: must be an integer >= 1 and < 2501 (got 100000)"),
    ],
)
def test_sweep_arguments_are_bounded(
    tmp_path: Path, capsys: pytest.CaptureFixture, args: list[str], needle: str
) -> None:
    path = write_sweep(tmp_path, '[grid]\n"sim.t_final" = [0.5]\n')
    code, err = cli(capsys, "sweep", path, "--out", tmp_path / "r.parquet", *args)
    assert code == 2 and err == f"lfsmc: error: {needle}\n"
    nothing_written(tmp_path, "s.toml")
    with pytest.raises(ScenarioError, match=needle.replace("--", "").replace("-", "_").split(":")[0]):
        sweep(
            path,
            workers=int(args[1]) if args[0] == "--workers" else None,
            chunk_size=int(args[1]) if args[0] == "--chunk-size" else None,
        )


NOT_ADDRESSES = st.text(max_size=40).filter(lambda t: _ADDRESS.fullmatch(t) is None)


@settings(max_examples=50, suppress_health_check=FIXTURES_OK)
@given(address=NOT_ADDRESSES | st.sampled_from(["tcp://host", "http://h:1", "host:99999", "tcp://:80", "h :1"]))
def test_a_malformed_scheduler_address_is_refused_before_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture, address: str
) -> None:
    folder = tmp_path / f"a{time.monotonic_ns()}"
    folder.mkdir()
    path = write_sweep(folder, '[grid]\n"sim.t_final" = [0.5]\n')
    code = main(["sweep", str(path), "--out", str(folder / "r.parquet"), f"--scheduler={address}"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("lfsmc: error: --scheduler: ") and err.count("\n") == 1, err
    assert "must be HOST:PORT, tcp://HOST:PORT or tls://HOST:PORT" in err
    nothing_written(folder, "s.toml")


def test_a_scheduler_that_refuses_is_one_line_at_once(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    path = write_sweep(tmp_path, '[grid]\n"sim.t_final" = [0.5]\n')
    began = time.monotonic()
    code, err = cli(capsys, "sweep", path, "--out", tmp_path / "r.parquet", "--scheduler", f"tcp://127.0.0.1:{port}")
    assert (
        code == 1 and err == f"lfsmc: error: --scheduler tcp://127.0.0.1:{port}: cannot connect (Connection refused)\n"
    )
    assert time.monotonic() - began < 5.0
    nothing_written(tmp_path, "s.toml")


def test_a_port_that_never_answers_is_one_line_after_the_deadline(tmp_path: Path) -> None:
    """Dask alone waits forever for a handshake from a port that accepts and never speaks (and
    then fails in a destructor at exit); here, the deadline (shortened to 1 s) and one line."""
    path = write_sweep(tmp_path, '[grid]\n"sim.t_final" = [0.5]\n')
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(8)
        address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
        code = (
            "import sys, lfsmc.cli as c\nc.SCHEDULER_HANDSHAKE_SECONDS = 1.0\n"
            f"sys.exit(c.main(['sweep', {str(path)!r}, '--out', 'r.parquet', '--scheduler', {address!r}]))\n"
        )
        began = time.monotonic()
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 1 and time.monotonic() - began < 8.0, proc.stderr
    assert (
        proc.stderr
        == f"lfsmc: error: --scheduler {address}: not a Dask scheduler, or it did not answer (no handshake in 1 s)\n"
    )
    nothing_written(tmp_path, "s.toml")


BAD_BYTES = b"\xff\xfe-bad"


def test_a_non_utf8_output_path_is_refused_before_anything_runs(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, '[grid]\n"sim.t_final" = [0.5]\n')
    for args in (
        [b"simulate", b"paper", b"--out", BAD_BYTES + b".npz"],
        [b"sweep", os.fsencode(path), b"--out", BAD_BYTES + b".parquet"],
    ):
        proc = subprocess.run(
            [os.fsencode(sys.executable), b"-m", b"lfsmc.cli", *args], capture_output=True, timeout=120, cwd=tmp_path
        )
        err = proc.stderr.decode()
        assert proc.returncode == 2 and err.count("\n") == 1 and "Traceback" not in err, err
        assert err.startswith("lfsmc: error: --out: \\xff\\xfe-bad.") and "the path is not valid UTF-8" in err
    nothing_written(tmp_path, "s.toml")


def test_every_output_argument_is_checked_for_utf8(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = os.fsdecode(BAD_BYTES)
    run = tmp_path / "run.npz"
    lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 0.5)).save(run)
    for args in (
        ["reproduce", "--out", bad],
        ["plot", run, "--out", bad],
        ["plot-sweep", tmp_path / "none.parquet", "--x", "d0", "--out", bad + ".png"],
    ):
        code, err = cli(capsys, *args)
        assert code == 2 and "the path is not valid UTF-8" in err, err
    nothing_written(tmp_path, "run.npz")


def test_an_output_that_is_a_folder_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "out.npz").mkdir()
    code, err = cli(capsys, "simulate", "paper", "--out", tmp_path / "out.npz")
    assert code == 2 and "is a folder" in err


# ------------------------------------------------------------------- sweep files


@pytest.mark.parametrize(
    "entry, needle",
    [
        ("{ uniform = [-1e308, 1e308] }", "uniform: parameters must be within +-1e+300"),
        ("{ normal = [0.0, 1e308] }", "normal: parameters must be within +-1e+300"),
        ("{ loguniform = [1e-300, 1e301] }", "loguniform: parameters must be within +-1e+300"),
    ],
)
def test_distributions_whose_draws_overflow_are_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture, entry: str, needle: str
) -> None:
    path = write_sweep(tmp_path, f'[sweep]\nsamples = 3\n[random]\n"follower.pose[0]" = {entry}\n')
    code, err = cli(capsys, "sweep", path, "--out", tmp_path / "r.parquet")
    assert code == 2 and err.startswith('lfsmc: error: random: "follower.pose[0]": ') and needle in err, err
    nothing_written(tmp_path, "s.toml")


def test_integer_draws_are_exact_floats() -> None:
    with pytest.raises(ScenarioError, match=r"integers: must be an integer >= -9007199254740992"):
        SweepSpec.from_dict({"sweep": {"samples": 2}, "random": {"sim.substeps": {"integers": [1, 2**63 - 1]}}})


@settings(max_examples=30)
@given(digits=st.integers(10, 6000), zeros=st.booleans(), where=st.sampled_from(["grid", "random", "relative_to"]))
def test_an_index_of_many_digits_is_one_line(digits: int, zeros: bool, where: str) -> None:
    index = "0" * digits if zeros else "9" * digits
    key = f"follower.pose[{index}]"
    if where == "grid":
        table: dict[str, Any] = {"grid": {key: [0.1]}}
    elif where == "random":
        table = {"sweep": {"samples": 2}, "random": {key: {"uniform": [0, 1]}}}
    else:
        table = {"sweep": {"samples": 2}, "random": {"follower.pose[1]": {"uniform": [0, 1], "relative_to": key}}}
    with pytest.raises(ScenarioError) as info:
        SweepSpec.from_dict(table)
    message = str(info.value)
    assert "\n" not in message and "component index out of range" in message and len(message) < 300, message


NEST = st.sampled_from(["array", "inline", "table"])


def nested_toml(kind: str, depth: int) -> str:
    if kind == "array":
        return "a = " + "[" * depth + "]" * depth + "\n"
    if kind == "inline":
        return "a = " + "{b = " * (depth - 1) + "1" + "}" * (depth - 1) + "\n"
    return "[" + ".".join(["t"] * depth) + "]\n"


@settings(max_examples=40)
@given(kind=NEST, depth=st.integers(17, 3000))
def test_toml_nested_too_deep_is_one_line(kind: str, depth: int) -> None:
    text = nested_toml(kind, depth)
    for parse in (
        lambda: Scenario.from_toml_string(text, source="deep.toml"),
        lambda: SweepSpec.from_toml_string(text, source="deep.toml"),
    ):
        with pytest.raises(ScenarioError) as info:
            parse()
        assert str(info.value) == "deep.toml: invalid TOML: nested more than 16 deep"


def test_toml_nested_within_the_bound_reaches_the_usual_rules() -> None:
    with pytest.raises(ScenarioError, match='unknown section "a"'):
        Scenario.from_toml_string(nested_toml("array", 15), source="ok.toml")


def test_a_deep_file_on_the_command_line(tmp_path: Path) -> None:
    (tmp_path / "deep.toml").write_text(nested_toml("array", 5000))
    proc = subprocess.run(
        [*CLI, "simulate", "deep.toml", "--out", "x.npz"], capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert (proc.returncode, proc.stderr) == (2, "lfsmc: error: deep.toml: invalid TOML: nested more than 16 deep\n")


# ------------------------------------------------------------------------ headings


@pytest.mark.parametrize("theta", [MAX_HEADING, -MAX_HEADING, 3.0])
def test_a_heading_within_the_bound_is_a_scenario(theta: float) -> None:
    assert Scenario.paper().with_value("follower.pose[2]", theta).follower.pose[2] == theta


@pytest.mark.parametrize("who", ["leader", "follower"])
@pytest.mark.parametrize("theta", [math.nextafter(MAX_HEADING, math.inf), -2e6, 1e16])
def test_a_heading_beyond_the_bound_is_refused_on_every_python_path(who: str, theta: float) -> None:
    rule = rf"^{who}\.pose\[2\]: must be a heading with \|theta\| <= 1e\+06 rad \(headings are not wrapped\) \(got "
    pose = [0.5, -0.2, theta]
    section = {"leader": lfsmc.Leader, "follower": lfsmc.Follower}[who]
    for make in (
        lambda: section(pose=tuple(pose)),
        lambda: Scenario.from_dict({who: {"pose": pose}}),
        lambda: Scenario.paper().with_value(f"{who}.pose[2]", theta),
        lambda: Scenario.from_toml_string(f"[{who}]\npose = [0.5, -0.2, {theta!r}]\n"),
    ):
        with pytest.raises(ScenarioError, match=rule):
            make()
    with pytest.raises(ScenarioError, match=rf"grid: {rule[1:]}"):
        SweepSpec.from_dict({"grid": {f"{who}.pose[2]": [1.0, theta]}})


@pytest.mark.parametrize(
    "random, reach",
    [
        ({"follower.pose[2]": {"uniform": [0.0, 2e6]}}, "2e+06"),
        ({"follower.pose[2]": {"normal": [0.0, 2e5]}}, "2e+06"),
        (
            {
                "leader.pose[2]": {"uniform": [0.0, 9e5]},
                "follower.pose[2]": {"uniform": [-2e5, 2e5], "relative_to": "leader.pose[2]"},
            },
            "1.1e+06",
        ),
    ],
)
def test_drawn_headings_that_could_leave_the_bound_are_refused(random: dict[str, Any], reach: str) -> None:
    with pytest.raises(
        ScenarioError,
        match=rf"could reach \|theta\| = {re.escape(reach)} rad: a heading at t = 0 must stay within 1e\+06 rad",
    ):
        SweepSpec.from_dict({"sweep": {"samples": 2}, "random": random})
    SweepSpec.from_dict({"sweep": {"samples": 2}, "random": {"follower.pose[2]": {"normal": [3.1, 0.2]}}})


# ---------------------------------------------------------------- empty tail window


def meeting() -> Scenario:
    """The front points meet at t = 10 s, before the 60 s run's tail window (45 s)."""
    paper = Scenario.paper()
    x, y, theta = paper.follower.pose
    l = paper.robot.l
    return Scenario.from_dict(
        {
            "reference": {"omega": 0.0, "radius": 0.5, "center": [x + l * np.cos(theta) - 0.5, y + l * np.sin(theta)]},
            "leader": {"m": [0.0, 0.0]},
            "follower": {"beta": [1e-12, 1e-12], "lambda": [1e-12, 1e-12], "m": [0.0, 0.0]},
        }
    )


TAIL = ("rms_e_d", "rms_e_alpha", "rms_e_leader", "max_abs_e_d_tail", "max_abs_e_alpha_tail", "max_e_leader_tail")


def test_a_run_that_stopped_before_its_tail_has_nan_tail_metrics(tmp_path: Path) -> None:
    run = lfsmc.simulate(meeting())
    m = run.metrics()
    assert run.stop is not None and m["samples"] == 2000  # stopped at 10 s, the tail starts at 45 s
    assert all(m[name] is math.nan for name in TAIL)
    assert math.isfinite(m["final_e_d"]) and not m["converged"]
    assert lfsmc.run_metrics(meeting())[0] == m
    run.save(tmp_path / "run.npz")
    assert SimulationResult.load(tmp_path / "run.npz").metrics() == m
    with np.load(tmp_path / "run.npz") as npz:
        assert json.loads(str(npz["metrics_json"]))["rms_e_d"] == "nan"
    from lfsmc.reproduce import experiment_metrics

    out = experiment_metrics(run)
    assert all(out[name] is None for name in TAIL) and out["tail_mean_e_d"] is None
    json.dumps(out, allow_nan=False)


def test_a_sweep_table_has_null_tail_metrics_where_the_tail_is_empty(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    # t_final 60 s: stopped before the tail; 12 s: the tail (from 9 s) holds 200 samples
    table = sweep({"sweep": {"base": meeting()}, "grid": {"sim.t_final": [60.0, 12.0]}}, out=tmp_path / "r.parquet")
    assert table["rms_e_d"].isna().tolist() == [True, False]
    assert table.loc[1, "rms_e_d"] == pytest.approx(0.3, rel=1e-6)
    column = pq.read_table(tmp_path / "r.parquet", columns=["max_e_leader_tail"]).column(0)
    assert column.null_count == 1


def test_the_cli_prints_an_empty_tail_as_nan(tmp_path: Path) -> None:
    meeting().write_toml(tmp_path / "m.toml")
    proc = subprocess.run(
        [*CLI, "simulate", "m.toml", "--out", "m.npz"], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert proc.returncode == 3 and "rms_e_d=nan m" in proc.stdout
