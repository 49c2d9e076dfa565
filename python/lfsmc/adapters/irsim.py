"""lfsmc's controllers and IR-SIM (the ``ir-sim`` package, ``pip install ".[irsim]"``).

Two ways to run a scenario with an IR-SIM world (docs/integration.md):

- :func:`run`: **IR-SIM's loop.** Each sample lfsmc's controllers read the two robots'
  states from IR-SIM and return one action per robot; ``env.step`` applies them and IR-SIM
  integrates the motion (forward Euler of the unicycle, heading wrapped). The record is
  written in lfsmc's format from IR-SIM's states, so ``lfsmc plot`` and the metrics work on
  it. What would silently break the law is refused, one line each: a world ``step_time``
  other than the scenario's ``sim.ts``; velocity limits (``vel_max``, ``vel_min``,
  ``acce``) that would clip the commands the law asks (IR-SIM clips them to +-1 m/s and
  +-1 rad/s by default, with no more than a log warning); a ``collision_mode`` that stops
  or pushes robots (``stop``, IR-SIM's default, ``unobstructed_obstacles``, ``contact``);
  and the parts of the scenario IR-SIM's loop would drop (the wheel-level plant, lfsmc's
  sensing model, disturbances).
- :func:`run_external`: **lfsmc's loop, IR-SIM's world.** IR-SIM's external step mode:
  lfsmc's own plant (the wheel-level one too), sensing and disturbances move the robots
  (the run is exactly ``lfsmc.simulate``), and IR-SIM is handed each sample's states to
  draw, detect collisions and sense.

The two robots are the world's robots named ``leader`` and ``follower``, or else its first
two robots, in that order; both must have ``kinematics: {name: diff}``. They start at the
scenario's ``leader.pose`` and ``follower.pose`` (the world's ``state`` of the two is
replaced), so a run is the scenario's, whatever the world file says.
"""

from __future__ import annotations

import contextlib
import gc
import io
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _lfsmc
from ..control import Follower, Leader
from ..errors import CoincidentFrontPointsError, MissingExtraError, ScenarioError
from ..scenario import Scenario, delays_of
from ..simulate import SimulationResult, simulate

if TYPE_CHECKING:  # pragma: no cover
    from irsim.env import EnvBase

__all__ = ["ExternalRun", "check_counts", "check_world", "make", "run", "run_external", "version"]

#: IR-SIM's collision modes that stop a robot on contact, or push it: refused in IR-SIM's loop
REFUSED_COLLISION_MODES = {
    "stop": "a robot that touches another object stops dead, which the law does not know",
    "unobstructed_obstacles": "a robot that touches an obstacle stops dead, which the law does not know",
    "contact": "it caps each robot's acceleration at friction * gravity and pushes touching robots apart, "
    "so the robots do not move as commanded",
}

_UNITS = ("m/s", "rad/s")

#: The most objects a world may make (every ``robot`` and ``obstacle`` entry's ``number``
#: added up): IR-SIM makes and steps each one in Python, so 20 million would take hours.
MAX_WORLD_OBJECTS = 10_000

#: The largest world file read [bytes].
MAX_WORLD_BYTES = 16 << 20
_CHANNELS = ("v", "omega")


