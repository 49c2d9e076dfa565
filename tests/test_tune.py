"""Tests of ``lfsmc tune`` (issue 10, point 3).

What must hold: the same file gives the same TUNED.toml, byte for byte, run twice and on 1
or 2 workers; the tuned gains are at least as good as the start on the held-out set; every
candidate lies within its bounds; Ctrl-C leaves the previous result as it was, exits 130 and
``--resume`` writes the uninterrupted run's bytes; the API keeps the best gains so far; a bad
file is one line naming the key, exit 2; the cost is the documented one; the candidates'
columns reach the engine as their scenario values would.

The problems are small (runs of 4 s, 12 training draws, 4 to 5 generations) so the file
runs in a few seconds on two cores.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lfsmc
from lfsmc import METRIC_NAMES, ScenarioError
from lfsmc.cli import main
from lfsmc.sweep.spec import SweepSpec
from lfsmc.tune import Cost, TuneSpec, load_tune, tune, tuned_toml
from lfsmc.tune import evaluate as evaluate_module
from lfsmc.tune.evaluate import Evaluator, candidate_cost, run_cost
from terminal import run_on_terminal

pytest.importorskip("cma")

SHORT = """
[sim]
t_final = 4.0
[metrics]
tail_fraction = 0.5
"""

# the follower's proportional gains from the paper's (2, 3): the start is far from the best
TUNE = """
[sweep]
base = "short.toml"
seed = 1
samples = 12
[random]
"follower.pose[0]" = { uniform = [0.0, 0.2] }
"follower.pose[1]" = { uniform = [-0.5, -0.3] }

[tune]
seed = 3
generations = 4
population = 6
heldout_seed = 9
heldout_samples = 16

[tune.gains]
"follower.lambda[0]" = { bounds = [0.5, 20.0] }
"follower.lambda[1]" = { bounds = [0.5, 20.0] }

