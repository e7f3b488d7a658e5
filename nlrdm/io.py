"""Reading, checking and writing records: the boundary where measured data enter nlrdm.

A record is checked once, when it is built; everything downstream may rely on it. Every
problem is a :class:`~nlrdm.errors.RecordError` with a one-line message naming the file, the key
and the bad value (``record.npz: 't' is not increasing at sample 17``).

Formats, chosen by the file suffix: ``.npz`` with exactly the keys of DESIGN.md; ``.csv`` /
``.txt`` with a header (convention in :mod:`nlrdm.formats`); ``.uff`` / ``.unv`` UFF 58 time
series (physical records only). Every writer is atomic: a temporary file in the same folder,
fsync, then ``os.replace``; a reader never sees half a file.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
import zlib
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from nlrdm import formats
from nlrdm.errors import NlrdmError, OptionError, RecordError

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

PHYSICAL_KEYS = ("t", "force", "accel", "shaker_sensor")
MODAL_KEYS = ("t", "force", "accel", "mass", "mode")
MODAL_OPTIONAL_KEYS = ("disp", "vel")
PathLike = str | os.PathLike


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
    """

    t: np.ndarray
    force: np.ndarray
    accel: np.ndarray
    shaker_sensor: np.ndarray
    source: str = "record"

    def __post_init__(self) -> None:
        src = self.source
        t = _time(self.t, src)
        force = _samples(self.force, "force", "(N, n_shakers)", t.size, src)
        accel = _samples(self.accel, "accel", "(N, n_sensors)", t.size, src)
        sensors = _indices(self.shaker_sensor, force.shape[1], accel.shape[1], src)
        for key, array, channel in (("force", force, "shaker"), ("accel", accel, "sensor")):
            if all(_is_constant(column) for column in array.T):
                raise RecordError(f"{src}: '{key}' is zero or constant on every {channel}")
        for name, value in (("t", t), ("force", force), ("accel", accel),
                            ("shaker_sensor", sensors)):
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
    bad = np.flatnonzero(~np.isfinite(array.ravel()))
    if bad.size:
        where = np.unravel_index(bad[0], array.shape)
        raise RecordError(f"{source}: '{key}' is {array[where]} at index "
                          f"{tuple(int(i) for i in where)}")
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


def _regular_time(t: np.ndarray, source: str) -> np.ndarray:
    """A text ``t`` on the uniform grid, to the precision of its printed digits."""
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


# ---------------------------------------------------------------------------- reading


def kind_of(path: PathLike) -> str:
    """Tell a physical from a modal record by the keys the file holds.

    Parameters
    ----------
    path : str or PathLike
        A record file (.npz, .csv/.txt, .uff/.unv).

    Returns
    -------
    str
        ``"modal"`` if the file holds ``mass``, ``mode``, ``disp`` or ``vel``; ``"physical"`` if
        it holds ``shaker_sensor``, is a UFF file, or is a CSV without any of these.
    """
    path = Path(path)
    return _kind(_raw_arrays(path, collocate=False), path)


def _kind(arrays: dict[str, Any], path: Path) -> str:
    keys = set(arrays)
    if keys & {"mass", "mode", *MODAL_OPTIONAL_KEYS}:
        return "modal"
    if "shaker_sensor" in keys or _format(path) in ("csv", "uff"):
        return "physical"
    raise RecordError(f"{path}: neither a physical record ('shaker_sensor') nor a modal one "
                      f"('mass', 'mode'); keys {sorted(keys)}")


