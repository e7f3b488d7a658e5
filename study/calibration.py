"""Calibration of the simulation errors: the TRUE equation against what the noise alone gives.

For each record of the study (both rigs, modes 1-3 with their default bursts: Eq. 13's chirp for
modes 1-2, Eq. 8's sine for mode 3, at the level sweep's levels) three numbers on the record's
validation samples:

* ``truth_windows``: windowed simulation NMSE (%) of the exact modal equation (the rig's truth,
  every term, whether or not the library holds it), :mod:`nlrdm.simulation.shooting`;
* ``noise_windows``: the NMSE (%) between the noisy and the noise-free band-limited displacement on
  the same samples, what the measurement noise alone gives;
* ``truth_whole``: the exact equation integrated from rest over the whole record (the paper's
  way, :func:`nlrdm.nonlinear.identify.simulation_scores`' definition).

``python -m study.calibration [--quick] [--json]``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import numpy as np

from nlrdm.errors import IntegrationError, NlrdmError
from nlrdm.metrics import nmse, nmse_from_sse
from nlrdm.model.equation import ModalEquation
from nlrdm.nonlinear.identify import shooting_data
from nlrdm.nonlinear.selection.by_simulation import ShootingData, models_errors
from nlrdm.nonlinear.states import modal_states
from nlrdm.nonlinear.transform import band_limit
from nlrdm.simulation.models import simulate_mode
from study.harness import NONLINEAR_MODES, RIGS, DatasetSpec, Prepared, make_dataset, prepare

LEVELS = (0.2, 1.0, 3.0, 10.0)
"""Burst levels (x rig default) of the level sweep."""


def calibration_row(spec: DatasetSpec) -> dict:
    """Truth's windowed and whole-record simulation NMSE beside the noise-only NMSE of ``spec``.

    A record the rig cannot produce (the coupled replica diverges at the top level) gives a row
    with its reason in ``error`` and no scores.
    """
    try:
        prepared = prepare(make_dataset(spec))
    except NlrdmError as error:
        return {"dataset": spec.name, "level": spec.level, "windows": 0, "truth_windows": None,
                "noise_windows": None, "truth_whole": None, "error": str(error)}
    dataset, states = prepared.dataset, prepared.states
    data = shooting_data(dataset.record, states, prepared.problem)
    names = list(dataset.truth)
    truth = models_errors(data, names, np.array([dataset.truth_linear["c"]]),
                          np.array([dataset.truth_linear["k"]]),
                          np.array([[dataset.truth[n] for n in names]]))
    return {"dataset": spec.name, "level": spec.level, "windows": data.windows.n_windows,
            "truth_windows": None if truth.diverged[0] else float(truth.nmse[0]),
            "noise_windows": noise_only(prepared, data), "truth_whole": truth_whole(prepared)}


def noise_only(prepared: Prepared, data: ShootingData) -> float:
    """NMSE (%) of the noisy against the noise-free displacement on the windows' scored samples."""
    dataset = prepared.dataset
    clean = modal_states(dataset.clean, band_hz=prepared.states.band_hz, start=dataset.t1)
    r = dataset.spec.mode - 1
    rows = _scored_rows(data)
    error = np.sum((data.measured[rows] - clean.p_band[rows, r]) ** 2)
    return float(nmse_from_sse(np.array([error]), data.measured[rows])[0])


def _scored_rows(data: ShootingData) -> np.ndarray:
    return np.flatnonzero(data.windows.covered() & data.windows.scored)


def truth_whole(prepared: Prepared) -> float | None:
    """The exact equation integrated from rest over the record, scored on the validation samples."""
    dataset, states = prepared.dataset, prepared.states
    record, r = dataset.record, dataset.spec.mode - 1
    equation = ModalEquation(mode=record.mode, mass=float(record.mass[r]),
                             c=dataset.truth_linear["c"], k=dataset.truth_linear["k"],
                             terms=dict(dataset.truth))
    try:
        response = simulate_mode(equation, record.force[:, r], states.p, states.v, record.dt)
    except IntegrationError:
        return None
    rows = np.flatnonzero(states.window)[prepared.problem.valid]
    simulated = band_limit(response.p, record.dt, states.band_hz)
    return nmse(states.p_band[rows, r], simulated[rows])


def calibration_specs(levels: Sequence[float] = LEVELS, noise: float = 0.01,
                      seed: int = 0) -> list[DatasetSpec]:
    """Every rig, nonlinear mode and level, the study's noise, one seed."""
    return [DatasetSpec(rig=rig, mode=mode, noise=noise, seed=seed, level=level)
            for rig in RIGS for mode in NONLINEAR_MODES for level in levels]


def calibration_table(rows: Sequence[dict]) -> str:
    """The rows as a markdown table."""
    lines = ["| record | level | windows | truth, windows (%) | noise only (%) | ratio | "
             "truth, whole record (%) |", "|---|---|---|---|---|---|---|"]
    for row in rows:
        if "error" in row:
            lines.append(f"| {row['dataset'].split('-')[0]} | {row['level']:g} | the rig's own "
                         f"simulation diverged: no record | | | | |")
            continue
        t, n, w = row["truth_windows"], row["noise_windows"], row["truth_whole"]
        lines.append(f"| {row['dataset'].split('-')[0]} | {row['level']:g} | {row['windows']} | "
                     f"{_number(t)} | {_number(n)} | {_number(t / n if t is not None else None)} | "
                     f"{_number(w)} |")
    return "\n".join(lines)


def _number(x: float | None) -> str:
    return "diverged" if x is None else f"{x:.3g}"


def main(argv: list[str] | None = None) -> int:
    """``python -m study.calibration [--quick] [--json]``."""
    parser = argparse.ArgumentParser(prog="python -m study.calibration")
    parser.add_argument("--quick", action="store_true", help="the default level only")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows = [calibration_row(spec) for spec in calibration_specs((1.0,) if args.quick else LEVELS)]
    print(json.dumps(rows, indent=1) if args.json else calibration_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
