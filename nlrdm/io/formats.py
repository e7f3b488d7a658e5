"""Text and test-system file formats of records: CSV with a header, and UFF 58 time series.

These functions only translate between a file and the raw arrays of a record, keyed as in the
`.npz` format (``t``, ``force``, ``accel``, ``shaker_sensor`` / ``mass``, ``mode``, ``disp``,
``vel``). Checking the arrays, and the atomic writing of the file, are done by :mod:`nlrdm.io`.

CSV convention
--------------
::

    # nlrdm physical record            free comment lines start with '#'
    # shaker_sensor: 0 3               metadata line: '# key: values' (key in METADATA_KEYS)
    t,force1,force2,accel1,accel2,accel3,accel4
    0.0,0.1,-0.2,0.01,0.02,0.0,0.03
    ...

- The first line that is not a comment is the header; its first column is ``t`` (s).
- Channel columns are named ``<kind><k>`` with k = 1, 2, ... without gaps, in any order:
  force ``force<k>`` or ``f<k>`` (N); acceleration ``accel<k>`` or ``a<k>`` (m/s²); for modal
  records also displacement ``disp<k>`` or ``p<k>`` and velocity ``vel<k>`` or ``v<k>``.
  Names are case-insensitive; any other column name is refused.
- Columns are separated by commas, semicolons or tabs (detected from the header line).
- Metadata lines give what is not a time series: ``shaker_sensor`` (0-based sensor index of
  each shaker), ``mass`` (modal masses, kg) and ``mode`` (1-based appropriated mode). Values are
  separated by spaces or commas. The readers of :mod:`nlrdm.io` take the same values as options,
  which override the metadata.

UFF 58 convention (what the reader relies on)
---------------------------------------------
- Only datasets 58 with function type 1 (time response) are channels; other datasets are ignored.
- Record 9 field 1 (ordinate specific data type) tells the channel: 13 (excitation force) or
  9 (reaction force) is a force, 12 (acceleration) an acceleration; time responses of any other
  type (e.g. tachometer, displacement) are ignored.
- Channels keep the order of the file. All must share one abscissa (time, s); ordinates real.
- Record 6 fields 6-7 (response node, response direction) locate each channel. A channel along
  a negative direction (-1 .. -6) is multiplied by -1, so that every channel is expressed along
  the positive axis. A force channel is collocated with the acceleration channel of the same
  node and axis; exactly one must exist (or the reader is given ``shaker_sensor``).
- Values are taken as SI (N, m/s²); axis-unit labels are not converted.
"""

from __future__ import annotations

import io
import re
import warnings
from pathlib import Path

import numpy as np

from nlrdm.errors import MissingDependencyError, NlrdmError, RecordError
from nlrdm.io.budget import MAX_INTEGER_DIGITS, quoted

METADATA_KEYS = {"shaker_sensor": int, "mass": float, "mode": int}
_COLUMN_KINDS = {"force": "force", "f": "force", "accel": "accel", "a": "accel",
                 "disp": "disp", "p": "disp", "vel": "vel", "v": "vel"}
_COLUMN_PATTERN = re.compile(r"^([a-z]+)(\d+)$")

UFF_FORCE_TYPES = (13, 9)
UFF_ACCEL_TYPE = 12
_UFF_TIME_RESPONSE = 1


# ---------------------------------------------------------------------------- CSV


def read_csv(path: Path, source: str) -> dict[str, np.ndarray]:
    """Read a CSV record into raw arrays keyed as in `.npz` (not yet checked).

    Parameters
    ----------
    path : Path
        The CSV file (see the module docstring for the header convention).
    source : str
        Name used in error messages.

    Returns
    -------
    dict of str to ndarray
        ``t`` (N,) and ``force``, ``accel`` (and ``disp``, ``vel`` if present) (N, k), plus the
        metadata arrays found (``shaker_sensor``, ``mass``, ``mode``).
    """
    lines = _text_lines(path, source)
    metadata = _metadata(lines, source)
    body = [line for line in lines if line.strip() and not line.lstrip().startswith("#")]
    if not body:
        raise RecordError(f"{source}: no header line (expected 't,force1,...,accel1,...')")
    header, rows = body[0], body[1:]
    delimiter = _delimiter(header)
    groups = _header_groups(header, delimiter, source)
    if not rows:
        raise RecordError(f"{source}: a header but no data rows")
    table = _table(rows, delimiter, len(groups["columns"]), source)
    arrays = {"t": table[:, 0]}
    for kind, columns in groups.items():
        if kind != "columns":
            arrays[kind] = table[:, columns]
    return arrays | metadata


