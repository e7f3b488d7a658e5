"""Exhaustive model-structure search on a half split (section VIII, Fig. 13), fast and exact.

Every subset of the candidate columns is fitted by least squares on the training half (the
always-in columns ``c``, ``k`` are in every model) and scored by its NMSE on the validation half.

Cost after one pass over the data does not depend on the number of samples N: the Gram matrices
of both halves, ``[forced, theta, y]^T [forced, theta, y]``, are built once; then a depth-first
walk over subsets adds one column at a time with a sweep (Gauss-Jordan pivot) of two small
matrices carried down the tree:

* ``A`` -- the training Gram matrix of the columns not yet in the model, with the model's columns
  projected out (a Schur complement). Adding column ``j`` is one pivot on ``A[j, j]``.
* ``V`` -- the validation Gram matrix of the *training-regression residuals* of every remaining
  column ``c`` (and of ``y``): ``e_c = c_v - S_v beta_c``, where ``beta_c`` regresses ``c`` on
  the model's columns ``S`` on the training half and ``_v`` takes the validation rows. Adding
  ``j`` changes every residual by ``e_c <- e_c - gamma_c e_j`` with ``gamma_c = A[j, c] / A[j,
  j]``, a rank-two update of ``V``.

The validation sum of squares of the model is ``V[y, y]``, identical to ``y^T y - 2 b^T X^T y +
b^T X^T X b`` on the validation half. A child's matrices only need the columns after ``j``, so
the amortised cost per subset is a constant (about four entries of each matrix, since the
subsets with ``t`` columns still to come number ``2^(n-t)``): ~10^8 subsets/s on 2 cores.

Columns are scaled to unit norm on the training half first. A pivot ``A[j, j]`` below
``pivot_tol`` means column ``j`` is (almost) in the span of the model's other columns (its
variance inflation factor exceeds ``1 / pivot_tol``): that subset and every superset of it are
skipped and counted, never scored with garbage.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit

from nlrdm.errors import IdentificationError, OptionError
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE, RULES, SizeBest, choose_model, describe_rule

PIVOT_TOL = 1e-9
"""Relative pivot below which a subset counts as collinear (VIF > 1e9) and is skipped."""

PREFIX_BITS = 6
"""The first columns' in/out pattern splits the walk into ``2**PREFIX_BITS`` equal parallel tasks."""

PARALLEL_MIN_CANDIDATES = 17
"""Smaller libraries (under ~2 ms of walk) run on one thread: starting threads costs more."""

MAX_SCORED_CANDIDATES = 26
"""Largest library for which all 2^n scores may be kept (2^26 float64 = 512 MiB)."""



@dataclass(frozen=True)
class SearchResult:
    """What :func:`exhaustive_search` found.

    Parameters
    ----------
    best_per_size : tuple of SizeBest
        Best subset of every size 0 .. max_size that has a non-collinear subset (Fig. 13).
    selection : Selection
        Refit of the subset chosen by ``rule`` (method ``"exhaustive"``).
    subsets : int
        Number of subsets scored.
    skipped : int
        Number of subsets skipped as collinear (pivot below ``pivot_tol``).
    seconds : float
        Wall-clock time of the whole search, Gram build included.
    rule : str
        Rule that chose ``selection`` from ``best_per_size``, with its parameters.
    scores : ndarray of float, shape (2**n,), or None
        Validation NMSE (%) of every subset indexed by its bitmask (bit j = candidate j);
        ``inf`` where a subset was skipped or is larger than ``max_size``.
    top : tuple of SizeBest
        The ``top_k`` best subsets over all sizes, best first (empty unless asked).
    select : str
        The score the rule was applied to: ``"equation"`` or ``"simulation"``.
    front_simulation : tuple of float or None
        Windowed simulation NMSE (%) of each ``best_per_size`` model, ``None`` where it
        diverged; empty when the front was not simulated.
    """

    best_per_size: tuple[SizeBest, ...]
    selection: Selection
    subsets: int
    skipped: int
    seconds: float
    rule: str
    scores: np.ndarray | None = None
    top: tuple[SizeBest, ...] = ()
    select: str = "equation"
    front_simulation: tuple[float | None, ...] = ()

    def summary(self, timing: bool = True) -> dict:
        """The ``"search"`` object of ``nlrdm identify --json`` (DESIGN.md): best per size, counts.

        ``select`` names the score the rule was applied to (``"equation"`` or ``"simulation"``);
        each best-per-size row carries its windowed simulation NMSE (``None`` if it diverged)
        when the front was simulated.

        Parameters
        ----------
        timing : bool
            Include ``seconds``, the wall-clock time. A model file leaves it out, so that the
            same command writes the same bytes on every run and machine.
        """
        front = [b.to_dict() for b in self.best_per_size]
        for row, error in zip(front, self.front_simulation):
            row["nmse_simulation_windows"] = error
        summary = {"best_per_size": front, "subsets": self.subsets, "skipped": self.skipped,
                   "seconds": self.seconds, "rule": self.rule, "select": self.select}
        if not timing:
            del summary["seconds"]
        return summary


