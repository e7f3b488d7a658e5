"""Extreme but valid numbers: refused by name before the numerics, or computed on (nlrdm.scale)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nlrdm.errors import NlrdmError, OptionError, RecordError
from nlrdm.linear.modal import ModalModel
from nlrdm.model.equation import ModalEquation
from nlrdm.model.terms import parse_term
from nlrdm.records import ModalRecord
from nlrdm.scale import MAX_MAGNITUDE, MIN_MAGNITUDE, check_scale

EXTREME = st.one_of(st.floats(), st.sampled_from([1e150, -1e150, 1e308, 5e-324, 1e-200,
                                                  MAX_MAGNITUDE, MIN_MAGNITUDE]))
"""Any float64, NaN and infinities included, and the magnitudes of the issue's examples."""

N = 64
T = np.arange(N) / 100.0
SIGNAL = np.column_stack([np.sin(7 * T), np.cos(3 * T)])


@settings(derandomize=True, database=None, max_examples=200)
@given(EXTREME)
def test_check_scale_passes_exactly_the_finite_values_of_a_holdable_peak(value):
    holdable = np.isfinite(value) and (value == 0 or MIN_MAGNITUDE <= abs(value) <= MAX_MAGNITUDE)
    if holdable:
        check_scale([value, 0.5 * value], "x", "here")
    else:
        with pytest.raises(RecordError, match=r"^here: 'x' "):
            check_scale([value, 0.5 * value], "x", "here")


@settings(derandomize=True, database=None, max_examples=60)
@given(key=st.sampled_from(["force", "accel", "mass"]), factor=EXTREME)
def test_a_scaled_modal_record_is_built_or_refused_naming_the_key(key, factor):
    arrays = {"t": T, "force": SIGNAL, "accel": -SIGNAL, "mass": np.array([2.0, 3.0])}
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        arrays[key] = arrays[key] * factor
    try:
        record = ModalRecord(**arrays, mode=1, source="r.npz")
    except RecordError as error:
        assert str(error).startswith(f"r.npz: '{key}'")
    else:
        peak = np.abs(getattr(record, key)).max()
        assert MIN_MAGNITUDE <= peak <= MAX_MAGNITUDE


@settings(derandomize=True, database=None, max_examples=60)
@given(EXTREME)
def test_a_modal_model_or_an_equation_with_an_extreme_number_is_refused_or_finite(value):
    shapes = np.array([[value, 0.0], [0.0, 1.0]])
    for build in (lambda: ModalModel(np.array([10.0, 20.0]), np.array([0.01, 0.01]),
                                     np.array([1.0, 2.0]), shapes, shapes, shapes),
                  lambda: ModalEquation(mode=1, mass=2.0, c=1.0, k=value if value > 0 else 1.0,
                                        terms={"p1^3": value})):
        try:
            build()
        except NlrdmError as error:
            assert "'" in str(error)  # names the key
        else:
            assert np.isfinite(value)


@pytest.mark.parametrize("name", ["gap(p1,1e999)", "gap(p1,1e-300)", "tanh(v1/1e40)"])
def test_a_term_parameter_beyond_the_arithmetic_is_refused(name):
    with pytest.raises(OptionError, match="'parameter'"):
        parse_term(name)
