"""Every bad input of issue 8, given to the command line as a user would.

Each refusal: exit status 2, exactly one line on standard error starting ``nlrdm: error:``,
nothing on standard output, no output file, the inputs untouched. A real subprocess shows that
no traceback reaches the user.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nlrdm.cli import main
from nlrdm.io.write import write_json
from tests.test_identify import MASS, _record

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def good():
    """Arrays of a two-mode modal record (integrated accelerations, 0.5 % noise), 20 s at 1 kHz."""
    record = _record(with_states=False, noise=0.005)
    return {"t": record.t, "force": record.force, "accel": record.accel, "mass": record.mass,
            "mode": np.int64(1)}


@pytest.fixture(scope="module")
def files(good, tmp_path_factory):
    """Bad and good input files, keyed by what is wrong with them."""
    folder = tmp_path_factory.mktemp("inputs")

    def npz(name, **changes):
        arrays = {key: value for key, value in {**good, **changes}.items() if value is not None}
        np.savez(folder / f"{name}.npz", **arrays)
        return folder / f"{name}.npz"

    t, force, accel = good["t"], good["force"], good["accel"]
    n = t.size
    paths = {"good": npz("good"), "empty": folder / "empty.npz", "text": folder / "text.npz",
             "no_keys": npz("no_keys", force=None, accel=None, mass=None, mode=None, x=t)}
    paths["empty"].write_bytes(b"")
    paths["text"].write_text("this is not a record\n")
    paths["missing_key"] = npz("missing_key", accel=None)
    paths["nan"] = npz("nan", accel=np.where(np.arange(n)[:, None] == 100, np.nan, accel))
    paths["inf"] = npz("inf", force=np.where(np.arange(n)[:, None] == 7, np.inf, force))
    paths["uneven"] = npz("uneven", t=np.where(np.arange(n) == 500, t + 0.3 * (t[1] - t[0]), t))
    paths["backwards"] = npz("backwards", t=t[np.r_[0:600, 601, 600, 602:n]])
    paths["short_accel"] = npz("short_accel", accel=accel[:-1])
    paths["mass_length"] = npz("mass_length", mass=np.r_[MASS, 3.0])
    paths["too_short"] = npz("too_short", t=t[:256], force=force[:256], accel=accel[:256])
    paths["zero_force"] = npz("zero_force", force=np.zeros_like(force))
    paths["constant_force"] = npz("constant_force", force=np.ones_like(force))
    paths["zero_mass"] = npz("zero_mass", mass=np.array([0.0, MASS[1]]))
    paths["negative_mass"] = npz("negative_mass", mass=np.array([MASS[0], -1.0]))
    paths["mode_range"] = npz("mode_range", mode=np.int64(3))
    paths["collinear"] = npz("collinear", accel=np.column_stack([accel[:, 0], 0.5 * accel[:, 0]]))
    paths["dead_mode"] = npz("dead_mode", accel=np.column_stack([accel[:, 0], 0.0 * t]))
    paths["ringing"] = npz("ringing", t=t[:5600], force=force[:5600], accel=accel[:5600])
    paths.update(_physical_files(folder, good))
    paths["not_json"] = folder / "not_json.json"
    paths["not_json"].write_text("{ not json")
    return paths


def _modal_model(mass=MASS) -> dict:
    """A modal model whose shapes are the identity: physical = modal coordinates."""
    eye = np.eye(2)
    return {"modes": [{"frequency_hz": f, "damping_ratio": 0.005, "modal_mass": m,
                       "shape": eye[:, r].tolist(), "shape_at_shakers": eye[:, r].tolist(),
                       "appropriation": eye[:, r].tolist(), "nonlinear": True}
                      for r, (f, m) in enumerate(zip((14.45, 17.42), mass))]}


def _physical_files(folder: Path, good: dict) -> dict[str, Path]:
    paths = {"physical": folder / "physical.npz", "modal_json": folder / "modal.json",
             "bad_mass_json": folder / "bad_mass.json", "not_modal_json": folder / "equation.json"}
    np.savez(paths["physical"], t=good["t"], force=good["force"], accel=good["accel"],
             shaker_sensor=np.array([0, 1]))
    paths["physical_silent"] = folder / "physical_silent.npz"
    np.savez(paths["physical_silent"], t=good["t"], force=np.zeros_like(good["force"]),
             accel=good["accel"], shaker_sensor=np.array([0, 1]))
    write_json(paths["modal_json"], _modal_model())
    write_json(paths["bad_mass_json"], _modal_model(mass=(-2.0, 2.36)))
    write_json(paths["not_modal_json"], {"mode": 1, "mass": 2.0, "c": 1.0, "k": 1.0e4,
                                         "terms": {}})
    return paths


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir()) if path.is_file()}


def _refused(argv: list[str], capsys, message: str, inputs: Path, out_dir: Path) -> str:
    """Run, and check the refusal contract; returns the error line."""
    before = _snapshot(inputs)
    status = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2, captured.err
    assert captured.out == ""
    assert len(lines) == 1 and lines[0].startswith("nlrdm: error:"), captured.err
    assert message.lower() in lines[0].lower(), lines[0]
    assert _snapshot(inputs) == before
    assert list(out_dir.iterdir()) == []
    return lines[0]


IDENTIFY_CASES = [
    ("missing", "no such file"),
    ("empty", "empty file"),
    ("text", "not an .npz archive"),
    ("no_keys", "unexpected key 'x'"),
    ("missing_key", "missing key 'accel'"),
    ("nan", "'accel' is nan at index (100, 0)"),
    ("inf", "'force' is inf at index (7, 0)"),
    ("uneven", "'t' is not uniform"),
    ("backwards", "'t' is not increasing at sample 601"),
    ("short_accel", "'accel' has 20479 samples, 't' has 20480"),
    ("mass_length", "'mass' has 3 values, 'force' has 2 modes"),
    ("too_short", "too short for the band"),
    ("zero_force", "'force' of the appropriated mode 1 is zero or constant"),
    ("constant_force", "'force' of the appropriated mode 1 is zero or constant"),
    ("zero_mass", "'mass' of mode 1 is 0.0, must be > 0"),
    ("negative_mass", "'mass' of mode 2 is -1.0, must be > 0"),
    ("mode_range", "'mode' 3 is outside 1..2"),
]


@pytest.mark.parametrize("case, message", IDENTIFY_CASES, ids=[c for c, _ in IDENTIFY_CASES])
def test_bad_record_refused_in_one_line_exit_2_nothing_written(case, message, files, capsys,
                                                               tmp_path):
    path = files.get(case, files["good"].parent / f"{case}.npz")
    out = tmp_path / "model.json"
    line = _refused(["identify", str(path), "--modes", "1,2", "--out", str(out), "--json"], capsys,
                    message, files["good"].parent, tmp_path)
    assert str(path) in line


OPTION_CASES = [
    (["--mode", "9"], "mode 9 is outside the record's modes 1..2"),
    (["--mode", "0"], "mode 0 is outside"),
    (["--modes", "1,5"], "retained mode 5 is outside the record's modes 1..2"),
    (["--modes", "2"], "must include the appropriated mode 1"),
    (["--library", "quartic"], "argument --library: invalid choice: 'quartic'"),
    (["--add", "magic"], "argument --add: invalid choice: 'magic'"),
    (["--seed", "one"], "argument --seed: not a seed (an integer >= 0): 'one'"),
    (["--seed", "-1"], "argument --seed: not a seed"),
    (["--band", "0", "100"], "must satisfy 0 < low < high"),
    (["--band", "5", "900"], "<= 512 hz (nyquist)"),
    (["--band", "0.2", "60"], "too short for the band from 0.2 hz"),
]


@pytest.mark.parametrize("options, message", OPTION_CASES, ids=[" ".join(o) for o, _ in OPTION_CASES])
def test_bad_option_refused_in_one_line_exit_2_nothing_written(options, message, files, capsys,
                                                               tmp_path):
    argv = ["identify", str(files["good"]), "--out", str(tmp_path / "model.json"), "--json"]
    _refused(argv + options, capsys, message, files["good"].parent, tmp_path)


def test_collinear_library_refused_naming_the_collinear_terms(files, capsys, tmp_path):
    """Mode 2 moves exactly as half of mode 1: the four cubic monomials span one direction."""
    line = _refused(["identify", str(files["collinear"]), "--modes", "1,2", "--out",
                     str(tmp_path / "m.json")], capsys, "rank deficient", files["good"].parent,
                    tmp_path)
    collinear = line.split(":")[-1].replace(" ", "").split(",")
    assert collinear == ["p1^3", "p1^2*p2", "p1*p2^2", "p2^3"]


def test_library_of_a_dead_mode_refused_naming_the_zero_terms(files, capsys, tmp_path):
    line = _refused(["identify", str(files["dead_mode"]), "--modes", "1,2", "--json"], capsys,
                    "identically zero", files["good"].parent, tmp_path)
    assert line.endswith("p1^2*p2, p1*p2^2, p2^3")


def test_output_that_is_an_input_or_in_a_missing_folder_is_refused(files, capsys, tmp_path):
    good = str(files["good"])
    _refused(["identify", good, "--out", good], capsys, "is the input", files["good"].parent,
             tmp_path)
    _refused(["identify", good, "--modes", "1,2", "--out", str(tmp_path / "no" / "m.json")],
             capsys, "does not exist", files["good"].parent, tmp_path)


PHYSICAL_CASES = [
    ([], "is a physical record: give the modal model with --modal"),
    (["--modal", "{modal_json}"], "say which mode was appropriated with --mode"),
    (["--modal", "{missing}", "--mode", "1"], "no such file"),
    (["--modal", "{not_json}", "--mode", "1"], "not a json file"),
    (["--modal", "{not_modal_json}", "--mode", "1"], "modal model json is malformed: 'modes'"),
    (["--modal", "{bad_mass_json}", "--mode", "1"],
     "bad_mass.json: modal model: 'modal_mass' of mode 1 is -2.0"),
    (["--modal", "{modal_json}", "--mode", "3"], "mode 3 is outside the modal model's modes"),
]


@pytest.mark.parametrize("options, message", PHYSICAL_CASES, ids=[m for _, m in PHYSICAL_CASES])
def test_physical_record_and_bad_modal_model_refused(options, message, files, capsys, tmp_path):
    names = {key: str(path) for key, path in files.items()} | {
        "missing": str(tmp_path.parent / "missing.json")}
    argv = ["identify", str(files["physical"]), *[o.format(**names) for o in options],
            "--out", str(tmp_path / "m.json"), "--json"]
    _refused(argv, capsys, message, files["good"].parent, tmp_path)


def test_physical_record_with_its_modal_model_is_identified(files, capsys):
    """Control for the cases above: identity shapes make the physical record the modal one."""
    assert main(["identify", str(files["physical"]), "--modal", str(files["modal_json"]),
                 "--mode", "1", "--modes", "1,2", "--json"]) == 0
    assert "p1^3" in json.loads(capsys.readouterr().out)["terms"]


MODAL_CASES = [
    (["{missing}"], "no such file"),
    (["{good}"], "is a modal record, expected a physical one"),
    (["{text}"], "not an .npz archive"),
    (["{physical_silent}"], "'force' is zero or constant on every shaker"),
]


@pytest.mark.parametrize("argv, message", MODAL_CASES, ids=[m for _, m in MODAL_CASES])
def test_modal_command_refuses_bad_records(argv, message, files, capsys, tmp_path):
    names = {key: str(path) for key, path in files.items()} | {
        "missing": str(tmp_path.parent / "missing.npz")}
    argv = ["modal", *[a.format(**names) for a in argv], "--out", str(tmp_path / "modal.json")]
    _refused(argv, capsys, message, files["good"].parent, tmp_path)


@pytest.fixture(scope="module")
def model_json(files, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "model.json"
    assert main(["identify", str(files["good"]), "--modes", "1,2", "--out", str(path)]) == 0
    return path


DIAGNOSE_CASES = [
    (["{good}", "--model", "{missing}"], "no such file"),
    (["{good}", "--model", "{not_json}"], "not a json file"),
    (["{good}", "--model", "{modal_json}"], "modal equation lacks the key 'mode'"),
    (["{physical}", "--model", "{model}"], "give the modal model with --modal"),
    (["{missing_key}", "--model", "{model}"], "missing key 'accel'"),
    (["{good}", "--model", "{model}", "--plots", "{good}"], "is the input"),
]


@pytest.mark.parametrize("argv, message", DIAGNOSE_CASES, ids=[m for _, m in DIAGNOSE_CASES])
def test_diagnose_command_refuses_bad_inputs(argv, message, files, model_json, capsys, tmp_path):
    names = {key: str(path) for key, path in files.items()} | {
        "missing": str(tmp_path.parent / "missing.json"), "model": str(model_json)}
    before = model_json.read_bytes()
    _refused(["diagnose", *[a.format(**names) for a in argv], "--json"], capsys, message,
             files["good"].parent, tmp_path)
    assert model_json.read_bytes() == before


MODEL_CHANGES = [
    ({"seed": -1}, "'seed' -1 is not an integer >= 0"),
    ({"band_hz": [5.0]}, "'band_hz' [5.0] is not two frequencies (hz)"),
    ({"band_hz": [5.0, 900.0]}, "<= 512 hz (nyquist)"),
    ({"modes": [1, 4]}, "'modes' 4 is outside the record's modes 1..2"),
    ({"terms": {"p1^3": None}}, "malformed value"),
    ({"library": ["p1^3", 7]}, "the term 7 is not a term name"),
    ({"library": ["p1^3", "q1"]}, "q1"),
    ({"mass": -2.0}, "modal mass must be positive"),
]


@pytest.mark.parametrize("change, message", MODEL_CHANGES, ids=[m for _, m in MODEL_CHANGES])
def test_diagnose_refuses_a_model_file_with_a_bad_value(change, message, files, model_json,
                                                        capsys, tmp_path_factory):
    folder = tmp_path_factory.mktemp("bad_model")
    bad = folder / "model.json"
    bad.write_text(json.dumps({**json.loads(model_json.read_text()), **change}))
    out_dir = tmp_path_factory.mktemp("plots")
    _refused(["diagnose", str(files["good"]), "--model", str(bad), "--plots", str(out_dir / "p"),
              "--json"], capsys, message, folder, out_dir)


def test_response_not_decayed_warns_once_and_still_identifies(files, capsys, tmp_path):
    """The record stops 0.5 s after the burst: the mode still rings (integration leaks)."""
    out = tmp_path / "model.json"
    assert main(["identify", str(files["ringing"]), "--modes", "1,2", "--out", str(out),
                 "--json"]) == 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nlrdm: warning:")
    assert "has not decayed" in lines[0] and "integration leaks" in lines[0]
    printed = json.loads(captured.out)
    printed["search"].pop("seconds")
    assert printed == json.loads(out.read_text())


def _run(*argv: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "nlrdm.cli", *argv], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=120, check=False)


def test_real_process_shows_one_line_and_no_traceback(files, tmp_path):
    for argv in (["identify", str(files["nan"]), "--json"],
                 ["identify", str(files["good"]), "--library", "quartic"],
                 ["modal", str(tmp_path / "missing.npz")]):
        done = _run(*argv)
        assert done.returncode == 2
        assert done.stdout == ""
        assert "Traceback" not in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
        assert done.stderr.startswith("nlrdm: error:")


def test_console_script_refuses_a_missing_file(tmp_path):
    script = Path(sys.executable).parent / "nlrdm"
    assert script.exists(), "the nlrdm console script is missing: `make test` installs it (pip install -e .)"
    done = subprocess.run([str(script), "identify", str(tmp_path / "missing.npz")],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [f"nlrdm: error: {tmp_path / 'missing.npz'}: "
                                                "no such file"]


_NATIVE = """
import ctypes, sys
import numpy as np
from nlrdm.cli import OneLineParser, run_command

