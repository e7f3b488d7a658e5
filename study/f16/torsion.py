"""NL-RDM on the F-16's wing-torsion mode: estimated on sweep levels 3, 5, 7, tested on 2, 4, 6.

Pipeline: levels → decimate (400 → 100 Hz: the 7.3 Hz mode and its third harmonic lie far below
50 Hz) → linear modal model of the lowest estimation level → torsion coordinate (band-limited
modal filter, :mod:`study.f16.coordinate`) → fit window = the sweep's passage through the
resonance → Eq. 10 on the three levels jointly (:func:`nlrdm.nonlinear.identify.identify`, one
split per level) → the ladder of effects, each rung accepted on the estimation levels alone
(block-validation equation error and simulated e_RMS both fall; passive models only; a Jenkins
library also searched with its stuck stiffness held at level 1's) → every rung's residual loop and
``diagnose`` verdict on the estimation levels → each model simulated at the three sensors from
the test force (:mod:`study.f16.sensors`) and scored with the benchmark's e_RMS.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.signal

from nlrdm.errors import IdentificationError
from nlrdm.metrics import nmse
from nlrdm.model.equation import ModalEquation
from nlrdm.model.settings import DEFAULT_SEED, Settings
from nlrdm.model.terms import parse_term
from nlrdm.nonlinear.identify import Identification, identify, joint_problem, regression_problem
from nlrdm.nonlinear.library import EFFECTS, effect, effects_of
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.exhaustive import exhaustive_search
from nlrdm.nonlinear.selection.rules import choose_size
from nlrdm.nonlinear.states import modal_states
from nlrdm.records import ModalRecord, PhysicalRecord
from study.f16.data import decimate
from study.f16.evaluation import LevelScore, score_level
from study.f16.sensors import ModalBasis, simulate_sensors

PASSAGE_HZ = (6.4, 7.9)
"""Band of the force's instantaneous frequency whose passage is fitted: the torsion resonance at
every level (7.32 Hz at level 1 to 6.97 Hz at level 7) and the down-sweep's lag."""
BAND_HZ = (6.3, 8.3)
"""Band of G, the filter on every side of Eq. 10 (quarter-octave tapers outside)."""
SCORE_DECIMATION = 2
"""Simulations run at 100 Hz are scored at 50 Hz, the rate of the NARX peer."""
LADDER_EFFECTS = ("cubic_stiffness", "quadratic_stiffness", "quadratic_damping", "cubic_damping",
                  "coulomb_friction", "freeplay", "jenkins_joint", "iwan_joint",
                  "clearance_positive", "clearance_negative")
"""Catalog effects the ladder may add (those of the catalog present in this version)."""
BALANCE = True
"""Every estimation level weighs the same in the joint least squares (rows divided by the RMS of
its target): unweighted, level 7 dominates and the fit is a high-amplitude one that the lower
test levels cannot use."""
MIN_GAIN = 0.05
"""A rung is added only if it lowers the estimation-level validation NMSE by this fraction."""
SPLIT = "blocks"
"""Contiguous validation blocks per estimation level: a random half split of a sweep validates
each row on its neighbours, which the model was trained on, so extra terms are barely penalised
(with it the ladder kept a clearance on top of the Iwan joint, which the test levels refused)."""
ANCHOR_LEVEL = 1
"""The near-linear level whose linear modal model gives the stuck-joint (small-amplitude) stiffness;
not a test level."""


@dataclass(frozen=True)
class TorsionData:
    """The torsion problem: records in modal coordinates and their fit windows.

    Parameters
    ----------
    mode : int
        Torsion mode (1-based in the modal model).
    basis : ModalBasis
    estimation, test : dict of int to ModalRecord
        Torsion coordinate of each level.
    physical : dict of int to PhysicalRecord
        Every level's decimated physical record.
    window_s : dict of int to (float, float)
        Per level, the fitted passage (s).
    band_hz : (float, float)
    """

    mode: int
    basis: ModalBasis
    estimation: Mapping[int, ModalRecord]
    test: Mapping[int, ModalRecord]
    physical: Mapping[int, PhysicalRecord]
    window_s: Mapping[int, tuple[float, float]]
    band_hz: tuple[float, float]


