"""Which excitation a record carries, and the FRF estimator that fits it.

- periodic (a multisine: a period divides the record and repeats) -> period-averaged FRF at the
  excited lines (:mod:`nlrdm.linear.multisine`); several records are realizations at one level:
  their BLA, with the stochastic nonlinear distortion separated from the noise;
- sweep (the instantaneous frequency follows a line) -> whole-record DFT ratio
  (:mod:`nlrdm.linear.sweep`), its validity checked;
- burst random (the force has stopped before the end) -> H1 with one rectangular segment per
  record (leakage free once the response has decayed);
- continuous random (anything else) -> H1 on Hann-windowed, half-overlapping segments (Welch),
  never one whole-record segment.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from nlrdm.errors import OptionError, RecordError
from nlrdm.linear.frf import FRF, TimeRecord, h1_frf, reference_signal
from nlrdm.linear.multisine import bla_from_realizations, find_period, multisine_frf
from nlrdm.linear.sweep import SweepFRF, sweep_frf, sweep_profile, sweep_rate_check

KINDS = ("periodic", "sweep", "burst", "random")
BURST_TAIL = 0.1
"""A burst: the force's RMS over this final fraction of the record is under 1 % of its peak."""
WELCH_SEGMENTS = 4
"""Continuous random: segment length = the power of 2 at most 1/WELCH_SEGMENTS of the record
(with 50 % overlap, about 2 WELCH_SEGMENTS - 1 averages)."""
FORCE_FLOOR = 1e-3
"""A line is excited when its force power exceeds this fraction of the peak."""


@dataclass(frozen=True)
class FRFEstimate:
    """An FRF and how it was obtained.

    Attributes
    ----------
    frf : FRF
    excitation : str
        One of ``KINDS``.
    estimator : str
        What was computed, in words (the command line prints it).
    excited_hz : (float, float)
        The measured band: first to last excited line (sweep: cut where the record's end
        contaminates the FRF). The default analysis band, with no inward margin.
    details : dict
        JSON-ready facts of the estimate (period, noise level, sweep rate, end at rest, ...).
    sweep : SweepFRF, optional
        The sweep estimate, for the per-mode rate check.
    """

    frf: FRF
    excitation: str
    estimator: str
    excited_hz: tuple[float, float]
    details: dict = field(default_factory=dict)
    sweep: SweepFRF | None = None

    def report(self, freq_hz: np.ndarray, zeta: np.ndarray) -> dict:
        """JSON-ready description, with the sweep-rate check of the modes found (n,) when a sweep."""
        out = {"excitation": self.excitation, "frf_estimator": self.estimator,
               "excited_hz": list(self.excited_hz), **self.details}
        if self.sweep is not None:
            check = sweep_rate_check(freq_hz, zeta, self.sweep.profile.rate_hz_s)
            out["sweep_rate_check"] = [
                {"frequency_hz": float(f), "eta": float(e), "n_tau": float(n),
                 "quasi_stationary": bool(q)}
                for f, e, n, q in zip(freq_hz, check.eta, check.n_tau, check.quasi_stationary,
                                      strict=True)]
        return out


def excitation_kind(record: TimeRecord) -> str:
    """``"periodic"``, ``"sweep"``, ``"burst"`` or ``"random"`` (module docstring)."""
    force = np.asarray(record.force, dtype=float)
    signal = reference_signal(record)
    if force.shape[1] == 1 and find_period(signal) is not None:
        return "periodic"
    if force.shape[1] == 1 and _is_sweep(signal, 1.0 / float(record.t[1] - record.t[0])):
        return "sweep"
    tail = force[-max(1, int(BURST_TAIL * force.shape[0])):]
    if np.all(np.sqrt(np.mean(tail**2, axis=0)) < 0.01 * np.abs(force).max(axis=0)):
        return "burst"
    return "random"


