"""Physical to modal space, and modal velocities and displacements from accelerations.

The paper (section VIII) transforms measured forces and accelerations with the modal matrix of the
five low-level modes, then integrates the modal accelerations "after a transformation to the
frequency domain". Accelerometers see no static displacement and their noise grows as 1/omega^2
at low frequency, so the integration is band-limited; :func:`band_limit` applies the same band to
every other signal of Eq. 10 so that the regression stays consistent with what the integration
removed.
"""

from __future__ import annotations

import numpy as np

from nlrdm.errors import OptionError
from nlrdm.records import ModalRecord, PhysicalRecord


def modal_accelerations(accel: np.ndarray, shapes: np.ndarray) -> np.ndarray:
    """Modal accelerations by the pseudo-inverse of the mode-shape matrix (Eq. 2).

    Parameters
    ----------
    accel : ndarray, shape (N, n_sensors)
        Physical accelerations (m/s^2).
    shapes : ndarray, shape (n_sensors, R)
        Mode shapes at the sensors.

    Returns
    -------
    ndarray, shape (N, R)
    """
    if shapes.shape[0] != accel.shape[1]:
        raise OptionError(
            f"the modal model has shapes at {shapes.shape[0]} sensors, the record {accel.shape[1]}")
    if shapes.shape[1] > shapes.shape[0]:
        raise OptionError(
            f"{shapes.shape[1]} modes cannot be separated with {shapes.shape[0]} sensors")
    return accel @ np.linalg.pinv(shapes).T


def modal_forces(force: np.ndarray, shapes_at_shakers: np.ndarray) -> np.ndarray:
    """Modal forces ``f = Phi_s^T F`` (Eq. 3).

    Parameters
    ----------
    force : ndarray, shape (N, n_shakers)
        Shaker forces (N).
    shapes_at_shakers : ndarray, shape (n_shakers, R)
        Mode shapes at the shaker positions.

    Returns
    -------
    ndarray, shape (N, R)
    """
    if shapes_at_shakers.shape[0] != force.shape[1]:
        raise OptionError(f"the modal model has {shapes_at_shakers.shape[0]} shakers, "
                          f"the record {force.shape[1]}")
    return force @ shapes_at_shakers


def _band_gain(n: int, dt: float, band_hz: tuple[float, float]) -> np.ndarray:
    """Band-pass gain on the rfft grid: 1 inside, raised-cosine tapers of a quarter octave outside."""
    low, high = band_hz
    nyquist = 0.5 / dt
    if not 0.0 < low < high:
        raise OptionError(f"bad integration band {band_hz} Hz: need 0 < low < high")
    if low >= nyquist:
        raise OptionError(f"integration band {band_hz} Hz lies above the Nyquist frequency {nyquist} Hz")
    freq = np.fft.rfftfreq(n, dt)
    gain = np.zeros_like(freq)
    gain[(freq >= low) & (freq <= high)] = 1.0
    edge_low = (freq >= low * 2**-0.25) & (freq < low)
    gain[edge_low] = 0.5 - 0.5 * np.cos(np.pi * np.log2(freq[edge_low] / (low * 2**-0.25)) / 0.25)
    edge_high = (freq > high) & (freq <= high * 2**0.25)
    gain[edge_high] = 0.5 + 0.5 * np.cos(np.pi * np.log2(freq[edge_high] / high) / 0.25)
    return gain


def band_limit(x: np.ndarray, dt: float, band_hz: tuple[float, float]) -> np.ndarray:
    """Zero-phase band-pass in the frequency domain, along axis 0.

    Parameters
    ----------
    x : ndarray, shape (N,) or (N, n)
        Signal(s) sampled every ``dt`` seconds.
    dt : float
        Sampling interval (s).
    band_hz : (float, float)
        Pass band (Hz); the gain tapers to zero over a quarter octave outside it.
    """
    gain = _band_gain(x.shape[0], dt, band_hz)
    spectrum = np.fft.rfft(x, axis=0)
    return np.fft.irfft(spectrum * gain.reshape((-1,) + (1,) * (x.ndim - 1)), n=x.shape[0], axis=0)


