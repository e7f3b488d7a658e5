"""NL-RDM on both rigs, modes 1-3: the report's Tables 2-3, Figs. 13-16 and Eqs. 15-16 analogues."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nlrdm.linear.modal import ModalModel
from nlrdm.model.equation import ExtendedModalModel, ModalEquation
from nlrdm.model.terms import parse_term
from nlrdm.nonlinear.identify import Identification, identify, regression_problem, simulation_scores
from nlrdm.nonlinear.library import build_library, library_effects
from nlrdm.nonlinear.regression import Selection, lstsq_scaled
from nlrdm.nonlinear.states import free_decay_start, modal_states
from nlrdm.nonlinear.transform import to_modal
from nlrdm.plotting.identification import plot_fit_against_terms, plot_restoring_surface
from nlrdm.records import ModalRecord
from study.rigs import NONLINEAR_MODES
from study.rigs.burst import BurstTest, Rig, appropriated_burst, burst_force, rig_name
from study.rigs.replica import replica_rig
from study.rigs.wing import RigModes, WingRig, wing_rig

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
                 linear: ModalModel | RigModes | None = None,
                 reuse: RigIdentification | None = None) -> RigIdentification:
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
    reuse : RigIdentification, optional
        A run of the same rig, noise, seed and modal model whose bursts and modal records are
        taken as they are (another library on the same data, without simulating it again).
    """
    linear = rig.modes(5) if linear is None else linear
    tests, records, results = {}, {}, {}
    for mode in NONLINEAR_MODES:
        if reuse is not None:
            tests[mode], records[mode] = reuse.tests[mode], reuse.records[mode]
        else:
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
    runs = {}
    for name, library, retained, title in RUNS:
        same_data = next((r for r in runs.values() if r.name == name), None)
        run = identify_rig(rigs[name], library=library, retained=retained, linear=linear[name],
                           reuse=same_data)
        runs[f"{name}/{library}"] = run
        parts += _run_text(run, title, out_dir, surfaces=library != "cubic" or name == "replica")
        numbers[f"{name}/{library}"] = {
            mode: {"equation": r.equation.to_dict(), "truth": run.truth[mode],
                   "burst": {"kind": run.tests[mode].kind, "level_N": run.tests[mode].level,
                             "freq_hz": list(run.tests[mode].freq_hz)}}
            for mode, r in run.results.items()}
    text, numbers["damping_mode1"] = damping_mode1(runs["wing/quadratic+cubic"], runs["wing/cubic"],
                                                   rigs["wing"])
    return "\n".join(parts + text), numbers


def relative_errors(equation: ModalEquation, truth: dict[str, float]) -> dict[str, float]:
    """Relative error of ``c``, ``k`` and every identified term that the truth has."""
    found = {"c": equation.c, "k": equation.k, **equation.terms}
    return {name: float(value / truth[name] - 1.0) for name, value in found.items()
            if truth.get(name) and np.isfinite(value)}


# --- mode-1 damping of the wing: what biases it and how to get it right ------------------------

#: Relative error of c the mode-1 damping should meet (issue 13).
DAMPING_TARGET = 0.05


def refit_linear(record: ModalRecord, states, names: list[str], lo: float, hi: float,
                 fixed: dict[str, float] | None = None, seed: int = SEED) -> tuple[float, float]:
    """``c`` and ``k`` of Eq. 10 with the terms ``names``, refitted on the training samples in [lo, hi).

    The record's states, band filter and seeded random half split are those of the identification;
    only the fitted instants change. With ``fixed`` the nonlinear coefficients are held at those
    values (their part subtracted from the target) and only ``c`` and ``k`` are fitted.
    """
    terms = [parse_term(n) for n in names]
    problem = regression_problem(record, states, terms, seed)
    times = record.t[states.window]
    rows = problem.train[(times[problem.train] >= lo) & (times[problem.train] < hi)]
    y = problem.y[rows]
    if fixed is None:
        design = problem.design(tuple(range(len(names))), rows)
    else:
        y = y - problem.theta[rows] @ np.array([fixed[n] for n in names])
        design = problem.forced[rows]
    coefficients = lstsq_scaled(design, y, (*problem.forced_names, *names)[:design.shape[1]])
    return float(coefficients[0]), float(coefficients[1])


