"""Tests of nlrdm.simulation.shooting: windows, noise-free truth ~ 0, against solve_ivp per window."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from nlrdm.errors import OptionError
from nlrdm.model.terms import encode, parse_term
from nlrdm.nonlinear.transform import band_limit
from nlrdm.simulation.rk4 import simulate_equation
from nlrdm.simulation.shooting import (
    WINDOW_SUBSTEPS,
    ShootingWindows,
    offset_modes,
    shooting_windows,
    window_length,
    windowed_errors,
)

FS = 512.0
DT = 1.0 / FS
M, C, K, A3 = 1.5, 1.2, 1.2e4, 3e8
NAMES = ["p1^3", "p1*p2^2"]


def duffing_case(n: int = 4096, seed: int = 0):
    """A Duffing mode 1 driven by a random force, mode 2 a prescribed sine (input only)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    force = np.convolve(rng.standard_normal(n), np.ones(8) / 8, mode="same") * 20.0
    p = np.zeros((n, 2))
    v = np.zeros((n, 2))
    p[:, 1] = 1e-3 * np.sin(2 * np.pi * 25.0 * t)
    v[:, 1] = 1e-3 * 2 * np.pi * 25.0 * np.cos(2 * np.pi * 25.0 * t)
    code = encode([parse_term(name) for name in NAMES])
    truth = np.array([A3, 5e8])
    # the "measurement": a much finer step than the windows use
    response = simulate_equation(M, C, K, code, truth, 1, force, p, v, DT, substeps=32)
    p[:, 0], v[:, 0] = response.p, response.v
    return force, p, v, code, truth


def test_windows_of_records_end_to_end_never_cross_a_record_boundary():
    first = shooting_windows(300, np.arange(20, 300), np.arange(20, 300), 70)
    second = shooting_windows(200, np.arange(0, 200), np.arange(0, 200, 2), 70)
    joined = ShootingWindows.joined([first, second])
    assert joined.scored.size == 500
    assert joined.end[first.n_windows - 1] == 300     # the last window of the first record is cut
    assert np.array_equal(joined.start[first.n_windows:], second.start + 300)
    assert np.array_equal(joined.covered()[300:], second.covered())


def test_windows_tile_the_fitted_rows_and_keep_those_with_validation_samples():
    rows = np.arange(100, 1000)
    valid = np.arange(100, 400)
    windows = shooting_windows(2000, rows, valid, 50)
    assert windows.start[0] == 100
    assert np.all(np.diff(windows.start) == 50)
    assert windows.start[-1] < 400  # windows without a validation sample are skipped
    assert np.all(windows.end - windows.start == 50) and windows.end.max() <= 1000
    with pytest.raises(OptionError, match="at least 2"):
        shooting_windows(2000, rows, valid, 1)


def test_window_length_counts_cycles():
    assert window_length(10.0, 0.001, cycles=3.0) == 300


def test_noise_free_truth_scores_zero_and_a_wrong_stiffness_does_not():
    force, p, v, code, truth = duffing_case()
    rows = np.arange(200, 4000)
    windows = shooting_windows(p.shape[0], rows, rows[::2], window_length(14.0, DT))
    error = windowed_errors(M, [C, C], [K, 1.01 * K], code, np.vstack([truth, truth]), 1, force,
                            p, v, p[:, 0], windows, DT)
    assert error.nmse[0] < 1e-7  # RK4's truncation at two steps a sample: rms 3e-6 of the motion
    assert 1e-3 < error.nmse[1] < 50.0
    assert not error.diverged.any()


