"""Tests of sweeps (``lfsmc.sweep``, ``lfsmc sweep``, ``lfsmc plot-sweep``).

What must hold (issue 4): the same table for any number of workers, any chunk size, an
executor or a Dask cluster; an interrupted sweep resumed equals an uninterrupted one and
recomputes nothing that finished; a failing run is a row; the progress bar appears only on
a terminal; bad sweep files fail with one line. The memory benchmark is
``benches/sweep_memory.py`` (not a test).

The sweeps here are short (t_final = 2 s, a few hundred runs) so the whole file runs in
well under a minute on two cores.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import lfsmc
from lfsmc import METRIC_NAMES, Scenario, ScenarioError, run_metrics
from lfsmc.cli import main
from lfsmc.sweep import STATUSES, SweepSpec, load_sweep, read_results, sweep
from lfsmc.sweep.executors import MAX_CHUNK, ChunkSizer, plan_chunks
from terminal import run_on_terminal

CLI = [sys.executable, "-m", "lfsmc.cli"]

SHORT_BASE = """
[sim]
t_final = 2.0
[measurement]
position_noise = 0.0005
"""

# string axis (separate bases), zipped gains with a set label, a whole-vector axis is
# inside the zipped table, random draws (one of them sometimes invalid), repeats (seeds)
SWEEP = """
[sweep]
base = "short.toml"
seed = 7
samples = 6
repeats = 2

[grid]
"formation.d_star" = [0.25, 0.35]
"reference.kind" = ["circle", "figure-eight"]

[grid.gains]
"follower.lambda" = [[2.0, 3.0], [4.0, 6.0]]
"follower.m" = [[0.01, 0.01], [0.1, 0.1]]

[random]
"follower.pose[0]" = { uniform = [-0.3, 0.4] }
"follower.pose[2]" = { normal = [1.5707963267948966, 0.5] }
"follower.beta[0]" = { uniform = [-2.0, 3.0] }
"sim.substeps" = { integers = [1, 2] }
"""


@pytest.fixture
def sweep_file(tmp_path: Path) -> Path:
    (tmp_path / "short.toml").write_text(SHORT_BASE)
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    return path


@pytest.fixture
def reference(sweep_file: Path) -> pd.DataFrame:
    return sweep(sweep_file, workers=1)


def cli(*args: str, cwd: Path | None = None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*CLI, *map(str, args)], capture_output=True, text=True, timeout=120, cwd=cwd, check=False, **kw
    )


# -------------------------------------------------------------------------- the table


def test_table_shape_columns_and_statuses(sweep_file: Path, reference: pd.DataFrame) -> None:
    spec = load_sweep(sweep_file)
    assert spec.n_runs == 2 * 2 * 2 * 6 * 2 == len(reference)
    assert reference.index.name == "run"
    assert list(reference.index) == list(range(spec.n_runs))
    swept = [
        "formation.d_star",
        "reference.kind",
        "gains",
        "follower.lambda[0]",
        "follower.lambda[1]",
        "follower.m[0]",
        "follower.m[1]",
        "follower.pose[0]",
        "follower.pose[2]",
        "follower.beta[0]",
        "sim.substeps",
    ]
    assert list(reference.columns) == [
        "seed",
        *swept,
        "d0",
        "alpha0",
        *METRIC_NAMES,
        "status",
        "singular_engaged",
        "front_points_close",
        "saturated",
        "message",
    ]
    assert reference["seed"].dtype == np.uint64
    assert reference["sim.substeps"].dtype == np.int64 and reference["gains"].dtype == np.int64
    assert set(reference["status"]) <= set(STATUSES)
    assert set(reference["gains"]) == {0, 1}
    # zipped keys vary together
    assert set(zip(reference["gains"], reference["follower.lambda[0]"], reference["follower.m[0]"])) == {
        (0, 2.0, 0.01),
        (1, 4.0, 0.1),
    }
    # the flags follow from the metrics as documented
    ran = reference["status"] != "invalid"
    assert (reference["singular_engaged"] == (reference["singular_samples"] > 0)).all()
    assert (reference["front_points_close"] == (reference["min_d"] < 0.11)).all()
    assert (reference.loc[ran, "collision"] == (reference.loc[ran, "min_pair_distance"] < 0.2)).all()
    assert (reference.loc[ran, "converged"] == (reference.loc[ran, "status"] == "converged")).all()
    # seeds: SeedSequence([sweep seed, run index])
    for run in (0, 5, 77):
        want = np.random.SeedSequence([7, run]).generate_state(1, np.uint64)[0]
        assert reference.loc[run, "seed"] == want
    # a draw is shared by every grid point and repeat (common random numbers)
    draw0 = reference.loc[reference.index % 12 < 2, "follower.pose[0]"]
    assert draw0.nunique() == 1


def test_a_failing_run_is_a_row(reference: pd.DataFrame) -> None:
    bad = reference[reference["status"] == "invalid"]
    assert 0 < len(bad) < len(reference)  # beta[0] is drawn from [-2, 3]
    assert (bad["follower.beta[0]"] <= 0).all()
    assert bad["message"].str.startswith("follower.beta[0]: must be > 0").all()
    assert bad[list(METRIC_NAMES)].isna().all().all()
    good = reference[reference["status"] != "invalid"]
    assert (good["message"] == "").all() and good["rms_e_d"].notna().all()


def test_an_invalid_combination_of_bases_is_rows(tmp_path: Path) -> None:
    # each value is valid alone; wheels with stall_current 1.0 and free_current 2.0 is not
    (tmp_path / "s.toml").write_text("""
