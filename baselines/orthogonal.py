"""Orthogonal estimation: forward orthogonal least squares with the error reduction ratio (FROLS).

Billings' FROLS (Billings, *Nonlinear System Identification*, 2013, ch. 3): the candidates are
orthogonalised one selection at a time by modified Gram-Schmidt, and the candidate whose
orthogonalised column explains the largest share of the target energy (its error reduction ratio,
ERR) enters next. The forced columns (``c``, ``k``) are partialled out first, so they are always in
and the ERR of a candidate is its share of what the forced columns leave unexplained.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter

import numpy as np

from nlrdm.errors import OptionError
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE

from ._path import check_rule, partial_out, select_on_path

RULES = ("validation", "err")


@dataclass(frozen=True)
class OrthogonalPath:
    """Order in which FROLS picks the candidates, and the ERR of each pick.

    Parameters
    ----------
    order : tuple of int
        Candidate columns in order of entry.
    err : ndarray, shape (len(order),)
        Error reduction ratio of each entry, relative to the energy of the target.
    """

    order: tuple[int, ...]
    err: np.ndarray

    @property
    def esr(self) -> np.ndarray:
        """Error-to-signal ratio ``1 - cumsum(ERR)`` after each entry, shape (len(order),)."""
        return 1.0 - np.cumsum(self.err)


def frols(psi: np.ndarray, y: np.ndarray, n_terms: int | None = None) -> OrthogonalPath:
    """Forward orthogonal least squares with the error reduction ratio.

    Parameters
    ----------
    psi : ndarray, shape (N, n)
        Regressors (any scaling; ERR is scale invariant).
    y : ndarray, shape (N,)
        Target.
    n_terms : int, optional
        Stop after this many entries (default: all regressors, or as soon as the remaining ones
        are numerically in the span of those already in).

    Returns
    -------
    OrthogonalPath
        ``ERR_j = (w_j . y)^2 / ((w_j . w_j)(y . y))`` with ``w_j`` the entering column
        orthogonalised against the previous entries.
    """
    n = psi.shape[1]
    n_terms = n if n_terms is None else n_terms
    if not 0 <= n_terms <= n:
        raise OptionError(f"n_terms must be between 0 and {n}, got {n_terms}")
    w = np.array(psi, dtype=float)
    energy = float(y @ y)
    original = np.sum(w**2, axis=0)
    remaining = list(range(n))
    order: list[int] = []
    err: list[float] = []
    while len(order) < n_terms:
        norms = np.sum(w[:, remaining] ** 2, axis=0)
        alive = norms > 1e-20 * original[remaining]
        if not alive.any():
            break
        ratios = np.where(alive, (y @ w[:, remaining]) ** 2 / np.where(alive, norms, 1.0), 0.0)
        pick = remaining.pop(int(np.argmax(ratios)))
        order.append(pick)
        err.append(float(np.max(ratios)) / energy)
        _orthogonalise(w, pick, remaining)
    return OrthogonalPath(tuple(order), np.asarray(err))


def _orthogonalise(w: np.ndarray, pick: int, remaining: list[int]) -> None:
    """Modified Gram-Schmidt step: remove the picked column's direction from the remaining ones."""
    q = w[:, pick]
    if remaining:
        w[:, remaining] -= np.outer(q, (q @ w[:, remaining]) / (q @ q))


def select_orthogonal(problem: RegressionProblem, rule: str = "validation", rho: float = 1e-3,
                      tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> Selection:
    """Orthogonal estimation (FROLS) on the training half, c and k always in.

    The forced columns are partialled out of the candidates and the target on the training rows
    (:func:`baselines._path.partial_out`); FROLS then orders every candidate by ERR. The model is
    taken from that order by ``rule``:

    - ``"validation"`` (default, shared by every method): among the models made of the first
      0, 1, ..., n entries, the smallest whose validation NMSE is within
      ``best * (1 + relative) + absolute`` of the best (:func:`baselines._path.choose_on_path`).
    - ``"err"``: Billings' classical stop: the first entries until ``1 - sum(ERR) < rho``, the ERR
      being measured against the target with the forced columns partialled out (so ``rho`` is the
      share of the non-(c, k) part of the target left unexplained); all entries if never reached.

    Parameters
    ----------
    problem : RegressionProblem
        The modal equation's regression and its half split.
    rule : {"validation", "err"}
        Stopping rule.
    rho : float
        Error-to-signal threshold of the ``"err"`` rule, in (0, 1).
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance of the ``"validation"`` rule.

    Returns
    -------
    Selection
        Least-squares refit of the chosen terms on the training half; ``details`` holds the order
        of entry and the ERR of each entry.
    """
    check_rule(rule, RULES)
    if not 0.0 < rho < 1.0:
        raise OptionError(f"rho must be in (0, 1), got {rho}")
    start = perf_counter()
    residual = partial_out(problem)
    path = frols(residual.theta, residual.y)
    details = {"order": [problem.names[j] for j in path.order], "err": path.err.tolist()}
    prefixes = [path.order[:size] for size in range(len(path.order) + 1)]
    if rule == "validation":
        return select_on_path(problem, "orthogonal", prefixes, start, tolerance, details)
    reached = np.flatnonzero(path.esr < rho)
    size = int(reached[0]) + 1 if reached.size else len(path.order)
    details.update(rule=rule, rho=rho)
    return Selection.refit(problem, "orthogonal", prefixes[size], perf_counter() - start, details)
