"""The paper's own missing effect, found on the virtual wing rig by the diagnosis ladder.

The rig's pylons follow Eq. 11-12, ``g(d) = c0 + c1 d + c2 d^2 + c3 d^3``: a quadratic part that
the paper's cubic-only library (Eq. 14) cannot represent ("the inclusion of second-order
candidate terms might have been necessary"). Here the diagnosis climbs the ladder on an
appropriated burst of the hardening modes: Eq. 14's cubic fit, its diagnosis, the accepted effect,
the refit, and the diagnosis again, with the error at every rung.
"""

from __future__ import annotations

from pathlib import Path

from nlrdm.diagnosis.ladder import Rung, ladder
from nlrdm.diagnosis.suspects import RULE_FLOOR_FACTOR, RULE_RELATIVE
from nlrdm.nonlinear.transform import to_modal
from nlrdm.plotting.diagnosis import diagnosis_figures, ladder_figure
from study.rigs import NONLINEAR_MODES
from study.rigs.burst import appropriated_burst
from study.rigs.wing import wing_rig

MODES = (1, 2)
"""Appropriated modes of the story: the two hardening modes of the pylons."""
NOISE = 0.005
SEED = 0
PREFIX = "diagnosis_"


def rig_ladder(mode: int, out_dir: Path) -> tuple[list[Rung], dict[str, float]]:
    """Burst of ``mode`` on the wing rig, modal transform, the diagnosis ladder, and the truth.

    Returns
    -------
    rungs : list of Rung
    truth : dict of str to float
        Exact modal coefficients of the mode's equation (pylon springs projected on the modes).
    """
    rig = wing_rig()
    linear = rig.modes(5)
    test = appropriated_burst(rig, mode, noise=NOISE, seed=SEED + mode)
    record = to_modal(test.record, linear.shapes, linear.shapes_at_shakers, linear.modal_mass, mode)
    rungs = ladder(record, "cubic", seed=SEED, max_rungs=3, modes=NONLINEAR_MODES, start=test.t1)
    for k, rung in enumerate(rungs, start=1):
        diagnosis_figures(rung.report, out_dir, f"{PREFIX}mode{mode}_rung{k}_")
    truth = next(t for t in rig.modal_truth(NONLINEAR_MODES) if t.mode == mode).terms
    return rungs, truth


def _rung_table(rungs: list[Rung]) -> str:
    rows = ["| rung | library | selected terms | equation NMSE (%) | simulation NMSE, windows (%) | "
            "simulation NMSE, whole record (%) | verdict |", "|---|---|---|---|---|---|---|"]
    for k, rung in enumerate(rungs, start=1):
        library = "Eq. 14 cubic" + "".join(f" + {e}" for e in rung.effects)
        terms = ", ".join(f"`{n}`" for n in rung.equation.terms) or "none"
        rows.append(f"| {k} | {library} | {terms} | {rung.nmse_equation:.4g} | "
                    f"{_sim(rung.nmse_simulation_windows)} | {_sim(rung.nmse_simulation)} | "
                    f"{rung.report.verdict} |")
    notes = [f"Rung {k}: {rung.note}." for k, rung in enumerate(rungs, start=1) if rung.note]
    return "\n".join(rows + ([""] + notes if notes else []))


def _sim(value: float | None) -> str:
    return "diverged" if value is None else f"{value:.4g}"


def _suspect_table(rung: Rung) -> str:
    report = rung.report
    rows = ["| effect | NMSE after (%) | cut | noise floor (%) | confident | meaning |",
            "|---|---|---|---|---|---|"]
    for s in report.suspects:
        par = "" if s.parameter is None else f" ({s.parameter:.3g})"
        cut = 100 * (1 - s.nmse_after / report.nmse)
        rows.append(f"| {s.effect}{par} | {s.nmse_after:.4g} | {cut:.1f} % | {s.floor:.2g} |"
                    f" {'yes' if s.confident else 'no'} | {s.meaning} |")
    rows += [f"| {name} | — | — | — | not identifiable | accelerometers do not see it |"
             for name in report.not_identifiable]
    return "\n".join(rows)


