"""The report's comparison section: every method on both rigs, every nonlinear mode, and sweeps.

:func:`section` runs :mod:`study.harness` on the paper replica and the virtual wing rig (modes
1-3, seeded), the sweeps of :mod:`study.sweep` around the replica's mode 1 (pysindy's own model,
ten times slower than the rest, is left out of the sweeps), writes the figures (prefix
``comparison_``) and returns the Markdown and the numbers for ``results.json``. The discussion is
composed from the numbers of the run, not written in advance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy.stats import rankdata

from nlrdm.io.write import write_json
from nlrdm.plotting.files import save_figure
from study.front import ALTERNATIVE_RULES, RESOLUTION, alternative_choices
from study.front import explain as explain_front
from study.front import per_dataset as front_per_dataset
from study.front import summary as front_summary
from study.front import table as front_table
from study.harness import (
    METHOD_NAMES,
    NONLINEAR_MODES,
    RIGS,
    VARIANTS,
    DatasetSpec,
    Score,
    comparison_specs,
    is_default_variant,
)
from study.sweep import SWEEPS, SweepRow, evaluate_specs, plot_sweep, run_sweeps, sweep_specs

SWEEP_METHODS = tuple(m for m in METHOD_NAMES if m != "pysindy_model")
NOISE = 0.01
TIE = 0.01
"""Relative difference in median simulation NMSE under which two methods count as tied."""
RESOLUTION_CHECKS = (0.0, 0.1, 0.5, 1.0, 2.0)
"""Resolutions (x noise-only windowed NMSE) the resolved ranking is also reported at."""


@dataclass(frozen=True)
class Plan:
    """How much the comparison runs.

    Parameters
    ----------
    seeds : tuple of int
        Seeds of the comparison datasets (noise realisation and half split).
    sweeps : tuple of (str, str, int)
        Sweeps of :data:`study.sweep.SWEEPS` and the (rig, mode) of the base dataset each runs
        around.
    sweep_seeds : tuple of int
        Seeds per sweep point.
    quick : bool
        The sweeps' reduced values.
    """

    seeds: tuple[int, ...]
    sweeps: tuple[tuple[str, str, int], ...]
    sweep_seeds: tuple[int, ...]
    quick: bool

    @classmethod
    def make(cls, quick: bool) -> Plan:
        """The quick (CI) or full plan."""
        if quick:
            return cls(seeds=(0,), sweeps=(("noise", "replica", 1),), sweep_seeds=(0, 1),
                       quick=True)
        # the library sweep also on the wing's mode 2, whose pylons' quadratic stiffness is
        # outside Eq. 14's library: the only place where a larger library can help
        sweeps = tuple((name, "replica", 1) for name in SWEEPS) + (("library", "wing", 2),)
        return cls(seeds=tuple(range(10)), sweeps=sweeps, sweep_seeds=tuple(range(10)),
                   quick=False)


def sweep_label(name: str, rig: str, mode: int) -> str:
    """Key of a sweep in the results, ``"noise@replica/mode1"``."""
    return f"{name}@{rig}/mode{mode}"


def variant_label(rule: str, split: str) -> str:
    """Key of a (rule, split) in the results, ``"simulation/blocks"``."""
    return f"{rule}/{split}"


def run(plan: Plan, jobs: int = -1, progress: bool = False
        ) -> tuple[list[Score], list[Score], dict[str, list[SweepRow]]]:
    """Scores of the comparison datasets (default rule and split; the other rules and splits),
    and the rows of each sweep by its :func:`sweep_label` (default rule and split), each dataset
    evaluated once."""
    specs = comparison_specs(plan.seeds, noise=NOISE)
    done = evaluate_specs(specs, METHOD_NAMES, jobs=jobs, progress=progress, variants=VARIANTS)
    every = [row for spec in specs for row in done[spec]]
    rows = [row for row in every if is_default_variant(row)]
    variant_rows = [row for row in every if not is_default_variant(row)]
    # every sweep's new datasets in one parallel run (no idle core at the end of each sweep)
    todo = [spec for name, rig, mode in plan.sweeps
            for _, _, spec in sweep_specs(DatasetSpec(rig=rig, mode=mode, noise=NOISE), (name,),
                                          plan.sweep_seeds, plan.quick) if spec not in done]
    done = {**done, **evaluate_specs(list(dict.fromkeys(todo)), SWEEP_METHODS, jobs=jobs,
                                     progress=progress)}
    sweep_rows = {}
    for name, rig, mode in plan.sweeps:
        base = DatasetSpec(rig=rig, mode=mode, noise=NOISE)
        sweep_rows[sweep_label(name, rig, mode)] = run_sweeps(
            base, (name,), plan.sweep_seeds, SWEEP_METHODS, quick=plan.quick, jobs=jobs,
            progress=progress, known=done)
    return rows, variant_rows, sweep_rows


def points_json(rows: Sequence[Score], sweep_rows: dict[str, list[SweepRow]],
                variant_rows: Sequence[Score] = ()) -> dict:
    """``comparison_points.json``: every comparison row (default rule and split), every sweep row
    with its label, and the rows of the other rules and splits (``variants``)."""
    return {"comparison": [row.to_dict() for row in rows],
            "sweeps": [{**row.to_dict(), "sweep_label": label}
                       for label, sub in sweep_rows.items() for row in sub],
            "variants": [row.to_dict() for row in variant_rows]}


def section(out_dir: Path, quick: bool) -> tuple[str, dict]:
    """Run the comparison, write its figures into ``out_dir``, return (Markdown, results).

    ``results`` is ``{"methods": {name: aggregated scores}, "ranking": [...], "ranking_resolved":
    [...], "ranking_resolution": {...}, "front_explanation": {"summary", "datasets", "cases"},
    "datasets": {...}, "sweeps": {...}, "rules": {...}, "variants": {"equation/random": {...},
    ...}, "rule_check": {split: {rule: {...}}}}`` (the first keys for the default rule and split);
    every row is written to ``comparison_points.json`` beside the figures.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plan = Plan.make(quick)
    rows, variant_rows, sweep_rows = run(plan, progress=not quick)
    write_json(out_dir / "comparison_points.json", points_json(rows, sweep_rows, variant_rows))
    results = summarize(rows, sweep_rows, plan)
    results["variants"] = summarize_variants(list(rows) + list(variant_rows))
    results["rule_check"] = rule_check(list(rows) + list(variant_rows))
    figures = write_figures(rows, sweep_rows, plan, out_dir)
    return markdown(results, figures, plan), results


# --- numbers ----------------------------------------------------------------------------------


def aggregate(rows: Sequence[Score]) -> dict:
    """Scores of one method over datasets: medians, means, shares (JSON-ready, no NaN or inf).

    The median simulation NMSE counts an unstable or failed model as infinitely bad; it is
    ``None`` when that median is infinite.
    """
    ok = [r for r in rows if r.error is None]
    simulation = [r.nmse_simulation if r.stable else np.inf for r in ok]
    simulation += [np.inf] * (len(rows) - len(ok))
    return {
        "datasets": len(rows),
        "failed": len(rows) - len(ok),
        "nmse_equation_median": _median([r.nmse_equation for r in ok]),
        "nmse_simulation_median": _median(simulation),
        "nmse_simulation_windowed_median": _median(
            [r.nmse_simulation_windowed if r.nmse_simulation_windowed is not None else np.inf
             for r in ok] + [np.inf] * (len(rows) - len(ok))),
        "stable_share": _mean([float(r.stable) for r in rows]),
        "precision_mean": _mean([r.precision for r in ok]),
        "recall_mean": _mean([r.recall for r in ok]),
        "exact_recovery_share": _mean([float(r.precision == 1.0 and r.recall == 1.0)
                                       for r in ok]),
        "coef_error_direct_median": _median([r.coef_error_direct for r in ok
                                             if r.coef_error_direct is not None]),
        "coef_error_linear_median": _median([r.coef_error_linear for r in ok]),
        "terms_median": _median([len(r.terms) for r in ok]),
        "terms_mean": _mean([float(len(r.terms)) for r in ok]),
        "relevant_terms_mean": _mean([float(len(r.relevant)) for r in rows]),
        "damping_dropped_share": _mean([float(r.forced.get("c", 1.0) == 0.0) for r in ok]),
        "seconds_median": _median([r.seconds for r in rows]),
        "seconds_total": float(sum(r.seconds for r in rows)),
    }


