"""Exact best subsets of each size for libraries too large to enumerate: branch and bound.

Furnival and Wilson's leaps and bounds (Technometrics 16, 1974) on the training residual sum of
squares (RSS): a depth-first walk over subsets like the exhaustive search's, where a node holds
the model ``S`` and the candidates ``f_1 .. f_m`` it may still add. Every subset below child
``i`` (``S + f_i`` plus any of ``f_{i+1} .. f_m``) has an RSS of at least ``RSS(S + f_i + ... +
f_m)``, because adding columns never raises the RSS. All those suffix bounds come from one
backward elimination of the node's Schur complement; a child whose bound cannot beat the K-th best
RSS already found for any size it could reach is never entered. The candidates of each node are
ordered by their single-column RSS reduction, best first, so the later children (which lack the
strong terms) have high bounds and are cut.

The walk returns, exactly, the ``keep_per_size`` smallest-RSS subsets of every size up to
``max_size``; then each size's kept subsets are scored on the validation half, and the best of
each size and the rule's choice come out as from
:func:`~nlrdm.nonlinear.selection.exhaustive.exhaustive_search`.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from nlrdm.errors import OptionError
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.exhaustive import PIVOT_TOL, SearchResult, gram_problem, mask_columns
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE, RULES, SizeBest, choose_model, describe_rule

BOUND_SLACK = 1e-10
"""Relative margin by which a bound must exceed the K-th best RSS to cut: round-off never cuts."""


@njit(cache=True)
def _eliminate(a, k, lo, out, row):  # pragma: no cover - compiled
    """Schur complement of pivot ``k`` for the upper triangle of indices ``lo`` .. end."""
    m = a.shape[0]
    piv = a[k, k]
    for j in range(lo, m):
        row[j] = a[k, j] / piv
    for i in range(lo, m):
        aki = a[k, i]
        for j in range(i, m):
            out[i, j] = a[i, j] - aki * row[j]


@njit(cache=True)
def _suffix_bounds(a, m, tol, bound, work, row):  # pragma: no cover - compiled
    """``bound[i] = RSS(S + f_i + ... + f_{m-1})`` for i = 0 .. m, from the node's matrix ``a``.

    ``a`` has the candidates at 0 .. m-1 and ``y`` at m. Eliminating them last to first leaves the
    residual of ``y`` on each suffix; a collinear pivot adds nothing to the span and is passed.
    """
    n1 = m + 1
    for i in range(n1):
        for j in range(i, n1):
            work[j, i] = a[i, j]
    bound[m] = a[m, m]
    # eliminate on the lower triangle of the mirrored copy: indices below the pivot remain
    for k in range(m - 1, -1, -1):
        piv = work[k, k]
        if piv > tol:
            yk = work[m, k] / piv
            for i in range(k):
                gi = work[k, i] / piv
                for j in range(i + 1):
                    work[i, j] -= gi * work[k, j]
                work[m, i] -= yk * work[k, i]
            work[m, m] -= yk * work[m, k]
        bound[k] = work[m, m]


@njit(cache=True)
def _record(rss, mask, size, top_rss, top_mask, worst):  # pragma: no cover - compiled
    """Keep ``mask`` among the K smallest RSS of its size."""
    if rss >= top_rss[size, worst[size]]:
        return
    top_rss[size, worst[size]] = rss
    top_mask[size, worst[size]] = mask
    w = 0
    for i in range(top_rss.shape[1]):
        if top_rss[size, i] > top_rss[size, w]:
            w = i
    worst[size] = w


@njit(cache=True)
def _order(a, cand, m, tol, out, out_cand, key, order):  # pragma: no cover - compiled
    """Copy the node's matrix with its candidates sorted by single-column RSS reduction."""
    for i in range(m):
        key[i] = -a[i, m] ** 2 / a[i, i] if a[i, i] > tol else 0.0
    order[:m] = np.argsort(key[:m])
    order[m] = m
    for i in range(m + 1):
        for j in range(i, m + 1):
            oi, oj = order[i], order[j]
            out[i, j] = a[min(oi, oj), max(oi, oj)]
    for i in range(m):
        out_cand[i] = cand[order[i]]


