"""Multisine FRF against the analytic accelerance of a 3-mode structure (modal superposition),
and its noise level against the noise put in."""

import numpy as np
import pytest

from nlrdm.errors import RecordError
from nlrdm.linear.frf import FRF
from nlrdm.linear.multisine import bla_from_realizations, bla_level_change, find_period, multisine_frf
from nlrdm.records import PhysicalRecord

FS, PERIOD = 128.0, 1024
MODES = np.array([[3.5, 0.02, 1.0], [5.2, 0.015, -0.6], [7.3, 0.01, 0.8]])   # f, zeta, residue
SHAPES = np.array([[1.0, 1.0, 1.0], [1.4, 1.7, -2.0]])                           # (2 sensors, 3)


def accelerance(freq_hz):
    w = 2 * np.pi * np.asarray(freq_hz)[:, None]
    wn = 2 * np.pi * MODES[:, 0]
    return (-w**2 * MODES[:, 2] / (wn**2 - w**2 + 2j * MODES[:, 1] * wn * w)) @ SHAPES.T


def multisine_record(n_periods=9, noise=0.0, seed=1, level=1.0):
    """Steady-state periodic response (exact on the DFT grid), output noise ``noise`` m/s^2."""
    rng = np.random.default_rng(seed)
    k = np.arange(int(2 * PERIOD / FS), int(10 * PERIOD / FS) + 1)
    spec = np.zeros(PERIOD // 2 + 1, complex)
    spec[k] = np.exp(2j * np.pi * rng.random(k.size))
    u = np.fft.irfft(spec, PERIOD)
    u *= level / u.std()
    freq = np.fft.rfftfreq(PERIOD, 1 / FS)
    H = np.vstack([np.zeros((1, 2)), accelerance(freq[1:])])
    y = np.fft.irfft(H * np.fft.rfft(u)[:, None], PERIOD, axis=0)
    force, accel = np.tile(u, n_periods)[:, None], np.tile(y, (n_periods, 1))
    accel = accel + noise * rng.standard_normal(accel.shape)
    return PhysicalRecord(np.arange(force.shape[0]) / FS, force, accel, [0]), k


def test_period_found_and_frf_equals_analytic_at_excited_lines():
    rec, k = multisine_record()
    assert find_period(rec.force[:, 0]) == PERIOD
    m = multisine_frf(rec)
    np.testing.assert_array_equal(m.frf.freq_hz, k * FS / PERIOD)
    np.testing.assert_allclose(m.frf.H[:, :, 0], accelerance(m.frf.freq_hz), rtol=1e-9)
    assert m.frf.n_averages == 8 and m.period == PERIOD


def test_noise_variance_from_periods_matches_the_noise_put_in():
    sigma = 0.01
    m = multisine_frf(multisine_record(noise=sigma)[0])
    # one period's DFT / PERIOD of white noise has variance sigma^2 / PERIOD per line
    expected = sigma**2 / PERIOD / np.abs(m.frf.force_power)[:, None] / m.frf.n_averages
    ratio = np.median(m.frf.var_H[:, :, 0] / expected, axis=0)
    np.testing.assert_allclose(ratio, 1.0, rtol=0.15)


def test_bla_of_realizations_separates_noise_and_level_change_is_zero_when_linear():
    a = multisine_frf(multisine_record(noise=0.01, seed=1)[0]).frf
    b = multisine_frf(multisine_record(noise=0.01, seed=2)[0]).frf
    bla = bla_from_realizations([a, b])
    # linear structure: the realizations differ by noise only (up to the spread of a variance)
    assert 0.2 < np.median(bla.frf.var_H[:, :, 0] / bla.var_noise) < 5
    same = multisine_frf(multisine_record(noise=0.0, seed=1, level=3.0)[0]).frf
    clean = multisine_frf(multisine_record(noise=0.0, seed=1)[0]).frf
    noisy_clean = FRF(clean.freq_hz, clean.H, clean.coherence, clean.force_power, 8, a.var_H)
    assert np.max(bla_level_change(same, noisy_clean).rel_change) < 1e-9
    with pytest.raises(RecordError, match="2 or more realizations"):
        bla_from_realizations([a])


def test_not_periodic_and_too_few_periods_raise():
    rng = np.random.default_rng(0)
    n = 4096
    rec = PhysicalRecord(np.arange(n) / FS, rng.standard_normal((n, 1)), rng.standard_normal((n, 2)), [0])
    assert find_period(rec.force[:, 0]) is None
    with pytest.raises(RecordError, match="not a periodic record"):
        multisine_frf(rec)
    with pytest.raises(RecordError, match="need 2 steady periods"):
        multisine_frf(multisine_record(n_periods=2)[0], period=PERIOD)
