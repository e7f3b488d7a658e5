"""Terms, names and effects: the grammar of DESIGN.md and the compiled evaluation."""

import numpy as np
import pytest

from nlrdm.errors import OptionError
from nlrdm.model.terms import commit_slip, encode, evaluate, parse_term, term_values
from nlrdm.nonlinear.library import (
    EFFECTS,
    IWAN_FRACTIONS,
    LIBRARIES,
    build_library,
    candidate_parameters,
    effect,
    effects_of,
    library_effects,
)

NAMES = ["p1^3", "p1^2*p2", "p1*p2*p3", "p2^2", "v1^3", "v1*|v1|", "sign(v1)",
         "tanh(v1/0.001)", "gap(p1,0.002)", "1", "p1*v2", "|p1|^2", "max(p1-0.002,0)",
         "min(p2+0.001,0)", "slip(p1,0.0005)", "p2*slip(p1,1e-05)"]
PARAMS = {"coulomb_friction": 0.01, "freeplay": 0.001, "clearance_positive": 0.001,
          "clearance_negative": 0.002, "jenkins_joint": 0.0005, "iwan_joint": 0.002}


@pytest.mark.parametrize("name", NAMES)
def test_name_round_trip_is_identity(name):
    term = parse_term(name)
    assert term.name == name
    assert parse_term(term.name) == term


def test_names_are_canonical_whatever_the_factor_order():
    assert parse_term("p2*p1*p1").name == "p1^2*p2"
    assert parse_term("|v1|*v1").name == "v1*|v1|"
    assert parse_term("v1*p2").name == "p2*v1"


@pytest.mark.parametrize("bad", ["q1", "p0", "p1^0", "sign(p1)", "tanh(v1/-1)", "p1**2", "",
                                 "slip(p1,-0.1)", "slip(v1,0.1)", "slip(p1,0.1)^2",
                                 "max(p1-0.1,1)", "min(p1-0.1,0)"])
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
    for name in EFFECTS:
        assert effects_of(build_library([name], (1, 2), 1, PARAMS), 1) == (name,)


def test_iwan_joint_is_jenkins_elements_at_log_spaced_slip_displacements():
    terms = build_library(["iwan_joint"], (1,), 1, {"iwan_joint": 0.0027})
    assert [t.name for t in terms] == ["slip(p1,0.0027)", "slip(p1,0.0009)", "slip(p1,0.0003)",
                                       "slip(p1,0.0001)"]
    assert len(IWAN_FRACTIONS) == len(terms)
    assert effects_of(terms[:1], 1) == ("jenkins_joint",)


def test_clearance_readings_follow_the_coefficient_sign():
    for name in ("freeplay", "clearance_positive", "clearance_negative"):
        assert "added" in effect(name).reading([5000.0])
        assert "lost" in effect(name).reading([-5000.0])
    assert effect("cubic_stiffness").reading([1.0]) is None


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
    names = ("p1^2*p2", "v1*|v1|", "gap(p1,0.0005)", "1", "max(p1-0.0005,0)", "min(p1+0.0005,0)")
    theta = evaluate([parse_term(n) for n in names], p, v)
    gap = np.where(np.abs(p[:, 0]) > 5e-4, p[:, 0] - 5e-4 * np.sign(p[:, 0]), 0.0)
    np.testing.assert_allclose(theta[:, 0], p[:, 0] ** 2 * p[:, 1], rtol=1e-14)
    np.testing.assert_allclose(theta[:, 1], v[:, 0] * np.abs(v[:, 0]), rtol=1e-14)
    np.testing.assert_allclose(theta[:, 2], gap, rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(theta[:, 3], 1.0)
    # the two one-sided clearances add up to the symmetric one
    np.testing.assert_allclose(theta[:, 4] + theta[:, 5], gap, rtol=1e-12, atol=1e-18)
    assert np.all(theta[:, 4] >= 0.0) and np.all(theta[:, 5] <= 0.0)


def test_compiled_term_values_equal_numpy_evaluation():
    rng = np.random.default_rng(2)
    p, v = rng.normal(size=(30, 3)) * 1e-3, rng.normal(size=(30, 3)) * 0.1
    terms = [parse_term(n) for n in NAMES]
    theta = evaluate(terms, p, v)
    code = encode(terms)
    out, anchor = np.empty(code.n_terms), np.zeros(code.kind.size)
    for i in range(len(p)):
        term_values(code.kind, code.state, code.power, code.param, code.start, p[i], v[i], out,
                    anchor)
        commit_slip(code.kind, code.state, code.param, p[i], anchor)
        np.testing.assert_allclose(out, theta[i], rtol=1e-13, atol=0)


def jenkins_cycle(amplitude, d, k=1.0, n=4000):
    """A Jenkins element's force over the second of two cycles of ``amplitude * sin``."""
    t = np.linspace(0.0, 2.0, 2 * n + 1)
    p = amplitude * np.sin(2.0 * np.pi * t)
    force = k * evaluate([parse_term(f"slip(p1,{d:g})")], p[:, None], p[:, None])[:, 0]
    return t[n:], p[n:], force[n:]


@pytest.mark.parametrize("amplitude", [0.0015, 0.003, 0.01])
def test_slip_loop_area_equals_jenkins_analytic_area(amplitude):
    d, k = 0.001, 2000.0
    _, p, force = jenkins_cycle(amplitude, d, k)
    # energy dissipated per cycle by a Jenkins element: 4 k d (X - d)
    assert np.trapezoid(force, p) == pytest.approx(4.0 * k * d * (amplitude - d), rel=1e-3)


@pytest.mark.parametrize("amplitude", [0.0008, 0.0015, 0.003, 0.01])
def test_slip_effective_stiffness_equals_describing_function(amplitude):
    d = 0.001
    t, p, force = jenkins_cycle(amplitude, d)
    measured = 2.0 * np.trapezoid(force * np.sin(2.0 * np.pi * t), t) / amplitude
    # first-harmonic stiffness of an elastic-perfectly-plastic loop: (phi - sin(2 phi) / 2) / pi,
    # cos(phi) = 1 - 2 d / X; the spring's own stiffness before the slider slips
    phi = np.arccos(max(1.0 - 2.0 * d / amplitude, -1.0))
    assert measured == pytest.approx((phi - 0.5 * np.sin(2.0 * phi)) / np.pi, rel=1e-3)


def test_candidate_parameters_scale_with_the_response():
    p = np.sin(np.linspace(0, 20, 500)) * 4e-3
    gaps = candidate_parameters("freeplay", p, p)
    assert gaps.min() > 0 and gaps.max() < 4e-3
    one_sided = candidate_parameters("clearance_positive", 0.5 * p + 1e-3, p)
    assert one_sided.max() == pytest.approx(0.6 * 3e-3, rel=1e-3)  # the positive peak, 3 mm
    assert candidate_parameters("iwan_joint", p, p).max() < 4e-3
    with pytest.raises(OptionError):
        candidate_parameters("cubic_stiffness", p, p)
