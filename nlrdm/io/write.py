"""Writing records and results: every writer is atomic (a temporary file in the same folder,
fsync, then ``os.replace``), so a reader never sees half a file; JSON text is strict (no NaN).
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from nlrdm.errors import NlrdmError, OptionError
from nlrdm.io.formats import format_csv, write_uff
from nlrdm.io.read import file_format
from nlrdm.records import (
    MODAL_OPTIONAL_KEYS,
    PHYSICAL_KEYS,
    ModalRecord,
    PhysicalRecord,
)

PathLike = str | os.PathLike



def guard_output(out: PathLike, inputs: Iterable[PathLike]) -> None:
    """Check an output path before any work: writable, not an input, nothing but a file there.

    Raises
    ------
    OptionError
        If `out` is any of `inputs` (however it is spelled), exists as anything but a regular
        file (a symbolic link, a folder, a device), or its folder is missing or not writable.
    """
    out = Path(out)
    _not_an_input(out, inputs)
    _check_replaceable(out)
    _check_folder(out, out.parent)


def plan_outputs(folder: PathLike, names: Sequence[str], inputs: Iterable[PathLike]) -> list[Path]:
    """Check the files `names` of an output folder (:func:`guard_output` each); their paths.

    The folder need not exist yet (:func:`staged_folder` creates it): its nearest existing
    ancestor must be a writable folder.
    """
    folder = Path(folder)
    inputs = list(inputs)
    _not_an_input(folder, inputs)
    _check_folder(folder, _nearest_existing(folder))
    targets = [folder / name for name in names]
    for target in targets:
        _not_an_input(target, inputs)
        _check_replaceable(target)
    return targets


def _not_an_input(out: Path, inputs: Iterable[PathLike]) -> None:
    """Refuse `out` if it is one of `inputs`, however either is spelled (links followed)."""
    for given in inputs:
        given = Path(given)
        same = (os.path.samefile(out, given) if out.exists() and given.exists()
                else out.resolve() == given.resolve())
        if same:
            raise OptionError(f"output {out} is the input {given}: refusing to overwrite it")


@contextmanager
def staged_folder(folder: PathLike, names: Sequence[str],
                  inputs: Iterable[PathLike] = ()) -> Iterator[Path]:
    """Yield an empty folder to write the files `names` into; they land in `folder` as a set.

    On success every file written replaces its namesake in `folder` (created if missing); if
    anything fails before, none of them is left anywhere. The staging folder is a hidden one on
    the same file system, so the moves are renames.

    Raises
    ------
    OptionError
        As :func:`plan_outputs`, or if a file other than `names` was written.
    """
    folder = Path(folder)
    plan_outputs(folder, names, inputs)
    try:
        stage = Path(tempfile.mkdtemp(prefix=".nlrdm-", suffix=".tmp",
                                      dir=_nearest_existing(folder)))
    except OSError as err:
        raise OptionError(f"{folder}: cannot write ({err.strerror})") from None
    try:
        try:
            yield stage
        except OSError as err:  # a figure that cannot be drawn or saved: none of them lands
            raise NlrdmError(f"{folder}: cannot write ({err.strerror or err})") from None
        written = sorted(stage.iterdir())
        unplanned = [path.name for path in written if path.name not in names]
        if unplanned:
            raise OptionError(f"{folder}: {unplanned[0]!r} was not planned as an output")
        folder.mkdir(parents=True, exist_ok=True)
        for path in written:
            _commit(path, folder / path.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _nearest_existing(path: Path) -> Path:
    while not os.path.lexists(path) and path != path.parent:
        path = path.parent
    return path


def _check_folder(out: Path, folder: Path) -> None:
    if not folder.is_dir():
        missing = "is not a folder" if os.path.lexists(folder) else "does not exist"
        raise OptionError(f"{out}: folder '{folder}' {missing}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OptionError(f"{out}: folder '{folder}' is not writable")


_ENTRY_KINDS = ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a directory"),
                (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                (stat.S_ISFIFO, "a named pipe"), (stat.S_ISSOCK, "a socket"))


def _check_replaceable(path: Path) -> None:
    """Refuse a path where something other than a regular file exists (checked, not followed)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as err:
        raise OptionError(f"{path}: cannot check the output ({err.strerror})") from None
    if not stat.S_ISREG(mode):
        kind = next((name for test, name in _ENTRY_KINDS if test(mode)), "not a regular file")
        raise OptionError(f"{path}: exists and is {kind}: refusing to replace it")


