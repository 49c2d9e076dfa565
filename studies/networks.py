"""The network study of docs/networks.md: how much delay and loss the comparison's
controllers take before they stop reaching the formation.

    python studies/networks.py                  # the full study
    python studies/networks.py --starts 40 --grid 0,4,16,64 --chain-latencies 0,16 --out quick

Controllers: those of studies/comparison.toml whose gains the file gives (``paper-gains``,
``paper-gains-m0``, ``super-twisting-theory``), then its tuned controllers at the scenario's
default gains (no tuning is run), each also with ``follower.feedforward`` toggled; a
controller whose scenario equals an earlier one's is run once and named after the first
(``duplicates`` in results.json). The comparison file is read with
:func:`lfsmc.compare.spec.load_compare`, and every run set is its held-out sweep
(:meth:`CompareSpec.heldout`: the comparison's base, the controller's values, the
condition's values; the comparison's ``[random]`` follower starts) drawn with the study's
own seed (``--seed``, default 3; the comparison uses 0, 1 and 2) and ``--starts`` draws
(default 200), the spectrum off. The plants are the comparison's undisturbed conditions
``nominal`` (kinematic) and ``wheels``. Success is the core's ``converged`` metric.

(a) **Delay margins**: every controller at the measurement latencies of ``--grid`` (whole
    samples of sim.ts = 5 ms), every feed-forward controller at the same link latencies; the
    margin is the largest grid latency up to which every grid point has a converged fraction
    >= 0.95 (Wilson 95% intervals at the margin and at the next grid point). Paired tests of
    feed-forward against none at every measurement latency (McNemar exact on converged,
    Wilcoxon signed-rank on rms_e_d), and of every link latency against none.
(b) **Loss and bursts**: the feed-forward controllers at a link latency of
    ``--link-latency`` samples (default 8, 40 ms) under Bernoulli loss 0, 0.1, 0.3, 0.5,
    0.9, two Gilbert-Elliott burst settings and a jitter, with ``link.predict`` "hold" and
    "extrapolate"; the two predictions on the same starts and the same loss draws (the
    same run numbers), paired.
(c) **String stability under link latency**: docs/formations.md's column (the chain of
    studies/formations.py, the root disturbed by a sine) of ``--chain`` followers (default
    9: the issue's 10-robot column) with feed-forward, at the link latencies of
    ``--chain-latencies``: each follower's peak |e_d| over the tail and over the run.

Writes, under ``--out`` (default ``studies/results/networks`` under the working directory;
never a tracked file): ``results.json`` (every number docs/networks.md quotes; the page's
tables are :func:`page_tables` of it), ``timings.json`` (wall times: machine-dependent) and
the figures ``margin_measurement.png``, ``margin_link.png``, ``loss.png`` and
``string_stability.png``. ``scripts/docs-figures networks`` copies them into
docs/figures/networks.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

import lfsmc
from lfsmc import _lfsmc
from lfsmc._files import make_folder, write_text
from lfsmc.compare.spec import CompareSpec, Row, load_compare, with_values
from lfsmc.plot import legend_outside, pyplot, save_figure

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import formations  # noqa: E402  (the chain of docs/formations.md)
import robustness  # noqa: E402  (the Wilson interval)

COMPARISON = HERE / "comparison.toml"
PLANTS = {"kinematic": "nominal", "wheels": "wheels"}
"""plant.kind -> the comparison's condition that sets it (undisturbed)."""
GRID = (0, 1, 2, 3, 4, 6, 8, 12, 16, 20, 24, 32, 48, 64, 128, 256, 512, 1024)
"""Latencies of the margins [samples of sim.ts]."""
TARGET = 0.95
"""The converged fraction a latency must keep to be within the margin."""
SEED = 3
LINK_LATENCY = 8
CHAIN_LATENCIES = (0, 1, 2, 4, 8, 16, 32, 64)

LOSS = (
    ("none", {}),
    ("bernoulli 0.1", {"link.loss": 0.1}),
    ("bernoulli 0.3", {"link.loss": 0.3}),
    ("bernoulli 0.5", {"link.loss": 0.5}),
    ("bernoulli 0.9", {"link.loss": 0.9}),
    ("bursts 50 ms", {"link.p_good_bad": 0.01, "link.p_bad_good": 0.1}),
    ("bursts 0.5 s", {"link.p_good_bad": 0.002, "link.p_bad_good": 0.01}),
    ("jitter 40 ms", {"link.jitter": 8}),  # samples; set in seconds below
)
"""The link settings of (b), over the ideal link at the study's latency (loss_bad = 1: a
message in the bad state is lost)."""
LINK_DEFAULTS = {"link.loss": 0.0, "link.p_good_bad": 0.0, "link.p_bad_good": 1.0, "link.loss_bad": 1.0}
PREDICTS = ("hold", "extrapolate")
GAINS = {
    "paper": (("beta", "beta"), ("lambda", "lambda_"), ("m", "m")),
    "super-twisting": (("k1", "k1"), ("k2", "k2")),
    "first-order-smc": (("k", "k"), ("k_sw", "k_sw"), ("boundary_layer", "boundary_layer")),
    "proportional": (("k", "k"),),
}
"""Each follower controller's gains (scenario key, Follower attribute), for results.json."""


