"""Formation shapes: ``column``, ``line``, ``wedge`` and ``diamond`` compiled to a tree of
leader-follower edges (leader, d*, alpha*), as a scenario with ``[[robots]]``
(docs/formations.md has the geometry and the figures of each shape).

    from lfsmc.formation import formation
    s = formation("wedge", 7, 0.5)            # a Scenario: the paper's, with 7 robots
    s.write_toml("wedge.toml")                # or: lfsmc formation wedge --n 7 --spacing 0.5

**Geometry.** (d, alpha) are defined on the front points (docs/model.md, eqs. 7-8):
dx = chi_L - chi_F, alpha = wrap(theta_F - atan2(dy, dx)). For robots moving with parallel
headings theta, the follower's front point then sits at the offset

    chi_F - chi_L = d (-cos alpha, sin alpha)      in the leader's frame (forward, left),

behind the leader for alpha = 0, on its left for alpha = +pi/2, on its right for
alpha = -pi/2. A shape is a list of edges (d*, alpha*), every edge of a shape with d* = the
spacing s; the slots follow by adding the offsets along the tree, in the root's frame, and
every robot starts with the root's heading at its slot (axle midpoint = front point - l
(cos theta, sin theta)), so at t = 0 every follower measures exactly (d*, alpha*) (to
round-off), plus an optional seeded jitter of the followers' positions.

Shapes (robot 0 ``lead`` is the root, followers ``f1`` .. ``f{n-1}``; A = ``angle``):

- ``column``: ``f{i}`` behind ``f{i-1}``: (s, 0); a chain of depth n - 1.
- ``line``: abreast, the root in the middle; odd followers form a chain to the left
  (s, +pi/2), even ones to the right (s, -pi/2).
- ``wedge``: a V with the root at its apex; arms like the line's, trailing back at the
  angle A from the rear axis: (s, +A) on the left, (s, -A) on the right (A = pi/2 is the
  line). Default A = pi/4.
- ``diamond``: the cells (i, j) of a lattice spanned by the wedge's two arm vectors, filled
  shell by shell (max(i, j) = 0, 1, 2, ...; in a shell by rows i + j, the left first);
  cell (i, j) follows (i - 1, j) with (s, +A) where i > 0, else (i, j - 1) with (s, -A).
  n = 4 is the classic diamond; n = 9 the full 3 x 3 one. Default A = pi/4.

**Refusals** (a :class:`~lfsmc.errors.ScenarioError`, one line): a shape with an edge in
the singularity band |det B*| = |cos alpha* + l/d*| < ``follower.singular_threshold``
(docs/singularity.md), and a shape with two slots closer than 2 ``robot.body_radius`` (the
robots would collide at t = 0).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _lfsmc
from .errors import ScenarioError
from .scenario import MAX_ROBOTS, RobotSpec, Scenario

__all__ = ["DEFAULT_ANGLE", "SHAPES", "Edge", "edges", "formation", "slots", "to_toml"]

SHAPES: tuple[str, ...] = ("column", "line", "wedge", "diamond")
"""The shapes :func:`formation` knows."""

DEFAULT_ANGLE: float = math.pi / 4
"""The angle A of ``wedge`` and ``diamond`` where none is given [rad]."""

ROOT = "lead"
"""The root's name; the followers are ``f1``, ``f2``, ..."""

MAX_EXTENT: float = 1e150
"""How far from the origin a formation's robots may be placed [m], the jitter included: the
squares of the distances between them (the relative state, the collision check) stay
finite floats."""


@dataclass(frozen=True, slots=True)
class Edge:
    """One robot of a shape: its name, its leader (None for the root) and the target of its
    edge, d* [m] and alpha* [rad] (None for the root)."""

    name: str
    leader: str | None
    d_star: float | None
    alpha_star: float | None


def _name(i: int) -> str:
    return ROOT if i == 0 else f"f{i}"


# Bools, not TypeGuards: typeshed's numbers.Integral and numbers.Real have no > or >=, and
# int and float are neither to it, so a value narrowed to one could not be compared.


