"""The comparison harness: identical datasets, one regression problem, every method, one scoring.

A :class:`DatasetSpec` names an appropriated burst test on a rig (paper replica or virtual wing
rig), its noise, seed, level, force pattern, record length and candidate library. The harness
simulates the burst once without noise, adds the seeded channel noise exactly as the rig does
(:func:`study.rigs.wing.noisy_record`), transforms to modal space with the rig's linear modes and
builds ONE :class:`~nlrdm.regression.RegressionProblem` (same library, same seeded random half
split). Every method gets that same object; a hash of its arrays is taken before and after each
method and recorded, so a test can show that all methods saw identical data.

Scoring rules, the same for every method:

* ``nmse_equation``: validation-half NMSE (%) of the restoring force, recomputed here from the
  method's terms and coefficients with :meth:`RegressionProblem.score`.
* ``nmse_simulation``: :func:`nlrdm.identify.simulation_scores` (whole record, integrated from
  rest); ``None`` with ``stable=False`` when the identified equation diverges (never NaN).
* ``nmse_simulation_windowed``: the windowed (multiple-shooting) simulation NMSE of
  :mod:`nlrdm.simulation.shooting` over the validation windows; ``None`` if it diverged.
* Term recovery: a true term is *relevant* when its contribution, the RMS over the fitted samples
  of ``A_true * term`` evaluated on the noise-free modal states, exceeds the RMS of the noise on
  the target ``f_r - m_r a_r`` over the same samples (noisy minus noise-free target), or 0.1 % of
  the target RMS when the data are noise-free. ``precision`` = relevant selected / selected
  (1 when nothing is selected), ``recall`` = relevant selected / relevant terms in the library (1
  when there are none). Relevant true terms outside the library are listed, not counted.
* Coefficient error of the direct terms: ``|A_hat - A_true| / |A_true|`` for ``c``, ``k`` and each
  true nonzero direct nonlinear term in the library (only mode r's states), an unselected term
  counting as ``A_hat = 0`` (error 1).
* ``noise_windows``, ``truth_windows``: on the split's validation windows, the noise-only windowed
  NMSE (noisy against noise-free band-limited displacement: the resolution of the windowed error)
  and the exact equation's windowed NMSE (the rig's truth, library or not).
* ``path``: every model of the method's path (the exhaustive search's: its front) with its size,
  terms, validation equation NMSE and windowed simulation NMSE, so that another rule can be
  replayed along it (:func:`study.front.alternative_choices`).
* ``seconds``: wall-clock time of the method call, measured here (under the simulation rule,
  plus the windowed simulation of its path).

Rules and splits (:data:`VARIANTS`): every method is run once per split (``"random"`` half, or
contiguous ``"blocks"``) and builds its path of models on that split's training half. Under the
``"equation"`` rule the model is chosen along the path by the tolerance rule on the validation
equation NMSE (what the method returns); under the ``"simulation"`` rule each path model's refit
(pysindy's model: its own coefficients) is integrated over the validation windows and the same
tolerance rule is applied to the windowed NMSE (:func:`baselines._path.choose_by_simulation_on_path`);
for the exhaustive search the path is its front, the best model of each size.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from time import perf_counter

import numpy as np
from threadpoolctl import threadpool_limits

from baselines import METHODS, fit_pysindy_model
from baselines._path import choose_by_simulation_on_path, path_errors, refit_models
from nlrdm.errors import NlrdmError, OptionError
from nlrdm.metrics import nmse_from_sse
from nlrdm.model.settings import MEASURE_EDGE
from nlrdm.model.terms import evaluate, parse_term
from nlrdm.nonlinear.identify import (
    BandLimitedColumns,
    candidate_terms,
    regression_problem,
    shooting_data,
    simulation_scores,
)
from nlrdm.nonlinear.regression import RegressionProblem, Selection, split_samples
from nlrdm.nonlinear.selection.by_simulation import SIMULATION_TOLERANCE, ShootingData, models_errors
from nlrdm.nonlinear.selection.rules import describe_rule
from nlrdm.nonlinear.states import ModalStates, modal_states
from nlrdm.nonlinear.transform import band_limit, to_modal
from nlrdm.records import ModalRecord
from nlrdm.simulation.shooting import WindowedError
from study.rigs import NONLINEAR_MODES
from study.rigs.burst import DEFAULT_LEVELS, appropriated_burst, default_kind, true_pattern
from study.rigs.replica import replica_rig
from study.rigs.wing import noisy_record, wing_rig

LIBRARIES = {
    "cubic": ("cubic", ()),
    "quadratic+cubic": ("quadratic+cubic", ()),
    "quadratic+cubic+damping": ("quadratic+cubic", ("quadratic_damping", "cubic_damping",
                                                    "coulomb_friction", "freeplay")),
}
"""Candidate libraries of the study: Eq. 14 (10 terms), 16 terms, 20 terms (damping effects,
friction and freeplay added)."""

PATTERNS = ("mmif", "single", "wrong")
"""Force patterns: the MMIF pattern of the exact FRF, shaker 1 alone, the MMIF pattern with
shaker 2's sign flipped (the pattern of a mode of the other symmetry)."""

