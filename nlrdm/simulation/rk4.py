"""Time integration of identified modal equations, compiled.

:func:`simulate_modal`, :func:`simulate_equation`, :func:`simulate_equations_batch` integrate
identified modal equations ``m a + c v + k p + sum_j A_j term_j(p, v) = f`` (Eq. 15) by fixed
step classical Runge-Kutta (RK4), the terms evaluated by :func:`nlrdm.model.terms.term_values`.
Physical finite-element models are integrated by :mod:`study.rigs.newmark`.

History-dependent ``slip`` factors (a Jenkins element's slider) carry their slider position
between steps: the four stages of a step read it as the step began, and it is committed at the
step's end (:func:`nlrdm.model.terms.commit_slip`); every slider starts at 0 (at rest), except
in a window started from the measured state (:mod:`nlrdm.simulation.shooting`), where it starts
where the measured history left it (:func:`nlrdm.model.terms.slider_positions`).

Forces are given at the output samples and interpolated linearly within a step. A response
that becomes non-finite or exceeds ``bound`` raises :class:`~nlrdm.errors.IntegrationError`
with the time (the batch reports flags instead); no NaN is ever returned.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike

from nlrdm.errors import IntegrationError, OptionError
from nlrdm.model.terms import SLIP_CODE, TermCode, commit_slip, term_values
from nlrdm.simulation.stepping import DIVERGED, OK, finite_or_inf, initial_state, step_size


@dataclass(frozen=True)
class ModalResponse:
    """Response of modal equations at the output samples.

    Attributes
    ----------
    p, v, a : numpy.ndarray
        Modal displacement, velocity and acceleration; shape (N, R) from
        :func:`simulate_modal`, (N,) for the one mode of :func:`simulate_equation`.
    """

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray


@dataclass(frozen=True)
class BatchResponse:
    """Simulated displacement of one modal equation for many candidate models.

    Attributes
    ----------
    p : numpy.ndarray, shape (n_models, N)
        Modal displacement; after a divergence it holds the last bounded value.
    diverged : numpy.ndarray of bool, shape (n_models,)
    diverged_time : numpy.ndarray, shape (n_models,)
        Time (s) of the divergence; ``inf`` for models that stayed bounded.
    """

    p: np.ndarray
    diverged: np.ndarray
    diverged_time: np.ndarray


# --- modal equations: RK4 --------------------------------------------------------------------


def _active_code(code: TermCode, keep: np.ndarray) -> tuple[np.ndarray, ...]:
    """The code arrays of the kept terms only (zero coefficients cost nothing to simulate)."""
    rows = [np.arange(code.start[j], code.start[j + 1]) for j in np.flatnonzero(keep)]
    rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
    lengths = np.diff(code.start)[keep]
    start = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    return (code.kind[rows], code.state[rows], code.power[rows], code.param[rows], start)


def flat_codes(code: TermCode, coeffs: np.ndarray) -> tuple[list[np.ndarray], np.ndarray,
                                                            np.ndarray]:
    """Each model's active terms (nonzero coefficients), concatenated, for the batch kernels.

    Model m's factors are ``[factor_offset[m], factor_offset[m + 1])`` of the flat arrays and its
    terms ``[term_offset[m], term_offset[m + 1])``; its ``start`` array is
    ``start[term_offset[m] + m : term_offset[m + 1] + m + 1]``.
    """
    codes = [_active_code(code, row != 0.0) for row in coeffs]
    factor_offset = np.concatenate([[0], np.cumsum([len(cd[0]) for cd in codes])])
    term_offset = np.concatenate([[0], np.cumsum([len(cd[4]) - 1 for cd in codes])])
    flat = [np.concatenate([cd[i] for cd in codes]) for i in range(5)]
    return flat, factor_offset.astype(np.int64), term_offset.astype(np.int64)


@njit(cache=True, inline="always")
def _stage_state(s, h, p, v, k0, k1, k2):  # pragma: no cover - compiled
    """State (p, v) at RK4 stage ``s`` of a step of length ``h`` from (p, v), given the
    accelerations ``k0, k1, k2`` of the earlier stages: the one stage formula of every kernel."""
    if s == 0:
        return p, v
    if s == 1:
        return p + 0.5 * h * v, v + 0.5 * h * k0
    if s == 2:
        return p + 0.5 * h * v + 0.25 * h * h * k0, v + 0.5 * h * k1
    return p + h * v + 0.5 * h * h * k1, v + h * k2


@njit(cache=True, inline="always")
def _step_end(h, p, v, k0, k1, k2, k3):  # pragma: no cover - compiled
    """State (p, v) at the end of an RK4 step from (p, v), given its four stage accelerations."""
    return (p + h * v + h * h / 6.0 * (k0 + k1 + k2),
            v + h / 6.0 * (k0 + 2.0 * k1 + 2.0 * k2 + k3))


STAGE_TIMES = (0.0, 0.5, 0.5, 1.0)
"""Where in its step each RK4 stage samples the interpolated force and inputs."""


@njit(cache=True)
def _modal_rk4(mass, c, k, kind, state, power, param, start, coeffs, force, dt, substeps, p0,
               v0, bound, p_out, v_out, a_out):  # pragma: no cover - compiled
    """RK4 on all modal equations; return (status, last good output index, time, max |p|, |v|).

    One flat loop with no calls but ``term_values`` (see :func:`_equation_rk4`).
    """
    n_out, n_modes = force.shape
    h = dt / substeps
    theta = np.empty(len(start) - 1)
    p, v = p0.copy(), v0.copy()
    ps, vs = np.empty(n_modes), np.empty(n_modes)
    ka = np.zeros((4, n_modes))
    anchor = np.zeros(kind.size)
    slipping = np.any(kind == SLIP_CODE)
    for n in range(n_out):
        last_sample = n == n_out - 1
        m1 = min(n + 1, n_out - 1)
        for j in range(1 if last_sample else substeps):
            for s in range(1 if last_sample else 4):
                w = (j + STAGE_TIMES[s]) / substeps
                for i in range(n_modes):
                    ps[i], vs[i] = _stage_state(s, h, p[i], v[i], ka[0, i], ka[1, i], ka[2, i])
                term_values(kind, state, power, param, start, ps, vs, theta, anchor)
                for i in range(n_modes):
                    restoring = 0.0
                    for t in range(theta.size):
                        restoring += coeffs[i, t] * theta[t]
                    f = (1.0 - w) * force[n, i] + w * force[m1, i]
                    ka[s, i] = (f - c[i] * vs[i] - k[i] * ps[i] - restoring) / mass[i]
            if j == 0:
                p_out[n], v_out[n], a_out[n] = p, v, ka[0]
            if last_sample:
                break
            bounded = True
            for i in range(n_modes):
                p[i] += h * v[i] + h * h / 6.0 * (ka[0, i] + ka[1, i] + ka[2, i])
                v[i] += h / 6.0 * (ka[0, i] + 2.0 * ka[1, i] + 2.0 * ka[2, i] + ka[3, i])
                bounded &= abs(p[i]) <= bound and abs(v[i]) <= bound  # False for NaN too
            if slipping:
                commit_slip(kind, state, param, p, anchor)
            if not bounded:
                return (DIVERGED, n, (n + (j + 1.0) / substeps) * dt,
                        max(np.max(np.abs(p)), np.max(np.abs(v))))
    return OK, n_out - 1, 0.0, 0.0


@njit(cache=True)
def _equation_rk4(mass, c, k, kind, state, power, param, start, coeffs, r, force, p_in, v_in, dt,
                  substeps, bound, p_out, v_out, a_out,
                  anchor0=None):  # pragma: no cover - compiled
    """RK4 on one modal equation; return (status, last good output index, time, max |p|, |v|).

    The other modes are interpolated linearly between samples. One flat loop, no calls but
    ``term_values``: calls passing arrays cost more than a whole stage here. ``anchor0``
    (n_factors,) is the initial slider position of each ``slip`` factor (default 0: at rest).
    """
    n_out, n_modes = p_in.shape
    h = dt / substeps
    theta = np.empty(len(start) - 1)
    pf, vf = np.empty(n_modes), np.empty(n_modes)
    ka = np.zeros(4)
    anchor = np.zeros(kind.size) if anchor0 is None else anchor0.copy()
    slipping = np.any(kind == SLIP_CODE)
    p, v = p_in[0, r], v_in[0, r]
    for n in range(n_out):
        last_sample = n == n_out - 1
        for j in range(1 if last_sample else substeps):
            for s in range(1 if last_sample else 4):
                w = (j + STAGE_TIMES[s]) / substeps
                ps, vs = _stage_state(s, h, p, v, ka[0], ka[1], ka[2])
                m1 = min(n + 1, n_out - 1)
                for i in range(n_modes):
                    pf[i] = (1.0 - w) * p_in[n, i] + w * p_in[m1, i]
                    vf[i] = (1.0 - w) * v_in[n, i] + w * v_in[m1, i]
                pf[r], vf[r] = ps, vs
                term_values(kind, state, power, param, start, pf, vf, theta, anchor)
                restoring = 0.0
                for i in range(theta.size):
                    restoring += coeffs[i] * theta[i]
                f = (1.0 - w) * force[n] + w * force[m1]
                ka[s] = (f - c * vs - k * ps - restoring) / mass
            if j == 0:
                p_out[n], v_out[n], a_out[n] = p, v, ka[0]
            if last_sample:
                break
            p, v = _step_end(h, p, v, ka[0], ka[1], ka[2], ka[3])
            if slipping:
                pf[r] = p  # the other modes are at the step's end since the last stage
                commit_slip(kind, state, param, pf, anchor)
            if not (abs(p) <= bound and abs(v) <= bound):  # False for NaN too
                return DIVERGED, n, (n + (j + 1.0) / substeps) * dt, max(abs(p), abs(v))
    return OK, n_out - 1, 0.0, 0.0


@njit(cache=True, parallel=True)
def _equation_batch(mass, c, k, kind, state, power, param, start, factor_offset, term_offset,
                    coeffs, r, force, p_in, v_in, dt, substeps, bound, p_out, diverged,
                    diverged_time):  # pragma: no cover - compiled
    """Many models of one equation in parallel; model m's code is its slice of the flat arrays."""
    n_out = force.size
    for m in prange(c.size):
        f0, f1 = factor_offset[m], factor_offset[m + 1]
        t0, t1 = term_offset[m], term_offset[m + 1]
        v_out, a_out = np.empty(n_out), np.empty(n_out)
        status, last, time, _ = _equation_rk4(
            mass, c[m], k[m], kind[f0:f1], state[f0:f1], power[f0:f1], param[f0:f1],
            start[t0 + m:t1 + m + 1], coeffs[t0:t1], r, force, p_in, v_in, dt, substeps, bound,
            p_out[m], v_out, a_out)
        if status != OK:
            p_out[m, last + 1:] = p_out[m, last]
            diverged[m] = True
            diverged_time[m] = time


