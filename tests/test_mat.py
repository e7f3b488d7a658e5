"""MATLAB .mat records: the benchmark's layout by default, any other named by options, and one
line naming what is missing."""

import sys

import numpy as np
import pytest
import scipy.io

from nlrdm.errors import MissingDependencyError, OptionError, RecordError
from nlrdm.io.mat import MatVariables
from nlrdm.io.read import read_record

FS = 256.0


def signals(n=512, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, 1)), rng.standard_normal((n, 3)), rng.standard_normal((n, 1))


def test_benchmark_layout_is_read_channels_first_with_reference(tmp_path):
    force, accel, volt = signals()
    path = tmp_path / "gvt.mat"
    scipy.io.savemat(path, {"Force": force.T, "Acceleration": accel.T, "Voltage": volt.T,
                            "Fs": np.array([[FS]])})
    rec = read_record(path)
    np.testing.assert_array_equal(rec.force, force)
    np.testing.assert_array_equal(rec.accel, accel)
    np.testing.assert_array_equal(rec.reference, volt)
    np.testing.assert_allclose(rec.t, np.arange(512) / FS, rtol=0, atol=1e-12)
    assert rec.shaker_sensor.tolist() == [0]


def test_other_names_layout_rate_and_driving_point_by_options(tmp_path):
    force, accel, _ = signals()
    path = tmp_path / "other.mat"
    scipy.io.savemat(path, {"F": force, "acc": accel})                # time first, no rate
    mat = MatVariables(force="F", accel="acc", fs=FS, layout="time_first", shaker_sensor=(2,))
    rec = read_record(path, mat=mat)
    np.testing.assert_array_equal(rec.accel, accel)
    assert rec.reference is None and rec.shaker_sensor.tolist() == [2] and rec.dt == 1 / FS
    assert read_record(path, mat=mat, shaker_sensor=[1]).shaker_sensor.tolist() == [1]


@pytest.mark.parametrize("content, mat, message", [
    ({"Force": np.ones((1, 64))}, None, "no acceleration variable 'Acceleration'"),
    ({"Force": np.ones((1, 64)), "Acceleration": np.ones((3, 64))}, None,
     "no sampling frequency .*--fs"),
    ({"Force": np.ones((1, 64)), "Acceleration": np.ones((3, 60)), "Fs": 1.0}, None,
     "has 64 samples, 'Acceleration' 60"),
])
def test_missing_or_inconsistent_variables_raise_one_line(tmp_path, content, mat, message):
    path = tmp_path / "bad.mat"
    scipy.io.savemat(path, content)
    with pytest.raises(RecordError, match=message) as err:
        read_record(path, mat=mat)
    assert "\n" not in str(err.value)


def test_v73_without_h5py_names_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "v73.mat"
    path.write_bytes(b"MATLAB 7.3 MAT-file" + bytes(200))
    monkeypatch.setitem(sys.modules, "h5py", None)                     # import h5py fails
    with pytest.raises(MissingDependencyError, match=r"needs h5py: pip install 'nlrdm\[mat73\]'"):
        read_record(path)


def _write_v73(path, variables):
    """A file laid out as MATLAB writes v7.3: a 512-byte userblock whose text starts with
    'MATLAB 7.3', and each (rows, columns) variable stored column-major, i.e. transposed in HDF5."""
    import h5py  # the [mat73] extra, part of [test]

    with h5py.File(path, "w", userblock_size=512) as handle:
        for name, value in variables.items():
            handle.create_dataset(name, data=np.asarray(value).T).attrs["MATLAB_class"] = b"double"
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Tue Dec 15 2026 HDF5 schema 1.00 ."
    with open(path, "r+b") as handle:
        handle.write(header.ljust(116, b" "))


def test_v73_file_reads_the_same_record_as_its_v5_copy(tmp_path):
    force, accel, volt = signals()
    content = {"Force": force.T, "Acceleration": accel.T, "Voltage": volt.T,
               "Fs": np.array([[FS]])}
    scipy.io.savemat(tmp_path / "v5.mat", content)
    _write_v73(tmp_path / "v73.mat", content)
    v5, v73 = read_record(tmp_path / "v5.mat"), read_record(tmp_path / "v73.mat")
    for name in ("t", "force", "accel", "reference", "shaker_sensor"):
        np.testing.assert_array_equal(getattr(v73, name), getattr(v5, name))
    np.testing.assert_array_equal(v73.accel, accel)


def test_v73_header_on_a_file_that_is_not_hdf5_is_one_line(tmp_path):
    path = tmp_path / "fake73.mat"
    path.write_bytes(b"MATLAB 7.3 MAT-file" + bytes(600))
    with pytest.raises(RecordError, match="not a readable v7.3 .mat file") as err:
        read_record(path)
    assert "\n" not in str(err.value)


def test_garbage_and_bad_options(tmp_path):
    path = tmp_path / "junk.mat"
    path.write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(RecordError, match="not a readable .mat file"):
        read_record(path)
    with pytest.raises(OptionError, match="layout"):
        MatVariables(layout="rows")
