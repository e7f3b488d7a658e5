"""Calibration of the simulation errors: the TRUE equation against what the noise alone gives.

For each record of the study (both rigs, modes 1-3, both burst kinds: Eq. 13's chirp and Eq. 8's
sine, at the level sweep's levels) these numbers on the record's validation samples:

* ``truth_windows``: windowed simulation NMSE (%) of the exact modal equation (the rig's truth,
  every term, whether or not the library holds it), :mod:`nlrdm.simulation.shooting`, with its
  per-window static offsets (the default);
* ``truth_windows_no_offset``: the same, each window started from the band-limited measured state
  (what the band-limited record shows of a quadratic stiffness' static offset: nothing);
* ``truth5_windows`` (wing only): the rig's modal truth over modes 1-5 rather than the retained
  1-3, with the measured responses of modes 4-5 as inputs: what the unmodelled modes cost;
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
from nlrdm.nonlinear.transform import band_limit, to_modal
from nlrdm.simulation.models import simulate_mode
from study.harness import (
    NONLINEAR_MODES,
    RIGS,
    Dataset,
    DatasetSpec,
    Prepared,
    _rig,
    make_dataset,
    prepare,
)
from study.rigs.burst import DEFAULT_LEVELS, KINDS, appropriated_burst, default_kind, true_pattern
from study.rigs.wing import noisy_record

LEVELS = (0.2, 1.0, 3.0, 10.0)
"""Burst levels (x rig default) of the level sweep."""


def calibration_row(spec: DatasetSpec, kind: str | None = None) -> dict:
    """Truth's windowed and whole-record simulation NMSE beside the noise-only NMSE of ``spec``.

    ``kind`` is the burst (``"chirp"`` or ``"sine"``; the study's default for the mode if None).
    A record the rig cannot produce (the coupled replica diverges at the top level) gives a row
    with its reason in ``error`` and no scores.
    """
    kind = kind or default_kind(spec.mode)
    label = {"dataset": spec.name, "rig": spec.rig, "mode": spec.mode, "kind": kind,
             "level": spec.level}
    try:
        prepared = prepare(burst_dataset(spec, kind))
    except NlrdmError as error:
        return {**label, "windows": 0, "error": str(error)}
    dataset, states = prepared.dataset, prepared.states
    data = shooting_data(dataset.record, states, prepared.problem)
    linear = dataset.truth_linear
    truth = _truth_error(data, dataset.truth, linear["c"], linear["k"])
    plain = _truth_error(data, dataset.truth, linear["c"], linear["k"], offset=False)
    row = {**label, "windows": data.windows.n_windows, "truth_windows": truth,
           "truth_windows_no_offset": plain, "truth5_windows": None,
           "noise_windows": noise_only(prepared, data), "truth_whole": truth_whole(prepared)}
    if spec.rig == "wing":
        five = _rig("wing").modal_truth((1, 2, 3, 4, 5))[spec.mode - 1]
        row["truth5_windows"] = _truth_error(data, {n: a for n, a in five.terms.items() if a},
                                             five.c, five.k)
    return row


def _truth_error(data: ShootingData, terms: dict, c: float, k: float,
                 offset: bool = True) -> float | None:
    names = list(terms)
    error = models_errors(data, names, np.array([c]), np.array([k]),
                          np.array([[terms[n] for n in names]]), offset=offset)
    return None if error.diverged[0] else float(error.nmse[0])


def burst_dataset(spec: DatasetSpec, kind: str) -> Dataset:
    """The dataset of ``spec`` driven by a ``kind`` burst (the harness' own for the default kind).

    The same steps as :func:`study.harness.make_dataset`: noise-free burst, seeded channel noise,
    modal transform with the rig's linear modes.
    """
    if kind == default_kind(spec.mode):
        return make_dataset(spec)
    model = _rig(spec.rig)
    modes = model.modes(5)
    burst = appropriated_burst(model, spec.mode, level=spec.level * DEFAULT_LEVELS[spec.rig][spec.mode],
                               pattern=true_pattern(model, spec.mode), kind=kind)
    tau = 1.0 / (modes.zeta[spec.mode - 1] * 2.0 * np.pi * modes.freq_hz[spec.mode - 1])
    record = burst.record
    n = min(record.t.size, int(round((burst.t3 + spec.decay * tau) * model.fs)) + 1)
    records = [noisy_record(record.force[:n], record.accel[:n], record.shaker_sensor, model.fs,
                            noise, spec.seed) for noise in (spec.noise, 0.0)]
    modal = [to_modal(r, modes.shapes, modes.shapes_at_shakers, modes.modal_mass, spec.mode)
             for r in records]
    truth = model.modal_truth(NONLINEAR_MODES)[spec.mode - 1]
    return Dataset(spec=spec, record=modal[0], clean=modal[1], t1=burst.t1,
                   truth={n: a for n, a in truth.terms.items() if a != 0.0},
                   truth_linear={"c": truth.c, "k": truth.k})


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
                      seed: int = 0) -> list[tuple[DatasetSpec, str]]:
    """Every rig, nonlinear mode, burst kind and level, the study's noise, one seed."""
    return [(DatasetSpec(rig=rig, mode=mode, noise=noise, seed=seed, level=level), kind)
            for rig in RIGS for mode in NONLINEAR_MODES for kind in KINDS for level in levels]


def calibration_rows(quick: bool = False) -> list[dict]:
    """The calibration rows (the default level only if ``quick``)."""
    return [calibration_row(spec, kind)
            for spec, kind in calibration_specs((1.0,) if quick else LEVELS)]


def calibration_table(rows: Sequence[dict]) -> str:
    """The rows as a markdown table."""
    lines = ["| rig | mode | burst | level | windows | truth, windows (%) | noise only (%) | "
             "ratio | truth, no offset (%) | truth over modes 1-5 (%) | truth, whole record (%) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        head = f"| {row['rig']} | {row['mode']} | {row['kind']} | {row['level']:g} |"
        if "error" in row:
            lines.append(f"{head} the rig's own simulation diverged: no record | | | | | | |")
            continue
        t, n = row["truth_windows"], row["noise_windows"]
        five = _number(row["truth5_windows"]) if row["rig"] == "wing" else ""
        lines.append(f"{head} {row['windows']} | {_number(t)} | {_number(n)} | "
                     f"{_number(t / n if t is not None else None)} | "
                     f"{_number(row['truth_windows_no_offset'])} | {five} | "
                     f"{_number(row['truth_whole'])} |")
    return "\n".join(lines)


def _number(x: float | None) -> str:
    return "diverged" if x is None else f"{x:.3g}"


CALIBRATED = 3.0
"""A record is calibrated when the truth scores at most this many times the noise alone."""


def section(out: object = None, quick: bool = False) -> tuple[str, dict]:
    """The report's calibration section (markdown) and its rows."""
    rows = calibration_rows(quick)
    scored = [r for r in rows if "error" not in r and r["truth_windows"] is not None]
    good = [r for r in scored if r["truth_windows"] <= CALIBRATED * r["noise_windows"]]
    bad = [f"{r['rig']} mode {r['mode']} {r['kind']} level {r['level']:g} "
           f"({r['truth_windows'] / r['noise_windows']:.3g}x)" for r in scored if r not in good]
    text = "\n".join([
        "## Calibration of the simulation error: the exact equation against the noise alone", "",
        "Each record's exact modal equation (the rig's truth, every term, library or not) scored "
        "by the windowed simulation NMSE (windows of 3 cycles, validation samples of the random "
        "half split), beside what the 1 % channel noise alone gives on the same samples (noisy "
        "against noise-free band-limited displacement). The default windowed error estimates "
        "each window's static offsets (the simulated mode's and those of every mode a term "
        "takes a displacement of): a quadratic stiffness holds each `p_j` off zero, "
        "accelerometers do not see it and the integration band removes it from the measured "
        "state, the initial condition and the inputs; the window is then integrated from a state "
        "consistent with the offsets and compared like with like. `no offset` is the error from "
        "the band-limited measured state, as first built. `truth over modes 1-5` (wing) is the "
        "rig's truth projected on five modes instead of the retained three: what the unmodelled "
        "modes 4-5 cost. The whole-record column integrates the exact equation from rest over "
        "the record (the paper's simulation): a chirp taking a hardening mode up its backbone "
        "drifts in phase, so even the truth scores tens of percent there.", "",
        calibration_table(rows), "",
        f"Calibrated (truth within {CALIBRATED:g}x the noise): {len(good)} of {len(scored)} "
        "records. Not calibrated: " + ("; ".join(bad) if bad else "none") + ".", "",
        "Where the wing stays uncalibrated, the numbers say why. The static offset was the "
        "largest part everywhere (the `no offset` column: up to 30x more); on the noise-free "
        "wing at the default level, mode 2's windowed error of the truth is 0.855 % from the "
        "band-limited integrated states, 0.840 % from the rig's exact modal states band-limited "
        "(the integration costs nothing), 0.150 % from the exact states with their offsets, "
        "0.0072 % with the five-mode truth on them: the offset is 82 %, modes 4-5 17 %. With the "
        "offsets estimated, the wing's level-1 chirps keep 0.0033 % (mode 1, 5x the noise) and "
        "0.116 % (mode 2; 0.015 % with the five-mode truth: the rest is modes 4-5, which the "
        "retained-mode truth leaves out). These decomposition numbers come from a noise-free run "
        "against the rig's exact modal coordinates made while building the offset estimate; "
        "they are not regenerated here. At levels 3 and 10 the wing stays uncalibrated and the "
        "five-mode truth does not score better: NOT explained yet. Two suspects, untested: the "
        "offset is not constant over a window at high amplitude (a constant nuisance cannot "
        "follow it), and the one-step (linearised) offset estimate. The replica (Eq. 15, no "
        "unmodelled modes) is calibrated on every record it can produce.", ""])
    return text, {"rows": rows, "calibrated": len(good), "records": len(scored)}


def main(argv: list[str] | None = None) -> int:
    """``python -m study.calibration [--quick] [--json]``."""
    parser = argparse.ArgumentParser(prog="python -m study.calibration")
    parser.add_argument("--quick", action="store_true", help="the default level only")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows = calibration_rows(args.quick)
    print(json.dumps(rows, indent=1) if args.json else calibration_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
