"""Property-based recovery (issue 8 item 6): noise-free sparse truths are found exactly.

Hypothesis draws the systems (derandomized, so every run sees the same examples):

* two-mode modal equations with a random sparse subset of the cubic library (Eq. 14 for two
  modes), simulated under an appropriated burst with exact ``disp``/``vel`` — the whole
  nonlinear stage (:func:`nlrdm.nonlinear.identify.identify`) must return the true terms, coefficients,
  ``c`` and ``k``;
* random regression problems with a sparse exact truth —
  :func:`~nlrdm.nonlinear.selection.exhaustive.exhaustive_search` must return it.

and through the command line: any JSON in a model file (``nlrdm diagnose --model``) or a modal
model file (``nlrdm identify --modal``) gives a result or a one-line error, never a traceback.
The readers' "arbitrary bytes never crash" property lives in ``tests/test_io.py``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from nlrdm.cli import main
from nlrdm.errors import IntegrationError
from nlrdm.io.write import write_modal
from nlrdm.linear.signals import burst_sine
from nlrdm.model.terms import encode, evaluate
from nlrdm.nonlinear.identify import identify
from nlrdm.nonlinear.library import build_library
from nlrdm.nonlinear.regression import RegressionProblem, split_half
from nlrdm.nonlinear.selection.exhaustive import exhaustive_search
from nlrdm.records import ModalRecord
from nlrdm.simulation.rk4 import simulate_modal

FS = 1024.0
DURATION = 14.0
PROPERTY = settings(derandomize=True, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

#: Eq. 14 for two modes: the four cubic monomials p1^3, p1^2*p2, p1*p2^2, p2^3.
CUBIC = build_library(("cubic_stiffness", "cross_coupling"), (1, 2), 1)


@st.composite
def modal_systems(draw):
    """Masses (kg), frequencies (Hz), damping ratios, burst leak, and per mode the chosen terms
    with the share of the linear restoring force (signed) each contributes at peak response."""
    freq1 = draw(st.floats(10.0, 25.0))
    system = {
        "mass": np.array([draw(st.floats(0.5, 5.0)) for _ in range(2)]),
        "freq": np.array([freq1, freq1 * draw(st.floats(1.15, 2.5))]),
        "zeta": np.array([draw(st.floats(0.01, 0.03)) for _ in range(2)]),
        "leak": draw(st.floats(0.3, 1.0)),
    }
    shares = np.zeros((2, len(CUBIC)))
    for r in range(2):
        chosen = draw(st.lists(st.booleans(), min_size=len(CUBIC), max_size=len(CUBIC)))
        for j in np.flatnonzero(chosen):
            shares[r, j] = draw(st.sampled_from((-1.0, 1.0))) * draw(st.floats(0.25, 0.6))
    system["shares"] = shares
    return system


def _simulate(system: dict) -> tuple[ModalRecord, np.ndarray, np.ndarray, np.ndarray]:
    """The record, and the true coefficients (2, 4), damping and stiffness (2,)."""
    omega = 2 * np.pi * system["freq"]
    mass = system["mass"]
    k, c = mass * omega**2, 2 * system["zeta"] * omega * mass
    t = np.arange(0.0, DURATION, 1 / FS)
    drive = burst_sine(t, system["freq"][0], 1.0, 1.0, 4.0, 5.0)
    force = np.column_stack([drive, system["leak"] * drive])
    code = encode(CUBIC)
    linear = simulate_modal(mass, c, k, code, np.zeros((2, len(CUBIC))), force, 1 / FS, substeps=8)
    # each term's share of its mode's linear force k_r p_r at the linear response's peak
    peak_terms = np.abs(evaluate(CUBIC, linear.p, linear.v)).max(axis=0)
    peak_linear = k * np.abs(linear.p).max(axis=0)
    coeffs = system["shares"] * peak_linear[:, None] / peak_terms[None, :]
    response = simulate_modal(mass, c, k, code, coeffs, force, 1 / FS, substeps=8)
    record = ModalRecord(t=t, force=force, accel=response.a, mass=mass, mode=1, disp=response.p,
                         vel=response.v)
    return record, coeffs, c, k


@settings(PROPERTY, max_examples=15)
@given(modal_systems())
def test_identify_recovers_random_sparse_cubic_modal_equations_exactly(system):
    try:
        record, coeffs, c, k = _simulate(system)
    except IntegrationError:
        assume(False)  # a softening truth that escapes its well under the burst has no record
    equation = identify(record, modes=(1, 2)).equation
    truth = {term.name: coeffs[0, j] for j, term in enumerate(CUBIC) if coeffs[0, j] != 0.0}
    assert set(equation.terms) == set(truth)
    for name, value in truth.items():
        np.testing.assert_allclose(equation.terms[name], value, rtol=1e-6)
    np.testing.assert_allclose([equation.c, equation.k], [c[0], k[0]], rtol=1e-6)


@st.composite
def regression_problems(draw):
    """Random columns of unequal scales, a sparse truth with clear coefficients, exact target."""
    n_candidates = draw(st.integers(3, 9))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n = 400
    scales = 10.0 ** rng.uniform(-3, 3, n_candidates)
    theta = rng.normal(size=(n, n_candidates)) * scales
    forced = rng.normal(size=(n, 2))
    support = draw(st.lists(st.booleans(), min_size=n_candidates, max_size=n_candidates))
    coefficients = np.zeros(n_candidates)
    for j in np.flatnonzero(support):
        coefficients[j] = draw(st.sampled_from((-1.0, 1.0))) * draw(st.floats(0.3, 2.0)) / scales[j]
    y = forced @ np.array([1.5, -0.7]) + theta @ coefficients
    train, valid = split_half(n, seed)
    names = tuple(f"x{j}" for j in range(n_candidates))
    problem = RegressionProblem(theta, y, forced, names, ("c", "k"), train, valid)
    return problem, dict(zip(names, coefficients))


@settings(PROPERTY, max_examples=40)
@given(regression_problems())
def test_exhaustive_search_recovers_a_noise_free_sparse_truth(case):
    problem, coefficients = case
    selection = exhaustive_search(problem).selection
    truth = {name: value for name, value in coefficients.items() if value != 0.0}
    assert set(selection.terms) == set(truth)
    for name, value in truth.items():
        np.testing.assert_allclose(selection.coefficients[name], value, rtol=1e-6)
    np.testing.assert_allclose([selection.forced["c"], selection.forced["k"]], [1.5, -0.7],
                               rtol=1e-6)


# ---------------------------------------------------------------------------- the command line

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6)


@pytest.fixture(scope="module")
def command_line_inputs(tmp_path_factory):
    """A two-mode modal record, the same record as physical (identity shapes), and its model."""
    from tests.test_cli_errors import _modal_model
    from tests.test_identify import _record

    folder = tmp_path_factory.mktemp("cli")
    record = _record(with_states=False, noise=0.005)
    write_modal(folder / "modal.npz", record)
    np.savez(folder / "physical.npz", t=record.t, force=record.force, accel=record.accel,
             shaker_sensor=np.array([0, 1]))
    assert main(["identify", str(folder / "modal.npz"), "--modes", "1,2", "--out",
                 str(folder / "model.json")]) == 0
    return {"folder": folder, "model": json.loads((folder / "model.json").read_text()),
            "modal_model": _modal_model()}


def _exit_cleanly(argv: list[str], capsys) -> None:
    status = main(argv)
    captured = capsys.readouterr()
    if status != 0:
        assert status == 2 and captured.out == ""
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("nlrdm: error:"), captured.err


@settings(PROPERTY, max_examples=15, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["mode", "mass", "c", "k", "terms", "library", "band_hz", "seed",
                            "modes", "start", None]), value=JSON_VALUES)
def test_any_model_file_gives_a_diagnosis_or_one_line(command_line_inputs, capsys, key, value):
    """A model file with one field replaced by any JSON value (or the whole file by it)."""
    folder = command_line_inputs["folder"]
    model = value if key is None else {**command_line_inputs["model"], key: value}
    (folder / "fuzzed.json").write_text(json.dumps(model))
    _exit_cleanly(["diagnose", str(folder / "modal.npz"), "--model", str(folder / "fuzzed.json"),
                   "--json"], capsys)


@settings(PROPERTY, max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["frequency_hz", "damping_ratio", "modal_mass", "shape",
                            "shape_at_shakers", "appropriation", "nonlinear", None]),
       value=JSON_VALUES)
def test_any_modal_model_file_gives_a_model_or_one_line(command_line_inputs, capsys, key, value):
    """A modal model with one field of mode 1 replaced by any JSON value (or the whole file)."""
    folder = command_line_inputs["folder"]
    model = command_line_inputs["modal_model"]
    if key is not None:
        modes = [{**model["modes"][0], key: value}, model["modes"][1]]
        model = {"modes": modes}
    (folder / "fuzzed_modal.json").write_text(json.dumps(model if key is not None else value))
    _exit_cleanly(["identify", str(folder / "physical.npz"), "--modal",
                   str(folder / "fuzzed_modal.json"), "--mode", "1", "--modes", "1,2", "--json"],
                  capsys)
