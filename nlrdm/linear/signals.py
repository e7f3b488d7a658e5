"""Excitation signals: burst sine (Eq. 7-9), burst chirp (Eq. 13), burst random, stepped sine.

Every signal is sampled on a time vector ``t`` (s) measured from the start of the record, so the
paper's ``0 < t1 < t2 < tf`` reads directly. The paper ramps down until the end of the record
``tf``; here the ramp-down ends at ``t3`` (default ``t[-1]``), so a record may keep a free decay
after the burst, which the NL-RDM needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from nlrdm.errors import OptionError

ENVELOPES = ("square", "triangular", "one_minus_cos")
SWEEPS = ("up", "down", "up_down")


def _time_vector(t: ArrayLike) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
        raise OptionError(f"t must be a finite 1-D time vector of 2+ samples, got shape {t.shape}")
    return t


def _burst_times(t: np.ndarray, t1: float, t2: float, t3: float | None) -> float:
    """Check ``0 < t1 < t2 < t3`` and return ``t3`` (default: the end of the record)."""
    t3 = float(t[-1]) if t3 is None else float(t3)
    if not 0.0 < t1 < t2 < t3:
        raise OptionError(f"burst times must satisfy 0 < t1 < t2 < t3, got t1={t1}, t2={t2}, "
                          f"t3={t3}")
    return t3


def burst_envelope(t: ArrayLike, t1: float, t2: float, t3: float | None = None,
                   envelope: str = "triangular") -> np.ndarray:
    """Amplitude envelope of a burst, between 0 and 1 (Eq. 7-9).

    Parameters
    ----------
    t : array_like, shape (N,)
        Time (s) from the start of the record.
    t1, t2 : float
        End of the ramp-up and start of the ramp-down (s).
    t3 : float, optional
        End of the ramp-down (s); the paper's ``tf``. Default ``t[-1]``.
    envelope : {"square", "triangular", "one_minus_cos"}
        ``square`` is 1 on ``t1 <= t < t2`` and 0 elsewhere (Eq. 7); ``triangular`` ramps
        linearly 0 -> 1 on ``[0, t1]`` and 1 -> 0 on ``[t2, t3]`` (Eq. 8); ``one_minus_cos``
        ramps as ``(1 - cos)/2`` and ``(1 + cos)/2`` (Eq. 9). Zero after ``t3``.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    t = _time_vector(t)
    t3 = _burst_times(t, t1, t2, t3)
    if envelope not in ENVELOPES:
        raise OptionError(f"unknown envelope {envelope!r}; expected one of {ENVELOPES}")
    if envelope == "square":
        return ((t >= t1) & (t < t2)).astype(float)
    up = np.clip(t / t1, 0.0, 1.0)
    down = np.clip((t - t2) / (t3 - t2), 0.0, 1.0)
    if envelope == "one_minus_cos":
        up = 0.5 * (1.0 - np.cos(np.pi * up))
        down = 0.5 * (1.0 - np.cos(np.pi * down))
    env = up * (1.0 - down)
    env[(t < 0.0) | (t >= t3)] = 0.0
    return env


def burst_sine(t: ArrayLike, freq_hz: float, amplitude: float, t1: float, t2: float,
               t3: float | None = None, envelope: str = "triangular") -> np.ndarray:
    """Burst sine ``A0 * envelope(t) * sin(omega t)`` (Eq. 7-9).

    Parameters
    ----------
    t : array_like, shape (N,)
        Time (s) from the start of the record.
    freq_hz : float
        Excitation frequency (Hz), usually the undamped natural frequency of the mode.
    amplitude : float
        ``A0`` (N, or modal force units).
    t1, t2, t3, envelope
        See :func:`burst_envelope`.

    Returns
    -------
    numpy.ndarray, shape (N,)
        Force (units of ``amplitude``); zero after ``t3``.
    """
    t = _time_vector(t)
    if not freq_hz > 0.0:
        raise OptionError(f"freq_hz must be positive, got {freq_hz}")
    env = burst_envelope(t, t1, t2, t3, envelope)
    return amplitude * env * np.sin(2.0 * np.pi * freq_hz * t)


