"""The hand-written stub of the compiled module matches what the module exports."""

import subprocess
import sys

import pytest


def test_the_compiled_modules_stub_matches_it() -> None:
    pytest.importorskip("mypy")
    done = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "lfsmc._lfsmc"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_package_ships_its_type_information() -> None:
    from importlib.resources import files

    package = files("lfsmc")
    assert package.joinpath("py.typed").is_file()
    assert package.joinpath("_lfsmc.pyi").is_file()
