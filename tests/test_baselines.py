"""Tests of the structure-selection baselines: one contract over every method, then each method."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pysindy as ps
import pytest
import statsmodels.api as sm
from scipy.integrate import solve_ivp
from sklearn.exceptions import ConvergenceWarning
from sklearn.feature_selection import SequentialFeatureSelector
from sklearn.linear_model import LinearRegression
from sysidentpy.model_structure_selection import FROLS
from threadpoolctl import threadpool_limits

from baselines import (
    METHODS,
    fit_pysindy_model,
    frols,
    select,
    select_sindy,
    select_sindy_sr3,
    select_sindy_ssr,
)
from baselines._path import choose_on_path, compress, compressed_rows, partial_out
from baselines._stepwise import (
    Step,
    _rss,
    _scaled_training,
    stepwise_path,
    stop_classical,
)
from baselines.backward import select_backward
from baselines.forward import select_forward
from baselines.orthogonal import select_orthogonal
from baselines.sindy import _our_name, sr3_supports, stlsq_supports, threshold_sweep
from nlrdm.errors import IdentificationError, OptionError
from nlrdm.model.terms import evaluate
from nlrdm.nonlinear.library import build_library
from nlrdm.nonlinear.regression import RegressionProblem, split_half
from nlrdm.nonlinear.selection.rules import choose_size

TRUE_TERMS = {"p1^3": 2.0e8, "p1^2*p2": -6.0e8, "p2^3": 5.0e9}
C, K = 0.8, 1.2e3


def _modal_signals(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Three modes' displacements (m, ~1 mm) and velocities: sums of sines with random phases."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 500.0
    p = np.zeros((n, 3))
    v = np.zeros((n, 3))
    for r, (freq, amplitude) in enumerate([(4.0, 1e-3), (9.0, 3e-4), (15.0, 2e-4)]):
        for k in range(3):
            f = freq * (1.0 + 0.13 * k)
            phase = rng.uniform(0.0, 2.0 * np.pi)
            p[:, r] += amplitude / (k + 1) * np.sin(2 * np.pi * f * t + phase)
            v[:, r] += amplitude / (k + 1) * 2 * np.pi * f * np.cos(2 * np.pi * f * t + phase)
    return p, v


def _problem(n: int = 600, seed: int = 0, noise: float = 0.0,
             true: dict[str, float] = TRUE_TERMS, correlated: bool = False) -> RegressionProblem:
    """Mode-1 regression of Eq. 14 (ten cubic monomials of three modes) with a known model.

    ``correlated`` makes mode 2 half a copy of mode 1 (p2 = 0.3 p1 + 0.3 p2'), as under poor
    appropriation: the monomials in p1 and p2 become nearly collinear.
    """
    p, v = _modal_signals(n, seed)
    if correlated:
        p[:, 1] = 0.3 * p[:, 0] + 0.3 * p[:, 1]
        v[:, 1] = 0.3 * v[:, 0] + 0.3 * v[:, 1]
    terms = build_library(("cubic_stiffness", "cross_coupling"), (1, 2, 3), 1)
    names = tuple(term.name for term in terms)
    theta = evaluate(terms, p, v)
    forced = np.column_stack([v[:, 0], p[:, 0]])
    y = forced @ [C, K] + sum(a * theta[:, names.index(name)] for name, a in true.items())
    y = y + noise * np.std(y) * np.random.default_rng(seed + 1).standard_normal(n)
    train, valid = split_half(n, seed)
    return RegressionProblem(theta, y, forced, names, ("c", "k"), train, valid)


def _rescored(selection, problem: RegressionProblem) -> float:
    """Validation NMSE of a Selection's own coefficients, recomputed from scratch."""
    coefficients = np.array([selection.forced["c"], selection.forced["k"]]
                            + [selection.coefficients[name] for name in selection.terms])
    return problem.score(selection.columns(problem), coefficients)


@pytest.fixture(scope="module", autouse=True)
def _single_threaded_blas():
    # these matrices are small: on 2 shared cores, threaded BLAS is 20x slower, not faster
    with threadpool_limits(limits=1):
        yield


@pytest.fixture(scope="module")
def problem() -> RegressionProblem:
    return _problem()


@pytest.mark.parametrize("method", sorted(METHODS))
def test_contract_every_method_returns_a_consistent_selection(method, problem):
    selection = select(method, _problem(noise=0.02))
    assert set(selection.terms) <= set(problem.names)
    assert tuple(selection.coefficients) == selection.terms
    assert list(selection.terms) == sorted(selection.terms, key=problem.names.index)
    assert set(selection.forced) == {"c", "k"}
    assert np.isfinite([selection.nmse_train, selection.nmse_valid, selection.seconds]).all()
    assert selection.nmse_valid == pytest.approx(_rescored(selection, _problem(noise=0.02)),
                                                 rel=1e-12)
    json.dumps(selection.details, allow_nan=False)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_recovers_a_sparse_model_from_noise_free_data(method, problem):
    selection = select(method, problem)
    assert set(selection.terms) == set(TRUE_TERMS)
    for name, value in TRUE_TERMS.items():
        assert selection.coefficients[name] == pytest.approx(value, rel=1e-7)
    assert selection.forced["c"] == pytest.approx(C, rel=1e-7)
    assert selection.forced["k"] == pytest.approx(K, rel=1e-9)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_correlated_candidates_defeat_the_greedy_forward_methods_only(method):
    # Noise-free, p2 half a copy of p1: the true model is exact, but forward regression and FROLS
    # enter the single monomial that best explains p1^3 + p1^2*p2 + p2^3 first, a wrong term
    # they can never drop, so their path never holds the true support alone. Backward
    # elimination and the thresholding methods start from the full model, and the exhaustive
    # search sees every subset: they do find it.
    selection = select(method, _problem(n=800, seed=4, correlated=True))
    greedy_forward = method in ("forward", "orthogonal")
    assert (set(selection.terms) == set(TRUE_TERMS)) != greedy_forward
    if greedy_forward:
        assert set(selection.terms) > set(TRUE_TERMS)


def test_unknown_method_and_rule_raise_option_error(problem):
    with pytest.raises(OptionError, match="lasso"):
        select("lasso", problem)
    with pytest.raises(OptionError, match="aic"):
        select_forward(problem, rule="aic")
    with pytest.raises(OptionError, match="rho"):
        select_orthogonal(problem, rule="err", rho=1.5)


@pytest.mark.parametrize("method", sorted(set(METHODS) - {"exhaustive"}))
def test_a_zero_candidate_column_raises_identification_error_naming_it(method, problem):
    theta = problem.theta.copy()
    theta[:, 4] = 0.0
    broken = RegressionProblem(theta, problem.y, problem.forced, problem.names,
                               problem.forced_names, problem.train, problem.valid)
    with pytest.raises(IdentificationError, match=r"p1\*p2\*p3"):
        select(method, broken)


def test_partial_out_gives_the_full_regressions_candidate_coefficients():
    # Frisch-Waugh-Lovell: residualised least squares == least squares with c and k in.
    problem = _problem(noise=0.05)
    residual = partial_out(problem)
    reduced = np.linalg.lstsq(residual.theta, residual.y, rcond=None)[0]
    reduced *= residual.target_norm / residual.column_norms
    full = problem.fit(range(problem.n_candidates))[2:]
    np.testing.assert_allclose(reduced, full, rtol=1e-6)


def test_path_rule_matches_the_exhaustive_searchs_rule_per_size():
    scores = [5.0, 1.2, 1.0, 1.01, 0.99]
    sizes = [0, 1, 2, 3, 4]
    assert choose_on_path(sizes, scores, (0.02, 1e-4)) == choose_size(np.array(scores),
                                                                      tolerance=(0.02, 1e-4))
    assert choose_on_path(sizes, scores) == choose_size(np.array(scores))
    # several models of one size: the best of that size represents it
    assert choose_on_path([0, 2, 2, 3], [5.0, 3.0, 1.0, 0.995], (0.02, 0.0)) == 2


def test_forward_path_matches_sklearn_sequential_feature_selector():
    # sklearn cannot force columns: give it the residualised columns, and score on the training
    # rows themselves (one "fold" whose test set is its training set) = training RSS.
    problem = _problem(noise=0.05)
    residual = partial_out(problem)
    path = stepwise_path(problem, "forward")
    rows = np.arange(residual.y.size)
    for size in (1, 3, 5):
        selector = SequentialFeatureSelector(
            LinearRegression(fit_intercept=False), n_features_to_select=size,
            direction="forward", scoring="neg_mean_squared_error", cv=[(rows, rows)])
        selector.fit(residual.theta, residual.y)
        assert tuple(np.flatnonzero(selector.get_support())) == path[size].columns


def test_stepwise_trial_rss_on_the_compressed_design_is_statsmodels_ols_ssr_for_any_subset():
    problem = _problem(noise=0.05, correlated=True)
    design, y = _scaled_training(problem)
    compressed = compressed_rows(design, y)
    rng = np.random.default_rng(1)
    for mask in [np.zeros(10, bool), np.ones(10, bool), *(rng.random((8, 10)) < 0.5)]:
        reference = sm.OLS(y, design[:, np.concatenate([[True, True], mask])]).fit().ssr
        assert _rss(*compressed, 2, mask) == pytest.approx(reference, rel=1e-9)


def test_backward_path_matches_sklearn_sequential_feature_selector():
    problem = _problem(noise=0.05)
    residual = partial_out(problem)
    path = stepwise_path(problem, "backward")
    rows = np.arange(residual.y.size)
    for removed in (2, 6):
        selector = SequentialFeatureSelector(
            LinearRegression(fit_intercept=False), direction="backward",
            n_features_to_select=problem.n_candidates - removed,
            scoring="neg_mean_squared_error", cv=[(rows, rows)])
        selector.fit(residual.theta, residual.y)
        assert tuple(np.flatnonzero(selector.get_support())) == path[removed].columns


def test_stepwise_classical_stops_at_the_rule_on_a_handmade_path():
    path = [Step((), -1, np.nan, 10.0), Step((0,), 0, 1e-9, 5.0), Step((0, 1), 1, 0.01, 4.0),
            Step((0, 1, 2), 2, 0.3, 4.5), Step((0, 1, 2, 3), 3, 0.001, 1.0)]
    assert stop_classical(path, "forward", "pvalue", 0.05).columns == (0, 1)
    assert stop_classical(path, "forward", "pvalue", 0.005).columns == (0,)
    assert stop_classical(path, "forward", "bic", 0.05).columns == (0, 1)
    # backward: removed terms with p >= alpha go, the first significant one stops the pass
    back = [Step((0, 1, 2), -1, np.nan, 3.0), Step((0, 1), 2, 0.6, 2.5), Step((0,), 1, 1e-4, 9.0)]
    assert stop_classical(back, "backward", "pvalue", 0.05).columns == (0, 1)
    assert stop_classical(back, "backward", "bic", 0.05).columns == (0, 1)


@pytest.mark.parametrize("select_stepwise", [select_forward, select_backward])
@pytest.mark.parametrize("rule", ["pvalue", "bic"])
def test_stepwise_classical_rules_find_the_true_terms_under_noise(select_stepwise, rule):
    selection = select_stepwise(_problem(n=800, noise=0.01, seed=3), rule=rule, alpha=0.01)
    assert set(selection.terms) == set(TRUE_TERMS)
    assert selection.details["rule"] == rule


def test_frols_err_of_orthonormal_columns_is_each_columns_energy_share():
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.standard_normal((200, 5)))
    b = np.array([0.1, -3.0, 0.0, 1.0, 0.5])
    path = frols(q * [2.0, 0.5, 1.0, 7.0, 1e-3], q @ b)
    assert path.order[:4] == (1, 3, 4, 0)
    np.testing.assert_allclose(path.err[:4], np.array([9.0, 1.0, 0.25, 0.01]) / np.sum(b**2),
                               rtol=1e-10)
    np.testing.assert_allclose(path.esr[-1], 0.0, atol=1e-12)