def _irsim() -> Any:
    """The irsim module (its import prints the matplotlib backends it tries: kept quiet)."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import irsim
    except ImportError:
        raise MissingExtraError.of("IR-SIM", "the ir-sim package", "irsim") from None
    return irsim


def version() -> str:
    """The installed IR-SIM's version.

    Returns
    -------
    str
        ``irsim.__version__``.

    Raises
    ------
    MissingExtraError
        IR-SIM is not installed.
    """
    return str(_irsim().__version__)


def make(
    world: str | os.PathLike[str], *, display: bool = False, external: bool = False, log_level: str = "ERROR"
) -> EnvBase:
    """``irsim.make`` for lfsmc: headless (no figure, no window) unless ``display``; in
    the external step mode with ``external``.

    Parameters
    ----------
    world : path
        IR-SIM's world file (YAML).
    display : bool
        Show IR-SIM's figure.
    external : bool
        IR-SIM's external step mode (for :func:`run_external`); else internal (for
        :func:`run`).
    log_level : str
        IR-SIM's log level.

    Returns
    -------
    irsim.env.EnvBase
        The world.

    Raises
    ------
    ScenarioError
        There is no such file, it has too many robots or objects (:func:`check_counts`), or
        IR-SIM cannot load it (the message names the file).
    MissingExtraError
        IR-SIM is not installed.
    """
    irsim = _irsim()
    path = os.fspath(world)
    if not os.path.isfile(path):
        raise ScenarioError(f"{path}: no such world file")
    check_counts(path)
    try:
        with contextlib.redirect_stdout(io.StringIO()), _no_collection_inside():
            return irsim.make(
                path,
                display=display,
                headless=not display,
                log_level=log_level,
                step_mode="external" if external else "internal",
            )
    except Exception as exc:  # IR-SIM raises whatever its YAML and object code raise
        raise ScenarioError(
            f"{path}: IR-SIM cannot load the world ({' '.join(str(exc).split()) or type(exc).__name__})"
        ) from None


@contextlib.contextmanager
def _no_collection_inside() -> Iterator[None]:
    """Collects garbage first, then holds the cyclic collector off until the block ends.

    Each IR-SIM world's logger removes its loguru sinks from a ``weakref.finalize``; a
    world dropped in a reference cycle is finalized by the collector, which can run inside
    the next world's ``logger.add``, where loguru holds its (non-reentrant) lock: the
    finalizer's ``logger.remove`` then waits on that lock forever (seen with ir-sim 2.12 and
    loguru 0.8 when many worlds are made in one process). Collected here first, the
    finalizers run outside the lock, and no collection starts inside ``irsim.make``.
    """
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def check_counts(path: str | os.PathLike[str]) -> None:
    """Refuses, before IR-SIM reads it, a world file IR-SIM would hang on.

    Parameters
    ----------
    path : path
        IR-SIM's world file (YAML).

    Raises
    ------
    ScenarioError
        It is not a regular file of at most :data:`MAX_WORLD_BYTES`, its robots (``number``
        of each ``robot`` entry) exceed lfsmc's MAX_ROBOTS, or its robots and obstacles
        exceed :data:`MAX_WORLD_OBJECTS`.
    """
    import yaml

    from .._files import read_regular, show_path
    from ..scenario import MAX_ROBOTS

    name = show_path(path)
    try:
        world = yaml.safe_load(read_regular(path, MAX_WORLD_BYTES))
    except OSError as exc:
        raise ScenarioError(f"{name}: cannot read ({exc.strerror or exc})") from None
    except (yaml.YAMLError, RecursionError, ValueError):
        return  # IR-SIM says what is wrong with it
    if not isinstance(world, dict):
        return  # IR-SIM says what it wants
    counts = {"robot": 0, "obstacle": 0}
    for key in counts:
        entries = world.get(key) or []
        listed = [entries] if isinstance(entries, dict) else entries if isinstance(entries, list) else []
        for i, entry in enumerate(listed):
            number = entry.get("number", 1) if isinstance(entry, dict) else 1
            if isinstance(number, bool) or not isinstance(number, int) or number < 0:
                raise ScenarioError(f"{name}: {key}[{i}].number: must be an integer >= 0 (got {_lfsmc.show(number)})")
            counts[key] += number
    if counts["robot"] > MAX_ROBOTS:
        raise ScenarioError(
            f"{name}: robot: {counts['robot']} robots, more than {MAX_ROBOTS} (lfsmc drives two of them: the leader "
            "and the follower)"
        )
    if sum(counts.values()) > MAX_WORLD_OBJECTS:
        raise ScenarioError(
            f"{name}: {sum(counts.values())} robots and obstacles, more than {MAX_WORLD_OBJECTS} (IR-SIM makes and "
            "steps each one in Python)"
        )


@dataclass(frozen=True)
class _Robots:
    leader: Any
    follower: Any


def _robots(env: EnvBase) -> _Robots:
    robots = list(env.robot_list)
    by_name = {r.name: r for r in robots}
    if "leader" in by_name and "follower" in by_name:
        pair = _Robots(by_name["leader"], by_name["follower"])
    elif len(robots) >= 2:
        pair = _Robots(robots[0], robots[1])
    else:
        raise ScenarioError(f"world: must have two robots, the leader and the follower (got {len(robots)})")
    for robot in (pair.leader, pair.follower):
        if robot.kinematics != "diff":
            raise ScenarioError(
                f'world robot "{robot.name}": kinematics must be diff, a differential drive (got {robot.kinematics!r})'
            )
    return pair


def _column(value: Any) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(-1)


def _check_scenario_for_irsims_loop(s: Scenario) -> None:
    if s.plant.kind != "kinematic":
        raise ScenarioError(
            f'plant.kind: must be "kinematic" in IR-SIM\'s loop, where IR-SIM moves the robots; '
            f'lfsmc\'s wheel-level plant runs with IR-SIM in the external mode (got "{s.plant.kind}")'
        )
    for name in ("position_resolution", "heading_resolution", "position_noise", "heading_noise"):
        value = getattr(s.measurement, name)
        if value != 0.0:
            raise ScenarioError(
                f"measurement.{name}: must be 0 in IR-SIM's loop, where the controllers see IR-SIM's states; "
                f"lfsmc's sensing runs with IR-SIM in the external mode (got {value!r})"
            )
    if delays := delays_of(s):
        key, value = next(iter(delays.items()))
        raise ScenarioError(
            f"{key}: must be 0 in IR-SIM's loop, where the controllers see IR-SIM's states at once; "
            f"lfsmc's delays and links run with IR-SIM in the external mode (got {value!r})"
        )
    if s.sensor.kind != "mocap":
        raise ScenarioError(
            f"sensor.kind: must be \"mocap\" in IR-SIM's loop, where the controllers see IR-SIM's states; "
            f'lfsmc\'s onboard sensing runs with IR-SIM in the external mode (got "{s.sensor.kind}")'
        )
    for robot in ("leader", "follower"):
        kind = getattr(s.disturbance, robot).kind
        if kind != "none":
            raise ScenarioError(
                f'disturbance.{robot}.kind: must be "none" in IR-SIM\'s loop, where IR-SIM moves the robots '
                f"(IR-SIM's own kinematics noise is the world's); lfsmc's disturbances run with IR-SIM in the "
                f'external mode (got "{kind}")'
            )


def _check_step_time(env: EnvBase, s: Scenario) -> None:
    step_time = float(env.step_time)
    if not math.isclose(step_time, s.sim.ts, rel_tol=1e-9, abs_tol=0.0):
        raise ScenarioError(
            f"world.step_time: must equal the scenario's sim.ts = {s.sim.ts!r} s, the period the controllers' "
            f"integrators advance by (got {step_time!r})"
        )


def _predicted_commands(s: Scenario) -> dict[str, np.ndarray]:
    """The commands the law asks in lfsmc's own run of the scenario (kinematic plant)."""
    run = simulate(s)
    return {"leader": run.u_leader, "follower": run.u_follower}


