"""Timing of the compiled simulation: one modal equation against scipy, and a batch of models.

The compiled RK4 (:mod:`nlrdm.simulation.rk4`) is timed on the benchmark's simulation case
(:func:`study.bench.systems.simulation_case`, the paper's mode 1) against scipy's ``solve_ivp``
(RK45, DOP853) with a plain Python right-hand side, each brought to the same error against one
fine reference; then the best subsets of an exhaustive search re-scored by simulation error, in
one batch call against a loop.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from nlrdm.errors import IntegrationError
from nlrdm.model.terms import encode, evaluate, parse_term
from nlrdm.nonlinear.library import build_library, library_effects
from nlrdm.nonlinear.regression import RegressionProblem, split_half
from nlrdm.nonlinear.selection.exhaustive import SearchResult, exhaustive_search
from nlrdm.simulation.rk4 import simulate_equation, simulate_equations_batch
from study.bench.systems import (
    SIM_C,
    SIM_CROSS,
    SIM_CUBIC,
    SIM_K,
    SIM_MASS,
    SIM_SAMPLES,
    SimulationCase,
    reference_response,
    rms,
    simulation_case,
)
from study.bench.timing import median_seconds, median_timed, timed
from study.rigs import NONLINEAR_MODES

SIM_SINGLE_SAMPLES = 4_096
"""Output samples of the single-equation rows (4 s of the case; the batch keeps all
:data:`~study.bench.systems.SIM_SAMPLES`). Every method integrates the same record, so the
ratios are those of the whole record: each method's cost is linear in its length (solve_ivp
took 7 and 14 s a run on all 20,000 samples, and its tolerance is searched)."""

SIM_QUICK_SAMPLES = 2_048
"""Output samples of the single-equation rows with ``--quick``."""

REFERENCE_CHECK_SAMPLES = 2_048
"""Output samples of the reference check (DOP853 at rtol 1e-12 takes half a minute on the whole
record, 9 s on these 2 s; the check gave 7.1e-9 on the whole record and gives 5.5e-9 here)."""

SIM_TARGET_ERROR = 1e-6
"""Relative error (max |p - p_ref| / max |p_ref|) that every method is brought to."""

SIM_TOLERANCES = (1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11,
                  1e-11)
"""solve_ivp ``rtol`` values tried, loosest first (``atol = rtol * 1e-3`` m)."""



def compiled_response(case: SimulationCase, substeps: int) -> np.ndarray:
    """Mode 1's displacement (m) by :func:`nlrdm.simulation.rk4.simulate_equation`, shape (N,)."""
    code = encode([parse_term(name) for name in case.names])
    return simulate_equation(SIM_MASS, SIM_C, SIM_K, code, case.coeffs, 1, case.force, case.p_in,
                             case.v_in, case.dt, substeps=substeps).p


def python_rhs(case: SimulationCase) -> Callable[[float, np.ndarray], list[float]]:
    """The same equation as a plain Python right-hand side for ``solve_ivp``.

    Force and ``p2`` are interpolated linearly between samples, exactly as
    :func:`~nlrdm.simulation.rk4.simulate_equation` does, so both integrate the same ODE.
    """
    force, p2 = case.force.tolist(), case.p_in[:, 1].tolist()
    last = len(force) - 2
    fs = 1.0 / case.dt

    def rhs(t: float, y: np.ndarray) -> list[float]:
        x = t * fs
        n = min(max(int(x), 0), last)
        w = x - n
        f = force[n] + w * (force[n + 1] - force[n])
        q = p2[n] + w * (p2[n + 1] - p2[n])
        p, v = y
        return [v, (f - SIM_C * v - SIM_K * p - SIM_CUBIC * p**3 - SIM_CROSS * p * p * q)
                / SIM_MASS]

    return rhs


def ivp_response(case: SimulationCase, method: str, rtol: float) -> tuple[np.ndarray, int]:
    """Mode 1's displacement (m) by scipy's ``solve_ivp`` at the samples, and its ``nfev``."""
    solution = solve_ivp(python_rhs(case), (case.t[0], case.t[-1]), [0.0, 0.0], method=method,
                         t_eval=case.t, rtol=rtol, atol=rtol * 1e-3)
    if not solution.success:
        raise IntegrationError(f"solve_ivp {method} failed at rtol={rtol:g}: {solution.message}")
    return solution.y[0], int(solution.nfev)


