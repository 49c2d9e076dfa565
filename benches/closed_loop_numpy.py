"""The ideal closed loop in plain numpy, for the side-by-side benchmark (benches/compare.py).

Two implementations of docs/model.md's sample order (kinematic plant, exact sensing, no
disturbance, circle reference):

(a) :func:`simulate_numpy_loop`: one run, one Python iteration per sample, numpy
    scalar/array operations inside, full record;
(b) :func:`final_states_numpy_batch`: R independent runs at once, every state variable an
    array of shape (R,), one Python iteration per sample, final states only.

They use the closed-form inverses of A_l and B (docs/model.md) rather than a generic 2x2
inverse, so they also differ in round-off from tests/reference_model.py, which is the
point of having them cross-check each other. The numba kernels (c), (d) are in
benches/closed_loop_numba.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class LoopConstants:
    """Everything the ideal loop reads from a scenario, as plain floats/arrays."""

    l: float
    ts: float
    substeps: int
    n: int  # samples k = 0 .. n-1
    d_star: float
    alpha_star: float  # wrapped
    center: np.ndarray  # (2,)
    radius: float
    omega: float
    beta_l: np.ndarray  # (2,) each
    lam_l: np.ndarray
    m_l: np.ndarray
    beta_f: np.ndarray
    lam_f: np.ndarray
    m_f: np.ndarray
    pose_l: np.ndarray  # (3,) initial poses
    pose_f: np.ndarray


def wrap(angle):
    """Wrap to (-pi, pi] (the same form as tests/reference_model.py)."""
    return np.pi - np.mod(np.pi - angle, TWO_PI)


def loop_constants(params: dict) -> LoopConstants:
    """Read a complete nested scenario dict (docs/scenario.md) for the ideal circle case."""
    ref = params["reference"]
    if ref["kind"] != "circle":
        raise ValueError("the benchmark kernels implement the circle reference only")
    ts = float(params["sim"]["ts"])

    def vec(section, key):
        return np.asarray(params[section][key], dtype=float)

    return LoopConstants(
        l=float(params["robot"]["l"]),
        ts=ts,
        substeps=int(params["sim"]["substeps"]),
        n=int(round(params["sim"]["t_final"] / ts)) + 1,
        d_star=float(params["formation"]["d_star"]),
        alpha_star=float(wrap(params["formation"]["alpha_star"])),
        center=vec("reference", "center"),
        radius=float(ref["radius"]),
        omega=float(ref["omega"]),
        beta_l=vec("leader", "beta"),
        lam_l=vec("leader", "lambda"),
        m_l=vec("leader", "m"),
        beta_f=vec("follower", "beta"),
        lam_f=vec("follower", "lambda"),
        m_f=vec("follower", "m"),
        pose_l=vec("leader", "pose"),
        pose_f=vec("follower", "pose"),
    )


# --------------------------------------------------------------------------------------
# (a) one run, plain numpy per-sample loop, full record
# --------------------------------------------------------------------------------------

RECORD_2 = (
    "reference",
    "leader_front",
    "follower_front",
    "e_leader",
    "e_eta",
    "u_leader",
    "u_follower",
    "sigma_leader",
    "sigma_follower",
    "nu_leader",
    "nu_follower",
)


def _rates(poses: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Eq. (1) for both robots at once: poses (2, 3) rows (leader, follower)."""
    th = poses[:, 2]
    return np.stack([v * np.cos(th), v * np.sin(th), w], axis=1)


