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
    return ("**Against the level tracking.** Each term's describing function at the torsion's peak "
            "modal amplitude X in the test passage gives the equivalent linear mode (the JSON "
            "`diagnosis.physics` has each term's equivalent stiffness and damping): "
            + "; ".join(rows) + ". A `slip` term is a Jenkins element (a joint spring that sticks "
            "below its slip displacement and slides beyond it): it softens the mode and adds "
            "damping as X grows past its slip displacement; the passive search refuses a "
            "negative one (no physical Jenkins reading). The sweep's tracking is not a "
            "steady-state quantity (the sweep crosses the resonance in less than one time "
            "constant), so the comparison is of trends.")


def _anchor_text(payload: dict) -> str:
    """How the rungs were chosen (estimation levels only), what each one is, what was refused."""
    anchor, rungs = payload["torsion"]["anchor"], payload["diagnosis"]["rungs"]
    mass = payload["torsion"]["mass"]
    rule = ("**The diagnosis ladder, chosen on the estimation levels only.** From the linear model "
            "(c, k fitted jointly to levels 3, 5, 7), each rung tries every catalog effect not yet "
            "in: NL-RDM on the estimation levels with it added, the exhaustive search restricted to "
            "passive models (viscous damping c ≥ 0, each Jenkins element's joint stiffness ≥ 0, "
            "each dissipative term opposing the motion: a passive structure at rest has no "
            "negative damping), the tolerance rule on the levels' contiguous validation blocks "
            "picking the size. A library with a Jenkins element is searched twice, free and with "
            f"its stuck stiffness k + ΣA_slip held at k0 = m (2π f1)² = {anchor['k0']:.4g} N/m, "
            f"level {anchor['level']}'s torsion ({anchor['frequency_hz']:.3f} Hz, near-linear, not "
            "a test level): from rest every element is stuck, so that is the model's stiffness at "
            "vanishing amplitude. The candidates are taken best block-validation NMSE first; the "
            "first one that lowers the last rung's by 5 % *and* lowers the mean relative e_RMS of "
            "the three sensors simulated from the force of levels 3, 5, 7 becomes the next rung "
            "(the rule of `diagnose(accept=\"simulation\")`, on the benchmark's own figure of "
            "merit). Levels 2, 4, 6 only score.")
    lines = [rule, ""]
    for i, rung in enumerate(rungs):
        est = rung["e_rms_relative_estimation"]
        name = rung["effect"] + (" with k0 held" if rung["anchored"] else "")
        lines.append(
            f"- Rung {i}, **{name}**: estimation NMSE {rung['nmse_estimation']:.4f} %, simulated "
            f"e_RMS on levels 3/5/7 (sensors 1-3, % of RMS) "
            + "; ".join(" ".join(f"{100 * x:.1f}" for x in v) for v in est.values())
            + f" (mean {100 * rung['e_rms_estimation_mean']:.2f} %); held out: equation NMSE "
            + " / ".join(f"{v:.4f}" for v in rung["nmse_test"].values()) + " % (levels 2/4/6), e_RMS "
            + "; ".join(" ".join(f"{100 * x:.1f}" for x in v)
                        for v in rung["e_rms_relative_test"].values()) + " %.")
    lines += ["", _free_text(rungs, mass), "", _coefficient_text(rungs[-1], mass, anchor), "",
              _loop_text(payload)]
    return "\n".join(lines)