def integrate_fd(a: np.ndarray, dt: float, band_hz: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and displacement from acceleration by division in the frequency domain.

    ``V = A / (i omega)``, ``P = -A / omega^2`` inside the band, zero outside; exact for a burst
    response that has decayed by the end of the record (no leakage).

    Parameters
    ----------
    a : ndarray, shape (N,) or (N, R)
        Acceleration (m/s^2).
    dt : float
        Sampling interval (s).
    band_hz : (float, float)
        Band kept (Hz): below it the 1/omega^2 noise amplification and the unseen static part.

    Returns
    -------
    v, p : ndarray, same shape as ``a``
        Velocity (m/s) and displacement (m), band-limited.
    """
    n = a.shape[0]
    omega = 2.0 * np.pi * np.fft.rfftfreq(n, dt)
    gain = _band_gain(n, dt, band_hz)
    with np.errstate(divide="ignore", invalid="ignore"):
        to_velocity = np.where(gain > 0.0, gain / (1j * omega), 0.0)
        to_displacement = np.where(gain > 0.0, -gain / omega**2, 0.0)
    shape = (-1,) + (1,) * (a.ndim - 1)
    spectrum = np.fft.rfft(a, axis=0)
    v = np.fft.irfft(spectrum * to_velocity.reshape(shape), n=n, axis=0)
    p = np.fft.irfft(spectrum * to_displacement.reshape(shape), n=n, axis=0)
    return v, p


def response_window(p: np.ndarray, t: np.ndarray, start: float = 0.0,
                    threshold: float = 0.01, stop: float | None = None) -> np.ndarray:
    """Samples from ``start`` to the end of the decay (paper: t1 to "all responses decayed"),
    or to ``stop`` when the response does not decay (a sweep's passage through resonance).

    Parameters
    ----------
    p : ndarray, shape (N,)
        Modal displacement of the appropriated mode.
    t : ndarray, shape (N,)
        Time (s).
    start : float
        First time kept (s), normally the end of the burst's ramp-up t1.
    threshold : float
        The decay ends at the last sample whose magnitude exceeds ``threshold`` times the peak.
    stop : float, optional
        Last time kept (s); given, it replaces the end of the decay.

    Returns
    -------
    ndarray of bool, shape (N,)

    Raises
    ------
    OptionError
        If ``stop`` is not after ``start``, or the window holds no sample.
    """
    keep = t >= start
    if stop is None:
        magnitude = np.abs(p)
        keep[int(np.flatnonzero(magnitude > threshold * magnitude.max())[-1]) + 1:] = False
        return keep
    if stop <= start:
        raise OptionError(f"fit window ends at {stop} s, not after its start {start} s")
    keep &= t <= stop
    if not keep.any():
        raise OptionError(f"fit window {start}-{stop} s holds no sample of the record "
                          f"({t[0]}-{t[-1]} s)")
    return keep


def transform_leakage(shapes_kept: np.ndarray, shapes_excluded: np.ndarray) -> np.ndarray:
    """What each mode left out of the pseudo-inverse puts into the kept modal coordinates.

    With fewer sensors than modes, :func:`modal_accelerations` inverts the shapes of the kept
    modes only; a left-out mode j moving with modal acceleration ``a_j`` then adds
    ``L[:, j] * a_j`` to the kept coordinates, ``L = pinv(Phi_kept) @ Phi_excluded``.

    Parameters
    ----------
    shapes_kept : ndarray, shape (n_sensors, R)
        Shapes of the modes in the pseudo-inverse, R <= n_sensors.
    shapes_excluded : ndarray, shape (n_sensors, E)
        Shapes of the modes left out, same scaling.

    Returns
    -------
    ndarray, shape (R, E)
        Modal acceleration of each kept mode per unit modal acceleration of each left-out mode
        (zero when a left-out shape is a combination the sensors see as orthogonal to the kept).
    """
    if shapes_excluded.shape[0] != shapes_kept.shape[0]:
        raise OptionError(f"kept shapes at {shapes_kept.shape[0]} sensors, left-out shapes at "
                          f"{shapes_excluded.shape[0]}")
    if shapes_kept.shape[1] > shapes_kept.shape[0]:
        raise OptionError(
            f"{shapes_kept.shape[1]} modes cannot be separated with {shapes_kept.shape[0]} sensors")
    return np.linalg.pinv(shapes_kept) @ shapes_excluded


def to_modal(record: PhysicalRecord, shapes: np.ndarray, shapes_at_shakers: np.ndarray,
             mass: np.ndarray, mode: int) -> ModalRecord:
    """A modal record from a physical burst record and the linear modal model.

    Parameters
    ----------
    record : PhysicalRecord
        Shaker forces and sensor accelerations of an appropriated burst.
    shapes : ndarray, shape (n_sensors, R)
        Mode shapes at the sensors.
    shapes_at_shakers : ndarray, shape (n_shakers, R)
        Mode shapes at the shakers.
    mass : ndarray, shape (R,)
        Modal masses (kg) consistent with the shapes' scaling.
    mode : int
        The appropriated mode (1-based).
    """
    if not 1 <= mode <= shapes.shape[1]:
        raise OptionError(f"mode {mode} is outside the modal model's modes 1..{shapes.shape[1]}")
    return ModalRecord(t=record.t, force=modal_forces(record.force, shapes_at_shakers),
                       accel=modal_accelerations(record.accel, shapes),
                       mass=np.asarray(mass, dtype=float), mode=mode)
