"""Every public function, class and method of ``lfsmc`` and its public submodules has a
numpydoc docstring (the API reference, ``mkdocs.yml``, is built from them): a summary line;
``Parameters`` naming every parameter; ``Returns`` (or ``Yields``) where it returns a value;
``Raises`` where its body raises. Public means: in the module's ``__all__`` where it has one,
else any name without a leading underscore defined in the module; the methods of a public
class that it defines itself, without a leading underscore (dunder methods and what
dataclasses generate are not documented one by one)."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import textwrap
from collections.abc import Iterator
from typing import Any

import pytest

import lfsmc

#: Modules of the package that are not part of its API (entry points, generated, internal).
NOT_API = {"lfsmc.cli", "lfsmc.__main__"}


def public_modules() -> list[str]:
    names = ["lfsmc"]
    for info in pkgutil.walk_packages(lfsmc.__path__, "lfsmc."):
        if not any(part.startswith("_") for part in info.name.split(".")) and info.name not in NOT_API:
            names.append(info.name)
    return sorted(names)


def public_names(module: Any) -> list[str]:
    if hasattr(module, "__all__"):
        return list(module.__all__)
    return [
        n
        for n, v in vars(module).items()
        if not n.startswith("_") and getattr(v, "__module__", None) == module.__name__
    ]


def documented_objects() -> Iterator[tuple[str, Any]]:
    seen: set[int] = set()
    for name in public_modules():
        module = importlib.import_module(name)
        for attr in public_names(module):
            obj = getattr(module, attr, None)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)) or not str(
                getattr(obj, "__module__", "")
            ).startswith("lfsmc"):
                continue
            if id(obj) in seen:
                continue
            seen.add(id(obj))
            yield f"{obj.__module__}.{obj.__qualname__}", obj
            if inspect.isclass(obj):
                for meth_name, meth in vars(obj).items():
                    if meth_name.startswith("_"):
                        continue
                    target = meth.__func__ if isinstance(meth, (classmethod, staticmethod)) else meth
                    if isinstance(meth, property):
                        target = meth.fget
                    if inspect.isfunction(target) and id(target) not in seen:
                        seen.add(id(target))
                        yield f"{obj.__module__}.{obj.__qualname__}.{meth_name}", (target, isinstance(meth, property))


SECTION = re.compile(r"^(\w[\w ]*)\n-+\n", re.MULTILINE)


def sections(doc: str) -> dict[str, str]:
    parts = SECTION.split(doc)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def raises(func: Any) -> bool:
    """Whether the function's own body has a ``raise`` of a named exception (not a bare
    re-raise, not in a nested function)."""
    try:
        source = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        return False
    tree = ast.parse(source).body[0]
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)) and node is not tree:
            continue
        if isinstance(node, ast.Raise) and node.exc is not None:
            name = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(name, (ast.Name, ast.Attribute)) and not (
                isinstance(name, ast.Name) and name.id in ("NotImplementedError",)
            ):
                return True
    return False


def problems(qualname: str, obj: Any) -> list[str]:
    is_property = False
    if isinstance(obj, tuple):
        obj, is_property = obj
    doc = inspect.getdoc(obj) or ""
    if not doc.strip():
        return ["no docstring"]
    if is_property:
        return []
    found = sections(doc)
    out = []
    func = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and "__init__" not in vars(obj) and not hasattr(obj, "__dataclass_fields__"):
        func = None
    if func is not None and inspect.isfunction(func):
        params = [p for p in inspect.signature(func).parameters.values() if p.name not in ("self", "cls")]
        names = [p.name for p in params if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
        if inspect.isclass(obj) and hasattr(obj, "__dataclass_fields__"):
            names = []  # a dataclass's fields are its Attributes
        if names:
            listed = found.get("Parameters", "")
            missing = [
                n
                for n in names
                if not re.search(rf"^\*{{0,2}}(\w+, )*{n}\b.*:|^\*{{0,2}}(\w+, )*{n}\s*$", listed, re.MULTILINE)
            ]
            if missing:
                out.append(f"Parameters does not name {', '.join(missing)}")
        if not inspect.isclass(obj):
            ret = inspect.signature(func).return_annotation
            if ret not in (None, "None", inspect.Signature.empty) and "Returns" not in found and "Yields" not in found:
                out.append("no Returns")
        if raises(func) and "Raises" not in found:
            out.append("no Raises")
    return out


CASES = list(documented_objects())


def test_the_api_is_enumerated() -> None:
    names = {q for q, _ in CASES}
    for expected in ("lfsmc.simulate.simulate", "lfsmc.scenario.Scenario", "lfsmc.scenario.Scenario.with_value"):
        assert expected in names, expected


@pytest.mark.parametrize(("qualname", "obj"), CASES, ids=[q for q, _ in CASES])
def test_each_public_item_has_a_numpydoc_docstring(qualname: str, obj: Any) -> None:
    assert problems(qualname, obj) == []
