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
