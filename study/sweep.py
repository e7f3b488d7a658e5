"""``python -m study sweep``: every method's scores against one test parameter, over many seeds.

Five sweeps around a base dataset (by default the paper replica's mode 1, 1 % noise): noise
(0.1 % to 10 % of each channel's RMS), appropriation quality (MMIF pattern, one shaker, a wrong
pattern), excitation level (near-linear to strongly nonlinear, multiples of the rig's default
burst), library size (Eq. 14's 10 terms, 16 with the quadratic terms, 20 with damping, friction
and freeplay) and record length (free decay kept after the burst, in time constants).

Every point is a :class:`~study.harness.DatasetSpec`; its seeds change the noise realisation and
the random half split. Points shared by several sweeps (the base settings) are run once. The
work is spread over the local cores with joblib, or over a Dask cluster with ``--dask ADDRESS``;
a progress bar goes to standard error. Output: ``sweep.json`` with every (point, seed, method)
row, and one ``sweep_<name>.png`` per sweep (median over seeds and interquartile band).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from joblib import Parallel, delayed
from tqdm import tqdm

from nlrdm.errors import MissingDependencyError, OptionError
from nlrdm.io.write import write_json
from nlrdm.plotting.files import save_figure
from study.harness import (
    DEFAULT_VARIANT,
    LIBRARIES,
    METHOD_NAMES,
    PATTERNS,
    RIGS,
    DatasetSpec,
    Score,
    evaluate_spec,
    is_default_variant,
    with_value,
)

DEFAULT_SEEDS = 10
QUICK_SEEDS = 2
_WARM: list[bool] = []
"""Non-empty once this process has evaluated a dataset itself (its compiled kernels cached)."""


@dataclass(frozen=True)
class Sweep:
    """One swept parameter.

    Parameters
    ----------
    name : str
        Sweep name (``--sweep NAME``).
    key : str
        The :class:`DatasetSpec` field it changes.
    values, quick_values : tuple
        Values of the full and the ``--quick`` sweep.
    label : str
        Axis label.
    scale : {"log", "linear", "category"}
        Axis of the parameter in the plots.
    """

    name: str
    key: str
    values: tuple
    quick_values: tuple
    label: str
    scale: str


SWEEPS: dict[str, Sweep] = {s.name: s for s in (
    Sweep("noise", "noise", (0.001, 0.003, 0.01, 0.03, 0.1), (0.001, 0.01, 0.1),
          "noise (fraction of channel RMS)", "log"),
    Sweep("appropriation", "pattern", PATTERNS, PATTERNS, "force pattern", "category"),
    Sweep("level", "level", (0.2, 1.0, 3.0, 10.0), (0.2, 3.0),
          "burst level (x rig default)", "log"),
    Sweep("library", "library", tuple(LIBRARIES), ("cubic", "quadratic+cubic"),
          "candidate library", "category"),
    Sweep("length", "decay", (1.0, 2.0, 4.0, 6.0), (2.0, 6.0),
          "free decay kept (time constants)", "linear"),
)}

@dataclass(frozen=True)
class SweepRow:
    """One method's score at one point (value, seed) of a sweep.

    Parameters
    ----------
    score : Score
        The method's score on the point's dataset.
    sweep : str
        Sweep name (key of :data:`SWEEPS`).
    parameter : str
        The :class:`DatasetSpec` field the sweep changes.
    value
        The field's value at this point.
    """

    score: Score
    sweep: str
    parameter: str
    value: object

    def to_dict(self) -> dict:
        """Plain dict for JSON: the score's keys, then ``sweep``, ``parameter``, ``value``."""
        return {**self.score.to_dict(), "sweep": self.sweep, "parameter": self.parameter,
                "value": self.value}


