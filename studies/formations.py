"""The formation studies of docs/formations.md:

    python studies/formations.py                 # everything
    python studies/formations.py --starts 100 --out quick    # a quicker wedge study

(a) **String stability of a chain**: a column (alpha* = 0, d* = 0.3 m) of R = 2, 4, 8, 16,
    32 followers behind a root with a sine disturbance on the root's (v, omega), kinematic
    plant, the paper's law, with ``follower.feedforward`` false and true: the tail's max
    |e_d| at every depth, the amplification per hop and over the chain, collisions.
(b) **A 7-robot wedge from random starts** on the wheel-level plant, the paper's law and
    ``law = "robust"`` (both robots' sections), through the sweep machinery: the sweep file
    ``studies/formation_wedge.toml`` with its base ``studies/formation_wedge_base.toml``
    (``lfsmc sweep studies/formation_wedge.toml --out T.parquet`` runs the same sweep).
    The study reads them; :func:`wedge_files` is how they were made (tests/test_studies.py
    checks the files are what it makes; ``--inputs DIR`` writes its files into DIR, for a
    change of the design).
(c) **The cost of a run against R**: the wall time of a 60 s run of a column of R robots
    (metrics only, and with the full record), best of a few repeats, one thread.

Every scenario is ``studies/formation_base.toml`` (the paper's, on a circle of 4 m at
0.05 rad/s, so that a 32-robot column fits on it) with a shape of ``lfsmc.formation`` in it.
Writes, under ``--out`` (default ``studies/results/formations`` under the working directory;
never a tracked file): ``results.json`` (every number docs/formations.md quotes but the
wall times), ``timings.json`` (the wall times of (b) and (c): machine-dependent), the
figures, and the wedge's sweep table ``formation_wedge.parquet`` (``--table`` to put it
elsewhere). ``--cost-from TIMINGS.json`` takes (c) from an earlier run's timings instead of
measuring it again (what ``scripts/docs-figures`` does unless told ``--timings``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

import lfsmc
from lfsmc import Scenario
from lfsmc._files import make_folder, write_text
from lfsmc.formation import edges, formation, slots
from lfsmc.plot import legend_outside, pyplot, save_figure

HERE = Path(__file__).resolve().parent
BASE = HERE / "formation_base.toml"
WEDGE_BASE = HERE / "formation_wedge_base.toml"
WEDGE_SWEEP = HERE / "formation_wedge.toml"

CHAIN_LENGTHS = (2, 4, 8, 16, 32)
"""Followers behind the root in the chain study."""
CHAIN_SPACING = 0.3
DISTURBANCE = {"kind": "sine", "amplitude": [0.02, 0.1], "frequency": [1.0, 1.0]}
"""On the root's (v [m/s], omega [rad/s]): amplitude sin(frequency t)."""

WEDGE_N, WEDGE_SPACING, WEDGE_JITTER = 7, 0.5, 0.1
"""The wedge study: robots, d* [m], the followers' start within +-jitter [m] of their slot."""
REACH_D, REACH_ALPHA = 0.025, 0.05
"""The looser criterion of "reaching the formation" on wheels: every follower's tail max
|e_d| <= 2.5 cm and |e_alpha| <= 0.05 rad, the root's tail error <= 1 cm."""

COST_SIZES = (2, 4, 8, 16, 32, 64, 128)


def base() -> Scenario:
    return Scenario.from_toml(BASE)


# ------------------------------------------------------------------------- (a) chain


def chain_scenario(followers: int, feedforward: bool) -> Scenario:
    s = base()
    for key, value in DISTURBANCE.items():
        s = s.with_value(f"disturbance.leader.{key}", value)
    return formation("column", followers + 1, CHAIN_SPACING, base=s.with_value("follower.feedforward", feedforward))


def first_collision(run: lfsmc.SimulationResult) -> float | None:
    """The first time two axle midpoints are closer than 2 body radii (None if never)."""
    xy = run.robots.poses[:, :, :2]
    limit = 2.0 * run.scenario.robot.body_radius
    i, j = np.triu_indices(xy.shape[1], k=1)
    for k in range(0, len(xy), 200):  # in blocks of samples: (block, pairs) at a time
        gaps = np.linalg.norm(xy[k : k + 200, i] - xy[k : k + 200, j], axis=-1)
        hit = np.nonzero(gaps.min(axis=1) < limit)[0]
        if len(hit):
            return float(run.robots.t[k + hit[0]])
    return None


