"""Tests of nlrdm.linear.signals: burst envelopes (Eq. 7-9), chirp (Eq. 13), burst random, stepped sine."""

import numpy as np
import pytest
from scipy.signal import hilbert, welch

from nlrdm.errors import OptionError
from nlrdm.linear.signals import (
    apply_pattern,
    burst_chirp,
    burst_envelope,
    burst_random,
    burst_sine,
    chirp_phase,
    stepped_sine,
    stepped_sine_schedule,
)

FS = 2048.0
T = np.arange(int(8 * FS)) / FS
T1, T2, T3 = 1.0, 4.0, 6.0


@pytest.mark.parametrize("envelope", ["triangular", "one_minus_cos"])
def test_envelope_continuous_at_t1_t2_t3(envelope):
    env = burst_envelope(T, T1, T2, T3, envelope)
    assert np.max(np.abs(np.diff(env))) < 2.0 / (FS * T1)
    for edge, value in ((T1, 1.0), (T2, 1.0), (T3, 0.0)):
        assert np.interp(edge, T, env) == pytest.approx(value, abs=1e-3)


def test_envelope_values_match_eq_8_and_9_analytic():
    tq = np.array([0.25, 0.5, 2.0, 4.5, 5.0, 7.0])
    tri = burst_envelope(tq, T1, T2, T3, "triangular")
    np.testing.assert_allclose(tri, [0.25, 0.5, 1.0, 0.75, 0.5, 0.0], atol=1e-15)
    cos = burst_envelope(tq, T1, T2, T3, "one_minus_cos")
    expected = [0.5 * (1 - np.cos(np.pi * 0.25)), 0.5, 1.0,
                0.5 * (1 + np.cos(np.pi * 0.25)), 0.5, 0.0]
    np.testing.assert_allclose(cos, expected, atol=1e-15)


def test_square_burst_is_sine_inside_and_zero_outside_eq_7():
    f = burst_sine(T, 14.45, 3.0, T1, T2, T3, envelope="square")
    inside = (T >= T1) & (T < T2)
    np.testing.assert_allclose(f[inside], 3.0 * np.sin(2 * np.pi * 14.45 * T[inside]), rtol=1e-14)
    assert np.all(f[~inside] == 0.0)


@pytest.mark.parametrize("envelope", ["square", "triangular", "one_minus_cos"])
def test_burst_sine_zero_after_t3_and_bounded(envelope):
    f = burst_sine(T, 20.0, 2.0, T1, T2, T3, envelope=envelope)
    assert np.all(f[T >= T3] == 0.0)
    assert np.max(np.abs(f)) <= 2.0
    assert np.max(np.abs(f)) == pytest.approx(2.0, rel=1e-3)


def test_burst_default_t3_is_end_of_record_as_paper():
    f = burst_sine(T, 20.0, 1.0, T1, T2)
    env = burst_envelope(T, T1, T2, T[-1])
    np.testing.assert_allclose(f, env * np.sin(2 * np.pi * 20.0 * T), rtol=1e-14)


@pytest.mark.parametrize("times", [(2.0, 1.0, 3.0), (0.0, 1.0, 2.0), (1.0, 2.0, 2.0),
                                   (1.0, 3.0, 2.0)])
def test_bad_burst_times_raise(times):
    with pytest.raises(OptionError, match="t1"):
        burst_sine(T, 10.0, 1.0, *times)


def test_unknown_envelope_raises():
    with pytest.raises(OptionError, match="hann"):
        burst_sine(T, 10.0, 1.0, T1, T2, T3, envelope="hann")


def test_chirp_phase_derivative_equals_eq_13_instantaneous_frequency():
    w1, w2 = 2 * np.pi * 13.0, 2 * np.pi * 17.0
    phase = chirp_phase(T, w1, w2, T1, T2)
    inst = np.gradient(phase, T)
    expected = np.where(T < T1, w1, np.where(T > T2, w2, w1 + (w2 - w1) * (T - T1) / (T2 - T1)))
    interior = np.abs(T - T1) > 2 / FS
    interior &= np.abs(T - T2) > 2 / FS
    np.testing.assert_allclose(inst[interior], expected[interior], rtol=1e-9)
    phi = (w2 - w1) / (T2 - T1) * ((T2**2 + T1**2) / 2 - T1 * T2) + w1 * T2
    after = T > T2
    np.testing.assert_allclose(phase[after], w2 * (T[after] - T2) + phi, rtol=1e-13)


def test_chirp_analytic_phase_frequency_runs_from_f1_to_f2():
    f = burst_chirp(T, 13.0, 17.0, 1.0, T1, T2, T3)
    inst_hz = np.gradient(np.unwrap(np.angle(hilbert(f))), T) / (2 * np.pi)
    sweep = (T > T1 + 0.3) & (T < T2 - 0.3)
    expected = 13.0 + 4.0 * (T[sweep] - T1) / (T2 - T1)
    np.testing.assert_allclose(inst_hz[sweep], expected, atol=0.02)
    hold = (T > T2 + 0.2) & (T < T3 - 0.5)
    np.testing.assert_allclose(inst_hz[hold], 17.0, atol=0.05)


