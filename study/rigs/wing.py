"""The virtual wing/store/pylon rig: linear modes, modal truth, shaker tests and free decay.

The finite-element model (design, matrices, pylons, static equilibrium ``x_eq``, damping) is in
:mod:`study.rigs.wing_fe`. Everything linear here (modes, damping, modal truth) is the
linearisation about ``x_eq``; about it the pylon force is ``g(d0) + g1 e + g2 e^2 + c3 e^3`` with
``e = d - d0``, ``g1 = c1 + 2 c2 d0 + 3 c3 d0^2`` and ``g2 = c2 + 3 c3 d0``. Records are simulated
by Newmark integration of the physical model with the pylons as nonlinear springs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations_with_replacement
from math import factorial

import numpy as np
from scipy.linalg import eigh
from scipy.signal import resample_poly

from nlrdm.errors import OptionError
from nlrdm.linear.frf import FRF
from nlrdm.model.terms import Factor, Term
from nlrdm.records import PhysicalRecord
from study.rigs.newmark import PhysicalResponse, Springs, integrate_physical
from study.rigs.wing_fe import (
    N_RIGID,
    Structure,
    WingDesign,
    assemble,
    damping_ratios,
    linear_stiffness,
    modal_damping_matrix,
    pylon_force,
    static_equilibrium,
)

OVERSAMPLE = 4  # integration grid per sample (see oversampled)


@dataclass(frozen=True)
class RigModes:
    """Linear modes of a rig, scaled to unit maximum over the sensors.

    Each shape has unit maximum absolute value over the 9 sensors and is positive at the sensor
    collocated with shaker 1; ``modal_mass = phi.T @ M @ phi`` with that scaling.

    Attributes
    ----------
    freq_hz, zeta, modal_mass : numpy.ndarray, shape (n,)
        Undamped natural frequency (Hz), modal damping ratio, modal mass (kg).
    shapes : numpy.ndarray, shape (9, n)
        Shapes at the sensors.
    shapes_at_shakers : numpy.ndarray, shape (2, n)
        Shapes at the shaker stations (the generalised-force weights ``f = phi_s.T @ F``).
    symmetric : numpy.ndarray of bool, shape (n,)
        Vertical centreline motion mirrors about mid-span.
    store_participation : numpy.ndarray, shape (n,), or None
        Share of the mode's strain energy stored in the two pylon springs (0..1); ``None`` for
        a modal-only rig.
    full_shapes : numpy.ndarray, shape (n_dof, n), or None
        Shapes on every DOF (same scaling); ``None`` for a modal-only rig.
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    modal_mass: np.ndarray
    shapes: np.ndarray
    shapes_at_shakers: np.ndarray
    symmetric: np.ndarray
    store_participation: np.ndarray | None
    full_shapes: np.ndarray | None

    @property
    def omega(self) -> np.ndarray:
        """Undamped natural frequencies (rad/s), shape (n,)."""
        return 2.0 * np.pi * self.freq_hz

    @property
    def modal_stiffness(self) -> np.ndarray:
        """``k_r = m_r omega_r^2`` (N/m), shape (n,)."""
        return self.modal_mass * self.omega**2

    @property
    def modal_damping(self) -> np.ndarray:
        """``c_r = 2 zeta_r omega_r m_r`` (N s/m), shape (n,)."""
        return 2.0 * self.zeta * self.omega * self.modal_mass


