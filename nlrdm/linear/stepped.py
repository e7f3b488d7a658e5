"""Stepped-sine amplitude curves: the steady-state harmonic response at each step (Fig. 12).

At each step of a stepped-sine record the response over the measurement window (steady state
assumed) is fitted by least squares with ``Re(X exp(i w t)) + offset`` at the drive frequency.
Sweeping up and then down traces the two stable branches of a hardening mode, with a jump down
on the way up at a higher frequency than the jump up on the way down.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from nlrdm.errors import OptionError, RecordError
from nlrdm.linear.frf import TimeRecord


class Step(Protocol):
    """One step of a schedule (e.g. ``nlrdm.linear.signals.SteppedSineStep``)."""

    freq_hz: float
    measure_start: int
    stop: int


@dataclass(frozen=True)
class SteppedResponse:
    """Harmonic response of a stepped-sine record, one row per step.

    Attributes
    ----------
    freq_hz : ndarray, shape (n_steps,)
        Drive frequency of each step (Hz), in test order.
    response : ndarray, shape (n_steps, n_sensors) complex
        Response phasors ``X`` (m/s^2 for accelerations), ``x(t) = Re(X exp(i w t))``.
    force : ndarray, shape (n_steps, S) complex
        Force phasors (N).
    direction : ndarray, shape (n_steps,) int
        +1 for a step reached sweeping up, -1 sweeping down.
    """

    freq_hz: np.ndarray
    response: np.ndarray
    force: np.ndarray
    direction: np.ndarray

    @property
    def amplitude(self) -> np.ndarray:
        """Response amplitudes ``|X|`` (n_steps, n_sensors)."""
        return np.abs(self.response)

    def branch(self, direction: int) -> tuple[np.ndarray, np.ndarray]:
        """Frequencies (m,) and amplitudes (m, n_sensors) of the up (+1) or down (-1) steps."""
        keep = self.direction == direction
        return self.freq_hz[keep], self.amplitude[keep]


def harmonic_fit(t: np.ndarray, y: np.ndarray, freq_hz: float) -> np.ndarray:
    """Least-squares phasor of each column at one frequency, with an offset.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time (s).
    y : ndarray, shape (N, n) or (N,)
        Signals.
    freq_hz : float
        Frequency (Hz).

    Returns
    -------
    ndarray, shape (n,) or () complex
        ``X`` with ``y ~ Re(X exp(2 pi i f t)) + c``.
    """
    if len(t) < 3 or len(y) != len(t):
        raise RecordError(f"harmonic fit needs matching t and y of 3+ samples, got {len(t)}, "
                          f"{len(y)}")
    w = 2 * np.pi * freq_hz * (np.asarray(t) - t[0])
    basis = np.column_stack([np.cos(w), -np.sin(w), np.ones_like(w)])
    coef = np.linalg.lstsq(basis, np.asarray(y), rcond=None)[0]
    phasor = coef[0] + 1j * coef[1]
    return phasor * np.exp(-2j * np.pi * freq_hz * t[0])


def stepped_response(record: TimeRecord, schedule: Sequence[Step]) -> SteppedResponse:
    """Harmonic response at every step of a stepped-sine record.

    Parameters
    ----------
    record : record
        ``t`` (N,), ``force`` (N, S), ``accel`` (N, n_sensors).
    schedule : sequence of steps
        ``freq_hz``, ``measure_start``, ``stop`` (sample indices of the measurement window),
        as made by ``nlrdm.linear.signals.stepped_sine_schedule``.

    Returns
    -------
    SteppedResponse
    """
    if len(schedule) < 2:
        raise OptionError(f"a stepped sine needs 2+ steps, got {len(schedule)}")
    if schedule[-1].stop > len(record.t):
        raise RecordError(f"schedule ends at sample {schedule[-1].stop}, record has "
                          f"{len(record.t)}")
    rows = []
    for step in schedule:
        window = slice(step.measure_start, step.stop)
        t = record.t[window]
        rows.append((harmonic_fit(t, record.accel[window], step.freq_hz),
                     harmonic_fit(t, record.force[window], step.freq_hz)))
    freq = np.array([s.freq_hz for s in schedule])
    return SteppedResponse(freq, np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                           _directions(freq))


def _directions(freq: np.ndarray) -> np.ndarray:
    """+1/-1 per step: the sign of the frequency change into it, else the change out of it.

    The repeated top step of an up-down sweep belongs to the down branch; a constant frequency
    counts as up.
    """
    change = np.sign(np.diff(freq)).astype(int)
    into = np.concatenate([[0], change])
    out = np.concatenate([change, [0]])
    return np.where(into != 0, into, np.where(out != 0, out, 1))


def jump_frequencies(resp: SteppedResponse, sensor: int) -> tuple[float, float]:
    """Where the amplitude jumps on each branch (Hz): the largest drop going up, rise going down.

    Returns ``(f_up, f_down)``: the frequency of the first step after the largest relative drop
    of the up branch and of the first step after the largest relative rise of the down branch.
    A hardening jump shows as ``f_up > f_down`` (the hysteresis of Fig. 12); NaN for a branch
    that was not swept.
    """
    out = []
    for direction in (1, -1):
        freq, amp = resp.branch(direction)
        if freq.size < 2:
            out.append(float("nan"))
            continue
        ratio = amp[1:, sensor] / np.maximum(amp[:-1, sensor], np.finfo(float).tiny)
        k = np.argmin(ratio) if direction == 1 else np.argmax(ratio)
        out.append(float(freq[k + 1]))
    return out[0], out[1]
