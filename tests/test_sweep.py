"""Sweeps: command line, points, deduplication, joblib and Dask give the serial numbers, plots."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

import numpy as np
import pytest

import study.sweep as sweep
from nlrdm.errors import MissingDependencyError, OptionError
from study.harness import DatasetSpec, Score, failed_score
from study.sweep import (
    DEFAULT_SEEDS,
    SWEEPS,
    SweepRow,
    add_arguments,
    evaluate_specs,
    plot_sweep,
    run_sweeps,
    spread,
    sweep_specs,
)

TINY = DatasetSpec(rig="replica", mode=1, noise=0.01, decay=1.0)
FAST = ("exhaustive", "orthogonal")


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(argv)


def _numbers(rows: list[Score]) -> list[Score]:
    return sorted((replace(r, seconds=0.0) for r in rows), key=lambda r: (r.dataset, r.method))


def _score(method: str, **scores) -> Score:
    """A method's score with the given values (the rest as a failed method's, but no error)."""
    return replace(failed_score(TINY, method, "", 0.0, OptionError("-")), error=None, **scores)


def test_command_line_defaults_and_options():
    args = _parse()
    assert args.seeds is None and args.jobs == -1 and args.dask is None and not args.quick
    assert DEFAULT_SEEDS >= 10
    args = _parse("--quick", "--sweep", "noise", "--sweep", "level", "--dask", "tcp://h:8786",
                  "--method", "exhaustive", "--seeds", "3")
    assert args.sweep == ["noise", "level"] and args.dask == "tcp://h:8786" and args.seeds == 3


def test_sweeps_cover_the_issue_ranges():
    assert min(SWEEPS["noise"].values) == 0.001 and max(SWEEPS["noise"].values) == 0.1
    assert SWEEPS["appropriation"].values == ("mmif", "single", "wrong")
    assert len(SWEEPS["library"].values) == 3
    assert min(SWEEPS["level"].values) < 1.0 < max(SWEEPS["level"].values)


def test_points_are_every_value_times_every_seed():
    points = sweep_specs(TINY, ("noise", "library"), range(3))
    assert len(points) == 3 * (len(SWEEPS["noise"].values) + len(SWEEPS["library"].values))
    noise = [spec.noise for name, value, spec in points if name == "noise"]
    assert sorted(set(noise)) == list(SWEEPS["noise"].values)
    assert {spec.seed for _, _, spec in points} == {0, 1, 2}


def test_shared_points_are_evaluated_once(monkeypatch):
    calls = []

    def fake(spec, methods, variants=()):
        calls.append(spec)
        return [failed_score(spec, m, "", 0.0, OptionError("not run")) for m in methods]

    monkeypatch.setattr(sweep, "evaluate_spec", fake)
    rows = run_sweeps(TINY, ("noise", "appropriation"), (0, 1), ("exhaustive",), quick=True,
                      jobs=1, progress=False)
    # the base point (noise 0.01, MMIF pattern) belongs to both sweeps but runs once per seed
    assert len(calls) == len(set(calls)) == 2 * (3 + 3 - 1)
    assert len(rows) == 2 * (3 + 3)
    assert {r.sweep for r in rows} == {"noise", "appropriation"}


def test_joblib_workers_give_the_serial_numbers():
    specs = [TINY, DatasetSpec(**{**TINY.__dict__, "seed": 1})]
    serial = evaluate_specs(specs, FAST, jobs=1, progress=False)
    parallel = evaluate_specs(specs, FAST, jobs=2, progress=False)
    for spec in specs:
        assert _numbers(parallel[spec]) == _numbers(serial[spec])


def test_dask_local_cluster_gives_the_serial_numbers():
    distributed = pytest.importorskip("dask.distributed")
    serial = evaluate_specs([TINY], ("exhaustive",), jobs=1, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = evaluate_specs([TINY], ("exhaustive",), dask=cluster.scheduler_address,
                                progress=False)
    assert _numbers(remote[TINY]) == _numbers(serial[TINY])


def test_dask_mode_without_dask_names_the_extra_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(MissingDependencyError, match=r"needs dask: pip install 'nlrdm\[dask\]'"):
        evaluate_specs([TINY], ("exhaustive",), dask="tcp://localhost:8786", progress=False)


def test_spread_is_median_and_interquartile_range_over_seeds():
    rows = [SweepRow(_score("m", recall=float(x), stable=x % 2 == 0), "noise", "noise", 1)
            for x in (1, 2, 3, 4, 5)]
    median, low, high = spread(rows, "recall", [1], "m")
    # numpy's linear percentiles of 1..5: 2, 3, 4
    assert (low[0], median[0], high[0]) == (2.0, 3.0, 4.0)
    share, _, _ = spread(rows, "stable", [1], "m")
    assert share[0] == pytest.approx(2 / 5)
    assert np.isnan(spread(rows, "recall", [2], "m")[0][0])


def test_main_writes_json_of_every_point_and_a_png_per_sweep(tmp_path, capsys):
    args = _parse("--quick", "--sweep", "length", "--seeds", "2", "--method", "exhaustive",
                  "--jobs", "1", "--no-progress", "--out", str(tmp_path))
    sweep.main(args)
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert len(data["points"]) == len(SWEEPS["length"].quick_values) * 2
    assert {p["value"] for p in data["points"]} == set(SWEEPS["length"].quick_values)
    assert all(p["seed"] in (0, 1) for p in (q["settings"] for q in data["points"]))
    png = (tmp_path / "sweep_length.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_handles_categories_and_unstable_points(tmp_path):
    rows = [SweepRow(_score(m, nmse_equation=1.0, nmse_simulation=None if v == "wrong" else 2.0,
                            recall=1.0, precision=0.5, coef_error_direct=0.1, stable=v != "wrong",
                            settings={"seed": s}), "appropriation", "pattern", v)
            for m in FAST for v in ("mmif", "single", "wrong") for s in (0, 1)]
    plot_sweep(rows, SWEEPS["appropriation"], tmp_path / "a.png", FAST)
    assert (tmp_path / "a.png").stat().st_size > 1000
