"""One check for a sweep whose runs differ in a model's keys (tests/test_networks.py,
tests/test_sensing.py): the runs share lock-step groups, and the table must be the same bit
for bit as one run a chunk, each row its run's own metrics, and the values must move the
runs."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

import lfsmc
from lfsmc import Scenario


def assert_lanes_are_runs_alone(folder: Path, base: Scenario, grid: str, random: str) -> None:
    """A sweep of 16 runs over ``base`` (its ``[grid]`` and ``[random]`` lines given, two
    values a grid key), run in groups and one run a chunk."""
    from lfsmc.sweep import load_sweep, sweep

    (folder / "base.toml").write_text(base.to_toml())
    (folder / "s.toml").write_text(
        f'[sweep]\nbase = "base.toml"\nseed = 3\nsamples = 4\n[grid]\n{grid}\n[random]\n{random}\n'
    )
    grouped = sweep(folder / "s.toml", workers=2)
    alone = sweep(folder / "s.toml", workers=1, chunk_size=1)
    pd.testing.assert_frame_equal(grouped, alone, check_exact=True)
    spec = load_sweep(folder / "s.toml")
    for run in (0, 5, 15):
        metrics, _ = lfsmc.run_metrics(spec.scenario(run))
        assert float(metrics["rms_e_d"]) == grouped.loc[run, "rms_e_d"], run
    assert grouped["rms_e_d"].nunique() > 8  # the values move the runs
