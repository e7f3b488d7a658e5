"""The README's library example runs as written, on records of the virtual wing rig."""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path

import numpy as np
import pytest

from nlrdm.io.write import write_physical
from nlrdm.linear.signals import burst_random
from study.rigs.burst import appropriated_burst
from study.rigs.wing import wing_rig

README = Path(__file__).resolve().parents[1] / "README.md"


def _example() -> str:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) == 1, "the README has one library example"
    return blocks[0]


@pytest.fixture(scope="module")
def rig_files(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("readme")
    rig = wing_rig()
    t = np.arange(int(16.0 * rig.fs)) / rig.fs
    rng = np.random.default_rng(0)
    for i in (1, 2, 3, 4):
        force = burst_random(t, 2, (2.0, 160.0), 1.0, 6.0, rng)
        write_physical(folder / f"random{i}.npz", rig.simulate(force, noise=0.01, seed=i))
    write_physical(folder / "burst_mode1.npz", appropriated_burst(rig, 1, noise=0.005, seed=1).record)
    return folder


@pytest.mark.slow
def test_readme_library_example_runs_and_identifies_mode_1(rig_files):
    namespace: dict = {}
    printed = io.StringIO()
    cwd = Path.cwd()
    os.chdir(rig_files)
    try:
        with contextlib.redirect_stdout(printed):
            exec(compile(_example(), str(README), "exec"), namespace)  # noqa: S102 - our own README
    finally:
        os.chdir(cwd)
    found = namespace["found"]
    assert found.equation.mode == 1
    assert found.equation.frequency_hz == pytest.approx(wing_rig().modes(5).freq_hz[0], rel=0.02)
    assert printed.getvalue().startswith(found.equation.text())
    assert "verdict:" in printed.getvalue()