[cost]
weights = { rms_e_d = 1.0, rms_e_alpha = 0.1 }
worst = 0.5
"""


def write(tmp_path: Path, text: str, name: str = "t.toml") -> Path:
    """A tuning file beside its short base scenario."""
    (tmp_path / "short.toml").write_text(SHORT)
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def tune_file(tmp_path: Path) -> Path:
    return write(tmp_path, TUNE, "tune.toml")


# ------------------------------------------------------------------------ determinism


def test_the_same_file_gives_the_same_bytes_on_any_workers(tune_file: Path, tmp_path: Path) -> None:
    outs = []
    for i, workers in enumerate(("1", "2", "2")):
        out = tmp_path / f"tuned{i}.toml"
        assert main(["tune", str(tune_file), "--out", str(out), "--workers", workers]) == 0
        outs.append(out)
    first = outs[0].read_bytes()
    assert all(o.read_bytes() == first for o in outs[1:])
    for name in ("history.csv", "report.csv", "report.md"):
        texts = {(tmp_path / f"tuned{i}-report" / name).read_bytes() for i in range(3)}
        assert len(texts) == 1, name
    # the file is a normal scenario, and another seed searches elsewhere
    tuned = lfsmc.Scenario.from_toml(outs[0])
    assert tuned.follower.lambda_ != (2.0, 3.0) and tuned.sim.t_final == 4.0
    other = load_tune(tune_file)
    other = TuneSpec(other.training, other.gains, other.cost, type(other.budget)(**{**vars(other.budget), "seed": 4}))
    assert tuned_toml(tune(other, workers=2)).encode() != first


def test_tuned_gains_beat_the_start_on_the_held_out_set(tune_file: Path) -> None:
    result = tune(tune_file, workers=2)
    table = result.table.set_index(["set", "gains"])
    assert result.stop == "budget" and result.generations == 4
    assert table.loc[("training", "tuned"), "cost"] == result.cost  # the same bits as in the search
    assert table.loc[("training", "start"), "cost"] == result.start_cost
    assert result.cost <= result.start_cost
    assert table.loc[("held-out", "tuned"), "cost"] <= table.loc[("held-out", "start"), "cost"]
    assert table.loc[("held-out", "start"), "runs"] == 16
    # the history: one row a generation; the best so far never rises
    h = result.history
    assert list(h["generation"]) == [1, 2, 3, 4]
    assert (np.diff(h["best_so_far"]) <= 0).all() and h["best_so_far"].iloc[-1] == result.cost
    assert tuple(h.iloc[-1][list(result.keys)]) == result.values


def test_every_candidate_lies_within_its_bounds(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # narrow bounds and a wide first step: CMA-ES pushes candidates against both bounds
    text = TUNE.replace("[0.5, 20.0] }", "[1.8, 2.5], start = 2.0 }").replace(
        "generations = 4", "sigma = 1.0\ngenerations = 5"
    )
    path = write(tmp_path, text)
    seen: list[np.ndarray] = []
    real = evaluate_module.call_engine

    def spy(base_json, keys, values, seeds, threads):
        assert keys[-2:] == ["follower.lambda[0]", "follower.lambda[1]"]
        seen.append(values[:, -2:].copy())
        return real(base_json, keys, values, seeds, threads)

    monkeypatch.setattr(evaluate_module, "call_engine", spy)
    result = tune(path, workers=2)
    values = np.concatenate(seen)
    assert len(seen) == 5 + 2  # a call a generation, then one for each set of the table
    assert values.min() >= 1.8 and values.max() <= 2.5
    assert np.isclose(values, 1.8, rtol=0, atol=0.02).any() and np.isclose(values, 2.5, rtol=0, atol=0.02).any()
    assert all(1.8 <= v <= 2.5 for v in result.values)


# ---------------------------------------------------------------------------- Ctrl-C


@pytest.mark.parametrize("how", ["raise", "engine-flag"])
def test_ctrl_c_keeps_the_previous_result_and_resume_finishes_it(
    tune_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture, how: str
) -> None:
    # the uninterrupted run's bytes, in a folder of their own
    clean = tmp_path / "clean"
    clean.mkdir()
    assert main(["tune", str(tune_file), "--out", str(clean / "tuned.toml"), "--workers", "2"]) == 0
    # a previous result under the output's name, and its report
    out = tmp_path / "tuned.toml"
    two = write(tmp_path, TUNE.replace("generations = 4", "generations = 2"), "two.toml")
    assert main(["tune", str(two), "--out", str(out)]) == 0
    before = {p.relative_to(tmp_path): p.read_bytes() for p in [out, *sorted((tmp_path / "tuned-report").iterdir())]}
    real = evaluate_module.call_engine
    calls = 0

    def interrupted_third_call(base_json, keys, values, seeds, threads):
        nonlocal calls
        calls += 1
        if calls < 3:
            return real(base_json, keys, values, seeds, threads)
        if how == "raise":  # Ctrl-C between engine calls
            raise KeyboardInterrupt
        # Ctrl-C inside the engine: it returns the runs that finished and says so
        result, _ = real(base_json, keys, values[:5], seeds[:5], threads)
        return result._replace(), True

    with monkeypatch.context() as m:
        m.setattr(evaluate_module, "call_engine", interrupted_third_call)
        capsys.readouterr()
        assert main(["tune", str(tune_file), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted after 2 of 4 generations" in err and "is unchanged" in err, err
    after = {p.relative_to(tmp_path): p.read_bytes() for p in [out, *sorted((tmp_path / "tuned-report").iterdir())]}
    assert after == before  # the previous result, every file of it, as it was
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    checkpoint = tmp_path / "tuned.toml.checkpoint"
    assert len((checkpoint / "records.jsonl").read_text().splitlines()) == 2  # the two finished generations
    # without --resume the checkpoint is not thrown away silently
    assert main(["tune", str(tune_file), "--out", str(out)]) == 2
    assert "pass --resume" in capsys.readouterr().err
    # --resume runs generations 3 and 4 only and writes the uninterrupted run's bytes
    calls = 0

    def counted(*args):
        nonlocal calls
        calls += 1
        return real(*args)

    with monkeypatch.context() as m:
        m.setattr(evaluate_module, "call_engine", counted)
        assert main(["tune", str(tune_file), "--out", str(out), "--resume", "--workers", "1"]) == 0
    assert calls == 2 + 2  # two generations, then the start and the tuned values on each set
    assert out.read_bytes() == (clean / "tuned.toml").read_bytes()
    for name in ("history.csv", "report.csv", "report.md"):
        assert (tmp_path / "tuned-report" / name).read_bytes() == (clean / "tuned-report" / name).read_bytes()
    assert not checkpoint.exists() and not list(tmp_path.glob(".tuned.toml*"))


def test_the_api_keeps_the_best_so_far_on_ctrl_c(
    tune_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from lfsmc.tune import TuneInterrupted

    two = TUNE.replace("generations = 4", "generations = 2")
    expected = tune(write(tmp_path, two, "two.toml"), workers=2)
    real = evaluate_module.call_engine
    calls = 0

    def interrupted_third_call(*args):
        nonlocal calls
        calls += 1
        if calls < 3:
            return real(*args)
        raise KeyboardInterrupt

    monkeypatch.setattr(evaluate_module, "call_engine", interrupted_third_call)
    with pytest.raises(TuneInterrupted) as info:
        tune(tune_file, workers=2)
    result = info.value.result
    assert result.generations == 2 and result.values == expected.values
    assert "stop: interrupted after 2 of 4 generations: the best values so far" in tuned_toml(result)


@pytest.mark.skipif(sys.platform == "win32", reason="needs a pseudo-terminal")
def test_a_progress_bar_on_a_terminal_only(tune_file: Path, tmp_path: Path) -> None:
    args = [sys.executable, "-m", "lfsmc.cli", "tune", str(tune_file), "--out", str(tmp_path / "t.toml")]
    code, text = run_on_terminal(args)
    assert code == 0 and "4/4" in text and "gen" in text, text
    quiet = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout.startswith("wrote ")


# -------------------------------------------------------------------------- the cost


def test_the_cost_of_runs_and_of_candidates() -> None:
    cost = Cost(
        (("rms_e_d", 2.0), ("settling_time_d", 0.0), ("rms_e_alpha", 0.5)),
        worst=0.25,
        not_converged=1.0,
        collision=3.0,
        failed=10.0,
    )
    metrics = np.zeros((1, 6, len(METRIC_NAMES)))
    col = METRIC_NAMES.index
    metrics[0, :, col("rms_e_d")] = [0.1, 0.2, 0.3, np.nan, np.inf, 1e30]
    metrics[0, :, col("rms_e_alpha")] = 0.4
    metrics[0, :, col("settling_time_d")] = np.inf  # weight 0: never makes a cost infinite
    metrics[0, :, col("converged")] = [1.0, 0.0, 1.0, 1.0, 1.0, 1.0]
    completed = np.array([[True, True, True, False, True, True]])
    collision = np.array([[False, False, True, False, False, False]])
    runs = run_cost(cost, metrics, completed, collision)
    # a completed run never costs more than one that failed
    expected = [0.2 + 0.2, 0.4 + 0.2 + 1.0, 0.6 + 0.2 + 3.0, 10.0, 10.0, 10.0]
    np.testing.assert_allclose(runs[0], expected, rtol=1e-15)
    np.testing.assert_allclose(candidate_cost(cost, runs), [np.mean(expected) + 0.25 * 10.0], rtol=1e-15)


def test_candidates_run_as_their_scenarios_would(tmp_path: Path) -> None:
    # a string grid axis: two base scenarios, one engine call each; the candidates' values
    # are columns, and each candidate's runs equal a sweep of the base with those values
    text = TUNE.replace("[random]", '[grid]\n"reference.kind" = ["circle", "figure-eight"]\n[random]')
    spec = load_tune(write(tmp_path, text))
    candidates = np.array([[1.0, 4.0], [6.0, 0.7]])
    evaluation = Evaluator(spec.training, ("follower.lambda[0]", "follower.lambda[1]"), spec.cost)(candidates, 2)
    assert evaluation.metrics.shape == (2, 24, len(METRIC_NAMES))
    for c, gains in enumerate(candidates):
        base = spec.training.base.with_value("follower.lambda", gains.tolist())
        table = lfsmc.sweep(SweepSpec.create(base, spec.training.axes, spec.training.random, 1, 12, 1), workers=1)
        for m in METRIC_NAMES:
            np.testing.assert_array_equal(evaluation.metric(m)[c], table[m].to_numpy(), err_msg=m)
        assert list(evaluation.status[c]) == list(table["status"])
        assert list(evaluation.collision[c]) == list(table["collision"] == 1.0)


def test_a_spectral_metric_in_the_cost_turns_the_spectrum_on(tmp_path: Path) -> None:
    spec = load_tune(write(tmp_path, TUNE.replace("rms_e_alpha = 0.1", "chatter_hf_follower = 0.1")))
    evaluation = Evaluator(spec.training, tuple(g.key for g in spec.gains), spec.cost)(np.array([[2.0, 3.0]]), 2)
    hf = evaluation.metric("chatter_hf_follower")
    assert np.isfinite(hf).all() and (evaluation.run_costs < spec.cost.failed).all()  # NaN would fail every run


# ------------------------------------------------------------------------- bad input

BAD = [
    ("[tune]\ngenerations = 2\npopulation = 4\n", "tune.gains: required"),
    (
        '[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 1.0] }\n[cost]\nweights = { rms_e_d = 1.0 }',
        "tune.generations: required",
    ),
    (
        "[tune]\ngenerations = 0\npopulation = 4\n"
        + '[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 2.0] }'
        + "\n[cost]\nweights = { rms_e_d = 1.0 }",
        "tune.generations: must be an integer >= 1",
    ),
    (
        "[tune]\ngenerations = 2\npopulation = 1\n"
        + '[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 2.0] }'
        + "\n[cost]\nweights = { rms_e_d = 1.0 }",
        "tune.population: must be an integer >= 2",
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"follower.k" = { bounds = [0.1, 1.0] }',
        '"follower.k": is a vector',
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"follower.kk[0]" = { bounds = [0.1, 1.0] }',
        "names no scenario field",
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"sim.substeps" = { bounds = [1, 4] }',
        "must name a real number of the scenario (it holds an integer)",
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"follower.k[0]" = { bounds = [0.0, 1.0] }',
        "0 < low < high",
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"follower.k[0]" = { bounds = [2.0, 3.0] }',
        "start = 1.0 (the base scenario's value; give start = x): must lie within bounds",
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 3.0], begin = 1 }',
        'unknown key "begin"',
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 3.0] }\n'
        "[cost]\nweights = { rms = 1.0 }",
        'cost.weights: unknown metric "rms"',
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 3.0] }\n'
        "[cost]\nweights = { rms_e_d = 0.0 }",
        "at least one weight must be > 0",
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 3.0] }\n'
        "[cost]\nweights = { rms_e_d = 1.0 }\nfailed = -1",
        "cost.failed: must be >= 0",
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\nheldout_seed = 0\n[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 3.0] }\n'
        "[cost]\nweights = { rms_e_d = 1.0 }",
        "tune.heldout_seed: must differ from sweep.seed",
    ),
    (
        '[tune]\ngenerations = 2\npopulation = 4\nbudget = 3\n[tune.gains]\n"follower.k[0]" = { bounds = [0.1, 3.0] }\n'
        "[cost]\nweights = { rms_e_d = 1.0 }",
        'tune: unknown key "budget"',
    ),
    (
        '[grid]\n"follower.k[0]" = [1.0]\n[tune]\ngenerations = 2\npopulation = 4\n[tune.gains]\n'
        '"follower.k[0]" = { bounds = [0.1, 3.0] }\n[cost]\nweights = { rms_e_d = 1.0 }',
        "swept by the training set too",
    ),
    ("[tunes]\n", 'unknown section "tunes"'),
    ("[sweep]\nsamples = 0\n", "sweep.samples: must be an integer >= 1"),
]


@pytest.mark.parametrize(("text", "needle"), BAD)
def test_bad_tune_files_fail_with_one_line(tmp_path: Path, text: str, needle: str) -> None:
    with pytest.raises(ScenarioError) as info:
        TuneSpec.from_toml_string(text)
    message = str(info.value)
    assert needle in message and "\n" not in message, message


def test_the_cli_says_bad_input_in_one_line_with_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = write(tmp_path, BAD[7][0], "bad.toml")
    for args in (
        ["tune", str(bad), "--out", str(tmp_path / "o.toml")],
        ["tune", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o.toml")],
        ["tune", str(write(tmp_path, TUNE)), "--out", str(tmp_path / "o.toml"), "--workers", "0"],
        ["tune", str(write(tmp_path, TUNE)), "--out", str(tmp_path / "nowhere" / "o.toml")],
    ):
        capsys.readouterr()
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith("lfsmc: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    assert not (tmp_path / "o.toml").exists()


def test_gains_map_to_log_units_and_back(tune_file: Path) -> None:
    from lfsmc.tune.search import to_values

    spec = load_tune(tune_file)
    g = spec.gains[0]
    assert g.to_unit(g.low) == 0.0 and g.to_unit(g.high) == 1.0
    assert math.isclose(g.to_unit(math.sqrt(g.low * g.high)), 0.5)
    v = to_values(spec, np.array([[0.0, 1.0], [0.5, g.to_unit(2.0)]]))
    assert v[0].tolist() == [0.5, 20.0] and math.isclose(v[1, 0], math.sqrt(10.0)) and math.isclose(v[1, 1], 2.0)
