"""Timing of the baselines' own work: SINDy's threshold sweeps (SR3 and STLSQ).

:func:`baselines.sindy.sr3_supports` runs pysindy's SR3 iteration for every threshold of the
sweep at once, and :func:`baselines.sindy.stlsq_supports` pysindy's STLSQ iteration without its
per-fit overhead; the naive way, and what each replaced, is one pysindy ``fit`` per threshold.
Both run on the same compressed, residualised problems of :mod:`study.bench.systems` (one BLAS
thread), and ``identical`` says every threshold's support and convergence flag agree.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
import pysindy as ps
from sklearn.base import clone
from sklearn.exceptions import ConvergenceWarning
from threadpoolctl import threadpool_limits

from baselines._path import Residualised, compress, partial_out
from baselines.sindy import sr3_supports, stlsq_supports, threshold_sweep
from study.bench.systems import bench_problem
from study.bench.timing import median_timed

N_THRESHOLDS = 30
"""Geometric thresholds of the sweep (the comparison's)."""

SWEEPS = {"sr3": ("SR3 sweep (L0, nu 1, max_iter 1000)", sr3_supports,
                  lambda: ps.SR3(regularizer="L0", relax_coeff_nu=1.0, max_iter=1000, unbias=True)),
          "stlsq": ("STLSQ sweep (alpha 0, max_iter n + 2)", stlsq_supports,
                    lambda: ps.STLSQ(alpha=0.0))}
"""Bench section -> (label, the sweep at once, the optimizer as the comparison configures it)."""


def bench_sr3(quick: bool = False) -> list[dict]:
    """The SR3 sweep at once against one pysindy fit per threshold, n = 10 and 20 candidates."""
    return _sweep_rows("sr3", quick)


def bench_stlsq(quick: bool = False) -> list[dict]:
    """The STLSQ sweep against one pysindy fit per threshold, n = 10 and 20 candidates."""
    return _sweep_rows("stlsq", quick)


def _sweep_rows(name: str, quick: bool) -> list[dict]:
    _, at_once, optimizer = SWEEPS[name]
    return [_sweep_row(n_terms, quick, at_once, optimizer())
            for n_terms in ((10,) if quick else (10, 20))]


def _sweep_row(n_terms: int, quick: bool, at_once: Callable, optimizer) -> dict:
    """One problem's sweep, timed both ways."""
    residual = compress(partial_out(bench_problem(n_terms, 5_000)))
    thresholds = threshold_sweep(residual.theta, residual.y, N_THRESHOLDS)
    with threadpool_limits(1):
        (supports, converged), seconds, cpu = median_timed(
            lambda: at_once(residual, optimizer, thresholds), 3 if quick else 7)
        alone, naive, naive_cpu = median_timed(
            lambda: [_fit_alone(residual, optimizer, value) for value in thresholds],
            1 if quick else 3)
    return {"n_terms": n_terms, "thresholds": int(thresholds.size),
            "not_converged": int(np.sum(~converged)), "seconds": seconds, "cpu_seconds": cpu,
            "pysindy_seconds": naive, "pysindy_cpu_seconds": naive_cpu,
            "identical": alone == list(zip(supports, converged.tolist()))}


def _fit_alone(residual: Residualised, optimizer: ps.SR3 | ps.STLSQ,
               threshold: float) -> tuple[tuple[int, ...], bool]:
    """``optimizer`` fitted by pysindy at one threshold: its support and whether it converged."""
    fitted = clone(optimizer)
    # pysindy's set_params returns None, unlike scikit-learn's
    if isinstance(fitted, ps.SR3):
        fitted.set_params(reg_weight_lam=fitted.calculate_l0_weight(threshold,
                                                                    fitted.relax_coeff_nu))
    else:
        fitted.set_params(threshold=threshold, max_iter=residual.theta.shape[1] + 2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        warnings.filterwarnings("ignore", message="Sparsity parameter is too big")
        fitted.fit(residual.theta, residual.y)
    converged = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
    return tuple(int(j) for j in np.flatnonzero(fitted.coef_[0])), converged


def sweep_lines(name: str, rows: list[dict]) -> list[str]:
    """The table of bench section ``name``: the sweep against a pysindy fit per threshold."""
    if not rows:
        return []
    lines = ["", f"SINDy's {SWEEPS[name][0]}, {rows[0]['thresholds']} thresholds, N = 5,000 "
             "compressed: ours vs one pysindy fit per threshold",
             f"{'n':>3} {'not conv.':>9} {'seconds':>9} {'cpu s':>8} {'pysindy s':>10} "
             f"{'x pysindy':>10} identical"]
    for row in rows:
        lines.append(f"{row['n_terms']:>3} {row['not_converged']:>9} {row['seconds']:>9.4f} "
                     f"{row['cpu_seconds']:>8.4f} {row['pysindy_seconds']:>10.4f} "
                     f"{row['pysindy_seconds'] / row['seconds']:>10.3g} {row['identical']}")
    return lines
