"""An independent, plain-numpy implementation of the paper's closed loop.

The test suite uses this module as "an independent implementation of the same order":
``lfsmc`` must reproduce it to round-off for the ideal case (kinematic plant, exact
sensing, no disturbance). It is written to be read, not to be fast: one sample at a
time, float64 throughout, the equations of ``docs/model.md`` (the paper's numbers in the
comments) and its sampled-data order, step by step.

Conventions (the same as docs/model.md and docs/scenario.md):

* poses are (x, y, theta) of the axle midpoint; theta is kept UNWRAPPED, as integrated;
* every angle that enters a controller is wrapped to (-pi, pi] by :func:`wrap`;
* ``sign(0) = 0`` (``np.sign``); the integrators start at ``z_0 = nu_0 = 0``;
* the inverses are the exact ones (``np.linalg.inv``): no singularity handling, so the
  follower law is only meaningful away from the set where det B = 0.
"""

from __future__ import annotations

import copy

import numpy as np

__all__ = [
    "PAPER",
    "wrap",
    "front_point",
    "relative_state",
    "matrix_a_l",
    "matrix_a",
    "matrix_b",
    "relative_rate",
    "unicycle_rate",
    "rk4_step",
    "reference_point",
    "paper_params",
    "simulate_reference",
    "simulate_reference_tree",
]

#: The ideal "paper" scenario: the defaults of docs/scenario.md for the sections that
#: matter to the kinematic, exactly-sensed, undisturbed closed loop.
PAPER: dict[str, dict] = {
    "robot": {"l": 0.11, "wheel_radius": 0.03, "wheelbase": 0.2, "body_radius": 0.1, "input_delay": 0.0},
    "reference": {"kind": "circle", "radius": 0.5, "center": [0.0, 0.0], "omega": 0.2},
    "formation": {"d_star": 0.3, "alpha_star": np.pi / 2},
    "leader": {
        "pose": [0.5, -0.2, np.pi / 2],
        "beta": [4.0, 3.0],
        "lambda": [4.0, 3.0],
        "m": [0.01, 0.01],
        "law": "paper",
        "speed_margin": 0.9,  # only the law variants use it (docs/robustness.md)
        "controller": "paper",
        "k1": [1.0, 1.0],
        "k2": [1.0, 1.0],
        "k": [1.0, 1.0],
        "k_sw": [0.1, 0.1],
        "boundary_layer": [0.01, 0.01],
        "feedforward": False,
        "safety": "auto",
    },
    "follower": {
        "pose": [0.1, -0.4, np.pi / 2],
        "beta": [2.0, 3.0],
        "lambda": [2.0, 3.0],
        "m": [0.01, 0.01],
        "law": "paper",
        "singular_threshold": 0.05,
        "speed_margin": 0.9,
        "controller": "paper",
        "k1": [1.0, 1.0],
        "k2": [1.0, 1.0],
        "k": [1.0, 1.0],
        "k_sw": [0.1, 0.1],
        "boundary_layer": [0.01, 0.01],
        "feedforward": False,
        "safety": "auto",
    },
    "sim": {"ts": 0.005, "substeps": 1, "t_final": 60.0, "seed": 0},
    # the delays of docs/model.md ("Latency and links"): this model has the deterministic
    # ones (latencies, the link's rate, hold or extrapolate), not the random ones
    "measurement": {"latency": 0.0},
    "link": {"latency": 0.0, "rate": 0.0, "predict": "hold"},
    # a follower's onboard sensor (docs/model.md, "Onboard sensing"): its deterministic part
    "sensor": {
        "kind": "mocap",
        "axis": 0.0,
        "fov": 2 * np.pi,
        "max_range": 0.0,
        "rate": 0.0,
        "latency": 0.0,
        "estimator": "none",
        "ekf_range_sd": 0.005,
        "ekf_bearing_sd": 0.01,
        "ekf_process_sd": [0.05, 0.2],
    },  # fmt: skip
}

# Keys this model ignores because, at their defaults, they do not change the ideal loop;
# any non-default value there is refused rather than silently ignored.
_IDEAL_ONLY = {
    "measurement": {
        "position_resolution": 0.0,
        "heading_resolution": 0.0,
        "position_noise": 0.0,
        "heading_noise": 0.0,
    },
    "link": {"jitter": 0.0, "loss": 0.0, "p_good_bad": 0.0, "p_bad_good": 1.0, "loss_bad": 1.0},
    "sensor": {"range_noise": 0.0, "bearing_noise": 0.0, "dropout": 0.0},
}


