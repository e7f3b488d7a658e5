"""Force appropriation: the multivariate mode indicator function (MMIF) and force patterns.

At a normal mode's undamped natural frequency the response of a proportionally damped structure
to the right force pattern is in phase quadrature with the force, so the real (coincident) part
of ``H F`` vanishes. The MMIF is the smallest eigenvalue ``lambda`` of
``Re(H)^T Re(H) F = lambda (Re(H)^T Re(H) + Im(H)^T Im(H)) F`` (Williams, Crowley and Vold):
the least possible share of coincident response; it dips towards zero at each mode and its
eigenvector is the appropriated force pattern. Accelerance, mobility and receptance give the same
MMIF (they differ by real factors or a 90 degree turn common to all responses).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import argrelmin

from nlrdm.errors import OptionError, RecordError
from nlrdm.linear.frf import FRF


def mmif(frf: FRF) -> tuple[np.ndarray, np.ndarray]:
    """Multivariate mode indicator function over frequency.

    Parameters
    ----------
    frf : FRF
        ``H`` (F, n_sensors, S).

    Returns
    -------
    freq_hz : ndarray, shape (F,)
    indicator : ndarray, shape (F, S)
        Eigenvalues (0..1) ascending at each line; column 0 is the MMIF, columns 1.. reveal
        repeated or close modes.
    """
    values, _ = _eig_all(frf.H)
    return frf.freq_hz, values


def mmif_minima(frf: FRF, threshold: float = 0.5) -> np.ndarray:
    """Frequencies (Hz) of the local minima of the MMIF below ``threshold``, ascending."""
    freq, indicator = mmif(frf)
    idx = argrelmin(indicator[:, 0])[0]
    return freq[idx[indicator[idx, 0] < threshold]]


def force_pattern(frf: FRF, freq_hz: float, search_hz: float = 0.0) -> np.ndarray:
    """Appropriated force pattern at a frequency, normalised to shaker 1 = 1.

    Parameters
    ----------
    frf : FRF
    freq_hz : float
        Mode frequency (Hz).
    search_hz : float
        Half-width (Hz) of a window around ``freq_hz`` in which the line with the lowest MMIF is
        used; 0 takes the nearest line.

    Returns
    -------
    ndarray, shape (S,)
        Real force amplitudes with shaker 1 = 1 (signs give in/anti-phase shakers).
    """
    near = np.abs(frf.freq_hz - freq_hz) <= max(search_hz, 0.0)
    if not near.any():
        near = np.abs(frf.freq_hz - freq_hz) == np.abs(frf.freq_hz - freq_hz).min()
    idx = np.flatnonzero(near)
    values, vectors = _eig_all(frf.H[idx])
    best = int(np.argmin(values[:, 0]))
    pattern = vectors[best][:, 0]
    if abs(pattern[0]) < 1e-9 * np.abs(pattern).max():
        raise OptionError(f"the pattern at {freq_hz:.3f} Hz has no shaker-1 component")
    return pattern / pattern[0]


def quadrature_index(response: np.ndarray, force: np.ndarray) -> float:
    """Mode purity of an appropriated response: share of the response in quadrature with force.

    ``1 - sum |Re x_i| |x_i| / sum |x_i|^2`` with the response phasors ``x`` turned by the phase
    of shaker 1's force (the mode indicator function of a tuned test): 1 for a pure normal mode
    at its natural frequency, lower when other modes or mistuning add coincident response.

    Parameters
    ----------
    response : ndarray, shape (n_sensors,) complex
        Response phasors at the tuned frequency (any of displacement/velocity/acceleration).
    force : ndarray, shape (S,) complex
        Force phasors at the same frequency.

    Returns
    -------
    float
    """
    response = np.asarray(response, dtype=complex)
    force = np.asarray(force, dtype=complex)
    if response.ndim != 1 or force.ndim != 1 or abs(force[0]) == 0.0:
        raise RecordError(f"need response (n_sensors,) and force (S,) with shaker 1 driven, got "
                          f"{response.shape}, {force.shape}")
    x = response * np.exp(-1j * np.angle(force[0]))
    return float(1.0 - np.sum(np.abs(x.real) * np.abs(x)) / np.sum(np.abs(x) ** 2))


def _eig_all(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Generalised eigenvalues (F, S) ascending and eigenvectors (F, S, S) at every line."""
    real = H.real.transpose(0, 2, 1) @ H.real
    total = real + H.imag.transpose(0, 2, 1) @ H.imag
    L = np.linalg.cholesky(total)          # total = L L^T; solve the symmetric standard problem
    Linv = np.linalg.inv(L)
    values, y = np.linalg.eigh(Linv @ real @ Linv.transpose(0, 2, 1))
    return values, Linv.transpose(0, 2, 1) @ y
