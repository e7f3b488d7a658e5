"""What the fixed-step time integrators share: step and initial-state checks, status codes.

:mod:`study.rigs.newmark` (physical models) and :mod:`nlrdm.simulation.rk4` (identified modal equations)
both step a force given at output samples, start from a checked state and report a divergence
by a status code from compiled code; the checks and codes live here once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from nlrdm.errors import OptionError

OK, DIVERGED = 0, 1


def step_size(dt: float, substeps: int) -> float:
    """Integration step ``dt / substeps`` (s) after checking both.

    Parameters
    ----------
    dt : float
        Output sample interval (s), positive.
    substeps : int
        Integration steps per output sample, an integer >= 1.

    Returns
    -------
    float
        The step (s).
    """
    if not dt > 0.0 or int(substeps) != substeps or substeps < 1:
        raise OptionError(f"need dt > 0 and an integer substeps >= 1, got {dt}, {substeps}")
    return dt / substeps


def initial_state(value: ArrayLike | None, n: int, name: str) -> np.ndarray:
    """A checked copy of an initial state, zero when not given.

    Parameters
    ----------
    value : array_like, shape (n,), optional
        Initial displacement or velocity; ``None`` for zero.
    n : int
        Number of coordinates.
    name : str
        Name of the argument, for the error message.

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    if value is None:
        return np.zeros(n)
    value = np.asarray(value, dtype=float)
    if value.shape != (n,) or not np.all(np.isfinite(value)):
        raise OptionError(f"{name} must be finite with shape ({n},), got {value.shape}")
    return value.copy()


def finite_or_inf(amplitude: float) -> float:
    """A diverged amplitude as a number: NaN (overflowed arithmetic) reads as infinite."""
    return float(amplitude) if not np.isnan(amplitude) else float("inf")