@dataclass(frozen=True)
class GramProblem:
    """The problem reduced to small matrices, with the forced columns already swept in.

    Parameters
    ----------
    train : ndarray, shape (n + 1, n + 1)
        Symmetric training Gram matrix of ``[theta, y]`` (unit-norm columns) with the forced columns
        projected out; index ``n`` is ``y``.
    valid : ndarray, shape (n + 1, n + 1)
        Validation Gram matrix of the training-regression residuals of ``[theta, y]``.
    sse_to_nmse : float
        Factor from the scaled validation sum of squares to NMSE (%).
    """

    train: np.ndarray
    valid: np.ndarray
    sse_to_nmse: float


def gram_problem(problem: RegressionProblem, pivot_tol: float = PIVOT_TOL) -> GramProblem:
    """One pass over the data: both halves' Gram matrices, scaled, with ``c`` and ``k`` swept in.

    Raises
    ------
    IdentificationError
        If a column is identically zero on the training half or the forced columns are collinear.
    """
    columns = np.hstack([problem.forced, problem.theta, problem.y[:, None]])
    train, valid = columns[problem.train], columns[problem.valid]
    norms = np.linalg.norm(train, axis=0)
    if np.any(norms == 0.0):
        labels = (*problem.forced_names, *problem.names, "the target")
        zero = [labels[j] for j in np.flatnonzero(norms == 0.0)]
        raise IdentificationError(f"identically zero on the training half: {', '.join(zero)}")
    gram_t = _gram(train) / np.outer(norms, norms)
    gram_v = _gram(valid) / np.outer(norms, norms)
    for f, name in enumerate(problem.forced_names):
        if gram_t[f, f] <= pivot_tol:
            raise IdentificationError(f"the forced column {name!r} is collinear with the others")
        _sweep(gram_t[None], gram_v[None], 0, 0, f, f + 1, np.empty(len(gram_t)))
    y_valid = problem.y[problem.valid]
    spread = y_valid.size * float(np.var(y_valid))
    if spread == 0.0:
        raise IdentificationError("NMSE is undefined: the validation target is constant")
    n_forced = len(problem.forced_names)
    return GramProblem(_symmetric(gram_t[n_forced:, n_forced:]),
                       _symmetric(gram_v[n_forced:, n_forced:]),
                       100.0 * norms[-1] ** 2 / spread)


@njit(cache=True)
def _gram(x):  # pragma: no cover - compiled
    """``x.T @ x`` on one thread, row by row.

    Not BLAS: these products are small, and on a busy machine OpenBLAS's spinning threads made
    them 30x slower (0.9 s instead of 0.03 s at N = 20,000 and 38 columns).
    """
    m = x.shape[1]
    gram = np.zeros((m, m))
    for r in range(x.shape[0]):
        for i in range(m):
            xi = x[r, i]
            for j in range(i, m):
                gram[i, j] += xi * x[r, j]
    for i in range(m):
        for j in range(i):
            gram[i, j] = gram[j, i]
    return gram


def _symmetric(upper: np.ndarray) -> np.ndarray:
    """The full symmetric matrix from its upper triangle (the sweep writes only that)."""
    return np.triu(upper) + np.triu(upper, 1).T


