"""The F-16 torsion study's pieces: fit window end, leakage of the modal filter, the sensors'
simulation, the describing function, the sweep passage, and NL-RDM recovering a known softening
joint from one shaker and three sensors; then the sweep window and end leakage on the real files
(a missing data folder fails, it does not skip).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from nlrdm.errors import OptionError, RecordError
from nlrdm.model.equation import ModalEquation
from nlrdm.model.settings import Settings
from nlrdm.model.terms import evaluate, parse_term
from nlrdm.nonlinear.identify import identify
from nlrdm.nonlinear.regression import RegressionProblem, split_samples
from nlrdm.nonlinear.selection.exhaustive import exhaustive_search
from nlrdm.nonlinear.transform import modal_accelerations, response_window, transform_leakage
from nlrdm.records import PhysicalRecord
from study.f16.coordinate import end_leakage, measure_filter, passage_window, torsion_record
from study.f16.data import decimate, find_data, load_level
from study.f16.linearisation import equivalent_linear
from study.f16.sensors import ModalBasis, simulate_sensors
from study.f16.torsion import anchored_selection

SHAPES = np.array([[0.7, 0.5, 0.3], [1.0, 1.0, -0.6], [0.9, -0.8, 1.0]])
"""Three modes at three sensors (sensor 1 at the shaker)."""


def _basis(freq=(5.2, 7.3, 9.2), zeta=(0.01, 0.008, 0.007)) -> ModalBasis:
    return ModalBasis(np.array(freq), np.array(zeta), np.array([900.0, 150.0, 200.0]), SHAPES,
                      SHAPES[0])


def _sweep(rate=100.0, duration=120.0, f0=10.0, f1=4.0, amplitude=40.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration, 1.0 / rate)
    return t, amplitude * scipy.signal.chirp(t, f0, duration, f1, method="linear")


def test_response_window_stop_ends_the_fit_and_is_refused_before_start():
    t = np.linspace(0.0, 10.0, 1001)
    p = np.sin(2 * np.pi * t)  # never decays
    keep = response_window(p, t, start=2.0, stop=5.0)
    assert t[keep][0] == pytest.approx(2.0) and t[keep][-1] == pytest.approx(5.0)
    with pytest.raises(OptionError, match="not after its start"):
        response_window(p, t, start=5.0, stop=2.0)


def test_settings_keep_stop_and_refuse_a_stop_before_start():
    settings = Settings(band_hz=(1.0, 2.0), start=1.0, stop=3.0)
    assert Settings.from_dict(settings.to_dict()) == settings
    with pytest.raises(RecordError, match="'stop'"):
        Settings(band_hz=(1.0, 2.0), start=3.0, stop=1.0)


def test_transform_leakage_equals_the_pseudo_inverse_of_a_left_out_mode_against_lstsq():
    kept, left_out = SHAPES[:, :2], SHAPES[:, 2:]
    leak = transform_leakage(kept, left_out)
    reference = np.linalg.lstsq(kept, left_out, rcond=None)[0]  # independent: least squares
    np.testing.assert_allclose(leak, reference, rtol=1e-12)
    a = np.array([[0.0, 0.0, 1.0]])  # only the left-out mode moves
    np.testing.assert_allclose(modal_accelerations(a @ SHAPES.T, kept), leak.T, atol=1e-12)


def test_simulated_sensor_equals_scipy_lsim_for_a_linear_structure():
    basis = _basis()
    t, force = _sweep(duration=30.0)
    simulated = simulate_sensors(basis, force, t[1] - t[0]).accel
    reference = np.zeros_like(simulated)
    for r in range(3):  # independent reference: each mode's accelerance by scipy.signal.lsim
        w, z, m = 2 * np.pi * basis.freq_hz[r], basis.zeta[r], basis.mass[r]
        system = scipy.signal.lti([1.0 / m, 0, 0], [1.0, 2 * z * w, w**2])
        a = scipy.signal.lsim(system, force * SHAPES[0, r], t, interp=True)[1]
        reference += np.outer(a, SHAPES[:, r])
    # RK4 with 4 substeps on a linearly interpolated force against the exact FOH solution
    np.testing.assert_allclose(simulated, reference, atol=5e-4 * np.abs(reference).max())


def test_describing_function_of_cubic_spring_and_coulomb_force_matches_the_analytic_ones():
    mass, k, amplitude = 150.0, 3.0e5, 2e-3
    cubic = equivalent_linear(ModalEquation(1, mass, 0.0, k, {"p1^3": -1e10}), amplitude)
    assert cubic.stiffness["p1^3"] == pytest.approx(0.75 * -1e10 * amplitude**2, rel=1e-6)
    friction = equivalent_linear(ModalEquation(1, mass, 0.0, k, {"tanh(v1/1e-06)": 5.0}), amplitude)
    omega = 2 * np.pi * friction.frequency_hz
    assert friction.damping["tanh(v1/1e-06)"] == pytest.approx(4 * 5.0 / (np.pi * omega * amplitude),
                                                               rel=1e-3)


def test_passage_window_matches_the_linear_chirp_times():
    t, force = _sweep(duration=120.0, f0=10.0, f1=4.0)
    record = PhysicalRecord(t=t, force=force[:, None], accel=np.ones((t.size, 3)) * force[:, None],
                            shaker_sensor=np.array([0]))
    start, stop = passage_window(record, (6.0, 8.0))
    rate = (4.0 - 10.0) / 120.0  # Hz/s
    assert start == pytest.approx((8.0 - 10.0) / rate, abs=0.05)
    assert stop == pytest.approx((6.0 - 10.0) / rate, abs=0.05)


def _joint_problem(joint: dict[str, float], c: float = 30.0, k: float = 2.6e5) -> RegressionProblem:
    """Eq. 10 of a Jenkins-element joint on a growing 7 Hz oscillation (0 -> 2 mm), noise-free."""
    t = np.arange(0.0, 20.0, 0.01)
    amplitude, phase = 1e-4 * t, 2 * np.pi * 7.0 * t
    p = (amplitude * np.sin(phase))[:, None]
    v = (1e-4 * np.sin(phase) + amplitude * 2 * np.pi * 7.0 * np.cos(phase))[:, None]
    names = ("slip(p1,0.0015)", "slip(p1,0.0005)", "slip(p1,0.0001)")
    theta = evaluate([parse_term(n) for n in names], p, v)
    y = c * v[:, 0] + k * p[:, 0] + theta @ np.array([joint.get(n, 0.0) for n in names])
    train, valid = split_samples(t.size, 0, "blocks")
    return RegressionProblem(theta, y, np.column_stack([v[:, 0], p[:, 0]]), names, ("c", "k"),
                             train, valid)


def test_anchored_search_recovers_the_joint_and_keeps_the_stuck_stiffness():
    joint = {"slip(p1,0.0015)": 4.0e4, "slip(p1,0.0005)": 1.5e4}
    k0 = 2.6e5 + sum(joint.values())  # stiffness with every slider stuck
    found = anchored_selection(_joint_problem(joint), k0)
    assert set(found.terms) == set(joint)
    for name, value in joint.items():
        assert found.coefficients[name] == pytest.approx(value, rel=1e-6)
    assert found.forced["k"] == pytest.approx(2.6e5, rel=1e-6)
    assert found.forced["c"] == pytest.approx(30.0, rel=1e-6)
    assert found.forced["k"] + sum(found.coefficients.values()) == pytest.approx(k0, rel=1e-12)


def test_anchored_search_refuses_a_negative_joint_stiffness():
    joint = {"slip(p1,0.0015)": 4.0e4, "slip(p1,0.0005)": -1.5e4}  # no physical Iwan reading
    problem = _joint_problem(joint)
    free = exhaustive_search(problem).selection  # unconstrained, the search takes the truth
    assert free.coefficients["slip(p1,0.0005)"] < 0.0
    found = anchored_selection(problem, 2.6e5 + sum(joint.values()))
    assert "slip(p1,0.0005)" not in found.terms
    assert all(value >= 0.0 for value in found.coefficients.values())


@pytest.fixture(scope="module")
def softening_joint():
    """Three modes, mode 2 with a softening cubic spring; a 10 -> 4 Hz sweep at 100 Hz."""
    basis = _basis()
    t, force = _sweep()
    truth = ModalEquation(2, 150.0, 2 * 0.008 * 2 * np.pi * 7.3 * 150.0,
                          (2 * np.pi * 7.3) ** 2 * 150.0, {"p2^3": -2.0e10})
    accel = simulate_sensors(basis, force, t[1] - t[0], truth).accel
    record = PhysicalRecord(t=t, force=force[:, None], accel=accel, shaker_sensor=np.array([0]))
    return basis, record, truth


def test_nlrdm_recovers_the_softening_joint_through_the_modal_filter(softening_joint):
    basis, record, truth = softening_joint
    modal = torsion_record(record, basis, (1, 2, 3), 2)
    start, stop = passage_window(record, (6.3, 8.3))
    found = identify(modal, library="linear", add=["cubic_stiffness"], modes=(2,),
                     band_hz=(6.0, 8.8), start=start, stop=stop).equation
    assert found.settings.stop == stop
    assert found.terms["p2^3"] == pytest.approx(truth.terms["p2^3"], rel=0.05)
    assert found.k == pytest.approx(truth.k, rel=0.01)


def test_leakage_of_a_left_out_mode_is_measured_and_vanishes_when_it_is_kept(softening_joint):
    basis, record, _ = softening_joint
    linear = simulate_sensors(basis, record.force, record.dt)
    window = np.ones(record.t.size, dtype=bool)
    left_out = measure_filter(basis, linear, record.dt, 2, (1, 2), (6.0, 8.8), window)
    assert set(left_out.leakage) == {3} and left_out.total > 0.0
    kept = measure_filter(basis, linear, record.dt, 2, (1, 2, 3), (6.0, 8.8), window)
    assert kept.total == 0.0 and kept.leakage == {}


@pytest.fixture(scope="module")
def level3():
    """Sweep level 3 of the real benchmark, decimated to 100 Hz."""
    return decimate(load_level(find_data(), "sweep", 3), 4)


def test_real_sweep_passes_the_torsion_band_mid_record(level3):
    start, stop = passage_window(level3, (6.4, 7.9))
    assert level3.t[0] + 100.0 < start < stop < level3.t[-1] - 60.0
    assert stop - start == pytest.approx(1.5 / 0.05, rel=0.05)  # 1.5 Hz at 0.05 Hz/s


def test_real_sweep_cut_ends_leak_nothing_into_the_torsion_window(level3):
    basis = _basis()  # any three-mode filter: the check is on the record's ends
    modal = torsion_record(level3, basis, (1, 2, 3), 2)
    start, stop = passage_window(level3, (6.4, 7.9))
    window = (level3.t >= start) & (level3.t <= stop)
    ends = end_leakage(modal, (6.3, 8.3), window)
    assert ends.tapered < 1e-6 and ends.padded < 1e-6


def test_report_section_without_the_files_says_where_to_get_them(tmp_path):
    from study.f16.report import TITLE, section

    text, numbers = section(tmp_path, data=tmp_path / "absent")
    assert text.startswith(TITLE) and "nonlinearbenchmark.org" in text and numbers is None


# --- the held-out ladder and its diagnosis on the real torsion ---------------------------------

LEVEL3_BASIS = ModalBasis(
    np.array([3.419271, 3.859619, 5.151193, 6.572252, 7.219984, 9.119853]),
    np.array([0.018805, 0.029275, 0.010195, 0.009902, 0.010065, 0.008491]),
    np.array([821.957406, 1305.674159, 893.931133, 1136.342844, 151.721936, 207.792515]),
    np.array([[0.743743, 0.838114, 0.580448, 0.584893, 0.485926, 0.290559],
              [1.0, 1.0, 1.0, 0.924393, 1.0, 1.0],
              [0.936377, 0.947612, 0.874983, 1.0, 0.949826, 0.85936]]),
    np.array([0.743743, 0.838114, 0.580448, 0.584893, 0.485926, 0.290559]))
"""Level 3's linear modal model as ``estimate_modal_model`` gives it (rounded to 6 decimals):
the modal stage takes minutes and is tested in test_f16_linear.py; the ladder's tests start here."""
LEVEL1_TORSION_HZ = 7.317539
"""Level 1's torsion frequency (its linear modal model), the small-amplitude anchor."""
FAST_EFFECTS = ("cubic_stiffness", "coulomb_friction", "jenkins_joint", "iwan_joint")
"""The effects the tests' ladder tries: the full catalog's winner and its nearest rivals."""


