"""Poles from an FRF matrix: polyreference least-squares complex frequency (PolyMAX family).

Right matrix-fraction model per output ``o`` (Peeters et al. 2004),
``H_o(w) = N_o(w) D(w)^-1`` with ``N_o = sum_r Omega_r(w) beta_or`` (1 x S) and
``D = sum_r Omega_r(w) alpha_r`` (S x S), ``Omega_r(w) = exp(i w dt r)``. The linearised
least-squares problem is reduced to the real normal equations of the denominator alone,
``M alpha = 0`` with ``M = sum_o (T_o - S_o^T R_o^-1 S_o)``, solved with ``alpha_p = I``.
The poles are the eigenvalues of the block companion matrix of ``alpha``; its eigenvectors
give the (right) participation vectors used for vector stability. Normal matrices are built once
at the highest order; every lower order is a sub-block, so a whole stabilization diagram costs
one pass over the data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.errors import IdentificationError, OptionError
from nlrdm.linear.frf import FRF
from nlrdm.linear.mac import mac

FREQ_TOL = 0.01
DAMP_TOL = 0.05
MAC_TOL = 0.98


@dataclass(frozen=True)
class Stabilization:
    """Poles of every model order and how stable each is against the order below.

    Attributes
    ----------
    order : ndarray, shape (P,) int
        Model order of each pole.
    freq_hz : ndarray, shape (P,)
        Undamped natural frequency ``|lambda| / 2 pi`` (Hz).
    zeta : ndarray, shape (P,)
        Damping ratio ``-Re(lambda) / |lambda|``.
    pole : ndarray, shape (P,) complex
        Continuous-time pole ``lambda`` (rad/s), positive imaginary part.
    stability : ndarray, shape (P,) int
        0 new, 1 frequency stable, 2 frequency and damping stable, 3 also vector stable
        (tolerances ``FREQ_TOL``, ``DAMP_TOL``, ``MAC_TOL``).
    band_hz : (float, float)
        Band the poles were estimated in (Hz).
    """

    order: np.ndarray
    freq_hz: np.ndarray
    zeta: np.ndarray
    pole: np.ndarray
    stability: np.ndarray
    band_hz: tuple[float, float]


def stabilization_diagram(frf: FRF, band_hz: tuple[float, float], max_order: int = 30,
                          min_order: int = 1) -> Stabilization:
    """PolyMAX poles at orders ``min_order..max_order`` and their stability.

    Parameters
    ----------
    frf : FRF
        FRF matrix, ``H`` (F, n_sensors, S).
    band_hz : (float, float)
        Analysis band (Hz).
    max_order, min_order : int
        Polynomial orders; order ``p`` gives ``p * S`` poles (``p * S / 2`` modes at most).

    Returns
    -------
    Stabilization
    """
    if not 1 <= min_order < max_order:
        raise OptionError(f"need 1 <= min_order < max_order, got {min_order}, {max_order}")
    sub = frf.band(band_hz)
    if len(sub.freq_hz) < 2 * max_order:
        raise IdentificationError(f"{len(sub.freq_hz)} frequency lines in {band_hz} Hz are too "
                                  f"few for order {max_order}")
    dt = 0.5 / sub.freq_hz[-1]
    R, S, T = _normal_blocks(sub, dt, max_order)
    rows, previous = [], None
    for p in range(min_order, max_order + 1):
        lam, vec = _poles(R, S, T, p, sub.H.shape[2], dt)
        keep = (lam.imag > 0) & (lam.real < 0)
        f_hz = np.abs(lam) / (2 * np.pi)
        keep &= (f_hz >= band_hz[0]) & (f_hz <= band_hz[1])
        lam, vec = lam[keep], vec[:, keep]
        code = _stability(lam, vec, previous)
        rows.append((np.full(lam.size, p), lam, code))
        previous = (lam, vec)
    order = np.concatenate([r[0] for r in rows])
    pole = np.concatenate([r[1] for r in rows])
    code = np.concatenate([r[2] for r in rows])
    return Stabilization(order, np.abs(pole) / (2 * np.pi), -pole.real / np.abs(pole), pole,
                         code, (float(band_hz[0]), float(band_hz[1])))


@dataclass(frozen=True)
class PickedPoles:
    """Candidate physical poles from a stabilization diagram.

    Attributes
    ----------
    pole : ndarray, shape (n,) complex
        Poles ``lambda`` (rad/s), ascending frequency.
    persistence : ndarray, shape (n,) int
        Number of model orders at which each pole's cluster appears.
    """

    pole: np.ndarray
    persistence: np.ndarray

    @property
    def freq_hz(self) -> np.ndarray:
        """Undamped natural frequencies (Hz), shape (n,)."""
        return np.abs(self.pole) / (2 * np.pi)

    def keep(self, mask: np.ndarray) -> PickedPoles:
        """The candidates where ``mask`` (n,) is true."""
        return PickedPoles(self.pole[mask], self.persistence[mask])


def pick_poles(stab: Stabilization, min_share: float = 0.3, freq_tol: float = FREQ_TOL,
               damp_tol: float = 0.25, min_code: int = 2) -> PickedPoles:
    """Candidate physical poles: clusters of stable poles that persist over the model orders.

    Poles with stability code ``min_code`` or more are grouped, order by order, with the
    cluster whose latest pole is within ``freq_tol`` in frequency and ``damp_tol`` in damping
    (relative), at most one pole per order; a cluster is a candidate if it appears at
    ``min_share`` of the orders or more. Its pole is the median frequency and damping over the
    upper half of its orders, where the estimates have converged.

    Parameters
    ----------
    stab : Stabilization
    min_share : float
        Fraction of the orders a cluster must appear in (at least 3 orders).
    freq_tol, damp_tol : float
        Relative frequency and damping tolerances of a cluster.
    min_code : int
        Least stability code counted (2: frequency and damping stable). Vector stability (3)
        is not required by default: with (nearly) noise-free data the over-parametrised
        denominators share factors and their right vectors are not unique, while the pole
        itself stays put.

    Returns
    -------
    PickedPoles
    """
    stable = np.flatnonzero(stab.stability >= min_code)
    if stable.size == 0:
        raise IdentificationError(f"no stable poles in {stab.band_hz} Hz")
    members = _clusters(stab, stable, freq_tol, damp_tol)
    n_orders = np.unique(stab.order).size
    persistence = np.array([m.size for m in members])
    chosen = np.flatnonzero(persistence >= max(3, min_share * n_orders))
    if chosen.size == 0:
        raise IdentificationError(f"no pole persists over {min_share:.0%} of the orders in "
                                  f"{stab.band_hz} Hz")
    poles = np.array([_cluster_pole(stab, members[c]) for c in chosen])
    order = np.argsort(np.abs(poles))
    return PickedPoles(poles[order], persistence[chosen][order])


def _cluster_pole(stab: Stabilization, idx: np.ndarray) -> complex:
    """Median pole of the upper half of orders in a cluster."""
    orders = stab.order[idx]
    upper = idx[orders >= np.median(orders)]
    omega = 2 * np.pi * np.median(stab.freq_hz[upper])
    zeta = np.median(stab.zeta[upper])
    return complex(-zeta * omega, omega * np.sqrt(1 - zeta**2))


def _clusters(stab: Stabilization, idx: np.ndarray, freq_tol: float,
              damp_tol: float) -> list[np.ndarray]:
    """Pole indices grouped into clusters that track one pole through increasing order."""
    clusters: list[list[int]] = []
    for i in idx[np.argsort(stab.order[idx], kind="stable")]:
        f, z, o = stab.freq_hz[i], stab.zeta[i], stab.order[i]
        best, best_df = None, np.inf
        for c in clusters:
            last = c[-1]
            df = abs(stab.freq_hz[last] - f)
            if (stab.order[last] < o and df <= freq_tol * f and df < best_df
                    and abs(stab.zeta[last] - z) <= damp_tol * stab.zeta[last]):
                best, best_df = c, df
        if best is None:
            clusters.append([i])
        else:
            best.append(i)
    return [np.array(c) for c in clusters]


def _normal_blocks(frf: FRF, dt: float, p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Summed reduced-problem blocks at order ``p``.

    Returns per output ``R_o`` stacked (n_out, p+1, p+1), ``S_o`` (n_out, p+1, (p+1)S) and
    ``T_o`` (n_out, (p+1)S, (p+1)S); outputs are weighted by the inverse RMS of their FRFs.
    """
    omega = 2 * np.pi * frf.freq_hz
    basis = np.exp(1j * np.outer(omega * dt, np.arange(p + 1)))          # (F, p+1)
    H = frf.H                                                             # (F, n_out, S)
    weight = 1.0 / np.sqrt(np.mean(np.abs(H) ** 2, axis=(0, 2)))          # (n_out,)
    R0 = (basis.conj().T @ basis).real
    R = weight[:, None, None] ** 2 * R0[None]
    n_f, n_out, n_in = H.shape
    S = np.empty((n_out, p + 1, (p + 1) * n_in))
    T = np.empty((n_out, (p + 1) * n_in, (p + 1) * n_in))
    for o in range(n_out):
        K = (basis[:, :, None] * H[:, o, None, :]).reshape(n_f, -1)      # Omega kron H_o
        S[o] = -weight[o] ** 2 * (basis.conj().T @ K).real
        T[o] = weight[o] ** 2 * (K.conj().T @ K).real
    return R, S, T


