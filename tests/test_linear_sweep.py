"""Sine-sweep FRF (nlrdm.linear.sweep) on an SDOF simulated in time by scipy's lsim (an
independent integrator) under a linear down-sweep, against the SDOF's analytic accelerance."""

import numpy as np
import pytest
from scipy.signal import lsim

from nlrdm.linear.poles import estimate_poles
from nlrdm.linear.sweep import sweep_frf, sweep_rate_check
from nlrdm.records import PhysicalRecord

FS, F_N, ZETA = 400.0, 5.0, 0.02


def sdof_accel(u, t):
    """Acceleration of a unit-mass SDOF (lsim with linear interpolation of the input)."""
    w = 2 * np.pi * F_N
    A, B = [[0.0, 1.0], [-w * w, -2 * ZETA * w]], [[0.0], [1.0]]
    C, D = [[-w * w, -2 * ZETA * w]], [[1.0]]
    return lsim((A, B, C, D), u, t, interp=True)[1]


def accelerance(freq_hz):
    w, wn = 2 * np.pi * freq_hz, 2 * np.pi * F_N
    return -w**2 / (wn**2 - w**2 + 2j * ZETA * wn * w)


def sweep_record(rest_s):
    """Down-sweep 9 -> 1 Hz at -0.1 Hz/s, then ``rest_s`` seconds without drive."""
    t_on = np.arange(int(80 * FS)) / FS
    u = np.sin(2 * np.pi * (9.0 * t_on - 0.05 * t_on**2))
    u = np.concatenate([u, np.zeros(int(rest_s * FS))])
    t = np.arange(u.size) / FS
    return PhysicalRecord(t, u[:, None], sdof_accel(u, t)[:, None], [0])


@pytest.fixture(scope="module")
def at_rest():
    return sweep_frf(sweep_record(rest_s=40.0), n_group=1)


def test_dft_ratio_equals_analytic_accelerance_when_the_record_ends_at_rest(at_rest):
    assert at_rest.end_at_rest
    sub = at_rest.frf.band((2.0, 8.0))
    exact = accelerance(sub.freq_hz)     # lsim's input interpolation errs by O((f / fs)^2)
    err = np.abs(sub.H[:, 0, 0] - exact) / np.abs(exact)
    assert np.max(err) < 1e-3
    p = at_rest.profile
    assert abs(p.rate_hz_s + 0.1) < 1e-3 and p.is_linear_sweep


def test_poles_of_the_sweep_frf_recover_the_sdof(at_rest):
    poles, _ = estimate_poles(at_rest.frf, (2.0, 8.0), orders=range(2, 21, 2))
    j = np.argmin(np.abs(poles.freq_hz - F_N))
    np.testing.assert_allclose(poles.freq_hz[j], F_N, rtol=1e-4)
    np.testing.assert_allclose(poles.zeta[j], ZETA, rtol=1e-2)


def test_record_cut_while_driven_is_detected_and_its_end_left_out():
    cut = sweep_frf(sweep_record(rest_s=0.0))
    assert not cut.end_at_rest
    assert cut.valid_from_hz == pytest.approx(cut.profile.f_stop_hz + 0.3)
    assert cut.swept_band[0] == cut.valid_from_hz


def test_sweep_rate_check_is_the_nondimensional_rate():
    check = sweep_rate_check(np.array([5.0, 7.3]), np.array([0.02, 0.005]), -0.005)
    np.testing.assert_allclose(check.eta, [0.005 / 0.1**2, 0.005 / 0.0365**2])
    np.testing.assert_allclose(check.n_tau, 4 * np.pi / check.eta)
    assert check.quasi_stationary.tolist() == [True, False]
