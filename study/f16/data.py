"""The F-16 benchmark's files: where they are, which level is which, and one level as a record.

The benchmark (Noël and Schoukens, 2017) ships one ``.mat`` file per excitation and level with
``Force`` (1, N) in N, ``Acceleration`` (3, N) in m/s² and ``Fs`` = 400 Hz. The reader here is
deliberately small and isolated (:func:`load_level` is the only place that opens a file) so that
it can be swapped for a general ``.mat`` reader in :mod:`nlrdm.io`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import numpy as np
import scipy.io
import scipy.signal

from nlrdm.errors import OptionError, RecordError
from nlrdm.records import PhysicalRecord

Excitation = Literal["multisine", "sweep"]

DATA_ENV = "NLRDM_F16_DATA"
"""Environment variable naming the folder of the benchmark's ``.mat`` files."""
DEFAULT_DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "f16-gvt"
"""``../shared/data/f16-gvt`` relative to the project's root."""
ESTIMATION_LEVELS = (3, 5, 7)
TEST_LEVELS = (2, 4, 6)
"""The benchmark's split: estimate on levels 3, 5, 7; test on 2, 4, 6 (the ``_Validation`` files)."""
LEVELS = range(1, 8)
MULTISINE_PERIOD = 8192
"""Samples per multisine period; the first of the nine periods holds the transient and is dropped."""
SHAKER_SENSOR = (0,)
"""Accelerometer 1 sits at the excitation point (the driving point)."""
_PREFIX = {"multisine": "F16Data_FullMSine", "sweep": "F16Data_SineSw"}


def find_data(data: str | os.PathLike | None = None) -> Path:
    """The folder of the benchmark's files: `data`, else ``$NLRDM_F16_DATA``, else the default.

    Parameters
    ----------
    data : str or path-like, optional
        Folder given by the user (``--data DIR``); it wins over the environment.

    Returns
    -------
    Path
        An existing folder (its files are checked when a level is loaded).

    Raises
    ------
    RecordError
        If the chosen folder does not exist.
    """
    chosen = data if data is not None else os.environ.get(DATA_ENV) or DEFAULT_DATA
    folder = Path(chosen).resolve()
    if not folder.is_dir():
        raise RecordError(f"F-16 data folder {folder} not found: get the .mat files from the F-16 "
                          "GVT benchmark (nonlinearbenchmark.org) and pass --data DIR or set "
                          f"{DATA_ENV}")
    return folder


def level_file(excitation: Excitation, level: int) -> str:
    """The benchmark's file name of one excitation at one level (2, 4, 6 carry ``_Validation``).

    Examples
    --------
    >>> level_file("sweep", 4)
    'F16Data_SineSw_Level4_Validation.mat'
    """
    if excitation not in _PREFIX:
        raise OptionError(f"excitation {excitation!r} is not one of {sorted(_PREFIX)}")
    if level not in LEVELS:
        raise OptionError(f"level {level} is outside {LEVELS.start}..{LEVELS.stop - 1}")
    suffix = "_Validation" if level in TEST_LEVELS else ""
    return f"{_PREFIX[excitation]}_Level{level}{suffix}.mat"


def load_level(folder: str | os.PathLike, excitation: Excitation, level: int) -> PhysicalRecord:
    """One level of one excitation as a physical record (multisine: first period dropped).

    Parameters
    ----------
    folder : str or path-like
        Folder of the benchmark's files (see :func:`find_data`).
    excitation : {"multisine", "sweep"}
    level : int
        1..7.

    Returns
    -------
    PhysicalRecord
        ``t`` (N,) s from 0, ``force`` (N, 1) N, ``accel`` (N, 3) m/s², ``shaker_sensor`` [0].

    Raises
    ------
    RecordError
        If the file is missing or lacks ``Force``, ``Acceleration`` or ``Fs``.
    """
    path = Path(folder) / level_file(excitation, level)
    if not path.is_file():
        raise RecordError(f"{path}: no such F-16 benchmark file")
    arrays = scipy.io.loadmat(path)
    missing = [key for key in ("Force", "Acceleration", "Fs") if key not in arrays]
    if missing:
        raise RecordError(f"{path}: no {missing[0]!r} in the file")
    start = MULTISINE_PERIOD if excitation == "multisine" else 0
    force = np.asarray(arrays["Force"], dtype=np.float64).T[start:]
    accel = np.asarray(arrays["Acceleration"], dtype=np.float64).T[start:]
    t = np.arange(force.shape[0]) / float(np.ravel(arrays["Fs"])[0])
    return PhysicalRecord(t=t, force=force, accel=accel, shaker_sensor=np.array(SHAKER_SENSOR),
                          source=path.name)


def decimate(record: PhysicalRecord, factor: int) -> PhysicalRecord:
    """The record at a rate `factor` times lower (:func:`scipy.signal.decimate`, zero phase).

    Force and accelerations go through the same anti-aliasing filter (order-8 Chebyshev I, run
    forward and backward), so an input-output model of the decimated record sees an unchanged
    linear path below the new Nyquist frequency.

    Parameters
    ----------
    record : PhysicalRecord
    factor : int
        Decimation factor, >= 1 (1 returns `record`).

    Returns
    -------
    PhysicalRecord
        Same channels, time step ``factor * record.dt``.
    """
    if factor < 1:
        raise OptionError(f"decimation factor {factor} must be >= 1")
    if factor == 1:
        return record
    force, accel = (scipy.signal.decimate(x, factor, axis=0) for x in (record.force, record.accel))
    t = record.t[0] + factor * record.dt * np.arange(force.shape[0])
    return PhysicalRecord(t=t, force=force, accel=accel, shaker_sensor=record.shaker_sensor,
                          source=f"{record.source} (decimated {factor}x)")
