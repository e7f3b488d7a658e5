"""Tests of the splits of nlrdm.nonlinear.regression: random half and contiguous blocks."""

import numpy as np
import pytest

from nlrdm.errors import IdentificationError, OptionError
from nlrdm.nonlinear.regression import split_blocks, split_samples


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
