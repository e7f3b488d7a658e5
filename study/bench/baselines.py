"""Timing of the baselines' own work: SINDy's SR3 threshold sweep.

:func:`baselines.sindy.sr3_supports` runs pysindy's SR3 iteration for every threshold of the
sweep at once; the naive way, and what it replaced, is one ``pysindy.SR3.fit`` per threshold.
Both run on the same compressed, residualised problems of :mod:`study.bench.systems` (one BLAS
thread), and ``identical`` says every threshold's support and convergence flag agree.
"""

from __future__ import annotations

import warnings

import numpy as np
import pysindy as ps
from sklearn.base import clone
from sklearn.exceptions import ConvergenceWarning
from threadpoolctl import threadpool_limits

from baselines._path import Residualised, compress, partial_out
from baselines.sindy import sr3_supports, threshold_sweep
from study.bench.systems import bench_problem
from study.bench.timing import median_timed

N_THRESHOLDS = 30
"""Geometric thresholds of the sweep (the comparison's)."""


def bench_sr3(quick: bool = False) -> list[dict]:
    """The SR3 sweep at once against one pysindy fit per threshold, n = 10 and 20 candidates."""
    return [_sr3_row(n_terms, quick) for n_terms in ((10,) if quick else (10, 20))]


def _sr3_row(n_terms: int, quick: bool) -> dict:
    """One problem's sweep, timed both ways."""
    residual = compress(partial_out(bench_problem(n_terms, 5_000)))
    thresholds = threshold_sweep(residual.theta, residual.y, N_THRESHOLDS)
    optimizer = ps.SR3(regularizer="L0", relax_coeff_nu=1.0, max_iter=1000, unbias=True)
    with threadpool_limits(1):
        (supports, converged), seconds, cpu = median_timed(
            lambda: sr3_supports(residual, optimizer, thresholds), 3 if quick else 7)
        alone, naive, naive_cpu = median_timed(
            lambda: [_fit_alone(residual, optimizer, value) for value in thresholds],
            1 if quick else 3)
    return {"n_terms": n_terms, "thresholds": int(thresholds.size),
            "not_converged": int(np.sum(~converged)), "seconds": seconds, "cpu_seconds": cpu,
            "pysindy_seconds": naive, "pysindy_cpu_seconds": naive_cpu,
            "identical": alone == list(zip(supports, converged.tolist()))}


def _fit_alone(residual: Residualised, optimizer: ps.SR3,
               threshold: float) -> tuple[tuple[int, ...], bool]:
    """``optimizer`` fitted by pysindy at one threshold: its support and whether it converged."""
    fitted = clone(optimizer)
    # pysindy's set_params returns None, unlike scikit-learn's
    fitted.set_params(reg_weight_lam=fitted.calculate_l0_weight(threshold, fitted.relax_coeff_nu))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        fitted.fit(residual.theta, residual.y)
    converged = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
    return tuple(int(j) for j in np.flatnonzero(fitted.coef_[0])), converged


def sr3_lines(rows: list[dict]) -> list[str]:
    """The SR3 table: the sweep at once against a pysindy fit per threshold."""
    if not rows:
        return []
    lines = ["", f"SINDy's SR3 sweep ({rows[0]['thresholds']} thresholds, L0, nu 1, max_iter 1000; "
             "N = 5,000 compressed): at once vs one pysindy SR3.fit per threshold",
             f"{'n':>3} {'not conv.':>9} {'seconds':>9} {'cpu s':>8} {'pysindy s':>10} "
             f"{'x pysindy':>10} identical"]
    for row in rows:
        lines.append(f"{row['n_terms']:>3} {row['not_converged']:>9} {row['seconds']:>9.4f} "
                     f"{row['cpu_seconds']:>8.4f} {row['pysindy_seconds']:>10.4f} "
                     f"{row['pysindy_seconds'] / row['seconds']:>10.3g} {row['identical']}")
    return lines
