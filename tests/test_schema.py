"""The scenario schema is stated once, in the core (rust/core/scenario/sections.rs, exported
as ``lfsmc._lfsmc.SCHEMA``). These tests fail on any difference between it and what follows
from it: the generated Python section classes (fields, defaults, types, docstrings:
``lfsmc._sections``), ``docs/scenario.md``, and the refusals of every path a value can take to
the core: the section constructors, ``Scenario.from_dict``, TOML text, the core's own
``Scenario.from_table`` and the sweep engine's ``Scenario::set`` (``_lfsmc.run_batch``'s
per-run messages). Bad values are generated, for every key and every rule; all paths must
give the same outcome, byte for byte."""

import dataclasses
import importlib
import json
import math
import re
import subprocess
import sys
import typing
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import example, given, settings
from hypothesis import strategies as st

from lfsmc import _lfsmc
from lfsmc.errors import ScenarioError
from lfsmc.scenario import (
    Disturbance,
    Disturbances,
    Follower,
    Formation,
    Leader,
    Link,
    Measurement,
    MetricsConfig,
    Plant,
    Reference,
    Robot,
    Safety,
    Scenario,
    Sensor,
    Sim,
)

ROOT = Path(__file__).resolve().parent.parent
SCHEMA = _lfsmc.SCHEMA
KEYS = {k["key"]: k for k in SCHEMA}
CLASSES: dict[str, type] = {
    "robot": Robot,
    "reference": Reference,
    "formation": Formation,
    "leader": Leader,
    "follower": Follower,
    "sim": Sim,
    "metrics": MetricsConfig,
    "plant": Plant,
    "measurement": Measurement,
    "link": Link,
    "sensor": Sensor,
    "safety": Safety,
    "disturbance.leader": Disturbance,
    "disturbance.follower": Disturbance,
}
SECTIONS = [path for path, _ in _lfsmc.SECTIONS]


def attr(name: str) -> str:
    return "lambda_" if name == "lambda" else name


def annotation(key: dict[str, Any]) -> Any:
    if key["kind"] == "vector":
        length = key["length"]
        return tuple[(float,) * length]
    if key["kind"] == "points":
        return tuple[tuple[float, float], ...]
    return {"float": float, "int": int, "choice": str, "bool": bool, "text": str}[key["kind"]]


# ------------------------------------------------------------- the Python classes


def test_the_sections_are_the_schemas() -> None:
    assert list(CLASSES) == SECTIONS
    assert [k["section"] for k in SCHEMA] == sorted((k["section"] for k in SCHEMA), key=SECTIONS.index)
    # the scenario holds the sections in file order
    assert list(Scenario.SECTION_CLASSES) == [*dict.fromkeys(path.split(".")[0] for path in SECTIONS)]
    assert [f.name for f in dataclasses.fields(Disturbances)] == ["leader", "follower"]


@pytest.mark.parametrize("section", SECTIONS)
def test_each_class_has_the_schemas_keys_defaults_and_types(section: str) -> None:
    cls = CLASSES[section]
    keys = [k for k in SCHEMA if k["section"] == section]
    fields = dataclasses.fields(cls)
    assert [f.name for f in fields] == [attr(k["name"]) for k in keys]
    hints = typing.get_type_hints(cls)
    for f, k in zip(fields, keys):
        assert f.default == k["default"] and type(f.default) is type(k["default"]), k["key"]
        if k["kind"] == "vector":
            assert all(type(x) is float for x in f.default)
        assert hints[f.name] == annotation(k), k["key"]
    # constructing with no argument gives the defaults, normalised as the core gives them
    made = cls(_section=section) if cls is Disturbance else cls()
    assert dataclasses.asdict(made) == {attr(k["name"]): k["default"] for k in keys}


