"""One loop and one boolean mask for forward regression and backward elimination.

As in scikit-learn's ``SequentialFeatureSelector``: forward starts from the empty mask and sets
one entry per step, backward starts from the full mask and clears one; in both the flip chosen is
the one that leaves the smallest training residual sum of squares (forced columns always in). For
OLS this is also the classical choice by p-value: the F statistic of a single term is
``delta RSS / sigma^2``, so the term added with the most reduction has the smallest p-value, and
the term removed with the least increase has the largest.

The trial fits of a step only compare residual sums of squares, so they are least squares on the
QR-compressed design (``n + 1`` rows, the same RSS for every subset as the whole training half);
the model each step keeps is fitted by statsmodels OLS on the training half, whose p-values and
BIC the classical rules read.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter

import numpy as np
import statsmodels.api as sm

from nlrdm.errors import IdentificationError
from nlrdm.nonlinear.regression import RegressionProblem, Selection

from ._path import check_rule, compressed_rows, select_on_path

RULES = ("validation", "pvalue", "bic")


@dataclass(frozen=True)
class Step:
    """One model on a stepwise path.

    Parameters
    ----------
    columns : tuple of int
        Candidate columns of the model, ascending.
    changed : int
        Column added (forward) or removed (backward) to reach it; -1 for the starting model.
    pvalue : float
        p-value of the changed term: in the new model when added, in the previous model when
        removed; NaN for the starting model.
    bic : float
        Bayesian information criterion of the model on the training half (statsmodels).
    """

    columns: tuple[int, ...]
    changed: int
    pvalue: float
    bic: float


def stepwise_path(problem: RegressionProblem, direction: str) -> list[Step]:
    """Every model of a forward or backward pass, from the first to the last flip of the mask.

    Parameters
    ----------
    problem : RegressionProblem
        Training half used for every fit; the forced columns are in every model.
    direction : {"forward", "backward"}
        Forward starts with no candidate, backward with all of them.

    Returns
    -------
    list of Step, length n_candidates + 1
    """
    design, y = _scaled_training(problem)
    n_forced = len(problem.forced_names)
    forward = direction == "forward"
    mask = np.full(problem.n_candidates, not forward)
    current = _ols(design, y, n_forced, mask)
    path = [Step(_columns(mask), -1, float("nan"), float(current.bic))]
    compressed = compressed_rows(design, y)
    for _ in range(problem.n_candidates):
        flips = np.flatnonzero(mask != forward)
        rss = [_rss(*compressed, n_forced, _flipped(mask, j)) for j in flips]
        changed = int(flips[int(np.argmin(rss))])
        new_mask = _flipped(mask, changed)
        fit = _ols(design, y, n_forced, new_mask)
        pvalue = _pvalue(*((fit, new_mask) if forward else (current, mask)), changed, n_forced)
        mask, current = new_mask, fit
        path.append(Step(_columns(mask), changed, pvalue, float(current.bic)))
    return path


def stop_classical(path: list[Step], direction: str, rule: str, alpha: float) -> Step:
    """The model a classical stepwise procedure stops at.

    ``"pvalue"``: forward adds terms while the added term's p-value is below ``alpha``; backward
    removes terms while the removed term's p-value is at or above ``alpha``.
    ``"bic"``: either direction goes on while the training BIC decreases, and stops at the first
    step that would increase it.
    """
    for previous, step in zip(path, path[1:], strict=False):
        if rule == "bic":
            stop = step.bic >= previous.bic
        elif direction == "forward":
            stop = step.pvalue >= alpha
        else:
            stop = step.pvalue < alpha
        if stop:
            return previous
    return path[-1]


def select_stepwise(problem: RegressionProblem, direction: str, method: str, rule: str,
                    alpha: float, tolerance: tuple[float, float]) -> Selection:
    """Run one stepwise pass and pick its model by ``rule`` (see :data:`RULES`)."""
    check_rule(rule, RULES)
    start = perf_counter()
    path = stepwise_path(problem, direction)
    details = {"direction": direction,
               "order": [problem.names[s.changed] for s in path[1:]],
               "pvalues": [s.pvalue for s in path[1:]],
               "bic": [s.bic for s in path]}
    if rule == "validation":
        return select_on_path(problem, method, [s.columns for s in path], start,
                              tolerance, details)
    stop = stop_classical(path, direction, rule, alpha)
    details.update(rule=rule, alpha=alpha)
    return Selection.refit(problem, method, stop.columns, perf_counter() - start, details)


def _scaled_training(problem: RegressionProblem) -> tuple[np.ndarray, np.ndarray]:
    """Training design (forced then all candidates) with unit-norm columns, and the target.

    Scaling changes neither residuals nor p-values; it keeps ``p^3`` (~1e-8 m^3) and ``v``
    (~1e-1 m/s) in the same numerical range for the pseudo-inverse.
    """
    design = problem.design(range(problem.n_candidates), problem.train)
    norms = np.linalg.norm(design, axis=0)
    if np.any(norms == 0.0):
        names = problem.forced_names + problem.names
        raise IdentificationError(
            f"regressors are identically zero: {[names[j] for j in np.flatnonzero(norms == 0.0)]}")
    return design / norms, problem.y[problem.train]


def _ols(design: np.ndarray, y: np.ndarray, n_forced: int, mask: np.ndarray):
    """statsmodels OLS of the forced columns plus the masked candidates.

    ``hasconst=False``: the design has no constant column, so statsmodels is told instead of
    searching for an implicit one (a rank computation per fit, half of the fit's time).
    """
    keep = np.concatenate([np.ones(n_forced, dtype=bool), mask])
    return sm.OLS(y, design[:, keep], hasconst=False).fit()


def _rss(theta: np.ndarray, y: np.ndarray, n_forced: int, mask: np.ndarray) -> float:
    """Training RSS of the least-squares fit of the forced columns plus the masked candidates,
    on the compressed rows of :func:`baselines._path.compressed_rows`."""
    keep = np.concatenate([np.ones(n_forced, dtype=bool), mask])
    columns = theta[:, keep]
    residual = y - columns @ np.linalg.lstsq(columns, y, rcond=None)[0]
    return float(residual @ residual)


def _pvalue(fit, mask: np.ndarray, column: int, n_forced: int) -> float:
    """p-value of candidate ``column`` in a fit of the forced columns plus ``mask``."""
    position = n_forced + int(np.count_nonzero(mask[:column]))
    return float(fit.pvalues[position])


def _flipped(mask: np.ndarray, column: int) -> np.ndarray:
    flipped = mask.copy()
    flipped[column] = not flipped[column]
    return flipped


def _columns(mask: np.ndarray) -> tuple[int, ...]:
    return tuple(int(j) for j in np.flatnonzero(mask))

