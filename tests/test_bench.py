"""Tests of study.bench's simulation, identify, SR3 and STLSQ sections: JSON rows and correctness,
no timing."""

import json

import numpy as np
import pytest

import study.bench.simulation as simulation
from study import bench
from study.__main__ import main
from study.bench import rules, systems

SIMULATION_KEYS = {"method", "models", "steps", "seconds", "error"}


@pytest.fixture(scope="module")
def small_simulation_rows():
    """``bench_simulation(quick=True)`` on a 512-sample equation, a 1,024-sample reference check
    and a 2,048-sample batch."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(simulation, "SIM_QUICK_SAMPLES", 512)
        patch.setattr(simulation, "REFERENCE_CHECK_SAMPLES", 1_024)
        patch.setattr(simulation, "SIM_SAMPLES", 2_048)
        return bench.bench_simulation(quick=True)


def test_simulation_rows_have_the_json_keys(small_simulation_rows):
    assert all(SIMULATION_KEYS <= set(row) for row in small_simulation_rows)
    methods = [row["method"] for row in small_simulation_rows]
    assert methods[0].startswith("compiled RK4")
    assert any(m.startswith("solve_ivp RK45") for m in methods)
    assert any(m.startswith("solve_ivp DOP853") for m in methods)
    assert [row["models"] for row in small_simulation_rows][-2:] == [100, 100]


def test_every_integrator_reaches_the_stated_error_of_the_fine_reference(small_simulation_rows):
    timed = [row for row in small_simulation_rows if row["models"] == 1]
    assert all(row["error"] <= bench.SIM_TARGET_ERROR for row in timed)


def test_compiled_rk4_agrees_with_solve_ivp_dop853_to_the_stated_error():
    """Independent check: scipy's DOP853 at rtol 1e-11 against the compiled RK4 at 4 substeps."""
    case = systems.simulation_case(1_024)
    compiled = simulation.compiled_response(case, 4)
    ivp, _ = simulation.ivp_response(case, "DOP853", 1e-11)
    assert simulation.relative_error(compiled, ivp) <= bench.SIM_TARGET_ERROR
    assert np.max(np.abs(compiled)) > 1e-4  # a real response, not rest


def test_fine_reference_matches_solve_ivp_at_tight_tolerance(small_simulation_rows):
    # DOP853 at rtol 1e-12 is itself good to ~1.5e-8 on this second (against rtol 1e-13; RK4 at
    # 64 substeps is within 2e-12 of 256), and its step control moves that figure between
    # machines (1.7e-8 on one, under 1e-8 on another): the check is that the reference is 20x
    # tighter than the target the methods are brought to
    check = [row for row in small_simulation_rows if row["seconds"] is None]
    assert len(check) == 1
    assert check[0]["error"] <= 0.05 * bench.SIM_TARGET_ERROR


def test_batch_equals_the_loop_of_single_simulations(small_simulation_rows):
    batch = [row for row in small_simulation_rows if row["models"] > 1]
    assert all(row["identical"] for row in batch)
    assert batch[0]["error"] == batch[1]["error"]


def test_print_bench_and_section_include_the_simulation_table(small_simulation_rows, monkeypatch):
    monkeypatch.setattr(bench, "SECTIONS", {"simulation": lambda quick: small_simulation_rows})
    monkeypatch.setattr(bench, "run_rule_check", lambda **_: {"cases": 0, "default": [0, 0],
                                                              "rates": []})
    text, numbers = bench.bench_section(quick=True)
    assert "Simulation of one modal equation" in text
    assert "re-scored by simulation error" in text
    assert numbers["simulation"] == small_simulation_rows


def test_identify_rows_recover_the_bench_equation_with_both_libraries():
    rows = bench.bench_identify(quick=True)
    assert [row["library"] for row in rows] == ["cubic", "quadratic+cubic"]
    assert [row["subsets"] for row in rows] == [2**10, 2**16]
    assert all(set(row["chosen"]) == {"p1^3", "p1^2*p2"} for row in rows)


def test_sparse_problems_take_their_columns_from_the_named_library():
    problem = systems.sparse_problem(systems.SYSTEMS["quadratic-3"], 1.0, 0, n_samples=500)
    assert len(problem.names) == 16 and {"p3^2", "p3^3", "p1*p3"} <= set(problem.names)
    assert systems.bench_problem(24, 500).names[:4] == ("p1^3", "p1^2*p2", "p1^2*p3", "p1^2*v1")
    assert systems.five_mode_problem(500, damping=True).names[-1] == "p5^2*v1"


def test_rules_are_reached_through_python_m_study_bench(monkeypatch, capsys):
    result = {"cases": 1, "default": [0.05, 1e-4],
              "rates": [{"tolerance": [0.05, 1e-4], "white": 1.0, "coloured": 0.5}]}
    monkeypatch.setattr(rules, "run_rule_check", lambda: result)
    assert main(["bench", "--rules", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == result
    assert main(["bench", "--rules"]) == 0
    assert "0.05" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["sr3", "stlsq"])
def test_sindy_sweep_rows_check_the_sweep_against_pysindy_fit_by_fit(name):
    rows = bench.SECTIONS[name](quick=True)
    assert [row["n_terms"] for row in rows] == [10]
    assert all(row["identical"] and row["thresholds"] > 30 for row in rows)
    assert f"SINDy's {name.upper()} sweep" in bench.print_bench({name: rows})