RIGS = ("replica", "wing")
PYSINDY_THRESHOLDS = 10
"""Thresholds pysindy's own model sweeps (each an STLSQ fit of its 119-column library: the slow
method)."""
NOISE_FLOOR = 1e-3
"""Relevance threshold as a share of the target RMS when the data carry no noise."""
SPLITS = ("random", "blocks")
"""Sample splits of the comparison (:func:`nlrdm.nonlinear.regression.split_samples`)."""
SELECTS = ("equation", "simulation")
"""Scores the shared tolerance rule chooses along each method's path by."""
DEFAULT_VARIANT = ("equation", "random")
"""(rule, split) of the paper, of ``nlrdm identify``'s default and of the sweeps."""
VARIANTS = tuple((rule, split) for split in SPLITS for rule in SELECTS)
"""Every (rule, split) the comparison reports side by side."""


@dataclass(frozen=True)
class DatasetSpec:
    """One appropriated-burst dataset of the study.

    Parameters
    ----------
    rig : {"replica", "wing"}
    mode : int
        Appropriated mode (1-based).
    noise : float
        Channel noise, fraction of each channel's RMS.
    seed : int
        Seed of the noise and of the random half split.
    level : float
        Burst amplitude as a multiple of :data:`study.rigs.burst.DEFAULT_LEVELS`.
    pattern : {"mmif", "single", "wrong"}
        Force pattern (:data:`PATTERNS`).
    decay : float
        Free decay kept after the burst, in time constants ``1 / (zeta_r omega_r)`` (6: the
        rig's default record, which decays to below 1 %).
    library : str
        Key of :data:`LIBRARIES`.
    """

    rig: str = "replica"
    mode: int = 1
    noise: float = 0.01
    seed: int = 0
    level: float = 1.0
    pattern: str = "mmif"
    decay: float = 6.0
    library: str = "cubic"

    def __post_init__(self) -> None:
        if self.rig not in RIGS:
            raise OptionError(f"unknown rig {self.rig!r}; known: {', '.join(RIGS)}")
        if self.mode not in NONLINEAR_MODES:
            raise OptionError(f"mode {self.mode} is not a nonlinear mode {NONLINEAR_MODES}")
        if self.pattern not in PATTERNS:
            raise OptionError(f"unknown pattern {self.pattern!r}; known: {', '.join(PATTERNS)}")
        if self.library not in LIBRARIES:
            raise OptionError(f"unknown library {self.library!r}; known: {', '.join(LIBRARIES)}")
        if not (self.noise >= 0.0 and self.level > 0.0 and self.decay > 0.0):
            raise OptionError(f"bad dataset values: noise={self.noise}, level={self.level}, "
                              f"decay={self.decay}")

    @property
    def name(self) -> str:
        """Short label, ``"replica/mode1/noise0.01/seed0"`` plus the non-default settings."""
        extras = [f"{key}={value}" for key, value in asdict(self).items()
                  if key not in ("rig", "mode", "noise", "seed")
                  and value != getattr(DatasetSpec, key)]
        return "/".join([self.rig, f"mode{self.mode}", f"noise{self.noise:g}",
                         f"seed{self.seed}", *extras])


@dataclass(frozen=True, eq=False)
class Dataset:
    """A burst test in modal space, its noise-free twin, and the true equation of the mode.

    Parameters
    ----------
    spec : DatasetSpec
    record, clean : ModalRecord
        Noisy and noise-free modal records (N samples, 5 modes).
    t1 : float
        End of the burst's ramp-up (s): the first fitted instant.
    truth : dict of str to float
        True nonlinear terms of the mode's equation (LHS sign of Eq. 15).
    truth_linear : dict of str to float
        True ``c`` (N s/m) and ``k`` (N/m).
    """

    spec: DatasetSpec
    record: ModalRecord
    clean: ModalRecord
    t1: float
    truth: dict[str, float]
    truth_linear: dict[str, float]

    @property
    def name(self) -> str:
        """The spec's label."""
        return self.spec.name

    @property
    def rig(self) -> str:
        """``"replica"`` or ``"wing"``."""
        return self.spec.rig

    @property
    def mode(self) -> int:
        """Appropriated mode (1-based)."""
        return self.spec.mode


