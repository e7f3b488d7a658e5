"""The wing/store/pylon rig's finite-element model: design, matrices, static equilibrium, damping.

A free-free aluminium plate (Euler-Bernoulli beam along the span, DOFs ``w`` and ``theta = dw/dy``
at each node) hangs on soft bungees (vertical springs at two span stations, one lateral spring),
so heave, roll and sway are rigid-body modes near 20 % of mode 1. Two stores hang at depth ``h``
under the wing on pylons. Each store swings laterally (spanwise) about its pylon root by an angle
``psi``; the wing's own spanwise (sway) translation ``u0`` is one more DOF. The pylon spring acts on
the store's lateral deflection relative to the wing,

    d_s = h * (psi_s - theta(y_s)),

with the paper's measured characteristic (Eq. 11 store 1, Eq. 12 store 2)
``g(d) = c0 + c1 d + c2 d^2 + c3 d^3`` (N, m). When the wing bends, its slope rotates the pylon
root and the store lags behind: that is how the vertical shakers exercise the lateral pylons.

The constant ``c0`` preloads the pylons, so the structure rests at a static equilibrium ``x_eq``
with pylon deflections ``d0``. A store's swing DOF carries nothing but its pylon, so at rest
``g(d0) = 0``: ``d0`` is the root of Eq. 11/12 nearest zero (store 1 +1.3 um, store 2 -65 um), the
stores lean and the wing stays undeformed.

Sensors (9): seven vertical accelerometers on the centreline and one lateral accelerometer at each
store's centre of mass (Fig. 4). Shakers (2): vertical, on the centreline at symmetric stations,
each collocated with a vertical accelerometer. Shaker 1 and store 1 are on the negative-span side.
The rig built on these matrices is :class:`study.rigs.wing.WingRig`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.errors import OptionError

TABLE1_FREQ_HZ = (14.45, 17.42, 31.96, 76.47, 131.80)
TABLE1_ZETA = (0.0050, 0.0049, 0.0061, 0.0033, 0.0031)
TABLE1_MODAL_MASS = (2.00, 2.36, 1.51, 0.94, 1.03)
PYLON_COEFFS = ((-0.01, 7.70e3, 3.39e5, 3.28e8),   # Eq. 11, store 1: (c0, c1, c2, c3) in N, m
                (0.48, 7.39e3, 4.87e5, 3.65e8))    # Eq. 12, store 2
N_RIGID = 3  # heave, roll, sway


@dataclass(frozen=True)
class WingDesign:
    """Design parameters of the wing rig (SI units). Defaults are the tuned embedded design.

    Lengths along the span ``y`` are measured from mid-span; ``store_y``, ``shaker_y``,
    ``bungee_y`` are the positive stations of symmetric pairs (the negative one is side 1).
    """

    span: float = 1.04
    chord: float = 0.25
    thickness: float = 0.006
    youngs_modulus: float = 70e9
    density: float = 2700.0
    n_elements: int = 16
    store_y: float = 0.312
    store_mass: float = 0.58
    store_inertia: float = 0.00424   # about the store's centre of mass, kg m^2
    pylon_depth: float = 0.154
    bungee_y: float = 0.344
    bungee_stiffness: float = 812.0   # each vertical bungee, N/m
    sway_stiffness: float = 1750.0    # lateral bungee on the wing, N/m
    sensor_y: tuple[float, ...] = (-0.52, -0.364, -0.208, 0.0, 0.208, 0.364, 0.52)
    shaker_y: float = 0.208
    pylon_coeffs: tuple[tuple[float, float, float, float], ...] = PYLON_COEFFS
    zeta_flexible: tuple[float, ...] = TABLE1_ZETA
    zeta_rigid: float = 0.02
    zeta_higher: float = 0.01
    store_zeta: tuple[float, float] = (0.012, 0.008)  # store/pylon alone (Fig. 8: 1 above 2)
    fs: float = 1024.0


@dataclass(frozen=True)
class Structure:
    """Matrices of the wing rig before damping.

    Attributes
    ----------
    M, K : numpy.ndarray, shape (n_dof, n_dof)
        Mass (kg) and structural stiffness (N/m) without the pylon springs.
    pylon_direction : numpy.ndarray, shape (2, n_dof)
        ``d = pylon_direction @ x`` is each pylon's lateral deflection (m).
    sensors : numpy.ndarray, shape (9, n_dof)
        Observation matrix: sensor motion = ``sensors @ x``.
    shaker_forcing : numpy.ndarray, shape (n_dof, 2)
        Generalised force of unit shaker forces: ``F_dof = shaker_forcing @ F``.
    shaker_sensor : numpy.ndarray, shape (2,)
        0-based sensor collocated with each shaker.
    """

    M: np.ndarray
    K: np.ndarray
    pylon_direction: np.ndarray
    sensors: np.ndarray
    shaker_forcing: np.ndarray
    shaker_sensor: np.ndarray


def _element_matrices(design: WingDesign) -> tuple[np.ndarray, np.ndarray, float]:
    length = design.span / design.n_elements
    area = design.chord * design.thickness
    ei = design.youngs_modulus * design.chord * design.thickness**3 / 12.0
    le = length
    k = ei / le**3 * np.array(
        [[12, 6 * le, -12, 6 * le], [6 * le, 4 * le**2, -6 * le, 2 * le**2],
         [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le**2, -6 * le, 4 * le**2]])
    m = design.density * area * le / 420.0 * np.array(
        [[156, 22 * le, 54, -13 * le], [22 * le, 4 * le**2, 13 * le, -3 * le**2],
         [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le**2, -22 * le, 4 * le**2]])
    return k, m, le


def n_beam_dofs(design: WingDesign) -> int:
    """Number of beam DOFs (``w``, ``theta`` per node)."""
    return 2 * (design.n_elements + 1)


def _hermite_rows(design: WingDesign, y: float, n_dof: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows giving the wing's vertical displacement ``w(y)`` and slope ``theta(y)`` from ``x``."""
    le = design.span / design.n_elements
    s = (y + design.span / 2.0) / le
    if not -1e-12 <= s <= design.n_elements + 1e-12:
        raise OptionError(f"span station y={y} m lies outside the wing (span {design.span} m)")
    e = min(int(s), design.n_elements - 1)
    xi = s - e
    w_row, t_row = np.zeros(n_dof), np.zeros(n_dof)
    w_row[2 * e:2 * e + 4] = [1 - 3 * xi**2 + 2 * xi**3, le * (xi - 2 * xi**2 + xi**3),
                              3 * xi**2 - 2 * xi**3, le * (-xi**2 + xi**3)]
    t_row[2 * e:2 * e + 4] = [(-6 * xi + 6 * xi**2) / le, 1 - 4 * xi + 3 * xi**2,
                              (6 * xi - 6 * xi**2) / le, -2 * xi + 3 * xi**2]
    return w_row, t_row


