"""The magnitudes nlrdm's arithmetic holds, checked before any numerics (LAPACK) see a number.

The nonlinear stage squares cubic terms in its Gram matrices: sixth powers of the modal states,
summed over every sample. A number of magnitude 1e30 keeps those sums within float64
(1e180 x N); one of 1e50 overflows them, one of 1e-60 underflows them to zero. So every array a
user hands in (record, modal model, modal equation, term parameter) is refused by name when it
is not finite, or when its largest magnitude lies outside ``[MIN_MAGNITUDE, MAX_MAGNITUDE]``.
An array of zeros has no scale and passes: the checks of what it stands for name it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nlrdm.errors import NlrdmError, RecordError

MAX_MAGNITUDE = 1e30
"""Largest magnitude of an input array (SI units)."""
MIN_MAGNITUDE = 1e-30
"""Smallest non-zero peak magnitude of an input array (SI units)."""


def check_scale(values: Any, key: str, source: str, *, high: float = MAX_MAGNITUDE,
                low: float = MIN_MAGNITUDE, error: type[NlrdmError] = RecordError) -> None:
    """Refuse values that are not finite or whose peak magnitude is outside ``[low, high]``.

    Parameters
    ----------
    values : array_like of float
        The numbers (any shape).
    key : str
        Their name, as the user knows it (``'accel'``, ``'modal_mass'``).
    source : str
        Where they came from (file name), the start of the message.
    high, low : float
        Admissible range of the largest magnitude; ``low=0`` admits any small peak.
    error : type of NlrdmError
        What to raise.

    Raises
    ------
    NlrdmError
        Of type `error`, naming `source`, `key` and the first bad value.
    """
    array = np.asarray(values, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(array.ravel()))
    if bad.size:
        where = tuple(int(i) for i in np.unravel_index(bad[0], array.shape))
        at = f" at index {where}" if where else ""
        raise error(f"{source}: '{key}' is {array.ravel()[bad[0]]}{at}")
    peak = float(np.max(np.abs(array))) if array.size else 0.0
    if peak > high or 0.0 < peak < low:
        raise error(f"{source}: '{key}' reaches {peak:.3g} in magnitude, outside the range "
                    f"{low:g}..{high:g} the arithmetic holds (sixth powers over- or underflow)")