def test_frols_total_err_equals_r_squared_of_least_squares():
    problem = _problem(noise=0.1)
    residual = partial_out(problem)
    path = frols(residual.theta, residual.y)
    fitted = residual.theta @ np.linalg.lstsq(residual.theta, residual.y, rcond=None)[0]
    np.testing.assert_allclose(np.sum(path.err), fitted @ fitted, rtol=1e-9)


def test_frols_agrees_with_sysidentpy_on_the_same_regressors():
    problem = _problem(noise=0.01)
    residual = partial_out(problem)
    ours = frols(residual.theta, residual.y)
    reference = FROLS(ylag=1, xlag=1)
    reference.max_lag = 0  # our matrix has no lags: use every row
    err, piv, _ = reference.error_reduction_ratio(residual.theta, residual.y.reshape(-1, 1),
                                                  problem.n_candidates)
    assert ours.order == tuple(int(j) for j in piv)
    np.testing.assert_allclose(ours.err, err, rtol=1e-6, atol=1e-14)


def test_orthogonal_err_rule_stops_after_the_true_terms():
    # noise-free: ESR is ~0 once the three true terms are in, and above rho before
    problem = _problem()
    selection = select_orthogonal(problem, rule="err", rho=1e-6)
    assert set(selection.terms) == set(TRUE_TERMS)
    assert 1.0 - sum(selection.details["err"][:2]) > 1e-6