# ------------------------------------------------------------------------- the design


def load() -> CompareSpec:
    return load_compare(COMPARISON)


def controllers(spec: CompareSpec) -> tuple[dict[str, dict[str, Any]], dict[str, str], dict[str, str]]:
    """The study's controllers: name -> {values, source, row, feedforward}; the duplicates
    (name -> the controller it equals); the feed-forward twins (without -> with)."""
    base = spec.training.base
    out: dict[str, dict[str, Any]] = {}
    scenarios: dict[str, lfsmc.Scenario] = {}
    duplicates: dict[str, str] = {}

    def add(name: str, values: tuple, source: str, row: str) -> str:
        s = with_values(base, values)
        for other, t in scenarios.items():
            if t == s:
                duplicates[name] = other
                return other
        scenarios[name] = s
        gains = {key: list(getattr(s.follower, attr)) for key, attr in GAINS[s.follower.controller]}
        out[name] = {
            "values": values,
            "source": source,
            "row": row,
            "feedforward": s.follower.feedforward,
            "controller": s.follower.controller,
            "gains": gains,
        }
        return name

    ordered = [r for r in spec.rows if not r.gains] + [r for r in spec.rows if r.gains]
    firsts = [(r, add(r.name, r.values, "default" if r.gains else "given", r.name)) for r in ordered]
    twins: dict[str, str] = {}
    for r, name in firsts:
        ff = out[name]["feedforward"]
        values = tuple((k, v) for k, v in r.values if k != "follower.feedforward") + (("follower.feedforward", not ff),)
        twin = add(f"{r.name}+ff" if not ff else f"{r.name}-noff", values, out[name]["source"], r.name)
        off, on = (twin, name) if ff else (name, twin)
        twins[off] = on
    return out, duplicates, twins


def heldout(spec: CompareSpec, values: tuple, plant: str, seed: int, starts: int) -> lfsmc.SweepSpec:
    """The comparison's held-out sweep of a controller under a plant's condition, drawn
    with the study's seed and number of starts, the spectrum off."""
    condition = {c.name: c for c in spec.conditions}[PLANTS[plant]]
    h = spec.heldout(Row("study", values, ()), condition)
    assert not h.axes and h.repeats == 1, "the comparison's training set has no grid"
    return dataclasses.replace(h, seed=seed, samples=starts, base=h.base.with_value("metrics.spectrum", False))


def gridded(plain: lfsmc.SweepSpec, grid: dict[str, Any], extra: tuple = ()) -> lfsmc.SweepSpec:
    """``plain`` (the same seed, draws and base, ``extra`` values set) with a grid."""
    table = {
        "sweep": {"base": with_values(plain.base, extra), "seed": plain.seed, "samples": plain.samples},
        "grid": grid,
        "random": {c: d.to_dict() for c, d in plain.random},
    }
    return lfsmc.SweepSpec.from_dict(table)


def run(sweep: lfsmc.SweepSpec, workers: int | None) -> Any:
    frame = lfsmc.sweep(sweep, workers=workers, progress=False)
    frame["draw"] = np.asarray(frame.index) % sweep.samples
    return frame


# --------------------------------------------------------------------------- statistics


def wilson(k: int, n: int) -> list[float]:
    return [round(v, 6) for v in robustness.wilson(k, n)]


def converged(rows: Any) -> np.ndarray:
    return np.asarray(rows["converged"] == 1.0)


def rms(rows: Any) -> np.ndarray:
    """rms_e_d, a run that stopped before its tail counted as +inf (the worst)."""
    x = np.asarray(rows["rms_e_d"], dtype=float)
    return np.where(np.isnan(x), np.inf, x)


def finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def median_rms(rows: Any) -> float | None:
    return finite_or_none(float(np.median(rms(rows))))


def mcnemar(a: np.ndarray, b: np.ndarray) -> dict[str, Any]:
    """Exact McNemar test of paired yes/no outcomes: a only, b only, two-sided p."""
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
    n = only_a + only_b
    p = 1.0 if n == 0 else float(stats.binomtest(only_a, n, 0.5).pvalue)
    return {"only_first": only_a, "only_second": only_b, "p": p}


def wilcoxon(a: np.ndarray, b: np.ndarray) -> dict[str, Any]:
    """Wilcoxon signed-rank test of paired values, over the pairs finite in both: pairs,
    median of a - b, two-sided p (1 when every difference is 0)."""
    ok = np.isfinite(a) & np.isfinite(b)
    diff = a[ok] - b[ok]
    if not np.any(diff != 0):
        return {"pairs": int(ok.sum()), "median_difference": 0.0 if ok.any() else None, "p": 1.0}
    return {
        "pairs": int(ok.sum()),
        "median_difference": float(np.median(diff)),
        "p": float(stats.wilcoxon(a[ok], b[ok]).pvalue),
    }


def paired(first: Any, second: Any) -> dict[str, Any]:
    """McNemar on converged and Wilcoxon on rms_e_d of two arms on the same starts."""
    first, second = first.sort_values("draw"), second.sort_values("draw")
    assert np.array_equal(first["draw"], second["draw"])
    return {
        "converged": mcnemar(converged(first), converged(second)),
        "rms_e_d": wilcoxon(rms(first), rms(second)),
    }


