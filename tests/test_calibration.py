"""The calibration of study.calibration: the exact equation scores near the noise alone."""

import numpy as np
import pytest

from nlrdm.model.terms import evaluate, parse_term
from nlrdm.simulation.shooting import ShootingWindows
from study.calibration import (
    calibration_row,
    calibration_table,
    decomposition,
    round_off_sensitivity,
    window_polynomials,
)
from study.harness import DatasetSpec
from study.rigs.wing import wing_rig
from study.rigs.wing_fe import N_RIGID, pylon_force


def test_replica_truth_scores_within_three_times_the_noise_in_windows_not_on_the_whole_record():
    row = calibration_row(DatasetSpec(rig="replica", mode=2, noise=0.01, seed=0))
    assert row["truth_windows"] <= 3.0 * row["noise_windows"]
    assert row["truth_whole"] > 100.0 * row["truth_windows"]  # the chirp's phase drift


def test_wing_offsets_bring_the_truth_near_the_noise_where_the_band_limited_start_did_not():
    """In the regression's band (lower edge 1x) the band-limited start fails the truth by more
    than 5x the noise and the offsets bring it within 3x; in the measure's own band (the
    default) the truth is within 3x with the offsets and the start alone loses less."""
    spec = DatasetSpec(rig="wing", mode=1, noise=0.01, seed=0, level=0.2)
    regression_band, row = calibration_row(spec, "sine", 1.0), calibration_row(spec, "sine")
    assert regression_band["truth_windows"] <= 3.0 * regression_band["noise_windows"]
    assert regression_band["truth_windows_no_offset"] > 5.0 * regression_band["noise_windows"]
    assert row["truth_windows"] <= 3.0 * row["noise_windows"]
    assert row["truth_windows"] < row["truth_windows_no_offset"]
    assert (row["truth_windows_no_offset"] / row["noise_windows"]
            < regression_band["truth_windows_no_offset"] / regression_band["noise_windows"])
    assert row["truth5_windows"] is not None
    assert "| wing | 1 | sine | 0.2 |" in calibration_table([row])


def test_pylon_equation_reproduces_the_finite_element_pylon_force_on_each_mode_in_random_states():
    """Independent reference: the FE pylon force ``D.T (g(D x) - g(d0) - g'(d0) (D x - d0))``
    projected on the mode's shape, in random states of every mode (rigid and higher ones too)."""
    rig = wing_rig()
    modes = rig.all_modes()
    rng = np.random.default_rng(3)
    p_all = 2e-3 * rng.standard_normal((50, modes.freq_hz.size))
    x = rig.x_eq + p_all @ modes.full_shapes.T
    d, d0 = x @ rig.pylon_direction.T, rig.d0
    g = sum(rig.pylon_coeffs[:, q] * d**q for q in range(4))  # Eq. 11-12, (50, 2)
    g0, g1 = pylon_force(rig.pylon_coeffs, d0)
    nonlinear = (g - g0 - g1 * (d - d0)) @ rig.pylon_direction  # (50, n_dof)
    for mode in (1, 2, 3):
        truth, weights = rig.pylon_equation(mode)
        col = N_RIGID + mode - 1
        p3 = np.column_stack([p_all[:, col], p_all @ weights.T])
        names = list(truth.terms)
        model = evaluate([parse_term(n) for n in names], p3, np.zeros_like(p3)) @ np.array(
            [truth.terms[n] for n in names])
        reference = nonlinear @ modes.full_shapes[:, col]
        assert np.allclose(model, reference, rtol=1e-9, atol=1e-12 * np.abs(reference).max())
        assert truth.k == pytest.approx(rig.modes(5).modal_stiffness[mode - 1], rel=1e-12)


def test_wing_high_level_physical_truth_scores_within_the_noise_the_projected_truth_not():
    """Wing mode 2, sine burst at 10x the default level: the physical truth (the pylon force
    through every FE mode) scored through the band limit and offsets is within 3x the noise-only
    score; the truth projected on the retained modes is not, and already fails on the exact
    modal coordinates of the FE response (no measurement at all): the projection is the cause.
    The band limit alone (no offsets) ruins even the physical truth; the exact part below the
    band put back restores it to the simulation's own floor."""
    steps = decomposition(DatasetSpec(rig="wing", mode=2, noise=0.01, seed=0, level=10.0), "sine")
    noise = steps["noise_windows"]
    assert steps["physical_exact"] < 0.2 * noise
    assert steps["physical_windows"] <= 3.0 * noise
    assert steps["physical_band_no_offset"] > 20.0 * noise
    assert steps["physical_band_exact_below"] < 0.2 * noise
    assert steps["truth_windows"] > 10.0 * noise
    assert steps["truth_exact"] > 10.0 * noise
    assert steps["truth5_exact"] < steps["truth_exact"]


def test_window_polynomials_reproduce_a_quadratic_in_each_window_and_not_a_cubic():
    """Independent reference: a signal that is a different quadratic in each window is its own
    fit; a cubic is not, and outside the windows the fit is zero."""
    windows = ShootingWindows(start=np.array([0, 10, 25]), end=np.array([10, 25, 40]),
                              scored=np.ones(45, dtype=bool))
    t = np.arange(45, dtype=float)
    quadratic = np.where(t < 10, 1.0 + 0.5 * t, np.where(t < 25, 3.0 - 0.1 * t**2, 0.02 * t**2))
    x = np.column_stack([quadratic, 1e-3 * (t - 20.0) ** 3])
    fit = window_polynomials(x, windows, 2)
    assert np.allclose(fit[:40, 0], quadratic[:40], rtol=0.0, atol=1e-9)
    assert np.all(fit[40:] == 0.0)
    assert np.max(np.abs(fit[:40, 1] - x[:40, 1])) > 1e-3


def test_the_measures_own_band_calibrates_the_physical_truth_the_regressions_band_fails():
    """Wing mode 3, sine burst at 10x the default level: in the regression's band (lower edge
    1x) the measure fails even the physical truth; in its own band (lower edge at half the
    integration band's, the default) it is within 3x the noise, whose own score rises (more
    low-frequency noise is integrated). The rig's response there moves by far more than
    round-off when the force changes by 1e-12, where the default level's does not."""
    spec = DatasetSpec(rig="wing", mode=3, noise=0.01, seed=0, level=10.0)
    default, lowered = calibration_row(spec, "sine", 1.0), calibration_row(spec, "sine")
    assert default["physical_windows"] > 10.0 * default["noise_windows"]
    assert lowered["physical_windows"] <= 3.0 * lowered["noise_windows"]
    assert lowered["noise_windows"] > 3.0 * default["noise_windows"]
    assert round_off_sensitivity(spec, "sine") > 1e-4
    assert round_off_sensitivity(DatasetSpec(rig="wing", mode=3, noise=0.01, seed=0), "sine") < 1e-7
