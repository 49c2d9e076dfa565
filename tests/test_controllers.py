"""The controller families of the comparison (docs/comparison.md) and feed-forward, each
against the independent numpy implementation of tests/reference_model.py: every recorded
array to 1e-9, on both robots, with and without feed-forward, far from the singular set."""

from __future__ import annotations

import numpy as np
import pytest

import lfsmc
import reference_model as ref
from lfsmc import Scenario

REF_TOL = 1e-9

#: gains that make each family converge on the paper's start (channels: x, y for the
#: leader; d, alpha for the follower)
FAMILIES = {
    "paper": {},
    "super-twisting": {"k1": [1.0, 1.5], "k2": [0.4, 0.6]},
    "first-order-smc": {"k": [2.0, 3.0], "k_sw": [0.05, 0.08], "boundary_layer": [0.02, 0.05]},
    "proportional": {"k": [2.0, 3.0]},
}


def scenario(controller: str, who: str, leader_ff: bool, follower_ff: bool) -> Scenario:
    table = {
        "leader": {"feedforward": leader_ff},
        "follower": {"feedforward": follower_ff},
        "sim": {"t_final": 20.0},
    }
    robots = ("leader", "follower") if who == "both" else (who,)
    for robot in robots:
        table[robot].update(controller=controller, **FAMILIES[controller])
    return Scenario.from_dict(table)


@pytest.mark.parametrize("controller", list(FAMILIES))
@pytest.mark.parametrize(
    ("who", "leader_ff", "follower_ff"),
    [("both", False, False), ("both", True, True), ("leader", True, False), ("follower", False, True)],
)
def test_each_family_agrees_with_the_reference_model(
    controller: str, who: str, leader_ff: bool, follower_ff: bool
) -> None:
    s = scenario(controller, who, leader_ff, follower_ff)
    run = lfsmc.simulate(s)
    expected = ref.simulate_reference(s.to_dict())
    assert run.completed
    assert not run.singular.any() and np.min(np.abs(run.det_b)) > 0.2  # the exact inverse throughout
    for name, values in expected.items():
        assert run[name].shape == values.shape, name
        assert np.max(np.abs(run[name] - values)) <= REF_TOL, (name, np.max(np.abs(run[name] - values)))


@pytest.mark.parametrize("controller", list(FAMILIES))
def test_each_family_reaches_the_formation(controller: str) -> None:
    """The families with an integrator reach the bands alone; the static ones (no
    integrator) lag a moving reference by |chi*'| / k, so they need the feed-forward."""
    static = controller in ("first-order-smc", "proportional")
    run = lfsmc.simulate(scenario(controller, "both", static, static).with_value("sim.t_final", 40.0))
    m = run.metrics()
    assert m["converged"], (controller, m["max_abs_e_d_tail"], m["max_abs_e_alpha_tail"], m["max_e_leader_tail"])


def test_leader_feedforward_removes_the_reference_lag() -> None:
    """Without chi*' fed forward the paper's leader lags its reference by about 2.4 mm
    (docs/experiment.md); with it, the lag is the integrators' residue only."""
    lag = {
        ff: lfsmc.simulate(scenario("proportional", "leader", ff, False)).metrics()["rms_e_leader"]
        for ff in (False, True)
    }
    assert lag[True] < 0.01 * lag[False], lag


def test_the_paper_scenario_with_controller_paper_keeps_its_record_bit_for_bit() -> None:
    a = lfsmc.simulate(Scenario.paper())
    b = lfsmc.simulate(
        Scenario.paper().with_value("follower.controller", "paper").with_value("leader.controller", "paper")
    )
    for name in a.arrays:
        assert a[name].tobytes() == b[name].tobytes(), name


def test_the_other_families_keys_are_accepted_and_unused() -> None:
    base = lfsmc.simulate(Scenario.paper().with_value("sim.t_final", 5.0))
    other = Scenario.paper().with_value("sim.t_final", 5.0)
    for key, value in {
        "k1": [9.0, 9.0],
        "k2": [7.0, 7.0],
        "k": [5.0, 5.0],
        "k_sw": [3.0, 3.0],
        "boundary_layer": [0.5, 0.5],
    }.items():
        other = other.with_value(f"follower.{key}", value).with_value(f"leader.{key}", value)
    run = lfsmc.simulate(other)
    for name in base.arrays:
        assert base[name].tobytes() == run[name].tobytes(), name
