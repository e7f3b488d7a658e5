"""A linear MDOF chain with proportional damping whose FRFs and responses are known exactly.

Independent of the virtual wing rig: five masses in a free-fixed spring chain, modal damping set
per mode (so the normal modes are real), two shakers. The FRF matrix is written analytically by
modal superposition, and burst responses are computed exactly on the DFT grid
(``X_k = H(f_k) F_k``: the periodic response to the repeated burst), so an H1 estimate of
noise-free records equals the analytic FRF.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh

from nlrdm.linear.signals import burst_random


@dataclass(frozen=True)
class Record:
    """Same fields as ``nlrdm.io.PhysicalRecord``."""

    t: np.ndarray
    force: np.ndarray
    accel: np.ndarray
    shaker_sensor: np.ndarray


@dataclass(frozen=True)
class Chain:
    """Truth of the chain: ``M``, ``K`` (n, n), modes, damping, shakers."""

    M: np.ndarray
    K: np.ndarray
    freq_hz: np.ndarray
    zeta: np.ndarray
    phi: np.ndarray            # (n, n) mass-normalised, columns
    shaker_dofs: np.ndarray    # (S,)

    def accelerance(self, freq_hz: np.ndarray) -> np.ndarray:
        """Analytic accelerance (F, n, S) m/s^2/N by modal superposition."""
        w = 2 * np.pi * np.asarray(freq_hz)[:, None]
        wr = 2 * np.pi * self.freq_hz[None, :]
        den = wr**2 - w**2 + 2j * self.zeta * wr * w                    # (F, n_modes)
        phi_s = self.phi[self.shaker_dofs]                               # (S, n_modes)
        receptance = np.einsum("om,fm,sm->fos", self.phi, 1.0 / den, phi_s)
        return -(w[:, :, None] ** 2) * receptance


def chain(masses=(1.0, 1.5, 0.8, 2.0, 1.2), stiff=(6e4, 8e4, 5e4, 9e4, 7e4),
          zeta=(0.010, 0.008, 0.012, 0.010, 0.015), shaker_dofs=(0, 3)) -> Chain:
    """The default five-DOF chain (first spring to ground), modes ~ 14-75 Hz."""
    n = len(masses)
    K = np.zeros((n, n))
    for i, k in enumerate(stiff):
        K[i, i] += k
        if i > 0:
            K[i - 1, i - 1] += k
            K[i - 1, i] -= k
            K[i, i - 1] -= k
    M = np.diag(masses)
    lam, phi = eigh(K, M)
    return Chain(M, K, np.sqrt(lam) / (2 * np.pi), np.asarray(zeta), phi,
                 np.asarray(shaker_dofs))


def burst_records(sys: Chain, n_records: int = 8, fs: float = 512.0, duration: float = 8.0,
                  t_on: float = 4.0, band_hz=(2.0, 150.0), rms: float = 1.0,
                  noise: float = 0.0, seed: int = 0, level: float = 1.0) -> list[Record]:
    """Burst-random records of the chain, responses exact on the DFT grid.

    ``noise`` is the output noise standard deviation relative to each channel's RMS.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs))
    t = np.arange(n) / fs
    freq = np.fft.rfftfreq(n, 1 / fs)
    H = sys.accelerance(freq)
    H[0] = 0.0
    out = []
    for _ in range(n_records):
        force = level * burst_random(t, len(sys.shaker_dofs), band_hz, rms, t_on, rng)
        accel = np.fft.irfft(np.einsum("fos,fs->fo", H, np.fft.rfft(force, axis=0)), n=n, axis=0)
        accel += noise * accel.std(axis=0) * rng.standard_normal(accel.shape)
        out.append(Record(t, force, accel, sys.shaker_dofs.copy()))
    return out


def unit_max_shapes(sys: Chain) -> tuple[np.ndarray, np.ndarray]:
    """Truth shapes (n, n) scaled to unit max |.|, positive at shaker 1, and modal masses (n,)."""
    phi = sys.phi / np.abs(sys.phi).max(axis=0)
    phi = phi * np.sign(phi[sys.shaker_dofs[0]])
    mass = np.einsum("im,ij,jm->m", phi, sys.M, phi)
    return phi, mass
