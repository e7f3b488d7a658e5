"""Virtual rigs: the wing rig against Table 1, its modal truth against a physical projection,
the replica against Eq. 15, the replica's stability envelope, and burst tests that decay."""

from __future__ import annotations

import numpy as np
import pytest

from nlrdm.errors import IntegrationError, OptionError
from nlrdm.model.terms import encode, evaluate, parse_term
from nlrdm.simulation.rk4 import simulate_modal
from study.rigs import rig_summary
from study.rigs.burst import appropriated_burst, true_pattern
from study.rigs.replica import STABLE_LEVELS, UNSTABLE_LEVELS, replica_rig
from study.rigs.wing import OVERSAMPLE, build_wing_rig, oversampled, wing_rig
from study.rigs.wing_fe import WingDesign

TABLE1 = {"freq": [14.45, 17.42, 31.96, 76.47, 131.80],
          "zeta": [0.0050, 0.0049, 0.0061, 0.0033, 0.0031],
          "mass": [2.00, 2.36, 1.51, 0.94, 1.03]}


@pytest.fixture(scope="module")
def wing():
    return wing_rig()


@pytest.fixture(scope="module")
def replica():
    return replica_rig()


def test_wing_frequencies_within_3_percent_of_table1(wing):
    np.testing.assert_allclose(wing.modes(5).freq_hz, TABLE1["freq"], rtol=0.03)


def test_wing_beam_alone_matches_analytic_free_free_bending():
    # stores of negligible mass, no bungees: Euler-Bernoulli free-free beam, (beta L) = 4.730...
    design = WingDesign(store_mass=1e-9, store_inertia=1e-14, bungee_stiffness=1.0,
                        sway_stiffness=1.0)
    freq = build_wing_rig(design).modes(8, flexible=False).freq_hz
    ei = design.youngs_modulus * design.chord * design.thickness**3 / 12
    rho_a = design.density * design.chord * design.thickness
    beta_l = np.array([4.730041, 7.853205, 10.995608])
    exact = beta_l**2 / (2 * np.pi * design.span**2) * np.sqrt(ei / rho_a)
    np.testing.assert_allclose(freq[freq > 5.0][:3], exact, rtol=2e-3)


def test_wing_damping_ratios_equal_table1(wing):
    np.testing.assert_allclose(wing.modes(5).zeta, TABLE1["zeta"], rtol=1e-12)


def test_wing_damping_matrix_gives_table1_ratios_by_projection(wing):
    modes = wing.modes(5)
    phi = modes.full_shapes
    c = np.einsum("ir,ij,jr->r", phi, wing.C, phi)
    np.testing.assert_allclose(c / (2 * modes.modal_mass * modes.omega), TABLE1["zeta"],
                               rtol=1e-9)


def test_wing_modal_masses_are_of_table1_order(wing):
    ratio = wing.modes(5).modal_mass / np.array(TABLE1["mass"])
    assert np.all((ratio > 0.5) & (ratio < 2.0))


def test_wing_shapes_unit_max_positive_at_shaker_1_and_mass_consistent(wing):
    modes = wing.modes(5)
    np.testing.assert_allclose(np.abs(modes.shapes).max(axis=0), 1.0, rtol=1e-12)
    assert np.all(modes.shapes[wing.shaker_sensor[0]] > 0)
    phi = modes.full_shapes
    np.testing.assert_allclose(phi.T @ wing.M @ phi, np.diag(modes.modal_mass), atol=1e-9)


def test_wing_symmetry_1_3_5_symmetric_2_4_antisymmetric(wing):
    assert wing.modes(5).symmetric.tolist() == [True, False, True, False, True]


def test_wing_store_participation_orders_nonlinearity(wing):
    part = wing.modes(5).store_participation
    assert min(part[0], part[1]) > 0.5 > part[2] > 0.1 > 0.05 > max(part[3], part[4])


def test_wing_rigid_body_modes_near_20_percent_of_mode_1(wing):
    rigid = wing.modes(3, flexible=False).freq_hz
    assert np.all((rigid > 0.15 * TABLE1["freq"][0]) & (rigid < 0.25 * TABLE1["freq"][0]))


def test_wing_static_pylon_deflection_is_the_root_of_eq_11_12(wing):
    # the store swing DOF carries only its pylon: at rest g(d0) = 0 exactly
    for s in range(2):
        roots = np.roots(wing.pylon_coeffs[s, ::-1])
        real = roots[np.abs(roots.imag) < 1e-9].real
        np.testing.assert_allclose(wing.d0[s], real[np.argmin(np.abs(real))], rtol=1e-9)