@dataclass(frozen=True, eq=False)
class Prepared:
    """The one regression problem every method gets, and what the scoring needs.

    Parameters
    ----------
    dataset : Dataset
    states : ModalStates
        Band-limited modal states of the noisy record and the fitted window.
    problem : RegressionProblem
    contributions : dict of str to float
        RMS (N) of each true term's ``A * term`` over the fitted samples (noise-free states).
    noise_rms : float
        RMS (N) of the noise on the target over the fitted samples.
    threshold : float
        Relevance threshold (N): ``noise_rms``, or :data:`NOISE_FLOOR` of the target RMS.
    split : str
        The problem's split (:data:`SPLITS`).
    shooting : ShootingData or None
        Validation windows of the split, for the windowed simulation error.
    measure_edge : float
        Lower edge of the windowed error's band (:func:`nlrdm.nonlinear.states.measure_band`).
    """

    dataset: Dataset
    states: ModalStates
    problem: RegressionProblem
    contributions: dict[str, float]
    noise_rms: float
    threshold: float
    split: str = "random"
    shooting: ShootingData | None = None
    measure_edge: float = MEASURE_EDGE

    @property
    def relevant(self) -> tuple[str, ...]:
        """True terms whose contribution is above the threshold."""
        return tuple(name for name, rms in self.contributions.items() if rms > self.threshold)


@dataclass(frozen=True)
class Score:
    """How one method did on one dataset (JSON-serialisable through :meth:`to_dict`).

    ``nmse_simulation`` is ``None`` exactly when ``stable`` is False; every score is ``None``
    when the method raised (``error`` holds the one-line reason).
    """

    dataset: str
    method: str
    problem_hash: str
    terms: tuple[str, ...]
    coefficients: dict[str, float]
    forced: dict[str, float]
    nmse_equation: float | None
    nmse_simulation: float | None
    stable: bool
    precision: float | None
    recall: float | None
    coef_errors: dict[str, float]
    coef_error_direct: float | None
    coef_error_linear: float | None
    relevant: tuple[str, ...]
    relevant_outside_library: tuple[str, ...]
    max_correlation: float | None
    seconds: float
    error: str | None = None
    settings: dict = field(default_factory=dict)
    nmse_simulation_windowed: float | None = None
    rule: str = "equation"
    split: str = "random"
    front: tuple = ()
    noise_windows: float | None = None
    truth_windows: float | None = None
    path: tuple = ()

    def to_dict(self) -> dict:
        """Plain dict for JSON."""
        return asdict(self)


# --- datasets ---------------------------------------------------------------------------------


@lru_cache(maxsize=2)
def _rig(name: str):
    return replica_rig() if name == "replica" else wing_rig()


def _clean_burst(rig: str, mode: int, level: float, pattern: str, decay: float,
                 kind: str | None = None):
    """Noise-free burst and the samples kept of it (``decay`` time constants after the burst);
    ``kind`` is the burst (:data:`study.rigs.burst.KINDS`; the mode's default if None)."""
    model = _rig(rig)
    modes = model.modes(5)
    burst = _simulated_burst(rig, mode, level, pattern, kind or default_kind(mode))
    tau = 1.0 / (modes.zeta[mode - 1] * 2.0 * np.pi * modes.freq_hz[mode - 1])
    n = min(burst.record.t.size, int(round((burst.t3 + decay * tau) * model.fs)) + 1)
    return burst, n


@lru_cache(maxsize=8)
def _simulated_burst(rig: str, mode: int, level: float, pattern: str, kind: str):
    """Noise-free burst, cached: the seeds and record lengths of one setting share the
    (deterministic) simulation."""
    model = _rig(rig)
    exact = true_pattern(model, mode)
    patterns = {"mmif": exact, "single": np.array([1.0, 0.0]),
                "wrong": np.array([1.0, -exact[1]])}
    return appropriated_burst(model, mode, level=level * DEFAULT_LEVELS[rig][mode],
                              pattern=patterns[pattern], kind=kind)