def test_both_disturbances_have_the_same_keys() -> None:
    strip = lambda k: {n: v for n, v in k.items() if n not in ("key", "section")}  # noqa: E731
    leader = [strip(k) for k in SCHEMA if k["section"] == "disturbance.leader"]
    assert leader == [strip(k) for k in SCHEMA if k["section"] == "disturbance.follower"]


def docstring_entries(cls: type) -> dict[str, tuple[str, str]]:
    """The numpydoc Attributes of a class: name -> (type, description)."""
    doc = cls.__doc__ or ""
    body = doc.split("Attributes\n    ----------\n", 1)[1]
    entries: dict[str, tuple[str, str]] = {}
    for match in re.finditer(r"^    (\w+) : (.+)\n((?:        .*\n?|\n)*)", body, re.MULTILINE):
        entries[match[1]] = (match[2].strip(), " ".join(match[3].split()))
    return entries


def docstring_type(key: dict[str, Any]) -> str:
    if key["kind"] == "vector":
        return f"tuple of {key['length']} float"
    return {
        "float": "float",
        "int": "int",
        "choice": "str",
        "bool": "bool",
        "text": "str",
        "points": "tuple of (float, float)",
    }[key["kind"]]


@pytest.mark.parametrize("section", SECTIONS)
def test_each_docstring_states_the_schemas_type_unit_and_rule(section: str) -> None:
    cls = CLASSES[section]
    keys = [k for k in SCHEMA if k["section"] == section]
    entries = docstring_entries(cls)
    assert list(entries) == [attr(k["name"]) for k in keys]
    for k in keys:
        kind, text = entries[attr(k["name"])]
        assert kind == docstring_type(k), k["key"]
        for unit in filter(None, (u.strip() for u in k["unit"].split(","))):
            assert f"[{unit}]" in text, (k["key"], unit, text)
        if k["kind"] == "choice":
            for choice in k["choices"]:
                assert f'``"{choice}"``' in text, (k["key"], choice, text)
        else:
            assert k["rule"] in text, (k["key"], k["rule"], text)


def test_keys_and_constants_come_from_the_core() -> None:
    expected = []
    for k in SCHEMA:
        expected += [f"{k['key']}[{i}]" for i in range(k["length"])] if k["kind"] == "vector" else [k["key"]]
    assert Scenario.keys() == expected
    sc = importlib.import_module("lfsmc.scenario")
    sim = importlib.import_module("lfsmc.simulate")  # lfsmc.simulate is also a function

    assert sc.MAX_RECORD_SAMPLES == sim.MAX_RECORD_SAMPLES == _lfsmc.MAX_RECORD_SAMPLES == 10_000_000
    assert sc.MAX_METRICS_SAMPLES == _lfsmc.MAX_RUN_SAMPLES
    assert sc.MAX_SUBSTEPS == _lfsmc.MAX_SUBSTEPS == KEYS["sim.substeps"]["max"]
    assert sc.COINCIDENT_DISTANCE == _lfsmc.COINCIDENT_DISTANCE
    assert sc.LAWS == KEYS["leader.law"]["choices"] == KEYS["follower.law"]["choices"]
    # the modules that held copies of the core's limits and rounding hold none any more
    for path in (ROOT / "python" / "lfsmc" / name for name in ("scenario.py", "simulate.py")):
        text = path.read_text(encoding="utf-8")
        for literal in (r"10_?000_?000\b", r"1_?000_?000_?000\b", r"1e-0?9\b", r"math\.floor"):
            assert not re.search(r"(?<![\w.])" + literal, text), (path.name, literal)


def test_the_docs_and_the_section_classes_are_what_the_schema_generates() -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "scenario-docs"), "--check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr


# ------------------------------------------------------------------- how values look


def old_show(value: Any) -> str:
    """What the Python package printed before the core did (the reference for numbers and
    strings): repr, strings as JSON, one line, at most 80 characters."""
    text = json.dumps(value, ensure_ascii=False) if isinstance(value, str) else repr(value)
    text = " ".join(text.split())
    return text if len(text) <= 80 else text[:77] + "..."


