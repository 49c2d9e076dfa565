"""The headline of docs/robustness.md at full size, as a benchmark: the combined law
("robust") from the 10,000 random starts of the study on the wheels plant, timed.

    python benches/robustness.py              # 10,000 starts, all cores
    python benches/robustness.py --n 200      # the CI sample (tests/test_robustness.py)

Prints the success rate (with its Wilson 95% interval), the runs that stopped or produced a
non-finite value, and runs/s; exits 1 if the success rate is below 95% or a run stopped.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("robustness_study", ROOT / "studies" / "robustness.py")
study = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(study)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--law", default="robust", choices=study.LAWS)
    p.add_argument("--threads", type=int, default=0)
    a = p.parse_args(argv)
    poses = study.draw_starts(a.n, a.seed)
    t = time.perf_counter()
    s = study.summarise(study.run_law(a.law, poses, threads=a.threads))
    dt = time.perf_counter() - t
    lo, hi = s["success_ci95"]
    print(
        f"{a.law}: success {s['success']:.4f} [{lo:.4f}, {hi:.4f}] of {s['runs']} starts, "
        f"stopped {sum(s['stopped'].values())}, non-finite {s['non_finite']}, "
        f"settling p50/p90/p99 {s['settling_time_s']} s; {dt:.1f} s, {s['runs'] / dt:.0f} runs/s"
    )
    ok = s["success"] >= 0.95 and s["non_finite"] == 0 and sum(s["stopped"].values()) == 0
    return 0 if ok or a.law != "robust" else 1


if __name__ == "__main__":
    sys.exit(main())
