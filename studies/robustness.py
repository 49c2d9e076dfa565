"""The robustness study of docs/robustness.md: from where does each law reach its formation
on real (saturating) wheels?

    python studies/robustness.py                       # the full study: 10,000 starts a law
    python studies/robustness.py --n 200 --records 20 --local 20 --out quick   # a quick one

Random starts (issue 6), drawn for start j from
``Generator(PCG64(SeedSequence([seed, j], spawn_key=(1,))))`` in this order, the scheme and
key order of a sweep file's ``[random]`` table (docs/studies.md), so that the same study as a
sweep file (once the sweep format can draw the follower relative to the leader, see
docs/robustness.md) gives the same runs:

- leader x, y ~ U(-0.7, 0.7) m around the circle's centre, theta ~ U(-3, 3) rad;
- follower offset from the leader: x, y ~ U(-0.5, 0.5) m, theta ~ U(-1, 1) rad.

Each start runs on the base scenario (the paper's, ``plant.kind = "wheels"``, exact
sensing, 60 s) with ``leader.law = follower.law = LAW`` (for the leader "governor" and
"crossing" are the paper's law). Run seeds are ``SeedSequence([seed, run])`` as in a sweep
(run = law index * n + j); with exact sensing and no disturbance they change nothing.

**Success** is the core's ``converged`` metric: the run completed and, over the last 15 s
(tail_fraction 0.25 of 60 s), |d - d*| < 0.01 m, |alpha - alpha*| < 0.05 rad and
|chi_L - chi*| < 0.01 m at every sample. The **settling time** of a run is the largest of
``settling_time_d``, ``settling_time_alpha`` and ``settling_time_leader`` (the time after
which all three stay in their bands).

Writes, under ``--out`` (default ``studies/results/robustness`` under the working
directory; never a tracked file): ``results.json`` (every number docs/robustness.md quotes),
``timings.json`` (the wall time: machine-dependent, apart from the results), the figures
``success_map.png``, ``settling_time.png``, ``peak_wheel_speed.png``, and the per-run table
``robustness.parquet`` (one row per law and start; ``--table`` to put it elsewhere).
``scripts/docs-figures`` copies the results and the figures into docs/figures/robustness.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import lfsmc
from lfsmc import _lfsmc
from lfsmc._files import make_folder, write_text
from lfsmc.physics import relative_state, singular_bearing
from lfsmc.plot import legend_outside, pyplot, save_figure
from lfsmc.sweep.spec import run_seeds as sweep_run_seeds

LAWS = ("paper", "limit", "anti-windup", "governor", "crossing", "robust")
"""The laws compared, in table order (lfsmc.scenario.LAWS)."""

RANDOM = (
    ("leader.pose[0]", -0.7, 0.7),
    ("leader.pose[1]", -0.7, 0.7),
    ("leader.pose[2]", -3.0, 3.0),
    ("follower.pose[0]", -0.5, 0.5),  # offset from the leader's x
    ("follower.pose[1]", -0.5, 0.5),  # offset from the leader's y
    ("follower.pose[2]", -1.0, 1.0),  # offset from the leader's theta
)
"""The [random] table of the study: key, uniform low, high (follower keys: offsets)."""

KEYS = [key for key, _, _ in RANDOM]


def draw_starts(n: int, seed: int = 1) -> np.ndarray:
    """(n, 6) absolute poses (leader x, y, theta, follower x, y, theta) of starts 0 .. n-1."""
    out = np.empty((n, 6))
    for j in range(n):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, j], spawn_key=(1,))))
        out[j] = [rng.uniform(lo, hi) for _, lo, hi in RANDOM]
    out[:, 3:] += out[:, :3]  # the follower's draws are offsets from the leader
    return out


def run_seeds(runs: np.ndarray, seed: int = 1) -> np.ndarray:
    """A sweep's run seeds, ``SeedSequence([seed, run]).generate_state(1, uint64)[0]``."""
    return sweep_run_seeds(seed, runs)


BASES = {"paper": lfsmc.Scenario.paper, "experiment": lfsmc.Scenario.experiment}
"""The base scenarios: the paper's (exact sensing) or the paper's experiment (0.5 mm
motion-capture resolution)."""


