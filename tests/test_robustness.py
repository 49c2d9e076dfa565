"""The law variants of docs/robustness.md: reduction to the paper's law, the input limit,
anti-windup through a long saturation, and the headline study on a CI-sized sample.

The governor's guarantee (it never commands a target on the singular set or inside its
margin) and the crossing term's algebra are proved on the core's own functions in
rust/core/model/governor.rs and rust/core/model/crossing.rs (`cargo test`).
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import lfsmc
from lfsmc.scenario import LAWS
from metrics_compare import same_metrics

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("robustness_study", ROOT / "studies" / "robustness.py")
study = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(study)

#: the wheels' limit of the variants with the defaults: 0.9 * 55.5 rad/s * 0.03 m [m/s]
RIM_LIMIT = 0.9 * 55.5 * 0.03


def with_laws(
    scenario: lfsmc.Scenario, leader: str, follower: str | None = None, safety: str = "off"
) -> lfsmc.Scenario:
    """Both robots on these laws; the safety filter (on by default with "robust",
    tests/test_safety.py) off, so that these tests see the laws alone."""
    table = scenario.to_dict()
    table["leader"]["law"] = leader
    table["follower"]["law"] = follower or leader
    table["leader"]["safety"] = table["follower"]["safety"] = safety
    return lfsmc.Scenario.from_dict(table)


def same_record(a, b) -> bool:
    return all(np.array_equal(a.arrays[k], b.arrays[k]) for k in a.arrays)


# ------------------------------------------------------------------------ reduction


@pytest.mark.parametrize("law", [law for law in LAWS if law != "paper"])
def test_every_variant_is_the_paper_law_on_the_paper_scenario(law):
    """Nothing limits on the paper scenario (its largest wheel demand is 1.13 m/s of the
    1.50 allowed, its smallest |det B| 0.32): the record is the paper's, bit for bit."""
    paper = lfsmc.simulate(lfsmc.Scenario.paper())
    variant = lfsmc.simulate(with_laws(lfsmc.Scenario.paper(), law))
    assert same_record(paper, variant)
    assert same_metrics(paper.metrics(), variant.metrics())


def test_near_the_formation_the_combined_law_is_the_papers():
    """Starts a few cm and degrees off the formation: the same record bit for bit, so the
    same local behaviour (docs/robustness.md, local behaviour)."""
    for pose in study.formation_starts(5):
        base = (
            lfsmc.Scenario.paper().with_value("leader.pose", list(pose[:3])).with_value("follower.pose", list(pose[3:]))
        )
        assert same_record(lfsmc.simulate(base), lfsmc.simulate(with_laws(base, "robust")))


@pytest.mark.parametrize("law", ["governor", "crossing"])
def test_follower_only_variants_leave_the_leader_on_the_papers_law(law):
    s = lfsmc.Scenario.experiment().with_value("sim.t_final", 10.0)
    paper = lfsmc.simulate(s)
    variant = lfsmc.simulate(with_laws(s, law, "paper"))
    assert same_record(paper, variant)


# ---------------------------------------------------------------------- input limit


@pytest.mark.parametrize("law", ["limit", "robust"])
def test_bounded_laws_never_ask_a_wheel_for_more_than_the_limit(law):
    for pose in study.draw_starts(6, seed=3):
        s = (
            study.base_scenario(law)
            .with_value("leader.pose", list(pose[:3]))
            .with_value("follower.pose", list(pose[3:]))
            .with_value("sim.t_final", 20.0)
        )
        run = lfsmc.simulate(s)
        for who in ("u_leader", "u_follower"):
            u = run.arrays[who]
            need = np.abs(u[:, 0]) + 0.1 * np.abs(u[:, 1])
            assert need.max() <= RIM_LIMIT * (1 + 1e-12)


def test_the_limit_keeps_the_curvature():
    """One scale factor on both inputs: where the limit acts, omega / v is the law's."""
    pose = study.draw_starts(1, seed=5)[0]
    s = (
        lfsmc.Scenario.paper()
        .with_value("leader.pose", list(pose[:3]))
        .with_value("follower.pose", list(pose[3:]))
        .with_value("sim.t_final", 2.0)
    )
    free = lfsmc.simulate(s).arrays["u_leader"][0]
    bounded = lfsmc.simulate(with_laws(s, "limit")).arrays["u_leader"][0]  # same sample 0 state
    assert abs(bounded[0]) + 0.1 * abs(bounded[1]) == pytest.approx(RIM_LIMIT, rel=1e-12)
    assert bounded[1] / bounded[0] == pytest.approx(free[1] / free[0], rel=1e-12)
    assert np.sign(bounded).tolist() == np.sign(free).tolist()


# ----------------------------------------------------------------------- anti-windup


def _far_start(law: str) -> lfsmc.SimulationResult:
    """The leader 25 m from its circle on the wheels plant (about 17 s at full wheel speed),
    the follower beside it: both inputs saturate for a long time."""
    s = (
        study.base_scenario(law)
        .with_value("leader.pose", [20.0, -15.0, 0.0])
        .with_value("follower.pose", [19.8, -14.7, 0.2])
    )
    return lfsmc.simulate(s)