def test_windowed_error_matches_solve_ivp_started_from_each_measured_state():
    force, p, v, code, truth = duffing_case(n=2048)
    rows = np.arange(100, 2000)
    valid = rows[1::2]
    windows = shooting_windows(p.shape[0], rows, valid, 120)
    wrong = truth * np.array([1.3, 0.0])
    error = windowed_errors(M, 1.1 * C, K, code, wrong, 1, force, p, v, p[:, 0], windows, DT,
                            offset=False)
    t = np.arange(p.shape[0]) * DT

    def rhs(time, y):
        f = np.interp(time, t, force)
        p2 = np.interp(time, t, p[:, 1])
        return [y[1], (f - 1.1 * C * y[1] - K * y[0] - wrong[0] * y[0] ** 3
                       - wrong[1] * y[0] * p2**2) / M]

    sse, scored = 0.0, []
    for s0, s1 in zip(windows.start, windows.end):
        sol = solve_ivp(rhs, (t[s0], t[s1 - 1]), [p[s0, 0], v[s0, 0]], t_eval=t[s0:s1],
                        rtol=1e-10, atol=1e-14, max_step=DT)
        mask = windows.scored[s0:s1]
        sse += np.sum((p[s0:s1, 0][mask] - sol.y[0][mask]) ** 2)
        scored.append(np.arange(s0, s1)[mask])
    y = p[np.concatenate(scored), 0]
    reference = 100 * sse / (y.size * np.var(y))
    assert error.nmse[0] == pytest.approx(reference, rel=1e-3)


def test_default_window_substeps_give_the_error_of_a_step_eight_times_finer():
    force, p, v, code, truth = duffing_case(n=2048, seed=3)
    windows = shooting_windows(p.shape[0], np.arange(100, 2000), np.arange(101, 2000, 2),
                               window_length(14.0, DT))
    models = np.vstack([truth, truth * np.array([1.3, 0.0]), truth * np.array([0.7, 2.0])])
    args = (M, 1.1 * C, 1.002 * K, code, models, 1, force, p, v, p[:, 0], windows, DT)
    default, fine = windowed_errors(*args), windowed_errors(*args, substeps=8 * WINDOW_SUBSTEPS)
    assert np.all(default.nmse > 1e-3)
    np.testing.assert_allclose(default.nmse, fine.nmse, rtol=2e-3)


def test_offsets_are_estimated_only_for_the_modes_a_model_reads_same_error_as_with_all():
    force, p, v, code, truth = duffing_case(n=2048, seed=1)
    assert offset_modes(code, 0, 2).tolist() == [0, 1]
    assert offset_modes(code, 0, 2, active=np.array([True, False])).tolist() == [0]
    windows = shooting_windows(p.shape[0], np.arange(100, 2000), np.arange(101, 2000, 2), 120)
    cubic_only = truth * np.array([1.0, 0.0])
    args = (M, C, 1.01 * K, code)
    rest = (1, force, p + 1e-5, v, p[:, 0], windows, DT)
    together = windowed_errors(*args, np.vstack([truth, cubic_only]), *rest)
    alone = windowed_errors(*args, cubic_only[None, :], *rest)
    assert together.nmse[1] == alone.nmse[0]
    assert np.all(together.offsets[1, :, 1] == 0.0) and np.any(together.offsets[0, :, 1] != 0.0)


def test_a_diverging_model_scores_inf_and_is_flagged():
    force, p, v, code, truth = duffing_case(n=1024)
    windows = shooting_windows(p.shape[0], np.arange(1024), np.arange(1024), 200)
    unstable = np.array([-1e14, 0.0])
    error = windowed_errors(M, C, K, code, np.vstack([truth, unstable]), 1, force, p, v, p[:, 0],
                            windows, DT)
    assert error.diverged.tolist() == [False, True]
    assert np.isinf(error.nmse[1]) and np.isfinite(error.nmse[0])


def test_noise_free_jenkins_truth_scores_zero_from_the_measured_slider_positions():
    """Each window's slider starts where the measured history left it, not at rest."""
    n, slip = 4096, 1e-3
    t = np.arange(n) * DT
    force = 8.0 * np.sin(2 * np.pi * 14.0 * t) * np.minimum(t, 1.0)
    zeros = np.zeros((n, 1))
    code = encode([parse_term(f"slip(p1,{slip:g})")])
    truth = np.array([0.5 * K])
    measured = simulate_equation(M, C, K, code, truth, 1, force, zeros, zeros, DT, substeps=32)
    p, v = measured.p[:, None], measured.v[:, None]
    assert 1.5 * slip < np.max(np.abs(p)) < 3.0 * slip  # it slips, and remembers for cycles
    rows = np.arange(200, 4000)
    windows = shooting_windows(n, rows, rows[::2], window_length(14.0, DT))
    error = windowed_errors(M, C, K, code, truth, 1, force, p, v, p[:, 0], windows, DT)
    # every slider at rest at each window's start instead scores 0.22 %
    assert error.nmse[0] < 1e-4


