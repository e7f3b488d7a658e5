"""MMIF force appropriation against the exact normal-mode force pattern ``F = M phi``."""

import numpy as np
import pytest
from mdof_fixture import chain

from nlrdm.errors import RecordError
from nlrdm.linear.appropriation import force_pattern, mmif, mmif_minima, quadrature_index
from nlrdm.linear.frf import FRF


def _analytic_frf(sys, freq):
    H = sys.accelerance(freq)
    return FRF(freq, H, np.ones(H.shape[:2]), np.ones(freq.size), 1)


@pytest.fixture(scope="module")
def two_dof():
    """Shakers on both DOFs: ``F = M phi_r`` excites mode r alone, exactly."""
    return chain(masses=(1.0, 2.0), stiff=(5e4, 3e4), zeta=(0.01, 0.02), shaker_dofs=(0, 1))


def test_pattern_equals_mass_weighted_shape_exactly(two_dof):
    frf = _analytic_frf(two_dof, np.sort(np.concatenate([two_dof.freq_hz, [5.0, 80.0]])))
    _, indicator = mmif(frf)
    for r, f in enumerate(two_dof.freq_hz):
        exact = two_dof.M @ two_dof.phi[:, r]
        np.testing.assert_allclose(force_pattern(frf, f), exact / exact[0], rtol=1e-9)
        k = np.argmin(np.abs(frf.freq_hz - f))
        assert indicator[k, 0] == pytest.approx(0.0, abs=1e-12) and indicator[k, 1] > 0.5
    assert np.all((indicator >= -1e-12) & (indicator <= 1 + 1e-12))


def test_five_modes_two_shakers_minima_near_modes():
    sys = chain()
    frf = _analytic_frf(sys, np.linspace(3.0, 100.0, 20001))
    minima = mmif_minima(frf, threshold=0.2)
    assert minima.size == sys.freq_hz.size
    np.testing.assert_allclose(minima, sys.freq_hz, rtol=2e-3)


def test_quadrature_index_pure_mode_is_one_and_mistuned_lower(two_dof):
    f = two_dof.freq_hz[0]
    pattern = two_dof.M @ two_dof.phi[:, 0]
    force = pattern * np.exp(0.7j)                     # any common phase
    for freq, expect_pure in ((f, True), (1.03 * f, False)):
        x = two_dof.accelerance(np.array([freq]))[0] @ force
        index = quadrature_index(x, force)
        if expect_pure:
            assert index == pytest.approx(1.0, abs=1e-9)
        else:
            assert index < 0.8
    with pytest.raises(RecordError, match="shaker 1"):
        quadrature_index(np.ones(2), np.zeros(2))
