"""Records themselves: read-only float64 arrays, decay of the response, the band a record fits.

The checks that reject bad content are exercised through the readers in ``tests/test_io.py``
(every case names the file) and through the command line in ``tests/test_cli_errors.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from nlrdm import records
from nlrdm.errors import OptionError, RecordError
from tests.test_io import FS, N, modal, physical

# ---------------------------------------------------------------------------- records


def test_record_arrays_are_read_only_float64_copies():
    force = np.ones((N, 1)) * np.arange(N)[:, None]
    record = records.PhysicalRecord(np.arange(N) / FS, force.astype(int), np.hstack([force, force]), [1])
    force[0, 0] = 99.0
    assert record.force.dtype == np.float64 and record.force[0, 0] == 0.0
    assert record.shaker_sensor.dtype == np.int64
    with pytest.raises(ValueError):
        record.force[0, 0] = 1.0
    assert record.dt == pytest.approx(1 / FS, rel=1e-12)


def test_modal_record_without_states_keeps_none():
    record = modal(with_states=False)
    assert record.disp is None and record.vel is None and record.mode == 2


# ---------------------------------------------------------------------------- decay


def test_decay_ratio_of_an_exponential_equals_the_analytic_value():
    t = np.arange(2000) / FS
    alpha = 3.0
    ratio = records.decay_ratio(np.exp(-alpha * t), t)
    width = int(np.count_nonzero(t >= t[-1] - 0.05 * t[-1]))
    # the last window is the first shifted by N - width samples: every sample scaled alike
    assert_allclose(ratio, [np.exp(-alpha * (t.size - width) / FS)], rtol=1e-9)


def test_check_decayed_warns_only_for_a_response_that_has_not_died_out():
    assert records.check_decayed(physical()) is None
    t = np.arange(N) / FS
    ringing = records.PhysicalRecord(t, np.sin(30 * t)[:, None], np.column_stack(
        [np.exp(-60 * t), np.sin(50 * t)]), [0], source="ringing.npz")
    warning = records.check_decayed(ringing)
    assert warning.startswith("the response accel[:, 1] has not decayed by the end of the record")
    assert warning.endswith("frequency-domain integration leaks") and "\n" not in warning
    assert records.check_decayed(ringing, threshold=0.99) is None
    with pytest.raises(OptionError, match="outside"):
        records.check_decayed(ringing, threshold=0.0)
    assert_array_equal(records.decay_ratio(np.zeros((N, 2)), t), [0.0, 0.0])


# ---------------------------------------------------------------------------- band


@pytest.mark.parametrize("band, message", [
    ((0.0, 100.0), "0 < low < high"),
    ((-1.0, 100.0), "0 < low < high"),
    ((200.0, 100.0), "0 < low < high"),
    ((10.0, 600.0), "<= 512 Hz"),
])
def test_band_outside_zero_to_nyquist_is_an_option_error(band, message):
    with pytest.raises(OptionError, match=message):
        records.check_band(physical(), band)


def test_record_of_ten_periods_of_the_band_edge_fits_and_one_sample_less_does_not():
    """N = 256 samples at 1024 Hz last 0.25 s: ten periods of 40 Hz exactly."""
    records.check_band(physical(), (40.0, 500.0))
    records.check_band(physical(), (40.0, 512.0))
    with pytest.raises(RecordError, match=r"0.249023 s is too short for the band from 40 Hz: "
                                          r"at least 0.25 s \(10 periods\)"):
        records.check_band(physical(n=N - 1), (40.0, 500.0))
    with pytest.raises(RecordError, match="too short"):
        records.check_band(modal(), (39.0, 500.0))


def test_modal_record_decay_is_judged_on_the_appropriated_mode():
    """A noisy, barely excited other mode does not raise the leak warning; the own mode does."""
    t = np.arange(0.0, 10.0, 1e-2)
    decaying = np.exp(-t) * np.sin(2 * np.pi * 5 * t)
    noise = np.random.default_rng(0).normal(scale=1e-3, size=t.size)
    accel = np.column_stack([decaying, noise])
    drive = np.where(t < 1, np.sin(2 * np.pi * 5 * t), 0.0)
    force = np.column_stack([drive, 0.1 * drive])
    quiet = records.ModalRecord(t=t, force=force, accel=accel, mass=np.ones(2), mode=1)
    assert records.check_decayed(quiet) is None
    noisy_own_mode = records.ModalRecord(t=t, force=force, accel=accel, mass=np.ones(2), mode=2)
    assert "accel[:, 1]" in records.check_decayed(noisy_own_mode)