PANELS = (("nmse_equation", "equation NMSE (%)", True),
          ("nmse_simulation", "whole-record simulation NMSE (%)", True),
          ("recall", "recall", False), ("precision", "precision", False),
          ("coef_error_direct", "direct-term coefficient error", True),
          ("stable", "stable share", False))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m study sweep``."""
    parser.add_argument("--out", default="reports/sweeps", help="output folder")
    parser.add_argument("--quick", action="store_true", help="fewer values and seeds")
    parser.add_argument("--seeds", type=int, default=None,
                        help=f"seeds per point (default {DEFAULT_SEEDS}, {QUICK_SEEDS} with --quick)")
    parser.add_argument("--sweep", action="append", choices=tuple(SWEEPS), default=None,
                        help="sweep to run (repeatable; default all)")
    parser.add_argument("--rig", choices=RIGS, default="replica", help="rig of the base dataset")
    parser.add_argument("--mode", type=int, default=1, help="appropriated mode of the base dataset")
    parser.add_argument("--noise", type=float, default=0.01, help="noise of the base dataset")
    parser.add_argument("--method", action="append", choices=METHOD_NAMES, default=None,
                        help="method to run (repeatable; default all)")
    parser.add_argument("--jobs", type=int, default=-1, help="joblib workers (default all cores)")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="run on the Dask cluster at ADDRESS instead of local joblib workers")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> str:
    """Run the sweeps the options ask for, write ``sweep.json`` and the plots into ``--out``.

    Returns
    -------
    str
        What was written where, for the console.
    """
    seeds = range(args.seeds if args.seeds is not None
                  else QUICK_SEEDS if args.quick else DEFAULT_SEEDS)
    if len(seeds) < 1:
        raise OptionError(f"--seeds must be at least 1, got {args.seeds}")
    base = DatasetSpec(rig=args.rig, mode=args.mode, noise=args.noise)
    names = tuple(args.sweep or SWEEPS)
    methods = tuple(args.method or METHOD_NAMES)
    rows = run_sweeps(base, names, seeds, methods, quick=args.quick, jobs=args.jobs,
                      dask=args.dask, progress=not args.no_progress)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "sweep.json", {"base": asdict(base), "seeds": list(seeds),
                                    "methods": list(methods),
                                    "points": [row.to_dict() for row in rows]})
    for name in names:
        plot_sweep(rows, SWEEPS[name], out / f"sweep_{name}.png", methods)
    return f"{len(rows)} rows, {len(names)} sweeps written to {out}"


def sweep_specs(base: DatasetSpec, names: Sequence[str], seeds: Iterable[int],
                quick: bool = False) -> list[tuple[str, object, DatasetSpec]]:
    """(sweep name, value, spec) of every point and seed of the named sweeps."""
    seeds = tuple(seeds)
    points = []
    for name in names:
        sweep = SWEEPS[name]
        for value in sweep.quick_values if quick else sweep.values:
            for seed in seeds:
                points.append((name, value, with_value(with_value(base, sweep.key, value),
                                                       "seed", seed)))
    return points


def run_sweeps(base: DatasetSpec, names: Sequence[str], seeds: Iterable[int],
               methods: Sequence[str], quick: bool = False, jobs: int = -1,
               dask: str | None = None, progress: bool = True,
               known: dict[DatasetSpec, list[Score]] | None = None) -> list[SweepRow]:
    """Rows of every (sweep, value, seed, method), each dataset evaluated once.

    Parameters
    ----------
    base : DatasetSpec
        Settings not swept.
    names : sequence of str
        Keys of :data:`SWEEPS`.
    seeds : iterable of int
    methods : sequence of str
        Methods of :data:`study.harness.METHOD_NAMES`.
    quick : bool
        Use each sweep's ``quick_values``.
    jobs, dask, progress
        See :func:`evaluate_specs`.
    known : dict, optional
        Scores already computed for some specs (reused, filtered to ``methods`` and to the
        default rule and split, :data:`study.harness.DEFAULT_VARIANT`, which the sweeps use).
    """
    for name in names:
        if name not in SWEEPS:
            raise OptionError(f"unknown sweep {name!r}; known: {', '.join(SWEEPS)}")
    points = sweep_specs(base, names, seeds, quick)
    known = dict(known or {})
    todo = list(dict.fromkeys(spec for _, _, spec in points if spec not in known))
    known.update(evaluate_specs(todo, methods, jobs=jobs, dask=dask, progress=progress))
    rows = []
    for name, value, spec in points:
        for score in known[spec]:
            if score.method in methods and is_default_variant(score):
                rows.append(SweepRow(score, name, SWEEPS[name].key, value))
    return rows


def evaluate_specs(specs: Sequence[DatasetSpec], methods: Sequence[str], jobs: int = -1,
                   dask: str | None = None, progress: bool = True,
                   variants: Sequence[tuple[str, str]] = (DEFAULT_VARIANT,)
                   ) -> dict[DatasetSpec, list[Score]]:
    """Evaluate every spec with :func:`study.harness.evaluate_spec`, in parallel.

    Parameters
    ----------
    specs : sequence of DatasetSpec
    methods : sequence of str
    jobs : int
        joblib workers (``-1``: all cores; 1: in this process).
    dask : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); used instead of joblib.
    progress : bool
        tqdm progress bar on standard error.
    variants : sequence of (rule, split)
        Rules and splits each dataset is scored under (:data:`study.harness.VARIANTS`).

    Returns
    -------
    dict
        Spec -> its scores (one per method), whatever order the work finished in.
    """
    bar = tqdm(total=len(specs), file=sys.stderr, disable=not progress or not specs,
               desc="datasets", unit="dataset")
    results = {}
    with bar:
        for index, rows in _completed(specs, tuple(methods), jobs, dask, tuple(variants)):
            results[specs[index]] = rows
            bar.update()
    return results


def _indexed(index: int, spec: DatasetSpec, methods: tuple[str, ...],
             variants: tuple[tuple[str, str], ...] = (DEFAULT_VARIANT,)
             ) -> tuple[int, list[Score]]:
    return index, evaluate_spec(spec, methods, variants)


def _completed(specs: Sequence[DatasetSpec], methods: tuple[str, ...], jobs: int,
               dask: str | None, variants: tuple[tuple[str, str], ...]
               ) -> Iterable[tuple[int, list[Score]]]:
    if dask is not None:
        yield from _dask_completed(specs, methods, dask, variants)
        return
    if jobs == 1 or len(specs) <= 1:
        for index, spec in enumerate(specs):
            yield _indexed(index, spec, methods, variants)
        return
    # the first dataset of this process here: it compiles the numba kernels into their on-disk
    # cache once, which the workers then load (each would otherwise compile them itself)
    first = 0 if _WARM else 1
    if not _WARM:
        yield _indexed(0, specs[0], methods, variants)
        _WARM.append(True)
    parallel = Parallel(n_jobs=jobs, return_as="generator_unordered")
    yield from parallel(delayed(_indexed)(i, spec, methods, variants)
                        for i, spec in enumerate(specs) if i >= first)


def _dask_completed(specs: Sequence[DatasetSpec], methods: tuple[str, ...], address: str,
                    variants: tuple[tuple[str, str], ...]) -> Iterable[tuple[int, list[Score]]]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise MissingDependencyError("running the sweeps on a Dask cluster", "dask", "dask") from None

    with Client(address) as client:
        futures = [client.submit(_indexed, i, spec, methods, variants, pure=False)
                   for i, spec in enumerate(specs)]
        for future in as_completed(futures):
            yield future.result()


# --- plots ------------------------------------------------------------------------------------


def spread(rows: Sequence[SweepRow], key: str, values: Sequence, method: str
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median and interquartile range over seeds of a score at each parameter value.

    An unstable model's simulation NMSE and a failed method's scores are left out (the stable
    share is plotted beside them); ``stable`` is averaged as a share. NaN where no seed scored.
    """
    median, low, high = (np.full(len(values), np.nan) for _ in range(3))
    for i, value in enumerate(values):
        scores = [float(getattr(row.score, key)) for row in rows
                  if row.score.method == method and row.value == value
                  and getattr(row.score, key) is not None]
        if not scores:
            continue
        if key == "stable":
            median[i] = low[i] = high[i] = float(np.mean(scores))
        else:
            low[i], median[i], high[i] = np.percentile(scores, [25, 50, 75])
    return median, low, high


