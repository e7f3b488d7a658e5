"""Single-reference poles (nlrdm.linear.poles) on a one-shaker 5-DOF chain, against the chain's
exact eigen solution; the default band keeps every mode, a mode at a band edge is flagged."""

import json

import numpy as np
import pytest
from mdof_fixture import burst_records, chain, unit_max_shapes

from nlrdm.cli import main
from nlrdm.io.write import write_physical
from nlrdm.linear.frf import h1_frf
from nlrdm.linear.modal import analyse_modal
from nlrdm.linear.poles import estimate_poles, mode_flags
from nlrdm.records import PhysicalRecord


@pytest.fixture(scope="module")
def low_chain():
    """First mode near 4 Hz, all five under 31 Hz; one shaker at DOF 0."""
    return chain(stiff=tuple(0.16 * k for k in (6e4, 8e4, 5e4, 9e4, 7e4)),
                 zeta=(0.02, 0.01, 0.012, 0.01, 0.015), shaker_dofs=(0,))


def records(system, noise=0.01):
    return burst_records(system, n_records=4, fs=256.0, duration=16.0, t_on=8.0,
                         band_hz=(0.0, 120.0), noise=noise, seed=2)


def test_noise_free_single_reference_recovers_exact_modes(low_chain):
    frf = h1_frf(records(low_chain, noise=0.0))
    poles, diagram = estimate_poles(frf, (0.5, 60.0))
    np.testing.assert_allclose(poles.freq_hz, low_chain.freq_hz, rtol=1e-6)
    np.testing.assert_allclose(poles.zeta, low_chain.zeta, rtol=1e-4)
    assert set(np.unique(diagram.cluster)) == {-1, 0, 1, 2, 3, 4}


def test_cli_default_band_reports_all_five_modes_of_the_exact_chain(tmp_path, capsys, low_chain):
    paths = []
    for k, rec in enumerate(records(low_chain)):
        paths.append(tmp_path / f"burst{k}.npz")
        write_physical(paths[-1], PhysicalRecord(rec.t, rec.force, rec.accel, rec.shaker_sensor))
    assert main(["modal", *map(str, paths), "--json"]) == 0           # no --band
    obj = json.loads(capsys.readouterr().out)
    freq = np.array([m["frequency_hz"] for m in obj["modes"]])
    np.testing.assert_allclose(freq, low_chain.freq_hz, rtol=0.005)
    _, mass = unit_max_shapes(low_chain)
    np.testing.assert_allclose([m["modal_mass"] for m in obj["modes"]], mass, rtol=0.05)
    assert obj["estimation"]["excitation"] == "burst"
    assert obj["estimation"]["band_hz"][0] < 0.2                       # no inward margin


def test_mode_at_a_band_edge_is_flagged_not_dropped(low_chain):
    first = low_chain.freq_hz[0]
    near = analyse_modal(records(low_chain), band_hz=(first - 0.1, 40.0)).model
    assert near.freq_hz[0] == pytest.approx(first, rel=0.005)
    assert "near band edge" in near.flags[0]
    outside = analyse_modal(records(low_chain), band_hz=(first * 1.01, 40.0)).model
    assert outside.freq_hz[0] == pytest.approx(first, rel=0.005)
    assert "outside band" in outside.flags[0]


def test_flags_name_each_doubt():
    sound = mode_flags(10.0, 0.01, (1.0, 50.0), (1.0, 50.0))
    assert sound == ()
    assert mode_flags(10.0, 0.01, (9.7, 50.0), (1.0, 50.0)) == ("near band edge",)
    doubts = mode_flags(10.0, 0.01, (1.0, 50.0), (1.0, 50.0), share=0.4, zeta_std=0.005,
                        phase_deg=60.0)
    assert doubts == ("complex shape", "intermittent", "damping uncertain")
    assert "unrefined: peak not modal-shaped" in mode_flags(10.0, 0.01, (1.0, 50.0), (1.0, 50.0),
                                                           zeta_std=np.nan)
