"""Time integration of physical finite-element models with nonlinear springs, compiled.

:func:`integrate_physical` solves ``M x'' + C x' + K x + g(x) = F(t)`` by Newmark's average
acceleration rule (unconditionally stable, so the kHz modes of a finite-element beam do not
limit the step), with Newton iterations on the few nonlinear springs. The linear effective
matrix is inverted once; each step reduces the nonlinear solve to the springs' own coordinates
(Woodbury), so a step costs one matrix-vector product (the inverse times mass and damping,
stacked) however many Newton iterations run, and allocates nothing.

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
def _small_solve(jac, rhs, out):  # pragma: no cover - compiled
    """``out = jac^-1 rhs`` for a small dense ``jac`` (n, n), by Gaussian elimination with
    partial pivoting; ``jac`` and ``rhs`` are overwritten. No allocation: it runs at every
    Newton iteration of every step."""
    n = rhs.size
    for col in range(n):
        pivot = col
        for i in range(col + 1, n):
            if abs(jac[i, col]) > abs(jac[pivot, col]):
                pivot = i
        if pivot != col:
            for j in range(n):
                jac[col, j], jac[pivot, j] = jac[pivot, j], jac[col, j]
            rhs[col], rhs[pivot] = rhs[pivot], rhs[col]
        for i in range(col + 1, n):
            factor = jac[i, col] / jac[col, col]
            for j in range(col, n):
                jac[i, j] -= factor * jac[col, j]
            rhs[i] -= factor * rhs[col]
    for i in range(n - 1, -1, -1):
        total = rhs[i]
        for j in range(i + 1, n):
            total -= jac[i, j] * out[j]
        out[i] = total / jac[i, i]


@njit(cache=True)
def _spring_force(coeffs, d, g):  # pragma: no cover - compiled
    """``g[i] = c0 + c1 d + c2 d^2 + c3 d^3`` of each spring, into ``g``."""
    for i in range(d.size):
        g[i] = coeffs[i, 0] + d[i] * (coeffs[i, 1] + d[i] * (coeffs[i, 2] + d[i] * coeffs[i, 3]))


@njit(cache=True)
def _spring_solve(s, coeffs, b, d, g, work):  # pragma: no cover - compiled
    """Newton on ``d + s g(d) = b`` (the step in spring coordinates) from ``d``, in place: ``d``
    and ``g = g(d)`` on return; True if it converged. ``work`` (n + 3, n) is scratch."""
    n = b.size
    jac, residual, step, slope = work[:n], work[n], work[n + 1], work[n + 2]
    for _ in range(_NEWTON_ITERATIONS):
        _spring_force(coeffs, d, g)
        for i in range(n):
            slope[i] = coeffs[i, 1] + d[i] * (2.0 * coeffs[i, 2] + 3.0 * coeffs[i, 3] * d[i])
        for i in range(n):
            total = d[i] - b[i]
            for j in range(n):
                total += s[i, j] * g[j]
                jac[i, j] = s[i, j] * slope[j] + (1.0 if i == j else 0.0)
            residual[i] = total
        _small_solve(jac, residual, step)
        biggest_step, scale = 0.0, 0.0
        for i in range(n):
            d[i] -= step[i]
            biggest_step = max(biggest_step, abs(step[i]))
            scale = max(scale, abs(d[i]), abs(b[i]))
        if biggest_step <= 1e-13 * scale or scale == 0.0:
            _spring_force(coeffs, d, g)
            return True
    return False


@njit(cache=True)
def _newmark(M, C, k_inv, direction, coeffs, z, s, force, h, substeps, x, v, a, bound,
             x_out, v_out, a_out):  # pragma: no cover - compiled
    """Newmark (gamma = 1/2, beta = 1/4) steps; return (status, output index, max |x|).

    Each step solves ``(K + 2 C / h + 4 M / h^2) y = f + M (4 x / h^2 + 4 v / h + a)
    + C (2 x / h + v)`` as ``y = k_inv f + (k_inv M) u_M + (k_inv C) u_C`` with the two
    products stacked into one matrix (one matrix-vector product a step, ``k_inv f`` for every
    sample in one product beforehand), then corrects ``y`` for the springs (Woodbury). Every
    buffer is allocated once.
    """
    n_out, n_dof = force.shape
    n_springs = direction.shape[0]
    k_force = force @ k_inv.T
    stacked = np.empty((n_dof, 2 * n_dof))
    stacked[:, :n_dof] = k_inv @ M
    stacked[:, n_dof:] = k_inv @ C
    u, y = np.empty(2 * n_dof), np.empty(n_dof)
    d, b, g, dv = np.empty(n_springs), np.empty(n_springs), np.empty(n_springs), np.empty(n_springs)
    work = np.empty((n_springs + 3, n_springs))
    x, v, a = x.copy(), v.copy(), a.copy()
    x_out[0] = x
    v_out[0] = v
    a_out[0] = a
    np.dot(direction, x, d)
    for n in range(n_out - 1):
        for j in range(substeps):
            w = (j + 1.0) / substeps
            for i in range(n_dof):
                u[i] = (4.0 / h**2) * x[i] + (4.0 / h) * v[i] + a[i]
                u[n_dof + i] = (2.0 / h) * x[i] + v[i]
            np.dot(stacked, u, y)
            for i in range(n_dof):
                y[i] += (1.0 - w) * k_force[n, i] + w * k_force[n + 1, i]
            if n_springs > 0:
                np.dot(direction, v, dv)
                for i in range(n_springs):
                    d[i] += h * dv[i]
                np.dot(direction, y, b)
                if not _spring_solve(s, coeffs, b, d, g, work):
                    return _NO_CONVERGENCE, n + 1, np.max(np.abs(x))
                for i in range(n_dof):
                    for q in range(n_springs):
                        y[i] -= z[i, q] * g[q]
            for i in range(n_dof):
                a[i] = (4.0 / h**2) * (y[i] - x[i] - h * v[i]) - a[i]
                v[i] = (2.0 / h) * (y[i] - x[i]) - v[i]
                x[i] = y[i]
        amplitude = np.max(np.abs(x))
        if not (amplitude <= bound and np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
            return DIVERGED, n + 1, amplitude
        x_out[n + 1] = x
        v_out[n + 1] = v
        a_out[n + 1] = a
    return OK, n_out - 1, 0.0
