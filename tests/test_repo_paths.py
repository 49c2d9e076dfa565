"""Every repository path that README.md, docs/ and the code's comments name exists.

A path is a run of path characters that starts with one of the repository's top-level
folders (``docs/model.md``, ``rust/core/engine/setup.rs``, ``tests/test_golden.py``). Named
outputs are not files of the repository and are skipped: paths git ignores
(``studies/results/...``, written by the studies), placeholders in capitals
(``docs/figures/NAME.png``) and globs (``benches/closed_loop_*.py``, checked as a glob).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TOP = ("docs", "tests", "python", "rust", "scripts", "benches", "studies", "examples", ".ci")
PATH = re.compile(rf"(?<![\w./-])((?:{'|'.join(re.escape(t) for t in TOP)})/[\w./*-]*[\w*])")
TEXT = {".md", ".py", ".rs", ".toml", ".yml", ".yaml", ".pyi", ".sh", ""}


def tracked_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [ROOT / f for f in out.split() if Path(f).suffix in TEXT and not f.startswith("tests/data/")]


def ignored(paths: list[str]) -> set[str]:
    """The paths git ignores (outputs such as studies/results/...)."""
    if not paths:
        return set()
    asked = [q for p in paths for q in (p, p + "/")]  # a folder's pattern (/studies/results/) needs the slash
    done = subprocess.run(
        ["git", "check-ignore", "--no-index", "--stdin"],
        cwd=ROOT,
        input="\n".join(asked),
        capture_output=True,
        text=True,
    )
    return {p.rstrip("/") for p in done.stdout.split()}


def exists(path: str) -> bool:
    if "*" in path:
        return any(ROOT.glob(path))
    return (ROOT / path).exists()


def named_paths() -> dict[str, set[str]]:
    """path -> the files that name it."""
    found: dict[str, set[str]] = {}
    for file in tracked_files():
        try:
            text = file.read_text(encoding="utf-8")
        except (UnicodeDecodeError, IsADirectoryError):
            continue
        for m in PATH.finditer(text):
            path = m.group(1).rstrip(".")
            if re.search(r"(^|/)[A-Z][A-Z_]+(\.|/|$)", path.split("/", 1)[1]):
                continue  # a placeholder: docs/figures/NAME.png
            found.setdefault(path, set()).add(str(file.relative_to(ROOT)))
    return found


def test_the_finder_sees_paths_and_skips_outputs():
    found = named_paths()
    assert "docs/model.md" in found and "rust/core/engine/setup.rs" in found
    assert ignored(["studies/results/x.parquet", "docs/model.md"]) == {"studies/results/x.parquet"}
    missing = "docs/" + "no-such-page.md"  # split, or this file would name a missing path
    assert exists("benches/closed_loop_*.py") and not exists(missing)


@pytest.mark.skipif(not (ROOT / ".git").exists(), reason="needs the repository's git metadata")
def test_every_named_path_exists():
    found = named_paths()
    candidates = [p for p in found if not exists(p)]
    missing = sorted(set(candidates) - ignored(candidates))
    assert not missing, "paths named but missing: " + "; ".join(
        f"{p} (in {', '.join(sorted(found[p]))})" for p in missing
    )
