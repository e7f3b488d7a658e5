"""Figures of the linear stage: the stabilization diagram, and modes tracked over levels.

No backend switch here: the caller chooses (the command line picks Agg).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np

from nlrdm.plotting.files import save_figure

if TYPE_CHECKING:
    from nlrdm.linear.modal import ModalAnalysis
    from nlrdm.linear.tracking import Tracks


def plot_stabilization(ax, analysis: ModalAnalysis) -> None:
    """Poles (model order against frequency) over the summed |FRF| of the band.

    Grey dots: poles in no reported mode; green circles: a sound mode's poles; red: a flagged
    mode's; dashed lines at the reported frequencies.
    """
    d, model = analysis.diagram, analysis.model
    free = d.cluster < 0
    ax.plot(d.freq_hz[free], d.order[free], ".", color="0.65", ms=3, label="not a mode")
    for r in range(model.freq_hz.size):
        colour = "C3" if model.flags[r] else "C2"
        mine = d.cluster == r
        ax.plot(d.freq_hz[mine], d.order[mine], "o", ms=4, mfc="none", color=colour)
        ax.axvline(model.freq_hz[r], color=colour, lw=0.7, ls="--")
    ax.plot([], [], "o", mfc="none", color="C2", label="mode")
    ax.plot([], [], "o", mfc="none", color="C3", label="flagged mode")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("model order")
    ax.set_xlim(d.band_hz)
    frf = analysis.estimate.frf
    keep = (frf.freq_hz >= d.band_hz[0]) & (frf.freq_hz <= d.band_hz[1])
    twin = ax.twinx()
    twin.semilogy(frf.freq_hz[keep], np.abs(frf.H[keep]).sum(axis=(1, 2)), color="C0", lw=0.8)
    twin.set_ylabel("sum of |H| (m/s²/N)", color="C0")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(analysis.estimate.estimator, fontsize=9)


def stabilization_figure(analysis: ModalAnalysis, folder: Path) -> Path:
    """Write ``stabilization.png`` into ``folder`` (created) and return its path."""
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(11, 5.5))
    plot_stabilization(ax, analysis)
    path = folder / "stabilization.png"
    return save_figure(fig, path, dpi=90)


def tracking_figure(tracks: Tracks, path: Path, title: str = "") -> Path:
    """Frequency change (%) and damping ratio (%) of every tracked mode against force level."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for r in range(tracks.freq_hz.shape[0]):
        f0 = tracks.freq_hz[r][np.isfinite(tracks.freq_hz[r])][0]
        label = f"{f0:.2f} Hz"
        axes[0].errorbar(tracks.level, 100 * (tracks.freq_hz[r] / f0 - 1),
                         100 * tracks.freq_std_hz[r] / f0, marker="o", ms=3, label=label)
        axes[1].errorbar(tracks.level, 100 * tracks.zeta[r], 100 * tracks.zeta_std[r],
                         marker="o", ms=3, label=label)
    axes[0].set_ylabel("frequency change from the lowest level (%)")
    axes[1].set_ylabel("damping ratio (%)")
    for ax in axes:
        ax.set_xlabel("force level (N)")
        ax.grid(True, lw=0.4)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    return save_figure(fig, path, dpi=90)
