"""lfsmc's laws and plant as python-control systems (lfsmc.adapters.control): interconnected by
their signal names and run by input_output_response, they reproduce lfsmc.simulate on the
kinematic plant."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import lfsmc
from lfsmc.adapters import control as adapter

PAPER = lfsmc.Scenario.paper().with_value("sim.t_final", 20.0)


def _robust_feedforward() -> lfsmc.Scenario:
    s = PAPER.with_value("sim.t_final", 10.0)
    for key, value in {
        "leader.law": "robust",
        "follower.law": "robust",
        "follower.feedforward": True,
        "leader.feedforward": True,
        "sim.substeps": 2,
        "follower.pose": [0.9, 0.3, -2.0],
        # the adapter wraps the laws, not the safety filter (docs/integration.md)
        "leader.safety": "off",
        "follower.safety": "off",
    }.items():
        s = s.with_value(key, value)
    return s


def _outputs(response, names: list[str]) -> np.ndarray:
    labels = list(response.output_labels)
    return np.stack([response.outputs[labels.index(n)] for n in names], axis=1)


@pytest.mark.parametrize("make", [lambda: PAPER, _robust_feedforward], ids=["paper", "robust-feedforward-substeps"])
def test_the_interconnection_reproduces_lfsmc_simulate(make):
    s = make()
    run = lfsmc.simulate(s)
    response = adapter.simulate(s)
    assert np.array_equal(response.time, run.t)
    for robot in ("leader", "follower"):
        poses = _outputs(response, [f"{robot}_x", f"{robot}_y", f"{robot}_theta"])
        inputs = _outputs(response, [f"{robot}_v", f"{robot}_omega"])
        assert np.abs(poses - run.arrays[robot]).max() <= 1e-9
        assert np.abs(inputs - run.arrays[f"u_{robot}"]).max() <= 1e-9


def test_the_systems_are_discrete_at_ts_with_named_signals_and_the_integrators_as_states():
    s = PAPER.with_value("follower.law", "governor")
    leader, follower, plant = adapter.leader_system(s), adapter.follower_system(s), adapter.unicycle_plant(s)
    for system in (leader, follower, plant):
        assert ct.isdtime(system, strict=True) and system.dt == s.sim.ts
    assert leader.input_labels == ["leader_x", "leader_y", "leader_theta"]
    assert leader.output_labels == ["leader_v", "leader_omega"]
    assert leader.state_labels == ["leader_z[0]", "leader_z[1]", "leader_nu[0]", "leader_nu[1]"]
    assert follower.input_labels[:6] == [
        "follower_x",
        "follower_y",
        "follower_theta",
        "leader_x",
        "leader_y",
        "leader_theta",
    ]
    assert follower.state_labels[-1] == "follower_mode"
    assert plant.state_labels == ["leader_x", "leader_y", "leader_theta", "follower_x", "follower_y", "follower_theta"]
    assert adapter.follower_system(PAPER.with_value("follower.feedforward", True)).input_labels[-2:] == [
        "leader_v",
        "leader_omega",
    ]


def test_the_controller_states_are_its_integrators():
    """The leader system's state after k samples is z_k, nu_k: z = (sigma - e) / beta and nu
    as recorded (exact sensing)."""
    s = PAPER.with_value("sim.t_final", 2.0)
    run = lfsmc.simulate(s)
    response = adapter.simulate(s)
    labels = list(response.state_labels)
    z = np.stack([response.states[labels.index(f"leader_controller_leader_z[{i}]")] for i in range(2)], axis=1)
    nu = np.stack([response.states[labels.index(f"leader_controller_leader_nu[{i}]")] for i in range(2)], axis=1)
    beta = np.array(s.leader.beta)
    assert np.abs(z - (run.sigma_leader - run.e_leader) / beta).max() < 1e-12
    assert np.array_equal(nu, run.nu_leader)


def test_one_controller_in_a_loop_of_its_own():
    """The leader's law on python-control's own plant, in a loop lfsmc never runs: it
    tracks its circle."""
    s = PAPER
    plant = adapter.unicycle_plant(s, robots=("leader",))
    loop = ct.interconnect(
        [adapter.leader_system(s), plant], inplist=[], outlist=["leader_x", "leader_y", "leader_theta"]
    )
    t = np.arange(s.n_samples()) * s.sim.ts
    response = ct.input_output_response(loop, t, 0.0, adapter.initial_state(s, loop))
    x, y, theta = response.outputs
    front = np.stack([x + s.robot.l * np.cos(theta), y + s.robot.l * np.sin(theta)], axis=1)
    reference = 0.5 * np.stack([np.cos(0.2 * t), np.sin(0.2 * t)], axis=1)
    assert np.linalg.norm(front - reference, axis=1)[-400:].max() < 0.01


@pytest.mark.parametrize(
    "key,value,message",
    [
        ("plant.kind", "wheels", 'plant.kind: must be "kinematic": the closed loop here is the kinematic plant'),
        ("measurement.heading_noise", 0.01, "measurement.heading_noise: must be 0"),
        ("disturbance.leader.kind", "constant", 'disturbance.leader.kind: must be "none"'),
        ("robot.input_delay", 0.01, "robot.input_delay: must be 0: the closed loop here has no delays"),
    ],
)
def test_the_closed_loop_refuses_what_it_does_not_model(key, value, message):
    with pytest.raises(lfsmc.ScenarioError, match="^" + message.replace("(", r"\(")):
        adapter.closed_loop(PAPER.with_value(key, value))
