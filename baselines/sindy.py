"""SINDy: sparse regression with pysindy's optimizers, on our candidate columns.

Two uses of pysindy:

- :func:`select_sindy` (STLSQ), :func:`select_sindy_sr3` (SR3) and :func:`select_sindy_ssr`
  (SSR) run a pysindy optimizer directly on the problem's candidate matrix. The forced columns
  are partialled out of the candidates and the target on the training rows first
  (:func:`baselines._path.partial_out`), so ``c`` and ``k`` are never thresholded; columns and
  target are scaled to unit norm, so a threshold is a share of the non-(c, k) target, whatever
  the units of the terms; the optimizer then sees the same least squares in ``n + 1`` rows
  (:func:`baselines._path.compress`).
- :func:`fit_pysindy_model` runs pysindy's own model as a user of pysindy would: modal states,
  the modal force as control input, pysindy's differentiation, polynomial library and STLSQ, and
  reads the ``v_r'`` equation back into our term names.
"""

from __future__ import annotations

import warnings
from time import perf_counter

import numpy as np
import pysindy as ps
from scipy.linalg import LinAlgError, LinAlgWarning, cho_factor, cho_solve, solve
from sklearn import config_context

from nlrdm.errors import OptionError
from nlrdm.model.terms import parse_term
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE

from ._path import (
    Residualised,
    check_rule,
    choose_on_path,
    compress,
    compressed_rows,
    partial_out,
    select_on_path,
)

RULES = ("validation", "threshold")
SSR_RULES = ("validation", "inflection")
DIFFERENTIATION = ("finite", "smoothed")

_UNCHECKED = config_context(assume_finite=True, skip_parameter_validation=True)
"""scikit-learn's input and parameter checks off around pysindy's fits: the arrays come from a
regression problem of finite records, the parameters are ours, and on the compressed problems
(a few dozen rows) the checks cost as much as the fits. The results are identical."""


