"""Tuning and comparing refuse a gain the controller does not use (one line naming the key and
the controller, exit 2), the table of which controller uses which gain is the core's, and
docs/comparison.md's tuning example runs and tunes."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from lfsmc import Scenario, ScenarioError, simulate
from lfsmc.cli import main
from lfsmc.compare.spec import CompareSpec
from lfsmc.scenario import CONTROLLERS
from lfsmc.tune.spec import CONTROLLER_GAINS, TuneSpec

pytest.importorskip("cma", reason='tuning needs cma: pip install ".[tune]" (.[test] installs it)')

DOCS = Path(__file__).resolve().parent.parent / "docs" / "comparison.md"

TUNE = """
[sweep]
base = "paper"
seed = 1
samples = 4
{grid}
[random]
"follower.pose[0]" = {{ uniform = [0.0, 0.2] }}
[tune]
generations = 2
population = 4
[tune.gains]
"{key}" = {{ bounds = [0.05, 50.0] }}
[cost]
weights = {{ rms_e_d = 1.0 }}
"""


def start_away(s: Scenario) -> Scenario:
    """A short run whose errors are not zero, so that every gain acts."""
    return s.with_value("sim.t_final", 2.0).with_value("follower.pose", [0.0, -0.5, 1.2])


def gain_names() -> list[str]:
    return sorted({name for names in CONTROLLER_GAINS.values() for name in names})


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_table_of_gains_is_what_the_core_uses(controller):
    """Changing a gain of the controller changes the run; changing any other family's gain
    leaves every array of the record the same, bit for bit."""
    assert set(CONTROLLER_GAINS) == set(CONTROLLERS)
    base = start_away(Scenario.paper().with_value("follower.controller", controller))
    run = simulate(base)
    for name in gain_names():
        changed = simulate(base.with_value(f"follower.{name}[0]", 1.7 * base.get(f"follower.{name}[0]") + 0.01))
        same = all(np.array_equal(run[k], changed[k], equal_nan=True) for k in ("u_follower", "d", "alpha"))
        assert same == (name not in CONTROLLER_GAINS[controller]), (controller, name)


@pytest.mark.parametrize(
    "key, grid, message",
    [
        (
            "follower.k1[0]",
            "",
            '"follower.k1[0]": follower.controller = "paper" does not use k1 '
            "(paper's gains: beta, lambda, m; k1 is super-twisting's)",
        ),
        (
            "follower.k[1]",
            "",
            '"follower.k[1]": follower.controller = "paper" does not use k '
            "(paper's gains: beta, lambda, m; k is first-order-smc's and proportional's)",
        ),
        (
            "leader.k2[0]",
            '[grid]\n"leader.controller" = ["proportional"]',
            '"leader.k2[0]": leader.controller = "proportional" does not use k2',
        ),
        (
            "follower.beta[0]",
            '[grid]\n"follower.controller" = ["super-twisting", "proportional"]',
            'follower.controller = "proportional" or "super-twisting" does not use beta',
        ),
    ],
)
def test_an_unused_gain_is_refused_in_one_line(tmp_path, capsys, key, grid, message):
    text = TUNE.format(key=key, grid=grid)
    with pytest.raises(ScenarioError) as info:
        TuneSpec.from_toml_string(text)
    assert str(info.value).startswith("tune.gains: ") and message in str(info.value) and "\n" not in str(info.value)
    path = tmp_path / "t.toml"
    path.write_text(text)
    assert main(["tune", str(path), "--out", str(tmp_path / "tuned.toml")]) == 2
    err = capsys.readouterr().err
    assert err == f"lfsmc: error: {info.value}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.toml"]  # refused before any work


@pytest.mark.parametrize(
    "key, grid",
    [
        ("follower.k1[0]", '[grid]\n"follower.controller" = ["super-twisting"]'),
        ("follower.k1[0]", '[grid]\n"follower.controller" = ["paper", "super-twisting"]'),  # some runs use it
        ("follower.lambda[1]", ""),
        ("follower.speed_margin", ""),  # not a controller's gain: the law variants use it
    ],
)
def test_a_gain_some_run_uses_is_accepted(key, grid):
    text = TUNE.format(key=key, grid=grid).replace(
        "[0.05, 50.0]", "[0.05, 0.95]" if "margin" in key else "[0.05, 50.0]"
    )
    assert [g.key for g in TuneSpec.from_toml_string(text).gains] == [key]


def test_a_formation_counts_every_robot_a_key_reaches(tmp_path):
    from wedge import WEDGE_ROBOTS

    robots = WEDGE_ROBOTS.replace('name = "f4"', 'name = "f4"\ncontroller = "super-twisting"')
    (tmp_path / "wedge.toml").write_text(Scenario.paper().to_toml() + robots)
    text = TUNE.format(key="follower.k1[0]", grid="").replace('base = "paper"', 'base = "wedge.toml"')
    assert len(TuneSpec.from_toml_string(text, base_dir=tmp_path).gains) == 1  # f4 uses it
    with pytest.raises(ScenarioError, match=r'"robots\.f1\.k1\[0\]": robots\.f1\.controller = "paper" does not'):
        TuneSpec.from_toml_string(text.replace("follower.k1[0]", "robots.f1.k1[0]"), base_dir=tmp_path)
    # without f4's controller, no follower uses it
    (tmp_path / "wedge.toml").write_text(Scenario.paper().to_toml() + WEDGE_ROBOTS)
    with pytest.raises(ScenarioError, match=r"every robot's controller it reaches = \"paper\" does not use k1"):
        TuneSpec.from_toml_string(text, base_dir=tmp_path)


COMPARE = """
[sweep]
base = "paper"
seed = 1
samples = 2
[random]
"follower.pose[0]" = { uniform = [0.0, 0.2] }
[compare]
generations = 2
population = 2
[cost]
weights = { rms_e_d = 1.0 }
[controllers.st]
"follower.controller" = "super-twisting"
[controllers.st.tune]
"follower.KEY[0]" = { bounds = [0.05, 50.0] }
[conditions.nominal]
"""


def test_comparing_refuses_an_unused_gain_of_a_row(tmp_path, capsys):
    assert [r.name for r in CompareSpec.from_toml_string(COMPARE.replace("KEY", "k2")).rows] == ["paper-gains", "st"]
    message = (
        'controllers.st.tune: "follower.lambda[0]": follower.controller = "super-twisting" does not use '
        "lambda (super-twisting's gains: k1, k2; lambda is paper's)"
    )
    with pytest.raises(ScenarioError) as info:
        CompareSpec.from_toml_string(COMPARE.replace("KEY", "lambda"))
    assert str(info.value) == message
    path = tmp_path / "c.toml"
    path.write_text(COMPARE.replace("KEY", "lambda"))
    assert main(["compare", str(path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == f"lfsmc: error: {message}\n"
    assert not (tmp_path / "out").exists()


def docs_tuning_file() -> str:
    """The tuning file of docs/comparison.md (its first TOML block)."""
    (block, *_) = re.findall(r"```toml\n(.*?)```", DOCS.read_text(encoding="utf-8"), re.S)
    assert block.startswith("[sweep]") and "[tune.gains]" in block
    return block


def test_the_docs_tuning_example_tunes(tmp_path, capsys):
    """The example as written, with a smaller budget (its 20 x 16 candidates on 200 runs of 60 s
    take minutes): CMA-ES moves both gains of the paper's law, and the tuned gains cost less
    than the start."""
    text = docs_tuning_file()
    small = {
        "\nsamples = 200": "\nsamples = 8",
        "generations = 20 ": "generations = 4 ",
        "population = 16 ": "population = 6 ",
        "heldout_samples = 200": "heldout_samples = 8",
    }
    for old, new in small.items():
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    (tmp_path / "TUNE.toml").write_text(text)
    out = tmp_path / "TUNED.toml"
    assert main(["tune", str(tmp_path / "TUNE.toml"), "--out", str(out)]) == 0
    said = capsys.readouterr().out
    start, tuned = (float(x) for x in re.search(r"training cost (\S+) -> (\S+),", said).groups())
    assert tuned < start and "4 generations" in said, said
    scenario = Scenario.from_toml(out)
    assert scenario.follower.controller == "paper"
    assert scenario.follower.lambda_[0] != 2.0 and scenario.follower.beta[0] != 1.0  # both moved from their start
