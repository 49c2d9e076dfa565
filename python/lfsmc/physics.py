"""The model's geometry in numpy, for the figures, the sweep table and the studies.

The closed loop itself runs in the Rust core; these are the few formulas of
``docs/model.md`` that the Python layer evaluates on recorded or tabulated values: the
front point, the relative state (d, alpha: the core's own, over arrays), where B is
singular, and the robots' actual and commanded velocities. Every function takes numpy
arrays (or floats) and broadcasts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import _lfsmc

if TYPE_CHECKING:  # pragma: no cover
    from .simulate import SimulationResult

__all__ = [
    "achieved_velocity",
    "front_point",
    "relative_state",
    "singular_bearing",
    "singular_distance",
    "wheel_setpoints",
    "wrap_angle",
]


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles to (-pi, pi] (docs/model.md, eq. 8).

    Parameters
    ----------
    angle : array_like or float
        Angles [rad].

    Returns
    -------
    numpy.ndarray
        The same angles wrapped to (-pi, pi] [rad], of the shape of ``angle``.
    """
    w = np.mod(np.asarray(angle, dtype=float) + np.pi, 2 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def front_point(pose: np.ndarray, l: np.ndarray | float) -> np.ndarray:
    """Eq. (3): the front point chi = (x + l cos theta, y + l sin theta) of poses.

    Parameters
    ----------
    pose : array_like
        Poses ``(..., 3)``: axle midpoint x [m], y [m], heading theta [rad].
    l : array_like or float
        The front point's distance ahead of the axle l [m]; broadcasts against the poses.

    Returns
    -------
    numpy.ndarray
        The front points ``(..., 2)`` [m].
    """
    pose = np.asarray(pose, dtype=float)
    theta = pose[..., 2]
    return np.stack((pose[..., 0] + l * np.cos(theta), pose[..., 1] + l * np.sin(theta)), axis=-1)


def relative_state(leader: np.ndarray, follower: np.ndarray, l: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (7)-(8): (d [m], alpha [rad]) of leader and follower poses ``(..., 3)``.

    d = |chi_L - chi_F|, alpha = wrap(theta_F - atan2(dy, dx)) with (dx, dy) = chi_L - chi_F,
    computed by the core as its closed loop does (``_lfsmc.relative_states``): the same bits
    as a record's d and alpha, so the sweep table's d0 and alpha0 are its runs' d[0] and
    alpha[0]. The poses and ``l`` broadcast against each other; d is 0 where the front
    points coincide.

    Parameters
    ----------
    leader, follower : array_like
        Poses (x [m], y [m], theta [rad]) along the last axis.
    l : array_like or float
        The front point's distance ahead of the axle [m].

    Returns
    -------
    d, alpha : numpy.ndarray
        Arrays of the broadcast shape without the last axis.
    """
    leader, follower = np.asarray(leader, dtype=float), np.asarray(follower, dtype=float)
    shape = np.broadcast_shapes(leader.shape[:-1], follower.shape[:-1], np.shape(l))
    rows = int(np.prod(shape, dtype=np.int64))

    def flat(poses: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(poses, (*shape, 3)).reshape(rows, 3))

    lengths = np.ascontiguousarray(np.broadcast_to(np.asarray(l, dtype=float), shape).reshape(rows))
    d, alpha = _lfsmc.relative_states(flat(leader), flat(follower), lengths)
    return d.reshape(shape), alpha.reshape(shape)


def singular_bearing(d: np.ndarray | float, l: float) -> np.ndarray:
    """The bearing alpha_s >= 0 where B is singular at distance d: cos alpha_s = -l/d.

    B is singular at alpha = +-alpha_s = +-acos(-l/d) for d >= l (at d = l the one bearing
    pi); for d < l it never is, and the result is NaN there.

    Parameters
    ----------
    d : array_like or float
        Leader-follower distance d [m].
    l : float
        The front point's distance ahead of the axle l [m].

    Returns
    -------
    numpy.ndarray
        alpha_s in [0, pi] [rad], of the shape of ``d``; NaN where d < l.
    """
    d = np.asarray(d, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d >= l, np.arccos(np.clip(-l / d, -1.0, 1.0)), np.nan)


def singular_distance(alpha: np.ndarray | float, l: float) -> np.ndarray:
    """The distance d where B is singular at bearing alpha: d = -l / cos(alpha), the
    inverse of :func:`singular_bearing`; defined where cos alpha < 0 (NaN elsewhere).

    Parameters
    ----------
    alpha : array_like or float
        Bearing alpha [rad].
    l : float
        The front point's distance ahead of the axle l [m].

    Returns
    -------
    numpy.ndarray
        d [m], of the shape of ``alpha``; NaN where cos alpha >= 0.
    """
    c = np.cos(np.asarray(alpha, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(c < 0, -l / c, np.nan)


def achieved_velocity(result: SimulationResult, who: str) -> np.ndarray:
    """The body velocity (v [m/s], omega [rad/s]) each robot actually had over sample k,
    from its true poses: the mean over [t_k, t_k+1) (NaN at the last sample).

    With the kinematic plant it is the commanded input plus the disturbance; with the wheel
    plant it also shows the wheel loops' lag and saturation.

    Parameters
    ----------
    result : SimulationResult
        A run of the pair.
    who : str
        ``"leader"`` or ``"follower"``: the record's array of true poses.

    Returns
    -------
    numpy.ndarray
        (N, 2): (v [m/s], omega [rad/s]) per sample, the last row NaN.
    """
    pose = np.asarray(result[who], dtype=float)
    ts = result.scenario.sim.ts
    out = np.full((len(pose), 2), np.nan)
    if len(pose) > 1:
        step = np.diff(pose, axis=0)
        half = 0.5 * step[:, 2]
        heading = pose[:-1, 2] + half
        # over a sample the path is an arc: its chord lies along the mid heading and is
        # shorter than the arc by sin(half) / half
        safe = np.where(np.abs(half) > 1e-12, half, 1.0)
        arc = np.where(np.abs(half) > 1e-12, safe / np.sin(safe), 1.0)
        chord = step[:, 0] * np.cos(heading) + step[:, 1] * np.sin(heading)
        out[:-1, 0] = chord * arc / ts
        out[:-1, 1] = step[:, 2] / ts
    return out


def wheel_setpoints(result: SimulationResult, who: str) -> np.ndarray:
    """The wheel-speed set points (right, left) [rad/s] of the commanded (v, omega):
    w = (v +- wheelbase omega / 2) / wheel_radius.

    Parameters
    ----------
    result : SimulationResult
        A run of the pair.
    who : str
        ``"leader"`` or ``"follower"``: the record's input ``u_leader`` or ``u_follower``.

    Returns
    -------
    numpy.ndarray
        (N, 2): the set points (right, left) [rad/s] per sample.
    """
    s = result.scenario
    u = np.asarray(result[f"u_{who}"], dtype=float)
    half = 0.5 * s.robot.wheelbase * u[:, 1]
    wheels: np.ndarray = np.stack(((u[:, 0] + half), (u[:, 0] - half)), axis=1) / s.robot.wheel_radius
    return wheels
