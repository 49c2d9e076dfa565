"""Sweep benchmark: memory stays flat as runs and durations grow; throughput per core.

    python benches/sweep_memory.py            # full sizes (about 2 minutes on 2 cores)
    python benches/sweep_memory.py --quick    # small sizes, a smoke run

Memory: each case runs ``lfsmc sweep FILE --out RESULTS.parquet`` in a fresh Python process
(the CLI's own code path: chunks to ``RESULTS.parquet.parts/``, then streamed into the final
file) and reports that process's peak resident set size (``ru_maxrss``). Two series:

- runs grow (1,000 to 100,000 runs of 1 s each): the peak must not grow with the runs;
- durations grow (200 runs of 10 s to 1,000 s): the peak must not grow with the duration
  (the engine keeps per-run metrics, never records).

For contrast, ``lfsmc.sweep(...)`` *returns* the whole table as a DataFrame, which grows by
design (about 300 bytes a row); its peak is shown for the runs series too.

Throughput: the batch engine (``_lfsmc.run_batch``) on the paper scenario (kinematic plant,
60 s = 12,001 samples a run, metrics only), on 1 thread and on every core, in runs per second
per core; then the same for the experiment scenario (wheel-level plant), and the whole sweep
path (``lfsmc.sweep`` with chunks written to disk) on every core. The best of three
repetitions is reported. Not a test: nothing here is asserted except that the memory series
stay within a factor of 1.5 of their first value (exit status 1 otherwise).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CHILD = r"""
import json, resource, sys, time
mode, sweep_file, out = sys.argv[1:4]
t = time.perf_counter()
if mode == "cli":
    from lfsmc.cli import main
    code = main(["sweep", sweep_file, "--out", out])
    assert code == 0
else:
    import lfsmc
    frame = lfsmc.sweep(sweep_file)
    assert len(frame) > 0
seconds = time.perf_counter() - t
print(json.dumps({"maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "seconds": seconds}))
"""


def _sweep_file(folder: Path, runs: int, t_final: float) -> Path:
    path = folder / f"s_{runs}_{t_final:g}.toml"
    path.write_text(
        "[sweep]\n"
        "seed = 1\n"
        f"samples = {runs}\n"
        "[grid]\n"
        f'"sim.t_final" = [{t_final!r}]\n'
        "[random]\n"
        '"follower.pose[0]" = { uniform = [-0.3, 0.3] }\n'
        '"follower.pose[1]" = { uniform = [-0.6, -0.2] }\n'
    )
    return path


def _peak(mode: str, sweep_file: Path, folder: Path) -> dict:
    out = folder / f"{sweep_file.stem}_{mode}.parquet"
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(sweep_file), str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def memory(quick: bool) -> bool:
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        print("\nPeak RSS of one sweep process [MiB] (lfsmc sweep: parts on disk, streamed to the file)")
        runs_series = [500, 2_000, 8_000] if quick else [1_000, 10_000, 100_000]
        print(f"{'runs':>9} {'t_final':>8} {'lfsmc sweep':>12} {'lfsmc.sweep() -> DataFrame':>27} {'s':>7}")
        first = None
        for runs in runs_series:
            f = _sweep_file(folder, runs, 1.0)
            cli = _peak("cli", f, folder)
            api = _peak("api", f, folder)
            mib = cli["maxrss_kib"] / 1024
            first = first or mib
            ok &= mib <= 1.5 * first
            print(f"{runs:>9} {1.0:>8g} {mib:>12.0f} {api['maxrss_kib'] / 1024:>27.0f} {cli['seconds']:>7.1f}")
        first = None
        durations = [5.0, 50.0, 200.0] if quick else [10.0, 100.0, 1000.0]
        for t_final in durations:
            f = _sweep_file(folder, 50 if quick else 200, t_final)
            cli = _peak("cli", f, folder)
            mib = cli["maxrss_kib"] / 1024
            first = first or mib
            ok &= mib <= 1.5 * first
            print(f"{50 if quick else 200:>9} {t_final:>8g} {mib:>12.0f} {'':>27} {cli['seconds']:>7.1f}")
    print("memory flat:", "yes" if ok else "NO")
    return ok


def _best(fn, reps: int = 3) -> float:
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def throughput(quick: bool) -> None:
    import lfsmc
    from lfsmc import _lfsmc

    cores = os.cpu_count() or 1
    print(f"\nThroughput, runs per second per core ({platform.processor() or platform.machine()}, {cores} cores)")
    print(f"{'scenario':>12} {'what':>34} {'threads':>8} {'runs/s':>9} {'runs/s/core':>12}")
    for name, scenario in (("paper", lfsmc.Scenario.paper()), ("experiment", lfsmc.Scenario.experiment())):
        base = scenario.core
        for threads in sorted({1, cores}):
            n = (32 if quick else 128) * threads
            seeds = np.arange(n, dtype=np.uint64)
            values = np.zeros((n, 0))
            seconds = _best(lambda b=base, v=values, s=seeds, t=threads: _lfsmc.run_batch(b, [], v, s, t))
            rate = n / seconds
            print(
                f"{name:>12} {'batch engine (run_batch), 60 s runs':>34} {threads:>8} {rate:>9.0f} {rate / threads:>12.0f}"
            )
    n = 500 if quick else 4000
    spec = {"sweep": {"seed": 1, "samples": n}, "random": {"follower.pose[0]": {"uniform": [-0.3, 0.3]}}}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.parquet"

        def run() -> None:
            if out.exists():
                out.unlink()
            lfsmc.sweep(spec, out=out)

        seconds = _best(run, reps=2)
    rate = n / seconds
    print(f"{'paper':>12} {'lfsmc.sweep, chunks on disk':>34} {cores:>8} {rate:>9.0f} {rate / cores:>12.0f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    args = parser.parse_args()
    throughput(args.quick)
    return 0 if memory(args.quick) else 1


if __name__ == "__main__":
    sys.exit(main())
