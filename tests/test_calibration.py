"""The calibration of study.calibration: the exact equation scores near the noise on the replica."""

from study.calibration import calibration_row
from study.harness import DatasetSpec


def test_replica_truth_scores_within_three_times_the_noise_in_windows_not_on_the_whole_record():
    row = calibration_row(DatasetSpec(rig="replica", mode=2, noise=0.01, seed=0))
    assert row["truth_windows"] <= 3.0 * row["noise_windows"]
    assert row["truth_whole"] > 100.0 * row["truth_windows"]  # the chirp's phase drift