@njit(cache=True, inline="always")
def _sweep(a, v, src, dst, k, lo, row):  # pragma: no cover - compiled
    """Pivot column ``k`` into the model: matrices ``a[src], v[src]`` to ``a[dst], v[dst]``.

    Only the upper triangle of indices ``lo`` .. end is written:
    ``a'[i, j] = a[i, j] - a[k, i] a[k, j] / a[k, k]`` and, with ``g = a[k, :] / a[k, k]``,
    ``v'[i, j] = v[i, j] - g_i v[k, j] - g_j v[k, i] + g_i g_j v[k, k]``.
    ``row`` is scratch of shape (m,).
    """
    m = a.shape[1]
    piv = a[src, k, k]
    vkk = v[src, k, k]
    for j in range(lo, m):
        row[j] = a[src, k, j] / piv
    for i in range(lo, m):
        aki = a[src, k, i]
        gi = row[i]
        ci = v[src, k, i] - gi * vkk
        for j in range(i, m):
            a[dst, i, j] = a[src, i, j] - aki * row[j]
            v[dst, i, j] = v[src, i, j] - gi * v[src, k, j] - row[j] * ci


@njit(cache=True)
def _n_within(free, room, counts):  # pragma: no cover - compiled
    """Number of subsets of ``free`` columns with at most ``room`` of them."""
    if room < 0:
        return 0
    return counts[free, min(room, free)]


@njit(cache=True)
def _insert_top(top_sse, top_mask, worst, sse, mask):  # pragma: no cover - compiled
    """Replace the worst of the kept top-K scores by ``sse``; return the new worst's index."""
    top_sse[worst] = sse
    top_mask[worst] = mask
    worst = 0
    for i in range(top_sse.size):
        if top_sse[i] > top_sse[worst]:
            worst = i
    return worst


@njit(cache=True)
def _walk_task(task, a0, v0, n, prefix, max_size, tol, counts, best_sse, best_mask,
               scores, top_sse, top_mask):  # pragma: no cover - compiled
    """Score every subset whose first ``prefix`` columns follow the bit pattern ``task``.

    Returns (subsets scored, subsets skipped as collinear).
    """
    m = n + 1
    a = np.empty((max_size + 2, m, m))
    v = np.empty((max_size + 2, m, m))
    row = np.empty(m)
    a[0] = a0
    v[0] = v0
    size = 0
    for k in range(prefix):
        size += (task >> k) & 1
    if size > max_size:
        return 0, 0
    for k in range(prefix):
        if (task >> k) & 1:
            if a[0, k, k] <= tol:
                return 0, _n_within(n - prefix, max_size - size, counts)
            _sweep(a, v, 0, 0, k, k + 1, row)
    keep = scores.size > 0
    worst = 0
    for i in range(top_sse.size):
        if top_sse[i] > top_sse[worst]:
            worst = i
    nxt = np.empty(max_size + 2, np.int64)
    masks = np.empty(max_size + 2, np.int64)
    scored = 1
    skipped = 0
    sse = v[0, n, n]
    masks[0] = task
    if sse < best_sse[size]:
        best_sse[size] = sse
        best_mask[size] = task
    if keep:
        scores[task] = sse
    if top_sse.size > 0 and sse < top_sse[worst]:
        worst = _insert_top(top_sse, top_mask, worst, sse, task)
    level = 0
    nxt[0] = prefix
    while level >= 0:
        k = nxt[level]
        depth = size + level
        if k >= n or depth >= max_size:
            level -= 1
            continue
        nxt[level] = k + 1
        piv = a[level, k, k]
        if piv <= tol:
            skipped += _n_within(n - 1 - k, max_size - depth - 1, counts)
            continue
        gy = a[level, k, n] / piv
        sse = v[level, n, n] - 2.0 * gy * v[level, k, n] + gy * gy * v[level, k, k]
        mask = masks[level] | (np.int64(1) << k)
        scored += 1
        if sse < best_sse[depth + 1]:
            best_sse[depth + 1] = sse
            best_mask[depth + 1] = mask
        if keep:
            scores[mask] = sse
        if top_sse.size > 0 and sse < top_sse[worst]:
            worst = _insert_top(top_sse, top_mask, worst, sse, mask)
        if k + 1 < n and depth + 1 < max_size:
            _sweep(a, v, level, level + 1, k, k + 1, row)
            masks[level + 1] = mask
            nxt[level + 1] = k + 1
            level += 1
    return scored, skipped


