"""Stepped-sine harmonic response: exact on a linear steady state, a jump on a Duffing mode."""

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from nlrdm.errors import RecordError
from nlrdm.linear.signals import stepped_sine, stepped_sine_schedule
from nlrdm.linear.stepped import harmonic_fit, jump_frequencies, stepped_response


@dataclass(frozen=True)
class Rec:
    t: np.ndarray
    force: np.ndarray
    accel: np.ndarray


def test_harmonic_fit_recovers_phasor_with_offset():
    t = np.arange(1000) / 500.0 + 3.21
    X = np.array([2.0 - 1.0j, 0.5j])
    y = (X[None, :] * np.exp(2j * np.pi * 7.0 * t)[:, None]).real + 0.3
    np.testing.assert_allclose(harmonic_fit(t, y, 7.0), X, rtol=1e-12)


def test_linear_steady_state_amplitudes_equal_the_frf():
    fs, w0, zeta = 512.0, 2 * np.pi * 10.0, 0.02
    schedule = stepped_sine_schedule(np.linspace(8, 12, 9), 0, 20, fs, sweep="up_down")
    force = stepped_sine(schedule, 1.0, fs)
    t = np.arange(force.size) / fs
    accel = np.zeros_like(force)
    for step in schedule:           # steady state of each step, written analytically
        w = 2 * np.pi * step.freq_hz
        window = slice(step.start, step.stop)
        X = harmonic_fit(t[window], force[window], step.freq_hz)
        H = -(w**2) / (w0**2 - w**2 + 2j * zeta * w0 * w)
        accel[window] = (H * X * np.exp(1j * w * t[window])).real
    resp = stepped_response(Rec(t, force[:, None], accel[:, None]), schedule)
    w = 2 * np.pi * resp.freq_hz
    H = w**2 / np.abs(w0**2 - w**2 + 2j * zeta * w0 * w)
    np.testing.assert_allclose(resp.amplitude[:, 0], H, rtol=1e-9)
    np.testing.assert_allclose(np.abs(resp.force[:, 0]), 1.0, rtol=1e-9)
    assert list(resp.direction) == [1] * 9 + [-1] * 9


def test_duffing_stepped_sine_shows_hardening_jump():
    # x'' + 2 zeta w0 x' + w0^2 x + k3 x^3 = f cos: the up sweep holds the upper branch longer
    fs, w0, zeta, k3, amp = 64.0, 2 * np.pi, 0.02, 40.0, 1.5
    schedule = stepped_sine_schedule(np.linspace(0.8, 1.6, 17), 25, 5, fs, sweep="up_down")
    force = stepped_sine(schedule, amp, fs)
    t = np.arange(force.size) / fs
    sol = solve_ivp(lambda s, y: [y[1], np.interp(s, t, force) - 2 * zeta * w0 * y[1]
                                  - w0**2 * y[0] - k3 * y[0] ** 3],
                    (0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-7, atol=1e-9)
    accel = np.gradient(np.gradient(sol.y[0], t), t)
    resp = stepped_response(Rec(t, force[:, None], accel[:, None]), schedule)
    f_up, f_down = jump_frequencies(resp, 0)
    assert f_up > f_down + 0.05
    up_freq, up_amp = resp.branch(1)
    assert up_freq[np.argmax(up_amp[:, 0])] > 1.1      # peak bent to the right of 1 Hz


def test_schedule_longer_than_record_raises():
    schedule = stepped_sine_schedule([5.0, 6.0], 2, 2, 100.0)
    rec = Rec(np.arange(10) / 100.0, np.zeros((10, 1)), np.zeros((10, 1)))
    with pytest.raises(RecordError, match="schedule ends"):
        stepped_response(rec, schedule)