def torsion_mode(basis: ModalBasis, near_hz: float = 7.3) -> int:
    """The mode of the modal model nearest `near_hz` (the wing torsion), 1-based."""
    return int(np.argmin(np.abs(basis.freq_hz - near_hz))) + 1


def linear_equation(data: TorsionData, seed: int = DEFAULT_SEED) -> ModalEquation:
    """The linear torsion equation (``c``, ``k``) fitted jointly on the estimation levels.

    The ladder's first rung: the best linear model of the same rows of Eq. 10.
    """
    records, states = _estimation_states(data)
    problem = joint_problem(records, states, [], seed, SPLIT, balance=BALANCE)
    selection = Selection.refit(problem, "linear", (), 0.0)
    return _equation(data, selection, ())


def identify_torsion(data: TorsionData, effects: Sequence[str],
                     seed: int = DEFAULT_SEED) -> Identification:
    """NL-RDM on the estimation levels jointly, the torsion mode alone retained, `effects` added."""
    records = list(data.estimation.values())
    start, stop = _common_window(data)
    return identify(records, library="linear", add=list(effects), modes=(data.mode,), seed=seed,
                    band_hz=data.band_hz, start=start, stop=stop, balance=BALANCE, split=SPLIT)


def _common_window(data: TorsionData) -> tuple[float, float]:
    """One window for the estimation levels (one sweep profile): their windows' intersection."""
    windows = [data.window_s[level] for level in data.estimation]
    return max(w[0] for w in windows), min(w[1] for w in windows)


def _estimation_states(data: TorsionData):
    start, stop = _common_window(data)
    records = list(data.estimation.values())
    return records, [modal_states(r, data.band_hz, start, stop) for r in records]


def _equation(data: TorsionData, selection: Selection, effects: tuple[str, ...]) -> ModalEquation:
    start, stop = _common_window(data)
    return ModalEquation(
        mode=data.mode, mass=float(data.basis.mass[data.mode - 1]), c=selection.forced["c"],
        k=selection.forced["k"], terms=dict(selection.coefficients), effects=effects,
        validation={"nmse_equation": selection.nmse_valid},
        settings=Settings(band_hz=data.band_hz, modes=(data.mode,), start=start, stop=stop,
                          split=SPLIT))


def selection_equation(data: TorsionData, selection: Selection) -> ModalEquation:
    """The torsion equation a selection method chose (its effects named from its terms)."""
    effects = effects_of([parse_term(t) for t in selection.terms], data.mode)
    return _equation(data, selection, effects)


def test_nmse(data: TorsionData, equation: ModalEquation, level: int) -> float:
    """Equation NMSE (%) of Eq. 10 over a test level's whole passage (every row held out)."""
    record = data.test[level]
    states = modal_states(record, data.band_hz, *data.window_s[level])
    terms = [parse_term(name) for name in equation.terms]
    problem = regression_problem(record, states, terms, DEFAULT_SEED)
    coefficients = np.array([equation.c, equation.k, *equation.terms.values()])
    rows = np.arange(problem.y.size)
    return nmse(problem.y, problem.design(range(len(terms)), rows) @ coefficients)


def score_simulation(data: TorsionData, method: str, equation: ModalEquation | None,
                     level: int) -> LevelScore:
    """e_RMS of the sensors simulated from the test force (`equation` replacing the torsion's
    linear equation; None: the linear modal model), at the NARX's 50 Hz."""
    physical = data.physical[level]
    simulated = simulate_sensors(data.basis, physical.force, physical.dt, equation)
    slow = _slow(physical)
    accel = scipy.signal.decimate(simulated.accel, SCORE_DECIMATION, axis=0) \
        if simulated.diverged_at is None else np.full(slow.accel.shape, np.inf)
    return score_level(method, "sweep", level, "simulation", slow, accel)


def _slow(record: PhysicalRecord) -> PhysicalRecord:
    return decimate(record, SCORE_DECIMATION)


