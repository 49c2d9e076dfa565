"""Prints the tables docs/comparison.md quotes, from the folder ``lfsmc compare`` writes.

    lfsmc compare studies/comparison.toml --out studies/results/comparison
    python studies/comparison_summary.py studies/results/comparison

Each table is controllers x conditions of one column of comparison.csv, as markdown: the
conditions on ideal unicycles and those on the wheel-level plant of studies/comparison.toml
in their own tables, in that order, and any other condition of the folder's comparison (a
smaller one, such as studies/comparison_small.toml's) in a third. Controllers and
conditions are the folder's own; the summary never assumes the full study's.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

KINEMATIC = ("nominal", "constant", "slow-sine", "fast-sine", "bounded-random", "noise", "ts-1ms", "ts-20ms")
WHEELS = (
    "wheels",
    "wheels-constant",
    "wheels-slow-sine",
    "wheels-fast-sine",
    "wheels-bounded-random",
    "wheels-noise",
    "wheels-ts-20ms",
)


def cell(value: float, column: str) -> str:
    if column in ("converged",):
        return f"{100 * value:.0f}%"
    if column in ("collisions", "failed"):
        return f"{value:.0f}"
    return f"{value:.2g}"


def groups(frame: pd.DataFrame) -> list[tuple[str, ...]]:
    """The folder's conditions in the tables' groups: the full study's two, then the rest
    (empty groups left out)."""
    present = list(dict.fromkeys(frame["condition"]))
    known = [tuple(c for c in group if c in present) for group in (KINEMATIC, WHEELS)]
    rest = tuple(c for c in present if c not in KINEMATIC + WHEELS)
    return [g for g in (*known, rest) if g]


def table(frame: pd.DataFrame, column: str, conditions: tuple[str, ...], scale: float = 1.0) -> str:
    rows = list(dict.fromkeys(frame["controller"]))
    t = frame.pivot(index="controller", columns="condition", values=column).loc[rows, list(conditions)] * scale
    lines = ["| controller | " + " | ".join(conditions) + " |", "|---" * (len(conditions) + 1) + "|"]
    for name, values in t.iterrows():
        lines.append(f"| {name} | " + " | ".join(cell(v, column) for v in values) + " |")
    return "\n".join(lines)


def main(folder: Path) -> int:
    path = folder / "comparison.csv"
    if not path.is_file():
        print(f"comparison_summary: {path}: no such file (the folder lfsmc compare --out wrote?)", file=sys.stderr)
        return 2
    frame = pd.read_csv(path)
    for title, column, scale in (
        ("median rms_e_d [mm]", "rms_e_d_median", 1e3),
        ("median rms_e_alpha [mrad]", "rms_e_alpha_median", 1e3),
        ("median ripple_e_d [mm]", "ripple_e_d_median", 1e3),
        ("median chatter_tv_follower [(m/s + rad/s)/s]", "chatter_tv_follower_median", 1.0),
        ("median chatter_hf_follower", "chatter_hf_follower_median", 1.0),
        ("held-out cost", "cost", 1.0),
    ):
        for conditions in groups(frame):
            print(f"## {title}\n\n{table(frame, column, conditions, scale)}\n")
    plant = [g for g in groups(frame) if set(g) <= set(WHEELS)] or groups(frame)
    for column in ("converged", "collisions"):
        for conditions in plant:
            print(f"## {column}\n\n{table(frame, column, conditions)}\n")
    controllers = list(dict.fromkeys(frame["controller"]))
    print(f"## best held-out cost per condition (paper-gains' rank of {len(controllers)})\n")
    for condition, g in frame.groupby("condition", sort=False):
        g = g.sort_values("cost", kind="stable")
        rank = list(g["controller"]).index("paper-gains") + 1
        print(f"- {condition}: {', '.join(g['controller'][:3])}; paper-gains {rank}")
    history = pd.read_csv(folder / "history.csv")
    print("\n## training cost of the tuned gains\n")
    for name, h in history.groupby("controller", sort=False):
        print(f"- {name}: {h['best_so_far'].iloc[-1]:.3g} after {len(h)} generations")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "studies/results/comparison")))
