"""The safety study of docs/safety.md: the robust law with and without its safety filter.

    python studies/safety.py                      # the full study
    python studies/safety.py --n 500 --wedge 100 --out quick   # a quick one

(a) **The pair**: docs/robustness.md's 10,000 random starts (studies/robustness.py's
``draw_starts``, the wheel-level plant, exact sensing, 60 s), ``law = "robust"`` for both
robots, ``safety = "off"`` and ``"on"``: reach rate (the ``converged`` metric), collisions
(``collision``: the axle midpoints came closer than 2 robot.body_radius), settling times,
peak wheel demand, the samples the filter acted at and braked at, and the batch's wall time
(the filter's cost). Starts whose bodies overlap at t = 0 (midpoints closer than 2
body_radius: no filter can undo that) are counted apart.

(b) **A 7-robot wedge** from 1,000 random starts (docs/formations.md's study,
studies/formation_wedge.toml: the same base and the same draws; the sweep file
studies/safety_wedge.toml, which :func:`wedge_sweep_text` derives from it and
tests/test_studies.py checks), ``law = "robust"`` for every robot, with and without the
filter: how many reach the formation and how many collide.

Writes ``results.json``, ``timings.json`` (the batches' wall times: machine-dependent, apart
from the results) and the figures ``closest_runs.png`` (the distance to the nearest robot
over time for the closest runs without the filter, with and without it) and
``where_it_acts.png`` (one such run's paths, the samples where the filter changed a command
marked) under ``--out`` (default ``studies/results/safety`` under the working directory;
never a tracked file). Reads its inputs, never writes them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

import lfsmc
from lfsmc import _lfsmc
from lfsmc._files import make_folder, write_text
from lfsmc.plot import legend_outside, pyplot, save_figure

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import robustness  # noqa: E402  (the study's starts and base scenario)

WEDGE_SWEEP = HERE / "formation_wedge.toml"
SAFETY_WEDGE = HERE / "safety_wedge.toml"
BODY = lfsmc.Robot().body_radius


def pair_runs(poses: np.ndarray, safety: str) -> tuple[dict[str, np.ndarray], float]:
    """Every start on the robust law with the filter ``safety``; the columns and the wall time."""
    start = time.perf_counter()
    cols = robustness.run_law("robust", poses, safety=safety)
    return cols, time.perf_counter() - start


def percentiles(x: np.ndarray) -> dict[str, float | None]:
    out = {}
    for q in (50, 90, 99):
        v = float(np.percentile(x, q, method="inverted_cdf")) if len(x) else float("nan")
        out[f"p{q}"] = v if np.isfinite(v) else None
    return out


def pair_summary(cols: dict[str, np.ndarray], apart: np.ndarray) -> dict:
    """The study's numbers over the starts whose bodies are apart at t = 0."""
    success = cols["success"][apart]
    settle = np.where(cols["success"], cols["settling_time"], np.inf)[apart]
    wheel = np.maximum(cols["peak_wheel_speed_leader"], cols["peak_wheel_speed_follower"])[apart]
    k, n = int(success.sum()), int(apart.sum())
    return {
        "starts": n,
        "reached": k / n,
        "reached_ci95": robustness.wilson(k, n),
        "collisions": int((cols["collision"][apart] == 1).sum()),
        "min_pair_distance_m": float(np.min(cols["min_pair_distance"][apart])),
        "settling_time_s": percentiles(settle),
        "peak_wheel_speed_rad_s": {"p99": float(np.percentile(wheel, 99)), "max": float(np.max(wheel))},
        "runs_where_it_acted": int((cols["safety_samples"][apart] > 0).sum()),
        "runs_where_it_braked": int((cols["safety_infeasible_samples"][apart] > 0).sum()),
        "stopped": int(sum(kind != "" for kind in cols["kind"])),
    }


def wedge_sweep_text(starts: int) -> str:
    """studies/formation_wedge.toml with the law fixed to robust and the filter gridded:
    studies/safety_wedge.toml's text for 1,000 starts."""
    table = tomllib.loads(WEDGE_SWEEP.read_text())
    lines = [
        "# written by studies/safety.py: the wedge of docs/formations.md, robust, filter off and on",
        "[sweep]",
        f'base = "{table["sweep"]["base"]}"',
        f"seed = {table['sweep']['seed']}",
        f"samples = {starts}",
        "",
        "[grid]",
        '"leader.law" = ["robust"]',
        '"follower.law" = ["robust"]',
        "",
        "[grid.filter]",
        '"leader.safety" = ["off", "on"]',
        '"follower.safety" = ["off", "on"]',
        "",
        "[random]",
    ]
    for key, rule in table["random"].items():
        low, high = rule["uniform"]
        relative = f', relative_to = "{rule["relative_to"]}"' if "relative_to" in rule else ""
        lines.append(f'"{key}" = {{ uniform = [{low!r}, {high!r}]{relative} }}')
    return "\n".join(lines) + "\n"


