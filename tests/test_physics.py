"""The geometry of ``lfsmc.physics`` against the compiled core's own functions and the
closed forms of docs/model.md.

The figures, the sweep table's (d0, alpha0) and the studies use these; the core computes
the same quantities inside the closed loop, so the two must agree (docs/model.md). The
relative state is the core's own over arrays (``_lfsmc.relative_states``): the same bits as
its scalar function, and the closed form of eqs. (7)-(8) to round-off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import lfsmc
from lfsmc import _lfsmc as core
from lfsmc.physics import front_point, relative_state, singular_bearing, singular_distance, wrap_angle

PI = math.pi


def reals(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


poses = st.tuples(reals(-2.0, 2.0), reals(-2.0, 2.0), reals(-20.0, 20.0))
lengths = reals(0.02, 0.5)


@given(a=st.one_of(reals(-1e4, 1e4), st.sampled_from([PI, -PI, 3 * PI, -3 * PI, 0.0])))
def test_wrap_angle_is_the_cores(a):
    """(-pi, pi], -pi and pi both to pi, and a whole number of turns away from a."""
    w = float(wrap_angle(a))
    assert -PI < w <= PI
    assert w == pytest.approx(core.wrap_angle(a), abs=1e-12 * (1 + abs(a)))
    turns = (a - w) / (2 * PI)
    assert abs(turns - round(turns)) < 1e-12 * (1 + abs(a))


@given(pl=poses, pf=poses, l=lengths)
def test_front_point_and_relative_state_are_the_cores(pl, pf, l):
    """Eqs. (3), (7), (8) on arrays: the front point to round-off of the core's, the relative
    state the core's scalar function's bits, and both to round-off of numpy's closed form."""
    chi = front_point(np.array([pl, pf]), l)
    np.testing.assert_allclose(chi[0], core.front_point(list(pl), l), rtol=0, atol=1e-15)
    np.testing.assert_allclose(chi[1], core.front_point(list(pf), l), rtol=0, atol=1e-15)
    d, alpha = relative_state(np.array(pl), np.array(pf), l)
    dx, dy = chi[0] - chi[1]
    if math.hypot(dx, dy) < 1e-6:
        return  # the core's scalar function refuses coincident front points
    d_core, alpha_core = core.relative_state(list(pl), list(pf), l)
    assert (float(d), float(alpha)) == (d_core, alpha_core)
    assert float(d) == pytest.approx(math.hypot(dx, dy), rel=1e-12, abs=1e-14)
    assert abs(core.wrap_angle(float(alpha) - (pf[2] - math.atan2(dy, dx)))) < 1e-9


def test_relative_state_broadcasts_over_rows():
    poses_l = np.array([[0.5, -0.2, PI / 2], [0.0, 0.0, 0.0]])
    poses_f = np.array([[0.1, -0.4, PI / 2], [-0.5, 0.0, PI]])
    d, alpha = relative_state(poses_l, poses_f, 0.11)
    assert d.shape == alpha.shape == (2,)
    for i in range(2):
        assert (d[i], alpha[i]) == core.relative_state(list(poses_l[i]), list(poses_f[i]), 0.11)
    # one leader against both followers, each with its own l; and a grid of (2, 3) pairs
    d, alpha = relative_state(poses_l[0], poses_f, np.array([0.11, 0.2]))
    assert (d[1], alpha[1]) == core.relative_state(list(poses_l[0]), list(poses_f[1]), 0.2)
    grid = np.broadcast_to(poses_f[:, None, :], (2, 3, 3))
    d, alpha = relative_state(poses_l[0], grid, 0.11)
    assert d.shape == (2, 3) and d[1, 2] == core.relative_state(list(poses_l[0]), list(poses_f[1]), 0.11)[0]
    # coincident front points: d = 0, no error (a table of starts records that run's stop)
    assert relative_state(poses_l[0], poses_l[0], 0.11)[0] == 0.0


def test_relative_states_refuses_other_shapes():
    with pytest.raises(lfsmc.ScenarioError, match=r"^leader, follower, l: must have shapes \(n, 3\)"):
        core.relative_states(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros(2))


@given(d=reals(0.02, 5.0), l=lengths)
def test_det_b_vanishes_on_the_singular_bearing(d, l):
    """docs/model.md: B is singular at +-acos(-l/d) for d >= l, never for d < l."""
    alpha_s = singular_bearing(d, l)
    if d < l:
        assert np.isnan(alpha_s)
        return
    assert PI / 2 <= alpha_s <= PI
    for sign in (1.0, -1.0):
        assert abs(core.det_b(sign * float(alpha_s), d, l)) <= 1e-14 * (1 + l / d)
    assert float(singular_distance(alpha_s, l)) == pytest.approx(d, rel=1e-12)


def test_singular_set_at_its_ends():
    l = 0.11
    assert float(singular_bearing(l, l)) == PI  # d = l: the one bearing pi
    assert float(singular_bearing(0.3, l)) == pytest.approx(1.946, abs=5e-4)  # the paper's d*
    # in front of the follower's side (|alpha| <= pi/2) no distance is singular
    assert np.all(np.isnan(singular_distance(np.array([0.0, 1.0, -1.5]), l)))
    assert float(singular_distance(PI, l)) == pytest.approx(l)
