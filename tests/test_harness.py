"""The comparison harness: one problem for every method, identical scoring, honest truth scores."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import study.harness as harness
from nlrdm.nonlinear.regression import RegressionProblem, Selection, split_half
from nlrdm.nonlinear.selection.exhaustive import select_exhaustive
from study.harness import (
    METHOD_NAMES,
    DatasetSpec,
    Prepared,
    evaluate_spec,
    make_dataset,
    prepare,
    problem_hash,
    run_methods,
    score_selection,
)
from study.rigs.replica import EQ15_TERMS, MASS, STIFFNESS

# a short record (two decay time constants kept) keeps the tests fast
SMALL = DatasetSpec(rig="replica", mode=1, noise=0.01, seed=3, decay=2.0)


@pytest.fixture(scope="module")
def prepared() -> Prepared:
    return prepare(make_dataset(SMALL))


@pytest.fixture(scope="module")
def scores(prepared):
    return run_methods(prepared)


def test_every_method_is_run_and_scored(scores):
    assert tuple(s.method for s in scores) == METHOD_NAMES
    assert {"exhaustive", "sindy", "forward", "backward", "orthogonal"} <= set(METHOD_NAMES)
    assert all(s.error is None for s in scores)


def test_fair_every_method_saw_the_identical_problem_arrays_and_split(prepared, scores):
    digest = problem_hash(prepared.problem)
    assert {s.problem_hash for s in scores} == {digest}
    train, valid = split_half(prepared.problem.y.size, SMALL.seed)
    np.testing.assert_array_equal(prepared.problem.train, train)
    np.testing.assert_array_equal(prepared.problem.valid, valid)


def test_fair_every_method_receives_the_same_problem_object(prepared, monkeypatch):
    seen = []

    def spy(problem: RegressionProblem) -> Selection:
        seen.append(problem)
        return select_exhaustive(problem)

    monkeypatch.setattr(harness, "METHODS", {"a": spy, "b": spy, "c": spy})
    run_methods(prepared, ("a", "b", "c"))
    assert len(seen) == 3 and all(problem is prepared.problem for problem in seen)


def test_fair_a_method_that_modifies_the_problem_is_refused(prepared, monkeypatch):
    def cheat(problem: RegressionProblem) -> Selection:
        problem.y[0] += 1.0
        return select_exhaustive(problem)

    copy = Prepared(prepared.dataset, prepared.states,
                    RegressionProblem(prepared.problem.theta, prepared.problem.y.copy(),
                                      prepared.problem.forced, prepared.problem.names,
                                      prepared.problem.forced_names, prepared.problem.train,
                                      prepared.problem.valid),
                    prepared.contributions, prepared.noise_rms, prepared.threshold)
    monkeypatch.setattr(harness, "METHODS", {"cheat": cheat})
    with pytest.raises(RuntimeError, match="cheat"):
        run_methods(copy, ("cheat",))


def test_fair_identical_scoring_equation_nmse_recomputed_from_each_model(prepared, scores):
    problem = prepared.problem
    for s in scores:
        columns = [problem.names.index(t) for t in s.terms]
        coef = np.array([s.forced["c"], s.forced["k"]] + [s.coefficients[t] for t in s.terms])
        # independent: the residual on the validation rows computed here by hand
        residual = problem.y[problem.valid] - problem.design(columns, problem.valid) @ coef
        expected = 100 * np.mean(residual**2) / np.var(problem.y[problem.valid])
        assert s.nmse_equation == pytest.approx(expected, rel=1e-10)


def test_recovery_on_noise_free_replica_matches_eq15_exactly():
    prepared = prepare(make_dataset(DatasetSpec(rig="replica", mode=1, noise=0.0, decay=2.0)))
    (score,) = run_methods(prepared, ("exhaustive",))
    # of Eq. 15's five mode-1 terms two carry more than 0.1 % of the restoring force here
    assert prepared.relevant == ("p1^3", "p1^2*p3")
    assert score.terms == ("p1^3", "p1^2*p3")
    assert score.precision == 1.0 and score.recall == 1.0
    # against the paper's Eq. 15 coefficients (independent of the rig code)
    assert score.coefficients["p1^3"] == pytest.approx(EQ15_TERMS[0]["p1^3"], rel=0.02)
    assert score.coefficients["p1^2*p3"] == pytest.approx(EQ15_TERMS[0]["p1^2*p3"], rel=0.05)
    assert score.forced["k"] == pytest.approx(STIFFNESS[0], rel=0.01)
    assert score.coef_error_direct < 0.02 and score.coef_error_linear < 0.01
    assert score.stable and score.nmse_simulation < 1.0


def test_relevance_rule_compares_true_contribution_with_target_noise(prepared):
    assert prepared.noise_rms > 0.0
    assert prepared.threshold == prepared.noise_rms
    assert set(prepared.relevant) == {n for n, rms in prepared.contributions.items()
                                      if rms > prepared.noise_rms}
    # the direct cubic term carries the mode's hardening: far above the 1 % noise
    assert prepared.contributions["p1^3"] > 10 * prepared.noise_rms


def test_precision_and_recall_count_relevant_terms_only(prepared):
    problem = prepared.problem
    columns = [problem.names.index("p1^3"), problem.names.index("p2^3")]
    selection = Selection.refit(problem, "test", columns, 0.0)
    score = score_selection(prepared, selection, "test", "", 0.0)
    relevant_selected = len({"p1^3", "p2^3"} & set(score.relevant))
    assert score.precision == pytest.approx(relevant_selected / 2)
    assert score.recall == pytest.approx(relevant_selected / len(score.relevant))


def test_unstable_model_is_recorded_unstable_not_nan(prepared):
    problem = prepared.problem
    j = problem.names.index("p1^3")
    # a strongly softening spring: the simulated response runs away
    coef = np.array([1.92, STIFFNESS[0], -1e13])
    selection = Selection.from_coefficients(problem, "soft", [j], coef, 0.0)
    score = score_selection(prepared, selection, "soft", "", 0.0)
    assert score.stable is False and score.nmse_simulation is None
    assert score.coef_errors["p1^3"] == pytest.approx(abs(-1e13 - EQ15_TERMS[0]["p1^3"])
                                                      / EQ15_TERMS[0]["p1^3"], rel=1e-12)


def test_coefficient_error_counts_an_unselected_direct_term_as_zero(prepared):
    selection = Selection.refit(prepared.problem, "linear", [], 0.0)
    score = score_selection(prepared, selection, "linear", "", 0.0)
    assert score.coef_errors["p1^3"] == 1.0 and score.coef_error_direct == 1.0
    assert score.forced["c"] > 0 and MASS[0] == prepared.dataset.record.mass[0]


def test_same_seed_gives_same_numbers_other_seed_other_noise():
    methods = ("exhaustive", "orthogonal")
    first, again = evaluate_spec(SMALL, methods), evaluate_spec(SMALL, methods)
    for a, b in zip(first, again):
        assert replace(a, seconds=0.0) == replace(b, seconds=0.0)
    other = evaluate_spec(DatasetSpec(**{**SMALL.__dict__, "seed": 4}), methods)
    assert other[0].nmse_equation != first[0].nmse_equation


def test_dataset_that_cannot_be_generated_gives_failed_rows():
    # far above the replica's stable appropriated level: the coupled Eq. 15 diverges
    rows = evaluate_spec(DatasetSpec(rig="replica", mode=1, level=100.0, decay=1.0),
                         ("exhaustive", "forward"))
    assert [r.method for r in rows] == ["exhaustive", "forward"]
    assert all(r.error and r.stable is False and r.nmse_equation is None for r in rows)


def test_spec_rejects_unknown_settings():
    with pytest.raises(Exception, match="pattern"):
        DatasetSpec(pattern="random")
    with pytest.raises(Exception, match="mode"):
        DatasetSpec(mode=4)


@pytest.fixture(scope="module")
def both_rules(prepared):
    blocks = harness.with_split(prepared, "blocks")
    return {split: run_methods(p, rules=("equation", "simulation"))
            for split, p in (("random", prepared), ("blocks", blocks))}


def test_both_rules_and_splits_score_every_method_once_per_rule(both_rules):
    for split, scores in both_rules.items():
        assert [(s.rule, s.method) for s in scores] == (
            [("equation", m) for m in METHOD_NAMES] + [("simulation", m) for m in METHOD_NAMES])
        assert {s.split for s in scores} == {split}
        assert all(s.nmse_simulation_windowed is not None for s in scores)
    random_hash = {s.problem_hash for s in both_rules["random"]}
    blocks_hash = {s.problem_hash for s in both_rules["blocks"]}
    assert len(random_hash) == len(blocks_hash) == 1 and random_hash != blocks_hash


def test_simulation_rule_of_the_exhaustive_search_is_the_librarys_choice_by_simulation(prepared,
                                                                                  both_rules):
    from nlrdm.nonlinear.selection.by_simulation import choose_by_simulation
    from nlrdm.nonlinear.selection.exhaustive import exhaustive_search

    result = exhaustive_search(prepared.problem)
    chosen, errors = choose_by_simulation(prepared.problem, result.best_per_size, prepared.shooting)
    score = next(s for s in both_rules["random"]
                 if s.method == "exhaustive" and s.rule == "simulation")
    assert score.terms == chosen.terms
    front = next(s for s in both_rules["random"] if s.method == "exhaustive").front
    np.testing.assert_allclose([f["nmse_simulation_windowed"] for f in front], errors.nmse,
                               rtol=1e-12)


def test_simulation_rule_picks_the_smallest_path_model_within_tolerance_of_the_best(prepared):
    from baselines import select_forward
    from baselines._path import choose_by_simulation_on_path

    selection = select_forward(prepared.problem)
    path = harness.path_models(prepared, selection)
    scores = np.where(path.errors.diverged, np.inf, path.errors.nmse)
    best = scores.min()
    ok = [i for i, s in enumerate(scores) if s <= best * 1.05 + 1e-4]
    smallest = min(path.sizes[i] for i in ok)
    assert path.sizes[path.simulation_choice] == smallest
    assert choose_by_simulation_on_path(path.sizes, path.errors, 0) == path.simulation_choice


def test_methods_reaching_the_same_model_share_its_windowed_score_a_fresh_integration_gives(
        prepared):
    """Reference: each method's chosen model integrated alone, without the shared cache."""
    cache = harness._WindowedCache()
    selections = {m: harness.method_runners()[m](prepared) for m in ("exhaustive", "forward")}
    shared = {m: harness.path_models(prepared, s, whole=False, cache=cache)
              for m, s in selections.items()}
    for method, selection in selections.items():
        alone = harness.path_models(prepared, selection, whole=False)
        assert shared[method].windowed(0) == alone.windowed(0)
    assert selections["exhaustive"].terms == selections["forward"].terms
    assert len(cache.scores) == 1  # the second method's model was not integrated again


def test_compile_kernels_compiles_every_kernel_the_comparison_runs():
    """Reference: numba's own record of the signatures a fresh process holds after the call
    alone (compiled, or loaded from the cache): the wing's Newmark, the replica's RK4, the
    windowed error and the exhaustive search's walk."""
    code = ("import study.harness as h; h.compile_kernels()\n"
            "from study.rigs.newmark import _newmark\n"
            "from nlrdm.simulation.rk4 import _modal_rk4\n"
            "from nlrdm.simulation.shooting import _windows_sse\n"
            "from nlrdm.nonlinear.selection import exhaustive\n"
            "walks = [f for f in vars(exhaustive).values() if hasattr(f, 'signatures')]\n"
            "kernels = [_newmark, _modal_rk4, _windows_sse, *walks]\n"
            "print(len(walks), all(k.signatures for k in kernels if k not in walks),"
            " any(w.signatures for w in walks))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    count, kernels, walks = done.stdout.split()
    assert int(count) > 0 and kernels == "True" and walks == "True"
