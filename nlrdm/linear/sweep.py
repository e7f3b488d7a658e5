"""FRF of a sine-sweep test, and the checks that say where it can be trusted.

Estimator: the ratio of the DFTs of the whole record, ``H(f) = Y(f) / U(f)``, smoothed by an
H1 average over ``n_group`` adjacent fine lines, ``sum Y U* / sum |U|²``. For a LINEAR,
time-invariant structure the ratio is exact whatever the sweep rate, provided

1. the record ends at rest; otherwise the missing free decay leaks. A record cut while the
   shaker still drives (the F-16 sweeps end at ~1.9 Hz, driven) is CHECKED
   (:attr:`SweepFRF.end_at_rest`) and the lines within ``tail_hz`` of the final frequency are
   left out of the default band (:attr:`SweepFRF.valid_from_hz`). The leak is not confined
   there: on a 3-mode structure swept and cut like the F-16 records the FRF magnitude is off by
   ~3 % at 2.5 Hz and 0.5-0.8 % at 4-14 Hz; the poles hardly move (< 0.001 % in frequency),
   the residues and modal masses do, at the % level;
2. the frequency smoothing is narrower than the half-power bandwidths: the damping bias is
   about 27 (n_group df / (2 zeta f))² % (2 lines of 0.0037 Hz: +0.2 % on a 7.3 Hz, 0.5 % mode).

For a NONLINEAR structure the sweep FRF is a level- and rate-dependent average: when the sweep
crosses a mode's half-power bandwidth ``2 zeta f`` in fewer than a few time constants
``tau = 1 / (2 pi zeta f)``, the response never reaches steady state, so the amplitude at which
the nonlinearity is probed is not the steady-state one. The check (:func:`sweep_rate_check`,
run on every mode found): the non-dimensional rate ``eta = |alpha| / (zeta f)²`` (``alpha``
Hz/s); the bandwidth lasts ``N_tau = 4 pi / eta`` time constants; quasi-stationary when
``N_tau >= 10``. An SDOF driven by the measured F-16 force reaches 0.63 / 0.74 / 0.85 / 0.94 /
0.99 of its steady-state resonant amplitude at N_tau = 0.5 / 1 / 2 / 4 / 6.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_erosion
from scipy.signal import hilbert

from nlrdm.errors import RecordError
from nlrdm.linear.frf import FRF, TimeRecord, reference_signal

QUASI_STATIONARY_N_TAU = 10.0
"""Time constants a sweep must spend in a half-power bandwidth to be quasi-stationary."""
LINEAR_SWEEP_DEV = 0.1
"""Largest RMS deviation of the instantaneous frequency from a straight line, relative to the
swept range, for a record to count as a linear sweep."""
AT_REST = 0.01
"""At rest: RMS over the last second under this fraction of the peak (force and responses)."""


@dataclass(frozen=True)
class SweepProfile:
    """The sweep's instantaneous frequency, fitted to a straight line.

    Attributes
    ----------
    start_s, stop_s : float
        Times (s) between which the excitation is on (envelope above 30 % of its top).
    f_start_hz, f_stop_hz : float
        Instantaneous frequency at ``start_s`` and ``stop_s`` (Hz).
    rate_hz_s : float
        Signed rate (Hz/s); negative for a downward sweep.
    rms_dev_hz : float
        RMS deviation of the instantaneous frequency from the line (Hz).
    """

    start_s: float
    stop_s: float
    f_start_hz: float
    f_stop_hz: float
    rate_hz_s: float
    rms_dev_hz: float

    @property
    def is_linear_sweep(self) -> bool:
        """The instantaneous frequency follows a line within ``LINEAR_SWEEP_DEV`` of the range."""
        swept = abs(self.f_stop_hz - self.f_start_hz)
        return swept > 0 and self.rms_dev_hz <= LINEAR_SWEEP_DEV * swept


def sweep_profile(signal: np.ndarray, fs: float) -> SweepProfile:
    """Fit ``f(t) = f0 + alpha t`` to the instantaneous frequency (Hilbert phase) of ``signal``.

    Parameters
    ----------
    signal : ndarray, shape (N,)
        Generator signal or force.
    fs : float
        Sampling frequency (Hz).
    """
    analytic = hilbert(np.asarray(signal, dtype=float).ravel())
    env = np.abs(analytic)
    on = env > 0.3 * np.percentile(env, 99)
    # a second clear of every switch on or off (Hilbert edge effects, also the circular wrap)
    inner = np.flatnonzero(binary_erosion(on, np.ones(2 * int(fs) + 1, dtype=bool)))
    if inner.size < fs:
        raise RecordError("the excitation is on for less than three seconds: not a sweep")
    t = inner / fs
    f_inst = np.gradient(np.unwrap(np.angle(analytic)), 1 / fs)[inner] / (2 * np.pi)
    coef = np.polyfit(t, f_inst, 1)
    dev = float(np.sqrt(np.mean((np.polyval(coef, t) - f_inst) ** 2)))
    t0, t1 = t[0] - 1.0, t[-1] + 1.0
    return SweepProfile(float(t0), float(t1), float(np.polyval(coef, t0)),
                        float(np.polyval(coef, t1)), float(coef[0]), dev)


@dataclass(frozen=True)
class SweepFRF:
    """Sweep FRF with its validity.

    Attributes
    ----------
    frf : FRF
        ``H`` (F, n_sensors, 1) on groups of ``n_group`` fine lines; ``var_H`` the scatter of
        the fine-line ratios in a group over the group size (noise plus curvature: an upper
        bound of the noise); ``force_power`` the group's mean |U|².
    profile : SweepProfile
    end_at_rest : bool
        Force and responses at rest over the record's last second.
    valid_from_hz : float
        Lowest frequency not contaminated by a record cut while driven (Hz).
    """

    frf: FRF
    profile: SweepProfile
    end_at_rest: bool
    valid_from_hz: float

    @property
    def swept_band(self) -> tuple[float, float]:
        """Band (Hz) the sweep covers, cut at ``valid_from_hz``."""
        lo, hi = sorted((self.profile.f_start_hz, self.profile.f_stop_hz))
        return max(lo, self.valid_from_hz), hi


def sweep_frf(record: TimeRecord, n_group: int = 2, tail_hz: float = 0.3) -> SweepFRF:
    """Whole-record DFT-ratio FRF of a single-shaker sweep (module docstring).

    Parameters
    ----------
    record : record
        ``t`` (N,) s, ``force`` (N, 1) N, ``accel`` (N, n_sensors) m/s², optionally
        ``reference`` (N, n_ref) for the profile (else the force).
    n_group : int
        Fine lines (``fs / N`` apart) per output line, >= 1.
    tail_hz : float
        Width (Hz) next to the final frequency left out when the record does not end at rest.

    Returns
    -------
    SweepFRF
    """
    u = np.asarray(record.force, dtype=float)
    if u.shape[1] != 1:
        raise RecordError(f"{u.shape[1]} shakers; the sweep estimator is single-shaker")
    y = np.asarray(record.accel, dtype=float)
    fs = 1.0 / float(record.t[1] - record.t[0])
    last = np.flatnonzero((u[:, 0] != 0) | np.any(y != 0, axis=1))[-1] + 1   # zero padding
    u, y = u[:last, 0], y[:last]
    profile = sweep_profile(reference_signal(record)[:last], fs)
    U, Y = np.fft.rfft(u), np.fft.rfft(y, axis=0)
    freq = np.fft.rfftfreq(u.size, 1.0 / fs)
    n_lines = (freq.size - 1) // n_group
    idx = 1 + np.arange(n_lines * n_group).reshape(n_lines, n_group)
    Ug, Yg = U[idx], Y[idx]                                                  # (F, g), (F, g, o)
    suu = np.sum(np.abs(Ug) ** 2, axis=1)
    H = np.einsum("fgo,fg->fo", Yg, np.conj(Ug)) / suu[:, None]
    var_H = (np.var(Yg / Ug[:, :, None], axis=1, ddof=1) / n_group if n_group > 1
             else np.zeros(H.shape))
    coherence = np.abs(H) ** 2 / np.maximum(np.abs(H) ** 2 + n_group * var_H, 1e-300)
    frf = FRF(freq[idx].mean(axis=1), H[:, :, None], coherence, suu / n_group, 1,
              var_H[:, :, None])
    at_rest = _at_rest(u, y, int(fs))
    f_end = profile.f_stop_hz if profile.rate_hz_s < 0 else profile.f_start_hz
    return SweepFRF(frf, profile, at_rest, float(freq[1]) if at_rest else f_end + tail_hz)


def _at_rest(u: np.ndarray, y: np.ndarray, n_tail: int) -> bool:
    """Neither driven nor responding over the last ``n_tail`` samples (``AT_REST`` of peaks)."""
    tail_y = np.sqrt(np.mean(y[-n_tail:] ** 2, axis=0))
    tail_u = np.sqrt(np.mean(u[-n_tail:] ** 2))
    return bool(np.all(tail_y < AT_REST * np.abs(y).max(axis=0)) and
                tail_u < AT_REST * np.abs(u).max())


@dataclass(frozen=True)
class SweepRateCheck:
    """The sweep rate against each mode's bandwidth.

    Attributes
    ----------
    eta : ndarray, shape (n,)
        Non-dimensional rate ``|alpha| / (zeta f)²``.
    n_tau : ndarray, shape (n,)
        Time constants spent in the half-power bandwidth, ``4 pi / eta``.
    quasi_stationary : ndarray of bool, shape (n,)
        ``n_tau >= QUASI_STATIONARY_N_TAU``.
    """

    eta: np.ndarray
    n_tau: np.ndarray
    quasi_stationary: np.ndarray


def sweep_rate_check(freq_hz: np.ndarray, zeta: np.ndarray, rate_hz_s: float) -> SweepRateCheck:
    """Non-dimensional sweep rate of each mode (module docstring).

    Parameters
    ----------
    freq_hz, zeta : ndarray, shape (n,)
        Natural frequencies (Hz) and damping ratios of the modes.
    rate_hz_s : float
        Sweep rate (Hz/s), either sign.
    """
    f, z = np.asarray(freq_hz, dtype=float), np.asarray(zeta, dtype=float)
    eta = abs(rate_hz_s) / (z * f) ** 2
    n_tau = 4 * np.pi / eta
    return SweepRateCheck(eta, n_tau, n_tau >= QUASI_STATIONARY_N_TAU)
