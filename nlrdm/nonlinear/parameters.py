"""The free parameter of an effect (friction smoothing velocity, freeplay gap), estimated on data.

One estimator for the pipeline and the diagnosis: a log grid of candidate values scaled to the
record's own states (:func:`~nlrdm.nonlinear.library.candidate_parameters`), then a bounded
refinement between the best value's neighbours.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize_scalar

from nlrdm.nonlinear.library import candidate_parameters
from nlrdm.nonlinear.states import ModalStates

REFINE_XATOL = 0.03
"""Refinement stops when the log-parameter bracket is this narrow (3 % in the parameter)."""


def parameter_grid(name: str, states: ModalStates, mode: int) -> np.ndarray:
    """Candidate values of effect ``name``'s parameter on the fitted window of ``mode``'s states."""
    r, w = mode - 1, states.window
    return candidate_parameters(name, states.p[w, r], states.v[w, r])


def estimate_parameter(name: str, states: ModalStates, mode: int,
                       score: Callable[[float], float]) -> tuple[float, float]:
    """The value of effect ``name``'s parameter that minimises ``score``, and that score.

    Parameters
    ----------
    name : str
        Effect with a free parameter (``coulomb_friction``, ``freeplay``).
    states : ModalStates
        The record's modal states; the grid is scaled to the mode's fitted window.
    mode : int
        The appropriated mode (from 1).
    score : callable
        ``score(value) -> validation NMSE (%)`` of the model with the effect at that value
        (``inf`` where it cannot be fitted).

    Returns
    -------
    value, best : float
        The parameter and its score.
    """
    grid = parameter_grid(name, states, mode)
    scores = np.array([score(float(g)) for g in grid])
    best = int(np.argmin(scores))
    lo, hi = np.log(grid[max(best - 1, 0)]), np.log(grid[min(best + 1, grid.size - 1)])
    refined = minimize_scalar(lambda x: score(float(np.exp(x))), bounds=(lo, hi), method="bounded",
                              options={"xatol": REFINE_XATOL})
    if refined.fun < scores[best]:
        return float(np.exp(refined.x)), float(refined.fun)
    return float(grid[best]), float(scores[best])
