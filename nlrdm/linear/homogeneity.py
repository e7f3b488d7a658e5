"""Homogeneity check: does each mode's resonance move with the drive level?

A linear structure has the same FRF at every drive level. For each mode and each level an SDOF
fit near the resonance (on the FRF entry where the mode peaks highest at the lowest level)
gives the natural frequency between the frequency lines; a shift from the lowest level beyond
a threshold flags the mode as nonlinear (a rise: hardening stiffness; a fall: softening).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nlrdm.errors import IdentificationError, OptionError
from nlrdm.linear.frf import FRF

THRESHOLD_PERCENT = 0.3


@dataclass(frozen=True)
class Homogeneity:
    """Peak frequencies per drive level and the verdict per mode.

    Attributes
    ----------
    levels : ndarray, shape (L,)
        Drive levels as given (e.g. RMS force, N, or volts), ascending.
    peak_hz : ndarray, shape (L, n)
        SDOF natural frequency of each mode at each level (Hz).
    shift_percent : ndarray, shape (L, n)
        ``100 (peak / peak at the lowest level - 1)``.
    nonlinear : ndarray, shape (n,) bool
        ``|shift|`` at some level exceeds ``threshold_percent``.
    threshold_percent : float
    """

    levels: np.ndarray
    peak_hz: np.ndarray
    shift_percent: np.ndarray
    nonlinear: np.ndarray
    threshold_percent: float


def homogeneity_check(frfs: Sequence[FRF], levels: Sequence[float], freq_hz: np.ndarray,
                      threshold_percent: float = THRESHOLD_PERCENT,
                      half_width: float = 0.03) -> Homogeneity:
    """Per-mode resonance shift with drive level.

    Parameters
    ----------
    frfs : sequence of FRF
        One FRF matrix per level, same frequency lines.
    levels : sequence of float, length L
        Drive level of each FRF.
    freq_hz : ndarray, shape (n,)
        Mode frequencies (Hz) from the low-level modal model.
    threshold_percent : float
        Shift (%) above which a mode is nonlinear.
    half_width : float
        Relative half-width of the window searched around each mode.

    Returns
    -------
    Homogeneity
    """
    if len(frfs) != len(levels) or len(frfs) < 2:
        raise OptionError(f"need 2+ FRFs with one level each, got {len(frfs)} FRFs and "
                          f"{len(levels)} levels")
    order = np.argsort(levels)
    entries = [best_entry(frfs[order[0]], f, half_width) for f in freq_hz]
    peaks = np.array([[sdof_frequency(frfs[i], f, e, half_width)
                       for f, e in zip(freq_hz, entries, strict=True)] for i in order])
    shift = 100.0 * (peaks / peaks[0] - 1.0)
    nonlinear = np.any(np.abs(shift) > threshold_percent, axis=0)
    return Homogeneity(np.asarray(levels, dtype=float)[order], peaks, shift, nonlinear,
                       float(threshold_percent))


def best_entry(frf: FRF, freq_hz: float, half_width: float = 0.03) -> tuple[int, int]:
    """(sensor, shaker) whose receptance peaks highest within ``freq_hz (1 +- half_width)``."""
    near = _window(frf, freq_hz, half_width)
    receptance = np.abs(frf.H[near]) / (2 * np.pi * frf.freq_hz[near, None, None]) ** 2
    o, s = np.unravel_index(np.argmax(receptance.max(axis=0)), receptance.shape[1:])
    return int(o), int(s)


def sdof_frequency(frf: FRF, freq_hz: float, entry: tuple[int, int],
                   half_width: float = 0.03, floor: float = 0.3) -> float:
    """Undamped natural frequency (Hz) of an SDOF-plus-residual fit near ``freq_hz``.

    The receptance ``H = -A / w^2`` of one FRF entry is fitted by Levy's linearised least
    squares with ``(n0 + n1 s + n2 s^2) / (c0 + c1 s + s^2)``, ``s = i w``, on the lines of the
    window whose magnitude is above ``floor`` x the peak: exact for one mode plus a constant
    residual, and it needs no pole model to converge. ``w_r = sqrt(c0)``. At least the five
    lines nearest the peak are used.
    """
    near = _window(frf, freq_hz, half_width)
    omega = 2 * np.pi * frf.freq_hz[near]
    H = -frf.H[near, entry[0], entry[1]] / omega**2
    use = np.abs(H) >= floor * np.abs(H).max()
    if use.sum() < 5:       # a spiky (noisy or distorted) peak: its five nearest lines
        use = np.argsort(np.abs(np.arange(H.size) - np.argmax(np.abs(H))), kind="stable")[:5]
    w, h = omega[use] / omega[use].mean(), H[use]
    s = 1j * w
    design = np.column_stack([h, h * s, -np.ones_like(s), -s, -(s**2)])
    rhs = -h * s**2
    coef = np.linalg.lstsq(np.vstack([design.real, design.imag]),
                           np.concatenate([rhs.real, rhs.imag]), rcond=None)[0]
    if coef[0] <= 0:
        raise IdentificationError(f"no resonance found near {freq_hz} Hz")
    return float(np.sqrt(coef[0]) * omega[use].mean() / (2 * np.pi))


def _window(frf: FRF, freq_hz: float, half_width: float) -> np.ndarray:
    near = np.flatnonzero(np.abs(frf.freq_hz / freq_hz - 1.0) <= half_width)
    if near.size < 5:
        raise IdentificationError(f"fewer than 5 lines within {half_width:.0%} of {freq_hz} Hz")
    return near
