"""Level tracking: each mode's frequency and damping across excitation levels.

Each level is analysed on its own (its own FRF and poles). Modes are then matched level to
level, from the lowest level up, to the nearest mode within ``freq_tol`` (relative) whose
shape has MAC >= ``mac_min`` with the mode's shape at the previous level where it was found;
the strongest modes choose first. A mode not found at a level is NaN there, never borrowed from
a neighbour. A mode's trend is judged from the first to the last level with a refined
estimate, against the pooled standard errors: softening / hardening (frequency down / up) and
damping up / down. The standard errors assume white fit errors; with nonlinear distortion they
are optimistic, so a change must also exceed ``MIN_FREQ_CHANGE`` in frequency.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nlrdm.errors import OptionError, RecordError
from nlrdm.linear.excitation import estimate_frf
from nlrdm.linear.frf import TimeRecord
from nlrdm.linear.poles import Poles, estimate_poles, mac_vectors

FREQ_TOL = 0.04
MAC_MIN = 0.8
SIGNIFICANT = 3.0
"""A change is significant beyond this many pooled standard errors..."""
MIN_FREQ_CHANGE = 0.002
"""...and, in frequency, beyond this relative change."""


@dataclass(frozen=True)
class Trend:
    """How one mode changes from its first to its last level found.

    Attributes
    ----------
    d_freq_rel, d_zeta_rel : float
        Relative change of frequency and damping (NaN: found at fewer than 2 levels).
    z_freq, z_zeta : float
        The changes over their pooled standard errors.
    verdict : str
        e.g. "softening 4.1 %, damping up 80 %", or "linear within noise".
    """

    d_freq_rel: float
    d_zeta_rel: float
    z_freq: float
    z_zeta: float
    verdict: str


@dataclass(frozen=True)
class Tracks:
    """Modes followed across levels.

    Attributes
    ----------
    level : ndarray, shape (L,)
        Excitation level of each column (force, N).
    freq_hz, zeta, freq_std_hz, zeta_std : ndarray, shape (n, L)
        NaN where the mode was not found at a level.
    flags : tuple of tuple of tuple of str
        ``flags[r][k]``: mode r's flags at level k.
    """

    level: np.ndarray
    freq_hz: np.ndarray
    zeta: np.ndarray
    freq_std_hz: np.ndarray
    zeta_std: np.ndarray
    flags: tuple[tuple[tuple[str, ...], ...], ...]

    def trend(self, r: int) -> Trend:
        """First-to-last-level change of mode ``r`` (0-based) and its verdict."""
        found = np.flatnonzero(np.isfinite(self.freq_hz[r]) & np.isfinite(self.freq_std_hz[r]))
        if found.size < 2:
            return Trend(np.nan, np.nan, np.nan, np.nan, "found at fewer than 2 levels")
        a, b = found[0], found[-1]
        f, z = self.freq_hz[r], self.zeta[r]
        df, dz = (f[b] - f[a]) / f[a], (z[b] - z[a]) / z[a]
        zf = (f[b] - f[a]) / max(np.hypot(self.freq_std_hz[r, a], self.freq_std_hz[r, b]), 1e-300)
        zz = (z[b] - z[a]) / max(np.hypot(self.zeta_std[r, a], self.zeta_std[r, b]), 1e-300)
        words = []
        if abs(zf) > SIGNIFICANT and abs(df) > MIN_FREQ_CHANGE:
            words.append(f"{'softening' if df < 0 else 'hardening'} {100 * abs(df):.1f} %")
        if abs(zz) > SIGNIFICANT:
            words.append(f"damping {'up' if dz > 0 else 'down'} {100 * abs(dz):.0f} %")
        return Trend(float(df), float(dz), float(zf), float(zz),
                     ", ".join(words) if words else "linear within noise")

    def table(self, labels: Sequence[str] | None = None) -> str:
        """Frequency (Hz) / damping (%) per mode (rows) and level (columns), ``*`` flagged,
        then each mode's verdict."""
        labels = labels or [f"{x:.1f} N" for x in self.level]
        rows = ["mode  " + "  ".join(f"{lab:>14}" for lab in labels)]
        for r in range(self.freq_hz.shape[0]):
            cells = [("-" if np.isnan(self.freq_hz[r, k]) else
                      f"{self.freq_hz[r, k]:7.3f}/{100 * self.zeta[r, k]:5.2f}"
                      f"{'*' if self.flags[r][k] else ' '}") for k in range(self.level.size)]
            rows.append(f"{r + 1:>4}  " + "  ".join(f"{c:>14}" for c in cells))
        for r in range(self.freq_hz.shape[0]):
            rows.append(f"mode {r + 1}: {self.trend(r).verdict}")
        return "\n".join(rows)

    def to_dict(self) -> dict:
        """JSON-ready: levels, and per mode its values at every level (None: not found)."""
        def col(a: np.ndarray) -> list:
            return [None if np.isnan(x) else float(x) for x in a]
        return {"level": self.level.tolist(),
                "modes": [{"frequency_hz": col(self.freq_hz[r]), "damping_ratio": col(self.zeta[r]),
                           "frequency_std_hz": col(self.freq_std_hz[r]),
                           "damping_std": col(self.zeta_std[r]),
                           "flags": [list(f) for f in self.flags[r]],
                           "verdict": self.trend(r).verdict}
                          for r in range(self.freq_hz.shape[0])]}


