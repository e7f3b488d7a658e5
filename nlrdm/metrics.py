"""Every score of nlrdm in one place (DESIGN.md, Scores).

* :func:`nmse`: normalised mean square error in percent, what models are ranked by;
  :func:`nmse_from_sse` the same from summed squared errors (the windowed simulation error of
  :mod:`nlrdm.simulation.shooting`, many models at once);
* :func:`mse_paper`: the paper's MSE as written, ``mean(((p - p~) / p)^2)``, offered, never used
  to rank (it divides by ``p``, undefined at zero crossings);
* :func:`e_rms`: the benchmark figure of merit on a held-out record, absolute and relative.
"""

from __future__ import annotations

import numpy as np

from nlrdm.errors import IdentificationError


def nmse(y: np.ndarray, y_hat: np.ndarray) -> float:
    """Normalised mean square error in percent.

    ``100 * sum((y - y_hat)^2) / (N * var(y))``: under 5 % is a good model, under 1 % excellent.

    Parameters
    ----------
    y, y_hat : ndarray, shape (N,)
        Measured and predicted values.
    """
    variance = float(np.var(y))
    if variance == 0.0:
        raise IdentificationError("NMSE is undefined: the measured signal is constant")
    return float(100.0 * np.mean((y - y_hat) ** 2) / variance)


def nmse_from_sse(sse: np.ndarray, y: np.ndarray) -> np.ndarray:
    """NMSE (%) of models whose squared errors over the samples ``y`` sum to ``sse``.

    ``100 * sse / (N * var(y))``; an infinite ``sse`` (a diverged model) stays infinite.

    Parameters
    ----------
    sse : ndarray, shape (n_models,)
        Sum over the N samples of each model's squared error.
    y : ndarray, shape (N,)
        The measured values scored.
    """
    variance = float(np.var(y)) if y.size else 0.0
    if variance == 0.0:
        raise IdentificationError("NMSE is undefined: the scored measurement is constant or empty")
    return 100.0 * np.asarray(sse, dtype=float) / (y.size * variance)


def mse_paper(p: np.ndarray, p_model: np.ndarray) -> float:
    """The paper's MSE of a simulated modal displacement, ``mean(((p - p~) / p)^2)``.

    Instants where the measured ``p`` is exactly zero are left out; near zero crossings the ratio
    still dominates, which is why models are never ranked by it.

    Parameters
    ----------
    p, p_model : ndarray, shape (N,)
        Measured and simulated modal displacements (m).
    """
    nonzero = p != 0.0
    return float(np.mean(((p[nonzero] - p_model[nonzero]) / p[nonzero]) ** 2))


def e_rms(y: np.ndarray, y_model: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The benchmark's ``e_RMS = sqrt(mean((y_model - y)^2))`` per output, and relative to RMS(y).

    Parameters
    ----------
    y, y_model : ndarray, shape (N,) or (N, n_outputs)
        Measured and modelled outputs (same units).

    Returns
    -------
    absolute, relative : ndarray, shape (n_outputs,) or ()
        ``e_RMS`` in the outputs' units, and divided by the RMS of ``y``.
    """
    absolute = np.sqrt(np.mean((np.asarray(y_model) - np.asarray(y)) ** 2, axis=0))
    scale = np.sqrt(np.mean(np.asarray(y) ** 2, axis=0))
    if np.any(scale == 0.0):
        raise IdentificationError("relative e_RMS is undefined: a measured output is zero")
    return absolute, absolute / scale
