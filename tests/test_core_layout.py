"""The Rust core's module graph (``rust/core``): no cycles between its modules.

As tests/test_layout.py does for the Python package: a module that uses another, which
uses it back (maybe through others), is one concept split in two or two concepts tangled in
one, and nobody can read either alone. Modules are the files and folders of
``rust/core`` (``lib.rs`` is the crate's root, ``engine/mod.rs`` the module ``engine``,
``engine/simulator.rs`` the module ``engine::simulator``); module A uses module B where A's
code names a ``crate::`` or ``super::`` path into B, in a ``use`` or anywhere else (test code included,
comments and string literals not: a doc link is not a dependency). A name the root
re-exports (``crate::Error``) is an edge to the module it comes from.
"""

from __future__ import annotations

import re
from pathlib import Path

CORE = Path(__file__).resolve().parent.parent / "rust" / "core"

#: Cycles that are known and due to go, each as the set of its modules: none today (issue
#: 19's scenario work removed the last, scenario <-> schema <-> formation), and the test keeps
#: it so.
KNOWN_CYCLES: list[frozenset[str]] = []

_STRING = re.compile(r'r(#*)"(?:.|\n)*?"\1|b?"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])\'')
_COMMENT = re.compile(r"//[^\n]*|/\*(?:.|\n)*?\*/")
_USE = re.compile(r"\buse\s+([^;]+);")
_PATH = re.compile(r"\bcrate((?:\s*::\s*\w+)+)")
_SUPER = re.compile(r"\bsuper::(\w+)")


def strip_comments_and_strings(source: str) -> str:
    """The code alone: string and char literals emptied, comments removed (strings first, so
    that a ``//`` inside one is not a comment)."""
    out, i = [], 0
    pattern = re.compile(f"{_STRING.pattern}|{_COMMENT.pattern}")
    for m in pattern.finditer(source):
        out.append(source[i : m.start()])
        out.append('""' if m.group(0)[0] in "rb\"'" and not m.group(0).startswith("/") else " ")
        i = m.end()
    out.append(source[i:])
    return "".join(out)


def expand_use_tree(tree: str) -> list[str]:
    """``a::{b, c::{d, e as f}, g::*}`` -> ``["a::b", "a::c::d", "a::c::e", "a::g"]``."""
    depth, start, parts = 0, 0, []
    for i, ch in enumerate(tree):  # split the top level at commas
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(tree[start:i])
            start = i + 1
    parts.append(tree[start:])
    out: list[str] = []
    for part in (p.strip() for p in parts):
        if not part:
            continue
        if "{" in part:
            prefix, inner = part.split("{", 1)
            out += [re.sub(r"\s+", "", prefix) + sub for sub in expand_use_tree(inner[: inner.rindex("}")])]
        else:
            part = re.sub(r"\s+as\s+\w+$", "", part)  # the name it is known by here
            part = re.sub(r"\s+", "", part).removesuffix("::*").removesuffix("::self")
            out.append(part)
    return out


def module_files() -> dict[str, Path]:
    """Every module of the core by path (``crate``, ``crate::engine``, ``crate::engine::batch``)."""
    out = {}
    for path in CORE.rglob("*.rs"):
        parts = path.relative_to(CORE).with_suffix("").parts
        if parts == ("lib",):
            out["crate"] = path
        elif parts[-1] == "mod":
            out["::".join(("crate", *parts[:-1]))] = path
        else:
            out["::".join(("crate", *parts))] = path
    return out


def crate_paths(module: str, code: str, top_level: set[str]) -> list[str]:
    """The ``crate::`` paths the code names (for the root also paths that start at one of its
    modules, as ``engine::batch::Batch`` in ``lib.rs``), without the leading ``crate``."""
    found = []
    for m in _USE.finditer(code):
        for path in expand_use_tree(m.group(1)):
            if path.startswith("crate::"):
                found.append(path[len("crate::") :])
            elif module == "crate" and path.split("::")[0] in top_level:
                found.append(path)
    code_without_uses = _USE.sub(" ", code)
    found += [re.sub(r"\s+", "", m.group(1))[2:] for m in _PATH.finditer(code_without_uses)]
    if module == "crate":
        found += [m.group(0) for m in re.finditer(rf"\b(?:{'|'.join(top_level)})(?:::\w+)+", code_without_uses)]
    parent = module.rsplit("::", 1)[0]  # what ``super`` names here
    found += [f"{parent}::{m.group(1)}".removeprefix("crate::") for m in _SUPER.finditer(code)]
    return found