@_UNCHECKED
def select_sindy(problem: RegressionProblem, rule: str = "validation", threshold: float = 0.02,
                 alpha: float = 0.0, n_thresholds: int = 30,
                 tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> Selection:
    """SINDy with sequentially thresholded least squares (pysindy ``STLSQ``) on the training half.

    STLSQ is run on the residualised, unit-norm candidates (forced columns partialled out, never
    thresholded) for a sweep of thresholds: ``n_thresholds`` values spaced geometrically from a
    tenth of the smallest to just above the largest least-squares coefficient, plus the midpoints
    between consecutive sorted coefficient magnitudes (every threshold run by
    :func:`stlsq_supports`, pysindy's STLSQ without its per-fit overhead). Each threshold gives a
    support; the model is taken by ``rule``:

    - ``"validation"`` (default, shared by every method): the smallest support on the sweep whose
      validation NMSE is within ``best * (1 + relative) + absolute`` of the best
      (:func:`baselines._path.choose_on_path`).
    - ``"threshold"``: classical SINDy: the support STLSQ returns for the one given ``threshold``
      on the training half, no validation.

    Parameters
    ----------
    problem : RegressionProblem
        The modal equation's regression and its half split.
    rule : {"validation", "threshold"}
        Stopping rule.
    threshold : float
        Threshold of the ``"threshold"`` rule: smallest kept coefficient of a unit-norm column
        for a unit-norm target (dimensionless).
    alpha : float
        Ridge penalty of STLSQ (dimensionless, same scaling); 0 is plain STLSQ.
    n_thresholds : int
        Number of geometric thresholds in the sweep.
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance of the ``"validation"`` rule.

    Returns
    -------
    Selection
        Least-squares refit of the chosen support (with c and k) on the training half.
    """
    if alpha < 0.0:
        raise OptionError(f"alpha must be non-negative, got {alpha}")
    optimizer = ps.STLSQ(alpha=alpha)
    return _select_thresholded(problem, "sindy", optimizer, rule, threshold, n_thresholds,
                               tolerance, {"optimizer": "STLSQ", "alpha": alpha})


@_UNCHECKED
def select_sindy_sr3(problem: RegressionProblem, rule: str = "validation", threshold: float = 0.02,
                     nu: float = 1.0, n_thresholds: int = 30, max_iter: int = 1000,
                     tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> Selection:
    """SINDy with sparse relaxed regularised regression (pysindy ``SR3``, L0) on the training half.

    SR3 relaxes the coefficients ``w`` to ``u`` with ``|w - u|^2 / (2 nu)`` and hard-thresholds
    ``u`` (L0 weight ``threshold^2 / (2 nu)``, i.e. threshold ``threshold`` on ``u``). It runs on
    the residualised, unit-norm candidates (c and k partialled out, never thresholded) for the
    same sweep of thresholds as :func:`select_sindy`; the model is taken by ``rule``:

    - ``"validation"`` (default, shared by every method): the smallest support on the sweep whose
      validation NMSE is within ``best * (1 + relative) + absolute`` of the best.
    - ``"threshold"``: classical: the support SR3 returns for the one given ``threshold``.

    SR3 runs that stop at ``max_iter`` without meeting pysindy's tolerance are counted in
    ``details["not_converged"]`` rather than raised. Every threshold of the sweep is run at once
    (:func:`sr3_supports`): pysindy's SR3 iteration, one column per threshold, each stopped at
    its own convergence, so each support is the one pysindy's ``SR3.fit`` returns for it alone.

    Parameters
    ----------
    problem : RegressionProblem
        The modal equation's regression and its half split.
    rule : {"validation", "threshold"}
        Stopping rule.
    threshold : float
        Threshold of the ``"threshold"`` rule on the relaxed coefficients (dimensionless, as in
        :func:`select_sindy`).
    nu : float
        Relaxation parameter of SR3 (dimensionless).
    n_thresholds : int
        Number of geometric thresholds in the sweep.
    max_iter : int
        Iteration limit of each SR3 run.
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance of the ``"validation"`` rule.
    """
    if nu <= 0.0 or max_iter < 1:
        raise OptionError(f"bad SR3 options: nu={nu}, max_iter={max_iter}")
    optimizer = ps.SR3(regularizer="L0", relax_coeff_nu=nu, max_iter=max_iter, unbias=True)
    return _select_thresholded(problem, "sindy_sr3", optimizer, rule, threshold, n_thresholds,
                               tolerance, {"optimizer": "SR3", "nu": nu})


def _select_thresholded(problem: RegressionProblem, method: str, optimizer: ps.STLSQ | ps.SR3,
                        rule: str, threshold: float, n_thresholds: int,
                        tolerance: tuple[float, float], details: dict) -> Selection:
    """Run a thresholding optimizer at one threshold, or along a sweep chosen by validation."""
    check_rule(rule, RULES)
    if n_thresholds < 2 or threshold < 0.0:
        raise OptionError(f"bad threshold options: n_thresholds={n_thresholds}, "
                          f"threshold={threshold}")
    start = perf_counter()
    residual = compress(partial_out(problem))
    thresholds = (np.array([threshold]) if rule == "threshold"
                  else threshold_sweep(residual.theta, residual.y, n_thresholds))
    sweep = sr3_supports if isinstance(optimizer, ps.SR3) else stlsq_supports
    path, converged = sweep(residual, optimizer, thresholds)
    details = dict(details, thresholds=thresholds.tolist(), not_converged=int(np.sum(~converged)))
    if rule == "threshold":
        details["rule"] = rule
        return Selection.refit(problem, method, path[0], perf_counter() - start, details)
    return select_on_path(problem, method, path, start, tolerance, details)


def stlsq_supports(residual: Residualised, optimizer: ps.STLSQ, thresholds: np.ndarray
                   ) -> tuple[list[tuple[int, ...]], np.ndarray]:
    """Supports pysindy's STLSQ keeps at each threshold, and whether each run converged.

    pysindy's ``STLSQ.fit`` and ``STLSQ._reduce`` without their per-fit overhead (input checks,
    axes arrays, warnings; a millisecond a ridge solve on these few rows): from the
    least-squares start, the ridge fit on the kept columns, then the columns whose coefficient
    is at least the threshold, until no column is dropped, the kept set repeats, or every
    column is gone (converged), or ``n + 2`` iterations (``max_iter``, as :func:`select_sindy`
    sets it; not converged: a dropped column never returns, so that limit is only a guard).
    The ridge fit is scikit-learn's ``ridge_regression`` as STLSQ calls it (:func:`_ridge_fit`);
    thresholds that reach the same kept set share its fit. The supports and convergence flags
    are those of ``STLSQ.fit`` at each threshold alone (tested).

    Parameters
    ----------
    residual : Residualised
        The (compressed) residualised problem.
    optimizer : pysindy.STLSQ
        Its ``alpha`` (ridge penalty) is used.
    thresholds : ndarray, shape (T,)
        Thresholds on the coefficients.

    Returns
    -------
    supports : list of tuple of int
        Candidate columns kept at each threshold.
    converged : ndarray of bool, shape (T,)
    """
    x, y = residual.theta, residual.y
    fits: dict[bytes, np.ndarray] = {}

    def fit(kept: np.ndarray) -> np.ndarray:
        key = kept.tobytes()
        if key not in fits:
            fits[key] = _ridge_fit(np.ascontiguousarray(x[:, kept]), y, optimizer.alpha)
        return fits[key]

    start = np.linalg.lstsq(x, y, rcond=None)[0] != 0.0
    runs = [_stlsq_run(fit, start, float(threshold)) for threshold in thresholds]
    return [support for support, _ in runs], np.array([done for _, done in runs], dtype=bool)


def _stlsq_run(fit, start: np.ndarray, threshold: float) -> tuple[tuple[int, ...], bool]:
    """One threshold's STLSQ iterations (``fit(kept)``: the ridge fit on the kept columns) from
    the least-squares start, whose nonzero columns are ``start``: the support, and whether it
    converged."""
    n = start.size
    kept, previous, coef = np.ones(n, dtype=bool), start, np.zeros(n)
    for _ in range(n + 2):
        if not kept.any():
            return (), True
        coef = np.zeros(n)
        coef[kept] = fit(kept)
        kept = np.abs(coef) >= threshold
        coef[~kept] = 0.0
        if kept.all() or np.array_equal(coef != 0.0, previous):
            return _support(np.abs(coef) > 1e-14), True
        previous = coef != 0.0
    return _support(np.abs(coef) > 1e-14), False


def _ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float) -> np.ndarray:
    """scikit-learn's ``ridge_regression(x, y, alpha)`` for a dense ``x`` with at least as many
    rows as columns, as its ``"auto"`` solver computes it: the Cholesky solve of
    ``(x^T x + alpha I) w = x^T y``, or its SVD solver where that matrix is singular."""
    gram = x.T @ x
    gram.flat[:: x.shape[1] + 1] += alpha
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LinAlgWarning)
            return solve(gram, x.T @ y[:, None], assume_a="pos", overwrite_a=True).ravel()
    except LinAlgError:
        u, s, vt = np.linalg.svd(x, full_matrices=False)
        kept = s > 1e-15
        d = np.zeros(s.size)
        d[kept] = s[kept] / (s[kept] ** 2 + alpha)
        return vt.T @ (d * (u.T @ y))


