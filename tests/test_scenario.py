"""Tests of lfsmc.scenario and lfsmc.errors (the checks are the core's: see also test_schema.py)."""

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from lfsmc import _lfsmc
from lfsmc.errors import (
    CoincidentFrontPointsError,
    LfsmcError,
    ScenarioError,
    SimulationError,
)
from lfsmc.scenario import (
    DISTURBANCE_KINDS,
    LAWS,
    MAX_METRICS_SAMPLES,
    MAX_RECORD_SAMPLES,
    PLANT_KINDS,
    REFERENCE_KINDS,
    Disturbance,
    Follower,
    Measurement,
    Plant,
    Reference,
    Robot,
    Scenario,
    Sim,
)

NAN = float("nan")
INF = float("inf")


def flatten(table, prefix=""):
    """{"a": {"b": 1}} -> {"a.b": 1} (vectors stay whole lists)."""
    flat = {}
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            flat.update(flatten(value, dotted))
        else:
            flat[dotted] = value
    return flat


def scenario_error(call, *args, **kwargs):
    """Run ``call`` and return the ScenarioError message it must raise (one line)."""
    with pytest.raises(ScenarioError) as info:
        call(*args, **kwargs)
    message = str(info.value)
    assert "\n" not in message and "\r" not in message, message
    return message


# ------------------------------------------------------------------------ errors


def test_error_hierarchy():
    assert issubclass(ScenarioError, LfsmcError)
    assert issubclass(ScenarioError, ValueError)
    assert issubclass(SimulationError, LfsmcError)
    assert not issubclass(SimulationError, ValueError)
    assert issubclass(CoincidentFrontPointsError, SimulationError)
    assert issubclass(LfsmcError, Exception)


# ---------------------------------------------------------------------- defaults


# The paper's values (its section 5 and the experiment's description), written here from the
# paper, not from the schema: a default that drifts from the paper fails.
PAPER = {
    "reference.radius": 0.5,
    "formation.d_star": 0.3,
    "formation.alpha_star": math.pi / 2,
    "follower.beta": [2.0, 3.0],
    "follower.lambda": [2.0, 3.0],
    "follower.m": [0.01, 0.01],
    "leader.beta": [4.0, 3.0],
    "leader.lambda": [4.0, 3.0],
    "leader.m": [0.01, 0.01],
    "robot.wheel_radius": 0.03,
    "robot.l": 0.11,
    "sim.ts": 0.005,
    "plant.gear_ratio": 19.0,
    "plant.encoder_cpr": 64,
    "plant.kp": 6.0,
    "plant.ki": 60.0,
    "plant.tt": 0.1,
    "plant.voltage": 12.0,
}


def test_defaults_are_the_papers():
    s = Scenario()
    for key, value in PAPER.items():
        got = s.get(key)
        assert (list(got) if isinstance(got, tuple) else got) == value and type(s.get(key)) in (type(value), tuple), key
    assert Scenario.experiment().measurement.position_resolution == 0.0005  # the VICON's


def test_some_defaults_literally():
    s = Scenario()
    assert s.robot.l == 0.11
    assert s.formation.alpha_star == math.pi / 2
    assert s.leader.pose == (0.5, -0.2, math.pi / 2)
    assert s.follower.lambda_ == (2.0, 3.0)
    assert s.sim == Sim(ts=0.005, substeps=1, t_final=60.0, seed=0)
    assert s.plant.kind == "kinematic" and s.plant.encoder_cpr == 64
    assert s.disturbance.follower.kind == "none"
    assert s.n_samples() == 12001
    assert MAX_RECORD_SAMPLES == 10_000_000


def test_paper_and_experiment():
    assert Scenario.paper() == Scenario.from_dict({}) == Scenario.from_toml_string("")
    assert Scenario.paper() != Scenario.paper().with_value("robot.l", 0.12)
    e = Scenario.experiment()
    assert e.plant.kind == "wheels"
    assert e.measurement.position_resolution == 0.0005
    assert e.sim.seed == 0
    back = e.with_value("plant.kind", "kinematic").with_value("measurement.position_resolution", 0)
    assert back == Scenario()


# -------------------------------------------------------------------- round trips

finite = st.floats(allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=0.0, exclude_min=True, max_value=1e300)  # subnormals included
nonnegative = st.floats(min_value=0.0, max_value=1e300)
coordinate = st.floats(-1e6, 1e6)