def _free_text(rungs: list[dict], mass: float) -> str:
    """Why the unconstrained fit, lower in equation error, is refused, with its held-out numbers."""
    if len(rungs) < 2:
        return ""
    same = [c["free"] | {"step": c["step"]} for c in rungs[0]["tried_next"]
            if c["step"] == rungs[1]["effect"] and c["free"]["passive"] is not None
            and "nmse_test" in c["free"]]
    if not same:
        return ""
    first, chosen = same[0], rungs[1]
    terms = ", ".join(f"{a:.4g} {t}" for t, a in first["terms"].items())
    slips = {t: a for t, a in first["terms"].items() if t.startswith("slip(")}
    smallest = min(slips, key=lambda t: float(t.split(",")[1].rstrip(")")), default=None)
    friction = "" if smallest is None else (
        f" ({smallest}: A·d = {slips[smallest] * float(smallest.split(',')[1].rstrip(')')):.3g} N)")
    stuck = first["k"] + sum(slips.values())
    sim = first.get("e_rms_estimation_mean")
    return (f"**Why the free fit is refused, and why the old anchor rung raised the held-out "
            f"equation error.** Without the passivity rule the search on the {first['step']} "
            f"library picks c = {first['c']:.4g} N s/m with {terms}: estimation NMSE "
            f"{first['nmse_estimation']:.4f} %, held-out equation NMSE "
            + " / ".join(f"{v:.4f}" for v in first["nmse_test"].values())
            + " %, but e_RMS " + "; ".join(" ".join("unstable" if x is None else f"{100 * x:.1f}"
                                                   for x in v)
                                          for v in first["e_rms_relative_test"].values())
            + " % (sensors 1-3, levels 2/4/6). Its smallest slip displacement element is fully "
            f"slipping at every test amplitude: a friction force of constant size{friction}, which "
            "inside the fitted passage does the work of viscous damping, so c goes negative, and "
            f"its stuck stiffness k + ΣA_slip = {stuck:.4g} N/m "
            f"({np.sqrt(max(stuck, 0.0) / mass) / (2 * np.pi):.2f} Hz) is far above "
            "the near-linear torsion's. The equation error of a passage rewards that trade; the "
            "simulation from the force does not: on the estimation levels it simulates the "
            + ("sensors worse than the passive anchored model (mean relative e_RMS "
               f"{100 * sim:.2f} % against {100 * chosen['e_rms_estimation_mean']:.2f} %), "
               "so the simulation half of the rule would refuse it too"
               if sim is not None and sim > chosen["e_rms_estimation_mean"]
               else "sensors no worse than the passive anchored model, so passivity alone refuses it")
            + "; held out, its sensor-2 e_RMS is "
            + " / ".join("unstable" if v[1] is None else f"{100 * v[1]:.1f}"
                         for v in first["e_rms_relative_test"].values())
            + " % against the anchored model's "
            + " / ".join(f"{100 * v[1]:.1f}" for v in chosen["e_rms_relative_test"].values())
            + " % (levels 2/4/6). The earlier report appended the "
            "anchored search after this free rung without a rule, so the ladder went from this "
            "model's held-out equation error to the anchored one's, which is higher at levels 4 "
            "and 6: the anchor is a constraint, and it raised the estimation levels' equation "
            f"error as well ({first['nmse_estimation']:.4f} → {chosen['nmse_estimation']:.4f} %): "
            "no rule on the estimation levels would have accepted it after the free fit. Against "
            "the linear rung, the passive anchored model lowers both estimation errors and every "
            "held-out error. Every non-passive fit the ladder "
            "met, with its held-out scores, is in the JSON (`diagnosis.rungs[].tried_next[].free`).")