def assemble(design: WingDesign) -> Structure:
    """Assemble mass, stiffness, pylon, sensor and shaker matrices.

    DOF order: beam ``(w_i, theta_i)`` for nodes from ``y = -span/2`` to ``+span/2``, then the
    wing's sway ``u0``, then the store swing angles ``psi_1``, ``psi_2``.
    """
    nb = n_beam_dofs(design)
    n_dof = nb + 3
    i_sway, i_psi = nb, (nb + 1, nb + 2)
    k_e, m_e, _ = _element_matrices(design)
    M, K = np.zeros((n_dof, n_dof)), np.zeros((n_dof, n_dof))
    for e in range(design.n_elements):
        sl = slice(2 * e, 2 * e + 4)
        K[sl, sl] += k_e
        M[sl, sl] += m_e
    M[i_sway, i_sway] += design.density * design.span * design.chord * design.thickness
    for y in (-design.bungee_y, design.bungee_y):
        w_row, _ = _hermite_rows(design, y, n_dof)
        K += design.bungee_stiffness * np.outer(w_row, w_row)
    K[i_sway, i_sway] += design.sway_stiffness
    h = design.pylon_depth
    direction = np.zeros((2, n_dof))
    lateral = np.zeros((2, n_dof))
    for s, y in enumerate((-design.store_y, design.store_y)):
        w_row, t_row = _hermite_rows(design, y, n_dof)
        lateral[s, i_sway], lateral[s, i_psi[s]] = 1.0, h   # store centre of mass, spanwise
        direction[s] = -h * t_row
        direction[s, i_psi[s]] = h
        M += design.store_mass * (np.outer(w_row, w_row) + np.outer(lateral[s], lateral[s]))
        M[i_psi[s], i_psi[s]] += design.store_inertia
    vertical = np.array([_hermite_rows(design, y, n_dof)[0] for y in design.sensor_y])
    sensors = np.vstack([vertical, lateral])
    shaker_sensor = np.array([_sensor_at(design, y) for y in (-design.shaker_y, design.shaker_y)])
    shaker_forcing = vertical[shaker_sensor].T.copy()
    return Structure(M, K, direction, sensors, shaker_forcing, shaker_sensor)


