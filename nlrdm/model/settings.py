"""How an equation was identified: what a diagnosis needs to rebuild the same regression problem.

Saved with the equation (DESIGN.md keys ``band_hz``, ``seed``, ``modes``, ``start`` and ``stop``;
``split``, ``select`` and ``measure_edge`` added beside them), checked
when it is built, so a model file with a bad setting is refused by name before any work starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from nlrdm.errors import RecordError

DEFAULT_SEED = 0
"""Seed of the random half split when none is given."""

MEASURE_EDGE = 0.5
"""Lower edge of the windowed simulation error's band, as a share of the integration band's.

A quadratic stiffness puts slowly varying content below the integration band into every mode
(at the difference of the response's frequencies), which the simulation carries and a window's
constant offset cannot stand in for. The regression keeps its band (one filter on every side of
Eq. 10 keeps it exact); the error measure takes its states down to this share of its lower edge
(20 % of the mode's frequency by default) and compares like with like.

Chosen by experiment, the calibration (``python -m study.calibration --lower-edge FACTOR``) against
the dynamic recovery (``python -m study.recovery --measure-edge FACTOR``; true support out of 36
white / 36 coloured cases by the windowed simulation rule), both at 1 % noise where not stated:

======  ===========================  ===================  ==================  ============
factor  physical truth within 3x     largest ratio        median noise-only   recovery
        the noise (of 42 records)    to the noise         score (%)           (simulation)
======  ===========================  ===================  ==================  ============
1.0     40                           198                  0.00063             35 / 28
0.8     40                           46.3                 0.00114             36 / 31
0.7     40                           17.4                 0.00172             36 / 28
0.6     40                           6.62                 0.00331             33 / 25
0.5     42                           2.64                 0.00598             33 / 24
======  ===========================  ===================  ==================  ============

Only 0.5 scores the exact truth within 3x the noise on every record the study uses; the price is
resolution: the noise alone scores ~10x higher (more low-frequency noise is integrated), and the
simulation rule then recovers known supports as often as the equation rule (33 / 24), no more.
A user who needs resolution more than calibration on every record can raise it
(``identify --measure-edge``).
"""

SPLITS = ("random", "blocks")
"""Validation splits: random half of the instants (the paper's), or contiguous blocks."""
SELECTS = ("equation", "simulation")
"""Scores the tolerance rule can choose a model size by: the equation error of each size's best
model, or its windowed simulation error (:mod:`nlrdm.nonlinear.selection.by_simulation`)."""


@dataclass(frozen=True)
class Settings:
    """Identification settings of one modal equation.

    Parameters
    ----------
    band_hz : (float, float)
        Integration band (Hz), ``0 <= lo < hi``.
    seed : int
        Seed of the random half split, ``>= 0``.
    modes : tuple of int
        Retained nonlinear modes (1-based, ascending).
    start : float or None
        First fitted time (s); None for the pipeline's default (half the peak response).
    stop : float or None
        Last fitted time (s); None for the pipeline's default (the end of the decay).
    split : {"random", "blocks"}
        Validation split (a model file without the key: ``"random"``, as before it was saved).
    select : {"equation", "simulation"}
        Score the model size was chosen by (without the key: ``"equation"``).
    measure_edge : float
        Lower edge of the windowed simulation error's band as a share of ``band_hz``'s, ``> 0``
        (without the key: :data:`MEASURE_EDGE`).
    """

    band_hz: tuple[float, float]
    seed: int = DEFAULT_SEED
    modes: tuple[int, ...] = ()
    start: float | None = None
    stop: float | None = None
    split: str = "random"
    select: str = "equation"
    measure_edge: float = MEASURE_EDGE

    def __post_init__(self) -> None:
        band = self.band_hz
        if not (len(band) == 2 and all(map(_is_number, band)) and 0.0 <= band[0] < band[1]):
            raise RecordError(f"'band_hz' {list(band)!r} is not two frequencies (Hz), 0 <= lo < hi")
        if not (_is_integer(self.seed) and self.seed >= 0):
            raise RecordError(f"'seed' {self.seed!r} is not an integer >= 0")
        if not all(_is_integer(m) and m >= 1 for m in self.modes):
            raise RecordError(f"'modes' {list(self.modes)!r} is not a list of mode numbers")
        for key in ("start", "stop"):
            value = getattr(self, key)
            if value is not None and not _is_number(value):
                raise RecordError(f"'{key}' {value!r} is not a time (s)")
        if self.start is not None and self.stop is not None and self.stop <= self.start:
            raise RecordError(f"'stop' {self.stop!r} is not after 'start' {self.start!r}")
        if self.split not in SPLITS:
            raise RecordError(f"'split' {self.split!r} is not one of {', '.join(SPLITS)}")
        if self.select not in SELECTS:
            raise RecordError(f"'select' {self.select!r} is not one of {', '.join(SELECTS)}")
        if not (_is_number(self.measure_edge) and self.measure_edge > 0.0):
            raise RecordError(f"'measure_edge' {self.measure_edge!r} is not a positive factor")

    def to_dict(self) -> dict:
        """JSON form: ``band_hz``, ``seed``, ``modes``, ``split``, ``select``, ``measure_edge``
        and, when set, ``start`` and ``stop``."""
        data = {"band_hz": list(self.band_hz), "seed": self.seed, "modes": list(self.modes),
                "split": self.split, "select": self.select, "measure_edge": self.measure_edge}
        return {**data, **{key: getattr(self, key) for key in ("start", "stop")
                           if getattr(self, key) is not None}}

    @classmethod
    def from_dict(cls, data: dict) -> Settings | None:
        """The settings recorded in a model file's JSON; None when it records none (a linear mode)."""
        if "band_hz" not in data:
            extra = [key for key in ("seed", "modes", "start", "stop", "split", "select",
                                     "measure_edge") if key in data]
            if extra:
                raise RecordError(f"'{extra[0]}' is recorded without 'band_hz'")
            return None
        band, modes = data["band_hz"], data.get("modes", [])
        if not isinstance(band, list) or not isinstance(modes, list):
            raise RecordError(f"'band_hz' {band!r} and 'modes' {modes!r} must be lists")
        return cls(band_hz=tuple(band), seed=data.get("seed", DEFAULT_SEED), modes=tuple(modes),
                   start=data.get("start"), stop=data.get("stop"),
                   split=data.get("split", "random"), select=data.get("select", "equation"),
                   measure_edge=data.get("measure_edge", MEASURE_EDGE))


def _is_integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
