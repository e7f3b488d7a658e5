"""Modal states of a record: displacements and velocities by frequency-domain integration, their
band-limited forms (one filter G on every side of Eq. 10), and the window that is fitted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.errors import OptionError
from nlrdm.model.settings import MEASURE_EDGE
from nlrdm.nonlinear.transform import band_limit, integrate_fd, response_window
from nlrdm.records import MIN_BAND_CYCLES, ModalRecord, check_band, record_duration

#: The excitation has ended once the appropriated mode's modal force stays below this share of
#: its peak (well above a load cell's noise, a few percent of the ramp-down's last second).
FREE_DECAY_THRESHOLD = 0.05
#: Fewest periods of the mode a free decay must hold to be fitted.
MIN_DECAY_CYCLES = 10.0


@dataclass(frozen=True)
class ModalStates:
    """Modal displacements and velocities of a record, their band-limited forms, and the fit window.

    Every side of Eq. 10 is passed through one band filter G, so the regression stays exact for
    what the integration removed: ``G[f - m a] = c G[v] + k G[p] + sum A G[term(p, v)]``.

    Parameters
    ----------
    p, v : ndarray, shape (N, R)
        Best estimates of the modal displacements (m) and velocities (m/s): the record's own
        ``disp`` and ``vel`` when it has them, else the band-limited integrals of ``accel``.
        Terms are evaluated on these.
    p_band, v_band : ndarray, shape (N, R)
        ``G[p]`` and ``G[v]``: the always-in columns of the regression and the measured response
        that a simulation is compared with. For integrated accelerations they equal ``p``, ``v``.
    window : ndarray of bool, shape (N,)
        Samples fitted: from the end of the ramp-up to the end of the decay, or a given window.
    band_hz : (float, float)
        Band of G (Hz).
    """

    p: np.ndarray
    v: np.ndarray
    p_band: np.ndarray
    v_band: np.ndarray
    window: np.ndarray
    band_hz: tuple[float, float]



def integration_band(record: ModalRecord) -> tuple[float, float]:
    """Integration band: from 40 % of the mode's linear frequency to 4.5 times it (under Nyquist).

    The lower edge removes the static and rigid-body content that accelerometers cannot integrate;
    the upper edge keeps the third harmonic that cubic terms create.
    """
    r = record.mode - 1
    freq = dominant_frequency(record.accel[:, r], record.t[1] - record.t[0])
    nyquist = 0.5 / (record.t[1] - record.t[0])
    return (0.4 * freq, min(4.5 * freq, 0.8 * nyquist))


def dominant_frequency(a: np.ndarray, dt: float) -> float:
    """Frequency (Hz) of the largest peak of the spectrum of ``a`` (N,), sampled every ``dt`` s."""
    spectrum = np.abs(np.fft.rfft(a))
    spectrum[0] = 0.0
    return float(np.fft.rfftfreq(len(a), dt)[np.argmax(spectrum)])


def modal_states(record: ModalRecord, band_hz: tuple[float, float] | None = None,
                 start: float | None = None, stop: float | None = None) -> ModalStates:
    """Modal velocities and displacements, and the part of the record to fit.

    Parameters
    ----------
    record : ModalRecord
    band_hz : (float, float), optional
        Integration band (Hz); :func:`integration_band` if omitted.
    start : float, optional
        First time fitted (s), the burst's t1; by default the time the response first reaches
        half its peak (the ramp-up is left out, as in the paper).
    stop : float, optional
        Last time fitted (s); by default the end of the decay. A response that does not decay
        (a sweep, a steady multisine) needs it: its fit window is a passage through resonance
        or whole periods, away from the record's ends.
    """
    band = band_hz or integration_band(record)
    check_band(record, band)
    p, v, p_band, v_band = _integrated(record, band)
    own = np.abs(p_band[:, record.mode - 1])
    if start is None:
        start = record.t[int(np.argmax(own >= 0.5 * own.max()))]
    return ModalStates(p=p, v=v, p_band=p_band, v_band=v_band,
                       window=response_window(own, record.t, start, stop=stop), band_hz=band)


def _integrated(record: ModalRecord, band: tuple[float, float]) -> tuple[np.ndarray, ...]:
    """``p``, ``v``, ``p_band``, ``v_band`` of :class:`ModalStates` in ``band`` (Hz)."""
    dt = record.t[1] - record.t[0]
    if record.disp is not None and record.vel is not None:
        p, v = record.disp, record.vel
        return p, v, band_limit(p, dt, band), band_limit(v, dt, band)
    v, p = integrate_fd(record.accel, dt, band)
    return p, v, p, v


def measure_band(record: ModalRecord, band_hz: tuple[float, float],
                 lower_edge: float = MEASURE_EDGE) -> tuple[float, float]:
    """Band (Hz) of the windowed simulation error's states: the integration band ``band_hz`` with
    its lower edge scaled by ``lower_edge``, no lower than the record's length resolves
    (:data:`nlrdm.records.MIN_BAND_CYCLES` periods) nor above the integration band's own."""
    low, high = band_hz
    if not lower_edge > 0.0:
        raise OptionError(f"measure band lower edge factor {lower_edge} must be positive")
    return (max(lower_edge * low, min(low, MIN_BAND_CYCLES / record_duration(record))), high)