def root_reexports(files: dict[str, Path], top_level: set[str]) -> dict[str, str]:
    """Each name ``lib.rs`` re-exports (``pub use engine::dispatch::SimdPath``) -> its module."""
    out = {}
    code = strip_comments_and_strings(files["crate"].read_text(encoding="utf-8"))
    for m in re.finditer(r"\bpub\s+use\s+([^;]+);", code):
        for path in expand_use_tree(m.group(1)):
            segments = path.removeprefix("crate::").split("::")
            if segments[0] in top_level:
                out[segments[-1]] = owner(["crate", *segments], files)
    return out


def owner(segments: list[str], files: dict[str, Path]) -> str:
    """The longest prefix of a path that is a module."""
    for n in range(len(segments), 0, -1):
        if "::".join(segments[:n]) in files:
            return "::".join(segments[:n])
    return "crate"


def module_graph() -> dict[str, set[str]]:
    """module -> the modules of the core it uses."""
    files = module_files()
    top_level = {name.split("::")[1] for name in files if name.count("::") >= 1}
    reexports = root_reexports(files, top_level)
    graph: dict[str, set[str]] = {}
    for module, path in files.items():
        code = strip_comments_and_strings(path.read_text(encoding="utf-8"))
        targets = set()
        for p in crate_paths(module, code, top_level):
            segments = p.split("::")
            target = owner(["crate", *segments], files)
            if target == "crate" and segments[0] in reexports:
                target = reexports[segments[0]]
            targets.add(target)
        graph[module] = targets - {module}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_parser_reads_use_trees_comments_and_strings():
    assert expand_use_tree("crate::model::{kinematics::{Heading, V2}, plant::*, relative_state as rs}") == [
        "crate::model::kinematics::Heading",
        "crate::model::kinematics::V2",
        "crate::model::plant",
        "crate::model::relative_state",
    ]
    code = strip_comments_and_strings(
        '//! see [`crate::engine`]\nlet s = "crate::math"; /* crate::random */\nuse crate::lane::Real;\n'
        "let c = 'x'; crate::math::sin_cos(c)\n"
    )
    assert crate_paths("crate::model::plant", code, {"lane", "math"}) == ["lane::Real", "math::sin_cos"]


def test_the_graph_sees_the_cores_uses():
    graph = module_graph()
    assert {"crate", "crate::lane", "crate::engine", "crate::engine::simulator", "crate::model::plant"} <= set(graph)
    assert "crate::engine::simulator" in graph["crate::engine::setup"]  # use crate::engine::simulator::{...}
    assert "crate::math" in graph["crate::model::plant"]
    assert "crate::engine::batch" in graph["crate"]  # lib.rs: pub use engine::batch::{...}
    assert "crate::error" in graph["crate::scenario::parse"]  # crate::Error, re-exported by the root
    assert "crate::scenario::schema" in graph["crate::scenario::sections"]  # use super::schema::...
    assert "crate::model::plant" in graph["crate::model::relative_state"]  # in its tests
    assert "crate::engine::setup" not in graph["crate::engine::simulator"]  # the loop alone


def test_the_cycle_finder_finds_cycles():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [frozenset("abc")]
    assert cycles({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


def test_the_cores_modules_have_no_cycle_but_the_known_ones():
    found = cycles(module_graph())
    new = [sorted(c) for c in found if c not in KNOWN_CYCLES]
    assert not new, f"module cycles in rust/core: {new}"
    gone = [sorted(c) for c in KNOWN_CYCLES if c not in found]
    assert not gone, f"known cycles that are gone (remove them from KNOWN_CYCLES): {gone}"