def _integrals(run: lfsmc.SimulationResult, who: str, beta) -> np.ndarray:
    """z = (sigma - e) / beta from the record (exact sensing, e the controller's own)."""
    e = run.arrays["e_leader"] if who == "leader" else run.arrays["e_eta"]
    return (run.arrays[f"sigma_{who}"] - e) / np.asarray(beta)


def test_anti_windup_keeps_the_integrators_bounded_and_the_loop_recovers():
    """For the leader, "robust" is exactly "limit" plus anti-windup: the same bounded input,
    with and without conditional integration."""
    beta = lfsmc.Scenario.paper().leader.beta
    limit, robust, aw = _far_start("limit"), _far_start("robust"), _far_start("anti-windup")
    # without anti-windup the integral of e grows with the whole transient (~25 m x 17 s)
    # and the leader never gets back to its circle
    assert np.abs(_integrals(limit, "leader", beta)).max() > 100.0
    assert limit.metrics()["final_e_leader"] > 1.0
    # conditional integration holds z and nu while the input is over the limit (with the
    # input bounded, or not)
    for run in (robust, aw):
        assert np.abs(_integrals(run, "leader", beta)).max() < 1.0
        assert np.abs(run.arrays["nu_leader"]).max() < 0.1
    # and the loop recovers: the leader is on its circle within 30 s, the formation is
    # reached within the run, every value finite
    m = robust.metrics()
    assert m["settling_time_leader"] < 30.0
    assert m["converged"] and robust.completed
    assert all(np.isfinite(a).all() for a in robust.arrays.values())
    assert np.abs(robust.arrays["sigma_follower"]).max() < 0.05 * np.abs(limit.arrays["sigma_follower"]).max()


# ---------------------------------------------------------------------- the study


def test_study_draws_are_a_sweep_files_draws():
    """The study draws start j as a sweep file's [random] table would (docs/studies.md), so
    the same study as a sweep file gives the same runs."""
    table = "\n".join(f'"{key}" = {{ uniform = [{lo}, {hi}] }}' for key, lo, hi in study.RANDOM)
    spec = lfsmc.SweepSpec.from_toml_string(f"[sweep]\nseed = 1\nsamples = 4\n[random]\n{table}\n")
    starts = study.draw_starts(4, seed=1)
    for j in range(4):
        raw = np.array(spec.draw(j))
        assert np.array_equal(starts[j, :3], raw[:3])
        assert np.array_equal(starts[j, 3:], raw[:3] + raw[3:])
    assert np.array_equal(study.run_seeds(np.arange(4), 1), spec.run_seeds(np.arange(4)))


def test_the_sweep_file_is_the_study():
    """studies/robustness.toml (the study as a sweep file, with relative_to offsets) draws the
    study's starts and gives its metrics, run for run (first 30 starts of each law)."""
    import tomllib

    table = tomllib.loads((ROOT / "studies" / "robustness.toml").read_text())
    table["sweep"]["samples"] = 30
    spec = lfsmc.SweepSpec.from_dict(table, base_dir=ROOT / "studies")
    runs = lfsmc.sweep(spec, workers=2)
    starts = study.draw_starts(30, seed=1)
    for i, law in enumerate(LAWS):
        rows = runs[runs["law"] == i]
        assert (rows["leader.law"] == law).all() and (rows["follower.law"] == law).all()
        poses = rows[[f"{r}.pose[{c}]" for r in ("leader", "follower") for c in range(3)]].to_numpy()
        assert np.array_equal(poses, starts)
        alone = study.run_law(law, starts)
        for name in lfsmc.METRIC_NAMES:
            np.testing.assert_array_equal(rows[name].to_numpy(), alone[name], err_msg=f"{law}: {name}")


def test_headline_study_on_a_ci_sample():
    """The headline of docs/robustness.md on its first 200 starts: the combined law reaches
    the formation from at least 95% of them on the wheels plant (all 200 at the time of
    writing) with every value finite; the paper's law from about half. The full size is
    the benchmark benches/robustness.py."""
    poses = study.draw_starts(200, seed=1)
    robust = study.summarise(study.run_law("robust", poses))
    paper = study.summarise(study.run_law("paper", poses))
    assert robust["success"] >= 0.95
    assert robust["non_finite"] == 0 and sum(robust["stopped"].values()) == 0
    assert paper["success"] < 0.7
    assert robust["peak_v_follower_mps"]["p99"] <= RIM_LIMIT * (1 + 1e-12)


def test_success_map_bins_every_run():
    d0 = np.array([0.05, 0.95, 1.5, 0.3])
    a0 = np.array([-math.pi, math.pi, 0.0, 1.0])
    m = study.success_map(d0, a0, np.array([True, False, True, True]))
    assert np.nansum(np.isfinite(m)) == 4
    assert m[0, 0] == 1.0 and m[-1, -1] == 0.0
