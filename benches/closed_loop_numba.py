"""The ideal closed loop as numba kernels, for the side-by-side benchmark (benches/compare.py).

(c) :func:`simulate_numba`: one run, an @njit kernel, full record;
(d) :func:`final_states_numba_batch`: R independent runs, an @njit(parallel=True) kernel
    with prange over runs, final states only.

Both share one scalar kernel, :func:`_run`, so (c) and (d) cannot drift apart. numba is
an optional benchmark extra: importing this module without it raises ImportError.
Strict IEEE semantics (no fastmath), so the kernels agree with the numpy versions to
round-off.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from closed_loop_numpy import loop_constants

# Layout of the constants vector `c` passed to the kernels (globals are compile-time
# constants in numba).
L, TS, SUBSTEPS, D_STAR, ALPHA_STAR, CX, CY, RADIUS, OMEGA = range(9)
BL1, BL2, LL1, LL2, ML1, ML2 = range(9, 15)
BF1, BF2, LF1, LF2, MF1, MF2 = range(15, 21)
N_CONSTANTS = 21

# Layout of one record row: (name, width), in column order.
COLUMNS = (
    ("t", 1),
    ("leader", 3),
    ("follower", 3),
    ("reference", 2),
    ("leader_front", 2),
    ("follower_front", 2),
    ("d", 1),
    ("alpha", 1),
    ("e_leader", 2),
    ("e_eta", 2),
    ("u_leader", 2),
    ("u_follower", 2),
    ("sigma_leader", 2),
    ("sigma_follower", 2),
    ("nu_leader", 2),
    ("nu_follower", 2),
    ("det_b", 1),
)
N_COLUMNS = sum(width for _, width in COLUMNS)


def _pack(params: dict):
    """(constants vector, leader pose, follower pose, n) for the kernels."""
    c = loop_constants(params)
    vec = np.empty(N_CONSTANTS)
    vec[[L, TS, SUBSTEPS, D_STAR, ALPHA_STAR]] = c.l, c.ts, c.substeps, c.d_star, c.alpha_star
    vec[[CX, CY, RADIUS, OMEGA]] = c.center[0], c.center[1], c.radius, c.omega
    vec[BL1 : ML2 + 1] = np.concatenate([c.beta_l, c.lam_l, c.m_l])
    vec[BF1 : MF2 + 1] = np.concatenate([c.beta_f, c.lam_f, c.m_f])
    return vec, c.pose_l.copy(), c.pose_f.copy(), c.n


@njit(cache=False)
def _wrap(a):
    """(-pi, pi]; Python's float % (which numba follows) returns values in [0, 2 pi)."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@njit(cache=False)