def make_dataset(spec: DatasetSpec, kind: str | None = None) -> Dataset:
    """Simulate (or reuse) the noise-free burst, add seeded noise, transform to modal space.

    ``kind`` is the burst (``"chirp"``: Eq. 13, ``"sine"``: Eq. 8; the mode's default if None).
    """
    burst, n = _clean_burst(spec.rig, spec.mode, spec.level, spec.pattern, spec.decay, kind)
    model = _rig(spec.rig)
    modes = model.modes(5)
    record = burst.record
    force, accel = record.force[:n], record.accel[:n]
    noisy = noisy_record(force, accel, record.shaker_sensor, model.fs, spec.noise, spec.seed)
    clean = noisy_record(force, accel, record.shaker_sensor, model.fs, 0.0, spec.seed)
    modal = [to_modal(r, modes.shapes, modes.shapes_at_shakers, modes.modal_mass, spec.mode)
             for r in (noisy, clean)]
    truth = model.modal_truth(NONLINEAR_MODES)[spec.mode - 1]
    return Dataset(spec=spec, record=modal[0], clean=modal[1], t1=burst.t1,
                   truth={k: v for k, v in truth.terms.items() if v != 0.0},
                   truth_linear={"c": truth.c, "k": truth.k})


def prepare(dataset: Dataset, split: str = "random",
            measure_edge: float = MEASURE_EDGE) -> Prepared:
    """The regression problem of the dataset (its library, its seeded split) and the truth's size,
    with the split's shooting windows in the windowed error's band at ``measure_edge``.

    Raises
    ------
    NlrdmError
        If the library is degenerate on these data.
    """
    return with_split(replace(_prepare_random(dataset), measure_edge=measure_edge), split)


def with_split(prepared: Prepared, split: str) -> Prepared:
    """The same prepared dataset with the problem split by ``split`` and its shooting windows."""
    problem = prepared.problem
    if split != prepared.split:
        train, valid = split_samples(problem.y.size, prepared.dataset.spec.seed, split)
        problem = replace(problem, train=train, valid=valid)
    if prepared.shooting is not None and problem is prepared.problem:
        return prepared
    data = shooting_data(prepared.dataset.record, prepared.states, problem,
                         lower_edge=prepared.measure_edge)
    return replace(prepared, problem=problem, split=split, shooting=data)


def _prepare_random(dataset: Dataset) -> Prepared:
    spec, record = dataset.spec, dataset.record
    library, add = LIBRARIES[spec.library]
    states = modal_states(record, start=dataset.t1)
    columns = BandLimitedColumns(record, states)
    terms = candidate_terms(record, states, library, add, NONLINEAR_MODES, spec.seed,
                            columns=[columns])
    problem = regression_problem(record, states, terms, spec.seed, columns=columns)
    rows = np.flatnonzero(states.window)
    clean_states = modal_states(dataset.clean, band_hz=states.band_hz, start=dataset.t1)
    dt = record.dt
    noise = band_limit(_target(record) - _target(dataset.clean), dt, states.band_hz)[rows]
    noise_rms = float(np.sqrt(np.mean(noise**2)))
    names = list(dataset.truth)
    values = band_limit(evaluate([parse_term(n) for n in names], clean_states.p, clean_states.v),
                        dt, states.band_hz)[rows] if names else np.zeros((rows.size, 0))
    contributions = {name: float(np.sqrt(np.mean((dataset.truth[name] * values[:, j]) ** 2)))
                     for j, name in enumerate(names)}
    floor = NOISE_FLOOR * float(np.sqrt(np.mean(problem.y**2)))
    return Prepared(dataset, states, problem, contributions, noise_rms, max(noise_rms, floor))


def _target(record: ModalRecord) -> np.ndarray:
    r = record.mode - 1
    return record.force[:, r] - record.mass[r] * record.accel[:, r]


# --- methods ----------------------------------------------------------------------------------


def _pysindy(prepared: Prepared) -> Selection:
    """pysindy's own model on the fitted window's states, force as control input."""
    record, states = prepared.dataset.record, prepared.states
    rows = np.flatnonzero(states.window)
    r = record.mode - 1
    return fit_pysindy_model(record.t[rows], states.p[rows], states.v[rows], record.force[rows, r],
                             float(record.mass[r]), record.mode, prepared.problem,
                             n_thresholds=PYSINDY_THRESHOLDS)


def method_runners() -> dict[str, Callable[[Prepared], Selection]]:
    """Every compared method: each of ``baselines.METHODS`` (the exhaustive search first), then
    pysindy's own model.

    Each runner takes the prepared dataset and hands its single ``problem`` object to the method.
    """
    runners: dict[str, Callable[[Prepared], Selection]] = {}
    for name, select in METHODS.items():
        runners[name] = lambda prepared, select=select: select(prepared.problem)
    runners["pysindy_model"] = _pysindy
    return runners


METHOD_NAMES = tuple(method_runners())
"""Names of the compared methods, in report order."""


def problem_hash(problem: RegressionProblem) -> str:
    """SHA-256 of the problem's arrays, names and split: equal hashes mean identical problems."""
    digest = hashlib.sha256()
    for array in (problem.theta, problem.y, problem.forced, problem.train, problem.valid):
        digest.update(np.ascontiguousarray(array).tobytes())
    digest.update("|".join(problem.names + problem.forced_names).encode())
    return digest.hexdigest()


