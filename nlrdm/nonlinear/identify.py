"""The nonlinear stage of NL-RDM for one appropriated mode, one step a line (paper sections II, VIII).

modal record → frequency-domain integration → fit window → candidate library → regression of
Eq. 10 on a random half split → exhaustive structure search → modal equation → simulation error.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from nlrdm.errors import IdentificationError, IntegrationError, OptionError
from nlrdm.metrics import mse_paper, nmse
from nlrdm.model.equation import ModalEquation
from nlrdm.model.settings import DEFAULT_SEED, MEASURE_EDGE, Settings
from nlrdm.model.terms import DISPLACEMENT_KINDS, Term, evaluate
from nlrdm.nonlinear.library import build_library, effect, effects_of, library_effects
from nlrdm.nonlinear.parameters import estimate_parameter
from nlrdm.nonlinear.regression import RegressionProblem, Selection, split_samples
from nlrdm.nonlinear.selection.branch_and_bound import branch_and_bound_search
from nlrdm.nonlinear.selection.by_simulation import (
    SIMULATION_TOLERANCE,
    ShootingData,
    choose_by_simulation,
    joined_data,
)
from nlrdm.nonlinear.selection.exhaustive import SearchResult, exhaustive_search
from nlrdm.nonlinear.selection.rules import DEFAULT_SELECT, SELECTS, describe_rule
from nlrdm.nonlinear.states import (
    ModalStates,
    dominant_frequency,
    integration_band,
    measure_band,
    modal_states,
    responding_modes,
    states_in_band,
)
from nlrdm.nonlinear.transform import band_limit
from nlrdm.records import ModalRecord, check_modes
from nlrdm.simulation.models import simulate_mode
from nlrdm.simulation.shooting import DEFAULT_CYCLES, shooting_windows, window_length

#: Above this many candidates the exact search switches from enumeration to branch and bound.
MAX_EXHAUSTIVE = 20
#: Largest model size branch and bound looks for in a large library.
MAX_TERMS_LARGE = 8


@dataclass(frozen=True)
class RecordFit:
    """One record's part in an identification.

    Parameters
    ----------
    record : ModalRecord
    states : ModalStates
        Its modal responses and fitted window.
    problem : RegressionProblem
        Its rows of Eq. 10, with its own split.
    simulated : ndarray, shape (N,) or None
        Simulated modal displacement of the mode (band-limited), None if the model diverged.
    validation : dict
        Its scores on its held-out rows: ``nmse_equation``, ``nmse_simulation`` and
        ``mse_paper`` (or ``unstable``).
    """

    record: ModalRecord
    states: ModalStates
    problem: RegressionProblem
    simulated: np.ndarray | None
    validation: dict

    def to_dict(self) -> dict:
        """JSON row of ``records``: the file, its fitted samples and its scores."""
        return {"source": self.record.source, "samples": int(self.problem.y.size), **self.validation}


@dataclass(frozen=True)
class Identification:
    """Everything the nonlinear stage produced for one mode, from one record or several.

    Parameters
    ----------
    equation : ModalEquation
        The identified equation, with its validation scores and validity range.
    problem : RegressionProblem
        The regression that every structure-selection method can be run on (the records' rows
        stacked, each with its own split).
    search : SearchResult
        Best model per number of terms and the chosen one.
    fits : tuple of RecordFit
        Each record's states, rows, simulation and scores, in the order given.
    """

    equation: ModalEquation
    problem: RegressionProblem
    search: SearchResult
    fits: tuple[RecordFit, ...]

    @property
    def states(self) -> ModalStates:
        """The modal responses of the first (or only) record."""
        return self.fits[0].states

    @property
    def simulated(self) -> np.ndarray | None:
        """The simulated displacement of the first (or only) record; None if it diverged."""
        return self.fits[0].simulated


def regression_problem(record: ModalRecord, states: ModalStates, terms: Sequence[Term],
                       seed: int, split: str = "random",
                       columns: BandLimitedColumns | None = None) -> RegressionProblem:
    """Eq. 10 as a regression on the window's samples, split in random halves or blocks.

    Target ``f_r - m_r a_r`` and candidate columns are band-limited with the integration's band,
    so that both sides of the equation lost the same content. ``columns``: the record's
    band-limited columns kept from earlier problems of the same record (each computed once).
    """
    columns = columns or BandLimitedColumns(record, states)
    rows = np.flatnonzero(states.window)
    target, theta = columns.target(), columns.theta(terms)
    train, valid = split_samples(len(rows), seed, split)
    r = record.mode - 1
    return RegressionProblem(
        theta=theta[rows], y=target[rows],
        forced=np.column_stack([states.v_band[rows, r], states.p_band[rows, r]]),
        names=tuple(t.name for t in terms), forced_names=("c", "k"), train=train, valid=valid)


@dataclass(eq=False)
class BandLimitedColumns:
    """One record's band-limited target and candidate columns, each computed once.

    A term's column depends on the record and the term alone, so problems of the same record
    with other terms (a free parameter tried at many values) share every unchanged column.
    Band-limiting a column alone gives exactly the numbers it gets among others.
    """

    record: ModalRecord
    states: ModalStates
    _columns: dict[str, np.ndarray] = field(default_factory=dict, init=False, repr=False)
    _target: np.ndarray | None = field(default=None, init=False, repr=False)

    def target(self) -> np.ndarray:
        """``f_r - m_r a_r``, band-limited, shape (N,)."""
        if self._target is None:
            r, record = self.record.mode - 1, self.record
            self._target = band_limit(record.force[:, r] - record.mass[r] * record.accel[:, r],
                                      self._dt(), self.states.band_hz)
        return self._target

    def theta(self, terms: Sequence[Term]) -> np.ndarray:
        """The terms' band-limited columns, shape (N, len(terms))."""
        if not terms:
            return np.zeros((self.record.t.size, 0))
        todo = list({t.name: t for t in terms if t.name not in self._columns}.values())
        if todo:
            fresh = band_limit(evaluate(todo, self.states.p, self.states.v), self._dt(),
                               self.states.band_hz)
            self._columns.update({t.name: fresh[:, j] for j, t in enumerate(todo)})
        return np.column_stack([self._columns[t.name] for t in terms])

    def _dt(self) -> float:
        return float(self.record.t[1] - self.record.t[0])