def wedge_summary(starts: int) -> tuple[dict, float]:
    """The wedge's numbers, and the sweep's wall time [s]."""
    spec = dataclasses.replace(lfsmc.load_sweep(SAFETY_WEDGE), samples=starts)
    start = time.perf_counter()
    frame = lfsmc.sweep(spec, workers=1)
    seconds = time.perf_counter() - start
    band = 0.025  # docs/formations.md's band for "reached" (the arms' errors grow with depth)
    result = {"starts": starts, "reached_band_m": band}
    for mode in ("off", "on"):
        rows = frame[frame["follower.safety"] == mode]
        reached = rows["max_abs_e_d_tail"] < band  # NaN (a run that stopped) is not reached
        result[mode] = {
            "reached": float(np.mean(reached)),
            "collisions": int((rows["collision"] == 1).sum()),
            "min_pair_distance_m": float(rows["min_pair_distance"].min()),
            "runs_where_it_acted": int((rows["safety_samples"] > 0).sum()),
            "runs_where_it_braked": int((rows["safety_infeasible_samples"] > 0).sum()),
        }
    return result, seconds


def nearest_distance(run: lfsmc.SimulationResult) -> np.ndarray:
    xy = run.robots.poses[:, :, :2]
    gaps = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    gaps[:, np.arange(gaps.shape[1]), np.arange(gaps.shape[1])] = np.inf
    return gaps.min(axis=(1, 2))


def figures(poses: np.ndarray, off: dict[str, np.ndarray], apart: np.ndarray, out: Path) -> None:
    plt = pyplot()

    order = np.argsort(np.where(apart, off["min_pair_distance"], np.inf))[:5]
    fig, ax = plt.subplots(figsize=(9.5, 4.2), layout="constrained")
    runs = {}
    for j in order:
        p = poses[j]
        for mode, style in (("off", ":"), ("on", "-")):
            s = robustness.base_scenario("robust", "wheels", safety=mode)
            s = s.with_value("leader.pose", list(p[:3])).with_value("follower.pose", list(p[3:]))
            s = s.with_value("sim.t_final", 15.0)
            run = lfsmc.simulate(s)
            runs[(j, mode)] = run
            ax.plot(
                run.t,
                nearest_distance(run),
                style,
                lw=1.1,
                color=f"C{list(order).index(j)}",
                label=f"start {j}, filter {mode}",
            )
    ax.axhline(2 * BODY, color="k", lw=0.8, label="contact: 2 body_radius")
    ax.axhline(2 * BODY + lfsmc.Safety().margin, color="k", lw=0.6, ls="--", label="2 body_radius + margin")
    ax.set(xlabel="t [s]", ylabel="distance between axle midpoints [m]", ylim=(0, 0.6), xlim=(0, 15))
    ax.set_title("the five closest starts without the filter (dotted) and with it (solid)", fontsize=10)
    legend_outside(ax)
    save_figure(fig, out / "closest_runs.png")

    run = runs[(order[0], "on")]
    fig, ax = plt.subplots(figsize=(7.6, 5.6), layout="constrained")
    for i, name in enumerate(run.robots.names):
        xy = run.robots.poses[:, i, :2]
        ax.plot(xy[:, 0], xy[:, 1], lw=1, label=f"{name}'s axle midpoint")
        acted = run.robots.safety_active[:, i]
        ax.plot(xy[acted, 0], xy[acted, 1], ".", ms=3, color="r")
    ax.plot([], [], ".", color="r", label="the filter changed the command")
    ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]")
    ax.set_title(f"start {order[0]}, the first 15 s: where the filter acted", fontsize=10)
    legend_outside(ax)
    save_figure(fig, out / "where_it_acts.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="pair starts (default 10,000)")
    parser.add_argument("--wedge", type=int, default=1000, help="wedge starts (default 1,000)")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("studies/results/safety"),
        help="the folder of results.json, timings.json and the figures "
        "(default studies/results/safety, under the working directory)",
    )
    args = parser.parse_args()
    make_folder(args.out)
    poses = robustness.draw_starts(args.n)
    apart = np.hypot(*(poses[:, :2] - poses[:, 3:5]).T) >= 2 * BODY
    off, t_off = pair_runs(poses, "off")
    on, t_on = pair_runs(poses, "on")
    wedge, t_wedge = wedge_summary(args.wedge)
    results = {
        "pair": {
            "starts": args.n,
            "overlapping_at_start": int((~apart).sum()),
            "off": pair_summary(off, apart),
            "on": pair_summary(on, apart),
        },
        "wedge": wedge,
        "build": _lfsmc.BUILD,
    }
    timings = {"pair": {"off": {"batch_seconds": t_off}, "on": {"batch_seconds": t_on}}, "wedge": {"seconds": t_wedge}}
    figures(poses, off, apart, args.out)
    write_text(args.out / "results.json", json.dumps(results, indent=2) + "\n")
    write_text(args.out / "timings.json", json.dumps(timings, indent=2) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
