"""Simulating identified models: one modal equation under measured inputs, or a whole extended
modal model (Eq. 15) under modal forces. Thin wrappers over the compiled RK4 of
:mod:`nlrdm.simulation.rk4`, taking the model objects and keyword-only options.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from nlrdm.errors import OptionError
from nlrdm.model.equation import ExtendedModalModel, ModalEquation
from nlrdm.simulation.rk4 import ModalResponse, simulate_equation, simulate_modal


def simulate_mode(equation: ModalEquation, force: ArrayLike, p_inputs: ArrayLike,
                  v_inputs: ArrayLike, dt: float, *, substeps: int = 4,
                  bound: float = 1e6) -> ModalResponse:
    """Integrate one modal equation, the other modes' measured responses as inputs.

    Parameters
    ----------
    equation : ModalEquation
        The equation of mode ``equation.mode``.
    force, p_inputs, v_inputs, dt, substeps, bound
        As :func:`~nlrdm.simulation.rk4.simulate_equation`: the mode's force (N,), every mode's
        measured displacements and velocities (N, R), the sample interval (s), RK4 steps per
        sample, and the largest admissible ``|p|`` or ``|v|``.

    Returns
    -------
    ModalResponse
        ``p``, ``v``, ``a`` of the simulated mode, each (N,).

    Raises
    ------
    IntegrationError
        If the response diverges (time, amplitude and the largest terms there).
    """
    names = list(equation.terms)
    return simulate_equation(equation.mass, equation.c, equation.k, equation.code,
                             np.array([equation.terms[n] for n in names]), equation.mode, force,
                             p_inputs, v_inputs, dt, substeps=substeps, bound=bound, names=names)


def simulate_model(model: ExtendedModalModel, force: ArrayLike, dt: float, *,
                   p0: ArrayLike | None = None, v0: ArrayLike | None = None, substeps: int = 4,
                   bound: float = 1e6) -> ModalResponse:
    """Integrate the coupled equations of an extended modal model under modal forces.

    Parameters
    ----------
    model : ExtendedModalModel
    force, dt, p0, v0, substeps, bound
        As :func:`~nlrdm.simulation.rk4.simulate_modal`: modal forces (N, R), the sample interval
        (s), the initial state (zero by default), RK4 steps per sample, the divergence bound.

    Returns
    -------
    ModalResponse
        ``p``, ``v``, ``a``, each (N, R).

    Raises
    ------
    IntegrationError
        When the response diverges (time, amplitude and the driving terms in the message).
    """
    force = np.asarray(force, dtype=float)
    if force.ndim != 2 or force.shape[1] != model.n_modes:
        raise OptionError(f"modal force must have shape (N, {model.n_modes}), got {force.shape}")
    eqs = model.equations
    return simulate_modal(np.array([eq.mass for eq in eqs]), np.array([eq.c for eq in eqs]),
                          np.array([eq.k for eq in eqs]), model.code, model.coefficient_matrix(),
                          force, dt, p0=p0, v0=v0, substeps=substeps, bound=bound,
                          names=model.term_names())
