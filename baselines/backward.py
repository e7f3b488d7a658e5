"""Backward elimination: remove one candidate at a time (statsmodels OLS, c and k always in)."""

from __future__ import annotations

from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE

from ._stepwise import select_stepwise


def select_backward(problem: RegressionProblem, rule: str = "validation", alpha: float = 0.05,
                    tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> Selection:
    """Backward elimination on the training half.

    Starting from every candidate, each step removes the candidate whose removal least increases
    the training residual sum of squares (equivalently, the one with the largest p-value), until
    only the forced columns are left. The model is taken from that path by ``rule``:

    - ``"validation"`` (default, shared by every method): the smallest model on the path whose
      validation NMSE is within ``best * (1 + relative) + absolute`` of the path's best
      (:func:`baselines._path.choose_on_path`).
    - ``"pvalue"``: classical stopping: remove terms while the removed term's p-value (t test in
      the model it is removed from) is at least ``alpha``.
    - ``"bic"``: remove terms while the training BIC decreases.

    Parameters
    ----------
    problem : RegressionProblem
        The modal equation's regression and its half split.
    rule : {"validation", "pvalue", "bic"}
        Stopping rule.
    alpha : float
        Significance level of the ``"pvalue"`` rule.
    tolerance : (float, float)
        Relative and absolute (NMSE %) tolerance of the ``"validation"`` rule.

    Returns
    -------
    Selection
        Least-squares refit of the chosen terms on the training half; ``details`` holds the order
        of removal, each step's p-value and BIC, and (validation rule) the path's scores.
    """
    return select_stepwise(problem, "backward", "backward", rule, alpha, tolerance)