def relative_error(p: np.ndarray, reference: np.ndarray) -> float:
    """``max |p - reference| / max |reference|``."""
    return float(np.max(np.abs(p - reference)) / np.max(np.abs(reference)))




def _loosest(candidates: tuple, first: int, run: Callable, reference: np.ndarray) -> dict:
    """The loosest candidate whose error is at most :data:`SIM_TARGET_ERROR`, walking from
    ``candidates[first]`` (loosest first): looser while it passes, tighter until it does.

    Returns
    -------
    dict
        ``candidate``, ``error``, ``seconds``, ``cpu_seconds`` (of that candidate's run), ``nfev``.
    """
    runs: dict[int, dict] = {}

    def attempt(i: int) -> bool:
        (p, nfev), wall, cpu = timed(lambda: run(candidates[i]))
        runs[i] = {"candidate": candidates[i], "error": relative_error(p, reference),
                   "seconds": wall, "cpu_seconds": cpu, "nfev": nfev}
        return runs[i]["error"] <= SIM_TARGET_ERROR

    i = first
    if attempt(i):
        while i > 0 and attempt(i - 1):
            i -= 1
    else:
        while i < len(candidates) - 1 and not attempt(i + 1):
            i += 1
        i = min(i + 1, len(candidates) - 1)
    return runs[i]


SIM_RTOL_GUESS = {(False, "RK45"): 3e-10, (False, "DOP853"): 3e-10,
                  (True, "RK45"): 1e-9, (True, "DOP853"): 3e-10}
"""Where the tolerance walk starts, by (quick, method): the answers of earlier runs (the walk
re-checks them)."""


def bench_simulation(quick: bool = False) -> list[dict]:
    """One equation: compiled RK4 and solve_ivp (RK45, DOP853) at ~1e-6; then a batch of models.

    The reference is RK4 at 64 substeps (fourth order, steps aligned with the input's kinks at
    the samples); DOP853 at ``rtol`` 1e-12 is checked against it and reported as a row too.
    Each method's step or tolerance is the loosest reaching :data:`SIM_TARGET_ERROR`; its time is
    the median over repeats for the compiled RK4 (milliseconds), the one run found in the walk for
    solve_ivp (seconds each, so one run's timing noise is small beside them).
    """
    case = simulation_case(SIM_QUICK_SAMPLES if quick else SIM_SINGLE_SAMPLES)
    compiled_response(case, 1)  # compile (or load the numba cache) first
    reference = compiled_response(case, 64)
    steps = case.t.size - 1
    found = _loosest((1, 2, 3, 4, 6, 8, 12, 16), 2,
                     lambda s: (compiled_response(case, s), None), reference)
    found["seconds"], found["cpu_seconds"] = median_seconds(
        lambda: compiled_response(case, found["candidate"]), 3 if quick else 7)
    rows = [_simulation_row(f"compiled RK4, substeps={found['candidate']}", steps, found)]
    for method in ("RK45", "DOP853"):
        found = _loosest(SIM_TOLERANCES, SIM_TOLERANCES.index(SIM_RTOL_GUESS[quick, method]),
                         lambda r, m=method: ivp_response(case, m, r), reference)
        rows.append(_simulation_row(f"solve_ivp {method}, rtol={found['candidate']:g}", steps,
                                    found))
    return rows + [reference_check()] + bench_batch(simulation_case(SIM_SAMPLES),
                                                    100 if quick else 1000, 1 if quick else 3)


def reference_check() -> dict:
    """The reference (RK4 at 64 substeps) against solve_ivp's DOP853 at ``rtol`` 1e-12, on the
    first :data:`REFERENCE_CHECK_SAMPLES` samples of the case."""
    case = simulation_case(REFERENCE_CHECK_SAMPLES)
    check = relative_error(ivp_response(case, "DOP853", 1e-12)[0], compiled_response(case, 64))
    return {"method": f"reference check: solve_ivp DOP853 rtol=1e-12 vs RK4 substeps=64, first "
                      f"{case.t.size} samples",
            "models": 1, "steps": case.t.size - 1, "seconds": None, "cpu_seconds": None,
            "error": check}


def _simulation_row(method: str, steps: int, found: dict) -> dict:
    return {"method": method, "models": 1, "steps": steps, "seconds": found["seconds"],
            "cpu_seconds": found["cpu_seconds"], "error": found["error"], "nfev": found["nfev"]}