@given(st.floats() | st.integers(-(2**300), 2**300) | st.text())
def test_the_core_prints_numbers_and_strings_as_python_did(value: Any) -> None:
    assert _lfsmc.show(value) == old_show(value)


def test_the_core_prints_other_values_on_one_line() -> None:
    assert _lfsmc.show([1, 2.5, "x", True, None]) == '[1, 2.5, "x", true, null]'
    assert _lfsmc.show({"l": np.float64(0.11)}) == '{"l": 0.11}'
    assert _lfsmc.show(np.array([1.0, 2.0])) == "[1.0, 2.0]"
    assert _lfsmc.show((1e-7, 1e16)) == "[1e-07, 1e+16]"
    assert _lfsmc.show(10**5000) == "<an integer too long to print>"


# --------------------------------------------------------------------- the paths

# Sweeps run the base scenario; a short one keeps the runs that are valid quick.
BASE = Scenario().with_value("sim.t_final", 0.05)
BASE_TABLE = BASE.to_dict()


def outcome(call: Any, *args: Any, **kwargs: Any) -> str | None:
    """None where ``call`` accepts, else its one-line ScenarioError."""
    try:
        call(*args, **kwargs)
    except ScenarioError as error:
        message = str(error)
        assert "\n" not in message
        return message
    return None


def nested(changes: dict[str, Any]) -> dict[str, Any]:
    """BASE's table with {dotted key: value} set (sections created as needed)."""
    table = BASE.to_dict()
    for key, value in changes.items():
        *path, name = key.split(".")
        section = table
        for part in path:
            section = section[part]
        section[name] = value
    return table


def toml_text(table: dict[str, Any]) -> str | None:
    try:
        return tomli_w.dumps(table)
    except TypeError:  # None has no TOML form
        return None


