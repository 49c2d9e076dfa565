"""A five-robot wedge for the formation tests: a root, two followers of it, and one follower
of each of those (a tree of depth 2), with a per-robot override and a feed-forward law."""

from __future__ import annotations

import lfsmc

WEDGE_ROBOTS = """
[[robots]]
name = "lead"
pose = [0.5, -0.2, 1.5707963267948966]

[[robots]]
name = "f1"
leader = "lead"
pose = [0.2, -0.5, 1.5707963267948966]
d_star = 0.35
alpha_star = 2.2

[[robots]]
name = "f2"
leader = "lead"
pose = [0.8, -0.5, 1.5707963267948966]
d_star = 0.35
alpha_star = 0.95

[[robots]]
name = "f3"
leader = "f1"
pose = [-0.1, -0.8, 1.5707963267948966]
d_star = 0.35
alpha_star = 2.2
lambda = [3.0, 2.5]

[[robots]]
name = "f4"
leader = "f2"
pose = [1.1, -0.8, 1.5707963267948966]
d_star = 0.35
alpha_star = 0.95
feedforward = true
"""


def wedge(t_final: float = 10.0) -> lfsmc.Scenario:
    """The paper's scenario with the five robots of :data:`WEDGE_ROBOTS`, run for
    ``t_final`` [s]."""
    base = lfsmc.Scenario.paper().with_value("sim.t_final", t_final).to_toml()
    return lfsmc.Scenario.from_toml_string(base + WEDGE_ROBOTS, source="wedge")
