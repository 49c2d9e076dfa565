"""docs/model.md's map from the paper's equations to the code names only what exists.

Section 8 of docs/model.md says, equation by equation, which item of the Rust core implements
it (``lfsmc_core::model::plant::advance_unicycles``: the items the closed loop calls), which
function of the independent numpy model checks it (``ref. rk4_step``, in
tests/reference_model.py) and which Python function evaluates it on recorded values
(``lfsmc.physics.front_point``). A rename that leaves the map behind fails here.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORE = ROOT / "rust" / "core"
MAP_HEADER = "| paper | corrected form (this page) | code |"


def map_rows() -> list[str]:
    """The code column of every row of the map."""
    lines = (ROOT / "docs" / "model.md").read_text(encoding="utf-8").splitlines()
    start = lines.index(MAP_HEADER) + 2
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append(line.rstrip(" |").rsplit(" | ", 1)[1])
    return rows


def names(span: str) -> tuple[str, list[str]]:
    """``a::b::{c, d}`` -> ("a::b", ["c", "d"]); ``a::b::c`` -> ("a::b", ["c"]) (also with dots)."""
    sep = "::" if "::" in span else "."
    if span.endswith("}"):
        prefix, items = span[:-1].split("{")
        return prefix.rstrip(":."), [i.strip() for i in items.split(",")]
    prefix, _, item = span.rpartition(sep)
    return prefix, [item]


def rust_module_file(path: str) -> Path:
    """The source file of a core module path (``lfsmc_core::model::plant``)."""
    parts = path.split("::")[1:]
    candidates = [CORE.joinpath(*parts).with_suffix(".rs"), CORE.joinpath(*parts, "mod.rs")]
    existing = [c for c in candidates if c.exists()]
    assert existing, f"{path}: no module file in rust/core"
    return existing[0]


def defines_rust_item(source: str, item: str) -> bool:
    return re.search(rf"\b(?:fn|struct|enum|const|static|type|trait)\s+{re.escape(item)}\b", source) is not None


def defines_python_function(source: str, item: str) -> bool:
    return re.search(rf"^(?:def|class) {re.escape(item)}[(:]", source, re.MULTILINE) is not None


def named_items(row: str) -> tuple[list[tuple[str, str]], list[str], list[tuple[str, str]]]:
    """A row's (core module, item) pairs, ref. functions and (lfsmc module, function) pairs."""
    core, ref, python = [], [], []
    for segment in row.split(";"):
        is_ref = segment.strip().startswith("ref.")
        if is_ref:  # "ref. `simulate_reference` (exact `np.linalg.inv`)": the names before any remark
            segment = re.sub(r"\([^)]*\)", "", segment)
        for span in re.findall(r"`([^`]+)`", segment):
            if span.startswith("lfsmc_core::"):
                module, items = names(span)
                core += [(module, i) for i in items]
            elif span.startswith("lfsmc."):
                module, items = names(span)
                python += [(module, i) for i in items]
            elif is_ref:
                ref.append(span)
    return core, ref, python


def test_the_map_is_read():
    rows = map_rows()
    assert len(rows) >= 20
    core, ref, python = named_items(" ".join(f"{r};" for r in rows))
    assert ("lfsmc_core::model::plant", "advance_unicycles") in core
    assert "rk4_step" in ref and ("lfsmc.physics", "relative_state") in python
    assert names("lfsmc_core::model::relative_state::{a_matrix, leader_term}") == (
        "lfsmc_core::model::relative_state",
        ["a_matrix", "leader_term"],
    )


def test_every_item_the_map_names_exists():
    missing = []
    reference = (ROOT / "tests" / "reference_model.py").read_text(encoding="utf-8")
    for row in map_rows():
        core, ref, python = named_items(row)
        for module, item in core:
            path = CORE / "lib.rs" if module == "lfsmc_core" else rust_module_file(module)
            if not defines_rust_item(path.read_text(encoding="utf-8"), item):
                missing.append(f"{module}::{item}")
        missing += [f"ref. {f}" for f in ref if not defines_python_function(reference, f)]
        for module, item in python:
            path = ROOT / "python" / Path(*module.split(".")).with_suffix(".py")
            if not (path.exists() and defines_python_function(path.read_text(encoding="utf-8"), item)):
                missing.append(f"{module}.{item}")
    assert not missing, f"docs/model.md's map names what does not exist: {missing}"
