"""The F-16 study's outside peer: sysidentpy's polynomial NARX, structure chosen by FROLS.

One MISO model per accelerometer (input: the shaker force; output: that sensor's
acceleration), the kind of model sysidentpy's own F-16 example builds (it fits a linear one,
``Polynomial(degree=1)``, ``ylag=20``, ``info_criteria="bic"``). The three estimation levels are
used together: sysidentpy fits one series, so the candidate regressor matrix is built per level
with sysidentpy's own builders and the levels' rows are stacked — no row mixes two levels' lags
(:func:`fit_frols`). The same lags with ``degree=1`` are the linear ARX reference.

Records are decimated first (:func:`study.f16.data.decimate`, 8x to 50 Hz): the modes lie in
3-15 Hz, far below 400 Hz, and the lag window must span the slowest mode's period; models are
estimated, run and scored at the decimated rate. With 12 lags at 50 Hz the linear ARX's poles
are all stable on both excitations; 16 lags at 50 Hz, or any lag count at 40 Hz, gave unstable
poles above the excited band, where the data do not constrain them. sysidentpy's input lags
start at 1, but an accelerance has a direct term (acceleration follows force within the
sample); the force is therefore led by one sample (:func:`prepare`), so ``x1(k-1)`` is f(k).

Pipeline: levels → decimate → lead the force → stacked regressors per sensor → FROLS (ERR
order, BIC size) → least squares → free-run simulation from rest and one-step-ahead prediction
on each test level.

``python -m study.f16.narx [--data DIR] [--json]`` prints the NARX and ARX e_RMS table.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from sysidentpy.basis_function import Polynomial
from sysidentpy.model_structure_selection import FROLS
from sysidentpy.parameter_estimation import LeastSquares
from sysidentpy.utils.information_matrix import build_lagged_matrix

from nlrdm.cli import OneLineParser
from nlrdm.errors import IdentificationError, NlrdmError
from nlrdm.records import PhysicalRecord
from study.f16.data import (
    DATA_ENV,
    ESTIMATION_LEVELS,
    TEST_LEVELS,
    Excitation,
    decimate,
    find_data,
    load_level,
)
from study.f16.evaluation import LevelScore, format_table, score_level

DIVERGENCE_FACTOR = 100.0
"""A free run whose |acceleration| exceeds this many times the largest measured one diverged."""


@dataclass(frozen=True)
class NarxSettings:
    """Structure of the polynomial NARX and the data preparation.

    Parameters
    ----------
    degree : int
        Polynomial degree of the regressors (1: linear ARX).
    ylag, xlag : int
        Output and input lags, in samples at the decimated rate.
    max_terms : int
        Most terms FROLS may choose; the size itself is where the information criterion is least.
    info_criteria : str
        sysidentpy's criterion (``"bic"``, ``"aic"``, ...).
    decimation : int
        Decimation factor applied to every record before estimation and scoring.
    """

    degree: int = 2
    ylag: int = 12
    xlag: int = 12
    max_terms: int = 32
    info_criteria: str = "bic"
    decimation: int = 8

    def linear(self) -> NarxSettings:
        """The same settings with degree 1: the linear ARX reference."""
        return replace(self, degree=1)


def prepare(record: PhysicalRecord, settings: NarxSettings) -> PhysicalRecord:
    """A record as the models see it: decimated, and the force led by one sample.

    Returns
    -------
    PhysicalRecord
        N - 1 samples at ``settings.decimation`` times the step: ``force[k]`` is the force at
        sample k + 1, ``accel[k]`` the accelerations at sample k (the last sample is dropped).
    """
    slow = decimate(record, settings.decimation)
    return PhysicalRecord(t=slow.t[:-1], force=slow.force[1:], accel=slow.accel[:-1],
                          shaker_sensor=slow.shaker_sensor, source=slow.source)


def new_model(settings: NarxSettings) -> FROLS:
    """An unfitted FROLS estimator with `settings` (least squares, polynomial basis)."""
    return FROLS(ylag=settings.ylag, xlag=settings.xlag, order_selection=True,
                 info_criteria=settings.info_criteria, n_info_values=settings.max_terms,
                 estimator=LeastSquares(), basis_function=Polynomial(degree=settings.degree),
                 model_type="NARMAX")


def fit_frols(model: FROLS, segments: Sequence[tuple[np.ndarray, np.ndarray]]) -> FROLS:
    """Fit a FROLS estimator on several records at once, no regressor straddling two of them.

    sysidentpy's ``fit`` takes one series; concatenating records would put the end of one
    record in the lags of the next one's first ``max_lag`` rows. This builds the candidate
    matrix per record with sysidentpy's builders, stacks the rows, and follows
    ``FROLS.fit`` (sysidentpy 0.9) from there: the ERR ordering computed once, the model size
    at the least information criterion, computed from the ERR of that one pass (the residual
    sum of squares of the first k terms is ``(1 - sum(err[:k])) * sum(y^2)``; sysidentpy
    reruns the ordering for each size), then least squares on the chosen terms.

    Parameters
    ----------
    model : FROLS
        Unfitted estimator (:func:`new_model`); fitted in place.
    segments : sequence of (x, y)
        Input (N_i, n_inputs) and output (N_i, 1) of each record, N_i > max lag.

    Returns
    -------
    FROLS
        `model`, fitted: ``final_model``, ``theta``, ``err``, ``pivv``, ``n_terms``,
        ``info_values``, usable by its own ``predict``.
    """
    psi, target = _stacked_regressors(model, segments)
    # FROLS reads its target as y[max_lag:]; a dummy head of max_lag rows aligns the stack.
    y = np.vstack([np.zeros((model.max_lag, 1)), target])
    model.n_inputs = segments[0][0].shape[1]
    model.regressor_code = model.regressor_space(model.n_inputs)
    n_max = min(model.n_info_values, psi.shape[1])
    err, piv, _ = model.error_reduction_ratio(psi, y, n_max)
    model.info_values = _info_values(model, np.asarray(err[:n_max]), target)
    model.n_terms = int(np.argmin(model.info_values)) + 1
    model.err, model.pivv = np.asarray(err), np.asarray(piv, dtype=np.intp)
    chosen = model.pivv[: model.n_terms]
    model.final_model = model.regressor_code[chosen, :].copy()
    model.theta = model.estimator.optimize(psi[:, chosen], target)
    return model


def _stacked_regressors(model: FROLS, segments: Sequence[tuple[np.ndarray, np.ndarray]]
                        ) -> tuple[np.ndarray, np.ndarray]:
    lag = model.max_lag
    blocks, targets = [], []
    for x, y in segments:
        if y.shape[0] <= lag:
            raise IdentificationError(f"a record of {y.shape[0]} samples is not longer than the "
                                      f"largest lag {lag}")
        lagged = build_lagged_matrix(x, y, model.xlag, model.ylag, model.model_type)
        blocks.append(model.basis_function.fit(lagged, lag, model.ylag, model.xlag,
                                               model.model_type, predefined_regressors=None))
        targets.append(y[lag:])
    return np.vstack(blocks), np.vstack(targets)


def _info_values(model: FROLS, err: np.ndarray, target: np.ndarray) -> np.ndarray:
    n_samples = target.shape[0]
    rss = np.clip(1.0 - np.cumsum(err), np.finfo(float).eps, None) * float(np.sum(target**2))
    sizes = np.arange(1, err.size + 1)
    return np.array([model.info_criteria_function(int(k), n_samples, r / (n_samples - 1))
                     for k, r in zip(sizes, rss)])


def fit_narx(estimation: Sequence[PhysicalRecord], settings: NarxSettings) -> list[FROLS]:
    """One fitted FROLS per accelerometer, from the estimation records together.

    Parameters
    ----------
    estimation : sequence of PhysicalRecord
        Estimation levels at the full rate (one shaker); prepared here (:func:`prepare`).
    settings : NarxSettings

    Returns
    -------
    list of FROLS
        Index s models accelerometer s from the force.
    """
    records = [prepare(record, settings) for record in estimation]
    n_sensors = records[0].accel.shape[1]
    return [fit_frols(new_model(settings),
                      [(r.force, r.accel[:, [s]]) for r in records]) for s in range(n_sensors)]


def simulate(models: Sequence[FROLS], force: np.ndarray, bound: float) -> np.ndarray:
    """Free-run simulation from the force alone, started from rest.

    Parameters
    ----------
    models : sequence of FROLS
        One fitted model per accelerometer.
    force : ndarray, shape (N, 1)
        Test force, N, at the models' rate.
    bound : float
        Largest credible |acceleration|, m/s²; beyond it the run diverged.

    Returns
    -------
    ndarray, shape (N, n_sensors)
        Simulated accelerations, m/s² (the first max-lag samples are the zero initial
        condition); a sensor whose run diverged is ``inf`` throughout, never NaN.
    """
    return np.column_stack([_free_run(model, force, bound) for model in models])


def _free_run(model: FROLS, force: np.ndarray, bound: float) -> np.ndarray:
    rest = np.zeros((model.max_lag, 1))
    with np.errstate(over="ignore", invalid="ignore"):
        column = model.predict(X=force, y=rest, steps_ahead=None)[:, 0]
    if np.all(np.isfinite(column)) and np.max(np.abs(column)) <= bound:
        return column
    return np.full(column.shape, np.inf)


def predict_one_step(models: Sequence[FROLS], record: PhysicalRecord) -> np.ndarray:
    """One-step-ahead prediction from the force and the measured past accelerations.

    Returns
    -------
    ndarray, shape (N, n_sensors)
        Predicted accelerations, m/s²; the first max-lag samples are the measured ones.
    """
    return np.column_stack([model.predict(X=record.force, y=record.accel[:, [s]], steps_ahead=1)
                            [:, 0] for s, model in enumerate(models)])


def score_narx(method: str, excitation: str, models: Sequence[FROLS],
               tests: dict[int, PhysicalRecord], settings: NarxSettings,
               bound: float) -> list[LevelScore]:
    """Simulation and prediction e_RMS of fitted models on each test level (prepared here).

    Parameters
    ----------
    method, excitation : str
        Labels of the scores.
    models : sequence of FROLS
        From :func:`fit_narx` with `settings`.
    tests : dict of int to PhysicalRecord
        Test level → its record at the full rate.
    settings : NarxSettings
    bound : float
        Divergence bound of the free run, m/s² (see :data:`DIVERGENCE_FACTOR`).

    Returns
    -------
    list of LevelScore
        Per level, the simulation's score then the prediction's, at the decimated rate.
    """
    scores = []
    for level, full in tests.items():
        test = prepare(full, settings)
        outputs = {"simulation": simulate(models, test.force, bound),
                   "prediction": predict_one_step(models, test)}
        scores += [score_level(method, excitation, level, kind, test, accel)
                   for kind, accel in outputs.items()]
    return scores


def compare(folder: str | Path, excitation: Excitation, settings: NarxSettings) -> list[LevelScore]:
    """The polynomial NARX and its linear ARX reference, estimated and scored on one excitation.

    Parameters
    ----------
    folder : str or Path
        Folder of the benchmark's files.
    excitation : {"multisine", "sweep"}
    settings : NarxSettings
        The NARX's; the ARX is ``settings.linear()``.

    Returns
    -------
    list of LevelScore
        NARX then ARX; per test level, simulation then prediction.
    """
    estimation = [load_level(folder, excitation, level) for level in ESTIMATION_LEVELS]
    tests = {level: load_level(folder, excitation, level) for level in TEST_LEVELS}
    bound = DIVERGENCE_FACTOR * max(float(np.max(np.abs(r.accel))) for r in estimation)
    return [score for method, chosen in (("narx", settings), ("arx", settings.linear()))
            for score in score_narx(method, excitation, fit_narx(estimation, chosen), tests,
                                    chosen, bound)]


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m study.f16.narx [--data DIR] [--json]``: the e_RMS table on both excitations."""
    parser = OneLineParser(prog="python -m study.f16.narx",
                           description="F-16 GVT: sysidentpy polynomial NARX vs linear ARX")
    parser.add_argument("--data", help=f"folder of the .mat files (default: ${DATA_ENV})")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    try:
        folder = find_data(args.data)
        scores = [s for excitation in ("sweep", "multisine")
                  for s in compare(folder, excitation, NarxSettings())]
    except NlrdmError as err:
        sys.exit(f"error: {err}")
    print(json.dumps([s.to_dict() for s in scores]) if args.json else format_table(scores))


if __name__ == "__main__":
    main()
