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
    force : array_like, shape (N,)
        Modal force of the mode (N) at the output samples.
    p_inputs, v_inputs : array_like, shape (N, R)
        Measured modal displacements (m) and velocities (m/s) of all modes; the simulated
        mode's column gives only the initial state.
    dt : float
        Output sample interval (s).
    substeps : int
        RK4 steps per output sample.
    bound : float
        Largest admissible ``|p|`` or ``|v|``.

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
    force : array_like, shape (N, R)
        Modal forces (N) at the output instants.
    dt : float
        Output sampling interval (s).
    p0, v0 : array_like, shape (R,), optional
        Initial modal displacements (m) and velocities (m/s); zero by default.
    substeps : int
        Fixed RK4 steps per output sample.
    bound : float
        Largest admissible ``|p|`` (m) or ``|v|`` (m/s): beyond it the response has diverged.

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
