"""Figures of a diagnosis: where a modal equation fails and what adding an effect buys.

Every function writes one PNG and returns its path; the caller chooses the matplotlib backend.
The inputs are the records of :mod:`nlrdm.diagnosis.suspects`, :mod:`~nlrdm.diagnosis.ladder`
and :mod:`~nlrdm.diagnosis.residuals`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from nlrdm.diagnosis.ladder import Rung
from nlrdm.diagnosis.residuals import Comparison
from nlrdm.diagnosis.suspects import RULE_RELATIVE, DiagnosisReport
from nlrdm.plotting.files import save_figure

_PHASE_COLOURS = {"ramp-up": "tab:green", "steady": "tab:orange", "decay": "tab:blue"}
_MAP_BINS = 24


def _save(fig: plt.Figure, path: Path) -> Path:
    return save_figure(fig, path, dpi=110)


def response_figure(c: Comparison, path: Path, mode: int) -> Path:
    """Measured and simulated modal displacement, a zoom on the worst window, the residual over time."""
    fig, (top, zoom, bottom) = plt.subplots(3, 1, figsize=(9, 8.5))
    _overlay(top, c, np.ones(c.t.size, dtype=bool), mode)
    top.set_title(f"mode {mode}: measured and simulated response")
    worst = c.windows[0]
    _overlay(zoom, c, (c.t >= worst.start_s) & (c.t <= worst.end_s), mode)
    zoom.set_title(f"worst window {worst.start_s:.2f}-{worst.end_s:.2f} s ({worst.phase})")
    bottom.plot(c.t, c.residual, color="0.3", lw=0.6)
    for phase, colour in _PHASE_COLOURS.items():
        inside = c.phase == phase
        if inside.any():
            bottom.axvspan(c.t[inside][0], c.t[inside][-1], color=colour, alpha=0.08, label=phase)
    for rank, w in enumerate(c.windows, start=1):
        bottom.axvspan(w.start_s, w.end_s, color="tab:red", alpha=0.25,
                       label="worst windows" if rank == 1 else None)
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("residual force (N)")
    bottom.set_title("measured minus fitted restoring force")
    bottom.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def _overlay(ax: plt.Axes, c: Comparison, rows: np.ndarray, mode: int) -> None:
    """Measured (on top) and simulated displacement on ``rows``; a runaway simulation is clipped."""
    peak = 1e3 * float(np.max(np.abs(c.p[rows])))
    if c.simulated is not None:
        ax.plot(c.t[rows], 1e3 * c.simulated[rows], color="tab:red", lw=0.8, label="simulated")
        if 1e3 * np.max(np.abs(c.simulated[rows])) > 1.5 * peak:
            ax.set_ylim(-1.5 * peak, 1.5 * peak)
            ax.text(0.01, 0.04, "simulation leaves the axes", transform=ax.transAxes, color="tab:red")
    ax.plot(c.t[rows], 1e3 * c.p[rows], color="k", lw=0.8, ls="--", label="measured")
    ax.set_ylabel(f"p{mode} (mm)")
    ax.legend(loc="upper right", fontsize=8)


def residual_map_figure(c: Comparison, path: Path, mode: int) -> Path:
    """Mean residual restoring force over the (p_r, v_r) plane, binned."""
    sums, xe, ye = np.histogram2d(c.p, c.v, bins=_MAP_BINS, weights=c.residual)
    counts, _, _ = np.histogram2d(c.p, c.v, bins=(xe, ye))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(counts > 0, sums / counts, np.nan)
    limit = float(np.nanmax(np.abs(mean))) or 1.0
    fig, ax = plt.subplots(figsize=(6.5, 5))
    image = ax.pcolormesh(1e3 * xe, ye, mean.T, cmap="RdBu_r", vmin=-limit, vmax=limit)
    fig.colorbar(image, ax=ax, label="mean residual force (N)")
    ax.set_xlabel(f"p{mode} (mm)")
    ax.set_ylabel(f"v{mode} (m/s)")
    ax.set_title("measured minus fitted restoring force")
    return _save(fig, path)


def profiles_figure(c: Comparison, path: Path, mode: int) -> Path:
    """RMS residual binned against the modal displacement and against the velocity."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    left.plot(1e3 * c.by_amplitude.centers, c.by_amplitude.rms, "o-", color="tab:purple")
    left.set_xlabel(f"p{mode} (mm)")
    left.set_ylabel("RMS residual force (N)")
    right.plot(c.by_velocity.centers, c.by_velocity.rms, "o-", color="tab:brown")
    right.set_xlabel(f"v{mode} (m/s)")
    for ax in (left, right):
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
    fig.suptitle("residual against amplitude and velocity")
    return _save(fig, path)