def estimate_frf(records: Sequence[TimeRecord], nfft: int | None = None,
                 window: str | None = None) -> FRFEstimate:
    """The FRF of records of one excitation kind, by the estimator that fits it.

    Parameters
    ----------
    records : sequence of records
        ``t`` (N,), ``force`` (N, S), ``accel`` (N, n_sensors), optionally ``reference``.
    nfft, window : optional
        Force an H1 estimate with these segments (``nlrdm.linear.frf.h1_frf``), whatever the
        excitation.

    Returns
    -------
    FRFEstimate
    """
    if len(records) == 0:
        raise RecordError("no records given")
    if nfft is not None or window is not None:
        return _h1(records, "random", nfft, window or "hann")
    kinds = {excitation_kind(r) for r in records}
    if len(kinds) != 1:
        raise RecordError(f"the records mix excitations ({', '.join(sorted(kinds))}): give "
                          "records of one kind")
    kind = kinds.pop()
    if kind == "periodic":
        return _multisine(records)
    if kind == "sweep":
        return _sweep(records)
    if kind == "burst":
        return _h1(records, kind, None, "boxcar")
    n = min(len(r.t) for r in records)
    return _h1(records, kind, 2 ** int(np.floor(np.log2(n / WELCH_SEGMENTS))), "hann")


def _multisine(records: Sequence[TimeRecord]) -> FRFEstimate:
    fits = [multisine_frf(r) for r in records]
    first = fits[0]
    frf = first.frf if len(fits) == 1 else bla_from_realizations([f.frf for f in fits]).frf
    details = {"period_samples": first.period, "transient_periods": first.n_transient,
               "periods_averaged": first.frf.n_averages, "excited_lines": int(frf.freq_hz.size),
               "realizations": len(fits),
               "noise_db": [float(x) for x in first.noise_db],
               "nonlinear_distortion": _distortion_note(len(fits))}
    words = (f"multisine: {first.frf.n_averages} periods of {first.period} samples averaged "
             f"({first.n_transient} transient dropped), {frf.freq_hz.size} excited lines")
    return FRFEstimate(frf, "periodic", words, (float(frf.freq_hz[0]), float(frf.freq_hz[-1])),
                       details)


def _distortion_note(n_realizations: int) -> str:
    if n_realizations == 1:
        return ("one realization: the period scatter gives the noise only; the FRF is this "
                "realization's best linear approximation, its stochastic nonlinear distortion "
                "cannot be separated (needs 2+ realizations at the level); compare levels with "
                "nlrdm.linear.multisine.bla_level_change")
    return (f"{n_realizations} realizations: FRF is their BLA; var_H holds noise plus the "
            "stochastic nonlinear distortion")


def _sweep(records: Sequence[TimeRecord]) -> FRFEstimate:
    if len(records) != 1:
        raise OptionError(f"{len(records)} sweep records: give one sweep record at a time")
    s = sweep_frf(records[0])
    p = s.profile
    details = {"sweep_rate_hz_s": p.rate_hz_s, "sweep_from_hz": p.f_start_hz,
               "sweep_to_hz": p.f_stop_hz, "end_at_rest": s.end_at_rest,
               "valid_from_hz": s.valid_from_hz}
    words = (f"sine sweep {p.f_start_hz:.2f} -> {p.f_stop_hz:.2f} Hz at {p.rate_hz_s:+.4f} Hz/s: "
             f"whole-record DFT ratio; end {'at rest' if s.end_at_rest else 'NOT at rest'}, "
             f"valid from {s.valid_from_hz:.2f} Hz")
    return FRFEstimate(s.frf, "sweep", words, s.swept_band, details, s)


def _h1(records: Sequence[TimeRecord], kind: str, nfft: int | None, window: str) -> FRFEstimate:
    frf = h1_frf(records, nfft=nfft, window=window, overlap=0.0 if window == "boxcar" else 0.5)
    seg = "one segment per record" if nfft is None else f"{nfft}-sample segments, 50 % overlap"
    words = f"{kind} excitation: H1, {window} window, {seg}, {frf.n_averages} averages"
    return FRFEstimate(frf, kind, words, excited_band(frf),
                       {"averages": frf.n_averages, "window": window})


def excited_band(frf: FRF, floor: float = FORCE_FLOOR) -> tuple[float, float]:
    """The whole excited band (Hz): first to last line whose force power exceeds ``floor`` x
    its peak, with no inward margin (a mode near an edge is flagged, not cut off)."""
    excited = frf.freq_hz[frf.force_power > floor * frf.force_power.max()]
    if excited.size < 2:
        raise RecordError("the records' forces excite no band")
    return float(excited[0]), float(excited[-1])


def _is_sweep(signal: np.ndarray, fs: float) -> bool:
    try:
        return sweep_profile(signal, fs).is_linear_sweep
    except RecordError:
        return False