def pair(elements):
    return st.lists(elements, min_size=2, max_size=2)


@st.composite
def disturbance_tables(draw):
    return {
        "kind": draw(st.sampled_from(DISTURBANCE_KINDS)),
        "amplitude": draw(pair(nonnegative)),
        "frequency": draw(pair(nonnegative)),
        "phase": draw(pair(finite)),
        "hold": draw(positive),
    }


@st.composite
def scenario_tables(draw):
    """Valid scenario dicts: random values over the whole valid range of many fields."""
    ts = draw(st.floats(1e-4, 1.0))
    free_current = draw(st.floats(1e-3, 1e3))
    return {
        "robot": {"l": draw(st.floats(1e-12, 1e3)), "wheelbase": draw(positive)},
        "reference": {
            "kind": draw(st.sampled_from(REFERENCE_KINDS)),
            "radius": draw(positive),
            "center": draw(pair(finite)),
            "omega": draw(finite),
        },
        "formation": {"d_star": draw(positive), "alpha_star": draw(finite)},
        "leader": {
            "pose": draw(st.lists(coordinate, min_size=3, max_size=3)),
            "beta": draw(pair(positive)),
            "lambda": draw(pair(positive)),
            "m": draw(pair(nonnegative)),
            "law": draw(st.sampled_from(LAWS)),
        },
        "follower": {
            "pose": draw(st.lists(coordinate, min_size=3, max_size=3)),
            "m": draw(pair(nonnegative)),
            "law": draw(st.sampled_from(LAWS)),
            "singular_threshold": draw(st.floats(0, 1, exclude_min=True, exclude_max=True)),
        },
        "sim": {
            "ts": ts,
            "t_final": draw(st.floats(1e-3, 1e4)),
            "substeps": draw(st.integers(1, 1000)),
            "seed": draw(st.integers(0, 2**64 - 1)),
        },
        "metrics": {
            "tail_fraction": draw(st.floats(0, 1, exclude_min=True)),
            "band_d": draw(positive),
        },
        "plant": {
            "kind": draw(st.sampled_from(PLANT_KINDS)),
            # Not subnormal: there free * voltage / stall rounds back to voltage, a zero
            # back-EMF constant, which the plant rule rightly refuses.
            "voltage": draw(st.floats(1e-300, 1e300)),
            "encoder_cpr": draw(st.integers(1, 2**32 - 1)),
            "free_current": free_current,
            "stall_current": free_current * draw(st.floats(1.01, 1e3)),
        },
        "measurement": {
            "position_noise": draw(nonnegative),
            "heading_resolution": draw(nonnegative),
        },
        "disturbance": {
            "leader": draw(disturbance_tables()),
            "follower": draw(disturbance_tables()),
        },
    }


def build(table):
    """Scenario.from_dict, skipping the (measure-zero) draws whose front points coincide."""
    try:
        return Scenario.from_dict(table)
    except ScenarioError as error:
        assume("front points" not in str(error))
        raise


@settings(max_examples=200, deadline=None)
@given(scenario_tables())
def test_toml_round_trip_is_exact(table):
    s = build(table)
    back = Scenario.from_toml_string(s.to_toml())
    assert back == s
    # == says 0.0 == -0.0; the JSON text (float repr) is bit-exact.
    assert back.to_json() == s.to_json()


@settings(max_examples=100, deadline=None)
@given(scenario_tables())
def test_dict_and_json_round_trips(table):
    s = build(table)
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_dict(json.loads(s.to_json())) == s
    # Every value given is kept, normalised (ints become floats, lists stay lists).
    flat = flatten(s.to_dict())
    for key, value in flatten(table).items():
        assert flat[key] == value, key


@given(st.floats(min_value=0.0, exclude_min=True, allow_infinity=False), finite)
def test_extreme_floats_round_trip_bit_exactly(d_star, omega):
    s = Scenario().with_value("formation.d_star", d_star).with_value("reference.omega", omega)
    back = Scenario.from_toml_string(s.to_toml())
    assert back.formation.d_star.hex() == d_star.hex()
    assert back.reference.omega.hex() == float(omega).hex()