def test_sindy_threshold_rule_keeps_all_at_zero_and_none_above_every_coefficient(problem):
    noisy = _problem(noise=0.05)
    assert len(select_sindy(noisy, rule="threshold", threshold=0.0).terms) == 10
    assert select_sindy(problem, rule="threshold", threshold=10.0).terms == ()
    assert set(select_sindy(problem, rule="threshold", threshold=0.02).terms) == set(TRUE_TERMS)


def test_sindy_sr3_threshold_rule_is_a_hard_threshold_on_the_relaxed_coefficients(problem):
    assert select_sindy_sr3(problem, rule="threshold", threshold=10.0).terms == ()
    selection = select_sindy_sr3(problem, rule="threshold", threshold=0.02)
    assert set(selection.terms) == set(TRUE_TERMS)
    assert selection.details["not_converged"] == 0


@pytest.mark.parametrize("max_iter", [1000, 15])
def test_sr3_sweep_at_once_gives_pysindy_sr3_fits_supports_and_convergence_threshold_by_threshold(
        max_iter):
    """Reference: pysindy's own SR3.fit, run alone at each threshold of the sweep (max_iter 15
    leaves most runs unconverged, 1000 most converged)."""
    for problem in (_problem(noise=0.05), _problem(seed=3, noise=0.3, correlated=True),
                    _duffing_record()[5]):
        residual = compress(partial_out(problem))
        thresholds = threshold_sweep(residual.theta, residual.y, 30)
        optimizer = ps.SR3(regularizer="L0", relax_coeff_nu=1.0, max_iter=max_iter, unbias=True)
        supports, converged = sr3_supports(residual, optimizer, thresholds)
        for value, support, done in zip(thresholds, supports, converged, strict=True):
            alone = ps.SR3(regularizer="L0", relax_coeff_nu=1.0, max_iter=max_iter, unbias=True,
                           reg_weight_lam=ps.SR3.calculate_l0_weight(value, 1.0))
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", ConvergenceWarning)
                alone.fit(residual.theta, residual.y)
            assert support == tuple(np.flatnonzero(alone.coef_[0]))
            assert done == (not any(w.category is ConvergenceWarning for w in caught))
        assert len(set(supports)) >= 3 and (max_iter == 1000 or not converged.all())


