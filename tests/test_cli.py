"""The command line as a user runs it: JSON on stdout, one-line errors, nothing half-written."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nlrdm.cli import main
from nlrdm.io.read import read_record
from nlrdm.io.write import write_modal
from nlrdm.linear.signals import burst_sine
from nlrdm.model.settings import MEASURE_EDGE
from nlrdm.model.terms import encode, parse_term
from nlrdm.nonlinear.identify import identify
from nlrdm.records import ModalRecord
from nlrdm.simulation.rk4 import simulate_modal
from tests.test_identify import _record


@pytest.fixture(scope="module")
def modal_record(tmp_path_factory):
    path = tmp_path_factory.mktemp("records") / "mode1.npz"
    write_modal(path, _record(with_states=False, noise=0.005))
    return path


def test_identify_fits_several_records_jointly_and_lists_them(modal_record, tmp_path, capsys):
    louder = tmp_path / "louder.npz"
    write_modal(louder, _record(amplitude=2.5, with_states=False, noise=0.005, seed=1))
    assert main(["identify", str(modal_record), str(louder), "--modes", "1,2", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert [r["source"] for r in printed["records"]] == [str(modal_record), str(louder)]
    assert all(r["nmse_equation"] < 1.0 for r in printed["records"])
    single = identify(read_record(louder), modes=(1, 2)).equation
    assert printed["validity"]["p1"][1] >= single.validity["p1"][1]


def test_identify_json_has_the_design_keys(modal_record, capsys, tmp_path):
    out = tmp_path / "model.json"
    assert main(["identify", str(modal_record), "--modes", "1,2", "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    for key in ("mode", "mass", "c", "k", "terms", "effects", "library", "validation", "validity",
                "search", "records"):
        assert key in printed
    assert [r["source"] for r in printed["records"]] == [str(modal_record)]
    assert set(printed["validation"]) >= {"nmse_equation", "nmse_simulation", "mse_paper"}
    assert printed["search"]["subsets"] == 2**4
    assert [b["size"] for b in printed["search"]["best_per_size"]] == [0, 1, 2, 3, 4]
    assert printed["search"].pop("seconds") >= 0.0  # timings on the console, not in the file
    assert json.loads(out.read_text()) == printed
    assert printed["measure_edge"] == MEASURE_EDGE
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


def test_model_files_of_two_processes_are_byte_identical(modal_record, tmp_path):
    outs = [tmp_path / f"model{k}.json" for k in range(2)]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    for out in outs:
        subprocess.run([sys.executable, "-m", "nlrdm.cli", "identify", str(modal_record),
                        "--modes", "1,2", "--out", str(out)], env=env, check=True,
                       capture_output=True, timeout=120)
    assert outs[0].read_bytes() == outs[1].read_bytes()
    assert "seconds" not in json.loads(outs[0].read_text())["search"]


@pytest.mark.parametrize("argv, message", [
    (["identify", "missing.npz"], "no such file"),
    (["identify", "{record}", "--library", "quartic"], "invalid choice"),
    (["identify", "{record}", "--add", "magic"], "invalid choice"),
    (["identify", "{record}", "--mode", "9"], "outside"),
    (["identify", "{record}", "--modes", "2"], "must include"),
    (["identify", "{record}", "--out", "{record}"], "input"),
    (["identify", "{record}", "--modes", "1,2", "--measure-edge", "0"], "must be positive"),
    (["identify", "{record}", "--modes", "1,2", "--measure-edge", "nan"], "must be positive"),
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


def _unstable_record():
    """Softening cubic mode (k p - 0.3 k p^3 / m^2) whose velocities were recorded with the wrong
    sign: the data fit exactly with a negative damping, whose simulation grows out of the
    softening well and runs away."""
    fs, omega, mass = 256.0, 2 * np.pi * 5.0, 1.0
    k, c = mass * omega**2, 2 * 0.03 * omega * mass
    t = np.arange(0.0, 12.0, 1 / fs)
    force = burst_sine(t, 5.0, 20.0, 1.0, 3.0, 3.5)[:, None]
    response = simulate_modal([mass], [c], [k], encode([parse_term("p1^3")]),
                              np.array([[-0.3 * k]]), force, 1 / fs, substeps=8)
    return ModalRecord(t=t, force=force, accel=response.a, mass=np.array([mass]), mode=1,
                       disp=response.p, vel=-response.v)


def _finite_numbers(value):
    """Every number in a parsed JSON value, walking dicts and lists."""
    if isinstance(value, dict):
        return [x for item in value.values() for x in _finite_numbers(item)]
    if isinstance(value, list):
        return [x for item in value for x in _finite_numbers(item)]
    return [value] if isinstance(value, int | float) and not isinstance(value, bool) else []


def _strict_json(text):
    def refuse(constant):
        raise AssertionError(f"{constant} in the JSON")

    return json.loads(text, parse_constant=refuse)


def test_diverging_model_reports_time_amplitude_terms_and_no_nan(tmp_path, capsys):
    path = tmp_path / "unstable.npz"
    write_modal(path, _unstable_record())
    out = tmp_path / "model.json"
    assert main(["identify", str(path), "--modes", "1", "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    printed = _strict_json(captured.out)
    printed["search"].pop("seconds")
    assert _strict_json(out.read_text()) == printed
    assert printed["c"] < 0 and printed["terms"]["p1^3"] < 0
    validation = printed["validation"]
    assert validation["nmse_simulation"] is None
    unstable = validation["unstable"]
    assert set(unstable) == {"time", "amplitude", "terms"}
    assert unstable["terms"] == ["p1^3"]
    assert 1.0 < unstable["time"] < 12.0  # once the burst (from 1 s) has pushed it out
    escape = 1.0 / np.sqrt(0.3)  # the softening well's edge, m: k p - 0.3 k p^3 turns over
    assert unstable["amplitude"] > escape > max(map(abs, printed["validity"]["p1"]))
    assert all(np.isfinite(x) for x in _finite_numbers(printed))


def _run_identify(path, seed):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    done = subprocess.run([sys.executable, "-m", "nlrdm.cli", "identify", str(path), "--modes",
                           "1,2", "--seed", str(seed), "--json"], capture_output=True, text=True,
                          env=env, timeout=300, check=True)
    printed = json.loads(done.stdout)
    printed["search"].pop("seconds")
    return printed, done.stdout


def test_same_command_and_seed_give_the_same_bits_in_separate_processes(modal_record):
    (first, text), (again, _) = _run_identify(modal_record, 7), _run_identify(modal_record, 7)
    assert first == again  # floats parsed from repr(): equal means equal to the last bit
    assert '"seconds"' in text
    other, _ = _run_identify(modal_record, 8)
    assert other["validation"] != first["validation"]


def test_identify_window_fits_only_the_given_times_and_saves_them(modal_record, capsys):
    record = read_record(modal_record)
    t0, t1 = float(record.t[record.t.size // 8]), float(record.t[record.t.size // 2])
    assert main(["identify", str(modal_record), "--modes", "1,2", "--window", str(t0), str(t1),
                 "--json"]) == 0
    captured = capsys.readouterr()
    printed = json.loads(captured.out)
    assert (printed["start"], printed["stop"]) == (t0, t1)
    inside = np.count_nonzero((record.t >= t0) & (record.t <= t1))
    assert printed["records"][0]["samples"] == inside
    assert "has not decayed" not in captured.err