def sweep_value(value: Any) -> float | None:
    """The float a sweep would carry for ``value``, where it is a number a float holds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if isinstance(value, float) or x == value else None


def sweep_outcome(keys: list[str], values: list[float]) -> str | None:
    _, _, kinds, messages, _ = _lfsmc.run_batch(
        BASE._core, keys, np.array([values], dtype=np.float64), np.zeros(1, dtype=np.uint64), 1
    )
    # a run that starts and then stops early (it diverges, say) was not refused
    return messages[0] if kinds[0] == "invalid" else None


def every_path(changes: dict[str, Any], construct: Any = None, sweep: tuple | None = None) -> dict[str, str | None]:
    """The outcome of BASE with ``changes`` on every path that can carry them."""
    table = nested(changes)
    out = {"from_dict": outcome(Scenario.from_dict, table)}
    if construct is not None:
        out["constructor"] = outcome(construct)
    text = toml_text(table)
    if text is not None:
        out["toml"] = outcome(Scenario.from_toml_string, text)
    out["core"] = outcome(_lfsmc.Scenario.from_table, table)
    if sweep is not None:
        out["sweep"] = sweep_outcome(*sweep)
    return out


def assert_one_outcome(outcomes: dict[str, str | None]) -> str | None:
    assert len(set(outcomes.values())) == 1, outcomes
    return next(iter(outcomes.values()))


# ----------------------------------------------------------------- bad values by key

NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])
NOT_NUMBERS = st.sampled_from(["x", "", "0.11", True, False, None, {"a": 1}]) | st.text(max_size=100)
HUGE = st.integers(2**1024, 2**1100) | st.integers(-(2**1100), -(2**1024))


def breaking(rule: str) -> st.SearchStrategy:
    """Numbers that break a numeric rule (floats and ints)."""
    at_most_0 = st.floats(max_value=0.0, allow_nan=False) | st.integers(max_value=0)
    below_0 = st.floats(max_value=0.0, exclude_max=True, allow_nan=False) | st.integers(max_value=-1)
    return (
        NONFINITE
        | {
            "finite": NONFINITE,
            "finite, heading |theta| <= 1e+06": NONFINITE,  # the heading's bound: tests/test_bounds.py
            "> 0": at_most_0,
            ">= 0": below_0,
            "> 0 and < 1": at_most_0 | st.floats(min_value=1.0, allow_nan=False) | st.integers(min_value=1),
            "> 0 and <= 1": at_most_0 | st.floats(min_value=1.0, exclude_min=True, allow_nan=False) | st.integers(2),
            ">= 0 and <= 1": below_0 | st.floats(min_value=1.0, exclude_min=True, allow_nan=False) | st.integers(2),
        }[rule]
    )


def bad_scalar(key: dict[str, Any]) -> st.SearchStrategy:
    """Values that a float key refuses: wrong types, huge ints, numbers that break its rule."""
    return breaking(key["rule"]) | NOT_NUMBERS | HUGE | st.lists(st.floats(), max_size=3)


def bad_value(key: dict[str, Any]) -> st.SearchStrategy:
    kind = key["kind"]
    if kind == "float":
        return bad_scalar(key)
    if kind == "vector":
        n = key["length"]
        good = st.floats(0.5, 1.0)  # within every rule
        one_bad = st.tuples(
            st.integers(0, n - 1), bad_scalar(key) | NOT_NUMBERS, st.lists(good, min_size=n, max_size=n)
        )
        with_bad = one_bad.map(lambda t: [t[1] if i == t[0] else x for i, x in enumerate(t[2])])
        wrong_length = st.lists(good, max_size=6).filter(lambda v: len(v) != n)
        return with_bad | wrong_length | wrong_length.map(tuple) | breaking(key["rule"]) | NOT_NUMBERS
    if kind == "int":
        low, high = key["min"], key["max"]
        out_of_range = st.integers(max_value=low - 1) | st.integers(min_value=high + 1)
        return out_of_range | st.floats() | st.booleans() | NOT_NUMBERS | st.lists(st.integers(1, 3), max_size=2)
    if kind == "bool":
        return (
            st.text(max_size=20) | st.floats() | st.integers() | NOT_NUMBERS.filter(lambda v: not isinstance(v, bool))
        )
    if kind == "text":  # wrong types, and strings too long for any text key
        return (
            st.floats()
            | st.integers()
            | st.booleans()
            | st.just("x" * 1025)
            | st.lists(st.text(max_size=3), max_size=2)
        )
    if kind == "points":
        point = st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2)
        bad_point = st.lists(st.floats(-1.0, 1.0), max_size=3).filter(lambda p: len(p) != 2) | NONFINITE.map(
            lambda x: [x, 0.0]
        )
        too_few = st.lists(point, max_size=max(0, key["min"] - 1)) if key["min"] > 0 else st.nothing()
        one_bad = st.tuples(st.lists(point, min_size=key["min"], max_size=key["min"]), bad_point).map(
            lambda t: [*t[0], t[1]]
        )
        return NOT_NUMBERS | st.floats() | too_few | one_bad
    choices = key["choices"]
    return st.text(max_size=20).filter(lambda s: s not in choices) | st.floats() | st.integers() | NOT_NUMBERS


def sweep_of(key: dict[str, Any], value: Any) -> tuple | None:
    """The sweep that sets ``value`` at ``key``, where a sweep can (numbers only)."""
    if key["kind"] in ("choice", "bool") or key["key"] == "sim.seed":
        return None  # strings are set by Python; a sweep's seed comes from its seeds
    if key["kind"] == "vector":
        if not isinstance(value, list) or len(value) != key["length"]:
            return None
        floats = [sweep_value(v) for v in value]
        if any(x is None for x in floats):
            return None
        keys = [f"{key['key']}[{i}]" for i in range(key["length"])]
        return keys, floats
    x = sweep_value(value)
    if x is None or (key["kind"] == "int" and isinstance(value, float) and x.is_integer()):
        # a sweep carries floats: it takes 2.0 for an integer key, which Python refuses
        return None
    return [key["key"]], [x]


def constructor(key: dict[str, Any], value: Any) -> Any:
    cls = CLASSES[key["section"]]
    kwargs = {attr(key["name"]): value}
    if cls is Disturbance:
        kwargs["_section"] = key["section"]
    return lambda: cls(**kwargs)


@pytest.mark.parametrize("dotted", list(KEYS))
@settings(max_examples=40)
@given(data=st.data())
def test_a_bad_value_is_refused_alike_on_every_path(dotted: str, data: st.DataObject) -> None:
    key = KEYS[dotted]
    value = data.draw(bad_value(key), label="value")
    message = assert_one_outcome(every_path({dotted: value}, constructor(key, value), sweep_of(key, value)))
    assert message is not None
    assert re.match(re.escape(dotted) + r"(\[\d\])?: must (be|have) ", message), message


# ------------------------------------------------------------- rules across keys


@settings(max_examples=100)
@given(st.floats(1e-3, 10.0), st.floats(1e-3, 10.0), st.floats(1e-3, 1e3))
@example(0.1, 0.2, 12.0)  # stall < free
@example(0.2, 0.2, 12.0)  # stall = free
@example(1.99, math.nextafter(1.99, 0), 12.0)  # an ulp apart: a zero back-EMF constant
def test_the_motor_rules_are_refused_alike_on_every_path(stall: float, free: float, voltage: float) -> None:
    changes = {"plant.stall_current": stall, "plant.free_current": free, "plant.voltage": voltage}
    construct = lambda: Plant(stall_current=stall, free_current=free, voltage=voltage)  # noqa: E731
    sweep = (list(changes), list(changes.values()))
    message = assert_one_outcome(every_path(changes, construct, sweep))
    if message is not None:
        assert message.startswith(
            ("plant.stall_current, plant.free_current: ", "plant.free_current, plant.stall_current, plant.voltage: ")
        ), message
    if stall <= free:
        assert (
            message
            == f"plant.stall_current, plant.free_current: stall_current must be > free_current (got {stall!r} <= {free!r})"
        )


# ratios of at most 1e4 samples (valid runs stay quick) or beyond the limit
RATIO = st.floats(1.0, 1e4) | st.floats(1.0000001e9, 1e300) | st.just(math.inf)


@settings(max_examples=100)
@given(st.floats(1e-300, 1.0), RATIO)
@example(1e-3, 1e10)
@example(5e-324 * 2**52, math.inf)
def test_the_sample_count_is_refused_alike_on_every_path(ts: float, ratio: float) -> None:
    t_final = min(ts * ratio, 1.7e308)
    changes = {"sim.ts": ts, "sim.t_final": t_final}
    construct = lambda: Sim(ts=ts, t_final=t_final)  # noqa: E731
    sweep = (list(changes), list(changes.values()))
    message = assert_one_outcome(every_path(changes, construct, sweep))
    if message is None:
        assert Sim(ts=ts, t_final=t_final).n_samples() <= _lfsmc.MAX_RUN_SAMPLES
    else:
        assert message.startswith("sim.t_final, sim.ts: the run would have "), message


def follower_near(leader: list[float], l: float, d: float, bearing: float, heading: float) -> list[float]:
    """A follower pose whose front point is d from the leader's, at ``bearing``."""
    x, y, theta = leader
    cx, cy = x + l * math.cos(theta) + d * math.cos(bearing), y + l * math.sin(theta) + d * math.sin(bearing)
    return [cx - l * math.cos(heading), cy - l * math.sin(heading), heading]