def test_to_dict_has_every_section_and_key():
    table = Scenario().to_dict()
    assert list(table) == [
        "robot", "reference", "formation", "leader", "follower",
        "sim", "metrics", "plant", "measurement", "link", "sensor", "safety", "disturbance",
    ]  # fmt: skip
    assert list(table["disturbance"]) == ["leader", "follower"]
    assert "lambda" in table["leader"] and "lambda_" not in table["leader"]
    assert isinstance(table["leader"]["pose"], list)
    assert isinstance(table["sim"]["seed"], int) and isinstance(table["sim"]["ts"], float)
    assert json.loads(Scenario().to_json()) == table


def test_missing_keys_take_defaults():
    s = Scenario.from_dict({"sim": {"ts": 0.01}, "disturbance": {"follower": {"kind": "sine"}}})
    assert s.sim == Sim(ts=0.01)
    assert s.disturbance.leader == Disturbance()
    assert s.disturbance.follower == Disturbance(kind="sine")
    assert s.robot == Robot()
    assert Scenario.from_dict({}) == Scenario.from_toml_string("") == Scenario()


def test_values_are_normalised():
    s = Scenario.from_dict({"robot": {"l": 1}, "leader": {"pose": np.array([1, 2, 3])}})
    assert type(s.robot.l) is float
    assert s.leader.pose == (1.0, 2.0, 3.0)
    assert all(type(x) is float for x in s.leader.pose)
    assert Reference(center=[np.float64(1.5), 2]).center == (1.5, 2.0)
    assert Sim(seed=np.int64(7)).seed == 7 and type(Sim(seed=np.int64(7)).seed) is int


def test_seed_range_ends_round_trip():
    for seed in (0, 2**64 - 1):
        s = Scenario().with_value("sim.seed", seed)
        assert Scenario.from_toml_string(s.to_toml()).sim.seed == seed


# ---------------------------------------------------------------- bad inputs

