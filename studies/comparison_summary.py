"""Prints the tables docs/comparison.md quotes, from the folder ``lfsmc compare`` writes.

    lfsmc compare studies/comparison.toml --out studies/results/comparison
    python studies/comparison_summary.py studies/results/comparison

Each table is controllers x conditions (a chosen subset of the 18) of one column of
comparison.csv, as markdown.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

KINEMATIC = ("nominal", "constant", "slow-sine", "fast-sine", "bounded-random", "noise", "ts-1ms", "ts-20ms")
WHEELS = ("wheels", "wheels-constant", "wheels-slow-sine", "wheels-fast-sine", "wheels-bounded-random",
          "wheels-noise", "wheels-ts-20ms")


def cell(value: float, column: str) -> str:
    if column in ("converged",):
        return f"{100 * value:.0f}%"
    if column in ("collisions", "failed"):
        return f"{value:.0f}"
    return f"{value:.2g}"


def table(frame: pd.DataFrame, column: str, conditions: tuple[str, ...], scale: float = 1.0) -> str:
    rows = list(dict.fromkeys(frame["controller"]))
    t = frame.pivot(index="controller", columns="condition", values=column).loc[rows, list(conditions)] * scale
    lines = ["| controller | " + " | ".join(conditions) + " |", "|---" * (len(conditions) + 1) + "|"]
    for name, values in t.iterrows():
        lines.append(f"| {name} | " + " | ".join(cell(v, column) for v in values) + " |")
    return "\n".join(lines)


def main(folder: Path) -> None:
    frame = pd.read_csv(folder / "comparison.csv")
    for title, column, scale in (
        ("median rms_e_d [mm]", "rms_e_d_median", 1e3),
        ("median rms_e_alpha [mrad]", "rms_e_alpha_median", 1e3),
        ("median ripple_e_d [mm]", "ripple_e_d_median", 1e3),
        ("median chatter_tv_follower [(m/s + rad/s)/s]", "chatter_tv_follower_median", 1.0),
        ("median chatter_hf_follower", "chatter_hf_follower_median", 1.0),
        ("held-out cost", "cost", 1.0),
    ):
        for conditions in (KINEMATIC, WHEELS):
            print(f"## {title}\n\n{table(frame, column, conditions, scale)}\n")
    for column in ("converged", "collisions"):
        print(f"## {column}\n\n{table(frame, column, WHEELS)}\n")
    print("## best held-out cost per condition (paper-gains' rank of 11)\n")
    for condition, g in frame.groupby("condition", sort=False):
        g = g.sort_values("cost", kind="stable")
        rank = list(g["controller"]).index("paper-gains") + 1
        print(f"- {condition}: {', '.join(g['controller'][:3])}; paper-gains {rank}")
    history = pd.read_csv(folder / "history.csv")
    print("\n## training cost of the tuned gains\n")
    for name, h in history.groupby("controller", sort=False):
        print(f"- {name}: {h['best_so_far'].iloc[-1]:.3g} after {len(h)} generations")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "studies/results/comparison"))