@njit(cache=True)
def _input_products(kind, state, power, param, start, r, p_in, v_in, substeps,
                    out):  # pragma: no cover - compiled
    """``out[q, j]``: term j's factors of the input modes (not mode ``r``) at stage point q.

    Stage point ``q = 2 substeps n + i`` is the instant ``n + i / (2 substeps)`` samples, the
    inputs interpolated linearly as in :func:`_equation_rk4` (same weights, same arithmetic).
    """
    n_out, n_modes = p_in.shape
    pf, vf = np.empty(n_modes), np.empty(n_modes)
    for q in range(out.shape[0]):
        n, i = q // (2 * substeps), q % (2 * substeps)
        w = (i // 2 + 0.5 * (i % 2)) / substeps
        m1 = min(n + 1, n_out - 1)
        for mode in range(n_modes):
            pf[mode] = (1.0 - w) * p_in[n, mode] + w * p_in[m1, mode]
            vf[mode] = (1.0 - w) * v_in[n, mode] + w * v_in[m1, mode]
        for j in range(len(start) - 1):
            value = 1.0
            for f in range(start[j], start[j + 1]):
                if state[f] == r:
                    continue
                code = kind[f]
                x = vf[state[f]] if code in (1, 3, 4, 5) else pf[state[f]]
                if code <= 3:
                    y = x if code <= 1 else abs(x)
                    for _ in range(power[f]):
                        value *= y
                elif code == 4:
                    value *= (x > 0.0) - (x < 0.0)
                elif code == 5:
                    value *= np.tanh(x / param[f])
                else:
                    value *= x - param[f] * min(max(x / param[f], -1.0), 1.0)
            out[q, j] = value


GROUP = 8
"""Models integrated in lockstep by one thread of :func:`_separable_batch`."""


@njit(cache=True, parallel=True)
def _separable_batch(mass, c, k, p_power, v_power, inputs, force_points, dense, p0, v0, n_out,
                     dt, substeps, bound, p_out, diverged,
                     diverged_time):  # pragma: no cover - compiled
    """Many models of one equation whose terms are ``p_r^a v_r^b`` times input factors.

    The RK4 of :func:`_equation_rk4`, step for step. The input factors and the force at every
    stage point are computed once for all models (:func:`_input_products`), and each thread
    integrates :data:`GROUP` models in lockstep: one model's stages form a chain of dependent
    operations, several independent chains keep the processor busy. ``dense`` (n_models,
    n_terms) holds zeros for absent terms; adding their zero products leaves every sum as the
    loop's sum over the active terms, in the same order.
    """
    h = dt / substeps
    width = 2 * substeps
    n_models, n_terms = dense.shape
    max_p, max_v = p_power.max() if n_terms else 0, v_power.max() if n_terms else 0
    n_groups = (n_models + GROUP - 1) // GROUP
    for group in prange(n_groups):
        first = group * GROUP
        size = min(GROUP, n_models - first)
        coef = np.zeros((n_terms, GROUP))
        cg, kg = np.zeros(GROUP), np.zeros(GROUP)
        for g in range(size):
            coef[:, g] = dense[first + g]
            cg[g], kg[g] = c[first + g], k[first + g]
        pw, vw = np.ones((max_p + 1, GROUP)), np.ones((max_v + 1, GROUP))
        ka = np.zeros((4, GROUP))
        p, v = np.full(GROUP, p0), np.full(GROUP, v0)
        ps, vs, restoring = np.empty(GROUP), np.empty(GROUP), np.empty(GROUP)
        alive = np.zeros(GROUP, dtype=np.bool_)
        alive[:size] = True
        q = 0
        for n in range(n_out):
            last_sample = n == n_out - 1
            for j in range(1 if last_sample else substeps):
                for s in range(1 if last_sample else 4):
                    for g in range(GROUP):
                        ps[g], vs[g] = _stage_state(s, h, p[g], v[g], ka[0, g], ka[1, g], ka[2, g])
                    q = width * n + 2 * j + (0, 1, 1, 2)[s]
                    for a in range(1, max_p + 1):
                        for g in range(GROUP):
                            pw[a, g] = pw[a - 1, g] * ps[g]
                    for b in range(1, max_v + 1):
                        for g in range(GROUP):
                            vw[b, g] = vw[b - 1, g] * vs[g]
                    restoring[:] = 0.0
                    for t in range(n_terms):
                        x = inputs[q, t]
                        a, b = p_power[t], v_power[t]
                        for g in range(GROUP):
                            restoring[g] += coef[t, g] * (pw[a, g] * x * vw[b, g])
                    f = force_points[q]
                    for g in range(GROUP):
                        ka[s, g] = (f - cg[g] * vs[g] - kg[g] * ps[g] - restoring[g]) / mass
                if j == 0:
                    for g in range(size):
                        if alive[g]:
                            p_out[first + g, n] = p[g]
                if last_sample:
                    break
                for g in range(GROUP):
                    p[g], v[g] = _step_end(h, p[g], v[g], ka[0, g], ka[1, g], ka[2, g], ka[3, g])
                for g in range(size):
                    if alive[g] and not (abs(p[g]) <= bound and abs(v[g]) <= bound):
                        alive[g] = False
                        p_out[first + g, n + 1:] = p_out[first + g, n]
                        diverged[first + g] = True
                        diverged_time[first + g] = (n + (j + 1.0) / substeps) * dt
                        # a diverged model is frozen at a bounded state, so it stays finite
                        p[g], v[g] = 0.0, 0.0
                        coef[:, g] = 0.0


def _separable_powers(code: TermCode, r: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Powers of ``p_r`` and ``v_r`` in each term, or None if a factor of mode r is not a power."""
    on_r = code.state == r
    if np.any(on_r & (code.kind > 1)):
        return None
    term = np.repeat(np.arange(code.n_terms), np.diff(code.start))
    p_power, v_power = np.zeros(code.n_terms, np.int64), np.zeros(code.n_terms, np.int64)
    np.add.at(p_power, term[on_r & (code.kind == 0)], code.power[on_r & (code.kind == 0)])
    np.add.at(v_power, term[on_r & (code.kind == 1)], code.power[on_r & (code.kind == 1)])
    return p_power, v_power


def _batch_separable(mass, c, k, code, coeffs, r, force, p_in, v_in, dt, substeps, bound,
                     powers) -> BatchResponse:
    """:func:`simulate_equations_batch` by :func:`_separable_batch` (terms checked separable)."""
    n_out = force.size
    n_points = 2 * substeps * (n_out - 1) + 1
    inputs = np.empty((n_points, code.n_terms))
    _input_products(code.kind, code.state, code.power, code.param, code.start, r, p_in, v_in,
                    substeps, inputs)
    weight = (np.arange(n_points) % (2 * substeps)) / (2.0 * substeps)
    sample = np.arange(n_points) // (2 * substeps)
    following = np.minimum(sample + 1, n_out - 1)
    force_points = (1.0 - weight) * force[sample] + weight * force[following]
    n_models = coeffs.shape[0]
    p_out = np.empty((n_models, n_out))
    diverged = np.zeros(n_models, dtype=bool)
    diverged_time = np.full(n_models, np.inf)
    _separable_batch(mass, c, k, *powers, inputs, force_points, np.ascontiguousarray(coeffs),
                     p_in[0, r], v_in[0, r], n_out, dt, substeps, bound, p_out, diverged,
                     diverged_time)
    return BatchResponse(p_out, diverged, diverged_time)


def simulate_modal(mass: ArrayLike, c: ArrayLike, k: ArrayLike, code: TermCode,
                   coeffs: ArrayLike, force: ArrayLike, dt: float, p0: ArrayLike | None = None,
                   v0: ArrayLike | None = None, substeps: int = 4, bound: float = 1e6,
                   names: Sequence[str] | None = None) -> ModalResponse:
    """Integrate the coupled modal equations of an extended modal model (Eq. 15) by RK4.

    ``m_r a_r + c_r v_r + k_r p_r + sum_j coeffs[r, j] term_j(p, v) = f_r`` for every mode r;
    a row of zeros in ``coeffs`` is a linear mode.

    Parameters
    ----------
    mass, c, k : array_like, shape (R,)
        Modal mass (kg), damping (N s/m) and stiffness (N/m).
    code : TermCode
        The terms, from :func:`nlrdm.model.terms.encode`.
    coeffs : array_like, shape (R, n_terms)
        Term coefficients, with the sign of the left-hand side.
    force : array_like, shape (N, R)
        Modal force (N) at the output samples; linear in between.
    dt : float
        Output sample interval (s).
    p0, v0 : array_like, shape (R,), optional
        Initial modal displacement (m) and velocity (m/s); default zero.
    substeps : int
        RK4 steps per output sample.
    bound : float
        Largest admissible ``|p|`` or ``|v|``.
    names : sequence of str, optional
        Term names, to say which terms drive a divergence.

    Returns
    -------
    ModalResponse
        ``p``, ``v``, ``a``, each (N, R).

    Raises
    ------
    IntegrationError
        If the response leaves ``bound``: time, amplitude and the largest terms there.
    """
    force = _float_array(force, 2, "force")
    n_modes = force.shape[1]
    mass, c, k = (_vector(x, n_modes, name) for x, name in ((mass, "mass"), (c, "c"), (k, "k")))
    coeffs = _coefficients(coeffs, code, (n_modes, code.n_terms), n_modes)
    step_size(dt, substeps)
    p0, v0 = initial_state(p0, n_modes, "p0"), initial_state(v0, n_modes, "v0")
    keep = np.any(coeffs != 0.0, axis=0)
    out = [np.empty_like(force) for _ in range(3)]
    status, last, time, amplitude = _modal_rk4(
        _positive(mass, "mass"), c, k, *_active_code(code, keep),
        np.ascontiguousarray(coeffs[:, keep]), force, dt, substeps, p0, v0, bound, *out)
    if status != OK:
        contributions = np.abs(coeffs * _terms_at(code, out[0][last], out[1][last])).max(axis=0)
        raise _divergence("modal model", time, amplitude, contributions, names)
    return ModalResponse(*out)


def simulate_equation(mass: float, c: float, k: float, code: TermCode, coeffs: ArrayLike,
                      mode: int, force: ArrayLike, p_inputs: ArrayLike, v_inputs: ArrayLike,
                      dt: float, substeps: int = 4, bound: float = 1e6,
                      names: Sequence[str] | None = None) -> ModalResponse:
    """Integrate one identified modal equation, the other modes' measured responses as inputs.

    ``m a + c v + k p + sum_j coeffs[j] term_j(p, v) = f`` for mode ``mode``; the terms read
    the other modes from ``p_inputs`` and ``v_inputs``, interpolated linearly within a sample.
    This is the simulation error of DESIGN.md.

    Parameters
    ----------
    mass, c, k : float
        Modal mass (kg), damping (N s/m) and stiffness (N/m) of the mode.
    code : TermCode
        The terms, from :func:`nlrdm.model.terms.encode`.
    coeffs : array_like, shape (n_terms,)
    mode : int
        The simulated mode, from 1.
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
    names : sequence of str, optional
        Term names, to say which terms drive a divergence.

    Returns
    -------
    ModalResponse
        ``p``, ``v``, ``a`` of the simulated mode, each (N,).

    Raises
    ------
    IntegrationError
        If the response leaves ``bound``: time, amplitude and the largest terms there.
    """
    mass, force, p_in, v_in, r = equation_inputs(mass, force, p_inputs, v_inputs, mode, dt, substeps)
    coeffs = _coefficients(coeffs, code, (code.n_terms,), p_in.shape[1])
    keep = coeffs != 0.0
    out = [np.empty(force.size) for _ in range(3)]
    status, last, time, amplitude = _equation_rk4(
        mass, float(c), float(k), *_active_code(code, keep), np.ascontiguousarray(coeffs[keep]),
        r, force, p_in, v_in, dt, substeps, bound, *out)
    if status != OK:
        p, v = p_in[last].copy(), v_in[last].copy()
        p[r], v[r] = out[0][last], out[1][last]
        contributions = np.abs(coeffs * _terms_at(code, p, v))
        raise _divergence(f"equation of mode {mode}", time, amplitude, contributions, names)
    return ModalResponse(*out)


def simulate_equations_batch(mass: float, c: ArrayLike, k: ArrayLike, code: TermCode,
                             coeffs: ArrayLike, mode: int, force: ArrayLike,
                             p_inputs: ArrayLike, v_inputs: ArrayLike, dt: float,
                             substeps: int = 4, bound: float = 1e6) -> BatchResponse:
    """:func:`simulate_equation` for many candidate models of one equation, in parallel.

    Each model has its own ``c``, ``k`` and term coefficients (zeros for terms it lacks, which
    cost nothing); diverged models are flagged, not raised, so that a ranking by simulation
    error can put them last. When every factor of the simulated mode is a power of ``p_r`` or
    ``v_r`` (the polynomial libraries), the factors of the input modes and the force are computed
    once at every RK4 stage point for all models, which leaves one product per term and stage;
    the answers equal the loop's up to the order of the factors' products (round-off).

    Parameters
    ----------
    mass : float
        Modal mass (kg), common to all models.
    c, k : float or array_like, shape (n_models,)
        Damping (N s/m) and stiffness (N/m) of each model.
    code : TermCode
        The candidate terms, from :func:`nlrdm.model.terms.encode`.
    coeffs : array_like, shape (n_models, n_terms)
    mode, force, p_inputs, v_inputs, dt, substeps, bound
        As :func:`simulate_equation`.

    Returns
    -------
    BatchResponse
    """
    mass, force, p_in, v_in, r = equation_inputs(mass, force, p_inputs, v_inputs, mode, dt, substeps)
    coeffs = np.atleast_2d(np.asarray(coeffs, dtype=float))
    coeffs = _coefficients(coeffs, code, (max(coeffs.shape[0], 1), code.n_terms), p_in.shape[1])
    n_models = coeffs.shape[0]
    c, k = (np.broadcast_to(np.asarray(x, dtype=float), (n_models,)).copy() for x in (c, k))
    powers = _separable_powers(code, r)
    if powers is not None:
        return _batch_separable(mass, c, k, code, coeffs, r, force, p_in, v_in, dt, substeps,
                                bound, powers)
    flat, factor_offset, term_offset = flat_codes(code, coeffs)
    p_out = np.empty((n_models, force.size))
    diverged = np.zeros(n_models, dtype=bool)
    diverged_time = np.full(n_models, np.inf)
    _equation_batch(mass, c, k, *flat, factor_offset, term_offset, coeffs[coeffs != 0.0], r,
                    force, p_in, v_in, dt, substeps, bound, p_out, diverged, diverged_time)
    return BatchResponse(p_out, diverged, diverged_time)


# --- checks and reports ------------------------------------------------------------------------


def _float_array(x: ArrayLike, ndim: int, name: str) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=float)
    if x.ndim != ndim or x.shape[0] < 2 or not np.all(np.isfinite(x)):
        raise OptionError(f"{name} must be a finite {ndim}-D array of 2+ samples, got {x.shape}")
    return x


def _vector(x: ArrayLike, n: int, name: str) -> np.ndarray:
    x = np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n,)))
    if not np.all(np.isfinite(x)):
        raise OptionError(f"{name} must be finite, got {x}")
    return x


def _positive(x: np.ndarray, name: str) -> np.ndarray:
    if not np.all(x > 0.0):
        raise OptionError(f"{name} must be positive, got {x}")
    return x


def _coefficients(coeffs: ArrayLike, code: TermCode, shape: tuple[int, ...],
                  n_modes: int) -> np.ndarray:
    """Checked coefficients; also checks that the terms use only the simulated modes."""
    if code.state.size and code.state.max() >= n_modes:
        raise OptionError(f"a term uses mode {code.state.max() + 1}; only {n_modes} modes are "
                          f"simulated")
    coeffs = np.ascontiguousarray(coeffs, dtype=float)
    if coeffs.shape != shape or not np.all(np.isfinite(coeffs)):
        raise OptionError(f"coeffs must be finite with shape {shape} for {code.n_terms} terms, "
                          f"got {coeffs.shape}")
    return coeffs


def equation_inputs(mass: float, force: ArrayLike, p_inputs: ArrayLike, v_inputs: ArrayLike,
                    mode: int, dt: float, substeps: int
                    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, int]:
    """Checked inputs of one modal equation's integration: mass, force (N,), the measured
    p and v (N, R) and the 0-based mode; the step checked too."""
    mass = float(_positive(np.array([mass], dtype=float), "mass")[0])
    step_size(dt, substeps)
    force = _float_array(force, 1, "force")
    p_in, v_in = _float_array(p_inputs, 2, "p_inputs"), _float_array(v_inputs, 2, "v_inputs")
    if p_in.shape != v_in.shape or p_in.shape[0] != force.size:
        raise OptionError(f"p_inputs and v_inputs must be ({force.size}, R), got {p_in.shape}, "
                          f"{v_in.shape}")
    if not 1 <= mode <= p_in.shape[1]:
        raise OptionError(f"mode {mode} is not among modes 1..{p_in.shape[1]}")
    return mass, force, p_in, v_in, mode - 1


def _terms_at(code: TermCode, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    theta = np.empty(code.n_terms)
    term_values(code.kind, code.state, code.power, code.param, code.start,
                np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(v, dtype=float), theta)
    return theta


def _divergence(what: str, time: float, amplitude: float, contributions: np.ndarray,
                names: Sequence[str] | None) -> IntegrationError:
    """The error for a divergence, naming the (up to three) largest ``|A_j term_j|``."""
    amplitude = finite_or_inf(amplitude)
    labels = list(names) if names is not None else [f"term {j}" for j in range(contributions.size)]
    order = [j for j in np.argsort(-contributions)[:3] if contributions[j] > 0.0]
    terms = tuple(labels[j] for j in order)
    return IntegrationError(f"simulation of the {what} diverged at t = {time:.6g} s (amplitude "
                            f"{amplitude:.3g}); largest terms: {', '.join(terms) or 'none'}",
                            time=time, amplitude=amplitude, terms=terms)

