"""The report's section "Real data: the F-16 ground vibration test" (figures into the report folder)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from nlrdm.errors import RecordError
from study.f16.analysis import analyse
from study.f16.data import DATA_ENV, find_data
from study.f16.linear import linear_part
from study.f16.summary import equation_text, figures, format_result

TITLE = "## Real data: the F-16 ground vibration test"


def section(out_dir: Path, data: str | os.PathLike | None = None) -> tuple[str, dict | None]:
    """Markdown of the F-16 section and its JSON numbers (None when the files are absent)."""
    try:
        folder = find_data(data)
    except RecordError as missing:
        return "\n".join([TITLE, "", f"Not run: {missing}. The files are the public benchmark's "
                          "(Noël and Schoukens 2017, nonlinearbenchmark.org); pass `--data DIR` or "
                          f"set `{DATA_ENV}`.", ""]), None
    result = analyse(folder)
    linear, linear_figures = linear_part(Path(folder), result.tracks, Path(out_dir))
    drawn = figures(result, Path(out_dir))
    payload = result.to_dict()
    coordinate = payload["torsion"]["coordinate"]
    text = [TITLE, "",
            "One shaker under the right wing, three accelerometers, sine sweeps 15 → 2 Hz at seven "
            "force levels. NL-RDM identifies the wing-torsion mode's equation on sweep levels 3, 5, 7 "
            "jointly (contiguous validation blocks on each level, every level weighted the same) and "
            "is tested on levels 2, 4, 6, which choose nothing. Records are decimated 400 → 100 Hz (the "
            "torsion at 7.3 Hz and its third harmonic lie far below 50 Hz); every simulation is "
            "scored at 50 Hz, the rate of the sysidentpy NARX peer.", "",
            *linear,
            " ".join(f"![{p.stem}]({p.name})" for p in linear_figures), "",
            f"**Torsion coordinate.** No appropriation is possible, and the three shapes are nearly "
            f"collinear. The coordinate is a band-limited modal filter: the pseudo-inverse of modes "
            f"{coordinate['kept']} of the level-3 linear modal model, then the filter G of the "
            f"frequency-domain integration, {coordinate['band_hz']} Hz, on every side of Eq. 10. "
            f"What the left-out modes put into it was measured through G over the fit window on "
            f"the linear model's response to the measured force: "
            + ", ".join(f"mode {m} {100 * v:.1f} %" for m, v in coordinate["leakage"].items())
            + f", {100 * coordinate['total']:.1f} % together; the sensor-noise gain of that row is "
            f"{coordinate['noise_gain']:.1f}. Among all kept sets this one fits the linear Eq. 10 "
            "of the estimation levels best: larger pseudo-inverses remove more of the left-out "
            "modes but amplify shape error and noise through nearly collinear shapes (table "
            "`coordinates` in the JSON).", "",
            "**The sweep does not decay.** The fit window is the force's passage through "
            "6.4-7.9 Hz (instantaneous frequency of the force), about 30 s in the middle of the "
            "record; the whole record is integrated. Tapering the ends or zero-padding changes the "
            "window's displacement by "
            + ", ".join(f"{v['tapered']:.1e} / {v['padded']:.1e} (level {k})"
                        for k, v in payload["torsion"]["end_leakage"].items())
            + " relative RMS: nothing leaks from the cut ends.", "",
            _anchor_text(payload), "",
            f"**Identified torsion equation** (N, m): `{equation_text(result)}`.", "",
            "```", format_result(result), "```", "",
            _physics_text(payload), "",
            "Figures: " + ", ".join(f"![{p.stem}]({p.name})" for p in drawn), ""]
    return "\n".join(text), payload


def _physics_text(payload: dict) -> str:
    """The equation's equivalent torsion at each test amplitude against the sweep's tracking."""
    tracked = {row["level"]: min(row["modes"], key=lambda m: abs(m["frequency_hz"] - 7.3))
               for row in payload["levels"] if row["excitation"] == "sweep" and row["modes"]}
    rows = [f"level {p['level']}: X = {1e3 * p['amplitude']:.2f} mm, model {p['frequency_hz']:.3f} Hz "
            f"/ {100 * p['damping_ratio']:.2f} %, sweep tracking {tracked[p['level']]['frequency_hz']:.3f}"
            f" Hz / {100 * tracked[p['level']]['damping_ratio']:.2f} %"
            for p in payload["diagnosis"]["physics"] if p["level"] in tracked]
    return ("**What the coefficients mean.** Each term's describing function at the torsion's peak "
            "modal amplitude X in the test passage gives the equivalent linear mode (the JSON "
            "`diagnosis.physics` has each term's equivalent stiffness and damping): "
            + "; ".join(rows) + ". A `slip` term is a Jenkins element (a joint spring that sticks "
            "below its slip displacement and slides beyond it): it softens the mode and adds "
            "damping as X grows past its slip displacement; the anchored search refuses a "
            "negative one (no physical Jenkins reading). The sweep's tracking is not a "
            "steady-state quantity (the sweep crosses the resonance in less than one time "
            "constant), so the comparison is of trends.")


def _anchor_text(payload: dict) -> str:
    """How the rungs were chosen, and the small-amplitude anchor of the last one."""
    anchor, rungs = payload["torsion"]["anchor"], payload["diagnosis"]["rungs"]
    mass = payload["torsion"]["mass"]
    chosen = [r for r in rungs if r["effect"] != "small_amplitude_anchor"]
    ladder, free = " → ".join(r["effect"] for r in chosen), chosen[-1]
    zeta0 = payload["torsion"]["c"] / (2 * np.sqrt(anchor["k0"] * mass))
    stuck = free["k"] + sum(a for t, a in free["terms"].items() if t.startswith("slip("))
    stuck_text = (f"; the free fit's stuck stiffness k + ΣA_slip = {stuck:.4g} N/m is "
                  f"{np.sqrt(max(stuck, 0.0) / mass) / (2 * np.pi):.2f} Hz")
    return ("**Choosing on the estimation levels, extrapolating physically.** The ladder's rungs "
            "are chosen on the estimation levels' contiguous validation blocks (a random half split "
            "of a sweep validates each sample on its trained neighbours and kept a clearance rung that "
            "the test levels refused): " + ladder + ". From rest a Jenkins element is stuck, so the "
            "free fit tends at vanishing amplitude to k + ΣA_slip, not to the near-linear torsion"
            + (stuck_text if free["effect"] != "linear" else "") + f", against level {anchor['level']}'s "
            f"{anchor['frequency_hz']:.3f} Hz. The last rung re-searches the same Iwan elements with "
            f"k + ΣA_slip held at k0 = m (2π f1)² = {anchor['k0']:.4g} N/m from level "
            f"{anchor['level']}'s linear modal model (near-linear, not a test level): each slip column "
            "becomes slip(p, d) − p, the stiffness an element loses when it slips; c stays free; a "
            "size whose best subset has a negative joint stiffness is refused; the tolerance rule "
            "on the estimation levels' block validation NMSE picks the size. No choice reads levels "
            f"2, 4 or 6. The damping is not anchored: at vanishing amplitude the model's damping "
            f"ratio is {100 * zeta0:.2f} % against level {anchor['level']}'s "
            f"{100 * anchor['damping_ratio']:.2f} %.")
