"""The torsion mode's modal coordinate from one shaker and three accelerometers, and what leaks in.

No appropriation is possible with one shaker: every mode responds, and three sensors separate at
most three modes. The coordinate is a band-limited modal filter: the pseudo-inverse of the shapes
of a few kept modes (:func:`nlrdm.nonlinear.transform.modal_accelerations`), then the band filter
G of the frequency-domain integration (:func:`nlrdm.nonlinear.transform.integrate_fd`). A mode
left out adds ``L[t, j] a_j`` (:func:`nlrdm.nonlinear.transform.transform_leakage`); what reaches
the regression is its part inside G, so the leakage is measured on the linear model's simulated
modal accelerations under the measured force, through G, over the fit window, relative to the
torsion's own. The kept set with the least total leakage is chosen.

A sweep does not decay: the fit window is the passage of the force's instantaneous frequency
through a band around the resonance, away from the record's ends (:func:`passage_window`), and
the whole record is integrated with G; :func:`end_leakage` measures what the record's cut ends
change in the window (as measured vs tapered ends vs zero-padded).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
import scipy.signal

from nlrdm.errors import OptionError
from nlrdm.nonlinear.transform import band_limit, integrate_fd, transform_leakage
from nlrdm.records import ModalRecord, PhysicalRecord
from study.f16.sensors import ModalBasis, SensorSimulation

END_TAPER_S = 10.0
"""Length (s) of the cosine tapers put on the record's ends by :func:`end_leakage`."""


@dataclass(frozen=True)
class ModalFilter:
    """The torsion coordinate: the modes in the pseudo-inverse, the band, and what leaks in.

    Parameters
    ----------
    mode : int
        The torsion mode (1-based in the modal model).
    kept : tuple of int
        Modes in the pseudo-inverse (1-based), ``mode`` among them, at most one per sensor.
    band_hz : (float, float)
        Band of G (Hz).
    leakage : dict of int to float
        Per left-out mode, RMS of its contribution to the coordinate through G over the fit
        window, relative to the RMS of the torsion's own modal acceleration through G.
    total : float
        The same for all left-out modes together.
    gain : float
        Norm of the torsion's row of the pseudo-inverse: sensor noise gain, (m/s²)/(m/s²).
    """

    mode: int
    kept: tuple[int, ...]
    band_hz: tuple[float, float]
    leakage: dict[int, float]
    total: float
    gain: float

    def to_dict(self) -> dict:
        """JSON form."""
        return {"mode": self.mode, "kept": list(self.kept), "band_hz": list(self.band_hz),
                "leakage": {str(m): v for m, v in self.leakage.items()}, "total": self.total,
                "noise_gain": self.gain}


def passage_window(record: PhysicalRecord, band_hz: tuple[float, float],
                   edge_s: float = 5.0) -> tuple[float, float]:
    """Start and end times (s) of a linear sweep's passage through a frequency band.

    The instantaneous frequency of the shaker force is the derivative of its Hilbert phase; the
    phase is fitted by a quadratic over the record's interior (a linear sweep), which rides over
    the phase jumps where the force drops at resonances.

    Parameters
    ----------
    record : PhysicalRecord
        A sine-sweep record (one shaker).
    band_hz : (float, float)
        Band passed through (Hz).
    edge_s : float
        Seconds kept clear of the record's ends.

    Returns
    -------
    (float, float)
        First and last times (s) in the band, in time order.

    Raises
    ------
    OptionError
        If the sweep does not pass through the whole band away from the ends.
    """
    force = record.force[:, 0] - np.mean(record.force[:, 0])
    phase = np.unwrap(np.angle(scipy.signal.hilbert(force)))
    inside = (record.t > record.t[0] + edge_s) & (record.t < record.t[-1] - edge_s)
    coeffs = np.polyfit(record.t[inside], phase[inside], 2)
    freq = np.polyval(np.polyder(coeffs), record.t) / (2.0 * np.pi)
    times = record.t[inside & (freq >= band_hz[0]) & (freq <= band_hz[1])]
    edges = np.polyval(np.polyder(coeffs), np.array([times.min(), times.max()])) / (2 * np.pi) \
        if times.size else np.array([])
    if times.size == 0 or not np.allclose(sorted(edges), band_hz, atol=0.05):
        raise OptionError(f"{record.source}: the sweep does not pass through {band_hz} Hz at least "
                          f"{edge_s} s from the record's ends")
    return float(times.min()), float(times.max())


