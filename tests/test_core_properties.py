"""Property tests of the compiled core's kinematics, relative state and singularity policy.

Everything here goes through ``lfsmc._lfsmc`` (the Rust core behind the bindings) and is
checked against the definitions of docs/model.md computed independently here:
finite differences along the exact unicycle flow, closed-form matrices written out in numpy.

Tolerances are stated next to each test with the reason; hypothesis draws the inputs (the
"ci" profile of conftest.py: 200 examples, no deadline).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st

from lfsmc import _lfsmc as core
from lfsmc.errors import CoincidentFrontPointsError

EPS = np.finfo(float).eps
PI = math.pi
TAU = 2.0 * math.pi


def reals(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


positions = reals(-2.0, 2.0)
headings = reals(-20.0, 20.0)  # theta is unwrapped in the plant: several turns either way
poses = st.tuples(positions, positions, headings)
speeds = reals(-1.0, 1.0)  # v [m/s]
turn_rates = reals(-3.0, 3.0)  # omega [rad/s]
inputs = st.tuples(speeds, turn_rates)
lengths = reals(0.02, 0.5)  # l [m]; the entrywise bounds below assume l <= 1
thresholds = reals(1e-3, 0.5)  # delta, the policy's threshold on |det B|
bearings = reals(-PI, PI)


# ------------------------------------------------------------------ independent helpers


def exact_flow(pose, u, t: float) -> list[float]:
    """Eq. (1)'s exact solution after time t with u = (v, omega) held.

    An arc, written with sinc so it stays exact (and smooth) as omega -> 0:
    x(t) = x + v t sinc(omega t / 2) cos(theta + omega t / 2), likewise y with sin.
    """
    x, y, th = pose
    v, w = u
    half = 0.5 * w * t
    chord = v * t * float(np.sinc(half / PI))  # np.sinc(x) = sin(pi x) / (pi x)
    return [x + chord * math.cos(th + half), y + chord * math.sin(th + half), th + w * t]


def five_point(f, h: float) -> np.ndarray:
    """The fourth-order central difference f'(0) = (8 (f(h) - f(-h)) - (f(2h) - f(-2h))) / 12h."""
    return (8.0 * (f(h) - f(-h)) - (f(2 * h) - f(-2 * h))) / (12.0 * h)


def b_closed_form(alpha: float, d: float, l: float) -> np.ndarray:
    """docs/model.md's B(alpha, d)."""
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[c, -l * s], [-s / d, -1.0 - (l / d) * c]])


def adj_b(alpha: float, d: float, l: float) -> np.ndarray:
    """docs/model.md's adj(B) = det(B) B^-1 = [[-1 - (l/d) cos, l sin], [sin / d, cos]]."""
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[-1.0 - (l / d) * c, l * s], [s / d, c]])


def adj_bound(d: float, l: float) -> float:
    """max |adj(B)| entrywise: |1 + (l/d) cos| <= 1 + l/d, |l sin| <= l, |sin/d| <= 1/d,
    |cos| <= 1; for l <= 1 the largest is max(1 + l/d, 1/d)."""
    return max(1.0 + l / d, 1.0 / d)


def front_distance(pl, pf, l: float) -> float:
    """|chi_L - chi_F| computed here, to keep draws away from d = 0 before calling the core."""
    return math.dist(
        (pl[0] + l * math.cos(pl[2]), pl[1] + l * math.sin(pl[2])),
        (pf[0] + l * math.cos(pf[2]), pf[1] + l * math.sin(pf[2])),
    )


def policy(alpha: float, d: float, l: float, delta: float):
    matrix, det, engaged = core.damped_b_inverse(alpha, d, l, delta)
    return np.asarray(matrix), det, engaged


# ------------------------------------------------------------------- eq. (13), eq. (4)


