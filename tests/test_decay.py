"""Free-decay frequency and damping against an exact linear decay and a Duffing backbone."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from nlrdm.errors import RecordError
from nlrdm.linear.decay import decay_curve


def test_linear_decay_exact_frequency_and_damping():
    fs, f0, zeta = 2048.0, 12.0, 0.01
    t = np.arange(int(6 * fs)) / fs
    w0 = 2 * np.pi * f0
    wd = w0 * np.sqrt(1 - zeta**2)
    y = np.exp(-zeta * w0 * t) * np.sin(wd * t)
    curve = decay_curve(t, y)
    np.testing.assert_allclose(curve.freq_hz, wd / (2 * np.pi), rtol=1e-6)
    np.testing.assert_allclose(curve.zeta[:-1], zeta, rtol=2e-3)
    assert np.all(np.diff(curve.amplitude) < 0)
    assert curve.amplitude.min() >= 0.02 * curve.amplitude.max()


def test_duffing_decay_follows_the_harmonic_balance_backbone():
    # m x'' + c x' + k x + k3 x^3 = 0; backbone w^2 = w0^2 (1 + 3/4 k3/k A^2) to first order
    w0, k3, zeta = 2 * np.pi * 10.0, 5e5, 0.005
    sol = solve_ivp(lambda _, s: [s[1], -2 * zeta * w0 * s[1] - w0**2 * s[0] - k3 * s[0] ** 3],
                    (0, 8), [0.0, 3.0], t_eval=np.arange(0, 8, 1 / 4096), rtol=1e-10,
                    atol=1e-12)
    curve = decay_curve(sol.t, sol.y[0])
    backbone = w0 * np.sqrt(1 + 0.75 * k3 / w0**2 * curve.amplitude**2) / (2 * np.pi)
    np.testing.assert_allclose(curve.freq_hz, backbone, rtol=0.01)
    assert curve.freq_hz[0] > curve.freq_hz[-1] * 1.03     # hardening: faster when larger


def test_too_short_decay_raises():
    with pytest.raises(RecordError, match="zero crossings"):
        decay_curve(np.linspace(0, 1, 100), np.ones(100))