def base_scenario(
    law: str = "paper", plant: str = "wheels", base: str = "paper", safety: str = "off"
) -> lfsmc.Scenario:
    """The ``base`` scenario (by default the paper's, exact sensing) on ``plant`` with both
    robots on ``law``, their safety filter ``safety`` (this study compares the laws alone:
    off; docs/safety.md's study turns it on)."""
    table = BASES[base]().to_dict()
    table["plant"]["kind"] = plant
    table["leader"]["law"] = law
    table["follower"]["law"] = law
    table["leader"]["safety"] = table["follower"]["safety"] = safety
    return lfsmc.Scenario.from_dict(table)


def run_law(
    law: str,
    poses: np.ndarray,
    *,
    plant: str = "wheels",
    seeds: np.ndarray | None = None,
    threads: int = 0,
    base: str = "paper",
    safety: str = "off",
) -> dict[str, np.ndarray]:
    """Runs every start on ``law`` (safety filter ``safety``); returns columns: every
    metric, ``kind``, ``success``, ``settling_time``."""
    base = base_scenario(law, plant, base, safety)
    if seeds is None:
        seeds = np.zeros(len(poses), dtype=np.uint64)
    table, _, kinds, _, interrupted = _lfsmc.run_batch(base.core, KEYS, np.ascontiguousarray(poses), seeds, threads)
    if interrupted:
        raise KeyboardInterrupt
    cols = {name: table[:, i] for i, name in enumerate(lfsmc.METRIC_NAMES)}
    cols["kind"] = np.array(kinds, dtype=object)
    cols["success"] = cols["converged"] == 1.0
    cols["settling_time"] = np.maximum.reduce(
        [cols["settling_time_d"], cols["settling_time_alpha"], cols["settling_time_leader"]]
    )
    return cols


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score 95% interval of a proportion k / n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _percentiles(x: np.ndarray, qs=(50, 90, 99)) -> dict[str, float | None]:
    """Percentiles over all runs (a failed run counts as +inf); None where infinite."""
    out = {}
    for q in qs:
        v = float(np.percentile(x, q, method="inverted_cdf")) if len(x) else math.nan
        out[f"p{q}"] = v if math.isfinite(v) else None
    return out


def summarise(cols: dict[str, np.ndarray]) -> dict:
    """Success rate (with its Wilson interval), failures by kind, settling-time percentiles."""
    n = len(cols["success"])
    k = int(cols["success"].sum())
    settle = np.where(cols["success"], cols["settling_time"], np.inf)
    nonfinite = int(sum(kind == "non-finite" for kind in cols["kind"]))
    return {
        "runs": n,
        "success": k / n if n else math.nan,
        "success_ci95": wilson(k, n),
        "failures": n - k,
        "stopped": {
            kind: int(sum(c == kind for c in cols["kind"])) for kind in ("coincident", "non-finite", "invalid")
        },
        "non_finite": nonfinite,
        "leader_in_band": float(np.mean(cols["max_e_leader_tail"] < 0.01)),
        "settling_time_s": _percentiles(settle),
        "mean_singular_samples": float(np.nanmean(cols["singular_samples"])),
        "runs_with_d_below_l": float(np.mean(cols["min_d"] < lfsmc.Robot().l)),
        "peak_v_follower_mps": _percentiles(cols["peak_v_follower"]),
    }


def peak_wheel_speeds(
    law: str, poses: np.ndarray, plant: str = "wheels", base: str = "paper", seeds: np.ndarray | None = None
) -> np.ndarray:
    """(runs, 2): the largest commanded wheel speed [rad/s], (|v| + |omega| b/2) / r over the
    run, of the leader and the follower, from full records."""
    base = base_scenario(law, plant, base)
    r, half = base.robot.wheel_radius, 0.5 * base.robot.wheelbase
    out = np.empty((len(poses), 2))
    for i, p in enumerate(poses):
        s = base.with_value("leader.pose", list(p[:3])).with_value("follower.pose", list(p[3:]))
        if seeds is not None:
            s = s.with_value("sim.seed", int(seeds[i]))
        a = lfsmc.simulate(s).arrays
        for j, who in enumerate(("u_leader", "u_follower")):
            u = a[who]
            out[i, j] = np.max(np.abs(u[:, 0]) + half * np.abs(u[:, 1])) / r
    return out