def passivity(c: float, coefficients: Mapping[str, float]) -> str | None:
    """Why a torsion equation is not a passive joint model, or None if it is.

    A ground-vibration-test structure at rest is passive: its viscous damping ``c`` is
    nonnegative, a Jenkins element's joint stiffness (a ``slip`` coefficient) is nonnegative, and
    a dissipative term (dry friction ``tanh(v)``, ``v^3``, ``v*|v|``) opposes the motion. A fit
    that lowers the equation error with a negative one trades one dissipation for another inside
    the fitted passage (friction for viscous damping, say) and has no physical reading outside it.
    """
    if c < 0.0:
        return f"negative viscous damping c = {c:.3g} N s/m"
    for name, value in coefficients.items():
        kinds = {f.kind for f in parse_term(name).factors}
        joint = "slip" in kinds
        dissipative = bool(kinds) and kinds <= {"v", "absv", "tanh", "sign"}
        if (joint or dissipative) and value < 0.0:
            return f"negative {'joint stiffness' if joint else 'dissipation'} {name} = {value:.3g}"
    return None


def small_amplitude_stiffness(data: TorsionData, freq_hz: float) -> float:
    """``k0 = m (2 pi f)^2`` (N/m): the torsion's stiffness at a near-linear level's frequency,
    with the modal mass of the torsion coordinate (a frequency does not depend on the shapes'
    normalisation, a modal mass does)."""
    return float(data.basis.mass[data.mode - 1] * (2 * np.pi * freq_hz) ** 2)


def _slip_columns(problem: RegressionProblem) -> np.ndarray:
    return np.array([any(f.kind == "slip" for f in parse_term(n).factors) for n in problem.names],
                    dtype=bool)


def admissible_selection(problem: RegressionProblem, k0: float | None = None) -> Selection | None:
    """The structure search on `problem` among passive models (:func:`passivity`), the
    small-amplitude stiffness held at `k0` if given.

    From rest a Jenkins element is stuck, ``slip(p, d) = p``: at vanishing amplitude the modal
    stiffness is ``k + sum A_slip``. Writing ``k = k0 - sum A_slip`` moves ``k0 p`` to the target
    and turns each slip column into ``slip(p, d) - p`` (the stiffness a slipping element loses);
    ``c`` stays free. A size whose best subset is not passive is refused before the tolerance
    rule picks the size among the others, on the problem's validation rows.

    Returns
    -------
    Selection or None
        Coefficients of the original columns (``k`` recovered), scored on the original problem;
        None if no size is passive.
    """
    p = problem.forced[:, problem.forced_names.index("k")]
    v = problem.forced[:, problem.forced_names.index("c")]
    slip = _slip_columns(problem)
    if k0 is None:
        searched = problem
    else:
        searched = RegressionProblem(problem.theta - np.outer(p, slip), problem.y - k0 * p,
                                     v[:, None], problem.names, ("c",), problem.train,
                                     problem.valid)
    front = exhaustive_search(searched).best_per_size
    fits = [searched.fit(b.columns) for b in front]
    n_forced = len(searched.forced_names)
    passive = [passivity(float(a[0]), {problem.names[j]: float(x)
                                       for j, x in zip(b.columns, a[n_forced:])}) is None
               for a, b in zip(fits, front)]
    if not any(passive):
        return None
    chosen = choose_size(np.array([b.nmse if ok else np.inf for b, ok in zip(front, passive)]))
    best, a = front[chosen], fits[chosen]
    if k0 is None:
        return Selection.from_coefficients(problem, "exhaustive_passive", best.columns, a, 0.0,
                                           {"rule": "tolerance, passive"})
    k = k0 - float(np.sum(a[1:][slip[list(best.columns)]]))
    return Selection.from_coefficients(problem, "exhaustive_anchored", best.columns,
                                       np.array([a[0], k, *a[1:]]), 0.0,
                                       {"k0": k0, "rule": "tolerance, passive"})


def anchored_selection(problem: RegressionProblem, k0: float) -> Selection | None:
    """:func:`admissible_selection` with the small-amplitude stiffness held at `k0`."""
    return admissible_selection(problem, k0)


