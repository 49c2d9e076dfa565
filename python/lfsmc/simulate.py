"""Run one scenario: :func:`simulate` and its :class:`SimulationResult`.

The closed loop runs in the Rust core (``lfsmc._lfsmc``) with the GIL released; this
module only converts and keeps the result together with the scenario that made it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _lfsmc
from .errors import ScenarioError
from .scenario import MAX_RECORD_SAMPLES, Scenario

#: The record's arrays, in order: one row per sample k (see the README's file formats).
RECORD_FIELDS: tuple[str, ...] = tuple(name for name, _, _ in _lfsmc.RECORD_FIELDS)

#: Every metric's name, in the order of the sweep table's columns.
METRIC_NAMES: tuple[str, ...] = tuple(_lfsmc.METRIC_NAMES)

_NPZ_FORMAT = "lfsmc-run-1"


@dataclass(frozen=True)
class SimulationResult:
    """One simulated run: the scenario, every recorded array, the metrics, how it ended.

    Arrays have one row per sample k (t_k = k ts): ``t`` [s] (N); ``leader``, ``follower``
    (N, 3) axle-midpoint poses x [m], y [m], theta [rad] (unwrapped); ``reference``,
    ``leader_front``, ``follower_front`` (N, 2) [m]; ``d`` [m], ``alpha`` [rad] (N);
    ``e_leader`` [m], ``e_eta`` [m, rad] (N, 2); ``u_leader``, ``u_follower`` (N, 2) held
    inputs (v [m/s], omega [rad/s]) over [t_k, t_k+1); ``sigma_*``, ``nu_*`` (N, 2) the
    controllers' sliding variables and nu_k; ``det_b`` (N); ``singular`` (N, bool) where the
    singularity policy acted; ``measured_leader``, ``measured_follower`` (N, 3) the poses the
    controllers saw (the true ones with exact sensing). Access them as attributes
    (``result.d``) or ``result["d"]``.
    """

    scenario: Scenario
    arrays: dict[str, np.ndarray] = field(repr=False)
    _metrics: dict[str, Any] = field(repr=False)
    #: ``None`` for a run that completed, else ``(kind, message)``: kind is "coincident"
    #: (the front points met) or "non-finite".
    stop: tuple[str, str] | None = None
    #: the build that computed it (``lfsmc._lfsmc.BUILD``: version and numerics revision,
    #: docs/determinism.md); "" for a file written before builds were recorded
    build: str = _lfsmc.BUILD

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = object.__getattribute__(self, "arrays")
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"{type(self).__name__!r} has no attribute {name!r}")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    @property
    def completed(self) -> bool:
        """True when every sample of the scenario was run."""
        return self.stop is None

    def metrics(self) -> dict[str, Any]:
        """The run's metrics (a copy); names, units and criteria in docs/metrics.md."""
        return dict(self._metrics)

    def save(self, path: str | os.PathLike) -> None:
        """Writes the run to ``.npz``: every array, plus ``scenario_toml``, ``metrics_json``,
        ``stop_json`` and ``build`` as text, so :meth:`load` gives the same result back."""
        # through a file object, so numpy writes exactly `path` (it appends .npz to names)
        with open(path, "wb") as file:
            self._write_npz(file)

    def _write_npz(self, file: Any) -> None:
        np.savez_compressed(
            file,
            format=np.array(_NPZ_FORMAT),
            scenario_toml=np.array(self.scenario.to_toml()),
            # Python's JSON extension keeps inf (never settled) apart from NaN (undefined)
            metrics_json=np.array(json.dumps(self._metrics, allow_nan=True)),
            stop_json=np.array(json.dumps(self.stop)),
            build=np.array(self.build),
            **self.arrays,
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Reads a run written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as npz:
                if "format" not in npz.files or str(npz["format"]) != _NPZ_FORMAT:
                    raise ScenarioError(f"{os.fspath(path)}: not an lfsmc run file")
                arrays = {name: npz[name] for name in RECORD_FIELDS}
                scenario = Scenario.from_toml_string(str(npz["scenario_toml"]), source=os.fspath(path))
                metrics = _from_json_safe(json.loads(str(npz["metrics_json"])))
                stop = json.loads(str(npz["stop_json"]))
                build = str(npz["build"]) if "build" in npz.files else ""
        except (OSError, ValueError, KeyError) as exc:
            if isinstance(exc, ScenarioError):
                raise
            raise ScenarioError(f"{os.fspath(path)}: cannot read the run file ({exc})") from None
        return cls(scenario, arrays, metrics, tuple(stop) if stop else None, build)


def _from_json_safe(metrics: dict[str, Any]) -> dict[str, Any]:
    """Files of lfsmc 0.1 wrote a settling time of +inf as null."""
    return {k: (float("inf") if v is None else v) for k, v in metrics.items()}


def simulate(scenario: Scenario | str | os.PathLike | None = None) -> SimulationResult:
    """Simulates one scenario with its full record.

    Parameters
    ----------
    scenario : Scenario, or path to a scenario TOML file, optional
        The run; ``None`` is :meth:`Scenario.paper`.

    Returns
    -------
    SimulationResult
        A run that met coincident front points or a non-finite value stops there: its
        ``stop`` says why and its arrays hold every sample before it.

    Raises
    ------
    ScenarioError
        For an invalid scenario, or one whose record would exceed
        ``MAX_RECORD_SAMPLES`` samples (use :func:`lfsmc.sweep` for metrics only).
    """
    if scenario is None:
        scenario = Scenario.paper()
    elif not isinstance(scenario, Scenario):
        scenario = Scenario.from_toml(scenario)
    n = scenario.n_samples()
    if n > MAX_RECORD_SAMPLES:
        raise ScenarioError(
            f"sim.t_final: a full record of {n} samples would not fit in memory "
            f"(at most {MAX_RECORD_SAMPLES}); sweeps compute metrics only"
        )
    table, metrics, stop = _lfsmc.simulate(scenario.to_json())
    return SimulationResult(scenario, _split_record(table), metrics, stop)


def _split_record(table: np.ndarray) -> dict[str, np.ndarray]:
    """The core's (N, ROW) record as named arrays: views of its columns (no copies)."""
    arrays = {}
    for name, offset, width in _lfsmc.RECORD_FIELDS:
        arrays[name] = table[:, offset] if width == 1 else table[:, offset : offset + width]
    arrays["singular"] = arrays["singular"].astype(bool)
    return arrays


def run_metrics(scenario: Scenario) -> tuple[dict[str, Any], tuple[str, str] | None]:
    """Runs a scenario to its metrics only (no record, constant memory, up to 1e9 samples).

    Returns ``(metrics, stop)`` as :func:`simulate`'s result has them.
    """
    return _lfsmc.run_metrics(scenario.to_json())