@pytest.mark.parametrize("alpha", [0.0, 0.05])
def test_stlsq_sweep_gives_pysindy_stlsq_fits_supports_and_convergence_threshold_by_threshold(
        alpha):
    """Reference: pysindy's own STLSQ.fit, alone at each threshold of the sweep, with the
    iteration limit select_sindy gives it (plain and ridge STLSQ; collinear columns included)."""
    for problem in (_problem(noise=0.05), _problem(seed=3, noise=0.3, correlated=True),
                    _duffing_record()[5]):
        residual = compress(partial_out(problem))
        thresholds = threshold_sweep(residual.theta, residual.y, 30)
        supports, converged = stlsq_supports(residual, ps.STLSQ(alpha=alpha), thresholds)
        for value, support, done in zip(thresholds, supports, converged, strict=True):
            alone = ps.STLSQ(alpha=alpha, threshold=value, max_iter=residual.theta.shape[1] + 2)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                alone.fit(residual.theta, residual.y)
            assert support == tuple(np.flatnonzero(alone.coef_[0]))
            assert done == (not any(w.category is ConvergenceWarning for w in caught))
        assert len(set(supports)) >= 3 and () in supports


def test_sindy_ssr_inflection_rule_returns_a_model_from_its_history(problem):
    selection = select_sindy_ssr(problem, rule="inflection")
    assert set(selection.terms) <= set(problem.names)
    assert selection.details["rule"] == "inflection"


