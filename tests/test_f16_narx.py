"""The F-16 study's data lookup, held-out e_RMS and sysidentpy NARX peer, on the real files.

A missing data folder is an error here, not a skip: these tests are what shows the benchmark's
files are where the study reads them.
"""

from __future__ import annotations

import numpy as np
import pytest
from sysidentpy.model_structure_selection import FROLS

from nlrdm.errors import OptionError, RecordError
from nlrdm.records import PhysicalRecord
from study.f16 import data
from study.f16.data import DATA_ENV, find_data, level_file, load_level
from study.f16.evaluation import LevelScore, score_level
from study.f16.narx import NarxSettings, fit_frols, fit_narx, new_model, prepare, score_narx

QUICK = NarxSettings(degree=2, ylag=12, xlag=12, max_terms=20, decimation=8)
"""Full-size lags, fewer terms: the NARX of the study, made fast."""


@pytest.fixture(scope="module")
def folder():
    return find_data()


def _periods(record: PhysicalRecord, count: int) -> PhysicalRecord:
    n = count * data.MULTISINE_PERIOD
    return PhysicalRecord(t=record.t[:n], force=record.force[:n], accel=record.accel[:n],
                          shaker_sensor=record.shaker_sensor, source=record.source)


@pytest.fixture(scope="module")
def quick_scores(folder):
    """NARX from two periods of multisine level 3, scored on one period of level 2."""
    estimation = [_periods(load_level(folder, "multisine", 3), 2)]
    test = {2: _periods(load_level(folder, "multisine", 2), 1)}
    models = fit_narx(estimation, QUICK)
    return score_narx("narx", "multisine", models, test, QUICK, bound=1e3)


# ---------------------------------------------------------------------------- data


def test_argument_wins_over_environment(tmp_path, monkeypatch):
    (tmp_path / "arg").mkdir()
    (tmp_path / "env").mkdir()
    monkeypatch.setenv(DATA_ENV, str(tmp_path / "env"))
    assert find_data(tmp_path / "arg") == (tmp_path / "arg").resolve()
    assert find_data() == (tmp_path / "env").resolve()


def test_default_folder_when_nothing_given(monkeypatch, tmp_path):
    monkeypatch.delenv(DATA_ENV, raising=False)
    monkeypatch.setattr(data, "DEFAULT_DATA", tmp_path)
    assert find_data() == tmp_path.resolve()


def test_missing_folder_says_where_to_get_the_files(monkeypatch, tmp_path):
    monkeypatch.setenv(DATA_ENV, str(tmp_path / "absent"))
    with pytest.raises(RecordError, match="nonlinearbenchmark.org") as err:
        find_data()
    assert "\n" not in str(err.value)


def test_default_folder_is_the_shared_data():
    assert data.DEFAULT_DATA.resolve().parts[-3:] == ("shared", "data", "f16-gvt")


def test_validation_files_are_the_test_levels():
    assert level_file("sweep", 4) == "F16Data_SineSw_Level4_Validation.mat"
    assert level_file("multisine", 3) == "F16Data_FullMSine_Level3.mat"
    with pytest.raises(OptionError, match="level 8"):
        level_file("sweep", 8)
    with pytest.raises(OptionError, match="'chirp'"):
        level_file("chirp", 1)


def test_multisine_drops_its_transient_period(folder):
    record = load_level(folder, "multisine", 2)
    assert record.force.shape == (8 * data.MULTISINE_PERIOD, 1)
    assert record.accel.shape == (8 * data.MULTISINE_PERIOD, 3)
    assert record.dt == pytest.approx(1 / 400, rel=1e-12)
    assert record.shaker_sensor.tolist() == [0]


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(RecordError, match="F16Data_SineSw_Level1.mat"):
        load_level(tmp_path, "sweep", 1)


def test_prepared_force_leads_by_one_sample(folder):
    record = _periods(load_level(folder, "multisine", 3), 1)
    plain = data.decimate(record, QUICK.decimation)
    ready = prepare(record, QUICK)
    np.testing.assert_array_equal(ready.force[:, 0], plain.force[1:, 0])
    np.testing.assert_array_equal(ready.accel, plain.accel[:-1])
    assert ready.dt == pytest.approx(8 / 400, rel=1e-12)


# ---------------------------------------------------------------------------- evaluation


def test_a_diverged_sensor_scores_inf_not_nan(folder):
    test = _periods(load_level(folder, "multisine", 2), 1)
    accel = test.accel.copy()
    accel[:, 1] = np.inf
    score = score_level("m", "multisine", 2, "simulation", test, accel)
    assert score.stable == (True, False, True)
    assert score.e_rms[0] == 0.0 and score.e_rms[1] == np.inf
    assert score.to_dict()["e_rms"][1] is None


def test_unknown_kind_is_refused(folder):
    test = _periods(load_level(folder, "multisine", 2), 1)
    with pytest.raises(OptionError, match="'forecast'"):
        score_level("m", "multisine", 2, "forecast", test, test.accel)


# ---------------------------------------------------------------------------- NARX


def test_narx_simulates_a_test_level_below_its_rms(quick_scores):
    simulation = next(s for s in quick_scores if s.kind == "simulation")
    assert isinstance(simulation, LevelScore)
    assert simulation.rate_hz == pytest.approx(50.0)
    assert all(simulation.stable[1:])
    assert all(0.0 < r < 1.0 for r in simulation.e_rms_relative[1:])


def test_prediction_beats_simulation(quick_scores):
    simulation, prediction = quick_scores
    assert prediction.kind == "prediction"
    assert all(p < s for p, s in zip(prediction.e_rms[1:], simulation.e_rms[1:]))


def test_same_call_same_numbers(folder, quick_scores):
    estimation = [_periods(load_level(folder, "multisine", 3), 2)]
    test = {2: _periods(load_level(folder, "multisine", 2), 1)}
    again = score_narx("narx", "multisine", fit_narx(estimation, QUICK), test, QUICK, bound=1e3)
    assert again == quick_scores


def test_stacked_fit_of_one_record_is_sysidentpys_fit(folder):
    """fit_frols follows FROLS.fit: on one record and at the same size, the same model."""
    record = prepare(_periods(load_level(folder, "multisine", 3), 1), QUICK)
    x, y = record.force, record.accel[:, [1]]
    ours = fit_frols(new_model(QUICK.linear()), [(x, y)])
    theirs = new_model(QUICK.linear())
    theirs.order_selection, theirs.n_terms = False, ours.n_terms
    FROLS.fit(theirs, X=x, y=y)
    np.testing.assert_array_equal(ours.final_model, theirs.final_model)
    np.testing.assert_allclose(ours.theta, theirs.theta, rtol=1e-10, atol=1e-12)


def test_stacking_two_records_keeps_their_lags_apart(folder):
    """Stacking a record with itself is the same least-squares problem as the record alone."""
    record = prepare(_periods(load_level(folder, "multisine", 3), 1), QUICK)
    segment = (record.force, record.accel[:, [2]])
    once = fit_frols(new_model(QUICK.linear()), [segment])
    twice = fit_frols(new_model(QUICK.linear()), [segment, segment])
    np.testing.assert_array_equal(once.final_model, twice.final_model)
    np.testing.assert_allclose(once.theta, twice.theta, rtol=1e-8, atol=1e-12)