# --- scoring ----------------------------------------------------------------------------------


def whole_record_nmse(prepared: Prepared, selection: Selection, memo: dict | None = None
                      ) -> float | None:
    """Whole-record simulation NMSE (%) of a model on the validation rows (``None``: diverged).

    ``memo`` (one per problem) keeps the scores of the equations already integrated: methods
    often choose the same model, and the exhaustive front holds most of their choices.
    """
    key = (tuple(sorted(selection.forced.items())),
           tuple(sorted((name, selection.coefficients[name]) for name in selection.terms)))
    if memo is not None and key in memo:
        return memo[key]
    value = simulation_scores(prepared.dataset.record, prepared.states, prepared.problem,
                              selection)[1]["nmse_simulation"]
    if memo is not None:
        memo[key] = value
    return value


def score_selection(prepared: Prepared, selection: Selection, method: str, digest: str,
                    seconds: float, windowed: float | None = None, rule: str = "equation",
                    front: tuple = (), memo: dict | None = None) -> Score:
    """Score a method's model on the prepared dataset by the module's rules (same for all).

    ``windowed`` is the model's windowed simulation NMSE (``None``: diverged or not computed),
    ``rule`` the score it was chosen by, ``front`` the exhaustive search's scored front,
    ``memo`` the problem's whole-record scores so far (:func:`whole_record_nmse`).
    """
    problem = prepared.problem
    columns = selection.columns(problem)
    coefficients = np.array([selection.forced[n] for n in problem.forced_names]
                            + [selection.coefficients[problem.names[j]] for j in columns])
    whole = whole_record_nmse(prepared, selection, memo)
    precision, recall, relevant, outside = _recovery(prepared, selection.terms)
    errors = _coefficient_errors(prepared, selection)
    direct = [e for name, e in errors.items() if name not in ("c", "k")]
    return Score(
        dataset=prepared.dataset.spec.name, method=method, problem_hash=digest,
        terms=tuple(selection.terms), coefficients=dict(selection.coefficients),
        forced=dict(selection.forced), nmse_equation=problem.score(columns, coefficients),
        nmse_simulation=whole, stable=whole is not None,
        precision=precision, recall=recall, coef_errors=errors,
        coef_error_direct=max(direct) if direct else None,
        coef_error_linear=max(errors["c"], errors["k"]), relevant=relevant,
        relevant_outside_library=outside, max_correlation=candidate_correlation(problem),
        seconds=seconds,
        settings=asdict(prepared.dataset.spec), nmse_simulation_windowed=windowed, rule=rule,
        split=prepared.split, front=front)


def candidate_correlation(problem: RegressionProblem) -> float:
    """Largest |correlation| between two candidate columns on the training half (0 if < 2)."""
    if problem.n_candidates < 2:
        return 0.0
    corr = np.corrcoef(problem.theta[problem.train], rowvar=False)
    return float(np.max(np.abs(corr[np.triu_indices_from(corr, k=1)])))


def _recovery(prepared: Prepared, selected: Sequence[str]
              ) -> tuple[float, float, tuple[str, ...], tuple[str, ...]]:
    library = set(prepared.problem.names)
    relevant = tuple(n for n in prepared.relevant if n in library)
    outside = tuple(n for n in prepared.relevant if n not in library)
    hits = len(set(selected) & set(relevant))
    precision = hits / len(selected) if selected else 1.0
    recall = hits / len(relevant) if relevant else 1.0
    return precision, recall, relevant, outside


def _coefficient_errors(prepared: Prepared, selection: Selection) -> dict[str, float]:
    dataset = prepared.dataset
    mode = dataset.spec.mode
    errors = {name: abs(selection.forced[name] - true) / abs(true)
              for name, true in dataset.truth_linear.items()}
    for name, true in dataset.truth.items():
        if name in prepared.problem.names and parse_term(name).modes == (mode,):
            errors[name] = abs(selection.coefficients.get(name, 0.0) - true) / abs(true)
    return errors


def failed_score(spec: DatasetSpec, method: str, digest: str, seconds: float,
                 error: NlrdmError, rule: str = "equation", split: str = "random") -> Score:
    """The record of a method (or a dataset) that raised: no scores, not stable, reason kept."""
    return Score(dataset=spec.name, method=method, problem_hash=digest, terms=(),
                 coefficients={}, forced={}, nmse_equation=None, nmse_simulation=None,
                 stable=False, precision=None, recall=None, coef_errors={},
                 coef_error_direct=None, coef_error_linear=None, relevant=(),
                 relevant_outside_library=(), max_correlation=None, seconds=seconds,
                 error=str(error), settings=asdict(spec), rule=rule, split=split)


