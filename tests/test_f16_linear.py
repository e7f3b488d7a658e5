"""The linear stage on the published F-16 ground vibration test files, read with no conversion.

The files are never copied: they are read from ``$NLRDM_F16_DATA``, else from
``<project root>/../shared/data/f16-gvt``. Missing files FAIL these tests (they are the
project's real-data acceptance), they never skip. References: the benchmark's description
(wing bending near 5.2 Hz, wing torsion near 7.3 Hz, Noël & Schoukens 2017) and, between the
two excitations, each other (multisine and sweep are independent tests of the same aircraft).
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from nlrdm.cli import main
from nlrdm.io.mat import MatVariables
from nlrdm.io.read import read_record
from nlrdm.linear.tracking import track_records

ROOT = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    folder = Path(os.environ.get("NLRDM_F16_DATA", ROOT.parent / "shared" / "data" / "f16-gvt"))
    if not (folder / "F16Data_FullMSine_Level1.mat").is_file():
        pytest.fail(f"F-16 benchmark files not found in {folder} (set NLRDM_F16_DATA)")
    return folder


def level_file(kind: str, level: int) -> Path:
    hits = sorted(data_dir().glob(f"F16Data_{kind}_Level{level}*.mat"))
    assert len(hits) == 1, hits
    return hits[0]


def modal_json(capsys, *argv) -> dict:
    assert main(["modal", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def multisine_l1():
    return level_file("FullMSine", 1)


def test_level1_multisine_cli_finds_benchmark_bending_and_torsion(capsys, multisine_l1):
    obj = modal_json(capsys, multisine_l1)
    freq = np.array([m["frequency_hz"] for m in obj["modes"]])
    assert np.any((freq > 7.2) & (freq < 7.4)) and np.any((freq > 5.0) & (freq < 5.4))
    est = obj["estimation"]
    assert est["excitation"] == "periodic" and est["frf_estimator"].startswith("multisine")
    assert est["period_samples"] == 8192 and est["periods_averaged"] == 8
    assert est["excited_hz"][0] < 2.01 and est["excited_hz"][1] > 14.98   # the whole band
    assert all(m["modal_mass"] > 0 for m in obj["modes"])


def test_level1_sweep_gives_the_multisine_modes_within_1_percent(capsys, multisine_l1):
    ms = modal_json(capsys, multisine_l1, "--band", 2.0, 15.0)
    sw = modal_json(capsys, level_file("SineSw", 1), "--band", 2.0, 15.0)
    f_ms = np.array([m["frequency_hz"] for m in ms["modes"]])
    f_sw = np.array([m["frequency_hz"] for m in sw["modes"]])
    assert f_ms.size >= 6
    nearest = f_sw[np.argmin(np.abs(f_sw[None, :] - f_ms[:, None]), axis=1)]
    np.testing.assert_allclose(nearest, f_ms, rtol=0.01)
    est = sw["estimation"]
    assert est["excitation"] == "sweep" and est["end_at_rest"] is False
    assert abs(est["sweep_rate_hz_s"] + 0.05) < 0.001                     # README: 0.05 Hz/s
    # checked, and stated: at 0.05 Hz/s no F-16 mode is swept quasi-stationarily
    torsion = min(est["sweep_rate_check"], key=lambda m: abs(m["frequency_hz"] - 7.3))
    assert torsion["n_tau"] < 1 and not torsion["quasi_stationary"]


def test_mat_variables_named_by_options_and_missing_ones_in_one_line(capsys, multisine_l1):
    default = read_record(multisine_l1)
    named = read_record(multisine_l1, mat=MatVariables(force="Voltage", fs=200.0))
    np.testing.assert_array_equal(named.force, default.reference)        # any variable can be named
    assert named.dt == 1 / 200.0 and default.dt == 1 / 400.0 and default.accel.shape[1] == 3
    assert main(["modal", str(multisine_l1), "--accel-var", "Accel"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("nlrdm: error:") and "'Accel'" in err and "\n" not in err


@pytest.mark.slow
def test_tracking_covers_seven_levels_of_both_excitations_and_every_mode_softens():
    for kind in ("FullMSine", "SineSw"):
        tracks = track_records([read_record(level_file(kind, k)) for k in range(1, 8)],
                               band_hz=(2.0, 15.0))
        assert tracks.freq_hz.shape[1] == 7 and np.all(np.diff(tracks.level) > 0)
        strong = [r for r in range(tracks.freq_hz.shape[0]) if not tracks.flags[r][0]]
        assert len(strong) >= 6
        for r in strong:
            assert np.isfinite(tracks.freq_hz[r]).sum() >= 6, tracks.table()
            assert tracks.trend(r).verdict.startswith("softening"), tracks.table()
        torsion = min(strong, key=lambda r: abs(tracks.freq_hz[r, 0] - 7.3))
        assert tracks.trend(torsion).d_zeta_rel > 1.0           # damping more than doubles
