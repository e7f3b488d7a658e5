"""Modal states of a record: displacements and velocities by frequency-domain integration, their
band-limited forms (one filter G on every side of Eq. 10), and the window that is fitted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nlrdm.nonlinear.transform import band_limit, integrate_fd, response_window
from nlrdm.records import ModalRecord, check_band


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
    dt = record.t[1] - record.t[0]
    if record.disp is not None and record.vel is not None:
        p, v = record.disp, record.vel
        p_band, v_band = band_limit(p, dt, band), band_limit(v, dt, band)
    else:
        v, p = integrate_fd(record.accel, dt, band)
        p_band, v_band = p, v
    own = np.abs(p_band[:, record.mode - 1])
    if start is None:
        start = record.t[int(np.argmax(own >= 0.5 * own.max()))]
    return ModalStates(p=p, v=v, p_band=p_band, v_band=v_band,
                       window=response_window(own, record.t, start, stop=stop), band_hz=band)


def responding_modes(states: ModalStates, mode: int, share: float = 0.05) -> tuple[int, ...]:
    """Modes whose RMS displacement in the window is at least ``share`` of the appropriated mode's.

    The paper chose its candidate modes from the modal responses under appropriation; this is that
    choice made repeatable.
    """
    rms = np.sqrt(np.mean(states.p_band[states.window] ** 2, axis=0))
    return tuple(int(j + 1) for j in np.flatnonzero(rms >= share * rms[mode - 1]))


