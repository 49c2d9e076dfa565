"""The latency of one controller step from Python (lfsmc.control, docs/integration.md).

    python benches/step_latency.py              # best of 7 repetitions of 200,000 calls
    python benches/step_latency.py --calls 50000 --reps 3

Each line is one call as a robot loop makes it, on the paper scenario, with the arguments
already at hand: ``Leader.step(t, pose)`` and ``Follower.step(t, follower_pose,
leader_pose)`` with poses as tuples of 3 floats (and as numpy arrays of shape (3,)),
a follower with feed-forward (``u_leader`` passed), ``step`` with a measured ``dt``, and
``Formation.step`` for both robots from a (2, 3) array. Each returns a new numpy array of
2 floats (R x 2 for the formation). The poses make an ordinary sample (|det B| = 1.37, far
from the singularity policy's band). Times are per call, the best of ``--reps`` repetitions with
``timeit`` (garbage collection off, as timeit does), minus nothing: the Python call is part
of what a user pays. The target is at most 2 us a step. Not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import platform
import timeit

import numpy as np

import lfsmc
from lfsmc.control import Follower, Formation, Leader


def cases() -> dict[str, object]:
    s = lfsmc.Scenario.paper()
    lead, fol = Leader.from_scenario(s), Follower.from_scenario(s)
    ff = Follower.from_scenario(s.with_value("follower.feedforward", True))
    formation = Formation.from_scenario(s)
    pl, pf = (0.5, 0.01, 1.6), (0.5, -0.29, 1.6)
    al, af = np.array(pl), np.array(pf)
    poses = np.array([pl, pf])
    u = np.array([0.1, 0.2])
    return {
        "Leader.step(t, pose) (tuple)": lambda: lead.step(1.0, pl),
        "Leader.step(t, pose) (ndarray)": lambda: lead.step(1.0, al),
        "Follower.step(t, pose_f, pose_l) (tuples)": lambda: fol.step(1.0, pf, pl),
        "Follower.step(t, pose_f, pose_l) (ndarrays)": lambda: fol.step(1.0, af, al),
        "Follower.step(..., dt=0.0051)": lambda: fol.step(1.0, pf, pl, dt=0.0051),
        "Follower.step(..., u_leader=u) (feed-forward)": lambda: ff.step(1.0, pf, pl, u_leader=u),
        "Follower.step_relative(t, d, alpha)": lambda: fol.step_relative(1.0, 0.3, 1.57),
        "Formation.step(t, poses) (2 robots)": lambda: formation.step(1.0, poses),
        "(an empty Python call, for scale)": lambda: None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200_000)
    parser.add_argument("--reps", type=int, default=7)
    args = parser.parse_args()
    print(
        f"{platform.processor() or platform.machine()}; Python {platform.python_version()}, "
        f"numpy {np.__version__}, lfsmc {lfsmc.__version__}; best of {args.reps} x {args.calls:,} calls"
    )
    print("| call | us per call |\n|---|---|")
    for name, call in cases().items():
        best = min(timeit.repeat(call, number=args.calls, repeat=args.reps)) / args.calls
        print(f"| `{name}` | {best * 1e6:.3f} |")


if __name__ == "__main__":
    main()