def batch_models(case: SimulationCase, n_models: int, seed: int = 0,
                 noise_percent: float = 1.0) -> tuple[RegressionProblem, SearchResult, np.ndarray]:
    """The best ``n_models`` subsets of Eq. 14's library (cubic monomials of p1, p2, p3).

    The regression is Eq. 10 on the reference response with ``noise_percent`` % white noise on
    the target; the search keeps its top ``n_models`` subsets over all sizes.

    Returns
    -------
    problem : RegressionProblem
    result : SearchResult
    fits : ndarray, shape (n_models, 2 + n_terms)
        ``c``, ``k`` and every term's coefficient (zero where absent) of each model.
    """
    rng = np.random.default_rng(seed)
    response = reference_response(case)
    p, v = case.p_in.copy(), case.v_in.copy()
    p[:, 0], v[:, 0] = response.p, response.v
    terms = build_library(library_effects("cubic"), NONLINEAR_MODES, 1)
    y = case.force - SIM_MASS * response.a
    y = y + noise_percent / 100.0 * rms(y) * rng.standard_normal(y.size)
    train, valid = split_half(y.size, seed)
    problem = RegressionProblem(evaluate(terms, p, v), y, np.column_stack([v[:, 0], p[:, 0]]),
                                tuple(t.name for t in terms), ("c", "k"), train, valid)
    result = exhaustive_search(problem, top_k=n_models)
    fits = np.zeros((len(result.top), 2 + problem.n_candidates))
    for i, model in enumerate(result.top):
        coefficients = problem.fit(model.columns)
        fits[i, :2] = coefficients[:2]
        fits[i, [2 + j for j in model.columns]] = coefficients[2:]
    return problem, result, fits




def simulate_loop(case: SimulationCase, problem: RegressionProblem, fits: np.ndarray,
                  substeps: int = 1) -> np.ndarray:
    """Each model by its own :func:`simulate_equation` call; NaN rows for diverged models."""
    code = encode([parse_term(name) for name in problem.names])
    out = np.full((fits.shape[0], case.t.size), np.nan)
    for i, fit in enumerate(fits):
        try:
            out[i] = simulate_equation(SIM_MASS, fit[0], fit[1], code, fit[2:], 1, case.force,
                                       case.p_in, case.v_in, case.dt, substeps=substeps,
                                       bound=BATCH_BOUND).p
        except IntegrationError:
            continue
    return out


def simulate_batch(case: SimulationCase, problem: RegressionProblem, fits: np.ndarray,
                   substeps: int = 1) -> np.ndarray:
    """All models in one :func:`simulate_equations_batch` call; NaN rows for diverged models."""
    code = encode([parse_term(name) for name in problem.names])
    batch = simulate_equations_batch(SIM_MASS, fits[:, 0], fits[:, 1], code, fits[:, 2:], 1,
                                     case.force, case.p_in, case.v_in, case.dt, substeps=substeps,
                                     bound=BATCH_BOUND)
    return np.where(batch.diverged[:, None], np.nan, batch.p)


BATCH_BOUND = 1.0
"""|p| (m) or |v| (m/s) beyond which a candidate model has diverged."""


def bench_batch(case: SimulationCase, n_models: int, repeats: int) -> list[dict]:
    """The best ``n_models`` subsets re-scored by simulation error: one batch call (median of
    ``repeats`` runs) vs a loop (one run)."""
    reference = reference_response(case).p
    problem, _, fits = batch_models(case, n_models)
    simulate_batch(case, problem, fits[:2])  # compile (or load the numba cache) first
    batch, *batch_seconds = median_timed(lambda: simulate_batch(case, problem, fits), repeats)
    # the loop takes seconds, its timing noise is small beside it: one run
    loop, *loop_seconds = median_timed(lambda: simulate_loop(case, problem, fits), 1)
    same = bool(np.array_equal(np.isnan(batch[:, 0]), np.isnan(loop[:, 0]))
                and np.allclose(batch, loop, rtol=0.0, atol=1e-15, equal_nan=True))
    bounded = ~np.isnan(batch[:, 0])
    errors = np.sqrt(np.mean((batch[bounded] - reference) ** 2, axis=1)) / rms(reference)
    return [{"method": method, "models": len(fits), "steps": case.t.size - 1,
             "seconds": wall, "cpu_seconds": cpu, "error": float(errors.min()),
             "diverged": int((~bounded).sum()), "identical": same}
            for method, (wall, cpu) in (("batch simulate_equations_batch", batch_seconds),
                                        ("loop of simulate_equation", loop_seconds))]