def track_modes(per_level: Sequence[Poles], level: Sequence[float], freq_tol: float = FREQ_TOL,
                mac_min: float = MAC_MIN) -> Tracks:
    """Match the modes of every level to the lowest level's (module docstring).

    Parameters
    ----------
    per_level : sequence of Poles
        The modes of each level, in the order of ``level``.
    level : sequence of float, length L
        Force level of each (N), ascending.
    freq_tol, mac_min : float
        Largest relative frequency step and least shape MAC between consecutive levels found.
    """
    level = np.asarray(level, dtype=float)
    if len(per_level) != level.size or level.size == 0:
        raise OptionError(f"{len(per_level)} mode sets for {level.size} levels")
    if np.any(np.diff(level) < 0):
        raise OptionError(f"levels {level.tolist()} are not ascending")
    ref = per_level[0]
    n = ref.freq_hz.size
    out = {key: np.full((n, level.size), np.nan) for key in ("f", "z", "fs", "zs")}
    flags = [[() for _ in range(level.size)] for _ in range(n)]
    last_f, last_s = ref.freq_hz.copy(), ref.shape.copy()
    strongest_first = np.argsort(-np.abs(ref.shape).sum(axis=1))
    for k, modes in enumerate(per_level):
        used: set[int] = set()
        for r in strongest_first:
            j = _match(modes, last_f[r], last_s[r], used, freq_tol, mac_min)
            if j is None:
                continue
            used.add(j)
            out["f"][r, k], out["z"][r, k] = modes.freq_hz[j], modes.zeta[j]
            out["fs"][r, k], out["zs"][r, k] = modes.freq_std_hz[j], modes.zeta_std[j]
            flags[r][k] = modes.flags[j]
            last_f[r], last_s[r] = modes.freq_hz[j], modes.shape[j]
    return Tracks(level, out["f"], out["z"], out["fs"], out["zs"],
                  tuple(tuple(row) for row in flags))


def _match(modes: Poles, f: float, shape: np.ndarray, used: set[int], freq_tol: float,
           mac_min: float) -> int | None:
    """Index of the nearest unused mode within tolerance and consistent in shape, or None."""
    best, best_df = None, np.inf
    for j in range(modes.freq_hz.size):
        df = abs(modes.freq_hz[j] - f) / f
        if j in used or df > freq_tol or mac_vectors(modes.shape[j], shape) < mac_min:
            continue
        if df < best_df:
            best, best_df = j, df
    return best


def track_records(records: Sequence[TimeRecord],
                  band_hz: tuple[float, float] | None = None) -> Tracks:
    """Modes of every record (one level each, one shaker), tracked over the force levels.

    Parameters
    ----------
    records : sequence of records
        One record per level, all of one excitation (each analysed on its own,
        :func:`nlrdm.linear.excitation.estimate_frf`); any order.
    band_hz : (float, float), optional
        Analysis band (Hz), intersected with each record's excited band. Default: the excited
        band of each record.

    Returns
    -------
    Tracks
        Levels ascending: the force RMS (multisine, random) or its amplitude, the 99.5th
        percentile of |F| (sweep: the force drops at resonances).
    """
    if len(records) == 0:
        raise RecordError("no records to track")
    per_level, level = [], []
    for record in records:
        estimate = estimate_frf([record])
        lo, hi = estimate.excited_hz
        band = (lo, hi) if band_hz is None else (max(lo, band_hz[0]), min(hi, band_hz[1]))
        per_level.append(estimate_poles(estimate.frf, band, excited_hz=estimate.excited_hz)[0])
        level.append(force_level(record, estimate.excitation))
    order = np.argsort(level)
    return track_modes([per_level[i] for i in order], np.asarray(level)[order])


def force_level(record: TimeRecord, excitation: str) -> float:
    """Force level (N) of a one-shaker record: amplitude for a sweep, else RMS."""
    u = np.asarray(record.force, dtype=float)[:, 0]
    if excitation == "sweep":
        return float(np.percentile(np.abs(u), 99.5))
    return float(np.sqrt(np.mean((u - u.mean()) ** 2)))
