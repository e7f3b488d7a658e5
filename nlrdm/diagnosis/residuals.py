"""Where an identified modal equation fails: its residual over time, in windows and in bins.

The residual of Eq. 10 (measured minus fitted restoring force) on the fitted window, with the
worst windows classified by the force envelope (ramp-up, steady, decay) and the RMS residual
binned against amplitude and velocity (:func:`compare`), and whether it loops against the
displacement (:func:`residual_loop`: a force that differs between loading and unloading at the same
displacement, which no memoryless stiffness can give). Which effect is missing is asked of these
residuals by :mod:`nlrdm.diagnosis.suspects`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.states import ModalStates
from nlrdm.records import ModalRecord

WINDOW_PERIODS = 4
"""Length of the residual windows, in periods of the mode's linear frequency."""
N_BINS = 12
"""Bins of the residual profiles against amplitude and velocity."""
LOOP_SHARE = 0.25
"""A residual whose loop part is at least this share of its RMS is history-dependent (noise alone
gives up to about 0.15 on the synthetic records of the tests; a hidden Jenkins joint 0.3-0.4, a
missing damping or dry friction 0.6-0.9)."""


@dataclass(frozen=True)
class Window:
    """A stretch of the fitted record where the residual is large.

    Parameters
    ----------
    start_s, end_s : float
        Time span (s).
    phase : str
        ``"ramp-up"``, ``"steady"`` or ``"decay"``, from the force envelope.
    share : float
        RMS residual in the window over the RMS restoring force of the whole fit.
    """

    start_s: float
    end_s: float
    phase: str
    share: float


@dataclass(frozen=True)
class Profile:
    """RMS residual binned against one state (amplitude or velocity).

    Parameters
    ----------
    centers : ndarray, shape (n_bins,)
        Bin centres (m or m/s).
    rms : ndarray, shape (n_bins,)
        RMS residual (N) in each bin, NaN where a bin holds fewer than 10 samples.
    """

    centers: np.ndarray
    rms: np.ndarray

    def to_dict(self) -> dict:
        """JSON form; empty bins become None."""
        return {"centers": self.centers.tolist(),
                "rms": [None if np.isnan(x) else float(x) for x in self.rms]}


@dataclass(frozen=True)
class Loop:
    """How much the residual loops against the displacement.

    The residual is binned by displacement and cycle amplitude separately while the displacement
    increases (loading, ``v > 0``) and decreases (unloading); in each bin the half difference of
    the two branch means is the loop part (:func:`residual_loop`). A function of ``p`` alone has
    none; a hysteretic force (a slipping joint, dry friction) or a damping force the model lacks
    has a loop.

    Parameters
    ----------
    rms : float
        RMS of the loop part over the samples (N), less its sampling noise.
    share : float
        ``rms`` over the RMS residual: 0 for a residual that depends on ``p`` alone, about 1 for
        one that only changes sign with the direction of motion.
    """

    rms: float
    share: float

    @property
    def history_dependent(self) -> bool:
        """Whether the loop is a large part of the residual (``share >= LOOP_SHARE``)."""
        return self.share >= LOOP_SHARE

    def to_dict(self) -> dict:
        """JSON form: ``rms``, ``share``, ``history_dependent``."""
        return {"rms": self.rms, "share": self.share,
                "history_dependent": self.history_dependent}


@dataclass(frozen=True)
class Comparison:
    """The model against the measurement on the fitted window.

    Parameters
    ----------
    mode : int
        The appropriated mode (from 1).
    t : ndarray, shape (n,)
        Time (s) of the fitted samples.
    p, v : ndarray, shape (n,)
        Measured modal displacement (m) and velocity (m/s) of the mode.
    simulated : ndarray, shape (n,) or None
        Simulated displacement (m), None if the model diverged.
    restoring : ndarray, shape (n,)
        Measured restoring force ``f - m a`` (N), band-limited.
    residual : ndarray, shape (n,)
        Measured minus fitted restoring force (N).
    phase : ndarray of str, shape (n,)
        Phase of each sample (``"ramp-up"``, ``"steady"``, ``"decay"``).
    windows : tuple of Window
        The worst windows, worst first.
    by_amplitude, by_velocity : Profile
    loop : Loop
        How much the residual loops against the displacement.
    """

    mode: int
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    simulated: np.ndarray | None
    restoring: np.ndarray
    residual: np.ndarray
    phase: np.ndarray
    windows: tuple[Window, ...]
    by_amplitude: Profile
    by_velocity: Profile
    loop: Loop