ANGLE = st.floats(-math.pi, math.pi)
NEAR = st.sampled_from([0.0, 1e-12, 5e-10, 1e-9, 2e-9, 1e-6])


@settings(max_examples=100)
@given(st.lists(st.floats(-10, 10), min_size=2, max_size=2), ANGLE, st.floats(0.01, 1.0), NEAR, ANGLE, ANGLE)
def test_coincident_front_points_are_refused_alike_on_every_path(
    xy: list[float], theta: float, l: float, d: float, bearing: float, heading: float
) -> None:
    leader = [*xy, theta]
    follower = follower_near(leader, l, d, bearing, heading)
    changes = {"leader.pose": leader, "follower.pose": follower, "robot.l": l}

    def construct() -> Scenario:
        return BASE.replace(robot=Robot(l=l), leader=Leader(pose=leader), follower=Follower(pose=follower))

    message = assert_one_outcome(every_path(changes, construct))
    if message is not None:
        assert message.startswith("leader.pose, follower.pose: the front points coincide (d = "), message
    if d == 0.0 and message is None:
        pytest.fail("a follower on the leader's front point must be refused")


def test_a_sweep_refuses_coincident_front_points_with_the_schemas_line() -> None:
    pose = list(BASE.leader.pose)
    python = outcome(BASE.with_value, "follower.pose", pose)
    sweep = sweep_outcome([f"follower.pose[{i}]" for i in range(3)], pose)
    assert python is not None and sweep == python