def check_world(env: EnvBase, scenario: Scenario, *, internal: bool = True) -> None:
    """Refuses, with one line naming the world's or the scenario's key, what would silently
    break the law: see the module's docstring.

    Parameters
    ----------
    env : irsim.env.EnvBase
        The world.
    scenario : Scenario
        The scenario to run in it.
    internal : bool
        Check for :func:`run` (everything: the step mode, step time, robots, collision mode,
        the scenario's plant, sensing and disturbances, and the velocity limits against the
        commands of lfsmc's own run of the scenario, which it simulates); else for
        :func:`run_external` (the step mode, step time and robots).

    Raises
    ------
    ScenarioError
        One line naming the world's or the scenario's key that would break the law.
    """
    if internal and env.step_mode != "internal":
        raise ScenarioError(
            f"world.step_mode: must be \"internal\" for IR-SIM's loop (run_external is lfsmc's loop) "
            f'(got "{env.step_mode}")'
        )
    if not internal and env.step_mode != "external":
        raise ScenarioError(
            f'world.step_mode: must be "external" for lfsmc\'s loop in IR-SIM\'s world (got "{env.step_mode}")'
        )
    _check_step_time(env, scenario)
    robots = _robots(env)
    if not internal:
        return
    mode = env.world_param.collision_mode
    if mode in REFUSED_COLLISION_MODES:
        default = " (IR-SIM's default)" if mode == "stop" else ""
        raise ScenarioError(
            f'world.collision_mode: must not be "{mode}"{default}: {REFUSED_COLLISION_MODES[mode]}; '
            f'use "unobstructed" (got "{mode}")'
        )
    _check_scenario_for_irsims_loop(scenario)
    commands = _predicted_commands(scenario)
    ts = scenario.sim.ts
    for role, robot in (("leader", robots.leader), ("follower", robots.follower)):
        u = commands[role]
        lo, hi, acce = _column(robot.vel_min), _column(robot.vel_max), _column(robot.info.acce)
        where = f'world robot "{robot.name}" ({role})'
        for i in range(2):
            asked_hi, asked_lo = float(u[:, i].max()), float(u[:, i].min())
            if asked_hi > hi[i]:
                raise ScenarioError(
                    f"{where}: vel_max[{i}] = {float(hi[i])!r} {_UNITS[i]} would clip the law's {_CHANNELS[i]}, which asks up to "
                    f"{asked_hi:.4g} {_UNITS[i]} in lfsmc's own run of this scenario; raise it in the world file"
                )
            if asked_lo < lo[i]:
                raise ScenarioError(
                    f"{where}: vel_min[{i}] = {float(lo[i])!r} {_UNITS[i]} would clip the law's {_CHANNELS[i]}, which asks down to "
                    f"{asked_lo:.4g} {_UNITS[i]} in lfsmc's own run of this scenario; lower it in the world file"
                )
            if math.isfinite(acce[i]):
                start = _column(robot.velocity)[i]
                change = float(np.abs(np.diff(np.concatenate([[start], u[:, i]]))).max()) / ts
                if change > acce[i]:
                    raise ScenarioError(
                        f"{where}: acce[{i}] = {float(acce[i])!r} {_UNITS[i]}/s would clip the law's change of {_CHANNELS[i]}, "
                        f"which asks up to {change:.4g} {_UNITS[i]}/s in a sample of lfsmc's own run of this scenario; "
                        "remove it (IR-SIM's default is unbounded) or raise it in the world file"
                    )