@contextmanager
def _atomic(path: PathLike, inputs: Iterable[PathLike]) -> Iterator[Path]:
    """Yield a temporary path next to `path`; on success fsync it and rename it onto `path`."""
    target = Path(path)
    guard_output(target, inputs)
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
    _check_replaceable(target)  # again: the work took time, and a link may have appeared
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


def json_text(obj: Any, source: str = "JSON") -> str:
    """`obj` as indented JSON text; numpy arrays and scalars become lists and numbers.

    The one serialiser of nlrdm: files (:func:`write_json`) and ``--json`` output use it.

    Parameters
    ----------
    obj : Any
        Dicts, lists, strings, numbers, None, numpy arrays and scalars.
    source : str
        Where the text goes (file name), used in the message.

    Raises
    ------
    NlrdmError
        If `obj` holds NaN or infinity (JSON has no such numbers; a result never should).
    """
    try:
        return json.dumps(obj, indent=2, allow_nan=False, default=_jsonable)
    except ValueError:
        raise NlrdmError(f"{source}: refusing to write NaN or infinity to JSON") from None


def write_json(path: PathLike, obj: Any, *, inputs: Iterable[PathLike] = ()) -> None:
    """Write `obj` as indented JSON (:func:`json_text`) atomically.

    Raises
    ------
    NlrdmError
        If `obj` holds NaN or infinity; nothing is written then.
    """
    write_text(path, json_text(obj, str(path)) + "\n", inputs=inputs)


def write_text(path: PathLike, text: str, *, inputs: Iterable[PathLike] = ()) -> None:
    """Write `text` (UTF-8) atomically: the file is whole or untouched."""
    with _atomic(path, inputs) as temporary:
        temporary.write_text(text, encoding="utf-8")


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")




def write_physical(path: PathLike, record: PhysicalRecord, *,
                   inputs: Iterable[PathLike] = ()) -> None:
    """Write a physical record atomically as ``.npz``, ``.csv``/``.txt`` or ``.uff``/``.unv``."""
    kind = file_format(Path(path))
    if kind == "npz":
        write_npz(path, inputs=inputs, **{key: getattr(record, key) for key in PHYSICAL_KEYS})
        return
    with _atomic(path, inputs) as temporary:
        if kind == "csv":
            text = format_csv({"t": record.t, "force": record.force,
                                       "accel": record.accel},
                                      {"shaker_sensor": record.shaker_sensor},
                                      "nlrdm physical record")
            temporary.write_text(text, encoding="utf-8")
        else:
            write_uff(temporary, record.t, record.force, record.accel,
                              record.shaker_sensor)


def write_modal(path: PathLike, record: ModalRecord, *, inputs: Iterable[PathLike] = ()) -> None:
    """Write a modal record atomically as ``.npz`` or ``.csv``/``.txt`` (disp, vel if present)."""
    kind = file_format(Path(path))
    arrays = {key: getattr(record, key) for key in ("t", "force", "accel", *MODAL_OPTIONAL_KEYS)
              if getattr(record, key) is not None}
    if kind == "npz":
        write_npz(path, inputs=inputs, mass=record.mass, mode=np.int64(record.mode), **arrays)
    elif kind == "csv":
        write_text(path, format_csv(arrays, {"mass": record.mass, "mode": record.mode},
                                    "nlrdm modal record"), inputs=inputs)
    else:
        raise OptionError(f"{path}: UFF files hold physical records only")


def write_record(path: PathLike, record: PhysicalRecord | ModalRecord, *,
                 inputs: Iterable[PathLike] = ()) -> None:
    """Write either kind of record atomically (format from the suffix)."""
    if isinstance(record, PhysicalRecord):
        write_physical(path, record, inputs=inputs)
    else:
        write_modal(path, record, inputs=inputs)
