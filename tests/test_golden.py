"""Nothing changes for users: every golden run's arrays and metrics, a sweep table, and the
lines that refuse bad input are what ``tests/data/golden.json`` recorded (``tests/golden_cases.py``
says what the set holds and how it was made). Only recorded entries are compared: arrays,
metrics and columns added later are not in the file."""

from __future__ import annotations

import json

import pytest

import golden_cases as g

GOLDEN = json.loads(g.GOLDEN.read_text())
RUNS = g.runs()


@pytest.mark.parametrize("name", sorted(GOLDEN["runs"]))
def test_run_is_the_golden_one(name: str) -> None:
    want, got = GOLDEN["runs"][name], g.record_run(RUNS[name])
    assert got["stop"] == want["stop"]
    for array, facts in want["arrays"].items():
        assert got["arrays"].get(array) == facts, array
    for metric, value in want["metrics"].items():
        assert got["metrics"].get(metric) == value, metric
    assert set(got["robot_metrics"]) == set(want["robot_metrics"])
    for robot, metrics in want["robot_metrics"].items():
        for metric, value in metrics.items():
            assert got["robot_metrics"][robot].get(metric) == value, (robot, metric)


def test_sweep_table_is_the_golden_one() -> None:
    got = g.record_sweep()
    for column, digest in GOLDEN["sweep"].items():
        assert got.get(column) == digest, column


def test_refusals_are_the_golden_lines() -> None:
    assert g.refusals() == GOLDEN["refusals"]


def test_cli_refusals_are_the_golden_lines_and_codes() -> None:
    assert g.cli() == GOLDEN["cli"]
