"""The README's Python blocks run as written, in order, in a fresh folder (a newcomer's
first session): no file of the repository, no name the README does not define."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), re.S | re.M)


def test_the_readme_has_python_blocks():
    blocks = python_blocks()
    assert len(blocks) >= 2 and all(b.strip() for b in blocks)


def test_every_python_block_of_the_readme_runs_in_a_fresh_folder(tmp_path):
    script = "\n\n".join(python_blocks())
    (tmp_path / "readme.py").write_text(script)
    proc = subprocess.run([sys.executable, "readme.py"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # what the blocks say they write, and nothing else
    assert sorted(p.name for p in tmp_path.iterdir()) == ["readme.py", "run.npz"]