# One case a line reads best as a table.
# fmt: off
BAD = [
    # (id, dict given to from_dict, text the message must contain)
    ("unknown section", {"simm": {}}, 'unknown section "simm"'),
    ("unknown subsection", {"disturbance": {"middle": {}}}, '"disturbance.middle"'),
    ("unknown key", {"follower": {"lamda": [1, 1]}}, 'follower: unknown key "lamda"'),
    ("python field name", {"leader": {"lambda_": [1, 1]}}, 'leader: unknown key "lambda_"'),
    ("section not a table", {"robot": 3}, "robot: must be a table"),
    ("string for float", {"robot": {"l": "0.11"}}, "robot.l: must be a finite number"),
    ("bool for float", {"formation": {"d_star": True}}, "formation.d_star: must be a finite"),
    ("bool in vector", {"leader": {"beta": [True, 1.0]}}, "leader.beta[0]: must be a finite"),
    ("bool for int", {"sim": {"seed": True}}, "sim.seed: must be an integer"),
    ("float for int", {"sim": {"substeps": 2.0}}, "sim.substeps: must be an integer"),
    ("float for cpr", {"plant": {"encoder_cpr": 64.0}}, "plant.encoder_cpr: must be an integer"),
    ("cpr beyond u32", {"plant": {"encoder_cpr": 2**32}}, "plant.encoder_cpr: must be an integer >= 1 and < 2**32"),
    ("number for kind", {"plant": {"kind": 1}}, "plant.kind: must be one of"),
    ("short vector", {"leader": {"pose": [1, 2]}}, "leader.pose: must have 3 components (got 2)"),
    ("long vector", {"disturbance": {"follower": {"phase": [0, 0, 0]}}}, "disturbance.follower.phase: must have 2"),
    ("scalar for vector", {"leader": {"beta": 4.0}}, "leader.beta: must be a list of 2 numbers"),
    ("nan", {"robot": {"l": NAN}}, "robot.l: must be a finite number (got nan)"),
    ("nan omega", {"reference": {"omega": NAN}}, "reference.omega: must be a finite number"),
    ("nan in vector", {"reference": {"center": [0, NAN]}}, "reference.center[1]: must be a finite"),
    ("inf", {"sim": {"t_final": INF}}, "sim.t_final: must be a finite number (got inf)"),
    ("-inf", {"formation": {"alpha_star": -INF}}, "formation.alpha_star: must be a finite"),
    ("huge int", {"robot": {"wheelbase": 10**400}}, "robot.wheelbase: must be a finite"),
    ("zero l", {"robot": {"l": 0}}, "robot.l: must be > 0 (got 0.0)"),
    ("negative l", {"robot": {"l": -0.11}}, "robot.l: must be > 0 (got -0.11)"),
    ("zero ts", {"sim": {"ts": 0.0}}, "sim.ts: must be > 0"),
    ("negative t_final", {"sim": {"t_final": -1}}, "sim.t_final: must be > 0"),
    ("zero d_star", {"formation": {"d_star": 0}}, "formation.d_star: must be > 0"),
    ("zero radius", {"reference": {"radius": 0}}, "reference.radius: must be > 0"),
    ("zero beta", {"leader": {"beta": [0, 3]}}, "leader.beta[0]: must be > 0 (got 0.0)"),
    ("negative lambda", {"follower": {"lambda": [2, -2]}}, "follower.lambda[1]: must be > 0 (got -2.0)"),
    ("negative beta", {"follower": {"beta": [2, -1.0]}}, "follower.beta[1]: must be > 0 (got -1.0)"),
    ("zero kp", {"plant": {"kp": 0}}, "plant.kp: must be > 0"),
    ("zero band", {"metrics": {"band_alpha": 0}}, "metrics.band_alpha: must be > 0"),
    ("negative m", {"leader": {"m": [-0.01, 0.01]}}, "leader.m[0]: must be >= 0 (got -0.01)"),
    ("negative noise", {"measurement": {"heading_noise": -1}}, "measurement.heading_noise: must be >= 0"),
    ("substeps 0", {"sim": {"substeps": 0}}, "sim.substeps: must be an integer >= 1 and <= 1000 (got 0)"),
    ("substeps 1001", {"sim": {"substeps": 1001}}, "sim.substeps: must be an integer"),
    ("negative seed", {"sim": {"seed": -1}}, "sim.seed: must be an integer >= 0"),
    ("seed 2**64", {"sim": {"seed": 2**64}}, "sim.seed: must be an integer >= 0 and < 2**64"),
    ("tail 0", {"metrics": {"tail_fraction": 0}}, "metrics.tail_fraction: must be > 0 and <= 1"),
    ("tail > 1", {"metrics": {"tail_fraction": 1.5}}, "metrics.tail_fraction"),
    ("threshold 1", {"follower": {"singular_threshold": 1}}, "follower.singular_threshold: must be > 0 and < 1"),
    ("threshold 0", {"follower": {"singular_threshold": 0}}, "follower.singular_threshold"),
    ("record too large", {"sim": {"ts": 1e-3, "t_final": 1e7}}, "sim.t_final, sim.ts: the run would have 10000000001 samples"),
    ("record overflows", {"sim": {"ts": 5e-324}}, "sim.t_final, sim.ts"),
    ("same pose", {"follower": {"pose": [0.5, -0.2, 1.5707963267948966]}}, "leader.pose, follower.pose: the front points coincide"),
    ("same front point", {"leader": {"pose": [0, 0, 0]}, "follower": {"pose": [0.22, 0, math.pi]}}, "front points coincide"),
    ("front point overflow", {"robot": {"l": 1e308}, "leader": {"pose": [1e308, 0, 0]}}, "front points"),
    ("bad reference kind", {"reference": {"kind": "square"}}, 'reference.kind: must be one of "circle", "figure-eight" (got "square")'),
    ("bad plant kind", {"plant": {"kind": "dynamic"}}, 'plant.kind: must be one of "kinematic", "wheels"'),
    ("bad disturbance kind", {"disturbance": {"leader": {"kind": "random"}}}, "disturbance.leader.kind: must be one of"),
    ("bad law", {"leader": {"law": "pid"}}, 'leader.law: must be one of "paper", "limit", "anti-windup", "governor", "crossing", "robust" (got "pid")'),
    ("speed margin above 1", {"follower": {"speed_margin": 1.5}}, "follower.speed_margin: must be > 0 and <= 1 (got 1.5)"),
    ("law is case-sensitive", {"follower": {"law": "Paper"}}, "follower.law"),
    ("negative amplitude", {"disturbance": {"leader": {"amplitude": [-0.1, 0]}}}, "disturbance.leader.amplitude[0]: must be >= 0"),
    ("negative frequency", {"disturbance": {"follower": {"frequency": [0, -1]}}}, "disturbance.follower.frequency[1]: must be >= 0"),
    ("hold 0", {"disturbance": {"follower": {"hold": 0}}}, "disturbance.follower.hold: must be > 0"),
    ("hold < 0", {"disturbance": {"leader": {"hold": -0.1}}}, "disturbance.leader.hold: must be > 0"),
    ("stall = free current", {"plant": {"stall_current": 0.2}}, "plant.stall_current"),
    ("stall < free current", {"plant": {"free_current": 6.0}}, "stall_current must be > free_current"),
    ("currents an ulp apart", {"plant": {"stall_current": 1.99, "free_current": math.nextafter(1.99, 0)}}, "back-EMF"),
]
# fmt: on


