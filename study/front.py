"""Why the search's rule missed a model of its front that simulates better than its choice.

The exhaustive search holds the best model of every size by the validation equation error (its
front, recorded per dataset with each model's equation, windowed and whole-record simulation
NMSE: :func:`study.harness.scored_front`). Its rule takes one of them. Where a path method's model
simulates better than the search's choice, :func:`explain` says which model of the front would
have won and why the rule did not take it:

* ``"smaller_size"``: the winner is larger, the front holds a model of the winner's size that
  simulates at least as well (often the very same subset), and that size lowered the rule's score
  by less than the tolerance, so the rule took the smallest size within it;
* ``"larger_size"``: the winner is smaller; the front's model of that size scores above the rule's
  threshold (the rule's score rejects it), so the rule went on to a larger size;
* ``"subset_differs"``: the front's model of the winner's size is another subset, better by the
  rule's score, worse in simulation: the best subset of a size by equation error is not the
  simulation's (or the front holds no model of that size);
* ``"own_coefficients"``: the same subset, with the method's own coefficients (pysindy's model),
  not the training-half refit.

Each case also says whether the calibrated windowed error *resolves* the winner as better: its
windowed NMSE lower than the choice's by more than the resolution (``resolution`` times the
record's noise-only windowed NMSE, :func:`study.harness.noise_only_windows`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from nlrdm.nonlinear.selection.by_simulation import SIMULATION_TOLERANCE
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE, tolerance_threshold

RESOLUTION = 0.1
"""Resolution of the windowed simulation error, in units of the record's noise-only windowed NMSE.

Two models whose windowed NMSE differ by less than ``RESOLUTION`` times what the measurement
noise alone gives on the same validation windows (``Score.noise_windows``, the calibration's
noise-only score) are tied in the resolved ranking (:func:`study.comparison.resolved_ranking`).

Chosen by the dynamic known-sparse recovery (:func:`study.recovery.run_recovery`, 36 cases, white
and coloured noise, random half split), where the rule "smallest size whose windowed NMSE is
within factor x the noise-only score of the front's best" was replayed at factors 0 to 1
(``factor_rates``): the true support in 11 % / 11 % of the cases (white / coloured) at 0, 67 % /
53 % at 0.01, 89 % / 69 % at 0.05, 97 % / 78 % at 0.1, 100 % / 75 % at 0.2, 92 % / 64 % at 0.5,
75 % / 42 % at 1. Below 0.1 the differences a tie would ignore are what spurious terms (fitted
noise) buy; above it they include what weak true terms buy (at 1, a cubic term of 5 % of the
linear force is tied away at 2-5 % noise). 0.1 is where the windowed error separates the two
best, so it is taken as what the data resolve; the report also ranks at
:data:`study.comparison.RESOLUTION_CHECKS` times the noise-only score (0: the strict order).
"""

REASONS = ("smaller_size", "larger_size", "subset_differs", "own_coefficients")
"""Why the rule missed the winner's model (module docstring)."""

RULE_SCORE = {"equation": ("nmse_equation", DEFAULT_TOLERANCE),
              "simulation": ("nmse_simulation_windowed", SIMULATION_TOLERANCE)}
"""Per rule: the front's key of the score the tolerance rule is applied to, and its tolerance."""


def _value(x: float | None) -> float:
    return np.inf if x is None else float(x)


def _whole(row) -> float:
    return row.nmse_simulation if row.stable and row.error is None else np.inf


def _windowed(row) -> float:
    value = row.nmse_simulation_windowed
    return value if value is not None and row.error is None else np.inf


def threshold(front: Sequence[dict], rule: str = "equation") -> float:
    """The rule's acceptance threshold on the front: ``best * (1 + relative) + absolute``."""
    key, tolerance = RULE_SCORE[rule]
    return tolerance_threshold(min(_value(f[key]) for f in front), tolerance)