def test_chirp_continuous_at_t1_t2_and_zero_after_t3():
    f = burst_chirp(T, 13.0, 17.0, 2.0, T1, T2, T3)
    assert np.max(np.abs(np.diff(f))) < 2.0 * 2 * np.pi * 17.0 / FS * 1.01
    fine = np.array([T1, T2]) + np.array([[-1e-9], [1e-9]])
    values = burst_chirp(fine.ravel(), 13.0, 17.0, 2.0, T1, T2, T3).reshape(2, 2)
    np.testing.assert_allclose(values[0], values[1], atol=1e-6)
    assert np.all(f[T >= T3] == 0.0)


def test_chirp_with_equal_frequencies_is_the_triangular_burst_sine():
    chirp = burst_chirp(T, 15.0, 15.0, 2.0, T1, T2, T3)
    sine = burst_sine(T, 15.0, 2.0, T1, T2, T3, envelope="triangular")
    np.testing.assert_allclose(chirp, sine, atol=1e-12)


def test_burst_random_uncorrelated_band_limited_and_zero_after_t_on():
    rng = np.random.default_rng(3)
    force = burst_random(T, 2, (5.0, 150.0), 2.0, 6.0, rng)
    assert force.shape == (T.size, 2)
    assert np.all(force[T >= 6.0] == 0.0)
    assert force[0, 0] == pytest.approx(0.0, abs=1e-3)
    corr = np.corrcoef(force[T < 6.0].T)[0, 1]
    assert abs(corr) < 0.05
    freq, psd = welch(force[T < 6.0], fs=FS, nperseg=2048, axis=0)
    out = (freq < 3.0) | (freq > 155.0)
    assert psd[out].sum() / psd.sum() < 1e-3
    middle = (T > 1.0) & (T < 5.0)
    np.testing.assert_allclose(np.sqrt(np.mean(force[middle] ** 2, axis=0)), 2.0, rtol=0.1)


def test_burst_random_seeded_is_reproducible():
    a = burst_random(T, 2, (5.0, 150.0), 1.0, 6.0, np.random.default_rng(7))
    b = burst_random(T, 2, (5.0, 150.0), 1.0, 6.0, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)


def test_burst_random_bad_band_raises():
    with pytest.raises(OptionError, match="band_hz"):
        burst_random(T, 2, (5.0, 5000.0), 1.0, 6.0, np.random.default_rng(0))


@pytest.mark.parametrize("sweep", ["up", "down", "up_down"])
def test_stepped_sine_schedule_steps_are_contiguous_in_sweep_order(sweep):
    steps = stepped_sine_schedule([15.0, 14.0, 16.0], 20, 10, FS, sweep=sweep)
    freqs = [s.freq_hz for s in steps]
    expected = {"up": [14, 15, 16], "down": [16, 15, 14], "up_down": [14, 15, 16, 16, 15, 14]}
    assert freqs == expected[sweep]
    assert steps[0].start == 0
    for prev, step in zip(steps[:-1], steps[1:], strict=True):
        assert step.start == prev.stop
    for s in steps:
        assert s.measure_start - s.start == round(20 * FS / s.freq_hz)
        assert s.stop - s.measure_start == round(10 * FS / s.freq_hz)
        t_start, t_measure, t_stop = s.times
        assert t_measure - t_start == pytest.approx(20 / s.freq_hz, abs=1 / FS)
        assert t_stop - t_measure == pytest.approx(10 / s.freq_hz, abs=1 / FS)


def test_stepped_sine_continuous_phase_and_frequency_per_step():
    steps = stepped_sine_schedule([10.0, 12.0], 5, 8, FS)
    force = stepped_sine(steps, 1.5, FS, n_samples=steps[-1].stop + 100)
    end = steps[-1].stop
    assert np.max(np.abs(np.diff(force[:end]))) < 1.5 * 2 * np.pi * 12.0 / FS * 1.01
    assert np.all(force[steps[-1].stop:] == 0.0)
    for s in steps:
        window = force[s.measure_start:s.stop]
        spectrum = np.abs(np.fft.rfft(window))
        peak = np.fft.rfftfreq(window.size, 1 / FS)[np.argmax(spectrum)]
        assert peak == pytest.approx(s.freq_hz, abs=FS / window.size)


def test_unknown_sweep_raises():
    with pytest.raises(OptionError, match="sideways"):
        stepped_sine_schedule([10.0], 5, 8, FS, sweep="sideways")


def test_apply_pattern_outer_product():
    out = apply_pattern(np.array([1.0, -2.0]), [1.0, -0.9])
    np.testing.assert_allclose(out, [[1.0, -0.9], [-2.0, 1.8]], rtol=1e-15)
    with pytest.raises(OptionError, match="pattern"):
        apply_pattern(np.ones((3, 2)), [1.0])