def _median(values: Sequence[float]) -> float | None:
    if not values:
        return None
    value = float(np.median(values))
    return value if np.isfinite(value) else None


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _by(rows: Sequence[Score], method: str) -> list[Score]:
    return [r for r in rows if r.method == method]


def _simulation_key(row: Score) -> float:
    return row.nmse_simulation if row.stable and row.error is None else np.inf


def _windowed_key(row: Score) -> float:
    value = row.nmse_simulation_windowed
    return value if value is not None and row.error is None else np.inf


def _equation_key(row: Score) -> float:
    return row.nmse_equation if row.error is None else np.inf


def ranking(rows: Sequence[Score], methods: Sequence[str], key=_simulation_key) -> list[dict]:
    """Methods by mean rank over datasets of ``key`` (simulation NMSE, unstable last; ties
    averaged)."""
    datasets = list(dict.fromkeys(r.dataset for r in rows))
    ranks = {m: [] for m in methods}
    for name in datasets:
        scores = {r.method: key(r) for r in rows if r.dataset == name}
        values = rankdata([scores[m] for m in methods])
        for m, value in zip(methods, values):
            ranks[m].append(float(value))
    order = sorted(methods, key=lambda m: np.mean(ranks[m]))
    return [{"method": m, "mean_rank": float(np.mean(ranks[m]))} for m in order]


def resolved_ranks(values: Sequence[float], resolution: float) -> np.ndarray:
    """Rank of each value: 1 + how many values are lower by more than ``resolution``.

    Ties are therefore everything the resolution cannot separate, without transitivity (``a`` and
    ``c`` may both tie with ``b`` and not with each other); ``inf`` (diverged) ties with ``inf``
    and is beaten by every finite value.
    """
    v = np.asarray(values, dtype=float)
    return 1 + np.sum(v[None, :] < v[:, None] - resolution, axis=1)


def resolved_ranking(rows: Sequence[Score], methods: Sequence[str], resolution: float = RESOLUTION,
                     key=_windowed_key) -> list[dict]:
    """Methods by mean resolved rank (:func:`resolved_ranks`) of ``key`` over datasets.

    On each dataset the resolution is ``resolution`` times the dataset's noise-only windowed NMSE
    (0 where it is unknown). Each entry: ``method``, ``mean_rank``, ``first_share`` (share of
    datasets where no method is better by more than the resolution), ``beaten`` (datasets where
    some method is).
    """
    datasets = list(dict.fromkeys(r.dataset for r in rows))
    ranks = {m: [] for m in methods}
    for name in datasets:
        sub = {r.method: r for r in rows if r.dataset == name}
        noise = next((r.noise_windows for r in sub.values() if r.noise_windows is not None), 0.0)
        values = resolved_ranks([key(sub[m]) if m in sub else np.inf for m in methods],
                                resolution * noise)
        for m, value in zip(methods, values):
            ranks[m].append(int(value))
    order = sorted(methods, key=lambda m: np.mean(ranks[m]))
    return [{"method": m, "mean_rank": float(np.mean(ranks[m])),
             "first_share": float(np.mean([r == 1 for r in ranks[m]])),
             "beaten": int(sum(r > 1 for r in ranks[m]))} for m in order]


def resolution_context(rows: Sequence[Score]) -> dict:
    """The resolution's factor and, over datasets, the noise-only windowed NMSE and the exact
    equation's windowed NMSE as a multiple of it (medians, extremes; ``None`` if unknown)."""
    per = {r.dataset: r for r in rows if r.noise_windows is not None}
    noise = [r.noise_windows for r in per.values()]
    ratio = [r.truth_windows / r.noise_windows for r in per.values()
             if r.truth_windows is not None and r.noise_windows > 0]
    return {"factor": RESOLUTION, "checks": list(RESOLUTION_CHECKS), "datasets": len(per),
            "noise_windows_median": _median(noise),
            "truth_over_noise_median": _median(ratio),
            "truth_over_noise_min": min(ratio) if ratio else None,
            "truth_over_noise_max": max(ratio) if ratio else None,
            "truth_within_twice_noise": sum(x <= 2.0 for x in ratio)}


@dataclass(frozen=True)
class _Choice:
    """What :func:`resolved_ranking` reads of a model another rule chose on a stored path."""

    dataset: str
    method: str
    nmse_simulation_windowed: float
    noise_windows: float | None
    size: int | None


def rule_check(rows: Sequence[Score], resolution: float = RESOLUTION) -> dict:
    """Every rule of :data:`study.front.ALTERNATIVE_RULES` applied along every method's stored path.

    Per split (the equation rule's rows: each method's path is the same under both rules), per
    rule: the resolved ranking of the chosen models' windowed NMSE (every method following the
    rule), the mean size per method, and ``reproduced``: for the two rules the harness runs, the
    share of rows whose stored-path choice has the run's windowed NMSE (a check of the replay).
    """
    out = {}
    for split in dict.fromkeys(r.split for r in rows):
        sub = [r for r in rows if r.split == split and r.rule == "equation" and r.path]
        if not sub:
            continue
        present = [m for m in METHOD_NAMES if _by(sub, m)]
        run = {(r.dataset, r.method, r.rule): r for r in rows if r.split == split}
        out[split] = {}
        for rule in ALTERNATIVE_RULES:
            chosen = alternative_choices(sub, rule, resolution)
            items = [_Choice(c["dataset"], c["method"], c["nmse_simulation_windowed"],
                             c["noise_windows"], c["size"]) for c in chosen]
            entry = {"ranking_resolved": resolved_ranking(
                         items, present, resolution, key=lambda c: c.nmse_simulation_windowed),
                     "size_mean": {m: _mean([float(c.size) for c in items
                                             if c.method == m and c.size is not None])
                                   for m in present}}
            if rule in ("equation", "simulation"):
                same = [np.isclose(c.nmse_simulation_windowed,
                                   _windowed_key(run[c.dataset, c.method, rule]), rtol=1e-9)
                        for c in items if (c.dataset, c.method, rule) in run]
                entry["reproduced"] = _mean([float(x) for x in same])
            out[split][rule] = entry
    return out


def place(entries: Sequence[dict], method: str = "exhaustive") -> tuple[int, bool]:
    """(place of ``method`` in a ranking, whether it is tied with the first: equal mean rank)."""
    order = [e["method"] for e in entries]
    mine = entries[order.index(method)]["mean_rank"]
    return order.index(method) + 1, mine <= entries[0]["mean_rank"] + 1e-9


def agreement(rows: Sequence[Score], method: str, reference: str = "exhaustive") -> float:
    """Share of datasets where ``method`` selected exactly the terms ``reference`` selected."""
    chosen = {r.dataset: set(r.terms) for r in _by(rows, reference)}
    mine = _by(rows, method)
    return float(np.mean([set(r.terms) == chosen[r.dataset] for r in mine]))


def disagreements(rows: Sequence[Score], method: str, reference: str = "exhaustive") -> dict:
    """Where ``method`` chose other terms than ``reference``: how often larger, better, stable.

    Returns counts over those datasets: ``datasets``, ``more_terms``, ``lower_equation_nmse``,
    ``lower_simulation_nmse`` (unstable counts as worse than anything).
    """
    chosen = {r.dataset: r for r in _by(rows, reference)}
    differ = [(r, chosen[r.dataset]) for r in _by(rows, method)
              if set(r.terms) != set(chosen[r.dataset].terms)]
    return {"datasets": len(differ),
            "more_terms": sum(len(r.terms) > len(e.terms) for r, e in differ),
            "lower_equation_nmse": sum(_equation_key(r) < _equation_key(e) for r, e in differ),
            "lower_simulation_nmse": sum(_simulation_key(r) < _simulation_key(e)
                                         for r, e in differ)}