def test_the_front_points_may_not_overflow() -> None:
    changes = {"robot.l": 1e308, "leader.pose": [1e308, 0.0, 0.0]}
    message = assert_one_outcome(
        every_path(changes, lambda: BASE.replace(robot=Robot(l=1e308), leader=Leader(pose=(1e308, 0.0, 0.0))))
    )
    assert (
        message == "leader.pose, follower.pose, robot.l: the front points (x + l cos theta, y + l sin theta) overflow"
    )


# ------------------------------------------------------------------- structure


@pytest.mark.parametrize(
    ("table", "line"),
    [
        ({"simm": {}}, 'unknown section "simm"'),
        ({"disturbance": {"middle": {}}}, 'unknown section "disturbance.middle"'),
        ({"disturbance": 3}, "disturbance: must be a table (got 3)"),
        ({"follower": {"lamda": [1, 1]}}, 'follower: unknown key "lamda"'),
        ({"robot": [0.11]}, "robot: must be a table (got [0.11])"),
    ],
)
def test_structural_refusals_are_alike_on_every_path(table: dict[str, Any], line: str) -> None:
    outcomes = {
        "from_dict": outcome(Scenario.from_dict, table),
        "toml": outcome(Scenario.from_toml_string, tomli_w.dumps(table)),
        "core": outcome(_lfsmc.Scenario.from_table, table),
    }
    assert assert_one_outcome(outcomes) == line


def test_dotted_key_refusals_are_the_cores() -> None:
    core = _lfsmc.Scenario.from_table({})
    for key in ("follower.lamda[0]", "robot", "follower.pose[3]", "sim.ts[0]", "sim ts"):
        line = outcome(Scenario().get, key)
        assert line is not None and line == outcome(core.get, key) == outcome(core.with_value, key, 1.0)


def test_any_number_of_pythons_number_tower_is_a_number() -> None:
    from fractions import Fraction

    assert Robot(l=Fraction(1, 2)).l == 0.5 and type(Robot(l=Fraction(1, 2)).l) is float
    assert Sim(substeps=np.int16(3)).substeps == 3
    assert Leader(pose=np.array([1, 2, 3], dtype=np.float32)).pose == (1.0, 2.0, 3.0)
    # a Fraction is a real number, not an integer (as before); the core sees its float()
    assert outcome(Sim, substeps=Fraction(3, 1)) == "sim.substeps: must be an integer >= 1 and <= 1000 (got 3.0)"
    assert outcome(Robot, l=np.bool_(True)) == "robot.l: must be a finite number (got true)"