def margin(latencies: list[int], ok: list[int], n: int) -> dict[str, Any]:
    """The margin: the largest grid latency up to which every grid point converges from
    >= TARGET of the starts (None where the first fails), the Wilson intervals at it and at
    the next grid point (None past the grid's end: the margin is censored there)."""
    passing = [k / n >= TARGET for k in ok]
    i = -1
    while i + 1 < len(latencies) and passing[i + 1]:
        i += 1
    nxt = i + 1 if i + 1 < len(latencies) else None
    return {
        "samples": latencies[i] if i >= 0 else None,
        "at_least": i == len(latencies) - 1,  # every grid point passed: the margin is beyond the grid
        "fraction": ok[i] / n if i >= 0 else None,
        "ci95": wilson(ok[i], n) if i >= 0 else None,
        "next_samples": latencies[nxt] if nxt is not None else None,
        "next_fraction": ok[nxt] / n if nxt is not None else None,
        "next_ci95": wilson(ok[nxt], n) if nxt is not None else None,
        # the reading: the largest grid latency with >= TARGET, whatever fails below it
        "largest_passing_samples": max((lat for lat, p in zip(latencies, passing) if p), default=None),
    }


def adjust_family(tree: Any) -> int:
    """Holm's adjustment over every test (a dict with a float ``p``) under ``tree``: each gets
    ``p_holm``; returns the family's size."""
    found: list[dict] = []

    def walk(x: Any) -> None:
        if isinstance(x, dict):
            if isinstance(x.get("p"), float):
                found.append(x)
            for v in x.values():
                walk(v)

    walk(tree)
    for test, q in zip(found, holm([t["p"] for t in found])):
        test["p_holm"] = q
    return len(found)


def holm(ps: list[float]) -> list[float]:
    """Holm's step-down adjustment of a family of p-values."""
    order = np.argsort(ps)
    adjusted = np.empty(len(ps))
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(ps) - rank) * ps[i]))
        adjusted[i] = running
    return adjusted.tolist()


# ------------------------------------------------------------------------ (a) margins


def latency_curve(frame: Any, key: str, grid: list[int], ts: float) -> dict[str, Any]:
    """Per grid latency: converged (count, fraction, interval), the leader's and the
    follower's own bands, the median rms_e_d; the margins."""
    n = len(frame) // len(grid)
    b = lfsmc.Scenario.paper().metrics
    counts, leader, follower, medians, alpha, collision = [], [], [], [], [], []
    for lat in grid:
        rows = frame[np.isclose(frame[key], lat * ts)]
        assert len(rows) == n
        counts.append(int(converged(rows).sum()))
        leader.append(float(np.mean(rows["max_e_leader_tail"] < b.band_leader)))
        follower.append(
            int(np.sum((rows["max_abs_e_d_tail"] < b.band_d) & (rows["max_abs_e_alpha_tail"] < b.band_alpha)))
        )
        medians.append(median_rms(rows))
        alpha.append(finite_or_none(float(np.median(np.nan_to_num(rows["max_abs_e_alpha_tail"], nan=np.inf)))))
        collision.append(float(np.mean(rows["collision"] == 1.0)))
    return {
        "converged": [k / n for k in counts],
        "converged_count": counts,
        "converged_ci95": [wilson(k, n) for k in counts],
        "leader_in_band": leader,
        "follower_in_band": [k / n for k in follower],
        "median_rms_e_d_m": medians,
        "median_max_abs_e_alpha_tail_rad": alpha,
        "collision": collision,
        "margin": margin(grid, counts, n),
        "follower_margin": margin(grid, follower, n),
    }


def margins_study(spec, names, twins, grid, seed, starts, workers) -> tuple[dict, dict, dict, dict]:
    ts = spec.training.base.sim.ts
    measurement: dict = {}
    link: dict = {}
    check: dict = {}
    frames: dict = {}
    for plant in PLANTS:
        measurement[plant], link[plant], check[plant] = {}, {}, {}
        for name, c in names.items():
            plain = heldout(spec, c["values"], plant, seed, starts)
            frame = run(gridded(plain, {"measurement.latency": [g * ts for g in grid]}), workers)
            frames[("measurement", plant, name)] = frame
            measurement[plant][name] = latency_curve(frame, "measurement.latency", grid, ts)
            # the invariant: latency 0 is a plain sweep of the same starts, bit for bit
            p = run(plain, workers).sort_values("draw")
            z = frame[frame["measurement.latency"] == 0.0].sort_values("draw")
            check[plant][name] = {
                "plain_sweep_converged": float(converged(p).mean()),
                "identical_metrics": all(
                    np.array_equal(np.asarray(p[m]), np.asarray(z[m]), equal_nan=True) for m in lfsmc.METRIC_NAMES
                ),
            }
            if c["feedforward"]:
                frame = run(gridded(plain, {"link.latency": [g * ts for g in grid]}), workers)
                frames[("link", plant, name)] = frame
                link[plant][name] = latency_curve(frame, "link.latency", grid, ts)
    # paired: feed-forward against none at every measurement latency; every link latency
    # against no feed-forward (the twin at latency 0) and against the ideal link
    tests: dict = {}
    for plant in PLANTS:
        tests[plant] = {}
        for off, on in twins.items():
            if off not in names or on not in names:
                continue
            a, b = frames[("measurement", plant, on)], frames[("measurement", plant, off)]
            by_latency = {
                str(g): paired(
                    a[np.isclose(a["measurement.latency"], g * ts)], b[np.isclose(b["measurement.latency"], g * ts)]
                )
                for g in grid
            }
            la = frames[("link", plant, on)]
            none = b[b["measurement.latency"] == 0.0]
            ideal = la[la["link.latency"] == 0.0]
            tests[plant][f"{on} vs {off}"] = {
                "measurement_latency": by_latency,
                "link_latency_vs_none": {
                    str(g): paired(la[np.isclose(la["link.latency"], g * ts)], none) for g in grid
                },
                "link_latency_vs_ideal": {
                    str(g): paired(la[np.isclose(la["link.latency"], g * ts)], ideal) for g in grid if g
                },
            }
    return measurement, link, tests, check