def _coefficient_text(rung: dict, mass: float, anchor: dict) -> str:
    """Each coefficient of the last rung in physical terms."""
    slips = {t: a for t, a in rung["terms"].items() if t.startswith("slip(")}
    if not slips:
        return ""
    stuck = rung["k"] + sum(slips.values())
    parts = []
    for term, a in slips.items():
        d = float(term.split(",")[1].rstrip(")"))
        parts.append(f"{term}: a joint stiffness of {a:.4g} N/m that sticks below {1e3 * d:.3g} mm of "
                     f"modal displacement and then slides at a modal friction force A·d = {a * d:.3g} N")
    return ("**Each coefficient.** "
            + "; ".join(parts)
            + f". Stuck, the torsion's stiffness is k + ΣA_slip = {stuck:.4g} N/m "
            f"({np.sqrt(stuck / mass) / (2 * np.pi):.3f} Hz, level {anchor['level']}'s "
            f"{anchor['frequency_hz']:.3f} Hz by construction); with every element sliding it falls "
            f"to k = {rung['k']:.4g} N/m ({np.sqrt(rung['k'] / mass) / (2 * np.pi):.3f} Hz): the "
            "back connection of the payload interface slipping progressively (microslip at the "
            "smaller slip displacement, then macroslip). The viscous c = "
            f"{rung['c']:.4g} N s/m gives a damping ratio of "
            f"{100 * rung['c'] / (2 * np.sqrt(stuck * mass)):.2f} % at vanishing amplitude; each "
            "sliding element adds the friction loop's energy on top, which grows with amplitude.")


def _loop_text(payload: dict) -> str:
    """The residual's loop against the displacement per rung and the catalog's verdict."""
    rows = []
    for rung in payload["diagnosis"]["rungs"]:
        res = rung["residual"]
        if not res:
            continue
        rows.append(f"{rung['effect']}: residual "
                    + ", ".join(f"{100 * r['residual_share']:.1f} %" for r in res.values())
                    + " of the restoring force's RMS, looping by "
                    + ", ".join(f"{100 * r['loop_share']:.0f} %" for r in res.values())
                    + " of its RMS; `diagnose`: " + "; ".join(
                        f"level {lv} {r['diagnose']['verdict']}" for lv, r in res.items()))
    un = payload["diagnosis"]["unexplained"]
    damping = un["damping_at_vanishing_amplitude"]
    anchor_key = next(k for k in damping if k != "model")
    sensor1 = ", ".join(f"{100 * v:.0f} %" for v in un["sensor_1_e_rms_relative"].values())
    return ("**History dependence.** On the estimation levels 3, 5, 7 the residual restoring force "
            "of each rung, with the rung's own coefficients, is binned by displacement and cycle "
            "amplitude separately while loading and unloading (`nlrdm.diagnosis.residuals."
            "residual_loop`; 25 % of the residual's RMS marks it history-dependent), and "
            "`nlrdm.diagnosis.diagnose` is run on each level with the equation's settings (band, "
            "torsion mode alone, fit passage start and stop, contiguous blocks; it refits the "
            "terms on that level alone) and tries the catalog's effects on the residual, accepted "
            "only if the windowed simulation error falls too. " + ". ".join(rows) + ".\n\n"
            "**What remains unexplained.** " + un["catalog"][0].upper() + un["catalog"][1:]
            + _non_passive(un.get("best_non_passive")) + ". Also: sensor 1, at the shaker, "
            f"keeps {sensor1} e_RMS on levels 2/4/6 under every method: its response is dominated "
            "by the other modes, kept linear from the level-3 modal model although the level "
            "tracking shows every one of them softening and gaining damping with force; the "
            f"model's damping ratio at vanishing amplitude is {100 * damping['model']:.2f} % against "
            f"{anchor_key.replace('_', ' ')}'s {100 * damping[anchor_key]:.2f} % (the passage "
            "fits c with the joints slipping, where viscous damping and friction are hard to tell "
            "apart); and the test levels' equation NMSE, "
            + " / ".join(f"{v:.3f}" for v in un["nmse_equation"].values()) + " %, is of the restoring "
            "force inside the band G of the passage only.")


def _non_passive(best: dict | None) -> str:
    """The effect that would lower the last rung's equation error, and why it is refused."""
    if not best:
        return ""
    free = best["free"]
    return (f". The effects that do lower it, the best being {best['step']} "
            f"({free['nmse_estimation']:.4f} % estimation NMSE), do so only with "
            f"{free['passive']}: friction standing in for viscous damping inside the passage, "
            "the trade the passivity rule refuses; the loop the residual shows is not a "
            "function of (p, v) and not one more Jenkins element of this Iwan model either")