def candidate_terms(record: ModalRecord | Sequence[ModalRecord],
                    states: ModalStates | Sequence[ModalStates], library: str, add: Sequence[str],
                    modes: Sequence[int], seed: int, params: Mapping[str, float] | None = None,
                    split: str = "random", balance: bool = False,
                    columns: Sequence[BandLimitedColumns] | None = None) -> list[Term]:
    """The library's terms plus the added effects', free parameters estimated on the data.

    A free parameter (friction smoothing, freeplay gap) is chosen among
    :func:`~nlrdm.nonlinear.library.candidate_parameters` by the validation NMSE of the full
    library, on every record given (their rows stacked, each with its own split). ``columns``:
    each record's :class:`BandLimitedColumns`, to be shared with the problems built afterwards.
    """
    records, states = _as_tuple(record), _as_tuple(states)
    columns = columns or [BandLimitedColumns(r, s) for r, s in zip(records, states)]
    effects = list(library_effects(library)) + [e for e in add if e not in library_effects(library)]
    chosen = dict(params or {})
    for name in effects:
        if effect(name).parameter and name not in chosen:
            chosen[name] = _best_parameter(records, states, effects, modes, name, chosen, seed, split,
                                           balance, columns)
    return build_library(effects, modes, records[0].mode, chosen)


def _best_parameter(records: tuple[ModalRecord, ...], states: tuple[ModalStates, ...],
                    effects: Sequence[str], modes: Sequence[int], name: str,
                    known: Mapping[str, float], seed: int, split: str, balance: bool,
                    columns: Sequence[BandLimitedColumns]) -> float:
    """The parameter of ``name`` that fits best with the whole library in the model (each
    record's columns band-limited once, in ``columns``)."""
    others = [e for e in effects if not effect(e).parameter or e in known]
    mode = records[0].mode

    def score(value: float) -> float:
        terms = build_library(others + [name], modes, mode, {**known, name: value})
        problem = joint_problem(records, states, terms, seed, split, balance, columns)
        every = list(range(problem.n_candidates))
        try:
            return problem.score(every, problem.fit(every))
        except IdentificationError:
            return float("inf")

    return estimate_parameter(name, states[0], mode, score)[0]


