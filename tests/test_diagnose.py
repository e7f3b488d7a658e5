"""Diagnosis on data with a hidden physical effect (issue 6).

Every record here is generated in modal space with a known equation (one mode, or two coupled
modes), forced by a burst sine, integrated by ``nlrdm.simulation.rk4.simulate_modal`` and passed through
the same pipeline as a measured one: accelerations with noise, integrated in the frequency domain.
The starting model lacks the hidden effect; the diagnosis must name it first and adding it must at
least halve the validation NMSE. On data with nothing missing, no suspect may claim a large cut.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from nlrdm.cli import main
from nlrdm.diagnosis.ladder import ladder
from nlrdm.diagnosis.residuals import LOOP_SHARE, binned_rms, force_phases, residual_loop, reversal_amplitude
from nlrdm.diagnosis.suspects import (
    RULE_RELATIVE,
    UNEXPLAINED,
    DiagnosisReport,
    _verdict,
    band_share,
    diagnose,
    placebo_floor,
)
from nlrdm.errors import OptionError
from nlrdm.io.write import write_json, write_modal
from nlrdm.linear.signals import burst_envelope, burst_sine
from nlrdm.model.equation import ModalEquation
from nlrdm.model.settings import Settings
from nlrdm.model.terms import encode, parse_term
from nlrdm.nonlinear.identify import identify, regression_problem, search_structure
from nlrdm.nonlinear.library import EFFECTS, build_library
from nlrdm.nonlinear.regression import RegressionProblem, Selection, split_half
from nlrdm.nonlinear.states import modal_states
from nlrdm.plotting.diagnosis import diagnosis_figures
from nlrdm.records import ModalRecord
from nlrdm.simulation.rk4 import simulate_modal

FS = 512.0


def modal_record(terms: dict[str, list[float]], freqs=(14.45,), zetas=(0.02,), masses=(2.0,),
                 amplitude=2.0, noise=0.01, seed=0, cross_force=0.25, cross_freq=None,
                 duration=6.0, p0=None) -> ModalRecord:
    """Burst-sine test of a modal system ``m a + c v + k p + sum A term = f`` (mode 1 appropriated).

    ``terms`` maps a term name to its coefficient in each mode's equation. With two modes, mode 2
    gets ``cross_force`` times mode 1's force (an imperfect appropriation), or, with ``cross_freq``
    (Hz), a burst of that size at that frequency (a second tone). Gaussian noise of
    ``noise`` times the RMS is added to each modal acceleration.
    """
    t = np.arange(int(duration * FS)) / FS
    m, omega = np.array(masses), 2.0 * np.pi * np.array(freqs)
    force = np.zeros((t.size, len(freqs)))
    force[:, 0] = burst_sine(t, freqs[0], amplitude, 0.5, 1.5, 2.0)
    second = force[:, 0] if cross_freq is None else burst_sine(t, cross_freq, amplitude, 0.5, 1.5, 2.0)
    force[:, 1:] = cross_force * second[:, None]
    names = list(terms)
    coeffs = np.array([[terms[n][r] for n in names] for r in range(len(freqs))])
    response = simulate_modal(m, 2.0 * np.array(zetas) * omega * m, m * omega**2,
                              encode([parse_term(n) for n in names]), coeffs, force, 1.0 / FS,
                              p0=p0, substeps=8)
    rng = np.random.default_rng(seed)
    accel = response.a + noise * np.sqrt(np.mean(response.a**2, axis=0)) * rng.standard_normal(t.shape
                                                                                              + m.shape)
    return ModalRecord(t, force, accel, m, 1)


def start_model(record: ModalRecord, effects: tuple[str, ...], seed: int = 0) -> ModalEquation:
    """A starting model from a custom effect list (the pipeline's own steps, in order)."""
    states = modal_states(record)
    modes = tuple(range(1, record.mass.size + 1))
    terms = build_library(effects, modes, record.mode) if effects else []
    problem = regression_problem(record, states, terms, seed)
    selection = search_structure(problem).selection if terms else Selection.refit(problem, "linear", (), 0.0)
    return ModalEquation(mode=record.mode, mass=float(record.mass[0]), c=selection.forced["c"],
                         k=selection.forced["k"], terms=dict(selection.coefficients),
                         library=problem.names,
                         settings=Settings(band_hz=states.band_hz, seed=seed, modes=modes))


TWO = {"freqs": (14.45, 17.42), "zetas": (0.02, 0.015), "masses": (2.0, 2.36)}

# (hidden effect, record options, starting effects; None = identify with Eq. 14's cubic library)
HIDDEN = {
    "cubic_stiffness-linear-start": (
        "cubic_stiffness", {"terms": {"p1^3": [4e8]}, "noise": 0.01}, ()),
    "cubic_stiffness-quadratic-start": (
        "cubic_stiffness", {"terms": {"p1^2": [3e5], "p1^3": [2e8]}, "freqs": (20.0,), "zetas": (0.01,),
                            "amplitude": 4.0, "noise": 0.005, "seed": 1}, ("quadratic_stiffness",)),
    "quadratic_stiffness-one-mode": (
        "quadratic_stiffness", {"terms": {"p1^2": [6e5], "p1^3": [3e8]}, "noise": 0.02}, None),
    "quadratic_stiffness-two-modes": (
        "quadratic_stiffness", {"terms": {"p1^2": [4e5, 1e5], "p1*p2": [2e5, 4e5], "p1^3": [2e8, 0.0]},
                                "amplitude": 3.0, "noise": 0.01, "seed": 2, **TWO}, None),
    "cross_coupling-two-modes": (
        "cross_coupling", {"terms": {"p1^3": [2e8, 1e8], "p1^2*p2": [3e8, 0.0]}, "noise": 0.01,
                           "cross_freq": 17.42, "seed": 3, **TWO}, ("cubic_stiffness",)),
    "cross_coupling-weak-appropriation": (
        "cross_coupling", {"terms": {"p1^3": [1e8, 0.0], "p1*p2^2": [4e8, 0.0], "p2^3": [0.0, 2e8]},
                           "amplitude": 3.0, "cross_force": 0.5, "cross_freq": 17.42, "noise": 0.005,
                           "seed": 4, **TWO},
        ("cubic_stiffness", "quadratic_stiffness")),
    "quadratic_damping-strong": (
        "quadratic_damping", {"terms": {"p1^3": [3e8], "v1*|v1|": [20.0]}, "noise": 0.003}, None),
    "quadratic_damping-light-damping": (
        "quadratic_damping", {"terms": {"v1*|v1|": [30.0]}, "zetas": (0.01,), "amplitude": 1.0,
                              "noise": 0.002, "seed": 5}, None),
    "cubic_damping-strong": (
        "cubic_damping", {"terms": {"p1^3": [3e8], "v1^3": [300.0]}, "noise": 0.003}, None),
    "cubic_damping-high-frequency": (
        "cubic_damping", {"terms": {"v1^3": [40.0]}, "freqs": (31.96,), "masses": (1.51,),
                          "amplitude": 6.0, "noise": 0.002, "seed": 6}, None),
    "coulomb_friction-smooth": (
        "coulomb_friction", {"terms": {"p1^3": [3e8], "tanh(v1/0.002)": [0.5]}, "noise": 0.02}, None),
    "coulomb_friction-sharp": (
        "coulomb_friction", {"terms": {"tanh(v1/0.0005)": [0.3]}, "zetas": (0.01,), "amplitude": 3.0,
                             "noise": 0.005, "seed": 7}, None),
    "freeplay-linear-outside": (
        "freeplay", {"terms": {"gap(p1,0.0005)": [8000.0]}, "noise": 0.02}, None),
    "freeplay-with-cubic": (
        "freeplay", {"terms": {"gap(p1,0.0003)": [5000.0], "p1^3": [1e8]}, "freqs": (20.0,),
                     "amplitude": 4.0, "noise": 0.01, "seed": 8}, None),
    "freeplay-softening-joint-opens": (
        "freeplay", {"terms": {"gap(p1,0.0004)": [-5000.0]}, "amplitude": 1.0, "noise": 0.01}, None),
    "clearance_positive-one-sided-contact": (
        "clearance_positive", {"terms": {"max(p1-0.0003,0)": [8000.0]}, "noise": 0.01}, None),
    "clearance_negative-with-cubic": (
        "clearance_negative", {"terms": {"min(p1+0.0005,0)": [6000.0], "p1^3": [1e8]}, "noise": 0.01,
                               "seed": 3}, None),
}
SLOW = {"quadratic_stiffness-two-modes", "cross_coupling-weak-appropriation"}


def _case(name: str):
    marks = [pytest.mark.slow] if name in SLOW else []
    return pytest.param(*HIDDEN[name], id=name, marks=marks)


def _diagnosed(options: dict, start: tuple[str, ...] | None) -> tuple[ModalRecord, DiagnosisReport]:
    record = modal_record(**options)
    seed = options.get("seed", 0)
    equation = identify(record, "cubic", seed=seed).equation if start is None else \
        start_model(record, start, seed)
    return record, diagnose(record, equation)


@pytest.mark.parametrize(("hidden", "options", "start"), [_case(name) for name in HIDDEN])
def test_hidden_effect_named_first_and_halves_validation_nmse(hidden, options, start):
    _, report = _diagnosed(options, start)
    top = report.suspects[0]
    assert top.effect == hidden, report.summary()
    assert top.confident, report.summary()
    assert top.nmse_after <= 0.5 * report.nmse, report.summary()
    assert report.verdict == f"missing {hidden}"
    assert report.accepted == top
    assert "static_offset" in report.not_identifiable


@pytest.mark.parametrize("name", ["quadratic_stiffness-one-mode", "coulomb_friction-smooth",
                                  "freeplay-linear-outside", "cubic_damping-strong"])
def test_identify_with_added_effect_halves_validation_nmse(name):
    hidden, options, _ = HIDDEN[name]
    record = modal_record(**options)
    before = identify(record, "cubic", seed=0)
    report = diagnose(record, before.equation)
    params = {} if report.suspects[0].parameter is None else {hidden: report.suspects[0].parameter}
    after = identify(record, "cubic", add=[hidden], seed=0, params=params)
    assert after.equation.validation["nmse_equation"] <= 0.5 * before.equation.validation["nmse_equation"]


@pytest.mark.parametrize(("name", "clearance", "reading"), [
    ("freeplay-linear-outside", 0.0005, "stiffness added"),
    ("freeplay-softening-joint-opens", 0.0004, "stiffness lost"),
    ("clearance_positive-one-sided-contact", 0.0003, "stiffness added"),
    ("clearance_negative-with-cubic", 0.0005, "stiffness added")])
def test_estimated_clearance_near_the_true_one_and_its_sign_read(name, clearance, reading):
    _, report = _diagnosed(*HIDDEN[name][1:])
    assert report.suspects[0].parameter == pytest.approx(clearance, rel=0.15)
    assert report.suspects[0].reading.startswith(reading)


JENKINS_SLIP = 1e-4
JENKINS = {"terms": {f"slip(p1,{JENKINS_SLIP:g})": [0.3 * 2.0 * (2.0 * np.pi * 14.45) ** 2]},
           "amplitude": 2.0, "noise": 0.01}
HYSTERETIC = ("jenkins_joint", "iwan_joint")


def test_hidden_jenkins_joint_named_with_its_slip_displacement():
    record = modal_record(**JENKINS)
    report = diagnose(record, identify(record, "cubic", seed=0).equation)
    top = report.suspects[0]
    assert top.effect in HYSTERETIC and top.confident, report.summary()
    assert top.nmse_after <= 0.2 * report.nmse
    assert report.loop.history_dependent and report.unexplained is None
    jenkins = next(s for s in report.suspects if s.effect == "jenkins_joint")
    assert jenkins.parameter == pytest.approx(JENKINS_SLIP, rel=0.1)
    # the simulation, which carries the slider between steps, improves with the joint
    assert report.simulation_after < 0.1 * report.nmse_simulation


def test_hidden_jenkins_joint_without_hysteretic_effects_is_unexplained():
    record = modal_record(**JENKINS)
    others = [name for name in EFFECTS if name not in HYSTERETIC]
    report = diagnose(record, identify(record, "cubic", seed=0).equation, effects=others)
    assert not any(s.effect in HYSTERETIC for s in report.suspects)
    assert not any(s.confident for s in report.suspects), report.summary()
    assert report.verdict == UNEXPLAINED
    assert "history-dependent" in report.unexplained
    assert "catalog cannot express" in report.unexplained
    data = json.loads(json.dumps(report.to_dict()))
    assert data["unexplained"] == report.unexplained
    assert data["residual_loop"]["history_dependent"] is True
    assert "unexplained: " in report.summary()


def test_residual_loop_of_analytic_residuals():
    t = np.arange(20000) / FS
    amplitude = 1e-3 * (1.0 + np.exp(-0.2 * t))
    p = amplitude * np.sin(2.0 * np.pi * 15.0 * t)
    v = np.gradient(p, 1.0 / FS)
    noise = np.random.default_rng(5).standard_normal(t.size)
    # a function of p alone has no loop, a force that only changes sign with the motion is all
    # loop, independent noise has none
    assert residual_loop(p, v, p**3 - 0.5 * p).share < 0.05
    assert residual_loop(p, v, np.sign(v)).share == pytest.approx(1.0, abs=0.02)
    assert residual_loop(p, v, noise).share < 0.1
    assert residual_loop(p, v, np.sign(v) + 0.1 * noise).share > LOOP_SHARE


def test_reversal_amplitude_is_the_last_turning_point():
    t = np.arange(4096) / FS
    p = 1e-3 * np.exp(-0.5 * t) * np.sin(2.0 * np.pi * 8.0 * t)
    v = np.gradient(p, 1.0 / FS)
    amplitude = reversal_amplitude(p, v)
    turns = np.flatnonzero(np.diff(np.sign(v)) != 0) + 1
    np.testing.assert_array_equal(amplitude[turns[3]:turns[4]], np.abs(p[turns[3]]))
    assert np.all(np.diff(amplitude[turns[0]:]) <= 1e-18)  # the decay's turning points shrink


NOTHING_MISSING = {
    "cubic-one-mode-quiet": {"terms": {"p1^3": [3e8]}, "noise": 0.002},
    "cubic-one-mode-noisy": {"terms": {"p1^3": [3e8]}, "noise": 0.05, "seed": 11},
    "cubic-one-mode-large": {"terms": {"p1^3": [1e8]}, "amplitude": 5.0, "freqs": (20.0,), "noise": 0.01,
                             "seed": 12},
    "cubic-two-modes": {"terms": {"p1^3": [2e8, 5e7], "p1^2*p2": [1e8, 0.0]}, "noise": 0.01, "seed": 13,
                        **TWO},
}


@pytest.mark.parametrize("options", list(NOTHING_MISSING.values()), ids=list(NOTHING_MISSING))
def test_nothing_missing_no_suspect_claims_a_large_cut(options):
    _, report = _diagnosed(options, None)
    assert report.verdict == "nothing missing", report.summary()
    assert report.unexplained is None and not report.loop.history_dependent
    assert not any(s.confident for s in report.suspects)
    assert all(s.nmse_after > (1.0 - RULE_RELATIVE) * report.nmse for s in report.suspects)


def test_static_offset_not_identifiable_and_not_suggested():
    k = 2.0 * (2.0 * np.pi * 14.45) ** 2
    preload = 2.0
    record = modal_record({"1": [preload]}, p0=np.array([-preload / k]), noise=0.01)
    report = diagnose(record, identify(record, "cubic", seed=0).equation)
    assert "static_offset" in report.not_identifiable
    assert "static_offset" not in [s.effect for s in report.suspects]
    assert report.verdict == "nothing missing", report.summary()


def test_band_share_of_a_constant_is_zero_and_of_a_quadratic_is_not():
    t = np.arange(4096) / FS
    p = (1e-3 * np.exp(-t) * np.sin(2.0 * np.pi * 15.0 * t))[:, None]
    v = np.gradient(p, 1.0 / FS, axis=0)
    share = band_share([parse_term("1"), parse_term("p1^2"), parse_term("p1^3")], p, v, 1.0 / FS,
                       (6.0, 67.5))
    # a constant has no content above 6 Hz; p^2 keeps its second harmonic (30 Hz), p^3 its
    # fundamental and third harmonic
    assert share[0] < 1e-9
    assert share[1] > 0.3
    assert share[2] > 0.9


def test_force_phases_match_the_burst_envelope():
    t = np.arange(int(4.0 * FS)) / FS
    t1, t2, t3, freq = 0.8, 2.0, 2.5, 15.0
    force = burst_sine(t, freq, 1.0, t1, t2, t3)
    phase = force_phases(force, 1.0 / FS, freq)
    envelope = burst_envelope(t, t1, t2, t3)
    period = 1.0 / freq
    # analytic: the triangular envelope reaches 90 % at 0.9 t1 and leaves it at t2 + 0.1 (t3 - t2)
    assert t[phase == "steady"][0] == pytest.approx(0.9 * t1, abs=period)
    assert t[phase == "steady"][-1] == pytest.approx(t2 + 0.1 * (t3 - t2), abs=period)
    assert np.all(envelope[phase == "ramp-up"] < 0.9 + 1e-9)
    assert set(phase[t > t3]) == {"decay"}


def test_binned_rms_equals_direct_computation():
    rng = np.random.default_rng(3)
    x, r = rng.uniform(-1.0, 1.0, 5000), rng.standard_normal(5000)
    profile = binned_rms(x, r, n_bins=5)
    edges = np.linspace(x.min(), x.max(), 6)
    for j in range(5):
        inside = (x >= edges[j]) & ((x < edges[j + 1]) if j < 4 else (x <= edges[j + 1]))
        assert profile.rms[j] == pytest.approx(np.sqrt(np.mean(r[inside] ** 2)), rel=1e-12)


def test_placebo_floor_of_noise_columns_is_tiny():
    rng = np.random.default_rng(4)
    n = 4000
    forced = rng.standard_normal((n, 2))
    y = forced @ np.array([1.0, 2.0]) + rng.standard_normal(n)
    theta = rng.standard_normal((n, 2))
    train, valid = split_half(n, 0)
    problem = RegressionProblem(theta, y, forced, ("a", "b"), ("c", "k"), train, valid)
    before = problem.score((), problem.fit(()))
    # two useless columns on 2000 training samples buy about 2 / 2000 of the error, not more
    assert placebo_floor(problem, 2, before) < 0.01 * before


def test_report_to_dict_is_json_and_summary_names_the_verdict(tmp_path):
    _, options, _ = HIDDEN["quadratic_stiffness-one-mode"]
    record = modal_record(**options)
    report = diagnose(record, identify(record, "cubic", seed=0).equation)
    diagnosis_figures(report, tmp_path)
    data = json.loads(json.dumps(report.to_dict()))
    assert data["measure"] == "equation"
    assert data["nmse"] == pytest.approx(report.nmse, rel=1e-12)
    assert [s["effect"] for s in data["suspects"]][0] == "quadratic_stiffness"
    assert {"effect", "terms", "nmse_after", "meaning"} <= set(data["suspects"][0])
    assert all("parameter" in s for s in data["suspects"] if s["effect"] in ("freeplay", "coulomb_friction"))
    assert {w["phase"] for w in data["worst_windows"]} <= {"ramp-up", "steady", "decay"}
    assert "missing quadratic_stiffness" in report.summary()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["residual_map.png", "residual_profiles.png", "response.png", "suspects.png"])
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in tmp_path.iterdir())