def simulate_numpy_loop(params: dict) -> dict[str, np.ndarray]:
    """(a): the whole record of one run (same keys and row semantics as the reference)."""
    c = loop_constants(params)
    l, ts, n = c.l, c.ts, c.n
    h = ts / c.substeps
    poses = np.stack([c.pose_l, c.pose_f])  # (2, 3): leader, follower
    z_l, nu_l, z_f, nu_f = np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)

    rec = {
        "t": np.arange(n) * ts,
        "d": np.empty(n),
        "alpha": np.empty(n),
        "det_b": np.empty(n),
        "leader": np.empty((n, 3)),
        "follower": np.empty((n, 3)),
    }
    rec.update({key: np.empty((n, 2)) for key in RECORD_2})

    for k in range(n):
        t = rec["t"][k]
        cos_th, sin_th = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        chi = poses[:, :2] + l * np.stack([cos_th, sin_th], axis=1)  # (3), both robots
        delta = chi[0] - chi[1]  # (7)
        d = np.hypot(delta[0], delta[1])  # (7)
        alpha = wrap(poses[1, 2] - np.arctan2(delta[1], delta[0]))  # (8)
        chi_ref = c.center + c.radius * np.array([np.cos(c.omega * t), np.sin(c.omega * t)])
        e_l = chi[0] - chi_ref
        e_eta = np.array([d - c.d_star, wrap(alpha - c.alpha_star)])

        sigma_l = e_l + c.beta_l * z_l
        sigma_f = e_eta + c.beta_f * z_f
        # Leader: u_L = -A_l^-1 (Lambda_L sigma_L + nu_L), A_l^-1 = [[c, s], [-s/l, c/l]] (5).
        r_l = c.lam_l * sigma_l + nu_l
        u_l = -np.array([cos_th[0] * r_l[0] + sin_th[0] * r_l[1], (-sin_th[0] * r_l[0] + cos_th[0] * r_l[1]) / l])
        # Follower: u_F = B^-1 (Lambda_F sigma_F + nu_F), closed-form B^-1 of (13).
        ca, sa = np.cos(alpha), np.sin(alpha)
        det_b = -(ca + l / d)
        r_f = c.lam_f * sigma_f + nu_f
        u_f = np.array([(-1.0 - (l / d) * ca) * r_f[0] + l * sa * r_f[1], (sa / d) * r_f[0] + ca * r_f[1]]) / det_b

        rec["leader"][k], rec["follower"][k] = poses[0], poses[1]
        rec["reference"][k], rec["leader_front"][k], rec["follower_front"][k] = chi_ref, chi[0], chi[1]
        rec["d"][k], rec["alpha"][k], rec["det_b"][k] = d, alpha, det_b
        rec["e_leader"][k], rec["e_eta"][k] = e_l, e_eta
        rec["u_leader"][k], rec["u_follower"][k] = u_l, u_f
        rec["sigma_leader"][k], rec["sigma_follower"][k] = sigma_l, sigma_f
        rec["nu_leader"][k], rec["nu_follower"][k] = nu_l, nu_f

        z_l = z_l + ts * e_l
        z_f = z_f + ts * e_eta
        nu_l = nu_l + ts * c.m_l * np.sign(sigma_l)
        nu_f = nu_f + ts * c.m_f * np.sign(sigma_f)

        if k < n - 1:  # RK4 with u_k held; the last sample's input is never applied
            v = np.array([u_l[0], u_f[0]])
            w = np.array([u_l[1], u_f[1]])
            for _ in range(c.substeps):
                k1 = _rates(poses, v, w)
                k2 = _rates(poses + 0.5 * h * k1, v, w)
                k3 = _rates(poses + 0.5 * h * k2, v, w)
                k4 = _rates(poses + h * k3, v, w)
                poses = poses + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return rec


# --------------------------------------------------------------------------------------
# (b) R runs at once, numpy vectorised over runs, final states only
# --------------------------------------------------------------------------------------