@dataclass(frozen=True)
class Candidate:
    """One model a rung of the ladder tried, on the estimation levels only.

    Parameters
    ----------
    step : str
        The effect added.
    anchored : bool
        Whether the search held ``k + sum A_slip`` at the small-amplitude stiffness.
    equation : ModalEquation or None
        The passive model chosen (None if no size is passive).
    free : dict
        What the unconstrained search chose on the same problem: ``c``, ``terms``,
        ``nmse_estimation`` and why it is not passive (``passive`` None if it is).
    nmse_estimation : float
        Block-validation NMSE (%) of Eq. 10 on the estimation levels (inf without a model).
    e_rms_estimation : float or None
        Mean relative e_RMS of the three sensors simulated on the estimation levels (computed
        only when the equation error passed; inf if the simulation diverged).
    verdict : str
        ``"accepted"`` or why it was refused.
    """

    step: str
    anchored: bool
    equation: ModalEquation | None
    free: dict
    nmse_estimation: float
    e_rms_estimation: float | None
    verdict: str

    def to_dict(self) -> dict:
        """JSON form."""
        return {"step": self.step, "anchored": self.anchored,
                "terms": None if self.equation is None else dict(self.equation.terms),
                "c": None if self.equation is None else self.equation.c,
                "nmse_estimation": _json_float(self.nmse_estimation),
                "e_rms_estimation": _json_float(self.e_rms_estimation), "free": self.free,
                "verdict": self.verdict}


def _json_float(value: float | None) -> float | None:
    return None if value is None or not np.isfinite(value) else float(value)


@dataclass(frozen=True)
class Rung:
    """One rung of the held-out ladder.

    Parameters
    ----------
    added : str or None
        The effect this rung added (None: the linear start).
    equation : ModalEquation
        The model identified with every step so far, on the estimation levels.
    nmse_estimation : float
        Its block-validation NMSE (%) of Eq. 10 on the estimation levels (what accepted it).
    e_rms_estimation : dict of int to LevelScore
        Its simulation e_RMS on each estimation level (what accepted it too).
    nmse_test : dict of int to float
        Equation NMSE (%) per test level (scores only).
    e_rms_test : dict of int to LevelScore
        Simulation e_RMS per test level (scores only).
    tried : tuple of Candidate
        What the next rung tried, best equation error first (empty on the last rung if the
        ladder stopped at ``max_rungs``).
    residual : dict
        The residual restoring force on the estimation levels and its loop against the
        displacement (:func:`residual_loops`), and ``diagnose``'s verdict per level.
    anchored : bool
        Whether ``k + sum A_slip`` is held at the small-amplitude stiffness (from this rung on).
    """

    added: str | None
    equation: ModalEquation
    nmse_estimation: float
    e_rms_estimation: Mapping[int, LevelScore]
    nmse_test: Mapping[int, float]
    e_rms_test: Mapping[int, LevelScore]
    tried: tuple[Candidate, ...] = ()
    residual: Mapping = field(default_factory=dict)
    anchored: bool = False

    @property
    def e_rms_estimation_mean(self) -> float:
        """Mean relative e_RMS over the estimation levels and the three sensors."""
        return _mean_relative(self.e_rms_estimation)

    def to_dict(self) -> dict:
        """The DESIGN.md ``diagnosis.rungs`` row (``effect``, ``terms``, ``nmse_test``,
        ``e_rms_test``) and what chose it."""
        return {"effect": self.added or "linear", "terms": dict(self.equation.terms),
                "c": self.equation.c, "k": self.equation.k, "anchored": self.anchored,
                "nmse_estimation": self.nmse_estimation,
                "e_rms_relative_estimation": {str(k): list(s.e_rms_relative)
                                              for k, s in self.e_rms_estimation.items()},
                "e_rms_estimation_mean": _json_float(self.e_rms_estimation_mean),
                "nmse_test": {str(k): v for k, v in self.nmse_test.items()},
                "e_rms_test": {str(k): list(s.e_rms) for k, s in self.e_rms_test.items()},
                "e_rms_relative_test": {str(k): list(s.e_rms_relative)
                                        for k, s in self.e_rms_test.items()},
                "tried_next": [c.to_dict() for c in self.tried],
                "residual": dict(self.residual)}


