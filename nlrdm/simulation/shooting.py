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
from nlrdm.model.terms import KINDS, TermCode, slider_positions
from nlrdm.simulation.rk4 import _equation_rk4, equation_inputs, flat_codes
from nlrdm.simulation.stepping import OK

DEFAULT_CYCLES = 3.0
"""Window length in cycles of the mode's frequency (``--select simulation`` and the reports)."""

INPUT_PRIOR = 1e-2
"""Prior weight on the other modes' offsets (see ``_gauss_newton``)."""

WINDOW_SUBSTEPS = 2
"""RK4 steps per sample in a window. A window spans a few cycles, so the truncation error has no
time to grow: on every path of the comparison's datasets (replica and wing, modes 1-3) two steps
give the windowed NMSE of eight within 0.1 % (relative), half the cost of four."""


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
    offsets : ndarray, shape (n_models, n_windows, R)
        Static offset (m) of each mode estimated in each window (zeros where none is).
    """

    nmse: np.ndarray
    diverged: np.ndarray
    n_windows: int
    offsets: np.ndarray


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


@njit(cache=True)
def _window_run(mass, c, k, kind, state, power, param, start, coeffs, r, force, p_win, v_win, dt,
                substeps, bound, shift, p_out, anchor):  # pragma: no cover - compiled
    """One window's run, the offsets ``shift`` (R,) added to the measured displacements; status.

    ``shift[r]`` moves the initial state of the simulated mode, ``shift[j]`` the input ``p_j``.
    """
    n, n_modes = p_win.shape
    shifted = p_win.copy()
    for j in range(n_modes):
        if j == r:
            shifted[0, j] += shift[j]
        elif shift[j] != 0.0:
            for i in range(n):
                shifted[i, j] += shift[j]
    v_out, a_out = np.empty(n), np.empty(n)
    status, _, _, _ = _equation_rk4(mass, c, k, kind, state, power, param, start, coeffs, r,
                                    force, shifted, v_win, dt, substeps, bound, p_out, v_out, a_out,
                                    anchor)
    return status


@njit(cache=True, parallel=True)
def _windows_sse(mass, c, k, kind, state, power, param, start, factor_offset, term_offset,
                 coeffs, r, force, p_in, v_in, measured, weight, dt, substeps, bound, w_start,
                 w_end, anchors, free_all, free_offset, prior, sse,
                 offsets):  # pragma: no cover - compiled
    """Squared error of model m in window w into ``sse[m, w]`` (``inf`` if it diverged).

    ``anchors[w]`` holds every factor's slider position at window w's first sample.
    ``free_all[free_offset[m]:free_offset[m + 1]]`` lists the modes whose static offset is
    estimated for model m in each window (see :func:`windowed_errors`; its first is ``r``):
    Gauss-Newton steps from zero, the sensitivities by one run per offset; the error is the
    smallest of the runs at zero, at the own offset's step and at the joint step (each compared
    less its own mode's offset).
    """
    n_windows, n_modes = w_start.size, p_in.shape[1]
    for job in prange(c.size * n_windows):
        m, w = job // n_windows, job % n_windows
        free = free_all[free_offset[m]:free_offset[m + 1]]
        q = free.size
        s0 = w_start[w]
        s1 = w_end[w]
        f0, f1 = factor_offset[m], factor_offset[m + 1]
        t0, t1 = term_offset[m], term_offset[m + 1]
        kd, st, pw, pa = kind[f0:f1], state[f0:f1], power[f0:f1], param[f0:f1]
        sm, cm, fw = start[t0 + m:t1 + m + 1], coeffs[t0:t1], force[s0:s1]
        pwin, vwin, y, wt = p_in[s0:s1], v_in[s0:s1], measured[s0:s1], weight[s0:s1]
        anchor = anchors[w, f0:f1]
        n = s1 - s0
        shift = np.zeros(n_modes)
        p_out = np.empty(n)
        ok = _window_run(mass, c[m], k[m], kd, st, pw, pa, sm, cm, r, fw, pwin, vwin, dt,
                         substeps, bound, shift, p_out, anchor) == OK
        base = _weighted_sse(y, p_out, 0.0, wt) if ok else np.inf
        if ok and q > 0:
            sens = np.empty((n, q))
            p_step = np.empty(n)
            for a in range(q):
                j = free[a]
                delta = 1e-3 * max(np.max(np.abs(pwin[:, j])), 1e-12)
                shift[j] = delta
                ok = ok and _window_run(mass, c[m], k[m], kd, st, pw, pa, sm, cm, r, fw, pwin,
                                        vwin, dt, substeps, bound, shift, p_step, anchor) == OK
                shift[j] = 0.0
                for i in range(n):
                    sens[i, a] = (p_step[i] - p_out[i]) / delta - (1.0 if j == r else 0.0)
            # two candidate steps, the own offset alone and all offsets jointly: the joint
            # linearisation can be poor where an input mode barely moves; the best run is kept
            for joint in (False, True):
                if not ok or (joint and q == 1):
                    break
                step = _gauss_newton(y - p_out, sens[:, :q if joint else 1], wt, free, r, prior)
                trial = np.zeros(n_modes)
                for a in range(step.size):
                    trial[free[a]] = step[a]
                p_try = np.empty(n)
                if _window_run(mass, c[m], k[m], kd, st, pw, pa, sm, cm, r, fw, pwin, vwin, dt,
                               substeps, bound, trial, p_try, anchor) == OK:
                    shifted = _weighted_sse(y, p_try, trial[r], wt)
                    if shifted < base:
                        base = shifted
                        for j in range(n_modes):
                            offsets[m, w, j] = trial[j]
        sse[m, w] = base


@njit(cache=True)
def _weighted_sse(y, p_out, own_offset, weight):  # pragma: no cover - compiled
    total = 0.0
    for i in range(y.size):
        if weight[i]:
            total += (y[i] - p_out[i] + own_offset) ** 2
    return total


@njit(cache=True)
def _gauss_newton(residual, sens, weight, free, r, prior):  # pragma: no cover - compiled
    """Least-squares step ``o`` of ``residual ~ sens @ o`` on the weighted rows (q,).

    An input offset ``o_j`` is damped as if it cost a residual of ``prior * o_j`` at every
    row: an offset that changes the simulation by less than that is not worth estimating (it
    would fit unmodelled dynamics, not a static offset). A tiny ridge keeps ``o_r`` defined.
    """
    q = sens.shape[1]
    normal, rhs = np.zeros((q, q)), np.zeros(q)
    for i in range(residual.size):
        if weight[i]:
            for a in range(q):
                rhs[a] += sens[i, a] * residual[i]
                for b in range(q):
                    normal[a, b] += sens[i, a] * sens[i, b]
    rows = 0.0
    for i in range(residual.size):
        rows += 1.0 if weight[i] else 0.0
    ridge = 1e-10 * max(np.trace(normal), 1e-300)
    for a in range(q):
        normal[a, a] += ridge if free[a] == r else rows * prior**2
    return np.linalg.solve(normal, rhs)


def windowed_errors(mass: float, c: ArrayLike, k: ArrayLike, code: TermCode, coeffs: ArrayLike,
                    mode: int, force: ArrayLike, p_inputs: ArrayLike, v_inputs: ArrayLike,
                    measured: ArrayLike, windows: ShootingWindows, dt: float,
                    substeps: int = WINDOW_SUBSTEPS, bound: float = 1e6, offset: bool = True,
                    prior: float = INPUT_PRIOR) -> WindowedError:
    """Windowed simulation NMSE (%) of many candidate models of one modal equation.

    With ``offset`` (the default) each window carries nuisance parameters: the static offsets
    ``o_j`` that the band-limited measurement lacks. A quadratic stiffness holds the mean of each
    ``p_j`` off zero (by ``-A <p^2> / k`` for one mode); accelerometers do not see it and the
    integration band removes it from ``measured``, from the initial state and from the other
    modes' inputs. The window is integrated from ``p_r + o_r`` with inputs ``p_j + o_j`` (a
    state consistent with the offsets) and its simulation less ``o_r`` is compared with
    ``measured``: like with like. The offsets are those of the simulated mode and of every mode a
    term takes a displacement of (:func:`offset_modes`), found by one Gauss-Newton step from zero
    (exact for a linear equation); the error is that of a last run at the estimate. Noise-free
    data that hold no offset give ``o = 0`` and the same error as without the estimate.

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
    offset : bool
        Estimate each window's static offset (above); False: start from the measured state.

    Returns
    -------
    WindowedError
    """
    mass, force, p_in, v_in, r = equation_inputs(mass, force, p_inputs, v_inputs, mode, dt, substeps)
    coeffs = np.atleast_2d(np.asarray(coeffs, dtype=float))
    if coeffs.shape[1] != code.n_terms or not np.all(np.isfinite(coeffs)):
        raise OptionError(f"coeffs must be finite with {code.n_terms} columns, got {coeffs.shape}")
    measured = np.ascontiguousarray(measured, dtype=float)
    if measured.shape != force.shape or windows.scored.shape != force.shape:
        raise OptionError(f"measured and the windows must have {force.size} samples")
    n_models = coeffs.shape[0]
    c, k = (np.broadcast_to(np.asarray(x, dtype=float), (n_models,)).copy() for x in (c, k))
    flat, factor_offset, term_offset = flat_codes(code, coeffs)
    free, free_offset = (_models_offset_modes(code, coeffs, r, p_in.shape[1]) if offset else
                         (np.zeros(0, dtype=np.int64), np.zeros(n_models + 1, dtype=np.int64)))
    sse = np.zeros((n_models, windows.n_windows))
    offsets = np.zeros((n_models, windows.n_windows, p_in.shape[1]))
    _windows_sse(mass, c, k, *flat, factor_offset, term_offset, coeffs[coeffs != 0.0], r, force,
                 p_in, v_in, measured, windows.scored, dt, substeps, bound, windows.start,
                 windows.end, slider_positions(flat[0], flat[1], flat[3], p_in, windows.start),
                 free, free_offset, prior, sse, offsets)
    return WindowedError(nmse=nmse_from_sse(sse.sum(axis=1), _scored_measurement(measured, windows)),
                         diverged=~np.isfinite(sse).all(axis=1), n_windows=windows.n_windows,
                         offsets=offsets)


def offset_modes(code: TermCode, r: int, n_modes: int,
                 active: np.ndarray | None = None) -> np.ndarray:
    """0-based modes whose offset a window estimates: ``r``, and each mode a term takes ``p`` of.

    A velocity factor does not see a static offset; a displacement factor (``p``, ``|p|``, a
    gap) of another mode does, through the input the simulation is driven with. ``active``
    (n_terms,) of bool: only those terms count (one model's nonzero coefficients).
    """
    rows = np.arange(code.kind.size)
    if active is not None:
        rows = rows[np.repeat(np.asarray(active, dtype=bool), np.diff(code.start))]
    seen = {int(code.state[i]) for i in rows if KINDS[code.kind[i]] in ("p", "absp", "gap")}
    return np.array([r] + sorted(seen - {r}), dtype=np.int64)


def _models_offset_modes(code: TermCode, coeffs: np.ndarray, r: int, n_modes: int
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Each model's :func:`offset_modes` (of its nonzero terms), concatenated, and the offsets
    of model m's ``[free_offset[m], free_offset[m + 1])``.

    A mode no term of a model reads has an exactly zero sensitivity column, so leaving it out
    gives the same step and error at a run less per window and mode.
    """
    parts = [offset_modes(code, r, n_modes, row != 0.0) for row in coeffs]
    bounds = np.concatenate([[0], np.cumsum([part.size for part in parts])]).astype(np.int64)
    return np.concatenate(parts), bounds


def _scored_measurement(measured: np.ndarray, windows: ShootingWindows) -> np.ndarray:
    """The measured values that the windows score: validation samples inside a window."""
    return measured[windows.covered() & windows.scored]