def sr3_supports(residual: Residualised, optimizer: ps.SR3, thresholds: np.ndarray
                 ) -> tuple[list[tuple[int, ...]], np.ndarray]:
    """Supports pysindy's L0 SR3 keeps at each threshold, and whether each run converged.

    pysindy's ``SR3._reduce`` for every threshold at once: from the least-squares start,
    ``w = (X^T X + I / nu)^{-1} (X^T y + u / nu)`` by the same Cholesky solve, ``u`` the hard
    threshold of ``w`` at ``sqrt(2 lambda nu)`` with ``lambda = threshold^2 / (2 nu)``
    (``SR3.calculate_l0_weight``), until ``|u_k - u_{k-1}| / nu < tol`` or ``max_iter``; each
    threshold's column stops at its own convergence, as its own fit would. The support is where
    ``|u| > 1e-14`` (pysindy's ``ind_``, which its unbiasing refits). The supports and convergence
    flags are those of ``SR3.fit`` at each threshold alone (tested); one fit per threshold, each
    a Python loop that also evaluates the objective at every iteration, is what
    ``python -m study bench`` times it against.

    Parameters
    ----------
    residual : Residualised
        The (compressed) residualised problem.
    optimizer : pysindy.SR3
        Its ``relax_coeff_nu``, ``max_iter`` and ``tol`` are used.
    thresholds : ndarray, shape (T,)
        Hard thresholds on the relaxed coefficients.

    Returns
    -------
    supports : list of tuple of int
        Candidate columns kept at each threshold.
    converged : ndarray of bool, shape (T,)
        Whether each run met the tolerance within ``max_iter``.
    """
    nu, x, y = optimizer.relax_coeff_nu, residual.theta, residual.y[:, None]
    cut = np.sqrt(2 * (optimizer.calculate_l0_weight(thresholds, nu) * nu))
    cho = cho_factor(x.T @ x + np.diag(np.full(x.shape[1], 1.0 / nu)))
    x_transpose_y = x.T @ y
    coef = np.repeat(np.linalg.lstsq(x, y, rcond=None)[0], thresholds.size, axis=1)
    active = np.arange(thresholds.size)
    converged = np.zeros(thresholds.size, dtype=bool)
    for _ in range(optimizer.max_iter):
        if active.size == 0:
            break
        last = coef[:, active]
        full = cho_solve(cho, x_transpose_y + last / nu)
        sparse = full * (np.abs(full) > cut[active])
        coef[:, active] = sparse
        done = np.sqrt(np.sum((sparse - last) ** 2, axis=0)) / nu < optimizer.tol
        converged[active[done]] = True
        active = active[~done]
    return [_support(np.abs(column) > 1e-14) for column in coef.T], converged


