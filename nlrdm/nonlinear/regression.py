"""One modal equation as a regression problem, shared by every structure-selection method.

Eq. 10 rearranged: the target is ``y = f_r - m_r a_r`` and the regressors are the always-in
linear columns (``v_r`` for ``c_r``, ``p_r`` for ``k_r``) plus the candidate nonlinear terms, so
that coefficients carry the sign they have on the left-hand side of Eq. 15::

    c v_r + k p_r + sum_j A_j term_j = f_r - m_r a_r

Every method sees the same :class:`RegressionProblem` (same columns, same random half split) and
returns the same :class:`Selection`, which is what makes the comparison fair.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from nlrdm.errors import IdentificationError, OptionError
from nlrdm.metrics import nmse
from nlrdm.model.settings import SPLITS


def split_half(n_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random half split of the time instants, as in the paper (section VIII).

    Parameters
    ----------
    n_samples : int
        Number of time instants N.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same split.

    Returns
    -------
    train, valid : ndarray of int, shapes (N // 2,) and (N - N // 2,)
        Sorted sample indices of the identification and validation halves.
    """
    if n_samples < 4:
        raise IdentificationError(f"too few samples to split in halves: {n_samples}")
    _check_seed(seed)
    order = np.random.default_rng(seed).permutation(n_samples)
    half = n_samples // 2
    return np.sort(order[:half]), np.sort(order[half:])



N_BLOCKS = 10
"""Contiguous blocks of :func:`split_blocks`; every other one is validation."""


def split_blocks(n_samples: int, seed: int, n_blocks: int = N_BLOCKS) -> tuple[np.ndarray, np.ndarray]:
    """Contiguous block split: ``n_blocks`` equal blocks, every other one held out.

    Neighbouring samples of a time series are correlated, so a random half split hands the fit
    a neighbour of almost every validation sample and barely penalises extra terms; a held-out
    block has no such neighbour inside it. Alternating blocks keep both halves spread over the
    whole record (the chirp's sweep and the free decay are in both).

    Parameters
    ----------
    n_samples : int
        Number of time instants N.
    seed : int
        Non-negative; its parity chooses whether the even or the odd blocks are validation.
    n_blocks : int
        Number of blocks, at least 2.

    Returns
    -------
    train, valid : ndarray of int
        Sorted sample indices of the identification and validation blocks.
    """
    _check_seed(seed)
    if n_blocks < 2 or n_samples < 2 * n_blocks:
        raise IdentificationError(f"cannot cut {n_samples} samples into {n_blocks} blocks")
    block = np.arange(n_samples) * n_blocks // n_samples
    held_out = block % 2 == seed % 2
    return np.flatnonzero(~held_out), np.flatnonzero(held_out)


def split_samples(n_samples: int, seed: int, split: str = "random") -> tuple[np.ndarray, np.ndarray]:
    """The ``split`` (:data:`SPLITS`) of ``n_samples``: :func:`split_half` or :func:`split_blocks`."""
    if split not in SPLITS:
        raise OptionError(f"unknown split {split!r}; known: {', '.join(SPLITS)}")
    return split_half(n_samples, seed) if split == "random" else split_blocks(n_samples, seed)


def _check_seed(seed: int) -> None:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise OptionError(f"the split seed must be a non-negative integer, got {seed!r}")