def _poles(R: np.ndarray, S: np.ndarray, T: np.ndarray, p: int, n_in: int,
           dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Poles (rad/s) and participation vectors (S, n) of the order-``p`` model."""
    m = n_in * (p + 1)
    Rp, Sp, Tp = R[:, :p + 1, :p + 1], S[:, :p + 1, :m], T[:, :m, :m]
    M = np.sum(Tp - Sp.transpose(0, 2, 1) @ np.linalg.solve(Rp, Sp), axis=0)
    k = n_in * p
    alpha = -np.linalg.solve(M[:k, :k], M[:k, k:])                       # (pS, S)
    companion = np.zeros((k, k))
    companion[:-n_in, n_in:] = np.eye(k - n_in)
    companion[-n_in:, :] = -_block_row(alpha, p, n_in)
    z, vec = np.linalg.eig(companion)
    z = z.astype(complex)
    lam = np.log(z) / dt
    return lam, vec[:n_in]


def _block_row(alpha: np.ndarray, p: int, n_in: int) -> np.ndarray:
    """``[alpha_0, ..., alpha_{p-1}]`` side by side (S, pS) from the stacked (pS, S)."""
    return np.hstack([alpha[r * n_in:(r + 1) * n_in] for r in range(p)])


def _stability(lam: np.ndarray, vec: np.ndarray, previous) -> np.ndarray:
    """Stability code of each pole against the previous order's nearest pole (complex plane)."""
    code = np.zeros(lam.size, dtype=int)
    if previous is None or previous[0].size == 0:
        return code
    prev_lam, prev_vec = previous
    f, f0 = np.abs(lam), np.abs(prev_lam)
    z, z0 = -lam.real / f, -prev_lam.real / f0
    for i in range(lam.size):
        j = int(np.argmin(np.abs(prev_lam - lam[i])))
        if abs(f0[j] - f[i]) > FREQ_TOL * f[i]:
            continue
        code[i] = 1
        if abs(z0[j] - z[i]) > DAMP_TOL * z[i]:
            continue
        code[i] = 2
        if mac(vec[:, i], prev_vec[:, j])[0, 0] >= MAC_TOL:
            code[i] = 3
    return code