def transformed_response(rig: WingRig, linear: ModalModel | RigModes, pattern: np.ndarray,
                         mode: int = 1) -> dict:
    """What the modal transform makes of the LINEAR rig's response at the mode's frequency.

    The rig's exact accelerance at the natural frequency of ``mode``, driven with the burst's
    force pattern, is transformed with the modal model's shapes (pseudo-inverse of the retained
    modes) and compared, mode by mode, with the exact modal response (the rig's own modes). The
    modes the transform leaves out (the rigid-body modes, on their mass line at this frequency:
    in phase with the force) leak into the retained coordinates.

    Returns
    -------
    dict
        ``freq_hz``; ``ratio[j]``: transformed / exact modal acceleration of mode j+1, minus 1
        (real part: the leak in phase with the force); ``rigid_share[j]``: the part of that leak
        the rigid-body modes explain; ``rigid_hz``.
    """
    exact = rig.modes(linear.shapes.shape[1])
    freq = float(exact.freq_hz[mode - 1])
    w = 2.0 * np.pi * freq
    inverse = np.linalg.pinv(linear.shapes)
    transformed = inverse @ rig.frf(np.array([freq])).H[0] @ pattern

    def accel(modes: RigModes) -> np.ndarray:
        force = modes.shapes_at_shakers.T @ pattern
        return -(w**2) * force / (modes.modal_mass * (modes.omega**2 - w**2
                                                      + 2j * modes.zeta * modes.omega * w))

    true = accel(exact)
    rigid = rig.modes(3, flexible=False)
    leak_rigid = inverse @ rigid.shapes @ accel(rigid)
    leak = transformed - true
    return {"freq_hz": freq, "ratio": [float(x) for x in np.real(transformed / true - 1.0)],
            "rigid_share": [float(x) for x in np.real(leak_rigid / leak)],
            "rigid_hz": [float(f) for f in rigid.freq_hz]}


