"""What every baseline shares: the forced columns partialled out, and the choice along a path.

Each method generates a path of candidate models (thresholds, steps) on the training half; the
model is then chosen along that path by one tolerance rule on the validation half, the same rule
for every method, so that the comparison measures the path a method proposes and nothing else.
The rule is applied to one of two scores: the equation error of each path model's refit
(:func:`choose_on_path`, the default) or its windowed simulation error
(:func:`choose_by_simulation_on_path`, the score of
:mod:`nlrdm.nonlinear.selection.by_simulation`), so that a method's path can be chosen along
exactly as the exhaustive search's front is.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from time import perf_counter

import numpy as np

from nlrdm.errors import IdentificationError, OptionError
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.by_simulation import SIMULATION_TOLERANCE, ShootingData, models_errors
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE, choose_size
from nlrdm.simulation.shooting import WindowedError


@dataclass(frozen=True)
class Residualised:
    """Training rows of a problem with the forced columns partialled out.

    By the Frisch-Waugh-Lovell theorem, least squares on these columns gives the same candidate
    coefficients and the same residual as least squares with the forced columns in the model, so a
    method that knows nothing of forced columns (a pysindy optimizer, sysidentpy's ERR) can run
    on them while ``c`` and ``k`` stay in, unpenalised and unthresholded.

    Parameters
    ----------
    theta : ndarray, shape (n_train, n_candidates)
        Candidate columns minus their projection on the forced columns, scaled to unit norm.
    y : ndarray, shape (n_train,)
        Target minus its projection on the forced columns, scaled to unit norm.
    column_norms : ndarray, shape (n_candidates,)
        Norms of the residualised candidate columns before scaling.
    target_norm : float
        Norm of the residualised target before scaling (N).
    """

    theta: np.ndarray
    y: np.ndarray
    column_norms: np.ndarray
    target_norm: float


def partial_out(problem: RegressionProblem) -> Residualised:
    """Project the forced columns out of the candidates and the target on the training half.

    Raises
    ------
    IdentificationError
        If a candidate column lies in the span of the forced columns, or the target does.
    """
    rows = problem.train
    forced = problem.forced[rows]
    basis, _ = np.linalg.qr(forced / np.linalg.norm(forced, axis=0))
    theta = problem.theta[rows]
    y = problem.y[rows]
    theta = theta - basis @ (basis.T @ theta)
    y = y - basis @ (basis.T @ y)
    norms = np.linalg.norm(theta, axis=0)
    scale = np.linalg.norm(problem.theta[rows], axis=0)
    degenerate = norms <= 1e-12 * np.maximum(scale, np.finfo(float).tiny)
    if np.any(degenerate):
        names = [problem.names[j] for j in np.flatnonzero(degenerate)]
        raise IdentificationError(f"candidate terms are in the span of the forced columns: {names}")
    target_norm = float(np.linalg.norm(y))
    if target_norm == 0.0:
        raise IdentificationError("the target is explained exactly by the forced columns alone")
    return Residualised(theta / norms, y / target_norm, norms, target_norm)


def compress(residual: Residualised) -> Residualised:
    """The same least-squares problem in ``n_candidates + 1`` rows instead of ``n_train``.

    With the reduced QR ``theta = Q R``, ``|y - theta w|^2 = |Q^T y - R w|^2 + |y - Q Q^T y|^2``
    for every ``w``: the rows ``[R; 0]`` and ``[Q^T y; |y - Q Q^T y|]`` have the same Gram matrix,
    the same products with the target and the same residual norm for every coefficient vector,
    so an optimizer that sees the data only through least squares on them (STLSQ, SR3, SSR)
    returns the same coefficients (to rounding), at a cost that no longer grows with the record.
    Columns and target keep their unit norms.
    """
    theta, y = compressed_rows(residual.theta, residual.y)
    return Residualised(theta, y, residual.column_norms, residual.target_norm)


def compressed_rows(theta: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[R; 0]`` and ``[Q^T y; |y - Q Q^T y|]`` of the reduced QR ``theta = Q R``, ``y`` of
    shape (N,) or (N, 1): the same least squares as ``theta``, ``y`` in ``n + 1`` rows, the same
    column norms (:func:`compress`)."""
    q, r = np.linalg.qr(theta)
    projected = q.T @ y
    rest = np.linalg.norm(y - q @ projected, axis=0)
    return np.vstack([r, np.zeros((1, r.shape[1]))]), np.concatenate([projected, rest[None]])


def choose_on_path(sizes: Sequence[int], nmse_valid: Sequence[float],
                   tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> int:
    """Index of the smallest model whose validation NMSE is within tolerance of the path's best.

    The exhaustive search's rule (:func:`~nlrdm.nonlinear.selection.rules.choose_size`) applied
    to the best model of each size on the path: a size is acceptable when its best NMSE is at most
    ``best * (1 + relative) + absolute`` (NMSE in %), the smallest acceptable size wins, and within
    it the model with the lower NMSE.

    Parameters
    ----------
    sizes : sequence of int
        Number of candidate terms of each model on the path.
    nmse_valid : sequence of float
        Validation NMSE (%) of each model; ``inf`` marks a model that could not be fitted.
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance, as in
        :func:`~nlrdm.nonlinear.selection.exhaustive.exhaustive_search`.
    """
    if len(tolerance) != 2 or min(tolerance) < 0.0:
        raise OptionError(f"tolerance must be (relative, absolute) >= 0, got {tolerance}")
    scores = np.asarray(nmse_valid, dtype=float)
    if scores.size == 0 or not np.isfinite(scores).any():
        raise IdentificationError("no model on the path could be fitted")
    sizes = np.asarray(sizes, dtype=int)
    per_size = np.full(int(sizes.max()) + 1, np.inf)
    np.minimum.at(per_size, sizes, scores)
    size = choose_size(per_size, "tolerance", tuple(tolerance))
    same = np.flatnonzero(sizes == size)
    return int(same[np.argmin(scores[same])])


def score_path(problem: RegressionProblem, path: Sequence[tuple[int, ...]]) -> list[float]:
    """Validation NMSE (%) of the least-squares refit of every model on a path.

    A model whose columns are collinear scores ``inf`` (it cannot be chosen).
    """
    scores = []
    for columns in path:
        try:
            scores.append(problem.score(columns, problem.fit(columns)))
        except IdentificationError:
            scores.append(float("inf"))
    return scores


def select_on_path(problem: RegressionProblem, method: str, path: Sequence[tuple[int, ...]],
                   seconds_start: float,
                   tolerance: tuple[float, float] = DEFAULT_TOLERANCE,
                   details: dict | None = None) -> Selection:
    """Refit every model of a path, choose one by :func:`choose_on_path`, return its Selection.

    Parameters
    ----------
    problem : RegressionProblem
        The regression the path was generated on.
    method : str
        Method name recorded in the Selection.
    path : sequence of tuple of int
        Candidate column indices of each model on the path (duplicates are scored once).
    seconds_start : float
        ``time.perf_counter()`` when the method started.
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance of the path rule.
    details : dict, optional
        Method-specific extras; the path and its scores are added.
    """
    unique = list(dict.fromkeys(tuple(sorted(columns)) for columns in path))
    scores = score_path(problem, unique)
    chosen = choose_on_path([len(c) for c in unique], scores, tolerance)
    record = dict(details or {})
    record.update(rule="validation", tolerance=list(tolerance),
                  path=[[problem.names[j] for j in columns] for columns in unique],
                  path_nmse_valid=[s if np.isfinite(s) else None for s in scores])
    return Selection.refit(problem, method, unique[chosen], perf_counter() - seconds_start,
                           record)


def path_columns(problem: RegressionProblem, selection: Selection) -> list[tuple[int, ...]]:
    """Candidate columns of every model on the path a baseline recorded (``details["path"]``)."""
    index = {name: j for j, name in enumerate(problem.names)}
    return [tuple(sorted(index[name] for name in terms)) for terms in selection.details["path"]]


def refit_models(problem: RegressionProblem, supports: Sequence[tuple[int, ...]]
                 ) -> list[tuple[tuple[int, ...], np.ndarray | None]]:
    """``(columns, coefficients)`` of the training-half refit of each support (forced first).

    A collinear support, which cannot be refitted, gets ``None``.
    """
    models = []
    for columns in supports:
        try:
            models.append((tuple(columns), problem.fit(columns)))
        except IdentificationError:
            models.append((tuple(columns), None))
    return models


def path_errors(problem: RegressionProblem,
                models: Sequence[tuple[tuple[int, ...], np.ndarray | None]],
                data: ShootingData) -> WindowedError:
    """Windowed simulation NMSE of models given by columns and coefficients (forced first).

    All models are integrated in one batch (:func:`~nlrdm.nonlinear.selection.by_simulation.models_errors`);
    a model without coefficients (collinear) is reported as diverged, so it cannot be chosen.
    """
    n_forced = len(problem.forced_names)
    c, k = np.zeros(len(models)), np.zeros(len(models))
    coeffs = np.zeros((len(models), problem.n_candidates))
    missing = np.array([coefficients is None for _, coefficients in models], dtype=bool)
    for i, (columns, coefficients) in enumerate(models):
        if coefficients is None:
            continue
        c[i] = coefficients[problem.forced_names.index("c")]
        k[i] = coefficients[problem.forced_names.index("k")]
        coeffs[i, list(columns)] = coefficients[n_forced:]
    if not models:
        return WindowedError(nmse=np.zeros(0), diverged=np.zeros(0, dtype=bool), n_windows=0,
                             offsets=np.zeros((0, 0, data.p_inputs.shape[1])))
    errors = models_errors(data, problem.names, c, k, coeffs)
    return replace(errors, nmse=np.where(missing, np.inf, errors.nmse),
                   diverged=errors.diverged | missing)


def choose_by_simulation_on_path(sizes: Sequence[int], errors: WindowedError, fallback: int,
                                 tolerance: tuple[float, float] = SIMULATION_TOLERANCE) -> int:
    """Index of the path model the tolerance rule picks by windowed simulation NMSE.

    The rule of :func:`choose_on_path` on another score: the smallest size whose best windowed
    NMSE is within ``best * (1 + relative) + absolute``. A diverged model scores ``inf``; a path
    whose every model diverged keeps ``fallback`` (the equation rule's choice), as
    :func:`~nlrdm.nonlinear.selection.by_simulation.choose_by_simulation` does for the front.

    Parameters
    ----------
    sizes : sequence of int
        Number of candidate terms of each model on the path.
    errors : WindowedError
        Windowed simulation NMSE of each model (same order as ``sizes``).
    fallback : int
        Index returned when every model diverged.
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance.
    """
    if errors.diverged.all():
        return int(fallback)
    return choose_on_path(sizes, np.where(errors.diverged, np.inf, errors.nmse), tolerance)


def check_rule(rule: str, known: tuple[str, ...]) -> None:
    """Raise OptionError unless ``rule`` is one of ``known``."""
    if rule not in known:
        raise OptionError(f"unknown stopping rule {rule!r}; known: {', '.join(known)}")