# ------------------------------------------------------------------------ (b) loss


def loss_settings(ts: float) -> list[tuple[str, dict[str, float]]]:
    out = []
    for label, values in LOSS:
        full = dict(LINK_DEFAULTS) | {"link.jitter": 0.0} | values
        full["link.jitter"] = full["link.jitter"] * ts
        out.append((label, full))
    return out


def burst_numbers(values: dict[str, float]) -> dict[str, float | None]:
    """The Gilbert-Elliott chain's stationary loss rate and mean burst length [messages]."""
    g, b = values["link.p_good_bad"], values["link.p_bad_good"]
    bad = g / (g + b) if g + b > 0 else 0.0
    return {
        "stationary_loss": (1 - bad) * values["link.loss"] + bad * values["link.loss_bad"],
        "mean_bad_run_messages": 1 / b if g > 0 and b > 0 else None,
    }


def loss_study(spec, names, seed, starts, latency, workers) -> dict:
    ts = spec.training.base.sim.ts
    settings = loss_settings(ts)
    labels = [label for label, _ in settings]
    grid = {"link_setting": {key: [v[key] for _, v in settings] for key in settings[0][1]}}
    out: dict = {
        "link_latency_samples": latency,
        "settings": {label: v | burst_numbers(v) for label, v in settings},
    }
    for plant in PLANTS:
        out[plant] = {}
        for name, c in names.items():
            if not c["feedforward"]:
                continue
            plain = heldout(spec, c["values"], plant, seed, starts)
            frames = {
                predict: run(gridded(plain, grid, (("link.latency", latency * ts), ("link.predict", predict))), workers)
                for predict in PREDICTS
            }
            entry: dict = {}
            for predict, frame in frames.items():
                rows = {label: frame[frame["link_setting"] == i] for i, label in enumerate(labels)}
                entry[predict] = {
                    label: {
                        "converged": float(converged(r).mean()),
                        "converged_ci95": wilson(int(converged(r).sum()), len(r)),
                        "median_rms_e_d_m": median_rms(r),
                        "vs_no_loss": paired(r, rows["none"]) if label != "none" else None,
                    }
                    for label, r in rows.items()
                }
            h, e = frames["hold"], frames["extrapolate"]
            entry["extrapolate_vs_hold"] = {
                label: paired(e[e["link_setting"] == i], h[h["link_setting"] == i]) for i, label in enumerate(labels)
            }
            # the same run numbers: the same loss draws for both predictions
            entry["same_seeds"] = bool(np.array_equal(h["seed"], e["seed"]))
            out[plant][name] = entry
    return out


# ------------------------------------------------------------------- (c) string stability


def string_study(followers: int, latencies: list[int]) -> dict:
    ts = formations.base().sim.ts
    rows = []
    for ff, lat in [(False, 0)] + [(True, g) for g in latencies]:
        s = formations.chain_scenario(followers, ff).with_value("link.latency", lat * ts)
        result = lfsmc.simulate(s)
        m, rm = result.metrics(), result.robot_metrics()
        d = result.robots.d[:, 1:]
        rows.append(
            {
                "feedforward": ff,
                "link_latency_samples": lat,
                "completed": result.completed,
                "peak_e_d_tail_m": [rm[f"f{i}"]["max_abs_e_d_tail"] for i in range(1, followers + 1)],
                "peak_e_d_run_m": np.nanmax(np.abs(d - formations.CHAIN_SPACING), axis=0).tolist(),
                "amplification_per_edge": [rm[f"f{i}"]["amplification"] for i in range(2, followers + 1)],
                "amplification": m["amplification"],
                "amplification_total": m["amplification_total"],
                "collision": bool(m["collision"]),
                "min_pair_distance_m": m["min_pair_distance"],
                "converged": bool(m["converged"]),
            }
        )
    b = formations.base()
    return {
        "followers": followers,
        "base": "studies/formation_base.toml",
        "reference": {"kind": b.reference.kind, "radius_m": b.reference.radius, "omega_rad_s": b.reference.omega},
        "t_final_s": b.sim.t_final,
        "plant": b.plant.kind,
        "law": b.follower.law,
        "spacing_m": formations.CHAIN_SPACING,
        "disturbance_leader": formations.DISTURBANCE,
        "ts_s": ts,
        "rows": rows,
    }