def _integer(value: object) -> bool:
    """Whether ``value`` is an integer (bool refused)."""
    return not isinstance(value, bool) and isinstance(value, numbers.Integral)


def _real(value: object) -> bool:
    """Whether ``value`` is a real number (bool refused)."""
    return not isinstance(value, bool) and isinstance(value, numbers.Real)


def _check_args(shape: Any, n: Any, spacing: Any, angle: Any, prefix: str) -> tuple[int, float, float]:
    """The checked (n, spacing, angle) of a shape; messages name the arguments with
    ``prefix`` (``"--"`` on the command line)."""
    if shape not in SHAPES:
        raise ScenarioError(f"shape: must be one of {', '.join(SHAPES)} (got {_lfsmc.show(shape)})")
    if not _integer(n) or not 2 <= n <= MAX_ROBOTS:
        raise ScenarioError(f"{prefix}n: must be an integer >= 2 and <= {MAX_ROBOTS} (got {_lfsmc.show(n)})")
    if not _real(spacing) or not (math.isfinite(spacing) and spacing > 0):
        raise ScenarioError(f"{prefix}spacing: must be a finite number > 0 [m] (got {_lfsmc.show(spacing)})")
    if shape in ("column", "line"):
        if angle is not None:
            raise ScenarioError(
                f"{prefix}angle: only wedge and diamond take an angle ({shape} was given {_lfsmc.show(angle)})"
            )
        return int(n), float(spacing), math.nan
    if angle is None:
        angle = DEFAULT_ANGLE
    if not _real(angle) or not 0 < angle < math.pi:
        raise ScenarioError(f"{prefix}angle: must be a number > 0 and < pi [rad] (got {_lfsmc.show(angle)})")
    return int(n), float(spacing), float(angle)


def _diamond_cells(n: int) -> list[tuple[int, int]]:
    """The first n cells (i, j) of the diamond's lattice, in the fill order."""
    cells: list[tuple[int, int]] = []
    shell = 0
    while len(cells) < n:
        ring = [(i, shell) for i in range(shell + 1)] + [(shell, j) for j in range(shell)]
        cells += sorted(set(ring), key=lambda c: (c[0] + c[1], -c[0]))
        shell += 1
    return cells[:n]


def edges(shape: str, n: int, spacing: float, angle: float | None = None, *, prefix: str = "") -> tuple[Edge, ...]:
    """The shape's tree: every robot in order (the root first, every follower after its
    leader) with the target (d*, alpha*) of its edge.

    Parameters
    ----------
    shape : str
        One of :data:`SHAPES`: ``"column"``, ``"line"``, ``"wedge"``, ``"diamond"``.
    n : int
        The number of robots R, the root included, 2 to ``MAX_ROBOTS``.
    spacing : float
        Every edge's desired leader-follower distance d* = s [m], > 0.
    angle : float, optional
        The arm angle A of ``wedge`` and ``diamond`` [rad], in (0, pi) (default
        :data:`DEFAULT_ANGLE`); not taken by ``column`` and ``line``.
    prefix : str
        What precedes the arguments' names in messages (``"--"`` on the command line).

    Returns
    -------
    tuple of Edge
        R edges: the root ``lead`` (no leader), then ``f1`` .. ``f{n-1}``.

    Raises
    ------
    ScenarioError
        An unknown shape, or an argument out of its range (``n`` in 2 .. MAX_ROBOTS,
        ``spacing`` > 0, ``angle`` in (0, pi) and only for wedge and diamond).
    """
    n, s, a = _check_args(shape, n, spacing, angle, prefix)
    out = [Edge(ROOT, None, None, None)]
    if shape == "column":
        out += [Edge(_name(i), _name(i - 1), s, 0.0) for i in range(1, n)]
    elif shape in ("line", "wedge"):
        side = math.pi / 2 if shape == "line" else a
        for i in range(1, n):
            # odd: the left arm (+), even: the right arm (-); each behind the previous of its arm
            out.append(Edge(_name(i), _name(i - 2 if i > 2 else 0), s, side if i % 2 else -side))
    else:  # diamond
        cells = _diamond_cells(n)
        index = {c: k for k, c in enumerate(cells)}
        for k, (i, j) in enumerate(cells[1:], 1):
            if i > 0:
                out.append(Edge(_name(k), _name(index[(i - 1, j)]), s, a))
            else:
                out.append(Edge(_name(k), _name(index[(i, j - 1)]), s, -a))
    return tuple(out)


