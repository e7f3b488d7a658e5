"""Readers and writers of every format, the checks a file's content meets, atomic outputs."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
import pyuff
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from nlrdm import io
from nlrdm.errors import MissingDependencyError, NlrdmError, OptionError, RecordError

FS = 1024.0
N = 256


def _burst(rng: np.random.Generator, n_channels: int, n: int = N) -> np.ndarray:
    t = np.arange(n) / FS
    return rng.normal(size=(n, n_channels)) * np.exp(-40.0 * t)[:, None]


def physical(n: int = N, seed: int = 0) -> io.PhysicalRecord:
    rng = np.random.default_rng(seed)
    return io.PhysicalRecord(np.arange(n) / FS, _burst(rng, 2, n), _burst(rng, 4, n),
                             np.array([0, 3]))


def modal(n: int = N, seed: int = 1, with_states: bool = True) -> io.ModalRecord:
    rng = np.random.default_rng(seed)
    states = {"disp": _burst(rng, 3, n), "vel": _burst(rng, 3, n)} if with_states else {}
    return io.ModalRecord(np.arange(n) / FS, _burst(rng, 3, n), _burst(rng, 3, n),
                          np.array([1.0, 2.5, 0.5]), 2, **states)


def _arrays(record: io.PhysicalRecord | io.ModalRecord) -> dict[str, np.ndarray]:
    keys = ("t", "force", "accel", "shaker_sensor", "mass", "mode", "disp", "vel")
    return {key: np.asarray(getattr(record, key)) for key in keys
            if getattr(record, key, None) is not None}


def _save_npz(path: Path, **arrays: object) -> Path:
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


# ---------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("suffix", [".npz", ".csv", ".txt"])
def test_physical_round_trip_is_exact(tmp_path, suffix):
    record = physical()
    path = tmp_path / f"rec{suffix}"
    io.write_physical(path, record)
    back = io.read_record(path)
    assert isinstance(back, io.PhysicalRecord) and io.kind_of(path) == "physical"
    for key, value in _arrays(record).items():
        assert_array_equal(getattr(back, key), value)


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
@pytest.mark.parametrize("with_states", [True, False])
def test_modal_round_trip_is_exact(tmp_path, suffix, with_states):
    record = modal(with_states=with_states)
    path = tmp_path / f"modal{suffix}"
    io.write_record(path, record)
    back = io.read_record(path)
    assert isinstance(back, io.ModalRecord) and io.kind_of(path) == "modal"
    assert back.mode == record.mode
    for key, value in _arrays(record).items():
        assert_array_equal(getattr(back, key), value)
    assert (back.disp is None) == (not with_states)


@pytest.mark.parametrize("suffix", [".uff", ".unv"])
def test_physical_uff_round_trip_to_the_format_digits(tmp_path, suffix):
    record = physical()
    path = tmp_path / f"rec{suffix}"
    io.write_physical(path, record)
    back = io.read_physical(path)
    # data keep 12 significant digits (E20.12), the time step 6 (E13.5)
    assert_allclose(back.force, record.force, rtol=1e-10, atol=1e-12)
    assert_allclose(back.accel, record.accel, rtol=1e-10, atol=1e-12)
    assert_allclose(back.t, record.t, rtol=0, atol=5e-6 * record.t[-1])
    assert_array_equal(back.shaker_sensor, record.shaker_sensor)


def test_uff_without_pyuff_names_the_extra_to_install(tmp_path, monkeypatch):
    path = tmp_path / "rec.uff"
    io.write_physical(path, physical())
    monkeypatch.setitem(sys.modules, "pyuff", None)  # import pyuff now raises ImportError
    with pytest.raises(MissingDependencyError, match=r"reading UFF files needs pyuff: "
                                                     r"pip install 'nlrdm\[uff\]'"):
        io.read_physical(path)
    with pytest.raises(MissingDependencyError, match=r"writing UFF files needs pyuff"):
        io.write_physical(tmp_path / "other.uff", physical())
    assert not (tmp_path / "other.uff").exists()


def test_npz_holds_exactly_the_design_keys(tmp_path):
    io.write_physical(tmp_path / "p.npz", physical())
    io.write_modal(tmp_path / "m.npz", modal(with_states=False))
    assert sorted(np.load(tmp_path / "p.npz").files) == sorted(io.PHYSICAL_KEYS)
    with np.load(tmp_path / "m.npz") as data:
        assert sorted(data.files) == sorted(io.MODAL_KEYS)
        assert data["mode"].shape == () and data["mode"].dtype.kind == "i"


# ---------------------------------------------------------------------------- CSV conventions


def test_csv_aliases_any_order_semicolons_and_options(tmp_path):
    t = np.arange(N) / FS
    rng = np.random.default_rng(3)
    f, a = _burst(rng, 1, N), _burst(rng, 2, N)
    lines = ["# written by hand", "T;a2;F1;A1"] + [
        f"{t[k]};{a[k, 1]:.17g};{f[k, 0]:.17g};{a[k, 0]:.17g}" for k in range(N)]
    path = tmp_path / "hand.csv"
    path.write_text("\n".join(lines) + "\n")
    record = io.read_physical(path, shaker_sensor=[1])
    assert_array_equal(record.accel, a)
    assert_array_equal(record.force, f)
    assert_array_equal(record.shaker_sensor, [1])
    with pytest.raises(RecordError, match="missing key 'shaker_sensor'"):
        io.read_physical(path)


def test_bare_csv_with_mass_and_mode_options_reads_as_modal(tmp_path):
    record = modal(with_states=False)
    path = tmp_path / "bare.csv"
    rows = np.column_stack([record.t, record.force, record.accel])
    header = "t,f1,f2,f3,a1,a2,a3"
    np.savetxt(path, rows, delimiter=",", header=header, comments="", fmt="%.17g")
    back = io.read_record(path, mass=[1.0, 2.5, 0.5], mode=2)
    assert isinstance(back, io.ModalRecord)
    assert isinstance(io.read_record(path, kind="physical", shaker_sensor=[0, 1, 2]), io.PhysicalRecord)
    assert_array_equal(back.accel, record.accel)
    with pytest.raises(RecordError, match="missing key 'mass'"):
        io.read_modal(path, mode=2)


def test_csv_six_digit_time_stamps_are_put_on_the_uniform_grid(tmp_path):
    record = physical()
    path = tmp_path / "coarse.csv"
    rows = [f"{t:.6g},{f0:.17g},{f1:.17g},{a0:.17g},{a1:.17g},{a2:.17g},{a3:.17g}"
            for t, (f0, f1), (a0, a1, a2, a3) in zip(record.t, record.force, record.accel,
                                                    strict=True)]
    path.write_text("# shaker_sensor: 0, 3\nt,force1,force2,accel1,accel2,accel3,accel4\n"
                    + "\n".join(rows))
    back = io.read_physical(path)
    # stamps rounded to 6 digits (half a unit: 5e-7 s below 1 s); the fitted grid is closer
    assert_allclose(back.t, record.t, rtol=0, atol=5e-7)
    assert np.ptp(np.diff(back.t)) <= 1e-15


def _as_binary_58b(ascii_uff: bytes, values: list[np.ndarray]) -> bytes:
    """The binary 58b form of ASCII datasets 58 (pyuff's own 58b writer is broken in 2.5)."""
    blocks, out = ascii_uff.split(b"    -1\n    58"), b""
    for block, data in zip(blocks[1:], values, strict=True):
        header = block.split(b"\n")[1:12]
        raw = np.asarray(data, dtype="<f8").tobytes()
        out += (b"    -1\n" + b"    58b     1     2          11%12d     0     0           0"
                b"           0\n" % len(raw) + b"\n".join(header) + b"\n" + raw + b"    -1\n")
    return out


@pytest.mark.parametrize("binary", [False, True])
def test_uff_from_a_test_system_collocates_by_node_and_axis(tmp_path, binary):
    """Channels in any order, a sensor mounted along -Z, a reaction-force type, a tachometer;
    ASCII 58 and binary 58b."""
    t = np.arange(N) / 1000.0  # dt exactly representable in E13.5
    rng = np.random.default_rng(4)
    force, accel = _burst(rng, 1, N)[:, 0], _burst(rng, 3, N)

    def channel(data, node, direction, kind):
        return {"type": 58, "func_type": 1, "rsp_node": node, "rsp_dir": direction,
                "ref_node": 0, "ref_dir": 0, "x": t, "data": data, "abscissa_spacing": 1,
                "abscissa_spec_data_type": 17, "ordinate_spec_data_type": kind,
                "orddenom_spec_data_type": 0}

    sets = [channel(accel[:, 0], 10, 3, 12), channel(accel[:, 1], 20, -3, 12),
            channel(np.ones(N), 99, 0, 0), channel(force, 20, 3, 9),
            channel(accel[:, 2], 30, 3, 12)]
    path = tmp_path / "lab.uff"
    pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
    if binary:
        path.write_bytes(_as_binary_58b(path.read_bytes(), [d["data"] for d in sets]))
    record = io.read_physical(path)
    assert_array_equal(record.shaker_sensor, [1])
    assert_allclose(record.accel[:, 1], -accel[:, 1], rtol=1e-10, atol=1e-14)
    assert_allclose(record.force[:, 0], force, rtol=1e-10, atol=1e-14)
    if binary:
        assert_array_equal(record.force[:, 0], force)
    assert_allclose(record.t, t, rtol=0, atol=1e-12)


def test_uff_uneven_abscissa_is_put_on_the_uniform_grid(tmp_path):
    t = 10.0 + np.arange(N) / FS  # stamps of 6 significant digits: jitter of 5 % of dt
    rng = np.random.default_rng(5)
    sets = [{"type": 58, "func_type": 1, "rsp_node": node, "rsp_dir": 1, "ref_node": 0,
             "ref_dir": 0, "x": t, "data": data, "abscissa_spacing": 0,
             "ordinate_spec_data_type": kind, "orddenom_spec_data_type": 0}
            for node, data, kind in ((1, _burst(rng, 1)[:, 0], 13), (1, _burst(rng, 1)[:, 0], 12))]
    path = tmp_path / "uneven.uff"
    pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
    record = io.read_physical(path)
    assert_allclose(record.t, t, rtol=0, atol=1e-5)
    assert np.ptp(np.diff(record.t)) <= 1e-9


# ---------------------------------------------------------------------------- bad input

GOOD_P = _arrays(physical())
GOOD_M = _arrays(modal(with_states=False))


def _with(base: dict, **changes: object) -> dict:
    out = dict(base)
    for key, value in changes.items():
        if value is None:
            del out[key]
        else:
            out[key] = value
    return out


def _t_bad_step() -> np.ndarray:
    t = np.arange(N) / FS
    t[40] += 0.01 / FS
    return t


def _t_backwards() -> np.ndarray:
    t = np.arange(N) / FS
    t[17] = t[16]
    return t


BAD_NPZ = {
    "missing key": (_with(GOOD_P, accel=None), "missing key 'accel'"),
    "unexpected key": (_with(GOOD_P, fs=np.float64(FS)), "unexpected key 'fs'"),
    "neither kind": (_with(GOOD_P, shaker_sensor=None), "neither a physical"),
    "complex": (_with(GOOD_P, accel=GOOD_P["accel"] + 0j), "'accel' has dtype complex128"),
    "strings": (_with(GOOD_P, force=np.full((N, 2), "x")), "'force' has dtype <U1"),
    "bool": (_with(GOOD_P, force=np.ones((N, 2), bool)), "'force' has dtype bool"),
    "nan": (_with(GOOD_P, accel=np.where(np.arange(N)[:, None] == 9, np.nan, GOOD_P["accel"])),
            r"'accel' is nan at index \(9, 0\)"),
    "inf": (_with(GOOD_P, force=np.full((N, 2), np.inf)), "'force' is inf"),
    "t 2-D": (_with(GOOD_P, t=GOOD_P["t"][:, None]), r"'t' must be 1-D"),
    "t backwards": (_with(GOOD_P, t=_t_backwards()), "'t' is not increasing at sample 17"),
    "t not uniform": (_with(GOOD_P, t=_t_bad_step()), "'t' is not uniform: step 40"),
    "lengths": (_with(GOOD_P, accel=GOOD_P["accel"][:-1]), "'accel' has 255 samples, 't' has 256"),
    "force 1-D": (_with(GOOD_P, force=GOOD_P["force"][:, 0]), r"'force' must be 2-D \(N, n_sh"),
    "too short": ({**{k: v[:10] for k, v in GOOD_P.items() if k != "shaker_sensor"},
                   "shaker_sensor": GOOD_P["shaker_sensor"]}, "'t' has 10 samples, at least 32"),
    "zero force": (_with(GOOD_P, force=np.zeros((N, 2))), "'force' is zero or constant"),
    "constant force": (_with(GOOD_P, force=np.full((N, 2), 3.0)), "zero or constant"),
    "zero accel": (_with(GOOD_P, accel=np.zeros((N, 4))), "'accel' is zero or constant on every"),
    "sensor out of range": (_with(GOOD_P, shaker_sensor=np.array([0, 4])),
                            "'shaker_sensor' 4 is not a sensor index in 0..3"),
    "sensor negative": (_with(GOOD_P, shaker_sensor=np.array([-1, 2])), "'shaker_sensor' -1"),
    "sensor twice": (_with(GOOD_P, shaker_sensor=np.array([2, 2])), "names a sensor twice"),
    "sensor count": (_with(GOOD_P, shaker_sensor=np.array([0])), "'force' has 2 shakers"),
    "sensor float": (_with(GOOD_P, shaker_sensor=np.array([0.0, 3.0])), "expected integers"),
    "mass zero": (_with(GOOD_M, mass=np.array([1.0, 0.0, 1.0])), "'mass' of mode 2 is 0.0"),
    "mass negative": (_with(GOOD_M, mass=np.array([1.0, 1.0, -2.0])), "'mass' of mode 3 is -2"),
    "mass count": (_with(GOOD_M, mass=np.array([1.0, 1.0])), "'mass' has 2 values"),
    "mode zero": (_with(GOOD_M, mode=np.int64(0)), "'mode' 0 is outside 1..3"),
    "mode too big": (_with(GOOD_M, mode=np.int64(4)), "'mode' 4 is outside 1..3"),
    "mode float": (_with(GOOD_M, mode=np.float64(1.0)), "'mode' has dtype float64"),
    "mode vector": (_with(GOOD_M, mode=np.array([1, 2])), "'mode' must be one integer"),
    "modal accel width": (_with(GOOD_M, accel=GOOD_M["accel"][:, :2]), "'accel' has 2 modes"),
    "modal force of mode constant": (
        _with(GOOD_M, force=np.column_stack([GOOD_M["force"][:, 0], np.zeros(N),
                                             GOOD_M["force"][:, 2]])),
        "'force' of the appropriated mode 2 is zero or constant"),
    "modal accel of mode zero": (
        _with(GOOD_M, accel=GOOD_M["accel"] * np.array([1.0, 0.0, 1.0])),
        "'accel' of the appropriated mode 2 is zero or constant"),
}


@pytest.mark.parametrize("case", sorted(BAD_NPZ))
def test_bad_npz_content_raises_record_error_naming_it(tmp_path, case):
    arrays, message = BAD_NPZ[case]
    path = _save_npz(tmp_path / "record.npz", **arrays)
    with pytest.raises(RecordError, match=message) as caught:
        io.read_record(path)
    assert str(caught.value).startswith(str(path)) and "\n" not in str(caught.value)


def _file_cases(tmp: Path) -> dict[str, tuple[Path, str]]:
    garbage = tmp / "garbage.npz"
    garbage.write_bytes(bytes(range(256)) * 4)
    text = tmp / "text.npz"
    text.write_text("t,force1\n0,1\n")
    pickled = _save_npz(tmp / "pickled.npz", **_with(GOOD_P, accel=np.array([{}, 1], object)))
    single = tmp / "single.npz"
    with open(single, "wb") as handle:
        np.save(handle, np.arange(5.0))
    truncated = tmp / "truncated.npz"
    io.write_physical(tmp / "whole.npz", physical())
    truncated.write_bytes((tmp / "whole.npz").read_bytes()[:3000])
    empty = tmp / "empty.npz"
    empty.touch()
    (tmp / "folder.npz").mkdir()
    unknown = tmp / "record.h5"
    unknown.write_bytes(b"MATLAB")
    return {
        "missing file": (tmp / "absent.npz", "no such file"),
        "directory": (tmp / "folder.npz", "is a directory"),
        "empty": (empty, "empty file"),
        "garbage": (garbage, "not an .npz archive \\(no zip signature"),
        "not a zip": (text, "not an .npz archive"),
        "pickled": (pickled, "key 'accel' cannot be read"),
        "single npy": (single, "a single .npy array"),
        "truncated": (truncated, "not a readable .npz archive|cannot be read"),
        "unknown suffix": (unknown, "unknown record format '.h5'"),
    }


@pytest.mark.parametrize("case", ["missing file", "directory", "empty", "garbage", "not a zip",
                                  "pickled", "single npy", "truncated", "unknown suffix"])
def test_bad_files_raise_record_error(tmp_path, case):
    path, message = _file_cases(tmp_path)[case]
    for reader in (io.read_record, io.read_physical, io.read_modal, io.kind_of):
        with pytest.raises(RecordError, match=message):
            reader(path)


CSV_HEADER = "# shaker_sensor: 0\nt,force1,accel1\n"


def _csv_rows(n: int = N, t_step: float = 1 / FS) -> str:
    t = np.arange(n) * t_step
    return "".join(f"{t[k]:.17g},{np.sin(k):.17g},{np.cos(k):.17g}\n" for k in range(n))


BAD_CSV = {
    "no header": ("# only comments\n", "no header line"),
    "first column": ("force1,t\n1,2\n", "first header column must be 't'"),
    "unknown column": ("t,force1,acc1\n", "unknown column 'acc1'"),
    "gap": ("t,force1,force3,accel1\n", "force3|force2 is missing"),
    "twice": ("t,force1,f1,accel1\n", "column force1 appears twice"),
    "no rows": (CSV_HEADER, "a header but no data rows"),
    "bad number": (CSV_HEADER + "0,1,abc\n" + _csv_rows(), "bad data row"),
    "ragged": (CSV_HEADER + "0,1\n" + _csv_rows(), "bad data row"),
    "nan": (CSV_HEADER + _csv_rows().replace(f"{np.cos(5):.17g}", "nan"), r"'accel' is nan at"),
    "bad metadata": ("# shaker_sensor: first\nt,force1,accel1\n" + _csv_rows(),
                     "metadata 'shaker_sensor' is not a list of ints"),
    "backwards": (CSV_HEADER + _csv_rows(3).splitlines(True)[2] + _csv_rows(),
                  "'t' is not increasing at sample 1"),
    "too short": (CSV_HEADER + _csv_rows(8), "'t' has 8 samples"),
    "not utf8": (CSV_HEADER + "0,\xff\n", "not UTF-8 text"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_csv_raises_record_error(tmp_path, case):
    text, message = BAD_CSV[case]
    path = tmp_path / "record.csv"
    data = text.encode("latin-1") if case == "not utf8" else text.encode()
    path.write_bytes(data)
    with pytest.raises(RecordError, match=message):
        io.read_record(path)


def test_uff_without_force_or_collocation_raises_record_error(tmp_path):
    record = physical()
    good = tmp_path / "good.uff"
    io.write_physical(good, record)
    no_force = tmp_path / "no_force.uff"
    text = good.read_text()
    no_force.write_text(text.replace("        13    0    0    0", "        11    0    0    0"))
    with pytest.raises(RecordError, match="0 force channels"):
        io.read_physical(no_force)
    moved = tmp_path / "moved.uff"
    moved.write_text(text.replace("NONE         1   3", "NONE        77   3", 1))
    with pytest.raises(RecordError, match="force channel 'force 1' .* has 0 collocated"):
        io.read_physical(moved)
    assert_array_equal(io.read_physical(moved, shaker_sensor=[0, 3]).shaker_sensor, [0, 3])
    with pytest.raises(RecordError, match="UFF files hold physical records only"):
        io.read_modal(good)
    text_only = tmp_path / "text.uff"
    text_only.write_text("hello\n")
    with pytest.raises(RecordError, match="no dataset 58"):
        io.read_record(text_only)


def test_options_for_the_other_kind_are_refused(tmp_path):
    io.write_physical(tmp_path / "p.npz", physical())
    io.write_modal(tmp_path / "m.npz", modal())
    with pytest.raises(OptionError, match="physical record; 'mass' and 'mode'"):
        io.read_record(tmp_path / "p.npz", mode=1)
    with pytest.raises(OptionError, match="modal record; 'shaker_sensor'"):
        io.read_record(tmp_path / "m.npz", shaker_sensor=[0])
    assert io.read_record(tmp_path / "m.npz", mode=3).mode == 3
    with pytest.raises(RecordError, match="is a modal record, expected a physical one"):
        io.read_record(tmp_path / "m.npz", kind="physical")
    assert isinstance(io.read_record(tmp_path / "p.npz", kind="physical"), io.PhysicalRecord)
    with pytest.raises(OptionError, match="record kind 'model'"):
        io.read_record(tmp_path / "p.npz", kind="model")


# ---------------------------------------------------------------------------- outputs


def test_guard_output_refuses_an_input_however_spelled(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    io.write_physical("in.npz", physical())
    os.symlink("in.npz", "link.npz")
    for spelling in ("in.npz", "./in.npz", str(tmp_path / "in.npz"), "link.npz"):
        with pytest.raises(OptionError, match="refusing to overwrite"):
            io.guard_output(spelling, ["in.npz"])
    io.guard_output("out.json", ["in.npz"])
    io.guard_output("new.npz", ["other_new.npz"])
    with pytest.raises(OptionError, match="is the input"):
        io.guard_output("not_yet.json", ["./not_yet.json"])
    before = Path("in.npz").read_bytes()
    with pytest.raises(OptionError):
        io.write_json("in.npz", {"a": 1}, inputs=["in.npz"])
    assert Path("in.npz").read_bytes() == before


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "model.npz"
    io.write_npz(target, a=np.arange(3))
    before = target.read_bytes()

    def broken_savez(handle, **arrays):
        handle.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        io.write_npz(target, a=np.arange(5))
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.npz"]


def test_json_refuses_nan_and_writes_numpy_values(tmp_path):
    path = tmp_path / "model.json"
    with pytest.raises(NlrdmError, match="NaN or infinity"):
        io.write_json(path, {"score": float("nan")})
    assert not path.exists() and list(tmp_path.iterdir()) == []
    io.write_json(path, {"shape": np.arange(3), "k": np.float32(2.5), "mode": np.int64(2),
                         "ok": np.bool_(True), "terms": ("p1^3",)})
    assert path.read_text() == ('{\n  "shape": [\n    0,\n    1,\n    2\n  ],\n  "k": 2.5,\n'
                                '  "mode": 2,\n  "ok": true,\n  "terms": [\n    "p1^3"\n  ]\n}\n')
    mask = os.umask(0o022)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_writers_refuse_missing_folder_and_wrong_format(tmp_path):
    with pytest.raises(OptionError, match="does not exist"):
        io.write_json(tmp_path / "no" / "m.json", {})
    with pytest.raises(OptionError, match="is a directory"):
        io.write_json(tmp_path, {})
    with pytest.raises(OptionError, match="physical records only"):
        io.write_modal(tmp_path / "m.uff", modal())
    with pytest.raises(RecordError, match="unknown record format"):
        io.write_physical(tmp_path / "m.xlsx", physical())


# ---------------------------------------------------------------------------- property tests

FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def _read_or_record_error(path: Path) -> None:
    try:
        record = io.read_record(path)
    except RecordError:
        return
    assert isinstance(record, io.PhysicalRecord | io.ModalRecord)
    assert np.all(np.isfinite(record.accel)) and np.all(np.diff(record.t) > 0)


@FUZZ
@given(data=st.binary(max_size=600), suffix=st.sampled_from([".npz", ".csv", ".uff"]))
def test_arbitrary_bytes_give_a_record_or_a_record_error(tmp_path, data, suffix):
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(data)
    _read_or_record_error(path)


@pytest.fixture(scope="module")
def small_files(tmp_path_factory) -> dict[str, bytes]:
    folder = tmp_path_factory.mktemp("seeds")
    files = {}
    for suffix, record in ((".npz", physical(40)), (".csv", modal(40)), (".uff", physical(40))):
        path = folder / f"seed{suffix}"
        io.write_record(path, record)
        files[suffix] = path.read_bytes()
    return files


@FUZZ
@given(suffix=st.sampled_from([".npz", ".csv", ".uff"]),
       edits=st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), min_size=1, max_size=4),
       cut=st.floats(0.05, 1.0))
def test_damaged_valid_files_give_a_record_or_a_record_error(tmp_path, small_files, suffix,
                                                            edits, cut):
    data = bytearray(small_files[suffix])
    for where, value in edits:
        data[int(where * (len(data) - 1))] = value
    path = tmp_path / f"damaged{suffix}"
    path.write_bytes(bytes(data[:max(1, int(cut * len(data)))]))
    _read_or_record_error(path)


_NAMES = ["t", "T", "force1", "f2", "accel1", "a2", "disp1", "v1", "acc", "", " t "]
_CELLS = ["0", "1", "-2.5", "1e-3", "nan", "inf", "1e999", "", "abc", " 3 ", "0x10", "--1"]


@FUZZ
@given(header=st.lists(st.sampled_from(_NAMES), min_size=1, max_size=5),
       rows=st.lists(st.lists(st.sampled_from(_CELLS), min_size=1, max_size=5), max_size=40),
       meta=st.sampled_from(["", "# shaker_sensor: 0\n", "# mass: 1 2\n# mode: 1\n",
                             "# mode: x\n"]),
       delimiter=st.sampled_from([",", ";", "\t"]))
def test_csv_like_text_gives_a_record_or_a_record_error(tmp_path, header, rows, meta, delimiter):
    lines = [delimiter.join(header)] + [delimiter.join(row) for row in rows]
    path = tmp_path / "fuzz.csv"
    path.write_text(meta + "\n".join(lines) + "\n")
    _read_or_record_error(path)


# ---------------------------------------------------------------------------- budgets

import io as _bytes_io  # noqa: E402
import json  # noqa: E402
import zipfile  # noqa: E402

from nlrdm.io import budget  # noqa: E402
from nlrdm.io.read import read_json  # noqa: E402

HOSTILE = settings(derandomize=True, database=None, deadline=None,
                   suppress_health_check=[HealthCheck.function_scoped_fixture])

JSON_TOKENS = st.one_of(
    st.integers(1, 200_000).map(lambda depth: "[" * depth + "]" * depth),
    st.integers(1, 20_000).map(lambda depth: '{"a": ' * depth + "1" + "}" * depth),
    st.integers(1, 10_000).map(lambda digits: "-" * (digits % 2) + "7" * digits),
    st.sampled_from(["NaN", "Infinity", "-Infinity", "1e999", "-1e400", "1e-400"]),
    st.floats().map(lambda x: json.dumps(x)),
    st.integers().map(str))
"""JSON value texts: deep arrays and objects, huge integers, constants and overflowing numbers."""


@HOSTILE
@given(token=JSON_TOKENS)
def test_any_json_value_is_read_within_budget_or_refused_naming_the_file(tmp_path, token):
    path = tmp_path / "model.json"
    path.write_text('{"mode": 1, "mass": ' + token + "}")
    try:
        value = read_json(path)["mass"]
    except RecordError as error:
        assert str(error).startswith(str(path)) and "\n" not in str(error)
        assert len(str(error)) < 200 + len(str(path))
    else:
        json.dumps(value, allow_nan=False)  # every number finite (ValueError otherwise)


def _npz_bytes(tmp_path: Path) -> bytes:
    io.write_modal(tmp_path / "whole.npz", modal(n=64, with_states=False))
    return (tmp_path / "whole.npz").read_bytes()


@HOSTILE
@given(data=st.data())
def test_a_corrupted_npz_is_read_or_refused_naming_the_file(tmp_path, data):
    """Bytes overwritten, cut or inserted anywhere in the zip (headers, directory, arrays)."""
    good = bytearray(_npz_bytes(tmp_path))
    at = data.draw(st.integers(0, len(good) - 1))
    how = data.draw(st.sampled_from(["overwrite", "cut", "insert"]))
    junk = data.draw(st.binary(min_size=1, max_size=8))
    if how == "overwrite":
        good[at:at + len(junk)] = junk
    elif how == "cut":
        del good[at:]
    else:
        good[at:at] = junk
    path = tmp_path / "damaged.npz"
    path.write_bytes(bytes(good))
    try:
        io.read_record(path)
    except RecordError as error:
        assert str(error).startswith(str(path)) and "\n" not in str(error)


def _zip_member(archive: zipfile.ZipFile, key: str, shape: tuple[int, ...]) -> None:
    with archive.open(f"{key}.npy", "w", force_zip64=True) as member:
        np.lib.format.write_array_header_1_0(member, {"descr": "<f8", "fortran_order": False,
                                                      "shape": shape})
        for _ in range(int(np.prod(shape)) // 2**17):
            member.write(bytes(2**20))


@settings(HOSTILE, max_examples=12)
@given(key=st.sampled_from(["accel", "junk", "disp"]), megabytes=st.integers(2, 24))
def test_a_decompression_bomb_is_refused_from_its_headers(tmp_path, monkeypatch, key, megabytes):
    """A member inflating far beyond the budget (here 1 MiB) is refused before it inflates."""
    monkeypatch.setattr(budget, "MAX_RECORD_BYTES", 2**20)
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, value in _arrays(modal(n=64, with_states=False)).items():
            if name == key:
                continue
            buffer = _bytes_io.BytesIO()
            np.lib.format.write_array(buffer, np.asarray(value))
            archive.writestr(f"{name}.npy", buffer.getvalue())
        _zip_member(archive, key, (megabytes * 2**17,))
    assert path.stat().st_size < megabytes * 2**20 / 100  # compressed: a bomb
    read = zipfile.ZipExtFile.read
    inflated = []
    monkeypatch.setattr(zipfile.ZipExtFile, "read",
                        lambda self, n=-1: inflated.append(n) or read(self, n))
    with pytest.raises(RecordError, match=f"^{path}: (unexpected key 'junk'|its arrays inflate)"):
        io.read_record(path)
    assert all(0 <= n <= budget.MAX_NPY_HEADER for n in inflated)  # headers only
