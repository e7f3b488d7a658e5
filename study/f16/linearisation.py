"""What an identified modal equation means at a given amplitude: its equivalent linear frequency
and damping by the describing function (first-harmonic balance).

For ``p = X cos(theta)``, ``v = -omega X sin(theta)``, each term's force ``A g(p, v)`` is
replaced by the stiffness and damping that give the same first harmonic:
``k_eq = A / (pi X) * int g cos(theta) dtheta``, ``c_eq = -A / (pi omega X) * int g sin(theta)
dtheta`` over one cycle. The frequency ``omega`` is iterated to the equivalent one. Any term of
the catalog is handled numerically the same way (a cubic spring gives ``3/4 A X^2``, a Coulomb
force ``4 A / (pi omega X)`` of damping).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.model.equation import ModalEquation
from nlrdm.model.terms import evaluate, parse_term

N_THETA = 2048
"""Samples per cycle of the harmonic balance."""


@dataclass(frozen=True)
class Equivalent:
    """Equivalent linear mode of an equation at one amplitude.

    Parameters
    ----------
    amplitude : float
        Modal displacement amplitude X, m.
    frequency_hz, damping_ratio : float
        Equivalent undamped frequency (Hz) and damping ratio.
    stiffness, damping : dict of str to float
        Each term's equivalent stiffness (N/m) and damping (N s/m) at X.
    """

    amplitude: float
    frequency_hz: float
    damping_ratio: float
    stiffness: dict[str, float]
    damping: dict[str, float]

    def to_dict(self) -> dict:
        """JSON form."""
        return dict(self.__dict__)


def equivalent_linear(equation: ModalEquation, amplitude: float, iterations: int = 20) -> Equivalent:
    """The equivalent linear mode of `equation` at modal amplitude `amplitude` (m)."""
    omega = np.sqrt(max(equation.k, 1e-12) / equation.mass)
    for _ in range(iterations):
        stiffness, damping = _harmonic_balance(equation, amplitude, omega)
        k = equation.k + sum(stiffness.values())
        omega = np.sqrt(max(k, 1e-12) / equation.mass)
    c = equation.c + sum(damping.values())
    return Equivalent(amplitude=float(amplitude), frequency_hz=float(omega / (2 * np.pi)),
                      damping_ratio=float(c / (2 * np.sqrt(max(k, 1e-12) * equation.mass))),
                      stiffness=stiffness, damping=damping)


def _harmonic_balance(equation: ModalEquation, amplitude: float,
                      omega: float) -> tuple[dict[str, float], dict[str, float]]:
    theta = 2 * np.pi * np.arange(2 * N_THETA) / N_THETA  # two cycles: a history term settles
    p = np.zeros((theta.size, equation.mode))
    v = np.zeros_like(p)
    p[:, -1], v[:, -1] = amplitude * np.cos(theta), -omega * amplitude * np.sin(theta)
    stiffness, damping = {}, {}
    for name, coefficient in equation.terms.items():
        g = evaluate([parse_term(name)], p, v)[N_THETA:, 0]
        cycle = theta[N_THETA:]
        stiffness[name] = float(coefficient * 2 * np.mean(g * np.cos(cycle)) / amplitude)
        damping[name] = float(-coefficient * 2 * np.mean(g * np.sin(cycle)) / (omega * amplitude))
    return stiffness, damping