@dataclass(frozen=True)
class RegressionProblem:
    """Candidate columns, always-in columns and target of one modal equation, with its split.

    Parameters
    ----------
    theta : ndarray, shape (N, n_candidates)
        Candidate nonlinear terms evaluated on the modal responses.
    y : ndarray, shape (N,)
        Target ``f_r - m_r a_r`` (N).
    forced : ndarray, shape (N, n_forced)
        Always-in columns, normally ``[v_r, p_r]``.
    names : tuple of str
        Term names of the candidate columns (DESIGN.md grammar).
    forced_names : tuple of str
        Names of the always-in coefficients, normally ``("c", "k")``.
    train, valid : ndarray of int
        Sample indices of the identification and validation halves.

    Notes
    -----
    :meth:`fit` and :meth:`score` (on the validation half) remember their answers: the
    methods of a comparison refit and score the same supports many times over (five times on
    average). The arrays are never modified in place (the comparison checks it).
    """

    theta: np.ndarray
    y: np.ndarray
    forced: np.ndarray
    names: tuple[str, ...]
    forced_names: tuple[str, ...]
    train: np.ndarray
    valid: np.ndarray
    _fits: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _scores: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.y.shape[0]
        if self.theta.shape != (n, len(self.names)):
            raise OptionError(
                f"theta has shape {self.theta.shape}, expected ({n}, {len(self.names)})")
        if self.forced.shape != (n, len(self.forced_names)):
            raise OptionError(
                f"forced has shape {self.forced.shape}, expected ({n}, {len(self.forced_names)})"
            )
        if len(set(self.names)) != len(self.names):
            raise OptionError(f"candidate names repeat: {self.names}")

    @property
    def n_candidates(self) -> int:
        """Number of candidate columns."""
        return len(self.names)

    def scaled(self, factor: float) -> RegressionProblem:
        """Every row multiplied by ``factor`` (> 0): the same equation, weighted in a stack."""
        if not factor > 0.0:
            raise OptionError(f"row weight {factor} must be > 0")
        return RegressionProblem(self.theta * factor, self.y * factor, self.forced * factor,
                                 self.names, self.forced_names, self.train, self.valid)

    @classmethod
    def stacked(cls, problems: Sequence[RegressionProblem]) -> RegressionProblem:
        """Several records' problems of one equation as one: rows record after record.

        Each record keeps its own split (its train and valid rows, offset), so a joint fit over
        levels is validated on every level.
        """
        first = problems[0]
        if any((p.names, p.forced_names) != (first.names, first.forced_names) for p in problems):
            raise OptionError("stacked problems must have the same candidate and forced columns")
        offsets = np.cumsum([0] + [p.y.size for p in problems[:-1]])
        return cls(theta=np.vstack([p.theta for p in problems]), y=np.concatenate([p.y for p in problems]),
                   forced=np.vstack([p.forced for p in problems]), names=first.names,
                   forced_names=first.forced_names,
                   train=np.concatenate([p.train + o for p, o in zip(problems, offsets)]),
                   valid=np.concatenate([p.valid + o for p, o in zip(problems, offsets)]))

    def design(self, columns: tuple[int, ...] | list[int], rows: np.ndarray) -> np.ndarray:
        """Forced columns followed by the chosen candidate columns, on the given rows."""
        return np.hstack([self.forced[rows], self.theta[np.ix_(rows, list(columns))]])

    def fit(self, columns: tuple[int, ...] | list[int]) -> np.ndarray:
        """Least squares on the training half.

        Returns
        -------
        ndarray, shape (n_forced + len(columns),)
            Forced coefficients first, then the candidates' in the order of ``columns``.
        """
        key = tuple(columns)
        if key not in self._fits:
            names = (*self.forced_names, *(self.names[j] for j in key))
            self._fits[key] = lstsq_scaled(self.design(key, self.train), self.y[self.train],
                                           names)
        return self._fits[key].copy()

    def score(self, columns: tuple[int, ...] | list[int], coefficients: np.ndarray,
              rows: np.ndarray | None = None) -> float:
        """NMSE (%) of a model on the validation half (or on ``rows``)."""
        coefficients = np.asarray(coefficients, dtype=float)
        if rows is not None:
            return nmse(self.y[rows], self.design(columns, rows) @ coefficients)
        key = (tuple(columns), coefficients.tobytes())
        if key not in self._scores:
            self._scores[key] = nmse(self.y[self.valid],
                                     self.design(columns, self.valid) @ coefficients)
        return self._scores[key]


