"""Comparing formation controllers (``lfsmc compare``): each tuned by the same CMA-ES budget
on the same training set (or given its gains), then all of them on the same held-out runs
under each condition (disturbances, noise, sampling periods, plants).

A *comparison file* (TOML; the full format is ``docs/comparison.md``)::

    [sweep]              # the training set, exactly as in a sweep file (docs/studies.md)
    base = "paper"
    seed = 1
    samples = 100
    [random]
    "follower.pose[0]" = { uniform = [0.0, 0.2] }

    [compare]            # the budget of every tuned controller, the held-out set, the figures' axes
    seed = 0
    generations = 12
    population = 12
    heldout_seed = 2
    heldout_samples = 100
    error = "rms_e_d"                    # the error axis (default)
    chattering = "chatter_tv_follower"   # the chattering axis (default)

    [cost]               # as in a tuning file
    weights = { rms_e_d = 1.0, rms_e_alpha = 0.1 }

    [controllers.super-twisting]         # one table a controller: scenario values ...
    "follower.controller" = "super-twisting"
    [controllers.super-twisting.tune]    # ... and the keys it tunes (like [tune.gains])
    "follower.k1[0]" = { bounds = [0.05, 50.0] }

    [controllers.proportional]           # no tune table: evaluated with the values given
    "follower.controller" = "proportional"
    "follower.k" = [2.0, 3.0]

    [conditions.nominal]                 # one table a condition: values set on every held-out run
    [conditions.fast-sine]
    "disturbance.follower.kind" = "sine"
    "disturbance.follower.amplitude" = [0.05, 0.25]
    "disturbance.follower.frequency" = [5.0, 5.0]

The paper's law with the paper's gains (``paper-gains``) is always the first controller.
"""

from .report import FILES, write_comparison
from .run import TABLE_METRICS, CompareResult, compare
from .spec import PAPER_ROW, CompareSpec, Condition, Row, load_compare

__all__ = [
    "FILES",
    "PAPER_ROW",
    "TABLE_METRICS",
    "CompareResult",
    "CompareSpec",
    "Condition",
    "Row",
    "compare",
    "load_compare",
    "write_comparison",
]