def chirp_phase(t: ArrayLike, omega1: float, omega2: float, t1: float, t2: float) -> np.ndarray:
    """Phase (rad) of the burst chirp of Eq. 13, including its constant ``phi`` after ``t2``.

    ``omega1 t`` before ``t1``; ``(omega2 - omega1)/(t2 - t1) ((t^2 + t1^2)/2 - t1 t) + omega1 t``
    between ``t1`` and ``t2``; ``omega2 (t - t2) + phi`` after ``t2``, with ``phi`` the value of
    the middle branch at ``t2`` so that the phase is continuous. Its derivative, the
    instantaneous frequency, is ``omega1``, then linear from ``omega1`` to ``omega2``, then
    ``omega2``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time (s).
    omega1, omega2 : float
        Start and end frequencies (rad/s).
    t1, t2 : float
        Start and end of the linear sweep (s).

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    t = np.asarray(t, dtype=float)
    rate = (omega2 - omega1) / (t2 - t1)
    tm = np.clip(t, t1, t2)
    sweep = rate * ((tm**2 + t1**2) / 2.0 - t1 * tm) + omega1 * tm
    return np.where(t < t1, omega1 * t, sweep + omega2 * np.maximum(t - t2, 0.0))


def burst_chirp(t: ArrayLike, freq1_hz: float, freq2_hz: float, amplitude: float, t1: float,
                t2: float, t3: float | None = None) -> np.ndarray:
    """Burst narrowband chirp of Eq. 13.

    The amplitude ramps up linearly on ``[0, t1]`` at ``freq1_hz``; the frequency then runs
    linearly to ``freq2_hz`` on ``[t1, t2]`` at full amplitude; the amplitude ramps down
    linearly on ``[t2, t3]`` at ``freq2_hz``; zero after ``t3``. The phase is continuous
    everywhere (Eq. 13's ``phi``).

    Parameters
    ----------
    t : array_like, shape (N,)
        Time (s) from the start of the record.
    freq1_hz, freq2_hz : float
        Start and end frequencies (Hz), below and above the mode's natural frequency.
    amplitude : float
        ``A0`` (force units).
    t1, t2 : float
        Start and end of the sweep (s).
    t3 : float, optional
        End of the ramp-down (s); the paper's ``tf``. Default ``t[-1]``.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    t = _time_vector(t)
    if not (freq1_hz > 0.0 and freq2_hz > 0.0):
        raise OptionError(f"chirp frequencies must be positive, got {freq1_hz}, {freq2_hz}")
    env = burst_envelope(t, t1, t2, t3, "triangular")
    phase = chirp_phase(t, 2.0 * np.pi * freq1_hz, 2.0 * np.pi * freq2_hz, t1, t2)
    return amplitude * env * np.sin(phase)


def _tukey(n: int, n_taper: int) -> np.ndarray:
    """Window of ``n`` samples: half-cosine ramps of ``n_taper`` samples at both ends, 1 between."""
    window = np.ones(n)
    if n_taper > 0:
        ramp = 0.5 * (1.0 - np.cos(np.pi * (np.arange(n_taper) + 0.5) / n_taper))
        window[:n_taper] = ramp
        window[n - n_taper:] = ramp[::-1]
    return window


def burst_random(t: ArrayLike, n_shakers: int, band_hz: tuple[float, float], rms: float,
                 t_on: float, rng: np.random.Generator, taper_s: float | None = None) -> np.ndarray:
    """Uncorrelated band-limited Gaussian burst random, one independent signal per shaker.

    Each signal has a flat random (complex Gaussian) spectrum inside ``band_hz`` and none
    outside, over the ``[0, t_on)`` part of the record; it is scaled to ``rms`` there, then
    tapered by half-cosine ramps of ``taper_s`` at both ends so that it starts and ends at zero.
    Zero after ``t_on``, leaving a free decay.

    Parameters
    ----------
    t : array_like, shape (N,)
        Uniformly sampled time (s) from the start of the record.
    n_shakers : int
        Number of independent signals.
    band_hz : (float, float)
        Lower and upper band edges (Hz), ``0 <= low < high <= fs/2``.
    rms : float
        RMS before tapering (force units).
    t_on : float
        Duration of the burst (s), ``0 < t_on <= t[-1]``.
    rng : numpy.random.Generator
        Source of randomness (seed it).
    taper_s : float, optional
        Length of each end ramp (s). Default ``t_on / 20``.

    Returns
    -------
    numpy.ndarray, shape (N, n_shakers)
    """
    t = _time_vector(t)
    dt = t[1] - t[0]
    low, high = (float(b) for b in band_hz)
    if not 0.0 <= low < high <= 0.5 / dt * (1.0 + 1e-12):
        raise OptionError(f"band_hz must satisfy 0 <= low < high <= fs/2, got {band_hz}")
    if not 0.0 < t_on <= t[-1] - t[0] + dt:
        raise OptionError(f"t_on must lie in (0, record length], got {t_on}")
    if n_shakers < 1 or not rms > 0.0:
        raise OptionError(f"need n_shakers >= 1 and rms > 0, got {n_shakers}, {rms}")
    n_on = int(round(t_on / dt))
    freq = np.fft.rfftfreq(n_on, dt)
    in_band = (freq >= low) & (freq <= high)
    spectrum = (rng.standard_normal((freq.size, n_shakers))
                + 1j * rng.standard_normal((freq.size, n_shakers))) * in_band[:, None]
    burst = np.fft.irfft(spectrum, n=n_on, axis=0)
    burst *= rms / np.sqrt(np.mean(burst**2, axis=0))
    taper_s = t_on / 20.0 if taper_s is None else taper_s
    burst *= _tukey(n_on, min(int(round(taper_s / dt)), n_on // 2))[:, None]
    out = np.zeros((t.size, n_shakers))
    out[:n_on] = burst
    return out


@dataclass(frozen=True)
class SteppedSineStep:
    """One frequency of a stepped-sine test, with its windows as sample indices.

    Attributes
    ----------
    freq_hz : float
        Excitation frequency (Hz).
    start : int
        First sample of the step (settling begins).
    measure_start : int
        First sample of the measurement window (steady state assumed).
    stop : int
        One past the last sample of the step; the next step starts here.
    fs : float
        Sampling rate (Hz) the indices refer to.
    """

    freq_hz: float
    start: int
    measure_start: int
    stop: int
    fs: float

    @property
    def times(self) -> tuple[float, float, float]:
        """Start of settling, start of measurement and end of the step (s)."""
        return self.start / self.fs, self.measure_start / self.fs, self.stop / self.fs


def stepped_sine_schedule(freqs_hz: ArrayLike, settle_cycles: float, measure_cycles: int,
                          fs: float, sweep: str = "up") -> tuple[SteppedSineStep, ...]:
    """Schedule of a stepped-sine test: settle, then measure, at each frequency in turn.

    Parameters
    ----------
    freqs_hz : array_like, shape (F,)
        Excitation frequencies (Hz), any order.
    settle_cycles : float
        Cycles waited at each frequency before measuring (transient decay).
    measure_cycles : int
        Whole cycles in each measurement window (rounded to whole samples).
    fs : float
        Sampling rate (Hz).
    sweep : {"up", "down", "up_down"}
        Ascending, descending, or ascending then descending frequencies (traces both stable
        branches of a hardening response, Fig. 12).

    Returns
    -------
    tuple of SteppedSineStep
        Consecutive steps; the first starts at sample 0.
    """
    freqs = np.sort(np.asarray(freqs_hz, dtype=float).ravel())
    if freqs.size == 0 or not np.all(freqs > 0.0) or not np.all(freqs < fs / 2.0):
        raise OptionError(f"freqs_hz must be non-empty and in (0, fs/2), got {freqs_hz}")
    if settle_cycles < 0 or measure_cycles < 1:
        raise OptionError(f"need settle_cycles >= 0 and measure_cycles >= 1, got "
                          f"{settle_cycles}, {measure_cycles}")
    if sweep not in SWEEPS:
        raise OptionError(f"unknown sweep {sweep!r}; expected one of {SWEEPS}")
    order = {"up": freqs, "down": freqs[::-1], "up_down": np.concatenate([freqs, freqs[::-1]])}
    steps = []
    start = 0
    for f in order[sweep]:
        measure_start = start + int(round(settle_cycles * fs / f))
        stop = measure_start + max(int(round(measure_cycles * fs / f)), 1)
        steps.append(SteppedSineStep(float(f), start, measure_start, stop, float(fs)))
        start = stop
    return tuple(steps)


def stepped_sine(schedule: tuple[SteppedSineStep, ...], amplitude: float, fs: float,
                 n_samples: int | None = None) -> np.ndarray:
    """Continuous-phase stepped sine force following a schedule.

    The phase is accumulated sample by sample, so the force is continuous when the frequency
    steps; the amplitude is constant. Samples after the last step are zero (free decay; the
    force stops where the last step ends).

    Parameters
    ----------
    schedule : tuple of SteppedSineStep
        From :func:`stepped_sine_schedule`.
    amplitude : float
        Force amplitude (force units).
    fs : float
        Sampling rate (Hz), the one used for the schedule.
    n_samples : int, optional
        Record length (samples), at least the end of the last step. Default: that end.

    Returns
    -------
    numpy.ndarray, shape (n_samples,)
    """
    end = schedule[-1].stop
    n_samples = end if n_samples is None else int(n_samples)
    if n_samples < end:
        raise OptionError(f"n_samples={n_samples} is shorter than the schedule ({end} samples)")
    omega = np.zeros(end)
    for step in schedule:
        omega[step.start:step.stop] = 2.0 * np.pi * step.freq_hz
    phase = np.concatenate([[0.0], np.cumsum(omega[:-1]) / fs])
    force = np.zeros(n_samples)
    force[:end] = amplitude * np.sin(phase)
    return force


def apply_pattern(signal: ArrayLike, pattern: ArrayLike) -> np.ndarray:
    """Distribute one signal over shakers with a force pattern (e.g. appropriated 1:-0.90).

    Parameters
    ----------
    signal : array_like, shape (N,)
    pattern : array_like, shape (n_shakers,)
        Relative amplitude (and sign) of each shaker.

    Returns
    -------
    numpy.ndarray, shape (N, n_shakers)
        ``signal[:, None] * pattern[None, :]``.
    """
    signal = np.asarray(signal, dtype=float)
    pattern = np.asarray(pattern, dtype=float)
    if signal.ndim != 1 or pattern.ndim != 1 or pattern.size == 0:
        raise OptionError(f"signal must be (N,) and pattern (n_shakers,), got {signal.shape}, "
                          f"{pattern.shape}")
    return np.outer(signal, pattern)
