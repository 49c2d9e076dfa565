"""Side-by-side speed comparison of lfsmc with the same closed loop written four other ways.

    python benches/compare.py              # full sizes (~1-2 min on 2 cores), prints the table
    python benches/compare.py --quick      # small sizes, a smoke run
    python benches/compare.py --write-docs # also writes the table to docs/benchmarks.md

The ideal "paper" case (kinematic plant, exact sensing, no disturbance, circle reference),
in docs/model.md's sampled-data order, implemented as

    (a) a plain numpy per-sample loop, one run, full record   (closed_loop_numpy.py)
    (b) numpy vectorised over a batch of R runs, final states  (closed_loop_numpy.py)
    (c) a numba @njit kernel, one run, full record             (closed_loop_numba.py)
    (d) a numba @njit(parallel=True) prange kernel over runs   (closed_loop_numba.py)

First every implementation is checked against lfsmc on the paper scenario's final states
(to 1e-9); if lfsmc cannot be imported, against tests/reference_model.py and each other.
A failed check stops the script (exit status 1): timing a wrong loop means nothing.

Timing: one warm-up call (numba compiles there), then repetitions with time.perf_counter
until at least MIN_REPS runs and MIN_SECONDS in total; the BEST (minimum) time is reported.
Batch runs differ by the follower's initial x offset, drawn uniformly from [-0.05, 0.05] m by
a seeded numpy Generator. numba is optional: without it, rows (c) and (d) read "n/a".
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "benches"), str(ROOT / "tests")]

import closed_loop_numpy as numpy_loop  # noqa: E402
import reference_model as ref  # noqa: E402

try:
    import numba

    import closed_loop_numba as numba_loop
except ImportError as exc:  # optional benchmark extra
    numba_loop = numba = None
    NUMBA_MISSING = f"{type(exc).__name__}: {exc}"

try:
    import lfsmc
except ImportError as exc:
    lfsmc = None
    LFSMC_MISSING = f"{type(exc).__name__}: {exc}"

CHECK_TOLERANCE = 1e-9  # final poses [m, rad], paper scenario (60 s)
SEED = 12345


@dataclass(frozen=True)
class Sizes:
    single_t_final: float  # [s] single-run timings (full record)
    batch_t_final: float  # [s] batch timings (final states only)
    batch_runs: tuple[int, ...]
    min_reps: int
    min_seconds: float


FULL = Sizes(single_t_final=60.0, batch_t_final=10.0, batch_runs=(1, 100, 1_000, 10_000), min_reps=3, min_seconds=1.0)
QUICK = Sizes(single_t_final=5.0, batch_t_final=1.0, batch_runs=(1, 10, 100), min_reps=2, min_seconds=0.1)


def n_samples(params: dict) -> int:
    return int(round(params["sim"]["t_final"] / params["sim"]["ts"])) + 1


def best_time(fn, sizes: Sizes) -> float:
    """Best (minimum) wall time [s] of fn() after one warm-up call."""
    fn()
    times: list[float] = []
    while len(times) < sizes.min_reps or sum(times) < sizes.min_seconds:
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def offsets_for(runs: int) -> np.ndarray:
    return np.random.default_rng(SEED).uniform(-0.05, 0.05, runs)


# --------------------------------------------------------------------------------------
# the check
# --------------------------------------------------------------------------------------


def _final_states() -> dict[str, np.ndarray]:
    """Final (leader, follower) poses of the paper scenario, one 6-vector per implementation."""
    p = ref.paper_params()

    def from_record(rec):
        return np.concatenate([np.asarray(rec["leader"])[-1], np.asarray(rec["follower"])[-1]])

    def from_batch(leader, follower):
        return np.concatenate([leader[0], follower[0]])

    finals = {
        "reference_model": from_record(ref.simulate_reference(p)),
        "(a)": from_record(numpy_loop.simulate_numpy_loop(p)),
        "(b)": from_batch(*numpy_loop.final_states_numpy_batch(p, [0.0])),
    }
    if numba_loop is not None:
        finals["(c)"] = from_record(numba_loop.simulate_numba(p))
        finals["(d)"] = from_batch(*numba_loop.final_states_numba_batch(p, [0.0]))
    return finals


def check() -> bool:
    finals = _final_states()
    if lfsmc is not None:
        rec = lfsmc.simulate(lfsmc.Scenario.paper())
        target_name = "lfsmc.simulate(Scenario.paper())"
        target = np.concatenate([np.asarray(rec.leader)[-1], np.asarray(rec.follower)[-1]])
    else:
        print(f"NOTE: `import lfsmc` failed ({LFSMC_MISSING}).")
        print("      Checking against tests/reference_model.py and each other instead.")
        target_name = "tests/reference_model.py"
        target = finals["reference_model"]
    ok = True
    print(f"Check: final poses of the paper scenario (60 s) against {target_name}, tolerance {CHECK_TOLERANCE:g}")
    for name, final in finals.items():
        diff = float(np.max(np.abs(final - target)))
        passed = diff <= CHECK_TOLERANCE
        ok &= passed
        print(f"  {name:16s} max |diff| = {diff:.2e}  {'ok' if passed else 'FAIL'}")
    names = list(finals)
    spread = max(float(np.max(np.abs(finals[a] - finals[b]))) for a in names for b in names)
    print(f"  largest pairwise difference among the implementations here: {spread:.2e}")
    ok &= spread <= CHECK_TOLERANCE
    if numba_loop is None:
        print(f"NOTE: numba unavailable ({NUMBA_MISSING}): (c) and (d) are skipped.")
    return ok


# --------------------------------------------------------------------------------------
# the timings
# --------------------------------------------------------------------------------------


def time_lfsmc_single(sizes: Sizes) -> float | None:
    """ns per sample of lfsmc.simulate on the paper scenario (60 s, full record)."""
    if lfsmc is None:
        return None
    scenario = lfsmc.Scenario.paper()
    seconds = best_time(lambda: lfsmc.simulate(scenario), sizes)
    # Scenario.paper() runs 60 s whatever sizes.single_t_final is; ns/sample normalises.
    return seconds / n_samples(ref.paper_params()) * 1e9


def time_lfsmc_batch(runs: int, sizes: Sizes) -> float | None:
    """Run-samples per second of lfsmc's Rust batch engine (all cores, metrics only) over
    `runs` runs of the same length as the other batch implementations."""
    if lfsmc is None:
        return None
    p = ref.paper_params(sim={"t_final": sizes.batch_t_final})
    scenario = lfsmc.Scenario.paper().with_value("sim.t_final", sizes.batch_t_final)
    values = (scenario.get("follower.pose[0]") + offsets_for(runs)).reshape(-1, 1)
    seeds = np.arange(runs, dtype=np.uint64)
    base = scenario.core

    def batch():
        lfsmc._lfsmc.run_batch(base, ["follower.pose[0]"], values, seeds, 0)

    return runs * n_samples(p) / best_time(batch, sizes)


def time_single(simulate, sizes: Sizes) -> float:
    """ns per sample of a single-run, full-record implementation."""
    p = ref.paper_params(sim={"t_final": sizes.single_t_final})
    return best_time(lambda: simulate(p), sizes) / n_samples(p) * 1e9


def time_batch(final_states, runs: int, sizes: Sizes) -> float:
    """Run-samples per second of a batch implementation over `runs` runs."""
    p = ref.paper_params(sim={"t_final": sizes.batch_t_final})
    offsets = offsets_for(runs)
    return runs * n_samples(p) / best_time(lambda: final_states(p, offsets), sizes)


@dataclass
class Row:
    label: str
    ns_per_sample: float | None = None  # single-run rows
    rates: dict[int, float | None] | None = None  # batch rows: runs -> run-samples/s


def measure(sizes: Sizes) -> list[Row]:
    def say(what):
        print(f"  timing {what} ...", flush=True)

    rows = []
    if lfsmc is not None:
        say("lfsmc.simulate")
    rows.append(Row("`lfsmc.simulate` (Rust, full record)", ns_per_sample=time_lfsmc_single(sizes)))
    batch_rates = {}
    for runs in sizes.batch_runs:
        batch_rates[runs] = time_lfsmc_batch(runs, sizes)
        if batch_rates[runs] is None:
            print(f"  lfsmc batch, R = {runs}: n/a")
    rows.append(Row("lfsmc batch engine (Rust, all cores, metrics only)", rates=batch_rates))

    say("(a) numpy per-sample loop")
    rows.append(
        Row("(a) numpy per-sample loop, full record", ns_per_sample=time_single(numpy_loop.simulate_numpy_loop, sizes))
    )
    rates = {}
    for runs in sizes.batch_runs:
        say(f"(b) numpy batch, R = {runs}")
        rates[runs] = time_batch(numpy_loop.final_states_numpy_batch, runs, sizes)
    rows.append(Row("(b) numpy vectorised over runs, final states", rates=rates))

    have_numba = numba_loop is not None
    if have_numba:
        say("(c) numba @njit")
    rows.append(
        Row(
            "(c) numba `@njit`, full record",
            ns_per_sample=time_single(numba_loop.simulate_numba, sizes) if have_numba else None,
        )
    )
    rates = {}
    for runs in sizes.batch_runs:
        if have_numba:
            say(f"(d) numba prange batch, R = {runs}")
        rates[runs] = time_batch(numba_loop.final_states_numba_batch, runs, sizes) if have_numba else None
    rows.append(Row("(d) numba `@njit(parallel=True)` prange over runs, final states", rates=rates))
    return rows


# --------------------------------------------------------------------------------------
# the table
# --------------------------------------------------------------------------------------


def _fmt(value: float) -> str:
    """ns/sample with thousands separators; rates as 1.23e6."""
    if value < 1e5:
        return f"{value:,.0f}"
    mantissa, exponent = f"{value:.2e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _cell(value: float | None, time_ratio: float | None, mark: str = "") -> str:
    if value is None:
        return "n/a"
    if time_ratio is None:
        return _fmt(value)
    return f"{_fmt(value)} ({time_ratio:.3g}×{mark})"


def table(rows: list[Row], sizes: Sizes) -> str:
    lfsmc_ns = rows[0].ns_per_sample
    lfsmc_batch = rows[1].rates
    single_rate = 1e9 / lfsmc_ns if lfsmc_ns else None  # lfsmc.simulate, one run at a time
    head = ["implementation", "one run: ns/sample"] + [f"R = {runs:,}: run-samples/s" for runs in sizes.batch_runs]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    fallback_used = False
    for row in rows:
        cells = [row.label]
        if row.ns_per_sample is not None or row.rates is None:
            ratio = row.ns_per_sample / lfsmc_ns if row.ns_per_sample and lfsmc_ns else None
            cells.append(_cell(row.ns_per_sample, ratio))
        else:
            cells.append("–")
        for runs in sizes.batch_runs:
            if row.rates is None:
                cells.append("–")
                continue
            rate = row.rates[runs]
            base, mark = lfsmc_batch.get(runs), ""
            if base is None and single_rate is not None and row is not rows[1]:
                base, mark = single_rate, "†"
                fallback_used = True
            cells.append(_cell(rate, base / rate if rate and base else None, mark))
        lines.append("| " + " | ".join(cells) + " |")

    n_single = n_samples(ref.paper_params(sim={"t_final": sizes.single_t_final}))
    n_batch = n_samples(ref.paper_params(sim={"t_final": sizes.batch_t_final}))
    notes = [
        "",
        f"- One run: the paper scenario, t_final = {sizes.single_t_final:g} s "
        f"({n_single:,} samples, full record); `lfsmc.simulate` runs `Scenario.paper()` (60 s).",
        f"- Batches: R runs of t_final = {sizes.batch_t_final:g} s ({n_batch:,} samples each; "
        "shorter than 60 s to keep the script short), final states only (lfsmc: its per-run "
        "metrics, computed in the same loop); runs differ by the "
        f"follower's initial x offset, uniform in [-0.05, 0.05] m (numpy Generator, seed {SEED}).",
        "- In parentheses: time ratio to lfsmc for the same work (t_impl / t_lfsmc; 10× = ten "
        "times slower than lfsmc, 0.5× = twice as fast).",
        f"- Times: best of at least {sizes.min_reps} repetitions (and at least "
        f"{sizes.min_seconds:g} s in total) after one warm-up call, `time.perf_counter`.",
    ]
    if fallback_used:
        notes.append(
            "- †: lfsmc's batch API is not wired into this script yet, so the ratio "
            "is to `lfsmc.simulate` run one run at a time (its 1/(ns/sample))."
        )
    if numba is not None:
        notes.append(f"- numba threads for (d): {numba.get_num_threads()}.")
    return "\n".join(lines + notes)


def machine() -> str:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    versions = [
        f"Python {platform.python_version()}",
        f"numpy {np.__version__}",
        f"numba {numba.__version__}" if numba is not None else "numba: not installed",
        f"lfsmc {getattr(lfsmc, '__version__', '?')}" if lfsmc is not None else "lfsmc: not importable",
    ]
    return (
        f"Machine: {cpu}, {usable} usable cores ({os.cpu_count()} logical); "
        f"{platform.system()} {platform.machine()}; {', '.join(versions)}; "
        f"{datetime.date.today().isoformat()}."
    )


def write_docs(section_body: str) -> Path:
    """Replace (or add) the "Side-by-side comparison" section of docs/benchmarks.md."""
    path = ROOT / "docs" / "benchmarks.md"
    heading = "## Side-by-side comparison"
    section = f"{heading}\n\nMeasured with `python benches/compare.py --write-docs`.\n\n{section_body}\n"
    text = path.read_text() if path.exists() else "# Benchmarks\n\n"
    if heading in text:
        before, rest = text.split(heading, 1)
        following = re.search(r"^#{1,2} ", rest, flags=re.MULTILINE)  # the next section, if any
        text = before + section + ("\n" + rest[following.start() :] if following else "")
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    parser.add_argument("--write-docs", action="store_true", help="write the table to docs/benchmarks.md")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else FULL

    started = time.perf_counter()
    print(machine())
    if not check():
        print("Check FAILED: not timing.")
        return 1
    print("Timing" + (" (quick sizes)" if args.quick else "") + ":")
    result = table(measure(sizes), sizes)
    body = machine() + ("\n\n(quick sizes: a smoke run, not a measurement)" if args.quick else "")
    body += "\n\n" + result
    print()
    print(result)
    if args.write_docs:
        print(f"\nWrote {write_docs(body).relative_to(ROOT)}")
    print(f"\n(total {time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
