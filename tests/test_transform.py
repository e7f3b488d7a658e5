"""Modal transform and frequency-domain integration, against analytic signals."""

import numpy as np
import pytest

from nlrdm.errors import OptionError
from nlrdm.nonlinear.transform import (
    band_limit,
    integrate_fd,
    modal_accelerations,
    modal_forces,
    response_window,
)

FS = 1024.0
T = np.arange(0.0, 8.0, 1.0 / FS)


def _burst(freq_hz=14.0, width=0.3, t0=2.0):
    """A Gaussian-gated sine: smooth, band-limited to about +-2 Hz, decayed well inside 8 s."""
    return np.exp(-(((T - t0) / width) ** 2)) * np.sin(2 * np.pi * freq_hz * T)


def test_integrate_fd_recovers_analytic_displacement_and_velocity():
    p = _burst()
    dt = 1.0 / FS
    # exact derivatives of the analytic signal by spectral differentiation of a smooth burst
    omega = 2 * np.pi * np.fft.rfftfreq(len(T), dt)
    spectrum = np.fft.rfft(p)
    v_exact = np.fft.irfft(1j * omega * spectrum, n=len(T))
    a_exact = np.fft.irfft(-(omega**2) * spectrum, n=len(T))
    v, disp = integrate_fd(a_exact, dt, (4.0, 200.0))
    np.testing.assert_allclose(disp, p, atol=1e-10 * np.abs(p).max())
    np.testing.assert_allclose(v, v_exact, atol=1e-10 * np.abs(v_exact).max())


def test_integrate_then_differentiate_is_identity_inside_the_band():
    rng = np.random.default_rng(3)
    a = band_limit(rng.normal(size=len(T)), 1 / FS, (20.0, 60.0))
    v, p = integrate_fd(a, 1 / FS, (10.0, 100.0))
    a_again = np.gradient(np.gradient(p, 1 / FS), 1 / FS)
    inner = slice(100, -100)
    # central differences of step 2 dt err by (2 omega dt)^2 / 6 ~ 9 % at 60 Hz, 1 % at 20 Hz
    assert np.max(np.abs(a_again[inner] - a[inner])) < 0.1 * np.max(np.abs(a))


def test_integration_removes_the_unobservable_static_offset():
    a = np.zeros_like(T)
    v, p = integrate_fd(a + 0.5, 1 / FS, (5.0, 100.0))
    np.testing.assert_allclose(p, 0.0, atol=1e-12)


def test_band_limit_passes_in_band_sines_and_stops_out_of_band():
    inside = np.sin(2 * np.pi * 32.0 * T)
    outside = np.sin(2 * np.pi * 2.0 * T)
    out = band_limit(inside + outside, 1 / FS, (10.0, 100.0))
    np.testing.assert_allclose(out, inside, atol=1e-9)


def test_bad_band_raises():
    with pytest.raises(OptionError, match="band"):
        integrate_fd(np.zeros(100), 1e-3, (50.0, 10.0))
    with pytest.raises(OptionError, match="Nyquist"):
        band_limit(np.zeros(100), 1e-2, (60.0, 80.0))


def test_modal_transform_inverts_a_known_modal_superposition():
    rng = np.random.default_rng(4)
    shapes = rng.normal(size=(9, 5))
    a_modal = rng.normal(size=(200, 5))
    np.testing.assert_allclose(modal_accelerations(a_modal @ shapes.T, shapes), a_modal, rtol=1e-10)
    force = rng.normal(size=(200, 2))
    at_shakers = shapes[[2, 6]]
    np.testing.assert_allclose(modal_forces(force, at_shakers), force @ at_shakers, rtol=1e-14)
    with pytest.raises(OptionError, match="sensors"):
        modal_accelerations(a_modal @ shapes.T, shapes[:8])


def test_response_window_runs_from_start_to_end_of_decay():
    p = _burst(width=0.8, t0=4.0)
    keep = response_window(p, T, start=3.5, threshold=0.01)
    assert T[keep][0] == pytest.approx(3.5, abs=1 / FS)
    assert np.abs(p[~keep & (T > 3.5)]).max() <= 0.01 * np.abs(p).max()
