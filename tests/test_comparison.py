"""The comparison section: aggregation rules, ranking, and same seeds -> same numbers and text."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from study import comparison
from study.comparison import Plan, aggregate, agreement, markdown, points_json, ranking, summarize
from study.harness import DatasetSpec, Score
from study.sweep import SweepRow, evaluate_specs, run_sweeps


def _row(method, dataset, sim, stable=True, terms=("p1^3",), recall=1.0, seconds=0.1):
    return Score(dataset=dataset, method=method, problem_hash="", terms=terms, coefficients={},
                 forced={"c": 1.0, "k": 1.0}, nmse_equation=0.1,
                 nmse_simulation=sim if stable else None, stable=stable, precision=1.0,
                 recall=recall, coef_errors={}, coef_error_direct=0.01, coef_error_linear=0.001,
                 relevant=("p1^3",), relevant_outside_library=(), max_correlation=0.9,
                 seconds=seconds, settings={"rig": "replica", "mode": 1, "seed": 0})


def test_aggregate_counts_unstable_models_as_worst_in_the_median():
    rows = [_row("a", "d1", 1.0), _row("a", "d2", 3.0), _row("a", "d3", None, stable=False)]
    result = aggregate(rows)
    assert result["nmse_simulation_median"] == 3.0      # median of (1, 3, inf)
    assert result["stable_share"] == pytest.approx(2 / 3)
    rows.append(_row("a", "d4", None, stable=False))
    assert aggregate(rows)["nmse_simulation_median"] is None   # median of (1, 3, inf, inf)
    json.dumps(aggregate(rows), allow_nan=False)


def test_ranking_is_mean_rank_of_simulation_error_with_ties_averaged():
    rows = [_row("a", "d1", 1.0), _row("b", "d1", 1.0), _row("c", "d1", None, stable=False),
            _row("a", "d2", 2.0), _row("b", "d2", 1.0), _row("c", "d2", 3.0)]
    result = {e["method"]: e["mean_rank"] for e in ranking(rows, ("a", "b", "c"))}
    # d1: a, b tied (1.5 each), c unstable (3); d2: b 1, a 2, c 3
    assert result == {"a": pytest.approx(1.75), "b": pytest.approx(1.25), "c": pytest.approx(3.0)}
    assert [e["method"] for e in ranking(rows, ("a", "b", "c"))] == ["b", "a", "c"]


def test_agreement_is_the_share_of_identical_term_sets():
    rows = [_row("exhaustive", "d1", 1.0), _row("exhaustive", "d2", 1.0),
            _row("x", "d1", 1.0), _row("x", "d2", 1.0, terms=("p1^3", "p2^3"))]
    assert agreement(rows, "x") == 0.5


def test_same_seeds_give_same_numbers_and_same_text(tmp_path):
    plan = Plan(seeds=(0,), sweeps=(("noise", "replica", 1),), sweep_seeds=(0, 1), quick=True)
    methods = ("exhaustive", "forward", "orthogonal")
    specs = [DatasetSpec(rig="replica", mode=m, decay=1.0) for m in (1, 2)]

    def once():
        done = evaluate_specs(specs, methods, jobs=1, progress=False)
        rows = [r for s in specs for r in done[s]]
        sweeps = {"noise@replica/mode1": run_sweeps(
            DatasetSpec(rig="replica", mode=1, decay=1.0), ("noise",), (0, 1), methods,
            quick=True, jobs=1, progress=False, known=done)}
        return rows, sweeps

    (rows1, sweeps1), (rows2, sweeps2) = once(), once()

    def strip(result):
        text = json.dumps(result, sort_keys=True)
        return json.loads(text, object_hook=lambda d: {k: v for k, v in d.items()
                                                       if not k.startswith("seconds")})

    results1, results2 = summarize(rows1, sweeps1, plan), summarize(rows2, sweeps2, plan)
    assert strip(results1) == strip(results2)
    assert set(results1["methods"]) == set(methods)
    text = markdown(results1, [("comparison_overview.png", "caption")], plan)
    assert "| rank | method |" in text and "### Discussion" in text
    assert results1["methods"]["exhaustive"]["same_terms_as_exhaustive"] == 1.0
    # the discussion quotes the numbers of the run
    best = results1["ranking"][0]
    assert f"{best['mean_rank']:.2f}" in text
    comparison.plot_overview(rows1, tmp_path / "o.png")
    assert (tmp_path / "o.png").stat().st_size > 1000


def test_points_json_is_every_score_then_every_sweep_row_with_its_label():
    score = _row("exhaustive", "d1", 1.0)
    sweep_rows = {"noise@replica/mode1": [SweepRow(score, "noise", "noise", 0.01)]}
    points = json.loads(json.dumps(points_json([score], sweep_rows)))
    assert points["comparison"] == [json.loads(json.dumps(score.to_dict()))]
    (row,) = points["sweeps"]
    assert list(row)[-4:] == ["sweep", "parameter", "value", "sweep_label"]
    assert row["sweep_label"] == "noise@replica/mode1" and row["method"] == "exhaustive"


def _front(*simulation):
    return tuple({"size": s, "terms": [f"t{j}" for j in range(s)], "nmse_equation": 0.1,
                  "nmse_simulation_windowed": value, "nmse_simulation": value}
                 for s, value in enumerate(simulation))


def test_front_check_asks_whether_the_front_holds_a_model_of_that_size_as_good():
    rows = [replace(_row("exhaustive", "d1", 1.0, terms=("t0",)), front=_front(2.0, 1.0, 0.4),
                    nmse_simulation_windowed=1.0),
            replace(_row("exhaustive", "d2", 1.0, terms=("t0",)), front=_front(2.0, 1.0, 0.9),
                    nmse_simulation_windowed=1.0),
            # better than the exhaustive choice; the front's size-2 model (0.4) is as good
            replace(_row("x", "d1", 0.5, terms=("a", "b")), nmse_simulation_windowed=0.5),
            # better, but the front's size-2 model (0.9) is not
            replace(_row("x", "d2", 0.5, terms=("t0", "t1")), nmse_simulation_windowed=0.5)]
    check = comparison.front_check(rows, "x")
    assert check == {"better": 2, "front_as_good": 1, "same_as_front": 1, "better_windowed": 2,
                     "front_as_good_windowed": 1}


def test_variants_are_summarised_and_written_side_by_side():
    rows = [replace(_row(method, "d1", sim), rule=rule, split=split,
                    nmse_simulation_windowed=sim / 10, front=_front(1.0, 1.0))
            for rule, split in (("equation", "random"), ("simulation", "blocks"))
            for method, sim in (("exhaustive", 1.0), ("forward", 2.0))]
    summary = comparison.summarize_variants(rows)
    assert list(summary) == ["equation/random", "simulation/blocks"]
    assert summary["simulation/blocks"]["ranking"][0]["method"] == "exhaustive"
    assert summary["simulation/blocks"]["methods"]["forward"]["nmse_simulation_windowed_median"] == 0.2
    lines = comparison._variants_markdown({"variants": summary})
    assert "**simulation rule, block split** (`simulation/blocks`)" in lines
    json.dumps(summary, allow_nan=False)


def test_resolved_ranks_tie_what_the_resolution_cannot_separate():
    inf = float("inf")
    ranks = comparison.resolved_ranks([1.0, 1.05, 1.3, inf, inf], 0.1)
    # 1.05 is within 0.1 of 1.0: tied first; 1.3 is beaten by both; diverged models tie last
    assert list(ranks) == [1, 1, 3, 4, 4]
    assert list(comparison.resolved_ranks([1.0, 1.05, 1.3], 0.0)) == [1, 2, 3]
    # no transitivity: 1.0 ~ 1.08 ~ 1.16, but 1.16 is beaten by 1.0
    assert list(comparison.resolved_ranks([1.0, 1.08, 1.16], 0.1)) == [1, 1, 2]


def test_resolved_ranking_takes_each_datasets_resolution_from_its_noise_only_score():
    def row(method, dataset, windowed, noise):
        return replace(_row(method, dataset, 1.0), nmse_simulation_windowed=windowed,
                       noise_windows=noise)
    rows = [row("exhaustive", "d1", 1.00, 0.1), row("forward", "d1", 0.95, 0.1),   # tied
            row("exhaustive", "d2", 1.00, 0.01), row("forward", "d2", 0.95, 0.01)]  # resolved
    result = {e["method"]: e
              for e in comparison.resolved_ranking(rows, ("exhaustive", "forward"), 1.0)}
    assert result["forward"]["mean_rank"] == 1.0 and result["forward"]["first_share"] == 1.0
    assert result["exhaustive"]["mean_rank"] == 1.5 and result["exhaustive"]["beaten"] == 1
    strict = {e["method"]: e["mean_rank"]
              for e in comparison.resolved_ranking(rows, ("exhaustive", "forward"), 0.0)}
    assert strict == {"exhaustive": 2.0, "forward": 1.0}
    assert comparison.place(comparison.resolved_ranking(rows, ("exhaustive", "forward"), 1.0)) == (
        2, False)


def _model(size, equation, whole, terms=None):
    return {"size": size, "terms": list(terms or [f"t{j}" for j in range(size)]),
            "nmse_equation": equation, "nmse_simulation": whole,
            "nmse_simulation_windowed": whole / 100}


def test_front_explanation_names_the_reason_the_rule_missed_the_winner():
    from study.front import classify, threshold
    front = [_model(0, 1.0, 50.0), _model(1, 0.0102, 2.0), _model(2, 0.0100, 0.5),
             _model(3, 0.0099, 0.8)]
    limit = threshold(front)
    assert limit == pytest.approx(0.0099 * 1.05 + 1e-4)
    chosen = front[1]                      # smallest size within the threshold
    # the winner is the front's own size-2 model: the rule stopped at the smaller size 1
    reason, why = classify(front[2], chosen, front[2], limit)
    assert reason == "smaller_size" and "smallest size within tolerance (1)" in why
    # another size-2 subset, worse by equation error, better in simulation than the front's
    other = _model(2, 0.0101, 0.3, terms=["t0", "x"])
    reason, why = classify(other, chosen, front[2], limit)
    assert reason == "subset_differs" and "front t1, winner x" in why
    # a smaller winner: the front's size-0 model is far above the threshold
    small = _model(0, 1.0, 1.0)
    reason, why = classify(small, chosen, _model(0, 1.0, 0.9), limit)
    assert reason == "larger_size" and "went on to size 1" in why
    # the chosen subset itself, with other coefficients
    own = {**chosen, "nmse_simulation": 1.0}
    assert classify(own, chosen, chosen, limit)[0] == "own_coefficients"


def test_front_explanation_flags_cases_below_the_resolution():
    from study.front import explain, summary
    front = (_model(0, 1.0, 50.0), _model(1, 0.0102, 2.0), _model(2, 0.0100, 0.5))
    base = replace(_row("exhaustive", "d1", 2.0, terms=("t0",)), front=front,
                   nmse_simulation_windowed=0.020, noise_windows=0.001)
    close = replace(_row("forward", "d1", 0.5, terms=("t0", "t1")),
                    nmse_simulation_windowed=0.0195, noise_windows=0.001)   # 0.0005 < 0.001
    far = replace(_row("backward", "d1", 0.5, terms=("t0", "t1")),
                  nmse_simulation_windowed=0.005, noise_windows=0.001)
    worse = replace(_row("sindy", "d1", 3.0), nmse_simulation_windowed=0.03, noise_windows=0.001)
    cases = explain([base, close, far, worse], resolution=1.0)
    assert [(c["method"], c["windowed_resolved"], c["reason"]) for c in cases] == [
        ("forward", False, "smaller_size"), ("backward", True, "smaller_size")]
    assert cases[0]["front_best_whole"]["size"] == 2
    counts = summary(cases)
    assert counts["below_resolution"] == 1 and counts["reasons"]["smaller_size"]["cases"] == 2
    text = comparison._front_sentence(counts)
    assert "2 cases on 1 datasets" in text and "resolves the winner as better in 1" in text


def test_rules_replayed_along_a_stored_path():
    from study.front import choose_on_stored_path
    path = [{"size": 1, "terms": ["a"], "nmse_equation": 0.0110, "nmse_simulation_windowed": 0.0030},
            {"size": 2, "terms": ["a", "b"], "nmse_equation": 0.0100, "nmse_simulation_windowed": 0.0020},
            {"size": 3, "terms": ["a", "b", "c"], "nmse_equation": 0.0099,
             "nmse_simulation_windowed": None}]                        # diverged
    # equation: 0.0099 * 1.05 + 1e-4 = 0.0105 admits size 2, not size 1
    assert choose_on_stored_path(path, "equation", 0.001) == 1
    # windowed: 0.0020 * 1.05 + 1e-4 = 0.0022 admits size 2 only; the diverged model never
    assert choose_on_stored_path(path, "simulation", 0.001) == 1
    # noise-relative: 0.0020 + 0.001 admits size 1
    assert choose_on_stored_path(path, "simulation_noise", 0.001, 1.0) == 0
    assert choose_on_stored_path(path, "simulation_noise", 0.0005, 1.0) == 1
    assert choose_on_stored_path(path, "simulation_noise", 0.001, 0.1) == 1


def test_rule_check_ranks_every_method_under_each_replayed_rule():
    path = ({"size": 1, "terms": ["a"], "nmse_equation": 0.02, "nmse_simulation_windowed": 0.003},
            {"size": 2, "terms": ["a", "b"], "nmse_equation": 0.01, "nmse_simulation_windowed": 0.002})
    rows = [replace(_row(m, "d1", 1.0), path=p, noise_windows=1e-4,
                    nmse_simulation_windowed=p[-1]["nmse_simulation_windowed"])
            for m, p in (("exhaustive", path), ("forward", path[:1]))]
    check = comparison.rule_check(rows, resolution=1.0)
    ranking = check["random"]["equation"]["ranking_resolved"]
    assert [e["method"] for e in ranking] == ["exhaustive", "forward"]
    assert check["random"]["equation"]["reproduced"] == 1.0
    assert check["random"]["simulation_noise"]["size_mean"] == {"exhaustive": 2.0, "forward": 1.0}
    json.dumps(check, allow_nan=False)


def test_front_summary_counts_cases_per_rig_and_mode_and_names_missing_terms():
    from study.front import summary
    cases = [{"dataset": "wing/mode1/noise0.01/seed0", "windowed_resolved": True,
              "whole_better": True, "reason": "smaller_size"},
             {"dataset": "replica/mode2/noise0.01/seed3", "windowed_resolved": False,
              "whole_better": True, "reason": "own_coefficients"}]
    counts = summary(cases)
    assert counts["groups"] == {"wing/mode1": 1, "replica/mode2": 1}
    text = comparison._front_groups(counts, {"wing/mode1": {"relevant_outside_library": ["p1^2"]},
                                             "replica/mode2": {"relevant_outside_library": []}})
    assert "wing/mode1: p1^2: 1 of the 2 cases" in text


def test_half_seeds_shift_is_the_median_distance_of_a_half_sample_median_from_the_full_one():
    """Hand computed: seeds 0-3 of one point; the first method 1, 2, 3, 10 (all-seed median 2.5,
    first-half median 1.5: 0.4 off), the second constant (0 off), an unstable row ignored."""
    def at(seed, method, sim, stable=True):
        row = _row(method, "d", sim, stable=stable)
        return replace(row, settings={**row.settings, "seed": seed, "noise": 0.01})

    rows = [at(s, "exhaustive", x) for s, x in enumerate((1.0, 2.0, 3.0, 10.0))]
    rows += [at(s, "forward", 5.0) for s in range(4)] + [at(4, "forward", 99.0, stable=False)]
    assert comparison.half_seeds_shift(rows, range(4)) == pytest.approx(0.2)
    assert comparison.half_seeds_shift(rows, [0]) is None