@given(pl=poses, pf=poses, ul=inputs, uf=inputs, l=lengths)
@example(pl=(0.4, 0.3, 1.1), pf=(0.1, -0.2, -2.0), ul=(0.2, 0.5), uf=(-0.1, 1.3), l=0.11)
@example(pl=(0.0, 0.0, 0.0), pf=(-0.5, 0.0, PI), ul=(0.3, 0.0), uf=(0.3, 0.0), l=0.11)  # alpha = pi
def test_relative_rate_matches_finite_differences_of_the_flow(pl, pf, ul, uf, l):
    """Eq. (13): (d', alpha') = A(phi, d) u_L - B(alpha, d) u_F.

    Reference: a five-point central difference of (d, alpha) (eqs. 7-8, via the core's
    relative_state) along the exact flow of eq. (1) for both robots, step h = 5e-5 s.
    Tolerance 1e-8 (1 + |eta'|): with d >= 0.1 m and front-point speeds <= 2.5 m/s the
    angular scale is s = |chi_L' - chi_F'| / d <= 50 1/s; the stencil's truncation error
    ~ h^4 4! s^5 / 30 <= 2e-9 at worst (observed ~1e-10), its round-off
    ~ 1.5 (eps |pose| / d) / h ~ 1e-10. A wrong sign or a misplaced l in A or B changes
    eta' by O(0.01 .. 1).
    """
    assume(front_distance(pl, pf, l) >= 0.1)
    d, alpha = core.relative_state(list(pl), list(pf), l)
    analytic = np.asarray(core.relative_rate(list(pl), list(pf), list(ul), list(uf), l))

    def eta(t: float) -> np.ndarray:
        dt, at = core.relative_state(exact_flow(pl, ul, t), exact_flow(pf, uf, t), l)
        # alpha is wrapped; unwrap it next to alpha(0) so the difference never jumps 2 pi
        return np.array([dt, alpha + core.wrap_angle(at - alpha)])

    fd = five_point(eta, 5e-5)
    assert np.all(np.abs(fd - analytic) <= 1e-8 * (1.0 + np.abs(analytic))), (fd, analytic)

    # relative_rate is exactly the product of the core's A and B (same phi convention)
    phi = alpha - pf[2] + pl[2]
    a = np.asarray(core.a_matrix(phi, d, l))
    b = np.asarray(core.b_matrix(alpha, d, l))
    np.testing.assert_allclose(analytic, a @ ul - b @ uf, rtol=0, atol=1e-12 * (1 + 1 / d))


@given(pl=poses, pf=poses, l=lengths)
def test_relative_state_is_eqs_7_and_8(pl, pf, l):
    """(d, alpha) = (|chi_L - chi_F|, wrap(theta_F - atan2(dy, dx))), to 1e-12: both sides
    compute the same few flops (hypot vs sqrt of squares, and the wrap) in another order."""
    chi_l = np.asarray(core.front_point(list(pl), l))
    chi_f = np.asarray(core.front_point(list(pf), l))
    dx, dy = chi_l - chi_f
    assume(math.hypot(dx, dy) > 1e-6)
    d, alpha = core.relative_state(list(pl), list(pf), l)
    assert d == pytest.approx(math.hypot(dx, dy), rel=1e-14, abs=1e-15)
    expected = pf[2] - math.atan2(dy, dx)
    assert -PI < alpha <= PI
    turns = (expected - alpha) / TAU
    assert abs(turns - round(turns)) < 1e-12


@given(pose=poses, u=inputs, l=lengths)
def test_front_point_rate_is_a_l_times_u(pose, u, l):
    """Eq. (4): chi' = A_l(theta) u, against a five-point difference of eq. (3) along the
    exact flow (h = 1e-3 s). Tolerance 1e-9: truncation h^4 |chi^(5)| / 30 with
    |chi^(5)| <= |v| w^4 + l |w|^5 <= 200 gives < 1e-11, round-off eps |chi| / h < 1e-12."""
    fd = five_point(lambda t: np.asarray(core.front_point(exact_flow(pose, u, t), l)), 1e-3)
    analytic = np.asarray(core.a_l(pose[2], l)) @ np.asarray(u)
    assert np.max(np.abs(fd - analytic)) <= 1e-9, (fd, analytic)


@given(theta=headings, l=reals(1e-3, 10.0))
def test_a_l_inverse_and_determinant(theta, l):
    """A_l^-1 A_l = I and det A_l = l (eq. 5), to round-off of a 2x2 product (entries of
    A_l are <= max(1, l), of its inverse <= max(1, 1/l))."""
    a = np.asarray(core.a_l(theta, l))
    a_inv = np.asarray(core.a_l_inv(theta, l))
    scale = max(1.0, l) * max(1.0, 1.0 / l)
    assert np.max(np.abs(a @ a_inv - np.eye(2))) <= 8 * EPS * scale
    assert np.max(np.abs(a_inv @ a - np.eye(2))) <= 8 * EPS * scale
    assert np.linalg.det(a) == pytest.approx(l, rel=1e-13)


# --------------------------------------------------------------------- B, det B, B^-1


