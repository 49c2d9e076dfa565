"""The same bits whichever way a run is computed (docs/determinism.md).

- every law's controller, stepped from random states in the four lanes of a lock-step
  group and one run at a time, gives the same bits (hypothesis);
- a wheel-level, noisy, disturbed robust run and a sweep table are the same bits on the
  AVX2 path and on the baseline (SSE2) path of the instruction-set dispatch;
- the build identifier is recorded where results are stored.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lfsmc
from lfsmc import _lfsmc
from lfsmc.scenario import LAWS
from metrics_compare import same_metrics

L = 0.11

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
positive = st.floats(0.05, 20.0, allow_nan=False, allow_infinity=False)


def scenario_core(
    law: str, lambda_: tuple[float, float], m: tuple[float, float], threshold: float, margin: float
) -> object:
    s = lfsmc.Scenario.paper().to_dict()
    for who in ("leader", "follower"):
        s[who].update(law=law, m=list(m), speed_margin=margin)
        s[who]["lambda"] = list(lambda_)
    s["follower"]["singular_threshold"] = threshold
    return lfsmc.Scenario.from_dict(s).core


@st.composite
def follower_state(draw: st.DrawFn) -> list[float]:
    """(d, alpha) anywhere, or next to the singular bearing cos alpha = -l/d; integrators,
    a governor mode, a leader term."""
    d = draw(st.floats(0.02, 2.0))
    if d > L and draw(st.booleans()):
        alpha = math.acos(-L / d) * draw(st.sampled_from([1.0, -1.0])) + draw(st.floats(-0.05, 0.05))
    else:
        alpha = draw(st.floats(-math.pi, math.pi))
    rest = [draw(finite) for _ in range(4)]
    mode = float(draw(st.integers(0, 2)))
    term = [draw(finite), draw(finite)]
    return [d, alpha, 0.0, *rest, mode, *term, 0.0, 0.0]


@st.composite
def leader_state(draw: st.DrawFn) -> list[float]:
    """A pose up to 30 m from a reference point (far starts saturate the limit), integrators
    and a reference velocity."""
    pose = [draw(st.floats(-30.0, 30.0)), draw(st.floats(-30.0, 30.0)), draw(st.floats(-50.0, 50.0))]
    rest = [draw(finite) for _ in range(4)]
    return [*pose, *rest, 0.0, draw(finite), draw(finite), draw(finite), draw(finite)]


@st.composite
def group(draw: st.DrawFn, role: str) -> tuple[list[object], np.ndarray]:
    law = draw(st.sampled_from(LAWS))
    scenarios = [
        scenario_core(
            law,
            (draw(positive), draw(positive)),
            (draw(st.floats(0.0, 1.0)), draw(st.floats(0.0, 1.0))),
            draw(st.floats(0.01, 0.5)),
            draw(st.floats(0.1, 1.0)),
        )
        for _ in range(4)
    ]
    states = [draw(follower_state() if role == "follower" else leader_state()) for _ in range(4)]
    return scenarios, np.array(states, dtype=np.float64)


@settings(max_examples=300)
@given(data=st.data(), role=st.sampled_from(["leader", "follower"]))
def test_every_law_gives_the_same_bits_in_lanes_and_alone(data: st.DataObject, role: str) -> None:
    scenarios, states = data.draw(group(role))
    lanes, alone = _lfsmc.step_lanes(role, scenarios, states)
    assert lanes.shape == alone.shape == (4, 13)
    assert np.isfinite(lanes[:, :10]).all()
    # NaN only where the leader has no det B / mode, and then in both
    assert np.array_equal(lanes.view(np.uint64), alone.view(np.uint64)) or (
        np.array_equal(np.isnan(lanes), np.isnan(alone))
        and np.array_equal(np.nan_to_num(lanes).view(np.uint64), np.nan_to_num(alone).view(np.uint64))
    )


def rough_scenario() -> lfsmc.Scenario:
    """The experiment's wheel-level plant with noise, quantisation, disturbances on both
    robots, and the robust laws: every part of the model in one run."""
    return lfsmc.Scenario.from_dict(
        {
            "plant": {"kind": "wheels"},
            "leader": {"law": "robust"},
            "follower": {"law": "robust", "pose": [0.9, 0.2, -1.0]},
            "measurement": {"position_resolution": 5e-4, "position_noise": 1e-3, "heading_noise": 2e-3},
            "disturbance": {
                "leader": {"kind": "sine", "amplitude": [0.01, 0.05], "frequency": [0.5, 5.0]},
                "follower": {"kind": "bounded-random", "amplitude": [0.02, 0.1], "hold": 0.05},
            },
            "sim": {"t_final": 15.0, "seed": 11},
        }
    )


SWEEP = {
    "grid": {"follower.law": ["paper", "robust"]},
    "random": {
        "follower.pose[0]": {"uniform": [-0.6, 0.6]},
        "follower.pose[2]": {"uniform": [-3.0, 3.0]},
        "measurement.position_noise": {"uniform": [0.0, 2e-3]},
    },
    "sweep": {"samples": 12, "seed": 5},
}


def run_on(path: str) -> tuple[dict[str, np.ndarray], dict, object]:
    previous = _lfsmc.simd_path()
    _lfsmc.set_simd_path(path)
    try:
        run = lfsmc.simulate(rough_scenario())
        base = rough_scenario().replace(sim=lfsmc.Sim(t_final=5.0, seed=0)).to_dict()
        table = lfsmc.sweep({**SWEEP, "sweep": {**SWEEP["sweep"], "base": lfsmc.Scenario.from_dict(base)}}, workers=2)
    finally:
        _lfsmc.set_simd_path(previous)
    return {k: np.asarray(v) for k, v in run.arrays.items()}, run.metrics(), table


@pytest.mark.skipif(len(_lfsmc.simd_paths()) < 2, reason="this CPU has one instruction-set path only")
@pytest.mark.parametrize("path", [p for p in _lfsmc.simd_paths() if p != "baseline"])
def test_every_instruction_set_path_gives_the_baselines_bits(path: str) -> None:
    (arrays_a, metrics_a, table_a), (arrays_b, metrics_b, table_b) = run_on(path), run_on("baseline")
    assert set(arrays_a) == set(arrays_b)
    for name, a in arrays_a.items():
        assert a.tobytes() == arrays_b[name].tobytes(), name
    assert same_metrics(metrics_a, metrics_b)
    assert len(table_a) == 24
    assert table_a.equals(table_b)
    numeric = table_a.select_dtypes("number")
    assert numeric.to_numpy().tobytes() == table_b.select_dtypes("number").to_numpy().tobytes()


def test_an_unknown_or_unsupported_path_is_refused() -> None:
    with pytest.raises(lfsmc.ScenarioError, match="simd: must be"):
        _lfsmc.set_simd_path("sse9")


def test_the_build_identifier_names_the_version_and_the_numerics() -> None:
    assert _lfsmc.BUILD.startswith(f"lfsmc {lfsmc.__version__} (numerics ")


def test_the_build_is_recorded_in_run_files_and_sweep_tables(tmp_path) -> None:
    run = lfsmc.simulate(lfsmc.Scenario.paper().with_value("sim.t_final", 1.0))
    run.save(tmp_path / "run.npz")
    assert lfsmc.SimulationResult.load(tmp_path / "run.npz").build == _lfsmc.BUILD
    with np.load(tmp_path / "run.npz") as npz:
        assert str(npz["build"]) == _lfsmc.BUILD
    import pyarrow.parquet as pq

    lfsmc.sweep({"grid": {"formation.d_star": [0.3, 0.4]}, "sweep": {"base": "paper"}}, out=tmp_path / "t.parquet")
    info = json.loads(pq.read_schema(tmp_path / "t.parquet").metadata[b"lfsmc.sweep"])
    assert info["build"] == _lfsmc.BUILD


def test_resume_refuses_parts_written_by_another_build(tmp_path) -> None:
    spec = {"grid": {"formation.d_star": [0.3, 0.4, 0.5]}, "sweep": {"base": "paper"}}
    out = tmp_path / "t.parquet"
    parts = tmp_path / "t.parquet.parts"
    parts.mkdir()
    (parts / "manifest.json").write_text(
        json.dumps({"format": "lfsmc-sweep-1", "digest": "x", "build": "lfsmc 0.0.1 (numerics 0)"})
    )
    with pytest.raises(lfsmc.ScenarioError, match=r"written by lfsmc 0\.0\.1 \(numerics 0\), but this is lfsmc "):
        lfsmc.sweep(spec, out=out, resume=True)
