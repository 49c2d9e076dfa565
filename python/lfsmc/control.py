"""The controllers outside lfsmc's own loop: a scenario's laws as objects that take a
measurement and return a command, stepped at the robot's rate by whoever runs the loop (a
real robot, another simulator, a python-control model).

Typical use::

    from lfsmc.control import Leader, Follower, Formation
    lead = Leader.from_scenario(s)                  # the leader's law, gains, Ts, reference
    fol = Follower.from_scenario(s)
    u_l = lead.step(t, leader_pose)                 # numpy (v, omega); then z, nu advance by Ts
    u_f = fol.step(t, follower_pose, leader_pose, dt=0.0051)   # a measured period
    fol.wheel_speeds(u_f)                           # (right, left) [rad/s]
    st = fol.state; fol.reset(); fol.state = st     # the integrators, for a warm start
    fol.last.sigma, fol.last.det_b, fol.last.singular

A formation of ``[[robots]]`` names its robots: ``Follower.from_scenario(s, "f1")`` is robot
f1's controller (its ``leader`` the name of the robot it follows), ``Leader.from_scenario(s)``
the root's, and ``Formation.from_scenario(s).step(t, poses)`` maps the (R, 3) measured poses
of every robot (the scenario's order) to their (R, 2) commands.

The laws are the Rust core's, built by the same functions as the simulator's (the binding
only converts and validates), so stepping them with the poses a simulated run's controllers
saw (its ``measured_leader``, ``measured_follower``) returns that run's inputs bit for bit.
The contract of ``step`` (what ``dt`` does, late and skipped samples, reset) is
docs/integration.md.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from . import _lfsmc
from ._signals import held
from .errors import CoincidentFrontPointsError, LfsmcError, ScenarioError
from .scenario import MAX_HEADING, Scenario

__all__ = ["Follower", "Formation", "Leader", "SafetyFilter", "StepInfo"]

_Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class StepInfo:
    """What a controller's last ``step`` computed (arrays are (2,)).

    ``t`` [s] and ``dt`` [s] as given; ``e`` the error the law worked on (the leader: chi_L -
    chi* [m]; a follower: (d - d_target, wrap(alpha - alpha_target)) [m, rad] against the
    law's target, the governed one under a governor); ``sigma`` the sliding variable; ``nu``
    nu_k, the value used at this step; ``u`` the command (v [m/s], omega [rad/s]). The
    leader also has ``reference`` (chi*(t)) and ``front`` (chi_L); a follower ``d`` [m],
    ``alpha`` [rad] (measured), ``det_b``, ``singular`` (the singularity policy acted), and,
    when stepped from poses, ``front`` and ``leader_front``. Both have ``safety_active`` and
    ``safety_infeasible``: whether the robot's safety filter (docs/safety.md) changed the
    law's command at this step, and whether it found none safe and braked.
    """

    t: float
    dt: float
    e: _Array
    sigma: _Array
    nu: _Array
    u: _Array
    reference: _Array | None = None
    front: _Array | None = None
    d: float | None = None
    alpha: float | None = None
    det_b: float | None = None
    singular: bool | None = None
    leader_front: _Array | None = None
    safety_active: bool | None = None
    safety_infeasible: bool | None = None


def _scenario(scenario: Scenario | str | os.PathLike[str] | None) -> Scenario:
    if scenario is None:
        return Scenario.paper()
    if isinstance(scenario, Scenario):
        return scenario
    return Scenario.from_toml(scenario)


def _tree(s: Scenario) -> tuple[tuple[str, ...], tuple[int | None, ...]]:
    """The robots' names and the index of each one's leader (None for the root), in the
    scenario's order (the pair: ``("leader", "follower")``, ``(None, 0)``)."""
    if not s.robots:
        return ("leader", "follower"), (None, 0)
    names = tuple(r.name for r in s.robots)
    return names, tuple(None if r.root else names.index(r.leader) for r in s.robots)


class _Stepped:
    """What Leader and Follower add alike to their core controller: the integrators as a
    property, and the last step as a :class:`StepInfo`."""

    get_state: Any
    set_state: Any
    last_step: Any

    @property
    def state(self) -> dict[str, Any]:
        """The integrators ``{"z": (2,), "nu": (2,)}`` (copies), with ``"mode"`` (the
        governor's: 0 direct, 1 long, 2 under) under a follower's governed law; assign such
        a dict to set them (a warm start)."""
        return cast(dict[str, Any], self.get_state())

    @state.setter
    def state(self, value: dict[str, Any]) -> None:
        self.set_state(value)

    @property
    def last(self) -> StepInfo | None:
        """What the last step computed (None before the first step and after reset)."""
        info = self.last_step()
        return None if info is None else StepInfo(**info)


class Leader(_Stepped, _lfsmc.LeaderController):
    """The leader's controller of a scenario (its controller family, law, gains, Ts and
    reference chi*(t)).

    ``step(t, pose, dt=None)`` -> numpy (v [m/s], omega [rad/s]): the command u_k from the
    measured pose (x [m], y [m], theta [rad]) at time t [s] (chi*(t) is the scenario's
    reference at t), computed from the integrators' values *before* the step; then the
    integrators advance by ``dt`` [s] (the scenario's Ts unless given; 0 computes without
    advancing). A malformed or non-finite argument raises :class:`~lfsmc.ScenarioError` and
    leaves the state untouched. Also ``reference(t)``, ``reset()``, ``wheel_speeds(u)``,
    ``ts``, ``feedforward``, :attr:`state`, :attr:`last`.
    """

    scenario: Scenario
    #: the robot's name: ``"leader"`` for the pair, the root's of ``[[robots]]``
    name: str

    # Leader, Follower, SafetyFilter and Formation are each built by a from_scenario of the same
    # scenario argument, each with its own numpydoc (the API reference shows them apart): the
    # blocks repeat by design
    @classmethod
    def from_scenario(cls, scenario: Scenario | str | os.PathLike[str] | None = None) -> Leader:
        """The leader's controller of ``scenario`` (a Scenario, a TOML path, or None for the
        paper's), at t = 0: for a formation of ``[[robots]]``, the root's (the robot without
        a leader, with its own keys over ``[leader]``).

        Parameters
        ----------
        scenario : Scenario, path or None
            The scenario, its TOML file, or None for the paper's (:meth:`Scenario.paper`).

        Returns
        -------
        Leader
            The controller, its integrators at 0, its :attr:`name` the root's.

        Raises
        ------
        ScenarioError
            A scenario file that cannot be read or breaks a rule.
        """
        s = _scenario(scenario)
        if s.robots:
            names, parents = _tree(s)
            root = parents.index(None)
            obj = cls(s._core, root)
            obj.scenario, obj.name = s, names[root]
        else:
            obj = cls(s._core)
            obj.scenario, obj.name = s, "leader"
        return obj


class Follower(_Stepped, _lfsmc.FollowerController):
    """A follower's formation controller of a scenario (family, law, gains, target
    (d*, alpha*), singularity threshold, Ts).

    ``step(t, follower_pose, leader_pose, dt=None, u_leader=None)`` -> numpy (v, omega): the
    command from the measured poses of the follower and its leader ((d, alpha) of their front
    points, as lfsmc's loop computes them), then the integrators advance by ``dt`` [s] (Ts
    unless given). ``u_leader``, the leader's command of the same sample, is required with
    ``follower.feedforward = true``. ``step_relative(t, d, alpha, dt=None, leader_term=None)``
    steps from a measured (d, alpha) directly. Where the front points coincide, step raises
    :class:`~lfsmc.CoincidentFrontPointsError`; a malformed argument
    :class:`~lfsmc.ScenarioError`; either way the state is untouched. Also
    ``formation_error(d, alpha)``, ``reset()``, ``wheel_speeds(u)``, :attr:`state`,
    :attr:`last`.
    """

    scenario: Scenario
    #: the robot's name (``"follower"`` for the pair)
    name: str
    #: the name of the robot it follows (``"leader"`` for the pair)
    leader: str

    @classmethod
    def from_scenario(
        cls, scenario: Scenario | str | os.PathLike[str] | None = None, name: str = "follower"
    ) -> Follower:
        """The controller of the follower ``name`` of ``scenario``, at t = 0.

        The pair has one follower, ``"follower"``; a formation of ``[[robots]]`` names its
        robots (``Follower.from_scenario(s, "f1")``: f1's own keys over ``[follower]``, its
        own (d*, alpha*)). Another name, or the root's (its controller is
        :meth:`Leader.from_scenario`), is refused with one line.

        Parameters
        ----------
        scenario : Scenario, path or None
            The scenario, its TOML file, or None for the paper's (:meth:`Scenario.paper`).
        name : str
            The follower's name: ``"follower"`` for the pair, a robot of ``[[robots]]`` that
            has a leader.

        Returns
        -------
        Follower
            The controller, its integrators at 0, its :attr:`leader` the name of the robot
            it follows.

        Raises
        ------
        ScenarioError
            ``name`` is no follower of the scenario (the root's, or no robot's); or a scenario
            file that cannot be read or breaks a rule.
        """
        s = _scenario(scenario)
        names, parents = _tree(s)
        followers = [n for n, p in zip(names, parents, strict=True) if p is not None]
        if name not in followers:
            if isinstance(name, str) and name in names:
                raise ScenarioError(
                    f"name: must name a follower of the scenario ({_lfsmc.show(name)} is the root: its "
                    "controller is Leader.from_scenario)"
                )
            listed = ", ".join(_lfsmc.show(n) for n in followers)
            raise ScenarioError(f"name: must name a follower of the scenario, {listed} (got {_lfsmc.show(name)})")
        i = names.index(name)
        obj = cls(s._core, i) if s.robots else cls(s._core)
        leader = parents[i]
        assert leader is not None
        obj.scenario, obj.name, obj.leader = s, name, names[leader]
        return obj


class SafetyFilter:
    """A robot's safety filter of a scenario (docs/safety.md), to put between a controller's
    ``step`` and the robot: ``u, active, infeasible = f.filter(pose, u, others)``.

    ``pose`` is the robot's measured (x, y, theta), ``u`` its law's (v, omega), ``others``
    the (M, 3) measured poses of every other robot. The result is the command closest to
    ``u`` that keeps the barrier condition against each of them (``[safety]``,
    ``robot.body_radius``) within the wheels' limit of the robot's law (``speed_margin``),
    turned away from the neighbour that holds it back (``safety.turn``, the deadlock
    resolution), ``u`` itself, bit for bit, where no constraint is active; ``active`` says it changed
    ``u``, ``infeasible`` that nothing met every constraint and it brakes (v = 0). It has
    no state and does not hold a law's integrators (a ``Leader``'s or ``Follower``'s
    ``step(..., others=poses)`` filters with the hold, as lfsmc's loop). The filter is the
    one lfsmc's loop runs, whether the scenario turns it on for the robot or not
    (:attr:`enabled`).

    Parameters
    ----------
    scenario : Scenario, path or None
        The scenario, its TOML file, or None for the paper's.
    name : str, optional
        The robot's name (the pair: ``"leader"`` or ``"follower"``); None for the root.

    Raises
    ------
    ScenarioError
        ``name`` names no robot of the scenario; or a scenario file that cannot be read or
        breaks a rule.
    """

    def __init__(self, scenario: Scenario | str | os.PathLike[str] | None = None, name: str | None = None) -> None:
        s = _scenario(scenario)
        names, parents = _tree(s)
        if name is None:
            name = names[parents.index(None)]
        if name not in names:
            listed = ", ".join(_lfsmc.show(n) for n in names)
            raise ScenarioError(f"name: must name a robot of the scenario, {listed} (got {_lfsmc.show(name)})")
        self._core = _lfsmc.SafetyFilter(s._core, names.index(name))
        self.scenario, self.name = s, name

    @classmethod
    def from_scenario(
        cls, scenario: Scenario | str | os.PathLike[str] | None = None, name: str | None = None
    ) -> SafetyFilter:
        """Robot ``name``'s filter (the pair: ``"leader"`` or ``"follower"``; None: the root).

        Parameters
        ----------
        scenario : Scenario, path or None
            The scenario, its TOML file, or None for the paper's.
        name : str, optional
            The robot's name; None for the root.

        Returns
        -------
        SafetyFilter
            The same as ``SafetyFilter(scenario, name)``.
        """
        return cls(scenario, name)

    @property
    def enabled(self) -> bool:
        """Whether the scenario turns this robot's filter on (``safety``, with its law)."""
        return bool(self._core.enabled)

    def filter(self, pose: Any, u: Any, others: Any) -> tuple[_Array, bool, bool]:
        """The safe command closest to ``u`` against the other robots' poses.

        Parameters
        ----------
        pose : array_like
            The robot's measured pose (x [m], y [m], theta [rad]).
        u : array_like
            Its law's command (v [m/s], omega [rad/s]).
        others : array_like
            (M, 3) the measured poses of every other robot.

        Returns
        -------
        u : numpy.ndarray
            (2,) the filtered command (v [m/s], omega [rad/s]); ``u`` itself, bit for bit,
            where no constraint is active.
        active : bool
            The filter changed the command.
        infeasible : bool
            No command met every constraint: it brakes (v = 0).

        Raises
        ------
        ScenarioError
            One clear line for a malformed or non-finite input (``others`` not (M, 3)).
        """
        try:
            table = np.asarray(others, dtype=np.float64)
        except (TypeError, ValueError):
            table = None
        if table is None or table.ndim != 2 or table.shape[1] != 3:
            shape = "not numbers" if table is None else str(table.shape)
            raise ScenarioError(f"others: must have shape (M, 3), one pose x, y, theta a robot (got {shape})")
        return self._core.filter(pose, u, np.ascontiguousarray(table))


def _tree_order(parents: tuple[int | None, ...]) -> tuple[int, ...] | None:
    """The robots in tree order (the root, then breadth first, each level in index order),
    or None where ``parents`` is not a tree."""
    r = len(parents)
    if [p for p in parents if p is None] != [None] or any(
        p is not None and not (isinstance(p, int) and 0 <= p < r) for p in parents
    ):
        return None
    order = [parents.index(None)]
    for i in order:  # grows as it goes
        order.extend(j for j, p in enumerate(parents) if p == i)
    return tuple(order) if len(order) == r else None


class Formation:
    """Every robot's controller of a scenario, stepped together: ``step(t, poses)`` takes the
    (R, 3) measured poses and returns the (R, 2) commands, row i for robot ``names[i]``.

    Rows are in the scenario's order (that of ``SimulationResult.robots``): the pair is
    ``("leader", "follower")`` with parents ``(None, 0)``; a formation of ``[[robots]]`` has
    its robots' names, ``parents[i]`` the index of robot i's leader (None for the root, which
    tracks chi*(t)). ``step`` steps them in tree order (:attr:`order`: the root first, every
    follower after the robot it follows, so that a follower's feed-forward sees its leader's
    command of the same sample).

    Every argument is checked (t, dt, the poses' shape, finite values and headings, every
    follower's (d, alpha) defined), then every robot's step is computed and checked (a
    command and integrators that would not be finite are refused, naming the robot and the
    argument) before any controller changes: a refused step changes nothing.

    :meth:`from_scenario` builds one for a scenario; the constructor takes the parts.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its ``robot.l`` for the followers' relative state).
    controllers : list of Leader or Follower
        One controller per robot, row i's: the root's a :class:`Leader`, every other a
        :class:`Follower`.
    names : tuple of str
        The robots' names, one per row.
    parents : tuple of (int or None)
        ``parents[i]``: the row of robot i's leader, None for the root.

    Raises
    ------
    ScenarioError
        The three do not have one entry per robot, ``parents`` is no tree (one root, no
        cycle), or a robot's controller is not of its role.
    """

    def __init__(
        self,
        scenario: Scenario,
        controllers: list[Leader | Follower],
        names: tuple[str, ...],
        parents: tuple[int | None, ...],
    ) -> None:
        if len(controllers) != len(names) or len(parents) != len(names):
            raise ScenarioError("controllers, names, parents: must have one entry per robot")
        order = _tree_order(parents)
        if order is None:
            raise ScenarioError(
                "parents: must be a tree: one root (None), every other robot the index of another, no cycle"
            )
        for i, (c, p) in enumerate(zip(controllers, parents, strict=True)):
            if isinstance(c, Follower) == (p is None):
                raise ScenarioError(
                    f"controllers[{i}]: must be a {'Leader' if p is None else 'Follower'} (parents[{i}] = {p})"
                )
        self.scenario = scenario
        self.controllers = controllers
        self.names = names
        self.parents = parents
        #: the order ``step`` steps the robots in: the root first, every follower after its leader
        self.order: tuple[int, ...] = order
        self._l = scenario.robot.l

    @classmethod
    def from_scenario(cls, scenario: Scenario | str | os.PathLike[str] | None = None) -> Formation:
        """Every robot's controller of ``scenario`` (the pair, or every robot of
        ``[[robots]]``), at t = 0.

        Parameters
        ----------
        scenario : Scenario, path or None
            The scenario, its TOML file, or None for the paper's (:meth:`Scenario.paper`).

        Returns
        -------
        Formation
            The robots in the scenario's order.

        Raises
        ------
        ScenarioError
            A scenario file that cannot be read or breaks a rule.
        """
        s = _scenario(scenario)
        names, parents = _tree(s)
        controllers: list[Leader | Follower] = [
            Leader.from_scenario(s) if p is None else Follower.from_scenario(s, n)
            for n, p in zip(names, parents, strict=True)
        ]
        return cls(s, controllers, names, parents)

    def _poses(self, poses: Any) -> list[list[float]]:
        r = len(self.names)
        try:
            array = np.asarray(poses, dtype=np.float64)
        except (TypeError, ValueError):
            raise ScenarioError(
                f"poses: must be an ({r}, 3) array of poses (x, y, theta) (got {_lfsmc.show(poses)})"
            ) from None
        if array.shape != (r, 3):
            raise ScenarioError(f"poses: must have shape ({r}, 3), one pose (x, y, theta) a robot (got {array.shape})")
        if not np.isfinite(array).all():
            i, j = np.argwhere(~np.isfinite(array))[0]
            raise ScenarioError(f"poses[{i}, {j}]: must be finite (got {float(array[i, j])!r})")
        if (np.abs(array[:, 2]) > MAX_HEADING).any():
            i = int(np.argmax(np.abs(array[:, 2]) > MAX_HEADING))
            raise ScenarioError(
                f"poses[{i}, 2]: must be a heading within +-{MAX_HEADING:.0e} rad, the model's bound "
                f"on angles (got {float(array[i, 2])!r})"
            )
        rows: list[list[float]] = array.tolist()
        for i, p in enumerate(self.parents):
            if p is not None:
                try:
                    _lfsmc.relative_state(rows[p], rows[i], self._l)
                except CoincidentFrontPointsError:
                    raise CoincidentFrontPointsError(
                        f"poses: the front points of the {self.names[i]} (row {i}) and the {self.names[p]} (row {p}) "
                        "coincide: their relative state is undefined"
                    ) from None
        return rows

    def step(self, t: float, poses: Any, dt: float | None = None) -> _Array:
        """The (R, 2) commands (v, omega) of every robot from the (R, 3) measured poses at t
        [s], each through its safety filter against the others' poses where the scenario
        turns it on (as lfsmc's loop); then every robot's integrators advance by ``dt`` (Ts
        unless given).

        Parameters
        ----------
        t : float
            The sample's time t_k [s].
        poses : array_like
            (R, 3) the measured poses (x [m], y [m], theta [rad]), row i robot ``names[i]``'s.
        dt : float, optional
            The integrators' step [s] (the scenario's Ts unless given; 0 computes without
            advancing).

        Returns
        -------
        numpy.ndarray
            (R, 2) the commands (v [m/s], omega [rad/s]), row i robot ``names[i]``'s.

        Raises
        ------
        ScenarioError
            A malformed or non-finite argument, a heading beyond the model's bound, or a step
            a robot refuses (the message names the robot and its row).
        CoincidentFrontPointsError
            A follower's front point and its leader's coincide (the message names both).
        """
        rows = self._poses(poses)
        out = np.empty((len(self.names), 2))
        i = self.order[0]
        try:  # every robot's step computed and checked, held (commit=False) ...
            for i in self.order:
                controller, parent = self.controllers[i], self.parents[i]
                others = np.delete(rows, i, axis=0)  # what a robot's safety filter sees
                if parent is None:
                    out[i] = cast(Leader, controller).step(t, rows[i], dt, others, commit=False)
                else:
                    out[i] = cast(Follower, controller).step(
                        t, rows[i], rows[parent], dt, out[parent], others, commit=False
                    )
        except BaseException as exc:
            for c in self.controllers:
                c.discard_step()
            shared = i == self.order[0] and str(exc).startswith(("t:", "dt:"))  # the root checks t, dt first
            if isinstance(exc, LfsmcError) and not isinstance(exc, CoincidentFrontPointsError) and not shared:
                raise type(exc)(f"the {self.names[i]} (row {i}): {exc}") from None
            raise
        with held():  # ... then made, all of them: a Ctrl-C waits for the last
            for c in self.controllers:
                c.commit_step()
        return out

    def reset(self) -> None:
        """Every controller back to t = 0."""
        for c in self.controllers:
            c.reset()

    @property
    def state(self) -> dict[str, dict[str, Any]]:
        """Every robot's integrators by name; assign such a dict to set them all."""
        return {name: c.get_state() for name, c in zip(self.names, self.controllers, strict=True)}

    @state.setter
    def state(self, value: dict[str, dict[str, Any]]) -> None:
        missing = [n for n in self.names if n not in value]
        if missing:
            raise ScenarioError(f"state: must have an entry for every robot (missing {missing[0]!r})")
        before = self.state
        try:
            for name, c in zip(self.names, self.controllers, strict=True):
                c.set_state(value[name])
        except ScenarioError:
            for name, c in zip(self.names, self.controllers, strict=True):
                c.set_state(before[name])
            raise

    @property
    def last(self) -> dict[str, StepInfo | None]:
        """Every robot's last step by name."""
        return {name: c.last for name, c in zip(self.names, self.controllers, strict=True)}

    def wheel_speeds(self, commands: Any) -> _Array:
        """The (R, 2) wheel speeds (right, left) [rad/s] of (R, 2) commands (v, omega).

        Parameters
        ----------
        commands : array_like
            (R, 2) commands (v [m/s], omega [rad/s]), one row per robot.

        Returns
        -------
        numpy.ndarray
            (R, 2) each robot's (right, left) wheel speeds [rad/s].

        Raises
        ------
        ScenarioError
            ``commands`` is not (R, 2).
        """
        array = np.asarray(commands, dtype=np.float64)
        if array.shape != (len(self.names), 2):
            raise ScenarioError(f"commands: must have shape ({len(self.names)}, 2) (got {array.shape})")
        return np.array([c.wheel_speeds(u) for c, u in zip(self.controllers, array, strict=True)])