@njit(cache=True)
def _counts(n):  # pragma: no cover - compiled
    """``counts[free, room]``: subsets of ``free`` columns with at most ``room`` of them."""
    counts = np.zeros((n + 1, n + 1), np.int64)
    for free in range(n + 1):
        binom = 1
        total = 0
        for room in range(free + 1):
            total += binom
            counts[free, room] = total
            binom = binom * (free - room) // (room + 1)
    return counts


@njit(cache=True, nogil=True)
def _walk_tasks(first, last, a0, v0, prefix, max_size, tol, counts, best_sse, best_mask,
                scores, top_sse, top_mask, scored, skipped):  # pragma: no cover - compiled
    """Tasks ``first`` .. ``last - 1`` of the walk; without the GIL, so threads run it at once."""
    n = a0.shape[0] - 1
    for task in range(first, last):
        scored[task], skipped[task] = _walk_task(
            task, a0, v0, n, prefix, max_size, tol, counts, best_sse[task], best_mask[task],
            scores, top_sse[task], top_mask[task])


def _walk(a0: np.ndarray, v0: np.ndarray, max_size: int, tol: float, keep_scores: bool,
          top_k: int) -> tuple:
    """All subsets, as ``2**prefix`` equal tasks over the first columns' in/out pattern.

    Large libraries run the tasks on ``numba.get_num_threads()`` Python threads (the compiled
    walk releases the GIL). Not numba's ``prange``: its OpenMP threads spin while they wait, which
    on a busy machine doubled both the CPU time and the wall time of the walk.
    """
    n = a0.shape[0] - 1
    threads = numba.get_num_threads() if n >= PARALLEL_MIN_CANDIDATES else 1
    prefix = min(n, PREFIX_BITS) if threads > 1 else 0
    n_tasks = 1 << prefix
    counts = _counts(n)
    best_sse = np.full((n_tasks, n + 1), np.inf)
    best_mask = np.full((n_tasks, n + 1), -1, np.int64)
    scores = np.full(2**n if keep_scores else 0, np.inf)
    top_sse = np.full((n_tasks, top_k), np.inf)
    top_mask = np.full((n_tasks, top_k), -1, np.int64)
    scored = np.zeros(n_tasks, np.int64)
    skipped = np.zeros(n_tasks, np.int64)
    arguments = (a0, v0, prefix, max_size, tol, counts, best_sse, best_mask, scores, top_sse,
                 top_mask, scored, skipped)
    if threads == 1:
        _walk_tasks(0, n_tasks, *arguments)
    else:
        chunk = max(1, n_tasks // (4 * threads))  # a few per thread: a busy core takes fewer
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(lambda first: _walk_tasks(first, first + chunk, *arguments),
                          range(0, n_tasks, chunk)))
    return best_sse, best_mask, scores, top_sse, top_mask, int(scored.sum()), int(skipped.sum())


