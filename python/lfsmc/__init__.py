"""lfsmc: leader-follower formation control of differential-drive robots with
second-order sliding modes (a Rust core, a Python API, a CLI).

Typical use::

    import lfsmc
    run = lfsmc.simulate(lfsmc.Scenario.paper())
    run.metrics()["rms_e_d"]
"""

# first, and importing built-ins only: in the lfsmc command, SIGINT or SIGTERM during the
# imports below is recorded and handed to cli.main (lfsmc._startup)
from ._startup import guard as _guard_startup

_guard_startup()

from . import _lfsmc
from .errors import CoincidentFrontPointsError, LfsmcError, ScenarioError, SimulationError

# the scenario's names, re-exported; scenario.py imports the same list from _sections and
# both __all__ lists name them: the lists repeat by design
from .scenario import (
    Disturbance,
    Disturbances,
    Follower,
    Formation,
    Leader,
    Link,
    Measurement,
    MetricsConfig,
    Plant,
    Reference,
    Robot,
    Safety,
    Scenario,
    Sensor,
    Sim,
)
from .simulate import METRIC_NAMES, RECORD_FIELDS, SimulationResult, run_metrics, simulate

# lfsmc.sweep is the function (lfsmc.sweep(...)); the package of the same name stays
# importable by its path (from lfsmc.sweep import SweepSpec, from lfsmc.sweep.spec import ...)
from .sweep import SweepSpec, load_sweep, read_results, sweep

__version__: str = _lfsmc.__version__

__all__ = [
    "METRIC_NAMES",
    "RECORD_FIELDS",
    "CoincidentFrontPointsError",
    "Disturbance",
    "Disturbances",
    "Follower",
    "Formation",
    "Leader",
    "LfsmcError",
    "Link",
    "Measurement",
    "MetricsConfig",
    "Plant",
    "Reference",
    "Robot",
    "Safety",
    "Scenario",
    "ScenarioError",
    "Sensor",
    "Sim",
    "SimulationError",
    "SimulationResult",
    "SweepSpec",
    "__version__",
    "load_sweep",
    "read_results",
    "run_metrics",
    "simulate",
    "sweep",
]
