"""Axis labels with units for the columns of a sweep's table, the metrics of docs/metrics.md
and the scenario's keys (:func:`column_label`), so every figure names a quantity the same
way.

:data:`METRIC_UNITS` and :data:`ROBOT_METRIC_UNITS` are the core's metric tables' units
(rust/core/engine/metrics.rs, which docs/metrics.md is checked against).
"""

from __future__ import annotations

import re

from .. import _lfsmc

#: The core's schema by dotted key (type, unit, rule of every scenario key).
_SCHEMA: dict[str, _lfsmc._SchemaKey] = {k["key"]: k for k in _lfsmc.SCHEMA}

#: The unit of every run metric, from the core's metric table (docs/metrics.md): "-" for a
#: dimensionless number, "count" for a number of samples, "bool" for a yes/no (drawn as a rate).
METRIC_UNITS: dict[str, str] = dict(_lfsmc.METRIC_UNITS)

#: A robot's own metrics (columns ``NAME.ROBOT``) whose names the run's metrics do not have.
ROBOT_METRIC_UNITS: dict[str, str] = {k: u for k, u in _lfsmc.ROBOT_METRIC_UNITS if k not in METRIC_UNITS}

#: The start's relative state, a column of every sweep table (docs/studies.md).
_START_UNITS: dict[str, str] = {"d0": "m", "alpha0": "rad"}

_COLUMN = re.compile(r"(?P<key>[^\[\]]+)(?:\[(?P<index>[0-9]+)\])?")


def _schema_unit(column: str) -> str | None:
    """The unit of a scenario key (``follower.lambda[0]``; a robot's ``robots.NAME.KEY`` and
    ``disturbance.NAME.KEY`` have the follower's) from the core's schema: "-" for a
    dimensionless number, None for a choice, a flag or a key it does not have."""
    m = _COLUMN.fullmatch(column)
    if m is None:
        return None
    parts = m["key"].split(".")
    if len(parts) == 3 and parts[0] == "robots":
        parts = ["follower", parts[2]]
    elif len(parts) == 3 and parts[0] == "disturbance" and parts[1] not in ("leader", "follower"):
        parts = ["disturbance", "follower", parts[2]]
    entry = _SCHEMA.get(".".join(parts))
    if entry is None or entry["kind"] not in ("float", "int", "vector"):
        return None
    units = [u.strip() for u in entry["unit"].split(",")] if entry["unit"] else ["-"]
    if len(units) == 1:
        return units[0]
    index = m["index"]
    return units[int(index)] if index is not None and int(index) < len(units) else None


def unit_of(column: str) -> str | None:
    """The unit of a metric or a sweep table's column (``rms_e_d.f1``, a robot's metric, has
    its metric's; a swept scenario key its schema's), or None where it has none (a choice,
    a flag, an unknown column).

    Parameters
    ----------
    column : str
        A metric's name (docs/metrics.md), a robot's metric ``METRIC.ROBOT``, ``d0``,
        ``alpha0``, or a swept scenario key (``follower.lambda[0]``).

    Returns
    -------
    str or None
        The unit (``"m"``, ``"rad/s"``), ``"-"`` for a dimensionless number, ``"count"`` for
        a number of samples, ``"bool"`` for a yes/no; None where it has none.
    """
    metric = column.split(".", 1)[0]  # METRIC.ROBOT
    for table in (METRIC_UNITS, ROBOT_METRIC_UNITS):
        if metric in table:
            return table[metric]
    return _START_UNITS.get(column) or _schema_unit(column)


def column_label(column: str, prefix: str = "") -> str:
    """An axis label: ``prefix`` + the column, with its unit in brackets (``[samples]`` for
    a count, ``[-]`` for a dimensionless number; nothing for a bool, a choice or an unknown
    column).

    Parameters
    ----------
    column : str
        The column or metric (as :func:`unit_of` takes it).
    prefix : str
        Text put before the column's name (``"median "``).

    Returns
    -------
    str
        The label, ``"rms_e_d [m]"``.
    """
    unit = unit_of(column)
    shown = {"count": "samples", "bool": None}.get(unit, unit) if unit else None
    return f"{prefix}{column} [{shown}]" if shown else f"{prefix}{column}"