def joint_problem(records: Sequence[ModalRecord], states: Sequence[ModalStates],
                  terms: Sequence[Term], seed: int, split: str = "random",
                  balance: bool = False,
                  columns: Sequence[BandLimitedColumns] | None = None) -> RegressionProblem:
    """Eq. 10 on every record, rows stacked, each record split on its own.

    With ``balance``, each record's rows are divided by the RMS of its target, so that every
    record (a low test level as much as a high one) weighs the same in the least squares.
    ``columns``: each record's :class:`BandLimitedColumns` kept from earlier problems.
    """
    columns = columns or [None] * len(records)
    problems = [regression_problem(r, s, terms, seed, split, c)
                for r, s, c in zip(records, states, columns)]
    return stack(problems, balance)


def stack(problems: Sequence[RegressionProblem], balance: bool = False) -> RegressionProblem:
    """One record's problem, or several stacked (rows balanced per record if asked)."""
    if balance:
        problems = [p.scaled(1.0 / float(np.sqrt(np.mean(p.y**2)))) for p in problems]
    return problems[0] if len(problems) == 1 else RegressionProblem.stacked(problems)


def _as_tuple(item: object) -> tuple:
    return tuple(item) if isinstance(item, (list, tuple)) else (item,)


def search_structure(problem: RegressionProblem, data: ShootingData | None = None,
           select: str = "equation") -> SearchResult:
    """The exact structure search (enumeration, or branch and bound for large libraries).

    With ``data``, every best-per-size model is also scored by its windowed simulation NMSE, and
    ``select="simulation"`` chooses by that score instead of the equation error.
    """
    if select not in SELECTS:
        raise OptionError(f"unknown select {select!r}; known: {', '.join(SELECTS)}")
    if problem.n_candidates <= MAX_EXHAUSTIVE:
        result = exhaustive_search(problem)
    else:
        result = branch_and_bound_search(problem, max_size=MAX_TERMS_LARGE)
    if data is None:
        return result
    chosen, errors = choose_by_simulation(problem, result.best_per_size, data)
    front = tuple(None if d else float(e) for e, d in zip(errors.nmse, errors.diverged))
    if select == "equation":
        return replace(result, front_simulation=front)
    rule = describe_rule("tolerance", SIMULATION_TOLERANCE)
    details = {**result.selection.details, "rule": rule, "select": select}
    selection = Selection.refit(problem, result.selection.method, chosen.columns,
                                result.selection.seconds, details)
    return replace(result, selection=selection, rule=rule, select=select, front_simulation=front)


def shooting_data(record: ModalRecord, states: ModalStates, problem: RegressionProblem,
                  cycles: float = DEFAULT_CYCLES,
                  lower_edge: float = MEASURE_EDGE) -> ShootingData:
    """Validation windows of ``cycles`` periods of the mode over the fitted samples.

    The period is that of the largest spectral peak of the mode's displacement in the window;
    the windows start from the measured state and are scored on the validation samples. The
    measured states are those of the error's own band (:func:`measure_band`: the integration
    band with its lower edge scaled by ``lower_edge``).
    """
    r = record.mode - 1
    rows = np.flatnonzero(states.window)
    freq = dominant_frequency(states.p_band[rows, r], record.dt)
    windows = shooting_windows(record.t.size, rows, rows[problem.valid],
                               window_length(freq, record.dt, cycles))
    measured = states_in_band(record, states, measure_band(record, states.band_hz, lower_edge))
    return ShootingData(mass=float(record.mass[r]), mode=record.mode, force=record.force[:, r],
                        p_inputs=measured.p, v_inputs=measured.v, measured=measured.p_band[:, r],
                        windows=windows, dt=record.dt, band_hz=measured.band_hz)