def read_record(path: PathLike, *, kind: str | None = None,
                shaker_sensor: Sequence[int] | None = None,
                mass: Sequence[float] | None = None,
                mode: int | None = None) -> PhysicalRecord | ModalRecord:
    """Read a physical or modal record, whichever the file holds (see :func:`kind_of`).

    Parameters
    ----------
    path : str or PathLike
        Record file (.npz, .csv/.txt, .uff/.unv).
    kind : {"physical", "modal"}, optional
        The kind the caller needs; a file of the other kind raises RecordError.
    shaker_sensor, mass, mode
        Options of :func:`read_physical` and :func:`read_modal`. A CSV that says nothing of its
        kind is read as modal when ``mass`` or ``mode`` is given (or ``kind="modal"``); an
        option for the other kind of record raises OptionError.
    """
    if kind not in (None, "physical", "modal"):
        raise OptionError(f"record kind {kind!r} is not 'physical' or 'modal'")
    modal_options = mass is not None or mode is not None
    if modal_options and shaker_sensor is not None:
        raise OptionError("give 'shaker_sensor' (physical record) or 'mass'/'mode' (modal "
                          "record), not both")
    path = Path(path)
    arrays = _raw_arrays(path, collocate=shaker_sensor is None)
    found = _kind(arrays, path)
    says_nothing = _format(path) == "csv" and not set(arrays) & {"shaker_sensor", "mass", "mode",
                                                                 *MODAL_OPTIONAL_KEYS}
    if says_nothing and (modal_options or kind == "modal"):
        found = "modal"
    if kind is not None and found != kind:
        raise RecordError(f"{path}: is a {found} record, expected a {kind} one")
    if found == "physical":
        if modal_options:
            raise OptionError(f"{path}: is a physical record; 'mass' and 'mode' are for modal ones")
        return _physical(arrays, path, shaker_sensor)
    if shaker_sensor is not None:
        raise OptionError(f"{path}: is a modal record; 'shaker_sensor' is for physical ones")
    return _modal(arrays, path, mass, mode)


def read_physical(path: PathLike, *, shaker_sensor: Sequence[int] | None = None
                  ) -> PhysicalRecord:
    """Read and check a physical record.

    Parameters
    ----------
    path : str or PathLike
        ``.npz`` (keys exactly t, force, accel, shaker_sensor), ``.csv``/``.txt`` or
        ``.uff``/``.unv`` (conventions in :mod:`nlrdm.formats`).
    shaker_sensor : sequence of int, optional
        0-based sensor of each shaker; overrides the file's (needed for a CSV without a
        ``# shaker_sensor:`` line, or a UFF file whose channels are not collocated by node).

    Returns
    -------
    PhysicalRecord

    Raises
    ------
    RecordError
        Whatever is wrong with the file or its contents.
    """
    path = Path(path)
    return _physical(_raw_arrays(path, collocate=shaker_sensor is None), path, shaker_sensor)


def read_modal(path: PathLike, *, mass: Sequence[float] | None = None,
               mode: int | None = None) -> ModalRecord:
    """Read and check a modal record.

    Parameters
    ----------
    path : str or PathLike
        ``.npz`` (keys t, force, accel, mass, mode, optionally disp, vel) or ``.csv``/``.txt``
        (convention in :mod:`nlrdm.formats`).
    mass : sequence of float, optional
        Modal masses, kg (R,); override the file's.
    mode : int, optional
        Appropriated mode, 1-based; overrides the file's.

    Returns
    -------
    ModalRecord

    Raises
    ------
    RecordError
        Whatever is wrong with the file or its contents.
    """
    path = Path(path)
    if _format(path) == "uff":
        raise RecordError(f"{path}: UFF files hold physical records only")
    return _modal(_raw_arrays(path, collocate=False), path, mass, mode)


def _physical(arrays: dict[str, Any], path: Path,
              shaker_sensor: Sequence[int] | None) -> PhysicalRecord:
    if shaker_sensor is not None:
        arrays["shaker_sensor"] = np.asarray(shaker_sensor)
    _exact_keys(arrays, PHYSICAL_KEYS, (), path)
    return PhysicalRecord(**arrays, source=str(path))


def _modal(arrays: dict[str, Any], path: Path, mass: Sequence[float] | None,
           mode: int | None) -> ModalRecord:
    for key, value in (("mass", mass), ("mode", mode)):
        if value is not None:
            arrays[key] = np.asarray(value)
    _exact_keys(arrays, MODAL_KEYS, MODAL_OPTIONAL_KEYS, path)
    return ModalRecord(**arrays, source=str(path))


