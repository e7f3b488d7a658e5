"""FRF matrix estimation (H1) from multi-shaker burst-random records.

The H1 estimator ``H = G_xf G_ff^-1`` uses cross and auto spectra summed over every segment of
every record, so uncorrelated shaker signals separate the columns of the FRF matrix. A burst-random
record whose response has died out before the end of the record is leakage-free with a
rectangular window and one segment per record (the default); longer continuous records can be cut
into overlapping, windowed segments.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.signal import get_window

from nlrdm.errors import OptionError, RecordError

DEAD_CHANNEL_FLOOR = 1e-6
"""Standard deviation, relative to the channel's largest over the records, below which a channel
of one record is dead."""


class TimeRecord(Protocol):
    """What the estimator reads from a record (e.g. ``nlrdm.io.PhysicalRecord``)."""

    t: np.ndarray
    force: np.ndarray
    accel: np.ndarray


@dataclass(frozen=True)
class FRF:
    """An FRF matrix on a frequency grid.

    Attributes
    ----------
    freq_hz : ndarray, shape (F,)
        Frequency lines (Hz).
    H : ndarray, shape (F, n_sensors, S), complex
        Accelerance (m/s^2/N), sensor rows, shaker columns.
    coherence : ndarray, shape (F, n_sensors)
        Multiple coherence of each sensor with all the shaker forces (0..1).
    force_power : ndarray, shape (F,)
        Sum over shakers of the force auto spectra per segment (N^2, FFT scaling): where the
        structure was excited.
    n_averages : int
        Segments (or periods) averaged (over all records).
    var_H : ndarray, shape (F, n_sensors, S), optional
        Noise variance of ``H`` per line, when the estimator measures it (multisine: from the
        period-to-period scatter); None otherwise.
    """

    freq_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    force_power: np.ndarray
    n_averages: int
    var_H: np.ndarray | None = None

    def band(self, band_hz: tuple[float, float]) -> FRF:
        """The part of the FRF with ``band_hz[0] <= f <= band_hz[1]`` (Hz)."""
        keep = (self.freq_hz >= band_hz[0]) & (self.freq_hz <= band_hz[1])
        if keep.sum() < 2:
            raise OptionError(f"band {band_hz} Hz holds fewer than 2 frequency lines")
        return FRF(self.freq_hz[keep], self.H[keep], self.coherence[keep], self.force_power[keep],
                   self.n_averages, None if self.var_H is None else self.var_H[keep])


def reference_signal(record: TimeRecord) -> np.ndarray:
    """The record's generator signal (N,) when it has one (``reference``), else shaker 1's force.

    The generator signal is the cleanest place to find a multisine's period or a sweep's
    profile: the force drops at resonances (shaker-structure interaction).
    """
    ref = getattr(record, "reference", None)
    return np.asarray(record.force)[:, 0] if ref is None else np.asarray(ref)[:, 0]


def h1_frf(records: Sequence[TimeRecord], nfft: int | None = None, window: str = "boxcar",
           overlap: float = 0.0) -> FRF:
    """H1 FRF matrix and multiple coherence, averaged over records and segments.

    Parameters
    ----------
    records : sequence of records
        Each with ``t`` (N,) s uniform, ``force`` (N, S) N, ``accel`` (N, n_sensors) m/s^2.
        All records share the sampling interval and the channel counts.
    nfft : int, optional
        Segment length (samples). Default: the shortest record's length (one segment each).
    window : str
        ``scipy.signal.get_window`` name; ``"boxcar"`` for burst random that decays in the record.
    overlap : float
        Fraction of a segment shared by consecutive segments, 0 <= overlap < 1.

    Returns
    -------
    FRF
        ``H`` (F, n_sensors, S) accelerance, ``coherence`` (F, n_sensors); the 0 Hz line is
        dropped.
    """
    dt = _check_records(records)
    n_seg = int(nfft) if nfft is not None else min(len(r.t) for r in records)
    if not 0.0 <= overlap < 1.0:
        raise OptionError(f"overlap {overlap} must be in [0, 1)")
    w = get_window(window, n_seg, fftbins=True)
    gff, gxf, gxx, count = _accumulate_spectra(records, n_seg, w, overlap)
    if count < gff.shape[1]:
        raise RecordError(f"{count} segments for {gff.shape[1]} shakers: H1 needs at least as many")
    try:
        H = np.linalg.solve(gff.transpose(0, 2, 1), gxf.transpose(0, 2, 1)).transpose(0, 2, 1)
    except np.linalg.LinAlgError:
        raise RecordError("the shaker forces are not independent over the records (one signal "
                          "on two shakers, or a record given twice): H1 cannot separate them"
                          ) from None
    explained = np.einsum("fos,fos->fo", H, np.conj(gxf)).real
    coherence = np.clip(explained / np.maximum(gxx, np.finfo(float).tiny), 0.0, 1.0)
    freq = np.fft.rfftfreq(n_seg, dt)
    power = np.einsum("fss->f", gff).real / count
    return FRF(freq[1:], H[1:], coherence[1:], power[1:], count)


def _accumulate_spectra(records: Sequence[TimeRecord], n_seg: int, w: np.ndarray,
                        overlap: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Sums of G_ff (F, S, S), G_xf (F, n_sensors, S), G_xx (F, n_sensors) and the segment count."""
    step = max(1, int(round(n_seg * (1.0 - overlap))))
    gff = gxf = gxx = None
    count = 0
    for rec in records:
        for start in range(0, len(rec.t) - n_seg + 1, step):
            f = np.fft.rfft(w[:, None] * rec.force[start:start + n_seg], axis=0)
            x = np.fft.rfft(w[:, None] * rec.accel[start:start + n_seg], axis=0)
            seg_ff = np.einsum("fi,fj->fij", f, np.conj(f))
            seg_xf = np.einsum("fo,fj->foj", x, np.conj(f))
            seg_xx = np.abs(x) ** 2
            if gff is None:
                gff, gxf, gxx = seg_ff, seg_xf, seg_xx
            else:
                gff, gxf, gxx = gff + seg_ff, gxf + seg_xf, gxx + seg_xx
            count += 1
    if gff is None:
        raise RecordError(f"every record is shorter than the segment length {n_seg}")
    return gff, gxf, gxx, count


