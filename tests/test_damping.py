"""The wing's mode-1 damping: biased by the forced part, right from the free decay (issue 13).

One appropriated mode-1 burst of the virtual wing at the default level (0.5 % noise, the rig's
exact modes in the transform), its decay cut to three time constants to keep the module fast.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from nlrdm.cli import main
from nlrdm.errors import OptionError
from nlrdm.io.write import write_modal
from nlrdm.nonlinear.identify import identify
from nlrdm.nonlinear.states import FREE_DECAY_THRESHOLD, free_decay_start
from nlrdm.nonlinear.transform import to_modal
from study.identification import (
    DAMPING_TARGET,
    RigIdentification,
    damping_mode1,
    refit_linear,
    transformed_response,
)
from study.rigs.burst import appropriated_burst
from study.rigs.wing import wing_rig
from tests.test_identify import _record

DURATION = 18.0  # s: the burst ends at 11 s, then about three decay time constants of mode 1


@pytest.fixture(scope="module")
def wing():
    rig = wing_rig()
    modes = rig.modes(5)
    test = appropriated_burst(rig, 1, noise=0.005, seed=1, duration=DURATION)
    record = to_modal(test.record, modes.shapes, modes.shapes_at_shakers, modes.modal_mass, 1)
    truth = {t.mode: {"c": t.c, "k": t.k, **t.terms} for t in rig.modal_truth() if t.mode == 1}
    return rig, modes, test, record, truth[1]


@pytest.fixture(scope="module")
def runs(wing):
    rig, modes, test, record, truth = wing
    made = {}
    for library in ("quadratic+cubic", "cubic"):
        result = identify(record, library=library, start=test.t1)
        made[library] = RigIdentification("wing", library, modes, {1: test}, {1: record},
                                          {1: result}, {1: truth})
    return made


def _error(c: float, truth: dict) -> float:
    return abs(c / truth["c"] - 1.0)


def test_free_decay_starts_where_the_appropriated_force_ends():
    record = _record(with_states=False)  # burst sine: ramp-down from 5 s to 6 s, then free
    start = free_decay_start(record)
    assert 5.9 < start <= 6.0
    force = np.abs(record.force[:, 0])
    assert np.all(force[record.t >= start] <= FREE_DECAY_THRESHOLD * force.max())


def test_a_record_driven_to_its_end_has_no_free_decay():
    record = _record(with_states=False)
    driven = type(record)(t=record.t, force=np.sin(2 * np.pi * 14.45 * record.t)[:, None]
                          * np.array([1.0, 0.3]), accel=record.accel, mass=record.mass, mode=1)
    with pytest.raises(OptionError, match="no free decay"):
        free_decay_start(driven)
    with pytest.raises(OptionError, match="threshold"):
        free_decay_start(record, threshold=1.5)


def test_wing_mode1_damping_within_5_percent_of_the_rig_truth_when_fitted_from_the_free_decay(wing):
    _, _, test, record, truth = wing
    start = free_decay_start(record)
    assert test.t2 < start <= test.t3
    for library in ("quadratic+cubic", "cubic"):
        equation = identify(record, library=library, start=start).equation
        assert _error(equation.c, truth) < DAMPING_TARGET, (library, equation.c, truth["c"])
        assert equation.settings.start == start


def test_wing_mode1_damping_from_the_forced_part_is_biased_beyond_5_percent_the_free_decay_not(
        wing, runs):
    _, _, test, record, truth = wing
    result = runs["quadratic+cubic"].results[1]
    terms, decay = sorted(result.equation.terms), free_decay_start(record)
    forced = refit_linear(record, result.states, terms, test.t1, decay)[0]
    free = refit_linear(record, result.states, terms, decay, np.inf)[0]
    assert forced / truth["c"] - 1.0 > DAMPING_TARGET
    assert _error(free, truth) < 0.02


def test_with_the_truths_structure_of_modes_1_to_3_wing_mode1_damping_is_within_5_percent(
        wing, runs):
    _, _, test, record, truth = wing
    states = runs["quadratic+cubic"].results[1].states
    true_terms = [n for n in truth if n not in ("c", "k")
                  and not any(m in n for m in ("p4", "p5"))]
    assert len(true_terms) == 16
    c = refit_linear(record, states, true_terms, test.t1, np.inf)[0]
    assert _error(c, truth) < DAMPING_TARGET
    without_mode2 = [n for n in true_terms if "p2" not in n]
    assert refit_linear(record, states, without_mode2, test.t1, np.inf)[0] / truth["c"] - 1 > 0.05


def test_the_exact_transform_leaves_mode1_and_leaks_the_rigid_body_modes_into_mode3(wing):
    rig, modes, test, _, _ = wing
    leak = transformed_response(rig, modes, test.pattern, 1)
    assert abs(leak["ratio"][0]) < 0.01
    assert abs(leak["ratio"][2]) > 0.2
    assert leak["rigid_share"][2] == pytest.approx(1.0, abs=0.1)


def test_damping_subsection_reports_the_table_the_cause_and_a_way_within_the_target(wing, runs):
    rig, *_ = wing
    text, numbers = damping_mode1(runs["quadratic+cubic"], runs["cubic"], rig)
    joined = "\n".join(text)
    assert joined.startswith("### Mode-1 damping: what biases it and how to get it right")
    assert "| experiment | fitted samples | c (N s/m) | error vs truth |" in joined
    rows = {row["key"]: row["error"] for row in numbers["experiments"]}
    assert list(rows)[:3] == ["identified", "chosen_forced", "chosen_free"]
    # on the rig's exact modal coordinates the truth leaves c unbiased, even in the forced part
    assert abs(rows["exact_truth"]) < 0.01 and abs(rows["exact_truth_fixed_forced"]) < 0.01
    assert rows["exact_chosen"] > DAMPING_TARGET / 2  # the chosen structure's own share
    assert numbers["within_target"] is True
    for found in numbers["recommended"].values():
        assert abs(found["error"]) < DAMPING_TARGET
    for row in numbers["experiments"]:
        assert f"{100 * row['error']:+.2f} %" in joined
    json.dumps(numbers, allow_nan=False)  # results.json is strict JSON


def test_cli_free_decay_fits_from_the_force_end_and_refuses_a_window_beside_it(tmp_path, capsys):
    path = tmp_path / "mode1.npz"
    record = _record(with_states=False, noise=0.005)
    write_modal(path, record)
    assert main(["identify", str(path), "--modes", "1,2", "--free-decay", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["start"] == pytest.approx(free_decay_start(record))
    assert main(["identify", str(path), "--free-decay", "--window", "2", "9"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1
    assert "not allowed with" in captured.err
