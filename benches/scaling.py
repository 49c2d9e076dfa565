"""Scaling of lfsmc's core: run-samples/s against batch size and threads, and the cost of
one run against t_final (it should be linear) and substeps.

    python benches/scaling.py                 # print the tables
    python benches/scaling.py --write-docs    # also write them and the figure into docs/benchmarks.md

Every timing is the best of several repetitions (time.perf_counter) after a warm-up call.
The batch engine is `lfsmc._lfsmc.run_batch` (metrics only, the GIL released); single runs
are `lfsmc.simulate` (full record, Python boundary included).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

import lfsmc
from lfsmc import _lfsmc

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "benchmarks.md"
FIGURE = ROOT / "docs" / "figures" / "benchmarks" / "scaling.png"
HEADING = "## Scaling"


def best(fn, reps: int = 5) -> float:
    fn()
    return min(_timed(fn) for _ in range(reps))


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def batch_rate(runs: int, threads: int, t_final: float = 10.0) -> float:
    """Run-samples per second of the batch engine on `runs` paper runs of `t_final` s."""
    s = lfsmc.Scenario.paper().with_value("sim.t_final", t_final)
    rng = np.random.default_rng(1)
    values = (s.get("follower.pose[0]") + rng.uniform(-0.05, 0.05, runs)).reshape(-1, 1)
    seeds = np.arange(runs, dtype=np.uint64)
    base = s.core
    seconds = best(lambda: _lfsmc.run_batch(base, ["follower.pose[0]"], values, seeds, threads), reps=3)
    return runs * s.n_samples() / seconds


def single_cost(t_final: float, substeps: int) -> float:
    """Seconds of one lfsmc.simulate run (full record)."""
    s = lfsmc.Scenario.paper().with_value("sim.t_final", t_final).with_value("sim.substeps", substeps)
    return best(lambda: lfsmc.simulate(s))


def measure() -> dict:
    sizes = [1, 2, 4, 16, 64, 256, 1024, 4096]
    return {
        "batch": {n: batch_rate(n, 0) for n in sizes},
        "threads": {t: batch_rate(2048, t) for t in (1, 2)},
        "t_final": {t: single_cost(t, 1) for t in (15.0, 30.0, 60.0, 120.0, 240.0)},
        "substeps": {k: single_cost(60.0, k) for k in (1, 2, 4, 8)},
    }


def tables(m: dict) -> str:
    out = [
        HEADING,
        "",
        "Measured with `python benches/scaling.py --write-docs`. Small batches cannot fill both",
        "cores with lock-step groups of four (the engine's first block holds one group per thread and",
        "grows from there), so throughput rises with the batch size.",
        "",
        "Batch engine, paper scenario, 10 s runs (2,001 samples), all cores:",
        "",
        "| runs | run-samples/s |",
        "|---|---|",
    ]
    out += [f"| {n:,} | {r:.3g} |" for n, r in m["batch"].items()]
    out += [
        "",
        "Batch engine, 2,048 runs of 10 s, by threads:",
        "",
        "| threads | run-samples/s | per thread |",
        "|---|---|---|",
    ]
    out += [f"| {t} | {r:.3g} | {r / t:.3g} |" for t, r in m["threads"].items()]
    out += [
        "",
        "One `lfsmc.simulate` run (full record) against t_final (substeps = 1):",
        "",
        "| t_final [s] | samples | ms | ns/sample |",
        "|---|---|---|---|",
    ]
    for t, sec in m["t_final"].items():
        n = round(t / 0.005) + 1
        out.append(f"| {t:g} | {n:,} | {sec * 1e3:.2f} | {sec / n * 1e9:.0f} |")
    out += [
        "",
        "One run of 60 s against RK4 substeps per sample:",
        "",
        "| substeps | ms | ns/sample |",
        "|---|---|---|",
    ]
    out += [f"| {k} | {sec * 1e3:.2f} | {sec / 12001 * 1e9:.0f} |" for k, sec in m["substeps"].items()]
    out += ["", f"![scaling](figures/benchmarks/{FIGURE.name})", ""]
    return "\n".join(out)


def figure(m: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    n, r = zip(*m["batch"].items())
    ax[0].semilogx(n, r, "o-")
    ax[0].set(
        xlabel="runs in the batch [count]", ylabel="run-samples per second [1/s]", title="batch engine, all cores"
    )
    t, c = zip(*m["t_final"].items())
    ax[1].plot(t, np.array(c) * 1e3, "o-")
    ax[1].set(xlabel="t_final [s]", ylabel="one run [ms]", title="cost against duration")
    k, c = zip(*m["substeps"].items())
    ax[2].plot(k, np.array(c) * 1e3, "o-")
    ax[2].set(xlabel="RK4 substeps per sample [count]", ylabel="one 60 s run [ms]", title="cost against substeps")
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE, dpi=110)


def write_docs(text: str) -> None:
    doc = DOC.read_text() if DOC.exists() else "# Benchmarks\n"
    pattern = re.compile(rf"^{re.escape(HEADING)}\n.*?(?=^## |\Z)", re.S | re.M)
    doc = pattern.sub(text + "\n", doc) if pattern.search(doc) else doc.rstrip() + "\n\n" + text + "\n"
    DOC.write_text(doc)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args(argv)
    m = measure()
    text = tables(m)
    print(text)
    if args.write_docs:
        figure(m)
        write_docs(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