def noisy(args):
    ctypes.CDLL(None).printf(b"** On entry to DLASCL parameter number  4 had an illegal value\\n")
    return "the result"

def overflowing(args):
    return str(np.float64(1e300) * np.float64(1e300))

parser = OneLineParser(prog="x")
commands = parser.add_subparsers(dest="command", parser_class=OneLineParser)
for name in ("noisy", "overflowing"):
    commands.add_parser(name)
sys.exit(run_command("x", parser, {"noisy": noisy, "overflowing": overflowing}, sys.argv[1:]))
"""


@pytest.mark.parametrize("command, status, stdout", [("noisy", 0, "the result\n"),
                                                     ("overflowing", 2, "")])
def test_native_prints_and_overflows_never_reach_standard_output(command, status, stdout):
    """What LAPACK prints on file descriptor 1 is dropped; an overflow is one refusal line."""
    done = subprocess.run([sys.executable, "-c", _NATIVE, command], capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120,
                          check=False)
    assert (done.returncode, done.stdout) == (status, stdout)
    if status:
        assert done.stderr.splitlines() == ["x: error: the input: the arithmetic failed (overflow "
                                            "encountered in scalar multiply): the values' magnitudes"
                                            " or their degeneracy leave no meaningful result"]


# ---------------------------------------------------------------------------- contradictions


@pytest.fixture(scope="module")
def chain_records(tmp_path_factory):
    """Four burst-random records of the five-DOF chain (512 Hz), and one with a dead sensor."""
    from tests.mdof_fixture import burst_records, chain

    folder = tmp_path_factory.mktemp("chain")
    paths = []
    for k, record in enumerate(burst_records(chain(), n_records=4)):
        accel = record.accel.copy()
        if k == 2:
            np.savez(folder / "dead.npz", t=record.t, force=record.force,
                     accel=np.where(np.arange(accel.shape[1]) == 3, 0.0, accel),
                     shaker_sensor=record.shaker_sensor)
        np.savez(folder / f"r{k}.npz", t=record.t, force=record.force, accel=accel,
                 shaker_sensor=record.shaker_sensor)
        paths.append(str(folder / f"r{k}.npz"))
    return paths, str(folder / "dead.npz")


def test_modal_refuses_a_band_above_nyquist_a_record_twice_and_a_dead_sensor(chain_records, capsys,
                                                                              tmp_path):
    paths, dead = chain_records
    inputs = Path(paths[0]).parent
    _refused(["modal", *paths[:2], "--band", "5", "1000", "--json"], capsys,
             f"{paths[0]}: band 5-1000 Hz must satisfy 0 < low < high <= 256 Hz", inputs, tmp_path)
    _refused(["modal", paths[0], paths[1], paths[0], "--json"], capsys,
             f"{paths[0]}: the same record as {paths[0]}", inputs, tmp_path)
    _refused(["modal", paths[0], paths[1], dead, paths[3], "--json"], capsys,
             f"{dead}: sensor accel[:, 3] is dead", inputs, tmp_path)


@pytest.mark.parametrize("change, message", [({"mode": 2, "mass": 2.36}, "a model of mode 2"),
                                             ({"mass": 3.0}, "modal mass 3 kg of mode 1")])
def test_diagnose_refuses_a_model_contradicting_its_record(change, message, files, model_json,
                                                           capsys, tmp_path_factory):
    folder = tmp_path_factory.mktemp("contradicting")
    bad = folder / "model.json"
    bad.write_text(json.dumps({**json.loads(model_json.read_text()), **change}))
    line = _refused(["diagnose", str(files["good"]), "--model", str(bad), "--json"], capsys,
                    message, folder, tmp_path_factory.mktemp("nothing"))
    assert str(files["good"]) in line


def test_csv_metadata_given_twice_is_refused(files, capsys, tmp_path):
    from nlrdm.io.write import write_modal
    from nlrdm.records import ModalRecord

    good = {key: value for key, value in np.load(files["good"]).items()}
    folder = tmp_path / "in"
    folder.mkdir()
    write_modal(folder / "r.csv", ModalRecord(**good))
    lines = (folder / "r.csv").read_text().splitlines()
    (folder / "r.csv").write_text("\n".join([*lines[:2], "# mode: 2", *lines[2:]]) + "\n")
    out = tmp_path / "out"
    out.mkdir()
    _refused(["identify", str(folder / "r.csv"), "--json"], capsys, "metadata 'mode' is given twice",
             folder, out)


# ---------------------------------------------------------------------------- outputs


def test_an_output_that_is_not_a_regular_file_is_never_replaced(files, capsys, tmp_path):
    target = tmp_path / "target.json"
    target.write_text("keep me")
    (tmp_path / "link.json").symlink_to(target)
    (tmp_path / "folder.json").mkdir()
    for out, kind in ((tmp_path / "link.json", "a symbolic link"), ("/dev/null", "a character device"),
                      (tmp_path / "folder.json", "a directory")):
        before = _snapshot(tmp_path)
        status = main(["identify", str(files["good"]), "--modes", "1,2", "--out", str(out)])
        lines = capsys.readouterr().err.strip().splitlines()
        assert status == 2 and lines == [f"nlrdm: error: {out}: exists and is {kind}: refusing to "
                                         "replace it"]
        assert _snapshot(tmp_path) == before and target.read_text() == "keep me"


def test_diagnose_figures_never_overwrite_an_input_and_land_as_a_set(files, model_json, capsys,
                                                                      tmp_path, monkeypatch):
    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "response.png").write_bytes(model_json.read_bytes())
    _refused(["diagnose", str(files["good"]), "--model", str(figs / "response.png"), "--plots",
              str(figs), "--json"], capsys, "is the input", figs, _empty(tmp_path))
    from nlrdm.plotting import diagnosis as plotting

    def fail(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plotting, "profiles_figure", fail)  # the third of the figures
    out = tmp_path / "new"
    status = main(["diagnose", str(files["good"]), "--model", str(model_json), "--plots", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and lines == [f"nlrdm: error: {out}: cannot write (No space left on device)"]
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["empty", "figs"]


def _empty(tmp_path: Path) -> Path:
    folder = tmp_path / "empty"
    folder.mkdir(exist_ok=True)
    return folder
