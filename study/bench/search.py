"""Timing of the model-structure search: exhaustive, branch and bound, and one identify call.

The exhaustive search is timed against

* a plain loop of ``numpy.linalg.lstsq`` per subset (train half) and NMSE on the validation half,
  timed on a random sample of subsets and **extrapolated** to all ``2**n`` (it would take hours);
* mlxtend's ``ExhaustiveFeatureSelector`` with scikit-learn's ``LinearRegression`` on the same
  predefined half split, ``c`` and ``k`` fixed in, columns scaled to unit norm (n = 10 and the
  smaller N only, run in full: its cost per subset is linear in N, as the loop's).

Both run with one BLAS thread (threadpoolctl): on 2 shared cores a multi-threaded BLAS made the
loop 4x slower, and the fast search does not use BLAS after the Gram build. The problems are the
known sparse systems of :mod:`study.bench.systems`. :func:`bench_identify` measures what the
search's speed buys one call of :func:`nlrdm.nonlinear.identify.identify`.
"""

from __future__ import annotations

import math
import time

import numpy as np
from threadpoolctl import threadpool_limits

from nlrdm.nonlinear.identify import identify
from nlrdm.nonlinear.regression import RegressionProblem
from nlrdm.nonlinear.selection.branch_and_bound import branch_and_bound_search
from nlrdm.nonlinear.selection.exhaustive import exhaustive_search
from nlrdm.records import ModalRecord
from study.bench.systems import bench_problem, case_record, five_mode_problem, simulation_case
from study.bench.timing import median_seconds
from study.rigs import NONLINEAR_MODES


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
    """The search against the plain lstsq loop (sampled, extrapolated) and mlxtend (n = 10, the
    smaller N)."""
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
            seconds, cpu = median_seconds(lambda p=problem: exhaustive_search(p),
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
            if n_terms == 10 and n_samples == samples[0]:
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
            seconds, _ = median_seconds(
                lambda p=problem, s=max_size: branch_and_bound_search(p, s), 3)
            n = problem.n_candidates
            rows.append({"n_terms": n, "max_size": max_size, "n_samples": 20_000,
                         "subsets_scored": result.subsets,
                         "subsets_in_space": sum(math.comb(n, k) for k in range(max_size + 1)),
                         "seconds": seconds, "chosen": list(result.selection.terms)})
    return rows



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
            return identify(record, library=lib, modes=NONLINEAR_MODES, start=start)

        result = call()
        seconds, cpu = median_seconds(call, 3)
        problem = result.problem
        search_seconds, _ = median_seconds(lambda p=problem: exhaustive_search(p), 5)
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
