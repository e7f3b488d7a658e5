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
* ``nmse_simulation``: :func:`nlrdm.identify.simulation_scores`; ``None`` with ``stable=False`` when
  the identified equation diverges (never NaN).
* Term recovery: a true term is *relevant* when its contribution, the RMS over the fitted samples
  of ``A_true * term`` evaluated on the noise-free modal states, exceeds the RMS of the noise on
  the target ``f_r - m_r a_r`` over the same samples (noisy minus noise-free target), or 0.1 % of
  the target RMS when the data are noise-free. ``precision`` = relevant selected / selected
  (1 when nothing is selected), ``recall`` = relevant selected / relevant terms in the library (1
  when there are none). Relevant true terms outside the library are listed, not counted.
* Coefficient error of the direct terms: ``|A_hat - A_true| / |A_true|`` for ``c``, ``k`` and each
  true nonzero direct nonlinear term in the library (only mode r's states), an unselected term
  counting as ``A_hat = 0`` (error 1).
* ``seconds``: wall-clock time of the method call, measured here.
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
from nlrdm.errors import NlrdmError, OptionError
from nlrdm.model.terms import evaluate, parse_term
from nlrdm.nonlinear.identify import candidate_terms, regression_problem, simulation_scores
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.states import ModalStates, modal_states
from nlrdm.nonlinear.transform import band_limit, to_modal
from nlrdm.records import ModalRecord
from study.rigs import NONLINEAR_MODES
from study.rigs.burst import DEFAULT_LEVELS, appropriated_burst, true_pattern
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
"""Thresholds pysindy's own model sweeps (each is a full ``SINDy.fit``: the slow method)."""
NOISE_FLOOR = 1e-3
"""Relevance threshold as a share of the target RMS when the data carry no noise."""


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
    """

    dataset: Dataset
    states: ModalStates
    problem: RegressionProblem
    contributions: dict[str, float]
    noise_rms: float
    threshold: float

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

    def to_dict(self) -> dict:
        """Plain dict for JSON."""
        return asdict(self)


# --- datasets ---------------------------------------------------------------------------------


@lru_cache(maxsize=2)
def _rig(name: str):
    return replica_rig() if name == "replica" else wing_rig()


@lru_cache(maxsize=8)
def _clean_burst(rig: str, mode: int, level: float, pattern: str, decay: float):
    """Noise-free burst, cached: seeds of one setting share the (deterministic) simulation."""
    model = _rig(rig)
    modes = model.modes(5)
    exact = true_pattern(model, mode)
    patterns = {"mmif": exact, "single": np.array([1.0, 0.0]),
                "wrong": np.array([1.0, -exact[1]])}
    burst = appropriated_burst(model, mode, level=level * DEFAULT_LEVELS[rig][mode],
                               pattern=patterns[pattern])
    tau = 1.0 / (modes.zeta[mode - 1] * 2.0 * np.pi * modes.freq_hz[mode - 1])
    n = min(burst.record.t.size, int(round((burst.t3 + decay * tau) * model.fs)) + 1)
    return burst, n


def make_dataset(spec: DatasetSpec) -> Dataset:
    """Simulate (or reuse) the noise-free burst, add seeded noise, transform to modal space."""
    burst, n = _clean_burst(spec.rig, spec.mode, spec.level, spec.pattern, spec.decay)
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


def prepare(dataset: Dataset) -> Prepared:
    """The regression problem of the dataset (its library, its seeded split) and the truth's size.

    Raises
    ------
    NlrdmError
        If the library is degenerate on these data.
    """
    spec, record = dataset.spec, dataset.record
    library, add = LIBRARIES[spec.library]
    states = modal_states(record, start=dataset.t1)
    terms = candidate_terms(record, states, library, add, NONLINEAR_MODES, spec.seed)
    problem = regression_problem(record, states, terms, spec.seed)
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
    """pysindy's own SINDy model on the fitted window's states, force as control input."""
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


def score_selection(prepared: Prepared, selection: Selection, method: str, digest: str,
                    seconds: float) -> Score:
    """Score a method's model on the prepared dataset by the module's rules (same for all)."""
    problem = prepared.problem
    columns = selection.columns(problem)
    coefficients = np.array([selection.forced[n] for n in problem.forced_names]
                            + [selection.coefficients[problem.names[j]] for j in columns])
    _, simulation = simulation_scores(prepared.dataset.record, prepared.states, problem, selection)
    precision, recall, relevant, outside = _recovery(prepared, selection.terms)
    errors = _coefficient_errors(prepared, selection)
    direct = [e for name, e in errors.items() if name not in ("c", "k")]
    return Score(
        dataset=prepared.dataset.spec.name, method=method, problem_hash=digest,
        terms=tuple(selection.terms), coefficients=dict(selection.coefficients),
        forced=dict(selection.forced), nmse_equation=problem.score(columns, coefficients),
        nmse_simulation=simulation["nmse_simulation"],
        stable=simulation["nmse_simulation"] is not None,
        precision=precision, recall=recall, coef_errors=errors,
        coef_error_direct=max(direct) if direct else None,
        coef_error_linear=max(errors["c"], errors["k"]), relevant=relevant,
        relevant_outside_library=outside, max_correlation=candidate_correlation(problem),
        seconds=seconds,
        settings=asdict(prepared.dataset.spec))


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
                 error: NlrdmError) -> Score:
    """The record of a method (or a dataset) that raised: no scores, not stable, reason kept."""
    return Score(dataset=spec.name, method=method, problem_hash=digest, terms=(),
                 coefficients={}, forced={}, nmse_equation=None, nmse_simulation=None,
                 stable=False, precision=None, recall=None, coef_errors={},
                 coef_error_direct=None, coef_error_linear=None, relevant=(),
                 relevant_outside_library=(), max_correlation=None, seconds=seconds,
                 error=str(error), settings=asdict(spec))


def run_methods(prepared: Prepared, methods: Sequence[str] | None = None) -> list[Score]:
    """Run every method on the one problem of ``prepared`` and score each the same way.

    Raises
    ------
    OptionError
        If a method name is unknown.
    RuntimeError
        If a method modified the shared problem's arrays (the comparison would be unfair).
    """
    runners = method_runners()
    methods = tuple(methods or runners)
    unknown = [m for m in methods if m not in runners]
    if unknown:
        raise OptionError(f"unknown methods {unknown}; known: {', '.join(runners)}")
    digest = problem_hash(prepared.problem)
    scores = []
    for method in methods:
        start = perf_counter()
        try:
            selection = runners[method](prepared)
        except NlrdmError as error:
            scores.append(failed_score(prepared.dataset.spec, method, digest,
                                        perf_counter() - start, error))
            continue
        seconds = perf_counter() - start
        if problem_hash(prepared.problem) != digest:
            raise RuntimeError(f"method {method} modified the shared regression problem")
        scores.append(score_selection(prepared, selection, method, digest, seconds))
    return scores


def evaluate_spec(spec: DatasetSpec, methods: Sequence[str] | None = None) -> list[Score]:
    """Dataset of ``spec`` -> every method's score (the unit of parallel work).

    BLAS runs single-threaded: the parallelism is over datasets, and on a shared machine a
    multi-threaded BLAS under load is several times slower than one thread.
    A dataset that cannot be generated or regressed (the coupled replica diverging at a high
    level, a degenerate library) gives one failed row per method, its reason in ``error``.
    """
    methods = tuple(methods or METHOD_NAMES)
    with threadpool_limits(limits=1):
        try:
            prepared = prepare(make_dataset(spec))
        except NlrdmError as error:
            return [failed_score(spec, method, "", 0.0, error) for method in methods]
        return run_methods(prepared, methods)


def comparison_specs(seeds: Sequence[int], noise: float = 0.01,
                     rigs: Sequence[str] = RIGS) -> list[DatasetSpec]:
    """Both rigs, every nonlinear mode, the given seeds, default test settings otherwise."""
    return [DatasetSpec(rig=rig, mode=mode, noise=noise, seed=seed)
            for rig in rigs for mode in NONLINEAR_MODES for seed in seeds]


def with_value(spec: DatasetSpec, key: str, value) -> DatasetSpec:
    """``spec`` with one field changed (the sweep's parameter)."""
    return replace(spec, **{key: value})
