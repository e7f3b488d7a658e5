"""FRF of a periodic multisine test: period, transient periods, period averaging, excited lines,
noise level and, across realizations or levels, the nonlinear distortion (best linear
approximation, BLA).

A periodic excitation measured over P steady-state periods gives, at each excited line k, the
period spectra ``U_p(k)``, ``Y_p(k)``. Their means give the FRF; their period-to-period scatter
is the measurement noise alone, because a nonlinear system driven by a periodic signal responds
periodically: its nonlinear distortions repeat every period and sit in the mean (Pintelon &
Schoukens, *System Identification: A Frequency Domain Approach*, 2012, ch. 3-4). Hence, with ONE
realization of the multisine per level:

- the noise variance per line: yes (:attr:`FRF.var_H`, from the P periods);
- the BLA of the level: yes, but it includes that realization's stochastic nonlinear
  distortion, which looks like noise across frequency and is invisible across periods;
- the variance of that distortion: NO; it needs M >= 2 random-phase realizations at the level
  (:func:`bla_from_realizations`) or unexcited detection lines (a full-grid multisine has none
  inside its band);
- the BLA's change from level to level (:func:`bla_level_change`): yes; against the noise it
  says where the structure is nonlinear.

The FFT of the whole record instead (9 periods: a line in 9 excited) gives an FRF where 8 lines
in 9 are noise over noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nlrdm.errors import RecordError
from nlrdm.linear.frf import FRF, TimeRecord, reference_signal

PERIOD_RTOL = 0.05
"""Largest RMS difference of two steady-state periods of the excitation, relative to its RMS."""
EXCITED_REL = 0.1
"""A line is excited when its |U| exceeds this fraction of the largest (F-16: excited lines at
0.43-1 of the largest, unexcited ones below 0.02)."""


@dataclass(frozen=True)
class MultisineFRF:
    """Period-averaged FRF of a periodic test at its excited lines.

    Attributes
    ----------
    frf : FRF
        ``H`` (F, n_sensors, 1) = mean_p Y_p / mean_p U_p (m/s²/N) at the excited lines;
        ``var_H`` the noise variance of that mean, ``var_p(Y_p / U_p) / P``; ``coherence`` the
        noise-only coherence ``|H|² / (|H|² + P var_H)`` of one period; ``n_averages`` = P.
    period : int
        Samples per period.
    n_transient : int
        Leading periods dropped.
    """

    frf: FRF
    period: int
    n_transient: int

    @property
    def noise_db(self) -> np.ndarray:
        """Noise std of ``H`` relative to ``|H|`` (dB), median over lines, per sensor (n_sensors,)."""
        ratio = self.frf.var_H[:, :, 0] / np.maximum(np.abs(self.frf.H[:, :, 0]) ** 2, 1e-300)
        return 10 * np.log10(np.median(ratio, axis=0))


def find_period(reference: np.ndarray, skip: int = 1, rtol: float = PERIOD_RTOL) -> int | None:
    """Shortest period (samples) that divides the record and repeats after ``skip`` periods.

    Parameters
    ----------
    reference : ndarray, shape (N,)
        The excitation (generator signal, or force).
    skip : int
        Leading periods left out of the test (transients).
    rtol : float
        Largest RMS difference of consecutive steady periods, relative to the signal's RMS.

    Returns
    -------
    int or None
        None when no divisor of N with at least 2 steady periods repeats (or the steady periods
        are silent, as after a burst).
    """
    x = np.asarray(reference, dtype=float).ravel()
    n, scale = x.size, np.std(x)
    for n_periods in range(n // 16, skip + 1, -1):              # shortest period first
        if n % n_periods:
            continue
        block = x.reshape(n_periods, -1)[skip:]
        spread = np.std(block)
        if spread > 0.5 * scale and np.sqrt(np.mean(np.diff(block, axis=0) ** 2)) <= rtol * spread:
            return n // n_periods
    return None


def multisine_frf(record: TimeRecord, period: int | None = None,
                  n_transient: int = 1) -> MultisineFRF:
    """FRF of a single-shaker periodic record at its excited lines.

    Parameters
    ----------
    record : record
        ``t`` (N,) s, ``force`` (N, 1) N, ``accel`` (N, n_sensors) m/s², optionally
        ``reference`` (N, n_ref) (the generator signal, cleanest for finding the period).
    period : int, optional
        Samples per period; default :func:`find_period` on the reference, else the force.
    n_transient : int
        Leading periods dropped (the F-16 records: 1 of 9).

    Returns
    -------
    MultisineFRF
    """
    u = np.asarray(record.force, dtype=float)
    if u.shape[1] != 1:
        raise RecordError(f"{_name(record)}: {u.shape[1]} shakers; the multisine estimator is "
                          "single-shaker")
    if period is None:
        period = find_period(reference_signal(record), skip=n_transient)
        if period is None:
            raise RecordError(f"{_name(record)}: no period dividing the {u.shape[0]} samples "
                              f"repeats within {PERIOD_RTOL:.0%}; not a periodic record")
    total = u.shape[0] // period
    n_periods = total - n_transient
    if n_periods < 2:
        raise RecordError(f"{_name(record)}: {total} periods of {period} samples with "
                          f"{n_transient} dropped: need 2 steady periods for a noise level")
    Up = _period_spectra(u[:, 0], period, n_transient, total)               # (P, K)
    Yp = _period_spectra(np.asarray(record.accel, dtype=float), period, n_transient, total)
    k = excited_lines(Up.mean(0))
    Up, Yp = Up[:, k], Yp[:, k]
    U = Up.mean(0)
    H = Yp.mean(0) / U[:, None]
    var_H = np.var(Yp / Up[:, :, None], axis=0, ddof=1) / n_periods
    coherence = np.abs(H) ** 2 / (np.abs(H) ** 2 + n_periods * var_H)
    dt = float(record.t[1] - record.t[0])
    frf = FRF(k / (period * dt), H[:, :, None], coherence, np.abs(U) ** 2, n_periods,
              var_H[:, :, None])
    return MultisineFRF(frf, int(period), int(n_transient))


def excited_lines(U: np.ndarray, rel: float = EXCITED_REL) -> np.ndarray:
    """Indices (K,) of the DFT lines whose |U| exceeds ``rel`` x max |U|, 0 Hz excluded."""
    a = np.abs(np.asarray(U))
    a[0] = 0.0
    lines = np.flatnonzero(a > rel * a.max())
    if lines.size < 2:
        raise RecordError("fewer than 2 excited lines in the force spectrum")
    return lines


def _period_spectra(x: np.ndarray, period: int, skip: int, total: int) -> np.ndarray:
    """DFT of each steady period, (P, K[, channels]), scaled by 1/period."""
    block = x[skip * period:total * period].reshape(total - skip, period, *x.shape[1:])
    return np.fft.rfft(block, axis=1) / period


def _name(record: TimeRecord) -> str:
    return str(getattr(record, "source", "record"))


# ------------------------------------------------------------------ nonlinear distortion


@dataclass(frozen=True)
class LevelChange:
    """How a level's BLA differs from a reference level's, against the noise.

    Attributes
    ----------
    freq_hz : ndarray, shape (F,)
    rel_change : ndarray, shape (F, n_sensors)
        ``|G_level - G_ref| / |G_ref|``.
    z : ndarray, shape (F, n_sensors)
        ``|G_level - G_ref| / sqrt(var_level + var_ref)``: beyond ~3 not noise. The variances
        are noise only, so with one realization per level ``z`` overstates the significance
        by the stochastic distortion it cannot see.
    """

    freq_hz: np.ndarray
    rel_change: np.ndarray
    z: np.ndarray


def bla_level_change(level: FRF, ref: FRF) -> LevelChange:
    """BLA change between two levels measured on the same excited lines (one shaker)."""
    if level.freq_hz.shape != ref.freq_hz.shape or not np.allclose(level.freq_hz, ref.freq_hz):
        raise RecordError("the two levels are not on the same excited lines")
    d = np.abs(level.H[:, :, 0] - ref.H[:, :, 0])
    return LevelChange(ref.freq_hz, d / np.abs(ref.H[:, :, 0]),
                       d / np.sqrt(level.var_H[:, :, 0] + ref.var_H[:, :, 0]))


@dataclass(frozen=True)
class BLA:
    """Best linear approximation from M random-phase realizations at one level.

    Attributes
    ----------
    frf : FRF
        Mean of the realizations' FRFs; ``var_H`` the total variance of that mean
        (noise + stochastic nonlinear distortion), ``var_m(G_m) / M``.
    var_noise : ndarray, shape (F, n_sensors)
        Noise variance of the mean, ``mean_m var_H,m / M``.
    var_nonlinear : ndarray, shape (F, n_sensors)
        ``max(var_total - var_noise, 0)``: the stochastic nonlinear distortion's variance.
    """

    frf: FRF
    var_noise: np.ndarray
    var_nonlinear: np.ndarray


def bla_from_realizations(frfs: Sequence[FRF]) -> BLA:
    """Robust BLA (Pintelon & Schoukens 2012, sec. 4.3) of M >= 2 realizations at one level."""
    if len(frfs) < 2:
        raise RecordError("the nonlinear distortion variance needs 2 or more realizations "
                          "of the multisine at the level")
    if len({f.freq_hz.size for f in frfs}) != 1:
        raise RecordError("the realizations are not on the same excited lines")
    G = np.stack([f.H[:, :, 0] for f in frfs])
    m = G.shape[0]
    var_noise = np.mean([f.var_H[:, :, 0] for f in frfs], axis=0) / m
    var_total = np.var(G, axis=0, ddof=1) / m
    first = frfs[0]
    coherence = np.abs(G.mean(0)) ** 2 / (np.abs(G.mean(0)) ** 2 + m * var_total)
    frf = FRF(first.freq_hz, G.mean(0)[:, :, None], coherence,
              np.mean([f.force_power for f in frfs], axis=0),
              sum(f.n_averages for f in frfs), var_total[:, :, None])
    return BLA(frf, var_noise, np.maximum(var_total - var_noise, 0.0))