def classify(winner: dict, chosen: dict, at_size: dict | None, limit: float, rule: str = "equation"
             ) -> tuple[str, str]:
    """(reason code of :data:`REASONS`, the sentence) for one case.

    Parameters
    ----------
    winner : dict
        ``size``, ``terms``, the rule's score (``nmse_equation`` or ``nmse_simulation_windowed``)
        and ``nmse_simulation`` of the path method's model.
    chosen : dict
        The same of the search's choice (a front model).
    at_size : dict or None
        The front's model of the winner's size (``None``: the front has none).
    limit : float
        The rule's threshold (:func:`threshold`).
    rule : {"equation", "simulation"}
    """
    key = RULE_SCORE[rule][0]
    score = "validation equation NMSE" if rule == "equation" else "windowed simulation NMSE"
    size, size_chosen = winner["size"], chosen["size"]
    if at_size is None:
        return "subset_differs", (f"the front holds no model of size {size} (every subset of it "
                                  "collinear), the winner's subset is outside it")
    same = set(at_size["terms"]) == set(winner["terms"])
    as_good = _value(at_size["nmse_simulation"]) <= _value(winner["nmse_simulation"])
    if same and size == size_chosen:
        return "own_coefficients", ("the same subset as the search's choice, with the method's "
                                    "own coefficients instead of the training-half refit")
    if same and not as_good:
        return "own_coefficients", (f"the front's size-{size} model is the same subset, refitted: "
                                    "the method's own coefficients simulate better")
    if not as_good or size == size_chosen:
        return "subset_differs", (
            f"the front's size-{size} subset differs from the winner's (front "
            f"{_terms(set(at_size['terms']) - set(winner['terms']))}, winner "
            f"{_terms(set(winner['terms']) - set(at_size['terms']))}): by the "
            f"{score} the front's is better by {_relative(winner[key], at_size[key])} "
            f"({_pct(at_size[key], 4)} against {_pct(winner[key], 4)}), by whole-record "
            f"simulation worse ({_pct(at_size['nmse_simulation'])} against "
            f"{_pct(winner['nmse_simulation'])})")
    held = "the very same subset" if same else "a subset simulating at least as well"
    if size > size_chosen:
        gain = 100.0 * (_value(chosen[key]) - _value(at_size[key])) / _value(chosen[key])
        return "smaller_size", (
            f"size {size} ({held} on the front) lowers the {score} by only {gain:.3g} % against "
            f"size {size_chosen} ({_pct(chosen[key], 4)} to {_pct(at_size[key], 4)}); both are "
            f"inside the threshold {_pct(limit, 4)} ({_rule_text(rule)}), so the smallest size "
            f"within tolerance ({size_chosen}) was taken")
    above = 100.0 * (_value(at_size[key]) - limit) / limit
    return "larger_size", (
        f"size {size} ({held} on the front) scores {_pct(at_size[key], 4)} by the {score}, "
        f"{above:.3g} % above the threshold {_pct(limit, 4)} ({_rule_text(rule)}), so the rule "
        f"went on to size {size_chosen}; the winner itself scores {_pct(winner[key], 4)}, above "
        "it too: the method's path held no model as good as the front's best, so its own "
        "threshold was looser")


def _pct(value: float | None, digits: int = 3) -> str:
    return "diverged" if value is None or not np.isfinite(value) else f"{value:.{digits}g} %"


def _relative(worse: float | None, better: float | None) -> str:
    """``"0.42 %"``: how much lower ``better`` is than ``worse``, relative to ``worse``."""
    return f"{100.0 * (_value(worse) - _value(better)) / _value(worse):.2g} %"


def _terms(names) -> str:
    return " + ".join(sorted(names)) or "nothing"


def _rule_text(rule: str) -> str:
    relative, absolute = RULE_SCORE[rule][1]
    return f"best x {1 + relative:g} + {absolute:g} %"


def _model(row) -> dict:
    return {"size": len(row.terms), "terms": sorted(row.terms),
            "nmse_equation": row.nmse_equation, "nmse_simulation": row.nmse_simulation,
            "nmse_simulation_windowed": row.nmse_simulation_windowed}


def _front_model(front: Sequence[dict], terms: Sequence[str]) -> dict:
    """The front's row of the chosen subset (the search's choice is always on its front)."""
    return next(f for f in front if set(f["terms"]) == set(terms))


