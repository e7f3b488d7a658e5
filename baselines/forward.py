"""Forward regression: add one candidate term at a time (statsmodels OLS, c and k always in)."""

from __future__ import annotations

from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE

from ._stepwise import select_stepwise


def select_forward(problem: RegressionProblem, rule: str = "validation", alpha: float = 0.05,
                   tolerance: tuple[float, float] = DEFAULT_TOLERANCE) -> Selection:
    """Forward regression on the training half.

    Starting from the forced columns alone, each step adds the candidate that most reduces the
    training residual sum of squares (equivalently, the one with the smallest p-value), until
    every candidate is in. The model is taken from that path by ``rule``:

    - ``"validation"`` (default, shared by every method): the smallest model on the path whose
      validation NMSE is within ``best * (1 + relative) + absolute`` of the path's best
      (:func:`baselines._path.choose_on_path`).
    - ``"pvalue"``: classical stopping: add terms while the added term's p-value (t test in the
      new model) is below ``alpha``.
    - ``"bic"``: add terms while the training BIC decreases.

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
        of entry, each step's p-value and BIC, and (validation rule) the path's scores.
    """
    return select_stepwise(problem, "forward", "forward", rule, alpha, tolerance)