def identify(records: ModalRecord | Sequence[ModalRecord], library: str = "cubic",
             add: Sequence[str] = (), modes: Sequence[int] | None = None, seed: int = DEFAULT_SEED,
             band_hz: tuple[float, float] | None = None, start: float | None = None,
             params: Mapping[str, float] | None = None, split: str = "random",
             select: str = DEFAULT_SELECT, stop: float | None = None,
             balance: bool = False, measure_edge: float = MEASURE_EDGE) -> Identification:
    """Identify the nonlinear modal equation of the appropriated mode of one or several records.

    Several records (e.g. the same mode at several levels) are fitted jointly: one equation, the
    rows of Eq. 10 of every record stacked, each record split on its own, and the validity range
    spanning them all. One level alone cannot tell an amplitude-dependent effect from a linear
    fit tuned to that level.

    Parameters
    ----------
    records : ModalRecord or sequence of ModalRecord
        Modal forces and accelerations of appropriated tests of one mode (``record.mode``), with
        the same modal model (modes and masses).
    library : str
        Named candidate library (``"cubic"``: Eq. 14, or ``"quadratic+cubic"``).
    add : sequence of str
        Effects added to the library (``--add EFFECT``).
    modes : sequence of int, optional
        Retained nonlinear modes; by default those responding (:func:`responding_modes`) in any
        record.
    seed : int
        Seed of the random half split.
    band_hz, start, stop : optional
        Integration band (Hz; default from the first record), first and last fitted times (s;
        default from half the peak response to the end of the decay); see :func:`modal_states`.
        A record that does not decay (a sweep, a steady multisine) needs ``stop``.
    params : mapping, optional
        Free parameters of effects, fixed instead of estimated.
    split : {"random", "blocks"}
        Random half split (the paper's) or contiguous validation blocks.
    select : {"equation", "simulation"}
        The score the tolerance rule chooses the model size by: the equation error, or the
        windowed simulation error of each size's best model (:data:`DEFAULT_SELECT`).
    balance : bool
        Weigh every record the same (its rows divided by the RMS of its target), instead of by
        its force level: levels of very different amplitude then each constrain the model.
    measure_edge : float
        Lower edge of the windowed simulation error's band as a share of the integration band's
        (:data:`nlrdm.model.settings.MEASURE_EDGE`).
    """
    records = _consistent(_as_tuple(records))
    for name in add:
        effect(name)
    band = band_hz or integration_band(records[0])
    states = tuple(modal_states(r, band, start, stop) for r in records)
    modes = _retained(modes, states, records[0])
    columns = [BandLimitedColumns(r, s) for r, s in zip(records, states)]
    terms = candidate_terms(records, states, library, add, modes, seed, params, split, balance,
                            columns)
    problems = [regression_problem(r, s, terms, seed, split, c)
                for r, s, c in zip(records, states, columns)]
    problem = stack(problems, balance)
    check_library(problem)
    data = joined_data([shooting_data(r, s, p, lower_edge=measure_edge)
                        for r, s, p in zip(records, states, problems)])
    result = search_structure(problem, data, select)
    fits = tuple(_record_fit(r, s, p, result.selection) for r, s, p in zip(records, states, problems))
    mode = records[0].mode
    equation = ModalEquation(
        mode=mode, mass=float(records[0].mass[mode - 1]),
        c=result.selection.forced["c"], k=result.selection.forced["k"],
        terms=dict(result.selection.coefficients),
        effects=effects_of([t for t in terms if t.name in result.selection.coefficients], mode),
        library=problem.names,
        validation={"nmse_equation": result.selection.nmse_valid, **pooled_simulation(fits),
                    "simulation_windows": result.front_simulation[_chosen_index(result)]},
        validity=validity_range(states, terms, modes),
        settings=Settings(band_hz=band, seed=seed, modes=modes, start=start, stop=stop,
                          split=split, select=select, measure_edge=measure_edge))
    return Identification(equation, problem, result, fits)


def _consistent(records: tuple[ModalRecord, ...]) -> tuple[ModalRecord, ...]:
    """Records fitted together must be of one mode and one modal model."""
    first = records[0]
    for record in records[1:]:
        if record.mode != first.mode:
            raise OptionError(f"{record.source}: appropriates mode {record.mode}, "
                              f"{first.source} mode {first.mode}: one mode per identification")
        if record.mass.shape != first.mass.shape or not np.allclose(record.mass, first.mass):
            raise OptionError(f"{record.source}: its modal masses differ from {first.source}'s: "
                              "records fitted together need one modal model")
    return records


def _record_fit(record: ModalRecord, states: ModalStates, problem: RegressionProblem,
                selection: Selection) -> RecordFit:
    """One record's scores under the jointly fitted model."""
    columns = [problem.names.index(name) for name in selection.terms]
    coefficients = np.array([*(selection.forced[n] for n in problem.forced_names),
                             *(selection.coefficients[n] for n in selection.terms)])
    simulated, scores = simulation_scores(record, states, problem, selection)
    return RecordFit(record, states, problem, simulated,
                     {"nmse_equation": problem.score(columns, coefficients), **scores})