@_UNCHECKED
def select_sindy_ssr(problem: RegressionProblem, rule: str = "validation", alpha: float = 0.0,
                     tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> Selection:
    """SINDy with stepwise sparse regression (pysindy ``SSR``) on the training half.

    SSR starts from every (residualised, unit-norm) candidate and zeroes the smallest coefficient
    at each step, refitting the rest, down to one term; its history is the path (the empty
    model is added at the end). The model is taken by ``rule``:

    - ``"validation"`` (default, shared by every method): the smallest model on the path whose
      validation NMSE is within ``best * (1 + relative) + absolute`` of the best.
    - ``"inflection"``: pysindy's own choice along its history (the inflection point of the
      training error, Boninsegna et al. 2018), no validation.

    Parameters
    ----------
    problem : RegressionProblem
        The modal equation's regression and its half split.
    rule : {"validation", "inflection"}
        Stopping rule.
    alpha : float
        Ridge penalty of SSR (dimensionless); 0 is plain least squares.
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance of the ``"validation"`` rule.
    """
    check_rule(rule, SSR_RULES)
    if alpha < 0.0:
        raise OptionError(f"alpha must be non-negative, got {alpha}")
    start = perf_counter()
    residual = compress(partial_out(problem))
    optimizer = ps.SSR(alpha=alpha, max_iter=max(problem.n_candidates, 1), unbias=True)
    optimizer.fit(residual.theta, residual.y)
    path = [_support(coef) for coef in optimizer.history_] + [()]
    details = {"optimizer": "SSR", "alpha": alpha}
    if rule == "validation":
        return select_on_path(problem, "sindy_ssr", path, start, tolerance, details)
    details["rule"] = rule
    return Selection.refit(problem, "sindy_ssr", _support(optimizer.coef_),
                           perf_counter() - start, details)


def threshold_sweep(theta: np.ndarray, y: np.ndarray, n_thresholds: int) -> np.ndarray:
    """Geometric thresholds spanning the least-squares coefficients, plus their midpoints."""
    magnitudes = np.sort(np.abs(np.linalg.lstsq(theta, y, rcond=None)[0]))
    if magnitudes.size == 0:
        return np.zeros(1)
    low = max(magnitudes[0], 1e-12 * magnitudes[-1]) / 10.0
    grid = np.geomspace(low, 1.1 * magnitudes[-1], n_thresholds)
    midpoints = 0.5 * (magnitudes[1:] + magnitudes[:-1])
    return np.unique(np.concatenate([[0.0], grid, midpoints]))


def _support(coef: np.ndarray) -> tuple[int, ...]:
    return tuple(int(j) for j in np.flatnonzero(np.ravel(coef) != 0.0))


@_UNCHECKED
def fit_pysindy_model(t: np.ndarray, p: np.ndarray, v: np.ndarray, force: np.ndarray,
                      mass: float, mode: int, problem: RegressionProblem,
                      threshold: float | None = None, degree: int = 3,
                      differentiation: str = "finite", n_thresholds: int = 20,
                      tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> Selection:
    """pysindy's own model on the modal states, read back into the problem's terms.

    pysindy's differentiation, ``PolynomialLibrary`` and ``STLSQ`` as ``SINDy.fit`` runs them,
    on the one equation read back (:func:`_fit_stlsq`); STLSQ gets the library's training rows
    QR-compressed (:func:`baselines._path.compressed_rows`), which changes its least squares by
    rounding only (tested against ``ps.SINDy.fit``; on the comparison's first three seeds, 36
    problems: the same paths and choices, the chosen model's NMSE within 4e-6 relative, the
    polynomial library's conditioning amplifying the rounding).

    The states are every mode's displacement ``p_j`` and the appropriated mode's velocity ``v_r``
    (feature names ``p1, p2, ..., v<r>``), the control input ``u`` is the modal force ``f_r``
    (name ``f``), the library is ``PolynomialLibrary(degree, include_bias=False)`` over states and
    input, the optimizer ``STLSQ(normalize_columns=True)``, and the derivatives come from pysindy's
    ``FiniteDifference`` or ``SmoothedFiniteDifference`` on the whole record. The model is fitted on
    the problem's training rows. Its ``v_r'`` equation ``v_r' = sum xi_j theta_j`` is converted to
    the left-hand-side convention of Eq. 15 with the modal mass: ``c = -m xi_{v_r}``,
    ``k = -m xi_{p_r}``, ``A_j = -m xi_j`` for the terms in ``problem.names``. Terms pysindy keeps
    that are not candidates of the problem (products with ``f`` or ``v_r``, linear ``p_j`` of other
    modes) cannot be expressed there: they are listed in ``details["unmapped"]`` and left out of
    the scored model; ``details["force_coefficient_times_mass"]`` is ``m xi_f`` (1 if pysindy
    found the force term exactly).

    Threshold rule: with ``threshold`` given, pysindy's classical fixed threshold (units of
    ``v_r'`` per unit-norm library column); otherwise ``n_thresholds`` thresholds spaced
    geometrically over the magnitudes of the normalised least-squares coefficients are swept and
    the model is chosen by the shared validation rule on the number of nonzero terms of the
    ``v_r'`` equation (:func:`baselines._path.choose_on_path`). Every model of the sweep is kept
    in ``details`` (``path``: its terms; ``path_coefficients``: pysindy's own coefficients, forced
    first; ``path_sizes``: its nonzero count), so that a caller can choose along the same sweep
    by another score.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Uniform sample times (s) of the record the problem was built from.
    p, v : ndarray, shape (N, R)
        Modal displacements (m) and velocities (m/s).
    force : ndarray, shape (N,)
        Modal force of the appropriated mode (N).
    mass : float
        Modal mass of the appropriated mode (kg).
    mode : int
        Appropriated mode r, from 1.
    problem : RegressionProblem
        Regression of the same record: its train rows fit pysindy, its validation rows score it.
    threshold : float, optional
        Fixed STLSQ threshold (classical rule); ``None`` sweeps thresholds (validation rule).
    degree : int
        Degree of the polynomial library.
    differentiation : {"finite", "smoothed"}
        pysindy differentiation method.
    n_thresholds : int
        Size of the threshold sweep.
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance of the validation rule.
    """
    start = perf_counter()
    if differentiation not in DIFFERENTIATION:
        raise OptionError(f"unknown differentiation {differentiation!r}; "
                          f"known: {', '.join(DIFFERENTIATION)}")
    if not 1 <= mode <= p.shape[1]:
        raise OptionError(f"mode {mode} is not among the {p.shape[1]} modes of p")
    if not set(problem.forced_names) <= {"c", "k"}:
        raise OptionError(f"pysindy's model reads back c and k only, not {problem.forced_names}")
    lengths = {len(t), len(p), len(v), len(force), len(problem.y)}
    if len(lengths) != 1:
        raise OptionError(f"t, p, v, force and the problem differ in length: {sorted(lengths)}")
    names = [f"p{j + 1}" for j in range(p.shape[1])] + [f"v{mode}"]
    x = np.column_stack([p, v[:, mode - 1]])
    method = (ps.FiniteDifference() if differentiation == "finite"
              else ps.SmoothedFiniteDifference())
    x_dot = method(x, t)
    train = problem.train
    library = ps.PolynomialLibrary(degree=degree, include_bias=False)
    theta = np.asarray(library.fit_transform(np.column_stack([x[train], force[train]])))
    features = library.get_feature_names(names + ["f"])
    # STLSQ sees the library only through least squares on unit-norm columns: the compressed
    # rows give it the same fits, thresholds and column norms at a cost free of the record length
    theta, target = compressed_rows(theta, x_dot[train, -1:])
    # STLSQ's own starting point (least squares on the unit-norm library), computed once
    start_coef = np.linalg.lstsq(theta / np.linalg.norm(theta, 2, axis=0), target, rcond=None)[0].T
    if threshold is not None:
        fits = [_fit_stlsq(theta, target, threshold, start_coef)]
    else:
        fits = [_fit_stlsq(theta, target, value, start_coef)
                for value in _model_thresholds(_fit_stlsq(theta, target, 0.0, start_coef),
                                               n_thresholds)]
    records = [_read_back(optimizer, features, mass, mode, problem) for optimizer in fits]
    if threshold is None:
        scores = [problem.score(columns, coefficients) for columns, coefficients, _ in records]
        chosen = choose_on_path([extra["n_nonzero"] for *_, extra in records], scores, tolerance)
    else:
        chosen = 0
    columns, coefficients, extra = records[chosen]
    extra.update(differentiation=differentiation, degree=degree,
                 rule="threshold" if threshold is not None else "validation",
                 path=[[problem.names[j] for j in c] for c, _, _ in records],
                 path_coefficients=[[float(a) for a in values] for _, values, _ in records],
                 path_sizes=[e["n_nonzero"] for *_, e in records])
    return Selection.from_coefficients(problem, "pysindy", columns, coefficients,
                                       perf_counter() - start, extra)


def _fit_stlsq(theta: np.ndarray, target: np.ndarray, threshold: float,
               start_coef: np.ndarray) -> ps.STLSQ:
    """pysindy's STLSQ on the library of the training rows, for the ``v_r'`` equation.

    What ``SINDy.fit`` does with the library and the derivatives, for the one equation read back:
    STLSQ thresholds and regresses each target on its own, so the ``v_r'`` row is the one a
    ``SINDy`` fit of every state's derivative gives (same support; coefficients to ~1e-12
    relative), without fitting the other states' rows. The library is built once for every
    threshold, and ``start_coef`` is the least-squares start STLSQ would compute itself.
    """
    # alpha=0: each STLSQ pass is least squares on its support, so unbiasing is a no-op
    optimizer = ps.STLSQ(threshold=threshold, alpha=0.0, normalize_columns=True, max_iter=100,
                         unbias=False, initial_guess=start_coef.copy())
    with warnings.catch_warnings():
        # a threshold above every coefficient leaves the equation empty: a model of the path
        warnings.filterwarnings("ignore", message="Sparsity parameter is too big")
        optimizer.fit(theta, target)
    return optimizer


def _model_thresholds(optimizer: ps.STLSQ, n_thresholds: int) -> np.ndarray:
    """Geometric thresholds over the normalised least-squares coefficients of the v_r' row."""
    norms = np.linalg.norm(np.asarray(optimizer.Theta_), axis=0)
    scaled = np.abs(optimizer.coef_[-1]) * norms
    scaled = scaled[scaled > 0.0]
    return np.geomspace(scaled.min() / 10.0, 1.1 * scaled.max(), n_thresholds)


def _read_back(optimizer: ps.STLSQ, features: list[str], mass: float, mode: int,
               problem: RegressionProblem) -> tuple[tuple[int, ...], np.ndarray, dict]:
    """Columns and forced-first coefficients of the v_r' equation in the problem's terms."""
    row = optimizer.coef_[-1]
    index = {name: j for j, name in enumerate(problem.names)}
    linear = {f"v{mode}": 0.0, f"p{mode}": 0.0}
    candidates: dict[int, float] = {}
    unmapped: dict[str, float] = {}
    force_coefficient = 0.0
    for feature, xi in zip(features, row, strict=True):
        if xi == 0.0:
            continue
        name = _our_name(feature)
        if feature == "f":
            force_coefficient = float(xi)
        elif name in linear:
            linear[name] = -mass * float(xi)
        elif name in index:
            candidates[index[name]] = -mass * float(xi)
        else:
            unmapped[feature] = -mass * float(xi)
    columns = tuple(sorted(candidates))
    forced = [linear[{"c": f"v{mode}", "k": f"p{mode}"}[name]] for name in problem.forced_names]
    coefficients = np.array(forced + [candidates[j] for j in columns])
    extra = {"unmapped": unmapped, "n_nonzero": int(np.count_nonzero(row)),
             "force_coefficient_times_mass": mass * force_coefficient,
             "threshold": float(optimizer.threshold), "equation": _equation(row, features)}
    return columns, coefficients, extra


def _equation(row: np.ndarray, features: list[str], precision: int = 3) -> str:
    """The right-hand side as ``SINDy.equations`` writes it (terms rounding to zero left out)."""
    terms = [f"{c: .{precision}f} {name}" for c, name in zip(row, features)
             if np.round(c, precision) != 0]
    return " + ".join(terms)


def _our_name(feature: str) -> str:
    """pysindy's feature name (``"p1^2 p2"``) in our grammar (``"p1^2*p2"``).

    Products with the force input ``f`` are not terms of ours and come back unchanged.
    """
    if any(part == "f" or part.startswith("f^") for part in feature.split(" ")):
        return feature
    return parse_term(feature.replace(" ", "*")).name
