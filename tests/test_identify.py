"""The nonlinear stage end to end on records from known sparse modal equations."""

import numpy as np
import pytest

from nlrdm.errors import OptionError, RecordError
from nlrdm.linear.signals import burst_sine
from nlrdm.model.terms import encode, parse_term
from nlrdm.nonlinear.identify import (
    BandLimitedColumns,
    identify,
    regression_problem,
    shooting_data,
)
from nlrdm.nonlinear.states import measure_band, modal_states, responding_modes, states_in_band
from nlrdm.records import ModalRecord
from nlrdm.simulation.rk4 import simulate_modal

FS = 1024.0
MASS = np.array([2.0, 2.36])
FREQ = np.array([14.45, 17.42])
ZETA = np.array([0.005, 0.0049])
OMEGA = 2 * np.pi * FREQ
K = MASS * OMEGA**2
C = 2 * ZETA * OMEGA * MASS
NAMES = ["p1^3", "p1^2*p2", "p2^3"]
TRUTH = np.array([[3.4e8, 1.0e9, 0.0], [0.5e8, 0.0, 1.1e9]])


def _record(amplitude=2.0, leak=0.3, with_states=True, noise=0.0, seed=0):
    t = np.arange(0.0, 20.0, 1 / FS)
    drive = burst_sine(t, FREQ[0], amplitude, 2.0, 5.0, 6.0)
    force = np.column_stack([drive, leak * drive])
    response = simulate_modal(MASS, C, K, encode([parse_term(n) for n in NAMES]), TRUTH, force,
                              1 / FS, substeps=8)
    accel = response.a + noise * np.std(response.a, axis=0) * np.random.default_rng(seed).normal(
        size=response.a.shape)
    states = dict(disp=response.p, vel=response.v) if with_states else {}
    return ModalRecord(t=t, force=force, accel=accel, mass=MASS, mode=1, **states)


def test_noise_free_states_give_exact_terms_and_coefficients():
    equation = identify(_record(), modes=(1, 2)).equation
    assert set(equation.terms) == {"p1^3", "p1^2*p2"}
    np.testing.assert_allclose(equation.terms["p1^3"], 3.4e8, rtol=1e-6)
    np.testing.assert_allclose(equation.terms["p1^2*p2"], 1.0e9, rtol=1e-6)
    np.testing.assert_allclose([equation.c, equation.k], [C[0], K[0]], rtol=1e-6)
    assert equation.validation["nmse_equation"] < 1e-8


def test_integrated_accelerations_give_coefficients_close_to_truth():
    """Frequency-domain integration of accelerations only (the paper's way) with 0.5 % noise."""
    equation = identify(_record(with_states=False, noise=0.005), modes=(1, 2)).equation
    assert "p1^3" in equation.terms
    np.testing.assert_allclose(equation.terms["p1^3"], 3.4e8, rtol=0.05)
    np.testing.assert_allclose(equation.k, K[0], rtol=0.01)
    np.testing.assert_allclose(equation.c, C[0], rtol=0.05)
    assert equation.validation["nmse_simulation"] < 1.0


def test_linear_system_gives_no_nonlinear_terms_and_table1_parameters():
    """Invariant: a linear record (tiny amplitude) has a restoring force of about zero."""
    equation = identify(_record(amplitude=0.01, with_states=False), modes=(1, 2)).equation
    assert equation.terms == {}
    np.testing.assert_allclose(equation.k, K[0], rtol=1e-3)
    np.testing.assert_allclose(equation.frequency_hz, FREQ[0], rtol=1e-3)


def test_same_seed_same_numbers_other_seed_other_split():
    record = _record(with_states=False, noise=0.01)
    first, again = identify(record, modes=(1, 2), seed=3), identify(record, modes=(1, 2), seed=3)
    assert first.equation.to_dict() == again.equation.to_dict()
    other = identify(record, modes=(1, 2), seed=4)
    assert not np.array_equal(first.problem.train, other.problem.train)


def test_responding_modes_and_validity_range_follow_the_data():
    assert responding_modes(modal_states(_record(leak=0.0)), 1) == (1,)
    assert responding_modes(modal_states(_record(leak=2.0, amplitude=1.0)), 1) == (1, 2)
    record = _record()
    states = modal_states(record)
    equation = identify(record, modes=(1, 2)).equation
    low, high = equation.validity["p1"]
    assert low < 0 < high
    assert high == pytest.approx(np.abs(states.p_band[states.window, 0]).max(), rel=0.05)