def _check_records(records: Sequence[TimeRecord]) -> float:
    """Sampling interval (s) shared by the records; RecordError on inconsistent records."""
    if len(records) == 0:
        raise RecordError("no records given")
    dts = []
    for k, rec in enumerate(records):
        if rec.force.ndim != 2 or rec.accel.ndim != 2:
            raise RecordError(f"record {k}: force and accel must be 2-D (N, channels)")
        if len(rec.force) != len(rec.t) or len(rec.accel) != len(rec.t):
            raise RecordError(f"record {k}: t, force, accel lengths differ")
        dts.append(float(rec.t[1] - rec.t[0]))
    if not np.allclose(dts, dts[0], rtol=1e-9):
        raise RecordError(f"records have different sampling intervals {sorted(set(dts))}")
    shapes = {(r.force.shape[1], r.accel.shape[1]) for r in records}
    if len(shapes) != 1:
        raise RecordError(f"records have different (shakers, sensors) counts {sorted(shapes)}")
    _check_distinct(records)
    for key, channel in (("force", "shaker"), ("accel", "sensor")):
        _check_alive(records, key, channel)
    return dts[0]


def _name(record: TimeRecord, k: int) -> str:
    return getattr(record, "source", f"record {k}")


def _check_distinct(records: Sequence[TimeRecord]) -> None:
    """Refuse a record given twice: averaged twice, it only pretends to more averages."""
    seen: dict[bytes, int] = {}
    for k, rec in enumerate(records):
        digest = hashlib.sha256(np.ascontiguousarray(rec.force).tobytes()
                                + np.ascontiguousarray(rec.accel).tobytes()).digest()
        if digest in seen:
            first = seen[digest]
            raise RecordError(f"{_name(rec, k)}: the same record as {_name(records[first], first)}"
                              " (given twice?): give each record once")
        seen[digest] = k


def _check_alive(records: Sequence[TimeRecord], key: str, channel: str,
                 floor: float = DEAD_CHANNEL_FLOOR) -> None:
    """Refuse a channel that is dead in one record and alive in another.

    A channel whose standard deviation is below `floor` times its largest over the records is
    dead there (a broken cable): averaged with the others, it biases the FRFs of every mode.
    """
    level = np.array([np.std(getattr(rec, key), axis=0) for rec in records])   # (K, channels)
    dead = level <= floor * level.max(axis=0)
    k, c = np.unravel_index(np.argmax(dead & ~dead.all(axis=0)), dead.shape)
    if dead[k, c] and not dead[:, c].all():
        raise RecordError(f"{_name(records[k], int(k))}: {channel} {key}[:, {c}] is dead (zero or "
                          f"constant) while the other records measure it")