def slots(tree: tuple[Edge, ...]) -> np.ndarray:
    """(R, 2) offsets of every robot's front point from the root's, in the root's frame
    (forward, left) [m], for parallel headings: a follower sits at its leader's slot plus
    d* (-cos alpha*, sin alpha*).

    Parameters
    ----------
    tree : tuple of Edge
        A shape's edges, every follower after its leader (:func:`edges`).

    Returns
    -------
    numpy.ndarray
        (R, 2) offsets (forward, left) [m], row k robot ``tree[k]``'s; the root's (0, 0).
    """
    at: dict[str, int] = {}
    out = np.zeros((len(tree), 2))
    for k, e in enumerate(tree):
        if e.leader is not None:
            assert e.d_star is not None and e.alpha_star is not None
            out[k] = out[at[e.leader]] + e.d_star * np.array([-math.cos(e.alpha_star), math.sin(e.alpha_star)])
        at[e.name] = k
    return out


def _check_shape(shape: str, tree: tuple[Edge, ...], offsets: np.ndarray, base: Scenario) -> None:
    """Refuses an edge in the singularity band and two slots closer than 2 body radii."""
    l, delta = base.robot.l, base.follower.singular_threshold
    for e in tree[1:]:
        assert e.d_star is not None and e.alpha_star is not None
        det = abs(math.cos(e.alpha_star) + l / e.d_star)
        if det < delta:
            raise ScenarioError(
                f"{shape}: the edge {e.leader} -> {e.name} (d* = {e.d_star!r} m, alpha* = {e.alpha_star!r} rad) lies in "
                f"the singularity band: |det B*| = |cos alpha* + l/d*| = {det:.4g} < follower.singular_threshold = "
                f"{delta!r} (docs/singularity.md; choose another angle or spacing)"
            )
    gaps = np.linalg.norm(offsets[:, None, :] - offsets[None, :, :], axis=-1)
    gaps[np.tril_indices(len(tree))] = np.inf
    i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    limit = 2.0 * base.robot.body_radius
    if gaps[i, j] < limit:
        raise ScenarioError(
            f"{shape}: the slots of {tree[i].name} and {tree[j].name} are {gaps[i, j]:.4g} m apart, closer than "
            f"2 robot.body_radius = {limit!r} m: the robots would collide at t = 0 (choose a larger spacing or "
            "another angle)"
        )