def damping_mode1(run: RigIdentification, cubic: RigIdentification, rig: WingRig
                  ) -> tuple[list[str], dict]:
    """The report's subsection on the wing's mode-1 damping, and its numbers.

    On the section's own mode-1 record, states and split (one noise-free re-run of the burst
    gives the exact modal coordinates, :func:`_exact_modal_record`): ``c``
    refitted with the identified terms on the forced part and on the free decay, without the
    cross-coupling, with the truth's structure (and parts of it), with the truth's coefficients
    fixed; what the transform makes of the linear rig's response; and the full identification
    from the free decay alone (:func:`nlrdm.nonlinear.states.free_decay_start`), both libraries.
    """
    mode, record, result = 1, run.records[1], run.results[1]
    states, truth = result.states, run.truth[1]
    c_true, t1 = truth["c"], run.tests[1].t1
    end = float(record.t[-1]) + 1.0
    decay = free_decay_start(record)
    chosen = sorted(result.equation.terms)
    direct = [n for n in chosen if parse_term(n).modes == (mode,)]
    cross = [n for n in chosen if n not in direct]
    true_terms = [n for n in truth if n not in ("c", "k") and set(parse_term(n).modes) <= {1, 2, 3}]
    fixed = {n: truth[n] for n in true_terms}
    windows = {"whole": (f"{t1:g} s to the end (forced and free)", t1, end),
               "forced": (f"{t1:g} s to {decay:.2f} s (forced)", t1, decay),
               "free": (f"{decay:.2f} s to the end (free decay)", decay, end)}

    def names(terms: list[str]) -> str:
        return ", ".join(f"`{n}`" for n in terms) or "no nonlinear term"

    experiments = [
        ("identified", f"identified (the section's model: {names(chosen)})", "whole", None, None),
        ("chosen_forced", "its terms, refitted on the forced part alone", "forced", chosen, None),
        ("chosen_free", "its terms, refitted on the free decay alone", "free", chosen, None),
        ("chosen_direct", f"its terms without the cross-coupling ({names(direct)})", "whole",
         direct, None),
        ("truth", f"the truth's structure (its {len(true_terms)} terms of modes 1-3, Table 3), "
         "fitted", "whole", true_terms, None),
        ("truth_without_p1p3", "the truth's structure without `p1*p3` (the 2:1 coupling to "
         "mode 3)", "whole", [n for n in true_terms if n != "p1*p3"], None),
        ("truth_without_mode2", "the truth's structure without its terms in mode 2", "whole",
         [n for n in true_terms if 2 not in parse_term(n).modes], None),
        ("truth_fixed_forced", "the truth's terms and coefficients, only c and k fitted",
         "forced", true_terms, fixed),
        ("truth_fixed_free", "the truth's terms and coefficients, only c and k fitted", "free",
         true_terms, fixed),
        ("exact_chosen", "the rig's exact modal coordinates (no transform, no noise), its terms",
         "whole", chosen, None),
        ("exact_truth", "the rig's exact modal coordinates, the truth's structure fitted",
         "whole", true_terms, None),
        ("exact_truth_fixed_forced", "the rig's exact modal coordinates, the truth's terms and "
         "coefficients, only c and k fitted", "forced", true_terms, fixed),
    ]
    exact, exact_states = _exact_modal_record(rig, run.tests[1], states.band_hz)
    rows = []
    for key, label, window, terms, values in experiments:
        _, lo, hi = windows[window]
        data = (exact, exact_states) if key.startswith("exact") else (record, states)
        c = (result.equation.c if terms is None else
             refit_linear(*data, terms, lo, hi, values)[0])
        rows.append({"key": key, "experiment": label, "window": window, "c": c,
                     "error": c / c_true - 1.0})
    recommended = {}
    for library, source in (("quadratic+cubic", run), ("cubic", cubic)):
        found = identify(source.records[1], library=library, seed=SEED, start=decay).equation
        recommended[library] = {"c": found.c, "error": found.c / c_true - 1.0, "k": found.k,
                                "k_error": found.k / source.truth[1]["k"] - 1.0,
                                "terms": dict(found.terms), "start_s": decay}
        rows.append({"key": f"free_decay_{library}", "window": "free", "c": found.c,
                     "error": found.c / c_true - 1.0,
                     "experiment": f"**free decay alone, full search, {library} library** "
                                   f"(`--free-decay`): {names(sorted(found.terms))}"})
    err = {row["key"]: 100 * row["error"] for row in rows}
    table = ["| experiment | fitted samples | c (N s/m) | error vs truth |", "|---|---|---|---|"]
    table += [f"| {row['experiment']} | {windows[row['window']][0]} | {row['c']:.4f} | "
              f"{100 * row['error']:+.2f} % |" for row in rows]
    leak = transformed_response(rig, run.linear, run.tests[1].pattern, mode)
    correlation = _velocity_correlation(record, states, cross, decay) if cross else {}
    ok = all(abs(r["error"]) <= DAMPING_TARGET for r in recommended.values())
    worst = max(abs(r["error"]) for r in recommended.values())
    coupled = (f" (the correlation of `v1` with {names(cross)} is "
               f"{', '.join(f'{x:.3f}' for x in correlation['forced'])} in the forced part, "
               f"{', '.join(f'{x:.3f}' for x in correlation['free'])} in the free decay)"
               if cross else "")
    text = [
        "### Mode-1 damping: what biases it and how to get it right", "",
        f"The wing's mode-1 `c` above is {err['identified']:+.1f} % off the rig's truth "
        f"({c_true:.4f} N s/m). Each row below fits `c` again on the same mode-1 record, states, "
        f"band filter and random half split (seed {SEED}); only the terms or the fitted instants "
        "change. The free decay starts where the appropriated modal force falls for good below "
        f"5 % of its peak ({decay:.2f} s; the burst's ramp-down ends at {run.tests[1].t3:g} s).",
        "", *table, "",
        f"**Cause.** The bias is the forced part's: {err['chosen_forced']:+.1f} % there, "
        f"{err['chosen_free']:+.2f} % in the free decay, with the same terms. While the burst "
        "drives mode 1 the other modes respond at its frequency, off their own resonances, so in "
        "phase with the force, and the force is in phase with mode 1's velocity (that is what "
        "appropriation does; at this level it stays so for the whole chirp, the hardening mode "
        "riding its resonance up the backbone). A coupling term such as `p1^2*p3` then has a "
        "part at mode 1's frequency in phase with `v1`, and `c` and the coupling coefficients "
        f"trade against each other{coupled}; without its cross-coupling the same model gives "
        f"{err['chosen_direct']:+.1f} %. Two things make that trade go wrong, and the rig's exact "
        "modal coordinates (the same burst without noise, projected on the modes by mass "
        "orthogonality, then integrated and band-limited the same way) tell them apart. "
        f"(1) *The structure*: on the exact coordinates the chosen terms give "
        f"{err['exact_chosen']:+.1f} %, the truth's structure {err['exact_truth']:+.2f} %; on the "
        f"measured ones the truth's structure gives {err['truth']:+.2f} %, but "
        f"{err['truth_without_mode2']:+.1f} % without its terms in mode 2 (`p1^2*p2`, `p1*p2`, "
        "...): mode 2 moves less than the 5 % response share that retains a mode, so the library "
        "cannot carry them. (2) *The modal transform*: the truth's terms and coefficients, only "
        f"`c` and `k` fitted on the forced part, give {err['exact_truth_fixed_forced']:+.2f} % on "
        f"the exact coordinates and {err['truth_fixed_forced']:+.1f} % on the measured ones "
        f"({err['truth_fixed_free']:+.2f} % in their free decay). At {leak['freq_hz']:.2f} Hz the "
        f"transformed responses of modes 2 and 3 to the burst's force are "
        f"{100 * leak['ratio'][1]:+.1f} % and {100 * leak['ratio'][2]:+.1f} % off the rig's true "
        "ones (mode 1's: "
        f"{100 * leak['ratio'][0]:+.3f} %): the five flexible shapes' pseudo-inverse puts the "
        "mass-line response of the modes it leaves out, in phase with the force, into them; the "
        f"rigid-body modes at {', '.join(f'{f:.2f}' for f in leak['rigid_hz'])} Hz make "
        f"{100 * leak['rigid_share'][2]:.0f} % of mode 3's leak. The 2:1 internal resonance with "
        f"mode 3 is not it: without `p1*p3` the truth's structure gives "
        f"{err['truth_without_p1p3']:+.2f} %. Nor is the static offset the quadratic stiffness "
        "holds (removed by the band-limited integration): it follows the squared amplitude, so "
        "it is in the free decay too, where `c` is unbiased; its coupling `2 a o p1` is in phase "
        "with `p1` and moves `k` and the cubic term. In the free decay the force is gone and the "
        "other modes ring at their own frequencies, not locked to `v1`.", "",
        "**The way to get it right** at the default level: identify from the free decay alone "
        "(`nlrdm identify ... --free-decay`, or `identify(record, start=free_decay_start(record))`"
        f"). The full search then gives `c` within {100 * worst:.1f} % with both libraries "
        + ("(target 5 %)" if ok else "(NOT within the 5 % target)")
        + "; `k` and the nonlinear terms are then fitted on the decay's amplitudes only (its "
        "validity range), so keep the whole record's model for them. A lower level is the other "
        "way: the chirp then passes the resonance instead of riding it, so less of the record is "
        "driven in phase with the velocity, and the couplings, of higher degree than `c v1`, "
        "weaken faster than the damping force.", ""]
    numbers = {"truth_c": c_true, "free_decay_start_s": decay, "target": DAMPING_TARGET,
               "within_target": ok, "experiments": rows, "transform_at_resonance": leak,
               "velocity_correlation": {"terms": cross, **correlation},
               "recommended": recommended}
    return text, numbers


