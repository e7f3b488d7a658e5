"""Issue 3 acceptance on the virtual wing rig (quick campaign), checked against the rig's truth."""

import json

import numpy as np
import pytest

from nlrdm.linear.modal import ModalModel
from study.linear_stage import run_linear_stage


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    out = tmp_path_factory.mktemp("linear_stage")
    return out, run_linear_stage(out, quick=True)


@pytest.mark.slow
def test_wing_rig_modes_within_gvt_tolerances_of_rig_truth(stage):
    _, res = stage
    modes = res["modes"]
    assert len(modes) == 5
    for m in modes:
        assert abs(m["frequency_error_percent"]) < 0.5
        assert abs(m["damping_error_percent"]) < 15.0
        assert m["mac"] > 0.98
        assert m["mass_normalised_shape_error_percent"] < 5.0


@pytest.mark.slow
def test_wing_rig_acceptance_of_issue_3(stage):
    _, res = stage
    assert all(res["acceptance"].values()), res["acceptance"]
    assert [m["nonlinear"] for m in res["modes"]] == [True, True, True, False, False]
    signs = [np.sign(m["appropriation"][1]) for m in res["modes"]]
    assert signs == [1, -1, 1, -1, 1]                     # symmetric / antisymmetric modes
    for name in ("1:1 2 N", "1:-1 2 N"):
        assert res["stepped"][name]["jump_up_hz"] > res["stepped"][name]["jump_down_hz"]


@pytest.mark.slow
def test_appropriated_dwell_is_purer_than_one_shaker(stage):
    _, res = stage
    for mode, row in res["purity"].items():
        assert row["mmif"] > 0.95, mode
        assert row["mmif"] >= row["shaker 1"], mode


@pytest.mark.slow
def test_figures_tables_and_modal_model_written(stage):
    out, res = stage
    for name in res["figures"]:
        assert (out / name).stat().st_size > 10_000
    assert res["table1_markdown"].count("\n") == 6
    model = ModalModel.load(out / "modal_model.json")
    assert model.nonlinear.tolist() == [True, True, True, False, False]
    json.dumps({k: v for k, v in res.items() if k != "figures"})   # report numbers serialise
    assert res["seconds"] > 0.0   # recorded for the report; speed belongs in python -m study bench
