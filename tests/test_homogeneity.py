"""Homogeneity check against chains whose stiffness is known to change with level."""

import numpy as np
import pytest
from mdof_fixture import chain

from nlrdm.errors import OptionError
from nlrdm.linear.frf import FRF
from nlrdm.linear.homogeneity import best_entry, homogeneity_check, sdof_frequency


def _frf(sys, freq):
    H = sys.accelerance(freq)
    return FRF(freq, H, np.ones(H.shape[:2]), np.ones(freq.size), 1)


def test_sdof_fit_between_lines_matches_the_eigenfrequency():
    sys = chain()
    freq = np.arange(1, 4000) * 0.05                 # coarse: 0.05 Hz lines
    frf = _frf(sys, freq)
    for f in sys.freq_hz:
        np.testing.assert_allclose(sdof_frequency(frf, f, best_entry(frf, f)), f, rtol=5e-4)


def test_flags_only_the_modes_whose_frequency_moves():
    base = chain()
    stiffer = chain(stiff=(6.6e4, 8e4, 5e4, 9e4, 7e4))   # first spring stiffer: mode 1 moves most
    freq = np.arange(1, 4000) * 0.05
    result = homogeneity_check([_frf(stiffer, freq), _frf(base, freq)], [2.0, 1.0],
                               base.freq_hz, threshold_percent=0.5)
    expected = 100 * (stiffer.freq_hz / base.freq_hz - 1) > 0.5
    np.testing.assert_array_equal(result.nonlinear, expected)
    np.testing.assert_allclose(result.shift_percent[1], 100 * (stiffer.freq_hz / base.freq_hz - 1),
                               atol=0.05)
    np.testing.assert_array_equal(result.levels, [1.0, 2.0])
    with pytest.raises(OptionError, match="levels"):
        homogeneity_check([_frf(base, freq)], [1.0], base.freq_hz)