def test_command_line_diagnose_prints_the_json_contract(tmp_path, capsys):
    _, options, _ = HIDDEN["coulomb_friction-smooth"]
    record = modal_record(**options)
    write_modal(tmp_path / "burst.npz", record)
    write_json(tmp_path / "model.json", identify(record, "cubic", seed=0).equation.to_dict())
    assert main(["diagnose", str(tmp_path / "burst.npz"), "--model", str(tmp_path / "model.json"),
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["suspects"][0]["effect"] == "coulomb_friction"
    assert data["suspects"][0]["parameter"] > 0.0
    assert data["nmse"] > 2.0 * data["suspects"][0]["nmse_after"]
    assert data["not_identifiable"] == ["static_offset"]


def test_model_of_another_mode_is_refused():
    _, options, _ = HIDDEN["quadratic_stiffness-one-mode"]
    record = modal_record(**options)
    equation = ModalEquation(mode=2, mass=2.0, c=1.0, k=1.0)
    with pytest.raises(OptionError, match="mode 2"):
        diagnose(record, equation)


@pytest.mark.slow
def test_ladder_accepts_quadratic_stiffness_then_finds_nothing():
    _, options, _ = HIDDEN["quadratic_stiffness-two-modes"]
    record = modal_record(**options)
    rungs = ladder(record, "cubic", seed=2, max_rungs=3)
    assert [r.effects for r in rungs] == [(), ("quadratic_stiffness",)]
    assert rungs[1].nmse_equation <= 0.5 * rungs[0].nmse_equation
    assert rungs[-1].report.verdict == "nothing missing"
    assert rungs[1].equation.settings.modes == rungs[0].equation.settings.modes
    assert rungs[1].nmse_simulation_windows <= rungs[0].nmse_simulation_windows
    assert all(r.note is None for r in rungs)


@pytest.mark.parametrize("name", ["cubic_damping-strong", "coulomb_friction-smooth"])
def test_a_hidden_odd_effect_lowers_the_windowed_simulation_error_and_passes_both_rules(name):
    hidden, options, start = HIDDEN[name]
    record, report = _diagnosed(options, start)
    assert report.simulation_windows_after < report.simulation_windows, report.summary()
    equation = identify(record, "cubic", seed=options.get("seed", 0)).equation \
        if start is None else start_model(record, start, options.get("seed", 0))
    assert diagnose(record, equation, accept="simulation").accepted.effect == hidden


def test_under_the_simulation_rule_an_effect_that_simulates_worse_is_not_accepted():
    """The same report with a worse windowed simulation after the effect: accepted by the
    equation rule, refused by the simulation rule, and the verdict says why."""
    _, options, start = HIDDEN["quadratic_stiffness-one-mode"]
    _, report = _diagnosed(options, start)
    worse = dataclasses.replace(report, simulation_windows_after=2.0 * report.simulation_windows)
    assert worse.accepted == report.suspects[0]                      # the equation rule (default)
    strict = dataclasses.replace(worse, accept="simulation")
    assert strict.accepted is None and strict.to_dict()["accepted"] is None
    assert _verdict(report.suspects, None, 1.0, 2.0, "simulation").endswith("not accepted")
