"""Poles from a single-reference FRF (one shaker, a few sensors), with uncertainty and flags.

With ONE reference the PolyMAX participation vectors (``nlrdm.linear.polymax``) are scalars, so
their MAC is identically 1 and "vector stability" says nothing. Here the shape that makes a
pole's stability meaningful is its LSFD residue vector at the sensors. Pipeline of
:func:`estimate_poles`:

1. weighted LSCF (one common scalar denominator, one numerator per sensor) at every order
   ``orders``, from normal equations built once. Weight per line and sensor: ``1 / sigma_H``
   when the noise is known and asked for, else ``1 / RMS|H_o|``;
2. physical filter ``0 < zeta < max_zeta``, frequency within the band (widened by
   ``edge_margin``, so that a mode straddling an edge shows up, flagged, instead of vanishing);
3. per order, LSFD residues at the sensors (lower and upper residuals);
4. clustering over orders: a pole joins the cluster whose median it is within ``freq_tol``,
   ``damp_tol`` (relative) and MAC >= ``mac_min`` of, one pole per order per cluster; a
   cluster present at ``min_share`` of the orders is a mode; two within each other's
   half-power bandwidth are one (the more persistent kept);
5. joint nonlinear least-squares refinement of all poles (residues by variable projection),
   standard errors from the Jacobian and the residual variance. A cluster that refines to
   ``zeta >= max_zeta`` is rejected, unless it persists over half the orders with a physical
   LSCF damping: a real peak that is not rational-fraction shaped (a nonlinear swept
   resonance), kept with its LSCF estimate and flagged.

Uncertain modes are FLAGGED, never silently dropped (:func:`mode_flags`): near or outside a band
edge, intermittent, damping uncertain, complex shape (with one reference a normal mode's
residues are in phase), unrefined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import least_squares

from nlrdm.errors import IdentificationError
from nlrdm.linear.frf import FRF

FREQ_TOL = 0.01
DAMP_TOL = 0.25
MAC_MIN = 0.9
MAX_ZETA = 0.10
MAX_PHASE_DEG = 30.0
"""A sensor residue further than this from the real axis (best rotation) flags a complex shape."""
ORDERS = range(4, 61, 2)
EDGE_MARGIN = 0.02
"""Poles this far (relative) outside the band are still clustered, and flagged "outside band"."""


@dataclass(frozen=True)
class Diagram:
    """The stabilization diagram: poles of every order with their shapes and clusters.

    Attributes
    ----------
    order : ndarray of int, shape (P,)
    freq_hz, zeta : ndarray, shape (P,)
        Undamped natural frequency (Hz) and damping ratio of each pole.
    shape : ndarray, shape (P, n_sensors), complex
        LSFD residue of each pole at the sensors.
    cluster : ndarray of int, shape (P,)
        Index of the reported mode the pole belongs to, -1 for none.
    band_hz : (float, float)
    """

    order: np.ndarray
    freq_hz: np.ndarray
    zeta: np.ndarray
    shape: np.ndarray
    cluster: np.ndarray
    band_hz: tuple[float, float]


@dataclass(frozen=True)
class Poles:
    """Modes found in a band, with standard errors and flags.

    Attributes
    ----------
    freq_hz, zeta : ndarray, shape (n,)
        Undamped natural frequency (Hz) and damping ratio, ascending frequency.
    freq_std_hz, zeta_std : ndarray, shape (n,)
        Standard errors of the refinement (NaN when unrefined). They assume white fit errors:
        optimistic when model error or nonlinear distortion dominates.
    shape : ndarray, shape (n, n_sensors), complex
        Residues at the sensors.
    share : ndarray, shape (n,)
        Fraction of the model orders at which the mode's cluster appears.
    flags : tuple of tuple of str
        Per mode, the reasons to doubt it (empty: sound).
    band_hz : (float, float)
    rejected_hz : tuple of float
        Clusters dropped because their refined damping left the physical range (Hz).
    weak_hz : tuple of float
        Clusters at 15 % of the orders or more but under ``min_share`` (Hz): not modes,
        listed so a reader can look.
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    freq_std_hz: np.ndarray
    zeta_std: np.ndarray
    shape: np.ndarray
    share: np.ndarray
    flags: tuple[tuple[str, ...], ...]
    band_hz: tuple[float, float]
    rejected_hz: tuple[float, ...] = ()
    weak_hz: tuple[float, ...] = ()

    @property
    def pole(self) -> np.ndarray:
        """Continuous-time poles (n,) rad/s, positive imaginary parts."""
        return pole_of(self.freq_hz, self.zeta)