def format_csv(arrays: dict[str, np.ndarray], metadata: dict[str, np.ndarray], title: str) -> str:
    """Render a record as CSV text (exact float64 round trip: 17 significant digits).

    Parameters
    ----------
    arrays : dict of str to ndarray
        ``t`` (N,) then channel groups (N, k) keyed ``force``, ``accel``, ``disp``, ``vel``.
    metadata : dict of str to ndarray
        Values written as ``# key: values`` lines (keys of METADATA_KEYS).
    title : str
        First comment line.
    """
    lines = [f"# {title}"]
    for key, value in metadata.items():
        lines.append(f"# {key}: " + " ".join(repr(v) for v in np.atleast_1d(value).tolist()))
    names = ["t"]
    columns = [arrays["t"][:, None]]
    for key, group in arrays.items():
        if key != "t":
            names += [f"{key}{k + 1}" for k in range(group.shape[1])]
            columns.append(group)
    buffer = io.StringIO()
    np.savetxt(buffer, np.hstack(columns), fmt="%.17g", delimiter=",")
    return "\n".join(lines + [",".join(names)]) + "\n" + buffer.getvalue()


def _text_lines(path: Path, source: str) -> list[str]:
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise RecordError(f"{source}: not UTF-8 text (byte {err.start})") from None
    if "\x00" in text:
        raise RecordError(f"{source}: contains NUL bytes, not a CSV text file")
    return text.splitlines()


def _metadata(lines: list[str], source: str) -> dict[str, np.ndarray]:
    found = {}
    for line in lines:
        stripped = line.strip()
        if not stripped.startswith("#") or ":" not in stripped:
            continue
        key, _, value = stripped[1:].partition(":")
        key = key.strip().lower()
        if key not in METADATA_KEYS:
            continue
        if key in found:  # two values for one key contradict each other, or are one too many
            raise RecordError(f"{source}: metadata '{key}' is given twice")
        found[key] = _numbers(value, key, METADATA_KEYS[key], source)
    return found


def _numbers(text: str, key: str, kind: type, source: str) -> np.ndarray:
    words = text.replace(",", " ").split()
    if not words:
        raise RecordError(f"{source}: metadata '{key}' has no value")
    too_long = [word for word in words if kind is int and len(word) > MAX_INTEGER_DIGITS]
    try:
        if too_long:
            raise ValueError(too_long[0])
        return np.array([kind(word) for word in words])
    except ValueError:
        raise RecordError(f"{source}: metadata '{key}' is not a list of {kind.__name__}s: "
                          f"{quoted(text.strip())}") from None


def _delimiter(header: str) -> str:
    for delimiter in (",", ";", "\t"):
        if delimiter in header:
            return delimiter
    return ","


def _header_groups(header: str, delimiter: str, source: str) -> dict[str, list[int]]:
    names = [name.strip().lower() for name in header.split(delimiter)]
    if names[0] != "t":
        raise RecordError(f"{source}: the first header column must be 't', got {names[0]!r}")
    numbered: dict[str, dict[int, int]] = {}
    for column, name in enumerate(names[1:], start=1):
        match = _COLUMN_PATTERN.match(name)
        if match is None or match.group(1) not in _COLUMN_KINDS:
            raise RecordError(f"{source}: unknown column {name!r} (expected force<k>, accel<k>, "
                              "disp<k>, vel<k> or f/a/p/v<k>)")
        kind, index = _COLUMN_KINDS[match.group(1)], int(match.group(2))
        if index in numbered.setdefault(kind, {}):
            raise RecordError(f"{source}: column {kind}{index} appears twice")
        numbered[kind][index] = column
    groups = {"columns": list(range(len(names)))}
    for kind, by_index in numbered.items():
        missing = sorted(set(range(1, len(by_index) + 1)) - set(by_index))
        if missing:
            raise RecordError(f"{source}: {kind} columns must be numbered 1..{len(by_index)}: "
                              f"{kind}{missing[0]} is missing")
        groups[kind] = [by_index[k] for k in sorted(by_index)]
    return groups


