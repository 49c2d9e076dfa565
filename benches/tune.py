"""How long the issue's tune takes: 4 gains, 20 generations x 16 candidates, on 200 training
scenarios of 30 s (64,000 runs of 6,001 samples, the start's 200, and the 800 of the
start-against-tuned table).

    python benches/tune.py                  # every core, once
    python benches/tune.py --workers 1 --reps 2

The follower runs the super-twisting controller and its four gains k1, k2 (two channels
each) are tuned within [0.05, 50] from (1, 1); the training set is 200 random follower
starts around the paper's (x, y within 0.1 m, heading within 0.3 rad), the paper's
kinematic plant and leader. Cost: rms_e_d + 0.1 rms_e_alpha + 1e-4 chatter_tv_follower,
mean + 0.5 x the worst run. Reports the wall time of ``lfsmc.tune.tune`` (everything but
the interpreter's start: the search, the engine calls, the held-out table), the CPU time of
this process (every thread), and the runs per second; and, for scale, the CPU time a run of
the batch engine alone on one generation's inputs (16 x 200 runs, one call), which a busy
machine disturbs less than the wall time. Not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

TUNE = {
    "sweep": {"base": "paper", "seed": 1, "samples": 200},
    "random": {
        "follower.pose[0]": {"uniform": [0.0, 0.2]},
        "follower.pose[1]": {"uniform": [-0.5, -0.3]},
        "follower.pose[2]": {"uniform": [1.27, 1.87]},
    },
    "tune": {
        "seed": 0,
        "generations": 20,
        "population": 16,
        "gains": {
            key: {"bounds": [0.05, 50.0]}
            for key in ("follower.k1[0]", "follower.k1[1]", "follower.k2[0]", "follower.k2[1]")
        },
    },
    "cost": {"weights": {"rms_e_d": 1.0, "rms_e_alpha": 0.1, "chatter_tv_follower": 1e-4}, "worst": 0.5},
}


def spec():
    """The tuning spec: the paper's scenario, 30 s, with the super-twisting follower."""
    from lfsmc import Scenario
    from lfsmc.tune import TuneSpec

    base = Scenario.paper().with_value("sim.t_final", 30.0).with_value("follower.controller", "super-twisting")
    table = {**TUNE, "sweep": {**TUNE["sweep"], "base": base}}
    return TuneSpec.from_dict(table)


def engine_cpu_per_run(s, threads: int) -> float:
    """CPU seconds a run of one engine call on one generation's inputs (the start's values
    for every candidate), the inputs prepared before the clock."""
    import numpy as np

    from lfsmc.tune.evaluate import Evaluator

    evaluator = Evaluator(s.training, tuple(g.key for g in s.gains), s.cost)
    candidates = np.tile([[g.start for g in s.gains]], (s.budget.population, 1))
    cpu = time.process_time()
    evaluator(candidates, threads)
    return (time.process_time() - cpu) / (s.budget.population * s.training.n_runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None, help="engine threads (default: every core)")
    parser.add_argument("--reps", type=int, default=1, help="repetitions; the best is reported")
    args = parser.parse_args()

    from lfsmc import __version__
    from lfsmc.tune import tune

    s = spec()
    runs = s.budget.generations * s.budget.population * s.training.n_runs + s.training.n_runs
    best = None
    for _ in range(args.reps):
        wall, cpu = time.perf_counter(), time.process_time()
        result = tune(s, workers=args.workers, progress=False)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        print(f"  {wall:.1f} s wall, {cpu:.1f} s CPU; training cost {result.start_cost:.4g} -> {result.cost:.4g}")
        best = wall if best is None else min(best, wall)
    assert best is not None
    threads = args.workers or os.cpu_count()
    engine = engine_cpu_per_run(s, args.workers or 0)
    every = runs + 2 * (s.training.n_runs + s.heldout.n_runs)  # and the start-against-tuned table's
    print(f"  CPU a run: tune {cpu / every * 1e6:.0f} us ({every:,} runs), the engine alone {engine * 1e6:.0f} us")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; lfsmc {__version__}")
    print(
        f"| tune: 4 gains, 20 generations x 16 candidates, 200 training runs of 30 s ({runs:,} runs in the "
        f"search) | {threads} | {best:.1f} s | {runs / best:,.0f} runs/s |"
    )


if __name__ == "__main__":
    main()
