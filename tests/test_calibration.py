"""The calibration of study.calibration: the exact equation scores near the noise alone."""

from study.calibration import calibration_row, calibration_table
from study.harness import DatasetSpec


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