def pooled_simulation(fits: Sequence[RecordFit]) -> dict:
    """Simulation scores over every record's held-out rows together (one record: its own).

    A divergence on any record makes the model unstable: the first one is reported.
    """
    if len(fits) == 1:
        return {key: value for key, value in fits[0].validation.items() if key != "nmse_equation"}
    unstable = next((f.validation["unstable"] for f in fits if "unstable" in f.validation), None)
    if unstable is not None:
        return {"nmse_simulation": None, "mse_paper": None, "unstable": unstable}
    rows = [np.flatnonzero(f.states.window)[f.problem.valid] for f in fits]
    r = fits[0].record.mode - 1
    measured = np.concatenate([f.states.p_band[i, r] for f, i in zip(fits, rows)])
    simulated = np.concatenate([f.simulated[i] for f, i in zip(fits, rows)])
    return {"nmse_simulation": nmse(measured, simulated), "mse_paper": mse_paper(measured, simulated)}


def _chosen_index(result: SearchResult) -> int:
    """Position of the chosen model in the best-per-size front."""
    size = len(result.selection.terms)
    return next(i for i, b in enumerate(result.best_per_size) if b.size == size)


def _retained(modes: Sequence[int] | None, states: Sequence[ModalStates],
              record: ModalRecord) -> tuple[int, ...]:
    """The retained nonlinear modes: checked if given, else those responding in any record."""
    if not modes:
        return tuple(sorted(set().union(*(responding_modes(s, record.mode) for s in states))))
    modes = tuple(sorted(set(modes)))
    check_modes(record, modes, "retained mode")
    if record.mode not in modes:
        raise OptionError(f"the retained modes {modes} must include the appropriated mode {record.mode}")
    return modes


def check_library(problem: RegressionProblem) -> None:
    """Refuse a library whose terms are collinear on the data, naming them.

    The search would skip every subset holding them; a user should rather hear which terms
    cannot be told apart (e.g. ``p2^3`` and ``p2`` when mode 2 barely moves).
    """
    try:
        problem.fit(tuple(range(problem.n_candidates)))
    except IdentificationError as error:
        raise IdentificationError(f"the candidate library is rank deficient: {error}") from None


def simulation_scores(record: ModalRecord, states: ModalStates, problem: RegressionProblem,
                      selection: Selection) -> tuple[np.ndarray | None, dict]:
    """Simulation error of a selected model on the held-out half of the fitted instants.

    The equation is integrated over the whole record with the other modes' measured responses as
    inputs; the result is band-limited like the measurement and compared on the validation rows.
    Also the paper's MSE, ``mean(((p - p~) / p)^2)``, as written: it divides by ``p``, so it is
    dominated by the instants near zero crossings and is reported, never used to rank.
    """
    r = record.mode - 1
    dt = record.t[1] - record.t[0]
    equation = ModalEquation(mode=record.mode, mass=float(record.mass[r]), c=selection.forced["c"],
                             k=selection.forced["k"],
                             terms={name: selection.coefficients[name] for name in selection.terms})
    try:
        response = simulate_mode(equation, record.force[:, r], states.p, states.v, dt)
    except IntegrationError as diverged:
        amplitude = diverged.amplitude if np.isfinite(diverged.amplitude) else None
        return None, {"nmse_simulation": None, "mse_paper": None,
                      "unstable": {"time": diverged.time, "amplitude": amplitude,
                                   "terms": list(diverged.terms)}}
    simulated = band_limit(response.p, dt, states.band_hz)
    rows = np.flatnonzero(states.window)[problem.valid]
    measured = states.p_band[rows, r]
    return simulated, {"nmse_simulation": nmse(measured, simulated[rows]),
                       "mse_paper": mse_paper(measured, simulated[rows])}


def validity_range(states: ModalStates | Sequence[ModalStates], terms: Sequence[Term],
                   modes: Sequence[int]) -> dict:
    """Amplitude range of each modal state in the fitted windows (the model's validity range)."""
    states = _as_tuple(states)
    velocity = any(f.kind not in DISPLACEMENT_KINDS for t in terms for f in t.factors)
    ranges = {}
    for m in modes:
        ranges[f"p{m}"] = _span([s.p_band[s.window, m - 1] for s in states])
        if velocity:
            ranges[f"v{m}"] = _span([s.v_band[s.window, m - 1] for s in states])
    return ranges


def _span(parts: Sequence[np.ndarray]) -> list[float]:
    return [float(min(x.min() for x in parts)), float(max(x.max() for x in parts))]
