"""Level tracking on known mode sets: matching by frequency and shape, gaps, verdicts."""

import numpy as np
import pytest

from nlrdm.errors import OptionError
from nlrdm.linear.poles import Poles
from nlrdm.linear.tracking import track_modes


def poles(freq, zeta, shapes, std=1e-4):
    n = len(freq)
    return Poles(np.array(freq, float), np.array(zeta, float), np.full(n, std), np.full(n, std),
                 np.array(shapes, complex), np.ones(n), ((),) * n, (1.0, 20.0))


A, B = [1.0, 0.5, 0.2], [1.0, -1.0, 0.3]


def test_softening_mode_followed_and_a_gap_left_nan():
    levels = [poles([5.0, 9.0], [0.01, 0.01], [A, B]),
              poles([4.95, 9.0], [0.012, 0.01], [A, B]),
              poles([4.90], [0.014], [A]),                      # mode 2 not found
              poles([4.85, 9.0], [0.016, 0.01], [A, B])]
    tracks = track_modes(levels, [10.0, 20.0, 30.0, 40.0])
    np.testing.assert_allclose(tracks.freq_hz[0], [5.0, 4.95, 4.90, 4.85])
    assert np.isnan(tracks.freq_hz[1, 2])
    assert tracks.trend(0).verdict == "softening 3.0 %, damping up 60 %"
    assert tracks.trend(1).verdict == "linear within noise"
    assert "mode 1: softening" in tracks.table()
    assert tracks.to_dict()["modes"][1]["frequency_hz"][2] is None


def test_a_mode_of_another_shape_or_too_far_is_not_matched():
    levels = [poles([5.0], [0.01], [A]), poles([5.01], [0.01], [B]), poles([5.5], [0.01], [A])]
    tracks = track_modes(levels, [1.0, 2.0, 3.0])
    assert np.isnan(tracks.freq_hz[0, 1:]).all()
    with pytest.raises(OptionError, match="not ascending"):
        track_modes(levels, [3.0, 2.0, 1.0])
