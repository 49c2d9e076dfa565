"""Tests of ``lfsmc compare`` (issue 10, point 4).

What must hold: the small shipped spec runs in a few seconds and every controller appears
under every condition in comparison.csv and comparison.md, with the figures and the tuned
scenarios; the paper's law with the paper's gains is always the first row; the same file
gives the same table on 1 or 2 workers; each (controller, condition) is exactly the sweep
of its held-out scenarios; a bad file is one line naming the key, exit 2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import lfsmc
from lfsmc import METRIC_NAMES, ScenarioError
from lfsmc.cli import main
from lfsmc.compare import FILES, PAPER_ROW, CompareSpec, compare, load_compare
from lfsmc.compare.report import pareto_front

pytest.importorskip("cma")

SMALL = Path(__file__).resolve().parent.parent / "studies" / "comparison_small.toml"


@pytest.fixture(scope="module")
def shipped(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("compare") / "out"
    assert main(["compare", str(SMALL), "--out", str(out), "--workers", "2"]) == 0
    return out


def test_the_small_spec_writes_every_controller_under_every_condition(shipped: Path) -> None:
    spec = load_compare(SMALL)
    names = [r.name for r in spec.rows]
    conditions = [c.name for c in spec.conditions]
    assert names[0] == PAPER_ROW and len(names) == 5 and len(conditions) == 3
    for name in FILES:
        assert (shipped / name).stat().st_size > 0, name
    for name in ("error_vs_chattering.png", "tail_error_box.png"):
        assert (shipped / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = pd.read_csv(shipped / "comparison.csv")
    assert list(zip(table["condition"], table["controller"])) == [(c, n) for c in conditions for n in names]
    assert (table["runs"] == 8).all() and table["rms_e_d_median"].notna().all()
    assert table["chatter_hf_follower_median"].notna().all()  # the comparison turns the spectrum on
    md = (shipped / "comparison.md").read_text()
    for name in names + conditions:
        assert f"| {name} |" in md, name
    history = pd.read_csv(shipped / "history.csv")
    assert sorted(set(history["controller"])) == sorted(n for n in names if n not in (PAPER_ROW, "first-order-smc"))
    # each controller's scenario, normal scenario files
    for row in spec.rows:
        s = lfsmc.Scenario.from_toml(shipped / "tuned" / f"{row.name}.toml")
        assert s.follower.controller == dict(row.values)["follower.controller"]
    paper = lfsmc.Scenario.from_toml(shipped / "tuned" / f"{PAPER_ROW}.toml")
    assert (paper.follower.beta, paper.follower.lambda_, paper.follower.m) == ((2.0, 3.0), (2.0, 3.0), (0.01, 0.01))


def test_workers_do_not_change_the_table(shipped: Path, tmp_path: Path) -> None:
    assert main(["compare", str(SMALL), "--out", str(tmp_path / "one"), "--workers", "1"]) == 0
    for name in ("comparison.csv", "comparison.md", "history.csv"):
        assert (tmp_path / "one" / name).read_bytes() == (shipped / name).read_bytes(), name
    for toml in (shipped / "tuned").iterdir():
        assert (tmp_path / "one" / "tuned" / toml.name).read_bytes() == toml.read_bytes()


def test_each_cell_is_the_sweep_of_its_held_out_scenarios() -> None:
    spec = load_compare(SMALL)
    result = compare(spec, workers=2)
    row = next(r for r in spec.rows if r.name == "super-twisting")
    condition = spec.conditions[1]
    heldout = spec.heldout(row, condition)
    # the tuned values on the held-out base: a plain sweep must give the same runs
    base = heldout.base
    for key, value in result.values(row):
        base = base.with_value(key, value)
    assert base.follower.controller == "super-twisting" and base.disturbance.follower.kind == "sine"
    table = lfsmc.sweep(
        lfsmc.SweepSpec.create(base, heldout.axes, heldout.random, heldout.seed, heldout.samples, 1), workers=1
    )
    evaluation = result.evaluations[row.name, condition.name]
    for m in METRIC_NAMES:
        np.testing.assert_array_equal(evaluation.metric(m)[0], table[m].to_numpy(), err_msg=m)
    # held-out runs are not the training runs
    training = lfsmc.sweep(spec.tune_spec(row).training, workers=1)
    assert not np.isin(table["seed"], training["seed"]).any()


def test_the_paper_row_keeps_the_papers_gains_whatever_the_base(tmp_path: Path) -> None:
    (tmp_path / "base.toml").write_text('[follower]\nbeta = [5.0, 5.0]\nm = [0.2, 0.2]\nlaw = "limit"\n')
    text = SMALL.read_text().replace('base = "paper"', 'base = "base.toml"')
    spec = CompareSpec.from_toml_string(text, base_dir=tmp_path)
    paper = spec.rows[0].apply(spec.training.base)
    assert (paper.follower.beta, paper.follower.m, paper.follower.law) == ((2.0, 3.0), (0.01, 0.01), "paper")
    assert spec.rows[1].apply(spec.training.base).follower.beta == (5.0, 5.0)  # the others keep the base's


def test_the_pareto_front() -> None:
    x = np.array([1.0, 2.0, 3.0, 0.5, 2.0, 4.0])
    y = np.array([5.0, 2.0, 3.0, 6.0, 1.0, 0.5])
    assert pareto_front(x, y).tolist() == [3, 0, 4, 5]  # (0.5, 6), (1, 5), (2, 1), (4, 0.5)


# ------------------------------------------------------------------------- bad input


def _bad(old: str, new: str) -> str:
    text = SMALL.read_text()
    assert old in text
    return text.replace(old, new)


BAD = [
    (_bad("[compare]", "[comparison]"), 'unknown section "comparison"'),
    (SMALL.read_text().split("[conditions.nominal]")[0], "conditions: required"),
    (_bad("generations = 3\n", ""), "compare.generations: required"),
    (_bad("seed = 0\ngenerations", 'seed = 0\nerror = "rms"\ngenerations'), 'compare.error: unknown metric "rms"'),
    (_bad("seed = 0\ngenerations", "seed = 0\nbudget = 3\ngenerations"), 'compare: unknown key "budget"'),
    (
        _bad("[controllers.paper]\n", "[controllers.paper-gains]\n").replace(
            "controllers.paper.tune", "controllers.paper-gains.tune"
        ),
        "controllers.paper-gains: the name of the row that is always there",
    ),
    (_bad('"sim.ts" = 0.02', '"sim.ts" = -0.02'), "conditions.ts-20ms: sim.ts: must be > 0"),
    (
        _bad('"sim.ts" = 0.02', '"sim.t_final" = 3.0'),
        'conditions.ts-20ms: "sim.t_final": is swept by the training set too',
    ),
    (
        _bad('"sim.ts" = 0.02', '"follower.controller" = "paper"'),
        'conditions.ts-20ms: "follower.controller": is set by controllers.paper-gains too',
    ),
    (_bad('"follower.k_sw" = [0.01, 0.01]', '"follower.k_sw" = [0.01]'), "controllers.first-order-smc: follower.k_sw"),
    (
        _bad(
            '"follower.k[0]" = { bounds = [0.2, 20.0] }',
            '"follower.k[0]" = { bounds = [0.2, 20.0] }\n"follower.kk[0]" = { bounds = [0.2, 20.0] }',
        ),
        "controllers.feedback-linearisation.tune",
    ),
    (
        _bad('"follower.feedforward" = true', '"follower.feedforward" = true\n"follower.k" = [1.0, 1.0]'),
        'controllers.feedback-linearisation.tune: "follower.k[0]": is given a value in controllers.feedback-linearisation too',
    ),
    (_bad("[conditions.fast-sine]", '[conditions."fast sine"]'), "conditions.fast sine: a name of letters"),
    (_bad("[conditions.fast-sine]", "[conditions.fast.sine]"), "quote a name that holds a dot"),
    (
        _bad("[conditions.ts-20ms]", '[conditions.ts-20ms]\n"plant.kind" = "wheels"\n"plant.free_current" = 9.0'),
        "conditions.ts-20ms: plant.stall_current, plant.free_current",
    ),
]


@pytest.mark.parametrize(("text", "needle"), BAD)
def test_bad_compare_files_fail_with_one_line(text: str, needle: str) -> None:
    with pytest.raises(ScenarioError) as info:
        CompareSpec.from_toml_string(text)
    message = str(info.value)
    assert needle in message and "\n" not in message, message


def test_the_cli_says_bad_input_in_one_line_with_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD[6][0])
    for args in (
        ["compare", str(bad), "--out", str(tmp_path / "o")],
        ["compare", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")],
        ["compare", str(SMALL), "--out", str(tmp_path / "o"), "--workers", "0"],
        ["compare", str(SMALL), "--out", str(tmp_path / "nowhere" / "o")],
    ):
        capsys.readouterr()
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith("lfsmc: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()


def test_the_studys_summary_reads_a_smaller_comparison(shipped: Path, capsys: pytest.CaptureFixture) -> None:
    """studies/comparison_summary.py on the small spec's folder (3 of the study's 18
    conditions, 5 of its 11 controllers): its own tables, no KeyError."""
    import runpy

    summary = runpy.run_path(str(SMALL.parent / "comparison_summary.py"))
    assert summary["main"](shipped) == 0
    out = capsys.readouterr().out
    assert "| controller | nominal | fast-sine | ts-20ms |" in out
    assert "(paper-gains' rank of 5)" in out and out.count("## median rms_e_d [mm]") == 1
    assert summary["main"](shipped / "nowhere") == 2
