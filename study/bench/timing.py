"""How the benchmark measures time: wall clock and this process's CPU time, median of repeats."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def median_seconds(function: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall-clock and CPU (all threads of this process) seconds over ``repeats`` calls."""
    _, wall, cpu = median_timed(function, repeats)
    return wall, cpu


def median_timed(function: Callable[[], object], repeats: int) -> tuple[object, float, float]:
    """The first call's value, and the median wall-clock and CPU seconds over ``repeats`` calls."""
    runs = [timed(function) for _ in range(repeats)]
    return (runs[0][0], float(np.median([wall for _, wall, _ in runs])),
            float(np.median([cpu for _, _, cpu in runs])))



def timed(function: Callable[[], object]) -> tuple[object, float, float]:
    """``function()``, its wall-clock and its CPU seconds."""
    start, start_cpu = time.perf_counter(), time.process_time()
    value = function()
    return value, time.perf_counter() - start, time.process_time() - start_cpu