@dataclass(frozen=True)
class PathModels:
    """The models a method's path offers, and which of them each rule chose.

    Parameters
    ----------
    models : list of (tuple of int, ndarray or None)
        Columns and coefficients (forced first; ``None``: collinear) of each model on the path:
        refits on the training half, or pysindy's own coefficients.
    sizes : list of int
        Size the tolerance rule counts for each model (candidate terms; pysindy: nonzero terms).
    errors : WindowedError
        Windowed simulation NMSE of each model.
    equation_choice, simulation_choice : int
        Index of the model chosen by the equation rule (the method's own) and by the simulation
        rule.
    """

    models: list
    sizes: list
    errors: object
    equation_choice: int
    simulation_choice: int

    def windowed(self, index: int) -> float | None:
        """Windowed NMSE (%) of model ``index``; ``None`` if it diverged."""
        return None if self.errors.diverged[index] else float(self.errors.nmse[index])


@dataclass
class _WindowedCache:
    """Windowed errors of the models already integrated on one problem, and their cost.

    A model is fixed by its columns (in order) and coefficients, so methods that reach the same
    refit share its score; each method is charged the mean cost per model times its path's
    length, whoever computed it first.
    """

    scores: dict = field(default_factory=dict)
    seconds: float = 0.0

    def errors(self, problem: RegressionProblem, models: list,
               data: ShootingData) -> WindowedError:
        """Windowed errors of ``models`` (columns, coefficients), integrating only new ones."""
        keys = [(columns, None if values is None else values.tobytes())
                for columns, values in models]
        todo = {key: model for key, model in zip(keys, models) if key not in self.scores}
        start = perf_counter()
        fresh = path_errors(problem, list(todo.values()), data)
        self.seconds += perf_counter() - start
        for j, key in enumerate(todo):
            self.scores[key] = (float(fresh.nmse[j]), bool(fresh.diverged[j]), fresh.offsets[j])
        kept = [self.scores[key] for key in keys]
        return WindowedError(nmse=np.array([x[0] for x in kept]),
                             diverged=np.array([x[1] for x in kept], dtype=bool),
                             n_windows=data.windows.n_windows,
                             offsets=np.array([x[2] for x in kept]))


def path_models(prepared: Prepared, selection: Selection, whole: bool = True,
                cache: _WindowedCache | None = None) -> PathModels:
    """The path a method recorded in its Selection, scored by windowed simulation error.

    The exhaustive search's path is its front (``details["best_per_size"]``); a baseline's is
    ``details["path"]``, refitted; pysindy's model keeps its own coefficients
    (``path_coefficients``). With ``whole=False`` (or no recorded path) the path is the chosen
    model alone, with the method's own coefficients.
    """
    problem, details = prepared.problem, selection.details
    index = {name: j for j, name in enumerate(problem.names)}
    chosen = selection.columns(problem)
    own = np.array([selection.forced[n] for n in problem.forced_names]
                   + [selection.coefficients[problem.names[j]] for j in chosen])
    if not whole or not ({"path", "best_per_size"} & set(details)):
        models, sizes, equation_choice = [(chosen, own)], [len(chosen)], 0
    elif "path_coefficients" in details:
        models = [(tuple(index[n] for n in terms), np.asarray(values, dtype=float))
                  for terms, values in zip(details["path"], details["path_coefficients"])]
        sizes = list(details["path_sizes"])
        equation_choice = next(i for i, (columns, values) in enumerate(models)
                               if columns == chosen and np.array_equal(values, own))
    else:
        terms = ([row["terms"] for row in details["best_per_size"]]
                 if "best_per_size" in details else details["path"])
        supports = list(dict.fromkeys(tuple(sorted(index[n] for n in t)) for t in terms))
        if tuple(sorted(chosen)) not in supports:
            supports.append(tuple(sorted(chosen)))
        models = refit_models(problem, supports)
        sizes = [len(columns) for columns in supports]
        equation_choice = supports.index(tuple(sorted(chosen)))
    errors = (path_errors(problem, models, prepared.shooting) if cache is None
              else cache.errors(problem, models, prepared.shooting))
    return PathModels(models, sizes, errors, equation_choice,
                      choose_by_simulation_on_path(sizes, errors, equation_choice))


def _simulation_selection(prepared: Prepared, selection: Selection, path: PathModels) -> Selection:
    """The Selection of the simulation rule's model on the method's path."""
    columns, coefficients = path.models[path.simulation_choice]
    details = {**selection.details, "select": "simulation",
               "rule": describe_rule("tolerance", SIMULATION_TOLERANCE),
               "path_nmse_windowed": [path.windowed(i) for i in range(len(path.models))]}
    return Selection.from_coefficients(prepared.problem, selection.method, columns, coefficients,
                                       selection.seconds, details)


