"""The FRF estimator is picked from the record: periodic, sweep, burst, continuous random; a
continuous random record is cut into Welch segments (checked against the chain's analytic FRF)."""

import numpy as np
from mdof_fixture import burst_records, chain
from test_linear_sweep import sweep_record
from test_multisine import multisine_record

from nlrdm.linear.excitation import estimate_frf, excitation_kind
from nlrdm.records import PhysicalRecord


def random_record(system, seconds=64.0, fs=256.0, seed=0):
    """Continuous white-noise force, response exact on the DFT grid (periodic steady state)."""
    rng = np.random.default_rng(seed)
    n = int(seconds * fs)
    force = rng.standard_normal((n, 1))
    H = system.accelerance(np.fft.rfftfreq(n, 1 / fs))
    H[0] = 0.0
    accel = np.fft.irfft(np.einsum("fos,fs->fo", H, np.fft.rfft(force, axis=0)), n=n, axis=0)
    return PhysicalRecord(np.arange(n) / fs, force, accel, [0])


def test_each_excitation_is_recognised():
    system = chain(shaker_dofs=(0,))
    assert excitation_kind(multisine_record()[0]) == "periodic"
    assert excitation_kind(sweep_record(rest_s=0.0)) == "sweep"
    assert excitation_kind(burst_records(system, n_records=1)[0]) == "burst"
    assert excitation_kind(random_record(system)) == "random"


def test_continuous_random_gets_windowed_averaged_segments_close_to_analytic():
    system = chain(shaker_dofs=(0,))
    est = estimate_frf([random_record(system)])
    assert est.excitation == "random" and est.frf.n_averages == 7
    assert "hann" in est.estimator
    band = (est.frf.freq_hz > 5) & (est.frf.freq_hz < 100)
    exact = system.accelerance(est.frf.freq_hz[band])
    err = np.abs(est.frf.H[band] - exact) / np.abs(exact)
    assert np.median(err) < 0.1           # leakage bias of Hann segments, at the peaks larger


def test_periodic_estimate_says_what_one_realization_cannot_give():
    est = estimate_frf([multisine_record(noise=0.01)[0]])
    assert est.details["realizations"] == 1
    assert "cannot be separated" in est.details["nonlinear_distortion"]
    two = estimate_frf([multisine_record(noise=0.01, seed=s)[0] for s in (1, 2)])
    assert two.details["realizations"] == 2 and two.frf.var_H is not None
