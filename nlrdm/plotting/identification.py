"""Figures of the nonlinear stage: restoring force surfaces (Figs. 14-16), fit against terms (Fig. 13).

Every function writes one PNG and returns its path; the caller chooses the matplotlib backend.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from nlrdm.nonlinear.identify import Identification
from nlrdm.plotting.files import save_figure


def restoring_forces(result: Identification) -> tuple[np.ndarray, np.ndarray]:
    """Measured and fitted nonlinear modal restoring force on the fitted samples (Eq. 10).

    Measured: ``f_r - m_r a_r - c_r v_r - k_r p_r`` with the identified ``c`` and ``k``;
    fitted: ``sum A_j term_j``. Both band-limited like the regression.

    Returns
    -------
    measured, fitted : ndarray, shape (n_window,)
        Restoring forces (N).
    """
    problem, selection = result.problem, result.search.selection
    linear = problem.forced @ np.array([selection.forced[n] for n in problem.forced_names])
    columns = selection.columns(problem)
    fitted = problem.theta[:, list(columns)] @ np.array([selection.coefficients[n] for n in selection.terms])
    return problem.y - linear, fitted


def plot_restoring_surface(result: Identification, path: str | Path) -> Path:
    """Measured and fitted restoring force over (p_r, v_r) in 3-D, and the section at v_r = 0.

    The section keeps the samples whose velocity is within 5 % of its peak of zero, like the
    paper's Figs. 14b-16b.
    """
    r = result.equation.mode - 1
    rows = np.flatnonzero(result.states.window)
    p = result.states.p_band[rows, r]
    v = result.states.v_band[rows, r]
    measured, fitted = restoring_forces(result)
    figure = plt.figure(figsize=(11, 4.5))
    axes = figure.add_subplot(1, 2, 1, projection="3d")
    step = max(1, len(p) // 3000)
    axes.scatter(1e3 * p[::step], v[::step], measured[::step], s=1, c="tab:blue", label="measured")
    axes.plot_trisurf(1e3 * p[::step * 4], v[::step * 4], fitted[::step * 4], color="tab:orange",
                      alpha=0.5, linewidth=0)
    axes.set_xlabel(f"p{r + 1} (mm)")
    axes.set_ylabel(f"v{r + 1} (m/s)")
    axes.set_zlabel("f_NL (N)")
    axes.set_title(f"mode {r + 1}: restoring force surface")
    section = figure.add_subplot(1, 2, 2)
    near = np.abs(v) < 0.05 * np.abs(v).max()
    order = np.argsort(p[near])
    section.plot(1e3 * p[near], measured[near], ".", ms=3, label="measured")
    section.plot(1e3 * p[near][order], fitted[near][order], "-", lw=2, label="fitted")
    section.set_xlabel(f"p{r + 1} (mm)")
    section.set_ylabel("f_NL (N)")
    section.set_title(f"section at v{r + 1} = 0")
    section.legend()
    section.grid(alpha=0.3)
    figure.tight_layout()
    return _save(figure, path)


def plot_fit_against_terms(results: Mapping[str, Identification], path: str | Path) -> Path:
    """Validation NMSE of the best model of each size against the number of nonlinear terms (Fig. 13).

    Parameters
    ----------
    results : mapping of label to Identification
        One curve per label (e.g. ``"mode 1"``); the chosen model is circled.
    """
    figure, axes = plt.subplots(figsize=(6.5, 4))
    for label, result in results.items():
        sizes = [b.size for b in result.search.best_per_size]
        scores = [b.nmse for b in result.search.best_per_size]
        line, = axes.semilogy(sizes, scores, "o-", label=label)
        chosen = len(result.search.selection.terms)
        axes.semilogy([chosen], [scores[sizes.index(chosen)]], "o", ms=12, mfc="none",
                      color=line.get_color())
    axes.set_xlabel("number of nonlinear terms")
    axes.set_ylabel("validation NMSE (%)")
    axes.set_title("quality of fit against the number of terms (circle: chosen)")
    axes.grid(alpha=0.3, which="both")
    axes.legend()
    figure.tight_layout()
    return _save(figure, path)


def _save(figure: plt.Figure, path: str | Path) -> Path:
    return save_figure(figure, path, dpi=110, tight=False)
