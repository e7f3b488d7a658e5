"""Writing a figure to a PNG file: the one place every figure of the package and the study goes."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt


def save_figure(fig: plt.Figure, path: str | Path, dpi: int = 110, tight: bool = True) -> Path:
    """Write ``fig`` to ``path`` (its folder created), close it and return the path.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
        PNG file to write.
    dpi : int
        Resolution (dots per inch).
    tight : bool
        Lay the figure out tightly first.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
