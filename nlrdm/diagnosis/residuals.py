"""Where an identified modal equation fails: its residual over time, in windows and in bins.

The residual of Eq. 10 (measured minus fitted restoring force) on the fitted window, with the
worst windows classified by the force envelope (ramp-up, steady, decay) and the RMS residual
binned against amplitude and velocity (:func:`compare`). Which effect is missing is asked of
these residuals by :mod:`nlrdm.diagnosis.suspects`.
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
    coefficients = np.array([selection.forced[n] for n in problem.forced_names]
                            + [selection.coefficients[n] for n in problem.names])
    all_rows = np.arange(problem.y.size)
    residual = problem.y - problem.design(range(problem.n_candidates), all_rows) @ coefficients
    dt = record.dt
    phase = force_phases(record.force[:, r], dt, freq_hz)[rows]
    length = max(8, int(round(WINDOW_PERIODS / (freq_hz * dt))))
    p, v = states.p[rows, r], states.v[rows, r]
    return Comparison(
        mode=record.mode, t=t, p=p, v=v, simulated=None if simulated is None else simulated[rows],
        restoring=problem.y, residual=residual, phase=phase,
        windows=_worst_windows(t, residual, phase, float(np.std(problem.y)), length),
        by_amplitude=binned_rms(p, residual), by_velocity=binned_rms(v, residual))
