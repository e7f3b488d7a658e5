"""Reading and writing records and results: the boundary where files enter and leave nlrdm.

Formats, chosen by the file suffix: ``.npz`` with exactly the keys of DESIGN.md; ``.csv`` /
``.txt`` with a header (convention in :mod:`nlrdm.io.formats`); ``.uff`` / ``.unv`` UFF 58 time
series and ``.mat`` MATLAB files (:mod:`nlrdm.io.mat`; physical records only). What makes a
record valid is :mod:`nlrdm.records`'; its :class:`PhysicalRecord` and :class:`ModalRecord` are
re-exported here. Every problem with a file is a :class:`~nlrdm.errors.RecordError` naming the
file. Every writer is atomic: a temporary
file in the same folder, fsync, then ``os.replace``; a reader never sees half a file.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nlrdm.errors import OptionError, RecordError
from nlrdm.io.budget import (
    MAX_INTEGER_DIGITS,
    MAX_JSON_BYTES,
    MAX_JSON_DEPTH,
    MAX_RECORD_BYTES,
    MAX_TEXT_BYTES,
    check_size,
    quoted,
)
from nlrdm.io.formats import read_csv, read_uff
from nlrdm.io.mat import MatVariables, read_mat_arrays
from nlrdm.io.npz import read_npz
from nlrdm.records import (
    MODAL_KEYS,
    MODAL_OPTIONAL_KEYS,
    PHYSICAL_KEYS,
    ModalRecord,
    PhysicalRecord,
    regular_time,
)

__all__ = ["ModalRecord", "PhysicalRecord", "file_format", "kind_of", "read_json", "read_modal",
           "read_physical", "read_record"]

PathLike = str | os.PathLike


# ---------------------------------------------------------------------------- JSON


def read_json(path: PathLike) -> Any:
    """Read a JSON file (modal model, modal equation) within the budgets of :mod:`nlrdm.io.budget`.

    Parameters
    ----------
    path : str or PathLike
        The file.

    Returns
    -------
    Any
        The parsed value: numbers are finite floats and integers of at most MAX_INTEGER_DIGITS
        digits.

    Raises
    ------
    RecordError
        Naming the file: missing, larger than MAX_JSON_BYTES, not UTF-8, nested deeper than
        MAX_JSON_DEPTH, not JSON, or holding ``NaN``, ``Infinity``, an overflowing number or an
        integer of too many digits.
    """
    path = Path(path)
    _check_file(path, "JSON file")
    check_size(path, MAX_JSON_BYTES)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as err:
        raise RecordError(f"{path}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise RecordError(f"{path}: not a JSON file (not UTF-8 at byte {err.start})") from None
    depth = _json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise RecordError(f"{path}: JSON nested {depth} deep, more than {MAX_JSON_DEPTH}")
    try:
        return json.loads(text, parse_int=lambda word: _json_integer(word, path),
                          parse_float=lambda word: _json_float(word, path),
                          parse_constant=lambda word: _json_float(word, path))
    except json.JSONDecodeError as err:
        raise RecordError(f"{path}: not a JSON file ({err.msg} at line {err.lineno} column "
                          f"{err.colno})") from None


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def _json_depth(text: str) -> int:
    """Deepest nesting of arrays and objects in JSON text (brackets inside strings ignored)."""
    brackets = np.frombuffer(_JSON_STRING.sub("", text).encode(), dtype=np.uint8)
    step = np.isin(brackets, (ord("["), ord("{"))).astype(np.int64)
    step -= np.isin(brackets, (ord("]"), ord("}")))
    return int(np.cumsum(step).max(initial=0))


def _json_integer(word: str, path: Path) -> int:
    if len(word.lstrip("-")) > MAX_INTEGER_DIGITS:
        raise RecordError(f"{path}: an integer of {len(word.lstrip('-'))} digits, more than "
                          f"{MAX_INTEGER_DIGITS}")
    return int(word)


def _json_float(word: str, path: Path) -> float:
    value = float(word)
    if not np.isfinite(value):
        raise RecordError(f"{path}: the number {quoted(word)} is not a finite float64")
    return value


# ---------------------------------------------------------------------------- records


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
    if "shaker_sensor" in keys or file_format(path) in ("csv", "uff", "mat"):
        return "physical"
    raise RecordError(f"{path}: neither a physical record ('shaker_sensor') nor a modal one "
                      f"('mass', 'mode'); keys {sorted(keys)}")


def read_record(path: PathLike, *, kind: str | None = None,
                shaker_sensor: Sequence[int] | None = None,
                mass: Sequence[float] | None = None,
                mode: int | None = None,
                mat: MatVariables | None = None) -> PhysicalRecord | ModalRecord:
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
    mat : MatVariables, optional
        Which variables of a ``.mat`` file are force, acceleration, sampling rate and generator
        reference (default: the F-16 benchmark's ``Force``, ``Acceleration``, ``Fs``,
        ``Voltage``).
    """
    if kind not in (None, "physical", "modal"):
        raise OptionError(f"record kind {kind!r} is not 'physical' or 'modal'")
    modal_options = mass is not None or mode is not None
    if modal_options and shaker_sensor is not None:
        raise OptionError("give 'shaker_sensor' (physical record) or 'mass'/'mode' (modal "
                          "record), not both")
    path = Path(path)
    arrays = _raw_arrays(path, collocate=shaker_sensor is None, mat=mat)
    found = _kind(arrays, path)
    says_nothing = file_format(path) == "csv" and not set(arrays) & {"shaker_sensor", "mass", "mode",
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
        ``.uff``/``.unv`` (conventions in :mod:`nlrdm.io.formats`).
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
        (convention in :mod:`nlrdm.io.formats`).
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
    if file_format(path) == "uff":
        raise RecordError(f"{path}: UFF files hold physical records only")
    return _modal(_raw_arrays(path, collocate=False), path, mass, mode)


def _physical(arrays: dict[str, Any], path: Path,
              shaker_sensor: Sequence[int] | None) -> PhysicalRecord:
    if shaker_sensor is not None:
        arrays["shaker_sensor"] = np.asarray(shaker_sensor)
    _exact_keys(arrays, PHYSICAL_KEYS, ("reference",) if file_format(path) == "mat" else (), path)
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


def file_format(path: Path) -> str:
    suffix = path.suffix.lower()
    known = {".npz": "npz", ".csv": "csv", ".txt": "csv", ".uff": "uff", ".unv": "uff",
             ".mat": "mat"}
    if suffix not in known:
        raise RecordError(f"{path}: unknown record format {suffix!r} (use .npz, .csv, .txt, "
                          ".uff, .unv or .mat)")
    return known[suffix]


def _check_file(path: Path, what: str = "record file") -> None:
    if path.is_dir():
        raise RecordError(f"{path}: is a directory, not a {what}")
    if not path.is_file():
        raise RecordError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise RecordError(f"{path}: empty file")


def _raw_arrays(path: Path, collocate: bool, mat: MatVariables | None = None) -> dict[str, Any]:
    kind = file_format(path)
    _check_file(path)
    try:
        if kind == "npz":
            return read_npz(path)
        if kind == "mat":
            check_size(path, MAX_RECORD_BYTES)
            return read_mat_arrays(path, mat)
        if kind != "npz":
            check_size(path, MAX_TEXT_BYTES)
        if kind == "csv":
            arrays = read_csv(path, str(path))
        else:
            arrays = read_uff(path, str(path), collocate=collocate)
    except OSError as err:
        raise RecordError(f"{path}: cannot read ({err.strerror})") from None
    arrays["t"] = regular_time(arrays["t"], str(path))
    return arrays