[sweep]
[grid.motor]
"plant.kind" = ["wheels", "wheels"]
"plant.stall_current" = [5.5, 1.0]
[grid.load]
"follower.law" = ["paper", "paper"]
"plant.free_current" = [0.2, 2.0]
[grid]
"sim.t_final" = [0.5, 1.0]
""")
    df = sweep(tmp_path / "s.toml")
    assert len(df) == 8
    bad = df[(df["motor"] == 1) & (df["load"] == 1)]
    assert len(bad) == 2 and (bad["status"] == "invalid").all()
    assert bad["message"].str.contains("stall_current").all()
    assert (df.drop(bad.index)["status"] != "invalid").all()


def test_any_run_is_computable_alone(sweep_file: Path, reference: pd.DataFrame) -> None:
    spec = load_sweep(sweep_file)
    for run in (0, 13, 50, 95):
        row = reference.loc[run]
        if row["status"] == "invalid":
            with pytest.raises(ScenarioError, match="beta"):
                spec.scenario(run)
            continue
        s = spec.scenario(run)
        assert s.sim.seed == row["seed"] and s.reference.kind == row["reference.kind"]
        metrics, stop = run_metrics(s)
        assert stop is None
        for name in METRIC_NAMES:
            np.testing.assert_equal(float(metrics[name]), row[name], err_msg=name)


IDEAL_SWEEP = """
[sweep]
base = "paper"
seed = 11
samples = 10
[grid]
"sim.t_final" = [3.0]
"reference.kind" = ["circle", "figure-eight"]
[random]
"follower.pose[0]" = { uniform = [-0.6, 0.6] }
"follower.pose[1]" = { uniform = [-0.6, 0.6] }
"follower.pose[2]" = { uniform = [-3.0, 3.0] }
"""


def test_relative_draws_offset_the_referenced_value(tmp_path: Path) -> None:
    path = tmp_path / "rel.toml"
    path.write_text("""
