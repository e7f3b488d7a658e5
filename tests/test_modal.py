"""Modal parameters (PolyMAX + LSFD) recovered from the analytic chain (a structure unseen by
the wing rig's tuning): exact on noise-free data, within the GVT tolerances under noise."""

import dataclasses
import json

import numpy as np
import pytest
from mdof_fixture import burst_records, chain, unit_max_shapes

from nlrdm.errors import OptionError, RecordError
from nlrdm.linear.frf import h1_frf
from nlrdm.linear.mac import mac
from nlrdm.linear.modal import ModalModel, estimate_modal_model
from nlrdm.linear.polymax import pick_poles, stabilization_diagram


@pytest.fixture(scope="module")
def system():
    return chain()


@pytest.fixture(scope="module")
def noisy_model(system):
    return estimate_modal_model(burst_records(system, noise=0.05, seed=3), band_hz=(5.0, 100.0))


def test_noise_free_recovery_matches_eigen_solution(system):
    model = estimate_modal_model(burst_records(system, n_records=3), band_hz=(5.0, 100.0))
    phi, mass = unit_max_shapes(system)
    np.testing.assert_allclose(model.freq_hz, system.freq_hz, rtol=1e-7)
    np.testing.assert_allclose(model.zeta, system.zeta, rtol=1e-5)
    np.testing.assert_allclose(model.modal_mass, mass, rtol=1e-5)
    np.testing.assert_allclose(model.shapes, phi, atol=1e-6)
    np.testing.assert_allclose(model.shapes_at_shakers, phi[system.shaker_dofs], atol=1e-6)


def test_noisy_recovery_within_gvt_tolerances_of_eigen_solution(system, noisy_model):
    phi, mass = unit_max_shapes(system)
    m = noisy_model
    np.testing.assert_allclose(m.freq_hz, system.freq_hz, rtol=0.005)
    np.testing.assert_allclose(m.zeta, system.zeta, rtol=0.15)
    assert np.all(np.diag(mac(m.shapes, phi)) > 0.98)
    truth = phi / np.sqrt(mass)
    err = np.abs(m.mass_normalised - truth).max(axis=0) / np.abs(truth).max(axis=0)
    assert np.all(err < 0.05)


def test_shape_convention_unit_max_positive_at_shaker_1(system, noisy_model):
    np.testing.assert_allclose(np.abs(noisy_model.shapes).max(axis=0), 1.0, rtol=1e-12)
    assert np.all(noisy_model.shapes[system.shaker_dofs[0]] > 0)
    np.testing.assert_allclose(noisy_model.appropriation[0], 1.0)


def test_three_shakers_six_dofs_unseen_structure():
    sys6 = chain(masses=(0.7, 1.1, 0.9, 1.4, 0.6, 1.0), stiff=(4e4, 7e4, 5e4, 6e4, 8e4, 3e4),
                 zeta=(0.02, 0.01, 0.015, 0.01, 0.012, 0.01), shaker_dofs=(5, 1, 3))
    model = estimate_modal_model(burst_records(sys6, n_records=10, noise=0.02, seed=9,
                                               band_hz=(2.0, 200.0)), band_hz=(4.0, 180.0))
    phi, mass = unit_max_shapes(sys6)
    np.testing.assert_allclose(model.freq_hz, sys6.freq_hz, rtol=0.005)
    np.testing.assert_allclose(model.zeta, sys6.zeta, rtol=0.15)
    np.testing.assert_allclose(model.modal_mass, mass, rtol=0.05)
    assert model.appropriation.shape == (3, 6)


def test_n_modes_keeps_the_lowest_and_default_band_works(system):
    recs = burst_records(system, n_records=4, noise=0.02, seed=5)
    three = estimate_modal_model(recs, band_hz=(5.0, 100.0), n_modes=3)
    np.testing.assert_allclose(three.freq_hz, system.freq_hz[:3], rtol=0.005)
    whole = estimate_modal_model(recs)
    np.testing.assert_allclose(whole.freq_hz, system.freq_hz, rtol=0.005)


def test_stabilization_physical_poles_stable_at_high_orders(system):
    frf = h1_frf(burst_records(system, n_records=4, noise=0.02, seed=6))
    stab = stabilization_diagram(frf, (5.0, 100.0), max_order=20)
    high = (stab.order >= 10) & (stab.stability >= 2)
    for f in system.freq_hz:
        assert np.any(np.abs(stab.freq_hz[high] / f - 1) < 0.002)
    np.testing.assert_allclose(pick_poles(stab).freq_hz, system.freq_hz, rtol=0.005)


def test_json_round_trip_and_file(tmp_path, noisy_model):
    model = dataclasses.replace(noisy_model, nonlinear=np.array([1, 0, 1, 0, 0], dtype=bool))
    obj = model.to_dict()
    assert set(obj["modes"][0]) == {"frequency_hz", "damping_ratio", "modal_mass", "shape",
                                    "shape_at_shakers", "appropriation", "nonlinear", "flags"}
    assert obj["estimation"]["frf_estimator"].startswith("burst excitation: H1")
    back = ModalModel.from_dict(obj)
    np.testing.assert_array_equal(back.shapes, model.shapes)
    np.testing.assert_array_equal(back.nonlinear, model.nonlinear)
    assert back.flags == model.flags and back.estimation == model.estimation
    model.save(tmp_path / "modal.json")
    np.testing.assert_array_equal(ModalModel.load(tmp_path / "modal.json").freq_hz, model.freq_hz)
    with pytest.raises(RecordError, match="malformed"):
        ModalModel.from_dict({"modes": [{"frequency_hz": 1.0}]})


def test_bad_options_and_records(system):
    recs = burst_records(system, n_records=2)
    with pytest.raises(OptionError, match="n_modes"):
        estimate_modal_model(recs, n_modes=0)
    with pytest.raises(OptionError, match="band"):
        estimate_modal_model(recs, band_hz=(50.0, 10.0))
    other = dataclasses.replace(recs[1], shaker_sensor=np.array([1, 3]))
    with pytest.raises(RecordError, match="shaker_sensor"):
        estimate_modal_model([recs[0], other])


def test_command_line_on_npz_records_of_an_unseen_structure(tmp_path, capsys, system):
    from nlrdm.cli import main
    from nlrdm.io.write import write_physical
    from nlrdm.records import PhysicalRecord

    paths = []
    for k, rec in enumerate(burst_records(system, n_records=4, noise=0.02, seed=8)):
        paths.append(str(tmp_path / f"burst{k}.npz"))
        write_physical(paths[-1], PhysicalRecord(t=rec.t, force=rec.force, accel=rec.accel,
                                                 shaker_sensor=rec.shaker_sensor))
    out = tmp_path / "modal.json"
    assert main(["modal", *paths, "--band", "5", "100", "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    freq = [m["frequency_hz"] for m in printed["modes"]]
    np.testing.assert_allclose(freq, system.freq_hz, rtol=0.005)
    assert ModalModel.load(out).freq_hz.size == 5
    assert main(["modal", *paths, "--modes", "2"]) == 0
    assert "frequency_hz" in capsys.readouterr().out
