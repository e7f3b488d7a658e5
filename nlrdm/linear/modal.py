"""Linear modal model from vibration records: poles, real mode shapes, modal masses.

Pipeline of :func:`analyse_modal`: the FRF estimator that fits the excitation
(``nlrdm.linear.excitation``: multisine, sweep, burst or continuous random) -> poles: with two
or more shakers PolyMAX stabilization and picking (``nlrdm.linear.polymax``), with one shaker
the single-reference estimator (``nlrdm.linear.poles``) -> LSFD residues at every sensor/shaker
with lower and upper residual terms -> real normal-mode shapes and modal masses -> MMIF force
patterns (``nlrdm.linear.appropriation``). The default band is the whole excited band with no
inward margin; a mode near its edge is reported with a flag, never dropped in silence.

Shape convention (the whole project): each shape is scaled to unit maximum absolute value over
the sensors and is positive at the sensor collocated with shaker 1; ``modal_mass`` is
``phi^T M phi`` for that scaling, so ``phi / sqrt(modal_mass)`` is mass-normalised. Normal modes
are real (proportional damping assumed): each complex shape is turned to its best real phase and
its real part kept.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nlrdm.errors import IdentificationError, OptionError, RecordError
from nlrdm.io.write import write_json
from nlrdm.linear.appropriation import force_pattern
from nlrdm.linear.excitation import FRFEstimate, estimate_frf, excited_band
from nlrdm.linear.frf import FRF, TimeRecord
from nlrdm.linear.poles import Diagram, accelerance_basis, estimate_poles, mode_flags
from nlrdm.linear.polymax import PickedPoles, Stabilization, pick_poles, stabilization_diagram
from nlrdm.scale import check_scale

_JSON_KEYS = {"freq_hz": "frequency_hz", "zeta": "damping_ratio", "modal_mass": "modal_mass",
              "shapes": "shape", "shapes_at_shakers": "shape_at_shakers",
              "appropriation": "appropriation"}
"""Attribute of :class:`ModalModel` -> its key per mode in the JSON file (DESIGN.md)."""


@dataclass(frozen=True)
class ModalModel:
    """Linear modal model of a structure (DESIGN.md "Modal model").

    Attributes
    ----------
    freq_hz : ndarray, shape (n,)
        Undamped natural frequencies (Hz).
    zeta : ndarray, shape (n,)
        Viscous damping ratios.
    modal_mass : ndarray, shape (n,)
        ``phi^T M phi`` (kg) for the unit-maximum shapes.
    shapes : ndarray, shape (n_sensors, n)
        Real shapes, unit max |.|, positive at shaker 1's sensor.
    shapes_at_shakers : ndarray, shape (S, n)
        The shapes at the shaker (driving-point) sensors.
    appropriation : ndarray, shape (S, n)
        MMIF force patterns, shaker 1 = 1.
    nonlinear : ndarray, shape (n,) bool
        Modes found to violate homogeneity.
    flags : tuple of tuple of str
        Per mode, the reasons to doubt it ("near band edge", "outside band", "intermittent",
        "damping uncertain", "complex shape", ...); empty for a sound mode.
    estimation : dict
        How the model was obtained (excitation, FRF estimator, band, checks); JSON-ready.
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    modal_mass: np.ndarray
    shapes: np.ndarray
    shapes_at_shakers: np.ndarray
    appropriation: np.ndarray
    nonlinear: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    flags: tuple[tuple[str, ...], ...] = ()
    estimation: dict = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        n = np.asarray(self.freq_hz).size
        if np.asarray(self.nonlinear).size == 0:
            object.__setattr__(self, "nonlinear", np.zeros(n, dtype=bool))
        if len(self.flags) == 0:
            object.__setattr__(self, "flags", ((),) * n)
        if len(self.flags) != n:
            raise RecordError(f"modal model: flags must have {n} entries")
        for name in ("zeta", "modal_mass", "nonlinear"):
            if np.asarray(getattr(self, name)).shape != (n,):
                raise RecordError(f"modal model: {name} must have shape ({n},)")
        for name in ("shapes", "shapes_at_shakers", "appropriation"):
            if np.asarray(getattr(self, name)).ndim != 2 or getattr(self, name).shape[1] != n:
                raise RecordError(f"modal model: {name} must have {n} columns")
        for name, key in _JSON_KEYS.items():
            check_scale(getattr(self, name), key, "modal model")
        bad = np.flatnonzero(~(np.asarray(self.modal_mass, dtype=float) > 0))
        if bad.size:
            raise RecordError(f"modal model: 'modal_mass' of mode {bad[0] + 1} is "
                              f"{self.modal_mass[bad[0]]}, must be > 0")

    @property
    def mass_normalised(self) -> np.ndarray:
        """Mass-normalised shapes ``phi / sqrt(m)`` (n_sensors, n)."""
        return self.shapes / np.sqrt(self.modal_mass)

    def summary(self) -> str:
        """Readable table of the modes (the command line's text output)."""
        lines = []
        if "frf_estimator" in self.estimation:
            lines.append(f"FRF: {self.estimation['frf_estimator']}")
        lines.append("mode  frequency_hz  damping_%  modal_mass_kg  appropriation  nonlinear  flags")
        for r in range(self.freq_hz.size):
            pattern = ":".join(f"{p:.2f}" for p in self.appropriation[:, r])
            lines.append(f"{r + 1:>4}  {self.freq_hz[r]:>12.4f}  {100 * self.zeta[r]:>9.3f}  "
                         f"{self.modal_mass[r]:>13.4f}  {pattern:>13}  "
                         f"{'yes' if self.nonlinear[r] else 'no':>9}  {'; '.join(self.flags[r])}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """The DESIGN.md JSON object ``{"modes": [...]}``."""
        return {"modes": [{"frequency_hz": float(self.freq_hz[r]),
                           "damping_ratio": float(self.zeta[r]),
                           "modal_mass": float(self.modal_mass[r]),
                           "shape": self.shapes[:, r].tolist(),
                           "shape_at_shakers": self.shapes_at_shakers[:, r].tolist(),
                           "appropriation": self.appropriation[:, r].tolist(),
                           "nonlinear": bool(self.nonlinear[r]),
                           "flags": list(self.flags[r])}
                          for r in range(self.freq_hz.size)],
                **({"estimation": self.estimation} if self.estimation else {})}

    @classmethod
    def from_dict(cls, obj: dict) -> ModalModel:
        """Inverse of :meth:`to_dict`; RecordError on missing keys."""
        try:
            modes = obj["modes"]
            col = lambda key: np.array([m[key] for m in modes], dtype=float)  # noqa: E731
            return cls(col("frequency_hz"), col("damping_ratio"), col("modal_mass"),
                       col("shape").T, col("shape_at_shakers").T, col("appropriation").T,
                       np.array([bool(m.get("nonlinear", False)) for m in modes]),
                       tuple(tuple(str(f) for f in m.get("flags", ())) for m in modes),
                       dict(obj.get("estimation", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise RecordError(f"modal model JSON is malformed: {exc}") from exc

    def save(self, path: str | Path) -> None:
        """Write the JSON to ``path`` atomically (``nlrdm.io.write_json``)."""
        write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> ModalModel:
        """Read a modal model JSON file."""
        from nlrdm.io.read import read_json

        return cls.from_dict(read_json(path))


@dataclass(frozen=True)
class Residues:
    """LSFD fit of the FRF matrix with the poles held fixed.

    Attributes
    ----------
    pole : ndarray, shape (n,) complex
        Poles (rad/s).
    residue : ndarray, shape (n, n_sensors, S) complex
        Receptance residues ``A`` of ``A / (i w - lambda) + conj(A) / (i w - conj(lambda))``.
    lower : ndarray, shape (2, n_sensors, S)
        Lower residuals: accelerance constant (1/kg, modes far below the band, e.g. rigid-body
        mass lines) and its first correction ``/ w^2`` (rad^2/s^2/kg, modes below but not far).
    upper : ndarray, shape (n_sensors, S)
        Upper residual: receptance constant (m/N, modes above the band).
    """

    pole: np.ndarray
    residue: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def synthesize(self, freq_hz: np.ndarray) -> np.ndarray:
        """Accelerance (F, n_sensors, S) of the fitted model."""
        basis = accelerance_basis(2 * np.pi * np.asarray(freq_hz), self.pole)
        coef = np.concatenate([self.residue.real, self.residue.imag, self.lower,
                               self.upper[None]])
        return np.einsum("fk,kos->fos", basis, coef)


def lsfd(frf: FRF, poles: np.ndarray, band_hz: tuple[float, float]) -> Residues:
    """Least-squares frequency-domain residues at every sensor and shaker, poles fixed.

    The accelerance model is
    ``-w^2 [sum_r A_r/(iw - l_r) + conj(A_r)/(iw - conj l_r) + UR] + LR0 + LR1 / w^2``
    (real residuals); it is linear in ``Re A, Im A, LR0, LR1, UR``, so one real least-squares
    solve with every FRF as a right-hand side. ``LR1`` is the next term of a mode below the band,
    ``-w^2 / (w_r^2 - w^2) = 1 + w_r^2 / w^2 + ...``: rigid-body modes at 20 % of mode 1 are not
    pure mass lines there.

    Parameters
    ----------
    frf : FRF
    poles : ndarray, shape (n,) complex
        Poles (rad/s), positive imaginary parts.
    band_hz : (float, float)
        Fitting band (Hz).

    Returns
    -------
    Residues
    """
    sub = frf.band(band_hz)
    basis = accelerance_basis(2 * np.pi * sub.freq_hz, poles)            # (F, 2n+3)
    n_f, n_out, n_in = sub.H.shape
    A = np.vstack([basis.real, basis.imag])
    scale = np.linalg.norm(A, axis=0)
    rhs = sub.H.reshape(n_f, -1)
    b = np.vstack([rhs.real, rhs.imag])
    coef = np.linalg.lstsq(A / scale, b, rcond=None)[0] / scale[:, None]
    coef = coef.reshape(-1, n_out, n_in)
    n = poles.size
    return Residues(np.asarray(poles), coef[:n] + 1j * coef[n:2 * n], coef[2 * n:2 * n + 2],
                    coef[2 * n + 2])


def real_modes(res: Residues, shaker_sensor: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
    """Real unit-maximum shapes, modal masses and realness from LSFD residues.

    For a real mode ``2 i w_d A_oi = phi_o phi_si / m`` (``w_d = Im lambda``). The shape is the
    dominant left singular vector of ``2 i w_d A`` (n_sensors x S), turned to its best real phase
    (the angle maximising the norm of the real part) and its real part kept; the modal mass is
    the least-squares ``m`` in ``Re(Q_oi) = phi_o phi_si / m`` over all sensors and shakers, i.e.
    scaled by the driving-point shape values.

    Parameters
    ----------
    res : Residues
    shaker_sensor : ndarray, shape (S,) int
        Sensor collocated with each shaker.

    Returns
    -------
    shapes : ndarray, shape (n_sensors, n)
    modal_mass : ndarray, shape (n,)
        Negative for residues inconsistent with a real mode (a spurious pole).
    realness : ndarray, shape (n,)
        ``|Re psi|^2 / |psi|^2`` of the turned complex shape (1: a real normal mode; near 0.5 a
        shape of random phases) -- the modal phase collinearity of the shape.
    """
    n_out = res.residue.shape[1]
    if np.any(shaker_sensor < 0) or np.any(shaker_sensor >= n_out):
        raise RecordError(f"shaker_sensor {shaker_sensor.tolist()} outside 0..{n_out - 1}")
    shapes, masses, realness = [], [], []
    for pole, A in zip(res.pole, res.residue, strict=True):
        Q = 2j * pole.imag * A
        u = np.linalg.svd(Q)[0][:, 0]
        psi = u * np.exp(-0.5j * np.angle(np.sum(u**2)))
        phi = psi.real / np.abs(psi.real).max()
        at_shaker = phi[shaker_sensor[0]]
        phi *= np.sign(at_shaker if abs(at_shaker) > 1e-3 else phi[np.argmax(np.abs(phi))])
        outer = np.outer(phi, phi[shaker_sensor])
        inv_mass = np.sum(Q.real * outer) / np.sum(outer**2)
        shapes.append(phi)
        masses.append(1.0 / inv_mass if inv_mass != 0 else -np.inf)
        realness.append(np.sum(psi.real**2) / np.sum(np.abs(psi) ** 2))
    return np.array(shapes).T, np.array(masses), np.array(realness)


@dataclass(frozen=True)
class ModalAnalysis:
    """A modal model with what it was estimated from.

    Attributes
    ----------
    model : ModalModel
    estimate : FRFEstimate
        The FRF and its estimator.
    diagram : Diagram
        Stabilization diagram; ``cluster`` is the 0-based reported mode of each pole, -1 none.
    """

    model: ModalModel
    estimate: FRFEstimate
    diagram: Diagram


def analyse_modal(records: Sequence[TimeRecord], band_hz: tuple[float, float] | None = None,
                  n_modes: int | None = None, max_order: int = 30, nfft: int | None = None,
                  window: str | None = None) -> ModalAnalysis:
    """Linear modal model from records of one excitation (the ``nlrdm modal`` command).

    Parameters
    ----------
    records : sequence of records
        ``t`` (N,), ``force`` (N, S), ``accel`` (N, n_sensors), ``shaker_sensor`` (S,),
        optionally ``reference`` (N, n_ref); FRFs are averaged across them.
    band_hz : (float, float), optional
        Analysis band (Hz). Default: the whole excited band (:attr:`FRFEstimate.excited_hz`).
        A multisine or sweep FRF has lines only where excited: the band is clipped to them.
    n_modes : int, optional
        Keep the ``n_modes`` lowest modes of the band. Default: every physical mode found.
    max_order : int
        Highest PolyMAX order (two or more shakers).
    nfft, window : optional
        Force an H1 estimate with these segments (:func:`nlrdm.linear.excitation.estimate_frf`).

    Returns
    -------
    ModalAnalysis
        Modes ascending in frequency; ``nonlinear`` all False (see ``nlrdm.homogeneity``);
        ``estimation`` says which estimator was used and what it checked.
    """
    shaker_sensor = _shaker_sensor(records)
    estimate = estimate_frf(records, nfft=nfft, window=window)
    band = estimate.excited_hz if band_hz is None else band_hz
    if estimate.excitation in ("periodic", "sweep"):   # lines only where excited: clip to them
        band = (max(band[0], estimate.frf.freq_hz[0]), min(band[1], estimate.frf.freq_hz[-1]))
    model, diagram = fit_modal_model(estimate.frf, shaker_sensor, band, n_modes, max_order,
                                     excited_hz=estimate.excited_hz)
    report = {**estimate.report(model.freq_hz, model.zeta), **model.estimation}
    return ModalAnalysis(dataclasses.replace(model, estimation=report), estimate, diagram)


def estimate_modal_model(records: Sequence[TimeRecord], band_hz: tuple[float, float] | None = None,
                         n_modes: int | None = None, max_order: int = 30, nfft: int | None = None,
                         window: str | None = None) -> ModalModel:
    """The modal model of :func:`analyse_modal` (same parameters)."""
    return analyse_modal(records, band_hz, n_modes, max_order, nfft, window).model


def modal_model_from_frf(frf: FRF, shaker_sensor: np.ndarray,
                         band_hz: tuple[float, float] | None = None, n_modes: int | None = None,
                         max_order: int = 30, min_realness: float = 0.8) -> ModalModel:
    """The modal model of an FRF matrix already estimated (:func:`fit_modal_model`); default
    band: the whole excited band (:func:`excited_band`)."""
    band = excited_band(frf) if band_hz is None else band_hz
    return fit_modal_model(frf, shaker_sensor, band, n_modes, max_order, min_realness)[0]


def fit_modal_model(frf: FRF, shaker_sensor: np.ndarray, band_hz: tuple[float, float],
                    n_modes: int | None = None, max_order: int = 30, min_realness: float = 0.8,
                    excited_hz: tuple[float, float] | None = None) -> tuple[ModalModel, Diagram]:
    """Modal model and stabilization diagram of an FRF matrix in a band.

    One shaker: the single-reference estimator (:func:`nlrdm.linear.poles.estimate_poles`).
    Two or more: PolyMAX picking, and heavily damped poles shadowing a lightly damped one are
    dropped (:func:`_shadowed`). Either way poles whose LSFD shapes are not real normal modes
    (realness below ``min_realness`` or a non-positive modal mass) are rejected as spurious;
    with one shaker also a pole both intermittent and complex in shape (the rejected are
    listed in ``estimation["rejected_hz"]``). Every mode
    kept carries its flags (near band edge, intermittent, ...), judged against ``excited_hz``
    (default: the FRF's :func:`excited_band`). With ``n_modes`` the lowest ``n_modes`` are kept.
    """
    band = (float(band_hz[0]), float(band_hz[1]))
    top = frf.freq_hz[-1]
    if not 0 < band[0] < band[1] <= top:
        raise OptionError(f"band {band[0]:.6g}-{band[1]:.6g} Hz must satisfy 0 < low < high <= "
                          f"{top:.6g} Hz (the FRF's highest line)")
    if n_modes is not None and n_modes < 1:
        raise OptionError(f"n_modes {n_modes} must be at least 1")
    excited = excited_band(frf) if excited_hz is None else excited_hz
    if frf.H.shape[2] == 1:
        pole, flags, info, diagram = _single_reference(frf, shaker_sensor, band, excited,
                                                       min_realness)
    else:
        pole, flags, info, diagram = _polyreference(frf, shaker_sensor, band, excited, max_order,
                                                    min_realness)
    if n_modes is not None:
        if pole.size < n_modes:
            raise IdentificationError(f"found {pole.size} modes in {band} Hz, asked for {n_modes}")
        pole, flags = pole[:n_modes], flags[:n_modes]                  # ascending frequency
    if pole.size == 0:
        raise IdentificationError(f"no real normal mode found in {band} Hz")
    res = lsfd(frf, pole, band)
    shapes, mass, _ = real_modes(res, shaker_sensor)
    freq = np.abs(pole) / (2 * np.pi)
    if np.any(mass <= 0):
        raise IdentificationError(f"modes at {freq[mass <= 0].round(3).tolist()} Hz "
                                  f"have non-positive modal masses")
    patterns = np.array([_appropriation(res, f) for f in freq]).T
    model = ModalModel(freq, -pole.real / np.abs(pole), mass, shapes, shapes[shaker_sensor],
                       patterns, flags=tuple(flags), estimation={"band_hz": list(band), **info})
    return model, diagram


def _single_reference(frf: FRF, shaker_sensor: np.ndarray, band: tuple[float, float],
                      excited: tuple[float, float],
                      min_realness: float) -> tuple[np.ndarray, list, dict, Diagram]:
    """Poles (n,), flags, facts and diagram of a one-shaker FRF; poles whose shapes are not
    real normal modes (realness, modal mass) rejected as spurious."""
    found, diagram = estimate_poles(frf, band, excited_hz=excited)
    _, mass, realness = real_modes(lsfd(frf, found.pole, band), shaker_sensor)
    # two independent signs of a spurious pole: neither persistent nor a normal mode's shape
    doubtful = np.array([{"complex shape", "intermittent"} <= set(f) for f in found.flags],
                        dtype=bool)
    ok = (mass > 0) & (realness >= min_realness) & ~doubtful
    relabel = np.where(ok, np.cumsum(ok) - 1, -1)
    cluster = np.where(diagram.cluster >= 0, relabel[np.maximum(diagram.cluster, 0)], -1)
    info = {"pole_estimator": "single-reference LSCF, LSFD shapes, clustered and refined",
            "rejected_hz": [*found.rejected_hz, *found.freq_hz[~ok].tolist()],
            "weak_hz": list(found.weak_hz)}
    flags = [found.flags[i] for i in np.flatnonzero(ok)]
    return (found.pole[ok], flags, info,
            dataclasses.replace(diagram, cluster=cluster))


def _polyreference(frf: FRF, shaker_sensor: np.ndarray, band: tuple[float, float],
                   excited: tuple[float, float], max_order: int,
                   min_realness: float) -> tuple[np.ndarray, list, dict, Diagram]:
    """Poles (n,), flags, facts and diagram of a multi-shaker FRF (PolyMAX)."""
    stab = stabilization_diagram(frf, band, max_order)
    picked = pick_poles(stab)
    _, mass, realness = real_modes(lsfd(frf, picked.pole, band), shaker_sensor)
    picked = picked.keep((realness >= min_realness) & (mass > 0))
    picked = picked.keep(~_shadowed(picked.pole))
    share = picked.persistence / np.unique(stab.order).size
    zeta = -picked.pole.real / np.abs(picked.pole)
    flags = [mode_flags(f, z, band, excited, share=s)
             for f, z, s in zip(picked.freq_hz, zeta, share, strict=True)]
    info = {"pole_estimator": f"PolyMAX, orders 1-{max_order}"}
    return picked.pole, flags, info, _as_diagram(stab, picked)


def _as_diagram(stab: Stabilization, picked: PickedPoles) -> Diagram:
    """The PolyMAX stabilization as a :class:`Diagram`: stable poles within 1 % of a picked
    mode are that mode's cluster."""
    cluster = np.full(stab.order.size, -1)
    for r, f in enumerate(picked.freq_hz):
        cluster[(np.abs(stab.freq_hz / f - 1) < 0.01) & (stab.stability >= 2)] = r
    return Diagram(stab.order, stab.freq_hz, stab.zeta, np.zeros((stab.order.size, 0)), cluster,
                   stab.band_hz)


def _appropriation(res: Residues, freq_hz: float, n_lines: int = 401) -> np.ndarray:
    """MMIF force pattern (S,) at the MMIF minimum within 1 % of ``freq_hz``, on the FRF matrix
    regenerated from the LSFD fit (measurement noise on single lines averaged out)."""
    grid = np.linspace(0.99 * freq_hz, 1.01 * freq_hz, n_lines)
    H = res.synthesize(grid)
    fitted = FRF(grid, H, np.ones(H.shape[:2]), np.ones(grid.size), 1)
    return force_pattern(fitted, freq_hz, search_hz=0.01 * freq_hz)


def _shadowed(poles: np.ndarray, ratio: float = 3.0) -> np.ndarray:
    """Poles (n,) lying over a ``ratio`` times less damped pole within their own bandwidth.

    Such a pole is the model absorbing a distortion of the lighter mode's peak (measurement
    or discretisation error), not a second mode: two modes that close could not be told apart
    with the lighter one's resolution anyway. Bandwidth: ``|f_i - f_j| < 2 zeta_i f_i``.
    """
    f = np.abs(poles)
    zeta = -poles.real / f
    near = np.abs(f[:, None] - f[None, :]) < 2 * zeta[:, None] * f[:, None]
    lighter = zeta[None, :] * ratio < zeta[:, None]
    return np.any(near & lighter, axis=1)


def _shaker_sensor(records: Sequence[TimeRecord]) -> np.ndarray:
    """The records' common ``shaker_sensor`` (S,) int."""
    sensors = {tuple(np.asarray(r.shaker_sensor, dtype=int).tolist()) for r in records}
    if len(sensors) != 1:
        raise RecordError(f"records disagree on shaker_sensor: {sorted(sensors)}")
    return np.array(sensors.pop(), dtype=int)