def chain_study() -> dict:
    out: dict = {}
    for feedforward in (False, True):
        rows = []
        for followers in CHAIN_LENGTHS:
            run = lfsmc.simulate(chain_scenario(followers, feedforward))
            m, rm = run.metrics(), run.robot_metrics()
            peaks = [rm[f"f{i}"]["max_abs_e_d_tail"] for i in range(1, followers + 1)]
            hops = [rm[f"f{i}"]["amplification"] for i in range(2, followers + 1)]
            total = m["amplification_total"]
            rows.append(
                {
                    "followers": followers,
                    "completed": run.completed,
                    "max_abs_e_d_tail": peaks,  # depth 1 .. followers
                    "amplification_per_edge": hops,  # depth 2 .. followers
                    "amplification": m["amplification"],
                    "amplification_total": total,
                    "per_hop_geometric": total ** (1.0 / (followers - 1)) if followers > 1 else math.nan,
                    "collision": bool(m["collision"]),
                    "first_collision_s": first_collision(run),
                    "min_pair_distance": m["min_pair_distance"],
                    "converged": bool(m["converged"]),
                }
            )
        # a follower never acts on the robots ahead of it: each chain is the first robots of the longest
        longest = rows[-1]["max_abs_e_d_tail"]
        for row in rows:
            row["prefix_of_longest"] = row["max_abs_e_d_tail"] == longest[: row["followers"]]
        out["feedforward" if feedforward else "no_feedforward"] = rows
    # the 10-robot column of the finding (9 followers), without feed-forward
    run = lfsmc.simulate(chain_scenario(9, False))
    out["column_10"] = {
        "collision": bool(run.metrics()["collision"]),
        "first_collision_s": first_collision(run),
        "amplification_total": run.metrics()["amplification_total"],
    }
    return out


# ------------------------------------------------------------------------- (b) wedge


def wedge_files(starts: int = 1000) -> tuple[Scenario, str]:
    """The wedge's base scenario (studies/formation_wedge_base.toml's) and the text of its
    sweep file (studies/formation_wedge.toml's for 1,000 starts): the root within 0.3 m and
    1 rad of its start on the reference, each follower within WEDGE_JITTER of its slot
    around the root and within 1 rad of the root's heading."""
    s = formation("wedge", WEDGE_N, WEDGE_SPACING, base=base().with_value("plant.kind", "wheels"))
    # the laws alone: the safety filter (on by default with "robust") is docs/safety.md's study
    s = s.with_value("leader.safety", "off").with_value("follower.safety", "off")
    x0, y0, theta0 = s.robots[0].pose
    lines = [
        "# The wedge study of docs/formations.md (written by studies/formations.py): a 7-robot wedge",
        '# from random starts on the wheel-level plant, the paper\'s law and law = "robust".',
        "#   lfsmc sweep studies/formation_wedge.toml --out studies/results/formation_wedge.parquet",
        "[sweep]",
        'base = "formation_wedge_base.toml"',
        "seed = 1",
        f"samples = {starts}",
        "",
        "[grid.law]                      # every robot on the same law",
        '"leader.law" = ["paper", "robust"]',
        '"follower.law" = ["paper", "robust"]',
        "",
        "[random]                        # the root near its start; the followers near their slots around it",
        f'"robots.lead.pose[0]" = {{ uniform = [{x0 - 0.3!r}, {x0 + 0.3!r}] }}',
        f'"robots.lead.pose[1]" = {{ uniform = [{y0 - 0.3!r}, {y0 + 0.3!r}] }}',
        f'"robots.lead.pose[2]" = {{ uniform = [{theta0 - 1.0!r}, {theta0 + 1.0!r}] }}',
    ]
    for r in s.robots[1:]:
        for c in (0, 1):
            off = r.pose[c] - s.robots[0].pose[c]
            lines.append(
                f'"robots.{r.name}.pose[{c}]" = {{ uniform = [{off - WEDGE_JITTER!r}, {off + WEDGE_JITTER!r}], '
                f'relative_to = "robots.lead.pose[{c}]" }}'
            )
        lines.append(f'"robots.{r.name}.pose[2]" = {{ uniform = [-1.0, 1.0], relative_to = "robots.lead.pose[2]" }}')
    return s, "\n".join(lines) + "\n"


WEDGE_BASE_HEADER = (
    "# written by studies/formations.py: lfsmc formation wedge --n 7 --spacing 0.5 "
    "--base studies/formation_base.toml, on the wheel-level plant, safety filter off\n"
)


def write_inputs(folder: Path) -> None:
    """:func:`wedge_files` as the two files of ``folder`` (never studies/ itself unless asked)."""
    scenario, sweep = wedge_files()
    make_folder(folder)
    write_text(folder / WEDGE_BASE.name, WEDGE_BASE_HEADER + scenario.to_toml())
    write_text(folder / WEDGE_SWEEP.name, sweep)


