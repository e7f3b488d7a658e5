"""Speed, measured side by side in one run (issue 7), and the check of the search's selection rule.

``python -m study bench [--json]`` calls :func:`main`. Each section of the benchmark is one function
in :data:`SECTIONS` returning a list of JSON rows: ``exhaustive``, ``branch_and_bound``,
``simulation`` (:func:`bench_simulation`) and ``identify`` (:func:`bench_identify`).

The exhaustive search is timed against

* a plain loop of ``numpy.linalg.lstsq`` per subset (train half) and NMSE on the validation half,
  timed on a random sample of subsets and **extrapolated** to all ``2**n`` (it would take hours);
* mlxtend's ``ExhaustiveFeatureSelector`` with scikit-learn's ``LinearRegression`` on the same
  predefined half split, ``c`` and ``k`` fixed in, columns scaled to unit norm (n = 10 only, run
  in full).

Both run with one BLAS thread (threadpoolctl): on 2 shared cores a multi-threaded BLAS made the
loop 4x slower, and the fast search does not use BLAS after the Gram build.

Data: known sparse modal equations (:func:`sparse_problem`) on smooth decaying three-mode
responses, so the answers can also be checked against the truth.

The compiled simulation (:mod:`nlrdm.simulate`) is timed on one modal equation of the paper's
mode 1 (:func:`simulation_case`) against scipy's ``solve_ivp`` (RK45, DOP853) with a plain Python
right-hand side, each brought to the same error against one fine reference; then the best
subsets of an exhaustive search re-scored by simulation error, in one batch call against a loop.
``identify`` measures what the search's speed buys one call of :func:`nlrdm.identify.identify`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from itertools import combinations_with_replacement

import numba
import numpy as np
from scipy.integrate import solve_ivp
from threadpoolctl import threadpool_limits

from nlrdm.errors import IntegrationError
from nlrdm.linear.signals import burst_sine
from nlrdm.model.terms import encode, evaluate, parse_term
from nlrdm.nonlinear.identify import identify
from nlrdm.nonlinear.library import build_library, library_effects
from nlrdm.nonlinear.regression import RegressionProblem, split_half
from nlrdm.nonlinear.selection.branch_and_bound import branch_and_bound_search
from nlrdm.nonlinear.selection.exhaustive import SearchResult, exhaustive_search
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE, choose_model
from nlrdm.records import ModalRecord
from nlrdm.simulation.rk4 import ModalResponse, simulate_equation, simulate_equations_batch

FS_HZ = 1000.0
"""Sampling rate of the synthetic records (Hz)."""

FREQS_HZ = np.array([4.7, 7.3, 11.9, 17.2, 23.5])
"""Natural frequencies of the synthetic modes (Hz); unit modal masses."""

ZETA = 0.01
"""Damping ratio of the synthetic modes."""

AMPLITUDE_M = 2e-3
"""Peak modal displacement of the synthetic decays (m)."""


@dataclass(frozen=True)
class SparseSystem:
    """A known sparse modal equation: which mode, which library, which true terms.

    Parameters
    ----------
    mode : int
        Equation of mode ``mode`` (1-based).
    degrees : tuple of int
        Monomial degrees of ``p1, p2, p3`` in the candidate library (``(3,)`` is Eq. 14).
    terms : dict of str to float
        True terms and the rms of their contribution as a fraction of the rms of ``k p_r``
        (the sign alternates with the order).
    """

    mode: int
    degrees: tuple[int, ...]
    terms: dict[str, float]


SYSTEMS = {
    "duffing": SparseSystem(1, (3,), {"p1^3": 0.10}),
    "coupled-1": SparseSystem(1, (3,), {"p1^3": 0.10, "p1^2*p2": 0.05, "p1*p2^2": 0.03}),
    "coupled-2": SparseSystem(2, (3,), {"p2^3": 0.08, "p1^2*p2": 0.06, "p1*p2*p3": 0.03,
                                        "p2*p3^2": 0.03}),
    "quadratic-3": SparseSystem(3, (2, 3), {"p3^3": 0.08, "p3^2": 0.05, "p1*p3": 0.03}),
}
"""Known sparse models of the rule check: Eq. 14's library (10 terms) or degrees 2 and 3 (16)."""


def modal_decay(n_samples: int, seed: int, n_modes: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Smooth decaying responses of ``n_modes`` (<= 5) modes, each mostly at its own frequency.

    Returns
    -------
    p, v : ndarray, shape (n_samples, n_modes)
        Modal displacements (m) and velocities (m/s), analytic.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) / FS_HZ
    omega = 2.0 * np.pi * FREQS_HZ[:n_modes]
    weights = np.eye(n_modes) + 0.3 * rng.random((n_modes, n_modes))
    phases = rng.uniform(0.0, 2.0 * np.pi, (n_modes, n_modes))
    decay = np.exp(-ZETA * omega * t[:, None])
    p = np.zeros((n_samples, n_modes))
    v = np.zeros((n_samples, n_modes))
    for r in range(n_modes):
        for j in range(n_modes):
            phase = omega[j] * t + phases[r, j]
            p[:, r] += weights[r, j] * decay[:, j] * np.sin(phase)
            v[:, r] += weights[r, j] * decay[:, j] * omega[j] * (
                np.cos(phase) - ZETA * np.sin(phase))
    return AMPLITUDE_M * p, AMPLITUDE_M * v


