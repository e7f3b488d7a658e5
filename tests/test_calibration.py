"""The calibration of study.calibration: the exact equation scores near the noise alone."""

import numpy as np
import pytest

from nlrdm.model.terms import evaluate, parse_term
from study.calibration import calibration_row, calibration_table, decomposition
from study.harness import DatasetSpec
from study.rigs.wing import wing_rig
from study.rigs.wing_fe import N_RIGID, pylon_force


def test_replica_truth_scores_within_three_times_the_noise_in_windows_not_on_the_whole_record():
    row = calibration_row(DatasetSpec(rig="replica", mode=2, noise=0.01, seed=0))
    assert row["truth_windows"] <= 3.0 * row["noise_windows"]
    assert row["truth_whole"] > 100.0 * row["truth_windows"]  # the chirp's phase drift


def test_wing_offsets_bring_the_truth_near_the_noise_where_the_band_limited_start_did_not():
    row = calibration_row(DatasetSpec(rig="wing", mode=1, noise=0.01, seed=0, level=0.2), "sine")
    assert row["truth_windows"] <= 3.0 * row["noise_windows"]
    assert row["truth_windows_no_offset"] > 5.0 * row["noise_windows"]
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
    assert steps["physical_band_no_offset"] > 100.0 * noise
    assert steps["physical_band_exact_below"] < 0.2 * noise
    assert steps["truth_windows"] > 10.0 * noise
    assert steps["truth_exact"] > 10.0 * noise
    assert steps["truth5_exact"] < steps["truth_exact"]
