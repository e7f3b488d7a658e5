"""How an equation was identified: what a diagnosis needs to rebuild the same regression problem.

Saved with the equation (DESIGN.md keys ``band_hz``, ``seed``, ``modes``, ``start`` and ``stop``;
``split`` and ``select`` added beside them), checked
when it is built, so a model file with a bad setting is refused by name before any work starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from nlrdm.errors import RecordError

DEFAULT_SEED = 0
"""Seed of the random half split when none is given."""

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
    """

    band_hz: tuple[float, float]
    seed: int = DEFAULT_SEED
    modes: tuple[int, ...] = ()
    start: float | None = None
    stop: float | None = None
    split: str = "random"
    select: str = "equation"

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

    def to_dict(self) -> dict:
        """JSON form: ``band_hz``, ``seed``, ``modes``, ``split``, ``select`` and, when set,
        ``start`` and ``stop``."""
        data = {"band_hz": list(self.band_hz), "seed": self.seed, "modes": list(self.modes),
                "split": self.split, "select": self.select}
        return {**data, **{key: getattr(self, key) for key in ("start", "stop")
                           if getattr(self, key) is not None}}

    @classmethod
    def from_dict(cls, data: dict) -> Settings | None:
        """The settings recorded in a model file's JSON; None when it records none (a linear mode)."""
        if "band_hz" not in data:
            extra = [key for key in ("seed", "modes", "start", "stop", "split", "select")
                     if key in data]
            if extra:
                raise RecordError(f"'{extra[0]}' is recorded without 'band_hz'")
            return None
        band, modes = data["band_hz"], data.get("modes", [])
        if not isinstance(band, list) or not isinstance(modes, list):
            raise RecordError(f"'band_hz' {band!r} and 'modes' {modes!r} must be lists")
        return cls(band_hz=tuple(band), seed=data.get("seed", DEFAULT_SEED), modes=tuple(modes),
                   start=data.get("start"), stop=data.get("stop"),
                   split=data.get("split", "random"), select=data.get("select", "equation"))


def _is_integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