def _mean_relative(scores: Mapping[int, LevelScore]) -> float:
    return float(np.mean([s.e_rms_relative for s in scores.values()]))


def estimation_scores(data: TorsionData, equation: ModalEquation) -> dict[int, LevelScore]:
    """The sensors simulated from the force of each estimation level (free run, e_RMS)."""
    return {level: score_simulation(data, "nlrdm", equation, level) for level in data.estimation}


def _candidates(added: Sequence[str], effects: Sequence[str]) -> list[str]:
    return [name for name in effects
            if name in EFFECTS and name not in added and effect(name).identifiable]


def _try(data: TorsionData, step: str, ident: Identification, k0: float | None) -> Candidate:
    """The passive (and, with `k0`, anchored) model of an identification's problem."""
    free = ident.equation
    free_row = {"c": free.c, "k": free.k, "terms": dict(free.terms),
                "nmse_estimation": float(free.validation["nmse_equation"]),
                "passive": passivity(free.c, free.terms)}
    selection = admissible_selection(ident.problem, k0)
    if selection is None:
        return Candidate(step, k0 is not None, None, free_row, float("inf"), None,
                         "no passive model")
    return Candidate(step, k0 is not None, selection_equation(data, selection), free_row,
                     selection.nmse_valid, None, "")


def climb(data: TorsionData, k0: float, max_rungs: int = 4, seed: int = DEFAULT_SEED,
          effects: Sequence[str] = LADDER_EFFECTS) -> tuple[list[Rung], Identification | None]:
    """From the linear model, add the step the estimation levels ask for, rung by rung.

    At each rung every catalog effect not yet in is tried (NL-RDM on the estimation levels with
    it added, the search restricted to passive models, :func:`admissible_selection`); a library
    with a Jenkins element is searched twice, free and with ``k + sum A_slip`` held at `k0` (the
    small-amplitude stiffness of the near-linear level), and once a rung is anchored every later
    one is. The candidates are taken best estimation-level
    block-validation NMSE first; the first that lowers the last rung's by :data:`MIN_GAIN` *and*
    lowers the mean relative e_RMS of the sensors simulated on the estimation levels is the next
    rung (the rule of ``nlrdm.diagnosis.diagnose(accept="simulation")``, on the benchmark's own
    figure of merit). The test levels are not read.

    Returns
    -------
    rungs : list of Rung
        Scored on the estimation levels only (``nmse_test``, ``e_rms_test`` empty).
    last : Identification or None
        The identification whose problem holds the last rung's library (None: linear).
    """
    linear = linear_equation(data, seed)
    rungs = [Rung(None, linear, float(linear.validation["nmse_equation"]),
                  estimation_scores(data, linear), {}, {})]
    added: list[str] = []
    anchored, last = False, None
    while len(rungs) < max_rungs:
        tried = []
        for name in _candidates(added, effects):
            try:
                ident = identify_torsion(data, [*added, name], seed)
            except IdentificationError:
                continue
            slips = bool(_slip_columns(ident.problem).any())
            for held in (True,) if anchored else (False, True) if slips else (False,):
                tried.append((_try(data, name, ident, k0 if held else None), ident))
        tried.sort(key=lambda item: item[0].nmse_estimation)
        chosen, judged = None, []
        for candidate, ident in tried:
            if candidate.equation is None:
                judged.append(candidate)
                continue
            if chosen is not None:
                judged.append(replace(candidate, verdict="not judged: a better one was accepted"))
                continue
            if candidate.nmse_estimation > (1 - MIN_GAIN) * rungs[-1].nmse_estimation:
                judged.append(replace(candidate, verdict=(
                    f"equation error {candidate.nmse_estimation:.4f} % does not fall "
                    f"{100 * MIN_GAIN:g} % below {rungs[-1].nmse_estimation:.4f} %")))
                continue
            scores = estimation_scores(data, candidate.equation)
            mean = _mean_relative(scores)
            before = rungs[-1].e_rms_estimation_mean
            if not mean < before:
                judged.append(replace(candidate, e_rms_estimation=mean, verdict=(
                    f"simulation e_RMS on the estimation levels rises ({_percent(mean)} against "
                    f"{_percent(before)})")))
                continue
            judged.append(replace(candidate, e_rms_estimation=mean, verdict="accepted"))
            chosen = (candidate, ident, scores)
        rungs[-1] = replace(rungs[-1], tried=tuple(judged))
        if chosen is None:
            break
        candidate, ident, scores = chosen
        anchored = anchored or candidate.anchored
        added.append(candidate.step)
        last = ident
        rungs.append(Rung(candidate.step, candidate.equation, candidate.nmse_estimation, scores,
                          {}, {}, anchored=anchored))
    return rungs, last


