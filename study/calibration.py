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
* ``truth_windows_clean``: ``truth_windows`` on the noise-free twin record (same windows): what
  the chain from accelerations to modal states costs without noise;
* ``noise_windows``: the NMSE (%) between the noisy and the noise-free band-limited displacement on
  the same samples, what the measurement noise alone gives;
* ``truth_whole``: the exact equation integrated from rest over the whole record (the paper's
  way, :func:`nlrdm.nonlinear.identify.simulation_scores`' definition).

The wing is a finite-element model; its modal truth (:meth:`study.rigs.wing.WingRig.modal_truth`)
is the pylon force projected on the retained modes, which leaves out what the pylons do through
every other mode. Three more columns (wing only, noise-free, same windows) tell an error measure
that is miscalibrated from a projected truth that is not the truth:

* ``physical_exact``: the PHYSICAL truth (the pylon force through every mode of the model,
  :meth:`~study.rigs.wing.WingRig.pylon_equation`) on the exact modal coordinates of the
  model's response, no band limit, no offsets: the simulation's own floor (RK4 on inputs and
  force sampled at the record's rate);
* ``physical_windows``: the same truth on those coordinates band-limited by the error measure's
  band (:func:`nlrdm.nonlinear.states.measure_band`), with the per-window offsets estimated:
  what the error measure itself (band limit and offset estimate) costs a truth that is exact;
* ``truth_exact``: the retained-mode truth on the exact coordinates of modes 1-5, no band limit,
  no offsets: what the projection on the retained modes costs, before any measurement.

``python -m study.calibration [--quick] [--json] [--measure-edge FACTOR]`` (alias
``--lower-edge``).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from nlrdm.errors import IntegrationError, NlrdmError
from nlrdm.metrics import nmse
from nlrdm.model.equation import ModalEquation
from nlrdm.model.settings import MEASURE_EDGE
from nlrdm.nonlinear.selection.by_simulation import ShootingData
from nlrdm.nonlinear.states import modal_states
from nlrdm.nonlinear.transform import band_limit
from nlrdm.simulation.models import simulate_mode
from nlrdm.simulation.shooting import ShootingWindows
from study.harness import (
    NONLINEAR_MODES,
    RIGS,
    DatasetSpec,
    Prepared,
    _clean_burst,
    _rig,
    equation_windows,
    make_dataset,
    noise_only_windows,
    prepare,
)
from study.rigs.burst import KINDS, default_kind
from study.rigs.wing_fe import N_RIGID

LEVELS = (0.2, 1.0, 3.0, 10.0)
"""Burst levels (x rig default) of the level sweep."""

NOISE = 0.01
"""Channel noise of every calibration record (fraction of each channel's RMS), as in the study."""

CALIBRATED = 3.0
"""A record is calibrated when the truth scores at most this many times the noise alone."""

CONTRAST_EDGE = 1.0
"""The contrast the section scores the wing's top-level records at: the error measure's states
in the regression's own integration band (lower edge 40 % of the mode's frequency), as the
measure was first built, against its own band
(:data:`nlrdm.model.settings.MEASURE_EDGE`)."""


def calibration_row(spec: DatasetSpec, kind: str | None = None,
                    lower_edge: float = MEASURE_EDGE, steps: bool = False) -> dict:
    """Truth's windowed and whole-record simulation NMSE beside the noise-only NMSE of ``spec``.

    ``kind`` is the burst (``"chirp"`` or ``"sine"``; the study's default for the mode if None).
    ``lower_edge`` is the lower edge of the error measure's band as a share of the record's
    integration band's (:func:`nlrdm.nonlinear.states.measure_band`; 0.5, the default: 20 % of
    the mode's frequency; 1: the regression's own band); the regression keeps its band.
    A record the rig cannot produce (the coupled replica diverges at the top level) gives a row
    with its reason in ``error`` and no scores. ``steps``: a wing row also holds the steps of
    :data:`DECOMPOSITION` (:func:`physical_truth`).
    """
    kind = kind or default_kind(spec.mode)
    label = {"dataset": spec.name, "rig": spec.rig, "mode": spec.mode, "kind": kind,
             "level": spec.level}
    try:
        prepared = prepare(make_dataset(spec, kind), measure_edge=lower_edge)
    except NlrdmError as error:
        return {**label, "windows": 0, "error": str(error)}
    dataset, data = prepared.dataset, prepared.shooting
    linear = dataset.truth_linear
    truth = equation_windows(data, dataset.truth, linear["c"], linear["k"])
    plain = equation_windows(data, dataset.truth, linear["c"], linear["k"], offset=False)
    row = {**label, "windows": data.windows.n_windows, "truth_windows": truth,
           "truth_windows_no_offset": plain, "truth5_windows": None,
           "noise_windows": noise_only_windows(prepared, data), "truth_whole": truth_whole(prepared),
           "truth_windows_clean": equation_windows(clean_data(prepared, data), dataset.truth,
                                               linear["c"], linear["k"])}
    if spec.rig == "wing":
        five = _rig("wing").modal_truth((1, 2, 3, 4, 5))[spec.mode - 1]
        row["truth5_windows"] = equation_windows(data, {n: a for n, a in five.terms.items() if a},
                                             five.c, five.k)
        row.update(physical_truth(spec, kind, prepared, data, steps))
    return row


def physical_truth(spec: DatasetSpec, kind: str, prepared: Prepared,
                   data: ShootingData, steps: bool = False) -> dict[str, float | None]:
    """The wing's physical and projected truths on its exact modal coordinates (module docstring).

    The noise-free burst is integrated again to keep every degree of freedom; ``physical_exact``,
    ``physical_windows`` and ``truth_exact`` are scored on ``data``'s windows and samples. With
    ``steps``, the steps between (:data:`DECOMPOSITION`) as well.
    """
    rig = _rig("wing")
    burst, n = _clean_burst(spec.rig, spec.mode, spec.level, spec.pattern, spec.decay, kind)
    force = burst.record.force[:n]
    response = rig.response(force)
    modes = rig.all_modes()
    to_coordinates = rig.M @ modes.full_shapes / modes.modal_mass
    p_all = (response.x - rig.x_eq) @ to_coordinates
    v_all = response.v @ to_coordinates
    col = N_RIGID + spec.mode - 1
    truth, weights = rig.pylon_equation(spec.mode)
    p3 = np.column_stack([p_all[:, col], p_all @ weights.T])
    v3 = np.column_stack([v_all[:, col], v_all @ weights.T])
    f = force @ modes.shapes_at_shakers[:, col]
    band, dt = data.band_hz, data.dt

    def shooting(p, v, mode):
        return replace(data, mode=mode, force=f, p_inputs=p, v_inputs=v, measured=p[:, mode - 1])

    flexible = slice(N_RIGID, N_RIGID + 5)
    p_band, v_band = band_limit(p3, dt, band), band_limit(v3, dt, band)
    dataset = prepared.dataset
    projected = (dataset.truth, dataset.truth_linear["c"], dataset.truth_linear["k"])
    out = {"physical_exact": equation_windows(shooting(p3, v3, 1), truth.terms, truth.c, truth.k,
                                          offset=False),
           "physical_windows": equation_windows(shooting(p_band, v_band, 1), truth.terms, truth.c,
                                            truth.k),
           "truth_exact": equation_windows(shooting(p_all[:, flexible], v_all[:, flexible], spec.mode),
                                       *projected, offset=False)}
    if not steps:
        return out
    # the band's lower edge only, then the exact part below it put back (an offset that follows)
    high = (band[0], 1.0 / dt)
    below_p, below_v = p3 - band_limit(p3, dt, high), v3 - band_limit(v3, dt, high)
    out["physical_band_no_offset"] = equation_windows(shooting(p_band, v_band, 1), truth.terms,
                                                  truth.c, truth.k, offset=False)
    out["physical_band_exact_below"] = equation_windows(
        shooting(p_band + below_p, v_band + below_v, 1), truth.terms, truth.c, truth.k,
        offset=False)
    # a drift per window instead of a constant offset: the best quadratic in time of the exact
    # part below the band, every coordinate, each window
    drift_p, drift_v = (window_polynomials(x, data.windows, 2) for x in (below_p, below_v))
    out["physical_band_quadratic_below"] = equation_windows(
        shooting(p_band + drift_p, v_band + drift_v, 1), truth.terms, truth.c, truth.k)
    five = rig.modal_truth((1, 2, 3, 4, 5))[spec.mode - 1]
    five = ({n: a for n, a in five.terms.items() if a}, five.c, five.k)
    out["truth5_exact"] = equation_windows(shooting(p_all[:, flexible], v_all[:, flexible],
                                                spec.mode), *five, offset=False)
    unmix = np.linalg.pinv(rig.modes(5).shapes).T
    sensors_p = (response.x - rig.x_eq) @ rig.sensors.T @ unmix
    sensors_v = response.v @ rig.sensors.T @ unmix
    out["truth_sensors"] = equation_windows(shooting(sensors_p, sensors_v, spec.mode), *projected,
                                        offset=False)
    out["truth5_sensors"] = equation_windows(shooting(sensors_p, sensors_v, spec.mode), *five,
                                         offset=False)
    out["truth5_clean"] = equation_windows(clean_data(prepared, data), *five)
    return out


def round_off_sensitivity(spec: DatasetSpec, kind: str, relative: float = 1e-12) -> float:
    """Largest change of the wing's noise-free accelerations when its burst force is scaled by
    ``1 + relative``, over their largest value: ~1e-9 on a record that round-off cannot move,
    of order one where the rig's response at that level depends sensitively on it."""
    rig = _rig("wing")
    burst, _ = _clean_burst(spec.rig, spec.mode, spec.level, spec.pattern, spec.decay, kind)
    force = burst.record.force
    exact, nudged = rig.response(force).a, rig.response(force * (1.0 + relative)).a
    return float(np.max(np.abs(nudged - exact)) / np.max(np.abs(exact)))


def window_polynomials(x: np.ndarray, windows: ShootingWindows, degree: int) -> np.ndarray:
    """Each column of ``x`` (N, R) replaced, window by window, by its least-squares polynomial
    of ``degree`` in time over the window (zero outside the windows)."""
    out = np.zeros_like(x)
    for s0, s1 in zip(windows.start, windows.end):
        basis = np.vander(np.linspace(-1.0, 1.0, s1 - s0), degree + 1)
        out[s0:s1] = basis @ np.linalg.lstsq(basis, x[s0:s1], rcond=None)[0]
    return out


DECOMPOSITION = (
    ("physical_exact", "physical truth, exact coordinates of every mode, no band, no offset"),
    ("physical_band_no_offset", "physical truth, band-limited coordinates, no offset"),
    ("physical_windows", "physical truth, band-limited coordinates, offsets (the measure)"),
    ("physical_band_exact_below", "physical truth, band-limited + the exact part below the band"),
    ("physical_band_quadratic_below",
     "physical truth, band-limited + a quadratic per window of that part, offsets"),
    ("truth5_exact", "five-mode truth, exact coordinates of modes 1-5, no band, no offset"),
    ("truth_exact", "projected truth (modes 1-3), exact coordinates, no band, no offset"),
    ("truth5_sensors", "five-mode truth, pseudo-inverse of the exact sensor displacements"),
    ("truth_sensors", "projected truth, pseudo-inverse of the exact sensor displacements"),
    ("truth5_clean", "five-mode truth, noise-free record (transform, integration, offsets)"),
    ("truth_windows_clean", "projected truth, noise-free record (transform, integration, offsets)"),
    ("truth_windows", "projected truth, noisy record (the calibration's truth column)"),
    ("noise_windows", "noise only"))
"""The steps of :func:`decomposition`, from the ideal chain to the real one: (key, meaning)."""


def decomposition(spec: DatasetSpec, kind: str,
                  lower_edge: float = MEASURE_EDGE) -> dict[str, float | None]:
    """A wing record's truth scored step by step from the ideal chain to the real one, in the
    order of :data:`DECOMPOSITION`, in the error's band at ``lower_edge`` (as
    :func:`calibration_row`).

    Raises
    ------
    NlrdmError
        If the rig cannot produce the record.
    """
    row = calibration_row(spec, kind, lower_edge, steps=True)
    if "error" in row:
        raise NlrdmError(row["error"])
    return {key: row[key] for key, _ in DECOMPOSITION}


def clean_data(prepared: Prepared, data: ShootingData) -> ShootingData:
    """``data`` of the noise-free twin record: same windows, same band."""
    dataset = prepared.dataset
    clean = modal_states(dataset.clean, band_hz=data.band_hz, start=dataset.t1)
    r = dataset.spec.mode - 1
    return replace(data, force=dataset.clean.force[:, r], p_inputs=clean.p, v_inputs=clean.v,
                   measured=clean.p_band[:, r])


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


def calibration_specs(levels: Sequence[float] = LEVELS, noise: float = NOISE,
                      seed: int = 0) -> list[tuple[DatasetSpec, str]]:
    """Every rig, nonlinear mode, burst kind and level, the study's noise, one seed."""
    return [(DatasetSpec(rig=rig, mode=mode, noise=noise, seed=seed, level=level), kind)
            for rig in RIGS for mode in NONLINEAR_MODES for kind in KINDS for level in levels]


def calibration_rows(quick: bool = False,
                     lower_edge: float = MEASURE_EDGE) -> list[dict]:
    """The calibration rows, in the order of :func:`calibration_specs` (the default level only
    if ``quick``; ``lower_edge``: see :func:`calibration_row`)."""
    return [calibration_row(spec, kind, lower_edge) for spec, kind in _specs(quick)]


def _specs(quick: bool) -> list[tuple[DatasetSpec, str]]:
    return calibration_specs((1.0,) if quick else LEVELS)


def calibration_table(rows: Sequence[dict]) -> str:
    """The rows as a markdown table."""
    lines = ["| rig | mode | burst | level | windows | truth, windows (%) | noise only (%) | "
             "ratio | truth, no offset (%) | truth over modes 1-5 (%) | truth, whole record (%) | "
             "physical truth, exact coordinates (%) | physical truth, windows (%) | "
             "physical ratio | truth, exact coordinates (%) | truth, noise-free record (%) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        head = f"| {row['rig']} | {row['mode']} | {row['kind']} | {row['level']:g} |"
        if "error" in row:
            lines.append(f"{head} the rig's own simulation diverged: no record |"
                         + " |" * 10)
            continue
        t, n = row["truth_windows"], row["noise_windows"]
        wing = row["rig"] == "wing"
        five = _number(row["truth5_windows"]) if wing else ""
        physical = ""
        if wing:
            w = row["physical_windows"]
            physical = (f" {_number(row['physical_exact'])} | {_number(w)} | "
                        f"{_number(w / n if w is not None else None)} | "
                        f"{_number(row['truth_exact'])} |")
        else:
            physical = " | | | |"
        lines.append(f"{head} {row['windows']} | {_number(t)} | {_number(n)} | "
                     f"{_number(t / n if t is not None else None)} | "
                     f"{_number(row['truth_windows_no_offset'])} | {five} | "
                     f"{_number(row['truth_whole'])} |{physical} "
                     f"{_number(row.get('truth_windows_clean'))} |")
    return "\n".join(lines)


def _number(x: float | None) -> str:
    return "diverged" if x is None else f"{x:.3g}"


def _label(row: dict, key: str = "truth_windows") -> str:
    return (f"{row['rig']} mode {row['mode']} {row['kind']} level {row['level']:g} "
            f"({row[key] / row['noise_windows']:.3g}x)")


def _within(row: dict, key: str) -> bool:
    return row.get(key) is not None and row[key] <= CALIBRATED * row["noise_windows"]


def _ratio_range(rows: Sequence[dict], key: str) -> str:
    ratios = [row[key] / row["noise_windows"] for row in rows if row.get(key) is not None]
    return f"{min(ratios):.3g}x to {max(ratios):.3g}x" if ratios else "none"


def verdicts(rows: Sequence[dict]) -> dict[str, list[dict]]:
    """The scored rows sorted by what their numbers say (see :func:`section`).

    ``calibrated``: the rig's truth (the retained-mode projection on the wing) within
    :data:`CALIBRATED` times the noise. On the wing, ``measure_calibrated``: the physical truth
    scored through the same band limit and offsets within it; ``projection``: not calibrated by
    the projected truth, calibrated by the physical one (the projection is not the truth);
    ``measure``: the physical truth itself not within it (the error measure's own fault).
    ``projection`` splits into ``projection_alone`` (the projected truth fails already on the
    exact coordinates) and ``chain`` (it fails only through the record's modal transform, band
    limit and noise).
    """
    scored = [r for r in rows if "error" not in r and r["truth_windows"] is not None]
    good = [r for r in scored if _within(r, "truth_windows")]
    wing = [r for r in scored if r["rig"] == "wing"]
    measured = [r for r in wing if _within(r, "physical_windows")]
    projection = [r for r in measured if r not in good]
    return {"scored": scored, "calibrated": good, "wing": wing, "measure_calibrated": measured,
            "projection": projection,
            "projection_alone": [r for r in projection if not _within(r, "truth_exact")],
            "chain": [r for r in projection if _within(r, "truth_exact")],
            "measure": [r for r in wing if r not in measured],
            "physical_truth_calibrated": [r for r in scored if r["rig"] != "wing" and r in good]
            + measured}


def section(out: object = None, quick: bool = False) -> tuple[str, dict]:
    """The report's calibration section (markdown) and its rows."""
    rows = calibration_rows(quick)
    v = verdicts(rows)
    scored, good = v["scored"], v["calibrated"]
    top_level = max(row["level"] for row in rows)
    top = [(spec, kind, row) for (spec, kind), row in zip(_specs(quick), rows)
           if spec.rig == "wing" and spec.level == top_level]
    contrast = [{**calibration_row(spec, kind, CONTRAST_EDGE),
                 "round_off_sensitivity": round_off_sensitivity(spec, kind)}
                for spec, kind, _ in top]
    bad = [_label(r) for r in scored if r not in good]
    floor = [r["physical_exact"] / r["noise_windows"] for r in v["wing"]
             if r.get("physical_exact") is not None]
    text = "\n".join([
        "## Calibration of the simulation error: the exact equation against the noise alone", "",
        "Each record's exact modal equation (the rig's truth, every term, library or not) scored "
        "by the windowed simulation NMSE (windows of 3 cycles, validation samples of the random "
        "half split), beside what the 1 % channel noise alone gives on the same samples (noisy "
        "against noise-free band-limited displacement). The default windowed error estimates "
        "each window's static offsets (the simulated mode's and those of every mode a term "
        "takes a displacement of): a quadratic stiffness holds each `p_j` off zero, "
        "accelerometers do not see it and the band removes it from the measured "
        "state, the initial condition and the inputs; the window is then integrated from a state "
        "consistent with the offsets and compared like with like. `no offset` is the error from "
        "the band-limited measured state, as first built. `truth over modes 1-5` (wing) is the "
        "rig's truth projected on five modes instead of the retained three, with the measured "
        "modes 4-5 as inputs. The whole-record column integrates the exact equation from rest "
        "over the record (the paper's simulation): a chirp taking a hardening mode up its "
        "backbone drifts in phase, so even the truth scores tens of percent there. The windowed "
        "error takes its states in its own band: from half the integration band's lower edge "
        f"({MEASURE_EDGE:g}x, 20 % of the mode's frequency) to its upper edge (why: "
        "after the table).", "",
        "The replica's truth is Eq. 15 itself. The wing is a finite-element model, and its "
        "modal truth is the pylon force projected on the retained modes 1-3: what the pylons "
        "do through every other mode (modes 4-5, the higher and the rigid-body modes, which the "
        "quadratic pylon force drives at twice and at the difference of the response's "
        "frequencies) is left out. Three noise-free columns on the same windows tell an error "
        "measure that is miscalibrated from a projected truth that is not the truth. "
        "`physical truth, exact coordinates`: the pylon force through every mode of the model "
        "(exact: the mode's equation in its own coordinate and the two pylon deflections the "
        "other modes give), on the exact modal coordinates of the model's response, with no "
        "band limit and no offset: the simulation's own floor (RK4 on inputs and force sampled "
        "at the record's rate). `physical truth, windows`: the same "
        "truth on those coordinates band-limited by the measure's band, with the "
        "offsets estimated as above: what the error measure itself costs an exact truth "
        "(`physical ratio`: over the noise only). `truth, exact coordinates`: the projected "
        "truth on the exact coordinates of modes 1-5, no band limit, no offset: what the "
        "projection costs before any measurement or band limit.", "",
        calibration_table(rows), "",
        f"Calibrated (the rig's truth within {CALIBRATED:g}x the noise): {len(good)} of "
        f"{len(scored)} records. Not calibrated: " + ("; ".join(bad) if bad else "none") + ".",
        "",
        f"With the physical truth in place of the projected one on the wing: "
        f"{len(v['physical_truth_calibrated'])} of {len(scored)} records within "
        f"{CALIBRATED:g}x the noise (the wing's physical truth scored on noise-free coordinates, "
        "the replica's truth on the noisy record). The physical truth on exact coordinates scores "
        + (f"{min(floor):.3g}x to {max(floor):.3g}x the noise (the simulation's own floor)"
           if floor else "nothing (no wing record)")
        + f". The error measure is calibrated against the physical truth on "
        f"{len(v['measure_calibrated'])} of {len(v['wing'])} wing records; on "
        f"{len(v['projection'])} of them the projected truth is not. On "
        f"{len(v['projection_alone'])} of these the projected truth fails already on the exact "
        f"modal coordinates, with no measurement, band limit or offset "
        f"({_ratio_range(v['projection_alone'], 'truth_exact')} the noise): the retained modes' "
        "equation is not the equation of the model, whose pylons act through the other modes "
        "that the quadratic force drives. "
        + ("On the others the projected truth is within the threshold on exact coordinates and "
           "fails only through the record's chain (modal transform of nine sensors onto five "
           "shapes, band limit, noise on the states; `truth, noise-free record` tells the noise "
           "apart): " + "; ".join(
               f"{r['rig']} mode {r['mode']} {r['kind']} level {r['level']:g} (exact coordinates "
               f"{r['truth_exact'] / r['noise_windows']:.3g}x, noise-free record "
               f"{r['truth_windows_clean'] / r['noise_windows']:.3g}x, noisy "
               f"{r['truth_windows'] / r['noise_windows']:.3g}x)" for r in v["chain"]) + ". "
           if v["chain"] else "")
        + "Where the physical truth itself is not calibrated, the error measure fails an exact "
        "truth: "
        + ("; ".join(_label(r, "physical_windows") for r in v["measure"]) if v["measure"]
           else "nowhere") + ". " + _own_band_text([row for *_, row in top], contrast)
        + "`python -m study.calibration --decompose MODE KIND LEVEL` "
        "scores one wing record's truths step by step from this ideal chain to the real one "
        "(the band limit without offsets, the exact part below the band put back, or a "
        "quadratic drift per window of it, the five-mode truth, the "
        "pseudo-inverse of the exact sensor displacements, the noise-free record); "
        f"`--measure-edge {CONTRAST_EDGE:g}` scores every record in the regression's band.", ""])
    return text, {"rows": rows, "calibrated": len(good), "records": len(scored),
                  "measure_calibrated": len(v["measure_calibrated"]),
                  "wing_records": len(v["wing"]),
                  "physical_truth_calibrated": len(v["physical_truth_calibrated"]),
                  "lower_edge": {"factor": CONTRAST_EDGE, "rows": contrast}}


def _own_band_text(rows: Sequence[dict], contrast: Sequence[dict]) -> str:
    """Why the error measure has its own band: the wing's top-level records (``rows``) against the
    same records scored in the regression's band (``contrast``)."""
    if not rows:
        return ""
    pairs = [(own, other) for own, other in zip(rows, contrast)
             if "error" not in own and "error" not in other]

    def ratio(row: dict, key: str) -> str:
        return _number(row[key] / row["noise_windows"])

    cases = "; ".join(
        f"mode {own['mode']} {own['kind']}: physical truth {ratio(other, 'physical_windows')}x "
        f"the noise in the regression's band, {ratio(own, 'physical_windows')}x in the "
        f"measure's (projected truth {ratio(other, 'truth_windows')}x, "
        f"{ratio(own, 'truth_windows')}x); a 1e-12 change of its force moves the rig's response "
        f"by {_number(other['round_off_sensitivity'])} of its peak" for own, other in pairs)
    resolution = np.median([own["noise_windows"] / other["noise_windows"] for own, other in pairs])
    return ("Why its own band: the quadratic pylon force puts content below the integration "
            "band's lower edge (40 % of the mode's frequency) into every coordinate, and it "
            "varies within a window, so neither a constant offset nor a quadratic drift per "
            "window fitted to the exact part below the band stands in for it (wing mode 3, "
            f"sine, level 10: `--decompose 3 sine 10 --measure-edge {CONTRAST_EDGE:g}`), "
            "while putting that part back brings the exact truth down to the simulation's own "
            "floor (its score on the exact coordinates). The regression needs no such content "
            "(one filter on every side of Eq. 10 keeps it exact); the simulation carries it, so "
            "the measure keeps it. On the wing's top level, where it matters most, scored in "
            f"the regression's band instead (`--measure-edge {CONTRAST_EDGE:g}`, the measure as "
            f"first built): {cases}. The price is a coarser resolution: the noise alone scores "
            f"{resolution:.3g}x higher in the measure's band (median of these records), as the "
            "integration amplifies the noise at low frequencies, and choosing by this error "
            "recovers known sparse supports no more often than the equation error (the factor "
            "swept from 0.5 to 1 against the calibration and the recovery: "
            "`nlrdm.model.settings.MEASURE_EDGE`). Where a 1e-12 change of the "
            "force moves the response by more than round-off (~1e-9), the rig's response at "
            "that level depends sensitively on its input, so the record's numbers differ "
            "between machines and builds, though each is a valid test. ")


def main(argv: list[str] | None = None) -> int:
    """``python -m study.calibration [--quick] [--json] [--measure-edge FACTOR]
    [--decompose MODE KIND LEVEL]``."""
    parser = argparse.ArgumentParser(prog="python -m study.calibration")
    parser.add_argument("--quick", action="store_true", help="the default level only")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--decompose", nargs=3, metavar=("MODE", "KIND", "LEVEL"),
                        help="one wing record's truth step by step, ideal chain to real chain")
    parser.add_argument("--lower-edge", "--measure-edge", type=float, default=MEASURE_EDGE,
                        metavar="FACTOR",
                        help="lower edge of the error measure's band, x the integration band's "
                             "(default %(default)g; 1: the regression's own band)")
    args = parser.parse_args(argv)
    if args.decompose:
        mode, kind, level = int(args.decompose[0]), args.decompose[1], float(args.decompose[2])
        steps = decomposition(DatasetSpec(rig="wing", mode=mode, noise=NOISE, seed=0,
                                          level=level), kind, args.lower_edge)
        if args.json:
            print(json.dumps(steps, indent=1))
        for key, meaning in () if args.json else DECOMPOSITION:
            value = steps[key]
            ratio = "" if value is None else f"  ({value / steps['noise_windows']:.3g}x noise)"
            print(f"{meaning:<72} {_number(value):>10}{ratio}")
        return 0
    rows = calibration_rows(args.quick, args.lower_edge)
    print(json.dumps(rows, indent=1) if args.json else calibration_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