def paper_params(**overrides: dict) -> dict:
    """A deep copy of :data:`PAPER`, with ``section={key: value}`` overrides merged in."""
    params = copy.deepcopy(PAPER)
    for section, values in overrides.items():
        params[section].update(values)
    return params


def _merged(params: dict) -> dict:
    """``params`` on top of the paper defaults; refuse what this ideal model cannot do."""
    merged = copy.deepcopy(PAPER)
    merged["own"] = {}  # the robots' own tables of [measurement] and [link]: section -> name -> keys
    for section, values in params.items():
        if section in ("measurement", "link", "sensor") and isinstance(values, dict):
            own = {name: table for name, table in values.items() if isinstance(table, dict)}
            values = {k: v for k, v in values.items() if k not in own}
            for name, table in own.items():
                checked = _merged({section: table})[section]  # the section's checks, on its keys
                merged["own"].setdefault(section, {})[name] = {k: checked[k] for k in table if k in checked}
        ideal_only = _IDEAL_ONLY.get(section, {})
        for key, value in values.items() if section in ideal_only else ():
            if key in ideal_only and ideal_only[key] != value:
                raise ValueError(f"reference model is ideal only: [{section}] {key} = {value!r}")
        values = {k: v for k, v in values.items() if k not in ideal_only} if isinstance(values, dict) else values
        if section in merged:
            unknown = set(values) - set(merged[section])
            if unknown:
                raise ValueError(f"unknown keys in [{section}]: {sorted(unknown)}")
            merged[section].update(values)
        elif section == "plant":
            # Only the kind matters: the wheel-level keys have no effect on the kinematic
            # plant, so any values there (a full scenario's to_dict() has them) are ignored.
            if values.get("kind", "kinematic") != "kinematic":
                raise ValueError(f"reference model is ideal only: [plant] kind = {values['kind']!r}")
        elif section == "disturbance":
            for robot, dist in values.items():
                if dist.get("kind", "none") != "none":
                    raise ValueError(f"reference model has no disturbance: [disturbance.{robot}]")
        elif section in ("metrics", "robots", "safety"):
            # metrics judge a run afterwards; robots are simulate_reference_tree's; [safety]
            # is the filter's, off with the paper's law unless a robot says "on" (refused)
            pass
        else:
            raise ValueError(f"unknown section [{section}]")
    for robot in ("leader", "follower"):
        if merged[robot]["law"] != "paper":
            raise ValueError(f"reference model implements the paper's law only ({robot})")
        if merged[robot]["safety"] == "on":
            raise ValueError(f"reference model has no safety filter ({robot})")
    if merged["reference"]["kind"] not in ("circle", "figure-eight"):
        raise ValueError(f"unknown reference kind {merged['reference']['kind']!r}")
    return merged


def wrap(angle):
    """Wrap to (-pi, pi]: ``pi - mod(pi - a, 2 pi)``.

    ``np.mod`` returns values in [0, 2 pi), so the result lies in (-pi, pi]; +pi maps to
    +pi and -pi to +pi. (Only for ``pi - a`` a few ulps below a multiple of 2 pi can
    ``np.mod`` round up to exactly 2 pi and give -pi; that is harmless for the tests.)
    """
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def front_point(pose, l: float) -> np.ndarray:
    """Eq. (3): chi = (x + l cos theta, y + l sin theta)."""
    x, y, theta = pose
    return np.array([x + l * np.cos(theta), y + l * np.sin(theta)])


def relative_state(chi_leader, chi_follower, theta_follower: float) -> tuple[float, float]:
    """Eqs. (7)-(8): d = |chi_L - chi_F|, alpha = wrap(theta_F - atan2(dy, dx))."""
    dx, dy = np.asarray(chi_leader) - np.asarray(chi_follower)  # (7)
    d = np.hypot(dx, dy)  # (7)
    alpha = wrap(theta_follower - np.arctan2(dy, dx))  # (8)
    return float(d), float(alpha)