@dataclass(frozen=True)
class ModalTruth:
    """Exact modal equation of one mode: ``m a + c v + k p + sum(A * term) = f`` (Eq. 15 LHS)."""

    mode: int
    mass: float
    c: float
    k: float
    terms: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class WingRig:
    """The virtual wing/store/pylon rig (a physical model; see the module docstring).

    Attributes
    ----------
    design : WingDesign
    M, C, K : numpy.ndarray, shape (n_dof, n_dof)
        Mass (kg), modal damping (N s/m) and structural stiffness without the pylons (N/m).
    pylon_direction : numpy.ndarray, shape (2, n_dof)
        Pylon deflection ``d = pylon_direction @ x`` (m).
    pylon_coeffs : numpy.ndarray, shape (2, 4)
        ``(c0, c1, c2, c3)`` of each pylon (Eq. 11-12).
    x_eq : numpy.ndarray, shape (n_dof,)
        Static equilibrium under the pylon preloads; every record starts there.
    sensors : numpy.ndarray, shape (9, n_dof)
    shaker_forcing : numpy.ndarray, shape (n_dof, 2)
    shaker_sensor : numpy.ndarray of int, shape (2,)
    fs : float
        Sampling rate (Hz).
    """

    design: WingDesign
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    pylon_direction: np.ndarray
    pylon_coeffs: np.ndarray
    x_eq: np.ndarray
    sensors: np.ndarray
    shaker_forcing: np.ndarray
    shaker_sensor: np.ndarray
    fs: float

    @property
    def springs(self) -> Springs:
        """The two pylons as :class:`study.rigs.newmark.Springs` (Eq. 11-12 on ``d = D x``)."""
        return Springs(self.pylon_direction, self.pylon_coeffs)

    @property
    def d0(self) -> np.ndarray:
        """Static pylon deflections (m), shape (2,)."""
        return self.pylon_direction @ self.x_eq

    @property
    def pylon_coeffs_at_equilibrium(self) -> np.ndarray:
        """``(g(d0), g1, g2, c3)`` per pylon: Eq. 11-12 expanded about ``d0``, shape (2, 4)."""
        c0, c1, c2, c3 = self.pylon_coeffs.T
        d0 = self.d0
        g0, g1 = pylon_force(self.pylon_coeffs, d0)
        return np.column_stack([g0, g1, c2 + 3.0 * c3 * d0, c3])

    def _eigen(self) -> tuple[np.ndarray, np.ndarray]:
        K_lin = linear_stiffness(self._structure(), self.pylon_coeffs, self.x_eq)
        lam, phi = eigh(K_lin, self.M)
        return np.sqrt(np.clip(lam, 0.0, None)), phi

    def _structure(self) -> Structure:
        return Structure(self.M, self.K, self.pylon_direction, self.sensors,
                         self.shaker_forcing, self.shaker_sensor)

    def modes(self, n: int = 5, flexible: bool = True) -> RigModes:
        """The first ``n`` flexible (or, with ``flexible=False``, all-inclusive) linear modes.

        ``store_participation`` is the share of each mode's strain energy stored in the pylon
        springs, ``sum_s g1_s (D_s phi)^2 / (phi.T K_lin phi)``.
        """
        omega, phi = self._eigen()
        first = N_RIGID if flexible else 0
        if not 1 <= n <= omega.size - first:
            raise OptionError(f"n={n} modes requested; the rig has {omega.size - first}")
        sel = slice(first, first + n)
        phi = _scale_to_sensors(phi[:, sel], self.sensors, int(self.shaker_sensor[0]))
        mass = np.einsum("ir,ij,jr->r", phi, self.M, phi)
        g1 = self.pylon_coeffs_at_equilibrium[:, 1]
        beta = self.pylon_direction @ phi
        strain = mass * omega[sel] ** 2
        zeta = damping_ratios(self.design, omega.size)[sel]
        at_sensors = self.sensors @ phi
        return RigModes(freq_hz=omega[sel] / (2 * np.pi), zeta=zeta, modal_mass=mass,
                        shapes=at_sensors, shapes_at_shakers=self.shaker_forcing.T @ phi,
                        symmetric=_is_symmetric(self.design, at_sensors),
                        store_participation=np.sum(g1[:, None] * beta**2, axis=0) / strain,
                        full_shapes=phi)

    def modal_truth(self, modes: tuple[int, ...] = (1, 2, 3, 4, 5)) -> tuple[ModalTruth, ...]:
        """Exact modal equations of the pylon nonlinearity projected on the retained modes.

        With ``x = x_eq + Phi p`` the pylon deflections are ``d_s = d0_s + sum_r beta_sr p_r``
        (``beta = D Phi``) and the pylon force projects on mode ``r`` as
        ``beta_sr (g(d_s) - g(d0_s))``; the linear part is in ``k_r`` (modes are orthogonal),
        the quadratic and cubic parts give one coefficient per monomial of the modal coordinates.
        The constant ``g(d0)`` is balanced by the static deflection, so no ``1`` term appears.

        Parameters
        ----------
        modes : tuple of int
            1-based flexible mode numbers retained (term names use these numbers).
        """
        n_max = max(modes)
        rig_modes = self.modes(n_max)
        cols = [m - 1 for m in modes]
        beta = self.pylon_direction @ rig_modes.full_shapes[:, cols]
        coeffs = self.pylon_coeffs_at_equilibrium
        terms = [_projected_monomials(beta, coeffs[:, 2], 2, modes),
                 _projected_monomials(beta, coeffs[:, 3], 3, modes)]
        out = []
        for j, mode in enumerate(modes):
            merged = {name: float(a[j]) for part in terms for name, a in part.items()}
            out.append(ModalTruth(mode=mode, mass=float(rig_modes.modal_mass[mode - 1]),
                                  c=float(rig_modes.modal_damping[mode - 1]),
                                  k=float(rig_modes.modal_stiffness[mode - 1]), terms=merged))
        return tuple(out)

    def all_modes(self) -> RigModes:
        """Every linear mode of the finite-element model (rigid-body ones first), scaled as
        :meth:`modes`: flexible mode ``r`` is column ``N_RIGID + r - 1``."""
        return self.modes(self.M.shape[0], flexible=False)

    def pylon_equation(self, mode: int) -> tuple[ModalTruth, np.ndarray]:
        """Exact equation of flexible mode ``mode`` over ALL the model's modes, in three coordinates.

        The pylon force on mode ``r`` depends on the other modes only through the pylon
        deflections they give, ``u_s = sum_{j != r} beta_sj p_j`` over every mode of
        :meth:`all_modes` (rigid-body and higher ones included). In the coordinates
        ``(p_r, u_1, u_2)`` the exact equation of mode ``r`` is a modal equation with quadratic
        and cubic terms, named as if ``p_r`` were mode 1 and ``u_1``, ``u_2`` modes 2 and 3:
        nothing is truncated, unlike :meth:`modal_truth`, which keeps the retained modes only.

        Returns
        -------
        truth : ModalTruth
            ``mode`` is the rig's mode number; the terms are in the three coordinates above.
        weights : numpy.ndarray, shape (2, n_modes)
            ``beta`` with column ``r`` zeroed: ``u = P @ weights.T`` for the coordinates ``P``
            (N, n_modes) of every mode.
        """
        modes = self.all_modes()
        col = N_RIGID + mode - 1
        if not 1 <= mode <= modes.freq_hz.size - N_RIGID:
            raise OptionError(f"mode {mode} is not a flexible mode of the rig")
        beta = self.pylon_direction @ modes.full_shapes
        local = np.array([[beta[0, col], 1.0, 0.0], [beta[1, col], 0.0, 1.0]])
        coeffs = self.pylon_coeffs_at_equilibrium
        terms: dict[str, float] = {}
        for degree in (2, 3):
            for name, a in _projected_monomials(local, coeffs[:, degree], degree, (1, 2, 3)).items():
                terms[name] = terms.get(name, 0.0) + float(a[0])
        weights = beta.copy()
        weights[:, col] = 0.0
        truth = ModalTruth(mode=mode, mass=float(modes.modal_mass[col]),
                           c=float(modes.modal_damping[col]), k=float(modes.modal_stiffness[col]),
                           terms=terms)
        return truth, weights

    def simulate(self, force: np.ndarray, noise: float = 0.0, seed: int = 0,
                 substeps: int = 8) -> PhysicalRecord:
        """Shaker test from the static equilibrium: the record a test system would write.

        Parameters
        ----------
        force : numpy.ndarray, shape (N, 2)
            Shaker forces (N) sampled at ``fs``.
        noise : float
            Gaussian noise on every channel (forces and accelerations), as a fraction of the
            channel's RMS.
        seed : int
            Seed of the noise generator.
        substeps : int
            Newmark steps per sample; 8 at 1024 Hz keeps the period error of mode 5 under 0.1 %.

        Returns
        -------
        PhysicalRecord
            ``t`` (N,), ``force`` (N, 2), ``accel`` (N, 9) (m/s^2), ``shaker_sensor``.
        """
        force = checked_force(force, 2)
        response = self.response(force, substeps)
        return noisy_record(force, response.a @ self.sensors.T, self.shaker_sensor, self.fs,
                            noise, seed)

    def response(self, force: np.ndarray, substeps: int = 8) -> PhysicalResponse:
        """Noise-free response of every DOF to shaker forces ``force`` (N, 2), from ``x_eq``.

        The force is integrated as the band-limited signal its samples stand for
        (:func:`oversampled`), ``substeps`` Newmark steps per sample overall.
        """
        force = oversampled(checked_force(force, 2), OVERSAMPLE)
        response = integrate_physical(self.M, self.C, self.K, force @ self.shaker_forcing.T,
                                      1.0 / (OVERSAMPLE * self.fs), springs=self.springs,
                                      x0=self.x_eq, substeps=max(1, substeps // OVERSAMPLE))
        return PhysicalResponse(*(a[::OVERSAMPLE] for a in (response.x, response.v, response.a)))

    def modal_coordinates(self, x: np.ndarray, n: int = 5) -> np.ndarray:
        """True modal displacements ``p`` (N, n) of physical states ``x`` (N, n_dof).

        Uses mass orthogonality, ``p_r = phi_r.T M (x - x_eq) / m_r``, with the shapes of
        :meth:`modes` (so ``p`` is in metres at the sensor of unit shape).
        """
        modes = self.modes(n)
        return (x - self.x_eq) @ (self.M @ modes.full_shapes) / modes.modal_mass

    def modal_response(self, force: np.ndarray, n: int = 5) -> tuple[np.ndarray, ...]:
        """Exact modal displacements, velocities and accelerations (N, n) of the noise-free
        response to shaker forces ``force`` (N, 2): :meth:`response` projected on the modes by
        mass orthogonality (no sensors, no modal transform), as :meth:`modal_coordinates`."""
        modes = self.modes(n)
        weights = self.M @ modes.full_shapes / modes.modal_mass
        response = self.response(force)
        return (response.x - self.x_eq) @ weights, response.v @ weights, response.a @ weights

    def frf(self, freq_hz: np.ndarray) -> FRF:
        """Exact accelerance FRF of the rig linearised at ``x_eq``, ``H`` (F, 9, 2) (m/s^2/N)."""
        K_lin = linear_stiffness(self._structure(), self.pylon_coeffs, self.x_eq)
        freq_hz = np.asarray(freq_hz, dtype=float)
        H = np.empty((freq_hz.size, self.sensors.shape[0], 2), dtype=complex)
        for i, w in enumerate(2.0 * np.pi * freq_hz):
            x = np.linalg.solve(K_lin - w**2 * self.M + 1j * w * self.C, self.shaker_forcing)
            H[i] = -(w**2) * (self.sensors @ x)
        return FRF(freq_hz, H, np.ones(H.shape[:2]), np.ones(freq_hz.size), 1)

    def free_decay_store(self, store: int, velocity: float, duration: float = 4.0,
                         noise: float = 0.0, seed: int = 0) -> StoreDecay:
        """Hammer test of one store on its pylon, the pylon root clamped (Figs. 6-8).

        The store swings about its pylon root as a single DOF in the pylon deflection ``d``
        with inertia ``(J + m h^2) / h^2``, the pylon's Eq. 11/12 spring and viscous damping of
        ``design.store_zeta`` at the linearised frequency; a hammer blow gives it ``velocity``
        at rest at its static equilibrium ``g(d0) = 0``.

        Parameters
        ----------
        store : int
            1 or 2.
        velocity : float
            Initial lateral velocity of the store's centre of mass (m/s).
        duration : float
            Record length (s).
        noise : float
            Noise on the acceleration as a fraction of its RMS.
        seed : int
        """
        if store not in (1, 2):
            raise OptionError(f"store must be 1 or 2, got {store}")
        d = self.design
        coeffs = self.pylon_coeffs[store - 1]
        mass = (d.store_inertia + d.store_mass * d.pylon_depth**2) / d.pylon_depth**2
        d0 = _spring_rest(coeffs)
        _, k0 = pylon_force(coeffs[None, :], np.array([d0]))
        c = 2.0 * d.store_zeta[store - 1] * np.sqrt(k0[0] * mass)
        n = int(round(duration * self.fs)) + 1
        response = integrate_physical([[mass]], [[c]], [[0.0]], np.zeros((n, 1)), 1.0 / self.fs,
                                      springs=Springs(np.ones((1, 1)), coeffs[None, :]),
                                      x0=[d0], v0=[velocity], substeps=8)
        rng = np.random.default_rng(seed)
        accel = response.a[:, 0]
        accel = accel + noise * np.sqrt(np.mean(accel**2)) * rng.standard_normal(n)
        return StoreDecay(t=np.arange(n) / self.fs, disp=response.x[:, 0] - d0, accel=accel,
                          d0=d0, freq_hz=float(np.sqrt(k0[0] / mass) / (2 * np.pi)),
                          zeta=d.store_zeta[store - 1])


def _scale_to_sensors(phi: np.ndarray, sensors: np.ndarray, ref: int) -> np.ndarray:
    """Scale each column to unit max |shape| over the sensors, positive at sensor ``ref``."""
    at = sensors @ phi
    peak = np.max(np.abs(at), axis=0)
    sign = np.where(at[ref] < 0.0, -1.0, 1.0)
    return phi * (sign / peak)


def _is_symmetric(design: WingDesign, at_sensors: np.ndarray) -> np.ndarray:
    y = np.asarray(design.sensor_y)
    mirror = np.array([int(np.argmin(np.abs(y + yi))) for yi in y])
    vertical = at_sensors[: y.size]
    return np.sum(vertical * vertical[mirror], axis=0) > 0.0


def _projected_monomials(beta: np.ndarray, coeff: np.ndarray, degree: int,
                         modes: tuple[int, ...]) -> dict[str, np.ndarray]:
    """Coefficients on each mode of ``sum_s beta_s coeff_s (beta_s . p)^degree``.

    Parameters
    ----------
    beta : numpy.ndarray, shape (n_springs, n_modes)
    coeff : numpy.ndarray, shape (n_springs,)

    Returns
    -------
    dict
        Term name -> coefficient per retained mode, shape (n_modes,).
    """
    out = {}
    for combo in combinations_with_replacement(range(len(modes)), degree):
        counts = {j: combo.count(j) for j in set(combo)}
        multinomial = factorial(degree) / np.prod([factorial(c) for c in counts.values()])
        monomial = np.prod([beta[:, j] ** c for j, c in counts.items()], axis=0)
        name = Term(tuple(Factor("p", modes[j], c) for j, c in counts.items())).name
        out[name] = (
            beta.T @ (coeff * multinomial * monomial))
    return out


@dataclass(frozen=True)
class StoreDecay:
    """Free decay of a store on its clamped pylon (hammer test, Figs. 6-8).

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Time (s).
    disp : numpy.ndarray, shape (N,)
        Lateral deflection of the store about its rest position ``d - d0`` (m).
    accel : numpy.ndarray, shape (N,)
        Lateral acceleration of the store (m/s^2), with the requested noise.
    d0 : float
        Rest deflection where the pylon's preload ``c0`` is balanced (m).
    freq_hz, zeta : float
        Linearised natural frequency at ``d0`` (Hz) and viscous damping ratio.
    """

    t: np.ndarray
    disp: np.ndarray
    accel: np.ndarray
    d0: float
    freq_hz: float
    zeta: float


def _spring_rest(coeffs: np.ndarray) -> float:
    """The real root of ``g(d) = 0`` nearest zero (m)."""
    roots = np.roots(coeffs[::-1])
    real = roots[np.abs(roots.imag) < 1e-12].real
    return float(real[np.argmin(np.abs(real))])


def checked_force(force: np.ndarray, n_shakers: int) -> np.ndarray:
    """``force`` as a finite float array of shape (N, n_shakers); OptionError otherwise."""
    force = np.asarray(force, dtype=float)
    if force.ndim != 2 or force.shape[1] != n_shakers or force.shape[0] < 2:
        raise OptionError(f"force must have shape (N, {n_shakers}), got {force.shape}")
    if not np.all(np.isfinite(force)):
        raise OptionError("force contains non-finite values")
    return force


def oversampled(force: np.ndarray, factor: int) -> np.ndarray:
    """Band-limited interpolation of sampled forces onto a grid ``factor`` times finer.

    Integrators interpolate the force linearly between samples, which at 1024 Hz weakens a
    132 Hz component by ``(omega dt)^2 / 12`` = 6 % and feeds images near ``k fs +- f`` into
    the stiff finite-element modes; on the finer grid both shrink by ``factor^2``.

    Parameters
    ----------
    force : numpy.ndarray, shape (N, S)
    factor : int

    Returns
    -------
    numpy.ndarray, shape (factor * (N - 1) + 1, S)
        Same values at the original samples' times (to the interpolation filter's accuracy).
    """
    fine = resample_poly(force, factor, 1, axis=0)
    return np.ascontiguousarray(fine[: factor * (force.shape[0] - 1) + 1])


def noisy_record(force: np.ndarray, accel: np.ndarray, shaker_sensor: np.ndarray, fs: float,
                 noise: float, seed: int) -> PhysicalRecord:
    """A physical record with Gaussian noise of ``noise`` times each channel's RMS.

    Parameters
    ----------
    force : numpy.ndarray, shape (N, S)
    accel : numpy.ndarray, shape (N, n_sensors)
    shaker_sensor : numpy.ndarray of int, shape (S,)
    fs : float
        Sampling rate (Hz).
    noise : float
        Noise level, fraction of RMS (0 for none).
    seed : int
    """
    if not noise >= 0.0:
        raise OptionError(f"noise must be a non-negative fraction of RMS, got {noise}")
    rng = np.random.default_rng(seed)
    channels = np.hstack([force, accel])
    rms = np.sqrt(np.mean(channels**2, axis=0))
    channels = channels + noise * rms * rng.standard_normal(channels.shape)
    s = force.shape[1]
    return PhysicalRecord(t=np.arange(force.shape[0]) / fs, force=channels[:, :s],
                          accel=channels[:, s:], shaker_sensor=np.asarray(shaker_sensor))


def build_wing_rig(design: WingDesign) -> WingRig:
    """Assemble the rig of a design: matrices, static equilibrium and modal damping."""
    structure = assemble(design)
    coeffs = np.asarray(design.pylon_coeffs, dtype=float)
    x_eq = static_equilibrium(structure, coeffs)
    lam, phi = eigh(linear_stiffness(structure, coeffs, x_eq), structure.M)
    omega = np.sqrt(np.clip(lam, 0.0, None))
    C = modal_damping_matrix(structure.M, omega, phi, damping_ratios(design, omega.size))
    return WingRig(design=design, M=structure.M, C=C, K=structure.K,
                   pylon_direction=structure.pylon_direction, pylon_coeffs=coeffs, x_eq=x_eq,
                   sensors=structure.sensors, shaker_forcing=structure.shaker_forcing,
                   shaker_sensor=structure.shaker_sensor, fs=design.fs)


def wing_rig() -> WingRig:
    """The embedded default wing rig (tuned to Table 1)."""
    return build_wing_rig(WingDesign())