def _sign(x):
    """sign with sign(0) = 0."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(cache=False)
def _rk4(x, y, th, v, w, h):
    """One RK4 step of eq. (1), (v, w) held; the rate depends on theta only."""
    k1x, k1y, k1t = v * math.cos(th), v * math.sin(th), w
    th2 = th + 0.5 * h * k1t
    k2x, k2y, k2t = v * math.cos(th2), v * math.sin(th2), w
    th3 = th + 0.5 * h * k2t
    k3x, k3y, k3t = v * math.cos(th3), v * math.sin(th3), w
    th4 = th + h * k3t
    k4x, k4y, k4t = v * math.cos(th4), v * math.sin(th4), w
    return (
        x + (h / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
        y + (h / 6.0) * (k1y + 2.0 * k2y + 2.0 * k3y + k4y),
        th + (h / 6.0) * (k1t + 2.0 * k2t + 2.0 * k3t + k4t),
    )


@njit(cache=False)
def _run(c, pose_l, pose_f, n, rec, record):
    """One run of n samples in docs/model.md's order; returns the final poses (6 floats).

    With `record` true, row k of `rec` (n, N_COLUMNS) receives sample k (see COLUMNS).
    """
    l, ts = c[L], c[TS]
    substeps = int(c[SUBSTEPS])
    h = ts / substeps
    xl, yl, thl = pose_l[0], pose_l[1], pose_l[2]
    xf, yf, thf = pose_f[0], pose_f[1], pose_f[2]
    zl1 = zl2 = nul1 = nul2 = zf1 = zf2 = nuf1 = nuf2 = 0.0
    for k in range(n):
        t = k * ts
        # 1. front points, relative state, errors
        cl, sl, cf, sf = math.cos(thl), math.sin(thl), math.cos(thf), math.sin(thf)
        chi_lx, chi_ly = xl + l * cl, yl + l * sl  # (3)
        chi_fx, chi_fy = xf + l * cf, yf + l * sf  # (3)
        dx, dy = chi_lx - chi_fx, chi_ly - chi_fy  # (7)
        d = math.hypot(dx, dy)  # (7)
        alpha = _wrap(thf - math.atan2(dy, dx))  # (8)
        ref_x = c[CX] + c[RADIUS] * math.cos(c[OMEGA] * t)
        ref_y = c[CY] + c[RADIUS] * math.sin(c[OMEGA] * t)
        el1, el2 = chi_lx - ref_x, chi_ly - ref_y
        ef1, ef2 = d - c[D_STAR], _wrap(alpha - c[ALPHA_STAR])
        # 2. sliding variables, inputs
        sl1, sl2 = el1 + c[BL1] * zl1, el2 + c[BL2] * zl2
        sf1, sf2 = ef1 + c[BF1] * zf1, ef2 + c[BF2] * zf2
        rl1, rl2 = c[LL1] * sl1 + nul1, c[LL2] * sl2 + nul2
        vl = -(cl * rl1 + sl * rl2)  # -A_l^-1 r, A_l^-1 = [[c, s], [-s/l, c/l]] (5)
        wl = -(-sl * rl1 + cl * rl2) / l
        ca, sa = math.cos(alpha), math.sin(alpha)
        det_b = -(ca + l / d)  # (13)
        rf1, rf2 = c[LF1] * sf1 + nuf1, c[LF2] * sf2 + nuf2
        vf = ((-1.0 - (l / d) * ca) * rf1 + l * sa * rf2) / det_b  # B^-1 r (13)
        wf = ((sa / d) * rf1 + ca * rf2) / det_b
        if record:
            row = rec[k]
            row[0] = t
            row[1], row[2], row[3], row[4], row[5], row[6] = xl, yl, thl, xf, yf, thf
            row[7], row[8], row[9], row[10], row[11], row[12] = ref_x, ref_y, chi_lx, chi_ly, chi_fx, chi_fy
            row[13], row[14] = d, alpha
            row[15], row[16], row[17], row[18] = el1, el2, ef1, ef2
            row[19], row[20], row[21], row[22] = vl, wl, vf, wf
            row[23], row[24], row[25], row[26] = sl1, sl2, sf1, sf2
            row[27], row[28], row[29], row[30] = nul1, nul2, nuf1, nuf2
            row[31] = det_b
        # 3. discrete integrators (values at k were used above)
        zl1 += ts * el1
        zl2 += ts * el2
        zf1 += ts * ef1
        zf2 += ts * ef2
        nul1 += ts * c[ML1] * _sign(sl1)
        nul2 += ts * c[ML2] * _sign(sl2)
        nuf1 += ts * c[MF1] * _sign(sf1)
        nuf2 += ts * c[MF2] * _sign(sf2)
        # 4. plant, u_k held; not advanced past the last sample
        if k < n - 1:
            for _ in range(substeps):
                xl, yl, thl = _rk4(xl, yl, thl, vl, wl, h)
                xf, yf, thf = _rk4(xf, yf, thf, vf, wf, h)
    return xl, yl, thl, xf, yf, thf


@njit(parallel=True, cache=False)
def _batch(c, pose_l, poses_f, n):
    """R independent runs (one per row of poses_f), prange over runs; (R, 6) final poses."""
    runs = poses_f.shape[0]
    out = np.empty((runs, 6))
    no_record = np.empty((0, N_COLUMNS))
    for r in prange(runs):
        xl, yl, thl, xf, yf, thf = _run(c, pose_l, poses_f[r], n, no_record, False)
        out[r, 0], out[r, 1], out[r, 2] = xl, yl, thl
        out[r, 3], out[r, 4], out[r, 5] = xf, yf, thf
    return out


def simulate_numba(params: dict) -> dict[str, np.ndarray]:
    """(c): the whole record of one run, same keys and row semantics as the reference."""
    c, pose_l, pose_f, n = _pack(params)
    rec = np.empty((n, N_COLUMNS))
    _run(c, pose_l, pose_f, n, rec, True)
    out, col = {}, 0
    for name, width in COLUMNS:
        out[name] = rec[:, col] if width == 1 else rec[:, col : col + width]
        col += width
    return out


def final_states_numba_batch(params: dict, follower_x_offsets) -> tuple[np.ndarray, np.ndarray]:
    """(d): final (leader, follower) poses, each (R, 3); run r shifts the follower's x."""
    c, pose_l, pose_f, n = _pack(params)
    poses_f = np.tile(pose_f, (len(follower_x_offsets), 1))
    poses_f[:, 0] += np.asarray(follower_x_offsets, dtype=float)
    out = _batch(c, pose_l, poses_f, n)
    return out[:, :3], out[:, 3:]