def wedge_study(starts: int, table: Path, workers: int) -> tuple[dict, object, float]:
    """The wedge's numbers, its table and the sweep's wall time [s]."""
    spec = dataclasses.replace(lfsmc.load_sweep(WEDGE_SWEEP), samples=starts)
    began = time.perf_counter()
    frame = lfsmc.sweep(spec, out=table, workers=workers)
    seconds = time.perf_counter() - began
    followers = [f"f{i}" for i in range(1, WEDGE_N)]
    out: dict = {"runs": len(frame), "workers": workers, "laws": {}}
    for law, rows in frame.groupby("follower.law", sort=False):
        reached = (
            rows["status"].isin(["converged", "not-converged"])
            & (rows["max_e_leader_tail"] <= 0.01)
            & np.logical_and.reduce([rows[f"max_abs_e_d_tail.{f}"] <= REACH_D for f in followers])
            & np.logical_and.reduce([rows[f"max_abs_e_alpha_tail.{f}"] <= REACH_ALPHA for f in followers])
        )
        collided = rows["collision"] == 1.0
        out["laws"][law] = {
            "starts": len(rows),
            "status": {k: int(v) for k, v in rows["status"].value_counts().items()},
            "converged": int((rows["status"] == "converged").sum()),
            "reached": int(reached.sum()),
            "collided": int(collided.sum()),
            "reached_and_collided": int((reached & collided).sum()),
            "min_pair_distance_p01_p50": [float(rows["min_pair_distance"].quantile(q)) for q in (0.01, 0.5)],
            "max_abs_e_d_tail_p50_p90": [float(rows["max_abs_e_d_tail"].quantile(q)) for q in (0.5, 0.9)],
            "peak_wheel_speed_follower_p50_p99": [
                float(rows["peak_wheel_speed_follower"].quantile(q)) for q in (0.5, 0.99)
            ],
        }
    # the start at the slots themselves (no randomness), each law
    at_slots = {}
    for law in ("paper", "robust"):
        s = Scenario.from_toml(WEDGE_BASE).with_value("leader.law", law).with_value("follower.law", law)
        m, _ = lfsmc.run_metrics(s)
        at_slots[law] = {
            "converged": bool(m["converged"]),
            "max_abs_e_d_tail": m["max_abs_e_d_tail"],
            "collision": bool(m["collision"]),
        }
    out["at_slots"] = at_slots
    return out, frame, seconds


# -------------------------------------------------------------------------- (c) cost


def best_of(repeats: int, call) -> float:
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        call()
        times.append(time.perf_counter() - began)
    return min(times)


def cost_study() -> list[dict]:
    rows = []
    for n in COST_SIZES:
        s = formation("column", n, CHAIN_SPACING, base=base())
        repeats = 5 if n <= 32 else 3
        metrics_only = best_of(repeats, lambda s=s: lfsmc.run_metrics(s))
        record = best_of(repeats, lambda s=s: lfsmc.simulate(s))
        rows.append(
            {
                "robots": n,
                "metrics_ms": 1e3 * metrics_only,
                "record_ms": 1e3 * record,
                "metrics_ms_per_follower": 1e3 * metrics_only / (n - 1),
            }
        )
    return rows


# ----------------------------------------------------------------------- figures


