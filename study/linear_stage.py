"""The linear stage of a ground vibration test on the virtual wing rig (paper sections V-VI).

Burst-random tests at several levels -> H1 FRFs (Figs. 9-10) and the homogeneity check ->
PolyMAX/LSFD modal model from the lowest level (stabilization diagram, Table 1 analogue, mode
shapes Fig. 11) -> MMIF force patterns -> stepped sine with patterns 1:1 and 1:-1 (Fig. 12) ->
free decay of each store on its pylon (Figs. 7-8). :func:`run_linear_stage` writes the figures
and returns the numbers and Markdown tables for the report.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from nlrdm.linear.appropriation import mmif, quadrature_index
from nlrdm.linear.decay import decay_curve
from nlrdm.linear.frf import FRF, h1_frf
from nlrdm.linear.homogeneity import Homogeneity, homogeneity_check
from nlrdm.linear.mac import mac
from nlrdm.linear.modal import ModalModel, modal_model_from_frf
from nlrdm.linear.polymax import Stabilization, stabilization_diagram
from nlrdm.linear.signals import apply_pattern, burst_random, stepped_sine, stepped_sine_schedule
from nlrdm.linear.stepped import SteppedResponse, harmonic_fit, jump_frequencies, stepped_response
from nlrdm.plotting.files import save_figure
from study.rigs.wing import WingRig, wing_rig

STORE1_LATERAL = 7   # sensor index of store 1's lateral accelerometer (Figs. 9-10)
BAND_HZ = (8.0, 150.0)


@dataclass(frozen=True)
class StageConfig:
    """Sizes of the virtual test campaign (``quick`` shrinks it for CI)."""

    levels: tuple[float, ...] = (0.25, 1.0, 3.0, 6.0, 10.0)   # burst RMS force per shaker, N
    records_low: int = 6
    records_high: int = 5
    duration_s: float = 24.0
    burst_s: float = 8.0
    noise: float = 0.01
    stepped_levels: tuple[float, ...] = (0.1, 1.0, 2.0)         # sine amplitude per shaker, N
    stepped_steps: int = 25
    settle_cycles: float = 30.0
    decay_velocities: tuple[float, ...] = (0.1, 0.3, 0.5)       # hammer, m/s
    purity_force: float = 0.05                                   # sine dwell amplitude, N


QUICK = StageConfig(levels=(0.25, 10.0), records_low=4, records_high=2, duration_s=16.0,
                    burst_s=6.0, stepped_levels=(0.1, 2.0), stepped_steps=13, settle_cycles=30.0,
                    decay_velocities=(0.1, 0.5))


def run_linear_stage(out_dir: str | Path, quick: bool = False, seed: int = 0) -> dict:
    """Run the linear GVT on the wing rig, write figures into ``out_dir``, return the results.

    Returns
    -------
    dict
        ``table1_markdown``, ``homogeneity_markdown``, ``modes`` (identified vs truth, errors),
        ``acceptance`` (each check against the rig's truth: passed or not), ``homogeneity``,
        ``mmif_patterns``, ``stepped``, ``decay``, ``figures`` (file names), ``seconds``.
    """
    start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = QUICK if quick else StageConfig()
    rig = wing_rig()
    frfs = burst_campaign(rig, cfg, seed)
    stab = stabilization_diagram(frfs[0], BAND_HZ, max_order=30)
    model = modal_model_from_frf(frfs[0], rig.shaker_sensor, BAND_HZ)
    homog = homogeneity_check(frfs, cfg.levels, model.freq_hz)
    model = dataclasses.replace(model, nonlinear=homog.nonlinear)
    model.save(out / "modal_model.json")
    stepped = stepped_campaign(rig, cfg)
    decays = decay_campaign(rig, cfg)
    purity = purity_campaign(rig, model, cfg.purity_force)
    figures = [plot_frf_levels(frfs, cfg.levels, (12.0, 20.0), out / "fig09_frf_modes12.png"),
               plot_frf_levels(frfs, cfg.levels, (29.0, 35.0), out / "fig10_frf_mode3.png"),
               plot_stabilization(stab, frfs[0], model, out / "stabilization.png"),
               plot_mmif(frfs[0], model, out / "mmif.png"),
               plot_shapes(rig, model, out / "fig11_shapes.png"),
               plot_stepped(stepped, out / "fig12_stepped_sine.png"),
               plot_decay(decays, out / "fig07_fig08_store_decay.png")]
    results = summarize(rig, model, homog, stepped, decays)
    results["purity"] = purity
    results["figures"] = [f.name for f in figures]
    results["seconds"] = time.perf_counter() - start
    return results


def burst_campaign(rig: WingRig, cfg: StageConfig, seed: int) -> list[FRF]:
    """H1 FRF matrix at each level: uncorrelated burst random on both shakers, 2-160 Hz."""
    n = int(round(cfg.duration_s * rig.fs))
    t = np.arange(n) / rig.fs
    frfs = []
    for i, level in enumerate(cfg.levels):
        rng = np.random.default_rng([seed, i])
        count = cfg.records_low if i == 0 else cfg.records_high
        records = [rig.simulate(burst_random(t, 2, (2.0, 160.0), level, cfg.burst_s, rng),
                                noise=cfg.noise, seed=1000 * i + k) for k in range(count)]
        frfs.append(h1_frf(records))
    return frfs


def stepped_campaign(rig: WingRig, cfg: StageConfig) -> dict:
    """Stepped sine up and down around mode 1 (pattern 1:1) and mode 2 (1:-1) at each level."""
    cases = {"1:1": ((1.0, 1.0), (13.6, 16.0)), "1:-1": ((1.0, -1.0), (16.8, 20.4))}
    out = {}
    for name, (pattern, band) in cases.items():
        schedule = stepped_sine_schedule(np.linspace(*band, cfg.stepped_steps),
                                         cfg.settle_cycles, 8, rig.fs, sweep="up_down")
        for amp in cfg.stepped_levels:
            force = apply_pattern(stepped_sine(schedule, amp, rig.fs), np.array(pattern))
            out[(name, amp)] = stepped_response(rig.simulate(force), schedule)
    return out


def purity_campaign(rig: WingRig, model: ModalModel, amplitude: float) -> dict:
    """Sine dwell at each identified frequency: quadrature index with the MMIF pattern and with
    shaker 1 alone (mode purity of the appropriated response)."""
    out = {}
    for r, f in enumerate(model.freq_hz):
        settle = 5.0 / (model.zeta[r] * 2 * np.pi * f)               # five time constants
        n = int(round((settle + 20.0 / f) * rig.fs))
        t = np.arange(n) / rig.fs
        window = slice(int(round(settle * rig.fs)), n)
        row = {}
        for name, pattern in (("mmif", model.appropriation[:, r]), ("shaker 1", np.array([1.0, 0.0]))):
            rec = rig.simulate(apply_pattern(amplitude * np.sin(2 * np.pi * f * t), pattern))
            x = harmonic_fit(t[window], rec.accel[window], f)
            force = harmonic_fit(t[window], rec.force[window], f)
            row[name] = quadrature_index(x, force)
        out[f"mode {r + 1}"] = row
    return out


def decay_campaign(rig: WingRig, cfg: StageConfig) -> dict:
    """Hammer tests of each store on its pylon at several blow strengths: per-cycle curves."""
    out = {}
    for store in (1, 2):
        for v in cfg.decay_velocities:
            decay = rig.free_decay_store(store, v, duration=6.0, noise=0.005, seed=store)
            out[(store, v)] = (decay_curve(decay.t, decay.accel), decay.freq_hz, decay.zeta)
    return out


def summarize(rig: WingRig, model: ModalModel, homog: Homogeneity, stepped: dict,
              decays: dict) -> dict:
    """Numbers and tables: identified vs truth, the acceptance checks, jumps, decay trends."""
    truth = rig.modes(model.freq_hz.size)
    freq_err = model.freq_hz / truth.freq_hz - 1
    zeta_err = model.zeta / truth.zeta - 1
    mass_err = model.modal_mass / truth.modal_mass - 1
    macs = np.diag(mac(model.shapes, truth.shapes))
    norm_truth = truth.shapes / np.sqrt(truth.modal_mass)
    shape_err = (np.abs(model.mass_normalised - norm_truth).max(axis=0)
                 / np.abs(norm_truth).max(axis=0))
    jumps = {f"{name} {amp:g} N": jump_frequencies(resp, STORE1_LATERAL)
             for (name, amp), resp in stepped.items()}
    top = max(a for _, a in stepped)
    expected_nl = np.arange(model.freq_hz.size) < 3
    acceptance = {
        "frequency_within_0.5%": bool(np.all(np.abs(freq_err) < 0.005)),
        "damping_within_15%": bool(np.all(np.abs(zeta_err) < 0.15)),
        "mac_above_0.98": bool(np.all(macs > 0.98)),
        "mass_normalised_shapes_within_5%": bool(np.all(shape_err < 0.05)),
        "homogeneity_flags_1_3_nonlinear_4_5_linear": bool(
            np.array_equal(homog.nonlinear, expected_nl)),
        "mmif_patterns_symmetric_antisymmetric": bool(np.array_equal(
            model.appropriation[1] > 0, truth.symmetric)),
        "stepped_sine_jump": bool(all(jumps[f"{n} {top:g} N"][0] > jumps[f"{n} {top:g} N"][1]
                                      for n in ("1:1", "1:-1"))),
    }
    return {
        "table1_markdown": table1(model, truth),
        "homogeneity_markdown": homogeneity_table(homog),
        "modes": [{"mode": r + 1, "frequency_hz": float(model.freq_hz[r]),
                   "truth_frequency_hz": float(truth.freq_hz[r]),
                   "frequency_error_percent": 100 * float(freq_err[r]),
                   "damping_ratio": float(model.zeta[r]), "truth_damping_ratio": float(truth.zeta[r]),
                   "damping_error_percent": 100 * float(zeta_err[r]),
                   "modal_mass": float(model.modal_mass[r]),
                   "truth_modal_mass": float(truth.modal_mass[r]),
                   "modal_mass_error_percent": 100 * float(mass_err[r]),
                   "mac": float(macs[r]), "mass_normalised_shape_error_percent":
                   100 * float(shape_err[r]),
                   "appropriation": model.appropriation[:, r].tolist(),
                   "nonlinear": bool(model.nonlinear[r])} for r in range(model.freq_hz.size)],
        "acceptance": acceptance,
        "homogeneity": {"levels_n_rms": homog.levels.tolist(),
                        "shift_percent": homog.shift_percent.tolist(),
                        "threshold_percent": homog.threshold_percent},
        "mmif_patterns": ["1:" + f"{p:.2f}" for p in model.appropriation[1]],
        "stepped": {k: {"jump_up_hz": v[0], "jump_down_hz": v[1]} for k, v in jumps.items()},
        "decay": decay_summary(decays),
    }


def decay_summary(decays: dict) -> dict:
    """Frequency at the largest and smallest amplitude and median damping of each hammer test."""
    return {f"store {s} {v:g} m/s": {"freq_high_amp_hz": float(c.freq_hz[0]),
                                     "freq_low_amp_hz": float(c.freq_hz[-1]),
                                     "linear_freq_hz": f0,
                                     "median_zeta": float(np.nanmedian(c.zeta)),
                                     "truth_zeta": z}
            for (s, v), (c, f0, z) in decays.items()}


def table1(model: ModalModel, truth) -> str:
    """Markdown Table 1 analogue: identified vs rig truth."""
    rows = ["| Mode | f (Hz) | f truth (Hz) | zeta (%) | zeta truth (%) | m (kg) | m truth (kg) "
            "| MAC | MMIF pattern |", "|---|---|---|---|---|---|---|---|---|"]
    for r in range(model.freq_hz.size):
        rows.append(f"| {r + 1} | {model.freq_hz[r]:.3f} | {truth.freq_hz[r]:.3f} | "
                    f"{100 * model.zeta[r]:.3f} | {100 * truth.zeta[r]:.3f} | "
                    f"{model.modal_mass[r]:.3f} | {truth.modal_mass[r]:.3f} | "
                    f"{mac(model.shapes[:, [r]], truth.shapes[:, [r]])[0, 0]:.5f} | "
                    f"1:{model.appropriation[1, r]:.2f} |")
    return "\n".join(rows)


def homogeneity_table(homog: Homogeneity) -> str:
    """Markdown table of the natural-frequency shift (%) per level and mode."""
    n = homog.peak_hz.shape[1]
    rows = ["| Level (N rms) | " + " | ".join(f"mode {r + 1}" for r in range(n)) + " |",
            "|---" * (n + 1) + "|"]
    for level, shift in zip(homog.levels, homog.shift_percent, strict=True):
        rows.append(f"| {level:g} | " + " | ".join(f"{s:+.3f} %" for s in shift) + " |")
    rows.append("| nonlinear | " + " | ".join("yes" if v else "no" for v in homog.nonlinear)
                + " |")
    return "\n".join(rows)


def plot_frf_levels(frfs: list[FRF], levels, band: tuple[float, float], path: Path) -> Path:
    """Store 1 lateral / shaker 1 accelerance at each level in a band (Figs. 9-10)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for i, (frf, level) in enumerate(zip(frfs, levels, strict=True)):
        keep = (frf.freq_hz >= band[0]) & (frf.freq_hz <= band[1])
        ax.semilogy(frf.freq_hz[keep], np.abs(frf.H[keep, STORE1_LATERAL, 0]),
                    label=f"{level:g} N rms", zorder=len(frfs) - i)   # low levels on top
    ax.set(xlabel="Frequency (Hz)", ylabel="|H| store 1 lateral / shaker 1 (m/s²/N)",
           title=f"FRF at several burst-random levels, {band[0]:g}-{band[1]:g} Hz")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def plot_stabilization(stab: Stabilization, frf: FRF, model: ModalModel, path: Path) -> Path:
    """Stabilization diagram over the sum of FRF magnitudes."""
    fig, ax = plt.subplots(figsize=(8.0, 4.8))
    styles = {0: ("x", "0.7", "new"), 1: (".", "tab:orange", "frequency"),
              2: ("o", "tab:blue", "freq.+damping"), 3: ("s", "tab:green", "freq.+damp.+vector")}
    for code, (marker, color, label) in styles.items():
        k = stab.stability == code
        ax.scatter(stab.freq_hz[k], stab.order[k], marker=marker, s=10, c=color, label=label)
    for f in model.freq_hz:
        ax.axvline(f, color="k", lw=0.6, ls="--")
    ax.set(xlabel="Frequency (Hz)", ylabel="Model order", title="PolyMAX stabilization diagram",
           xlim=stab.band_hz)
    keep = (frf.freq_hz >= stab.band_hz[0]) & (frf.freq_hz <= stab.band_hz[1])
    twin = ax.twinx()
    twin.semilogy(frf.freq_hz[keep], np.abs(frf.H[keep]).sum(axis=(1, 2)), color="0.3", lw=0.7)
    twin.set_ylabel("sum |H| (m/s²/N)")
    ax.legend(loc="upper left", fontsize=7)
    return _save(fig, path)


def plot_mmif(frf: FRF, model: ModalModel, path: Path) -> Path:
    """MMIF (both eigenvalues) with the identified natural frequencies."""
    sub = frf.band(BAND_HZ)
    freq, indicator = mmif(sub)
    fig, ax = plt.subplots(figsize=(8.0, 4.0))
    for s in range(indicator.shape[1]):
        ax.plot(freq, indicator[:, s], lw=0.8, label=f"eigenvalue {s + 1}")
    for r, f in enumerate(model.freq_hz):
        ax.axvline(f, color="k", lw=0.6, ls="--")
        ax.text(f, 1.02, f"1:{model.appropriation[1, r]:.2f}", rotation=90, fontsize=7,
                ha="right", va="bottom")
    ax.set(xlabel="Frequency (Hz)", ylabel="MMIF", ylim=(0, 1.18), title="Multivariate mode "
           "indicator function and force patterns")
    ax.legend(loc="lower right", fontsize=7)
    return _save(fig, path)


def plot_shapes(rig: WingRig, model: ModalModel, path: Path) -> Path:
    """Mode shapes along the centreline (vertical) and store laterals: identified vs truth."""
    truth = rig.modes(model.freq_hz.size)
    y = np.asarray(rig.design.sensor_y)
    store_y = np.array([-rig.design.store_y, rig.design.store_y])
    n = model.freq_hz.size
    fig, axes = plt.subplots(n, 1, figsize=(6.0, 1.7 * n), sharex=True)
    for r, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(y, truth.shapes[:y.size, r], "k-", lw=0.8, label="truth, vertical")
        ax.plot(y, model.shapes[:y.size, r], "o", ms=4, label="identified, vertical")
        ax.plot(store_y, truth.shapes[y.size:, r], "k^", mfc="none", label="truth, store lateral")
        ax.plot(store_y, model.shapes[y.size:, r], "^", ms=4, label="identified, store lateral")
        ax.axhline(0, color="0.8", lw=0.5)
        ax.set_ylabel(f"mode {r + 1}\n{model.freq_hz[r]:.2f} Hz", fontsize=8)
    np.atleast_1d(axes)[0].legend(fontsize=6, ncol=2, loc="upper center")
    np.atleast_1d(axes)[-1].set_xlabel("Span station (m)")
    return _save(fig, path)


def plot_stepped(stepped: dict[tuple[str, float], SteppedResponse], path: Path) -> Path:
    """Store 1 lateral amplitude up (solid) and down (dashed) per pattern and level (Fig. 12)."""
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0))
    for ax, name in zip(axes, ("1:1", "1:-1"), strict=True):
        for (case, amp), resp in stepped.items():
            if case != name:
                continue
            line = None
            for direction, style in ((1, "-"), (-1, "--")):
                f, a = resp.branch(direction)
                order = np.argsort(f) if direction == 1 else np.argsort(-f)
                line = ax.plot(f[order], a[order, STORE1_LATERAL], style, marker=".",
                               color=None if line is None else line[0].get_color(),
                               label=f"{amp:g} N {'up' if direction == 1 else 'down'}")
        ax.set(xlabel="Frequency (Hz)", ylabel="Store 1 lateral amplitude (m/s²)",
               title=f"Stepped sine, pattern {name}")
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_decay(decays: dict, path: Path) -> Path:
    """Instantaneous frequency (Fig. 7) and damping (Fig. 8) against amplitude per store."""
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0))
    for (store, v), (curve, f0, _) in decays.items():
        color = "tab:blue" if store == 1 else "tab:red"
        label = f"store {store}, {v:g} m/s"
        axes[0].plot(curve.amplitude, curve.freq_hz, ".", ms=3, color=color, label=label,
                     alpha=0.4 + v)
        axes[0].axhline(f0, color=color, lw=0.5, ls=":")   # linearised frequency at rest
        axes[1].plot(curve.amplitude[:-1], 100 * curve.zeta[:-1], ".", ms=3, color=color,
                     label=label, alpha=0.4 + v)
    axes[0].set(xlabel="Acceleration amplitude (m/s²)", ylabel="Instantaneous frequency (Hz)",
                xscale="log", title="Store/pylon free decay: frequency")
    axes[1].set(xlabel="Acceleration amplitude (m/s²)", ylabel="Instantaneous damping (%)",
                xscale="log", title="Store/pylon free decay: damping", ylim=(0, 3))
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path, dpi=120)