def formation(
    shape: str,
    n: int,
    spacing: float,
    angle: float | None = None,
    jitter: float = 0.0,
    seed: int = 0,
    base: Scenario | None = None,
    *,
    prefix: str = "",
) -> Scenario:
    """``base`` (the paper's scenario by default) with the shape's robots as ``[[robots]]``.

    The root ``lead`` starts at ``base.leader.pose`` (and keeps the base's ``[leader]``
    keys); every follower at its slot with the root's heading and its own ``d_star`` and
    ``alpha_star``, its (x, y) moved by ``jitter`` [m]: x + U(-jitter, jitter), then y,
    drawn robot by robot from ``numpy.random.default_rng(seed)``. Robots the base had are
    replaced.

    Parameters
    ----------
    shape : str
        One of :data:`SHAPES`: ``"column"``, ``"line"``, ``"wedge"``, ``"diamond"``.
    n : int
        The number of robots R, the root included, 2 to ``MAX_ROBOTS``.
    spacing : float
        Every edge's desired leader-follower distance d* = s [m], > 0.
    angle : float, optional
        The arm angle A of ``wedge`` and ``diamond`` [rad], in (0, pi) (default
        :data:`DEFAULT_ANGLE`); not taken by ``column`` and ``line``.
    jitter : float
        The half-width of the uniform jitter of each follower's x and y [m], >= 0.
    seed : int
        The jitter's seed, 0 <= seed < 2**64.
    base : Scenario, optional
        The scenario the robots go into (default: the paper's).
    prefix : str
        What precedes the arguments' names in messages (``"--"`` on the command line).

    Returns
    -------
    Scenario
        ``base`` with the R robots as ``[[robots]]``.

    Raises
    ------
    ScenarioError
        An argument out of its range, an edge in the singularity band, two slots closer than
        2 ``robot.body_radius``, or jittered front points that coincide (the core's rule).
    """
    base = Scenario() if base is None else base
    if not isinstance(base, Scenario):
        raise ScenarioError(f"base: must be a Scenario (got {_lfsmc.show(base)})")
    tree = edges(shape, n, spacing, angle, prefix=prefix)
    if not _real(jitter) or not (math.isfinite(jitter) and jitter >= 0):
        raise ScenarioError(f"{prefix}jitter: must be a finite number >= 0 [m] (got {_lfsmc.show(jitter)})")
    if not _integer(seed) or not 0 <= seed < 2**64:
        raise ScenarioError(f"{prefix}seed: must be an integer >= 0 and < 2**64 (got {_lfsmc.show(seed)})")
    offsets = slots(tree)
    x0, y0, theta = base.leader.pose
    extent = float(np.abs(offsets).max()) + base.robot.l + jitter + max(abs(x0), abs(y0))
    if not extent <= MAX_EXTENT:  # nan and inf included
        raise ScenarioError(
            f"{prefix}spacing, {prefix}jitter: the formation would reach {extent:g} m from the origin, more than "
            f"{MAX_EXTENT:g} m: its geometry (distances between robots, their squares) must stay finite"
        )
    _check_shape(shape, tree, offsets, base)
    l = base.robot.l
    c, s = math.cos(theta), math.sin(theta)
    chi0 = (x0 + l * c, y0 + l * s)
    rng = np.random.default_rng(int(seed))
    robots = []
    for e, (fwd, left) in zip(tree, offsets):
        if e.leader is None:
            robots.append(RobotSpec(name=e.name, pose=(x0, y0, theta)))
            continue
        x = chi0[0] + fwd * c - left * s - l * c
        y = chi0[1] + fwd * s + left * c - l * s
        if jitter > 0:
            x += rng.uniform(-jitter, jitter)
            y += rng.uniform(-jitter, jitter)
        robots.append(
            RobotSpec(name=e.name, pose=(x, y, theta), leader=e.leader, d_star=e.d_star, alpha_star=e.alpha_star)
        )
    return base.replace(robots=tuple(robots))


# to_toml takes formation's arguments, and edges the first four; each public function carries
# its own numpydoc (tests/test_docstrings.py; the API reference shows them apart), so their
# Parameters blocks repeat by design.
def to_toml(
    shape: str,
    n: int,
    spacing: float,
    angle: float | None = None,
    jitter: float = 0.0,
    seed: int = 0,
    base: Scenario | None = None,
) -> str:
    """:func:`formation` as a scenario file's text (it reads back with ``Scenario.from_toml``
    and runs with ``lfsmc simulate``).

    Parameters
    ----------
    shape : str
        One of :data:`SHAPES`: ``"column"``, ``"line"``, ``"wedge"``, ``"diamond"``.
    n : int
        The number of robots R, the root included, 2 to ``MAX_ROBOTS``.
    spacing : float
        Every edge's desired leader-follower distance d* = s [m], > 0.
    angle : float, optional
        The arm angle A of ``wedge`` and ``diamond`` [rad], in (0, pi) (default
        :data:`DEFAULT_ANGLE`); not taken by ``column`` and ``line``.
    jitter : float
        The half-width of the uniform jitter of each follower's x and y [m], >= 0.
    seed : int
        The jitter's seed, 0 <= seed < 2**64.
    base : Scenario, optional
        The scenario the robots go into (default: the paper's).

    Returns
    -------
    str
        The scenario's TOML.

    Raises
    ------
    ScenarioError
        As :func:`formation`.
    """
    return formation(shape, n, spacing, angle, jitter, seed, base).to_toml()
