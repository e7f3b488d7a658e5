"""Free decay: instantaneous frequency and damping against amplitude (Figs. 7 and 8).

The decaying signal is cut into cycles at its upward zero crossings (linearly interpolated).
Each cycle's period gives the instantaneous (damped) frequency; its peak (parabolic
interpolation of the largest sample) the amplitude; the logarithmic decrement between the
peaks of consecutive cycles the instantaneous damping ratio ``zeta = d / sqrt(4 pi^2 + d^2)``.
For a linear viscously damped oscillator all three are exact; a hardening stiffness shows as a
frequency that falls as the amplitude decays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.errors import RecordError


@dataclass(frozen=True)
class DecayCurve:
    """Per-cycle properties of a free decay.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Middle of each cycle (s).
    amplitude : ndarray, shape (n,)
        Peak of each cycle (signal units), decreasing.
    freq_hz : ndarray, shape (n,)
        ``1 / period`` (Hz).
    zeta : ndarray, shape (n,)
        Damping ratio from the decrement to the next cycle's peak (NaN for the last cycle).
    """

    time: np.ndarray
    amplitude: np.ndarray
    freq_hz: np.ndarray
    zeta: np.ndarray


def decay_curve(t: np.ndarray, y: np.ndarray, min_fraction: float = 0.02,
                start: float = 0.0, hysteresis: float = 0.005) -> DecayCurve:
    """Instantaneous frequency and damping of a free decay, cycle by cycle.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Uniform time (s).
    y : ndarray, shape (N,)
        Decaying signal (displacement or acceleration), oscillating about zero.
    min_fraction : float
        Cycles whose peak is below this fraction of the largest peak are dropped (noise floor).
    start : float
        Ignore the signal before this time (s), e.g. the hammer impact.
    hysteresis : float
        A crossing counts only after the signal has been below ``-hysteresis`` x its largest
        absolute value since the previous one (noise near zero makes no extra cycles).

    Returns
    -------
    DecayCurve
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape:
        raise RecordError(f"t and y must be matching 1-D arrays, got {t.shape}, {y.shape}")
    keep = t >= start
    t, y = t[keep], y[keep]
    crossings = _upward_crossings(t, y, hysteresis * np.abs(y).max())
    if crossings.size < 3:
        raise RecordError(f"the decay has {crossings.size} upward zero crossings; need 3+")
    peaks = np.array([_peak(t, y, a, b) for a, b in zip(crossings[:-1], crossings[1:],
                                                         strict=True)])
    good = peaks >= min_fraction * peaks.max()
    last = int(np.argmin(good)) if not good.all() else good.size
    peaks, edges = peaks[:last], crossings[:last + 1]
    decrement = np.log(peaks[:-1] / peaks[1:])
    zeta = np.append(decrement / np.sqrt(4 * np.pi**2 + decrement**2), np.nan)
    return DecayCurve(0.5 * (edges[:-1] + edges[1:]), peaks, 1.0 / np.diff(edges), zeta)


def _upward_crossings(t: np.ndarray, y: np.ndarray, band: float) -> np.ndarray:
    """Times (s) where ``y`` crosses zero upwards after dipping below ``-band``, interpolated."""
    candidates = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    low = np.flatnonzero(y < -band)
    kept, armed_after = [], -1
    for k in candidates:
        # armed if some sample in (previous kept crossing, k] went below -band
        j = np.searchsorted(low, armed_after, side="right")
        if j < low.size and low[j] <= k:
            kept.append(k)
            armed_after = k
    k = np.array(kept, dtype=int)
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def _peak(t: np.ndarray, y: np.ndarray, a: float, b: float) -> float:
    """Largest value of ``y`` on ``[a, b)`` refined by a parabola through three samples."""
    idx = np.flatnonzero((t >= a) & (t < b))
    k = idx[np.argmax(y[idx])]
    if k == 0 or k == y.size - 1:
        return float(y[k])
    y0, y1, y2 = y[k - 1], y[k], y[k + 1]
    curvature = y0 - 2 * y1 + y2
    return float(y1 - 0.125 * (y2 - y0) ** 2 / curvature) if curvature < 0 else float(y1)
