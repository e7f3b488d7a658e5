"""Terms, names and effects: the grammar of DESIGN.md and the compiled evaluation."""

import numpy as np
import pytest

from nlrdm.errors import OptionError
from nlrdm.model.terms import encode, evaluate, parse_term, term_values
from nlrdm.nonlinear.library import (
    EFFECTS,
    LIBRARIES,
    build_library,
    candidate_parameters,
    effect_of,
    library_effects,
)

NAMES = ["p1^3", "p1^2*p2", "p1*p2*p3", "p2^2", "v1^3", "v1*|v1|", "sign(v1)",
         "tanh(v1/0.001)", "gap(p1,0.002)", "1", "p1*v2", "|p1|^2"]


@pytest.mark.parametrize("name", NAMES)
def test_name_round_trip_is_identity(name):
    term = parse_term(name)
    assert term.name == name
    assert parse_term(term.name) == term


def test_names_are_canonical_whatever_the_factor_order():
    assert parse_term("p2*p1*p1").name == "p1^2*p2"
    assert parse_term("|v1|*v1").name == "v1*|v1|"
    assert parse_term("v1*p2").name == "p2*v1"


@pytest.mark.parametrize("bad", ["q1", "p0", "p1^0", "sign(p1)", "tanh(v1/-1)", "p1**2", ""])
def test_bad_names_raise_option_error(bad):
    with pytest.raises(OptionError):
        parse_term(bad)


def test_cubic_library_is_eq14_ten_monomials():
    terms = build_library(LIBRARIES["cubic"], (1, 2, 3), 1)
    assert [t.name for t in terms] == [
        "p1^3", "p1^2*p2", "p1^2*p3", "p1*p2^2", "p1*p2*p3", "p1*p3^2",
        "p2^3", "p2^2*p3", "p2*p3^2", "p3^3"]


def test_quadratic_cubic_library_is_all_monomials_of_degree_two_and_three():
    terms = build_library(library_effects("quadratic+cubic"), (1, 2, 3), 2)
    assert len(terms) == 6 + 10
    assert {t.degree for t in terms} == {2, 3}


def test_every_effect_builds_terms_that_map_back_to_it():
    params = {"coulomb_friction": 0.01, "freeplay": 0.001}
    for name in EFFECTS:
        for term in build_library([name], (1, 2), 1, params):
            assert effect_of(term, 1) == name


def test_unknown_effect_and_library_names_raise():
    with pytest.raises(OptionError, match="unknown effect"):
        build_library(["magic"], (1,), 1)
    with pytest.raises(OptionError, match="unknown library"):
        library_effects("quartic")
    with pytest.raises(OptionError, match="needs its"):
        build_library(["freeplay"], (1,), 1)


def test_evaluate_matches_hand_written_formulas():
    rng = np.random.default_rng(1)
    p, v = rng.normal(size=(40, 3)) * 1e-3, rng.normal(size=(40, 3)) * 0.1
    theta = evaluate([parse_term(n) for n in ("p1^2*p2", "v1*|v1|", "gap(p1,0.0005)", "1")], p, v)
    gap = np.where(np.abs(p[:, 0]) > 5e-4, p[:, 0] - 5e-4 * np.sign(p[:, 0]), 0.0)
    np.testing.assert_allclose(theta[:, 0], p[:, 0] ** 2 * p[:, 1], rtol=1e-14)
    np.testing.assert_allclose(theta[:, 1], v[:, 0] * np.abs(v[:, 0]), rtol=1e-14)
    np.testing.assert_allclose(theta[:, 2], gap, rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(theta[:, 3], 1.0)


def test_compiled_term_values_equal_numpy_evaluation():
    rng = np.random.default_rng(2)
    p, v = rng.normal(size=(30, 3)) * 1e-3, rng.normal(size=(30, 3)) * 0.1
    terms = [parse_term(n) for n in NAMES]
    theta = evaluate(terms, p, v)
    code = encode(terms)
    out = np.empty(code.n_terms)
    for i in range(len(p)):
        term_values(code.kind, code.state, code.power, code.param, code.start, p[i], v[i], out)
        np.testing.assert_allclose(out, theta[i], rtol=1e-13, atol=0)


def test_candidate_parameters_scale_with_the_response():
    p = np.sin(np.linspace(0, 20, 500)) * 4e-3
    gaps = candidate_parameters("freeplay", p, p)
    assert gaps.min() > 0 and gaps.max() < 4e-3
    with pytest.raises(OptionError):
        candidate_parameters("cubic_stiffness", p, p)