def test_pysindy_feature_names_are_read_into_our_grammar():
    assert _our_name("p1^2 p2") == "p1^2*p2"
    assert _our_name("p2 p1^2") == "p1^2*p2"
    assert _our_name("p1 f") == "p1 f"
    assert _our_name("v1 f^2") == "v1 f^2"


def _duffing_record(n: int = 1500, fs: float = 1000.0):
    """Two modes, mode 1 cubic with a p1^2*p2 coupling, mode 2 linear driven through p1^3."""
    m, c1, k1, a1, a2 = 1.5, 1.9, 1.48e3, 1.0e8, 4.0e8
    c2, k2, b = 2.5, 5.9e3, 3.0e8
    rng = np.random.default_rng(11)
    freqs = np.linspace(3.0, 12.0, 10)
    phases = rng.uniform(0.0, 2.0 * np.pi, freqs.size)

    def force(t):
        return 0.12 * np.sum(np.sin(2 * np.pi * np.multiply.outer(t, freqs) + phases), axis=-1)

    def accelerations(t, s):
        p1, p2, v1, v2 = s
        acc1 = (force(t) - c1 * v1 - k1 * p1 - a1 * p1**3 - a2 * p1**2 * p2) / m
        acc2 = (0.4 * force(t) - c2 * v2 - k2 * p2 - b * p1**3) / m
        return acc1, acc2

    def rhs(t, s):
        return [s[2], s[3], *accelerations(t, s)]

    t = np.arange(n) / fs
    solution = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0, 0.0, 0.0], t_eval=t, method="DOP853",
                         rtol=1e-10, atol=1e-14)
    p, v = solution.y[:2].T, solution.y[2:].T
    acc1 = accelerations(t, solution.y)[0]
    terms = build_library(("cubic_stiffness", "cross_coupling"), (1, 2), 1)
    names = tuple(term.name for term in terms)
    train, valid = split_half(n, 5)
    problem = RegressionProblem(evaluate(terms, p, v), force(t) - m * acc1,
                                np.column_stack([v[:, 0], p[:, 0]]), names, ("c", "k"),
                                train, valid)
    truth = {"c": c1, "k": k1, "p1^3": a1, "p1^2*p2": a2}
    return t, p, v, force(t), m, problem, truth