def explain(rows: Sequence, rule: str = "equation", resolution: float = RESOLUTION,
            reference: str = "exhaustive") -> list[dict]:
    """One case per (dataset, method) where the method's model simulates better than the search's.

    A case enters when the method's whole-record simulation NMSE (the ranking's score) is lower
    than the search's choice's, or its windowed NMSE lower by more than the resolution. Each case:
    ``dataset``, ``method``, ``winner`` and ``chosen`` (size, terms, scores), ``front_at_size``
    (the front's model of the winner's size with ``same_subset``), ``front_best_whole`` and
    ``front_best_windowed`` (the front's model that simulates best by each error: the one that
    would have won), ``threshold`` (the rule's), ``resolution_nmse`` (NMSE %), ``whole_better``,
    ``windowed_resolved`` (the windowed error sees the winner better by more than the
    resolution), ``reason`` (:data:`REASONS`) and ``why`` (the sentence).
    """
    chosen_rows = {r.dataset: r for r in rows if r.method == reference}
    cases = []
    for row in rows:
        base = chosen_rows.get(row.dataset)
        if row.method == reference or base is None or not base.front or row.error is not None:
            continue
        noise = base.noise_windows if base.noise_windows is not None else 0.0
        res = resolution * noise
        whole_better = _whole(row) < _whole(base)
        resolved = _windowed(row) < _windowed(base) - res
        if not (whole_better or resolved):
            continue
        front = list(base.front)
        chosen = _front_model(front, base.terms)
        winner = _model(row)
        at_size = next((f for f in front if f["size"] == winner["size"]), None)
        limit = threshold(front, rule)
        reason, why = classify(winner, chosen, at_size, limit, rule)
        best_whole = min(front, key=lambda f: _value(f["nmse_simulation"]))
        best_windowed = min(front, key=lambda f: _value(f["nmse_simulation_windowed"]))
        cases.append({
            "dataset": row.dataset, "method": row.method, "winner": winner,
            "chosen": {**chosen, "terms": sorted(chosen["terms"])},
            "front_at_size": None if at_size is None else
            {**at_size, "same_subset": set(at_size["terms"]) == set(winner["terms"])},
            "front_best_whole": best_whole, "front_best_windowed": best_windowed,
            "threshold": limit, "resolution_nmse": res, "truth_windows": base.truth_windows,
            "whole_better": bool(whole_better), "windowed_resolved": bool(resolved),
            "reason": reason, "why": why})
    return cases


def summary(cases: Sequence[dict]) -> dict:
    """Counts of the cases: by reason, how many the windowed error resolves, per reason both, and
    per rig and mode (``groups``, ``"wing/mode1"``)."""
    out = {"cases": len(cases), "datasets": len({c["dataset"] for c in cases}),
           "whole_better": sum(c["whole_better"] for c in cases),
           "windowed_resolved": sum(c["windowed_resolved"] for c in cases),
           "below_resolution": sum(not c["windowed_resolved"] for c in cases),
           "groups": {}, "reasons": {}}
    for c in cases:
        group = "/".join(c["dataset"].split("/")[:2])
        out["groups"][group] = out["groups"].get(group, 0) + 1
    for reason in REASONS:
        sub = [c for c in cases if c["reason"] == reason]
        out["reasons"][reason] = {"cases": len(sub),
                                  "windowed_resolved": sum(c["windowed_resolved"] for c in sub)}
    return out


def per_dataset(cases: Sequence[dict]) -> list[dict]:
    """One case per dataset: the best-simulating (whole record) winner, its ties named.

    Methods with the same model (forward and orthogonal often) share the row (``methods``).
    """
    rows = []
    for name in dict.fromkeys(c["dataset"] for c in cases):
        sub = [c for c in cases if c["dataset"] == name]
        best = min(sub, key=lambda c: (_value(c["winner"]["nmse_simulation"]),
                                       _value(c["winner"]["nmse_simulation_windowed"])))
        same = [c["method"] for c in sub if set(c["winner"]["terms"]) == set(best["winner"]["terms"])
                and c["winner"]["nmse_simulation"] == best["winner"]["nmse_simulation"]]
        rows.append({**best, "methods": same})
    return rows