@given(alpha=bearings, d=reals(0.01, 5.0), l=lengths)
def test_b_inverse_inverts_and_det_b_has_the_closed_form(alpha, d, l):
    """B B^-1 = B^-1 B = I wherever |det B| >= 1e-3, and det B = -(cos alpha + l/d).

    B is the closed form of docs/model.md. The core states B once, as d B (finite as d -> 0),
    and its B is d B / d: each entry within a few roundings of the closed form's, whose
    entries are up to 1 + l/d, so 4 eps (1 + l/d) absolute (2 eps of it each side; a wrong
    sign or a misplaced l is off by O(l) or more). The error of the product is bounded by the
    round-off of B^-1 = adj / det: relative ~ eps (1 + l/d) / |det B| on each entry, so the
    tolerance is 32 eps max|B| max|adj| (1 + l/d) / det^2."""
    det = core.det_b(alpha, d, l)
    assert det == pytest.approx(-(math.cos(alpha) + l / d), rel=0, abs=2 * EPS * (1 + l / d))
    b = np.asarray(core.b_matrix(alpha, d, l))
    np.testing.assert_allclose(b, b_closed_form(alpha, d, l), rtol=0, atol=4 * EPS * (1 + l / d))
    scale = np.max(np.abs(b))
    assert np.linalg.det(b) == pytest.approx(det, abs=16 * EPS * scale**2)
    assume(abs(det) >= 1e-3)
    inv = core.b_inverse(alpha, d, l)
    assert inv is not None
    inv = np.asarray(inv)
    tol = 32 * EPS * scale * adj_bound(d, l) * (1.0 + l / d) / det**2
    assert np.max(np.abs(b @ inv - np.eye(2))) <= tol
    assert np.max(np.abs(inv @ b - np.eye(2))) <= tol
    np.testing.assert_allclose(inv, adj_b(alpha, d, l) / det, rtol=0, atol=tol)


def test_b_inverse_is_none_exactly_on_the_singular_set():
    # d = l, alpha = pi: d cos(alpha) + l = -l + l = 0 exactly in floating point
    assert core.b_inverse(PI, 0.11, 0.11) is None
    assert core.det_b(PI, 0.11, 0.11) == 0.0


# ------------------------------------------------------------------ singularity policy


def singular_bearing(d: float, l: float, sign: float) -> float:
    """alpha_s = +-acos(-l/d), where cos(alpha_s) = -l/d (d >= l)."""
    return sign * math.acos(-l / d)


@given(alpha=bearings, d=reals(0.01, 5.0), l=lengths, delta=thresholds)
def test_policy_is_exact_outside_damped_inside_and_flags_exactly_the_band(alpha, d, l, delta):
    """Outside the band (|det B| >= delta) the policy *is* B^-1; inside it is
    adj(B) det(B) / delta^2; `engaged` is exactly |det B| < delta; det_b = -(cos a + l/d)."""
    matrix, det, engaged = policy(alpha, d, l, delta)
    assert det == pytest.approx(-(math.cos(alpha) + l / d), rel=0, abs=8 * EPS * (1 + l / d))
    assert engaged == (abs(det) < delta)
    # away from the threshold (by more than det's round-off) the flag agrees with the formula too
    formula = abs(math.cos(alpha) + l / d)
    if abs(formula - delta) > 1e-12 * (1 + l / d):
        assert engaged == (formula < delta)
    adj = adj_b(alpha, d, l)
    if engaged:
        expected = adj * det / delta**2
        np.testing.assert_allclose(matrix, expected, rtol=0, atol=8 * EPS * adj_bound(d, l) / delta)
    else:
        exact = core.b_inverse(alpha, d, l)
        assert exact is not None
        assert np.array_equal(matrix, np.asarray(exact))  # the same formula, bit for bit
        np.testing.assert_allclose(matrix, adj / det, rtol=0, atol=16 * EPS * adj_bound(d, l) * (1 + l / d) / det**2)


@given(d=reals(0.05, 5.0), l=lengths, delta=thresholds, side=st.sampled_from([-1.0, 1.0]), r=reals(-0.01, 0.01))
def test_policy_switches_exactly_at_the_threshold_and_meets_the_exact_inverse(d, l, delta, side, r):
    """Bearings placed at |det B| = delta (1 + r), just inside (r < 0) or just outside
    (r > 0) the band: the flag switches exactly there, and on both sides the matrix is
    within 2 |r| max(1 + l/d, 1/d) / delta of adj(B) / (+-delta), the common value of the
    damped and the exact formula at |det B| = delta (continuity at the band's edge)."""
    target = side * delta * (1.0 + r)  # the det B we aim at: cos alpha = -(det + l/d)
    c = -(target + l / d)
    assume(-1.0 < c < 1.0 and abs(r) > 1e-9)
    alpha = math.acos(c)
    matrix, det, engaged = policy(alpha, d, l, delta)
    assume(abs(abs(det) / delta - (1.0 + r)) < 1e-3 * abs(r))  # the rounding kept r's side
    assert engaged == (r < 0)
    edge = adj_b(alpha, d, l) / math.copysign(delta, det)
    assert np.max(np.abs(matrix - edge)) <= 2.0 * abs(r) * adj_bound(d, l) / delta * (1 + 1e-6)