def test_offset_estimate_recovers_a_static_offset_removed_from_the_measurement_solve_ivp():
    """A linear mode under a force with a mean: its static offset F0 / k is removed from the
    "measurement" (as the integration band removes it); the reference response is scipy's
    solve_ivp. Started from the measured state, the windows score badly; with the per-window
    offset they score at the integrators' difference and find F0 / k."""
    n = 2048
    t = np.arange(n) * DT
    force = 5.0 * np.sin(2 * np.pi * 14.0 * t) + 40.0
    sol = solve_ivp(lambda time, y: [y[1], (np.interp(time, t, force) - C * y[1] - K * y[0]) / M],
                    (t[0], t[-1]), [40.0 / K, 0.0], t_eval=t, rtol=1e-11, atol=1e-15, max_step=DT)
    offset = 40.0 / K
    p = np.column_stack([sol.y[0] - offset, np.zeros(n)])
    v = np.column_stack([sol.y[1], np.zeros(n)])
    code = encode([parse_term("p1^3")])
    windows = shooting_windows(n, np.arange(100, 2000), np.arange(100, 2000, 2), 110)
    args = (M, C, K, code, [0.0], 1, force, p, v, p[:, 0], windows, DT)
    plain, fitted = windowed_errors(*args, offset=False), windowed_errors(*args)
    assert plain.nmse[0] > 1.0
    assert fitted.nmse[0] < 1e-6
    assert np.allclose(fitted.offsets[0, :, 0], offset, rtol=1e-4)


def test_offsets_are_zero_and_scores_unchanged_on_noise_free_data_without_offset():
    force, p, v, code, truth = duffing_case(n=2048)
    windows = shooting_windows(p.shape[0], np.arange(100, 2000), np.arange(100, 2000, 2), 120)
    args = (M, C, K, code, truth, 1, force, p, v, p[:, 0], windows, DT)
    fitted, plain = windowed_errors(*args), windowed_errors(*args, offset=False)
    assert fitted.nmse[0] <= plain.nmse[0] < 1e-7
    assert np.all(np.abs(fitted.offsets) < 1e-4 * np.abs(p[:, 0]).max())


def test_ramped_envelope_offset_bias_stays_under_a_third_of_a_0p2_percent_stiffness_error_solve_ivp():
    """A quadratic mode (``A p^2``: its mean follows the squared amplitude) under a sine whose
    envelope ramps over 1 s; the reference response is scipy's solve_ivp, band-limited as the
    integration band leaves it (the offset that follows the envelope removed). Windows of 3
    cycles with one constant offset each cannot follow a ramp exactly: the bias they leave stays
    under a third of what a 0.2 % stiffness error scores, and far under the error without
    offsets; on the exact states the truth scores at round-off."""
    n, k, c, a2 = 2048, 1.2e4, 12.0, 1.2e6
    t = np.arange(n) * DT
    f0 = np.sqrt(k / M) / (2 * np.pi)
    force = 1.07 * np.clip(np.minimum(t, 3.0 - t), 0.0, 1.0) * np.sin(2 * np.pi * f0 * t)
    sol = solve_ivp(lambda time, y: [y[1], (np.interp(time, t, force) - c * y[1] - k * y[0]
                                            - a2 * y[0] ** 2) / M],
                    (t[0], t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-11, atol=1e-15, max_step=DT)
    band = (0.4 * f0, 4.5 * f0)
    p, v = band_limit(sol.y[0], DT, band), band_limit(sol.y[1], DT, band)
    code = encode([parse_term("p1^2")])
    rows = np.arange(300, 1800)
    windows = shooting_windows(n, rows, rows[::2], window_length(f0, DT))

    def score(stiffness, p, v, offset=True):
        return windowed_errors(M, c, stiffness, code, [a2], 1, force, p[:, None], v[:, None], p,
                               windows, DT, offset=offset).nmse[0]

    assert score(k, sol.y[0], sol.y[1], offset=False) < 1e-8
    biased = score(k, p, v)
    assert biased < score(k, p, v, offset=False) / 100.0
    assert biased < score(1.002 * k, p, v) / 3.0
