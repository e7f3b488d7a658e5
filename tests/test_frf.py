"""H1 FRF matrix: exact on noise-free records of the analytic chain, robust to output noise."""

import numpy as np
import pytest
from mdof_fixture import burst_records, chain

from nlrdm.errors import OptionError, RecordError
from nlrdm.linear.frf import h1_frf


@pytest.fixture(scope="module")
def system():
    return chain()


def test_h1_equals_analytic_accelerance_noise_free(system):
    frf = h1_frf(burst_records(system, n_records=3))
    band = (frf.freq_hz > 3) & (frf.freq_hz < 140)
    H = system.accelerance(frf.freq_hz[band])
    np.testing.assert_allclose(frf.H[band], H, rtol=0, atol=1e-9 * np.abs(H).max())
    np.testing.assert_allclose(frf.coherence[band], 1.0, atol=1e-9)


def test_h1_unbiased_under_output_noise_analytic(system):
    frf = h1_frf(burst_records(system, n_records=16, noise=0.05, seed=4))
    band = (frf.freq_hz > 3) & (frf.freq_hz < 140)
    H = system.accelerance(frf.freq_hz[band])
    rel = np.abs(frf.H[band] - H) / np.abs(H).max(axis=0)
    assert np.median(rel) < 0.01
    assert np.all(frf.coherence[band] <= 1.0)
    assert np.median(frf.coherence[band]) < 1.0


def test_segments_with_hann_window_approximate_analytic(system):
    recs = burst_records(system, n_records=2, duration=16.0, t_on=16.0, seed=1)
    frf = h1_frf(recs, nfft=4096, window="hann", overlap=0.5)
    assert frf.n_averages == 2 * 3   # 8192 samples, 4096 per segment, hop 2048
    k = np.argmin(np.abs(frf.freq_hz - 100.0))   # between modes: little leakage bias
    H = system.accelerance(frf.freq_hz[k:k + 1])[0]
    np.testing.assert_allclose(frf.H[k], H, rtol=0.05)


def test_band_and_errors(system):
    recs = burst_records(system, n_records=2)
    frf = h1_frf(recs)
    sub = frf.band((10.0, 20.0))
    assert sub.freq_hz.min() >= 10.0 and sub.freq_hz.max() <= 20.0
    with pytest.raises(RecordError, match="segments"):
        h1_frf(recs[:1])
    with pytest.raises(OptionError, match="overlap"):
        h1_frf(recs, overlap=1.0)
    with pytest.raises(RecordError, match="no records"):
        h1_frf([])