def scored_front(prepared: Prepared, selection: Selection, path: PathModels,
                 memo: dict | None = None) -> tuple[dict, ...]:
    """The exhaustive front with each model's equation, windowed and whole-record simulation NMSE
    (``memo``: :func:`whole_record_nmse`)."""
    problem = prepared.problem
    rows = []
    for i, (columns, coefficients) in enumerate(path.models):
        if coefficients is None:
            continue
        model = Selection.from_coefficients(problem, "exhaustive", columns, coefficients, 0.0)
        rows.append({"size": len(columns), "terms": list(model.terms),
                     "nmse_equation": model.nmse_valid, "nmse_simulation_windowed": path.windowed(i),
                     "nmse_simulation": whole_record_nmse(prepared, model, memo)})
    return tuple(rows)


def equation_windows(data: ShootingData, terms: dict, c: float, k: float,
                     offset: bool = True) -> float | None:
    """Windowed simulation NMSE (%) of one equation given by ``c``, ``k`` and ``terms``
    (``None`` if it diverged)."""
    names = list(terms)
    error = models_errors(data, names, np.array([c]), np.array([k]),
                          np.array([[terms[n] for n in names]]), offset=offset)
    return None if error.diverged[0] else float(error.nmse[0])


def noise_only_windows(prepared: Prepared, data: ShootingData) -> float:
    """NMSE (%) of the noisy against the noise-free displacement on the windows' scored samples:
    what the measurement noise alone gives the windowed simulation error."""
    dataset = prepared.dataset
    clean = modal_states(dataset.clean, band_hz=data.band_hz, start=dataset.t1)
    return noise_only_nmse(data, clean.p_band[:, dataset.spec.mode - 1])


def noise_only_nmse(data: ShootingData, clean: np.ndarray) -> float:
    """NMSE (%) of the measured against the noise-free band-limited displacement ``clean`` (N,)
    on the samples the windows of ``data`` score."""
    rows = np.flatnonzero(data.windows.covered() & data.windows.scored)
    error = np.sum((data.measured[rows] - clean[rows]) ** 2)
    return float(nmse_from_sse(np.array([error]), data.measured[rows])[0])


def with_references(prepared: Prepared, scores: Sequence[Score]) -> list[Score]:
    """``scores`` with the split's ``noise_windows`` (noise-only windowed NMSE) and
    ``truth_windows`` (the exact equation's windowed NMSE) filled in: the resolution and the
    reference of the windowed error on these validation windows."""
    data = prepared.shooting
    if data is None:
        return list(scores)
    linear = prepared.dataset.truth_linear
    noise = noise_only_windows(prepared, data)
    truth = equation_windows(data, prepared.dataset.truth, linear["c"], linear["k"])
    return [replace(score, noise_windows=noise, truth_windows=truth) for score in scores]


def path_rows(prepared: Prepared, path: PathModels) -> tuple[dict, ...]:
    """Every model of a method's path: ``size`` (as its rule counts it), ``terms``,
    ``nmse_equation`` (validation) and ``nmse_simulation_windowed`` (``None``: diverged or
    collinear), so that another rule can be applied to the path afterwards."""
    problem = prepared.problem
    rows = []
    for i, (columns, coefficients) in enumerate(path.models):
        rows.append({"size": int(path.sizes[i]), "terms": [problem.names[j] for j in columns],
                     "nmse_equation": (None if coefficients is None
                                       else problem.score(columns, coefficients)),
                     "nmse_simulation_windowed": path.windowed(i)})
    return tuple(rows)