def leader_input(spec: CompareSpec, seed: int) -> dict:
    """What the link carries: the leader's applied input over the tail and over the whole run
    of the first start (the leader never sees its follower: the same for every controller)."""
    out = {}
    for plant in PLANTS:
        s = heldout(spec, spec.rows[0].values, plant, seed, 1).scenario(0)
        result = lfsmc.simulate(s)
        u = result.arrays["u_leader"]
        tail = result.t >= (1 - s.metrics.tail_fraction) * s.sim.t_final
        out[plant] = {
            "tail_mean": u[tail].mean(axis=0).tolist(),
            "tail_peak_to_peak": np.ptp(u[tail], axis=0).tolist(),
            "run_peak_to_peak": np.ptp(u, axis=0).tolist(),
            "units": ["m/s", "rad/s"],
        }
    return out


# --------------------------------------------------------------------------- figures


def _ms(samples: list[int], ts: float) -> np.ndarray:
    return np.asarray(samples, dtype=float) * ts * 1e3


def _latency_axis(ax: Any, what: str, x: np.ndarray, label: bool = True) -> None:
    """A symmetric-log latency axis (linear below one sample), ticked at 0 and at the
    grid's powers of four times its first latency."""
    ax.set_xscale("symlog", linthresh=float(x[x > 0].min()) if np.any(x > 0) else 1.0, linscale=0.4)
    ticks = [v for v in x if v == 0 or math.log2(v / x[x > 0].min()) % 2 == 0]
    ax.set_xticks(ticks, [f"{v:g}" for v in ticks])
    ax.minorticks_off()
    if label:
        ax.set_xlabel(f"{what} latency [ms] (symmetric log scale)")
    ax.grid(alpha=0.3)


RMS_CEILING_MM = 1e3
"""The rms axes' top [mm]: a median beyond 1 m (runs that drove apart) is drawn there."""


def _families(results: dict) -> dict[str, int]:
    """A colour per controller family: a controller and its feed-forward twin share one."""
    colour: dict[str, int] = {}
    for off, on in results["twins"].items():
        colour[off] = colour[on] = len(set(colour.values()))
    for name in results["controllers"]:
        colour.setdefault(name, len(set(colour.values())))
    return colour


def figures(out: Path, results: dict) -> None:
    plt = pyplot()
    grid, ts = results["study"]["grid_samples"], results["study"]["ts_s"]
    x = _ms(grid, ts)
    colour = _families(results)
    for kind, title in (("measurement", "measurement"), ("link", "link")):
        curves = results[kind]
        fig, axes = plt.subplots(2, 2, figsize=(13, 8), sharex=True, layout="constrained")
        for j, plant in enumerate(PLANTS):
            for name, c in curves[plant].items():
                kw = {
                    "ls": "-" if results["controllers"][name]["feedforward"] else "--",
                    "marker": "." if results["controllers"][name]["feedforward"] else "x",
                    "color": f"C{colour[name] % 10}",
                }
                axes[0, j].plot(x, c["converged"], label=name, **kw)
                med = np.array([np.nan if v is None else v for v in c["median_rms_e_d_m"]], dtype=float)
                axes[1, j].plot(x, np.minimum(med * 1e3, RMS_CEILING_MM), label=name, **kw)
                off = {on: off for off, on in results["twins"].items()}.get(name)
                if kind == "link" and off is not None:  # what no feed-forward gives, ideal sensing
                    none = results["measurement"][plant][off]["median_rms_e_d_m"][grid.index(0)]
                    if none is not None:
                        axes[1, j].axhline(min(none * 1e3, RMS_CEILING_MM), color=kw["color"], ls="--", lw=0.9)
            axes[0, j].axhline(TARGET, color="k", lw=0.8, ls=":", label=f"{TARGET:.0%} of the starts")
            axes[0, j].set_ylim(-0.02, 1.02)
            axes[0, j].set_title(f"{plant} plant", fontsize=10)
            axes[1, j].set_yscale("log")
            _latency_axis(axes[0, j], title, x, label=False)
            _latency_axis(axes[1, j], title, x)
        axes[0, 0].set_ylabel("starts that converge [share]")
        axes[1, 0].set_ylabel("median rms e_d over the starts [mm]")
        if kind == "link":
            axes[1, j].plot([], [], color="0.4", ls="--", lw=0.9, label="its twin without feed-forward, ideal")
            legend_outside(axes[1, 1], title="median rms e_d")
        legend_outside(axes[0, 1], title="controller" if kind == "link" else "controller (dashed: no feed-forward)")
        fig.suptitle(
            f"{results['study']['starts']} starts a point, {title} latency in whole samples of {ts * 1e3:g} ms; "
            f"a run that stopped counts as the worst rms; medians above {RMS_CEILING_MM / 1e3:g} m drawn at "
            f"{RMS_CEILING_MM / 1e3:g} m",
            fontsize=10,
        )
        save_figure(fig, out / f"margin_{kind}.png")

    loss = results["loss"]
    labels = list(loss["settings"])
    fig, axes = plt.subplots(2, 2, figsize=(13, 8), sharex=True, layout="constrained")
    for j, plant in enumerate(PLANTS):
        for name, entry in loss[plant].items():
            i = colour[name]
            for predict, style in (("hold", "-"), ("extrapolate", ":")):
                f = [entry[predict][lab]["converged"] for lab in labels]
                m = [entry[predict][lab]["median_rms_e_d_m"] for lab in labels]
                m = np.array([np.nan if v is None else v for v in m], dtype=float)
                kw = {"color": f"C{i % 10}", "marker": "o" if predict == "hold" else "x", "ls": style}
                axes[0, j].plot(range(len(labels)), f, label=f"{name}, {predict}", **kw)
                axes[1, j].plot(range(len(labels)), m * 1e3, **kw)
        axes[0, j].axhline(TARGET, color="k", lw=0.8, ls=":")
        axes[0, j].set_ylim(-0.02, 1.02)
        axes[0, j].set_title(f"{plant} plant, link latency {loss['link_latency_samples'] * ts * 1e3:g} ms", fontsize=10)
        axes[1, j].set_yscale("log")
        axes[1, j].set_xticks(range(len(labels)), labels, rotation=30, ha="right")
        axes[1, j].set_xlabel("link setting (table of docs/networks.md)")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("starts that converge [share]")
    axes[1, 0].set_ylabel("median rms e_d over the starts [mm]")
    legend_outside(axes[0, 1], title="controller, prediction")
    save_figure(fig, out / "loss.png")

    st = results["string"]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), layout="constrained", sharey=True)
    depth = np.arange(1, st["followers"] + 1)
    for i, row in enumerate(st["rows"]):
        label = (
            f"feed-forward, link {row['link_latency_samples'] * st['ts_s'] * 1e3:g} ms"
            if row["feedforward"]
            else "no feed-forward"
        )
        style = {"color": "k", "ls": "--"} if not row["feedforward"] else {"color": f"C{i % 10}"}
        for ax, key in ((axes[0], "peak_e_d_tail_m"), (axes[1], "peak_e_d_run_m")):
            ax.plot(depth, np.asarray(row[key], dtype=float) * 1e3, marker="o", label=label, **style)
    for ax, what in ((axes[0], "over the tail (the last 15 s)"), (axes[1], "over the whole run")):
        ax.set_yscale("log")
        ax.set_xlabel("follower's place in the column (depth) [robots]")
        ax.set_title(f"peak |e_d| {what}", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("peak spacing error |d - d*| [mm]")
    legend_outside(axes[1], title=f"column of {st['followers']} followers")
    save_figure(fig, out / "string_stability.png")


# ------------------------------------------------------------------------ the page


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def _ci(ci: list[float] | None) -> str:
    return "-" if ci is None else f"[{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]%"


def _lat(samples: int | None, ts: float) -> str:
    return "-" if samples is None else f"{samples * ts * 1e3:g} ms ({samples})"


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.3g}"


