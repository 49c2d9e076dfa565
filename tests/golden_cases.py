"""The golden set: what users get today, recorded so that a redesign can show it changed
nothing (tests/test_golden.py compares against ``tests/data/golden.json``).

Every record array is kept as the SHA-256 of its bytes (its dtype and shape beside it), every
metric as the ``repr`` of its value, a sweep table as the SHA-256 of each column, and every
bad input as the exact line it is refused with (and, through the CLI, the exit code). Only
what the file holds is compared: a later release may add arrays, metrics or columns, never
change one.

Regenerate (only for a change that is meant to change results, said in its commit)::

    python tests/golden_cases.py --write
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import lfsmc

GOLDEN = Path(__file__).parent / "data" / "golden.json"

PAIR_START_NEAR = {"leader.pose": [0.5, -0.2, 1.5707963267948966], "follower.pose": [0.35, -0.15, 0.3]}


def _scenario(values: dict[str, Any], base: lfsmc.Scenario | None = None, t_final: float = 20.0) -> lfsmc.Scenario:
    s = base or lfsmc.Scenario.paper()
    for key, value in {"sim.t_final": t_final, **values}.items():
        s = s.with_value(key, value)
    return s


WEDGE = """
[sim]
t_final = 15.0
seed = 7

[plant]
kind = "wheels"

[disturbance.leader]
kind = "sine"
amplitude = [0.01, 0.05]
frequency = [0.5, 2.0]

[[robots]]
name = "lead"
pose = [1.0, -0.2, 1.5707963267948966]

[[robots]]
name = "f1"
leader = "lead"
pose = [0.72, -0.55, 1.5]
d_star = 0.35
alpha_star = 0.7
law = "robust"

[[robots]]
name = "f2"
leader = "lead"
pose = [1.25, -0.5, 1.6]
d_star = 0.35
alpha_star = -0.7
controller = "super-twisting"
feedforward = true

[[robots]]
name = "f3"
leader = "f1"
pose = [0.5, -0.9, 1.5707963267948966]
d_star = 0.35
alpha_star = 0.7
lambda = [3.0, 2.5]

[[robots]]
name = "f4"
leader = "f2"
pose = [1.5, -0.85, 1.5707963267948966]
d_star = 0.35
alpha_star = -0.7
safety = "on"

[disturbance.f3]
kind = "bounded-random"
amplitude = [0.02, 0.1]
"""


def runs() -> dict[str, lfsmc.Scenario]:
    """Every golden run: the built-ins, every law and controller, the wheel-level plant with
    noise and disturbances, the safety filter at work, a formation."""
    out = {"paper": lfsmc.Scenario.paper(), "experiment": lfsmc.Scenario.experiment()}
    for law in ("limit", "anti-windup", "governor", "crossing", "robust"):
        out[f"law_{law}"] = _scenario(
            {"leader.law": law, "follower.law": law, "plant.kind": "wheels", **PAIR_START_NEAR}
        )
    for controller in ("super-twisting", "first-order-smc", "proportional"):
        out[f"controller_{controller}"] = _scenario(
            {"leader.controller": controller, "follower.controller": controller}
        )
    out["feedforward"] = _scenario({"leader.feedforward": True, "follower.feedforward": True})
    out["wheels_noise_disturbed"] = _scenario(
        {
            "plant.kind": "wheels",
            "sim.seed": 11,
            "sim.substeps": 3,
            "measurement.position_resolution": 5e-4,
            "measurement.position_noise": 1e-3,
            "measurement.heading_noise": 2e-3,
            "measurement.heading_resolution": 1e-3,
            "disturbance.leader.kind": "sine",
            "disturbance.leader.amplitude": [0.01, 0.05],
            "disturbance.leader.frequency": [0.5, 5.0],
            "disturbance.leader.phase": [0.1, 0.2],
            "disturbance.follower.kind": "bounded-random",
            "disturbance.follower.amplitude": [0.02, 0.1],
            "disturbance.follower.hold": 0.05,
        }
    )
    out["constant_disturbance_figure_eight"] = _scenario(
        {
            "reference.kind": "figure-eight",
            "reference.radius": 0.8,
            "metrics.spectrum": True,
            "disturbance.follower.kind": "constant",
            "disturbance.follower.amplitude": [0.01, 0.02],
        }
    )
    out["safety_robust_close"] = _scenario(
        {
            "leader.law": "robust",
            "follower.law": "robust",
            "plant.kind": "wheels",
            "leader.pose": [0.5, -0.2, 1.5707963267948966],
            "follower.pose": [0.55, 0.1, -1.5],
        }
    )
    out["singular_start"] = _scenario({"follower.pose": [0.5, 0.05, -1.5707963267948966]}, t_final=10.0)
    out["wedge"] = lfsmc.Scenario.from_toml_string(WEDGE)
    return out


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def _value(v: Any) -> str:
    return "nan" if isinstance(v, float) and math.isnan(v) else repr(v)


def record_run(s: lfsmc.Scenario) -> dict[str, Any]:
    run = lfsmc.simulate(s)
    arrays = {
        name: {"dtype": str(a.dtype), "shape": list(a.shape), "sha256": _digest(a)}
        for name, a in sorted(run.arrays.items())
    }
    metrics = {k: _value(v) for k, v in sorted(run.metrics().items())}
    robots = {name: {k: _value(v) for k, v in sorted(m.items())} for name, m in run.robot_metrics().items()}
    return {"arrays": arrays, "metrics": metrics, "robot_metrics": robots, "stop": list(run.stop) if run.stop else None}


SWEEP = """
[sweep]
base = "base.toml"
samples = 3
repeats = 2
seed = 5

