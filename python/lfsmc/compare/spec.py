"""Comparison files: parsing and validation into a :class:`CompareSpec` (the format:
``docs/comparison.md``).

A comparison file is a tuning file for several controllers at once: the training set is a
sweep file's ``[sweep]``/``[grid]``/``[random]``; ``[compare]`` holds the budget every
controller gets; ``[cost]`` is a tuning file's; ``[controllers.NAME]`` sets each
controller's scenario values (``"follower.controller" = ...``) and the gains it tunes
(``tune``, like ``[tune.gains]``) or is given; ``[conditions.NAME]`` sets the values every
held-out run of a condition gets.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ScenarioError
from ..scenario import Scenario
from ..simulate import METRIC_NAMES
from ..sweep.spec import MAX_RUNS, SweepSpec, TomlFile, _resolve, check_keys, show
from ..tune.spec import (
    BUDGET_KEYS,
    Budget,
    Cost,
    Gain,
    TuneSpec,
    check_gains_used,
    check_not_swept,
    parse_gains,
    split_sections,
)

#: The row that is always there: the paper's law with the paper's gains.
PAPER_ROW = "paper-gains"

#: What the paper's row sets on the base: its controller, law and gains, no feed-forward.
PAPER_VALUES: tuple[tuple[str, Any], ...] = (
    ("follower.controller", "paper"),
    ("follower.law", "paper"),
    ("follower.feedforward", False),
    ("follower.beta", Scenario.paper().follower.beta),
    ("follower.lambda", Scenario.paper().follower.lambda_),
    ("follower.m", Scenario.paper().follower.m),
)

_COMPARE_KEYS = BUDGET_KEYS + ("error", "chattering")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


# Row.apply and Condition.apply are one call of with_values each, documented apart (the API
# reference shows each class on its own): the repetition is their docstrings'
@dataclass(frozen=True)
class Row:
    """One controller of the comparison: scenario ``values`` set on the base (keys as
    written, values in normal form) and the ``gains`` tuned (none: evaluated as given)."""

    name: str
    values: tuple[tuple[str, Any], ...]
    gains: tuple[Gain, ...]

    def apply(self, base: Scenario) -> Scenario:
        """``base`` with the controller's values set, in order (:func:`with_values`).

        Parameters
        ----------
        base : Scenario
            The scenario to set them on.

        Returns
        -------
        Scenario
        """
        return with_values(base, self.values)


@dataclass(frozen=True)
class Condition:
    """One condition of the held-out evaluation: scenario ``values`` set on every run."""

    name: str
    values: tuple[tuple[str, Any], ...]

    def apply(self, base: Scenario) -> Scenario:
        """``base`` with the condition's values set, in order (:func:`with_values`).

        Parameters
        ----------
        base : Scenario
            The scenario to set them on.

        Returns
        -------
        Scenario
        """
        return with_values(base, self.values)


def with_values(base: Scenario, values: tuple[tuple[str, Any], ...]) -> Scenario:
    """``base`` with each (dotted key, value) set, in order.

    Parameters
    ----------
    base : Scenario
        The scenario.
    values : tuple of (str, object)
        (dotted key, value) pairs (:meth:`Scenario.with_value`).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        A key the scenario does not have, or a value that breaks a rule.
    """
    for key, value in values:
        base = base.with_value(key, value)
    return base


def _parse_values(base: Scenario, table: Mapping[str, Any], where: str) -> tuple[tuple[str, Any], ...]:
    """Scenario values of a row or condition, each checked on ``base`` (in normal form)."""
    out = []
    for key, value in table.items():
        if isinstance(value, Mapping):  # TOML splits an unquoted [conditions.a.b] at the dot
            raise ScenarioError(
                f"{where}: {show(key)}: is a table, not a value (quote a name that holds a dot: "
                f'[{where.split(".")[0]}."NAME.WITH.DOT"])'
            )
        _resolve(base, key, where)
        try:
            out.append((key, base.with_value(key, value).get(key)))
        except ScenarioError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
    return tuple(out)


def _columns(base: Scenario, keys: list[str], where: str) -> set[str]:
    """The scenario columns (components) that keys set."""
    return {c for k in keys for c, _ in _resolve(base, k, where)}


def _parse_table(section: Any, where: str, what: str) -> dict[str, Mapping[str, Any]]:
    """``[controllers]`` or ``[conditions]``: named tables, names plain words."""
    if not isinstance(section, Mapping):
        raise ScenarioError(f"{where}: must be a table of named tables [{where}.NAME] (got {show(section)})")
    for name, entry in section.items():
        if not _NAME.fullmatch(name):
            raise ScenarioError(
                f"{where}.{name}: a name of letters, digits and - _ . + (for file names) (got {show(name)})"
            )
        if not isinstance(entry, Mapping):
            raise ScenarioError(f"{where}.{name}: must be a table of {what} (got {show(entry)})")
    return dict(section)


def _parse_row(base: Scenario, training: SweepSpec, name: str, entry: Mapping[str, Any]) -> Row:
    where = f"controllers.{name}"
    if name == PAPER_ROW:
        raise ScenarioError(
            f"{where}: the name of the row that is always there (the paper's law and gains); pick another"
        )
    values = _parse_values(base, {k: v for k, v in entry.items() if k != "tune"}, where)
    row_base = with_values(base, values)
    gains = parse_gains(row_base, entry["tune"], f"{where}.tune") if "tune" in entry else ()
    return _checked(base, training, Row(name, values, gains))


def _checked(base: Scenario, training: SweepSpec, row: Row) -> Row:
    """A row whose keys the training set does not sweep, and whose tuned keys it does not
    also give values."""
    where = f"controllers.{row.name}"
    given = _columns(base, [k for k, _ in row.values], where)
    check_not_swept(training, sorted(given), where)
    check_not_swept(training, [g.key for g in row.gains], f"{where}.tune")
    check_gains_used(dataclasses.replace(training, base=row.apply(base)), row.gains, f"{where}.tune")
    for g in row.gains:
        if g.key in given:
            raise ScenarioError(f"{where}.tune: {show(g.key)}: is given a value in {where} too")
    return row


@dataclass(frozen=True, eq=False)
class CompareSpec(TomlFile):
    """A validated comparison file. Build with :func:`load_compare`, :meth:`from_toml`,
    :meth:`from_toml_string` or :meth:`from_dict`.

    Attributes
    ----------
    training : SweepSpec
        The training set (every controller is tuned on it).
    rows : tuple of Row
        The controllers, the paper's law with the paper's gains (:data:`PAPER_ROW`) first.
    conditions : tuple of Condition
    cost : Cost
    budget : Budget
        The tuning budget of every tuned controller, and the held-out set's seed and draws.
    error, chattering : str
        The metrics on the figures' axes (default ``rms_e_d``, ``chatter_tv_follower``).
    """

    training: SweepSpec
    rows: tuple[Row, ...]
    conditions: tuple[Condition, ...]
    cost: Cost
    budget: Budget
    error: str
    chattering: str

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], *, base_dir: str | os.PathLike[str] = ".") -> CompareSpec:
        """From a dict shaped like the file.

        Parameters
        ----------
        table : mapping
            The file's sections: ``[sweep]``, ``[grid]``, ``[random]`` (the training set),
            ``[compare]`` (the budget, ``error``, ``chattering``), ``[cost]``,
            ``[controllers.NAME]`` and ``[conditions.NAME]``.
        base_dir : path
            The folder a relative ``sweep.base`` path is resolved against.

        Returns
        -------
        CompareSpec

        Raises
        ------
        ScenarioError
            One line naming the key that breaks a rule (:meth:`check_conditions` and
            :meth:`check_budget` included).
        """
        sweep, own = split_sections(table, ("compare", "cost", "controllers", "conditions"), "compare")
        training = SweepSpec.from_dict(sweep, base_dir=base_dir)
        for section in ("compare", "cost", "conditions"):
            if section not in own:
                raise ScenarioError(f"{section}: required (docs/comparison.md)")
        head = own["compare"]
        if not isinstance(head, Mapping):
            raise ScenarioError(f"compare: must be a table (got {show(head)})")
        check_keys("compare", head, _COMPARE_KEYS)
        metrics = {k: head.get(k, d) for k, d in (("error", "rms_e_d"), ("chattering", "chatter_tv_follower"))}
        for k, m in metrics.items():
            if m not in METRIC_NAMES:
                raise ScenarioError(f"compare.{k}: unknown metric {show(m)} (the metrics of docs/metrics.md)")
        budget = Budget.parse({k: v for k, v in head.items() if k in BUDGET_KEYS}, "compare", training)
        base = training.base
        paper = _checked(base, training, Row(PAPER_ROW, PAPER_VALUES, ()))
        rows = (paper,) + tuple(
            _parse_row(base, training, name, entry)
            for name, entry in _parse_table(own.get("controllers", {}), "controllers", "scenario values").items()
        )
        conditions = tuple(
            Condition(name, _parse_values(base, entry, f"conditions.{name}"))
            for name, entry in _parse_table(own["conditions"], "conditions", "scenario values").items()
        )
        if not conditions:
            raise ScenarioError("conditions: at least one condition (an empty [conditions.nominal] is one)")
        spec = cls(training, rows, conditions, Cost.parse(own["cost"]), budget, metrics["error"], metrics["chattering"])
        spec.check_conditions()
        spec.check_budget()
        return spec

    def check_budget(self) -> None:
        """Every run of the comparison, the tunings' and the held-out evaluations', within a
        sweep's bound (each tuning's generations and held-out set are bounded by
        :meth:`Budget.parse`).

        Raises
        ------
        ScenarioError
            The tuning and held-out runs together exceed ``MAX_RUNS``.
        """
        b = self.budget
        tuning = sum(1 for r in self.rows if r.gains) * b.generations * b.population * self.training.n_runs
        held = len(self.rows) * len(self.conditions) * b.heldout_runs(self.training)
        if tuning + held > MAX_RUNS:
            raise ScenarioError(
                f"compare: {tuning} tuning runs + {held} held-out runs ({len(self.rows)} controllers x "
                f"{len(self.conditions)} conditions) = {tuning + held} runs, more than {MAX_RUNS} (a sweep's bound: "
                "the budget must end); lower the budget, the held-out samples or the conditions"
            )

    def check_conditions(self) -> None:
        """A condition's keys are neither swept by the training set nor set by a controller
        (one would silently override the other), and every controller's scenario under
        every condition is valid.

        Raises
        ------
        ScenarioError
            A condition's key that the training set sweeps or a controller sets, or a
            controller's scenario under a condition that breaks a rule.
        """
        base = self.training.base
        row_columns = {
            r.name: _columns(base, [k for k, _ in r.values], "") | {g.key for g in r.gains} for r in self.rows
        }
        for c in self.conditions:
            where = f"conditions.{c.name}"
            columns = _columns(base, [k for k, _ in c.values], where)
            check_not_swept(self.training, sorted(columns), where)
            for row in self.rows:
                both = sorted(columns & row_columns[row.name])
                if both:
                    raise ScenarioError(f"{where}: {show(both[0])}: is set by controllers.{row.name} too")
                try:
                    c.apply(row.apply(base))
                except ScenarioError as exc:
                    raise ScenarioError(f"{where} with controllers.{row.name}: {exc}") from None

    # ------------------------------------------------------------------- derived sets

    def tune_spec(self, row: Row) -> TuneSpec:
        """A controller's tuning: the training set on its base, the shared cost and budget.

        Parameters
        ----------
        row : Row
            The controller (its ``gains`` the tuned keys).

        Returns
        -------
        TuneSpec
        """
        training = dataclasses.replace(self.training, base=row.apply(self.training.base))
        return TuneSpec(training, row.gains, self.cost, self.budget)

    def heldout(self, row: Row, condition: Condition) -> SweepSpec:
        """The held-out runs of a controller under a condition: the training sweep with the
        held-out seed and draws, on the base with the row's and the condition's values and
        the spectrum on (for ``chatter_hf_*``).

        Parameters
        ----------
        row : Row
            The controller.
        condition : Condition
            The condition.

        Returns
        -------
        SweepSpec
        """
        base = condition.apply(row.apply(self.training.base)).with_value("metrics.spectrum", True)
        return dataclasses.replace(self.budget.heldout(self.training), base=base)


# as load_sweep and load_tune: one call of from_toml with its own numpydoc (by design)
def load_compare(path: str | os.PathLike[str]) -> CompareSpec:
    """Reads and validates a comparison file (format: ``docs/comparison.md``).

    Parameters
    ----------
    path : path
        The comparison file (TOML); a relative ``sweep.base`` is relative to its folder.

    Returns
    -------
    CompareSpec

    Raises
    ------
    ScenarioError
        The file cannot be read, is not TOML, or breaks a rule (one line naming the key).
    """
    return CompareSpec.from_toml(path)