def matrix_a_l(theta: float, l: float) -> np.ndarray:
    """Eq. (5): A_l(theta), with chi' = A_l u (eq. 4); det A_l = l."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -l * s], [s, l * c]])


def matrix_a(phi: float, d: float, l: float) -> np.ndarray:
    """Eq. (13), corrected: the leader's input matrix A(phi, d) in eta' = A u_L - B u_F."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -l * s], [-s / d, -(l / d) * c]])


def matrix_b(alpha: float, d: float, l: float) -> np.ndarray:
    """Eq. (13): the follower's input matrix B(alpha, d); det B = -(cos alpha + l/d)."""
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[c, -l * s], [-s / d, -1.0 - (l / d) * c]])


def relative_rate(leader_pose, follower_pose, u_leader, u_follower, l: float) -> np.ndarray:
    """Eq. (13): eta' = (d', alpha') = A(phi, d) u_L - B(alpha, d) u_F.

    phi = alpha - theta_F + theta_L; it enters only through cos/sin, so wrapping alpha
    (or not) does not matter here.
    """
    chi_l = front_point(leader_pose, l)
    chi_f = front_point(follower_pose, l)
    d, alpha = relative_state(chi_l, chi_f, follower_pose[2])
    phi = alpha - follower_pose[2] + leader_pose[2]
    return matrix_a(phi, d, l) @ np.asarray(u_leader) - matrix_b(alpha, d, l) @ np.asarray(u_follower)


def unicycle_rate(pose: np.ndarray, u) -> np.ndarray:
    """Eq. (1): (x', y', theta') = (v cos theta, v sin theta, omega)."""
    v, omega = u
    return np.array([v * np.cos(pose[2]), v * np.sin(pose[2]), omega])


def rk4_step(pose: np.ndarray, u, h: float) -> np.ndarray:
    """One classical RK4 step of eq. (1) with the input u held (zero-order hold)."""
    k1 = unicycle_rate(pose, u)
    k2 = unicycle_rate(pose + 0.5 * h * k1, u)
    k3 = unicycle_rate(pose + 0.5 * h * k2, u)
    k4 = unicycle_rate(pose + h * k3, u)
    return pose + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def reference_velocity(reference: dict, t: float) -> np.ndarray:
    """chi*'(t), the derivative of :func:`reference_point`."""
    r, w = reference["radius"], reference["omega"]
    c, s = np.cos(w * t), np.sin(w * t)
    if reference["kind"] == "circle":
        return r * w * np.array([-s, c])
    return r * w * np.array([c, c * c - s * s])


def virtual_input(robot: dict, s: np.ndarray, z: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, w) of a robot's controller family (docs/comparison.md) on its error s, from
    the integrators' values at k; z and nu are the paper's, nu is the super-twisting's v."""
    kind = robot["controller"]
    g = {key: np.asarray(robot[key], dtype=float) for key in ("beta", "lambda", "k1", "k", "k_sw", "boundary_layer")}
    if kind == "paper":
        sigma = s + g["beta"] * z
        return sigma, g["lambda"] * sigma + nu
    if kind == "super-twisting":
        return s, g["k1"] * np.sqrt(np.abs(s)) * np.sign(s) + nu
    if kind == "first-order-smc":
        return s, g["k"] * s + g["k_sw"] * np.clip(s / g["boundary_layer"], -1.0, 1.0)
    if kind == "proportional":
        return s, g["k"] * s
    raise ValueError(f"unknown controller {kind!r}")