def test_appropriated_mode_must_be_retained():
    with pytest.raises(OptionError, match="must include"):
        identify(_record(), modes=(2,))


def test_large_library_goes_to_branch_and_bound_with_the_same_answer(monkeypatch):
    """Above MAX_EXHAUSTIVE candidates the exact search is branch and bound, and it agrees."""
    from nlrdm.nonlinear import identify as pipeline

    record = _record(with_states=False, noise=0.005)
    options = dict(library="quadratic+cubic", modes=(1, 2), add=["quadratic_damping", "cubic_damping"])
    enumerated = pipeline.identify(record, **options)
    assert len(enumerated.problem.names) == 3 + 4 + 2
    monkeypatch.setattr(pipeline, "MAX_EXHAUSTIVE", 4)
    leaps = pipeline.identify(record, **options)
    assert leaps.search.selection.method == "leaps"
    assert leaps.equation.terms.keys() == enumerated.equation.terms.keys()


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
def test_a_bad_split_seed_is_an_option_error(seed):
    from nlrdm.nonlinear.regression import split_half

    with pytest.raises(OptionError, match="seed"):
        split_half(100, seed)


def test_selection_by_windowed_simulation_and_block_split_keep_the_true_terms():
    """The simulation rule on the noise-free record returns the true support; JSON names the rule."""
    result = identify(_record(), modes=(1, 2), select="simulation", split="blocks")
    assert set(result.equation.terms) == {"p1^3", "p1^2*p2"}
    assert result.search.summary()["select"] == "simulation"
    assert result.equation.validation["simulation_windows"] < 1e-4
    assert all(e is not None for e in result.search.front_simulation)
    with pytest.raises(OptionError, match="unknown select"):
        identify(_record(), modes=(1, 2), select="energy")


def test_levels_fitted_jointly_give_the_exact_equation_and_each_level_its_scores():
    """Two drive levels, noise-free states: one equation with the truth's terms and coefficients;
    the validity range spans both levels; each record keeps its own split and scores."""
    low, high = _record(amplitude=0.7), _record(amplitude=2.0)
    found = identify([low, high], modes=(1, 2))
    equation = found.equation
    assert set(equation.terms) == {"p1^3", "p1^2*p2"}
    np.testing.assert_allclose(equation.terms["p1^3"], 3.4e8, rtol=1e-6)
    np.testing.assert_allclose([equation.c, equation.k], [C[0], K[0]], rtol=1e-6)
    alone = identify(high, modes=(1, 2)).equation
    assert equation.validity["p1"][0] == alone.validity["p1"][0]
    assert [f.problem.y.size for f in found.fits] == [
        identify(r, modes=(1, 2)).problem.y.size for r in (low, high)]
    assert found.problem.y.size == sum(f.problem.y.size for f in found.fits)
    assert all(f.validation["nmse_equation"] < 1e-8 for f in found.fits)
    assert equation.validation["nmse_simulation"] < 1e-3


def test_records_of_different_modes_are_not_fitted_together():
    other = _record()
    other = ModalRecord(t=other.t, force=other.force, accel=other.accel, mass=MASS, mode=2)
    with pytest.raises(OptionError, match="one mode per identification"):
        identify([_record(), other], modes=(1, 2))


def test_split_and_select_are_saved_with_the_model_and_read_back():
    from nlrdm.model.settings import Settings

    settings = identify(_record(), modes=(1, 2), select="simulation", split="blocks").equation.settings
    assert (settings.split, settings.select) == ("blocks", "simulation")
    data = settings.to_dict()
    assert data["split"] == "blocks" and data["select"] == "simulation"
    assert Settings.from_dict(data) == settings
    old = {k: v for k, v in data.items() if k not in ("split", "select")}  # a file saved before
    assert (Settings.from_dict(old).split, Settings.from_dict(old).select) == ("random", "equation")
    with pytest.raises(RecordError, match="'split'"):
        Settings.from_dict({**data, "split": "halves"})