# ------------------------------------------------------------------- near the formation


def formation_starts(n: int, seed: int = 2, *, spread=(0.05, 0.2, 0.2)) -> np.ndarray:
    """(n, 6) absolute poses near the formation: the leader on its reference at t = 0
    (front point at chi*(0) = (0.5, 0), heading pi/2), the follower at d* + U(-0.05, 0.05),
    alpha* + U(-0.2, 0.2), heading theta_L + U(-0.2, 0.2)."""
    s = lfsmc.Scenario.paper()
    l, d_star, a_star = s.robot.l, s.formation.d_star, s.formation.alpha_star
    rng = np.random.Generator(np.random.PCG64(seed))
    theta_l = math.pi / 2
    leader = np.array([0.5, -l, theta_l])
    out = np.empty((n, 6))
    for j in range(n):
        d = d_star + rng.uniform(-spread[0], spread[0])
        alpha = a_star + rng.uniform(-spread[1], spread[1])
        theta_f = theta_l + rng.uniform(-spread[2], spread[2])
        psi = theta_f - alpha  # bearing from the follower's front point to the leader's
        chi_f = np.array([0.5, 0.0]) - d * np.array([math.cos(psi), math.sin(psi)])
        out[j, :3] = leader
        out[j, 3:] = [chi_f[0] - l * math.cos(theta_f), chi_f[1] - l * math.sin(theta_f), theta_f]
    return out


def identical_records(law: str, poses: np.ndarray, plant: str) -> float:
    """The fraction of starts whose full record on ``law`` equals the paper's bit for bit."""
    same = 0
    for p in poses:
        runs = []
        for name in ("paper", law):
            s = (
                base_scenario(name, plant)
                .with_value("leader.pose", list(p[:3]))
                .with_value("follower.pose", list(p[3:]))
            )
            runs.append(lfsmc.simulate(s).arrays)
        same += all(np.array_equal(runs[0][k], runs[1][k]) for k in runs[0])
    return same / len(poses)


def local_behaviour(n: int, n_records: int, threads: int = 0) -> dict:
    """The combined law against the paper's near the formation, on both plants, and on the
    paper scenario and the paper's experiment."""
    out: dict = {}
    for name, make in (("paper scenario", lfsmc.Scenario.paper), ("experiment", lfsmc.Scenario.experiment)):
        row = {}
        records = {}
        for law in ("paper", "robust"):
            t = make().to_dict()
            t["leader"]["law"] = t["follower"]["law"] = law
            run = lfsmc.simulate(lfsmc.Scenario.from_dict(t))
            m = run.metrics()
            records[law] = run.arrays
            row[law] = {
                k: m[k]
                for k in (
                    "settling_time_d",
                    "settling_time_alpha",
                    "settling_time_leader",
                    "rms_e_d",
                    "rms_e_alpha",
                    "rms_e_leader",
                    "converged",
                )
            }
        row["identical_records"] = all(
            np.array_equal(records["paper"][k], records["robust"][k]) for k in records["paper"]
        )
        out[name] = row
    poses = formation_starts(n)
    for plant in ("kinematic", "wheels"):
        cols = {law: run_law(law, poses, plant=plant, threads=threads) for law in ("paper", "robust")}
        sp, sr = cols["paper"]["settling_time"], cols["robust"]["settling_time"]
        ok = np.isfinite(sp) & np.isfinite(sr)
        out[f"near formation, {plant}"] = {
            "runs": n,
            "success": {law: float(c["success"].mean()) for law, c in cols.items()},
            "settling_time_median_s": {"paper": float(np.median(sp[ok])), "robust": float(np.median(sr[ok]))},
            "settling_time_p90_s": {
                "paper": float(np.percentile(sp[ok], 90)),
                "robust": float(np.percentile(sr[ok], 90)),
            },
            "settling_time_ratio_median": float(np.median(sr[ok] / sp[ok])),
            "settling_time_ratio_p5_p95": [
                float(np.percentile(sr[ok] / sp[ok], 5)),
                float(np.percentile(sr[ok] / sp[ok], 95)),
            ],
            "identical_records_fraction": identical_records("robust", poses[:n_records], plant),
            "identical_records_of": n_records,
        }
    return out