@given(d=reals(0.12, 5.0), l=lengths, delta=thresholds, sign=st.sampled_from([-1.0, 1.0]), offset=reals(-1.0, 1.0))
def test_policy_is_finite_and_bounded_near_and_on_the_singular_set(d, l, delta, sign, offset):
    """Within 3 delta of alpha_s = +-acos(-l/d) (and on it, offset = 0): finite, bounded
    entrywise by max(1 + l/d, 1/d) / delta (|gain| = |det|/delta^2 < 1/delta inside,
    1/|det| <= 1/delta outside), and ~0 on the set itself."""
    assume(d > l)
    alpha_s = singular_bearing(d, l, sign)
    for alpha in (alpha_s, alpha_s + 3.0 * delta * offset):
        matrix, det, engaged = policy(alpha, d, l, delta)
        assert np.all(np.isfinite(matrix))
        assert np.max(np.abs(matrix)) <= adj_bound(d, l) / delta * (1 + 1e-12)
    matrix, det, engaged = policy(alpha_s, d, l, delta)
    assert engaged
    assert abs(det) <= 16 * EPS * (1 + l / d)  # cos(acos(-l/d)) + l/d, rounded
    # on the set the policy commands (essentially) nothing: |M| <= |adj| |det| / delta^2
    assert np.max(np.abs(matrix)) <= adj_bound(d, l) * abs(det) / delta**2 * (1 + 1e-12)


@given(l=lengths, delta=thresholds)
def test_policy_on_the_singular_point_d_equals_l(l, delta):
    """d = l, alpha = pi: det B = -(cos pi + 1) = 0 exactly; the policy gives a finite,
    zero matrix with the flag set (the exact B^-1 does not exist there)."""
    matrix, det, engaged = policy(PI, l, l, delta)
    assert det == 0.0 and engaged
    assert np.all(np.isfinite(matrix)) and np.max(np.abs(matrix)) == 0.0
    assert core.b_inverse(PI, l, l) is None


@given(d=reals(0.12, 5.0), l=lengths, delta=thresholds, sign=st.sampled_from([-1.0, 1.0]), eps=reals(1e-9, 1.0))
def test_policy_has_no_sign_jump_across_det_b_zero(d, l, delta, sign, eps):
    """Continuity across det B = 0: at alpha_s +- e (e < delta / 10, inside the band) the
    two matrices are both ~0 and differ by at most 2 e max|d adj det / d alpha| / delta^2
    <= 2.5 e max(1 + l/d, 1/d) / delta^2 (the central difference's error is O(e^3): the
    25% covers it), plus the round-off of det (8 eps (1 + l/d)) times |adj| / delta^2 on
    each side. The exact inverse jumps there by ~2 |adj| / (e |sin alpha_s|), at least 10x
    more (e <= delta / 10): checked as a contrast."""
    assume(d > l)
    e = eps * delta / 10.0
    alpha_s = singular_bearing(d, l, sign)
    # the two bearings lie on either side of the set (det changes sign between them)
    assume(abs(math.sin(alpha_s)) * e > 1e-13 and e < PI - abs(alpha_s))
    lo, det_lo, engaged_lo = policy(alpha_s - e, d, l, delta)
    hi, det_hi, engaged_hi = policy(alpha_s + e, d, l, delta)
    assert engaged_lo and engaged_hi
    assert det_lo * det_hi < 0.0
    bound = adj_bound(d, l)
    jump = np.max(np.abs(hi - lo))
    assert jump <= (2.5 * e + 16 * EPS * (1 + l / d)) * bound / delta**2
    exact_lo, exact_hi = core.b_inverse(alpha_s - e, d, l), core.b_inverse(alpha_s + e, d, l)
    assert np.max(np.abs(np.asarray(exact_hi) - np.asarray(exact_lo))) > 10 * jump


