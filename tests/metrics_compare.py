"""Comparing metric dicts: NaN (a metric undefined for the run, or not asked for) equals
NaN, and nothing else changes (Python's == says NaN != NaN)."""

import math
from typing import Any


def same_metrics(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """The same keys and, per key, equal values or NaN on both sides."""
    if a.keys() != b.keys():
        return False
    nan = lambda v: isinstance(v, float) and math.isnan(v)  # noqa: E731
    return all(a[k] == b[k] or (nan(a[k]) and nan(b[k])) for k in a)


def formation_metrics(run: Any) -> dict[str, Any]:
    """docs/formations.md's metrics of the whole formation, from a run's arrays (any R):
    ``min_pair_distance`` over every pair of axle midpoints and sample, ``collision``, and the
    string-stability ratios of the tail's max |e_d| (``amplification``, and
    ``amplification_total`` from depth 1 to the deepest level), and the samples at which
    some robot's safety filter acted (``safety_samples``) or braked
    (``safety_infeasible_samples``)."""
    import numpy as np

    r = run.robots
    n = len(r.t)
    k_tail = math.floor((1.0 - run.scenario.metrics.tail_fraction) * (n - 1))
    xy = r.poses[:, :, :2]
    gaps = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    pairs = np.triu_indices(len(r.names), k=1)
    closest = float(np.min(gaps[:, pairs[0], pairs[1]]))
    peak = np.max(np.abs(r.e_eta[k_tail:, :, 0]), axis=0)  # NaN for the root
    ratios = [peak[i] / peak[p] for i, p in enumerate(r.leader_index) if p >= 0 and r.leader_index[p] >= 0]
    deepest = int(r.depth.max())
    at = lambda depth: max(peak[i] for i in range(len(r.names)) if r.depth[i] == depth)  # noqa: E731
    return {
        "min_pair_distance": closest,
        "collision": bool(closest < 2.0 * run.scenario.robot.body_radius),
        "amplification": max(ratios) if ratios else math.nan,
        "amplification_total": at(deepest) / at(1) if deepest >= 2 else math.nan,
        "safety_samples": int(np.any(r.safety_active, axis=1).sum()),
        "safety_infeasible_samples": int(np.any(r.safety_infeasible, axis=1).sum()),
    }
