"""Rules that choose one model from the best-per-size front of a structure search."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.model.settings import SELECTS

RULES = ("tolerance", "minimum")
"""Rules that choose one model from the best-per-size curve (see :func:`choose_size`)."""

__all__ = ["SELECTS"]  # re-exported: the scores a rule applies to, saved with a model
DEFAULT_SELECT = "equation"
"""The score ``nlrdm identify`` chooses by unless told (``--select``).

Chosen by the dynamic recovery experiment :func:`study.recovery.run_recovery` (3 sparse modal
equations, one with quadratic stiffness, x noise 0.5, 1, 2, 5 % x 3 seeds, white and coloured,
the whole pipeline on integrated burst records): the true support in 33/36 (white) and 24/36
(coloured) cases by the equation error, and as often, 33/36 and 24/36, by the windowed
simulation error in its calibrated band (:data:`nlrdm.model.settings.MEASURE_EDGE`; on the block
split 33/36 and 23/36). In the regression's own band (``--measure-edge 1``), where it fails an
exact truth on two of the study's records, it recovers more: 35/36 and 28/36 (blocks 34/36 and
26/36). Neither rule returns the support every time: at 2-5 % coloured noise the equation rule
drops a weak true term and the simulation rule keeps no term at all. Switched to the default the
simulation rule fails where the equation error does not (measured by running the test suite with
it: 5 of 752 tests fail). On a noise-free record of a random sparse cubic equation (one of the
property test's examples: one term at half the linear force, modes at 10 and 20 Hz) it kept no
term; on a one-mode record with a hidden quadratic stiffness and 2 % noise the diagnosis refuses
the true effect, the windowed error moving from 0.118 % to 0.124 %, which a strict "must fall"
cannot see. Until the simulation rule's tolerance reads the record's noise and integration
floors: the equation error.
"""

DEFAULT_TOLERANCE = (0.05, 1e-4)
"""Default (relative, absolute in NMSE %) tolerance of the ``"tolerance"`` rule.

The smallest model with ``nmse <= best * (1 + 0.05) + 1e-4`` is chosen. Chosen by the recovery
experiment :func:`study.bench.run_rule_check` (4 known sparse systems x noise 0.1, 0.5, 1, 2, 5 %
x 5 seeds, N = 10,000): the bare minimum returned the true support in 0 of 100 cases (it always
added spurious terms); relative 1e-3 found it in 95 % with white noise but 0 % with coloured
(smooth) noise, 0.02 in 100 % / 98 %; 0.05 and 0.1 in 100 % / 100 %; from 0.2 on weak true terms
(3 % of the linear force at 5 % noise) were dropped (90 %, at 1.0: 77 %). 0.05 sits inside that
plateau. The absolute part keeps noise-free data, where ``best`` is round-off, from choosing
among round-off differences: no real term changes the NMSE by less than 1e-4 %.
"""
@dataclass(frozen=True)
class SizeBest:
    """One scored subset: the best of its size, or one of the top K overall.

    Parameters
    ----------
    size : int
        Number of candidate terms (the forced ``c``, ``k`` not counted).
    terms : tuple of str
        Term names, in the problem's column order.
    columns : tuple of int
        Candidate column indices.
    nmse : float
        Validation NMSE (%) of the training-half least-squares fit.
    """

    size: int
    terms: tuple[str, ...]
    columns: tuple[int, ...]
    nmse: float

    def to_dict(self) -> dict:
        """JSON form, one row of ``best_per_size``: ``size``, ``terms``, ``nmse``."""
        return {"size": self.size, "terms": list(self.terms), "nmse": self.nmse}


def tolerance_threshold(best: float, tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> float:
    """The tolerance rule's acceptance limit ``best * (1 + relative) + absolute`` (NMSE %)."""
    relative, absolute = tolerance
    return best * (1.0 + relative) + absolute


def choose_size(nmse_per_size: np.ndarray, rule: str = "tolerance",
                tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> int:
    """Pick the model size from the best validation NMSE of each size.

    ``"minimum"`` takes the smallest NMSE, which overfits a random half split of a smooth time
    series (it adds terms for gains of 1e-4 %). ``"tolerance"`` takes the smallest size whose best
    NMSE is within ``best * (1 + relative) + absolute`` of the overall best.

    Parameters
    ----------
    nmse_per_size : ndarray, shape (n_sizes,)
        Best NMSE (%) of each size 0, 1, ...; ``inf`` where no subset of that size was scored.
    rule : str
        ``"tolerance"`` or ``"minimum"``.
    tolerance : (float, float)
        Relative and absolute (NMSE %) parts of the tolerance.
    """
    best = float(np.min(nmse_per_size))
    if rule == "minimum":
        return int(np.argmin(nmse_per_size))
    return int(np.flatnonzero(nmse_per_size <= tolerance_threshold(best, tolerance))[0])


def choose_model(best_per_size: tuple[SizeBest, ...], rule: str = "tolerance",
                 tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> SizeBest:
    """The model ``rule`` picks from a best-per-size curve (sizes may be missing)."""
    curve = np.full(max(best.size for best in best_per_size) + 1, np.inf)
    for best in best_per_size:
        curve[best.size] = best.nmse
    size = choose_size(curve, rule, tolerance)
    return next(best for best in best_per_size if best.size == size)


def describe_rule(rule: str, tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> str:
    """The rule as the JSON records it: ``"minimum"`` or ``"tolerance(rel=0.05, abs=0.0001)"``."""
    return rule if rule == "minimum" else f"tolerance(rel={tolerance[0]:g}, abs={tolerance[1]:g})"