def test_measure_edge_scores_the_windows_in_its_band_and_is_saved_with_the_model():
    """The chosen model's windowed error is the one its shooting data in that band give (an
    independent rebuild of the windows), saved and read back; a bad factor is refused by name."""
    from nlrdm.model.settings import MEASURE_EDGE, Settings
    from nlrdm.nonlinear.selection.by_simulation import models_errors

    record = _record(with_states=False, noise=0.005)
    for edge in (MEASURE_EDGE, 1.0):
        result = identify(record, modes=(1, 2), measure_edge=edge)
        equation = result.equation
        states = modal_states(record, equation.settings.band_hz)
        data = shooting_data(record, states, result.problem, lower_edge=edge)
        names = list(equation.terms)
        rebuilt = models_errors(data, names, np.array([equation.c]), np.array([equation.k]),
                                np.array([[equation.terms[n] for n in names]]))
        assert equation.validation["simulation_windows"] == pytest.approx(rebuilt.nmse[0],
                                                                          rel=1e-9)
        assert equation.settings.measure_edge == edge
        assert Settings.from_dict(equation.settings.to_dict()) == equation.settings
    old = {k: v for k, v in equation.settings.to_dict().items() if k != "measure_edge"}
    assert Settings.from_dict(old).measure_edge == MEASURE_EDGE
    with pytest.raises(RecordError, match="'measure_edge'"):
        Settings.from_dict({**old, "measure_edge": -1.0})
    with pytest.raises(OptionError, match="must be positive"):
        identify(record, modes=(1, 2), measure_edge=0.0)


def test_balanced_levels_weigh_each_record_the_same_and_keep_the_exact_equation():
    """Noise-free states: balancing the levels' rows changes the weights, not the exact answer;
    the stacked target of each level then has unit RMS."""
    low, high = _record(amplitude=0.7), _record(amplitude=2.0)
    found = identify([low, high], modes=(1, 2), balance=True)
    np.testing.assert_allclose(found.equation.terms["p1^3"], 3.4e8, rtol=1e-6)
    sizes = [f.problem.y.size for f in found.fits]
    first, second = found.problem.y[:sizes[0]], found.problem.y[sizes[0]:]
    np.testing.assert_allclose([np.sqrt(np.mean(first**2)), np.sqrt(np.mean(second**2))], 1.0,
                               rtol=1e-12)


def test_measure_band_halves_the_lower_edge_clamped_to_what_the_record_resolves():
    record = _record(with_states=False)  # 20 s: resolves 10 periods down to 0.5 Hz
    assert measure_band(record, (6.0, 60.0)) == (3.0, 60.0)
    assert measure_band(record, (6.0, 60.0), 1.0) == (6.0, 60.0)
    assert measure_band(record, (0.8, 60.0)) == pytest.approx((0.5, 60.0))
    assert measure_band(record, (0.3, 60.0)) == (0.3, 60.0)  # never above the integration band's
    with pytest.raises(OptionError, match="must be positive"):
        measure_band(record, (6.0, 60.0), 0.0)


def test_shooting_data_takes_its_states_in_the_measure_band_over_the_fitted_window():
    """Independent reference: the modal states integrated afresh in the measure's band; the
    windows are those of the fitted window, whatever the band."""
    record = _record(with_states=False, noise=0.005)
    states = modal_states(record)
    problem = regression_problem(record, states, [parse_term(n) for n in NAMES], 0)
    data = shooting_data(record, states, problem)
    band = measure_band(record, states.band_hz)
    assert data.band_hz == band and band[0] == pytest.approx(0.5 * states.band_hz[0])
    reference = modal_states(record, band)
    np.testing.assert_array_equal(data.measured, reference.p_band[:, 0])
    np.testing.assert_array_equal(data.p_inputs, reference.p)
    same = states_in_band(record, states, band)
    np.testing.assert_array_equal(same.window, states.window)
    in_regression_band = shooting_data(record, states, problem, lower_edge=1.0)
    np.testing.assert_array_equal(in_regression_band.measured, states.p_band[:, 0])
    np.testing.assert_array_equal(in_regression_band.windows.start, data.windows.start)


def test_kept_band_limited_columns_give_a_fresh_problem_bit_for_bit_for_other_terms():
    """Reference: each problem built afresh; a kept BandLimitedColumns serves terms it computed
    before (among others) and new ones, in any order."""
    record = _record(with_states=False, noise=0.005)
    states = modal_states(record)
    kept = BandLimitedColumns(record, states)
    first = [parse_term(n) for n in NAMES]
    second = [parse_term(n) for n in ("p2^3", "tanh(v1/0.01)", "p1^3")]
    for terms in (first, second, []):
        shared, fresh = (regression_problem(record, states, terms, 0, columns=columns)
                         for columns in (kept, None))
        np.testing.assert_array_equal(shared.theta, fresh.theta)
        np.testing.assert_array_equal(shared.y, fresh.y)
    assert set(kept._columns) == set(NAMES) | {"tanh(v1/0.01)"}