[grid]
"follower.lambda[0]" = [1.0, 3.0]
"disturbance.follower.kind" = ["none", "sine"]
"disturbance.follower.amplitude[0]" = [0.02]
"disturbance.follower.frequency[0]" = [1.0]

[random]
"follower.pose[0]" = { uniform = [-0.2, 0.4] }
"follower.pose[2]" = { normal = [1.57, 0.3] }
"""


SWEEP_BASE = """
[sim]
t_final = 6.0

[plant]
kind = "wheels"

[follower]
law = "robust"
"""


def record_sweep() -> dict[str, str]:
    """A sweep with a grid (numbers and strings) and random draws on 2 workers."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_text(SWEEP)
        (Path(tmp) / "base.toml").write_text(SWEEP_BASE)
        table = lfsmc.sweep(str(path), workers=2)
    out = {}
    for col in table.columns:
        values = table[col].to_numpy()
        if values.dtype == object:  # strings (and categories): their text, one a line
            out[str(col)] = hashlib.sha256("\n".join(map(str, values)).encode()).hexdigest()
        else:
            out[str(col)] = _digest(values)
    return out


#: (name, scenario TOML text) refused by the scenario's rules
BAD_TOML = [
    ("unknown_section", "[simm]\nts = 1\n"),
    ("unknown_key", "[follower]\nlamda = [1, 1]\n"),
    ("not_a_table", "robot = 3\n"),
    ("string_for_float", '[robot]\nl = "0.11"\n'),
    ("bool_for_float", "[formation]\nd_star = true\n"),
    ("float_for_int", "[sim]\nsubsteps = 2.0\n"),
    ("negative_seed", "[sim]\nseed = -1\n"),
    ("short_vector", "[leader]\npose = [1, 2]\n"),
    ("scalar_for_vector", "[leader]\nbeta = 4.0\n"),
    ("negative_gain", "[follower]\nbeta = [2, -1]\n"),
    ("bad_choice", '[reference]\nkind = "square"\n'),
    ("fraction", "[metrics]\ntail_fraction = 1.5\n"),
    ("open_unit", "[follower]\nsingular_threshold = 1\n"),
    ("heading", "[follower]\npose = [0, 0, -2e6]\n"),
    ("currents", "[plant]\nstall_current = 0.1\nfree_current = 0.2\n"),
    ("too_many_samples", "[sim]\nts = 1e-3\nt_final = 1e7\n"),
    ("coincident", "[follower]\npose = [0.5, -0.2, 1.5707963267948966]\n"),
    ("bad_law", '[follower]\nlaw = "magic"\n'),
    ("robot_no_name", "[[robots]]\npose = [0, 0, 0]\n"),
    ("robot_bad_name", '[[robots]]\nname = "a b"\npose = [0, 0, 0]\n'),
    ("robot_one", '[[robots]]\nname = "a"\npose = [0, 0, 0]\n'),
    ("robot_two_roots", '[[robots]]\nname = "a"\npose = [0, 0, 0]\n[[robots]]\nname = "b"\npose = [1, 0, 0]\n'),
    (
        "robot_unknown_leader",
        '[[robots]]\nname = "a"\npose = [0, 0, 0]\n[[robots]]\nname = "b"\nleader = "c"\npose = [1, 0, 0]\n',
    ),
    (
        "robot_root_target",
        '[[robots]]\nname = "a"\npose = [0, 0, 0]\nd_star = 1.0\n[[robots]]\nname = "b"\nleader = "a"\npose = [1, 0, 0]\n',
    ),
    (
        "robot_bad_gain",
        '[[robots]]\nname = "a"\npose = [0, 0, 0]\n[[robots]]\nname = "b"\nleader = "a"\npose = [1, 0, 0]\nlambda = [1, -2]\n',
    ),
    (
        "robot_disturbance_unknown",
        '[[robots]]\nname = "a"\npose = [0, 0, 0]\n[[robots]]\nname = "b"\nleader = "a"\npose = [1, 0, 0]\n[disturbance.c]\nkind = "sine"\n',
    ),
    ("invalid_toml", "[sim\n"),
]

