"""What a user installs: one version everywhere (``lfsmc --version``), the MIT license in the
repository and the installed metadata, the stable ABI (one wheel for CPython 3.11 and later;
scripts/build-wheels builds and checks the manylinux wheel and the sdist, in CI)."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import lfsmc
from lfsmc import _lfsmc
from lfsmc.cli import main

ROOT = Path(__file__).resolve().parent.parent


def cargo_version() -> str:
    return tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]["package"]["version"]


@pytest.mark.parametrize("flag", ["--version", "-V"])
def test_the_version_is_one_line_and_exit_0(flag, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([flag])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out == f"{_lfsmc.BUILD}\n" and out.startswith(f"lfsmc {cargo_version()} (numerics ")


def test_one_version_for_the_crates_the_package_and_the_module():
    assert lfsmc.__version__ == importlib.metadata.version("lfsmc") == cargo_version()
    assert "version" in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dynamic"]


def test_the_license_is_mit_in_the_repository_and_the_metadata():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n") and "Permission is hereby granted, free of charge" in text
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    cargo = tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]["package"]
    assert project["license"] == cargo["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    meta = importlib.metadata.metadata("lfsmc")
    assert meta["License-Expression"] == "MIT" and meta["License-File"] == "LICENSE"
    files = importlib.metadata.distribution("lfsmc").files or []
    assert any(f.name == "LICENSE" and "licenses" in f.parts for f in files)


def test_the_extension_is_built_for_the_stable_abi():
    """rust/lfsmc-py builds with pyo3's abi3-py311: one module for every CPython >= 3.11 (a
    stale lfsmc/_lfsmc.cpython-3XX-*.so left by an older build would be loaded first)."""
    assert Path(_lfsmc.__file__).name == "_lfsmc.abi3.so", _lfsmc.__file__
    manifest = (ROOT / "rust" / "lfsmc-py" / "Cargo.toml").read_text()
    assert 'features = ["abi3-py311"]' in manifest
    assert tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"] == ">=3.11"


def test_the_console_script_says_its_version(tmp_path):
    script = Path(sys.executable).with_name("lfsmc")
    if not script.exists():
        pytest.skip("the lfsmc console script is not installed next to this interpreter")
    proc = subprocess.run([str(script), "-V"], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout == f"{_lfsmc.BUILD}\n" and proc.stderr == ""
