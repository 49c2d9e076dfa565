"""A feature whose optional dependency (an extra of pyproject.toml) is not installed: one line
naming the extra in the README's spelling (``pip install ".[tune]"``), and one exit code, 69,
documented in the README."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest

import lfsmc
from lfsmc.cli import EXIT_MISSING_EXTRA, main
from lfsmc.errors import MissingExtraError
from tiny_tune import TINY_TUNE

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def run_npz(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.npz"
    lfsmc.simulate(lfsmc.Scenario.paper().with_value("sim.t_final", 0.5)).save(path)
    return path


@pytest.mark.parametrize(
    "module, extra, args, what",
    [
        ("cma", "tune", ["tune", "{dir}/t.toml", "--out", "{dir}/o.toml"], "tune: needs the cma package"),
        (
            "imageio_ffmpeg",
            "animate",
            ["animate", "{run}", "--out", "{dir}/o.mp4"],
            "--out: an .mp4 (or write a .gif): needs imageio-ffmpeg",
        ),
        ("mcap", "mcap", ["export", "{run}", "--out", "{dir}/o.mcap"], "MCAP export: needs the mcap package"),
        (
            "irsim",
            "irsim",
            ["irsim", "{dir}/w.yaml", "paper", "--out", "{dir}/o.npz"],
            "IR-SIM: needs the ir-sim package",
        ),
        (
            "distributed",
            "dask",
            ["sweep", "{dir}/s.toml", "--out", "{dir}/o.csv", "--scheduler", "tcp://127.0.0.1:1"],
            "--scheduler: needs Dask (the distributed package)",
        ),
    ],
)
def test_a_missing_extra_is_one_line_with_the_readmes_hint_and_exit_69(
    monkeypatch, tmp_path, capsys, run_npz, module, extra, args, what
):
    (tmp_path / "t.toml").write_text(TINY_TUNE)
    (tmp_path / "s.toml").write_text('[grid]\n"sim.t_final" = [0.1]\n')
    (tmp_path / "w.yaml").write_text("world:\n  height: 10\n  width: 10\n")
    # its import fails, and its submodules' (an imported mcap.writer is found without mcap)
    for name in [module, *(m for m in sys.modules if m.startswith(module + "."))]:
        monkeypatch.setitem(sys.modules, name, None)
    assert main([a.format(dir=tmp_path, run=run_npz) for a in args]) == EXIT_MISSING_EXTRA == 69
    err = capsys.readouterr().err
    assert err.startswith(f"lfsmc: error: {what}: ") and err.count("\n") == 1, err
    assert err.endswith(f'pip install ".[{extra}]"\n'), err
    assert not any(p.name.startswith("o.") for p in tmp_path.iterdir())


def test_python_control_systems_name_their_extra(monkeypatch):
    from lfsmc.adapters import control

    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(
        MissingExtraError, match=r'^python-control systems: needs the control package: pip install "\.\[control\]"$'
    ):
        control._ct()


def test_the_readme_documents_the_exit_code_and_every_hint_names_an_extra():
    readme = (ROOT / "README.md").read_text()
    assert f"{EXIT_MISSING_EXTRA} for a feature" in readme
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for path in (ROOT / "python" / "lfsmc").rglob("*.py"):
        text = path.read_text()
        assert "lfsmc[" not in text, path  # the README's spelling is ".[extra]"
        for extra in re.findall(r'MissingExtraError\.of\([^)]*"(\w+)"\)', text):
            assert extra in extras, (path, extra)