def lstsq_scaled(design: np.ndarray, y: np.ndarray,
                 names: Sequence[str] | None = None) -> np.ndarray:
    """Least squares with columns scaled to unit norm first.

    Modal displacements are millimetres, so ``p^3`` is ~1e-8 beside ``v`` ~1e-1: scaling keeps
    the SVD's rank decision about the columns' shapes, not their units.

    Parameters
    ----------
    design : ndarray, shape (N, n)
        Regressors.
    y : ndarray, shape (N,)
        Target.
    names : sequence of str, optional
        Names of the n columns, for the error message (default: their indices).

    Raises
    ------
    IdentificationError
        If a column is identically zero or the scaled design matrix is rank deficient; the
        message names the zero or collinear columns.
    """
    labels = list(names) if names is not None else [f"column {j}" for j in range(design.shape[1])]
    norms = np.linalg.norm(design, axis=0)
    if np.any(norms == 0.0):
        zero = [labels[j] for j in np.flatnonzero(norms == 0.0)]
        raise IdentificationError(f"identically zero regressors: {', '.join(zero)}")
    scaled = design / norms
    solution, _, rank, _ = np.linalg.lstsq(scaled, y, rcond=None)
    if rank < design.shape[1]:
        collinear = [labels[j] for j in _collinear_columns(scaled, rank)]
        raise IdentificationError(f"collinear regressors (rank {rank} of {design.shape[1]} "
                                  f"columns): {', '.join(collinear)}")
    return solution / norms


def _collinear_columns(scaled: np.ndarray, rank: int) -> np.ndarray:
    """Columns that take part in a linear dependence: nonzero rows of the null space basis."""
    null = np.linalg.svd(scaled, full_matrices=False)[2][rank:].T
    return np.flatnonzero(np.linalg.norm(null, axis=1) > 1e-6)


@dataclass(frozen=True)
class Selection:
    """What every structure-selection method returns, so one contract test covers them all.

    Parameters
    ----------
    method : str
        Method name (``"exhaustive"``, ``"sindy"``, ``"forward"``, ...).
    terms : tuple of str
        Selected candidate terms, in the problem's column order.
    coefficients : dict of str to float
        Coefficient of each selected term (left-hand-side sign, Eq. 15).
    forced : dict of str to float
        Coefficients of the always-in columns (``c``, ``k``).
    nmse_train, nmse_valid : float
        Equation-error NMSE (%) on the training and validation halves.
    seconds : float
        Wall-clock time of the selection.
    details : dict
        Method-specific extras (thresholds tried, ERR values, ...), JSON-serialisable.
    """

    method: str
    terms: tuple[str, ...]
    coefficients: dict[str, float]
    forced: dict[str, float]
    nmse_train: float
    nmse_valid: float
    seconds: float
    details: dict = field(default_factory=dict)

    @classmethod
    def refit(cls, problem: RegressionProblem, method: str, columns: tuple[int, ...] | list[int],
              seconds: float, details: dict | None = None) -> Selection:
        """Least-squares refit of the chosen columns on the training half, scored on both halves."""
        columns = tuple(sorted(columns))
        coefficients = problem.fit(columns)
        return cls.from_coefficients(problem, method, columns, coefficients, seconds, details)

    @classmethod
    def from_coefficients(cls, problem: RegressionProblem, method: str,
                          columns: tuple[int, ...] | list[int], coefficients: np.ndarray,
                          seconds: float, details: dict | None = None) -> Selection:
        """Record a model given by its columns and coefficients (forced first)."""
        columns = tuple(columns)
        n_forced = len(problem.forced_names)
        return cls(
            method=method,
            terms=tuple(problem.names[j] for j in columns),
            coefficients={problem.names[j]: float(a)
                          for j, a in zip(columns, coefficients[n_forced:])},
            forced={name: float(a)
                    for name, a in zip(problem.forced_names, coefficients[:n_forced])},
            nmse_train=problem.score(columns, coefficients, problem.train),
            nmse_valid=problem.score(columns, coefficients, problem.valid),
            seconds=float(seconds),
            details=dict(details or {}),
        )

    def columns(self, problem: RegressionProblem) -> tuple[int, ...]:
        """Indices of the selected terms in ``problem``'s candidate columns."""
        index = {name: j for j, name in enumerate(problem.names)}
        return tuple(index[name] for name in self.terms)
