"""The search's front (best model of each size) scored and chosen by windowed simulation error.

The exhaustive search (and branch and bound) holds the best model of every size by the equation
error. Each is refitted on the training samples and integrated over the validation windows of
:mod:`nlrdm.simulation.shooting` in one batch; the chosen model is the smallest whose windowed
simulation NMSE is within a tolerance of the best (the same tolerance rule as the equation
error's, :func:`nlrdm.nonlinear.selection.rules.choose_model`, on another score).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from nlrdm.model.terms import encode, parse_term
from nlrdm.nonlinear.regression import RegressionProblem
from nlrdm.nonlinear.selection.rules import SizeBest, choose_model
from nlrdm.simulation.shooting import ShootingWindows, WindowedError, windowed_errors

SIMULATION_TOLERANCE = (0.05, 1e-4)
"""Default (relative, absolute NMSE %) tolerance of the simulation rule: the equation rule's.

The absolute part keeps noise-free data, where every model of the true support or larger
simulates at round-off (~1e-7 %), from choosing among round-off differences. Not yet checked by
the known-sparse recovery experiment (which has no time series to integrate).
"""


@dataclass(frozen=True)
class ShootingData:
    """The measured arrays a windowed simulation of one modal equation needs.

    Parameters
    ----------
    mass : float
        Modal mass (kg) of the mode.
    mode : int
        The simulated mode, from 1.
    force : ndarray, shape (N,)
        Modal force (N) of the mode.
    p_inputs, v_inputs : ndarray, shape (N, R)
        Measured modal displacements (m) and velocities (m/s) of every mode.
    measured : ndarray, shape (N,)
        Measured displacement (m) of the mode, as the simulation is compared with it.
    windows : ShootingWindows
        Validation windows, in the record's sample indices.
    dt : float
        Sample interval (s).
    band_hz : (float, float)
        Band (Hz) of the measured states (:func:`nlrdm.nonlinear.states.measure_band`): a
        noise-free reference must be taken in the same band.
    """

    mass: float
    mode: int
    force: np.ndarray
    p_inputs: np.ndarray
    v_inputs: np.ndarray
    measured: np.ndarray
    windows: ShootingWindows
    dt: float
    band_hz: tuple[float, float]


def joined_data(parts: Sequence[ShootingData]) -> ShootingData:
    """Several records' shooting data laid end to end (windows never cross a record's end; the
    band is the first record's)."""
    first = parts[0]
    return ShootingData(mass=first.mass, mode=first.mode,
                        force=np.concatenate([d.force for d in parts]),
                        p_inputs=np.vstack([d.p_inputs for d in parts]),
                        v_inputs=np.vstack([d.v_inputs for d in parts]),
                        measured=np.concatenate([d.measured for d in parts]),
                        windows=ShootingWindows.joined([d.windows for d in parts]), dt=first.dt,
                        band_hz=first.band_hz)


def models_errors(data: ShootingData, names: Sequence[str], c: np.ndarray, k: np.ndarray,
                  coeffs: np.ndarray, offset: bool = True) -> WindowedError:
    """Windowed simulation NMSE of models given by ``c``, ``k`` (n_models,) and term coefficients.

    ``coeffs`` (n_models, len(names)) holds zeros for the terms a model lacks; ``offset``: each
    window's static offsets estimated (:func:`nlrdm.simulation.shooting.windowed_errors`).
    """
    code = encode([parse_term(name) for name in names])
    return windowed_errors(data.mass, c, k, code, coeffs, data.mode, data.force, data.p_inputs,
                           data.v_inputs, data.measured, data.windows, data.dt, offset=offset)


def front_errors(problem: RegressionProblem, front: Sequence[SizeBest],
                 data: ShootingData) -> WindowedError:
    """Windowed simulation NMSE of each model of ``front``, refitted on the training samples."""
    n_forced = len(problem.forced_names)
    c, k = np.empty(len(front)), np.empty(len(front))
    coeffs = np.zeros((len(front), problem.n_candidates))
    for i, best in enumerate(front):
        fitted = problem.fit(best.columns)
        c[i], k[i] = fitted[problem.forced_names.index("c")], fitted[problem.forced_names.index("k")]
        coeffs[i, list(best.columns)] = fitted[n_forced:]
    return models_errors(data, problem.names, c, k, coeffs)


def choose_by_simulation(problem: RegressionProblem, front: Sequence[SizeBest], data: ShootingData,
                         tolerance: tuple[float, float] = SIMULATION_TOLERANCE
                         ) -> tuple[SizeBest, WindowedError]:
    """The smallest model of ``front`` whose windowed simulation NMSE is within ``tolerance``.

    Returns the chosen model (with its equation-error NMSE) and the front's simulation errors.
    A front whose every model diverges falls back on the equation error's tolerance rule.
    """
    errors = front_errors(problem, front, data)
    if errors.diverged.all():
        return choose_model(tuple(front)), errors
    scored = tuple(replace(best, nmse=float(e)) for best, e in zip(front, errors.nmse))
    chosen = choose_model(scored, "tolerance", tolerance)
    return next(best for best in front if best.size == chosen.size), errors
