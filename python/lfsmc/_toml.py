"""TOML text to a table, bounded: scenario and sweep files are a few levels deep, and a file
nested hundreds deep must be one line of refusal, not a RecursionError (the parser is
recursive) nor a structure too deep for the converters after it."""

from __future__ import annotations

import tomllib
from typing import Any

from .errors import ScenarioError

#: The deepest nesting of tables and arrays a file may have (a sweep file needs 6).
MAX_DEPTH = 16


def _one_line(text: str) -> str:
    return " ".join(text.split())


def depth(value: Any) -> int:
    """How deeply tables and arrays nest in ``value`` (a scalar: 0), without recursion."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, level = stack.pop()
        children: Any
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, list):
            children = item
        else:
            deepest = max(deepest, level)
            continue
        deepest = max(deepest, level + 1)
        if level + 1 > MAX_DEPTH:
            return level + 1
        stack.extend((child, level + 1) for child in children)
    return deepest


def loads(text: str, source: str) -> dict[str, Any]:
    """Parses TOML text; every failure is a ScenarioError ``SOURCE: invalid TOML: ...``."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{_one_line(source)}: invalid TOML: {_one_line(str(error))}") from None
    except RecursionError:
        raise ScenarioError(f"{_one_line(source)}: invalid TOML: nested more than {MAX_DEPTH} deep") from None
    if depth(table) > MAX_DEPTH:
        raise ScenarioError(f"{_one_line(source)}: invalid TOML: nested more than {MAX_DEPTH} deep")
    return table
