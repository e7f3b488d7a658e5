"""What one input file may hold: sizes and depths every reader checks before it parses.

A file beyond a budget is refused by name before its contents are parsed or decompressed, so a
malformed or hostile file costs neither a traceback (Python's recursion and integer-digit
limits) nor the memory it would inflate to.
"""

from __future__ import annotations

from pathlib import Path

from nlrdm.errors import RecordError

MAX_JSON_BYTES = 64 * 2**20
"""Largest JSON file (a modal model or an equation is a few kB)."""
MAX_JSON_DEPTH = 32
"""Deepest nesting of JSON arrays and objects (nlrdm's own files nest four deep)."""
MAX_INTEGER_DIGITS = 40
"""Most digits of an integer in a JSON or text file (a 128-bit seed has 39)."""
MAX_TEXT_BYTES = 512 * 2**20
"""Largest CSV or UFF file."""
MAX_RECORD_BYTES = 2 * 2**30
"""Largest total of the arrays of one ``.npz`` record, decompressed."""
MAX_NPY_HEADER = 10_000
"""Longest ``.npy`` header of an array in an ``.npz`` record (numpy's own default limit)."""
MAX_MESSAGE_VALUE = 60
"""Longest quotation of a file's text in a message (a message stays one short line)."""


def check_size(path: Path, limit: int) -> None:
    """Refuse a file larger than `limit` bytes, naming it."""
    size = path.stat().st_size
    if size > limit:
        raise RecordError(f"{path}: {_mib(size)} is more than the {_mib(limit)} such a file may "
                          "hold")


def quoted(text: str) -> str:
    """`text` as a message quotes it: repr, cut to MAX_MESSAGE_VALUE characters."""
    shown = repr(text)
    if len(shown) <= MAX_MESSAGE_VALUE:
        return shown
    return f"{shown[:MAX_MESSAGE_VALUE - 3]}... ({len(text)} characters)"


def _mib(size: int) -> str:
    return f"{size / 2**20:.4g} MiB"