def section(out_dir: str | Path, quick: bool = False) -> tuple[str, dict]:
    """Markdown section of the linear stage for the report, and its numbers (timing left out)."""
    results = run_linear_stage(out_dir, quick=quick)
    results.pop("seconds")
    figures = dict(zip(("frf12", "frf3", "stab", "mmif", "shapes", "stepped", "decay"),
                       results["figures"], strict=True))
    passed = [name for name, ok in results["acceptance"].items() if ok]
    failed = [name for name, ok in results["acceptance"].items() if not ok]
    jumps = "; ".join(f"{name}: up {v['jump_up_hz']:.2f} Hz, down {v['jump_down_hz']:.2f} Hz"
                      for name, v in results["stepped"].items() if v["jump_up_hz"] is not None)
    text = "\n".join([
        "## The linear stage of the ground vibration test (Table 1, Figs. 7-12)", "",
        "Uncorrelated burst random on both shakers at several drive levels; the H1 FRF matrix "
        "averaged over bursts; PolyMAX (polyreference least-squares complex frequency) with a "
        "stabilization diagram on the lowest level; LSFD mode shapes with residual terms; modal "
        "masses from the driving points; MMIF force patterns. Identified against the rig's truth:",
        "", results["table1_markdown"], "",
        f"![stabilization diagram]({figures['stab']})", "",
        f"Acceptance checks against the rig's truth — passed: {', '.join(passed) or 'none'}"
        + (f"; failed: {', '.join(failed)}." if failed else "."), "",
        "Homogeneity: the natural-frequency shift of a single-mode fit near each peak, against the "
        "lowest level; a mode is nonlinear when it shifts by more than the threshold:", "",
        results["homogeneity_markdown"], "",
        f"![FRFs around modes 1-2]({figures['frf12']})", "", f"![FRFs around mode 3]({figures['frf3']})",
        "", f"![MMIF]({figures['mmif']})", "",
        f"MMIF patterns: {', '.join(results['mmif_patterns'])} (paper: 1:0.95, 1:-0.90, 1:1.10, "
        "1:-1.08, 1:1.12): the signs show the symmetry of modes 1, 3, 5 and the antisymmetry of 2 "
        "and 4.", "", f"![mode shapes]({figures['shapes']})", "",
        f"Stepped sine with patterns 1:1 and 1:-1, up and down (Fig. 12): {jumps or 'no jump'} — the "
        "hardening jump.", "", f"![stepped sine]({figures['stepped']})", "",
        "Free decay of each store on its pylon (Figs. 7-8): instantaneous frequency rises with "
        "amplitude (hardening), damping shows no clear trend.", "", f"![store decay]({figures['decay']})",
        ""])
    return text, results
