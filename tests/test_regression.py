"""Tests of nlrdm.nonlinear.regression: the random half and contiguous block splits, remembered fits."""

from dataclasses import replace

import numpy as np
import pytest

from nlrdm.errors import IdentificationError, OptionError
from nlrdm.nonlinear.regression import RegressionProblem, split_blocks, split_samples


def test_blocks_are_contiguous_alternate_and_cover_every_sample_once():
    train, valid = split_blocks(1000, seed=0, n_blocks=10)
    assert np.array_equal(np.sort(np.concatenate([train, valid])), np.arange(1000))
    runs = np.split(valid, np.flatnonzero(np.diff(valid) > 1) + 1)
    assert len(runs) == 5 and all(run.size == 100 for run in runs)
    assert valid[0] == 0  # even seed: even blocks held out
    assert split_blocks(1000, seed=1, n_blocks=10)[1][0] == 100


def test_split_samples_names_the_split_and_refuses_unknown_ones():
    assert np.array_equal(split_samples(100, 3, "blocks")[1], split_blocks(100, 3)[1])
    assert split_samples(100, 3, "random")[1].size == 50
    with pytest.raises(OptionError, match="unknown split"):
        split_samples(100, 3, "halves")
    with pytest.raises(IdentificationError, match="blocks"):
        split_blocks(10, 0, n_blocks=10)


def _problem(seed: int = 0) -> RegressionProblem:
    rng = np.random.default_rng(seed)
    theta, forced = rng.standard_normal((400, 4)), rng.standard_normal((400, 2))
    y = forced @ [1.0, -2.0] + 0.5 * theta[:, 1] + 0.01 * rng.standard_normal(400)
    train, valid = split_samples(400, seed, "random")
    return RegressionProblem(theta, y, forced, ("a", "b", "c", "d"), ("c0", "k0"), train, valid)


def test_remembered_fits_and_scores_equal_a_fresh_problems_and_callers_cannot_corrupt_them():
    problem = _problem()
    first = problem.fit((1, 3))
    first[:] = 0.0  # a caller's change to the returned array is not remembered
    again, fresh = problem.fit((1, 3)), _problem().fit((1, 3))
    np.testing.assert_array_equal(again, fresh)
    assert np.all(again != 0.0)
    assert problem.score((1, 3), again) == _problem().score((1, 3), fresh)
    assert problem.score((1, 3), 1.1 * again) != problem.score((1, 3), again)
    # a problem made from another by replace() does not inherit its answers
    shifted = replace(problem, y=problem.y + 1.0)
    assert not np.array_equal(shifted.fit((1, 3)), again)