def _table(rows: list[str], delimiter: str, n_columns: int, source: str) -> np.ndarray:
    try:
        table = np.loadtxt(rows, delimiter=delimiter, dtype=np.float64, ndmin=2, comments="#")
    except ValueError as err:
        reason = str(err).splitlines()[0] if str(err) else "unreadable number"
        raise RecordError(f"{source}: bad data row ({reason})") from None
    if table.shape[1] != n_columns:
        raise RecordError(f"{source}: {table.shape[1]} data columns but {n_columns} header names")
    return table


# ---------------------------------------------------------------------------- UFF 58


def read_uff(path: Path, source: str, collocate: bool = True) -> dict[str, np.ndarray]:
    """Read a physical record from the UFF 58 time series of a test system (not yet checked).

    Parameters
    ----------
    path : Path
        ``.uff`` / ``.unv`` file (see the module docstring for what is relied on).
    source : str
        Name used in error messages.
    collocate : bool
        Find ``shaker_sensor`` from the channels' nodes and directions (False when the caller
        supplies it).

    Returns
    -------
    dict of str to ndarray
        ``t`` (N,), ``force`` (N, S), ``accel`` (N, n_sensors) and, if `collocate`,
        ``shaker_sensor`` (S,).
    """
    channels = [d for d in _uff_sets(path, source) if d.get("func_type") == _UFF_TIME_RESPONSE]
    if not channels:
        raise RecordError(f"{source}: no time response (dataset 58, function type 1)")
    forces = [d for d in channels if d.get("ordinate_spec_data_type") in UFF_FORCE_TYPES]
    accels = [d for d in channels if d.get("ordinate_spec_data_type") == UFF_ACCEL_TYPE]
    if not forces or not accels:
        raise RecordError(f"{source}: {len(forces)} force channels (ordinate type 13 or 9) and "
                          f"{len(accels)} acceleration channels (type 12); both are needed")
    t = _uff_time(forces[0], source)
    arrays = {"t": t,
              "force": np.column_stack([_uff_values(d, t, source) for d in forces]),
              "accel": np.column_stack([_uff_values(d, t, source) for d in accels])}
    if collocate:
        arrays["shaker_sensor"] = _collocate(forces, accels, source)
    return arrays


def write_uff(path: Path, t: np.ndarray, force: np.ndarray, accel: np.ndarray,
              shaker_sensor: np.ndarray) -> None:
    """Write a physical record as UFF 58 ASCII time series (pyuff).

    Sensor j is node j + 1, direction +Z (3); shaker s is at the node of its sensor
    ``shaker_sensor[s]``. Data keep 12 significant digits, the start time and the time step 6
    (the E13.5 fields of record 7).

    Parameters
    ----------
    path : Path
        Output file (written in place: :mod:`nlrdm.io` passes a temporary path).
    t : ndarray, shape (N,)
        Uniform time, s.
    force : ndarray, shape (N, S)
        Shaker forces, N.
    accel : ndarray, shape (N, n_sensors)
        Accelerations, m/s².
    shaker_sensor : ndarray of int, shape (S,)
        Sensor collocated with each shaker.
    """
    sets = [_uff_set(t, force[:, s], f"force {s + 1}", int(shaker_sensor[s]) + 1, 13, "N")
            for s in range(force.shape[1])]
    sets += [_uff_set(t, accel[:, j], f"accel {j + 1}", j + 1, UFF_ACCEL_TYPE, "m/s^2")
             for j in range(accel.shape[1])]
    pyuff = _pyuff("writing UFF files")
    try:
        pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
    except Exception as err:  # pyuff raises bare Exception for every failure
        raise NlrdmError(f"{path}: pyuff could not write the UFF file ({err})") from None


