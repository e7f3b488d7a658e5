"""Time integration of physical finite-element models with nonlinear springs, compiled.

:func:`integrate_physical` solves ``M x'' + C x' + K x + g(x) = F(t)`` by Newmark's average
acceleration rule (unconditionally stable, so the kHz modes of a finite-element beam do not
limit the step), with Newton iterations on the few nonlinear springs. The linear effective
matrix is inverted once; each step reduces the nonlinear solve to the springs' own coordinates
(Woodbury), so a step costs one matrix-vector product per term of the right-hand side however
many Newton iterations run.

Forces are given at the output samples and interpolated linearly within a step. A response
that becomes non-finite or exceeds ``bound`` raises :class:`~nlrdm.errors.IntegrationError`
with the time; no NaN is ever returned. Identified modal equations are integrated by
:mod:`nlrdm.simulate`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from nlrdm.errors import IntegrationError, OptionError
from nlrdm.simulation.stepping import DIVERGED, OK, finite_or_inf, initial_state, step_size

_NO_CONVERGENCE = 2
_NEWTON_ITERATIONS = 40


@dataclass(frozen=True)
class Springs:
    """Polynomial springs acting along directions of the physical coordinates (Eq. 11-12).

    Spring ``s`` stretches by ``d = direction[s] @ x`` (m or rad) and pushes back with
    ``g(d) = c0 + c1 d + c2 d^2 + c3 d^3`` (N or N m), ``coeffs[s] = (c0, c1, c2, c3)``; the
    generalised force on the coordinates is ``direction[s] * g(d)``.

    Attributes
    ----------
    direction : numpy.ndarray, shape (n_springs, n_dof)
    coeffs : numpy.ndarray, shape (n_springs, 4)
    """

    direction: np.ndarray
    coeffs: np.ndarray

    def __post_init__(self) -> None:
        direction = np.atleast_2d(np.asarray(self.direction, dtype=float))
        coeffs = np.atleast_2d(np.asarray(self.coeffs, dtype=float))
        if coeffs.shape != (direction.shape[0], 4):
            raise OptionError(f"spring coeffs must have shape ({direction.shape[0]}, 4), "
                              f"got {coeffs.shape}")
        if not (np.all(np.isfinite(direction)) and np.all(np.isfinite(coeffs))):
            raise OptionError("spring directions and coefficients must be finite")
        object.__setattr__(self, "direction", direction)
        object.__setattr__(self, "coeffs", coeffs)

    def force(self, x: np.ndarray) -> np.ndarray:
        """Generalised spring force ``sum_s direction[s] g_s(direction[s] @ x)``, shape of ``x``."""
        d = x @ self.direction.T
        g = self.coeffs[:, 0] + d * (self.coeffs[:, 1] + d * (self.coeffs[:, 2]
                                                              + d * self.coeffs[:, 3]))
        return g @ self.direction


@dataclass(frozen=True)
class PhysicalResponse:
    """Response of a physical model at the output samples.

    Attributes
    ----------
    x, v, a : numpy.ndarray, shape (N, n_dof)
        Displacement (m), velocity (m/s), acceleration (m/s^2) of each coordinate.
    """

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray


def integrate_physical(M: ArrayLike, C: ArrayLike, K: ArrayLike, force: ArrayLike, dt: float,
                       springs: Springs | None = None, x0: ArrayLike | None = None,
                       v0: ArrayLike | None = None, substeps: int = 1,
                       bound: float = 1e6) -> PhysicalResponse:
    """Integrate ``M x'' + C x' + K x + g(x) = F(t)`` with Newmark average acceleration.

    Unconditionally stable for linear systems (no step limit from stiff modes, no numerical
    damping), second-order accurate: the period of a mode of ``omega`` rad/s lengthens by about
    ``(omega h)^2 / 12`` with ``h = dt / substeps``. Newton iterations with the springs' tangent
    stiffness solve each step to round-off.

    Parameters
    ----------
    M, C, K : array_like, shape (n_dof, n_dof)
        Mass (kg), damping (N s/m) and stiffness (N/m) matrices. ``M`` must be invertible.
    force : array_like, shape (N, n_dof)
        Generalised force (N) at the output samples; linear in between.
    dt : float
        Output sample interval (s).
    springs : Springs, optional
        Nonlinear springs ``g(x)``; ``None`` for a linear model.
    x0, v0 : array_like, shape (n_dof,), optional
        Initial displacement (m) and velocity (m/s); default zero.
    substeps : int
        Integration steps per output sample.
    bound : float
        Largest admissible ``|x|`` (m); beyond it, or at a non-finite value, integration stops.

    Returns
    -------
    PhysicalResponse
        ``x``, ``v``, ``a`` at the output samples, each (N, n_dof).

    Raises
    ------
    IntegrationError
        On divergence or if Newton does not converge, with the time.
    """
    M, C, K = (np.ascontiguousarray(a, dtype=float) for a in (M, C, K))
    force = np.ascontiguousarray(force, dtype=float)
    n_dof = M.shape[0]
    if any(a.shape != (n_dof, n_dof) for a in (M, C, K)) or force.ndim != 2 \
            or force.shape[1] != n_dof:
        raise OptionError(f"M, C, K must be ({n_dof}, {n_dof}) and force (N, {n_dof}), got "
                          f"{C.shape}, {K.shape}, {force.shape}")
    h = step_size(dt, substeps)
    springs = Springs(np.zeros((0, n_dof)), np.zeros((0, 4))) if springs is None else springs
    if springs.direction.shape[1] != n_dof:
        raise OptionError(f"spring directions must have {n_dof} columns, got "
                          f"{springs.direction.shape[1]}")
    x0 = initial_state(x0, n_dof, "x0")
    v0 = initial_state(v0, n_dof, "v0")
    try:
        a0 = np.linalg.solve(M, force[0] - C @ v0 - K @ x0 - springs.force(x0))
        k_inv = np.linalg.inv(K + (2.0 / h) * C + (4.0 / h**2) * M)
    except np.linalg.LinAlgError:
        raise OptionError("M (or the Newmark effective stiffness) is singular") from None
    z = k_inv @ springs.direction.T
    s = springs.direction @ z
    out = [np.empty_like(force) for _ in range(3)]
    status, index, amplitude = _newmark(M, C, k_inv, springs.direction, springs.coeffs,
                                        np.ascontiguousarray(z), s, force, h, substeps,
                                        x0, v0, a0, bound, *out)
    if status != OK:
        amplitude = finite_or_inf(amplitude)
        what = "diverged" if status == DIVERGED else "Newton iterations did not converge"
        raise IntegrationError(f"physical integration {what} at t = {index * dt:.6g} s "
                               f"(max |x| = {amplitude:.3g} m)", time=index * dt,
                               amplitude=amplitude)
    return PhysicalResponse(*out)


@njit(cache=True)
def _spring_solve(s, coeffs, b, d):  # pragma: no cover - compiled
    """Newton on ``d + s g(d) = b`` (the step in spring coordinates); return g(d), ok."""
    n = b.size
    g = np.zeros(n)
    slope = np.empty(n)
    jac = np.empty((n, n))
    for _ in range(_NEWTON_ITERATIONS):
        for i in range(n):
            c0, c1, c2, c3 = coeffs[i, 0], coeffs[i, 1], coeffs[i, 2], coeffs[i, 3]
            g[i] = c0 + d[i] * (c1 + d[i] * (c2 + d[i] * c3))
            slope[i] = c1 + d[i] * (2.0 * c2 + 3.0 * c3 * d[i])
        residual = d + s @ g - b
        for i in range(n):
            for j in range(n):
                jac[i, j] = s[i, j] * slope[j] + (1.0 if i == j else 0.0)
        step = np.linalg.solve(jac, residual)
        d -= step
        scale = max(np.max(np.abs(d)), np.max(np.abs(b)))
        if np.max(np.abs(step)) <= 1e-13 * scale or scale == 0.0:
            for i in range(n):
                g[i] = coeffs[i, 0] + d[i] * (coeffs[i, 1] + d[i] * (coeffs[i, 2]
                                                                     + d[i] * coeffs[i, 3]))
            return g, True
    return g, False


@njit(cache=True)
def _newmark(M, C, k_inv, direction, coeffs, z, s, force, h, substeps, x, v, a, bound,
             x_out, v_out, a_out):  # pragma: no cover - compiled
    """Newmark (gamma = 1/2, beta = 1/4) steps; return (status, output index, max |x|)."""
    n_out, n_dof = force.shape
    x_out[0] = x
    v_out[0] = v
    a_out[0] = a
    d = direction @ x
    for n in range(n_out - 1):
        for j in range(substeps):
            w = (j + 1.0) / substeps
            f = (1.0 - w) * force[n] + w * force[n + 1]
            rhs = f + M @ ((4.0 / h**2) * x + (4.0 / h) * v + a) + C @ ((2.0 / h) * x + v)
            y = k_inv @ rhs
            x_new = y
            if direction.shape[0] > 0:
                d = d + h * (direction @ v)
                g, ok = _spring_solve(s, coeffs, direction @ y, d)
                if not ok:
                    return _NO_CONVERGENCE, n + 1, np.max(np.abs(x))
                x_new = y - z @ g
            a = (4.0 / h**2) * (x_new - x - h * v) - a
            v = (2.0 / h) * (x_new - x) - v
            x = x_new
        amplitude = np.max(np.abs(x))
        if not (amplitude <= bound and np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
            return DIVERGED, n + 1, amplitude
        x_out[n + 1] = x
        v_out[n + 1] = v
        a_out[n + 1] = a
    return OK, n_out - 1, 0.0
