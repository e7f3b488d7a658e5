"""MATLAB ``.mat`` records as test systems write them (v4-v7 through scipy, v7.3 through h5py).

The published F-16 ground vibration test files (Noël & Schoukens 2017) hold ``Force`` (1, N) N,
``Acceleration`` (3, N) m/s², ``Voltage`` (1, N) V (the signal generator's output) and ``Fs``
(1, 1) Hz, channels along the first axis; their one shaker is collocated with accelerometer 0.
These names are the defaults. Another test system's names, layout, sampling rate and
driving-point sensors are given by a :class:`MatVariables`. v7.3 files are HDF5: reading them
needs h5py, the optional extra ``nlrdm[mat73]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io
from scipy.io.matlab import MatReadError

from nlrdm.errors import MissingDependencyError, OptionError, RecordError

LAYOUTS = ("auto", "channels_first", "time_first")
_V73_MAGIC = b"MATLAB 7.3"


@dataclass(frozen=True)
class MatVariables:
    """Which variables of a ``.mat`` file hold what.

    Attributes
    ----------
    force, accel : str
        Names of the shaker-force (N) and acceleration (m/s²) variables.
    fs_var : str
        Name of the sampling-frequency variable (Hz); not needed when ``fs`` is given.
    fs : float, optional
        Sampling frequency (Hz); overrides the file's.
    reference : str
        Optional generator-signal variable (read when present, never required).
    layout : {"auto", "channels_first", "time_first"}
        Axis order of the 2-D signal variables; ``"auto"``: the longer axis is time.
    shaker_sensor : tuple of int
        0-based sensor collocated with each shaker (the F-16's: accelerometer 0).
    """

    force: str = "Force"
    accel: str = "Acceleration"
    fs_var: str = "Fs"
    fs: float | None = None
    reference: str = "Voltage"
    layout: str = "auto"
    shaker_sensor: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise OptionError(f"mat layout {self.layout!r} is not one of {', '.join(LAYOUTS)}")
        if self.fs is not None and not (np.isfinite(self.fs) and self.fs > 0):
            raise OptionError(f"sampling frequency {self.fs} Hz must be positive")


def read_mat_arrays(path: Path, variables: MatVariables | None = None) -> dict[str, np.ndarray]:
    """The physical-record arrays of a ``.mat`` file.

    Parameters
    ----------
    path : Path
        The file (v4, v5/v7 or v7.3).
    variables : MatVariables, optional
        Names and layout; default: the F-16 benchmark's.

    Returns
    -------
    dict
        ``t`` (N,) s from 0, ``force`` (N, S) N, ``accel`` (N, n_sensors) m/s²,
        ``shaker_sensor`` (S,) and, when the file has it, ``reference`` (N, n_ref).

    Raises
    ------
    RecordError
        One line naming the file and what is missing (a variable, the sampling rate).
    MissingDependencyError
        A v7.3 file without h5py installed (the extra ``nlrdm[mat73]``).
    """
    names = MatVariables() if variables is None else variables
    content = _load(path)
    force = _signal(content, names.force, "force", names.layout, path)
    accel = _signal(content, names.accel, "acceleration", names.layout, path)
    if force.shape[0] != accel.shape[0]:
        raise RecordError(f"{path}: '{names.force}' has {force.shape[0]} samples, "
                          f"'{names.accel}' {accel.shape[0]}")
    arrays = {"t": np.arange(force.shape[0]) / _rate(content, names, path), "force": force,
              "accel": accel, "shaker_sensor": np.asarray(names.shaker_sensor, dtype=int)}
    if names.reference in content:
        arrays["reference"] = _signal(content, names.reference, "reference", names.layout, path)
    return arrays


def _load(path: Path) -> dict[str, np.ndarray]:
    """Every numeric variable, in MATLAB's (row, column) order."""
    with open(path, "rb") as handle:
        header = handle.read(len(_V73_MAGIC))
    if header == _V73_MAGIC:
        return _load_hdf5(path)
    try:
        raw = scipy.io.loadmat(path)
    except NotImplementedError:       # scipy's answer to a v7.3 file
        return _load_hdf5(path)
    except (MatReadError, ValueError, OSError, TypeError) as err:
        raise RecordError(f"{path}: not a readable .mat file ({_first_line(err)})") from None
    return {key: value for key, value in raw.items()
            if not key.startswith("__") and isinstance(value, np.ndarray)
            and value.dtype.kind in "fiu"}


def _load_hdf5(path: Path) -> dict[str, np.ndarray]:
    """v7.3 variables; h5py gives MATLAB's column-major arrays transposed: transpose back."""
    try:
        import h5py
    except ImportError:
        raise MissingDependencyError(f"{path}: reading a v7.3 (HDF5) .mat file", "h5py",
                                     "mat73") from None
    try:
        with h5py.File(path, "r") as handle:
            return {name: np.asarray(item[()]).T for name, item in handle.items()
                    if isinstance(item, h5py.Dataset) and item.dtype.kind in "fiu"}
    except OSError as err:
        raise RecordError(f"{path}: not a readable v7.3 .mat file ({_first_line(err)})") from None


def _signal(content: dict, name: str, what: str, layout: str, path: Path) -> np.ndarray:
    """Variable ``name`` as (N, channels) float64."""
    if name not in content:
        have = ", ".join(sorted(content)) or "none"
        raise RecordError(f"{path}: no {what} variable '{name}' (numeric variables: {have}); "
                          "name it with the mat options")
    x = np.asarray(content[name], dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise RecordError(f"{path}: '{name}' has shape {x.shape}, expected 2-D (channels, N)")
    first = x.shape[0] < x.shape[1] if layout == "auto" else layout == "channels_first"
    return np.ascontiguousarray(x.T if first else x)


def _rate(content: dict, names: MatVariables, path: Path) -> float:
    """Sampling frequency (Hz): the option, else the file's variable."""
    if names.fs is not None:
        return float(names.fs)
    if names.fs_var not in content:
        raise RecordError(f"{path}: no sampling frequency (no variable '{names.fs_var}'); "
                          "give it (--fs)")
    values = np.asarray(content[names.fs_var], dtype=float).ravel()
    if values.size != 1 or not np.isfinite(values[0]) or values[0] <= 0:
        raise RecordError(f"{path}: '{names.fs_var}' is not one positive sampling frequency "
                          f"({values[:3].tolist()})")
    return float(values[0])


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__
