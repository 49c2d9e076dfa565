"""Run seeds: the sweep derives every run's scenario seed as numpy's
``SeedSequence([seed, run]).generate_state(1, uint64)[0]`` (docs/studies.md), computed for a
whole chunk at once by ``lfsmc.sweep.spec.run_seeds``; it must be numpy's, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lfsmc import SweepSpec
from lfsmc.sweep import MAX_RUNS
from lfsmc.sweep.spec import run_seeds

U64 = 2**64 - 1

#: seeds at every boundary of SeedSequence's 32-bit words, and near the top of the range
EDGE_SEEDS = [0, 1, 2, 7, 2**31, 2**32 - 1, 2**32, 2**32 + 1, 2**48, 2**63 - 1, 2**63, U64 - 1, U64]

#: runs at the word boundaries too, past MAX_RUNS (the function takes any uint64)
EDGE_RUNS = [0, 1, 2, 3, 2**31, 2**32 - 1, 2**32, 2**32 + 1, MAX_RUNS - 1, MAX_RUNS, 2**63, U64 - 1, U64]


def numpy_seeds(seed: int, runs) -> np.ndarray:
    return np.array(
        [np.random.SeedSequence([seed, int(r)]).generate_state(1, np.uint64)[0] for r in runs], dtype=np.uint64
    )


@pytest.mark.parametrize("seed", EDGE_SEEDS)
def test_edges_are_numpys(seed):
    runs = np.array(EDGE_RUNS, dtype=np.uint64)
    np.testing.assert_array_equal(run_seeds(seed, runs), numpy_seeds(seed, runs))


@given(
    seed=st.one_of(st.integers(0, U64), st.integers(U64 - 1000, U64), st.integers(0, 1000)),
    runs=st.lists(st.integers(0, MAX_RUNS), min_size=1, max_size=40),
)
def test_random_pairs_are_numpys(seed, runs):
    np.testing.assert_array_equal(run_seeds(seed, np.array(runs, dtype=np.int64)), numpy_seeds(seed, runs))


def test_a_whole_sweep_is_numpys():
    """Every run of a 3,000-run sweep at a seed near 2**64, and a block up to 1e8."""
    for seed, runs in ((U64 - 3, np.arange(3000)), (12345, np.arange(MAX_RUNS - 500, MAX_RUNS))):
        np.testing.assert_array_equal(run_seeds(seed, runs), numpy_seeds(seed, runs))


def test_the_spec_gives_each_run_its_own_seed():
    spec = SweepSpec.from_toml_string("[sweep]\nseed = 18446744073709551615\nrepeats = 50\n")
    seeds = spec.run_seeds(np.arange(spec.n_runs))
    assert seeds.dtype == np.uint64 and len(set(seeds.tolist())) == spec.n_runs
    np.testing.assert_array_equal(seeds, numpy_seeds(U64, range(spec.n_runs)))
    assert spec.scenario(49).sim.seed == int(seeds[49])


def test_out_of_range_is_refused():
    with pytest.raises(ValueError, match="seed"):
        run_seeds(2**64, np.arange(3))
    with pytest.raises(ValueError, match="runs"):
        run_seeds(1, np.array([0, -1]))