def _sensor_at(design: WingDesign, y: float) -> int:
    hits = np.flatnonzero(np.isclose(design.sensor_y, y, rtol=0.0, atol=1e-9))
    if hits.size != 1:
        raise OptionError(f"shaker at y={y} m has no collocated sensor in {design.sensor_y}")
    return int(hits[0])


def pylon_force(coeffs: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pylon force ``g(d)`` (N) and stiffness ``g'(d)`` (N/m), Eq. 11-12; coeffs (2, 4), d (2,)."""
    c0, c1, c2, c3 = coeffs.T
    return c0 + c1 * d + c2 * d**2 + c3 * d**3, c1 + 2 * c2 * d + 3 * c3 * d**2


def static_equilibrium(structure: Structure, coeffs: np.ndarray, tol: float = 1e-14) -> np.ndarray:
    """Solve ``K x + D.T g(D x) = 0`` (the pylon preloads ``c0`` bend the rig) by Newton.

    Returns
    -------
    numpy.ndarray, shape (n_dof,)
        Static displacement (m, rad).
    """
    D = structure.pylon_direction
    x = np.zeros(structure.K.shape[0])
    for _ in range(50):
        g, dg = pylon_force(coeffs, D @ x)
        residual = structure.K @ x + D.T @ g
        step = np.linalg.solve(structure.K + D.T @ (dg[:, None] * D), residual)
        x -= step
        if np.max(np.abs(step)) < tol:
            return x
    raise OptionError("static equilibrium of the pylon preloads did not converge")


def linear_stiffness(structure: Structure, coeffs: np.ndarray, x_eq: np.ndarray) -> np.ndarray:
    """Stiffness linearised about the static equilibrium, ``K + D.T diag(g'(d0)) D`` (N/m)."""
    D = structure.pylon_direction
    _, dg = pylon_force(coeffs, D @ x_eq)
    return structure.K + D.T @ (dg[:, None] * D)


def damping_ratios(design: WingDesign, n_dof: int) -> np.ndarray:
    """Damping ratio of every mode in ascending frequency, shape (n_dof,).

    The rigid-body modes get ``zeta_rigid``, the flexible modes of Table 1 ``zeta_flexible``,
    the rest ``zeta_higher``.
    """
    zeta = np.full(n_dof, design.zeta_higher)
    zeta[:N_RIGID] = design.zeta_rigid
    zeta[N_RIGID:N_RIGID + len(design.zeta_flexible)] = design.zeta_flexible
    return zeta


def modal_damping_matrix(M: np.ndarray, omega: np.ndarray, phi_mass: np.ndarray,
                         zeta: np.ndarray) -> np.ndarray:
    """Damping matrix ``C = M Phi diag(2 zeta omega) Phi.T M`` from mass-normalised modes.

    Parameters
    ----------
    M : numpy.ndarray, shape (n_dof, n_dof)
    omega, zeta : numpy.ndarray, shape (n_dof,)
        Undamped natural frequencies (rad/s) and damping ratios of every mode.
    phi_mass : numpy.ndarray, shape (n_dof, n_dof)
        Mass-normalised mode shapes (``phi.T M phi = I``).
    """
    mp = M @ phi_mass
    return (mp * (2.0 * zeta * omega)) @ mp.T