def _exact_keys(arrays: dict, required: Sequence[str], optional: Sequence[str],
                path: Path) -> None:
    missing = [key for key in required if key not in arrays]
    if missing:
        raise RecordError(f"{path}: missing key '{missing[0]}' (a record needs "
                          f"{', '.join(required)})")
    extra = sorted(set(arrays) - set(required) - set(optional))
    if extra:
        raise RecordError(f"{path}: unexpected key '{extra[0]}' (allowed: "
                          f"{', '.join([*required, *optional])})")


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    known = {".npz": "npz", ".csv": "csv", ".txt": "csv", ".uff": "uff", ".unv": "uff"}
    if suffix not in known:
        raise RecordError(f"{path}: unknown record format {suffix!r} (use .npz, .csv, .txt, "
                          ".uff or .unv)")
    return known[suffix]


def _check_file(path: Path) -> None:
    if path.is_dir():
        raise RecordError(f"{path}: is a directory, not a record file")
    if not path.is_file():
        raise RecordError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise RecordError(f"{path}: empty file")


def _raw_arrays(path: Path, collocate: bool) -> dict[str, Any]:
    kind = _format(path)
    _check_file(path)
    try:
        if kind == "npz":
            return _load_npz(path)
        if kind == "csv":
            arrays = formats.read_csv(path, str(path))
        else:
            arrays = formats.read_uff(path, str(path), collocate=collocate)
    except OSError as err:
        raise RecordError(f"{path}: cannot read ({err.strerror})") from None
    arrays["t"] = _regular_time(arrays["t"], str(path))
    return arrays


# Everything np.load and zipfile raise on a damaged archive; MemoryError when a corrupt header
# announces a gigantic array.
_NPZ_ERRORS = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error,
               NotImplementedError, MemoryError, KeyError)


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    with open(path, "rb") as handle:  # np.load leaves a path open when the archive is damaged
        start = handle.read(6)
        handle.seek(0)
        if start.startswith(b"\x93NUMPY"):
            raise RecordError(f"{path}: a single .npy array, not an .npz archive of named arrays")
        if not start.startswith((b"PK\x03\x04", b"PK\x05\x06")):
            raise RecordError(f"{path}: not an .npz archive (no zip signature at the start)")
        try:
            data = np.load(handle, allow_pickle=False)
        except _NPZ_ERRORS as err:
            raise RecordError(f"{path}: not a readable .npz archive ({_reason(err)})") from None
        with data:
            return {key: _npz_member(data, key, path) for key in data.files}


def _npz_member(data: np.lib.npyio.NpzFile, key: str, path: Path) -> np.ndarray:
    try:
        return data[key]
    except _NPZ_ERRORS as err:
        raise RecordError(f"{path}: key '{key}' cannot be read ({_reason(err)})") from None


def _reason(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


# ---------------------------------------------------------------------------- writing


def guard_output(out: PathLike, inputs: Iterable[PathLike]) -> None:
    """Refuse an output path that is one of the inputs (same file, however it is spelled).

    Raises
    ------
    OptionError
        If `out` is any of `inputs`.
    """
    out = Path(out)
    for given in inputs:
        given = Path(given)
        same = (os.path.samefile(out, given) if out.exists() and given.exists()
                else out.resolve() == given.resolve())
        if same:
            raise OptionError(f"output {out} is the input {given}: refusing to overwrite it")


@contextmanager
def _atomic(path: PathLike, inputs: Iterable[PathLike]) -> Iterator[Path]:
    """Yield a temporary path next to `path`; on success fsync it and rename it onto `path`."""
    target = Path(path)
    guard_output(target, inputs)
    if target.is_dir():
        raise OptionError(f"{target}: is a directory")
    if not target.parent.is_dir():
        raise OptionError(f"{target}: folder '{target.parent}' does not exist")
    try:
        handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                        dir=target.parent)
    except OSError as err:
        raise OptionError(f"{target}: cannot write ({err.strerror})") from None
    os.close(handle)
    temporary = Path(name)
    try:
        yield temporary
        _commit(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)


