"""NL-RDM on the F-16's wing-torsion mode: estimated on sweep levels 3, 5, 7, tested on 2, 4, 6.

Pipeline: levels → decimate (400 → 100 Hz: the 7.3 Hz mode and its third harmonic lie far below
50 Hz) → linear modal model of the lowest estimation level → torsion coordinate (band-limited
modal filter, :mod:`study.f16.coordinate`) → fit window = the sweep's passage through the
resonance → Eq. 10 on the three levels jointly (:func:`nlrdm.nonlinear.identify.identify`, one
split per level) → held-out ladder of effects → each model simulated at the three sensors from
the test force (:mod:`study.f16.sensors`) and scored with the benchmark's e_RMS.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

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
        settings=Settings(band_hz=data.band_hz, modes=(data.mode,), start=start, stop=stop))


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


@dataclass(frozen=True)
class Rung:
    """One rung of the held-out ladder.

    Parameters
    ----------
    added : str or None
        The effect this rung added (None: the linear start).
    equation : ModalEquation
        The model identified with every effect added so far, on the estimation levels.
    nmse_estimation : float
        Its validation NMSE (%) of Eq. 10 on the estimation levels (what chose the effect).
    nmse_test : dict of int to float
        Equation NMSE (%) per test level.
    e_rms_test : dict of int to LevelScore
        Simulation e_RMS per test level.
    """

    added: str | None
    equation: ModalEquation
    nmse_estimation: float
    nmse_test: Mapping[int, float]
    e_rms_test: Mapping[int, LevelScore]

    def to_dict(self) -> dict:
        """The DESIGN.md ``diagnosis.rungs`` row."""
        return {"effect": self.added or "linear", "terms": dict(self.equation.terms),
                "c": self.equation.c, "k": self.equation.k,
                "nmse_estimation": self.nmse_estimation,
                "nmse_test": {str(k): v for k, v in self.nmse_test.items()},
                "e_rms_test": {str(k): list(s.e_rms) for k, s in self.e_rms_test.items()},
                "e_rms_relative_test": {str(k): list(s.e_rms_relative)
                                        for k, s in self.e_rms_test.items()}}


def _rung(data: TorsionData, added: str | None, equation: ModalEquation) -> Rung:
    return Rung(added, equation, float(equation.validation["nmse_equation"]),
                {level: test_nmse(data, equation, level) for level in data.test},
                {level: score_simulation(data, "nlrdm", equation, level) for level in data.test})


def held_out_ladder(data: TorsionData, max_rungs: int = 4,
                    seed: int = DEFAULT_SEED) -> tuple[list[Rung], Identification | None]:
    """From the linear model, add the effect the estimation levels ask for, rung by rung.

    At each rung every catalog effect not yet in is tried (NL-RDM on the estimation levels with
    it added); the one with the least estimation-level validation NMSE is kept if it lowers the
    previous rung's by at least :data:`MIN_GAIN`. Every rung is scored on the test levels, which
    never choose anything.

    Returns
    -------
    rungs : list of Rung
    last : Identification or None
        The last rung's identification (None if no effect was added).
    """
    rungs = [_rung(data, None, linear_equation(data, seed))]
    added: list[str] = []
    last = None
    while len(rungs) < max_rungs:
        tried = {}
        for name in _candidates(added):
            try:
                tried[name] = identify_torsion(data, [*added, name], seed)
            except IdentificationError:
                continue
        if not tried:
            break
        best = min(tried, key=lambda n: tried[n].equation.validation["nmse_equation"])
        if tried[best].equation.validation["nmse_equation"] > (1 - MIN_GAIN) * rungs[-1].nmse_estimation:
            break
        added.append(best)
        last = tried[best]
        rungs.append(_rung(data, best, last.equation))
    return rungs, last


def _candidates(added: Sequence[str]) -> list[str]:
    return [name for name in LADDER_EFFECTS
            if name in EFFECTS and name not in added and effect(name).identifiable]


def small_amplitude_stiffness(data: TorsionData, freq_hz: float) -> float:
    """``k0 = m (2 pi f)^2`` (N/m): the torsion's stiffness at a near-linear level's frequency,
    with the modal mass of the torsion coordinate (a frequency does not depend on the shapes'
    normalisation, a modal mass does)."""
    return float(data.basis.mass[data.mode - 1] * (2 * np.pi * freq_hz) ** 2)


def anchored_selection(problem: RegressionProblem, k0: float) -> Selection | None:
    """The structure search on `problem` with the small-amplitude stiffness held at `k0`.

    From rest a Jenkins element is stuck, ``slip(p, d) = p``: at vanishing amplitude the modal
    stiffness is ``k + sum A_slip``. Writing ``k = k0 - sum A_slip`` moves ``k0 p`` to the target
    and turns each slip column into ``slip(p, d) - p`` (the stiffness a slipping element loses);
    ``c`` stays free. A slip coefficient is a joint stiffness, so a size whose best subset has a
    negative one is refused (no physical Iwan reading) before the tolerance rule picks the size.

    Returns
    -------
    Selection or None
        Coefficients of the original columns (``k`` recovered), scored on the original problem;
        None if no size has nonnegative slip coefficients.
    """
    p = problem.forced[:, problem.forced_names.index("k")]
    v = problem.forced[:, problem.forced_names.index("c")]
    slip = np.array([any(f.kind == "slip" for f in parse_term(n).factors) for n in problem.names])
    theta = problem.theta - np.outer(p, slip)
    anchored = RegressionProblem(theta, problem.y - k0 * p, v[:, None], problem.names, ("c",),
                                 problem.train, problem.valid)
    front = exhaustive_search(anchored).best_per_size
    fits = [anchored.fit(b.columns) for b in front]
    physical = [not np.any(a[1:][slip[list(b.columns)]] < 0) for a, b in zip(fits, front)]
    if not any(physical):
        return None
    chosen = choose_size(np.array([b.nmse if ok else np.inf for b, ok in zip(front, physical)]))
    best, a = front[chosen], fits[chosen]
    k = k0 - float(np.sum(a[1:][slip[list(best.columns)]]))
    return Selection.from_coefficients(problem, "exhaustive_anchored", best.columns,
                                       np.array([a[0], k, *a[1:]]), 0.0,
                                       {"k0": k0, "rule": "tolerance, nonnegative slip"})


def anchored_rung(data: TorsionData, last: Identification, k0: float) -> Rung | None:
    """The last rung's library re-searched with the stuck-joint stiffness held at `k0`
    (:func:`anchored_selection`): the model then tends to the near-linear level's torsion as the
    amplitude vanishes, instead of to ``k + sum A_slip``. None if the last rung has no slip term
    (nothing to anchor) or every size has a negative joint stiffness."""
    if not any(f.kind == "slip" for n in last.problem.names for f in parse_term(n).factors):
        return None
    selection = anchored_selection(last.problem, k0)
    if selection is None:
        return None
    equation = selection_equation(data, selection)
    return _rung(data, "small_amplitude_anchor", equation)
