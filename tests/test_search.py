"""The exhaustive search against a brute-force loop of numpy.linalg.lstsq, and its selection rule."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
import pytest

from nlrdm.errors import OptionError
from nlrdm.nonlinear.regression import RegressionProblem
from nlrdm.nonlinear.selection.exhaustive import exhaustive_search, mask_columns, select_exhaustive
from study.bench.search import plain_nmse
from study.bench.systems import SYSTEMS, bench_problem, sparse_problem, true_coefficients


def _plain_best_per_size(problem: RegressionProblem, scores: dict) -> dict[int, tuple]:
    best: dict[int, tuple] = {}
    for columns, score in scores.items():
        if len(columns) not in best or score < scores[best[len(columns)]]:
            best[len(columns)] = columns
    return best


def test_every_subset_matches_plain_lstsq_loop_n12():
    problem = bench_problem(12, 1_000, seed=3)
    result = exhaustive_search(problem, keep_scores=True)
    plain = {mask_columns(mask): plain_nmse(problem, mask_columns(mask)) for mask in range(2**12)}
    loop_scores = np.array([plain[mask_columns(mask)] for mask in range(2**12)])
    np.testing.assert_allclose(result.scores, loop_scores, rtol=1e-9)
    best = _plain_best_per_size(problem, plain)
    assert {b.size: b.columns for b in result.best_per_size} == best
    assert result.subsets == 2**12 and result.skipped == 0


@pytest.mark.parametrize("n_forced", [1, 3])
def test_every_subset_matches_plain_lstsq_loop_on_random_data_n9(n_forced):
    rng = np.random.default_rng(n_forced)
    n_samples, n = 600, 9
    mixing = np.eye(n + n_forced) + 0.5 * rng.standard_normal((n + n_forced, n + n_forced))
    columns = rng.standard_normal((n_samples, n + n_forced)) @ mixing
    y = columns @ rng.standard_normal(n + n_forced) + rng.standard_normal(n_samples)
    order = rng.permutation(n_samples)
    problem = RegressionProblem(columns[:, n_forced:], y, columns[:, :n_forced],
                                tuple(f"t{j}" for j in range(n)),
                                tuple(f"f{j}" for j in range(n_forced)),
                                np.sort(order[:300]), np.sort(order[300:]))
    result = exhaustive_search(problem, keep_scores=True)
    loop = [plain_nmse(problem, mask_columns(mask)) for mask in range(2**n)]
    np.testing.assert_allclose(result.scores, loop, rtol=1e-9)


def test_sampled_subsets_match_plain_lstsq_loop_n20():
    problem = bench_problem(20, 2_000, seed=4)
    result = exhaustive_search(problem, keep_scores=True)
    masks = np.random.default_rng(0).choice(2**20, size=150, replace=False)
    loop = [plain_nmse(problem, mask_columns(mask)) for mask in masks]
    np.testing.assert_allclose(result.scores[masks], loop, rtol=1e-9)
    for best in result.best_per_size:
        assert math.isclose(best.nmse, plain_nmse(problem, best.columns), rel_tol=1e-9)
        assert best.nmse == pytest.approx(np.min(result.scores[_masks_of_size(20, best.size)]),
                                          rel=1e-12)


def _masks_of_size(n: int, size: int) -> np.ndarray:
    return np.array([sum(1 << j for j in combo) for combo in combinations(range(n), size)])


def test_noise_free_sparse_model_gives_exact_terms_and_coefficients():
    system = SYSTEMS["coupled-2"]
    problem = sparse_problem(system, 0.0, seed=1, n_samples=4_000)
    selection = select_exhaustive(problem)
    truth = true_coefficients(system, problem)
    assert selection.method == "exhaustive"
    assert set(selection.terms) == set(truth)
    for name, value in truth.items():
        assert selection.coefficients[name] == pytest.approx(value, rel=1e-6)
    omega = 2 * np.pi * 7.3
    assert selection.forced["k"] == pytest.approx(omega**2, rel=1e-6)
    assert selection.forced["c"] == pytest.approx(2 * 0.01 * omega, rel=1e-6)


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_tolerance_rule_returns_true_support_where_minimum_overfits(name):
    system = SYSTEMS[name]
    overfit = 0
    for noise in (0.1, 1.0, 5.0):
        for seed in (0, 1):
            problem = sparse_problem(system, noise, seed, n_samples=6_000)
            result = exhaustive_search(problem)
            assert set(result.selection.terms) == set(system.terms), (noise, seed)
            minimum = exhaustive_search(problem, rule="minimum").selection
            overfit += len(minimum.terms) > len(system.terms)
    assert overfit >= 3


def test_coloured_noise_tolerance_rule_still_finds_true_support():
    hits = sum(set(exhaustive_search(sparse_problem(system, noise, seed, 6_000, coloured=True))
                   .selection.terms) == set(system.terms)
               for system in SYSTEMS.values() for noise in (0.5, 2.0) for seed in (0, 1))
    assert hits >= 15


@pytest.mark.parametrize(("n", "pair"), [(10, (2, 7)), (18, (2, 7)), (18, (1, 4))])
def test_collinear_subsets_are_skipped_and_counted(n, pair):
    problem = bench_problem(n, 2_000)
    theta = problem.theta.copy()
    theta[:, pair[1]] = 3.0 * theta[:, pair[0]]
    problem = RegressionProblem(theta, problem.y, problem.forced, problem.names,
                                problem.forced_names, problem.train, problem.valid)
    result = exhaustive_search(problem, keep_scores=True)
    assert result.skipped == 2 ** (n - 2)
    assert result.subsets + result.skipped == 2**n
    masks = np.arange(2**n)
    both = ((masks >> pair[0]) & 1) & ((masks >> pair[1]) & 1) == 1
    assert np.all(np.isinf(result.scores[both]))
    assert np.all(np.isfinite(result.scores[~both]))
    assert not any(set(pair) <= set(b.columns) for b in result.best_per_size)


def test_max_size_counts_binomial_subsets_and_keeps_best_of_full_search():
    problem = bench_problem(14, 2_000)
    full = exhaustive_search(problem)
    limited = exhaustive_search(problem, max_size=4)
    assert limited.subsets == sum(math.comb(14, k) for k in range(5))
    assert limited.best_per_size == full.best_per_size[:5]


@pytest.mark.parametrize("n", [12, 18])
def test_top_k_is_the_k_smallest_of_all_scores(n):
    problem = bench_problem(n, 2_000)
    result = exhaustive_search(problem, keep_scores=True, top_k=9)
    order = np.argsort(result.scores)[:9]
    assert [b.columns for b in result.top] == [mask_columns(m) for m in order]
    np.testing.assert_allclose([b.nmse for b in result.top], result.scores[order], rtol=1e-12)


def test_selection_refit_scores_agree_with_the_search():
    problem = sparse_problem(SYSTEMS["coupled-1"], 1.0, seed=2, n_samples=4_000)
    result = exhaustive_search(problem)
    chosen = next(b for b in result.best_per_size if b.terms == result.selection.terms)
    assert result.selection.nmse_valid == pytest.approx(chosen.nmse, rel=1e-9)


@pytest.mark.parametrize("options", [{"rule": "aic"}, {"max_size": 11}, {"top_k": 0},
                                     {"tolerance": (-1.0, 0.0)}, {"pivot_tol": 0.0}])
def test_bad_options_raise_option_error(options):
    with pytest.raises(OptionError):
        exhaustive_search(bench_problem(10, 500), **options)