# --------------------------------------------------------------------------- figures

D_EDGES = np.linspace(0.0, 0.8, 9)
A_EDGES = np.linspace(-math.pi, math.pi, 17)


def success_map(d0: np.ndarray, a0: np.ndarray, success: np.ndarray) -> np.ndarray:
    """Success rate per (alpha0, d0) bin (NaN where empty); d0 above the last edge is binned last."""
    di = np.clip(np.digitize(d0, D_EDGES) - 1, 0, len(D_EDGES) - 2)
    ai = np.clip(np.digitize(a0, A_EDGES) - 1, 0, len(A_EDGES) - 2)
    hits = np.zeros((len(D_EDGES) - 1, len(A_EDGES) - 1))
    count = np.zeros_like(hits)
    np.add.at(count, (di, ai), 1)
    np.add.at(hits, (di, ai), success.astype(float))
    with np.errstate(invalid="ignore"):
        return hits / count


def figures(out: Path, d0, a0, results: dict, wheel_speeds: dict, free_speed: float) -> None:
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    laws = list(results)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.6), sharex=True, sharey=True, layout="constrained")
    for ax, law in zip(axes.flat, laws):
        m = success_map(d0, a0, results[law]["success"])
        ax.set_facecolor("#e4e4e4")  # a bin without a start
        im = ax.pcolormesh(A_EDGES, D_EDGES, np.ma.masked_invalid(m), vmin=0, vmax=1, cmap="viridis")
        l = lfsmc.Robot().l
        dd = np.linspace(l * 1.0001, D_EDGES[-1], 200)
        for sgn in (1, -1):
            ax.plot(sgn * singular_bearing(dd, l), dd, color="white", lw=2.4)
            ax.plot(sgn * singular_bearing(dd, l), dd, color="black", ls="--", lw=1.1)
        ax.set_ylim(D_EDGES[0], D_EDGES[-1])
        ax.set_title(f"{law}: {results[law]['success'].mean():.1%} of {len(d0):,} starts", fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel("initial bearing alpha0 [rad]")
    for ax in axes[:, 0]:
        ax.set_ylabel("initial distance d0 [m]")
    fig.colorbar(im, ax=axes, label="success rate of the starts in a bin [share]", shrink=0.9)
    fig.legend(
        [Line2D([], [], color="black", ls="--", lw=1.1), Patch(facecolor="#e4e4e4", edgecolor="0.5")],
        [f"the singular bearing cos(alpha) = -l/d (l = {lfsmc.Robot().l:g} m)", "no start in this bin"],
        loc="outside lower center",
        ncol=2,
        fontsize=9,
        frameon=False,
    )
    fig.suptitle(f"Success over the initial relative state, wheel-level plant, {len(d0):,} random starts a law")
    save_figure(fig, out / "success_map.png")

    fig, ax = plt.subplots(figsize=(8.6, 4.6), layout="constrained")
    for law in laws:
        st = np.sort(np.where(results[law]["success"], results[law]["settling_time"], np.inf))
        ax.step(st, np.arange(1, len(st) + 1) / len(st), where="post", label=law)
    ax.set_xlim(0, 45)
    ax.set_ylim(0, 1)
    ax.set_xlabel("settling time [s] (failed runs never settle)")
    ax.set_ylabel("runs settled by then [share]")
    legend_outside(ax, title="law")
    ax.grid(alpha=0.3)
    save_figure(fig, out / "settling_time.png")

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), layout="constrained", sharey=True)
    for ax, j, who in ((axes[0], 0, "leader"), (axes[1], 1, "follower")):
        for law in laws:
            w = np.sort(wheel_speeds[law][:, j])
            ax.step(w, np.arange(1, len(w) + 1) / len(w), where="post", label=law)
        ax.axvline(free_speed, color="k", ls=":", label="motor no-load speed")
        ax.set_xscale("log")
        ax.set_xlabel(f"peak commanded wheel speed of the {who} [rad/s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("runs at or below it [share]")
    legend_outside(axes[1], title="law")
    save_figure(fig, out / "peak_wheel_speed.png")


# ------------------------------------------------------------------------------ main


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=10_000, help="random starts per law (default 10000)")
    p.add_argument("--seed", type=int, default=1, help="the study's seed (default 1)")
    p.add_argument("--plant", default="wheels", choices=("wheels", "kinematic"))
    p.add_argument(
        "--base",
        default="paper",
        choices=tuple(BASES),
        help="base scenario: the paper's (exact sensing, default) or the experiment's",
    )
    p.add_argument("--laws", default=",".join(LAWS), help="comma-separated laws (default: all)")
    p.add_argument(
        "--records", type=int, default=1000, help="starts with full records for the peak wheel speeds (default 1000)"
    )
    p.add_argument("--local", type=int, default=1000, help="near-formation starts (default 1000)")
    p.add_argument("--threads", type=int, default=0)
    p.add_argument(
        "--out",
        type=Path,
        default=Path("studies/results/robustness"),
        help="the folder of results.json, timings.json, the figures and the table "
        "(default studies/results/robustness, under the working directory)",
    )
    p.add_argument("--table", type=Path, default=None, help="the per-run table (default OUT/robustness.parquet)")
    a = p.parse_args(argv)
    make_folder(a.out)
    table = a.table or a.out / "robustness.parquet"
    t0 = time.perf_counter()
    poses = draw_starts(a.n, a.seed)
    d0, a0 = relative_state(poses[:, :3], poses[:, 3:], lfsmc.Robot().l)
    results, summary, wheel_speeds = {}, {}, {}
    laws = a.laws.split(",")
    for law in laws:
        t = time.perf_counter()
        i = LAWS.index(law)  # run numbers as in a sweep with the law axis in LAWS order
        seeds = run_seeds(np.arange(i * a.n, (i + 1) * a.n), a.seed)
        results[law] = run_law(law, poses, plant=a.plant, seeds=seeds, threads=a.threads, base=a.base)
        summary[law] = summarise(results[law])
        if a.records:
            wheel_speeds[law] = peak_wheel_speeds(law, poses[: a.records], a.plant, a.base, seeds[: a.records])
            summary[law]["peak_wheel_speed_radps"] = {
                who: _percentiles(wheel_speeds[law][:, j], (50, 90, 99, 100))
                for j, who in enumerate(("leader", "follower"))
            }
        s = summary[law]
        print(
            f"{law:12s} success {s['success']:.4f} [{s['success_ci95'][0]:.4f}, {s['success_ci95'][1]:.4f}] "
            f"non-finite {s['non_finite']} settling p50/p90 {s['settling_time_s']['p50']}/"
            f"{s['settling_time_s']['p90']} s ({time.perf_counter() - t:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
    free_speed = lfsmc.Plant().free_speed
    local = local_behaviour(a.local, min(a.local, 200), a.threads) if a.local else {}
    doc = {
        "study": {
            "n": a.n,
            "seed": a.seed,
            "plant": a.plant,
            "base": a.base,
            "t_final_s": 60.0,
            "records": a.records,
            "random": [list(r) for r in RANDOM],
            "lfsmc": lfsmc.__version__,
        },
        "laws": summary,
        "success_map": {
            "d_edges": D_EDGES.tolist(),
            "alpha_edges": A_EDGES.tolist(),
            **{
                law: np.where(
                    np.isnan(m := success_map(d0, a0, results[law]["success"])), None, np.round(m, 4)
                ).tolist()
                for law in laws
            },
        },
        "local": local,
    }
    write_text(a.out / "results.json", json.dumps(doc, indent=1) + "\n")
    write_text(a.out / "timings.json", json.dumps({"seconds": round(time.perf_counter() - t0, 1)}, indent=1) + "\n")
    try:
        import pandas as pd

        frame = pd.concat(
            [
                pd.DataFrame(
                    {
                        "law": law,
                        "start": np.arange(a.n),
                        "d0": d0,
                        "alpha0": a0,
                        **{k: v for k, v in results[law].items() if k != "kind"},
                        "kind": results[law]["kind"].astype(str),
                    }
                )
                for law in laws
            ],
            ignore_index=True,
        )
        make_folder(table.parent)
        frame.to_parquet(table)
    except ImportError:  # pragma: no cover - pandas/pyarrow are dependencies of lfsmc
        pass
    if a.records:
        figures(a.out, d0, a0, results, wheel_speeds, free_speed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
