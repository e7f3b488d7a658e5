"""``python -m study f16``: the F-16 ground vibration test end to end, every method side by side.

levels → linear modal model (lowest estimation level) → torsion coordinate and its leakage →
held-out ladder (NL-RDM) → the baselines on the last rung's regression problem → the NARX peer →
e_RMS of the three sensors and equation NMSE on each test level, per method.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.signal

from baselines import METHODS
from nlrdm.errors import IdentificationError
from nlrdm.linear.tracking import Tracks
from nlrdm.nonlinear.states import modal_states
from study.f16.coordinate import ModalFilter, choose_filter, end_leakage, passage_window, torsion_record
from study.f16.data import ESTIMATION_LEVELS, LEVELS, TEST_LEVELS, decimate, load_level
from study.f16.evaluation import LevelScore
from study.f16.linearisation import equivalent_linear
from study.f16.narx import NarxSettings, compare
from study.f16.sensors import ModalBasis, simulate_sensors
from study.f16.torsion import (
    ANCHOR_LEVEL,
    BAND_HZ,
    PASSAGE_HZ,
    Rung,
    TorsionData,
    held_out_ladder,
    linear_equation,
    score_simulation,
    selection_equation,
    small_amplitude_stiffness,
    test_nmse,
    torsion_mode,
)

DECIMATION = 4
"""400 Hz → 100 Hz for the nonlinear stage (the torsion's third harmonic is ~22 Hz)."""


@dataclass(frozen=True)
class F16Result:
    """Everything ``python -m study f16`` reports (see :meth:`to_dict` for the JSON)."""

    modal: dict
    levels: list[dict]
    tracks: dict[str, Tracks]
    data: TorsionData
    filters: tuple[ModalFilter, ...]
    coordinate_fit: dict
    ends: dict
    rungs: list[Rung]
    scores: dict[str, dict[int, LevelScore]]
    nmse: dict[str, dict[int, float]]
    physics: list[dict]
    failed: dict[str, str]
    anchor: dict

    def to_dict(self) -> dict:
        """The DESIGN.md JSON of ``python -m study f16 --json``."""
        last = self.rungs[-1]
        return {
            "modal": self.modal, "levels": self.levels,
            "torsion": {
                "mode": self.data.mode, "frequency_hz": float(self.data.basis.freq_hz[self.data.mode - 1]),
                "terms": dict(last.equation.terms), "c": last.equation.c, "k": last.equation.k,
                "mass": last.equation.mass,
                "effects": list(last.equation.effects),
                "estimation_levels": list(ESTIMATION_LEVELS),
                "coordinate": self.filters[0].to_dict(),
                "coordinates": [{**f.to_dict(), "nmse_linear": self.coordinate_fit[f.kept]}
                                for f in self.filters],
                "end_leakage": self.ends,
                "window_s": {str(k): list(v) for k, v in self.data.window_s.items()},
                "rate_hz": {"identification": 1.0 / self.data.physical[TEST_LEVELS[0]].dt,
                            "scores": next(iter(self.scores["linear"].values())).rate_hz},
                "test": [self._test_row(level) for level in TEST_LEVELS],
                "anchor": self.anchor,
                "failed_methods": self.failed},
            "diagnosis": {"rungs": [self._rung_row(r) for r in self.rungs],
                          "physics": self.physics, "unexplained": self.unexplained()}}

    def _test_row(self, level: int) -> dict:
        return {"level": level,
                "e_rms": {m: _finite(s[level].e_rms) for m, s in self.scores.items()},
                "e_rms_relative": {m: _finite(s[level].e_rms_relative)
                                   for m, s in self.scores.items()},
                "nmse_equation": {m: v[level] for m, v in self.nmse.items()}}

    @staticmethod
    def _rung_row(rung: Rung) -> dict:
        return rung.to_dict()

    def unexplained(self) -> dict:
        """What the last rung leaves: its relative e_RMS and equation NMSE per test level, its
        residual's loop against the displacement on the estimation levels with the catalog's
        verdict, what the next rung refused and why, and the damping at vanishing amplitude."""
        last = self.rungs[-1]
        eq = last.equation
        stuck = eq.k + sum(a for t, a in eq.terms.items() if t.startswith("slip("))
        loops = {level: {key: row[key] for key in ("residual_share", "loop_share",
                                                   "history_dependent")}
                 | {"verdict": row["diagnose"]["verdict"]}
                 for level, row in last.residual.items()}
        refused = [c.to_dict() for c in last.tried if c.verdict != "accepted"]
        best_free = min((c for c in refused if c["free"]["passive"] is not None),
                        key=lambda c: c["free"]["nmse_estimation"], default=None)
        return {"e_rms_relative": {str(k): list(s.e_rms_relative) for k, s in last.e_rms_test.items()},
                "nmse_equation": {str(k): v for k, v in last.nmse_test.items()},
                "sensor_1_e_rms_relative": {str(k): s.e_rms_relative[0]
                                            for k, s in last.e_rms_test.items()},
                "residual_loop": loops,
                "catalog": _catalog_verdict(loops, refused),
                "next_rung_refused": refused,
                "best_non_passive": best_free,
                "damping_at_vanishing_amplitude": {
                    "model": eq.c / (2.0 * np.sqrt(max(stuck, 0.0) * eq.mass)),
                    f"level_{self.anchor['level']}": self.anchor["damping_ratio"]},
                "note": "the other five modes are linear (level-3 modal model) in every method; "
                        "their softening with level is not modelled"}


def _catalog_verdict(loops: Mapping[str, dict], refused: list[dict]) -> str:
    """The diagnosis in words: whether the last rung's residual loops and what the catalog can do."""
    if not loops:
        return "not diagnosed"
    shares = [100 * row["loop_share"] for row in loops.values()]
    looping = all(row["history_dependent"] for row in loops.values())
    if not looping:
        return (f"the last rung's residual loops against the displacement by {min(shares):.0f}-"
                f"{max(shares):.0f} % of its RMS on the estimation levels")
    return (f"the last rung's residual loops against the displacement on every estimation level "
            f"({min(shares):.0f}-{max(shares):.0f} % of its RMS differs between loading and "
            f"unloading at the same displacement and cycle amplitude): a history-dependent force "
            f"is left; no passive catalog effect added to the model lowers the estimation levels' "
            f"error by the rule (tried: {len(refused)}), so the catalog cannot express it")


def _finite(values) -> list:
    return [float(v) if np.isfinite(v) else None for v in values]


def analyse(folder: str | Path) -> F16Result:
    """Run the whole F-16 analysis on the benchmark's files in `folder`."""
    from nlrdm.linear.modal import estimate_modal_model

    full = {level: load_level(folder, "sweep", level) for level in (*ESTIMATION_LEVELS, *TEST_LEVELS)}
    model = estimate_modal_model([full[ESTIMATION_LEVELS[0]]])
    basis = ModalBasis(model.freq_hz, model.zeta, model.modal_mass, model.shapes,
                       model.shapes_at_shakers[0])
    data, filters, ends, fit = torsion_data(full, basis)
    anchor = _anchor(folder, data)
    rungs, last = held_out_ladder(data, anchor["k0"])
    _score_refused(data, rungs)
    scores = {"linear": {lv: score_simulation(data, "linear", None, lv) for lv in TEST_LEVELS}}
    nmse = {}
    methods, failed = {"nlrdm": rungs[-1].equation}, {}
    if last is not None:
        baselines, failed = _baselines(data, last)
        methods.update(baselines)
    for name, equation in methods.items():
        scores[name] = {lv: score_simulation(data, name, equation, lv) for lv in TEST_LEVELS}
        nmse[name] = {lv: test_nmse(data, equation, lv) for lv in TEST_LEVELS}
    nmse["linear_refit"] = dict(rungs[0].nmse_test)
    scores["linear_refit"] = dict(rungs[0].e_rms_test)
    narx = [s for s in compare(folder, "sweep", NarxSettings()) if s.kind == "simulation"]
    scores["sysidentpy_narx"] = {s.level: s for s in narx if s.method == "narx"}
    scores["sysidentpy_arx"] = {s.level: s for s in narx if s.method == "arx"}
    tracks = track_levels(folder)
    return F16Result(modal=_modal_json(model), levels=level_rows(tracks), tracks=tracks, data=data,
                     filters=filters, coordinate_fit=fit, ends=ends, rungs=rungs, scores=scores, nmse=nmse,
                     physics=physics(data, rungs[-1]), failed=failed, anchor=anchor)


def _score_refused(data: TorsionData, rungs: list[Rung]) -> None:
    """Score the unconstrained fits the ladder refused as not passive (their ``free`` rows gain
    the mean relative e_RMS simulated on the estimation levels, ``nmse_test`` and
    ``e_rms_relative_test``): scores only, to show
    what the refusal costs or saves there; the ladder has already been chosen."""
    from nlrdm.model.equation import ModalEquation

    done: dict[tuple, dict] = {}
    for candidate in (c for rung in rungs for c in rung.tried):
        free = candidate.free
        if free["passive"] is None:
            continue
        key = (free["c"], tuple(free["terms"].items()))
        if key not in done:
            equation = ModalEquation(data.mode, float(data.basis.mass[data.mode - 1]), free["c"],
                                     free["k"], dict(free["terms"]))
            estimation = [score_simulation(data, "free", equation, lv).e_rms_relative
                          for lv in data.estimation]
            done[key] = {
                "e_rms_estimation_mean": _finite([np.mean(estimation)])[0],
                "nmse_test": {str(lv): test_nmse(data, equation, lv) for lv in TEST_LEVELS},
                "e_rms_relative_test": {
                    str(lv): _finite(score_simulation(data, "free", equation, lv).e_rms_relative)
                    for lv in TEST_LEVELS}}
        free.update(done[key])


def _anchor(folder: str | Path, data: TorsionData) -> dict:
    """The small-amplitude torsion: level 1's linear modal model (near-linear, not a test level),
    its mode nearest the torsion's frequency."""
    from nlrdm.linear.modal import estimate_modal_model

    model = estimate_modal_model([load_level(folder, "sweep", ANCHOR_LEVEL)])
    j = int(np.argmin(np.abs(model.freq_hz - data.basis.freq_hz[data.mode - 1])))
    freq = float(model.freq_hz[j])
    return {"level": ANCHOR_LEVEL, "frequency_hz": freq, "damping_ratio": float(model.zeta[j]),
            "k0": small_amplitude_stiffness(data, freq)}


def torsion_data(full: Mapping[int, object], basis: ModalBasis):
    """Decimated levels, windows, the torsion coordinate, its leakage and the end check.

    Every kept set's leakage is measured; the coordinate used is the one whose linear Eq. 10
    fits the estimation levels best (validation NMSE): with three nearly collinear shapes, a
    larger pseudo-inverse removes the left-out modes' share but amplifies shape error and noise
    (its ``noise_gain``), which the linear model's leakage does not see and the data do.
    """
    physical = {level: decimate(record, DECIMATION) for level, record in full.items()}
    windows = {level: passage_window(record, PASSAGE_HZ) for level, record in physical.items()}
    mode = torsion_mode(basis)
    first = physical[ESTIMATION_LEVELS[0]]
    linear = simulate_sensors(basis, first.force, first.dt)
    measured = choose_filter(basis, linear, first.dt, mode, BAND_HZ,
                             _mask(first.t, windows[ESTIMATION_LEVELS[0]]))
    candidates = {f.kept: _with_coordinate(physical, windows, basis, mode, f.kept) for f in measured}
    fit = {kept: linear_equation(d).validation["nmse_equation"] for kept, d in candidates.items()}
    filters = tuple(sorted(measured, key=lambda f: fit[f.kept]))
    data = candidates[filters[0].kept]
    ends = {str(level): end_leakage(data.estimation[level], BAND_HZ,
                                    _mask(data.estimation[level].t, windows[level])).to_dict()
            for level in ESTIMATION_LEVELS}
    return data, filters, ends, fit


def _with_coordinate(physical, windows, basis: ModalBasis, mode: int,
                     kept: tuple[int, ...]) -> TorsionData:
    modal = {level: torsion_record(physical[level], basis, kept, mode) for level in physical}
    return TorsionData(mode=mode, basis=basis,
                       estimation={lv: modal[lv] for lv in ESTIMATION_LEVELS},
                       test={lv: modal[lv] for lv in TEST_LEVELS}, physical=physical,
                       window_s=windows, band_hz=BAND_HZ)


def _mask(t: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (t >= window[0]) & (t <= window[1])


def _baselines(data: TorsionData, last) -> dict:
    """Every selection method of ``baselines.METHODS`` on the last rung's joint problem; a
    method that fails is reported by its error, not dropped."""
    equations, failed = {}, {}
    for name, select in METHODS.items():
        if name == "exhaustive":
            continue  # the exhaustive search is NL-RDM's own, already in as "nlrdm"
        try:
            equations[name] = selection_equation(data, select(last.problem))
        except IdentificationError as error:
            failed[name] = str(error)
    return equations, failed


def physics(data: TorsionData, rung: Rung) -> list[dict]:
    """Per test level: the torsion amplitude and the equation's equivalent frequency and damping."""
    rows = []
    for level, record in data.test.items():
        states = modal_states(record, data.band_hz, *data.window_s[level])
        p = states.p_band[states.window, data.mode - 1]
        amplitude = float(np.max(np.abs(scipy.signal.hilbert(p))))
        rows.append({"level": level, **equivalent_linear(rung.equation, amplitude).to_dict()})
    return rows


def track_levels(folder: str | Path) -> dict[str, Tracks]:
    """Each excitation's modes tracked over the levels by the linear stage
    (:func:`nlrdm.linear.tracking.track_records`)."""
    from nlrdm.linear.tracking import track_records

    return {excitation: track_records([load_level(folder, excitation, level) for level in LEVELS])
            for excitation in ("sweep", "multisine")}


def level_rows(by_excitation: Mapping[str, Tracks]) -> list[dict]:
    """The JSON ``levels``: each level's modes; a mode not found at a level is left out."""
    rows = []
    for excitation, tracks in by_excitation.items():
        for i, force in enumerate(tracks.level):  # ascending force: level i + 1
            found = np.isfinite(tracks.freq_hz[:, i])
            rows.append({"excitation": excitation, "level": i + 1, "force_n": float(force),
                         "modes": [{"frequency_hz": float(f), "damping_ratio": float(z)}
                                   for f, z in zip(tracks.freq_hz[found, i], tracks.zeta[found, i])]})
    return rows


def _modal_json(model) -> dict:
    return {"modes": [{"frequency_hz": float(f), "damping_ratio": float(z), "modal_mass": float(m)}
                      for f, z, m in zip(model.freq_hz, model.zeta, model.modal_mass)]}
