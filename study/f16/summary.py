"""The F-16 analysis as text and figures: the e_RMS table, the ladder, the coefficients' physics,
measured against simulated accelerations on a test level, the ladder scored on held-out levels.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from nlrdm.plotting.files import save_figure
from study.f16.analysis import F16Result
from study.f16.data import TEST_LEVELS
from study.f16.sensors import simulate_sensors


def format_result(result: F16Result) -> str:
    """Readable tables: test-level e_RMS per method, the ladder, the physics."""
    payload = result.to_dict()
    lines = [f"torsion mode {payload['torsion']['mode']} "
             f"({payload['torsion']['frequency_hz']:.3f} Hz at level 3), coordinate: pseudo-inverse "
             f"of modes {payload['torsion']['coordinate']['kept']}, band "
             f"{payload['torsion']['coordinate']['band_hz']} Hz, leakage "
             f"{100 * payload['torsion']['coordinate']['total']:.1f} %",
             "", "simulation e_RMS on the test levels (m/s2, and % of RMS), sensors 1-3:"]
    for row in payload["torsion"]["test"]:
        for method, values in row["e_rms"].items():
            rel = row["e_rms_relative"][method]
            nm = row["nmse_equation"].get(method)
            lines.append(f"  L{row['level']} {method:16} " + " ".join(_num(v, ".4f") for v in values)
                         + "   " + " ".join(_num(None if v is None else 100 * v, ".1f") for v in rel)
                         + (f"   eq NMSE {nm:.3f} %" if nm is not None else ""))
    lines += ["", "ladder (held-out levels 2, 4, 6):"]
    for rung in payload["diagnosis"]["rungs"]:
        name = rung["effect"] + (" (k0 held)" if rung["anchored"] else "")
        lines.append(f"  {name:24} est {rung['nmse_estimation']:.4f} %, e_rms "
                     f"{100 * rung['e_rms_estimation_mean']:.1f} %  test NMSE "
                     + " ".join(f"{v:.4f}" for v in rung["nmse_test"].values()) + "  e_rms % "
                     + " | ".join(" ".join(f"{100 * x:.1f}" for x in v)
                                  for v in rung["e_rms_relative_test"].values()))
    lines += ["", "equivalent linear torsion at the test amplitudes (describing function):"]
    for row in payload["diagnosis"]["physics"]:
        lines.append(f"  L{row['level']} X = {1e3 * row['amplitude']:.3f} mm: "
                     f"{row['frequency_hz']:.3f} Hz, zeta {100 * row['damping_ratio']:.2f} %")
    return "\n".join(lines)


def _num(value, spec: str) -> str:
    return f"{'unstable':>8}" if value is None else f"{format(value, spec):>8}"


def response_figure(result: F16Result, path: Path, level: int = TEST_LEVELS[1]) -> Path:
    """Measured against simulated acceleration at sensor 2 on a test level, with a zoom on the
    torsion passage."""
    data = result.data
    record = data.physical[level]
    linear = simulate_sensors(data.basis, record.force, record.dt).accel
    nonlinear = simulate_sensors(data.basis, record.force, record.dt, result.rungs[-1].equation).accel
    fig, axes = plt.subplots(2, 1, figsize=(9, 6))
    passage = (record.t >= data.window_s[level][0]) & (record.t <= data.window_s[level][1])
    peak = record.t[passage][np.argmax(np.abs(record.accel[passage, 1]))]
    for ax, span in zip(axes, ((record.t[0], record.t[-1]), (peak - 2.0, peak + 2.0))):
        keep = (record.t >= span[0]) & (record.t <= span[1])
        ax.plot(record.t[keep], linear[keep, 1], "C0", lw=0.7, alpha=0.8, label="linear modal model")
        ax.plot(record.t[keep], nonlinear[keep, 1], "C3", lw=0.7, alpha=0.8, label="NL-RDM torsion")
        ax.plot(record.t[keep], record.accel[keep, 1], "k", lw=0.5, label="measured")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("sensor 2 (m/s²)")
    axes[0].set_title(f"F-16 sweep level {level} (held out): sensor 2, simulated from the force")
    axes[1].set_title("zoom: 4 s around the measured peak of the torsion passage")
    axes[0].legend(loc="upper right", fontsize=8)
    return save_figure(fig, path, dpi=110)


def ladder_figure(result: F16Result, path: Path) -> Path:
    """The ladder's equation NMSE and sensor-2 relative e_RMS on each held-out level."""
    rungs = result.rungs
    names = ["linear (c, k)"] + [f"+ {r.added}" + (" (k0 held)" if r.anchored else "")
                                 for r in rungs[1:]]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    axes[0].plot(names, [r.nmse_estimation for r in rungs], "ks--", lw=0.8,
                 label="estimation levels (chose)")
    axes[1].plot(names, [100 * np.mean([s.e_rms_relative[1] for s in r.e_rms_estimation.values()])
                         for r in rungs], "ks--", lw=0.8, label="estimation levels (chose)")
    for j, level in enumerate(TEST_LEVELS):
        axes[0].plot(names, [r.nmse_test[level] for r in rungs], "o-", label=f"level {level}")
        axes[1].plot(names, [100 * r.e_rms_test[level].e_rms_relative[1] for r in rungs], "o-",
                     label=f"level {level}")
        axes[1].axhline(100 * result.scores["linear"][level].e_rms_relative[1], color=f"C{j}",
                        ls="--", lw=0.8)
    axes[0].set_ylabel("equation NMSE (%)")
    axes[1].set_ylabel("sensor 2 simulation e_RMS (% of RMS)")
    axes[0].set_title("levels 2, 4, 6 held out; black: estimation (block validation)", fontsize=9)
    axes[1].set_title("coloured dashed: linear modal model (level 3)", fontsize=9)
    for ax in axes:
        ax.tick_params(axis="x", labelrotation=20, labelsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("diagnosis ladder, scored on held-out levels 2, 4, 6")
    return save_figure(fig, path, dpi=110)


def figures(result: F16Result, folder: Path) -> list[Path]:
    """Write the section's figures into `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    return [response_figure(result, folder / "f16_response.png"),
            ladder_figure(result, folder / "f16_ladder.png")]


def equation_text(result: F16Result) -> str:
    """The identified torsion equation, one term a line."""
    eq = result.rungs[-1].equation
    terms = "".join(f" + ({value:.4g}) {name}" for name, value in eq.terms.items())
    return f"{eq.mass:.4g} p'' + {eq.c:.4g} p' + {eq.k:.6g} p{terms} = f"