def _exact_modal_record(rig: WingRig, test: BurstTest, band_hz: tuple[float, float]):
    """The burst's noise-free response in the rig's exact modal coordinates, and its states.

    The force is the burst's without noise; accelerations, velocities and displacements are the
    rig's own modal coordinates (:meth:`~study.rigs.wing.WingRig.modal_response`), band-limited
    with the identification's band, fitted from ``test.t1``.
    """
    force = burst_force(test)
    modes = rig.modes(5)
    p, v, a = rig.modal_response(force)
    record = ModalRecord(t=test.record.t, force=force @ modes.shapes_at_shakers, accel=a,
                         mass=modes.modal_mass, mode=test.mode)
    return record, modal_states(record, band_hz, test.t1)


def _velocity_correlation(record: ModalRecord, states, names: list[str], decay: float
                          ) -> dict[str, list[float]]:
    """Correlation of the mode's band-limited velocity with each term, forced part and free decay."""
    problem = regression_problem(record, states, [parse_term(n) for n in names], SEED)
    times = record.t[states.window]
    out = {}
    for part, rows in (("forced", times < decay), ("free", times >= decay)):
        v = problem.forced[rows, 0]
        out[part] = [float(np.corrcoef(v, problem.theta[rows, j])[0, 1]) for j in range(len(names))]
    return out