def _rk4_batch(x, y, th, v, w, h):
    """One RK4 step of eq. (1) for (R,) arrays with (v, w) held.

    The unicycle's rate depends on theta only, so the stages need only the staged theta.
    """
    k1x, k1y, k1t = v * np.cos(th), v * np.sin(th), w
    th2 = th + 0.5 * h * k1t
    k2x, k2y, k2t = v * np.cos(th2), v * np.sin(th2), w
    th3 = th + 0.5 * h * k2t
    k3x, k3y, k3t = v * np.cos(th3), v * np.sin(th3), w
    th4 = th + h * k3t
    k4x, k4y, k4t = v * np.cos(th4), v * np.sin(th4), w
    return (
        x + (h / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
        y + (h / 6.0) * (k1y + 2.0 * k2y + 2.0 * k3y + k4y),
        th + (h / 6.0) * (k1t + 2.0 * k2t + 2.0 * k3t + k4t),
    )


def final_states_numpy_batch(params: dict, follower_x_offsets) -> tuple[np.ndarray, np.ndarray]:
    """(b): final (leader, follower) poses, each (R, 3), of R runs.

    Run r starts the follower at the scenario's pose shifted by follower_x_offsets[r]
    in x; every run is simulated in full (the leader too), independently.
    """
    c = loop_constants(params)
    l, ts, n = c.l, c.ts, c.n
    h = ts / c.substeps
    offsets = np.asarray(follower_x_offsets, dtype=float)
    ones = np.ones_like(offsets)
    xl, yl, thl = c.pose_l[0] * ones, c.pose_l[1] * ones, c.pose_l[2] * ones
    xf, yf, thf = c.pose_f[0] + offsets, c.pose_f[1] * ones, c.pose_f[2] * ones
    zeros = np.zeros_like(offsets)
    zl1, zl2, nul1, nul2 = zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy()
    zf1, zf2, nuf1, nuf2 = zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy()
    (bl1, bl2), (ll1, ll2), (ml1, ml2) = c.beta_l, c.lam_l, c.m_l
    (bf1, bf2), (lf1, lf2), (mf1, mf2) = c.beta_f, c.lam_f, c.m_f

    for k in range(n):
        t = k * ts
        cl, sl, cf, sf = np.cos(thl), np.sin(thl), np.cos(thf), np.sin(thf)
        chi_lx, chi_ly = xl + l * cl, yl + l * sl  # (3)
        dx, dy = chi_lx - (xf + l * cf), chi_ly - (yf + l * sf)  # (7)
        d = np.hypot(dx, dy)  # (7)
        alpha = wrap(thf - np.arctan2(dy, dx))  # (8)
        el1 = chi_lx - (c.center[0] + c.radius * np.cos(c.omega * t))
        el2 = chi_ly - (c.center[1] + c.radius * np.sin(c.omega * t))
        ef1, ef2 = d - c.d_star, wrap(alpha - c.alpha_star)

        sl1, sl2 = el1 + bl1 * zl1, el2 + bl2 * zl2
        sf1, sf2 = ef1 + bf1 * zf1, ef2 + bf2 * zf2
        rl1, rl2 = ll1 * sl1 + nul1, ll2 * sl2 + nul2
        vl, wl = -(cl * rl1 + sl * rl2), -(-sl * rl1 + cl * rl2) / l  # -A_l^-1 r (5)
        ca, sa = np.cos(alpha), np.sin(alpha)
        det_b = -(ca + l / d)  # (13)
        rf1, rf2 = lf1 * sf1 + nuf1, lf2 * sf2 + nuf2
        vf = ((-1.0 - (l / d) * ca) * rf1 + l * sa * rf2) / det_b  # B^-1 r (13)
        wf = ((sa / d) * rf1 + ca * rf2) / det_b

        zl1, zl2, zf1, zf2 = zl1 + ts * el1, zl2 + ts * el2, zf1 + ts * ef1, zf2 + ts * ef2
        nul1, nul2 = nul1 + ts * ml1 * np.sign(sl1), nul2 + ts * ml2 * np.sign(sl2)
        nuf1, nuf2 = nuf1 + ts * mf1 * np.sign(sf1), nuf2 + ts * mf2 * np.sign(sf2)

        if k < n - 1:
            for _ in range(c.substeps):
                xl, yl, thl = _rk4_batch(xl, yl, thl, vl, wl, h)
                xf, yf, thf = _rk4_batch(xf, yf, thf, vf, wf, h)
    return np.stack([xl, yl, thl], axis=1), np.stack([xf, yf, thf], axis=1)