@pytest.fixture(scope="module")
def torsion_levels():
    """Sweep levels 2-7, decimated, in the torsion coordinate (mode 5 alone, as the study)."""
    from study.f16.analysis import DECIMATION, _with_coordinate
    from study.f16.data import ESTIMATION_LEVELS, TEST_LEVELS
    from study.f16.torsion import PASSAGE_HZ, small_amplitude_stiffness

    folder = find_data()
    physical = {lv: decimate(load_level(folder, "sweep", lv), DECIMATION)
                for lv in (*ESTIMATION_LEVELS, *TEST_LEVELS)}
    windows = {lv: passage_window(r, PASSAGE_HZ) for lv, r in physical.items()}
    data = _with_coordinate(physical, windows, LEVEL3_BASIS, 5, (5,))
    return data, small_amplitude_stiffness(data, LEVEL1_TORSION_HZ)


@pytest.fixture(scope="module")
def climbed(torsion_levels):
    from study.f16.torsion import climb

    data, k0 = torsion_levels
    return climb(data, k0, max_rungs=3, effects=FAST_EFFECTS)[0]


def test_passivity_refuses_negative_damping_joint_stiffness_and_friction_only():
    from study.f16.torsion import passivity

    assert "viscous damping" in passivity(-1.0, {})
    assert "joint stiffness" in passivity(1.0, {"slip(p5,0.001)": -1.0})
    assert "dissipation" in passivity(1.0, {"tanh(v5/0.01)": -2.0})
    assert passivity(1.0, {"p5^3": -1e9, "gap(p5,0.001)": -5.0, "slip(p5,0.001)": 3.0}) is None