@pytest.fixture(scope="module")
def duffing():
    return _duffing_record()


def test_pysindy_model_recovers_the_modal_equation_with_its_own_differentiation(duffing):
    t, p, v, force, mass, problem, truth = duffing
    selection = fit_pysindy_model(t, p, v, force, mass, 1, problem)
    assert set(selection.terms) == {"p1^3", "p1^2*p2"}
    assert selection.forced["c"] == pytest.approx(truth["c"], rel=2e-2)
    assert selection.forced["k"] == pytest.approx(truth["k"], rel=1e-3)
    for name in selection.terms:
        assert selection.coefficients[name] == pytest.approx(truth[name], rel=1e-2)
    assert selection.details["force_coefficient_times_mass"] == pytest.approx(1.0, rel=1e-3)
    assert selection.details["unmapped"] == {}
    assert selection.nmse_valid == pytest.approx(_rescored(selection, problem), rel=1e-12)
    json.dumps(selection.details, allow_nan=False)


def test_pysindy_model_is_pysindys_own_sindy_fit_on_the_training_rows(duffing):
    """Reference: ps.SINDy fitted as a user would (the whole record's derivatives, the training
    rows, the force as control input) at the threshold the validation sweep chose."""
    t, p, v, force, mass, problem, _ = duffing
    chosen = fit_pysindy_model(t, p, v, force, mass, 1, problem)
    fixed = fit_pysindy_model(t, p, v, force, mass, 1, problem, threshold=chosen.details["threshold"])
    x = np.column_stack([p, v[:, 0]])
    train = problem.train
    model = ps.SINDy(optimizer=ps.STLSQ(threshold=chosen.details["threshold"], alpha=0.0,
                                        normalize_columns=True, max_iter=100),
                     feature_library=ps.PolynomialLibrary(degree=3, include_bias=False))
    model.fit(x[train], t=t[1] - t[0], x_dot=ps.FiniteDifference()(x, t)[train], u=force[train],
              feature_names=["p1", "p2", "v1", "f"])
    row = model.coefficients()[-1]
    assert fixed.terms == chosen.terms and fixed.forced == pytest.approx(chosen.forced, rel=1e-12)
    assert fixed.details["equation"] == chosen.details["equation"]
    features = model.get_feature_names()
    theirs = {name: -mass * xi for name, xi in zip(features, row, strict=True) if xi != 0.0}
    assert set(theirs) == {"v1", "p1", "f", "p1^3", "p1^2 p2"}
    assert fixed.forced["c"] == pytest.approx(theirs["v1"], rel=1e-6)
    assert fixed.forced["k"] == pytest.approx(theirs["p1"], rel=1e-6)
    assert fixed.coefficients["p1^3"] == pytest.approx(theirs["p1^3"], rel=1e-6)
    assert fixed.coefficients["p1^2*p2"] == pytest.approx(theirs["p1^2 p2"], rel=1e-6)


def test_pysindy_fixed_threshold_is_the_classical_rule_and_can_drop_damping(duffing):
    t, p, v, force, mass, problem, _ = duffing
    loose = fit_pysindy_model(t, p, v, force, mass, 1, problem, threshold=1e6,
                              differentiation="smoothed")
    assert loose.details["rule"] == "threshold"
    assert loose.details["n_nonzero"] == 0
    assert loose.forced == {"c": 0.0, "k": 0.0}


def test_pysindy_model_rejects_bad_options(duffing):
    t, p, v, force, mass, problem, _ = duffing
    with pytest.raises(OptionError, match="spectral"):
        fit_pysindy_model(t, p, v, force, mass, 1, problem, differentiation="spectral")
    with pytest.raises(OptionError, match="mode 3"):
        fit_pysindy_model(t, p, v, force, mass, 3, problem)
    with pytest.raises(OptionError, match="length"):
        fit_pysindy_model(t[:-1], p[:-1], v[:-1], force[:-1], mass, 1, problem)