def pole_of(freq_hz: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """Pole ``-zeta w + i w sqrt(1 - zeta²)`` (rad/s) of natural frequency ``freq_hz`` (Hz)."""
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float)
    z = np.asarray(zeta, dtype=float)
    return -z * w + 1j * w * np.sqrt(np.clip(1 - z**2, 0.0, None))


# ----------------------------------------------------------------------------- LSCF


def lscf_poles(freq_hz: np.ndarray, H: np.ndarray, weight: np.ndarray,
               orders: range) -> list[np.ndarray]:
    """All continuous-time roots (rad/s) of the single-reference LSCF model at each order.

    Parameters
    ----------
    freq_hz : ndarray, shape (F,)
    H : ndarray, shape (F, n_sensors), complex
    weight : ndarray, shape (F, n_sensors)
    orders : range
        Denominator orders; the normal equations are built once at ``max(orders)``.
    """
    dt = 0.5 / freq_hz[-1]
    p = max(orders)
    basis = np.exp(1j * np.outer(2 * np.pi * freq_hz * dt, np.arange(p + 1)))   # (F, p+1)
    blocks = []
    for o in range(H.shape[1]):
        X = weight[:, o, None] * basis
        Y = -(weight[:, o] * H[:, o])[:, None] * basis
        blocks.append(((X.conj().T @ X).real, (X.conj().T @ Y).real, (Y.conj().T @ Y).real))
    out = []
    for n in orders:
        M = sum(T[:n + 1, :n + 1] - S[:n + 1, :n + 1].T @ np.linalg.solve(R[:n + 1, :n + 1],
                                                                          S[:n + 1, :n + 1])
                for R, S, T in blocks)
        a = np.append(-np.linalg.solve(M[:n, :n], M[:n, n]), 1.0)           # a_n = 1
        out.append(np.log(np.roots(a[::-1]).astype(complex)) / dt)
    return out


# ----------------------------------------------------------------------------- LSFD