def figures(out: Path, chain: dict, cost: list[dict], frame) -> None:
    plt = pyplot()

    # the shapes
    fig, axes = plt.subplots(1, 4, figsize=(13, 4.0), layout="constrained")
    for ax, (shape, n) in zip(axes, (("column", 5), ("line", 5), ("wedge", 7), ("diamond", 9))):
        tree = edges(shape, n, 0.3)
        xy = slots(tree)
        index = {e.name: k for k, e in enumerate(tree)}
        for k, e in enumerate(tree):
            if e.leader is not None:
                p = xy[index[e.leader]]
                ax.annotate(
                    "", xy=(-p[1], p[0]), xytext=(-xy[k, 1], xy[k, 0]), arrowprops={"arrowstyle": "->", "color": "0.5"}
                )
        ax.scatter(-xy[:, 1], xy[:, 0], c=["C3"] + ["C0"] * (n - 1), zorder=3)
        for k, e in enumerate(tree):
            ax.annotate(e.name, (-xy[k, 1], xy[k, 0]), textcoords="offset points", xytext=(5, 4), fontsize=8)
        ax.set_title(f"{shape} (n = {n})")
        ax.set_xlim(-0.8, 0.8)
        ax.set_ylim(-1.35, 0.25)
        ax.set_aspect("equal")
        ax.set_xlabel("right of the root [m]")
    axes[0].set_ylabel("ahead of the root [m]")
    fig.suptitle(
        "front-point slots, heading up (red: the root); arrows from each follower to its leader (spacing 0.3 m)"
    )
    save_figure(fig, out / "shapes.png")

    # the chain: max tail |e_d| against depth
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), sharey=True, layout="constrained")
    for ax, key, title in zip(axes, ("no_feedforward", "feedforward"), ("feedforward = false", "feedforward = true")):
        for row in chain[key]:
            peaks = row["max_abs_e_d_tail"]
            ax.semilogy(range(1, len(peaks) + 1), peaks, "o-", ms=3, label=f"{row['followers']} followers")
        ax.set_title(f"column, sine on the root, {title}")
        ax.set_xlabel("depth (hops from the root) [count]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("max |e_d| over the tail [m]")
    legend_outside(axes[1], title="chain of")
    save_figure(fig, out / "chain_errors.png")

    # the cost
    fig, ax = plt.subplots(figsize=(8.6, 4.4), layout="constrained")
    robots = [r["robots"] for r in cost]
    ax.loglog(robots, [r["metrics_ms"] for r in cost], "o-", label="metrics only (run_metrics)")
    ax.loglog(robots, [r["record_ms"] for r in cost], "s-", label="full record (simulate)")
    ax.set_xlabel("robots R [count]")
    ax.set_ylabel("wall time of a 60 s run [ms]")
    ax.set_title("a column of R robots, one thread", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax)
    save_figure(fig, out / "cost.png")

    # the wedge: the closest two robots came, per law
    fig, ax = plt.subplots(figsize=(8.6, 4.4), layout="constrained")
    for law, rows in frame.groupby("follower.law", sort=False):
        ax.hist(rows["min_pair_distance"].clip(upper=0.6), bins=40, range=(0, 0.6), alpha=0.6, label=f"law = {law}")
    ax.axvline(0.2, color="k", lw=1, ls="--", label="contact: 2 body_radius")
    ax.set_xlabel("min_pair_distance over the run [m] (above 0.6 m: in the last bin)")
    ax.set_ylabel("starts [count]")
    ax.set_title(f"7-robot wedge, wheel-level plant, {len(frame) // 2:,} random starts", fontsize=10)
    legend_outside(ax)
    save_figure(fig, out / "wedge_min_pair_distance.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("studies/results/formations"),
        help="the folder of results.json, timings.json, the figures and the table "
        "(default studies/results/formations, under the working directory)",
    )
    parser.add_argument(
        "--table", type=Path, default=None, help="the wedge's table (default OUT/formation_wedge.parquet)"
    )
    parser.add_argument("--starts", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument(
        "--cost-from",
        type=Path,
        default=None,
        help="take the cost study (c) from this timings.json instead of measuring it",
    )
    parser.add_argument(
        "--inputs",
        type=Path,
        default=None,
        help="write the wedge's base scenario and sweep file into this folder, and stop",
    )
    args = parser.parse_args()
    if args.inputs is not None:
        write_inputs(args.inputs)
        print(f"wrote {args.inputs / WEDGE_BASE.name} and {args.inputs / WEDGE_SWEEP.name}")
        return
    make_folder(args.out)
    table = args.table or args.out / "formation_wedge.parquet"
    make_folder(table.parent)
    began = time.perf_counter()
    chain = chain_study()
    print(f"chain: {time.perf_counter() - began:.1f} s")
    wedge, frame, wedge_seconds = wedge_study(args.starts, table, args.workers)
    print(f"wedge: {wedge_seconds:.1f} s")
    cost = json.loads(args.cost_from.read_text())["cost"] if args.cost_from else cost_study()
    write_text(args.out / "results.json", json.dumps({"chain": chain, "wedge": wedge}, indent=1, allow_nan=True) + "\n")
    timings = {"wedge": {"seconds": wedge_seconds, "workers": args.workers}, "cost": cost}
    write_text(args.out / "timings.json", json.dumps(timings, indent=1) + "\n")
    figures(args.out, chain, cost, frame)
    print(
        json.dumps(
            {
                "chain": {
                    k: [
                        (
                            r["followers"],
                            round(r["amplification"], 3),
                            round(r["amplification_total"], 3),
                            r["collision"],
                        )
                        for r in v
                    ]
                    if isinstance(v, list)
                    else v
                    for k, v in chain.items()
                },
                "wedge": wedge["laws"],
                "at_slots": wedge["at_slots"],
                "cost": cost,
            },
            indent=1,
        )
    )
    print(f"total: {time.perf_counter() - began:.1f} s")


if __name__ == "__main__":
    main()
