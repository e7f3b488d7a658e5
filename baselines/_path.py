"""What every baseline shares: the forced columns partialled out, and the choice along a path.

Each method generates a path of candidate models (thresholds, steps) on the training half; the
model is then chosen along that path by one tolerance rule on the validation half, the same rule
for every method, so that the comparison measures the path a method proposes and nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from time import perf_counter

import numpy as np

from nlrdm.errors import IdentificationError, OptionError
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE, choose_size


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


def check_rule(rule: str, known: tuple[str, ...]) -> None:
    """Raise OptionError unless ``rule`` is one of ``known``."""
    if rule not in known:
        raise OptionError(f"unknown stopping rule {rule!r}; known: {', '.join(known)}")
