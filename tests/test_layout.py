"""The package's module graph: no import circles, and every module imports on its own.

A circle (a imports b, b imports a, maybe through others or inside a function) works or
breaks depending on which module is imported first; this finds every one from the source,
whichever the import order, and then imports each module in a fresh interpreter.
"""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

PACKAGE = "lfsmc"


def package_dir() -> Path:
    """The installed package's folder (found without importing it)."""
    spec = importlib.util.find_spec(PACKAGE)
    assert spec is not None and spec.submodule_search_locations
    return Path(next(iter(spec.submodule_search_locations)))


def module_files() -> dict[str, Path | None]:
    """Every module of the package by dotted name: its source, or None for a compiled one."""
    root = package_dir()
    out: dict[str, Path | None] = {}
    for path in root.rglob("*"):
        if "__pycache__" in path.parts or not path.is_file():
            continue
        parts = path.relative_to(root.parent).parts
        if path.suffix == ".py":
            names = parts[:-1] if path.name == "__init__.py" else (*parts[:-1], path.stem)
            out[".".join(names)] = path
        else:
            suffix = next((s for s in EXTENSION_SUFFIXES if path.name.endswith(s)), None)
            if suffix:
                out.setdefault(".".join((*parts[:-1], path.name[: -len(suffix)])), None)
    return out


class _Imports(ast.NodeVisitor):
    """The names a module imports, anywhere in it (functions too), except under
    ``if TYPE_CHECKING:``, which never runs."""

    def __init__(self, module: str, is_package: bool) -> None:
        self.package = module if is_package else module.rpartition(".")[0]
        self.found: list[tuple[str, str | None]] = []  # (module, name imported from it)

    def visit_If(self, node: ast.If) -> None:
        test = node.test
        if (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
            isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
        ):
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        self.found += [(alias.name, None) for alias in node.names]

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            base = self.package.split(".")[: len(self.package.split(".")) - node.level + 1]
            module = ".".join(base + ([node.module] if node.module else []))
        else:
            module = node.module or ""
        self.found += [(module, alias.name) for alias in node.names]


def import_graph() -> dict[str, set[str]]:
    """module -> the package's modules it imports (a name from a package's __init__ is an
    edge to the package; a submodule imported from it, an edge to the submodule)."""
    files = module_files()
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        graph[name] = set()
        if path is None:
            continue
        visitor = _Imports(name, path.name == "__init__.py")
        visitor.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        for module, imported in visitor.found:
            target = f"{module}.{imported}" if imported and f"{module}.{imported}" in files else module
            if target in files and target != name:
                graph[name].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as [a, b, ..., a], or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_graph_sees_the_packages_imports():
    graph = import_graph()
    assert {"lfsmc.sweep", "lfsmc.sweep.spec", "lfsmc.sweep.table", "lfsmc.physics", "lfsmc._lfsmc"} <= set(graph)
    assert "lfsmc.sweep" in graph["lfsmc"]  # from .sweep import ...
    assert "lfsmc._lfsmc" in graph["lfsmc.sweep.engine"]  # from .. import _lfsmc
    assert "lfsmc.sweep.executors" in graph["lfsmc.cli"]  # from .sweep.executors import execute
    assert "lfsmc.sweep.spec" not in graph["lfsmc.sweep.table"]  # only under TYPE_CHECKING


def test_imports_inside_functions_count_and_type_checking_ones_do_not():
    source = (
        "from typing import TYPE_CHECKING\n"
        "from . import sibling\n"
        "if TYPE_CHECKING:\n    from .types_only import T\n"
        "def later():\n    from ..cli import main\n    import lfsmc.errors\n"
    )
    visitor = _Imports("lfsmc.sweep.spec", is_package=False)
    visitor.visit(ast.parse(source))
    assert visitor.found == [
        ("typing", "TYPE_CHECKING"),
        ("lfsmc.sweep", "sibling"),
        ("lfsmc.cli", "main"),
        ("lfsmc.errors", None),
    ]
    package = _Imports("lfsmc.sweep", is_package=True)
    package.visit(ast.parse("from .spec import SweepSpec\nfrom .. import _lfsmc\n"))
    assert package.found == [("lfsmc.sweep.spec", "SweepSpec"), ("lfsmc", "_lfsmc")]


def test_the_cycle_finder_finds_circles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_no_import_circles():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


def test_every_module_imports_alone_in_a_fresh_interpreter():
    procs = {
        name: subprocess.Popen(
            [sys.executable, "-c", f"import importlib; importlib.import_module({name!r})"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in sorted(module_files())
    }
    failed = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        if proc.returncode != 0:
            failed[name] = err.strip().splitlines()[-1:] or [f"exit {proc.returncode}"]
    assert not failed, failed
