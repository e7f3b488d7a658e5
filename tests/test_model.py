"""Modal equations and the extended modal model: Eq. 15 and Eq. 16 of the paper."""

import numpy as np
import pytest

from nlrdm.errors import IntegrationError, OptionError, RecordError
from nlrdm.model.equation import ExtendedModalModel, ModalEquation
from nlrdm.simulation import simulate_model

EQ15_MODE1 = {"p1^3": 3.39e8, "p1^2*p2": -1.53e9, "p1^2*p3": -7.70e8, "p1*p2^2": 3.14e9, "p3^3": -9.49e7}


def _paper_mode1() -> ModalEquation:
    return ModalEquation(mode=1, mass=2.00, c=1.92, k=1.64e4, terms=dict(EQ15_MODE1))


def _model() -> ExtendedModalModel:
    return ExtendedModalModel((
        _paper_mode1(),
        ModalEquation(mode=2, mass=2.36, c=2.59, k=2.84e4, terms={"p1^2*p2": 5.93e9, "p2^3": 1.13e9}),
        ModalEquation.linear(3, 31.96, 0.0061, 1.51)))


def test_equation_prints_like_eq15():
    text = _paper_mode1().text()
    assert text.startswith("2.00 p1'' + 1.92 p1' + 1.64e+04 p1 + 3.39e+08 p1^3 - 1.53e+09 p1^2*p2")
    assert text.endswith("- 9.49e+07 p3^3 = f1(t)")


def test_direct_only_submodel_is_eq16():
    direct = _model().direct_only()
    assert direct.equations[0].terms == {"p1^3": 3.39e8}
    assert direct.equations[1].terms == {"p2^3": 1.13e9}
    assert direct.equations[2].terms == {}


def test_linear_equation_from_table1_parameters():
    equation = ModalEquation.linear(1, 14.45, 0.005, 2.0)
    assert equation.frequency_hz == pytest.approx(14.45, rel=1e-12)
    assert equation.damping_ratio == pytest.approx(0.005, rel=1e-12)
    # Table 2: PolyMAX c1 = 1.80, k1 = 1.65e4 from the same Table 1 values
    assert equation.c == pytest.approx(1.82, abs=0.03)
    assert equation.k == pytest.approx(1.65e4, rel=0.01)


def test_json_round_trip_keeps_everything(tmp_path):
    model = _model()
    path = tmp_path / "model.json"
    model.save(path)
    assert ExtendedModalModel.load(path) == model


def test_malformed_json_is_a_record_error(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text("{not json")
    with pytest.raises(RecordError, match="not a JSON"):
        ExtendedModalModel.load(path)
    with pytest.raises(RecordError, match="lacks the key"):
        ModalEquation.from_dict({"mode": 1})
    with pytest.raises(OptionError, match="modes 1..R"):
        ExtendedModalModel((_paper_mode1().direct_only(), _paper_mode1()))


def test_linear_model_simulation_matches_the_exact_steady_state():
    """Invariant: the linear part alone responds to a sine with the exact SDOF amplitude."""
    model = _model().direct_only()
    linear = ExtendedModalModel(tuple(ModalEquation(e.mode, e.mass, e.c, e.k) for e in model.equations))
    fs, freq = 1024.0, 10.0
    t = np.arange(0, 30, 1 / fs)
    force = np.zeros((len(t), 3))
    force[:, 0] = np.sin(2 * np.pi * freq * t)
    p = simulate_model(linear, force, 1 / fs).p[:, 0]
    eq = linear.equations[0]
    omega = 2 * np.pi * freq
    exact = 1 / np.hypot(eq.k - eq.mass * omega**2, eq.c * omega)
    assert np.abs(p[-2048:]).max() == pytest.approx(exact, rel=1e-3)


def test_coupled_eq15_beyond_its_validity_is_reported_unstable_not_nan():
    fs = 1024.0
    t = np.arange(0, 5, 1 / fs)
    force = np.zeros((len(t), 3))
    force[:, 0] = 10 * np.sin(2 * np.pi * 14.45 * t)
    force[:, 1:] = np.outer(force[:, 0], [0.1, 0.05])  # leakage of an imperfect appropriation
    model = ExtendedModalModel((
        _paper_mode1(),
        ModalEquation(2, 2.36, 2.59, 2.84e4, {"p1^2*p2": 5.93e9, "p1*p2*p3": -1.32e10, "p2^3": 1.13e9,
                                              "p2^2*p3": 1.65e9, "p2*p3^2": 2.15e10}),
        ModalEquation(3, 1.51, 3.06, 6.12e4, {"p1^3": -2.34e8, "p1^2*p3": 1.47e9, "p1*p2*p3": 6.42e10,
                                              "p1*p3^2": -2.31e9, "p2*p3^2": 1.34e9})))
    with pytest.raises(IntegrationError) as raised:
        simulate_model(model, force, 1 / fs)
    assert 0 < raised.value.time < 5
    assert raised.value.terms