def summarize(rows: Sequence[Score], sweep_rows: dict[str, list[SweepRow]], plan: Plan) -> dict:
    """``results.json`` content of the comparison (methods and groups present in ``rows``)."""
    present = [m for m in METHOD_NAMES if _by(rows, m)]
    groups = {}
    for rig in RIGS:
        for mode in NONLINEAR_MODES:
            sub = [r for r in rows if r.settings["rig"] == rig and r.settings["mode"] == mode]
            if not sub:
                continue
            groups[f"{rig}/mode{mode}"] = {
                "methods": {m: aggregate(_by(sub, m)) for m in present},
                "max_correlation_median": _median([r.max_correlation for r in sub
                                                   if r.max_correlation is not None]),
                "relevant": sorted({t for r in sub for t in r.relevant}),
                "relevant_outside_library": sorted({t for r in sub
                                                    for t in r.relevant_outside_library}),
            }
    sweeps = {}
    for name, rig, mode in plan.sweeps:
        label = sweep_label(name, rig, mode)
        sub = sweep_rows[label]
        values = list(dict.fromkeys(r.value for r in sub))
        methods = [m for m in present if m in SWEEP_METHODS]
        sweeps[label] = {"parameter": SWEEPS[name].key, "values": values,
                        "points": {str(v): {m: aggregate([r.score for r in sub
                                                          if r.score.method == m and r.value == v])
                                            for m in methods}
                                   for v in values},
                        "ranking_resolved": {str(v): resolved_ranking(
                            [r.score for r in sub if r.value == v], methods) for v in values},
                        "half_seeds_shift": half_seeds_shift([r.score for r in sub],
                                                             plan.sweep_seeds)}
    methods = {m: {**aggregate(_by(rows, m)),
                   "same_terms_as_exhaustive": agreement(rows, m),
                   "where_different": disagreements(rows, m)} for m in present}
    damping_split = {m: {"dropped": _median([_simulation_key(r) for r in _by(rows, m)
                                             if r.error is None and r.forced["c"] == 0.0]),
                         "kept": _median([_simulation_key(r) for r in _by(rows, m)
                                          if r.error is None and r.forced["c"] != 0.0])}
                     for m in present}
    cases = explain_front(rows, "equation", RESOLUTION)
    return {"methods": methods, "ranking": ranking(rows, present),
            "ranking_equation": ranking(rows, present, _equation_key),
            "ranking_resolved": resolved_ranking(rows, present),
            "ranking_resolution": resolution_context(rows),
            "front_explanation": {"rule": "equation", "split": "random", "resolution": RESOLUTION,
                                  "summary": front_summary(cases),
                                  "datasets": front_per_dataset(cases), "cases": cases},
            "datasets": groups,
            "damping_split": damping_split,
            "sweeps": sweeps,
            "rules": {"seeds": list(plan.seeds), "sweep_seeds": list(plan.sweep_seeds),
                      "noise": NOISE, "library": "cubic (Eq. 14)",
                      "ranking": "mean over datasets of the rank of validation simulation NMSE "
                                 "(unstable last, ties averaged)",
                      "ranking_resolved": "mean over datasets of 1 + the number of methods whose "
                                          "windowed simulation NMSE is lower by more than "
                                          f"{RESOLUTION:g} x the dataset's noise-only windowed "
                                          "NMSE",
                      "relevant_term": "RMS of A_true*term over the fitted samples above the "
                                       "noise RMS of the target"}}