def _place(robots: _Robots, s: Scenario) -> None:
    for robot, pose in ((robots.leader, s.leader.pose), (robots.follower, s.follower.pose)):
        robot.set_state(np.array(pose, dtype=float).reshape(3, 1), init=True)


def _wrap(a: float) -> float:
    return _lfsmc.wrap_angle(a)


class _Recorder:
    """Rows of lfsmc's record (RECORD_FIELDS), one per sample, and the table they make."""

    def __init__(self, n: int) -> None:
        self.columns = {name: (offset, width) for name, offset, width in _lfsmc.RECORD_FIELDS}
        self.width = sum(w for _, _, w in _lfsmc.RECORD_FIELDS)
        self.table = np.full((n, self.width), np.nan)  # a field no row sets shows as NaN
        self.n = 0

    def add(self, **fields: Any) -> None:
        row = self.table[self.n]
        for name, value in fields.items():
            offset, width = self.columns[name]
            row[offset : offset + width] = value
        self.n += 1

    def result(self, s: Scenario, stop: tuple[str, str] | None) -> SimulationResult:
        from ..simulate import _split_record

        table = self.table[: self.n]
        metrics = _lfsmc.record_metrics(s._core, table, stop is None)
        return SimulationResult(s, _split_record(table), metrics, stop)


def _scenario(scenario: Scenario | str | os.PathLike[str], t_final: float | None) -> Scenario:
    s = scenario if isinstance(scenario, Scenario) else Scenario.from_toml(scenario)
    return s if t_final is None else s.with_value("sim.t_final", t_final)