def test_wing_modal_truth_equals_projection_of_physical_pylon_force(wing):
    modes = (1, 2, 3)
    truth = wing.modal_truth(modes)
    phi = wing.modes(3).full_shapes
    rng = np.random.default_rng(1)
    p = rng.uniform(-4e-3, 4e-3, size=(50, 3))
    D, coeffs = wing.pylon_direction, wing.pylon_coeffs
    d = (wing.x_eq + p @ phi.T) @ D.T
    c0, c1, c2, c3 = coeffs.T
    g = c0 + c1 * d + c2 * d**2 + c3 * d**3
    d0 = wing.d0
    g0 = c0 + c1 * d0 + c2 * d0**2 + c3 * d0**3
    g1 = c1 + 2 * c2 * d0 + 3 * c3 * d0**2
    nonlinear = (g - g0 - g1 * (d - d0)) @ D @ phi          # (50, 3) modal forces
    for j, eq in enumerate(truth):
        names = list(eq.terms)
        theta = evaluate([parse_term(n) for n in names], p, np.zeros_like(p))
        np.testing.assert_allclose(theta @ np.array([eq.terms[n] for n in names]),
                                   nonlinear[:, j], rtol=1e-10, atol=1e-12)


def test_wing_modal_truth_linear_part_is_diagonal(wing):
    modes = wing.modes(3)
    phi = modes.full_shapes
    g1 = wing.pylon_coeffs_at_equilibrium[:, 1]
    D = wing.pylon_direction
    k = phi.T @ (wing.K + D.T @ (g1[:, None] * D)) @ phi
    np.testing.assert_allclose(k, np.diag([t.k for t in wing.modal_truth((1, 2, 3))]),
                               atol=1e-6 * k.max())


@pytest.mark.parametrize("mode", [3, pytest.param(1, marks=pytest.mark.slow)])
def test_wing_truth_model_reproduces_physical_burst_response(wing, mode):
    # the five-mode truth integrated in modal space against the physical FE rig: what is left
    # is modal truncation (higher modes bent quasi-statically by the pylons), about 1 %
    burst = appropriated_burst(wing, mode)
    p_phys = wing.modal_coordinates(wing.response(burst.record.force).x)
    truth = wing.modal_truth()
    names = sorted({n for t in truth for n in t.terms})
    coeffs = np.array([[t.terms.get(n, 0.0) for n in names] for t in truth])
    force = oversampled(burst.record.force @ wing.modes(5).shapes_at_shakers, OVERSAMPLE)
    p = simulate_modal([t.mass for t in truth], [t.c for t in truth], [t.k for t in truth],
                       encode([parse_term(n) for n in names]), coeffs, force,
                       1.0 / (OVERSAMPLE * wing.fs)).p[::OVERSAMPLE]
    r = mode - 1
    assert np.sqrt(np.mean((p[:, r] - p_phys[:, r]) ** 2)) < 0.02 * np.sqrt(np.mean(p_phys[:, r] ** 2))


def test_store_free_decay_hardens_with_amplitude(wing):
    decay = wing.free_decay_store(1, velocity=0.3, duration=3.0)
    up = np.flatnonzero((decay.disp[:-1] < 0) & (decay.disp[1:] >= 0))
    periods = np.diff(decay.t[up])
    assert periods[0] < periods[-1]                          # faster at large amplitude
    np.testing.assert_allclose(1 / periods[-1], decay.freq_hz, rtol=0.02)


def test_rig_summary_lists_five_modes(wing):
    summary = rig_summary()
    assert [m["symmetric"] for m in summary["modes"]] == [True, False, True, False, True]
    assert set(summary["modes"][0]) == {"frequency_hz", "damping_ratio", "modal_mass",
                                        "symmetric", "store_participation"}


def test_replica_coefficients_are_eq15(replica):
    eq15 = {1: {"p1^3": 3.39e8, "p1^2*p2": -1.53e9, "p1^2*p3": -7.70e8, "p1*p2^2": 3.14e9,
                "p3^3": -9.49e7},
            2: {"p1^2*p2": 5.93e9, "p1*p2*p3": -1.32e10, "p2^3": 1.13e9, "p2^2*p3": 1.65e9,
                "p2*p3^2": 2.15e10},
            3: {"p1^3": -2.34e8, "p1^2*p3": 1.47e9, "p1*p2*p3": 6.42e10, "p1*p3^2": -2.31e9,
                "p2*p3^2": 1.34e9},
            4: {}, 5: {}}
    linear = [(2.00, 1.92, 1.64e4), (2.36, 2.59, 2.84e4), (1.51, 3.06, 6.12e4),
              (0.94, 2.92, 2.16e5), (1.03, 5.28, 7.03e5)]
    for eq in replica.modal_truth():
        assert eq.terms == eq15[eq.mode]
        assert (eq.mass, eq.c, eq.k) == linear[eq.mode - 1]
    assert [t.terms for t in replica_rig("eq16").modal_truth()] == [
        {"p1^3": 3.39e8}, {"p2^3": 1.13e9}, {}, {}, {}]


