"""A five-robot wedge for the formation tests: a root, two followers of it (alpha* = 0.7
puts the leader's front point ahead to the right, so f1 keeps behind to the left, f2 at
-0.7 behind to the right), and one follower of each of those (a tree of depth 2), with a per-robot
override and a feed-forward law, on a circle of 1 m; every follower starts 5 cm behind its
place."""

from __future__ import annotations

import lfsmc

WEDGE_ROBOTS = """
[[robots]]
name = "lead"
pose = [1.0, -0.2, 1.5707963267948966]

[[robots]]
name = "f1"
leader = "lead"
pose = [0.77, -0.52, 1.5707963267948966]
d_star = 0.35
alpha_star = 0.7

[[robots]]
name = "f2"
leader = "lead"
pose = [1.23, -0.52, 1.5707963267948966]
d_star = 0.35
alpha_star = -0.7

[[robots]]
name = "f3"
leader = "f1"
pose = [0.54, -0.84, 1.5707963267948966]
d_star = 0.35
alpha_star = 0.7
lambda = [3.0, 2.5]

[[robots]]
name = "f4"
leader = "f2"
pose = [1.46, -0.84, 1.5707963267948966]
d_star = 0.35
alpha_star = -0.7
feedforward = true
"""


def wedge(t_final: float = 10.0) -> lfsmc.Scenario:
    """The paper's scenario on a 1 m circle with the five robots of :data:`WEDGE_ROBOTS`, run
    for ``t_final`` [s]."""
    base = lfsmc.Scenario.paper().with_value("sim.t_final", t_final).with_value("reference.radius", 1.0).to_toml()
    return lfsmc.Scenario.from_toml_string(base + WEDGE_ROBOTS, source="wedge")