def _pyuff(feature: str):
    """The optional UFF package (the ``uff`` extra), imported when a UFF file is first used."""
    try:
        import pyuff
    except ImportError:
        raise MissingDependencyError(feature, "pyuff", "uff") from None
    return pyuff


def _uff_set(t: np.ndarray, data: np.ndarray, name: str, node: int, kind: int,
             units: str) -> dict:
    return {"type": 58, "func_type": _UFF_TIME_RESPONSE, "id1": name, "rsp_node": node,
            "rsp_dir": 3, "ref_node": 0, "ref_dir": 0, "x": np.asarray(t),
            "data": np.asarray(data), "abscissa_spacing": 1, "abscissa_spec_data_type": 17,
            "abscissa_axis_units_lab": "s", "ordinate_spec_data_type": kind,
            "ordinate_axis_units_lab": units, "orddenom_spec_data_type": 0}


def _uff_sets(path: Path, source: str) -> list[dict]:
    # pyuff parses untrusted text with numpy: silence its overflow warnings, the values are
    # checked afterwards; it signals every malformed file with a bare Exception.
    pyuff = _pyuff("reading UFF files")
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            uff = pyuff.UFF(str(path))
            wanted = [i for i, kind in enumerate(uff.get_set_types()) if kind == 58]
            sets = uff.read_sets(wanted) if wanted else []
        except Exception as err:  # pyuff raises bare Exception for every malformed file
            reason = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise RecordError(f"{source}: not a readable UFF file ({reason})") from None
    if not wanted:
        raise RecordError(f"{source}: no dataset 58 (function at nodal DOF) found")
    return [sets] if isinstance(sets, dict) else list(sets)


def _uff_time(dset: dict, source: str) -> np.ndarray:
    x = np.asarray(dset.get("x"))
    if x.ndim != 1 or x.dtype.kind != "f" or x.size == 0:
        raise RecordError(f"{source}: channel {_uff_name(dset)!r} has no time axis")
    return x


def _uff_values(dset: dict, t: np.ndarray, source: str) -> np.ndarray:
    data = np.asarray(dset.get("data"))
    x = np.asarray(dset.get("x"))
    if data.dtype.kind != "f" or data.ndim != 1:
        raise RecordError(f"{source}: channel {_uff_name(dset)!r} is not a real time series "
                          f"(ordinate data type {dset.get('ord_data_type')})")
    if data.shape != t.shape or x.shape != t.shape or not np.allclose(x, t, rtol=1e-9, atol=0):
        raise RecordError(f"{source}: channel {_uff_name(dset)!r} does not share the time axis "
                          f"of the first force channel ({data.size} vs {t.size} samples)")
    return data * _uff_sign(dset)


def _uff_sign(dset: dict) -> float:
    direction = dset.get("rsp_dir")
    return -1.0 if isinstance(direction, int) and direction < 0 else 1.0


def _uff_place(dset: dict) -> tuple:
    direction = dset.get("rsp_dir")
    return dset.get("rsp_node"), abs(direction) if isinstance(direction, int) else direction


def _uff_name(dset: dict) -> str:
    return str(dset.get("id1", "?")).strip()


def _collocate(forces: list[dict], accels: list[dict], source: str) -> np.ndarray:
    """Index of the acceleration channel at the node and axis of each force channel."""
    places = [_uff_place(d) for d in accels]
    found = []
    for force in forces:
        matches = [j for j, place in enumerate(places) if place == _uff_place(force)]
        if len(matches) != 1:
            node, axis = _uff_place(force)
            raise RecordError(f"{source}: force channel {_uff_name(force)!r} (node {node}, axis "
                              f"{axis}) has {len(matches)} collocated acceleration channels, "
                              "expected 1 (or give shaker_sensor)")
        found.append(matches[0])
    return np.array(found, dtype=np.int64)