def test_replica_mmif_patterns_close_to_paper(replica):
    paper = [0.95, -0.90, 1.10, -1.08, 1.12]
    got = [true_pattern(replica, r)[1] for r in range(1, 6)]
    np.testing.assert_allclose(got, paper, atol=0.02)


def test_replica_shapes_keep_paper_symmetry(replica):
    # exact mirror symmetry away from the shakers; the shaker stations carry the slight
    # asymmetry that gives the paper's MMIF patterns, with the same signs as the mirror
    vertical = replica.shapes[:7]
    sign = np.where(replica.modes().symmetric, 1.0, -1.0)
    away = [0, 1, 3, 5, 6]
    np.testing.assert_allclose(vertical[::-1][away], (vertical * sign)[away], atol=1e-12)
    np.testing.assert_array_equal(np.sign(vertical[4]), np.sign(vertical[2] * sign))


@pytest.mark.parametrize("name, rtol", [
    ("replica", 2e-3),
    # 1 %: the wing's point forces drive finite-element modes up to kHz through the interpolated force
    ("wing", 1e-2),
])
def test_small_sine_response_matches_exact_frf(name, rtol, request):
    # small sine on shaker 1: the steady state is the FRF's (nonlinear terms negligible)
    rig = request.getfixturevalue(name)
    fs, f = rig.fs, 20.0
    t = np.arange(int(36 * fs)) / fs
    force = np.column_stack([1e-3 * np.sin(2 * np.pi * f * t), np.zeros_like(t)])
    accel = rig.simulate(force).accel
    H = rig.frf(np.array([f])).H[0, :, 0]
    # transients of 0.5 % damping have decayed by 1e-6; keep clear of the record's end, where
    # the band-limited force interpolation sees the sine stop
    tail = (t > 33.0) & (t < 35.0)
    expected = np.imag(H[None, :] * 1e-3 * np.exp(2j * np.pi * f * t[tail, None]))
    np.testing.assert_allclose(accel[tail], expected, atol=rtol * np.abs(expected).max())


@pytest.mark.parametrize("mode", [3, pytest.param(1, marks=pytest.mark.slow),
                                  pytest.param(2, marks=pytest.mark.slow)])
def test_replica_envelope_stable_inside_diverges_outside(replica, mode):
    inside = appropriated_burst(replica, mode, level=STABLE_LEVELS[mode])
    assert inside.residual_fraction() < 0.01
    with pytest.raises(IntegrationError):
        appropriated_burst(replica, mode, level=UNSTABLE_LEVELS[mode])


def test_replica_single_nonlinear_equation_stays_bounded_outside_envelope(replica):
    burst = appropriated_burst(replica.single_equation(3), 3, level=UNSTABLE_LEVELS[3])
    assert burst.residual_fraction() < 0.01
    assert replica.single_equation(3).modal_truth()[0].terms == {}


def test_wing_burst_decays_and_reports_its_times(wing):
    burst = appropriated_burst(wing, 3)
    assert burst.residual_fraction() < 0.01
    t = burst.record.t
    assert np.all(burst.record.force[t > burst.t3] == 0.0)
    assert 0 < burst.t1 < burst.t2 < burst.t3 < t[-1]


def test_noise_is_the_requested_fraction_of_each_channel_rms(replica):
    burst = appropriated_burst(replica, 3, level=1.0)
    noisy = replica.simulate(burst.record.force, noise=0.01, seed=3)
    for clean, dirty in ((burst.record.accel, noisy.accel), (burst.record.force, noisy.force)):
        rms = np.sqrt(np.mean(clean**2, axis=0))
        np.testing.assert_allclose(np.std(dirty - clean, axis=0), 0.01 * rms, rtol=0.05)


def test_burst_rejects_unknown_kind(replica):
    with pytest.raises(OptionError):
        appropriated_burst(replica, 1, kind="square")
