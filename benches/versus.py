"""Two builds of lfsmc side by side: the same jobs, alternating, in two Python environments.

    python benches/versus.py --old OLD/bin/python --new NEW/bin/python --out versus.json
    python benches/versus.py --old ... --new ... --reps 3 --runs 2000

Each interpreter must import the lfsmc it is to measure (a virtual environment with that
commit installed, e.g. ``pip install .`` from a worktree of it). The jobs use only API that
lfsmc has had since its first sweeps, so an older commit runs them unchanged:

- **simulate**: ``lfsmc.simulate(lfsmc.Scenario.paper())``, the paper's 60 s run (12,001
  samples, the whole record), best of 20 calls in one process;
- **sweep**: ``lfsmc sweep`` in-process (``lfsmc.cli.main``) over ``--runs`` runs of the
  paper scenario (four follower gains with repeats, metrics only, a parquet table), the
  interpreter's start not counted.

Every rep runs old, then new (or new, then old on odd reps), each in a fresh process, so
a busy machine slows both alike. Reported per job: the best of ``--reps`` of each build,
and the paired ratios old / new of the reps (above 1: the new build is faster), their
median and range. The sweep's CPU time (every thread of the process) is kept beside its
wall time: another program on the machine disturbs it less. The CPU is named in the
output. Not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

#: The job run in the child: prints one JSON line {"simulate": s, "sweep": s, "sweep_cpu": s}.
CHILD = r"""
import contextlib, io, json, sys, time
from pathlib import Path
import lfsmc
from lfsmc.cli import main

folder, runs = Path(sys.argv[1]), int(sys.argv[2])
s = lfsmc.Scenario.paper()
lfsmc.simulate(s)  # warm: the first call loads what a process loads once
best = float("inf")
for _ in range(20):
    t = time.perf_counter()
    lfsmc.simulate(s)
    best = min(best, time.perf_counter() - t)
gains = (1.5, 2.0, 2.5, 3.0)
sweep = folder / "versus.toml"
sweep.write_text(
    '[sweep]\nbase = "paper"\nseed = 1\n'
    f"repeats = {max(1, runs // len(gains))}\n"
    f'[grid]\n"follower.lambda[0]" = [{", ".join(map(str, gains))}]\n'
)
out = folder / "versus.parquet"
out.unlink(missing_ok=True)
with contextlib.redirect_stdout(io.StringIO()):
    t, c = time.perf_counter(), time.process_time()
    code = main(["sweep", str(sweep), "--out", str(out)])
    wall, cpu = time.perf_counter() - t, time.process_time() - c
assert code == 0, code
print(json.dumps({"simulate": best, "sweep": wall, "sweep_cpu": cpu}))
"""


def measure(python: str, runs: int) -> dict[str, float]:
    """One child process of ``python`` running :data:`CHILD`: its JSON line."""
    with tempfile.TemporaryDirectory() as folder:
        done = subprocess.run(
            [python, "-c", CHILD, folder, str(runs)], capture_output=True, text=True, check=False, cwd=folder
        )
    if done.returncode != 0:
        sys.exit(f"versus: {python} failed: {done.stderr.strip().splitlines()[-1:]}")
    out: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--old", required=True, help="the older build's Python interpreter")
    p.add_argument("--new", required=True, help="the newer build's Python interpreter")
    p.add_argument("--reps", type=int, default=5, help="alternations (default 5)")
    p.add_argument("--runs", type=int, default=8000, help="runs of the sweep (default 8000)")
    p.add_argument("--old-label", default="old", help="what the older build is, for the results (a commit)")
    p.add_argument("--new-label", default="new", help="what the newer build is, for the results")
    p.add_argument("--out", type=Path, help="write the results as JSON here")
    args = p.parse_args(argv)
    if args.reps < 1 or args.runs < 4:
        p.error("--reps must be >= 1 and --runs >= 4")
    samples: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
    for rep in range(args.reps):
        order = ("old", "new") if rep % 2 == 0 else ("new", "old")
        for which in order:
            samples[which].append(measure(getattr(args, which), args.runs))
            print(f"rep {rep} {which}: {samples[which][-1]}", file=sys.stderr)
    jobs = ("simulate", "sweep", "sweep_cpu")
    best = {w: {job: min(s[job] for s in samples[w]) for job in jobs} for w in samples}
    ratios = {job: sorted(o[job] / n[job] for o, n in zip(samples["old"], samples["new"])) for job in jobs}
    result = {
        "cpu": cpu_name(),
        "reps": args.reps,
        "runs": args.runs,
        "old": {"build": args.old_label, **best["old"]},
        "new": {"build": args.new_label, **best["new"]},
        "old_over_new": {
            job: {
                "median": statistics.median(r),
                "min": r[0],
                "max": r[-1],
                "of_bests": best["old"][job] / best["new"][job],
            }
            for job, r in ratios.items()
        },
        "samples": samples,
    }
    text = json.dumps(result, indent=2)
    if args.out is not None:
        args.out.write_text(text + "\n")
    print(json.dumps({k: result[k] for k in ("cpu", "old", "new", "old_over_new")}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