def monomials(signals: np.ndarray, names: tuple[str, ...], degrees: tuple[int, ...],
              ) -> tuple[np.ndarray, tuple[str, ...]]:
    """All monomials of the given degrees of the signal columns, with generated names.

    Returns
    -------
    theta : ndarray, shape (N, n_terms)
    term_names : tuple of str
        ``"p1^2*p2"`` style names.
    """
    columns, term_names = [], []
    for degree in degrees:
        for combo in combinations_with_replacement(range(signals.shape[1]), degree):
            columns.append(np.prod(signals[:, list(combo)], axis=1))
            powers = [(j, combo.count(j)) for j in sorted(set(combo))]
            term_names.append("*".join(names[j] + (f"^{k}" if k > 1 else "") for j, k in powers))
    return np.column_stack(columns), tuple(term_names)


def sparse_problem(system: SparseSystem, noise_percent: float, seed: int,
                   n_samples: int = 10_000, coloured: bool = False) -> RegressionProblem:
    """A modal equation with known sparse nonlinear terms and noise, split in random halves.

    The target is ``y = c v_r + k p_r + sum_j A_j term_j + noise``; the noise has an rms of
    ``noise_percent`` % of the clean target's, white or ``coloured`` (a 25-sample moving average,
    as smooth as the residual of a band-limited integration).
    """
    rng = np.random.default_rng(seed)
    p, v = modal_decay(n_samples, seed)
    theta, names = monomials(p, ("p1", "p2", "p3"), system.degrees)
    r = system.mode - 1
    omega = 2.0 * np.pi * FREQS_HZ[r]
    linear = 2.0 * ZETA * omega * v[:, r] + omega**2 * p[:, r]
    truth = _true_terms(theta, names, system.terms, _rms(omega**2 * p[:, r]))
    y = linear + theta[:, [names.index(name) for name in truth]] @ list(truth.values())
    e = rng.standard_normal(n_samples)
    if coloured:
        e = np.convolve(e, np.ones(25) / 25.0, mode="same")
    y += noise_percent / 100.0 * _rms(y) * e / _rms(e)
    train, valid = split_half(n_samples, seed)
    return RegressionProblem(theta, y, np.column_stack([v[:, r], p[:, r]]), names, ("c", "k"),
                             train, valid)


def true_coefficients(system: SparseSystem, problem: RegressionProblem) -> dict[str, float]:
    """The coefficients :func:`sparse_problem` put in (recomputed from its columns)."""
    scale = _rms((2.0 * np.pi * FREQS_HZ[system.mode - 1]) ** 2 * problem.forced[:, 1])
    return _true_terms(problem.theta, problem.names, system.terms, scale)


def _true_terms(theta: np.ndarray, names: tuple[str, ...], fractions: dict[str, float],
                scale: float) -> dict[str, float]:
    """Coefficients giving each term an rms contribution of ``fraction * scale``, signs alternating."""
    return {name: (-1.0) ** i * fraction * scale / _rms(theta[:, names.index(name)])
            for i, (name, fraction) in enumerate(fractions.items())}


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def bench_problem(n_terms: int, n_samples: int, seed: int = 0) -> RegressionProblem:
    """A problem with ``n_terms`` candidates: monomials of degree 2-3 of ``p1, p2, p3, v1``."""
    system = SYSTEMS["coupled-1"]
    base = sparse_problem(system, 1.0, seed, n_samples)
    p, v = modal_decay(n_samples, seed)
    signals = np.column_stack([p, v[:, 0] / (2.0 * np.pi * FREQS_HZ[0])])
    theta, names = monomials(signals, ("p1", "p2", "p3", "v1"), (3, 2))
    return RegressionProblem(theta[:, :n_terms], base.y, base.forced, names[:n_terms],
                             base.forced_names, base.train, base.valid)


