"""Appropriated burst tests on a rig (paper sections II and VII).

A burst drives one mode through both shakers with a force pattern (normally the MMIF's) and then
lets the structure decay freely inside the record. Two signals:

* ``"sine"`` — triangular burst sine at the undamped natural frequency (Eq. 8), for modes whose
  peak response is at their linear frequency (3, 4, 5);
* ``"chirp"`` — the narrowband burst chirp of Eq. 13 from ``f_r1`` below to ``f_r2`` above the
  linear frequency, for the hardening modes 1 and 2, whose peak response under a slow upward
  sweep lies above it (Fig. 12): the response climbs the upper branch of the backbone.

Record layout: ramp up ``[0, t1]``, steady or sweeping ``[t1, t2]``, ramp down ``[t2, t3]``, then
a free decay long enough for the response to fall below 1 % of its peak (six decay time constants
``1 / (zeta omega)`` of the appropriated mode).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from nlrdm.errors import OptionError
from nlrdm.linear.appropriation import force_pattern
from nlrdm.linear.signals import apply_pattern, burst_chirp, burst_sine
from nlrdm.records import PhysicalRecord
from study.rigs.replica import ReplicaRig
from study.rigs.wing import WingRig

KINDS = ("sine", "chirp")
#: Default burst amplitude (N, shaker 1) per rig and mode: modes 1-2 clearly nonlinear (a few mm
#: of modal displacement, visible frequency shift), mode 3 mild, modes 4-5 linear.
DEFAULT_LEVELS = {"wing": {1: 2.5, 2: 3.0, 3: 10.0, 4: 1.0, 5: 3.0},
                  "replica": {1: 5.0, 2: 5.0, 3: 2.0, 4: 1.0, 5: 3.0}}
#: Chirp band ``(f_r1, f_r2)`` as multiples of the linear natural frequency (Eq. 13).
CHIRP_BAND = {"wing": {1: (0.98, 1.08), 2: (0.98, 1.14)},
              "replica": {1: (0.98, 1.09), 2: (0.98, 1.12)}}
RAMP_S = 2.0          # t1: ramp-up time (s)
HOLD_S = {"sine": 4.0, "chirp": 8.0}   # t2 - t1 (s)
RAMP_DOWN_S = 1.0     # t3 - t2 (s)
DECAY_TIME_CONSTANTS = 6.0

Rig = WingRig | ReplicaRig


@dataclass(frozen=True)
class BurstTest:
    """One appropriated burst test.

    Attributes
    ----------
    record : PhysicalRecord
        Forces (N, 2) and accelerations (N, 9).
    t1, t2, t3 : float
        End of the ramp-up, start and end of the ramp-down (s); free decay after ``t3``.
    mode : int
        Appropriated mode (1-based).
    kind : str
        ``"sine"`` or ``"chirp"``.
    freq_hz : tuple of float
        Excitation frequency ``(f, f)`` for a sine, ``(f_r1, f_r2)`` for a chirp (Hz).
    level : float
        Burst amplitude on shaker 1 (N).
    pattern : numpy.ndarray, shape (2,)
        Force pattern across the shakers (shaker 1 = 1).
    """

    record: PhysicalRecord
    t1: float
    t2: float
    t3: float
    mode: int
    kind: str
    freq_hz: tuple[float, float]
    level: float
    pattern: np.ndarray

    def residual_fraction(self, tail_s: float = 0.25) -> float:
        """Largest |accel| over the last ``tail_s`` seconds divided by the record's peak.

        Below 0.01 the response has decayed inside the record (noise-free records; with noise
        the ratio levels out at the noise floor).
        """
        accel = np.abs(self.record.accel)
        n_tail = max(1, int(round(tail_s / (self.record.t[1] - self.record.t[0]))))
        return float(accel[-n_tail:].max() / accel.max())


def rig_name(rig: Rig) -> str:
    """``"wing"`` or ``"replica"``."""
    if isinstance(rig, WingRig):
        return "wing"
    if isinstance(rig, ReplicaRig):
        return "replica"
    raise OptionError(f"not a rig: {type(rig).__name__}")


def true_pattern(rig: Rig, mode: int) -> np.ndarray:
    """MMIF force pattern of the rig's exact linear FRF at mode ``mode`` (shaker 1 = 1), (2,)."""
    freq = float(rig.modes(mode).freq_hz[mode - 1])
    return force_pattern(rig.frf(np.array([freq])), freq)


