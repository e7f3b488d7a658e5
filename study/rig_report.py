"""The report's first section: the virtual rigs, their modes (Table 1, Fig. 11) and one burst test."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from nlrdm.plotting.files import save_figure
from study.rigs.burst import appropriated_burst
from study.rigs.wing import WingRig, wing_rig
from study.rigs.wing_fe import TABLE1_FREQ_HZ, TABLE1_MODAL_MASS, TABLE1_ZETA


def _table1(rig: WingRig) -> str:
    modes = rig.modes(5)
    rows = ["| mode | rig f (Hz) | Table 1 f (Hz) | rig zeta (%) | Table 1 zeta (%) | rig m (kg) | "
            "Table 1 m (kg) | symmetric | store participation |", "|---|---|---|---|---|---|---|---|---|"]
    for r in range(5):
        rows.append(
            f"| {r + 1} | {modes.freq_hz[r]:.2f} | {TABLE1_FREQ_HZ[r]:.2f} | {100 * modes.zeta[r]:.2f} | "
            f"{100 * TABLE1_ZETA[r]:.2f} | {modes.modal_mass[r]:.2f} | {TABLE1_MODAL_MASS[r]:.2f} | "
            f"{'yes' if modes.symmetric[r] else 'no'} | {100 * modes.store_participation[r]:.1f} % |")
    rigid = rig.modes(3, flexible=False).freq_hz
    return "\n".join(rows) + (f"\n\nRigid-body modes (heave, roll, sway): "
                              f"{', '.join(f'{f:.2f}' for f in rigid)} Hz "
                              f"({100 * rigid.max() / modes.freq_hz[0]:.0f} % of mode 1 at most).")


def plot_mode_shapes(rig: WingRig, path: Path) -> Path:
    """Fig. 11 analogue: vertical centreline shapes along the span, store lateral motion as arrows."""
    modes = rig.modes(5)
    y = np.array(rig.design.sensor_y)
    n_line = y.size
    figure, axes = plt.subplots(5, 1, figsize=(7, 9), sharex=True)
    for r, ax in enumerate(axes):
        shape = modes.shapes[:, r]
        ax.plot(y, shape[:n_line], "o-", label="wing, vertical")
        stores = (-rig.design.store_y, rig.design.store_y)
        ax.bar(stores, shape[n_line:n_line + 2], width=0.04, color="tab:orange", label="store, lateral")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylim(-1.15, 1.15)
        ax.set_ylabel(f"mode {r + 1}\n{modes.freq_hz[r]:.1f} Hz")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("span position from mid-span (m)")
    figure.suptitle("virtual wing rig: first five flexible mode shapes at the sensors")
    return save_figure(figure, path, dpi=100)


def plot_burst(rig: WingRig, path: Path) -> Path:
    """One appropriated burst test: shaker forces and the store accelerations."""
    test = appropriated_burst(rig, 1, noise=0.005, seed=1)
    record = test.record
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    top.plot(record.t, record.force[:, 0], lw=0.5, label="shaker 1")
    top.plot(record.t, record.force[:, 1], lw=0.5, label="shaker 2", alpha=0.7)
    for time in (test.t1, test.t2, test.t3):
        top.axvline(time, color="k", lw=0.5, ls="--")
    top.set_ylabel("force (N)")
    top.legend(loc="upper right")
    top.set_title(f"mode 1 appropriated burst chirp {test.freq_hz[0]:.2f}-{test.freq_hz[1]:.2f} Hz, "
                  f"pattern 1:{test.pattern[1]:.2f} (t1, t2, t3 dashed)")
    n_line = len(rig.design.sensor_y)
    bottom.plot(record.t, record.accel[:, n_line], lw=0.5, label="store 1 lateral")
    bottom.plot(record.t, record.accel[:, n_line + 1], lw=0.5, label="store 2 lateral", alpha=0.7)
    bottom.set_ylabel("acceleration (m/s²)")
    bottom.set_xlabel("time (s)")
    bottom.legend(loc="upper right")
    return save_figure(figure, path, dpi=100)


def section(out_dir: Path) -> tuple[str, dict]:
    """Markdown of the rig section, its figures written into ``out_dir``, and its numbers."""
    rig = wing_rig()
    shapes = plot_mode_shapes(rig, Path(out_dir) / "rig_mode_shapes.png")
    burst = plot_burst(rig, Path(out_dir) / "rig_burst_mode1.png")
    modes = rig.modes(5)
    text = "\n".join([
        "## The virtual wing/store/pylon rig", "",
        "A free-free aluminium beam wing on bungees, two stores swinging laterally on pylons whose "
        "springs follow Eq. 11 (store 1) and Eq. 12 (store 2) with their constant, linear, quadratic "
        "and cubic parts, nine accelerometers (seven vertical on the centreline, one lateral on each "
        "store) and two vertical shakers on the centreline. Its linear modes about the static "
        "equilibrium against the paper's Table 1 (store participation: share of the mode's strain "
        "energy in the pylon springs):", "", _table1(rig), "",
        f"![mode shapes]({shapes.name})", "",
        "Modes 1, 3 and 5 are symmetric and 2 and 4 antisymmetric, as in Fig. 11; the stores swing "
        "most in modes 1 and 2, which are therefore the most nonlinear.", "",
        f"![burst test]({burst.name})", "",
        "An appropriated burst: the force ramps up to t1, sweeps to t2, ramps down to t3, and the "
        "structure then decays freely inside the record, so the frequency-domain integration of the "
        "accelerations has no leakage.", ""])
    numbers = {"frequency_hz": modes.freq_hz.tolist(), "damping_ratio": modes.zeta.tolist(),
               "modal_mass": modes.modal_mass.tolist(),
               "store_participation": modes.store_participation.tolist()}
    return text, numbers