ROBOTS = '[[robots]]\nname = "a"\npose = [0, 0, 0]\n[[robots]]\nname = "f1"\nleader = "a"\npose = [-0.5, 0, 0]\n'

#: (name, base TOML, dotted key, value) refused by with_value or get
BAD_KEYS = [
    ("key_typo", "", "follower.lamda[0]", 1.0),
    ("key_section", "", "robot", 1.0),
    ("key_index_range", "", "follower.pose[3]", 1.0),
    ("key_scalar_index", "", "sim.ts[0]", 1.0),
    ("key_rule", "", "follower.beta[1]", -1.0),
    ("key_choice_number", "", "plant.kind", 1.0),
    ("robot_key_no_robot", ROBOTS, "robots.zz.lambda[0]", 1.0),
    ("robot_key_no_key", ROBOTS, "robots.f1.nosuch", 1.0),
    ("robot_key_root_target", ROBOTS, "robots.a.d_star", 1.0),
    ("robot_key_index", ROBOTS, "robots.f1.pose[7]", 1.0),
    ("robot_key_big_index", ROBOTS, "robots.f1.pose[" + "9" * 60 + "]", 1.0),
    ("robot_key_rule", ROBOTS, "robots.f1.lambda[0]", -3.0),
    ("robot_disturbance_no_robot", ROBOTS, "disturbance.zz.kind", "sine"),
    ("robot_disturbance_rule", ROBOTS, "disturbance.f1.hold", 0.0),
]


def refusals() -> dict[str, str]:
    out = {}
    for name, text in BAD_TOML:
        try:
            lfsmc.Scenario.from_toml_string(text, source="bad.toml")
            out[name] = "accepted"
        except lfsmc.LfsmcError as e:
            out[name] = f"{type(e).__name__}: {e}"
    for name, base, key, value in BAD_KEYS:
        s = lfsmc.Scenario.from_toml_string(base)
        try:
            s.with_value(key, value)
            out[f"with_value_{name}"] = "accepted"
        except lfsmc.LfsmcError as e:
            out[f"with_value_{name}"] = f"{type(e).__name__}: {e}"
        try:
            s.get(key)
            out[f"get_{name}"] = "accepted"
        except lfsmc.LfsmcError as e:
            out[f"get_{name}"] = f"{type(e).__name__}: {e}"
    return out


#: (name, arguments, files) run through the CLI: exit code and stderr
CLI = [
    ("simulate_bad_gain", ["simulate", "bad.toml", "--out", "x.npz"], {"bad.toml": "[follower]\nbeta = [2, -1]\n"}),
    ("simulate_missing", ["simulate", "nosuch.toml", "--out", "x.npz"], {}),
    (
        "simulate_long_record",
        ["simulate", "long.toml", "--out", "x.npz"],
        {"long.toml": "[sim]\nts = 1e-5\nt_final = 200\n"},
    ),
    ("sweep_bad_key", ["sweep", "s.toml", "--out", "x.csv"], {"s.toml": '[grid]\n"follower.lamda[0]" = [1.0]\n'}),
    ("sweep_bad_value", ["sweep", "s.toml", "--out", "x.csv"], {"s.toml": '[grid]\n"follower.beta[0]" = [-1.0]\n'}),
    ("formation_bad", ["formation", "wedge", "--n", "1", "--spacing", "0.5"], {}),
]


def cli() -> dict[str, dict[str, Any]]:
    out = {}
    for name, args, files in CLI:
        with tempfile.TemporaryDirectory() as tmp:
            for f, text in files.items():
                (Path(tmp) / f).write_text(text)
            p = subprocess.run(
                [sys.executable, "-m", "lfsmc.cli", *args],
                cwd=tmp,
                capture_output=True,
                text=True,
                env={**os.environ, "COLUMNS": "100"},
                timeout=120,
            )
        out[name] = {"exit": p.returncode, "stderr": p.stderr}
    return out


def record() -> dict[str, Any]:
    return {
        "runs": {name: record_run(s) for name, s in runs().items()},
        "sweep": record_sweep(),
        "refusals": refusals(),
        "cli": cli(),
    }


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/golden_cases.py --write")
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(record(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
