"""JSON read back from files (run files, sweep manifests and records, checkpoints): parsed
only once its nesting is known to be shallow.

Python's ``json`` parser recurses once per level, so a text nested 100,000 deep ends in a
RecursionError (or worse, a crash of the interpreter's stack) instead of a refusal. Every
JSON lfsmc writes is at most a few levels deep; :func:`loads` counts the levels first,
without recursion, and refuses a deeper text with a ValueError like any other bad JSON.
"""

from __future__ import annotations

import json
import re
from itertools import accumulate
from typing import Any

#: The deepest nesting of arrays and objects :func:`loads` parses (lfsmc writes at most 4).
MAX_DEPTH = 64

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


class TooDeep(ValueError):
    """A JSON text nested deeper than :data:`MAX_DEPTH`."""


def depth(text: str) -> int:
    """How deeply arrays and objects nest in a JSON text (strings' content ignored)."""
    brackets = _NOT_BRACKET.sub("", _STRING.sub('""', text))
    return max(accumulate(1 if c in "[{" else -1 for c in brackets), default=0)


def loads(text: str | bytes, max_depth: int = MAX_DEPTH) -> Any:
    """``json.loads`` of a text nested at most ``max_depth`` deep; ValueError (a
    :class:`TooDeep`, or json's own) otherwise."""
    if isinstance(text, (bytes, bytearray)):
        text = text.decode("utf-8")
    levels = depth(text)
    if levels > max_depth:
        raise TooDeep(f"nested {levels} deep, more than {max_depth}")
    return json.loads(text)