def accelerance_basis(omega: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Accelerance basis (F, 2n+3), complex: Re- and Im-residue columns per mode, LR0, LR1, UR.

    ``-w² [A/(iw - l) + conj(A)/(iw - conj l)]`` for real and imaginary parts of each residue
    ``A``, then the lower residuals (constant 1/kg and ``/w²``) and the upper residual
    (receptance constant, times ``-w²``).
    """
    jw = 1j * omega[:, None]
    first, second = 1.0 / (jw - poles[None]), 1.0 / (jw - np.conj(poles)[None])
    acc = -(omega[:, None] ** 2)
    return np.hstack([acc * (first + second), acc * 1j * (first - second),
                      np.ones((omega.size, 1)), -1.0 / acc, acc])


def residues(freq_hz: np.ndarray, H: np.ndarray, weight: np.ndarray,
             poles: np.ndarray) -> np.ndarray:
    """Weighted LSFD residues (n, n_sensors) at the sensors, poles held."""
    basis = accelerance_basis(2 * np.pi * freq_hz, poles)
    coef = np.column_stack([_lsq(*_weighted(basis, H[:, o], weight[:, o]))
                            for o in range(H.shape[1])])
    n = poles.size
    return (coef[:n] + 1j * coef[n:2 * n]).reshape(n, H.shape[1])


def _weighted(basis: np.ndarray, h: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real stacked least-squares system of one sensor."""
    A, b = w[:, None] * basis, w * h
    return np.vstack([A.real, A.imag]), np.concatenate([b.real, b.imag])


def _lsq(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least-squares ``A x = b`` by column-scaled QR (much faster than SVD here)."""
    scale = np.linalg.norm(A, axis=0)
    q, r = np.linalg.qr(A / scale)
    return solve_triangular(r, q.T @ b) / scale


def _residual(theta: np.ndarray, omega: np.ndarray, H: np.ndarray,
              weight: np.ndarray) -> np.ndarray:
    """Weighted modal-model residual for poles ``theta = [w_1, zeta_1, ...]`` (variable projection)."""
    basis = accelerance_basis(omega, pole_of(theta[0::2] / (2 * np.pi), theta[1::2]))
    out = []
    for o in range(H.shape[1]):
        A, b = _weighted(basis, H[:, o], weight[:, o])
        out.append(A @ _lsq(A, b) - b)
    return np.concatenate(out)


def refine(freq_hz: np.ndarray, H: np.ndarray, weight: np.ndarray, f0: np.ndarray,
           z0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joint nonlinear least-squares poles (bounds +-3 % in f, zeta in [1e-4, 0.3]).

    Returns
    -------
    freq_hz, zeta, freq_std_hz, zeta_std : ndarray, shape (n,)
    """
    theta0 = np.column_stack([2 * np.pi * f0, z0]).ravel()
    lo = np.column_stack([2 * np.pi * f0 * 0.97, np.full(f0.size, 1e-4)]).ravel()
    hi = np.column_stack([2 * np.pi * f0 * 1.03, np.full(f0.size, 0.3)]).ravel()
    sol = least_squares(_residual, np.clip(theta0, lo, hi), bounds=(lo, hi),
                        args=(2 * np.pi * freq_hz, H, weight), x_scale=np.abs(theta0),
                        method="trf", max_nfev=60)
    dof = max(sol.fun.size - (2 * f0.size + 3) * H.shape[1] - theta0.size, 1)
    cov = float(np.sum(sol.fun**2) / dof) * np.linalg.pinv(sol.jac.T @ sol.jac)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    return sol.x[0::2] / (2 * np.pi), sol.x[1::2], std[0::2] / (2 * np.pi), std[1::2]


# ----------------------------------------------------------------------------- diagram


def mac_vectors(a: np.ndarray, b: np.ndarray) -> float:
    """Modal assurance criterion of two complex vectors (n_sensors,)."""
    return float(np.abs(np.vdot(a, b)) ** 2 / (np.vdot(a, a).real * np.vdot(b, b).real + 1e-300))


def build_diagram(freq_hz: np.ndarray, H: np.ndarray, weight: np.ndarray,
                  band_hz: tuple[float, float], orders: range, max_zeta: float = MAX_ZETA,
                  edge_margin: float = EDGE_MARGIN) -> Diagram:
    """Physical poles of every order with their LSFD shapes (clusters not yet assigned)."""
    rows = []
    lo, hi = band_hz[0] * (1 - edge_margin), band_hz[1] * (1 + edge_margin)
    for n, lam in zip(orders, lscf_poles(freq_hz, H, weight, orders), strict=True):
        f, z = np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)
        keep = (lam.imag > 0) & (z > 0) & (z < max_zeta) & (f >= lo) & (f <= hi)
        if keep.any():
            rows.append((np.full(keep.sum(), n), f[keep], z[keep],
                         residues(freq_hz, H, weight, lam[keep])))
    if not rows:
        raise IdentificationError(f"no physical pole at any order in {band_hz} Hz")
    order, f, z, s = (np.concatenate(c) for c in zip(*rows, strict=True))
    return Diagram(order, f, z, s, np.full(order.size, -1), band_hz)


def cluster_poles(d: Diagram, freq_tol: float = FREQ_TOL, damp_tol: float = DAMP_TOL,
                  mac_min: float = MAC_MIN) -> Diagram:
    """Every pole assigned to a cluster, order by order, to the nearest consistent cluster."""
    centres: list[dict] = []
    label = np.full(d.order.size, -1)
    for n in np.unique(d.order):
        idx = np.flatnonzero(d.order == n)
        taken: set[int] = set()
        for i in idx[np.argsort(d.freq_hz[idx])]:
            best = _nearest_centre(d, i, centres, taken, freq_tol, damp_tol, mac_min)
            if best < 0:
                centres.append({"members": []})
                best = len(centres) - 1
            members = centres[best]["members"]
            members.append(i)
            centres[best].update(f=np.median(d.freq_hz[members]), z=np.median(d.zeta[members]),
                                 s=d.shape[i])
            taken.add(best)
            label[i] = best
    return Diagram(d.order, d.freq_hz, d.zeta, d.shape, label, d.band_hz)


def _nearest_centre(d: Diagram, i: int, centres: list[dict], taken: set[int], freq_tol: float,
                    damp_tol: float, mac_min: float) -> int:
    """Index of the consistent cluster nearest pole ``i`` (-1: none)."""
    best, cost = -1, np.inf
    for c, cen in enumerate(centres):
        df = abs(d.freq_hz[i] - cen["f"]) / cen["f"]
        dz = abs(d.zeta[i] - cen["z"]) / cen["z"]
        if c in taken or df > freq_tol or dz > damp_tol or mac_vectors(d.shape[i], cen["s"]) < mac_min:
            continue
        if df / freq_tol + dz / damp_tol < cost:
            best, cost = c, df / freq_tol + dz / damp_tol
    return best


# ----------------------------------------------------------------------------- pipeline


def estimate_poles(frf: FRF, band_hz: tuple[float, float], orders: range = ORDERS,
                   min_share: float = 0.3, noise_weights: bool = False,
                   excited_hz: tuple[float, float] | None = None) -> tuple[Poles, Diagram]:
    """Modes of a single-reference FRF in a band (module docstring).

    Parameters
    ----------
    frf : FRF
        ``H`` (F, n_sensors, 1); only excited lines should be in it.
    band_hz : (float, float)
        Analysis band (Hz).
    orders : range
        LSCF denominator orders (the diagram's rows); capped below half the lines in the band.
    min_share : float
        Fraction of the orders a cluster must appear at to be a mode.
    noise_weights : bool
        Weight by ``1 / sigma_H`` (``frf.var_H``) instead of ``1 / RMS|H_o|``. Only where the
        fit residual is at the noise level (a linear structure): with nonlinear distortion the
        noise weights over-trust lines and lose modes.
    excited_hz : (float, float), optional
        The measured band; modes within two half-power bandwidths of its ends are flagged.
        Default: ``band_hz``.

    Returns
    -------
    Poles, Diagram
    """
    if frf.H.shape[2] != 1:
        raise IdentificationError(f"{frf.H.shape[2]} references: estimate_poles is single-reference")
    sub = frf.band(band_hz)
    f, H = sub.freq_hz, sub.H[:, :, 0]
    orders = range(orders.start, min(orders.stop, f.size // 2), orders.step)
    if len(orders) < 3:
        raise IdentificationError(f"{f.size} lines in {band_hz} Hz are too few for 3 model orders")
    use_noise = noise_weights and sub.var_H is not None
    weight = _weights(H, sub.var_H[:, :, 0] if use_noise else None)
    d = cluster_poles(build_diagram(f, H, weight, band_hz, orders))
    found = _persistent_clusters(d, len(orders), min_share)
    modes, kept = _refined_modes(f, H, weight, found)
    flags = tuple(mode_flags(modes["f"][i], modes["z"][i], band_hz, excited_hz or band_hz,
                             share=modes["share"][i], zeta_std=modes["zs"][i],
                             phase_deg=phase_scatter_deg(modes["shape"][i]))
                  for i in range(modes["f"].size))
    relabel = np.full(d.cluster.size, -1)
    for new, c in enumerate(kept):
        relabel[d.cluster == c] = new
    poles = Poles(modes["f"], modes["z"], modes["fs"], modes["zs"], modes["shape"],
                  modes["share"], flags, band_hz, modes["rejected"], found["weak_hz"])
    return poles, Diagram(d.order, d.freq_hz, d.zeta, d.shape, relabel, band_hz)


def _persistent_clusters(d: Diagram, n_orders: int, min_share: float) -> dict:
    """Clusters present at ``min_share`` of the orders: their LSCF f0, z0, share (ascending),
    merged when within each other's bandwidth; the weak ones' frequencies."""
    labels, counts = np.unique(d.cluster[d.cluster >= 0], return_counts=True)
    chosen = labels[counts >= max(3, min_share * n_orders)]
    if chosen.size == 0:
        raise IdentificationError(f"no pole cluster persists over {min_share:.0%} of the orders "
                                  f"in {d.band_hz} Hz")
    weak = labels[(counts >= max(3, 0.15 * n_orders)) & ~np.isin(labels, chosen)]
    f0 = np.array([_upper_median(d, c, d.freq_hz) for c in chosen])
    z0 = np.array([_upper_median(d, c, d.zeta) for c in chosen])
    share = np.array([np.sum(d.cluster == c) / n_orders for c in chosen])
    order = np.argsort(f0)
    f0, z0, share, chosen = f0[order], z0[order], share[order], chosen[order]
    keep = _merge_close(f0, z0, share)
    return {"f0": f0[keep], "z0": z0[keep], "share": share[keep], "label": chosen[keep],
            "weak_hz": tuple(sorted(_upper_median(d, c, d.freq_hz) for c in weak))}


def _refined_modes(f: np.ndarray, H: np.ndarray, weight: np.ndarray,
                   found: dict) -> tuple[dict, list[int]]:
    """Refine the clusters; drop those leaving the physical range, or hold them unrefined."""
    f0, z0, share = found["f0"], found["z0"], found["share"]
    fr, zr, fs, zs = refine(f, H, weight, f0, z0)
    bad = zr >= MAX_ZETA
    held = bad & (share >= 0.5) & (z0 < MAX_ZETA)
    rejected = tuple(float(x) for x in fr[bad & ~held])
    if bad.any():
        ok = ~bad
        if not ok.any():
            raise IdentificationError(f"every pole cluster refines to zeta >= {MAX_ZETA}")
        fr, zr, fs, zs = refine(f, H, weight, f0[ok], z0[ok])
        nan = np.full(held.sum(), np.nan)
        fr, zr = np.concatenate([fr, f0[held]]), np.concatenate([zr, z0[held]])
        fs, zs = np.concatenate([fs, nan]), np.concatenate([zs, nan])
        share = np.concatenate([share[ok], share[held]])
        labels = np.concatenate([found["label"][ok], found["label"][held]])
    else:
        labels = found["label"]
    order = np.argsort(fr)
    fr, zr, fs, zs, share, labels = (x[order] for x in (fr, zr, fs, zs, share, labels))
    shape = residues(f, H, weight, pole_of(fr, zr))
    return ({"f": fr, "z": zr, "fs": fs, "zs": zs, "share": share, "shape": shape,
             "rejected": rejected}, [int(c) for c in labels])


def _weights(H: np.ndarray, var_H: np.ndarray | None) -> np.ndarray:
    """Per-line weights (F, n_sensors): 1 / RMS|H_o|, or 1 / noise std floored at 1e-3 of its median."""
    if var_H is None:
        return np.broadcast_to(1.0 / np.sqrt(np.mean(np.abs(H) ** 2, axis=0)), H.shape).copy()
    std = np.sqrt(var_H)
    return 1.0 / np.maximum(std, 1e-3 * np.median(std, axis=0))


def _upper_median(d: Diagram, c: int, values: np.ndarray) -> float:
    """Median of ``values`` over the upper half of the cluster's orders (converged)."""
    idx = np.flatnonzero(d.cluster == c)
    return float(np.median(values[idx[d.order[idx] >= np.median(d.order[idx])]]))


def _merge_close(f0: np.ndarray, z0: np.ndarray, share: np.ndarray) -> np.ndarray:
    """Mask (n,): of two clusters within each other's half-power bandwidth (one mode split by
    the clustering) keep the more persistent."""
    keep = np.ones(f0.size, dtype=bool)
    for i in range(1, f0.size):
        j = np.flatnonzero(keep[:i])[-1]
        if abs(f0[i] - f0[j]) < min(z0[i], z0[j]) * f0[i]:
            keep[i if share[i] < share[j] else j] = False
    return keep


def phase_scatter_deg(shape: np.ndarray, floor: float = 0.1) -> float:
    """Largest angle (deg) of a sensor's residue from the real axis, shape at its best phase.

    Sensors under ``floor`` of the largest residue are ignored (their phase is noise).
    """
    psi = shape * np.exp(-0.5j * np.angle(np.sum(shape**2)))
    big = np.abs(psi) >= floor * np.abs(psi).max()
    ang = np.degrees(np.angle(psi[big]))
    return float(np.max(np.minimum(np.abs(ang), 180 - np.abs(ang))))


def mode_flags(freq_hz: float, zeta: float, band_hz: tuple[float, float],
               excited_hz: tuple[float, float], share: float = 1.0, zeta_std: float = 0.0,
               phase_deg: float = 0.0, uncertain_rel: float = 0.3) -> tuple[str, ...]:
    """Reasons to doubt one mode (empty tuple: sound).

    Parameters
    ----------
    freq_hz, zeta : float
        The mode's frequency (Hz) and damping ratio.
    band_hz, excited_hz : (float, float)
        Analysis band and measured band (Hz); their intersection's edges count.
    share : float
        Fraction of model orders at which the mode appears (< 0.6: "intermittent").
    zeta_std : float
        Damping standard error (NaN: "unrefined"; above ``uncertain_rel`` zeta: "damping
        uncertain").
    phase_deg : float
        :func:`phase_scatter_deg` of the shape (> ``MAX_PHASE_DEG``: "complex shape").
    """
    out = []
    if phase_deg > MAX_PHASE_DEG:
        out.append("complex shape")
    lo, hi = max(excited_hz[0], band_hz[0]), min(excited_hz[1], band_hz[1])
    half_power = 2 * zeta * freq_hz
    if freq_hz < lo or freq_hz > hi:
        out.append("outside band")
    elif freq_hz - lo < 2 * half_power or hi - freq_hz < 2 * half_power:
        out.append("near band edge")
    if share < 0.6:
        out.append("intermittent")
    if np.isnan(zeta_std):
        out.append("unrefined: peak not modal-shaped")
    elif zeta_std > uncertain_rel * zeta:
        out.append("damping uncertain")
    return tuple(out)