def exhaustive_search(problem: RegressionProblem, max_size: int | None = None,
                      rule: str = "tolerance",
                      tolerance: tuple[float, float] = DEFAULT_TOLERANCE,
                      keep_scores: bool = False, top_k: int | None = None,
                      pivot_tol: float = PIVOT_TOL) -> SearchResult:
    """Score every subset of the candidate terms and choose one model (section VIII).

    Parameters
    ----------
    problem : RegressionProblem
        Candidate columns, forced columns (always in), target and half split.
    max_size : int, optional
        Largest number of candidate terms in a model (default: all ``n``).
    rule : str
        How the model is chosen from the best-per-size curve (:func:`choose_size`).
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance of the ``"tolerance"`` rule.
    keep_scores : bool
        Return the NMSE of all ``2**n`` subsets (n <= 26).
    top_k : int, optional
        Also return the ``top_k`` best subsets over all sizes.
    pivot_tol : float
        Relative pivot below which a subset is collinear and skipped.

    Returns
    -------
    SearchResult
    """
    start = time.perf_counter()
    n = problem.n_candidates
    max_size = _check_options(n, max_size, rule, tolerance, keep_scores, top_k, pivot_tol)
    gram = gram_problem(problem, pivot_tol)
    best_sse, best_mask, scores, top_sse, top_mask, scored, skipped = _walk(
        gram.train, gram.valid, max_size, pivot_tol, keep_scores, top_k or 0)
    per_size = _best_per_size(problem, best_sse, best_mask, gram.sse_to_nmse, max_size)
    top = _top(problem, top_sse.ravel(), top_mask.ravel(), gram.sse_to_nmse, top_k or 0)
    chosen = choose_model(per_size, rule, tolerance)
    rule_text = describe_rule(rule, tolerance)
    seconds = time.perf_counter() - start
    details = {"rule": rule_text, "subsets": int(scored), "skipped": int(skipped),
               "best_per_size": [b.to_dict() for b in per_size]}
    selection = Selection.refit(problem, "exhaustive", chosen.columns, seconds, details)
    return SearchResult(per_size, selection, int(scored), int(skipped), seconds, rule_text,
                        np.maximum(scores * gram.sse_to_nmse, 0.0) if keep_scores else None,
                        top)


def select_exhaustive(problem: RegressionProblem, **options) -> Selection:
    """The baseline-interface wrapper: :func:`exhaustive_search` and its chosen model."""
    return exhaustive_search(problem, **options).selection


def mask_columns(mask: int) -> tuple[int, ...]:
    """Candidate column indices of a subset bitmask (bit j = candidate j)."""
    return tuple(j for j in range(int(mask).bit_length()) if (int(mask) >> j) & 1)


def _scored(problem: RegressionProblem, mask: int, sse: float, factor: float) -> SizeBest:
    columns = mask_columns(mask)
    # a noise-free fit's sum of squares is round-off and may come out a hair below zero
    return SizeBest(len(columns), tuple(problem.names[j] for j in columns), columns,
                    max(float(sse * factor), 0.0))


def _best_per_size(problem, best_sse, best_mask, factor, max_size) -> tuple[SizeBest, ...]:
    sizes = np.arange(max_size + 1)
    task = np.argmin(best_sse[:, sizes], axis=0)
    sse, mask = best_sse[task, sizes], best_mask[task, sizes]
    found = [_scored(problem, mask[s], sse[s], factor) for s in sizes if np.isfinite(sse[s])]
    if not found:
        raise IdentificationError("every subset is collinear: no model could be scored")
    return tuple(found)


def _top(problem, top_sse, top_mask, factor, top_k) -> tuple[SizeBest, ...]:
    order = np.argsort(top_sse, kind="stable")[:top_k]
    return tuple(_scored(problem, top_mask[i], top_sse[i], factor) for i in order
                 if np.isfinite(top_sse[i]))


def _check_options(n, max_size, rule, tolerance, keep_scores, top_k, pivot_tol) -> int:
    if n > 62:
        raise OptionError(f"too many candidates for exhaustive search: {n} (at most 62; use "
                          f"branch_and_bound_search)")
    if rule not in RULES:
        raise OptionError(f"unknown selection rule {rule!r}; expected one of {RULES}")
    if len(tolerance) != 2 or min(tolerance) < 0.0:
        raise OptionError(f"tolerance must be (relative, absolute) >= 0, got {tolerance}")
    if keep_scores and n > MAX_SCORED_CANDIDATES:
        raise OptionError(f"keep_scores needs 2^{n} floats; at most {MAX_SCORED_CANDIDATES} "
                          f"candidates")
    if top_k is not None and top_k < 1:
        raise OptionError(f"top_k must be a positive integer, got {top_k}")
    if not 0.0 < pivot_tol < 1.0:
        raise OptionError(f"pivot_tol must lie in (0, 1), got {pivot_tol}")
    max_size = n if max_size is None else int(max_size)
    if not 0 <= max_size <= n:
        raise OptionError(f"max_size must lie in 0..{n}, got {max_size}")
    return max_size

