"""The dynamic recovery experiment of study.recovery."""

import numpy as np

from study.recovery import SYSTEMS, coefficients, dynamic_record, run_recovery


def test_coefficients_give_each_term_its_share_of_the_linear_force_at_the_peak():
    k = 1.5 * (2 * np.pi * 14.0) ** 2
    assert np.isclose(coefficients(SYSTEMS[0])["p1^3"] * 2e-3**3, 0.05 * k * 2e-3, rtol=1e-12)


def test_noise_free_record_integrates_back_to_a_burst_of_the_target_size():
    record = dynamic_record(SYSTEMS[1], 0.0, 0, False)
    peak = np.abs(record.accel[:, 0]).max() / (2 * np.pi * 14.0) ** 2
    assert 0.5e-3 < peak < 3e-3


def test_both_rules_return_the_true_support_at_one_percent_white_and_coloured_noise():
    result = run_recovery((0.01,), (0,))
    rules = [r for r in result["rates"] if r["select"] in ("equation", "simulation")]
    assert len(rules) == 2
    assert all(r["white"] == 1.0 and r["coloured"] == 1.0 for r in rules), result["misses"]
    # the noise-relative tolerance is reported beside them (what it recovers is the evidence)
    assert [r["select"] for r in result["rates"]] == ["equation", "simulation", "simulation_noise"]