def _p(p: float) -> str:
    return f"{p:.2g}"


def _margin_cell(m: dict, ts: float) -> str:
    if m["samples"] is None:
        return f"none (at 0: {_pct(m['next_fraction'])} {_ci(m['next_ci95'])})"
    head = ">= " if m["at_least"] else ""
    cell = f"{head}{_lat(m['samples'], ts)}: {_pct(m['fraction'])} {_ci(m['ci95'])}"
    if m["next_samples"] is not None:
        cell += f"; {_lat(m['next_samples'], ts)}: {_pct(m['next_fraction'])} {_ci(m['next_ci95'])}"
    return cell


def _feedforward_table(
    results: dict[str, Any], shown: list[int], what: str, column: str, test: str, cell: Callable[[float], str]
) -> str:
    """The page's table of each pair with against without feed-forward at the latencies
    ``shown``: the ``column`` of results["measurement"] for both, and the Holm-adjusted p of
    the pair's ``test``."""
    grid, ts = results["study"]["grid_samples"], results["study"]["ts_s"]
    lines = [
        "| pair (with vs without) | plant | " + " | ".join(f"{g * ts * 1e3:g} ms: {what} (Holm)" for g in shown) + " |",
        "| --- | --- | " + " | ".join("---" for _ in shown) + " |",
    ]
    for plant, pairs in results["feedforward_tests"].items():
        for pair, t in pairs.items():
            on, off = pair.split(" vs ")
            cells = []
            for g in shown:
                i = grid.index(g)
                a = results["measurement"][plant][on][column][i]
                b = results["measurement"][plant][off][column][i]
                cells.append(f"{cell(a)} / {cell(b)}, {_p(t['measurement_latency'][str(g)][test]['p_holm'])}")
            lines.append(f"| `{pair}` | {plant} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def page_tables(results: dict) -> dict[str, str]:
    """The tables of docs/networks.md, from results.json alone (tests/test_studies.py checks
    that the page holds them)."""
    ts = results["study"]["ts_s"]
    out = {}
    for kind in ("measurement", "link"):
        lines = [
            "| controller | gains | feed-forward | kinematic: margin, converged [95% CI]; next point | "
            "wheels: margin, converged [95% CI]; next point | follower's own bands: kinematic / wheels |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for name in results[kind]["kinematic"]:
            c = results["controllers"][name]
            k, w = results[kind]["kinematic"][name], results[kind]["wheels"][name]
            fm = [_lat(x["follower_margin"]["samples"], ts) for x in (k, w)]
            fm = [(">= " if x["follower_margin"]["at_least"] else "") + f for x, f in zip((k, w), fm)]
            lines.append(
                f"| `{name}` | {c['source']} | {'yes' if c['feedforward'] else 'no'} | "
                f"{_margin_cell(k['margin'], ts)} | {_margin_cell(w['margin'], ts)} | {fm[0]} / {fm[1]} |"
            )
        out[kind] = "\n".join(lines)

    grid = results["study"]["grid_samples"]
    shown = [g for g in results["study"]["table_samples"] if g in grid]
    out["feedforward"] = _feedforward_table(
        results, shown, "converged with / without, McNemar p", "converged", "converged", _pct
    )
    out["feedforward_rms"] = _feedforward_table(
        results, shown, "median rms e_d with / without [mm], Wilcoxon p", "median_rms_e_d_m", "rms_e_d", _mm
    )

    link_shown = [g for g in results["study"]["link_table_samples"] if g in grid] or grid[-1:]
    lines = [
        "| controller | plant | no feed-forward | "
        + " | ".join(f"link {g * ts * 1e3:g} ms" for g in link_shown)
        + " | the last against no feed-forward: median paired difference [mm], Wilcoxon p (Holm) |",
        "| --- | --- | --- | " + " | ".join("---" for _ in link_shown) + " | --- |",
    ]
    for plant, pairs in results["feedforward_tests"].items():
        for pair, t in pairs.items():
            on, off = pair.split(" vs ")
            none = results["measurement"][plant][off]["median_rms_e_d_m"][grid.index(0)]
            cells = [_mm(results["link"][plant][on]["median_rms_e_d_m"][grid.index(g)]) for g in link_shown]
            last = t["link_latency_vs_none"][str(link_shown[-1])]["rms_e_d"]
            lines.append(
                f"| `{on}` | {plant} | {_mm(none)} | "
                + " | ".join(cells)
                + f" | {_mm(last['median_difference'])}, {_p(last['p_holm'])} |"
            )
    out["link_rms"] = "\n".join(lines)

    loss = results["loss"]
    labels = list(loss["settings"])
    for plant in PLANTS:
        lines = [
            "| controller | prediction | " + " | ".join(labels) + " |",
            "| --- | --- | " + " | ".join("---" for _ in labels) + " |",
        ]
        for name, entry in loss[plant].items():
            for predict in PREDICTS:
                cells = [
                    f"{_pct(entry[predict][lab]['converged'])}, {_mm(entry[predict][lab]['median_rms_e_d_m'])}"
                    for lab in labels
                ]
                lines.append(f"| `{name}` | {predict} | " + " | ".join(cells) + " |")
            cells = [
                f"{_p(entry['extrapolate_vs_hold'][lab]['converged']['p_holm'])}, "
                f"{_p(entry['extrapolate_vs_hold'][lab]['rms_e_d']['p_holm'])}"
                for lab in labels
            ]
            lines.append(f"| `{name}` | extrapolate vs hold, p (Holm): McNemar, Wilcoxon | " + " | ".join(cells) + " |")
            cells = ["-"] + [
                f"{_p(entry['hold'][lab]['vs_no_loss']['converged']['p_holm'])}, "
                f"{_p(entry['hold'][lab]['vs_no_loss']['rms_e_d']['p_holm'])}"
                for lab in labels[1:]
            ]
            lines.append(f"| `{name}` | hold, against none, p (Holm): McNemar, Wilcoxon | " + " | ".join(cells) + " |")
        out[f"loss_{plant}"] = "\n".join(lines)

    lines = [
        "| setting | link.loss | p_good_bad | p_bad_good | jitter [ms] | stationary loss | mean burst [messages] |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, v in loss["settings"].items():
        burst = "-" if v["mean_bad_run_messages"] is None else f"{v['mean_bad_run_messages']:g}"
        lines.append(
            f"| {label} | {v['link.loss']:g} | {v['link.p_good_bad']:g} | {v['link.p_bad_good']:g} | "
            f"{v['link.jitter'] * 1e3:g} | {v['stationary_loss']:.3g} | {burst} |"
        )
    out["loss_settings"] = "\n".join(lines)

    st = results["string"]
    lines = [
        "| feed-forward, link latency | "
        + " | ".join(f"f{i}" for i in range(1, st["followers"] + 1))
        + " | largest amplification a hop | collision | converged |",
        "| --- | " + " | ".join("---" for _ in range(st["followers"])) + " | --- | --- | --- |",
    ]
    for row in st["rows"]:
        label = f"yes, {row['link_latency_samples'] * st['ts_s'] * 1e3:g} ms" if row["feedforward"] else "no"
        cells = [_mm(v) for v in row["peak_e_d_tail_m"]]
        lines.append(
            f"| {label} | "
            + " | ".join(cells)
            + f" | {row['amplification']:.3g} | {'yes' if row['collision'] else 'no'} | "
            + f"{'yes' if row['converged'] else 'no'} |"
        )
    out["string"] = "\n".join(lines)
    return out


# ------------------------------------------------------------------------------ main


def samples_list(text: str) -> list[int]:
    """Whole samples >= 0, comma-separated, 0 among them (the ideal loop: every
    comparison's baseline)."""
    try:
        values = sorted({int(v) for v in text.split(",") if v.strip()})
    except ValueError:
        values = []
    if not values or values[0] != 0:
        raise argparse.ArgumentTypeError(f"whole samples >= 0, comma-separated, 0 among them (got {text!r})")
    return values


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--starts", type=int, default=200, help="random follower starts a point (default 200)")
    p.add_argument("--seed", type=int, default=SEED, help=f"the study's draw seed (default {SEED})")
    p.add_argument(
        "--grid",
        type=samples_list,
        default=list(GRID),
        help="latencies of the margins, whole samples of 5 ms, comma-separated (default "
        + ",".join(map(str, GRID))
        + ")",
    )
    p.add_argument("--controllers", default=None, help="comma-separated controllers (default: all)")
    p.add_argument(
        "--link-latency",
        type=int,
        default=LINK_LATENCY,
        help=f"the loss study's link latency [samples] (default {LINK_LATENCY})",
    )
    p.add_argument("--chain", type=int, default=9, help="followers of the column (default 9)")
    p.add_argument(
        "--chain-latencies",
        type=samples_list,
        default=list(CHAIN_LATENCIES),
        help="the column's link latencies [samples] (default " + ",".join(map(str, CHAIN_LATENCIES)) + ")",
    )
    p.add_argument("--workers", type=int, default=None, help="threads of the batch engine (default: all cores)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("studies/results/networks"),
        help="the folder of results.json, timings.json and the figures "
        "(default studies/results/networks, under the working directory)",
    )
    a = p.parse_args(argv)
    if a.chain < 2 or a.starts < 1:
        p.error("--chain: at least 2 followers (a hop to amplify); --starts: at least 1")
    began = time.perf_counter()
    spec = load()
    used = {"cma_es": spec.budget.seed, "training": spec.training.seed, "heldout": spec.budget.heldout_seed}
    if a.seed in used.values():
        p.error(f"--seed {a.seed}: the comparison uses the seeds {used}; pick another")
    make_folder(a.out)
    names, duplicates, twins = controllers(spec)
    if a.controllers:
        wanted = a.controllers.split(",")
        unknown = [w for w in wanted if w not in names]
        if unknown:
            p.error(f"--controllers: unknown {unknown} (the study's: {', '.join(names)})")
        names = {n: c for n, c in names.items() if n in wanted}
    ts = spec.training.base.sim.ts
    timings: dict[str, float] = {}

    t = time.perf_counter()
    measurement, link, tests, check = margins_study(spec, names, twins, a.grid, a.seed, a.starts, a.workers)
    timings["margins_s"] = round(time.perf_counter() - t, 2)
    print(f"margins: {timings['margins_s']:.1f} s", file=sys.stderr, flush=True)
    t = time.perf_counter()
    loss = loss_study(spec, names, a.seed, a.starts, a.link_latency, a.workers)
    timings["loss_s"] = round(time.perf_counter() - t, 2)
    print(f"loss: {timings['loss_s']:.1f} s", file=sys.stderr, flush=True)
    t = time.perf_counter()
    string = string_study(a.chain, a.chain_latencies)
    timings["string_s"] = round(time.perf_counter() - t, 2)
    print(f"string stability: {timings['string_s']:.1f} s", file=sys.stderr, flush=True)

    # Holm's adjustment within each family of paired tests: every test of (a), every test
    # of (b); the page quotes the adjusted p-values
    families = {"feedforward_tests": adjust_family(tests), "loss": adjust_family(loss)}
    leader = leader_input(spec, a.seed)

    base = spec.training.base
    results = {
        "study": {
            "comparison": "studies/comparison.toml",
            "seed": a.seed,
            "comparison_seeds": used,
            "starts": a.starts,
            "random": [[c, d.to_dict()] for c, d in spec.training.random],
            "plants": PLANTS,
            "t_final_s": base.sim.t_final,
            "ts_s": ts,
            "tail_fraction": base.metrics.tail_fraction,
            "bands": {
                "d_m": base.metrics.band_d,
                "alpha_rad": base.metrics.band_alpha,
                "leader_m": base.metrics.band_leader,
            },
            "target": TARGET,
            "grid_samples": a.grid,
            "table_samples": [0, 8, 16],
            "link_table_samples": [4, 16, 64, 256, 1024],
            "holm_families": families,
            "lfsmc": lfsmc.__version__,
            "build": _lfsmc.BUILD,
        },
        "controllers": {
            n: {k: c[k] for k in ("source", "row", "feedforward", "controller", "gains")}
            | {"values": [list(v) for v in c["values"]]}
            for n, c in names.items()
        },
        "duplicates": duplicates,
        "twins": {off: on for off, on in twins.items() if off in names and on in names},
        "check": check,
        "leader_input": leader,
        "measurement": measurement,
        "link": link,
        "feedforward_tests": tests,
        "loss": loss,
        "string": string,
    }
    write_text(a.out / "results.json", json.dumps(results, indent=1) + "\n")
    figures(a.out, results)
    timings["total_s"] = round(time.perf_counter() - began, 2)
    write_text(a.out / "timings.json", json.dumps(timings, indent=1) + "\n")
    for name, table in page_tables(results).items():
        print(f"\n<!-- {name} -->\n{table}")
    print(f"\nthe study took {timings['total_s']:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
