"""Speed, measured side by side in one run, and the check of the search's selection rule.

``python -m study bench [--json] [--quick] [--rules]`` prints :func:`run_bench` (or, with
``--rules``, :func:`study.bench.rules.run_rule_check`). Each section of the benchmark is one
function in :data:`SECTIONS` returning a list of JSON rows:

* ``exhaustive``, ``branch_and_bound``, ``identify`` -- :mod:`study.bench.search`;
* ``simulation`` -- :mod:`study.bench.simulation`;
* ``sr3``, ``stlsq`` -- :mod:`study.bench.baselines` (SINDy's SR3 and STLSQ threshold sweeps).

The systems they run on, with known true terms, are :mod:`study.bench.systems`; how time is taken,
:mod:`study.bench.timing`. :func:`bench_section` is the report's speed section and the rule check.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numba

from study.bench.baselines import bench_sr3, bench_stlsq, sweep_lines
from study.bench.rules import run_rule_check
from study.bench.search import bench_branch_and_bound, bench_exhaustive, bench_identify
from study.bench.simulation import SIM_TARGET_ERROR, bench_simulation
from study.bench.systems import SIM_FS_HZ

SECTIONS: dict[str, Callable[[bool], list[dict]]] = {"exhaustive": bench_exhaustive,
                                                     "branch_and_bound": bench_branch_and_bound,
                                                     "simulation": bench_simulation,
                                                     "identify": bench_identify,
                                                     "sr3": bench_sr3,
                                                     "stlsq": bench_stlsq}
"""Benchmark sections: name -> function(quick) returning JSON rows."""


def run_bench(quick: bool = False) -> dict:
    """Every section of the benchmark, as the JSON object ``python -m study bench --json`` prints."""
    load_start = [round(x, 2) for x in os.getloadavg()]
    result = {name: section(quick) for name, section in SECTIONS.items()}
    result["machine"] = {"cores": os.cpu_count(), "threads": numba.get_num_threads(),
                         "load_average_1min": round(os.getloadavg()[0], 2),
                         "load_average": [round(x, 2) for x in os.getloadavg()],
                         "load_average_start": load_start}
    return result


def print_bench(result: dict) -> str:
    """The text ``python -m study bench`` prints: the tables, ratios, the extrapolation said."""
    machine = result.get("machine", {})
    lines = [f"Machine: {machine.get('cores')} cores, {machine.get('threads')} numba threads, load "
             f"average (1, 5, 15 min) {machine.get('load_average_start')} at the start, "
             f"{machine.get('load_average')} at the end; seconds are wall clock, cpu s this "
             "process's CPU time (all threads)"]
    lines += _exhaustive_lines(result.get("exhaustive", []))
    if result.get("branch_and_bound"):
        lines += ["", "Branch and bound (leaps and bounds on the training RSS, 5 kept per size)",
                  f"{'n':>3} {'max size':>8} {'scored':>8} {'in space':>12} {'seconds':>8} chosen"]
        for row in result["branch_and_bound"]:
            lines.append(f"{row['n_terms']:>3} {row['max_size']:>8} {row['subsets_scored']:>8} "
                         f"{row['subsets_in_space']:>12} {row['seconds']:>8.3f} "
                         f"{' '.join(row['chosen'])}")
    lines += _simulation_lines(result.get("simulation", []))
    lines += _identify_lines(result.get("identify", []))
    for name in ("sr3", "stlsq"):
        lines += sweep_lines(name, result.get(name, []))
    return "\n".join(lines)


def _exhaustive_lines(rows: list[dict]) -> list[str]:
    """The exhaustive-search table: the fast search against the plain loop and mlxtend."""
    if not rows:
        return []
    lines = ["", "Exhaustive search (c, k always in; seconds = median of repeats, Gram build "
             "included)",
             f"{'n':>3} {'N':>6} {'subsets':>9} {'seconds':>9} {'cpu s':>8} {'subsets/s':>10} "
             f"{'plain loop s*':>13} {'x loop':>9} {'mlxtend s':>9} {'x mlxtend':>9} identical"]
    for row in rows:
        mlx = row["mlxtend_seconds"]
        lines.append(
            f"{row['n_terms']:>3} {row['n_samples']:>6} {row['subsets']:>9} "
            f"{row['seconds']:>9.4f} {row['cpu_seconds']:>8.4f} "
            f"{row['subsets'] / row['seconds']:>10.3g} "
            f"{row['naive_seconds']:>13.4g} {row['naive_seconds'] / row['seconds']:>9.3g} "
            + (f"{mlx:>9.3f} {mlx / row['seconds']:>9.3g}" if mlx else f"{'-':>9} {'-':>9}")
            + f" {row['identical']}")
    lines.append("* plain loop: numpy.linalg.lstsq per subset, timed on the sampled subsets "
                 "(naive_extrapolated_from) and extrapolated to all of them.")
    return lines


def _simulation_lines(rows: list[dict]) -> list[str]:
    """The simulation table: each method's time, error, and ratio to the compiled RK4."""
    if not rows:
        return []
    single = [row for row in rows if row["models"] == 1 and row["seconds"] is not None]
    base = single[0]
    lines = ["", "Simulation of one modal equation (mode 1: p1^3 and p1^2*p2 with p2 prescribed, "
             f"burst sine, {base['steps'] + 1} samples at {SIM_FS_HZ:g} Hz; error = max|p - ref| / "
             "max|ref|, ref = RK4 at 64 substeps)",
             f"{'method':<34} {'models':>6} {'steps':>6} {'seconds':>9} {'cpu s':>9} "
             f"{'error':>9} {'x wall':>8} {'x cpu':>8}"]
    for row in single:
        lines.append(f"{row['method']:<34} {row['models']:>6} {row['steps']:>6} "
                     f"{row['seconds']:>9.4g} {row['cpu_seconds']:>9.4g} {row['error']:>9.2e} "
                     f"{row['seconds'] / base['seconds']:>8.4g} "
                     f"{row['cpu_seconds'] / max(base['cpu_seconds'], 1e-9):>8.4g}")
    lines += [f"{row['method']}: error {row['error']:.2e}" for row in rows
              if row["seconds"] is None]
    batch = [row for row in rows if row["models"] > 1]
    if batch:
        lines += ["", f"Best {batch[0]['models']} subsets of Eq. 14's library re-scored by "
                  f"simulation error ({batch[0]['steps'] + 1} samples, RK4 substeps=1; error = "
                  "best model's rms error / rms of ref; batch and loop identical: "
                  f"{batch[0]['identical']}, diverged: {batch[0]['diverged']})",
                  f"{'method':<34} {'models':>6} {'seconds':>9} {'cpu s':>9} {'ms/model':>9} "
                  f"{'x batch':>8}"]
        for row in batch:
            lines.append(f"{row['method']:<34} {row['models']:>6} {row['seconds']:>9.4g} "
                         f"{row['cpu_seconds']:>9.4g} {1e3 * row['seconds'] / row['models']:>9.3g} "
                         f"{row['seconds'] / batch[0]['seconds']:>8.3g}")
    return lines


