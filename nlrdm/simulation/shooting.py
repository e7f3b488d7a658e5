"""Windowed (multiple-shooting) simulation error of modal equations (DESIGN.md, Scores).

The fitted part of a record is cut into contiguous windows a few cycles long. In each window the
equation ``m a + c v + k p + sum_j A_j term_j(p, v) = f`` (one row of Eq. 15) is integrated by
the compiled RK4 of :mod:`nlrdm.simulation.rk4`, started from the measured state at the window's
first sample (a ``slip`` factor's slider where the measured history left it), with the other
modes' measured responses as inputs. The squared differences from
the measured displacement are summed over the validation samples of every window.

A window only has a few cycles to drift in, so a stiffness error of a fraction of a percent does
not grow into a quarter-period phase shift as it does over a 20 s chirp integrated from rest; the
exact equation then scores close to what the measurement noise alone gives.

Many candidate models of one equation are integrated in one parallel loop over (model, window).
A model that leaves ``bound`` in any window is flagged and scores ``inf`` (never NaN).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike

from nlrdm.errors import OptionError
from nlrdm.metrics import nmse_from_sse
from nlrdm.model.terms import TermCode, slider_positions
from nlrdm.simulation.rk4 import _equation_inputs, _equation_rk4, _positive, flat_codes
from nlrdm.simulation.stepping import OK

DEFAULT_CYCLES = 3.0
"""Window length in cycles of the mode's frequency (``--select simulation`` and the reports)."""


@dataclass(frozen=True)
class ShootingWindows:
    """Contiguous simulation windows over the samples of a record (or of records end to end).

    Parameters
    ----------
    start : ndarray of int, shape (n_windows,)
        Index of each window's first sample (where it takes the measured state).
    end : ndarray of int, shape (n_windows,)
        One past each window's last sample; a window never crosses the end of its record.
    scored : ndarray of bool, shape (N,)
        Samples whose error counts (the validation samples inside the windows).
    """

    start: np.ndarray
    end: np.ndarray
    scored: np.ndarray

    @property
    def n_windows(self) -> int:
        """Number of windows."""
        return int(self.start.size)

    def covered(self) -> np.ndarray:
        """Samples inside a window, shape (N,) of bool."""
        inside = np.zeros_like(self.scored)
        for s0, s1 in zip(self.start, self.end):
            inside[s0:s1] = True
        return inside

    @classmethod
    def joined(cls, parts: Sequence[ShootingWindows]) -> ShootingWindows:
        """The windows of several records laid end to end, in the order given."""
        offsets = np.cumsum([0] + [w.scored.size for w in parts[:-1]])
        return cls(start=np.concatenate([w.start + o for w, o in zip(parts, offsets)]),
                   end=np.concatenate([w.end + o for w, o in zip(parts, offsets)]),
                   scored=np.concatenate([w.scored for w in parts]))


@dataclass(frozen=True)
class WindowedError:
    """Windowed simulation NMSE of one or many models.

    Parameters
    ----------
    nmse : ndarray, shape (n_models,)
        NMSE (%) over the scored samples of all windows; ``inf`` for a model that diverged.
    diverged : ndarray of bool, shape (n_models,)
    n_windows : int
        Number of windows integrated per model.
    """

    nmse: np.ndarray
    diverged: np.ndarray
    n_windows: int


def shooting_windows(n_samples: int, rows: np.ndarray, scored_rows: np.ndarray,
                     length: int) -> ShootingWindows:
    """Windows of ``length`` samples tiling ``rows[0] .. rows[-1]``, kept if they hold a scored row.

    Parameters
    ----------
    n_samples : int
        Samples N of the record.
    rows : ndarray of int
        The fitted samples, ascending (a contiguous window of the record).
    scored_rows : ndarray of int
        The validation samples (a subset of ``rows``).
    length : int
        Samples per window, at least 2.
    """
    if length < 2:
        raise OptionError(f"a shooting window needs at least 2 samples, got {length}")
    rows = np.asarray(rows)
    if rows.size < 2:
        raise OptionError(f"too few fitted samples for shooting windows: {rows.size}")
    scored = np.zeros(n_samples, dtype=bool)
    scored[np.asarray(scored_rows)] = True
    stop = int(rows[-1]) + 1
    starts = np.arange(int(rows[0]), stop - 1, length)
    counts = np.add.reduceat(scored[:stop].astype(np.int64), starts) if starts.size else starts
    kept = starts[counts > 0].astype(np.int64)
    return ShootingWindows(start=kept, end=np.minimum(kept + length, stop), scored=scored)


def window_length(freq_hz: float, dt: float, cycles: float = DEFAULT_CYCLES) -> int:
    """Samples in ``cycles`` periods of ``freq_hz`` at sample interval ``dt`` (s)."""
    if not (freq_hz > 0.0 and dt > 0.0 and cycles > 0.0):
        raise OptionError(f"need freq_hz, dt, cycles > 0, got {freq_hz}, {dt}, {cycles}")
    return max(2, int(round(cycles / (freq_hz * dt))))