def advance_integrators(robot: dict, s, sigma, z, nu, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """z_{k+1}, nu_{k+1}: the paper's z + Ts e and nu + Ts M sign(sigma); the
    super-twisting's v + Ts k2 sign(s); the others have none."""
    kind = robot["controller"]
    if kind == "paper":
        return z + ts * s, nu + ts * np.asarray(robot["m"], dtype=float) * np.sign(sigma)
    if kind == "super-twisting":
        return z, nu + ts * np.asarray(robot["k2"], dtype=float) * np.sign(sigma)
    return z, nu


def reference_point(reference: dict, t: float) -> np.ndarray:
    """chi*(t) of docs/scenario.md (circle, or lemniscate of Gerono for "figure-eight")."""
    center = np.asarray(reference["center"], dtype=float)
    r, w = reference["radius"], reference["omega"]
    if reference["kind"] == "circle":
        return center + r * np.array([np.cos(w * t), np.sin(w * t)])
    return center + r * np.array([np.sin(w * t), np.sin(w * t) * np.cos(w * t)])


def samples_of(seconds: float, ts: float) -> int:
    """A delay [s] as whole samples (the scenario's rules make it whole)."""
    return int(round(seconds / ts))


def delayed(history: list, k: int, n: int, before):
    """The value of sample k - n of ``history`` (one entry a sample, up to k), ``before`` at
    samples k < n."""
    return history[k - n] if k >= n else before


def received_leader_input(p: dict, sent: list, k: int) -> np.ndarray:
    """u_L as a follower knows it at sample k over ``[link]`` (latency m, a message every
    r-th sample): the newest message sent at a multiple of r at or before k - m, held, or
    extrapolated through the two newest; zero before the first. ``sent`` holds the
    leader's applied inputs of samples 0 .. k."""
    ts = float(p["sim"]["ts"])
    m = samples_of(p["link"]["latency"], ts)
    rate = float(p["link"]["rate"])
    r = 1 if rate == 0.0 else int(round(1.0 / (rate * ts)))
    if k < m:
        return np.zeros(2)
    a = (k - m) // r * r  # the newest sending sample that has arrived
    if p["link"]["predict"] == "extrapolate" and a >= r:
        b = a - r
        return sent[a] + (k - a) / (a - b) * (sent[a] - sent[b])
    return sent[a]


def message_arrives(p: dict, k: int) -> bool:
    """Whether a message of the leader arrives at sample k over a ``[link]`` without loss or
    jitter: one sent at a multiple of r, m samples earlier."""
    ts = float(p["sim"]["ts"])
    m = samples_of(p["link"]["latency"], ts)
    rate = float(p["link"]["rate"])
    r = 1 if rate == 0.0 else int(round(1.0 / (rate * ts)))
    return k >= m and (k - m) % r == 0


class OnboardSensor:
    """A follower's range-bearing sensor without noise or dropout: at every r-th sample it
    measures the true (d, alpha) where the leader is in view (|wrap(alpha - axis)| <=
    fov / 2, d <= max_range unless 0); a measurement reaches the law m samples later; the
    law holds the newest that has arrived, (d*, alpha*) before the first."""

    def __init__(self, sensor: dict, ts: float, target: tuple[float, float]) -> None:
        self.sensor, self.held = sensor, target
        rate = float(sensor["rate"])
        self.r = 1 if rate == 0.0 else int(round(1.0 / (rate * ts)))
        self.m = samples_of(sensor["latency"], ts)
        self.taken: dict[int, tuple[float, float]] = {}  # sample -> (d, alpha) measured then

    def in_view(self, d: float, alpha: float) -> bool:
        s = self.sensor
        whole = s["fov"] >= 2 * np.pi
        return (whole or abs(wrap(alpha - s["axis"])) <= s["fov"] / 2) and (s["max_range"] == 0 or d <= s["max_range"])

    def read(self, k: int, d: float, alpha: float) -> tuple[float, float, bool]:
        """(d, alpha) the law uses at sample k, and whether a measurement arrived then."""
        if k % self.r == 0 and self.in_view(d, alpha):
            self.taken[k] = (d, alpha)
        fresh = k - self.m in self.taken  # what was measured m samples ago arrives now
        if fresh:
            self.held = self.taken.pop(k - self.m)
        return self.held[0], self.held[1], fresh


class OnboardEkf:
    """docs/model.md's extended Kalman filter on (d, alpha), written from its equations: the
    posterior of the newest measurement, (sample, mean, covariance); at a measurement of
    sample s it is carried to s through the motions recorded since (mean and covariance) and
    updated; the estimate at sample k is its mean carried on to k."""

    def __init__(self, sensor: dict, ts: float, l: float, target: tuple[float, float]) -> None:
        self.ts, self.l, self.target = ts, l, target
        self.m = samples_of(sensor["latency"], ts)
        q_d, q_alpha = sensor["ekf_process_sd"]
        self.q = np.diag([(q_d * ts) ** 2, (q_alpha * ts) ** 2])
        self.r = np.diag([sensor["ekf_range_sd"] ** 2, sensor["ekf_bearing_sd"] ** 2])
        self.motions: list[tuple] = []  # (u_F applied, u_L received, theta_F, theta_L) a sample
        self.posterior: tuple[int, np.ndarray, np.ndarray] | None = None

    def step(self, x: np.ndarray, motion: tuple) -> tuple[np.ndarray, np.ndarray]:
        u_f, u_l, theta_f, theta_l = motion
        d, alpha = x
        phi = alpha - theta_f + theta_l
        g = matrix_a(phi, d, self.l) @ u_l - matrix_b(alpha, d, self.l) @ u_f  # eq. 13
        h = (
            -u_l[0] * np.sin(phi)
            - self.l * u_l[1] * np.cos(phi)
            + u_f[0] * np.sin(alpha)
            + self.l * u_f[1] * np.cos(alpha)
        )
        f = np.eye(2) + self.ts * np.array([[0.0, h], [-h / d**2, -g[0] / d]])
        x = x + self.ts * g
        return np.array([x[0], wrap(x[1])]), f

    def estimate(self, k: int, fresh: bool, z: tuple[float, float]) -> tuple[float, float]:
        if fresh:
            s, z = k - self.m, np.asarray(z, dtype=float)
            if self.posterior is None:
                self.posterior = (s, z, self.r.copy())
            else:
                a, x, p = self.posterior
                for motion in self.motions[a:s]:
                    x, f = self.step(x, motion)
                    p = f @ p @ f.T + self.q
                gain = p @ np.linalg.inv(p + self.r)
                innovation = np.array([z[0] - x[0], wrap(z[1] - x[1])])
                x = x + gain @ innovation
                x = np.array([x[0], wrap(x[1])])
                i_k = np.eye(2) - gain
                self.posterior = (s, x, i_k @ p @ i_k.T + gain @ self.r @ gain.T)
        if self.posterior is None:
            return self.target
        a, x, _ = self.posterior
        for motion in self.motions[a:k]:
            x, _ = self.step(x, motion)
        return float(x[0]), float(x[1])


def simulate_reference(params: dict) -> dict[str, np.ndarray]:
    """Run the ideal closed loop in docs/model.md's sample order; one record row per sample.

    ``params`` is the nested scenario dict of docs/scenario.md (sections robot,
    reference, formation, leader, follower, sim; missing keys take the paper defaults).
    Returns arrays with N = round(t_final / ts) + 1 rows; row k holds the state, errors
    and sigma at t_k = k ts, nu_k (the value used at k, before its update) and the
    input u_k applied over [t_k, t_{k+1}). The last row's input is computed and
    recorded, but the plant is not advanced past it.
    """
    p = _merged(params)
    l = float(p["robot"]["l"])
    ts = float(p["sim"]["ts"])
    substeps = int(p["sim"]["substeps"])
    n = int(round(p["sim"]["t_final"] / ts)) + 1
    d_star = float(p["formation"]["d_star"])
    alpha_star = wrap(float(p["formation"]["alpha_star"]))

    pose_l = np.asarray(p["leader"]["pose"], dtype=float).copy()
    pose_f = np.asarray(p["follower"]["pose"], dtype=float).copy()
    z_l, nu_l = np.zeros(2), np.zeros(2)  # integral of e_L, and nu_L
    z_f, nu_f = np.zeros(2), np.zeros(2)  # integral of e_eta, and nu_F

    rec = {"t": np.empty(n), "d": np.empty(n), "alpha": np.empty(n), "det_b": np.empty(n)}
    rec.update({key: np.empty((n, 3)) for key in ("leader", "follower", "measured_leader", "measured_follower")})
    for key in (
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
        "u_leader_received",
    ):
        rec[key] = np.empty((n, 2))
    rec["link_received"] = np.zeros(n)
    rec["measured_d"], rec["measured_alpha"], rec["measurement_valid"] = np.empty(n), np.empty(n), np.ones(n)
    onboard = OnboardSensor(p["sensor"], ts, (d_star, alpha_star)) if p["sensor"]["kind"] == "onboard" else None
    ekf = OnboardEkf(p["sensor"], ts, l, (d_star, alpha_star)) if p["sensor"]["estimator"] == "ekf" else None

    # the delays (docs/model.md, "Latency and links"), in samples
    n_seen = samples_of(p["measurement"]["latency"], ts)
    n_input = samples_of(p["robot"]["input_delay"], ts)
    history = {"leader": [], "follower": [], "u_leader": [], "u_follower": [], "applied_leader": []}

    h = ts / substeps
    for k in range(n):
        t = k * ts  # t_k = k Ts, not a running sum (no drift)

        # 1. measure the poses (the laws see those of sample k - n_seen, of sample 0 before);
        # front points, relative state, errors: the true ones recorded, the seen ones used.
        history["leader"].append(pose_l.copy())
        history["follower"].append(pose_f.copy())
        seen_l = history["leader"][max(k - n_seen, 0)]
        seen_f = history["follower"][max(k - n_seen, 0)]
        chi_l, chi_f = front_point(pose_l, l), front_point(pose_f, l)  # (3)
        d, alpha = relative_state(chi_l, chi_f, pose_f[2])  # (7)-(8)
        chi_ref = reference_point(p["reference"], t)  # not delayed
        e_l = chi_l - chi_ref  # leader error e_L = chi_L - chi*
        e_eta = np.array([d - d_star, wrap(alpha - alpha_star)])  # follower error, angle wrapped
        seen_chi_l, seen_chi_f = front_point(seen_l, l), front_point(seen_f, l)
        seen_d, seen_alpha = relative_state(seen_chi_l, seen_chi_f, seen_f[2])
        if onboard is not None:  # the follower's own sensor, of the true (d, alpha)
            seen_d, seen_alpha, fresh = onboard.read(k, d, alpha)
            rec["measurement_valid"][k] = float(fresh)
            if ekf is not None:
                seen_d, seen_alpha = ekf.estimate(k, fresh, (seen_d, seen_alpha))
        rec["measured_d"][k], rec["measured_alpha"][k] = seen_d, seen_alpha
        seen_e_l = seen_chi_l - chi_ref
        seen_e_eta = np.array([seen_d - d_star, wrap(seen_alpha - alpha_star)])

        # 2. sliding variables from the integrators' values at k, then the inputs.
        sigma_l, w_l = virtual_input(p["leader"], seen_e_l, z_l, nu_l)  # paper: sigma_L = e_L + beta_L z_L
        sigma_f, w_f = virtual_input(p["follower"], seen_e_eta, z_f, nu_f)  # paper: sigma_F = e + beta_F z_F
        a_l_inv = np.linalg.inv(matrix_a_l(seen_l[2], l))
        u_l = -a_l_inv @ w_l  # leader law
        if p["leader"]["feedforward"]:
            u_l = u_l + a_l_inv @ reference_velocity(p["reference"], t)
        history["u_leader"].append(u_l)
        applied_l = delayed(history["u_leader"], k, n_input, np.zeros(2))
        history["applied_leader"].append(applied_l)
        b = matrix_b(seen_alpha, seen_d, l)  # (13)
        u_received = np.zeros(2)
        if p["follower"]["feedforward"]:  # the leader's applied input as received, through A
            u_received = received_leader_input(p, history["applied_leader"], k)
            w_f = w_f + matrix_a(seen_alpha - seen_f[2] + seen_l[2], seen_d, l) @ u_received
            rec["link_received"][k] = float(message_arrives(p, k))
        rec["u_leader_received"][k] = u_received
        u_f = np.linalg.inv(b) @ w_f  # follower law, exact inverse
        history["u_follower"].append(u_f)
        applied_f = delayed(history["u_follower"], k, n_input, np.zeros(2))
        if ekf is not None:
            ekf.motions.append((applied_f, u_received, seen_f[2], seen_l[2]))

        rec["t"][k] = t
        rec["leader"][k], rec["follower"][k] = pose_l, pose_f
        rec["measured_leader"][k], rec["measured_follower"][k] = seen_l, seen_f  # exact, delayed
        rec["reference"][k], rec["leader_front"][k], rec["follower_front"][k] = chi_ref, chi_l, chi_f
        rec["d"][k], rec["alpha"][k] = d, alpha
        rec["e_leader"][k], rec["e_eta"][k] = e_l, e_eta
        rec["u_leader"][k], rec["u_follower"][k] = u_l, u_f
        rec["sigma_leader"][k], rec["sigma_follower"][k] = sigma_l, sigma_f
        rec["nu_leader"][k], rec["nu_follower"][k] = nu_l, nu_f
        rec["det_b"][k] = b[0, 0] * b[1, 1] - b[0, 1] * b[1, 0]  # det of the matrix used

        # 3. discrete integrators (paper: z_{k+1} = z_k + Ts e_k, nu_{k+1} = nu_k + Ts M sign(sigma_k)),
        # on the errors the laws saw.
        z_l, nu_l = advance_integrators(p["leader"], seen_e_l, sigma_l, z_l, nu_l, ts)
        z_f, nu_f = advance_integrators(p["follower"], seen_e_eta, sigma_f, z_f, nu_f, ts)

        # 4. advance both robots over [t_k, t_{k+1}] with the applied inputs held (not past
        # the last sample).
        if k < n - 1:
            for _ in range(substeps):
                pose_l = rk4_step(pose_l, applied_l, h)
                pose_f = rk4_step(pose_f, applied_f, h)
    return rec


def _robot_params(p: dict, table: dict) -> dict:
    """A robot's controller keys: its table's over [leader] (the root) or [follower]."""
    section = "follower" if "leader" in table else "leader"
    robot = copy.deepcopy(p[section])
    robot.update({k: v for k, v in table.items() if k in robot and k != "pose"})
    if robot["law"] != "paper":
        raise ValueError(f"reference model implements the paper's law only ({table['name']})")
    robot["d_star"] = float(table.get("d_star", p["formation"]["d_star"]))
    robot["alpha_star"] = wrap(float(table.get("alpha_star", p["formation"]["alpha_star"])))
    return robot


def simulate_reference_tree(params: dict) -> dict[str, np.ndarray]:
    """The ideal closed loop of a formation ``[[robots]]`` (docs/formations.md), in the sample
    order of docs/model.md for every robot at once: all measure, then every input (the root
    first, each follower after its leader, so that feed-forward sees its leader's input of
    the same sample), then all integrators, then all plants.

    Returns ``names`` and ``leader_index`` (R,), and (N, R, ...) arrays ``poses``,
    ``fronts``, ``u``, ``d``, ``alpha``, ``e_eta`` (NaN for the root) and ``reference`` (N, 2).
    """
    p = _merged(params)
    tables = params["robots"]
    names = [r["name"] for r in tables]
    leader = [names.index(r["leader"]) if "leader" in r else -1 for r in tables]
    robots = [_robot_params(p, r) for r in tables]
    order = [leader.index(-1)]
    for i in order:  # breadth first, the order grows as it goes
        order += [j for j in range(len(tables)) if leader[j] == i]
    l, ts = float(p["robot"]["l"]), float(p["sim"]["ts"])
    # the delays, robot by robot: a robot's pose reaches every law n_seen[i] samples late
    # ([measurement.NAME] over [measurement]); a follower receives its leader's input over
    # its own [link.NAME] (over [link]); the input delay is [robot]'s, the same for all
    own = {section: [{**p[section], **p["own"].get(section, {}).get(name, {})} for name in names]
           for section in ("measurement", "link", "sensor")}  # fmt: skip
    n_seen = [samples_of(m["latency"], ts) for m in own["measurement"]]
    links = [{"sim": p["sim"], "link": link} for link in own["link"]]
    n_input = samples_of(p["robot"]["input_delay"], ts)
    history: list[list[np.ndarray]] = [[] for _ in tables]  # true poses, one a sample
    commands: list[list[np.ndarray]] = [[] for _ in tables]  # u_k, one a sample
    applied_history: list[list[np.ndarray]] = [[] for _ in tables]  # the inputs applied
    substeps = int(p["sim"]["substeps"])
    n, r_count = int(round(p["sim"]["t_final"] / ts)) + 1, len(tables)
    poses = [np.asarray(r["pose"], dtype=float).copy() for r in tables]
    z = [np.zeros(2) for _ in tables]
    nu = [np.zeros(2) for _ in tables]
    rec = {key: np.full((n, r_count, w), np.nan) for key, w in (("poses", 3), ("fronts", 2), ("u", 2), ("e_eta", 2))}
    rec |= {"d": np.full((n, r_count), np.nan), "alpha": np.full((n, r_count), np.nan), "reference": np.empty((n, 2))}
    rec |= {"measured_d": np.full((n, r_count), np.nan), "measured_alpha": np.full((n, r_count), np.nan)}
    rec["measurement_valid"] = np.ones((n, r_count), dtype=bool)
    sensors = [
        OnboardSensor(own["sensor"][i], ts, (robots[i]["d_star"], robots[i]["alpha_star"]))
        if leader[i] >= 0 and own["sensor"][i]["kind"] == "onboard"
        else None
        for i in range(len(tables))
    ]
    filters = [
        OnboardEkf(own["sensor"][i], ts, l, (robots[i]["d_star"], robots[i]["alpha_star"]))
        if sensors[i] is not None and own["sensor"][i]["estimator"] == "ekf"
        else None
        for i in range(len(tables))
    ]
    h = ts / substeps
    for k in range(n):
        t = k * ts
        chi = [front_point(pose, l) for pose in poses]
        chi_ref = reference_point(p["reference"], t)
        for i in range(r_count):
            history[i].append(poses[i].copy())
        seen = [history[i][max(k - n_seen[i], 0)] for i in range(r_count)]
        seen_chi = [front_point(pose, l) for pose in seen]
        u = [np.zeros(2) for _ in tables]
        applied = [np.zeros(2) for _ in tables]
        errors, sigmas = [None] * r_count, [None] * r_count
        for i in order:
            robot = robots[i]
            if leader[i] < 0:
                e = seen_chi[i] - chi_ref
                sigma, w = virtual_input(robot, e, z[i], nu[i])
                a_l_inv = np.linalg.inv(matrix_a_l(seen[i][2], l))
                u[i] = -a_l_inv @ w
                if robot["feedforward"]:
                    u[i] = u[i] + a_l_inv @ reference_velocity(p["reference"], t)
            else:
                j = leader[i]
                d, alpha = relative_state(chi[j], chi[i], poses[i][2])  # the truth, recorded
                seen_d, seen_alpha = relative_state(seen_chi[j], seen_chi[i], seen[i][2])
                u_j = np.zeros(2)
                if sensors[i] is not None:  # its own sensor, of the true (d, alpha)
                    seen_d, seen_alpha, rec["measurement_valid"][k, i] = sensors[i].read(k, d, alpha)
                    if filters[i] is not None:
                        fresh = bool(rec["measurement_valid"][k, i])
                        seen_d, seen_alpha = filters[i].estimate(k, fresh, (seen_d, seen_alpha))
                rec["measured_d"][k, i], rec["measured_alpha"][k, i] = seen_d, seen_alpha
                e = np.array([seen_d - robot["d_star"], wrap(seen_alpha - robot["alpha_star"])])
                sigma, w = virtual_input(robot, e, z[i], nu[i])
                if robot["feedforward"]:
                    u_j = received_leader_input(links[i], applied_history[j], k)
                    w = w + matrix_a(seen_alpha - seen[i][2] + seen[j][2], seen_d, l) @ u_j
                u[i] = np.linalg.inv(matrix_b(seen_alpha, seen_d, l)) @ w
                e_true = np.array([d - robot["d_star"], wrap(alpha - robot["alpha_star"])])
                rec["d"][k, i], rec["alpha"][k, i], rec["e_eta"][k, i] = d, alpha, e_true
            commands[i].append(u[i])
            applied[i] = delayed(commands[i], k, n_input, np.zeros(2))
            applied_history[i].append(applied[i])
            if leader[i] >= 0 and filters[i] is not None:
                filters[i].motions.append((applied[i], u_j, seen[i][2], seen[leader[i]][2]))
            errors[i], sigmas[i] = e, sigma
        rec["poses"][k] = np.array(poses)
        rec["fronts"][k] = np.array(chi)
        rec["u"][k] = np.array(u)
        rec["reference"][k] = chi_ref
        for i in range(r_count):
            z[i], nu[i] = advance_integrators(robots[i], errors[i], sigmas[i], z[i], nu[i], ts)
        if k < n - 1:
            for i in range(r_count):
                for _ in range(substeps):
                    poses[i] = rk4_step(poses[i], applied[i], h)
    return {"names": names, "leader_index": np.array(leader), **rec}
