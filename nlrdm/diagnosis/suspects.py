"""Where an identified modal equation fails, and which physical effect it is missing.

Two questions, answered on the same data and the same random half split as the identification:

1. **Where does it fail?** The residual of Eq. 10 (measured minus fitted restoring force) over
   time, with the worst windows classified by the force envelope (ramp-up, steady, decay), over
   the (p_r, v_r) plane, and binned against amplitude and velocity
   (:func:`nlrdm.diagnosis.residuals.compare`).
2. **What is missing?** Every effect of the catalog (:data:`nlrdm.nonlinear.library.EFFECTS`) not yet in
   the model is tried: its terms are added to the model's terms, refitted on the training half
   and scored on the validation half (equation error: cheap and exact). Effects with a free
   parameter (friction smoothing, freeplay gap) have it estimated by the same score.

The rule that makes a suspect *confident*: it must cut the validation NMSE by at least
``RULE_RELATIVE`` (20 %) relative, and by more than ``RULE_FLOOR_FACTOR`` times the noise floor.
The floor is what chance buys: the cut obtained by adding the same columns circularly shifted in
time (``PLACEBO_SHIFTS``), which keeps their spectra and destroys their relation to the residual.
When no effect passes, the verdict is ``"nothing missing"`` and nothing is suggested (or
:data:`UNEXPLAINED`, below). A confident suspect is *accepted* only when the model's windowed
simulation error over the validation windows (:mod:`nlrdm.simulation.shooting`) falls too: an
effect that fits the restoring force better but simulates the response worse is not accepted,
and the verdict says so.

3. **Can the catalog say it?** When the residual loops against the displacement (it differs
   between loading and unloading at the same displacement: a history-dependent force,
   :func:`nlrdm.diagnosis.residuals.residual_loop`) and no confident suspect removes the loop,
   the report says so in ``unexplained``: the catalog cannot express what the residual shows.

:func:`~nlrdm.diagnosis.ladder.ladder` climbs from Eq. 14's cubic library: diagnose, take the
accepted suspect, refit with ``identify(..., add=[...])``, repeat.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from nlrdm.diagnosis.residuals import Comparison, Loop, compare, model_residual, residual_loop
from nlrdm.errors import IdentificationError, OptionError
from nlrdm.model.equation import ModalEquation
from nlrdm.model.settings import DEFAULT_SEED, MEASURE_EDGE
from nlrdm.model.terms import Term, evaluate, parse_term
from nlrdm.nonlinear.identify import regression_problem, shooting_data, simulation_scores
from nlrdm.nonlinear.library import EFFECTS, build_library, effect, effects_of
from nlrdm.nonlinear.parameters import estimate_parameter, parameter_grid
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.by_simulation import ShootingData, models_errors
from nlrdm.nonlinear.selection.rules import DEFAULT_SELECT, SELECTS
from nlrdm.nonlinear.states import ModalStates, modal_states, responding_modes
from nlrdm.nonlinear.transform import band_limit
from nlrdm.records import ModalRecord

RULE_RELATIVE = 0.2
"""A confident suspect cuts the validation NMSE by at least this fraction of it."""

RULE_FLOOR_FACTOR = 1.0
"""... and by more than this many times the noise floor (the placebo columns' best cut)."""
PLACEBO_SHIFTS = (0.19, 0.43, 0.71)
"""Circular shifts of the placebo columns, as fractions of the fitted window."""
UNEXPLAINED = "history dependence the catalog cannot express"
"""The verdict when the residual loops and no effect of the catalog passes the rule."""
IDENTIFIABLE_SHARE = 1e-6
"""A band-limited column below this share of its raw norm carries nothing the data can see."""


@dataclass(frozen=True)
class Suspect:
    """One catalog effect tried as the missing one.

    Parameters
    ----------
    effect : str
        Effect name (DESIGN.md).
    terms : tuple of str
        The terms added to the model's terms.
    nmse_after : float
        Validation NMSE (%, equation error) of the model with these terms, refitted.
    meaning : str
        The effect in words (from the catalog).
    floor : float
        Noise floor (NMSE %): the largest cut the same columns give when shifted in time.
    confident : bool
        Whether the effect passes the rule (see the module docstring).
    parameter : float or None
        Estimated free parameter (friction smoothing m/s, clearance or slip displacement m), if
        any.
    reading : str or None
        What the sign of the fitted coefficients means, for effects whose sign is physics
        (a clearance that stiffens or softens: :meth:`~nlrdm.nonlinear.library.Effect.reading`).
    """

    effect: str
    terms: tuple[str, ...]
    nmse_after: float
    meaning: str
    floor: float
    confident: bool
    parameter: float | None = None
    reading: str | None = None

    def to_dict(self) -> dict:
        """JSON form; ``parameter`` and ``reading`` only for effects that have one."""
        out = {"effect": self.effect, "terms": list(self.terms), "nmse_after": self.nmse_after,
               "meaning": self.meaning, "floor": self.floor, "confident": self.confident}
        if self.parameter is not None:
            out["parameter"] = self.parameter
        if self.reading is not None:
            out["reading"] = self.reading
        return out


@dataclass(frozen=True)
class DiagnosisReport:
    """What :func:`diagnose` found.

    Parameters
    ----------
    nmse : float
        Validation NMSE (%) of the model's own terms, refitted on this split: the equation error.
    nmse_simulation : float or None
        Simulation NMSE (%) of the model, None if it diverged.
    suspects : tuple of Suspect
        Every identifiable effect not in the model, best (lowest ``nmse_after``) first.
    not_identifiable : tuple of str
        Effects the data cannot reveal.
    verdict : str
        ``"missing <effect>"``, ``"nothing missing"``, or :data:`UNEXPLAINED` when no effect
        passes and the residual is history-dependent.
    simulation_after : float or None
        Simulation NMSE (%) with the top suspect added (None if it diverged or none was tried).
    comparison : Comparison
    figures : tuple of str
        Paths of the figures drawn of it (:func:`nlrdm.plotting.diagnosis.diagnosis_figures`),
        set by the caller that drew them.
    unexplained : str or None
        Set when the residual is history-dependent and no catalog effect removes its loop: what
        the residual shows that the catalog cannot express.
    simulation_windows, simulation_windows_after : float or None
        Windowed simulation NMSE (%) over the validation windows of the model, and of the model
        with the top suspect's terms added (None if it diverged or none was tried).
    accept : {"equation", "simulation"}
        What accepts a confident suspect: the equation error's rule alone, or that rule and a
        fall of the windowed simulation error (an effect that fits the force better but
        simulates the response worse is then refused). The default is the selection rules'
        :data:`~nlrdm.nonlinear.selection.rules.DEFAULT_SELECT`, for the same reason: the
        windowed error still penalises true even-power terms (their static offset), see there.
    """

    nmse: float
    nmse_simulation: float | None
    suspects: tuple[Suspect, ...]
    not_identifiable: tuple[str, ...]
    verdict: str
    simulation_after: float | None
    comparison: Comparison = field(repr=False)
    figures: tuple[str, ...] = ()
    unexplained: str | None = None
    simulation_windows: float | None = None
    simulation_windows_after: float | None = None
    accept: str = DEFAULT_SELECT

    @property
    def simulation_falls(self) -> bool:
        """The windowed simulation error falls with the top suspect's terms."""
        return _simulation_holds(self.simulation_windows, self.simulation_windows_after)

    @property
    def loop(self) -> Loop:
        """How much the model's residual loops against the displacement."""
        return self.comparison.loop

    @property
    def accepted(self) -> Suspect | None:
        """The top suspect if it passes the rule and its simulation error does not rise, else None."""
        if not (self.suspects and self.suspects[0].confident):
            return None
        return self.suspects[0] if self.accept == "equation" or self.simulation_falls else None

    def to_dict(self) -> dict:
        """JSON form (DESIGN.md): ``nmse``, ``suspects``, ``not_identifiable``, ``verdict``, ..."""
        c = self.comparison
        return {
            "nmse": self.nmse, "measure": "equation",
            "suspects": [s.to_dict() for s in self.suspects],
            "not_identifiable": list(self.not_identifiable), "verdict": self.verdict,
            "rule": f"cut >= {100 * RULE_RELATIVE:g} % of nmse and > {RULE_FLOOR_FACTOR:g} x floor",
            "nmse_simulation": self.nmse_simulation,
            "simulation_after": self.simulation_after,
            "simulation_windows": self.simulation_windows,
            "simulation_windows_after": self.simulation_windows_after,
            "accepted": None if self.accepted is None else self.accepted.effect,
            "accept": self.accept,
            "worst_windows": [vars(w) for w in c.windows],
            "residual_by_amplitude": c.by_amplitude.to_dict(),
            "residual_by_velocity": c.by_velocity.to_dict(),
            "residual_loop": c.loop.to_dict(),
            "unexplained": self.unexplained,
            "figures": list(self.figures),
        }

    def summary(self) -> str:
        """Readable text: scores, where the model fails, the ranked suspects, the verdict."""
        sim = "diverged" if self.nmse_simulation is None else f"{self.nmse_simulation:.4g} %"
        lines = [f"model: equation NMSE {self.nmse:.4g} %, simulation NMSE {sim}",
                 "worst windows: " + ", ".join(
                     f"{w.start_s:.2f}-{w.end_s:.2f} s ({w.phase}, {100 * w.share:.2g} %)"
                     for w in self.comparison.windows)]
        loop = self.loop
        lines.append(f"residual loop against displacement: {100 * loop.share:.0f} % of its RMS"
                     + (" (history-dependent)" if loop.history_dependent else ""))
        for rank, s in enumerate(self.suspects, start=1):
            par = "" if s.parameter is None else f" (parameter {s.parameter:.3g})"
            mark = "*" if s.confident else " "
            reading = "" if s.reading is None else f" [{s.reading}]"
            lines.append(f"{mark}{rank}. {s.effect}{par}: NMSE {self.nmse:.4g} -> "
                         f"{s.nmse_after:.4g} % (floor {s.floor:.2g}) — {s.meaning}{reading}")
        if self.not_identifiable:
            lines.append("not identifiable from accelerations: " + ", ".join(self.not_identifiable))
        if self.accepted and self.simulation_after is not None:
            lines.append(f"simulation NMSE with {self.accepted.effect}: {self.simulation_after:.4g} %")
        if self.suspects and self.simulation_windows_after is not None:
            trend = "falls" if self.simulation_falls else "rises"
            lines.append(f"windowed simulation NMSE with {self.suspects[0].effect}: "
                         f"{_pct(self.simulation_windows)} -> {_pct(self.simulation_windows_after)} "
                         f"({trend}; accepted by the {self.accept} rule)")
        lines.append(f"verdict: {self.verdict}")
        if self.unexplained:
            lines.append(f"unexplained: {self.unexplained}")
        if self.figures:
            lines.append("figures: " + ", ".join(self.figures))
        return "\n".join(lines)


# --- the model's own fit -----------------------------------------------------------------------


@dataclass(frozen=True)
class _Context:
    """The record, its states, the model's terms and regression: what every trial shares."""

    record: ModalRecord
    states: ModalStates
    modes: tuple[int, ...]
    terms: tuple[Term, ...]
    present: frozenset[str]
    seed: int
    base: RegressionProblem
    split: str = "random"
    measure_edge: float = MEASURE_EDGE


def _context(record: ModalRecord, equation: ModalEquation, seed: int | None,
             start: float | None) -> _Context:
    if equation.mode != record.mode:
        raise OptionError(f"the model is of mode {equation.mode}, the record appropriates {record.mode}")
    settings = equation.settings
    band = settings.band_hz if settings else None
    if start is None and settings:
        start = settings.start
    states = modal_states(record, band, start, settings.stop if settings else None)
    modes = settings.modes if settings and settings.modes else responding_modes(states, record.mode)
    names = list(equation.terms) + [n for n in equation.library if n not in equation.terms]
    present = frozenset(effects_of([parse_term(n) for n in names], record.mode))
    seed = int((settings.seed if settings else DEFAULT_SEED) if seed is None else seed)
    terms = tuple(parse_term(n) for n in equation.terms)
    split = settings.split if settings else "random"  # the identification's own split
    return _Context(record, states, modes, terms, present, seed,
                    regression_problem(record, states, terms, seed, split), split,
                    settings.measure_edge if settings else MEASURE_EDGE)


def _fit(ctx: _Context, extra: Sequence[Term] = ()) -> tuple[RegressionProblem, Selection]:
    """The model's terms plus ``extra`` (columns built by the pipeline), refitted on the training half."""
    problem = ctx.base
    if extra:
        added = regression_problem(ctx.record, ctx.states, extra, ctx.seed, ctx.split)
        problem = RegressionProblem(np.hstack([problem.theta, added.theta]), problem.y, problem.forced,
                                    problem.names + added.names, problem.forced_names, problem.train,
                                    problem.valid)
    return problem, Selection.refit(problem, "diagnosis", range(problem.n_candidates), 0.0)


def _score(ctx: _Context, extra: Sequence[Term]) -> float:
    try:
        return _fit(ctx, extra)[1].nmse_valid
    except IdentificationError:
        return float("inf")


# --- what is missing ---------------------------------------------------------------------------


def _new_terms(ctx: _Context, name: str, param: float = 0.0) -> list[Term]:
    terms = build_library([name], ctx.modes, ctx.record.mode, {name: param} if param else None)
    return [t for t in terms if t not in ctx.terms]


def _estimate_parameter(ctx: _Context, name: str) -> tuple[float, float]:
    """Best free parameter of an effect added to the model's own terms."""
    return estimate_parameter(name, ctx.states, ctx.record.mode,
                              lambda value: _score(ctx, _new_terms(ctx, name, value)))


def _typical_parameter(ctx: _Context, name: str) -> float:
    """The middle of an effect's candidate parameters on this record."""
    grid = parameter_grid(name, ctx.states, ctx.record.mode)
    return float(grid[grid.size // 2])


def band_share(terms: Sequence[Term], p: np.ndarray, v: np.ndarray, dt: float,
               band_hz: tuple[float, float]) -> np.ndarray:
    """Share of each term's norm that survives the regression's band-limiting.

    Parameters
    ----------
    terms : sequence of Term
    p, v : ndarray, shape (N, R)
        Modal displacements (m) and velocities (m/s).
    dt : float
        Sampling interval (s).
    band_hz : (float, float)
        The integration band (Hz).

    Returns
    -------
    ndarray, shape (len(terms),)
        ``|band_limit(term)| / |term|``: about 0 for a constant (a static offset), of order 1
        for a term with dynamic content.
    """
    raw = evaluate(terms, p, v)
    return np.linalg.norm(band_limit(raw, dt, band_hz), axis=0) / np.linalg.norm(raw, axis=0)


def _visible(ctx: _Context, name: str) -> bool:
    """False when band-limiting wipes the effect's columns out (a constant, a static offset)."""
    terms = _new_terms(ctx, name, _typical_parameter(ctx, name)) if effect(name).parameter \
        else _new_terms(ctx, name)
    share = band_share(terms, ctx.states.p, ctx.states.v, ctx.record.dt, ctx.states.band_hz)
    return bool(np.all(share > IDENTIFIABLE_SHARE))


def placebo_floor(problem: RegressionProblem, n_added: int, nmse_before: float) -> float:
    """Largest NMSE cut (%) the last ``n_added`` columns give when shifted circularly in time.

    A shifted column keeps its spectrum and amplitude but no longer relates to the residual, so
    its cut is what fitting noise buys with that many columns: the noise floor of the rule.
    """
    n = problem.y.size
    cuts = [0.0]
    for share in PLACEBO_SHIFTS:
        theta = problem.theta.copy()
        theta[:, -n_added:] = np.roll(theta[:, -n_added:], int(share * n), axis=0)
        shifted = RegressionProblem(theta, problem.y, problem.forced, problem.names,
                                    problem.forced_names, problem.train, problem.valid)
        columns = range(shifted.n_candidates)
        try:
            cuts.append(nmse_before - shifted.score(columns, shifted.fit(columns)))
        except IdentificationError:
            continue
    return float(max(cuts))


def _suspect(ctx: _Context, name: str, nmse_before: float) -> Suspect | None:
    entry = effect(name)
    param = None
    if entry.parameter:
        param, _ = _estimate_parameter(ctx, name)
    terms = _new_terms(ctx, name, param or 0.0)
    if not terms:
        return None
    try:
        problem, selection = _fit(ctx, terms)
    except IdentificationError:
        return None
    floor = placebo_floor(problem, len(terms), nmse_before)
    cut = nmse_before - selection.nmse_valid
    confident = cut >= RULE_RELATIVE * nmse_before and cut > RULE_FLOOR_FACTOR * floor
    reading = entry.reading([selection.coefficients[t.name] for t in terms])
    return Suspect(name, tuple(t.name for t in terms), selection.nmse_valid, entry.meaning, floor,
                   bool(confident), param, reading)


def find_suspects(ctx: _Context, nmse_before: float, effects: Sequence[str] | None = None
                  ) -> tuple[tuple[Suspect, ...], tuple[str, ...]]:
    """The candidate effects (default: the catalog) not in the model, tried and ranked; and those
    the data cannot reveal."""
    suspects, hidden = [], []
    for name in EFFECTS if effects is None else [effect(e).name for e in effects]:
        if name in ctx.present:
            continue
        if not _visible(ctx, name) or not EFFECTS[name].identifiable:
            hidden.append(name)
            continue
        found = _suspect(ctx, name, nmse_before)
        if found is not None:
            suspects.append(found)
    return tuple(sorted(suspects, key=lambda s: s.nmse_after)), tuple(hidden)


def diagnose(record: ModalRecord, equation: ModalEquation, seed: int | None = None,
             start: float | None = None, effects: Sequence[str] | None = None,
             accept: str = DEFAULT_SELECT) -> DiagnosisReport:
    """Compare a modal equation with the measurement and name the effect it is missing.

    Parameters
    ----------
    record : ModalRecord
        The appropriated burst the model is checked against (normally the one it came from).
    equation : ModalEquation
        The identified equation; its ``library`` and ``settings`` (retained modes, band, seed,
        first fitted time) fix the candidate effects already tried and the regression problem.
    seed : int, optional
        Seed of the random half split; default the model's.
    start : float, optional
        First fitted time (s), as given to :func:`~nlrdm.nonlinear.identify.identify`; default
        the model's ``settings.start`` if recorded, else the pipeline's (half the peak response).
    effects : sequence of str, optional
        The candidate effects to try; default every effect of the catalog.
    accept : {"equation", "simulation"}
        What accepts a confident suspect (:class:`DiagnosisReport`): the equation error's rule
        alone, or also a fall of the windowed simulation error over the validation windows.

    Returns
    -------
    DiagnosisReport
    """
    if accept not in SELECTS:
        raise OptionError(f"unknown accept rule {accept!r}; known: {', '.join(SELECTS)}")
    ctx = _context(record, equation, seed, start)
    problem, selection = _fit(ctx)
    simulated, scores = simulation_scores(record, ctx.states, problem, selection)
    suspects, hidden = find_suspects(ctx, selection.nmse_valid, effects)
    after = _simulation_after(ctx, suspects[0]) if suspects else None
    data = shooting_data(ctx.record, ctx.states, problem, lower_edge=ctx.measure_edge)
    windows = _windowed(data, selection)
    windows_after = _windowed(data, _fit(ctx, [parse_term(n) for n in suspects[0].terms])[1]) \
        if suspects else None
    freq = float(np.sqrt(selection.forced["k"] / equation.mass) / (2.0 * np.pi)) \
        if selection.forced["k"] > 0 else equation.frequency_hz
    comparison = compare(ctx.record, ctx.states, problem, selection, simulated, freq)
    unexplained = _unexplained(ctx, comparison.loop, suspects)
    return DiagnosisReport(selection.nmse_valid, scores["nmse_simulation"], suspects, hidden,
                           _verdict(suspects, unexplained, windows, windows_after, accept), after,
                           comparison, unexplained=unexplained, simulation_windows=windows,
                           simulation_windows_after=windows_after, accept=accept)


def _verdict(suspects: Sequence[Suspect], unexplained: str | None, windows: float | None,
             windows_after: float | None, accept: str = DEFAULT_SELECT) -> str:
    if suspects and suspects[0].confident:
        if accept == "equation" or _simulation_holds(windows, windows_after):
            return f"missing {suspects[0].effect}"
        after = "diverges" if windows_after is None else f"rises to {windows_after:.3g} %"
        return (f"{suspects[0].effect} cuts the equation error, but the windowed simulation error "
                f"{after} (from {windows:.3g} %): not accepted")
    return "nothing missing" if unexplained is None else UNEXPLAINED


def _pct(value: float | None) -> str:
    return "diverged" if value is None else f"{value:.4g} %"


def _simulation_holds(before: float | None, after: float | None) -> bool:
    """The held-out windowed simulation error falls with the effect (from a diverging model, any
    finite error is a fall)."""
    return after is not None and (before is None or after < before)


def _windowed(data: ShootingData, selection: Selection) -> float | None:
    """Windowed simulation NMSE (%) of a refitted model over the validation windows of ``data``
    (the same for every refit: the added columns leave the split as it is)."""
    names = list(selection.terms)
    errors = models_errors(data, names, np.array([selection.forced["c"]]),
                           np.array([selection.forced["k"]]),
                           np.array([[selection.coefficients[n] for n in names]]))
    return None if errors.diverged[0] else float(errors.nmse[0])


def _simulation_after(ctx: _Context, suspect: Suspect) -> float | None:
    problem, selection = _fit(ctx, [parse_term(n) for n in suspect.terms])
    return simulation_scores(ctx.record, ctx.states, problem, selection)[1]["nmse_simulation"]


def _loop_after(ctx: _Context, suspect: Suspect) -> Loop:
    """The residual loop of the model with ``suspect``'s terms added."""
    problem, selection = _fit(ctx, [parse_term(n) for n in suspect.terms])
    rows, r = ctx.states.window, ctx.record.mode - 1
    return residual_loop(ctx.states.p[rows, r], ctx.states.v[rows, r],
                         model_residual(problem, selection))


def _unexplained(ctx: _Context, loop: Loop, suspects: Sequence[Suspect]) -> str | None:
    """What the catalog cannot express: a history-dependent residual no confident suspect removes."""
    if not loop.history_dependent:
        return None
    shows = (f"the residual loops against the displacement ({100 * loop.share:.0f} % of its RMS "
             f"differs between loading and unloading at the same displacement and amplitude): "
             f"a history-dependent force")
    top = suspects[0] if suspects and suspects[0].confident else None
    if top is None:
        return (f"{shows}; no effect of the catalog cuts the error by the rule: the catalog "
                f"cannot express it")
    after = _loop_after(ctx, top)
    if not after.history_dependent:
        return None
    return (f"{shows}; the best effect of the catalog, {top.effect}, leaves "
            f"{100 * after.share:.0f} % of its residual looping: the catalog cannot express it all")