def _percent(value: float) -> str:
    return "diverged" if not np.isfinite(value) else f"{100 * value:.2f} %"


def score_rung(data: TorsionData, rung: Rung) -> Rung:
    """The rung scored on the test levels (equation NMSE and simulation e_RMS): scores only."""
    return replace(rung, nmse_test={level: test_nmse(data, rung.equation, level) for level in data.test},
                   e_rms_test={level: score_simulation(data, "nlrdm", rung.equation, level)
                               for level in data.test})


def held_out_ladder(data: TorsionData, k0: float, max_rungs: int = 4, seed: int = DEFAULT_SEED,
                    effects: Sequence[str] = LADDER_EFFECTS,
                    diagnose_rungs: bool = True) -> tuple[list[Rung], Identification | None]:
    """:func:`climb` on the estimation levels, each rung's residual diagnosed there
    (:func:`residual_loops`), then every rung scored on the test levels."""
    rungs, last = climb(data, k0, max_rungs, seed, effects)
    if diagnose_rungs:
        rungs = [replace(r, residual=residual_loops(data, r.equation, effects)) for r in rungs]
    return [score_rung(data, r) for r in rungs], last


def residual_loops(data: TorsionData, equation: ModalEquation,
                   effects: Sequence[str] = LADDER_EFFECTS) -> dict:
    """The rung's residual restoring force on each estimation level, and what the catalog says.

    Per level: the residual of Eq. 10 with the rung's own coefficients over the fitted passage,
    its RMS against the measured restoring force's, how much of it loops against the
    displacement (:func:`nlrdm.diagnosis.residuals.residual_loop`: the half difference between
    loading and unloading at the same displacement and cycle amplitude), and the verdict of
    :func:`nlrdm.diagnosis.suspects.diagnose` (``accept="simulation"``) on that level, which
    refits the rung's terms freely on the level's validation blocks and tries every catalog
    effect of `effects` on its residual.
    """
    from nlrdm.diagnosis.residuals import residual_loop
    from nlrdm.diagnosis.suspects import diagnose

    start, stop = _common_window(data)
    terms = [parse_term(n) for n in equation.terms]
    coefficients = np.array([equation.c, equation.k, *equation.terms.values()])
    r = data.mode - 1
    out = {}
    for level, record in data.estimation.items():
        states = modal_states(record, data.band_hz, start, stop)
        problem = regression_problem(record, states, terms, DEFAULT_SEED, SPLIT)
        residual = problem.y - problem.design(range(len(terms)), np.arange(problem.y.size)) @ coefficients
        rows = np.flatnonzero(states.window)
        loop = residual_loop(states.p[rows, r], states.v[rows, r], residual)
        report = diagnose(record, equation, effects=effects, accept="simulation")
        top = report.suspects[0] if report.suspects else None
        out[str(level)] = {
            "residual_share": float(np.sqrt(np.mean(residual**2)) / np.sqrt(np.mean(problem.y**2))),
            "loop_share": loop.share, "loop_rms_n": loop.rms,
            "history_dependent": loop.history_dependent,
            "diagnose": {"nmse": report.nmse, "loop_share": report.loop.share,
                         "verdict": report.verdict, "accepted": None if report.accepted is None
                         else report.accepted.effect,
                         "top_suspect": None if top is None else top.effect,
                         "top_terms": None if top is None else list(top.terms),
                         "top_nmse_after": None if top is None else top.nmse_after,
                         "simulation_windows": report.simulation_windows,
                         "simulation_windows_after": report.simulation_windows_after,
                         "unexplained": report.unexplained}}
    return out