def plot_sweep(rows: Sequence[SweepRow], sweep: Sweep, path: Path, methods: Sequence[str]) -> None:
    """Scores against the swept parameter: median over seeds and interquartile band per method."""
    rows = [row for row in rows if row.sweep == sweep.name]
    values = list(dict.fromkeys(row.value for row in rows))
    if sweep.scale != "category":
        values = sorted(values)
    figure, axes = plt.subplots(2, 3, figsize=(13, 7.5), constrained_layout=True)
    colors = plt.get_cmap("tab10")
    markers = "osD^vP*X"
    for m, method in enumerate(methods):
        x = _positions(values, sweep.scale, m, len(methods))
        # earlier methods drawn wider, so that methods with identical scores stay visible
        width = 3.5 - 2.5 * m / max(len(methods) - 1, 1)
        for ax, (key, label, log) in zip(axes.flat, PANELS):
            median, low, high = spread(rows, key, values, method)
            if log:
                median, low, high = (np.maximum(a, 1e-12) for a in (median, low, high))
            ax.plot(x, median, marker=markers[m % len(markers)], ms=3 + width, lw=width,
                    color=colors(m), label=method, alpha=0.85)
            ax.fill_between(x, low, high, color=colors(m), alpha=0.15, linewidth=0)
            ax.set_ylabel(label)
            ax.set_yscale("log" if log else "linear")
    for ax in axes.flat:
        ax.set_xlabel(sweep.label)
        if sweep.scale == "category":
            ax.set_xticks(range(len(values)), [str(v).replace("+", "+\n") for v in values],
                          fontsize=8)
        else:
            ax.set_xscale(sweep.scale)
        ax.grid(True, alpha=0.3)
    axes.flat[2].set_ylim(-0.05, 1.05)
    axes.flat[3].set_ylim(-0.05, 1.05)
    axes.flat[5].set_ylim(-0.05, 1.05)
    axes.flat[0].legend(fontsize=8)
    n_seeds = len({row.score.settings["seed"] for row in rows})
    figure.suptitle(f"sweep '{sweep.name}': median over {n_seeds} seeds, band = interquartile range")
    save_figure(figure, path, dpi=110, tight=False)


def _positions(values: Sequence, scale: str, index: int, count: int) -> np.ndarray:
    """x positions; categories are offset a little per method so the bands do not hide."""
    if scale != "category":
        return np.asarray(values, dtype=float)
    return np.arange(len(values)) + 0.3 * (index - (count - 1) / 2) / max(count, 1)
