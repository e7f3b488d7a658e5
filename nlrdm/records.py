"""Records and their checks: what a physical or modal record is, and what makes one valid.

A record is checked once, when it is built; everything downstream may rely on it. Every
problem is a :class:`~nlrdm.errors.RecordError` with a one-line message naming the source, the
key and the bad value (``record.npz: 't' is not increasing at sample 17``). Reading and writing
files is :mod:`nlrdm.io`'s job; this module knows nothing of files.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from nlrdm.errors import OptionError, RecordError
from nlrdm.scale import check_scale

MIN_SAMPLES = 32
"""Fewest time samples a record may have (a regression on a half split needs many more)."""
UNIFORM_RTOL = 1e-6
"""Largest deviation of a time step from the mean step, relative to it (binary formats)."""
TEXT_TIME_RTOL = 1e-3
"""Text formats: largest deviation of a time stamp from the least-squares uniform grid, relative
to the step, on top of 1e-5 of the stamp (six significant digits, as UFF's E13.5); a ``t`` that
is within this but not strictly uniform is replaced by the grid."""
TAIL_FRACTION = 0.05
"""Fraction of the record's duration over which the decay of the response is judged."""
MIN_BAND_CYCLES = 10.0
"""Fewest periods of the integration band's lower edge a record must last: fewer, and the
frequency-domain integration has under ten spectral lines below the band to cut away."""

PHYSICAL_KEYS = ("t", "force", "accel", "shaker_sensor")
MODAL_KEYS = ("t", "force", "accel", "mass", "mode")
MODAL_OPTIONAL_KEYS = ("disp", "vel")


# ---------------------------------------------------------------------------- records


@dataclass(frozen=True, eq=False)
class PhysicalRecord:
    """A multi-shaker vibration test as a test system writes it (arrays made read-only float64).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time, s: strictly increasing and uniform, N >= MIN_SAMPLES.
    force : ndarray, shape (N, S)
        Shaker forces, N; not all constant.
    accel : ndarray, shape (N, n_sensors)
        Accelerations, m/s²; not all constant.
    shaker_sensor : ndarray of int, shape (S,)
        0-based index of the sensor collocated with each shaker (driving points); distinct.
    source : str
        Where the record came from (file name), used in messages.
    reference : ndarray, shape (N, n_ref), optional
        The signal generator's output (e.g. a shaker drive voltage): the cleanest signal to find
        a multisine's period or a sweep's profile in. Not part of the ``.npz`` format (read from
        ``.mat`` files that hold it).
    """

    t: np.ndarray
    force: np.ndarray
    accel: np.ndarray
    shaker_sensor: np.ndarray
    source: str = "record"
    reference: np.ndarray | None = None

    def __post_init__(self) -> None:
        src = self.source
        t = _time(self.t, src)
        force = _samples(self.force, "force", "(N, n_shakers)", t.size, src)
        accel = _samples(self.accel, "accel", "(N, n_sensors)", t.size, src)
        sensors = _indices(self.shaker_sensor, force.shape[1], accel.shape[1], src)
        for key, array, channel in (("force", force, "shaker"), ("accel", accel, "sensor")):
            if all(_is_constant(column) for column in array.T):
                raise RecordError(f"{src}: '{key}' is zero or constant on every {channel}")
        reference = (None if self.reference is None
                     else _samples(self.reference, "reference", "(N, n_ref)", t.size, src))
        for name, value in (("t", t), ("force", force), ("accel", accel),
                            ("shaker_sensor", sensors), ("reference", reference)):
            object.__setattr__(self, name, value)

    @property
    def dt(self) -> float:
        """Time step, s."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))


@dataclass(frozen=True, eq=False)
class ModalRecord:
    """An appropriated burst test in modal coordinates (arrays made read-only float64).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time, s: strictly increasing and uniform, N >= MIN_SAMPLES.
    force : ndarray, shape (N, R)
        Modal forces, N; the appropriated mode's column is not constant.
    accel : ndarray, shape (N, R)
        Modal accelerations (m/s² per unit modal scaling); the appropriated mode's column is not
        constant.
    mass : ndarray, shape (R,)
        Modal masses, kg, > 0.
    mode : int
        Appropriated mode, 1-based, in 1..R.
    disp, vel : ndarray, shape (N, R), optional
        Modal displacements and velocities; None means "integrate `accel`".
    source : str
        Where the record came from (file name), used in messages.
    """

    t: np.ndarray
    force: np.ndarray
    accel: np.ndarray
    mass: np.ndarray
    mode: int
    disp: np.ndarray | None = None
    vel: np.ndarray | None = None
    source: str = "record"

    def __post_init__(self) -> None:
        src = self.source
        t = _time(self.t, src)
        force = _samples(self.force, "force", "(N, n_modes)", t.size, src)
        n_modes = force.shape[1]
        checked = {"t": t, "force": force,
                   "accel": _modal_samples(self.accel, "accel", force.shape, src),
                   "mass": _masses(self.mass, n_modes, src),
                   "mode": _mode(self.mode, n_modes, src)}
        for key in MODAL_OPTIONAL_KEYS:
            value = getattr(self, key)
            checked[key] = None if value is None else _modal_samples(value, key, force.shape, src)
        for key in ("force", "accel"):
            if _is_constant(checked[key][:, checked["mode"] - 1]):
                raise RecordError(f"{src}: '{key}' of the appropriated mode {checked['mode']} is "
                                  "zero or constant")
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @property
    def dt(self) -> float:
        """Time step, s."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))


# ---------------------------------------------------------------------------- checks


def _real(value: Any, key: str, source: str) -> np.ndarray:
    try:
        array = np.asarray(value)
    except (ValueError, TypeError) as err:
        raise RecordError(f"{source}: '{key}' is not an array ({err})") from None
    if array.dtype.kind not in "iuf":
        raise RecordError(f"{source}: '{key}' has dtype {array.dtype}, expected real numbers")
    array = array.astype(np.float64)
    check_scale(array, key, source)
    array.setflags(write=False)
    return array


def _shaped(value: Any, key: str, ndim: int, layout: str, source: str) -> np.ndarray:
    array = _real(value, key, source)
    if array.ndim != ndim:
        raise RecordError(f"{source}: '{key}' must be {ndim}-D {layout}, got shape {array.shape}")
    return array


def _time(value: Any, source: str) -> np.ndarray:
    t = _shaped(value, "t", 1, "(N,)", source)
    if t.size < MIN_SAMPLES:
        raise RecordError(f"{source}: 't' has {t.size} samples, at least {MIN_SAMPLES} needed")
    step = np.diff(t)
    backwards = np.flatnonzero(step <= 0)
    if backwards.size:
        raise RecordError(f"{source}: 't' is not increasing at sample {backwards[0] + 1}")
    dt = (t[-1] - t[0]) / (t.size - 1)
    worst = int(np.argmax(np.abs(step - dt)))
    if abs(step[worst] - dt) > UNIFORM_RTOL * dt:
        raise RecordError(f"{source}: 't' is not uniform: step {worst + 1} is {step[worst]:.9g} s,"
                          f" the mean step {dt:.9g} s")
    return t


def _samples(value: Any, key: str, layout: str, n: int, source: str) -> np.ndarray:
    array = _shaped(value, key, 2, layout, source)
    if array.shape[0] != n:
        raise RecordError(f"{source}: '{key}' has {array.shape[0]} samples, 't' has {n}")
    if array.shape[1] == 0:
        raise RecordError(f"{source}: '{key}' has no channel")
    return array


def _modal_samples(value: Any, key: str, shape: tuple[int, int], source: str) -> np.ndarray:
    array = _samples(value, key, "(N, n_modes)", shape[0], source)
    if array.shape != shape:
        raise RecordError(f"{source}: '{key}' has {array.shape[1]} modes, 'force' has {shape[1]}")
    return array


def _integers(value: Any, key: str, source: str) -> np.ndarray:
    try:
        array = np.asarray(value)
    except (ValueError, TypeError) as err:
        raise RecordError(f"{source}: '{key}' is not an array ({err})") from None
    if array.dtype.kind not in "iu":
        raise RecordError(f"{source}: '{key}' has dtype {array.dtype}, expected integers")
    return array.astype(np.int64)


def _indices(value: Any, n_shakers: int, n_sensors: int, source: str) -> np.ndarray:
    sensors = _integers(value, "shaker_sensor", source)
    if sensors.shape != (n_shakers,):
        raise RecordError(f"{source}: 'shaker_sensor' has shape {sensors.shape}, 'force' has "
                          f"{n_shakers} shakers")
    outside = np.flatnonzero((sensors < 0) | (sensors >= n_sensors))
    if outside.size:
        raise RecordError(f"{source}: 'shaker_sensor' {sensors[outside[0]]} is not a sensor "
                          f"index in 0..{n_sensors - 1}")
    if np.unique(sensors).size != sensors.size:
        raise RecordError(f"{source}: 'shaker_sensor' names a sensor twice: {sensors.tolist()}")
    sensors.setflags(write=False)
    return sensors


def _masses(value: Any, n_modes: int, source: str) -> np.ndarray:
    mass = _shaped(value, "mass", 1, "(n_modes,)", source)
    if mass.size != n_modes:
        raise RecordError(f"{source}: 'mass' has {mass.size} values, 'force' has {n_modes} modes")
    nonpositive = np.flatnonzero(mass <= 0)
    if nonpositive.size:
        raise RecordError(f"{source}: 'mass' of mode {nonpositive[0] + 1} is "
                          f"{mass[nonpositive[0]]}, must be > 0")
    return mass


def _mode(value: Any, n_modes: int, source: str) -> int:
    mode = _integers(value, "mode", source)
    if mode.size != 1:
        raise RecordError(f"{source}: 'mode' must be one integer, got shape {mode.shape}")
    mode = int(mode.ravel()[0])
    if not 1 <= mode <= n_modes:
        raise RecordError(f"{source}: 'mode' {mode} is outside 1..{n_modes}")
    return mode


def _is_constant(column: np.ndarray) -> bool:
    return bool(np.ptp(column) <= 1e-12 * np.max(np.abs(column)))


def regular_time(t: np.ndarray, source: str) -> np.ndarray:
    """A text format's ``t`` put on the uniform grid, to the precision of its printed digits.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time stamps read from a text file, s.
    source : str
        Where they came from (file name), used in messages.

    Returns
    -------
    ndarray, shape (N,)
        `t` itself if it is strictly uniform (or not increasing: the record's check names
        that), else the least-squares uniform grid.

    Raises
    ------
    RecordError
        If a stamp is further from the grid than its printed digits allow.
    """
    t = _shaped(t, "t", 1, "(N,)", source)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        return t  # _time names the problem
    k = np.arange(t.size)
    dt, t0 = np.polyfit(k, t, 1)  # least squares: the rounding of single stamps averages out
    grid = t0 + dt * k
    tolerance = np.minimum(TEXT_TIME_RTOL * dt + 1e-5 * np.abs(t), 0.5 * dt)
    off = np.flatnonzero(np.abs(t - grid) > tolerance)
    if off.size:
        raise RecordError(f"{source}: 't' is not uniform: sample {off[0]} is {t[off[0]]:.9g} s, "
                          f"the uniform grid {grid[off[0]]:.9g} s")
    mean_step = (t[-1] - t[0]) / (t.size - 1)
    strict = np.max(np.abs(np.diff(t) - mean_step)) <= UNIFORM_RTOL * mean_step
    return t if strict else grid


# ---------------------------------------------------------------------------- decay


def decay_ratio(accel: np.ndarray, t: np.ndarray) -> np.ndarray:
    """How far each response has decayed by the end of the record.

    Parameters
    ----------
    accel : ndarray, shape (N,) or (N, C)
        Responses (any unit).
    t : ndarray, shape (N,)
        Uniform time, s.

    Returns
    -------
    ndarray, shape (C,)
        RMS over the last TAIL_FRACTION of the duration divided by the largest RMS over any
        window of that length (0 for a channel that is zero throughout).
    """
    a = np.asarray(accel, dtype=np.float64)
    a = a[:, None] if a.ndim == 1 else a
    t = np.asarray(t, dtype=np.float64)
    if a.shape[0] != t.size:
        raise RecordError(f"accel has {a.shape[0]} samples, t has {t.size}")
    width = max(1, int(np.count_nonzero(t >= t[-1] - TAIL_FRACTION * (t[-1] - t[0]))))
    energy = np.vstack([np.zeros((1, a.shape[1])), np.cumsum(a**2, axis=0)])
    moving = np.clip(energy[width:] - energy[:-width], 0.0, None) / width
    peak = np.sqrt(moving.max(axis=0))
    tail = np.sqrt(moving[-1])
    return np.divide(tail, peak, out=np.zeros_like(tail), where=peak > 0)


def check_decayed(record: PhysicalRecord | ModalRecord, threshold: float = 0.01) -> str | None:
    """A one-line warning if a response has not decayed by the end of the record, else None.

    The text does not name the file: the caller prefixes it (``f"{path}: {warning}"``).

    Frequency-domain integration assumes the response dies out within the record; a tail
    above `threshold` times the peak RMS leaks into the integrated displacement and velocity.
    A modal record is judged by its appropriated mode: the other modes barely respond to an
    appropriated burst, so their tails are sensor noise, not ringing.
    """
    if not 0 < threshold < 1:
        raise OptionError(f"decay threshold {threshold} is outside (0, 1)")
    ratio = decay_ratio(record.accel, record.t)
    if isinstance(record, ModalRecord):
        ratio = np.where(np.arange(ratio.size) == record.mode - 1, ratio, 0.0)
    worst = int(np.argmax(ratio))
    if ratio[worst] <= threshold:
        return None
    return (f"the response accel[:, {worst}] has not decayed by the end of the record (RMS of "
            f"the last {100 * TAIL_FRACTION:g} % is {100 * ratio[worst]:.2g} % of its peak RMS, "
            f"limit {100 * threshold:g} %): frequency-domain integration leaks")


def record_duration(record: PhysicalRecord | ModalRecord) -> float:
    """Time (s) the record's samples span, one sample interval per sample."""
    return float(record.t[-1] - record.t[0] + record.dt)


def check_band(record: PhysicalRecord | ModalRecord, band_hz: tuple[float, float]) -> None:
    """Check that a frequency band fits the record: under Nyquist, and long enough to resolve.

    Parameters
    ----------
    record : PhysicalRecord or ModalRecord
    band_hz : (float, float)
        Integration band (Hz), low edge first.

    Raises
    ------
    OptionError
        If the band is not ``0 < low < high <= Nyquist``.
    RecordError
        If the record lasts fewer than MIN_BAND_CYCLES periods of the band's low edge.
    """
    low, high = (float(edge) for edge in band_hz)
    nyquist = 0.5 / record.dt
    if not 0.0 < low < high <= nyquist:
        raise OptionError(f"{record.source}: band {low:.6g}-{high:.6g} Hz must satisfy 0 < low < "
                          f"high <= {nyquist:.6g} Hz (Nyquist)")
    duration = record_duration(record)
    if duration * low < MIN_BAND_CYCLES:
        raise RecordError(f"{record.source}: {duration:.6g} s is too short for the band from "
                          f"{low:.6g} Hz: at least {MIN_BAND_CYCLES / low:.6g} s "
                          f"({MIN_BAND_CYCLES:g} periods) needed")


def check_modes(record: ModalRecord, modes: Sequence[int], label: str = "mode") -> None:
    """Refuse mode numbers outside the record's modal coordinates 1..R, naming the first one.

    Parameters
    ----------
    record : ModalRecord
    modes : sequence of int
        Mode numbers (from 1).
    label : str
        What the numbers are, for the message (``"mode"``, ``"--modes"``, a file's key).
    """
    n_modes = record.mass.shape[0]
    outside = [m for m in modes if not 1 <= m <= n_modes]
    if outside:
        raise OptionError(f"{label} {outside[0]} is outside the record's modes 1..{n_modes}")