def test_each_accepted_rung_lowers_both_estimation_errors_and_is_passive(climbed):
    from study.f16.torsion import MIN_GAIN, passivity

    # one joint rung, then no further effect passes the rule (a third was allowed)
    assert len(climbed) == 2 and climbed[1].added == "iwan_joint" and climbed[1].anchored
    assert climbed[1].tried and all(c.verdict != "accepted" for c in climbed[1].tried)
    for before, after in zip(climbed, climbed[1:]):
        assert after.nmse_estimation <= (1 - MIN_GAIN) * before.nmse_estimation
        assert after.e_rms_estimation_mean < before.e_rms_estimation_mean
        assert passivity(after.equation.c, after.equation.terms) is None
    stuck = climbed[1].equation.k + sum(climbed[1].equation.terms.values())
    assert stuck == pytest.approx(LEVEL3_BASIS.mass[4] * (2 * np.pi * LEVEL1_TORSION_HZ) ** 2)
    # the unconstrained Iwan fit is lower in equation error, but with negative viscous damping
    free = next(c.free for c in climbed[0].tried if c.step == "iwan_joint" and not c.anchored)
    assert free["nmse_estimation"] < climbed[1].nmse_estimation and free["c"] < 0.0
    assert "negative viscous damping" in free["passive"]


