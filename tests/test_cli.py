"""The command line as a user runs it: JSON on stdout, one-line errors, nothing half-written."""

import json

import numpy as np
import pytest

from nlrdm.cli import main
from nlrdm.io import write_modal
from tests.test_identify import _record


@pytest.fixture(scope="module")
def modal_record(tmp_path_factory):
    path = tmp_path_factory.mktemp("records") / "mode1.npz"
    write_modal(path, _record(with_states=False, noise=0.005))
    return path


def test_identify_json_has_the_design_keys(modal_record, capsys, tmp_path):
    out = tmp_path / "model.json"
    assert main(["identify", str(modal_record), "--modes", "1,2", "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    for key in ("mode", "mass", "c", "k", "terms", "effects", "library", "validation", "validity",
                "search"):
        assert key in printed
    assert set(printed["validation"]) >= {"nmse_equation", "nmse_simulation", "mse_paper"}
    assert printed["search"]["subsets"] == 2**4
    assert [b["size"] for b in printed["search"]["best_per_size"]] == [0, 1, 2, 3, 4]
    assert json.loads(out.read_text()) == printed
    assert "p1^3" in printed["terms"]
    np.testing.assert_allclose(printed["k"], 2.0 * (2 * np.pi * 14.45) ** 2, rtol=0.01)


def test_identify_is_reproducible_bit_for_bit(modal_record, capsys):
    outputs = []
    for _ in range(2):
        main(["identify", str(modal_record), "--modes", "1,2", "--seed", "7", "--json"])
        printed = json.loads(capsys.readouterr().out)
        printed["search"].pop("seconds")
        outputs.append(printed)
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize("argv, message", [
    (["identify", "missing.npz"], "no such file"),
    (["identify", "{record}", "--library", "quartic"], "invalid choice"),
    (["identify", "{record}", "--add", "magic"], "invalid choice"),
    (["identify", "{record}", "--mode", "9"], "outside"),
    (["identify", "{record}", "--modes", "2"], "must include"),
    (["identify", "{record}", "--out", "{record}"], "input"),
])
def test_user_mistakes_give_one_line_and_exit_2(argv, message, modal_record, capsys):
    before = modal_record.read_bytes()
    argv = [a.format(record=modal_record) for a in argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nlrdm: error:")
    assert message in lines[0].lower()
    assert modal_record.read_bytes() == before
