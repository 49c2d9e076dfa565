"""Tuning a controller's gains by CMA-ES on a training set of scenarios (``lfsmc tune``).

A *tuning file* (TOML; the full format is ``docs/comparison.md``) is a sweep file, whose
runs are the training set, plus what to tune and how to score it::

    [sweep]            # the training set, exactly as in a sweep file (docs/studies.md)
    base = "paper"
    seed = 1
    samples = 200
    [random]
    "follower.pose[0]" = { uniform = [0.0, 0.2] }

    [tune]
    seed = 0           # CMA-ES's seed, integer >= 0 (default 0)
    generations = 20   # the budget: generations x population candidates (both required)
    population = 16
    sigma = 0.25       # the first step, a fraction of each key's log range (default 0.25)
    heldout_seed = 2   # the held-out set: the training sweep with this seed (default sweep.seed + 1)
    heldout_samples = 200   # its draws (default: sweep.samples)

    [tune.gains]       # one real number each; 0 < low < high; start: default the base's value
    "follower.k1[0]" = { bounds = [0.05, 20.0] }
    "follower.k2[0]" = { bounds = [0.05, 20.0], start = 1.0 }

    [cost]
    weights = { rms_e_d = 1.0, rms_e_alpha = 0.1 }   # metrics of docs/metrics.md
    worst = 0.0           # weight of the worst run's cost (default 0)
    not_converged = 1.0   # added to a completed run that is not converged (default 1)
    collision = 1.0       # added when two robots collide: the collision metric (default 1)
    failed = 10.0         # the cost of a run that did not complete (default 10)

CMA-ES searches [0, 1]^n, each key's log range between its bounds; every generation is one
call of the batch engine with all the candidates on the same training runs and seeds
(common random numbers). The start values run with the first generation; the result is the
best candidate seen (the start included), so it is never worse than the start on the
training set. The same file gives the same result, bit for bit, whatever the workers.
"""

from .report import REPORT_FILES, report_dir, tuned_toml, write_report, write_tuned
from .search import TuneInterrupted, TuneResult, tune
from .spec import Budget, Cost, Gain, TuneSpec, load_tune

__all__ = [
    "REPORT_FILES",
    "Budget",
    "Cost",
    "Gain",
    "TuneInterrupted",
    "TuneResult",
    "TuneSpec",
    "load_tune",
    "report_dir",
    "tune",
    "tuned_toml",
    "write_report",
    "write_tuned",
]