def torsion_record(record: PhysicalRecord, basis: ModalBasis, kept: tuple[int, ...],
                   mode: int) -> ModalRecord:
    """The record in modal coordinates: all modal forces, accelerations of the kept modes only.

    The left-out modes' accelerations are not observed and are left at zero; the equation of
    `mode` is identified with `mode` as its only retained mode.

    Returns
    -------
    ModalRecord
        ``force`` (N, R) N, ``accel`` (N, R) with the kept columns filled, ``mass`` (R,), `mode`.
    """
    columns = [m - 1 for m in kept]
    accel = np.zeros((record.t.size, basis.n_modes))
    accel[:, columns] = record.accel @ np.linalg.pinv(basis.shapes[:, columns]).T
    return ModalRecord(t=record.t, force=basis.modal_force(record.force), accel=accel,
                       mass=basis.mass, mode=mode, source=record.source)


def measure_filter(basis: ModalBasis, simulation: SensorSimulation, dt: float, mode: int,
                   kept: tuple[int, ...], band_hz: tuple[float, float],
                   window: np.ndarray) -> ModalFilter:
    """Leakage of the left-out modes into the torsion coordinate, through G, over `window`.

    Parameters
    ----------
    basis : ModalBasis
    simulation : SensorSimulation
        The linear model's modal accelerations under a measured force (every mode's ``a``).
    dt : float
        Sample interval (s).
    mode, kept, band_hz
        See :class:`ModalFilter`.
    window : ndarray of bool, shape (N,)
        The fit window.
    """
    if mode not in kept or len(kept) > basis.shapes.shape[0]:
        raise OptionError(f"kept modes {kept} must include mode {mode} and be at most "
                          f"{basis.shapes.shape[0]}")
    left_out = [m for m in range(1, basis.n_modes + 1) if m not in kept]
    row = kept.index(mode)
    shapes = basis.shapes
    leak = transform_leakage(shapes[:, [m - 1 for m in kept]], shapes[:, [m - 1 for m in left_out]])
    own = _rms(band_limit(simulation.a[:, mode - 1], dt, band_hz)[window])
    parts = {m: leak[row, j] * simulation.a[:, m - 1] for j, m in enumerate(left_out)}
    shares = {m: _rms(band_limit(part, dt, band_hz)[window]) / own for m, part in parts.items()}
    total = _rms(band_limit(sum(parts.values()), dt, band_hz)[window]) / own if parts else 0.0
    gain = float(np.linalg.norm(np.linalg.pinv(shapes[:, [m - 1 for m in kept]])[row]))
    return ModalFilter(mode, tuple(kept), tuple(band_hz), shares, float(total), gain)


def choose_filter(basis: ModalBasis, simulation: SensorSimulation, dt: float, mode: int,
                  band_hz: tuple[float, float], window: np.ndarray) -> tuple[ModalFilter, ...]:
    """Every kept set of up to one mode per sensor that includes `mode`, least leakage first."""
    others = [m for m in range(1, basis.n_modes + 1) if m != mode]
    sets = [tuple(sorted((mode, *extra))) for size in range(basis.shapes.shape[0])
            for extra in combinations(others, size)]
    measured = [measure_filter(basis, simulation, dt, mode, kept, band_hz, window) for kept in sets]
    return tuple(sorted(measured, key=lambda f: f.total))


@dataclass(frozen=True)
class EndLeakage:
    """What the record's cut ends change in the fit window's integrated states.

    Parameters
    ----------
    tapered, padded : float
        RMS over the window of the change of the modal displacement when the record's ends are
        tapered (cosine, :data:`END_TAPER_S`) or the record is zero-padded to twice its length,
        relative to the RMS of the displacement as measured.
    """

    tapered: float
    padded: float

    def to_dict(self) -> dict:
        """JSON form."""
        return {"tapered": self.tapered, "padded": self.padded}


def end_leakage(record: ModalRecord, band_hz: tuple[float, float],
                window: np.ndarray) -> EndLeakage:
    """Compare the window's displacement integrated as measured, ends tapered, and zero-padded."""
    r, dt, n = record.mode - 1, record.dt, record.t.size
    a = record.accel[:, r]
    measured = integrate_fd(a, dt, band_hz)[1][window]
    taper = scipy.signal.windows.tukey(n, alpha=min(1.0, 2 * END_TAPER_S / (n * dt)))
    tapered = integrate_fd(a * taper, dt, band_hz)[1][window]
    padded = integrate_fd(np.concatenate([a, np.zeros(n)]), dt, band_hz)[1][:n][window]
    scale = _rms(measured)
    return EndLeakage(tapered=_rms(tapered - measured) / scale, padded=_rms(padded - measured) / scale)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))