@njit(cache=True)
def _leaps(a0, max_size, keep, tol):  # pragma: no cover - compiled
    """The walk: K smallest training RSS per size (scaled units) and the number of nodes scored."""
    n = a0.shape[0] - 1
    top_rss = np.full((max_size + 1, keep), np.inf)
    top_mask = np.full((max_size + 1, keep), -1, np.int64)
    worst = np.zeros(max_size + 1, np.int64)
    levels = max_size + 2
    mat = np.empty((levels, n + 1, n + 1))   # node matrices, candidates in node order
    raw = np.empty((levels, n + 1, n + 1))   # child matrices before ordering
    cand = np.empty((levels, n), np.int64)
    raw_cand = np.empty((levels, n), np.int64)
    bounds = np.empty((levels, n + 1))
    work = np.empty((n + 1, n + 1))
    row = np.empty(n + 1)
    key = np.empty(n)
    order = np.empty(n + 1, np.int64)
    count = np.empty(levels, np.int64)
    nxt = np.empty(levels, np.int64)
    masks = np.empty(levels, np.int64)
    for i in range(n):
        raw_cand[0, i] = i
    _record(a0[n, n], 0, 0, top_rss, top_mask, worst)
    scored = 1
    _order(a0, raw_cand[0], n, tol, mat[0], cand[0], key, order)
    _suffix_bounds(mat[0], n, tol, bounds[0], work, row)
    count[0], nxt[0], masks[0] = n, 0, 0
    level = 0
    while level >= 0:
        m = count[level]
        i = nxt[level]
        if i >= m or level >= max_size:
            level -= 1
            continue
        nxt[level] = i + 1
        reach = min(level + 1 + m - 1 - i, max_size)
        cut = True
        for s in range(level + 1, reach + 1):
            if bounds[level, i] <= top_rss[s, worst[s]] * (1.0 + BOUND_SLACK):
                cut = False
                break
        if cut or mat[level, i, i] <= tol:
            continue
        a = mat[level]
        child = level + 1
        _eliminate(a, i, i + 1, raw[child, : m + 1, : m + 1], row)
        mask = masks[level] | (np.int64(1) << cand[level, i])
        scored += 1
        _record(raw[child, m, m], mask, child, top_rss, top_mask, worst)
        rest = m - 1 - i
        if rest == 0 or child >= max_size:
            continue
        # the child's candidates are f_{i+1} .. f_{m-1}: shift them (and y) to 0 .. rest
        sub = raw[child, i + 1 : m + 1, i + 1 : m + 1]
        _order(sub, cand[level, i + 1 : m], rest, tol, mat[child, : rest + 1, : rest + 1],
               cand[child], key, order)
        _suffix_bounds(mat[child, : rest + 1, : rest + 1], rest, tol, bounds[child], work, row)
        count[child], nxt[child], masks[child] = rest, 0, mask
        level = child
    return top_rss, top_mask, scored


def branch_and_bound_search(problem: RegressionProblem, max_size: int,
                            keep_per_size: int = 5, rule: str = "tolerance",
                            tolerance: tuple[float, float] = DEFAULT_TOLERANCE,
                            pivot_tol: float = PIVOT_TOL) -> SearchResult:
    """Exact K best subsets by training RSS for every size up to ``max_size``, then validation.

    Parameters
    ----------
    problem : RegressionProblem
        Candidate columns (up to 62), forced columns, target and half split.
    max_size : int
        Largest number of candidate terms in a model.
    keep_per_size : int
        Subsets kept per size by training RSS; the best of them on the validation half is the
        size's winner (with all subsets kept this is the exhaustive answer).
    rule, tolerance : str, (float, float)
        How the model is chosen from the best-per-size curve
        (:func:`~nlrdm.nonlinear.selection.rules.choose_size`).
    pivot_tol : float
        Relative pivot below which a subset is collinear and not entered.

    Returns
    -------
    SearchResult
        ``subsets`` counts the subsets scored by RSS in the walk; ``top`` holds every kept subset
        with its validation NMSE; ``skipped`` is 0 (collinear subtrees are cut, not counted).
    """
    start = time.perf_counter()
    n = problem.n_candidates
    if not 0 <= max_size <= min(n, 62):
        raise OptionError(f"max_size must lie in 0..{min(n, 62)}, got {max_size}")
    if keep_per_size < 1:
        raise OptionError(f"keep_per_size must be a positive integer, got {keep_per_size}")
    if rule not in RULES:
        raise OptionError(f"unknown selection rule {rule!r}; expected one of {RULES}")
    gram = gram_problem(problem, pivot_tol)
    top_rss, top_mask, scored = _leaps(gram.train, max_size, keep_per_size, pivot_tol)
    kept = [_validate(problem, gram, int(mask)) for mask in top_mask.ravel() if mask >= 0]
    per_size = tuple(min((k for k in kept if k.size == s), key=lambda k: k.nmse)
                     for s in range(max_size + 1) if any(k.size == s for k in kept))
    chosen = choose_model(per_size, rule, tolerance)
    rule_text = describe_rule(rule, tolerance)
    seconds = time.perf_counter() - start
    details = {"rule": rule_text, "subsets": int(scored), "keep_per_size": keep_per_size,
               "best_per_size": [b.to_dict() for b in per_size]}
    selection = Selection.refit(problem, "leaps", chosen.columns, seconds, details)
    return SearchResult(per_size, selection, int(scored), 0, seconds, rule_text, None,
                        tuple(sorted(kept, key=lambda k: (k.size, k.nmse))))


def _validate(problem: RegressionProblem, gram, mask: int) -> SizeBest:
    """Validation NMSE of one subset from the Gram matrices (forced columns already swept)."""
    columns = mask_columns(mask)
    idx = list(columns)
    n = problem.n_candidates
    if idx:
        b = np.linalg.solve(gram.train[np.ix_(idx, idx)], gram.train[idx, n])
        sse = gram.valid[n, n] - 2.0 * b @ gram.valid[idx, n] + b @ gram.valid[np.ix_(idx, idx)] @ b
    else:
        sse = gram.valid[n, n]
    return SizeBest(len(columns), tuple(problem.names[j] for j in columns), columns,
                    float(sse * gram.sse_to_nmse))
