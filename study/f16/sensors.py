"""Physical accelerations at the sensors simulated from the measured force and a modal model.

Every mode of the linear modal model is a single-degree-of-freedom equation driven by its modal
force ``f_r = phi_s,r F`` (one shaker, Eq. 3); one mode may be replaced by an identified modal
equation (Eq. 15), whose terms read the other modes' *simulated* responses. The sensors see
``y = sum_r phi_r a_r`` (Eq. 2 read backwards). Nothing measured at the sensors enters: this is
the benchmark's simulation from the test input alone, started from rest, and it is the one path
every method of the F-16 study is scored through (only the replaced equation differs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.errors import IntegrationError
from nlrdm.model.equation import ModalEquation
from nlrdm.simulation.models import simulate_mode

DIVERGED = np.inf
"""What a diverged simulation reports in place of accelerations (never NaN)."""


@dataclass(frozen=True)
class ModalBasis:
    """The linear modal model as the simulation needs it.

    Parameters
    ----------
    freq_hz, zeta, mass : ndarray, shape (R,)
        Undamped natural frequencies (Hz), damping ratios and modal masses (kg) of the modes.
    shapes : ndarray, shape (n_sensors, R)
        Shapes at the sensors, scaled as `mass`.
    shapes_at_shaker : ndarray, shape (R,)
        Shapes at the (single) shaker.
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    mass: np.ndarray
    shapes: np.ndarray
    shapes_at_shaker: np.ndarray

    @property
    def n_modes(self) -> int:
        """Number of modes R."""
        return int(self.freq_hz.size)

    def linear_equation(self, mode: int) -> ModalEquation:
        """The linear modal equation of `mode` (1-based)."""
        r = mode - 1
        return ModalEquation.linear(mode, float(self.freq_hz[r]), float(self.zeta[r]),
                                    float(self.mass[r]))

    def modal_force(self, force: np.ndarray) -> np.ndarray:
        """Modal forces (N, R), N, of a shaker force (N,) or (N, 1), N."""
        return np.reshape(force, (-1, 1)) * self.shapes_at_shaker[None, :]


@dataclass(frozen=True)
class SensorSimulation:
    """Simulated modal and physical responses of one record.

    Parameters
    ----------
    p, v, a : ndarray, shape (N, R)
        Modal displacements (m), velocities (m/s), accelerations (m/s²); ``inf`` if diverged.
    accel : ndarray, shape (N, n_sensors)
        Accelerations at the sensors, m/s²; ``inf`` throughout if the replaced equation diverged.
    diverged_at : float or None
        Time (s) at which the replaced equation diverged, None if it did not.
    """

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    accel: np.ndarray
    diverged_at: float | None


def simulate_sensors(basis: ModalBasis, force: np.ndarray, dt: float,
                     equation: ModalEquation | None = None) -> SensorSimulation:
    """Accelerations at the sensors under the measured force, from rest.

    Parameters
    ----------
    basis : ModalBasis
    force : ndarray, shape (N,) or (N, 1)
        Shaker force, N, sampled every `dt` s.
    dt : float
        Sample interval, s.
    equation : ModalEquation, optional
        Replaces the linear equation of mode ``equation.mode``; its terms read the other modes'
        simulated responses (the linear modes are integrated first).

    Returns
    -------
    SensorSimulation
    """
    f = basis.modal_force(force)
    n, modes = f.shape[0], range(1, basis.n_modes + 1)
    p, v, a = (np.zeros((n, basis.n_modes)) for _ in range(3))
    replaced = equation.mode if equation is not None else None
    for mode in modes:
        if mode != replaced:
            _store(p, v, a, mode, _run(basis.linear_equation(mode), f, p, v, dt))
    diverged_at = None
    if equation is not None:
        try:
            _store(p, v, a, replaced, _run(equation, f, p, v, dt))
        except IntegrationError as error:
            diverged_at = float(error.time)
            for array in (p, v, a):
                array[:, replaced - 1] = DIVERGED
    accel = a @ basis.shapes.T if diverged_at is None else np.full((n, basis.shapes.shape[0]),
                                                                   DIVERGED)
    return SensorSimulation(p=p, v=v, a=a, accel=accel, diverged_at=diverged_at)


def _run(equation: ModalEquation, f: np.ndarray, p: np.ndarray, v: np.ndarray, dt: float):
    r = equation.mode - 1
    rest_p, rest_v = p.copy(), v.copy()
    rest_p[:, r] = rest_v[:, r] = 0.0
    return simulate_mode(equation, f[:, r], rest_p, rest_v, dt)


def _store(p: np.ndarray, v: np.ndarray, a: np.ndarray, mode: int, response) -> None:
    p[:, mode - 1], v[:, mode - 1], a[:, mode - 1] = response.p, response.v, response.a