def half_seeds_shift(rows: Sequence[Score], seeds: Sequence[int]) -> float | None:
    """How far a median over half the seeds lies from the median over all of them: over every
    (sweep point, method), the median of ``|median(first half) - median(all)| / median(all)``
    of the whole-record simulation NMSE (stable models only; ``None`` with fewer than 2 seeds)."""
    half = set(seeds[:len(seeds) // 2])
    groups: dict = {}
    for r in rows:
        if r.error is None and r.stable:
            point = sorted((k, str(v)) for k, v in r.settings.items() if k != "seed")
            groups.setdefault((tuple(point), r.method), []).append(r)
    shifts = []
    for group in groups.values():
        first = [r.nmse_simulation for r in group if r.settings["seed"] in half]
        every = float(np.median([r.nmse_simulation for r in group]))
        if first and every > 0.0:
            shifts.append(abs(float(np.median(first)) - every) / every)
    return _median(shifts) if half else None


def front_check(rows: Sequence[Score], method: str) -> dict:
    """Where ``method`` simulates better than the exhaustive choice, does the front hold as good?

    Over the datasets where ``method``'s model has a lower whole-record simulation NMSE than the
    exhaustive search's chosen model: ``better`` (their count), ``front_as_good`` (of them, the
    search's best model of the same size, ``SearchResult.best_per_size``, simulates at least as
    well as ``method``'s), ``same_as_front`` (``method``'s model is that front model), and the
    same two counts by the windowed simulation NMSE (``better_windowed``,
    ``front_as_good_windowed``).
    """
    reference = {r.dataset: r for r in _by(rows, "exhaustive")}
    counts = dict.fromkeys(("better", "front_as_good", "same_as_front", "better_windowed",
                            "front_as_good_windowed"), 0)
    for row in _by(rows, method):
        exhaustive = reference.get(row.dataset)
        if exhaustive is None or not exhaustive.front:
            continue
        front = {f["size"]: f for f in exhaustive.front}.get(len(row.terms))
        for key, score, front_key in (("", _simulation_key, "nmse_simulation"),
                                      ("_windowed", _windowed_key, "nmse_simulation_windowed")):
            if score(row) >= score(exhaustive):
                continue
            counts["better" + key] += 1
            value = np.inf if front is None or front[front_key] is None else front[front_key]
            counts["front_as_good" + key] += int(value <= score(row))
            if not key and front is not None:
                counts["same_as_front"] += int(set(front["terms"]) == set(row.terms))
    return counts


def summarize_variants(rows: Sequence[Score]) -> dict:
    """Per (rule, split): ranking by whole-record and by windowed simulation NMSE, aggregates,
    agreement with the exhaustive search and the front check of every method."""
    summary = {}
    for rule, split in VARIANTS:
        sub = [r for r in rows if (r.rule, r.split) == (rule, split)]
        present = [m for m in METHOD_NAMES if _by(sub, m)]
        if not present:
            continue
        summary[variant_label(rule, split)] = {
            "rule": rule, "split": split,
            "ranking": ranking(sub, present),
            "ranking_windowed": ranking(sub, present, _windowed_key),
            "ranking_resolved": resolved_ranking(sub, present),
            "ranking_resolved_checks": {f"{f:g}": resolved_ranking(sub, present, f)
                                        for f in RESOLUTION_CHECKS},
            "front_explanation": front_summary(explain_front(sub, rule, RESOLUTION)),
            "methods": {m: {**aggregate(_by(sub, m)), "same_terms_as_exhaustive": agreement(sub, m),
                            "front_check": front_check(sub, m) if m != "exhaustive" else None}
                        for m in present},
        }
    return summary


# --- figures ----------------------------------------------------------------------------------


def write_figures(rows: Sequence[Score], sweep_rows: dict[str, list[SweepRow]], plan: Plan,
                  out_dir: Path) -> list[tuple[str, str]]:
    """Overview and sweep figures; returns (file name, caption) pairs."""
    figures = [("comparison_overview.png", plot_overview(rows, out_dir / "comparison_overview.png"))]
    for name, rig, mode in plan.sweeps:
        label = sweep_label(name, rig, mode)
        path = out_dir / f"comparison_sweep_{name}_{rig}{mode}.png"
        plot_sweep(sweep_rows[label], SWEEPS[name], path, SWEEP_METHODS)
        figures.append((path.name, f"Sweep of the {SWEEPS[name].label} on the {rig}'s mode {mode}"
                                   f" ({len(plan.sweep_seeds)} seeds per point): median and "
                                   "interquartile band over seeds."))
    return figures


def plot_overview(rows: Sequence[Score], path: Path) -> str:
    """Simulation NMSE of every method on each rig and mode (one dot per seed, median bar)."""
    figure, axes = plt.subplots(len(RIGS), len(NONLINEAR_MODES), figsize=(14, 7.5),
                                constrained_layout=True, sharey=True)
    finite = [r.nmse_simulation for r in rows if _simulation_key(r) < np.inf]
    top = 10.0 * max(finite) if finite else 1.0
    for i, rig in enumerate(RIGS):
        for j, mode in enumerate(NONLINEAR_MODES):
            ax = axes[i, j]
            for k, method in enumerate(METHOD_NAMES):
                sub = [r for r in rows if r.method == method and r.settings["rig"] == rig
                       and r.settings["mode"] == mode]
                values = np.array([_simulation_key(r) for r in sub])
                stable = np.isfinite(values)
                ax.scatter(np.full(stable.sum(), k), np.maximum(values[stable], 1e-6), s=12,
                           alpha=0.6, color=f"C{k}")
                ax.scatter(np.full((~stable).sum(), k), np.full((~stable).sum(), top), marker="x",
                           color="k", s=30)
                if stable.any():
                    ax.hlines(np.median(values), k - 0.3, k + 0.3, color=f"C{k}", lw=2)
            ax.set_yscale("log")
            ax.set_title(f"{rig}, mode {mode}")
            ax.set_xticks(range(len(METHOD_NAMES)), METHOD_NAMES, rotation=45, ha="right",
                          fontsize=8)
            ax.grid(True, axis="y", alpha=0.3)
        axes[i, 0].set_ylabel("whole-record simulation NMSE (%)")
    figure.suptitle("Whole-record validation simulation NMSE per method, the paper's (dots: "
                    "seeds; bar: median; x at the top: unstable)")
    save_figure(figure, path, dpi=110, tight=False)
    return ("Whole-record validation simulation NMSE (integrated from rest, the paper's; "
            "ill-conditioned on a chirp, see the calibration section) of every method on both "
            "rigs and the three nonlinear modes; crosses at the top mark models that diverged "
            "in simulation.")


# --- text -------------------------------------------------------------------------------------


def _pct(value: float | None) -> str:
    return "unstable" if value is None else f"{value:.3g} %"


def _num(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown(results: dict, figures: Sequence[tuple[str, str]], plan: Plan) -> str:
    """The Markdown of the section, from the numbers in ``results``."""
    n = results["methods"]["exhaustive"]["datasets"]
    lines = [
        "## Structure selection compared: exhaustive search, SINDy, forward, backward, orthogonal",
        "",
        f"Every method got the same regression problem on {n} appropriated-burst datasets: the paper "
        f"replica (Eq. 15 simulated in modal space) and the virtual wing rig (FE beam with the "
        f"Eq. 11-12 pylons), modes 1-3, {len(plan.seeds)} seed(s) each, {NOISE:.0%} noise on every "
        "channel, Eq. 14's ten cubic candidates, `c` and `k` always in, one seeded random half "
        "split per dataset (a hash of the problem's arrays is recorded per method and is the same "
        "for all). Each baseline proposes its path of models on the training half and the model is "
        "chosen on it by the exhaustive search's tolerance rule on the validation half; "
        "`pysindy_model` is pysindy's own model (its differentiation, polynomial library and "
        "STLSQ, as `SINDy.fit` runs them, on the `v_r'` equation) on the modal states with the "
        "modal force as control input. A true term is *relevant* when the RMS of its "
        "true contribution over the fitted samples exceeds the noise RMS of the target; precision "
        "and recall are over relevant terms in the library; coefficient errors are relative, of "
        "`c`, `k` and the direct nonlinear terms. The ranking is the mean rank of the validation "
        "simulation NMSE over datasets (unstable models last). Beside it, the *resolved* rank: on "
        "each dataset a method's rank is 1 + the number of methods whose windowed (calibrated) "
        "simulation NMSE is lower than its own by more than the resolution, "
        f"{RESOLUTION:g} x the dataset's noise-only windowed NMSE (what the noise alone gives on "
        "the same validation windows); differences below it are ties. The factor is a declared "
        "convention; the ranking at other factors is given below. In brackets, the share of "
        "datasets where no method is resolvably better.",
        "",
        _ranking_table(results),
        "",
        _dataset_table(results),
        "",
    ]
    for name, caption in figures:
        lines += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    lines += _variants_markdown(results)
    lines += _front_markdown(results)
    lines += ["### Discussion", ""] + [f"- {s}" for s in discussion(results)] + [""]
    return "\n".join(lines)


RULE_TEXT = {"equation": "equation-error rule", "simulation": "simulation rule"}
SPLIT_TEXT = {"random": "random half split", "blocks": "block split"}


def _variants_markdown(results: dict) -> list[str]:
    """The ranking table of every (rule, split), side by side, and the front check."""
    variants = results.get("variants") or {}
    if not variants:
        return []
    lines = [
        "### Both rules, both splits",
        "",
        "Every method is run once per split on the same problem and builds its path on that "
        "split's training half. *Equation-error rule*: the tolerance rule on the validation "
        "equation NMSE along the path (the tables above). *Simulation rule*: every model on the "
        "path (the exhaustive search's: its front, the best model of each size) is refitted on the "
        "training half (pysindy's model keeps its own coefficients), integrated over validation "
        "windows of three cycles, each started from the measured state "
        "(`nlrdm.simulation.shooting`), and the same tolerance rule is applied to that windowed "
        "NMSE (`baselines._path.choose_by_simulation_on_path`, the rule of "
        "`nlrdm.nonlinear.selection.by_simulation`). *Random half split*: half of the instants at "
        "random (the paper's); *block split*: contiguous validation blocks "
        "(`nlrdm.nonlinear.regression.split_blocks`). Ranked by the mean rank of the whole-record "
        "simulation NMSE (integrated from rest over the record, scored on the held-out instants); "
        "the windowed mean rank beside it. Medians over datasets; unstable models count as worst. "
        "The sweeps above use the equation-error rule on the random half split only.",
        "",
    ]
    for label, variant in variants.items():
        lines += [f"**{RULE_TEXT[variant['rule']]}, {SPLIT_TEXT[variant['split']]}** "
                  f"(`{label}`)", "", _variant_table(variant), ""]
    lines += ["Where a method's model simulates better over the whole record than the exhaustive "
              "search's choice, does the search's front (its best model of that size by equation "
              "error) hold one at least as good? (datasets better / of them front as good / of "
              "them the very same model):", "",
              "| method | " + " | ".join(f"`{label}`" for label in variants) + " |",
              "|---|" + "---|" * len(variants)]
    methods = [m for m in METHOD_NAMES if m != "exhaustive"
               and any(m in v["methods"] for v in variants.values())]
    for m in methods:
        cells = []
        for variant in variants.values():
            check = variant["methods"].get(m, {}).get("front_check")
            cells.append("-" if check is None else
                         f"{check['better']} / {check['front_as_good']} / {check['same_as_front']}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def _front_markdown(results: dict) -> list[str]:
    """The default rule's cases where a path method's model simulated better than the search's
    choice: why the rule missed it (per dataset), and the resolved ranking at every factor."""
    explanation = results.get("front_explanation")
    if not explanation:
        return []
    total = explanation["summary"]
    lines = [
        "### Where a path method beat the search's choice: the front, and why the rule missed it",
        "",
        "Under the default rule (equation-error tolerance, random half split), every (dataset, "
        "method) case where a method's model simulates better than the exhaustive search's "
        "choice over the whole record, or by the windowed error by more than the resolution. Per "
        "dataset, the best such method (several named: the same model); the search's choice (the "
        "smallest front size within the threshold, best validation equation NMSE x (1 + 0.05) + "
        "1e-4 %); the front's model of the winner's size, and whether it is the winner's subset; "
        "*resolved?*: whether the windowed error puts the winner ahead of the choice by more than "
        "the resolution; the front's model with the lowest whole-record error (the one that "
        "would have won); the reason. Every case, with its numbers, is in `results.json` under "
        "`front_explanation.cases`.",
        "",
        _front_sentence(total) + _front_groups(total, results.get("datasets") or {}),
        "",
    ]
    if explanation["datasets"]:
        lines += [front_table(explanation["datasets"]), ""]
    lines += _resolution_table(results.get("variants") or {}) + [""]
    lines += _rule_check_markdown(results.get("rule_check") or {})
    return lines


RULE_CHECK_TEXT = {"equation": "equation-error tolerance (the default)",
                   "simulation": "windowed-error tolerance (`--select simulation`)",
                   "simulation_noise": f"windowed error within {RESOLUTION:g} x the noise-only "
                                       "score of the best"}


def _rule_check_markdown(check: dict) -> list[str]:
    """Every method's stored path chosen along by each rule: where the exhaustive search ranks."""
    if not check:
        return []
    lines = ["Would another rule put the search first? Each method's path (the search's: its front) "
             "as the run scored it, chosen along by each rule, every method following the same "
             "rule; ranked by the resolved windowed ranking. *Replayed*: share of the run's rows "
             "the replay of the harness' own rules reproduces. The noise-relative tolerance takes "
             "the smallest size whose windowed NMSE is within "
             f"{RESOLUTION:g} x the record's noise-only score of the path's best: a term is kept "
             "only when it lowers the calibrated error by more than the resolution.", "",
             "| split | rule | exhaustive: place (mean rank) | first (mean rank) | mean size: "
             "exhaustive / forward | replayed |", "|---|---|---|---|---|---|"]
    for split, rules in check.items():
        for rule, entry in rules.items():
            entries = entry["ranking_resolved"]
            where, tied = place(entries)
            mine = next(e for e in entries if e["method"] == "exhaustive")
            sizes = entry["size_mean"]
            replay = entry.get("reproduced")
            lines.append(
                f"| {SPLIT_TEXT[split]} | {RULE_CHECK_TEXT[rule]} | "
                f"{where}{' (tied first)' if tied and where > 1 else ''} "
                f"({mine['mean_rank']:.2f}) | {entries[0]['method']} "
                f"({entries[0]['mean_rank']:.2f}) | {_num(sizes.get('exhaustive'))} / "
                f"{_num(sizes.get('forward'))} | {'-' if replay is None else f'{replay:.2f}'} |")
    return lines + [""]


def _front_sentence(total: dict) -> str:
    """The summary of the front explanation in one sentence, from its counts."""
    if not total["cases"]:
        return "No path method's model simulated better than the search's choice."
    reasons = total["reasons"]
    text = {"smaller_size": "the rule picked a smaller size (the front held the winner's size, "
                            "as good, within the tolerance)",
            "larger_size": "the rule picked a larger size (the equation error rejected the "
                           "front's model of the winner's size)",
            "subset_differs": "the front's subset of that size differs and simulates worse",
            "own_coefficients": "the same subset with the method's own coefficients"}
    parts = [f"{reasons[r]['cases']} {text[r]} ({reasons[r]['windowed_resolved']} resolved)"
             for r in text if reasons[r]["cases"]]
    return (f"{total['cases']} cases on {total['datasets']} datasets ({total['whole_better']} "
            f"better over the whole record); the windowed error resolves the winner as better in "
            f"{total['windowed_resolved']} of them, the other {total['below_resolution']} are "
            f"below the resolution (or the windowed error puts the search's choice ahead). By "
            f"reason: {'; '.join(parts)}.")


def _front_groups(total: dict, groups: dict) -> str:
    """Where the cases lie (rig and mode), and which of those miss relevant terms in the library."""
    where = total.get("groups") or {}
    if not where:
        return ""
    outside = {g: groups[g]["relevant_outside_library"] for g in where
               if g in groups and groups[g]["relevant_outside_library"]}
    text = (" The cases lie on " + ", ".join(f"{g} ({n})" for g, n in where.items()) + ".")
    if outside:
        text += (" Relevant true terms outside the library on "
                 + "; ".join(f"{g}: {', '.join(t)}" for g, t in outside.items())
                 + f": {sum(where[g] for g in outside)} of the {total['cases']} cases are there, "
                 "where larger models of the library's cubic terms stand in for the missing "
                 "ones: more terms simulate better there, and the tolerance rule, which asks the "
                 "equation error for a gain, takes the smaller model.")
    return text


def _resolution_table(variants: dict) -> list[str]:
    """Place of the exhaustive search, and the leader, by the resolved ranking at each factor."""
    rows = [(label, v) for label, v in variants.items() if v.get("ranking_resolved_checks")]
    if not rows:
        return []
    factors = list(rows[0][1]["ranking_resolved_checks"])
    lines = ["Resolved ranking (windowed simulation NMSE, ties below the factor x the noise-only "
             "score) at every factor: place of the exhaustive search (its mean rank; the first's "
             "mean rank and name). Factor 0 is the strict order (ties only when equal).", "",
             "| rule/split | " + " | ".join(f"x {f}" for f in factors) + " |",
             "|---|" + "---|" * len(factors)]
    for label, v in rows:
        cells = []
        for f in factors:
            entries = v["ranking_resolved_checks"][f]
            where, tied = place(entries)
            mine = next(e for e in entries if e["method"] == "exhaustive")["mean_rank"]
            first = entries[0]
            cells.append(f"{where}{' (tied first)' if tied and where > 1 else ''} "
                         f"({mine:.2f}; {first['method']} {first['mean_rank']:.2f})")
        lines.append(f"| `{label}` | " + " | ".join(cells) + " |")
    return lines


def _variant_table(variant: dict) -> str:
    head = ("| rank | method | mean rank | mean rank windowed | mean rank windowed, resolved "
            "(first on) | median windowed simulation NMSE | "
            "median whole-record simulation NMSE | median equation NMSE | mean terms | stable | "
            "same terms as exhaustive |")
    windowed = {e["method"]: e["mean_rank"] for e in variant["ranking_windowed"]}
    resolved = {e["method"]: e for e in variant.get("ranking_resolved", ())}
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for place, entry in enumerate(variant["ranking"], start=1):
        a = variant["methods"][entry["method"]]
        lines.append(
            f"| {place} | {entry['method']} | {entry['mean_rank']:.2f} | "
            f"{windowed[entry['method']]:.2f} | {_resolved_cell(resolved.get(entry['method']))} | "
            f"{_pct(a['nmse_simulation_windowed_median'])} | "
            f"{_pct(a['nmse_simulation_median'])} | {_pct(a['nmse_equation_median'])} | "
            f"{_num(a['terms_mean'])} | {_num(a['stable_share'])} | "
            f"{_num(a['same_terms_as_exhaustive'])} |")
    return "\n".join(lines)


def _resolved_cell(entry: dict | None) -> str:
    """``"1.35 (82 %)"``: mean resolved rank and the share of datasets where it is first."""
    if entry is None:
        return "-"
    return f"{entry['mean_rank']:.2f} ({100 * entry['first_share']:.0f} %)"


def _ranking_table(results: dict) -> str:
    head = ("| rank | method | mean rank | mean rank windowed, resolved (first on) | "
            "median equation NMSE | median simulation NMSE | "
            "stable | precision | recall | exact | direct coef. error | c, k error | "
            "same terms as exhaustive | median s |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    resolved = {e["method"]: e for e in results.get("ranking_resolved", ())}
    for place, entry in enumerate(results["ranking"], start=1):
        a = results["methods"][entry["method"]]
        lines.append(
            f"| {place} | {entry['method']} | {entry['mean_rank']:.2f} | "
            f"{_resolved_cell(resolved.get(entry['method']))} | "
            f"{_pct(a['nmse_equation_median'])} | {_pct(a['nmse_simulation_median'])} | "
            f"{_num(a['stable_share'])} | {_num(a['precision_mean'])} | {_num(a['recall_mean'])} | "
            f"{_num(a['exact_recovery_share'])} | {_num(a['coef_error_direct_median'], 3)} | "
            f"{_num(a['coef_error_linear_median'], 3)} | {_num(a['same_terms_as_exhaustive'])} | "
            f"{_num(a['seconds_median'], 3)} |")
    return "\n".join(lines)


def _dataset_table(results: dict) -> str:
    methods = list(results["methods"])
    lines = ["Median validation simulation NMSE (mean recall) per rig and mode:", "",
             "| dataset | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
    for name, group in results["datasets"].items():
        cells = [f"{_pct(group['methods'][m]['nmse_simulation_median'])} "
                 f"({_num(group['methods'][m]['recall_mean'])})" for m in methods]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def discussion(results: dict) -> list[str]:
    """Sentences on who wins where, by how much and why, from the numbers."""
    return (_overall(results) + _per_dataset(results) + _library_and_correlation(results)
            + _damping(results) + _sweep_sentences(results) + _time(results) + _trust(results))


def _trust(results: dict) -> list[str]:
    """Rules, splits and the front check: which method to trust, and when (from the numbers)."""
    variants = results.get("variants") or {}
    if not variants:
        return []
    sentences = []
    places = []
    for label, v in variants.items():
        order = [e["method"] for e in v["ranking"]]
        leader = order[0]
        place = order.index("exhaustive") + 1
        places.append(place)
        a, lead = v["methods"]["exhaustive"], v["methods"][leader]
        places_text = ("the exhaustive search leads" if place == 1 else
                       f"{leader} leads (mean rank {v['ranking'][0]['mean_rank']:.2f}, median "
                       f"whole-record {_pct(lead['nmse_simulation_median'])}, windowed "
                       f"{_pct(lead['nmse_simulation_windowed_median'])}), the exhaustive search "
                       f"places {place} of {len(order)}")
        sentences.append(
            f"`{label}`: {places_text}; exhaustive median whole-record simulation NMSE "
            f"{_pct(a['nmse_simulation_median'])}, windowed {_pct(a['nmse_simulation_windowed_median'])}, "
            f"{_num(a['terms_mean'])} terms on average; last {order[-1]}.")
    for split in ("random", "blocks"):
        eq, sim = variants.get(f"equation/{split}"), variants.get(f"simulation/{split}")
        if not (eq and sim):
            continue
        parts = []
        for m in ("exhaustive", *[x for x in SWEEP_METHODS if x != "exhaustive"]):
            if m in eq["methods"] and m in sim["methods"]:
                before, after = (eq["methods"][m]["nmse_simulation_median"],
                                 sim["methods"][m]["nmse_simulation_median"])
                parts.append(f"{m} {_pct(before)} -> {_pct(after)}")
        sentences.append(f"Choosing by the windowed simulation error instead of the equation error "
                         f"({SPLIT_TEXT[split]}), median whole-record simulation NMSE: "
                         + ", ".join(parts) + ".")
    better = front = same = 0
    for v in variants.values():
        for m, a in v["methods"].items():
            if a.get("front_check") and m in SWEEP_METHODS:
                better += a["front_check"]["better"]
                front += a["front_check"]["front_as_good"]
                same += a["front_check"]["same_as_front"]
    if better:
        verdict = ("so where a path method beat the exhaustive choice it was mostly the size the "
                   "rule picked, not a subset the search missed" if front >= better / 2 else
                   "so there the path methods found subsets that validate worse in equation error "
                   "but simulate better: the equation error's best subset of a size is not the "
                   "simulation's")
        sentences.append(
            f"Front check, over every rule and split: in {better} (dataset, path method) cases a "
            f"path method's model simulated better over the whole record than the exhaustive "
            f"choice; in {front} of them the search's front held a model of the same size at least "
            f"as good ({same} the very same model), {verdict}.")
    poor = [n for n, g in results["datasets"].items()
            if all((a["nmse_simulation_median"] or np.inf) > 5.0 for a in g["methods"].values())]
    leads = sum(p == 1 for p in places)
    leaders = sorted({v["ranking"][0]["method"] for v in variants.values()})
    last = sorted({v["ranking"][-1]["method"] for v in variants.values()})
    windowed = [a["nmse_simulation_windowed_median"] for v in variants.values()
                for m, a in v["methods"].items()
                if m in SWEEP_METHODS and a["nmse_simulation_windowed_median"] is not None]
    ratio = max(windowed) / min(windowed) if windowed and min(windowed) > 0 else float("inf")
    advice = (f"Which to trust: by the whole-record error the exhaustive search leads under "
              f"{leads} of the {len(places)} rules and splits (its place: "
              f"{', '.join(f'{label} {p}' for label, p in zip(variants, places))}; leaders: "
              f"{', '.join(leaders)}), but that error is ill-conditioned (the calibration "
              "section's whole-record column: integrated from rest, a small stiffness error "
              "drifts in phase over a chirp, the exact equation included), and the median "
              "windowed NMSE of the methods that choose on the shared problem differ by a factor "
              f"{ratio:.3g} at most.")
    advice += " " + _resolved_verdict(results, variants)
    sentences.append(advice)
    advice = ""
    if len(last) == 1:
        advice += (f"{last[0]} ranks last under every rule and split: a pipeline of its own "
                   "(its differentiation, its thresholds on every column, c included) is the one "
                   "not to trust.")
    if poor:
        advice += (f" No model should be trusted for simulation on {', '.join(poor)}: every method "
                   "simulates above 5 % over the whole record there while its equation error is "
                   "small, so a good equation error alone is no licence to simulate.")
    if not advice:
        return sentences
    sentences.append(advice.strip())
    return sentences


def _resolved_verdict(results: dict, variants: dict) -> str:
    """Where the exhaustive search stands on the resolved windowed ranking, and what to do."""
    context = results.get("ranking_resolution") or {}
    resolved = {label: place(v["ranking_resolved"]) for label, v in variants.items()
                if v.get("ranking_resolved")}
    if not resolved:
        return ""
    text = ("By the resolved windowed ranking (ties below "
            f"{context.get('factor', RESOLUTION):g} x the noise-only score"
            + (f", whose median is {_pct(context['noise_windows_median'])}; the exact equation "
               f"reads {context['truth_over_noise_min']:.3g} to "
               f"{context['truth_over_noise_max']:.3g} times the noise-only score, median "
               f"{context['truth_over_noise_median']:.3g}, within twice it on "
               f"{context['truth_within_twice_noise']} of {context['datasets']} datasets"
               if context.get("truth_over_noise_median") is not None else "")
            + ") the exhaustive search places "
            + ", ".join(f"{label} {where}{' (tied first)' if tied and where > 1 else ''}"
                        for label, (where, tied) in resolved.items()) + ".")
    default = variants.get("equation/random")
    if default and default.get("ranking_resolved"):
        entries = default["ranking_resolved"]
        mine = next(e for e in entries if e["method"] == "exhaustive")
        where, tied = place(entries)
        n = default["methods"]["exhaustive"]["datasets"]
        head = entries[0]
        explanation = (results.get("front_explanation") or {}).get("summary") or {}
        if where == 1 or tied:
            text += (f" Under the default rule it is first or tied first (mean resolved rank "
                     f"{mine['mean_rank']:.2f}, no method resolvably better on "
                     f"{n - mine['beaten']} of {n} datasets)")
            if explanation.get("cases"):
                text += (f": of the {explanation['cases']} (dataset, method) cases where a path "
                         "method's model simulated better (table above), the windowed error "
                         f"resolves {explanation['windowed_resolved']}")
            text += "."
        else:
            text += (f" Under the default rule it is not first: mean resolved rank "
                     f"{mine['mean_rank']:.2f} against {head['mean_rank']:.2f} ({head['method']}); "
                     f"some method is resolvably better on {mine['beaten']} of {n} datasets.")
            reasons = explanation.get("reasons") or {}
            size = sum(reasons.get(r, {}).get("windowed_resolved", 0)
                       for r in ("smaller_size", "larger_size"))
            total = explanation.get("windowed_resolved", 0)
            if total:
                text += (f" Of the {total} resolved (dataset, method) cases, {size} are the size "
                         "the equation-error rule picked from a front that held the winner's "
                         f"model or one as good, {total - size} a different subset or coefficients "
                         "(table above)" + (": the search's front is not the weakness, its "
                                            "equation-error tolerance is." if size >= total / 2
                                            else ": there the equation error's best subset of a "
                                            "size is not the simulation's."))
    text += " " + _rule_check_verdict(results.get("rule_check") or {}, context)
    return text.strip()


def _rule_check_verdict(check: dict, context: dict) -> str:
    """What replaying the rules along every path says, and the advice that follows from it."""
    if not check:
        return ""
    places = {(split, rule): place(entry["ranking_resolved"])
              for split, rules in check.items() for rule, entry in rules.items()}
    rules = list(dict.fromkeys(rule for _, rule in places))

    def where(split: str, rule: str) -> str:
        number, tied = places[split, rule]
        return f"{number}{' (tied first)' if tied and number > 1 else ''}"

    text = ("Replaying each rule along every method's path (every method following it), the "
            "exhaustive search places "
            + " and ".join(" / ".join(where(split, rule) for rule in rules
                                      if (split, rule) in places)
                           + f" on the {SPLIT_TEXT[split]}" for split in check)
            + f" (rules: {' / '.join(RULE_CHECK_TEXT[rule] for rule in rules)}).")
    first = [(split, rule) for (split, rule), (where, tied) in places.items()
             if (where == 1 or tied) and (split, rule) != ("random", "equation")]
    default = places.get(("random", "equation"))
    if default and (default[0] == 1 or default[1]):
        return text + (" An engineer can take the search's model under the default rule, and "
                       "should judge any model by the windowed error, not the whole-record one.")
    if first:
        text += (" So the search's front does hold the winning models, and a rule that reads "
                 "the calibrated error or validates on contiguous blocks finds them (the search "
                 f"is first under {len(first)} of the other {len(places) - 1} rule and split "
                 "pairs): an engineer should choose along the front that way "
                 "(`--select simulation`, `--split blocks`), or at least compare the front's "
                 "neighbouring sizes by the windowed error, before using a model to predict.")
        if context.get("truth_within_twice_noise") is not None:
            text += (" The default stays the equation-error tolerance on the random half split: "
                     "the windowed error reads the exact equation within twice the noise-only "
                     f"score on only {context['truth_within_twice_noise']} of "
                     f"{context['datasets']} datasets here; in its calibrated band the "
                     "windowed error recovers known sparse supports on integrated records no "
                     "more often than the equation error (`python -m study.recovery`, both "
                     "splits); and as the default it refuses a true hidden quadratic stiffness "
                     "whose windowed error rises by 5 % (the evidence: "
                     "`nlrdm.nonlinear.selection.rules.DEFAULT_SELECT`).")
    return text


def _damping(results: dict) -> list[str]:
    """Methods that lost the linear damping term, and what that cost in simulation."""
    sentences = []
    for method, a in results["methods"].items():
        share = a.get("damping_dropped_share") or 0.0
        if share == 0.0:
            continue
        split = results["damping_split"][method]
        sentences.append(
            f"{method} set the damping c to zero on {100 * share:.0f} % of the datasets: its "
            "sparsity threshold acts on the v_r column too, and the damping force is small beside "
            "the stiffness force, while the other methods keep c and k in every model. Median "
            f"simulation NMSE {_pct(split['dropped'])} where it dropped c, "
            f"{_pct(split['kept'])} where it kept it.")
    return sentences


def _overall(results: dict) -> list[str]:
    ranking = results["ranking"]
    methods = results["methods"]
    best_rank = ranking[0]["mean_rank"]
    leaders = [e["method"] for e in ranking if e["mean_rank"] <= best_rank + 1e-9]
    worst = ranking[-1]["method"]
    place = [e["method"] for e in ranking].index("exhaustive") + 1
    medians = ", ".join(f"{m} {_pct(methods[m]['nmse_simulation_median'])}"
                        for m in dict.fromkeys(leaders + ["exhaustive", worst]))
    same = sorted(((m, a["same_terms_as_exhaustive"]) for m, a in methods.items()
                   if m != "exhaustive"), key=lambda x: -x[1])
    agree = ", ".join(f"{m} {100 * s:.0f} %" for m, s in same)
    return [
        f"Overall, the best mean rank in simulation error is {best_rank:.2f} "
        f"({', '.join(leaders)}{', tied' if len(leaders) > 1 else ''}) and the worst "
        f"{ranking[-1]['mean_rank']:.2f} ({worst}); the exhaustive search places {place} of "
        f"{len(ranking)}. Median simulation NMSE: {medians}.",
        _equation_sentence(results),
        f"How often each method chose exactly the exhaustive search's terms: {agree}. Where they "
        "agree the scores are identical (same refit on the same half), so the differences in the "
        "tables come from the remaining datasets only.",
        "Where a method chose differently from the exhaustive search (datasets; of them with more "
        "terms / lower validation equation NMSE / lower simulation NMSE): "
        + "; ".join(f"{m} {d['datasets']} ({d['more_terms']} / {d['lower_equation_nmse']} / "
                    f"{d['lower_simulation_nmse']})"
                    for m, d in ((m, methods[m]["where_different"]) for m in methods
                                 if m != "exhaustive") if d["datasets"]) + ".",
    ]


def _equation_sentence(results: dict) -> str:
    order = [e["method"] for e in results["ranking_equation"]]
    ranks = {e["method"]: e["mean_rank"] for e in results["ranking_equation"]}
    terms = ", ".join(f"{m} {results['methods'][m]['terms_mean']:.2f}" for m in order
                      if results["methods"][m]["terms_mean"] is not None)
    return (f"By validation equation error the order is "
            f"{', '.join(f'{m} ({ranks[m]:.2f})' for m in order)}. The shared rule takes the "
            "smallest model within the tolerance of the best validation NMSE, so a path that offers "
            "a larger model with a marginally lower error ranks above the exhaustive search's "
            f"smallest acceptable model on this score; mean number of nonlinear terms: {terms}.")


def _per_dataset(results: dict) -> list[str]:
    sentences = []
    for name, group in results["datasets"].items():
        scores = {m: a["nmse_simulation_median"] for m, a in group["methods"].items()}
        stable = {m: s for m, s in scores.items() if s is not None}
        if not stable:
            sentences.append(f"{name}: every method's median model diverged in simulation.")
            continue
        best = min(stable, key=stable.get)
        tied = [m for m, s in stable.items() if s <= stable[best] * (1 + TIE)]
        worst = max(scores, key=lambda m: np.inf if scores[m] is None else scores[m])
        recall = {m: a["recall_mean"] for m, a in group["methods"].items()
                  if a["recall_mean"] is not None}
        text = (f"{name}: lowest median simulation NMSE {_pct(stable[best])} "
                f"({', '.join(tied)}{' tied' if len(tied) > 1 else ''})")
        spread_ok = scores[worst] is not None and scores[worst] <= stable[best] * (1 + 5 * TIE)
        if worst in tied or spread_ok:
            text += f"; every method within {100 * (1 + 5 * TIE) - 100:.0f} % of it"
        else:
            text += f"; worst {worst} ({_pct(scores[worst])}"
            if scores[worst] is not None and stable[best] > 0:
                text += f", {scores[worst] / stable[best]:.3g} times the best"
            text += ")"
        text += (f". Mean recall from {min(recall.values()):.2f} to {max(recall.values()):.2f};"
                 f" exhaustive {_num(recall.get('exhaustive'))}.")
        if stable[best] > 5.0 and min(recall.values()) > 0.99:
            missing = group["relevant_outside_library"]
            text += (" Every method recovered every relevant term of the library, yet the "
                     "simulation error stays above 5 %: " +
                     (f"relevant terms outside the library ({', '.join(missing)}) are missing from "
                      "every model." if missing else "it does not come from the choice of terms."))
        sentences.append(text)
    return sentences


def _library_and_correlation(results: dict) -> list[str]:
    sentences = []
    outside = {n: g["relevant_outside_library"] for n, g in results["datasets"].items()
               if g["relevant_outside_library"]}
    if outside:
        listing = "; ".join(f"{n}: {', '.join(t)}" for n, t in outside.items())
        precision = {n: _mean([a["precision_mean"] for a in g["methods"].values()
                               if a["precision_mean"] is not None])
                     for n, g in results["datasets"].items()}
        inside = [precision[n] for n in results["datasets"] if n not in outside]
        sentences.append(
            "Relevant true terms outside Eq. 14's cubic library (the pylons' quadratic stiffness "
            f"projected on the modes) on {listing}. No selection method can pick them; correlated "
            "cubic cross terms take up their contribution instead. Mean precision over methods "
            f"there: {', '.join(f'{n} {precision[n]:.2f}' for n in outside)}"
            + (f", against {np.mean(inside):.2f} on the other datasets." if inside else "."))
    groups = results["datasets"]
    correlated = max(groups, key=lambda n: groups[n]["max_correlation_median"] or 0.0)
    loose = min(groups, key=lambda n: groups[n]["max_correlation_median"] or 0.0)
    precision = {n: np.mean([a["precision_mean"] for a in g["methods"].values()
                             if a["precision_mean"] is not None]) for n, g in groups.items()}
    text = (f"Correlated candidates: the largest correlation between two candidate columns is "
            f"highest on {correlated} (median {groups[correlated]['max_correlation_median']:.3f}; "
            f"mean precision over methods {precision[correlated]:.2f}) and lowest on {loose} "
            f"({groups[loose]['max_correlation_median']:.3f}; precision {precision[loose]:.2f}). ")
    sentences.append(text + _correlated_verdict(groups[correlated]["methods"]))
    return sentences


def _correlated_verdict(methods: dict) -> str:
    """How the path methods (same problem, same rule) compared with the exhaustive search there."""
    reference = methods["exhaustive"]
    paths = {m: a for m, a in methods.items() if m in SWEEP_METHODS and m != "exhaustive"
             and a["recall_mean"] is not None and reference["recall_mean"] is not None}
    lower_recall = [m for m, a in paths.items() if a["recall_mean"] < reference["recall_mean"] - 1e-9]
    lower_precision = [m for m, a in paths.items()
                       if a["precision_mean"] < reference["precision_mean"] - 1e-9]
    higher = [m for m, a in paths.items() if a["recall_mean"] > reference["recall_mean"] + 1e-9
              or a["precision_mean"] > reference["precision_mean"] + 1e-9]
    if not (lower_recall or lower_precision or higher):
        return ("There every path method matched the exhaustive search's precision and recall: "
                "correlation alone did not separate the methods.")
    parts = []
    if lower_recall:
        parts.append(f"lower recall than the exhaustive search: {', '.join(lower_recall)}")
    if lower_precision:
        parts.append(f"lower precision: {', '.join(lower_precision)}")
    if higher:
        parts.append(f"higher precision or recall than the exhaustive search: {', '.join(higher)}"
                     " (the best-validating subset of a nearly collinear library need not be the "
                     "true one)")
    return ("There, " + "; ".join(parts) + ". With nearly collinear monomials a greedy or "
            "thresholded path can commit early to a substitute for a true term; the exhaustive "
            "search compares the substitutes directly on the validation half.")


def _sweep_sentences(results: dict) -> list[str]:
    sentences = ["The sweeps (the equation rule, the random half split) at their two ends: at each "
                 "seed the methods are ranked by the windowed simulation error at the comparison's "
                 "resolution (methods the noise cannot separate tie), and the mean resolved rank "
                 "over the seeds is given; the median whole-record simulation NMSE, the paper's "
                 "measure, follows. Such medians move with the sample: "
                 + _half_seeds_text(results) + "a lowest median is a weaker verdict than the "
                 "resolved rank."]
    for name, sweep in results["sweeps"].items():
        values = sweep["values"]
        parts = []
        for value in (values[0], values[-1]):
            point = sweep["points"][str(value)]
            recall = {m: a["recall_mean"] for m, a in point.items() if a["recall_mean"] is not None}
            sim = {m: a["nmse_simulation_median"] for m, a in point.items()}
            stable = {m: s for m, s in sim.items() if s is not None}
            if not recall:
                parts.append(f"at {value} no method could be run ({_first_error(point)})")
                continue
            top, bottom = max(recall.values()), min(recall.values())
            relevant = point["exhaustive"]["relevant_terms_mean"] if "exhaustive" in point else None
            if relevant == 0.0:
                part = f"at {value} no true term stands above the noise (recall is vacuous)"
            elif top - bottom < 1e-9:
                part = f"at {value} every method's mean recall is {top:.2f}"
            else:
                best_recall = [m for m, r in recall.items() if r >= top - 1e-9]
                part = (f"at {value} the best mean recall is {top:.2f} ({', '.join(best_recall)}),"
                        f" the lowest {bottom:.2f} ({min(recall, key=recall.get)})")
            part += _resolved_sweep_part(sweep["ranking_resolved"][str(value)])
            if stable:
                low = min(stable.values())
                best = [m for m, v in stable.items() if v <= low * (1 + TIE)]
                part += (f"; the lowest median whole-record simulation NMSE {_pct(low)} "
                         f"({', '.join(best)}{' tied' if len(best) > 1 else ''})")
                if "exhaustive" in sim and "exhaustive" not in best:
                    part += f", exhaustive {_pct(sim['exhaustive'])}"
            unstable = [m for m, a in point.items() if (a["stable_share"] or 0.0) < 1.0]
            if unstable:
                part += f"; not always stable: {', '.join(unstable)}"
            parts.append(part)
        sentences.append(f"Sweep '{name}' ({sweep['parameter']}): " + "; ".join(parts) + ".")
    return sentences


def _half_seeds_text(results: dict) -> str:
    shifts = [sweep["half_seeds_shift"] for sweep in results["sweeps"].values()
              if sweep["half_seeds_shift"] is not None]
    seeds = len(results["rules"]["sweep_seeds"])
    if not shifts:
        return ""
    spread = (f"{100 * min(shifts):.0f} %" if len(shifts) == 1 else
              f"{100 * min(shifts):.0f} to {100 * max(shifts):.0f} % (sweep by sweep)")
    half = seeds // 2
    return (f"over each sweep's points and methods, the median over its first {half} "
            f"seed{'s' if half > 1 else ''} lies a median {spread} from the median over all "
            f"{seeds}, so ")


def _resolved_sweep_part(entries: Sequence[dict]) -> str:
    """The methods first by the windowed error's resolved rank at a sweep point, and the rest's
    mean ranks."""
    top = entries[0]["mean_rank"]
    first = [e["method"] for e in entries if e["mean_rank"] <= top + 1e-9]
    rest = ", ".join(f"{e['method']} {e['mean_rank']:.1f}" for e in entries
                     if e["method"] not in first)
    return (f"; first by the windowed simulation error at {RESOLUTION:g} x the noise-only "
            f"resolution: {', '.join(first)} (mean resolved rank over seeds {top:.1f}"
            + (f"; then {rest})" if rest else ")"))


def _first_error(point: dict) -> str:
    return "dataset generation failed" if any(a["failed"] for a in point.values()) else "no data"


def _time(results: dict) -> list[str]:
    seconds = {m: a["seconds_median"] for m, a in results["methods"].items()}
    fastest = min(seconds, key=seconds.get)
    slowest = max(seconds, key=seconds.get)
    others = float(np.median([s for m, s in seconds.items() if m != "exhaustive"]))
    verdict = ("no more than" if seconds["exhaustive"] <= others else
               f"{seconds['exhaustive'] / others:.1f} times")
    return [f"Time per dataset (median): exhaustive {seconds['exhaustive']:.3f} s for all 2^10 "
            f"subsets, fastest {fastest} {seconds[fastest]:.3f} s, slowest {slowest} "
            f"{seconds[slowest]:.3f} s; the exact search costs {verdict} the median heuristic "
            f"({others:.3f} s) on Eq. 14's library."]
