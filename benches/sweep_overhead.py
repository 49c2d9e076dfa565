"""What the sweep layer costs: ``lfsmc sweep`` end to end against the batch engine alone.

    python benches/sweep_overhead.py                # 8,000 runs, best of 3
    python benches/sweep_overhead.py --runs 2000 --reps 2

The sweep is the paper scenario (kinematic plant, exact sensing, 60 s = 12,001 samples a
run, metrics only) over a grid of four follower gains ``follower.lambda[0]`` with repeats,
``--runs`` runs in all. Two measurements, on every core:

- **engine alone**: ``_lfsmc.run_batch`` on the sweep's inputs (keys, values and seeds of
  every run, prepared beforehand), in one call;
- **lfsmc sweep**: the CLI in this process, ``lfsmc sweep FILE --out RESULTS.parquet``:
  the sweep file, chunks, seeds, the table, the parquet parts (each fsynced), the final
  file; everything but the interpreter's start.

They alternate (engine, sweep, engine, ...) so that a busy machine slows both alike, and the
best of ``--reps`` of each is reported, with the ratio (the target: the sweep within 10% of
the engine). Also the CPU time of this process (every thread) per run, which another
program on the machine disturbs less than the wall time. Not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

GAINS = (1.5, 2.0, 2.5, 3.0)


def sweep_file(folder: Path, runs: int) -> Path:
    path = folder / "overhead.toml"
    path.write_text(
        "[sweep]\n"
        'base = "paper"\n'
        "seed = 1\n"
        f"repeats = {max(1, runs // len(GAINS))}\n"
        "[grid]\n"
        f'"follower.lambda[0]" = [{", ".join(map(str, GAINS))}]\n'
    )
    return path


def _timed(fn: Callable[[], Any]) -> tuple[float, float, Any]:
    """(wall seconds, CPU seconds of the whole process, fn's result)."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - wall, time.process_time() - cpu, out


def engine_seconds(path: Path) -> tuple[float, float, int]:
    """One run_batch call over every run of the sweep (inputs prepared before the clock):
    wall and CPU seconds, and the number of runs."""
    from lfsmc import _lfsmc
    from lfsmc.sweep import load_sweep
    from lfsmc.sweep.engine import ChunkInputs

    spec = load_sweep(path)
    inputs = ChunkInputs(spec, 0, spec.n_runs)
    base = spec.base.core
    wall, cpu, _ = _timed(lambda: _lfsmc.run_batch(base, inputs.keys, inputs.values, inputs.seeds, 0))
    return wall, cpu, spec.n_runs


def cli_seconds(path: Path, out: Path) -> tuple[float, float, str]:
    """``lfsmc sweep PATH --out OUT`` in this process: wall and CPU seconds, its summary line."""
    from lfsmc.cli import main

    out.unlink(missing_ok=True)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        wall, cpu, code = _timed(lambda: main(["sweep", str(path), "--out", str(out)]))
    if code != 0:
        raise SystemExit(f"lfsmc sweep exited with {code}")
    return wall, cpu, printed.getvalue().strip()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8000, help="runs of the sweep (default 8000)")
    parser.add_argument("--reps", type=int, default=3, help="repetitions of each measurement (default 3)")
    args = parser.parse_args()
    import lfsmc

    print(
        f"lfsmc {lfsmc.__version__}, Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores"
    )
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = sweep_file(folder, args.runs)
        cli_seconds(path, folder / "warm.parquet")  # imports, page cache
        engine, sweep, line = [], [], ""
        for _ in range(args.reps):
            *seconds, runs = engine_seconds(path)
            engine.append(seconds)
            *seconds, line = cli_seconds(path, folder / "results.parquet")
            sweep.append(seconds)
    engine_rate, sweep_rate = runs / min(w for w, _ in engine), runs / min(w for w, _ in sweep)
    engine_cpu, sweep_cpu = (1e6 * min(c for _, c in times) / runs for times in (engine, sweep))
    print(
        f"paper scenario, 60 s runs, {runs} runs (grid of {len(GAINS)} x {runs // len(GAINS)} repeats), "
        f"best of {args.reps}"
    )
    print(f"  engine alone (run_batch, one call):  {engine_rate:8.0f} runs/s, {engine_cpu:6.0f} us CPU a run")
    print(f"  lfsmc sweep, end to end:             {sweep_rate:8.0f} runs/s, {sweep_cpu:6.0f} us CPU a run")
    print(
        f"  the sweep's rate is {sweep_rate / engine_rate:.1%} of the engine's; its CPU a run "
        f"{sweep_cpu / engine_cpu:.1%}"
    )
    print(f"  its own summary: {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
