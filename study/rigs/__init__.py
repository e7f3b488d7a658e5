"""Virtual test rigs: the physical wing/store/pylon rig and the paper replica (Eq. 15).

``wing`` — finite-element wing on bungees with two stores on nonlinear pylons (Eq. 11-12), tuned to
Table 1; ``replica`` — the paper's identified extended modal model simulated in modal space;
``burst`` — appropriated burst sine and burst chirp tests on either rig.
"""

from __future__ import annotations

from study.rigs.wing import wing_rig

NONLINEAR_MODES = (1, 2, 3)
"""The nonlinear modes the study retains on both rigs: Eq. 14's ``p1, p2, p3``."""


def rig_summary() -> dict:
    """The wing rig's first five flexible modes, for ``python -m study rig --json``.

    Returns
    -------
    dict
        ``{"modes": [{"frequency_hz", "damping_ratio", "modal_mass", "symmetric",
        "store_participation"}, ...]}``; ``store_participation`` is the share of the mode's
        strain energy stored in the two pylon springs, modal mass in kg with shapes scaled to unit
        maximum over the 9 sensors.
    """
    modes = wing_rig().modes(5)
    return {"modes": [{"frequency_hz": float(f), "damping_ratio": float(z),
                       "modal_mass": float(m), "symmetric": bool(s),
                       "store_participation": float(p)}
                      for f, z, m, s, p in zip(modes.freq_hz, modes.zeta, modes.modal_mass,
                                               modes.symmetric, modes.store_participation,
                                               strict=True)]}