@pytest.mark.parametrize(("table", "expected"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_names_its_key(table, expected):
    message = scenario_error(Scenario.from_dict, table)
    assert expected in message


def test_not_a_table():
    assert "scenario: must be a table" in scenario_error(Scenario.from_dict, [1, 2])


def test_zero_m_is_allowed():
    s = Scenario.from_dict({"leader": {"m": [0, 0]}, "follower": {"m": [0.0, 0]}})
    assert s.leader.m == (0.0, 0.0) and s.follower.m == (0.0, 0.0)


def test_n_samples_rounds_halves_away_from_zero():
    # As the core (Rust f64::round) does; Python's round(2.5) would give 2.
    assert Sim(ts=0.5, t_final=1.25).n_samples() == 4
    assert Sim(ts=0.5, t_final=1.2).n_samples() == 3
    assert Sim(ts=1.0, t_final=0.49999999999999994).n_samples() == 1
    assert Sim(ts=1.0, t_final=3.5).n_samples() == 5


def test_record_limit_boundary():
    assert Sim(ts=1.0, t_final=MAX_METRICS_SAMPLES - 1.0).n_samples() == MAX_METRICS_SAMPLES
    scenario_error(Sim, ts=1.0, t_final=float(MAX_METRICS_SAMPLES))


def test_plant_rules_hold_whatever_the_kind():
    scenario_error(Plant, kind="kinematic", stall_current=0.1)
    assert Plant(kind="wheels", voltage=1e308).voltage == 1e308


def test_direct_construction_is_validated():
    assert scenario_error(Follower, beta=(2.0, -1.0)) == "follower.beta[1]: must be > 0 (got -1.0)"
    assert scenario_error(Sim, substeps=0) == "sim.substeps: must be an integer >= 1 and <= 1000 (got 0)"
    assert scenario_error(Robot, l=NAN) == "robot.l: must be a finite number (got nan)"
    assert (
        scenario_error(Reference, kind="square")
        == 'reference.kind: must be one of "circle", "figure-eight" (got "square")'
    )
    assert scenario_error(Measurement, position_noise=-1).startswith("measurement.position_noise:")
    assert "disturbance.follower.hold" in scenario_error(Disturbance, hold=0, _section="disturbance.follower")
    assert "robot: must be a Robot" in scenario_error(Scenario, robot={"l": 0.11})


def test_toml_text_errors():
    assert 'unknown section "simm"' in scenario_error(Scenario.from_toml_string, "[simm]\nts = 1\n")
    message = scenario_error(Scenario.from_toml_string, "[robot\nl = 1\n")
    assert message.startswith("<string>: invalid TOML: ")
    message = scenario_error(Scenario.from_toml_string, "[sim]\nsubsteps = 2.0\n")
    assert message.startswith("sim.substeps:")


# ------------------------------------------------------------------------ files


def test_file_round_trip(tmp_path):
    s = Scenario.experiment().with_value("follower.lambda[1]", 2.5)
    path = tmp_path / "run.toml"
    s.write_toml(path)
    assert Scenario.from_toml(path) == s
    assert Scenario.from_toml(str(path)) == s
    assert path.read_text(encoding="utf-8").startswith("#")  # the comment header


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    assert scenario_error(Scenario.from_toml, path) == f"{path}: no such file"


def test_invalid_toml_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[robot]\nl = 0.11\nl = 0.12\n[sim\n", encoding="utf-8")
    assert scenario_error(Scenario.from_toml, path).startswith(f"{path}: invalid TOML: ")
    path.write_bytes(b"[robot]\nl = \xff\n")
    assert scenario_error(Scenario.from_toml, path).startswith(f"{path}: invalid TOML: ")


def test_invalid_value_in_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[follower]\nbeta = [2.0, -1.0]\n", encoding="utf-8")
    assert "follower.beta[1]: must be > 0 (got -1.0)" in scenario_error(Scenario.from_toml, path)


# ----------------------------------------------------------------- dotted keys


def test_keys_cover_every_scalar_and_component():
    keys = Scenario.keys()
    assert len(keys) == len(set(keys))
    expected = []
    for key, value in flatten(Scenario().to_dict()).items():
        expected += [f"{key}[{i}]" for i in range(len(value))] if isinstance(value, list) else [key]
    assert keys == expected
    for key in ("follower.lambda[0]", "formation.d_star", "disturbance.follower.amplitude[1]",
                "plant.kind", "sim.seed"):  # fmt: skip
        assert key in keys
    assert Scenario().keys() == keys


def another_valid_value(value, key):
    """A valid value different from ``value`` for ``key`` (a default)."""
    if isinstance(value, bool):
        return not value
    choices = {k["key"]: k["choices"] for k in _lfsmc.SCHEMA}.get(key)
    if choices:
        return next(c for c in choices if c != value)
    if isinstance(value, int):
        return value + 1
    # Halving keeps every positive rule (fractions, stall > free, record size) valid.
    return value / 2 if value > 0 else value + 0.5


@pytest.mark.parametrize("key", Scenario.keys())
def test_with_value_and_get_round_trip_on_every_key(key):
    s = Scenario()
    value = s.get(key)
    assert s.with_value(key, value) == s
    new = another_valid_value(value, key)
    changed = s.with_value(key, new)
    assert changed.get(key) == new and type(changed.get(key)) is type(new)
    assert s.get(key) == value  # the original is untouched
    # Only that one entry differs.
    all_keys = Scenario.keys()
    differing = [k for k in all_keys if changed.get(k) != s.get(k)]
    assert differing == [key]


def test_get_attribute_forms():
    s = Scenario()
    assert s.get("follower.lambda[0]") == s.follower.lambda_[0] == 2.0
    assert s.get("leader.pose") == s.leader.pose
    assert s.get("disturbance.follower.kind") == "none"
    assert s.with_value("leader.pose", [1, 2, 3]).leader.pose == (1.0, 2.0, 3.0)


def test_with_value_revalidates():
    s = Scenario()
    assert scenario_error(s.with_value, "follower.beta[1]", -1.0) == "follower.beta[1]: must be > 0 (got -1.0)"
    assert "front points coincide" in scenario_error(s.with_value, "follower.pose", s.leader.pose)
    assert "sim.t_final, sim.ts" in scenario_error(s.with_value, "sim.ts", 1e-8)
    assert "sim.seed" in scenario_error(s.with_value, "sim.seed", 1.0)
    assert "leader.pose: must have 3" in scenario_error(s.with_value, "leader.pose", [1, 2])


BAD_KEYS = [
    ("follower.lamda[0]", '"follower.lamda[0]": names no scenario field'),
    ("simm.ts", "names no scenario field"),
    ("sim.ts.x", "names no scenario field"),
    ("", "names no scenario field"),
    ("sim ts", "names no scenario field"),
    ("leader.lambda_[0]", "names no scenario field"),
    ("robot", '"robot": names a section'),
    ("disturbance.leader", "names a section"),
    ("follower.pose[3]", '"follower.pose[3]": component index out of range (length 3)'),
    ("leader.beta[-1]", "component index out of range (length 2)"),
    ("sim.ts[0]", '"sim.ts[0]": sim.ts is a scalar'),
    (42, "must be a str"),
]


@pytest.mark.parametrize(("key", "expected"), BAD_KEYS)
def test_bad_keys(key, expected):
    assert expected in scenario_error(Scenario().get, key)
    assert expected in scenario_error(Scenario().with_value, key, 1.0)


# ---------------------------------------------------------------- immutability


def test_frozen():
    s = Scenario()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.sim = Sim()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.robot.l = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.disturbance.leader.kind = "sine"
    with pytest.raises(TypeError):
        s.leader.pose[0] = 1.0  # vectors are tuples
    assert hash(s) == hash(Scenario())  # usable as a cache key


def test_replace():
    s = Scenario().replace(sim=Sim(seed=3))
    assert s.sim.seed == 3 and s.robot == Robot()
    assert "follower.pose" in scenario_error(Scenario().replace, follower=Follower(pose=(0.5, -0.2, math.pi / 2)))
