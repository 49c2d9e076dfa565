"""lfsmc's laws and plant as discrete python-control systems (the ``control`` package,
``pip install ".[control]"``; docs/integration.md).

- :func:`leader_system`, :func:`follower_system`: a scenario's controllers as discrete
  ``NonlinearIOSystem`` s with dt = Ts whose states are the controllers' integrators (z,
  nu, and the governor's mode under a governed law). Their output at a sample is the
  command u_k computed from the integrators' values at k and the measured poses (a
  feedthrough), their update the integrators after the step: both are one call of the same
  Rust ``step`` as ``lfsmc.control`` (on a scratch controller set to the state), so no law
  is written twice.
- :func:`unicycle_plant`: the robots' kinematic plant, one call of lfsmc's own RK4 per
  sample (``sim.substeps`` steps), all robots together as lfsmc's loop advances them.
- :func:`closed_loop`, :func:`initial_state`, :func:`simulate`: the three interconnected by
  their signal names (``control.interconnect``), and its ``input_output_response``, which
  reproduces ``lfsmc.simulate`` of a scenario on the kinematic plant with exact sensing.

Signals, for robot r in ("leader", "follower"): the plant's states and outputs ``r_x``
[m], ``r_y`` [m], ``r_theta`` [rad] (the poses, which the controllers read: exact sensing;
put a sensor system between them for anything else); the controllers' outputs and the
plant's inputs ``r_v`` [m/s], ``r_omega`` [rad/s] (the follower reads the leader's with
``follower.feedforward``). Controller states: ``r_z[0]``, ``r_z[1]``, ``r_nu[0]``,
``r_nu[1]`` (and ``follower_mode``).

python-control evaluates a feedthrough system's output while it looks for the consistent
signals of a sample, at first with the inputs still zero; where the follower's relative
state is then undefined (coincident front points) its output is 0 for that evaluation.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from .. import _lfsmc
from ..control import Follower, Leader
from ..errors import CoincidentFrontPointsError, MissingExtraError, ScenarioError
from ..scenario import Scenario, delays_of

__all__ = ["closed_loop", "follower_system", "initial_state", "leader_system", "simulate", "unicycle_plant"]

ROBOTS = ("leader", "follower")


def _ct() -> Any:
    try:
        import control
    except ImportError:
        raise MissingExtraError.of("python-control systems", "the control package", "control") from None
    return control


def _scenario(scenario: Scenario | str | os.PathLike[str] | None) -> Scenario:
    if scenario is None:
        return Scenario.paper()
    return scenario if isinstance(scenario, Scenario) else Scenario.from_toml(scenario)


def _pose_names(robot: str) -> list[str]:
    return [f"{robot}_x", f"{robot}_y", f"{robot}_theta"]


def _input_names(robot: str) -> list[str]:
    return [f"{robot}_v", f"{robot}_omega"]


def _state_names(robot: str, governed: bool = False) -> list[str]:
    names = [f"{robot}_z[0]", f"{robot}_z[1]", f"{robot}_nu[0]", f"{robot}_nu[1]"]
    return [*names, f"{robot}_mode"] if governed else names


class _Evaluated:
    """A controller's (command, next state) as pure functions of (t, state, inputs): the
    scratch controller is set to the state, stepped once, read back."""

    def __init__(self, controller: Leader | Follower, governed: bool) -> None:
        self.c = controller
        self.governed = governed
        self.key: tuple[float, bytes, bytes] | None = None
        self.value: tuple[np.ndarray, np.ndarray] = (np.zeros(2), np.zeros(0))

    def __call__(self, t: float, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, u = np.asarray(x, dtype=np.float64), np.asarray(u, dtype=np.float64)
        key = (float(t), x.tobytes(), u.tobytes())
        if key == self.key:  # python-control asks for the output, then the update, of the same sample
            return self.value
        state: dict[str, Any] = {"z": x[0:2], "nu": x[2:4]}
        if self.governed:
            state["mode"] = float(x[4])
        self.c.set_state(state)
        try:
            command = self._step(float(t), u)
        except CoincidentFrontPointsError:
            command = np.zeros(2)  # only while python-control settles a sample's signals
        after = self.c.get_state()
        parts = [after["z"], after["nu"]] + ([np.array([after["mode"]])] if self.governed else [])
        self.key, self.value = key, (command, np.concatenate(parts))
        return self.value

    def _step(self, t: float, u: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class _LeaderEvaluated(_Evaluated):
    c: Leader

    def _step(self, t: float, u: np.ndarray) -> np.ndarray:
        return self.c.step(t, u[0:3])


class _FollowerEvaluated(_Evaluated):
    c: Follower

    def _step(self, t: float, u: np.ndarray) -> np.ndarray:
        leader_input = u[6:8] if self.c.feedforward else None
        # the law alone, as the leader's system: no safety filter (docs/safety.md)
        return self.c.step(t, u[0:3], u[3:6], u_leader=leader_input, others=[])


def leader_system(scenario: Scenario | str | os.PathLike[str] | None = None, *, name: str = "leader_controller") -> Any:
    """The leader's controller as a discrete ``NonlinearIOSystem`` (dt = Ts): inputs
    ``leader_x, leader_y, leader_theta`` (its measured pose), outputs ``leader_v,
    leader_omega``, states ``leader_z[0..1], leader_nu[0..1]`` (0 at t = 0).

    Parameters
    ----------
    scenario : Scenario, path or None
        The scenario, its TOML file, or None for the paper's.
    name : str
        The system's name in an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
        The discrete system.

    Raises
    ------
    MissingExtraError
        python-control is not installed.
    """
    ct = _ct()
    s = _scenario(scenario)
    f = _LeaderEvaluated(Leader.from_scenario(s), governed=False)
    return ct.nlsys(
        lambda t, x, u, params: f(t, x, u)[1],
        lambda t, x, u, params: f(t, x, u)[0],
        inputs=_pose_names("leader"),
        outputs=_input_names("leader"),
        states=_state_names("leader"),
        dt=s.sim.ts,
        name=name,
    )


def follower_system(
    scenario: Scenario | str | os.PathLike[str] | None = None, *, name: str = "follower_controller"
) -> Any:
    """The follower's controller as a discrete ``NonlinearIOSystem`` (dt = Ts): inputs
    ``follower_x, follower_y, follower_theta, leader_x, leader_y, leader_theta`` (the
    measured poses) and, with ``follower.feedforward``, ``leader_v, leader_omega``;
    outputs ``follower_v, follower_omega``; states ``follower_z[0..1], follower_nu[0..1]``
    and, under a governed law, ``follower_mode``.

    Parameters
    ----------
    scenario : Scenario, path or None
        The scenario, its TOML file, or None for the paper's; the system is its robot
        ``follower``'s controller.
    name : str
        The system's name in an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
        The discrete system (the law alone: no safety filter).

    Raises
    ------
    MissingExtraError
        python-control is not installed.
    ScenarioError
        The scenario has no follower named ``follower`` (a formation of ``[[robots]]``
        without one).
    """
    ct = _ct()
    s = _scenario(scenario)
    c = Follower.from_scenario(s)
    governed = "mode" in c.state
    f = _FollowerEvaluated(c, governed=governed)
    inputs = _pose_names("follower") + _pose_names("leader") + (_input_names("leader") if c.feedforward else [])
    return ct.nlsys(
        lambda t, x, u, params: f(t, x, u)[1],
        lambda t, x, u, params: f(t, x, u)[0],
        inputs=inputs,
        outputs=_input_names("follower"),
        states=_state_names("follower", governed),
        dt=s.sim.ts,
        name=name,
    )


def unicycle_plant(
    scenario: Scenario | str | os.PathLike[str] | None = None, robots: tuple[str, ...] = ROBOTS, *, name: str = "plant"
) -> Any:
    """The robots' kinematic plant as a discrete ``NonlinearIOSystem`` (dt = Ts): for each
    robot r, inputs ``r_v, r_omega`` held over the sample, states and outputs ``r_x, r_y,
    r_theta``; the update is lfsmc's RK4 (``sim.substeps`` steps a sample), every robot in
    one call as lfsmc's loop advances them (the same bits).

    Parameters
    ----------
    scenario : Scenario, path or None
        The scenario, its TOML file, or None for the paper's (its Ts and ``sim.substeps``).
    robots : tuple of str
        The robots' names, the prefixes of the signals (default ``("leader", "follower")``).
    name : str
        The system's name in an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
        The discrete system; its output is its state.

    Raises
    ------
    ScenarioError
        ``robots`` is empty or names a robot twice.
    MissingExtraError
        python-control is not installed.
    """
    ct = _ct()
    s = _scenario(scenario)
    if not robots or len(set(robots)) != len(robots):
        raise ScenarioError(f"robots: must be distinct robot names (got {robots!r})")
    n, ts, substeps = len(robots), s.sim.ts, s.sim.substeps

    def update(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
        poses = np.asarray(x, dtype=np.float64).reshape(n, 3)
        inputs = np.asarray(u, dtype=np.float64).reshape(n, 2)
        return _lfsmc.advance_unicycles(poses, inputs, ts, substeps).reshape(-1)

    return ct.nlsys(
        update,
        lambda t, x, u, params: x,
        inputs=[i for r in robots for i in _input_names(r)],
        outputs=[p for r in robots for p in _pose_names(r)],
        states=[p for r in robots for p in _pose_names(r)],
        dt=ts,
        name=name,
    )


def _check_for_the_closed_loop(s: Scenario) -> None:
    why = "the closed loop here is the kinematic plant with exact sensing"
    if s.plant.kind != "kinematic":
        raise ScenarioError(f'plant.kind: must be "kinematic": {why} (got "{s.plant.kind}")')
    for key in ("position_resolution", "heading_resolution", "position_noise", "heading_noise"):
        if getattr(s.measurement, key) != 0.0:
            raise ScenarioError(f"measurement.{key}: must be 0: {why} (got {getattr(s.measurement, key)!r})")
    if delays := delays_of(s):
        key, value = next(iter(delays.items()))
        raise ScenarioError(f"{key}: must be 0: the closed loop here has no delays (got {value!r})")
    if s.sensor.kind != "mocap":
        raise ScenarioError(f'sensor.kind: must be "mocap": {why} (got "{s.sensor.kind}")')
    for robot in ROBOTS:
        kind = getattr(s.disturbance, robot).kind
        if kind != "none":
            raise ScenarioError(f'disturbance.{robot}.kind: must be "none": {why} (got "{kind}")')


def closed_loop(scenario: Scenario | str | os.PathLike[str] | None = None, *, name: str = "lfsmc") -> Any:
    """The leader's and the follower's controllers and the unicycle plant, interconnected by
    their signal names; no external inputs, outputs every pose and every command.

    Parameters
    ----------
    scenario : Scenario, path or None
        The scenario, its TOML file, or None for the paper's.
    name : str
        The interconnection's name.

    Returns
    -------
    control.InterconnectedSystem
        Outputs ``leader_x``, ``leader_y``, ``leader_theta``, ``follower_x``, ...,
        ``leader_v``, ``leader_omega``, ``follower_v``, ``follower_omega``.

    Raises
    ------
    ScenarioError
        A scenario that is not on the kinematic plant with exact sensing and no
        disturbance.
    MissingExtraError
        python-control is not installed.
    """
    ct = _ct()
    s = _scenario(scenario)
    _check_for_the_closed_loop(s)
    systems = [leader_system(s), follower_system(s), unicycle_plant(s)]
    outputs = [p for r in ROBOTS for p in _pose_names(r)] + [i for r in ROBOTS for i in _input_names(r)]
    return ct.interconnect(systems, inplist=[], outlist=outputs, outputs=outputs, name=name)


def initial_state(scenario: Scenario | str | os.PathLike[str] | None, system: Any) -> np.ndarray:
    """The state of ``system`` (a :func:`closed_loop`, or one of its parts) at t = 0: the
    scenario's poses, the integrators 0 (the governor direct).

    Parameters
    ----------
    scenario : Scenario, path or None
        The scenario, its TOML file, or None for the paper's.
    system : control.InputOutputSystem
        The system whose states to fill, by their labels.

    Returns
    -------
    numpy.ndarray
        One value per state of ``system``, in its order: the pair's ``leader.pose`` and
        ``follower.pose`` for the pose states, 0 for every other.
    """
    s = _scenario(scenario)
    if hasattr(system, "syslist"):  # an interconnection: its parts' states, in order
        parts = [initial_state(s, part) for part in system.syslist]
        return np.concatenate(parts) if parts else np.zeros(0)
    values = {name: value for r in ROBOTS for name, value in zip(_pose_names(r), getattr(s, r).pose, strict=True)}
    return np.array([values.get(label, 0.0) for label in system.state_labels], dtype=np.float64)


def simulate(scenario: Scenario | str | os.PathLike[str] | None = None) -> Any:
    """``input_output_response`` of :func:`closed_loop` over the scenario's samples t_k =
    k Ts, from :func:`initial_state`: python-control's ``TimeResponseData``, its outputs
    labelled as :func:`closed_loop`'s (row i of ``outputs`` is ``output_labels[i]``).

    Parameters
    ----------
    scenario : Scenario, path or None
        The scenario, its TOML file, or None for the paper's.

    Returns
    -------
    control.TimeResponseData
        The response at the N samples of the scenario.

    Raises
    ------
    ScenarioError
        As :func:`closed_loop`.
    MissingExtraError
        python-control is not installed.
    """
    ct = _ct()
    s = _scenario(scenario)
    system = closed_loop(s)
    timepts = np.arange(s.n_samples()) * s.sim.ts
    return ct.input_output_response(system, timepts, 0.0, initial_state(s, system))
