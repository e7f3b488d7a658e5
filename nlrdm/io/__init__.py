"""Files in and out: records (``.npz``, CSV, UFF 58), modal models and equations as JSON.

Every problem with a file is a :class:`~nlrdm.errors.RecordError` naming the file; every writer is
atomic.
"""

from nlrdm.io.read import kind_of, read_modal, read_physical, read_record
from nlrdm.io.write import (
    guard_output,
    json_text,
    write_json,
    write_modal,
    write_npz,
    write_physical,
    write_record,
)
from nlrdm.records import MODAL_KEYS, PHYSICAL_KEYS, ModalRecord, PhysicalRecord

__all__ = ["MODAL_KEYS", "PHYSICAL_KEYS", "ModalRecord", "PhysicalRecord", "guard_output", "json_text",
           "kind_of", "read_modal", "read_physical", "read_record", "write_json", "write_modal", "write_npz",
           "write_physical", "write_record"]
