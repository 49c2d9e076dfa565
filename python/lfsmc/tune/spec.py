"""Tuning files: parsing and validation into a :class:`TuneSpec` (the format:
``docs/comparison.md``). The training set is a sweep file's ``[sweep]``, ``[grid]`` and
``[random]``, read by :class:`~lfsmc.sweep.spec.SweepSpec` itself; this module reads what
tuning adds: the keys to tune with their bounds (:class:`Gain`), the cost (:class:`Cost`)
and the budget."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ScenarioError
from ..scenario import Scenario
from ..simulate import METRIC_NAMES
from ..sweep.spec import MAX_RUNS, SweepSpec, TomlFile, _resolve, check_count, check_keys, check_number, show

#: Most runs of one generation (population x training runs): one engine call holds them
#: all, about 250 bytes a run of inputs and metrics.
MAX_GENERATION_RUNS = 4_000_000

#: The sections a sweep file has: the training set.
SWEEP_SECTIONS = ("sweep", "grid", "random")

#: The keys of the budget, in ``[tune]`` and ``[compare]``.
BUDGET_KEYS = ("seed", "generations", "population", "sigma", "heldout_seed", "heldout_samples")
_COST_KEYS = ("weights", "worst", "not_converged", "collision", "failed")
_GAIN_KEYS = ("bounds", "start")


# ------------------------------------------------------------------------------ gains


@dataclass(frozen=True)
class Gain:
    """One tuned number: a dotted key of one real component, searched in log space.

    ``low`` and ``high`` bound the value (0 < low < high); ``start`` is where the search
    begins (the base scenario's value unless the file gives one), low <= start <= high.
    """

    key: str
    low: float
    high: float
    start: float

    def to_unit(self, value: float) -> float:
        """The value's position in [0, 1] on the log scale between the bounds.

        Parameters
        ----------
        value : float
            A value of the key (> 0), in its unit.

        Returns
        -------
        float
            (log value - log low) / (log high - log low): 0 at ``low``, 1 at ``high`` (outside
            [0, 1] for a value outside the bounds).
        """
        return (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))


def parse_gains(base: Scenario, table: Any, where: str) -> tuple[Gain, ...]:
    """The keys to tune from ``{ "KEY" = { bounds = [low, high], start = x }, ... }``;
    ``where`` names the table in messages. Each key must be one real number of the scenario,
    and both bounds and the start must be valid values of it on ``base``.

    Parameters
    ----------
    base : Scenario
        The training set's base scenario (the start's default, the bounds' check).
    table : mapping
        The gains' table as the file has it.
    where : str
        The table's name in messages (``"tune.gains"``).

    Returns
    -------
    tuple of Gain
        One per key, in the table's order, the keys canonical (``follower.lambda[0]``).

    Raises
    ------
    ScenarioError
        An empty table, a key the scenario does not have, a whole vector, a key that holds
        no real number, bounds that are not 0 < low < high or not valid values of the key, a
        start outside the bounds, or a key named twice.
    """
    if not isinstance(table, Mapping) or not table:
        raise ScenarioError(f"{where}: must be a non-empty table of keys to tune (got {show(table)})")
    gains = []
    for key, entry in table.items():
        name = f"{where}: {show(key)}"
        columns = _resolve(base, key, where)
        if len(columns) > 1:
            raise ScenarioError(f"{name}: is a vector: tune each component, [0], [1], ...")
        ((column, kind),) = columns
        if kind != "float":
            holds = {"int": "an integer", "bool": "a boolean", "str": "a string"}[kind]
            raise ScenarioError(f"{name}: must name a real number of the scenario (it holds {holds})")
        gains.append(_parse_gain(base, column, entry, name))
    keys = [g.key for g in gains]
    for c in keys:
        if keys.count(c) > 1:
            raise ScenarioError(f"{where}: {show(c)}: named twice")
    return tuple(gains)


def _parse_gain(base: Scenario, key: str, entry: Any, name: str) -> Gain:
    if not isinstance(entry, Mapping):
        raise ScenarioError(
            f"{name}: must be {{ bounds = [low, high] }}, optionally with start = x (got {show(entry)})"
        )
    check_keys(name, entry, _GAIN_KEYS)
    bounds = entry.get("bounds")
    if not isinstance(bounds, (list, tuple)) or len(bounds) != 2:
        raise ScenarioError(f"{name}: bounds: must be a list [low, high] (got {show(bounds)})")
    low, high = (check_number(f"{name}: bounds", v) for v in bounds)
    if not 0 < low < high:
        raise ScenarioError(
            f"{name}: bounds = [low, high]: must have 0 < low < high (the search is on log values) "
            f"(got {show(list(bounds))})"
        )
    for v in (low, high):
        try:
            base.with_value(key, v)
        except ScenarioError as exc:
            raise ScenarioError(f"{name}: bounds: {exc}") from None
    given = "start" in entry
    start = check_number(f"{name}: start", entry["start"]) if given else float(base.get(key))
    if not low <= start <= high:
        origin = "" if given else " (the base scenario's value; give start = x)"
        raise ScenarioError(f"{name}: start = {start!r}{origin}: must lie within bounds {show([low, high])}")
    return Gain(key, low, high, start)


#: The gains each controller family uses (docs/comparison.md, "The controllers"); a scenario
#: accepts the others' keys, unused, so that one sweep can grid over ``controller``.
CONTROLLER_GAINS: dict[str, tuple[str, ...]] = {
    "paper": ("beta", "lambda", "m"),
    "super-twisting": ("k1", "k2"),
    "first-order-smc": ("k", "k_sw", "boundary_layer"),
    "proportional": ("k",),
}
_GAIN_NAMES = frozenset(name for names in CONTROLLER_GAINS.values() for name in names)


def _controllers_using(scenario: Scenario, key: str) -> list[tuple[str, str]]:
    """(the controller key, its value) of every robot whose gain ``key`` is: the pair's robot
    of ``leader.``/``follower.``, in a formation the root or every follower that does not
    set the gain itself, or the robot of ``robots.NAME.``."""
    section, _, rest = key.partition(".")
    name = rest.split("[", 1)[0]
    if section == "robots":
        robot, _, name = rest.partition(".")
        name = name.split("[", 1)[0]
        return [(f"robots.{robot}.controller", scenario.get(f"robots.{robot}.controller"))]
    if not scenario.robots:
        return [(f"{section}.controller", scenario.get(f"{section}.controller"))]
    reached = [r for r in scenario.robots if r.root == (section == "leader") and r.param(name) is None]
    return [(f"robots.{r.name}.controller", scenario.get(f"robots.{r.name}.controller")) for r in reached]


def check_gains_used(training: SweepSpec, gains: tuple[Gain, ...], where: str) -> None:
    """Refuses a tuned controller gain that no run of the training set uses (a ``k1`` under
    ``controller = "paper"``): its candidates would all cost the same, and the search would
    stop at the start, tuning nothing. Every base of the training set counts (a grid over
    ``follower.controller`` makes several).

    Parameters
    ----------
    training : SweepSpec
        The training set.
    gains : tuple of Gain
        The tuned keys.
    where : str
        The gains' table in messages.

    Raises
    ------
    ScenarioError
        A controller gain (of :data:`CONTROLLER_GAINS`) that no robot it reaches uses: their
        controllers are of another family, or every robot of a formation it reaches sets the
        gain itself.
    """
    bases = [training.group_base(g) for g in range(training.n_groups)]
    for gain in gains:
        name = gain.key.split("[", 1)[0].rsplit(".", 1)[-1]
        if name not in _GAIN_NAMES or gain.key.split(".", 1)[0] not in ("leader", "follower", "robots"):
            continue
        found = [pair for base in bases for pair in _controllers_using(base, gain.key)]
        if any(name in CONTROLLER_GAINS[controller] for _, controller in found):
            continue
        if not found:
            raise ScenarioError(f"{where}: {show(gain.key)}: not used: every robot it reaches sets {name} itself")
        keys = sorted({k for k, _ in found})
        controllers = sorted({c for _, c in found})
        who = keys[0] if len(keys) == 1 else "every robot's controller it reaches"
        own = "; ".join(f"{c}'s gains: {', '.join(CONTROLLER_GAINS[c])}" for c in controllers)
        users = " and ".join(f"{c}'s" for c, names in CONTROLLER_GAINS.items() if name in names)
        raise ScenarioError(
            f"{where}: {show(gain.key)}: {who} = {' or '.join(show(c) for c in controllers)} does not use {name} "
            f"({own}; {name} is {users})"
        )


# ------------------------------------------------------------------------------- cost


@dataclass(frozen=True)
class Cost:
    """The cost of a set of gains on a set of runs.

    A run's cost is sum_m weights[m] * metric_m, plus ``not_converged`` if it is not
    converged and ``collision`` if two robots came closer than ``2 robot.body_radius`` (the
    ``collision`` metric), at most
    ``failed``; a run that did not complete (diverged, coincident, invalid) or whose
    weighted metrics are not finite costs ``failed``. The cost of the gains is the mean over the runs plus
    ``worst`` times the largest run's cost.
    """

    weights: tuple[tuple[str, float], ...]
    worst: float = 0.0
    not_converged: float = 1.0
    collision: float = 1.0
    failed: float = 10.0

    @classmethod
    def parse(cls, table: Any) -> Cost:
        """From the ``[cost]`` table: ``weights = { METRIC = w, ... }`` and the penalties.

        Parameters
        ----------
        table : mapping
            The ``[cost]`` table: ``weights`` (required), ``worst``, ``not_converged``,
            ``collision``, ``failed`` (each >= 0, defaults as the class's).

        Returns
        -------
        Cost

        Raises
        ------
        ScenarioError
            Not a table, an unknown key or metric, a weight or penalty that is not a finite
            number >= 0, or no weight > 0.
        """
        if not isinstance(table, Mapping):
            raise ScenarioError(f"cost: must be a table (got {show(table)})")
        check_keys("cost", table, _COST_KEYS)
        weights = table.get("weights")
        if not isinstance(weights, Mapping) or not weights:
            raise ScenarioError(f"cost.weights: must be a table {{ METRIC = weight, ... }} (got {show(weights)})")
        parsed = []
        for metric, w in weights.items():
            if metric not in METRIC_NAMES:
                raise ScenarioError(f"cost.weights: unknown metric {show(metric)} (the metrics of docs/metrics.md)")
            parsed.append((metric, _non_negative(f"cost.weights.{metric}", w)))
        if not any(w > 0 for _, w in parsed):
            raise ScenarioError("cost.weights: at least one weight must be > 0")
        penalties = {k: _non_negative(f"cost.{k}", table[k]) for k in _COST_KEYS[1:] if k in table}
        return cls(tuple(parsed), **penalties)

    @property
    def metrics(self) -> tuple[str, ...]:
        """The metrics with a weight > 0."""
        return tuple(m for m, w in self.weights if w > 0)

    @property
    def needs_spectrum(self) -> bool:
        """Whether a weighted metric is a spectral share (``[metrics] spectrum`` must be on)."""
        return any(m.startswith("chatter_hf_") for m in self.metrics)

    def to_dict(self) -> dict[str, Any]:
        """The cost as the ``[cost]`` table it parses from (every penalty given).

        Returns
        -------
        dict
            ``weights`` (metric to weight), ``worst``, ``not_converged``, ``collision``,
            ``failed``.
        """
        return {
            "weights": dict(self.weights),
            "worst": self.worst,
            "not_converged": self.not_converged,
            "collision": self.collision,
            "failed": self.failed,
        }


def _non_negative(where: str, value: Any) -> float:
    v = check_number(where, value)
    if v < 0:
        raise ScenarioError(f"{where}: must be >= 0 (got {v!r})")
    return v


# ------------------------------------------------------------------------------ budget


@dataclass(frozen=True)
class Budget:
    """The search's budget and randomness: ``generations`` x ``population`` candidates,
    the CMA-ES seed, the first step ``sigma`` (a fraction of each key's log range), and the
    held-out set (the training set's sweep with ``heldout_seed`` and ``heldout_samples``)."""

    seed: int
    generations: int
    population: int
    sigma: float
    heldout_seed: int
    heldout_samples: int | None

    @classmethod
    def parse(cls, table: Mapping[str, Any], where: str, training: SweepSpec) -> Budget:
        """From the budget's keys of ``[tune]`` (or ``[compare]``, named by ``where``): every
        key but ``generations`` and ``population`` has a default.

        Parameters
        ----------
        table : mapping
            The budget's keys (:data:`BUDGET_KEYS`).
        where : str
            The section in messages (``"tune"``, ``"compare"``).
        training : SweepSpec
            The training set (the held-out seed's default ``sweep.seed + 1``, the run counts).

        Returns
        -------
        Budget

        Raises
        ------
        ScenarioError
            A missing ``generations`` or ``population``, a value out of its range (seed an
            integer >= 0, generations >= 1, population >= 2, 0 < sigma <= 1), a held-out seed
            equal to ``sweep.seed``, ``heldout_samples`` without [random], or a budget over
            :data:`MAX_GENERATION_RUNS` runs a generation (or a held-out set over half that),
            or over ``MAX_RUNS`` in all.
        """
        for k in ("generations", "population"):
            if k not in table:
                raise ScenarioError(f"{where}.{k}: required (the budget is generations x population candidates)")
        seed = check_count(f"{where}.seed", table.get("seed", 0), 0, 2**64 - 1)
        generations = check_count(f"{where}.generations", table["generations"], 1)
        population = check_count(f"{where}.population", table["population"], 2)
        sigma = check_number(f"{where}.sigma", table.get("sigma", 0.25))
        if not 0 < sigma <= 1:
            raise ScenarioError(
                f"{where}.sigma: must be > 0 and <= 1 (a fraction of each key's log range) (got {sigma!r})"
            )
        heldout_seed = check_count(f"{where}.heldout_seed", table.get("heldout_seed", training.seed + 1), 0, 2**64 - 1)
        if heldout_seed == training.seed:
            raise ScenarioError(
                f"{where}.heldout_seed: must differ from sweep.seed ({training.seed}): "
                "the held-out runs would be the training runs"
            )
        samples = table.get("heldout_samples")
        if samples is not None:
            samples = check_count(f"{where}.heldout_samples", samples, 1)
            if not training.random:
                raise ScenarioError(f"{where}.heldout_samples: the training set has no [random] draws to sample")
        runs = population * training.n_runs
        if runs > MAX_GENERATION_RUNS:
            raise ScenarioError(
                f"{where}: {population} candidates x {training.n_runs} training runs = {runs} runs a "
                f"generation, more than {MAX_GENERATION_RUNS} (one engine call holds them)"
            )
        total = generations * runs
        if total > MAX_RUNS:
            raise ScenarioError(
                f"{where}: {generations} generations x {runs} runs = {total} runs, more than "
                f"{MAX_RUNS} (a sweep's bound: the budget must end); lower generations or population"
            )
        budget = cls(seed, generations, population, sigma, heldout_seed, samples)
        held = budget.heldout_runs(training)
        if 2 * held > MAX_GENERATION_RUNS:  # the start and the tuned values, one engine call
            raise ScenarioError(
                f"{where}.heldout_samples: a held-out set of {held} runs, more than {MAX_GENERATION_RUNS // 2} (two "
                f"candidates on it are one engine call of at most {MAX_GENERATION_RUNS} runs, held in memory)"
            )
        return budget

    # heldout_runs is the size of heldout's set computed without building it, and each
    # documents its one argument (numpydoc): the blocks repeat by design
    def heldout_runs(self, training: SweepSpec) -> int:
        """The runs of the held-out set (computed without building it).

        Parameters
        ----------
        training : SweepSpec
            The training set.

        Returns
        -------
        int
            Grid points x samples (``heldout_samples``, else the training set's) x repeats.
        """
        samples = self.heldout_samples or training.samples
        return training.n_points * samples * training.repeats

    def heldout(self, training: SweepSpec) -> SweepSpec:
        """The held-out set: the training set's sweep drawn with another seed.

        Parameters
        ----------
        training : SweepSpec
            The training set.

        Returns
        -------
        SweepSpec
            ``training`` with seed ``heldout_seed`` and, where given, ``heldout_samples``
            draws.
        """
        samples = self.heldout_samples or training.samples
        return dataclasses.replace(training, seed=self.heldout_seed, samples=samples)


# -------------------------------------------------------------------------------- spec


def split_sections(table: Any, own: tuple[str, ...], kind: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """The training set's sweep sections and the file's own sections; any other section is
    refused.

    Parameters
    ----------
    table : mapping
        The whole file.
    own : tuple of str
        The file's own sections (``("tune", "cost")``).
    kind : str
        The kind of file in the message (``"tune"``, ``"compare"``).

    Returns
    -------
    sweep : dict
        ``[sweep]``, ``[grid]``, ``[random]`` where present.
    own : dict
        The file's own sections where present.

    Raises
    ------
    ScenarioError
        Not a table, or an unknown section.
    """
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{kind} file: must be a table (got {show(table)})")
    allowed = SWEEP_SECTIONS + own
    for name in table:
        if name not in allowed:
            names = ", ".join(f"[{s}]" for s in allowed)
            raise ScenarioError(f"unknown section {show(name)} (a {kind} file has {names})")
    sweep = {k: v for k, v in table.items() if k in SWEEP_SECTIONS}
    return sweep, {k: v for k, v in table.items() if k in own}


def check_not_swept(training: SweepSpec, keys: list[str], where: str) -> None:
    """Keys set elsewhere must not be swept by the training set too (the run's value would
    silently win over theirs).

    Parameters
    ----------
    training : SweepSpec
        The training set.
    keys : list of str
        The canonical keys set elsewhere (the tuned gains, a row's values).
    where : str
        Their table in messages.

    Raises
    ------
    ScenarioError
        A key is one of the training set's swept columns.
    """
    swept = set(training.columns)
    for key in keys:
        if key in swept:
            raise ScenarioError(f"{where}: {show(key)}: is swept by the training set too")


@dataclass(frozen=True, eq=False)
class TuneSpec(TomlFile):
    """A validated tuning file: the training set, the gains, the cost and the budget.

    Build with :func:`load_tune`, :meth:`from_toml`, :meth:`from_toml_string` or :meth:`from_dict`.
    """

    training: SweepSpec
    gains: tuple[Gain, ...]
    cost: Cost
    budget: Budget

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], *, base_dir: str | os.PathLike[str] = ".") -> TuneSpec:
        """From a dict shaped like the file.

        Parameters
        ----------
        table : mapping
            The file's sections: ``[sweep]``, ``[grid]``, ``[random]`` (the training set),
            ``[tune]`` (``gains`` and the budget) and ``[cost]``.
        base_dir : path
            The folder a relative ``sweep.base`` path is resolved against.

        Returns
        -------
        TuneSpec

        Raises
        ------
        ScenarioError
            One line naming the key that breaks a rule.
        """
        sweep, own = split_sections(table, ("tune", "cost"), "tune")
        training = SweepSpec.from_dict(sweep, base_dir=base_dir)
        head = own.get("tune", {})
        if not isinstance(head, Mapping):
            raise ScenarioError(f"tune: must be a table (got {show(head)})")
        check_keys("tune", head, ("gains",) + BUDGET_KEYS)
        if "gains" not in head:
            raise ScenarioError("tune.gains: required (the keys to tune, with their bounds)")
        gains = parse_gains(training.base, head["gains"], "tune.gains")
        check_not_swept(training, [g.key for g in gains], "tune.gains")
        if "cost" not in own:
            raise ScenarioError("cost: required (cost.weights names the metrics to minimise)")
        budget = Budget.parse({k: v for k, v in head.items() if k != "gains"}, "tune", training)
        cost = Cost.parse(own["cost"])
        check_gains_used(training, gains, "tune.gains")
        return cls(training, gains, cost, budget)

    @property
    def heldout(self) -> SweepSpec:
        """The held-out set (the training set's sweep with ``tune.heldout_seed``)."""
        return self.budget.heldout(self.training)


def load_tune(path: str | os.PathLike[str]) -> TuneSpec:
    """Reads and validates a tuning file (format: ``docs/comparison.md``).

    Parameters
    ----------
    path : path
        The tuning file (TOML); a relative ``sweep.base`` is relative to its folder.

    Returns
    -------
    TuneSpec

    Raises
    ------
    ScenarioError
        The file cannot be read, is not TOML, or breaks a rule (one line naming the key).
    """
    return TuneSpec.from_toml(path)