def run_methods(prepared: Prepared, methods: Sequence[str] | None = None,
                rules: Sequence[str] = ("equation",)) -> list[Score]:
    """Run every method on the one problem of ``prepared`` and score each the same way.

    Each method runs once; with ``"simulation"`` in ``rules`` its path is also scored by the
    windowed simulation error and chosen along by that score (one more Score per method).

    Raises
    ------
    OptionError
        If a method or rule name is unknown.
    RuntimeError
        If a method modified the shared problem's arrays (the comparison would be unfair).
    """
    runners = method_runners()
    methods = tuple(methods or runners)
    unknown = [m for m in methods if m not in runners] + [r for r in rules if r not in SELECTS]
    if unknown:
        raise OptionError(f"unknown methods or rules {unknown}; known: {', '.join(runners)}; "
                          f"{', '.join(SELECTS)}")
    digest = problem_hash(prepared.problem)
    scores = {rule: [] for rule in rules}
    cache, memo = _WindowedCache(), {}
    for method in methods:
        start = perf_counter()
        try:
            selection = runners[method](prepared)
        except NlrdmError as error:
            for rule in rules:
                scores[rule].append(failed_score(prepared.dataset.spec, method, digest,
                                                 perf_counter() - start, error, rule,
                                                 prepared.split))
            continue
        seconds = perf_counter() - start
        if problem_hash(prepared.problem) != digest:
            raise RuntimeError(f"method {method} modified the shared regression problem")
        full = "simulation" in rules
        before = cache.seconds
        path = (path_models(prepared, selection, whole=full, cache=cache)
                if prepared.shooting is not None else None)
        path_seconds = perf_counter() - start - seconds - (cache.seconds - before)
        if path is not None:
            path_seconds += cache.seconds / max(len(cache.scores), 1) * len(path.models)
        front = (scored_front(prepared, selection, path, memo)
                 if method == "exhaustive" and path is not None and full else ())
        equation = score_selection(prepared, selection, method, digest, seconds,
                                   path.windowed(path.equation_choice) if path else None,
                                   "equation", front, memo)
        scored = path_rows(prepared, path) if path is not None and full else ()
        equation = replace(equation, path=scored)
        if "equation" in rules:
            scores["equation"].append(equation)
        if "simulation" in rules:
            if path is None:
                raise OptionError("the simulation rule needs the prepared shooting windows")
            if path.simulation_choice == path.equation_choice:
                scores["simulation"].append(replace(equation, rule="simulation",
                                                    seconds=seconds + path_seconds))
            else:
                scores["simulation"].append(replace(score_selection(
                    prepared, _simulation_selection(prepared, selection, path), method, digest,
                    seconds + path_seconds, path.windowed(path.simulation_choice), "simulation",
                    front, memo), path=scored))
    return [score for rule in rules for score in scores[rule]]


def evaluate_spec(spec: DatasetSpec, methods: Sequence[str] | None = None,
                  variants: Sequence[tuple[str, str]] = (DEFAULT_VARIANT,)) -> list[Score]:
    """Dataset of ``spec`` -> every method's score, per (rule, split) of ``variants``.

    The unit of parallel work. BLAS runs single-threaded: the parallelism is over datasets, and
    on a shared machine a multi-threaded BLAS under load is several times slower than one thread.
    A dataset that cannot be generated or regressed (the coupled replica diverging at a high
    level, a degenerate library) gives one failed row per method and variant, its reason in
    ``error``. Rows come split by split, rule by rule within a split.
    """
    methods = tuple(methods or METHOD_NAMES)
    splits = tuple(dict.fromkeys(split for _, split in variants))
    rows = []
    with threadpool_limits(limits=1):
        try:
            base = _prepare_random(make_dataset(spec))
        except NlrdmError as error:
            return [failed_score(spec, method, "", 0.0, error, rule, split)
                    for rule, split in variants for method in methods]
        for split in splits:
            rules = tuple(rule for rule, s in variants if s == split)
            try:
                prepared = with_split(base, split)
            except NlrdmError as error:
                rows += [failed_score(spec, method, "", 0.0, error, rule, split)
                         for rule in rules for method in methods]
                continue
            rows += with_references(prepared, run_methods(prepared, methods, rules))
    return rows


def compile_kernels() -> None:
    """Compile the numba kernels a dataset's evaluation uses, or load them from numba's cache.

    Both rigs' simulation, the search and the windowed simulation error, on one small evaluation
    per rig. Run once before worker processes start: on a fresh clone each worker would
    otherwise compile the same kernels itself (about 40 s of CPU each), and they then load what
    this call wrote to the cache.
    """
    for rig in RIGS:
        evaluate_spec(DatasetSpec(rig=rig, mode=1), ("exhaustive",), (("simulation", "random"),))


def is_default_variant(score: Score) -> bool:
    """Whether a score's model was chosen by the equation rule on the random half split."""
    return (score.rule, score.split) == DEFAULT_VARIANT


def comparison_specs(seeds: Sequence[int], noise: float = 0.01,
                     rigs: Sequence[str] = RIGS) -> list[DatasetSpec]:
    """Both rigs, every nonlinear mode, the given seeds, default test settings otherwise."""
    return [DatasetSpec(rig=rig, mode=mode, noise=noise, seed=seed)
            for rig in rigs for mode in NONLINEAR_MODES for seed in seeds]


def with_value(spec: DatasetSpec, key: str, value) -> DatasetSpec:
    """``spec`` with one field changed (the sweep's parameter)."""
    return replace(spec, **{key: value})
