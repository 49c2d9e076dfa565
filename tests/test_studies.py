"""The studies' scripts write where they are told (``--out``; by default a folder under the
working directory that git ignores), never their inputs or a tracked file; their inputs are
what the scripts' designs make; and where a study is cheap, what it writes now is what
docs/figures holds (the docs quote those files)."""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from figure_checks import png_size
from lfsmc import Scenario
from lfsmc.cli import main

ROOT = Path(__file__).resolve().parent.parent
STUDIES = ROOT / "studies"
FIGURES = ROOT / "docs" / "figures"


def study_module(name: str):
    """A study script as a module (its folder on the path, as when it runs)."""
    import importlib

    sys.path.insert(0, str(STUDIES))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(STUDIES))


def snapshot() -> dict[str, str]:
    """Every file under studies/ and docs/ (but studies/results/), by its content's hash."""
    out = {}
    for top in (STUDIES, ROOT / "docs"):
        for path in top.rglob("*"):
            if path.is_file() and "results" not in path.relative_to(ROOT).parts[:2] and "__pycache__" not in path.parts:
                out[str(path.relative_to(ROOT))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def same_numbers(a, b, where="") -> None:
    """JSON values equal, NaN equal to NaN, floats to the last bit."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), (where, set(a) ^ set(b))
        for k in a:
            same_numbers(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            same_numbers(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert a == b, (where, a, b)


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory):
    """The three Python studies at a few starts each, into their --out folders, from a
    working directory outside the repository; the files under studies/ and docs/ before
    and after."""
    tmp = tmp_path_factory.mktemp("studies")
    before = snapshot()
    cost = FIGURES / "formations" / "timings.json"
    commands = {
        "robustness": ["robustness.py", "--n", "12", "--records", "2", "--local", "4"],
        "safety": ["safety.py", "--n", "24", "--wedge", "2"],
        "formations": ["formations.py", "--starts", "2", "--cost-from", str(cost)],
    }
    procs = {
        name: subprocess.Popen(
            [sys.executable, str(STUDIES / args[0]), *args[1:], "--out", str(tmp / name)],
            cwd=tmp,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, args in commands.items()
    }
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, (name, err[-2000:])
    return tmp, before, snapshot()


def test_the_studies_write_only_under_out(quick_runs):
    tmp, before, after = quick_runs
    assert before == after  # no input rewritten, no tracked file touched
    assert sorted(p.name for p in tmp.iterdir()) == ["formations", "robustness", "safety"]  # nothing else in the cwd
    for name, files in {
        "robustness": {
            "results.json",
            "timings.json",
            "success_map.png",
            "settling_time.png",
            "peak_wheel_speed.png",
            "robustness.parquet",
        },
        "safety": {"results.json", "timings.json", "closest_runs.png", "where_it_acts.png"},
        "formations": {
            "results.json",
            "timings.json",
            "shapes.png",
            "chain_errors.png",
            "cost.png",
            "wedge_min_pair_distance.png",
            "formation_wedge.parquet",
        },
    }.items():
        assert {p.name for p in (tmp / name).iterdir()} == files, name
        # the docs' folder holds these figures and results (the tables are not tracked)
        tracked = {p.name for p in (FIGURES / name).iterdir()}
        assert {f for f in files if not f.endswith(".parquet")} == tracked, name
        for figure in (tmp / name).glob("*.png"):  # at least 1,000 pixels wide
            assert png_size(figure)[0] >= 1000, figure.name


def test_a_cheap_study_gives_the_committed_numbers(quick_runs):
    """The chain study and the wedge's start at its slots do not depend on the number of
    random starts: regenerated, they are docs/figures/formations/results.json's, bit for bit;
    the cost figure drawn from the kept timings is the kept cost."""
    tmp, _, _ = quick_runs
    got = json.loads((tmp / "formations" / "results.json").read_text())
    want = json.loads((FIGURES / "formations" / "results.json").read_text())
    same_numbers(got["chain"], want["chain"], "chain")
    same_numbers(got["wedge"]["at_slots"], want["wedge"]["at_slots"], "wedge.at_slots")
    kept = json.loads((FIGURES / "formations" / "timings.json").read_text())
    assert json.loads((tmp / "formations" / "timings.json").read_text())["cost"] == kept["cost"]


def test_the_experiments_files_are_the_committed_ones(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "experiment")]) == 0
    capsys.readouterr()
    for name in ("metrics.json", "scenario.toml"):
        assert (tmp_path / "experiment" / name).read_bytes() == (FIGURES / "experiment" / name).read_bytes(), name


def test_the_wedge_inputs_are_what_the_scripts_make():
    """studies/formation_wedge_base.toml and formation_wedge.toml are formations.py's design
    (wedge_files), studies/safety_wedge.toml is safety.py's (wedge_sweep_text): the scripts
    read them and never write them."""
    formations, safety = study_module("formations"), study_module("safety")
    scenario, sweep = formations.wedge_files(1000)
    assert Scenario.from_toml(STUDIES / "formation_wedge_base.toml") == scenario
    assert (STUDIES / "formation_wedge.toml").read_text() == sweep
    assert (STUDIES / "safety_wedge.toml").read_text() == safety.wedge_sweep_text(1000)


def test_the_default_outputs_are_under_the_working_directory_and_ignored():
    for script in ("robustness.py", "safety.py", "formations.py", "networks.py"):
        name = script.removesuffix(".py")
        text = subprocess.run(
            [sys.executable, str(STUDIES / script), "--help"], capture_output=True, text=True, check=True
        ).stdout
        assert f"default studies/results/{name}" in " ".join(text.split()), script
    assert "out=studies/results/sweeps" in (STUDIES / "run.sh").read_text()
    ignored = subprocess.run(["git", "check-ignore", "-q", "studies/results/robustness/results.json"], cwd=ROOT)
    if ignored.returncode == 128:
        pytest.skip("not a git checkout")
    assert ignored.returncode == 0


def test_run_sh_refuses_an_unknown_argument_in_one_line():
    proc = subprocess.run(["bash", str(STUDIES / "run.sh"), "--bogus"], capture_output=True, text=True)
    assert (
        proc.returncode == 2
        and proc.stderr == "studies/run.sh: unknown argument --bogus (usage: studies/run.sh [--out DIR])\n"
    )


# ------------------------------------------------------------------ the network study

NETWORKS_FILES = {
    "results.json",
    "timings.json",
    "margin_measurement.png",
    "margin_link.png",
    "loss.png",
    "string_stability.png",
}


@pytest.fixture(scope="module")
def networks_run(tmp_path_factory):
    """studies/networks.py at its smallest: two controllers (the paper's law with its gains,
    and with feed-forward), 6 starts, three latencies, a column of 2 followers; from a
    working directory outside the repository."""
    tmp = tmp_path_factory.mktemp("networks")
    before = snapshot()
    args = ["--starts", "6", "--grid", "0,2,8", "--controllers", "paper-gains,paper-ff"]
    args += ["--chain", "2", "--chain-latencies", "0,4", "--workers", "1", "--out", str(tmp / "out")]
    proc = subprocess.run(
        [sys.executable, str(STUDIES / "networks.py"), *args], cwd=tmp, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return tmp, before, snapshot(), json.loads((tmp / "out" / "results.json").read_text())


def test_the_networks_study_writes_only_under_out(networks_run):
    tmp, before, after, _ = networks_run
    assert before == after
    assert [p.name for p in tmp.iterdir()] == ["out"]
    assert {p.name for p in (tmp / "out").iterdir()} == NETWORKS_FILES
    assert {p.name for p in (FIGURES / "networks").iterdir()} == NETWORKS_FILES  # what docs/figures keeps
    for figure in (tmp / "out").glob("*.png"):
        assert png_size(figure)[0] >= 1000, figure.name


def test_the_networks_results_hold_their_invariants(networks_run):
    """Fractions in [0, 1] and counts / starts; margins on the grid and consistent with the
    fractions; at latency 0 the converged fraction is that of the comparison's plain held-out
    sweep of the same starts (computed here with lfsmc's own API); the p-values in [0, 1]."""
    import dataclasses

    import lfsmc
    from lfsmc.compare.spec import Row, load_compare

    _, _, _, r = networks_run
    study = r["study"]
    grid, n = study["grid_samples"], study["starts"]
    assert grid == [0, 2, 8] and n == 6
    assert study["seed"] not in study["comparison_seeds"].values()
    assert r["twins"] == {"paper-gains": "paper-ff"} and r["duplicates"]["paper"] == "paper-gains"
    spec = load_compare(STUDIES / "comparison.toml")
    conditions = {c.name: c for c in spec.conditions}
    for kind in ("measurement", "link"):
        for plant, rows in r[kind].items():
            for name, c in rows.items():
                assert len(c["converged"]) == len(grid)
                for f, k in zip(c["converged"], c["converged_count"]):
                    assert 0.0 <= f <= 1.0 and f == k / n
                assert all(0.0 <= f <= 1.0 for f in c["leader_in_band"] + c["follower_in_band"] + c["collision"])
                m = c["margin"]
                passing = [f >= study["target"] for f in c["converged"]]
                if m["samples"] is None:
                    assert not passing[0] and m["next_samples"] == 0
                else:
                    i = grid.index(m["samples"])
                    assert all(passing[: i + 1]) and m["fraction"] == c["converged"][i]
                    assert m["at_least"] == (i == len(grid) - 1)
                    assert m["next_samples"] is None if m["at_least"] else m["next_samples"] == grid[i + 1]
                    assert m["at_least"] or not passing[i + 1]
                    assert m["ci95"][0] <= m["fraction"] <= m["ci95"][1]
                assert m["largest_passing_samples"] in grid + [None]
                # latency 0: the comparison's held-out sweep with the study's seed and starts
                values = tuple(tuple(v) for v in r["controllers"][name]["values"])
                plain = spec.heldout(Row(name, values, ()), conditions[study["plants"][plant]])
                plain = dataclasses.replace(plain, seed=study["seed"], samples=n)
                frame = lfsmc.sweep(plain, workers=1, progress=False)
                assert c["converged"][0] == float((frame["converged"] == 1.0).mean()), (kind, plant, name)
    assert all(v["identical_metrics"] for plant in r["check"].values() for v in plant.values())
    assert r["controllers"]["paper-ff"]["feedforward"] and not r["controllers"]["paper-gains"]["feedforward"]
    assert set(r["link"]["kinematic"]) == {"paper-ff"}  # only a feed-forward controller uses the link

    def tests(tree):
        if isinstance(tree, dict):
            if "p" in tree:
                yield tree
            for v in tree.values():
                yield from tests(v)

    found = list(tests(r["feedforward_tests"])) + list(tests(r["loss"]))
    assert len(found) == study["holm_families"]["feedforward_tests"] + study["holm_families"]["loss"] > 0
    assert all(0.0 <= t["p"] <= t["p_holm"] <= 1.0 for t in found)
    for plant in ("kinematic", "wheels"):
        entry = r["loss"][plant]["paper-ff"]
        assert entry["same_seeds"] and set(entry["hold"]) == set(r["loss"]["settings"])
    rows = r["string"]["rows"]
    assert [(row["feedforward"], row["link_latency_samples"]) for row in rows] == [(False, 0), (True, 0), (True, 4)]
    assert all(len(row["peak_e_d_tail_m"]) == 2 and len(row["amplification_per_edge"]) == 1 for row in rows)


def test_the_networks_page_quotes_the_committed_results():
    """docs/networks.md holds every table that studies/networks.py's page_tables makes of
    docs/figures/networks/results.json, verbatim."""
    networks = study_module("networks")
    results = json.loads((FIGURES / "networks" / "results.json").read_text())
    page = (ROOT / "docs" / "networks.md").read_text()
    for name, table in networks.page_tables(results).items():
        assert table in page, name
