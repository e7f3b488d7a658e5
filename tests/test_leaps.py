"""Branch and bound against the exhaustive search, which is itself checked against lstsq."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nlrdm.errors import OptionError
from nlrdm.nonlinear.regression import RegressionProblem
from nlrdm.nonlinear.selection.branch_and_bound import branch_and_bound_search
from nlrdm.nonlinear.selection.exhaustive import exhaustive_search, mask_columns
from study.bench.systems import SYSTEMS, bench_problem, five_mode_problem, sparse_problem


def _scored_on_train(problem: RegressionProblem) -> RegressionProblem:
    """The same problem scored on its training half: the exhaustive NMSE is then the RSS's rank."""
    return RegressionProblem(problem.theta, problem.y, problem.forced, problem.names,
                             problem.forced_names, problem.train, problem.train)


@pytest.mark.parametrize("seed", [0, 1])
def test_kept_subsets_are_the_exhaustive_k_smallest_rss_of_each_size_n16(seed):
    problem = bench_problem(16, 2_000, seed=seed)
    scores = exhaustive_search(_scored_on_train(problem), keep_scores=True).scores
    sizes = np.array([bin(mask).count("1") for mask in range(2**16)])
    result = branch_and_bound_search(problem, max_size=16, keep_per_size=3)
    for size in range(17):
        masks = np.flatnonzero(sizes == size)
        best = {mask_columns(m) for m in masks[np.argsort(scores[masks])[:3]]}
        assert {k.columns for k in result.top if k.size == size} == best
    assert result.subsets < 2**16 // 4


def test_keeping_every_subset_gives_the_exhaustive_best_per_size_n12():
    problem = bench_problem(12, 2_000, seed=2)
    result = branch_and_bound_search(problem, max_size=12, keep_per_size=math.comb(12, 6))
    exhaustive = exhaustive_search(problem)
    assert [b.columns for b in result.best_per_size] == [b.columns for b in exhaustive.best_per_size]
    np.testing.assert_allclose([b.nmse for b in result.best_per_size],
                               [b.nmse for b in exhaustive.best_per_size], rtol=1e-9)
    assert result.subsets == 2**12


@pytest.mark.parametrize("name", ["coupled-1", "quadratic-3"])
def test_same_choice_and_curve_as_exhaustive_on_known_sparse_models(name):
    for noise, seed in ((0.5, 0), (2.0, 1)):
        problem = sparse_problem(SYSTEMS[name], noise, seed, n_samples=6_000)
        exhaustive = exhaustive_search(problem, max_size=8)
        result = branch_and_bound_search(problem, max_size=8)
        assert result.selection.terms == exhaustive.selection.terms
        assert set(result.selection.terms) == set(SYSTEMS[name].terms)
        for fast, full in zip(result.best_per_size, exhaustive.best_per_size):
            assert fast.nmse >= full.nmse * (1 - 1e-12)


def test_finds_the_true_terms_among_50_candidates():
    problem = five_mode_problem(8_000, seed=3, damping=True)
    result = branch_and_bound_search(problem, max_size=6)
    assert problem.n_candidates == 50
    assert set(result.selection.terms) == {"p1^3", "p1^2*p2", "p1*p3^2"}
    assert result.selection.method == "leaps"


@pytest.mark.parametrize("options", [{"max_size": 11}, {"max_size": 3, "keep_per_size": 0},
                                     {"max_size": 3, "rule": "aic"}])
def test_bad_options_raise_option_error(options):
    with pytest.raises(OptionError):
        branch_and_bound_search(bench_problem(10, 500), **options)