def _identify_lines(rows: list[dict]) -> list[str]:
    """One identify call, compiled search against the plain loop (extrapolated)."""
    if not rows:
        return []
    lines = ["", f"One nlrdm.identify.identify call ({rows[0]['record']}; modes 1-3): compiled "
             "search vs the same search by the plain lstsq loop*",
             f"{'library':<16} {'n':>3} {'N':>6} {'subsets':>8} {'identify s':>10} "
             f"{'search s':>9} {'loop search s*':>14} {'identify w/ loop s*':>19} {'x':>8}"]
    for row in rows:
        lines.append(f"{row['library']:<16} {row['n_terms']:>3} {row['n_samples']:>6} "
                     f"{row['subsets']:>8} {row['seconds']:>10.3f} {row['search_seconds']:>9.4f} "
                     f"{row['plain_search_seconds']:>14.4g} {row['plain_identify_seconds']:>19.4g} "
                     f"{row['plain_identify_seconds'] / row['seconds']:>8.3g}")
    lines.append(f"* timed on {rows[0]['plain_extrapolated_from']} random subsets of the call's "
                 "own problem and extrapolated to all; identify w/ loop = identify - search + loop.")
    return lines


def bench_section(quick: bool = False) -> tuple[str, dict]:
    """The report's speed section (markdown) and its numbers, from one :func:`run_bench` run."""
    result = run_bench(quick)
    rules = run_rule_check(noises=(0.1, 1.0, 5.0), seeds=(0, 1)) if quick else run_rule_check()
    text = "\n".join([
        "## Speed: exhaustive search, branch and bound, simulation, SINDy sweeps", "",
        "Measured side by side in one run by `python -m study bench"
        f"{' --quick' if quick else ''}` on this machine (its load average is printed: the cores "
        "are shared). The plain loop is timed on a sample of subsets and extrapolated; "
        "`identical` says the fast search's best subset of each size scores the same as the "
        "loop's (rtol 1e-9) and no checked subset beats it. Simulation: every integrator is brought "
        f"to a relative error of about {SIM_TARGET_ERROR:g} against the same fine reference "
        "(the loosest step or tolerance that reaches it) and timed there; the inputs are "
        "linear between samples, as for measured data, in both the compiled code and the "
        "Python right-hand side.", "",
        "```", print_bench(result), "```", "",
        "## The search's selection rule against known sparse models", "",
        f"Fraction of {rules['cases']} cases (4 sparse modal equations x noise levels x seeds, "
        "white and coloured noise) in which the rule's model is exactly the true support; "
        "tolerance (0, 0) is the bare minimum of the half-split NMSE "
        f"(default: {rules['default']}; `python -m study bench --rules`).", "",
        "| relative | absolute (NMSE %) | white noise | coloured noise |", "|---|---|---|---|",
        *[f"| {r['tolerance'][0]:g} | {r['tolerance'][1]:g} | {r['white']:.2f} | "
          f"{r['coloured']:.2f} |" for r in rules["rates"]], ""])
    return text, {**result, "rules": rules}