def five_mode_problem(n_samples: int, seed: int = 0, damping: bool = False,
                      noise_percent: float = 1.0) -> RegressionProblem:
    """Mode 1 of five: all 35 cubic monomials of ``p1 .. p5`` (+ 15 with ``damping``: v1 times
    the quadratic monomials), true terms ``p1^3, p1^2*p2, p1*p3^2`` and white noise."""
    rng = np.random.default_rng(seed)
    p, v = modal_decay(n_samples, seed, n_modes=5)
    theta, names = monomials(p, tuple(f"p{j}" for j in range(1, 6)), (3,))
    if damping:
        quadratic, quadratic_names = monomials(p, tuple(f"p{j}" for j in range(1, 6)), (2,))
        theta = np.hstack([theta, quadratic * v[:, :1]])
        names = names + tuple(f"{name}*v1" for name in quadratic_names)
    omega = 2.0 * np.pi * FREQS_HZ[0]
    truth = _true_terms(theta, names, {"p1^3": 0.1, "p1^2*p2": 0.05, "p1*p3^2": 0.03},
                        _rms(omega**2 * p[:, 0]))
    y = (2.0 * ZETA * omega * v[:, 0] + omega**2 * p[:, 0]
         + theta[:, [names.index(name) for name in truth]] @ list(truth.values()))
    y += noise_percent / 100.0 * _rms(y) * rng.standard_normal(n_samples)
    train, valid = split_half(n_samples, seed)
    return RegressionProblem(theta, y, np.column_stack([v[:, 0], p[:, 0]]), names, ("c", "k"),
                             train, valid)


def plain_nmse(problem: RegressionProblem, columns: tuple[int, ...]) -> float:
    """The plain way: ``numpy.linalg.lstsq`` on the training half, NMSE (%) on the validation half.

    Columns are scaled to unit norm first (the reference must be accurate: unscaled, with
    ``p^3 ~ 1e-8`` beside ``v ~ 1e-2``, lstsq's own scores drift by 2e-9 relative at N = 1000).
    """
    design = problem.design(columns, problem.train)
    norms = np.linalg.norm(design, axis=0)
    coefficients = np.linalg.lstsq(design / norms, problem.y[problem.train], rcond=None)[0] / norms
    y_valid = problem.y[problem.valid]
    residual = y_valid - problem.design(columns, problem.valid) @ coefficients
    return float(100.0 * np.mean(residual**2) / np.var(y_valid))


def _sample_subsets(n: int, count: int, rng: np.random.Generator) -> list[tuple[int, ...]]:
    if 2**n <= count:
        masks = range(2**n)
    else:
        masks = rng.choice(2**n, size=count, replace=False)
    return [tuple(j for j in range(n) if (int(mask) >> j) & 1) for mask in masks]