[sweep]
base = "paper"
seed = 5
samples = 40
[grid]
"sim.t_final" = [0.05]
"leader.pose[2]" = [0.5, 2.0]
[random]
"leader.pose[0]" = { uniform = [-0.7, 0.7] }
"follower.pose[0]" = { uniform = [-0.5, 0.5], relative_to = "leader.pose[0]" }
"follower.pose[2]" = { uniform = [-1.0, 1.0], relative_to = "leader.pose[2]" }
"follower.pose[1]" = { normal = [0.0, 0.1], relative_to = "leader.pose[1]" }
""")
    table = sweep(path, workers=1)
    dx = table["follower.pose[0]"] - table["leader.pose[0]"]
    dth = table["follower.pose[2]"] - table["leader.pose[2]"]
    assert dx.between(-0.5, 0.5).all() and dx.std() > 0.1
    assert dth.between(-1.0, 1.0).all() and dth.std() > 0.2
    # a base-scenario reference: leader.pose[1] is not swept, -0.2 in the paper scenario
    assert abs(table["follower.pose[1]"].mean() - (-0.2)) < 0.05
    spec = load_sweep(path)
    for run in (0, 17, 79):
        s = spec.scenario(run)
        assert s.follower.pose[0] == table.loc[run, "follower.pose[0]"]
        assert s.follower.pose[2] == table.loc[run, "follower.pose[2]"]


@pytest.mark.parametrize(
    ("entry", "needle"),
    [
        ('"follower.pose[0]" = { uniform = [0, 1], relative_to = "leader.pose" }', "must name one number"),
        ('"follower.pose[0]" = { uniform = [0, 1], relative_to = "leader.pose[7]" }', "out of range"),
        ('"follower.pose[0]" = { uniform = [0, 1], relative_to = "follower.pose[0]" }', "cannot be the key itself"),
        (
            '"follower.pose[0]" = { uniform = [0, 1], relative_to = "leader.pose[0]" }\n'
            '"leader.pose[0]" = { uniform = [0, 1] }',
            "must come before it",
        ),
        ('"follower.pose[0]" = { uniform = [0, 1], relative_to = 3 }', "relative_to must be a dotted"),
    ],
)
def test_bad_relative_draws_fail_with_one_line(tmp_path: Path, entry: str, needle: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(f"[sweep]\nsamples = 2\n[random]\n{entry}\n")
    with pytest.raises(ScenarioError, match=needle) as info:
        load_sweep(path)
    assert "\n" not in str(info.value)


def test_columns_swept_together_make_no_panels_of_their_own() -> None:
    from lfsmc.plot.sweep import _facets as _sweep_facets

    # a sweep table's layout: the swept columns stand between seed and d0
    frame = pd.DataFrame(
        {
            "seed": np.arange(8),
            "follower.law": ["paper", "robust"] * 4,
            "leader.law": ["paper", "robust"] * 4,  # zipped with follower.law
            "plant.kind": ["kinematic"] * 4 + ["wheels"] * 4,
            "d0": np.full(8, 0.3),
            "alpha0": np.linspace(-3, 3, 8),
        }
    )
    # over follower.law: leader.law is determined by it; plant.kind still splits the panels
    titles = [t for t, _ in _sweep_facets(frame, {"follower.law"})]
    assert len(titles) == 2 and all("leader.law" not in t for t in titles)
    # over a continuous axis every string column splits
    assert len(_sweep_facets(frame, {"alpha0"})) == 4


def test_lock_step_runs_equal_runs_done_one_by_one(tmp_path: Path) -> None:
    # ideal runs go through the engine's four-lane lock-step path in groups of four; a
    # chunk of one run cannot form a group and goes scalar: the tables must be identical,
    # and equal to each run's own run_metrics, bit for bit
    path = tmp_path / "ideal.toml"
    path.write_text(IDEAL_SWEEP)
    grouped = sweep(path, workers=2)
    alone = sweep(path, workers=1, chunk_size=1)
    pd.testing.assert_frame_equal(grouped, alone, check_exact=True)
    spec = load_sweep(path)
    for run in range(len(grouped)):
        metrics, _ = run_metrics(spec.scenario(run))
        for name in METRIC_NAMES:
            np.testing.assert_equal(float(metrics[name]), grouped.loc[run, name], err_msg=f"run {run}: {name}")
    assert grouped["singular_engaged"].any(), "no run met the singular set: the damped branch is untested"


START_DRAWS = """
[sweep]
base = "base.toml"
seed = 5
samples = 16
[random]
"robot.l" = {{ uniform = [0.05, 0.2] }}
"{leader}.pose[2]" = {{ uniform = [-40.0, 40.0] }}
"{follower}.pose[0]" = {{ uniform = [-0.8, 0.8] }}
"{follower}.pose[1]" = {{ uniform = [-0.8, 0.8] }}
"{follower}.pose[2]" = {{ uniform = [-40.0, 40.0] }}
"""


@pytest.mark.parametrize("formation", [False, True])
def test_d0_and_alpha0_are_each_runs_first_sample_bit_for_bit(tmp_path: Path, formation: bool) -> None:
    """The table's (d0, alpha0) are the relative state of the run's start exactly as its
    record's d[0], alpha[0] (the core computes both): for the pair, and for a formation's
    root and first follower; headings of many turns, noisy sensing (d is the true one)."""
    base = "[sim]\nt_final = 0.02\n[measurement]\nposition_noise = 0.001\n"
    if formation:
        from wedge import WEDGE_ROBOTS

        base += WEDGE_ROBOTS
    (tmp_path / "base.toml").write_text(base)
    path = tmp_path / "starts.toml"
    who = ("robots.lead", "robots.f1") if formation else ("leader", "follower")
    path.write_text(START_DRAWS.format(leader=who[0], follower=who[1]))
    table = sweep(path, workers=1)
    spec = load_sweep(path)
    first = []
    for run in table.index:
        record = lfsmc.simulate(spec.scenario(run))
        first.append(
            (record.robots.d[0, 1], record.robots.alpha[0, 1]) if formation else (record.d[0], record.alpha[0])
        )
    d0, alpha0 = np.array(first).T
    np.testing.assert_array_equal(table["d0"].to_numpy().view(np.uint64), d0.view(np.uint64))
    np.testing.assert_array_equal(table["alpha0"].to_numpy().view(np.uint64), alpha0.view(np.uint64))


@pytest.mark.parametrize(("workers", "chunk_size"), [(2, None), (1, 1), (2, 7), (2, 1000)])
def test_workers_and_chunk_sizes_do_not_change_the_table(
    sweep_file: Path, reference: pd.DataFrame, workers: int, chunk_size: int | None
) -> None:
    pd.testing.assert_frame_equal(sweep(sweep_file, workers=workers, chunk_size=chunk_size), reference)


def test_an_executor_gives_the_same_table(sweep_file: Path, reference: pd.DataFrame) -> None:
    with ThreadPoolExecutor(2) as pool:
        pd.testing.assert_frame_equal(sweep(sweep_file, executor=pool, chunk_size=5), reference)


def test_the_dask_path_equals_the_local_path(sweep_file: Path, reference: pd.DataFrame, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with (
        # ":0", a free port: None does not turn the dashboard off (dask/distributed#8136), and a
        # second cluster on the machine then warns that 8787 is taken (an error here)
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
        distributed.Client(cluster) as client,
    ):
        pd.testing.assert_frame_equal(sweep(sweep_file, executor=client, chunk_size=11), reference)
        # the CLI's --scheduler: the same file as a local run
        out = tmp_path / "dask.parquet"
        code = main(["sweep", str(sweep_file), "--out", str(out), "--scheduler", cluster.scheduler_address])
        assert code == 0
        pd.testing.assert_frame_equal(read_results(out), reference)


def test_a_dict_and_a_spec_work_like_a_file(tmp_path: Path) -> None:
    table = {
        "sweep": {"base": Scenario.paper().with_value("sim.t_final", 1.0), "seed": 3},
        "grid": {"formation.d_star": [0.2, 0.3], "follower.law": ["paper"]},
    }
    df = sweep(table)
    assert list(df["formation.d_star"]) == [0.2, 0.3] and set(df["status"]) <= set(STATUSES)
    pd.testing.assert_frame_equal(sweep(SweepSpec.from_dict(table)), df)


def test_chunks_cover_every_run_left_once_in_order_inside_groups(sweep_file: Path) -> None:
    spec = load_sweep(sweep_file)  # 2 groups (reference.kind) of 48 runs
    done = [(3, 10), (50, 60)]
    sizes = iter([4, 100, 7, 1, 1000, 5])
    chunks = list(plan_chunks(spec, done, lambda group: next(sizes)))
    assert chunks == [(0, 3), (10, 48), (48, 50), (60, 61), (61, 96)]  # cut at the group edge (48)
    covered = sorted(r for a, b in chunks + done for r in range(a, b))
    assert covered == list(range(spec.n_runs))


def test_local_chunks_aim_at_a_second_of_engine_time_per_group() -> None:
    sizer = ChunkSizer(threads=2, chunk_size=None)
    assert sizer(0) == 256 and sizer(1) == 256  # a group's first chunk: 128 runs a thread
    sizer.record(0, 256, 0.128)  # 2,000 runs/s
    assert sizer(0) == 2000 and sizer(1) == 256  # each group by its own rate
    sizer.record(1, 256, 0.0001)  # very short runs: at most MAX_CHUNK a chunk
    assert sizer(1) == MAX_CHUNK
    sizer.record(0, 10, 100.0)  # very long runs: never less than one
    assert sizer(0) == 1
    assert ChunkSizer(threads=2, chunk_size=7)(0) == 7  # --chunk-size wins


# ----------------------------------------------------------------- files and resuming


def test_file_outputs_parquet_and_csv(sweep_file: Path, reference: pd.DataFrame, tmp_path: Path) -> None:
    out = tmp_path / "r.parquet"
    pd.testing.assert_frame_equal(sweep(sweep_file, out=out, chunk_size=9), reference)
    pd.testing.assert_frame_equal(read_results(out), reference)
    assert not (tmp_path / "r.parquet.parts").exists()
    csv = tmp_path / "r.csv"
    pd.testing.assert_frame_equal(sweep(sweep_file, out=csv), reference)
    back = read_results(csv)
    pd.testing.assert_frame_equal(back, reference, check_dtype=False)
    assert csv.read_text().startswith("run,seed,formation.d_star,")


def _interrupting(real, after_calls: int):
    """A stand-in for run_batch that, at call number ``after_calls``, does what Ctrl-C does
    inside the engine: returns the runs finished so far and interrupted=True."""
    calls = {"n": 0, "runs": 0}

    def run_batch(base, keys, values, seeds, threads=0):
        calls["n"] += 1
        if calls["n"] == after_calls:
            half = max(1, len(seeds) // 2)
            m, r, k, msg, _ = real(base, keys, values[:half], seeds[:half], threads)
            calls["runs"] += half
            return m, r, k, msg, True
        calls["runs"] += len(seeds)
        return real(base, keys, values, seeds, threads)

    return run_batch, calls


def test_interrupt_and_resume_equals_uninterrupted(
    sweep_file: Path, reference: pd.DataFrame, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = lfsmc._lfsmc.run_batch
    out = tmp_path / "r.parquet"
    fake, calls = _interrupting(real, after_calls=4)
    monkeypatch.setattr(lfsmc._lfsmc, "run_batch", fake)
    with pytest.raises(KeyboardInterrupt):
        sweep(out=out, spec=sweep_file, chunk_size=10)
    parts = tmp_path / "r.parquet.parts"
    saved = sorted(p.name for p in parts.glob("runs-*.parquet"))
    assert not out.exists()
    # three whole chunks and the first half of the fourth (the interrupted one is kept)
    assert saved[:3] == [f"runs-{a:012d}-{a + 10:012d}.parquet" for a in (0, 10, 20)]
    assert saved[3] == f"runs-{30:012d}-{35:012d}.parquet" and len(saved) == 4
    assert calls["runs"] == 35

    # a plain rerun refuses to overwrite unfinished work
    with pytest.raises(ScenarioError, match="--resume"):
        sweep(sweep_file, out=out)

    counting, calls = _interrupting(real, after_calls=-1)
    monkeypatch.setattr(lfsmc._lfsmc, "run_batch", counting)
    resumed = sweep(sweep_file, out=out, resume=True, chunk_size=13, workers=2)
    assert calls["runs"] == len(reference) - 35  # nothing that finished is recomputed
    pd.testing.assert_frame_equal(resumed, reference)
    assert not parts.exists()
    pd.testing.assert_frame_equal(read_results(out), reference)

    # resuming a finished parquet computes nothing
    calls["runs"] = 0
    pd.testing.assert_frame_equal(sweep(sweep_file, out=out, resume=True), reference)
    assert calls["runs"] == 0


def test_resume_refuses_a_changed_sweep(sweep_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake, _ = _interrupting(lfsmc._lfsmc.run_batch, after_calls=2)
    monkeypatch.setattr(lfsmc._lfsmc, "run_batch", fake)
    out = tmp_path / "r.parquet"
    with pytest.raises(KeyboardInterrupt):
        sweep(sweep_file, out=out, chunk_size=10)
    sweep_file.write_text(SWEEP.replace("seed = 7", "seed = 8"))
    with pytest.raises(ScenarioError, match="different sweep"):
        sweep(sweep_file, out=out, resume=True)
    # and the base scenario is part of the sweep
    sweep_file.write_text(SWEEP)
    (tmp_path / "short.toml").write_text(SHORT_BASE.replace("2.0", "2.5"))
    with pytest.raises(ScenarioError, match="different sweep"):
        sweep(sweep_file, out=out, resume=True)


# The CLI, with Ctrl-C deliverable even where this test runs as a shell's background job
# (which starts with SIGINT ignored, and Python then keeps it ignored).
CLI_WITH_SIGINT = [
    sys.executable,
    "-c",
    (
        "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
        "sys.argv[0] = 'lfsmc'; runpy.run_module('lfsmc.cli', run_name='__main__')"
    ),
]


def test_ctrl_c_on_the_cli_stops_fast_keeps_chunks_and_resumes(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text("""
[sweep]
seed = 2
samples = 1500
[grid]
"sim.t_final" = [20.0]
[random]
"follower.pose[0]" = { uniform = [-0.4, 0.4] }
""")
    out = tmp_path / "r.parquet"
    parts = tmp_path / "r.parquet.parts"
    proc = subprocess.Popen(
        [*CLI_WITH_SIGINT, "sweep", "s.toml", "--out", "r.parquet", "--chunk-size", "50", "--workers", "2"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while not list(parts.glob("runs-*.parquet")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    sent = time.monotonic()
    _, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - sent < 3.0  # stops within about a second
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and stderr.count("\n") == 1 and "--resume" in stderr, stderr
    assert not out.exists() and list(parts.glob("runs-*.parquet"))
    done = cli("sweep", "s.toml", "--out", "r.parquet", "--resume", "--chunk-size", "333", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    pd.testing.assert_frame_equal(read_results(out), sweep(tmp_path / "s.toml"))


# ---------------------------------------------------------------------------- the CLI


def test_no_progress_display_when_not_a_terminal(sweep_file: Path, tmp_path: Path) -> None:
    proc = cli("sweep", sweep_file, "--out", tmp_path / "r.parquet")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert proc.stdout.startswith(f"wrote {tmp_path / 'r.parquet'}: 96 runs (") and proc.stdout.count("\n") == 1


@pytest.mark.skipif(sys.platform == "win32", reason="needs a pseudo-terminal")
def test_progress_display_on_a_terminal(sweep_file: Path, tmp_path: Path) -> None:
    code, text = run_on_terminal(
        [*CLI, "sweep", str(sweep_file), "--out", str(tmp_path / "r.parquet"), "--chunk-size", "8"]
    )
    assert code == 0
    assert "runs/s" in text and "96/96" in text, text


BAD_SWEEPS = [
    (
        '[sweep]\nbase = "paper"\nsamples = 3\n[random]\n"follower.pose[0]" = { uniform = [0.5, -0.5] }',
        "low must be <= high",
    ),
    ("[sweep]\nsamples = -1", "sweep.samples: must be an integer >= 1"),
    ("[sweep]\nrepeats = 0", "sweep.repeats: must be an integer >= 1"),
    ("[sweep]\nseed = -3", "sweep.seed"),
    ("[sweep]\nbogus = 1", 'sweep: unknown key "bogus"'),
    ("[sweeps]\n", 'unknown section "sweeps"'),
    ('[grid]\n"follower.lambda[5]" = [1.0]', "component index out of range"),
    ('[grid]\n"follower.lamda[0]" = [1.0]', "names no scenario field"),
    ('[grid]\n"formation.d_star" = []', "non-empty list"),
    ('[grid]\n"formation.d_star" = [0.3, -1.0]', "formation.d_star: must be > 0"),
    ('[grid]\n"follower.law" = ["paper", "fast"]', "follower.law: must be one of"),
    ('[grid]\n"sim.seed" = [1, 2]', '"sim.seed": cannot be swept'),
    ("[grid]\nformation.d_star = [0.3]", "write dotted keys in quotes"),
    ('[grid.g]\n"follower.m" = [[0.1, 0.1]]\n"follower.beta" = [[1.0, 1.0], [2.0, 2.0]]', "same number of values"),
    (
        '[grid]\n"follower.pose[0]" = [0.0]\n[random]\n"follower.pose[0]" = { uniform = [0, 1] }\n[sweep]\nsamples = 2',
        "swept twice",
    ),
    ('[random]\n"follower.pose[0]" = { uniform = [0, 1] }', "sweep.samples: required"),
    ('[sweep]\nsamples = 2\n[random]\n"follower.pose" = { uniform = [0, 1] }', "pick a component"),
    ('[sweep]\nsamples = 2\n[random]\n"follower.pose[0]" = { gauss = [0, 1] }', "unknown distribution"),
    ('[sweep]\nsamples = 2\n[random]\n"sim.substeps" = { uniform = [1, 2] }', "integers = [low, high]"),
    ('[sweep]\nsamples = 2\n[random]\n"follower.law" = { uniform = [1, 2] }', "put it in [grid]"),
    (
        '[sweep]\nsamples = 2\n[random]\n"follower.feedforward" = { uniform = [0, 1] }',
        "takes true or false; put it in [grid]",
    ),
    ('[grid]\n"follower.feedforward" = [false, 1]', "follower.feedforward: must be true or false (got 1)"),
    ('[sweep]\nsamples = 2\n[random]\n"follower.m[0]" = { normal = [0, -1] }', "std must be >= 0"),
    ('[sweep]\nbase = "nowhere.toml"', "no such scenario file"),
    (
        '[sweep]\nsamples = 100000\nrepeats = 10000\n[random]\n"follower.pose[0]" = { uniform = [0, 1] }',
        "would not fit its output",
    ),
    ("[sweep\n", "invalid TOML"),
]


@pytest.mark.parametrize(("text", "needle"), BAD_SWEEPS)
def test_bad_sweep_files_fail_with_one_line(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_sweep(path)
    message = str(info.value)
    assert needle in message and "\n" not in message, message


def test_the_cli_prints_bad_input_as_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(BAD_SWEEPS[0][0])
    for args in (
        ["sweep", path, "--out", tmp_path / "r.parquet"],
        ["sweep", tmp_path / "missing.toml", "--out", tmp_path / "r.parquet"],
        ["sweep", path, "--out", tmp_path / "r.txt"],
    ):
        proc = cli(*args)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert proc.stderr.startswith("lfsmc: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    (tmp_path / "ok.toml").write_text('[grid]\n"sim.t_final" = [0.5]')
    proc = cli("sweep", tmp_path / "ok.toml", "--out", tmp_path / "r.txt")
    assert proc.returncode == 2 and ".parquet or .csv" in proc.stderr
    proc = cli("sweep", tmp_path / "ok.toml", "--out", tmp_path / "r.csv", "--workers", "0")
    assert proc.returncode == 2 and "--workers: must be an integer >= 1" in proc.stderr


def test_plot_sweep(sweep_file: Path, tmp_path: Path) -> None:
    from lfsmc.plot import plot_sweep_file

    out = tmp_path / "r.parquet"
    sweep(sweep_file, out=out)
    png = tmp_path / "f.png"
    for kw in (
        {"x": "formation.d_star", "y": "gains"},  # a heatmap, one panel per reference.kind
        {"x": "alpha0", "y": "d0", "metric": "collision"},  # binned axes, the singular bearings
        {"x": "gains", "metric": "rms_e_d"},  # box plots
        {"x": "formation.d_star", "metric": "status=invalid"},  # a rate over one key: bars
    ):
        assert plot_sweep_file(out, out=png, **kw) == png
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        png.unlink()
    with pytest.raises(ScenarioError, match="not a column"):
        plot_sweep_file(out, x="nope", out=png)
    proc = cli("plot-sweep", out, "--x", "gains", "--y", "formation.d_star", "--out", png)
    assert proc.returncode == 0 and proc.stdout.strip() == str(png), proc.stderr
    proc = cli("plot-sweep", out, "--x", "gains", "--metric", "nonsense", "--out", tmp_path / "g.png")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "nonsense" in proc.stderr


BOOL_SWEEP = """
[sweep]
base = "paper"
seed = 3
samples = 2
[grid]
"formation.d_star" = [0.25, 0.35]
"follower.feedforward" = [false, true]
[grid.ff]
"leader.feedforward" = [false, true]
"leader.m" = [[0.01, 0.01], [0.02, 0.02]]
[random]
"follower.pose[0]" = { uniform = [0.0, 0.2] }
"""


def test_bool_grid_axes_are_separate_bases_like_strings(tmp_path: Path) -> None:
    # a bool is an int to Python: swept like one, it reached the engine as 0.0 / 1.0, which
    # the scenario refuses, and every run was "invalid"
    path = tmp_path / "bool.toml"
    path.write_text(BOOL_SWEEP.replace('base = "paper"', 'base = "short.toml"'))
    (tmp_path / "short.toml").write_text("[sim]\nt_final = 2.0\n")
    spec = load_sweep(path)
    assert [a.name for a in spec.group_axes] == ["follower.feedforward", "ff"]
    assert spec.batch_keys == ("formation.d_star", "follower.pose[0]")  # numbers only
    table = sweep(path, workers=1)
    assert len(table) == 16 and set(table["status"]) <= {"converged", "not-converged"}
    assert table["follower.feedforward"].dtype == bool and table["leader.feedforward"].dtype == bool
    # group axes first, in file order; each group's runs contiguous
    assert table["follower.feedforward"].tolist() == [False] * 8 + [True] * 8
    assert table["ff"].tolist() == ([0] * 4 + [1] * 4) * 2
    assert table["leader.feedforward"].tolist() == ([False] * 4 + [True] * 4) * 2
    for run in (0, 5, 10, 15):
        s = spec.scenario(run)
        row = table.loc[run]
        assert s.follower.feedforward is bool(row["follower.feedforward"])
        assert s.leader.feedforward is bool(row["leader.feedforward"])
        metrics, _ = run_metrics(s)
        for name in METRIC_NAMES:
            np.testing.assert_equal(float(metrics[name]), row[name], err_msg=name)
    # feed-forward changes the runs: the same draws and grid point, another result
    assert table.loc[0, "rms_e_d"] != table.loc[8, "rms_e_d"]
    # and the table reads back with its bools
    out = tmp_path / "bool.parquet"
    sweep(path, out=out, workers=1)
    back = read_results(out)
    assert back["follower.feedforward"].dtype == bool
    pd.testing.assert_frame_equal(back, table)