def _commit(temporary: Path, target: Path) -> None:
    try:
        with open(temporary, "rb+") as handle:
            os.fsync(handle.fileno())
        os.chmod(temporary, 0o666 & ~_UMASK)
        os.replace(temporary, target)
        folder = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(folder)
        finally:
            os.close(folder)
    except OSError as err:
        raise NlrdmError(f"{target}: cannot write ({err.strerror})") from None


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def write_npz(path: PathLike, *, inputs: Iterable[PathLike] = (), **arrays: np.ndarray) -> None:
    """Write arrays to an ``.npz`` archive atomically (uncompressed, no pickles)."""
    with _atomic(path, inputs) as temporary, open(temporary, "wb") as handle:
        np.savez(handle, **arrays)


def write_json(path: PathLike, obj: Any, *, inputs: Iterable[PathLike] = ()) -> None:
    """Write `obj` as indented JSON atomically; numpy arrays and scalars become lists and numbers.

    Raises
    ------
    NlrdmError
        If `obj` holds NaN or infinity (JSON has no such numbers; a result never should).
    """
    try:
        text = json.dumps(obj, indent=2, allow_nan=False, default=_jsonable) + "\n"
    except ValueError:
        raise NlrdmError(f"{path}: refusing to write NaN or infinity to JSON") from None
    with _atomic(path, inputs) as temporary:
        temporary.write_text(text, encoding="utf-8")


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


write_json_atomic = write_json  # the name in docs/ARCHITECTURE.md
write_npz_atomic = write_npz  # the name in docs/ARCHITECTURE.md


def write_physical(path: PathLike, record: PhysicalRecord, *,
                   inputs: Iterable[PathLike] = ()) -> None:
    """Write a physical record atomically as ``.npz``, ``.csv``/``.txt`` or ``.uff``/``.unv``."""
    kind = _format(Path(path))
    if kind == "npz":
        write_npz(path, inputs=inputs, **{key: getattr(record, key) for key in PHYSICAL_KEYS})
        return
    with _atomic(path, inputs) as temporary:
        if kind == "csv":
            text = formats.format_csv({"t": record.t, "force": record.force,
                                       "accel": record.accel},
                                      {"shaker_sensor": record.shaker_sensor},
                                      "nlrdm physical record")
            temporary.write_text(text, encoding="utf-8")
        else:
            formats.write_uff(temporary, record.t, record.force, record.accel,
                              record.shaker_sensor)


def write_modal(path: PathLike, record: ModalRecord, *, inputs: Iterable[PathLike] = ()) -> None:
    """Write a modal record atomically as ``.npz`` or ``.csv``/``.txt`` (disp, vel if present)."""
    kind = _format(Path(path))
    arrays = {key: getattr(record, key) for key in ("t", "force", "accel", *MODAL_OPTIONAL_KEYS)
              if getattr(record, key) is not None}
    if kind == "npz":
        write_npz(path, inputs=inputs, mass=record.mass, mode=np.int64(record.mode), **arrays)
    elif kind == "csv":
        text = formats.format_csv(arrays, {"mass": record.mass, "mode": record.mode},
                                  "nlrdm modal record")
        with _atomic(path, inputs) as temporary:
            temporary.write_text(text, encoding="utf-8")
    else:
        raise OptionError(f"{path}: UFF files hold physical records only")


def write_record(path: PathLike, record: PhysicalRecord | ModalRecord, *,
                 inputs: Iterable[PathLike] = ()) -> None:
    """Write either kind of record atomically (format from the suffix)."""
    if isinstance(record, PhysicalRecord):
        write_physical(path, record, inputs=inputs)
    else:
        write_modal(path, record, inputs=inputs)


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
    """
    if not 0 < threshold < 1:
        raise OptionError(f"decay threshold {threshold} is outside (0, 1)")
    ratio = decay_ratio(record.accel, record.t)
    worst = int(np.argmax(ratio))
    if ratio[worst] <= threshold:
        return None
    return (f"the response accel[:, {worst}] has not decayed by the end of the record (RMS of "
            f"the last {100 * TAIL_FRACTION:g} % is {100 * ratio[worst]:.2g} % of its peak RMS, "
            f"limit {100 * threshold:g} %): frequency-domain integration leaks")
