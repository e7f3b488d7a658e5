"""The F-16 study's shared score: e_RMS of a method's output on a held-out test level.

Every method of the F-16 study is estimated on levels 3, 5, 7 and scored here on levels 2, 4, 6
with the benchmark's figure of merit, ``e_RMS = sqrt(mean((y_model - y_test)^2))`` per
accelerometer (:func:`nlrdm.metrics.e_rms`), absolute (m/s²) and relative to RMS(y_test).

Two kinds of model output are scored, and always labelled:

- ``"simulation"``: the model run free from the test force alone, started from rest; no measured
  acceleration of the test record enters the model. This is the benchmark's headline number.
- ``"prediction"``: one step ahead, from the test force and the measured past accelerations.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from nlrdm.errors import OptionError
from nlrdm.metrics import e_rms
from nlrdm.records import PhysicalRecord

Kind = Literal["simulation", "prediction"]
KINDS = ("simulation", "prediction")


@dataclass(frozen=True)
class LevelScore:
    """e_RMS of one method's output on one test level.

    Parameters
    ----------
    method : str
        Name of the method (``"narx"``, ``"arx"``, ...).
    excitation : {"multisine", "sweep"}
    level : int
        Test level (2, 4 or 6).
    kind : {"simulation", "prediction"}
        Free run from the test force alone, or one step ahead from measured past outputs.
    e_rms : tuple of float
        e_RMS per accelerometer, m/s²; ``inf`` where the model's output diverged.
    e_rms_relative : tuple of float
        `e_rms` divided by the RMS of the measured acceleration of that sensor.
    stable : tuple of bool
        Per accelerometer, False if the model's output diverged (its scores are then ``inf``).
    rate_hz : float
        Sampling rate at which the score was computed, Hz.
    """

    method: str
    excitation: str
    level: int
    kind: str
    e_rms: tuple[float, ...]
    e_rms_relative: tuple[float, ...]
    stable: tuple[bool, ...]
    rate_hz: float

    def to_dict(self) -> dict:
        """The score as a JSON-ready dict (``inf`` written as None)."""
        clean = dict(self.__dict__, stable=list(self.stable))
        for key in ("e_rms", "e_rms_relative"):
            clean[key] = [v if np.isfinite(v) else None for v in getattr(self, key)]
        return clean


def score_level(method: str, excitation: str, level: int, kind: Kind, test: PhysicalRecord,
                accel_model: np.ndarray) -> LevelScore:
    """Score a method's accelerations on a test record.

    Parameters
    ----------
    method, excitation, level, kind
        Labels of the score (see :class:`LevelScore`); `kind` says how `accel_model` was made.
    test : PhysicalRecord
        The held-out test record (at the rate the model ran at).
    accel_model : ndarray, shape (N, n_sensors)
        The model's accelerations, m/s², on the samples of `test`; a sensor whose output is not
        finite diverged: its score is ``inf`` and it is marked unstable.

    Returns
    -------
    LevelScore
    """
    if kind not in KINDS:
        raise OptionError(f"kind {kind!r} is not one of {KINDS}")
    if np.shape(accel_model) != test.accel.shape:
        raise OptionError(f"model output has shape {np.shape(accel_model)}, the test record "
                          f"{test.accel.shape}")
    stable = np.all(np.isfinite(accel_model), axis=0)
    absolute, relative = (np.where(stable, score, np.inf)
                          for score in e_rms(test.accel, np.where(stable, accel_model, 0.0)))
    return LevelScore(method=method, excitation=excitation, level=level, kind=kind,
                      e_rms=tuple(absolute.tolist()), e_rms_relative=tuple(relative.tolist()),
                      stable=tuple(stable.tolist()), rate_hz=1.0 / test.dt)


def format_table(scores: list[LevelScore]) -> str:
    """The scores as a plain-text table, one row per method, excitation, level and kind.

    Absolute e_RMS in m/s², relative in percent of RMS(y_test); a diverged output reads
    ``unstable``.
    """
    n_sensors = len(scores[0].e_rms) if scores else 0
    header = (f"{'method':8} {'excitation':10} {'level':>5} {'kind':10} "
              + " ".join(f"{f'e{s + 1} m/s2':>10}" for s in range(n_sensors)) + " "
              + " ".join(f"{f'e{s + 1} %':>8}" for s in range(n_sensors)))
    rows = [header]
    for score in scores:
        absolute = " ".join(_cell(v, "10.4f") for v in score.e_rms)
        relative = " ".join(_cell(100 * v, "8.1f") for v in score.e_rms_relative)
        rows.append(f"{score.method:8} {score.excitation:10} {score.level:>5} {score.kind:10} "
                    f"{absolute} {relative}")
    return "\n".join(rows)


def _cell(value: float, spec: str) -> str:
    width = int(spec.split(".")[0])
    return format(value, spec) if np.isfinite(value) else f"{'unstable':>{width}}"