@given(
    d=reals(0.12, 5.0),
    l=lengths,
    delta=thresholds,
    sign=st.sampled_from([-1.0, 1.0]),
    offset=reals(-3.0, 3.0),
    step=reals(1e-9, 1e-3),
)
def test_policy_is_lipschitz_across_the_band_and_its_edges(d, l, delta, sign, offset, step):
    """Continuity also where the damped inverse meets the exact one (|det B| = delta):
    for alpha anywhere within 3 delta of alpha_s and a step h, |M(alpha + h) - M(alpha)|
    <= 2 max(1 + l/d, 1/d) h / delta^2 (|adj'| <= the same bound, |gain| <= 1/delta,
    |gain'| <= 1/delta^2, |det'| = |sin| <= 1), plus the round-off of the two matrices
    (det's 8 eps (1 + l/d), times |adj| / delta^2, on each)."""
    assume(d > l)
    alpha = singular_bearing(d, l, sign) + offset * delta
    a, _, _ = policy(alpha, d, l, delta)
    b, _, _ = policy(alpha + step, d, l, delta)
    bound = adj_bound(d, l)
    assert np.max(np.abs(b - a)) <= (2.0 * step + 16 * EPS * (1 + l / d)) * bound / delta**2


# ---------------------------------------------------------------------------- d -> 0


@given(pl=poses, theta_f=headings, l=lengths)
def test_coincident_front_points_raise(pl, theta_f, l):
    """A follower placed so that its front point is the leader's: (d, alpha) is undefined
    and relative_state (and relative_rate) raise CoincidentFrontPointsError."""
    chi = np.asarray(core.front_point(list(pl), l))
    pf = [chi[0] - l * math.cos(theta_f), chi[1] - l * math.sin(theta_f), theta_f]
    with pytest.raises(CoincidentFrontPointsError, match="coincide"):
        core.relative_state(list(pl), pf, l)
    with pytest.raises(CoincidentFrontPointsError):
        core.relative_rate(list(pl), pf, [0.1, 0.2], [0.3, 0.4], l)


@given(alpha=bearings, l=lengths, frac=reals(0.0, 1.0), delta=thresholds)
def test_b_inverse_stays_bounded_as_d_goes_to_zero(alpha, l, frac, delta):
    """For d in [1e-9, l/2]: |d cos a + l| >= l/2, so B^-1 = adj/det is bounded entrywise
    by max(3, 2/l) although B itself grows like 1/d; it tends to [[cos, 0], [-sin/l, 0]]
    with an error of at most 2 d max(1, 1/l^2) (entrywise: d s^2/(dc + l), l d s/(dc + l),
    d s c/(l (dc + l)), d c/(dc + l)). The policy never engages there (|det B| >= l/d - 1
    >= 1 > delta) and equals the exact inverse."""
    d = 1e-9 * (l / 2 / 1e-9) ** frac  # log-uniform over [1e-9, l/2]
    inv = core.b_inverse(alpha, d, l)
    assert inv is not None
    inv = np.asarray(inv)
    assert np.all(np.isfinite(inv))
    assert np.max(np.abs(inv)) <= max(3.0, 2.0 / l) * (1 + 1e-12)
    limit = np.array([[math.cos(alpha), 0.0], [-math.sin(alpha) / l, 0.0]])
    assert np.max(np.abs(inv - limit)) <= 2.0 * d * max(1.0, 1.0 / l**2) * (1 + 1e-9) + 16 * EPS / l
    matrix, det, engaged = policy(alpha, d, l, delta)
    assert not engaged and np.array_equal(matrix, inv)


# ------------------------------------------------------------------------- wrap_angle


@given(a=st.one_of(reals(-1e6, 1e6), st.sampled_from([PI, -PI, 3 * PI, -3 * PI, TAU, 0.0, -0.0])))
def test_wrap_angle_range_and_whole_turns(a):
    """wrap(a) in (-pi, pi] and a - wrap(a) a whole number of turns: the core reduces by
    rem_euclid against the float 2 pi, so a - wrap(a) = n (2 pi) up to the rounding of one
    subtraction and one product: <= 4 eps (|a| + pi). Angles in range come back unchanged."""
    w = core.wrap_angle(a)
    assert -PI < w <= PI
    n = round((a - w) / TAU)
    assert abs((a - w) - n * TAU) <= 4 * EPS * (abs(a) + PI)
    if -PI < a <= PI:
        assert w == a


def test_wrap_angle_boundaries():
    assert core.wrap_angle(PI) == PI
    assert core.wrap_angle(-PI) == PI
    assert core.wrap_angle(3 * PI) == pytest.approx(PI)
    assert core.wrap_angle(-PI - 1e-12) == pytest.approx(PI - 1e-12, abs=1e-15)