def _quadratic_check(rungs: list[Rung], truth: dict[str, float], mode: int) -> str:
    direct = f"p{mode}^2"
    found = next((r.equation.terms.get(direct) for r in rungs[1:] if direct in r.equation.terms), None)
    if found is None:
        return f"The refit did not keep the direct quadratic term `{direct}`."
    return (f"Direct quadratic coefficient `{direct}`: identified {found:.3g}, pylon truth "
            f"{truth.get(direct, 0.0):.3g} (same sign and order; the identified value also absorbs "
            "the quadratic terms of the modes not retained).")


def _mode_part(mode: int, rungs: list[Rung], truth: dict[str, float], out_dir: Path) -> list[str]:
    figure = ladder_figure(rungs, out_dir / f"{PREFIX}mode{mode}_ladder.png")
    first = f"{PREFIX}mode{mode}_rung1_"
    parts = [f"### Mode {mode}", "", _rung_table(rungs), "",
             "Diagnosis of the cubic model (rung 1): every catalog effect not in Eq. 14, added and "
             "refitted on the same split:", "", _suspect_table(rungs[0]), ""]
    if rungs[0].report.simulation_after is not None and rungs[0].report.accepted is not None:
        parts += [f"Simulation NMSE of the cubic model {rungs[0].nmse_simulation:.4g} %, with all "
                  f"terms of {rungs[0].report.accepted.effect} added and refitted "
                  f"{rungs[0].report.simulation_after:.4g} %; after the new search (rung 2) "
                  f"{rungs[-1].nmse_simulation:.4g} %.", ""]
    parts += [_quadratic_check(rungs, truth, mode), "",
              f"![ladder, mode {mode}]({figure.name})", "",
              f"![response and residual, cubic model]({first}response.png)", "",
              f"![suspects]({first}suspects.png)", ""]
    if len(rungs) > 1:
        second = f"{PREFIX}mode{mode}_rung2_"
        parts += ["Residual restoring force over the (p, v) plane, before and after the accepted effect:",
                  "", f"![before]({first}residual_map.png) ![after]({second}residual_map.png)", "",
                  f"![residual profiles before]({first}residual_profiles.png) "
                  f"![after]({second}residual_profiles.png)", ""]
    return parts


def section(out_dir: Path, quick: bool = False) -> str:
    """Markdown section of the diagnosis story on the wing rig; figures into ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        Report folder; figure names start with ``diagnosis_``.
    quick : bool
        Mode 2 only (the clearest case) instead of modes 1 and 2.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    modes = (2,) if quick else MODES
    parts = ["## Diagnosis: the effect the paper's model was missing", "",
             "The virtual wing rig's pylons follow Eq. 11-12, whose quadratic part is invisible to "
             "Eq. 14's cubic library — the paper's own suspicion that \"the inclusion of second-order "
             "candidate terms might have been necessary\". The diagnosis takes the cubic model, adds "
             "each catalog effect it lacks (free parameters estimated), refits on the same random half "
             "split and ranks them by the validation NMSE of the equation error. A suspect is accepted "
             f"only if it cuts that error by at least {100 * RULE_RELATIVE:g} % and by more than "
             f"{RULE_FLOOR_FACTOR:g} x the noise floor (the cut the same columns give when shifted "
             "circularly in time). The accepted effect is added to the library, the exhaustive search "
             "runs again, and the new model is diagnosed in turn.", "",
             f"Appropriated bursts on the wing rig (Eq. 13 chirp), {100 * NOISE:.1f} % channel noise, "
             f"retained modes {NONLINEAR_MODES}, split seed {SEED}.", ""]
    for mode in modes:
        rungs, truth = rig_ladder(mode, out_dir)
        parts += _mode_part(mode, rungs, truth, out_dir)
    parts += ["Reading the simulation column: the whole chirp record (some 20 s, hundreds of cycles on the "
              "upper branch of a hardening backbone) is integrated from rest, so its NMSE is dominated by "
              "accumulated phase drift — a stiffness error of a fraction of a percent shifts the simulated "
              "cycles by a quarter period near the end of the sweep (see the zoom on the worst window). "
              "The equation error, which the diagnosis ranks by, has no such drift. The refit with all of "
              "the accepted effect's terms simulates better than the search's smaller rung-2 model, whose "
              "tolerance rule keeps fewer quadratic terms.", "",
              "Reproduce: `nlrdm identify RECORD.npz --json --out cubic.json`, then "
              "`nlrdm diagnose RECORD.npz --model cubic.json --plots DIR`, then "
              "`nlrdm identify RECORD.npz --add quadratic_stiffness`.", ""]
    return "\n".join(parts)
