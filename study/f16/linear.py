"""The linear stage of the F-16 section: level-1 modes of both excitations, the stabilization
diagram, the FRFs of every level, and the level tracking (figures into the report folder)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from nlrdm.linear.excitation import estimate_frf
from nlrdm.linear.modal import ModalAnalysis, analyse_modal
from nlrdm.linear.tracking import Tracks
from nlrdm.plotting.files import save_figure
from nlrdm.plotting.linear import plot_stabilization, tracking_figure
from study.f16.data import LEVELS, load_level

EXCITATIONS = ("multisine", "sweep")
FRF_SENSOR = 2
"""Sensor whose FRF the level figure draws (0-based: sensor 3, on the payload next to its interface)."""


def linear_part(folder: Path, tracks: Mapping[str, Tracks], out_dir: Path) -> tuple[list[str], list[Path]]:
    """Markdown lines and figures of the linear stage on the F-16 files in ``folder``."""
    first = {ex: analyse_modal([load_level(folder, ex, 1)]) for ex in EXCITATIONS}
    drawn = [_stabilization(first["multisine"], out_dir / "f16_stabilization.png"),
             _frfs_by_level(folder, out_dir / "f16_frf_levels.png")]
    drawn += [tracking_figure(tracks[ex], out_dir / f"f16_tracking_{ex}.png",
                              f"{ex}: modes against force level") for ex in EXCITATIONS]
    lines = ["**Linear stage, level 1** (`nlrdm modal F16Data_FullMSine_Level1.mat`, no conversion; "
             "the FRF estimator follows the excitation):", "", _modes_table(first), "",
             "**Level tracking** (every level of both excitations analysed on its own, modes "
             "matched level to level; `*` flagged, `-` not found; frequency Hz / damping %):", ""]
    for ex in EXCITATIONS:
        lines += [f"{ex}:", "", "```", tracks[ex].table(), "```", ""]
    lines += ["Every mode softens and gains damping with the force: friction and slip in the "
              "payload-to-wing interfaces. The sweep crosses each resonance in less than one time "
              "constant (the non-dimensional sweep rate in the modal model's `estimation`), so its "
              "levels are not steady-state values: compare levels within one excitation only.", ""]
    return lines, drawn


def _modes_table(first: Mapping[str, ModalAnalysis]) -> str:
    rows = ["| excitation | frequency (Hz) | damping (%) | modal mass (kg) | flags |",
            "|---|---|---|---|---|"]
    for ex, analysis in first.items():
        m = analysis.model
        rows += [f"| {ex} | {f:.3f} | {100 * z:.2f} | {mass:.1f} | {', '.join(flags) or '—'} |"
                 for f, z, mass, flags in zip(m.freq_hz, m.zeta, m.modal_mass, m.flags)]
    return "\n".join(rows)


def _stabilization(analysis: ModalAnalysis, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(11, 5.5))
    plot_stabilization(ax, analysis)
    ax.set_title("multisine level 1: " + ax.get_title(), fontsize=9)
    return _save(fig, path)


def _frfs_by_level(folder: Path, path: Path) -> Path:
    """|H| at one sensor for every multisine level (the excited lines, periods averaged)."""
    fig, ax = plt.subplots(figsize=(11, 4.5))
    for level in LEVELS:
        frf = estimate_frf([load_level(folder, "multisine", level)]).frf
        ax.semilogy(frf.freq_hz, np.abs(frf.H[:, FRF_SENSOR, 0]), lw=0.8, color=plt.cm.viridis(level / 8),
                    label=f"level {level}")
    ax.set_xlim(2.0, 15.0)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"|H| sensor {FRF_SENSOR + 1} (m/s²/N)")
    ax.set_title("multisine FRFs per level: the peaks move down and flatten as the force rises")
    ax.legend(ncol=4, fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path) -> Path:
    return save_figure(fig, path, dpi=90)