def _median_seconds(function: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall-clock and CPU (all threads of this process) seconds over ``repeats`` calls."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return float(np.median(wall)), float(np.median(cpu))


def _mlxtend_seconds(problem: RegressionProblem) -> tuple[float, dict[int, tuple[int, ...]]]:
    """mlxtend's exhaustive selector on the same split, c and k fixed in; its best per size."""
    from mlxtend.feature_selection import ExhaustiveFeatureSelector
    from sklearn.linear_model import LinearRegression
    from sklearn.model_selection import PredefinedSplit

    rows = np.concatenate([problem.train, problem.valid])
    fold = np.r_[np.full(problem.train.size, -1), np.zeros(problem.valid.size, int)]
    x = np.hstack([problem.forced, problem.theta])
    # unit-norm columns as the search uses: unscaled, LinearRegression's rank cut drops p^3 ~ 1e-8
    x = (x / np.linalg.norm(x[problem.train], axis=0))[rows]
    n_forced = problem.forced.shape[1]
    selector = ExhaustiveFeatureSelector(
        LinearRegression(fit_intercept=False), min_features=n_forced, max_features=x.shape[1],
        print_progress=False, scoring="neg_mean_squared_error", cv=PredefinedSplit(fold),
        fixed_features=tuple(range(n_forced)))
    start = time.perf_counter()
    selector.fit(x, problem.y[rows])
    seconds = time.perf_counter() - start
    best: dict[int, tuple[float, tuple[int, ...]]] = {}
    for entry in selector.subsets_.values():
        columns = tuple(sorted(j - n_forced for j in entry["feature_idx"] if j >= n_forced))
        score = -float(entry["avg_score"])
        if len(columns) not in best or score < best[len(columns)][0]:
            best[len(columns)] = (score, columns)
    return seconds, {size: columns for size, (_, columns) in best.items()}


def bench_exhaustive(quick: bool = False) -> list[dict]:
    """The search against the plain lstsq loop (sampled, extrapolated) and mlxtend (n = 10)."""
    rng = np.random.default_rng(0)
    sizes = (10, 16, 20) if quick else (10, 16, 20, 24)
    samples = (5_000,) if quick else (5_000, 20_000)
    repeats = 3 if quick else 7
    exhaustive_search(bench_problem(10, 1_000))  # compile (or load the numba cache) first
    rows = []
    for n_samples in samples:
        for n_terms in sizes:
            problem = bench_problem(n_terms, n_samples)
            result = exhaustive_search(problem)
            seconds, cpu = _median_seconds(lambda p=problem: exhaustive_search(p),
                                           repeats if n_terms < 24 else 3)
            checked = _sample_subsets(n_terms, 2**10 if n_terms <= 10 else 200, rng)
            checked += [best.columns for best in result.best_per_size]
            with threadpool_limits(1):  # one BLAS thread: the loop's fastest on a busy machine
                start = time.perf_counter()
                plain = {columns: plain_nmse(problem, columns) for columns in checked}
                naive = (time.perf_counter() - start) / len(checked) * result.subsets
            row = {"n_terms": n_terms, "n_samples": n_samples, "subsets": result.subsets,
                   "seconds": seconds, "cpu_seconds": cpu, "naive_seconds": naive,
                   "naive_extrapolated_from": len(checked),
                   "mlxtend_seconds": None, "identical": _identical(result, plain)}
            if n_terms == 10:
                with threadpool_limits(1):
                    row["mlxtend_seconds"], best = _mlxtend_seconds(problem)
                row["identical"] = row["identical"] and all(
                    best[b.size] == b.columns for b in result.best_per_size)
            rows.append(row)
    return rows


def _identical(result, plain: dict[tuple[int, ...], float]) -> bool:
    """Fast best-per-size scores equal the loop's, and no checked subset of a size beats them."""
    for best in result.best_per_size:
        reference = plain[best.columns]
        if not math.isclose(best.nmse, reference, rel_tol=1e-9):
            return False
        if any(score < reference * (1 - 1e-9) for columns, score in plain.items()
               if len(columns) == best.size):
            return False
    return True


def bench_branch_and_bound(quick: bool = False) -> list[dict]:
    """Leaps and bounds on 35 and 50 candidates (five modes), against the size of the space."""
    rows = []
    for damping in (False, True):
        for max_size in ((6,) if quick else (6, 8, 10)):
            problem = five_mode_problem(20_000, damping=damping)
            result = branch_and_bound_search(problem, max_size)
            seconds, _ = _median_seconds(
                lambda p=problem, s=max_size: branch_and_bound_search(p, s), 3)
            n = problem.n_candidates
            rows.append({"n_terms": n, "max_size": max_size, "n_samples": 20_000,
                         "subsets_scored": result.subsets,
                         "subsets_in_space": sum(math.comb(n, k) for k in range(max_size + 1)),
                         "seconds": seconds, "chosen": list(result.selection.terms)})
    return rows


# --- simulation: compiled RK4 against solve_ivp, one model and a batch ------------------------

SIM_FS_HZ = 1024.0
"""Sampling rate of the simulation benchmark (Hz)."""

SIM_SAMPLES = 20_000
"""Output samples of the simulation benchmark (19.5 s at 1024 Hz)."""

SIM_QUICK_SAMPLES = 2_048
"""Output samples of the single-equation rows with ``--quick`` (2 s: solve_ivp needs ~10 s per
run at 20,000 samples on the busy machine, and its tolerance is searched)."""

SIM_MASS, SIM_C, SIM_K = 2.0, 1.92, 1.64e4
"""Mode 1 of the paper (Eq. 15): modal mass (kg), damping (N s/m), stiffness (N/m)."""

SIM_CUBIC, SIM_CROSS = 3.39e8, -1.53e9
"""Coefficients of ``p1^3`` (Eq. 15) and of the cross term ``p1^2*p2`` (N/m^3)."""

SIM_TARGET_ERROR = 1e-6
"""Relative error (max |p - p_ref| / max |p_ref|) that every method is brought to."""

SIM_TOLERANCES = (1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11,
                  1e-11)
"""solve_ivp ``rtol`` values tried, loosest first (``atol = rtol * 1e-3`` m)."""


@dataclass(frozen=True)
class SimulationCase:
    """The benchmark equation: mode 1 with ``p1^3`` and ``p1^2*p2``, modes 2 and 3 prescribed.

    ``m a + c v + k p + A3 p^3 + A12 p^2 p2 = f`` under a burst sine at the linear frequency.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times (s).
    force : ndarray, shape (N,)
        Modal force of mode 1 (N).
    p_in, v_in : ndarray, shape (N, 3)
        Modal displacements (m) and velocities (m/s); columns 2 and 3 are the prescribed modes,
        column 1 holds only the initial state (rest).
    names : tuple of str
        Term names of the equation.
    coeffs : ndarray, shape (2,)
        Their coefficients.
    """

    t: np.ndarray
    force: np.ndarray
    p_in: np.ndarray
    v_in: np.ndarray
    names: tuple[str, ...]
    coeffs: np.ndarray

    @property
    def dt(self) -> float:
        """Sample interval (s)."""
        return float(self.t[1] - self.t[0])


def simulation_case(n_samples: int = SIM_SAMPLES, amplitude: float = 0.4) -> SimulationCase:
    """The benchmark equation's burst: ``amplitude`` N at the linear frequency (14.4 Hz).

    Ramp-up, hold and ramp-down end at 10 %, 30 % and 35 % of the record (2.0, 5.9 and 6.8 s
    at the full 20,000 samples), then a free decay. Mode 2 (17.5 Hz, 0.5 mm) and mode 3
    (32 Hz, 0.2 mm) are decaying sines with exact velocities.
    """
    t = np.arange(n_samples) / SIM_FS_HZ
    duration = n_samples / SIM_FS_HZ
    force = burst_sine(t, math.sqrt(SIM_K / SIM_MASS) / (2.0 * math.pi), amplitude,
                       0.1 * duration, 0.3 * duration, 0.35 * duration)
    p_in, v_in = np.zeros((n_samples, 3)), np.zeros((n_samples, 3))
    for j, (freq, peak, phase) in enumerate(((17.5, 5e-4, 0.3), (32.0, 2e-4, 1.1)), start=1):
        omega, decay = 2.0 * math.pi * freq, 0.1
        envelope = peak * np.exp(-decay * t)
        p_in[:, j] = envelope * np.sin(omega * t + phase)
        v_in[:, j] = envelope * (omega * np.cos(omega * t + phase) - decay * np.sin(omega * t + phase))
    return SimulationCase(t, force, p_in, v_in, ("p1^3", "p1^2*p2"),
                          np.array([SIM_CUBIC, SIM_CROSS]))


def compiled_response(case: SimulationCase, substeps: int) -> np.ndarray:
    """Mode 1's displacement (m) by :func:`nlrdm.simulate.simulate_equation`, shape (N,)."""
    code = encode([parse_term(name) for name in case.names])
    return simulate_equation(SIM_MASS, SIM_C, SIM_K, code, case.coeffs, 1, case.force, case.p_in,
                             case.v_in, case.dt, substeps=substeps).p


def python_rhs(case: SimulationCase) -> Callable[[float, np.ndarray], list[float]]:
    """The same equation as a plain Python right-hand side for ``solve_ivp``.

    Force and ``p2`` are interpolated linearly between samples, exactly as
    :func:`~nlrdm.simulate.simulate_equation` does, so both integrate the same ODE.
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


def _timed(function: Callable[[], object]) -> tuple[object, float, float]:
    """``function()``, its wall-clock and its CPU seconds."""
    start, start_cpu = time.perf_counter(), time.process_time()
    value = function()
    return value, time.perf_counter() - start, time.process_time() - start_cpu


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
        (p, nfev), wall, cpu = _timed(lambda: run(candidates[i]))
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
    the median over repeats (with ``quick``, solve_ivp's one run found in the walk).
    """
    case = simulation_case(SIM_QUICK_SAMPLES if quick else SIM_SAMPLES)
    compiled_response(case, 1)  # compile (or load the numba cache) first
    reference = compiled_response(case, 64)
    steps = case.t.size - 1
    found = _loosest((1, 2, 3, 4, 6, 8, 12, 16), 2,
                     lambda s: (compiled_response(case, s), None), reference)
    found["seconds"], found["cpu_seconds"] = _median_seconds(
        lambda: compiled_response(case, found["candidate"]), 3 if quick else 7)
    rows = [_simulation_row(f"compiled RK4, substeps={found['candidate']}", steps, found)]
    for method in ("RK45", "DOP853"):
        found = _loosest(SIM_TOLERANCES, SIM_TOLERANCES.index(SIM_RTOL_GUESS[quick, method]),
                         lambda r, m=method: ivp_response(case, m, r), reference)
        if not quick:
            found["seconds"], found["cpu_seconds"] = _median_seconds(
                lambda m=method, r=found["candidate"]: ivp_response(case, m, r), 3)
        rows.append(_simulation_row(f"solve_ivp {method}, rtol={found['candidate']:g}", steps,
                                    found))
    check = relative_error(ivp_response(case, "DOP853", 1e-12)[0], reference)
    rows.append({"method": "reference check: solve_ivp DOP853 rtol=1e-12 vs RK4 substeps=64",
                 "models": 1, "steps": steps, "seconds": None, "cpu_seconds": None,
                 "error": check})
    return rows + bench_batch(simulation_case(SIM_SAMPLES), 100 if quick else 1000,
                              1 if quick else 3)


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
    response = _reference_response(case)
    p, v = case.p_in.copy(), case.v_in.copy()
    p[:, 0], v[:, 0] = response.p, response.v
    terms = build_library(library_effects("cubic"), (1, 2, 3), 1)
    y = case.force - SIM_MASS * response.a
    y = y + noise_percent / 100.0 * _rms(y) * rng.standard_normal(y.size)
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


def _reference_response(case: SimulationCase) -> ModalResponse:
    code = encode([parse_term(name) for name in case.names])
    return simulate_equation(SIM_MASS, SIM_C, SIM_K, code, case.coeffs, 1, case.force, case.p_in,
                             case.v_in, case.dt, substeps=64)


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
    """The best ``n_models`` subsets re-scored by simulation error: one batch call vs a loop."""
    reference = _reference_response(case).p
    problem, _, fits = batch_models(case, n_models)
    simulate_batch(case, problem, fits[:2])  # compile (or load the numba cache) first
    batch, loop = simulate_batch(case, problem, fits), simulate_loop(case, problem, fits)
    same = bool(np.array_equal(np.isnan(batch[:, 0]), np.isnan(loop[:, 0]))
                and np.allclose(batch, loop, rtol=0.0, atol=1e-15, equal_nan=True))
    bounded = ~np.isnan(batch[:, 0])
    errors = np.sqrt(np.mean((batch[bounded] - reference) ** 2, axis=1)) / _rms(reference)
    rows = []
    for method, function in (("batch simulate_equations_batch", simulate_batch),
                             ("loop of simulate_equation", simulate_loop)):
        seconds, cpu = _median_seconds(lambda f=function: f(case, problem, fits), repeats)
        rows.append({"method": method, "models": len(fits), "steps": case.t.size - 1,
                     "seconds": seconds, "cpu_seconds": cpu,
                     "error": float(errors.min()), "diverged": int((~bounded).sum()),
                     "identical": same})
    return rows


# --- what the speed buys: one identify call -------------------------------------------------


def case_record(case: SimulationCase) -> ModalRecord:
    """The benchmark equation's burst as a three-mode modal record (states known exactly)."""
    response = _reference_response(case)
    p, v = case.p_in.copy(), case.v_in.copy()
    p[:, 0], v[:, 0] = response.p, response.v
    accel = np.gradient(v, case.dt, axis=0)
    accel[:, 0] = response.a
    force = np.zeros_like(p)
    force[:, 0] = case.force
    return ModalRecord(case.t, force, accel, np.array([SIM_MASS, 2.36, 1.51]), 1, disp=p, vel=v,
                       source="bench equation")


def _identify_record(quick: bool) -> tuple[ModalRecord, float, str]:
    """Quick: the benchmark equation's burst; full: the replica rig's mode-1 burst (1 % noise)."""
    if quick:
        return case_record(simulation_case()), 2.0, "bench equation burst (quick)"
    from study.harness import DatasetSpec, make_dataset

    dataset = make_dataset(DatasetSpec(rig="replica", mode=1, noise=0.01, seed=0))
    return dataset.record, dataset.t1, "replica rig, mode-1 burst chirp, 1 % noise"


def bench_identify(quick: bool = False) -> list[dict]:
    """One ``identify`` call with the compiled search, and the same with the plain lstsq loop.

    The loop is timed on a random sample of subsets of the call's own regression problem and
    extrapolated to all of them; the rest of the call (integration, library, simulation) is
    the same in both.
    """
    record, start, label = _identify_record(quick)
    rng = np.random.default_rng(0)
    rows = []
    for library in ("cubic", "quadratic+cubic"):
        def call(lib=library):
            return identify(record, library=lib, modes=(1, 2, 3), start=start)

        result = call()
        seconds, cpu = _median_seconds(call, 3)
        problem = result.problem
        search_seconds, _ = _median_seconds(lambda p=problem: exhaustive_search(p), 5)
        sample = _sample_subsets(problem.n_candidates, 128, rng)
        with threadpool_limits(1):
            begin = time.perf_counter()
            for columns in sample:
                plain_nmse(problem, columns)
            plain = (time.perf_counter() - begin) / len(sample) * result.search.subsets
        rows.append({"record": label, "library": library, "n_terms": problem.n_candidates,
                     "n_samples": int(problem.y.size), "subsets": result.search.subsets,
                     "seconds": seconds, "cpu_seconds": cpu, "search_seconds": search_seconds,
                     "plain_search_seconds": plain,
                     "plain_identify_seconds": seconds - search_seconds + plain,
                     "plain_extrapolated_from": len(sample),
                     "chosen": list(result.search.selection.terms)})
    return rows


SECTIONS: dict[str, Callable[[bool], list[dict]]] = {"exhaustive": bench_exhaustive,
                                                     "branch_and_bound": bench_branch_and_bound,
                                                     "simulation": bench_simulation,
                                                     "identify": bench_identify}
"""Benchmark sections: name -> function(quick) returning JSON rows."""


def run_bench(quick: bool = False) -> dict:
    """Every section of the benchmark, as the JSON object ``python -m study bench --json`` prints."""
    load_start = [round(x, 2) for x in os.getloadavg()]
    result = {name: section(quick) for name, section in SECTIONS.items()}
    result["machine"] = {"cores": os.cpu_count(), "threads": numba.get_num_threads(),
                         "load_average_1min": round(os.getloadavg()[0], 2),
                         "load_average": [round(x, 2) for x in os.getloadavg()],
                         "load_average_start": load_start}
    return result


def print_bench(result: dict) -> str:
    """The text ``python -m study bench`` prints: the tables, ratios, the extrapolation said."""
    machine = result.get("machine", {})
    lines = [f"Machine: {machine.get('cores')} cores, {machine.get('threads')} numba threads, load "
             f"average (1, 5, 15 min) {machine.get('load_average_start')} at the start, "
             f"{machine.get('load_average')} at the end; seconds are wall clock, cpu s this "
             "process's CPU time (all threads)"]
    lines += _exhaustive_lines(result.get("exhaustive", []))
    if result.get("branch_and_bound"):
        lines += ["", "Branch and bound (leaps and bounds on the training RSS, 5 kept per size)",
                  f"{'n':>3} {'max size':>8} {'scored':>8} {'in space':>12} {'seconds':>8} chosen"]
        for row in result["branch_and_bound"]:
            lines.append(f"{row['n_terms']:>3} {row['max_size']:>8} {row['subsets_scored']:>8} "
                         f"{row['subsets_in_space']:>12} {row['seconds']:>8.3f} "
                         f"{' '.join(row['chosen'])}")
    lines += _simulation_lines(result.get("simulation", []))
    lines += _identify_lines(result.get("identify", []))
    return "\n".join(lines)


def _exhaustive_lines(rows: list[dict]) -> list[str]:
    """The exhaustive-search table: the fast search against the plain loop and mlxtend."""
    if not rows:
        return []
    lines = ["", "Exhaustive search (c, k always in; seconds = median of repeats, Gram build "
             "included)",
             f"{'n':>3} {'N':>6} {'subsets':>9} {'seconds':>9} {'cpu s':>8} {'subsets/s':>10} "
             f"{'plain loop s*':>13} {'x loop':>9} {'mlxtend s':>9} {'x mlxtend':>9} identical"]
    for row in rows:
        mlx = row["mlxtend_seconds"]
        lines.append(
            f"{row['n_terms']:>3} {row['n_samples']:>6} {row['subsets']:>9} "
            f"{row['seconds']:>9.4f} {row['cpu_seconds']:>8.4f} "
            f"{row['subsets'] / row['seconds']:>10.3g} "
            f"{row['naive_seconds']:>13.4g} {row['naive_seconds'] / row['seconds']:>9.3g} "
            + (f"{mlx:>9.3f} {mlx / row['seconds']:>9.3g}" if mlx else f"{'-':>9} {'-':>9}")
            + f" {row['identical']}")
    lines.append("* plain loop: numpy.linalg.lstsq per subset, timed on the sampled subsets "
                 "(naive_extrapolated_from) and extrapolated to all of them.")
    return lines


def _simulation_lines(rows: list[dict]) -> list[str]:
    """The simulation table: each method's time, error, and ratio to the compiled RK4."""
    if not rows:
        return []
    single = [row for row in rows if row["models"] == 1 and row["seconds"] is not None]
    base = single[0]
    lines = ["", "Simulation of one modal equation (mode 1: p1^3 and p1^2*p2 with p2 prescribed, "
             f"burst sine, {base['steps'] + 1} samples at {SIM_FS_HZ:g} Hz; error = max|p - ref| / "
             "max|ref|, ref = RK4 at 64 substeps)",
             f"{'method':<34} {'models':>6} {'steps':>6} {'seconds':>9} {'cpu s':>9} "
             f"{'error':>9} {'x wall':>8} {'x cpu':>8}"]
    for row in single:
        lines.append(f"{row['method']:<34} {row['models']:>6} {row['steps']:>6} "
                     f"{row['seconds']:>9.4g} {row['cpu_seconds']:>9.4g} {row['error']:>9.2e} "
                     f"{row['seconds'] / base['seconds']:>8.4g} "
                     f"{row['cpu_seconds'] / max(base['cpu_seconds'], 1e-9):>8.4g}")
    lines += [f"{row['method']}: error {row['error']:.2e}" for row in rows
              if row["seconds"] is None]
    batch = [row for row in rows if row["models"] > 1]
    if batch:
        lines += ["", f"Best {batch[0]['models']} subsets of Eq. 14's library re-scored by "
                  f"simulation error ({batch[0]['steps'] + 1} samples, RK4 substeps=1; error = "
                  "best model's rms error / rms of ref; batch and loop identical: "
                  f"{batch[0]['identical']}, diverged: {batch[0]['diverged']})",
                  f"{'method':<34} {'models':>6} {'seconds':>9} {'cpu s':>9} {'ms/model':>9} "
                  f"{'x batch':>8}"]
        for row in batch:
            lines.append(f"{row['method']:<34} {row['models']:>6} {row['seconds']:>9.4g} "
                         f"{row['cpu_seconds']:>9.4g} {1e3 * row['seconds'] / row['models']:>9.3g} "
                         f"{row['seconds'] / batch[0]['seconds']:>8.3g}")
    return lines


def _identify_lines(rows: list[dict]) -> list[str]:
    """One identify call, compiled search against the plain loop (extrapolated)."""
    if not rows:
        return []
    lines = ["", f"One nlrdm.identify.identify call ({rows[0]['record']}; modes 1-3): compiled "
             "search vs the same search by the plain lstsq loop*",
             f"{'library':<16} {'n':>3} {'N':>6} {'subsets':>8} {'identify s':>10} "
             f"{'search s':>9} {'loop search s*':>14} {'identify w/ loop s*':>19} {'x':>8}"]
    for row in rows:
        lines.append(f"{row['library']:<16} {row['n_terms']:>3} {row['n_samples']:>6} "
                     f"{row['subsets']:>8} {row['seconds']:>10.3f} {row['search_seconds']:>9.4f} "
                     f"{row['plain_search_seconds']:>14.4g} {row['plain_identify_seconds']:>19.4g} "
                     f"{row['plain_identify_seconds'] / row['seconds']:>8.3g}")
    lines.append(f"* timed on {rows[0]['plain_extrapolated_from']} random subsets of the call's "
                 "own problem and extrapolated to all; identify w/ loop = identify - search + loop.")
    return lines


def bench_section(quick: bool = False) -> tuple[str, dict]:
    """The report's speed section (markdown) and its numbers, from one :func:`run_bench` run."""
    result = run_bench(quick)
    rules = run_rule_check(noises=(0.1, 1.0, 5.0), seeds=(0, 1)) if quick else run_rule_check()
    text = "\n".join([
        "## Speed: exhaustive search, branch and bound, simulation", "",
        "Measured side by side in one run by `python -m study bench"
        f"{' --quick' if quick else ''}` on this machine (its load average is printed: the cores "
        "are shared). The plain loop is timed on a sample of subsets and extrapolated; "
        "`identical` says the fast search's best subset of each size scores the same as the "
        "loop's (rtol 1e-9) and no checked subset beats it. Simulation: every integrator is brought "
        f"to a relative error of about {SIM_TARGET_ERROR:g} against the same fine reference "
        "(the loosest step or tolerance that reaches it) and timed there; the inputs are "
        "linear between samples, as for measured data, in both the compiled code and the "
        "Python right-hand side.", "",
        "```", print_bench(result), "```", "",
        "## The search's selection rule against known sparse models", "",
        f"Fraction of {rules['cases']} cases (4 sparse modal equations x noise levels x seeds, "
        "white and coloured noise) in which the rule's model is exactly the true support; "
        "tolerance (0, 0) is the bare minimum of the half-split NMSE "
        f"(default: {rules['default']}; `python -m study.bench --rules`).", "",
        "| relative | absolute (NMSE %) | white noise | coloured noise |", "|---|---|---|---|",
        *[f"| {r['tolerance'][0]:g} | {r['tolerance'][1]:g} | {r['white']:.2f} | "
          f"{r['coloured']:.2f} |" for r in rules["rates"]], ""])
    return text, {**result, "rules": rules}


def run_rule_check(noises: tuple[float, ...] = (0.1, 0.5, 1.0, 2.0, 5.0),
                   seeds: tuple[int, ...] = (0, 1, 2, 3, 4),
                   tolerances: tuple[tuple[float, float], ...] = (
                       (0.0, 0.0), (1e-3, 0.0), (0.01, 0.0), (0.02, 1e-4), (0.05, 0.0),
                       (0.05, 1e-4), (0.1, 1e-4), (0.2, 0.0), (0.5, 0.0), (1.0, 0.0)),
                   n_samples: int = 10_000) -> dict:
    """How often each rule returns the true support of :data:`SYSTEMS`, white and coloured noise.

    Returns
    -------
    dict
        ``{"cases": int, "rates": [{"tolerance": [rel, abs], "white": rate, "coloured": rate}]}``
        where a rate is the fraction of (system, noise, seed) cases whose chosen subset is exactly
        the true support; ``(0, 0)`` is the bare minimum.
    """
    hits = {(tol, colour): 0 for tol in tolerances for colour in (False, True)}
    cases = 0
    for system in SYSTEMS.values():
        for noise in noises:
            for seed in seeds:
                cases += 1
                for colour in (False, True):
                    problem = sparse_problem(system, noise, seed, n_samples, colour)
                    result = exhaustive_search(problem)
                    truth = set(system.terms)
                    for tol in tolerances:
                        chosen = choose_model(result.best_per_size, "tolerance", tol)
                        hits[tol, colour] += set(chosen.terms) == truth
    return {"cases": cases, "default": list(DEFAULT_TOLERANCE),
            "rates": [{"tolerance": list(tol), "white": hits[tol, False] / cases,
                       "coloured": hits[tol, True] / cases} for tol in tolerances]}


def main(argv: list[str] | None = None) -> int:
    """``python -m study bench [--json] [--quick] [--rules]``."""
    parser = argparse.ArgumentParser(prog="python -m study bench")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="fewer sizes and repeats")
    parser.add_argument("--rules", action="store_true", help="the selection-rule check instead")
    args = parser.parse_args(argv)
    result = run_rule_check() if args.rules else run_bench(args.quick)
    if args.json or args.rules:
        print(json.dumps(result, indent=1))
    else:
        print(print_bench(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