def test_held_out_errors_do_not_rise_rung_to_rung(torsion_levels, climbed):
    from study.f16.torsion import score_rung, score_simulation

    data, _ = torsion_levels
    scored = [score_rung(data, r) for r in climbed]
    for before, after in zip(scored, scored[1:]):
        for level in data.test:
            assert after.nmse_test[level] <= before.nmse_test[level]
            assert np.all(np.array(after.e_rms_test[level].e_rms_relative)
                          <= np.array(before.e_rms_test[level].e_rms_relative))
    for level in data.test:  # and the last rung beats the linear modal model at sensors 2, 3
        linear = score_simulation(data, "linear", None, level).e_rms
        assert np.all(np.array(scored[-1].e_rms_test[level].e_rms[1:]) < np.array(linear[1:]))


def test_no_choice_reads_the_test_levels(torsion_levels, climbed):
    import dataclasses

    from study.f16.torsion import climb

    data, k0 = torsion_levels
    rng = np.random.default_rng(1)

    def garbage(record):
        return dataclasses.replace(record, force=rng.normal(size=record.force.shape),
                                   accel=rng.normal(size=record.accel.shape))

    spoiled = dataclasses.replace(
        data, test={lv: garbage(r) for lv, r in data.test.items()},
        physical={lv: garbage(r) if lv in data.test else r for lv, r in data.physical.items()})
    again = climb(spoiled, k0, max_rungs=3, effects=FAST_EFFECTS)[0]
    assert [(r.added, r.equation.c, r.equation.k, r.equation.terms) for r in again] \
        == [(r.added, r.equation.c, r.equation.k, r.equation.terms) for r in climbed]


def test_residual_of_the_last_rung_loops_and_the_catalog_cannot_express_it(torsion_levels, climbed):
    from nlrdm.diagnosis.residuals import LOOP_SHARE
    from nlrdm.diagnosis.suspects import diagnose
    from study.f16.torsion import residual_loops

    data, _ = torsion_levels
    last = climbed[-1].equation
    loops = residual_loops(data, last, FAST_EFFECTS)
    assert set(loops) == {str(lv) for lv in data.estimation}
    for row in loops.values():
        assert row["loop_share"] >= LOOP_SHARE and row["history_dependent"]
        # what diagnose asks for on one level (refitting freely) the ladder tried on all three
        # with the passive search, and refused
        asked = row["diagnose"]["accepted"]
        if asked is not None:
            assert any(c.step == asked and c.verdict != "accepted" for c in climbed[-1].tried)
    # diagnose rebuilt the equation's problem: its passage, its band, its blocks
    report = diagnose(data.estimation[3], last, effects=FAST_EFFECTS, accept="simulation")
    settings = last.settings
    assert settings.split == "blocks" and settings.modes == (5,)
    assert settings.start <= report.comparison.t[0] < report.comparison.t[-1] <= settings.stop
