"""NL-RDM on both rigs, modes 1-3: the report's Tables 2-3, Figs. 13-16 and Eqs. 15-16 analogues."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nlrdm.linear.modal import ModalModel
from nlrdm.model.equation import ExtendedModalModel, ModalEquation
from nlrdm.nonlinear.identify import Identification, identify, simulation_scores
from nlrdm.nonlinear.library import build_library, library_effects
from nlrdm.nonlinear.regression import Selection
from nlrdm.nonlinear.transform import to_modal
from nlrdm.plotting.identification import plot_fit_against_terms, plot_restoring_surface
from nlrdm.records import ModalRecord
from study.rigs import NONLINEAR_MODES
from study.rigs.burst import BurstTest, Rig, appropriated_burst, rig_name
from study.rigs.replica import replica_rig
from study.rigs.wing import RigModes, wing_rig

NOISE = 0.005
SEED = 0


@dataclass(frozen=True)
class RigIdentification:
    """NL-RDM results of one rig: the burst test and identification of each nonlinear mode.

    Parameters
    ----------
    name : str
        ``"wing"`` or ``"replica"``.
    linear : ModalModel or RigModes
        The linear modal model the modal transform used.
    tests : dict of int to BurstTest
    records : dict of int to ModalRecord
        The bursts in modal space.
    results : dict of int to Identification
    truth : dict of int to dict
        Exact modal coefficients {term: coefficient} of each mode (with ``c`` and ``k``).
    """

    name: str
    library: str
    linear: ModalModel | RigModes
    tests: dict[int, BurstTest]
    records: dict[int, ModalRecord]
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


def identify_rig(rig: Rig, library: str = "cubic", retained: tuple[int, ...] | None = NONLINEAR_MODES,
                 noise: float = NOISE, seed: int = SEED,
                 linear: ModalModel | RigModes | None = None) -> RigIdentification:
    """Appropriated burst of each nonlinear mode, modal transform, NL-RDM identification.

    Parameters
    ----------
    rig : WingRig or ReplicaRig
    library : str
        Candidate library (``"cubic"`` is Eq. 14).
    retained : tuple of int or None
        Modes whose monomials enter the library; None lets each burst choose the modes that
        respond to it (:func:`nlrdm.identify.responding_modes`).
    noise : float
        Sensor noise (fraction of each channel's RMS).
    seed : int
        Seed of the noise and of the random half split.
    linear : ModalModel or RigModes, optional
        The linear modal model of the modal transform: the linear stage's, or by default the
        rig's exact modes.
    """
    linear = rig.modes(5) if linear is None else linear
    tests, records, results = {}, {}, {}
    for mode in NONLINEAR_MODES:
        tests[mode] = appropriated_burst(rig, mode, noise=noise, seed=seed + mode)
        records[mode] = to_modal(tests[mode].record, linear.shapes, linear.shapes_at_shakers,
                                 linear.modal_mass, mode)
        results[mode] = identify(records[mode], library=library, modes=retained, seed=seed,
                                 start=tests[mode].t1)
    truth = {t.mode: {"c": t.c, "k": t.k, **t.terms} for t in rig.modal_truth()
             if t.mode in NONLINEAR_MODES}
    return RigIdentification(rig_name(rig), library, linear, tests, records, results, truth)


def _table2(run: RigIdentification) -> str:
    rows = ["| mode | c NL-RDM | c truth | k NL-RDM | k truth | c error | k error |",
            "|---|---|---|---|---|---|---|"]
    for mode, result in run.results.items():
        eq, truth = result.equation, run.truth[mode]
        rows.append(f"| {mode} | {eq.c:.3f} | {truth['c']:.3f} | {eq.k:.4g} | {truth['k']:.4g} | "
                    f"{100 * (eq.c / truth['c'] - 1):+.1f} % | {100 * (eq.k / truth['k'] - 1):+.2f} % |")
    return "\n".join(rows)


def _table3(run: RigIdentification) -> str:
    names = [t.name for t in build_library(library_effects(run.library), NONLINEAR_MODES, 1)]
    header = "| term | " + " | ".join(f"mode {m} identified | mode {m} truth" for m in run.results) + " |"
    rows = [header, "|---|" + "---|---|" * len(run.results)]
    for j, name in enumerate(names, start=1):
        cells = []
        for mode, result in run.results.items():
            found = result.equation.terms.get(name, 0.0)
            cells += [f"{found:.3g}" if found else "0", f"{run.truth[mode].get(name, 0.0):.3g}"]
        rows.append(f"| A{j} `{name}` | " + " | ".join(cells) + " |")
    return "\n".join(rows)


RUNS = (("replica", "cubic", NONLINEAR_MODES,
         "Paper replica, cubic library of Eq. 14 over modes 1-3 (truth: Eq. 15)"),
        ("wing", "cubic", None,
         "Virtual wing rig, cubic library of Eq. 14 (the paper's choice; truth: the pylon springs "
         "projected on the modes)"),
        ("wing", "quadratic+cubic", None,
         "Virtual wing rig, quadratic and cubic library (what the diagnosis asks for)"))


def truth_simulation_nmse(record: ModalRecord, result: Identification,
                          truth: dict[str, float]) -> float | None:
    """Validation simulation NMSE (%) of the TRUE equation, scored exactly as the identified one.

    It calibrates the simulation error: a chirp that climbs a hardening backbone to its jump makes
    the simulated response so sensitive that even the exact equation scores far from zero. Only
    defined when every true term is in the library (None otherwise, or if it diverges).
    """
    problem = result.problem
    if any(name not in problem.names for name in truth if name not in ("c", "k")):
        return None
    names = [name for name in truth if name not in ("c", "k")]
    coefficients = np.array([truth["c"], truth["k"], *(truth[n] for n in names)])
    selection = Selection.from_coefficients(problem, "truth", [problem.names.index(n) for n in names],
                                            coefficients, 0.0)
    return simulation_scores(record, result.states, problem, selection)[1]["nmse_simulation"]


def _accuracy(run: RigIdentification) -> str:
    """Measured accuracy in words: c, k and the direct cubic terms against the truth."""
    sentences = []
    for mode, result in run.results.items():
        errors = relative_errors(result.equation, run.truth[mode])
        direct = f"p{mode}^3"
        cubic = (f", direct cubic {100 * errors[direct]:+.1f} %" if direct in errors
                 else ", no direct cubic term")
        simulated = result.equation.validation.get("nmse_simulation")
        reference = truth_simulation_nmse(run.records[mode], result, run.truth[mode])
        calibration = (f", simulation NMSE {simulated:.3g} % (the true equation: {reference:.3g} %)"
                       if simulated is not None and reference is not None else "")
        sentences.append(f"mode {mode}: c {100 * errors['c']:+.1f} %, k {100 * errors['k']:+.2f} %"
                         f"{cubic}{calibration}")
    return "Errors against the truth — " + "; ".join(sentences) + "."


def _run_text(run: RigIdentification, title: str, out_dir: Path, surfaces: bool) -> list[str]:
    tag = f"{run.name}_{run.library.replace('+', '_')}"
    fig13 = plot_fit_against_terms({f"mode {m}": r for m, r in run.results.items()},
                                   out_dir / f"identification_{tag}_fit_vs_terms.png")
    parts = [f"### {title}", "", "Linear terms from the nonlinear fit (Table 2):", "", _table2(run), "",
             "Nonlinear coefficients (Table 3; 0 = not selected; terms of the retained modes "
             f"{', '.join(str(list(r.equation.settings.modes)) for r in run.results.values())}):", "",
             _table3(run), "", _accuracy(run), "", f"![fit against terms]({fig13.name})", ""]
    if surfaces:
        for mode, result in run.results.items():
            figure = plot_restoring_surface(result, out_dir / f"identification_{tag}_surface_{mode}.png")
            parts += [f"![mode {mode} surface]({figure.name})", ""]
    model = run.model()
    return parts + ["Identified extended modal model (Eq. 15 analogue):", "", "```", model.text(), "```", "",
                    "Direct-only submodel (Eq. 16 analogue):", "", "```", model.direct_only().text(), "```",
                    ""]


def section(out_dir: Path, quick: bool = False, wing_modal: ModalModel | None = None) -> tuple[str, dict]:
    """Markdown section of the NL-RDM identification on both rigs, its figures, its numbers.

    ``quick`` changes nothing here: the bursts and searches take about ten seconds.
    ``wing_modal`` is the linear stage's modal model of the wing (the rig's exact modes if None):
    the modal transform uses it, as it would on a real test.
    """
    out_dir = Path(out_dir)
    linear = {"replica": None, "wing": wing_modal}
    rigs = {"replica": replica_rig(), "wing": wing_rig()}
    parts = ["## NL-RDM identification of modes 1-3 (Tables 2-3, Figs. 13-16, Eqs. 15-16)", "",
             "Each nonlinear mode is driven by an appropriated burst (Eq. 13's chirp for modes 1 and 2, "
             f"Eq. 8's triangular sine for mode 3) with the rig's MMIF pattern and {100 * NOISE:.1f} % "
             "sensor noise; accelerations are transformed to modal space and integrated in the frequency "
             "domain, and every subset of the library is fitted on a random half of the samples "
             f"(seed {SEED}) and scored on the other half. The chosen model is the smallest whose "
             "validation NMSE is within the search's tolerance of the best (Fig. 13: circles); the bare "
             "minimum would add terms that buy 1e-5 % or less. The wing's modal transform uses the modal "
             "model of the linear stage above"
             + (" (PolyMAX on the burst-random FRFs)." if wing_modal is not None else
                " — here the rig's exact modes."), "",
             "Simulation NMSE is given beside the true equation's own score on the same record: a chirp "
             "that takes a hardening mode up its backbone to the jump makes the simulated response so "
             "sensitive that even the exact equation, integrated with the measured responses of the "
             "other modes as inputs, can score tens of percent. The equation error has no such drift, "
             "which is why the search ranks by it.", ""]
    numbers: dict = {}
    for name, library, retained, title in RUNS:
        run = identify_rig(rigs[name], library=library, retained=retained, linear=linear[name])
        parts += _run_text(run, title, out_dir, surfaces=library != "cubic" or name == "replica")
        numbers[f"{name}/{library}"] = {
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
