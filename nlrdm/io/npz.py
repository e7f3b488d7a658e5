"""Reading ``.npz`` records within a budget: every header is checked before anything inflates.

An ``.npz`` file is a zip archive of ``.npy`` members. :func:`read_npz` reads the zip's central
directory first: each member must be a record key (DESIGN.md), stored or deflated, unencrypted,
and the members' announced sizes must total at most ``MAX_RECORD_BYTES``. Then each member's
``.npy`` header (a few hundred bytes) must announce a real or integer array of at most two
dimensions whose size matches the member's. Only then is anything decompressed, and zipfile
stops a member at its announced size, so a decompression bomb costs no more memory than the
record it claims to be.
"""

from __future__ import annotations

import math
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np

import nlrdm.io.budget as budget
from nlrdm.errors import RecordError
from nlrdm.records import MODAL_KEYS, MODAL_OPTIONAL_KEYS, PHYSICAL_KEYS

RECORD_KEYS = tuple(dict.fromkeys((*PHYSICAL_KEYS, *MODAL_KEYS, *MODAL_OPTIONAL_KEYS)))
"""Every key a record file may hold; which of them make a record is :mod:`nlrdm.io.read`'s."""
MAX_DIMENSIONS = 2

# What zipfile and numpy's header parser raise on a damaged archive (struct.error on a short
# header, RuntimeError for an encrypted member, OverflowError for absurd sizes).
_DAMAGED = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError,
            RuntimeError, OverflowError, struct.error, KeyError)
_COMPRESSIONS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` record, keyed by name (read-only; not yet checked as a record).

    Raises
    ------
    RecordError
        Naming the file: not a zip archive, damaged, a member that is not a record key or not
        a plain array, or more than ``MAX_RECORD_BYTES`` in total.
    """
    _check_signature(path)
    try:
        with zipfile.ZipFile(path) as archive:
            members = _members(archive, path)
            headers = {key: _header(archive, info, key, path) for key, info in members.items()}
            return {key: _array(archive, members[key], headers[key], key, path)
                    for key in members}
    except _DAMAGED as err:
        raise RecordError(f"{path}: not a readable .npz archive ({_reason(err)})") from None


def _check_signature(path: Path) -> None:
    with open(path, "rb") as handle:
        start = handle.read(6)
    if start.startswith(b"\x93NUMPY"):
        raise RecordError(f"{path}: a single .npy array, not an .npz archive of named arrays")
    if not start.startswith((b"PK\x03\x04", b"PK\x05\x06")):
        raise RecordError(f"{path}: not an .npz archive (no zip signature at the start)")


def _members(archive: zipfile.ZipFile, path: Path) -> dict[str, zipfile.ZipInfo]:
    """Record key -> member, from the central directory alone."""
    members: dict[str, zipfile.ZipInfo] = {}
    for info in archive.infolist():
        key = info.filename.removesuffix(".npy")
        if key not in RECORD_KEYS or not info.filename.endswith(".npy"):
            raise RecordError(f"{path}: unexpected key {budget.quoted(key)} (allowed: "
                              f"{', '.join(RECORD_KEYS)})")
        if key in members:
            raise RecordError(f"{path}: key '{key}' appears twice")
        if info.flag_bits & 0x1 or info.compress_type not in _COMPRESSIONS:
            raise RecordError(f"{path}: key '{key}' is encrypted or compressed with method "
                              f"{info.compress_type} (an .npz is stored or deflated)")
        members[key] = info
    total = sum(info.file_size for info in members.values())
    if total > budget.MAX_RECORD_BYTES:
        raise RecordError(f"{path}: its arrays inflate to {total / 2**20:.4g} MiB, more than the "
                          f"{budget.MAX_RECORD_BYTES / 2**20:.4g} MiB a record may hold")
    return members


def _header(archive: zipfile.ZipFile, info: zipfile.ZipInfo, key: str,
            path: Path) -> tuple[tuple[int, ...], bool, np.dtype, int]:
    """Shape, Fortran order, dtype and header length of a member, checked against its size."""
    with archive.open(info) as member:
        version = np.lib.format.read_magic(member)
        read = {(1, 0): np.lib.format.read_array_header_1_0,
                (2, 0): np.lib.format.read_array_header_2_0}.get(version)
        if read is None:
            raise RecordError(f"{path}: key '{key}' has .npy format version {version}")
        shape, fortran, dtype = read(member, max_header_size=budget.MAX_NPY_HEADER)
        offset = member.tell()
    if dtype.hasobject:  # any other wrong dtype is named by the record checks
        raise RecordError(f"{path}: key '{key}' cannot be read (dtype {dtype}: a record holds "
                          "numbers, never pickled objects)")
    if len(shape) > MAX_DIMENSIONS:
        raise RecordError(f"{path}: key '{key}' has {len(shape)} dimensions, at most "
                          f"{MAX_DIMENSIONS}")
    if math.prod(shape) * dtype.itemsize != info.file_size - offset:
        raise RecordError(f"{path}: key '{key}' announces shape {shape} of {dtype} but holds "
                          f"{info.file_size - offset} bytes of data")
    return shape, fortran, dtype, offset


def _array(archive: zipfile.ZipFile, info: zipfile.ZipInfo,
           header: tuple[tuple[int, ...], bool, np.dtype, int], key: str,
           path: Path) -> np.ndarray:
    shape, fortran, dtype, offset = header
    with archive.open(info) as member:
        member.read(offset)
        data = member.read(info.file_size - offset)
    if len(data) != info.file_size - offset:
        raise RecordError(f"{path}: key '{key}' is cut short")
    return np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")


def _reason(err: BaseException) -> str:
    text = str(err).strip()
    return budget.quoted(text.splitlines()[0]).strip("'\"") if text else type(err).__name__