def states_in_band(record: ModalRecord, states: ModalStates,
                   band_hz: tuple[float, float]) -> ModalStates:
    """The record's modal states in another band (Hz), over the same fitted window as ``states``."""
    check_band(record, band_hz)
    return ModalStates(*_integrated(record, band_hz), window=states.window, band_hz=band_hz)


def free_decay_start(record: ModalRecord, threshold: float = FREE_DECAY_THRESHOLD) -> float:
    """First time of the free decay: the sample after the appropriated mode's modal force last
    exceeds ``threshold`` times its peak.

    While an appropriated burst drives the mode, its force is in phase with the mode's velocity
    (that is what appropriation achieves), so whatever in the data follows the force is fitted as
    damping: the modal transform's leakage of the modes it leaves out (their quasi-static
    response to the shakers), or a mode too small to be retained, driven off its resonance and
    coupled in through the nonlinear springs. In the free decay the force is gone and the damping
    is measured by the decay itself. Fitting from here (``identify(..., start=...)``, the
    command line's ``--free-decay``) gives up the forced part's larger amplitudes, so the
    validity range is the decay's.

    Parameters
    ----------
    record : ModalRecord
    threshold : float
        Share of the force's peak below which the excitation counts as ended, in (0, 1).

    Raises
    ------
    OptionError
        If the force never falls below the threshold, or fewer than :data:`MIN_DECAY_CYCLES`
        periods of the mode follow (a sweep or a steady excitation has no free decay).
    """
    if not 0.0 < threshold < 1.0:
        raise OptionError(f"free-decay threshold {threshold} must be in (0, 1)")
    force = np.abs(record.force[:, record.mode - 1])
    last = int(np.flatnonzero(force > threshold * force.max())[-1])
    dt = record.t[1] - record.t[0]
    period = 1.0 / max(dominant_frequency(record.accel[:, record.mode - 1], dt), 1.0 / record.t[-1])
    if last + 1 >= record.t.size or record.t[-1] - record.t[last + 1] < MIN_DECAY_CYCLES * period:
        raise OptionError(f"no free decay of mode {record.mode}: its force is above {threshold:g} of "
                          f"its peak until {record.t[last]:.3g} s of a {record.t[-1]:.3g} s record")
    return float(record.t[last + 1])


def responding_modes(states: ModalStates, mode: int, share: float = 0.05) -> tuple[int, ...]:
    """Modes whose RMS displacement in the window is at least ``share`` of the appropriated mode's.

    The paper chose its candidate modes from the modal responses under appropriation; this is that
    choice made repeatable.
    """
    rms = np.sqrt(np.mean(states.p_band[states.window] ** 2, axis=0))
    return tuple(int(j + 1) for j in np.flatnonzero(rms >= share * rms[mode - 1]))