def _outside(u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    return bool((u < lo).any() or (u > hi).any())


# run and run_external take the same arguments and each documents them in full (every public
# function carries its own numpydoc; the API reference shows them apart): by design
def run(
    env: EnvBase,
    scenario: Scenario | str | os.PathLike[str],
    *,
    t_final: float | None = None,
    render: bool = False,
    on_step: Callable[[int, float, EnvBase], None] | None = None,
) -> SimulationResult:
    """Runs ``scenario`` in IR-SIM's own loop: lfsmc's controllers drive the world's two
    robots, IR-SIM moves them.

    Each sample k (t = k ts): the controllers step from IR-SIM's states (headings unwrapped
    into lfsmc's convention), then ``env.step`` applies one action per robot and IR-SIM
    integrates one ``step_time``. ``t_final`` [s] replaces ``sim.t_final``; ``render``
    draws each sample IR-SIM's ``sample_time`` selects; ``on_step(k, t, env)`` is called
    after each ``env.step``. Returns the run in lfsmc's format (the core's metrics of IR-SIM's
    states). A command outside a robot's velocity range as IR-SIM would apply it (a run
    that leaves lfsmc's prediction) ends the run there, with ``stop`` ("limits", ...), as
    coincident front points ("coincident") and a non-finite command ("non-finite") do.

    Parameters
    ----------
    env : irsim.env.EnvBase
        The world (:func:`make`), its two robots the leader and the follower (the module's
        docstring says which).
    scenario : Scenario or path
        The scenario, or its TOML file.
    t_final : float, optional
        Replaces ``sim.t_final`` [s].
    render : bool
        Call IR-SIM's ``env.render`` after each step (it draws the samples its
        ``sample_time`` selects).
    on_step : callable, optional
        ``on_step(k, t, env)``, called after each ``env.step`` with the sample k and
        t = k ts [s].

    Returns
    -------
    SimulationResult
        The run in lfsmc's format, its metrics the core's of IR-SIM's states.

    Raises
    ------
    ScenarioError
        One line, for what :func:`check_world` refuses.
    """
    s = _scenario(scenario, t_final)
    check_world(env, s)
    robots = _robots(env)
    _place(robots, s)
    lead, fol = Leader.from_scenario(s), Follower.from_scenario(s)
    ts, n = s.sim.ts, s.n_samples()
    record = _Recorder(n)
    feedforward = bool(s.follower.feedforward)
    unwrapped = [float(s.leader.pose[2]), float(s.follower.pose[2])]
    previous = list(unwrapped)
    stop: tuple[str, str] | None = None
    for k in range(n):
        t = k * ts
        poses = []
        for i, robot in enumerate((robots.leader, robots.follower)):
            x, y, theta = _column(robot.state)[:3]
            unwrapped[i] += _wrap(theta - previous[i])
            previous[i] = theta
            poses.append((float(x), float(y), unwrapped[i]))
        pose_l, pose_f = poses
        try:
            u_l = lead.step(t, pose_l, others=[pose_f])  # the other robot, for a safety filter
            u_f = fol.step(t, pose_f, pose_l, u_leader=u_l)
        except CoincidentFrontPointsError as exc:
            stop = ("coincident", str(exc))
            break
        bad = next((who for who, u in (("leader", u_l), ("follower", u_f)) if not np.isfinite(u).all()), None)
        if bad is not None:
            stop = ("non-finite", f"the {bad}'s input is not finite at t = {t!r} s")
            break
        a, b = lead.last, fol.last
        assert a is not None and b is not None and b.d is not None and b.alpha is not None
        record.add(
            t=t,
            leader=pose_l,
            follower=pose_f,
            reference=a.reference,
            leader_front=a.front,
            follower_front=b.front,
            d=b.d,
            alpha=b.alpha,
            e_leader=a.e,
            e_eta=fol.formation_error(b.d, b.alpha),
            u_leader=u_l,
            u_follower=u_f,
            sigma_leader=a.sigma,
            sigma_follower=b.sigma,
            nu_leader=a.nu,
            nu_follower=b.nu,
            det_b=b.det_b,
            singular=float(bool(b.singular)),
            measured_leader=pose_l,
            measured_follower=pose_f,
            safety_active=(float(bool(a.safety_active)), float(bool(b.safety_active))),
            safety_infeasible=(float(bool(a.safety_infeasible)), float(bool(b.safety_infeasible))),
            # IR-SIM's run has no [link] (check_world refuses delays): what was sent arrives
            u_leader_received=u_l if feedforward else (0.0, 0.0),
            link_received=float(feedforward),
            # motion capture (check_world refuses an onboard sensor): IR-SIM's states, every sample
            measured_d=b.d,
            measured_alpha=b.alpha,
            measurement_valid=1.0,
        )
        if k + 1 == n:
            break
        for who, robot, u in (("leader", robots.leader, u_l), ("follower", robots.follower, u_f)):
            lo, hi = robot.get_vel_range()
            if _outside(u, _column(lo), _column(hi)):
                stop = (
                    "limits",
                    f"the {who}'s command (v, omega) = ({u[0]:.4g}, {u[1]:.4g}) at t = {t:.6g} s is "
                    f'outside IR-SIM\'s velocity range of robot "{robot.name}" [{_column(lo).tolist()}, '
                    f"{_column(hi).tolist()}], which would clip it; widen vel_max / vel_min / acce",
                )
                break
        if stop is not None:
            break
        env.step([u_l.reshape(2, 1), u_f.reshape(2, 1)], action_id=[robots.leader.id, robots.follower.id])
        if render:
            env.render(0.001)
        if on_step is not None:
            on_step(k, t, env)
    return record.result(s, stop)


@dataclass(frozen=True)
class ExternalRun:
    """A run of lfsmc's loop in IR-SIM's world: ``result`` is ``lfsmc.simulate``'s, and
    ``collisions`` (N, 2) bool says, per sample, whether IR-SIM found the leader (column 0)
    and the follower (column 1) touching another object."""

    result: SimulationResult
    collisions: np.ndarray

    @property
    def first_collision(self) -> float | None:
        """t [s] of the first sample with a collision, or None."""
        hits = np.flatnonzero(self.collisions.any(axis=1))
        return float(self.result.t[hits[0]]) if hits.size else None


def run_external(
    env: EnvBase,
    scenario: Scenario | str | os.PathLike[str],
    *,
    t_final: float | None = None,
    render: bool = False,
    on_step: Callable[[int, float, EnvBase], None] | None = None,
) -> ExternalRun:
    """Runs ``scenario`` in lfsmc's own loop (``lfsmc.simulate``: its plant, wheels too, its
    sensing and disturbances) and hands IR-SIM, in its external step mode, each sample's
    true poses and commands (``set_state``, ``set_velocity``, then ``env.step()``), so IR-SIM
    draws, detects collisions and senses; ``on_step(k, t, env)`` reads its sensors after
    each step. IR-SIM does not act on the robots: a collision is reported, not simulated.

    Parameters
    ----------
    env : irsim.env.EnvBase
        The world (:func:`make`), its two robots the leader and the follower (the module's
        docstring says which).
    scenario : Scenario or path
        The scenario, or its TOML file.
    t_final : float, optional
        Replaces ``sim.t_final`` [s].
    render : bool
        Call IR-SIM's ``env.render`` after each step (it draws the samples its
        ``sample_time`` selects).
    on_step : callable, optional
        ``on_step(k, t, env)``, called after each ``env.step`` with the sample k and its
        t_k [s].

    Returns
    -------
    ExternalRun
        ``lfsmc.simulate``'s result and IR-SIM's collisions per sample.

    Raises
    ------
    ScenarioError
        Unless the world is in the external step mode with ``step_time`` = ``sim.ts`` and two
        differential-drive robots.
    """
    s = _scenario(scenario, t_final)
    check_world(env, s, internal=False)
    robots = _robots(env)
    result = simulate(s)
    n = len(result.t)
    collisions = np.zeros((n, 2), dtype=bool)
    pairs = ((robots.leader, result.leader, result.u_leader), (robots.follower, result.follower, result.u_follower))
    for k in range(n):
        for robot, poses, inputs in pairs:
            robot.set_state(poses[k].reshape(3, 1))
            robot.set_velocity(inputs[k].reshape(2, 1))
        env.step()
        collisions[k] = (bool(robots.leader.collision_flag), bool(robots.follower.collision_flag))
        if render:
            env.render(0.001)
        if on_step is not None:
            on_step(k, float(result.t[k]), env)
    return ExternalRun(result, collisions)