def force_phases(force: np.ndarray, dt: float, freq_hz: float) -> np.ndarray:
    """Phase of each sample from the force envelope: ramp-up, steady (>= 90 % of peak), decay.

    Parameters
    ----------
    force : ndarray, shape (N,)
        Modal force of the appropriated mode (N).
    dt : float
        Sampling interval (s).
    freq_hz : float
        Mode frequency (Hz); the envelope is the running peak over one period.
    """
    width = max(1, int(round(1.0 / (freq_hz * dt))))
    padded = np.pad(np.abs(force), (width // 2, width - width // 2 - 1), mode="edge")
    envelope = np.lib.stride_tricks.sliding_window_view(padded, width).max(axis=1)
    steady = np.flatnonzero(envelope >= 0.9 * envelope.max())
    phase = np.full(force.shape, "steady", dtype=object)
    phase[: steady[0]] = "ramp-up"
    phase[steady[-1] + 1:] = "decay"
    return phase


def _worst_windows(t: np.ndarray, residual: np.ndarray, phase: np.ndarray, scale: float,
                   length: int, n_worst: int = 3) -> tuple[Window, ...]:
    starts = np.arange(0, max(1, residual.size - length + 1), length)
    rms = np.array([np.sqrt(np.mean(residual[s:s + length] ** 2)) for s in starts])
    worst = starts[np.argsort(rms)[::-1][:n_worst]]
    out = []
    for s in worst:
        labels, counts = np.unique(phase[s:s + length], return_counts=True)
        out.append(Window(float(t[s]), float(t[min(s + length, t.size) - 1]),
                          str(labels[np.argmax(counts)]),
                          float(np.sqrt(np.mean(residual[s:s + length] ** 2)) / scale)))
    return tuple(out)


def binned_rms(x: np.ndarray, residual: np.ndarray, n_bins: int = N_BINS,
               min_count: int = 10) -> Profile:
    """RMS of ``residual`` in equal-width bins of ``x`` (NaN where fewer than ``min_count``)."""
    edges = np.linspace(x.min(), x.max(), n_bins + 1)
    index = np.clip(np.digitize(x, edges) - 1, 0, n_bins - 1)
    counts = np.bincount(index, minlength=n_bins)
    sums = np.bincount(index, weights=residual**2, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.where(counts >= min_count, np.sqrt(sums / counts), np.nan)
    return Profile(0.5 * (edges[1:] + edges[:-1]), rms)


def reversal_amplitude(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``|p|`` at the last reversal of the motion (the last sign change of ``v``), shape (n,).

    The amplitude of the half cycle a sample belongs to, known from the past alone: what a
    hysteretic force remembers (the turning point its branch started from).
    """
    turns = np.flatnonzero(np.diff(np.sign(v)) != 0) + 1
    last = np.zeros(p.size, dtype=np.int64)
    last[turns] = turns
    return np.abs(p[np.maximum.accumulate(last)])


def residual_loop(p: np.ndarray, v: np.ndarray, residual: np.ndarray, n_bins: int = 8,
                  n_classes: int = 5, min_count: int = 10) -> Loop:
    """How much ``residual`` differs between loading and unloading at the same displacement.

    The samples are sorted in ``n_classes`` classes of equal size by
    :func:`reversal_amplitude`, and in ``n_bins`` equal-width displacement bins in each class:
    the model's fitted damping absorbs the loop of an average cycle, not how the loop changes
    with the amplitude.

    Parameters
    ----------
    p, v : ndarray, shape (n,)
        Displacement (m) and velocity (m/s) of the mode.
    residual : ndarray, shape (n,)
        Measured minus fitted restoring force (N).
    n_bins, n_classes : int
        Displacement bins per amplitude class, and amplitude classes.
    min_count : int
        Fewest samples of each branch for a bin to count.

    Returns
    -------
    Loop
        The half difference of the branch means in each bin, RMS over the counted bins weighted
        by their samples; each bin's squared standard error is subtracted so that independent
        noise alone gives about 0.
    """
    amplitude = reversal_amplitude(p, v)
    classes = np.quantile(amplitude, np.linspace(0.0, 1.0, n_classes + 1))
    cls = np.clip(np.digitize(amplitude, classes) - 1, 0, n_classes - 1)
    power, weight = 0.0, 0
    for c in range(n_classes):
        inside = cls == c
        if not inside.any():
            continue
        edges = np.linspace(p[inside].min(), p[inside].max(), n_bins + 1)
        cell = np.where(inside, c * n_bins + np.clip(np.digitize(p, edges) - 1, 0, n_bins - 1), -1)
        for b in range(c * n_bins, (c + 1) * n_bins):
            up, down = residual[(cell == b) & (v > 0)], residual[(cell == b) & (v < 0)]
            if min(up.size, down.size) < min_count:
                continue
            half = 0.5 * (up.mean() - down.mean())
            noise = 0.25 * (up.var() / up.size + down.var() / down.size)
            power += (up.size + down.size) * (half**2 - noise)
            weight += up.size + down.size
    rms = float(np.sqrt(max(power, 0.0) / weight)) if weight else 0.0
    scale = float(np.sqrt(np.mean(residual**2)))
    return Loop(rms, rms / scale if scale > 0.0 else 0.0)


def model_residual(problem: RegressionProblem, selection: Selection) -> np.ndarray:
    """Measured minus fitted restoring force (N) on every row of ``problem``, shape (n,)."""
    coefficients = np.array([selection.forced[n] for n in problem.forced_names]
                            + [selection.coefficients[n] for n in problem.names])
    all_rows = np.arange(problem.y.size)
    return problem.y - problem.design(range(problem.n_candidates), all_rows) @ coefficients


def compare(record: ModalRecord, states: ModalStates, problem: RegressionProblem,
            selection: Selection, simulated: np.ndarray | None, freq_hz: float) -> Comparison:
    """The model against the measurement on the fitted window (part 1 of the diagnosis).

    Parameters
    ----------
    record : ModalRecord
        The appropriated burst.
    states : ModalStates
        Its modal states and fitted window, from :func:`nlrdm.nonlinear.states.modal_states`.
    problem : RegressionProblem
        The regression of the model's terms on the fitted window.
    selection : Selection
        The model's coefficients on ``problem``.
    simulated : ndarray, shape (N,) or None
        Simulated displacement (m) on the whole record, None if the model diverged.
    freq_hz : float
        The mode's linear frequency (Hz): sets the envelope and the window length.

    Returns
    -------
    Comparison
    """
    rows = np.flatnonzero(states.window)
    r = record.mode - 1
    t = record.t[rows]
    residual = model_residual(problem, selection)
    dt = record.dt
    phase = force_phases(record.force[:, r], dt, freq_hz)[rows]
    length = max(8, int(round(WINDOW_PERIODS / (freq_hz * dt))))
    p, v = states.p[rows, r], states.v[rows, r]
    return Comparison(
        mode=record.mode, t=t, p=p, v=v, simulated=None if simulated is None else simulated[rows],
        restoring=problem.y, residual=residual, phase=phase,
        windows=_worst_windows(t, residual, phase, float(np.std(problem.y)), length),
        by_amplitude=binned_rms(p, residual), by_velocity=binned_rms(v, residual),
        loop=residual_loop(p, v, residual))