def table(rows: Sequence[dict], rule: str = "equation") -> str:
    """The per-dataset rows as a Markdown table."""
    key = RULE_SCORE[rule][0]
    score = "eq." if rule == "equation" else "windowed"
    head = (f"| dataset | winner | its size | its whole / windowed sim. | chosen size | chosen {score} "
            "NMSE | chosen whole / windowed sim. | front at winner's size: same subset? "
            f"{score} NMSE, whole / windowed sim. | threshold | resolution | resolved? | front's "
            "best by whole record (size: whole) | why the rule missed it |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for c in rows:
        w, e, f = c["winner"], c["chosen"], c["front_at_size"]
        front = ("none" if f is None else
                 f"{'yes' if f['same_subset'] else 'no'}; {_pct(f[key])}, "
                 f"{_pct(f['nmse_simulation'])} / {_pct(f['nmse_simulation_windowed'])}")
        best = c["front_best_whole"]
        lines.append(
            f"| {c['dataset']} | {', '.join(c['methods'])} | {w['size']} | "
            f"{_pct(w['nmse_simulation'])} / {_pct(w['nmse_simulation_windowed'])} | "
            f"{e['size']} | {_pct(e[key])} | {_pct(e['nmse_simulation'])} / "
            f"{_pct(e['nmse_simulation_windowed'])} | {front} | {_pct(c['threshold'])} | "
            f"{_pct(c['resolution_nmse'])} | {'yes' if c['windowed_resolved'] else 'no'} | "
            f"{best['size']}: {_pct(best['nmse_simulation'])} | {c['reason']}: {c['why']} |")
    return "\n".join(lines)


ALTERNATIVE_RULES = ("equation", "simulation", "simulation_noise")
"""Rules :func:`alternative_choices` applies along every stored path: the equation-error and
the windowed-error tolerance rules as the harness runs them (a check that the stored paths
reproduce the run), and the windowed error with a noise-relative tolerance (the smallest size
whose windowed NMSE is within ``resolution`` x the noise-only score of the path's best)."""


def choose_on_stored_path(path: Sequence[dict], rule: str, noise: float | None,
                          resolution: float = RESOLUTION) -> int | None:
    """Index of the model ``rule`` (:data:`ALTERNATIVE_RULES`) takes on a stored path.

    The smallest size whose best score is within the threshold, within it the lowest score (as
    :func:`baselines._path.choose_on_path`). ``None`` if no model of the path can be scored.
    """
    key = "nmse_equation" if rule == "equation" else "nmse_simulation_windowed"
    scores = np.array([_value(m[key]) for m in path])
    if not np.isfinite(scores).any():
        if rule == "equation":
            return None
        return choose_on_stored_path(path, "equation", noise, resolution)
    best = float(np.min(scores))
    if rule == "simulation_noise":
        limit = best + resolution * (noise or 0.0)
    else:
        relative, absolute = RULE_SCORE["equation" if rule == "equation" else "simulation"][1]
        limit = best * (1.0 + relative) + absolute
    sizes = np.array([m["size"] for m in path])
    size = int(np.min(sizes[scores <= limit]))
    same = np.flatnonzero(sizes == size)
    return int(same[np.argmin(scores[same])])


def alternative_choices(rows: Sequence, rule: str, resolution: float = RESOLUTION) -> list[dict]:
    """Per row with a stored path: the model ``rule`` takes on it and its windowed NMSE.

    Each entry: ``dataset``, ``method``, ``split``, ``size``, ``terms``,
    ``nmse_simulation_windowed`` (``inf`` when diverged), ``noise_windows``.
    """
    out = []
    for row in rows:
        if not row.path or row.error is not None:
            continue
        index = choose_on_stored_path(row.path, rule, row.noise_windows, resolution)
        model = row.path[index] if index is not None else None
        out.append({"dataset": row.dataset, "method": row.method, "split": row.split,
                    "size": None if model is None else model["size"],
                    "terms": [] if model is None else list(model["terms"]),
                    "nmse_simulation_windowed":
                        np.inf if model is None else _value(model["nmse_simulation_windowed"]),
                    "noise_windows": row.noise_windows})
    return out