def default_kind(mode: int) -> str:
    """The paper's choice: chirp for the hardening modes 1 and 2, sine for the others."""
    return "chirp" if mode in (1, 2) else "sine"


def appropriated_burst(rig: Rig, mode: int, level: float | None = None,
                       pattern: np.ndarray | None = None, kind: str | None = None,
                       fs: float | None = None, duration: float | None = None,
                       noise: float = 0.0, seed: int = 0,
                       freq_hz: tuple[float, float] | None = None) -> BurstTest:
    """Run an appropriated burst test of one mode on a rig.

    Parameters
    ----------
    rig : WingRig or ReplicaRig
    mode : int
        Mode to appropriate (1-based).
    level : float, optional
        Burst amplitude ``A0`` on shaker 1 (N); default :data:`DEFAULT_LEVELS`.
    pattern : numpy.ndarray, shape (2,), optional
        Force pattern (shaker 1 = 1), normally the MMIF's; default the rig's true pattern.
    kind : {"sine", "chirp"}, optional
        Default :func:`default_kind`.
    fs : float, optional
        Sampling rate (Hz); default the rig's.
    duration : float, optional
        Record length (s); default long enough for the free decay (module docstring).
    noise : float
        Channel noise as a fraction of RMS.
    seed : int
    freq_hz : tuple of float, optional
        ``(f_r1, f_r2)`` of a chirp (Hz); default :data:`CHIRP_BAND` around the linear frequency.

    Returns
    -------
    BurstTest
    """
    name = rig_name(rig)
    modes = rig.modes(5)
    if not 1 <= mode <= modes.freq_hz.size:
        raise OptionError(f"mode {mode} outside 1..{modes.freq_hz.size}")
    kind = default_kind(mode) if kind is None else kind
    if kind not in KINDS:
        raise OptionError(f"unknown burst kind {kind!r}; expected one of {KINDS}")
    rig = rig if fs is None else dataclasses.replace(rig, fs=float(fs))
    level = DEFAULT_LEVELS[name][mode] if level is None else float(level)
    pattern = true_pattern(rig, mode) if pattern is None else np.asarray(pattern, dtype=float)
    f_r = float(modes.freq_hz[mode - 1])
    t1, t2 = RAMP_S, RAMP_S + HOLD_S[kind]
    t3 = t2 + RAMP_DOWN_S
    if duration is None:
        decay = DECAY_TIME_CONSTANTS / (modes.zeta[mode - 1] * 2.0 * np.pi * f_r)
        duration = math.ceil(t3 + decay)
    t = np.arange(int(round(duration * rig.fs)) + 1) / rig.fs
    if kind == "sine":
        band = (f_r, f_r)
    else:
        ratios = CHIRP_BAND[name].get(mode, (0.98, 1.07))
        band = (f_r * ratios[0], f_r * ratios[1]) if freq_hz is None else tuple(freq_hz)
    signal = _signal(t, kind, band, level, t1, t2, t3)
    record = rig.simulate(apply_pattern(signal, pattern), noise=noise, seed=seed)
    return BurstTest(record=record, t1=t1, t2=t2, t3=t3, mode=mode, kind=kind,
                     freq_hz=(float(band[0]), float(band[1])), level=level, pattern=pattern)


def _signal(t: np.ndarray, kind: str, band: tuple[float, float], level: float, t1: float,
            t2: float, t3: float) -> np.ndarray:
    """Shaker 1's burst signal: Eq. 8's triangular sine at ``band[0]``, or Eq. 13's chirp."""
    if kind == "sine":
        return burst_sine(t, band[0], level, t1, t2, t3, envelope="triangular")
    return burst_chirp(t, band[0], band[1], level, t1, t2, t3)


def burst_force(test: BurstTest) -> np.ndarray:
    """The shaker forces (N, 2) a burst test applied, without the record's channel noise."""
    signal = _signal(test.record.t, test.kind, test.freq_hz, test.level, test.t1, test.t2, test.t3)
    return apply_pattern(signal, test.pattern)