@njit(cache=True, parallel=True)
def _windows_sse(mass, c, k, kind, state, power, param, start, factor_offset, term_offset,
                 coeffs, r, force, p_in, v_in, measured, weight, dt, substeps, bound, w_start,
                 w_end, anchors, sse):  # pragma: no cover - compiled
    """Squared error of model m in window w into ``sse[m, w]`` (``inf`` if it diverged).

    ``anchors[w]`` holds every factor's slider position at window w's first sample.
    """
    n_windows = w_start.size
    for job in prange(c.size * n_windows):
        m, w = job // n_windows, job % n_windows
        s0 = w_start[w]
        s1 = w_end[w]
        f0, f1 = factor_offset[m], factor_offset[m + 1]
        t0, t1 = term_offset[m], term_offset[m + 1]
        n = s1 - s0
        p_out, v_out, a_out = np.empty(n), np.empty(n), np.empty(n)
        status, _, _, _ = _equation_rk4(
            mass, c[m], k[m], kind[f0:f1], state[f0:f1], power[f0:f1], param[f0:f1],
            start[t0 + m:t1 + m + 1], coeffs[t0:t1], r, force[s0:s1], p_in[s0:s1], v_in[s0:s1],
            dt, substeps, bound, p_out, v_out, a_out, anchors[w, f0:f1])
        if status != OK:
            sse[m, w] = np.inf
            continue
        total = 0.0
        for i in range(n):
            if weight[s0 + i]:
                total += (measured[s0 + i] - p_out[i]) ** 2
        sse[m, w] = total


def windowed_errors(mass: float, c: ArrayLike, k: ArrayLike, code: TermCode, coeffs: ArrayLike,
                    mode: int, force: ArrayLike, p_inputs: ArrayLike, v_inputs: ArrayLike,
                    measured: ArrayLike, windows: ShootingWindows, dt: float,
                    substeps: int = 4, bound: float = 1e6) -> WindowedError:
    """Windowed simulation NMSE (%) of many candidate models of one modal equation.

    Parameters
    ----------
    mass : float
        Modal mass (kg).
    c, k : float or array_like, shape (n_models,)
        Damping (N s/m) and stiffness (N/m) of each model.
    code : TermCode
        The candidate terms, from :func:`nlrdm.model.terms.encode`.
    coeffs : array_like, shape (n_models, n_terms)
        Term coefficients (left-hand-side sign); zeros for terms a model lacks.
    mode : int
        The simulated mode, from 1.
    force : array_like, shape (N,)
        Modal force of the mode (N).
    p_inputs, v_inputs : array_like, shape (N, R)
        Measured modal displacements (m) and velocities (m/s): the other modes' columns are
        inputs, the simulated mode's column gives each window's initial state.
    measured : array_like, shape (N,)
        Measured displacement (m) of the mode that the simulation is compared with.
    windows : ShootingWindows
        From :func:`shooting_windows`.
    dt : float
        Sample interval (s).
    substeps : int
        RK4 steps per sample.
    bound : float
        Largest admissible ``|p|`` or ``|v|``.

    Returns
    -------
    WindowedError
    """
    force, p_in, v_in, r = _equation_inputs(force, p_inputs, v_inputs, mode, dt, substeps)
    mass = float(_positive(np.array([mass], dtype=float), "mass")[0])
    coeffs = np.atleast_2d(np.asarray(coeffs, dtype=float))
    if coeffs.shape[1] != code.n_terms or not np.all(np.isfinite(coeffs)):
        raise OptionError(f"coeffs must be finite with {code.n_terms} columns, got {coeffs.shape}")
    measured = np.ascontiguousarray(measured, dtype=float)
    if measured.shape != force.shape or windows.scored.shape != force.shape:
        raise OptionError(f"measured and the windows must have {force.size} samples")
    n_models = coeffs.shape[0]
    c, k = (np.broadcast_to(np.asarray(x, dtype=float), (n_models,)).copy() for x in (c, k))
    flat, factor_offset, term_offset = flat_codes(code, coeffs)
    sse = np.zeros((n_models, windows.n_windows))
    _windows_sse(mass, c, k, *flat, factor_offset, term_offset, coeffs[coeffs != 0.0], r, force,
                 p_in, v_in, measured, windows.scored, dt, substeps, bound, windows.start,
                 windows.end, slider_positions(flat[0], flat[1], flat[3], p_in, windows.start), sse)
    return WindowedError(nmse=nmse_from_sse(sse.sum(axis=1), _scored_measurement(measured, windows)),
                         diverged=~np.isfinite(sse).all(axis=1), n_windows=windows.n_windows)


def _scored_measurement(measured: np.ndarray, windows: ShootingWindows) -> np.ndarray:
    """The measured values that the windows score: validation samples inside a window."""
    return measured[windows.covered() & windows.scored]