def suspects_figure(report: DiagnosisReport, path: Path) -> Path:
    """Validation NMSE before and after adding each suspect effect, with the rule's threshold."""
    suspects = report.suspects[::-1]
    y = np.arange(len(suspects))
    after = np.array([s.nmse_after for s in suspects])
    colours = ["tab:red" if s.confident else "0.5" for s in suspects]
    fig, ax = plt.subplots(figsize=(7.5, 0.45 * max(len(suspects), 2) + 1.6))
    ax.hlines(y, np.minimum(after, report.nmse), np.maximum(after, report.nmse), color=colours, lw=3)
    ax.scatter(after, y, color=colours, zorder=3)
    ax.axvline(report.nmse, color="k", lw=1.0, label=f"model: {report.nmse:.3g} %")
    ax.axvline((1.0 - RULE_RELATIVE) * report.nmse, color="k", ls=":", lw=1.0,
               label=f"rule: a cut of {100 * RULE_RELATIVE:g} %")
    ax.set_yticks(y, [s.effect for s in suspects])
    ax.set_xscale("log")
    ax.set_xlabel("validation NMSE with the effect added (%, equation error)")
    ax.set_title(f"which effect is missing? verdict: {report.verdict}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=2, fontsize=8, frameon=False)
    return _save(fig, path)


DIAGNOSIS_FIGURES = ("response.png", "residual_map.png", "residual_profiles.png", "suspects.png")
"""File names of :func:`diagnosis_figures` (after the prefix); the last only with suspects."""


def diagnosis_figures(report: DiagnosisReport, folder: Path, prefix: str = "") -> list[Path]:
    """Every figure of a diagnosis into ``folder``; returns their paths."""
    c = report.comparison
    mode_number = c.mode
    response, residual_map, profiles, suspects = (folder / f"{prefix}{name}"
                                                  for name in DIAGNOSIS_FIGURES)
    paths = [response_figure(c, response, mode_number),
             residual_map_figure(c, residual_map, mode_number),
             profiles_figure(c, profiles, mode_number)]
    if report.suspects:
        paths.append(suspects_figure(report, suspects))
    return paths


def ladder_figure(rungs: Sequence[Rung], path: Path) -> Path:
    """Validation NMSE at each rung of the ladder: the equation error, the windowed simulation
    error (the calibrated one, each window from the measured state) and the whole-record
    simulation from rest (the paper's)."""
    labels = ["start"] + [f"+ {r.effects[-1]}" for r in rungs[1:]]
    x = np.arange(len(rungs))
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    ax.plot(x, [r.nmse_equation for r in rungs], "o-", label="equation error")
    for key, style, label in (("nmse_simulation_windows", "s-", "simulation error, windows"),
                              ("nmse_simulation", "^--", "simulation error, whole record")):
        values = [getattr(r, key) for r in rungs]
        ax.plot(x, [np.nan if v is None else v for v in values], style, label=label)
    ax.set_xticks(x, labels)
    ax.set_yscale("log")
    ax.set_ylabel("validation NMSE (%)")
    ax.set_title("the ladder: each accepted effect and the error it removes")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return _save(fig, path)
