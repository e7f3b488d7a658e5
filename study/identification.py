"""NL-RDM on both rigs, modes 1-3: the report's Tables 2-3, Figs. 13-16 and Eqs. 15-16 analogues."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nlrdm.identify import Identification, identify
from nlrdm.library import LIBRARIES, build_library
from nlrdm.model import ExtendedModalModel, ModalEquation
from nlrdm.plots import plot_fit_against_terms, plot_restoring_surface
from nlrdm.transform import to_modal
from study.rigs.burst import BurstTest, Rig, appropriated_burst, rig_name
from study.rigs.replica import replica_rig
from study.rigs.wing import RigModes, wing_rig

NONLINEAR_MODES = (1, 2, 3)
NOISE = 0.005
SEED = 0


@dataclass(frozen=True)
class RigIdentification:
    """NL-RDM results of one rig: the burst test and identification of each nonlinear mode.

    Parameters
    ----------
    name : str
        ``"wing"`` or ``"replica"``.
    linear : RigModes
        The linear modal model the modal transform used.
    tests : dict of int to BurstTest
    results : dict of int to Identification
    truth : dict of int to dict
        Exact modal coefficients {term: coefficient} of each mode (with ``c`` and ``k``).
    """

    name: str
    linear: RigModes
    tests: dict[int, BurstTest]
    results: dict[int, Identification]
    truth: dict[int, dict[str, float]]

    def model(self) -> ExtendedModalModel:
        """The extended modal model: identified modes 1-3, linear modes 4-5 (Eq. 15)."""
        equations = []
        for mode in range(1, self.linear.freq_hz.size + 1):
            if mode in self.results:
                equations.append(self.results[mode].equation)
            else:
                equations.append(ModalEquation.linear(
                    mode, float(self.linear.freq_hz[mode - 1]), float(self.linear.zeta[mode - 1]),
                    float(self.linear.modal_mass[mode - 1])))
        return ExtendedModalModel(tuple(equations))


def identify_rig(rig: Rig, noise: float = NOISE, seed: int = SEED,
                 modes: tuple[int, ...] = NONLINEAR_MODES) -> RigIdentification:
    """Appropriated burst of each nonlinear mode, modal transform, NL-RDM identification."""
    linear = rig.modes(5)
    tests, results = {}, {}
    for mode in modes:
        tests[mode] = appropriated_burst(rig, mode, noise=noise, seed=seed + mode)
        record = to_modal(tests[mode].record, linear.shapes, linear.shapes_at_shakers,
                          linear.modal_mass, mode)
        results[mode] = identify(record, modes=modes, seed=seed, start=tests[mode].t1)
    truth = {t.mode: {"c": t.c, "k": t.k, **t.terms} for t in rig.modal_truth() if t.mode in modes}
    return RigIdentification(rig_name(rig), linear, tests, results, truth)


def _table2(run: RigIdentification) -> str:
    rows = ["| mode | c NL-RDM | c truth | k NL-RDM | k truth | c error | k error |",
            "|---|---|---|---|---|---|---|"]
    for mode, result in run.results.items():
        eq, truth = result.equation, run.truth[mode]
        rows.append(f"| {mode} | {eq.c:.3f} | {truth['c']:.3f} | {eq.k:.4g} | {truth['k']:.4g} | "
                    f"{100 * (eq.c / truth['c'] - 1):+.1f} % | {100 * (eq.k / truth['k'] - 1):+.2f} % |")
    return "\n".join(rows)


def _table3(run: RigIdentification) -> str:
    names = [t.name for t in build_library(LIBRARIES["cubic"], NONLINEAR_MODES, 1)]
    header = "| term | " + " | ".join(f"mode {m} identified | mode {m} truth" for m in run.results) + " |"
    rows = [header, "|---|" + "---|---|" * len(run.results)]
    for j, name in enumerate(names, start=1):
        cells = []
        for mode, result in run.results.items():
            found = result.equation.terms.get(name, 0.0)
            cells += [f"{found:.3g}" if found else "0", f"{run.truth[mode].get(name, 0.0):.3g}"]
        rows.append(f"| A{j} `{name}` | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def section(out_dir: Path, quick: bool = False) -> tuple[str, dict]:
    """Markdown section of the NL-RDM identification on both rigs, its figures, its numbers."""
    out_dir = Path(out_dir)
    runs = [identify_rig(replica_rig()), identify_rig(wing_rig())]
    parts = ["## NL-RDM identification of modes 1-3 (Tables 2-3, Figs. 13-16, Eqs. 15-16)", "",
             f"Each nonlinear mode is driven by an appropriated burst (Eq. 13's chirp for modes 1 and 2, "
             f"Eq. 8's triangular sine for mode 3) with the rig's MMIF pattern, {100 * NOISE:.1f} % sensor "
             "noise; accelerations are transformed to modal space, integrated in the frequency domain "
             "and the cubic library of Eq. 14 is searched exhaustively on a random half split "
             f"(seed {SEED}); the chosen model is the smallest within the search's tolerance of the best.",
             ""]
    numbers: dict = {}
    for run in runs:
        title = {"replica": "Paper replica (truth: Eq. 15)",
                 "wing": "Virtual wing rig (truth: pylon springs projected on the modes)"}[run.name]
        fig13 = plot_fit_against_terms({f"mode {m}": r for m, r in run.results.items()},
                                       out_dir / f"identification_{run.name}_fit_vs_terms.png")
        parts += [f"### {title}", "", "Linear terms from the nonlinear fit (Table 2):", "", _table2(run), "",
                  "Nonlinear coefficients (Table 3; 0 = not selected):", "", _table3(run), "",
                  f"![fit against terms]({fig13.name})", "",
                  "Validation NMSE of the best model of each size (Fig. 13); the circle marks the chosen "
                  "model. Beyond it extra terms buy almost nothing: the tolerance rule stops there.", ""]
        for mode, result in run.results.items():
            figure = plot_restoring_surface(result, out_dir / f"identification_{run.name}_surface_{mode}.png")
            parts += [f"![mode {mode} surface]({figure.name})", ""]
        model = run.model()
        parts += ["Identified extended modal model (Eq. 15 analogue):", "", "```", model.text(), "```", "",
                  "Direct-only submodel (Eq. 16 analogue):", "", "```", model.direct_only().text(), "```",
                  ""]
        numbers[run.name] = {
            mode: {"equation": r.equation.to_dict(), "truth": run.truth[mode],
                   "burst": {"kind": run.tests[mode].kind, "level_N": run.tests[mode].level,
                             "freq_hz": list(run.tests[mode].freq_hz)}}
            for mode, r in run.results.items()}
    return "\n".join(parts), numbers


def relative_errors(equation: ModalEquation, truth: dict[str, float]) -> dict[str, float]:
    """Relative error of ``c``, ``k`` and every identified term that the truth has."""
    found = {"c": equation.c, "k": equation.k, **equation.terms}
    return {name: float(value / truth[name] - 1.0) for name, value in found.items()
            if truth.get(name) and np.isfinite(value)}
