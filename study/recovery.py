"""Dynamic known-sparse recovery: which selection score returns the true support from time series.

The static rule check (:func:`study.bench.run_rule_check`) regresses on drawn samples; a time
series never enters it, so it cannot test the windowed simulation error. Here each known sparse
modal equation of mode 1 (mode 2 a prescribed input response) is integrated in time by the
compiled RK4 under an appropriated burst sine (Eq. 8), white or coloured (8-sample moving average)
noise is added to the force and acceleration channels, and the whole pipeline runs
(:func:`nlrdm.nonlinear.identify.identify`: frequency-domain integration, quadratic+cubic library
over modes 1-2, exhaustive search). Both rules choose from the same front: the equation error's
tolerance rule and the windowed simulation error's, and a third that takes the smallest size
whose windowed NMSE is within the record's noise-only windowed NMSE (:data:`study.front.RESOLUTION`
times it) of the front's best (``"simulation_noise"``, the resolution of the comparison's resolved
ranking as a tolerance). A case counts when the chosen terms are exactly the true ones.

``python -m study.recovery [--quick] [--split random|blocks] [--measure-edge FACTOR]``.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import numpy as np

from nlrdm.linear.signals import burst_sine
from nlrdm.model.settings import MEASURE_EDGE
from nlrdm.model.terms import encode, parse_term
from nlrdm.nonlinear.identify import candidate_terms, identify, regression_problem, shooting_data
from nlrdm.nonlinear.selection.rules import choose_model
from nlrdm.nonlinear.states import integration_band, modal_states
from nlrdm.records import ModalRecord
from nlrdm.simulation.rk4 import simulate_equation
from study.front import RESOLUTION, choose_on_stored_path
from study.harness import noise_only_nmse

FS = 512.0
MASS = np.array([1.5, 1.2])
FREQ = (14.0, 23.0)
ZETA = 0.005
P_PEAK, Q_PEAK = 2e-3, 1e-3
"""Target peak of mode 1 (m) and amplitude of the prescribed mode-2 response (m)."""


@dataclass(frozen=True)
class DynamicSystem:
    """A sparse modal equation of mode 1: each term's share of the linear force at the peak."""

    name: str
    shares: dict[str, float]


SYSTEMS = (DynamicSystem("cubic", {"p1^3": 0.05}),
           DynamicSystem("quadratic+cubic", {"p1^2": 0.05, "p1^3": 0.05}),
           DynamicSystem("coupled", {"p1^3": 0.05, "p1*p2^2": 0.03}))


def coefficients(system: DynamicSystem) -> dict[str, float]:
    """Coefficients (LHS sign) giving each term its share of ``k P`` at ``p1 = P``, ``p2 = Q``."""
    k = MASS[0] * (2 * np.pi * FREQ[0]) ** 2
    out = {}
    for name, share in system.shares.items():
        term = parse_term(name)
        size = np.prod([(P_PEAK if f.mode == 1 else Q_PEAK) ** f.power for f in term.factors])
        out[name] = share * k * P_PEAK / size
    return out


def dynamic_record(system: DynamicSystem, noise: float, seed: int, coloured: bool) -> ModalRecord:
    """The burst test of ``system`` with ``noise`` (fraction of each channel's RMS)."""
    omega = 2 * np.pi * np.array(FREQ)
    k, c = MASS[0] * omega[0] ** 2, 2 * ZETA * omega[0] * MASS[0]
    t = np.arange(0.0, 24.0, 1 / FS)
    force = np.zeros((t.size, 2))
    force[:, 0] = burst_sine(t, FREQ[0], P_PEAK * c * omega[0], 2.0, 6.0, 7.0)
    p, v = np.zeros((t.size, 2)), np.zeros((t.size, 2))
    envelope = np.clip(t / 2.0, 0.0, 1.0) * np.clip((12.0 - t) / 2.0, 0.0, 1.0)
    p[:, 1] = Q_PEAK * envelope * np.sin(omega[1] * t)
    v[:, 1] = np.gradient(p[:, 1], 1 / FS)
    truth = coefficients(system)
    code = encode([parse_term(n) for n in truth])
    response = simulate_equation(MASS[0], c, k, code, list(truth.values()), 1, force[:, 0], p, v,
                                 1 / FS, substeps=16)
    accel = np.column_stack([response.a, np.gradient(v[:, 1], 1 / FS)])
    rng = np.random.default_rng(seed)
    channels = [force[:, :1], accel]
    noisy = []
    for x in channels:
        e = rng.standard_normal(x.shape)
        if coloured:
            e = np.apply_along_axis(lambda col: np.convolve(col, np.ones(8) / 8, mode="same"), 0, e)
        e /= np.std(e, axis=0)
        noisy.append(x + noise * np.std(x, axis=0) * e)
    return ModalRecord(t=t, force=np.column_stack([noisy[0], force[:, 1]]), accel=noisy[1],
                       mass=MASS, mode=1)


RULES = ("equation", "simulation", "simulation_noise")
"""The rules compared (module docstring)."""


def noise_only(system: DynamicSystem, noise: float, seed: int, coloured: bool,
               split: str = "random", measure_edge: float = MEASURE_EDGE) -> float:
    """Noise-only windowed NMSE (%) of the record: noisy against noise-free band-limited
    displacement on the validation windows :func:`~nlrdm.nonlinear.identify.identify` scores
    (in the error's band, ``measure_edge``: :func:`nlrdm.nonlinear.states.measure_band`)."""
    noisy = dynamic_record(system, noise, seed, coloured)
    clean = dynamic_record(system, 0.0, seed, coloured)
    band = integration_band(noisy)
    states = modal_states(noisy, band)
    terms = candidate_terms(noisy, states, "quadratic+cubic", (), (1, 2), seed, split=split)
    data = shooting_data(noisy, states, regression_problem(noisy, states, terms, seed, split),
                         lower_edge=measure_edge)
    return noise_only_nmse(data, modal_states(clean, data.band_hz).p_band[:, 0])


FACTORS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
"""Tolerance factors (x the noise-only windowed NMSE) the noise-relative rule is replayed at."""


def run_recovery(noises: tuple[float, ...] = (0.005, 0.01, 0.02, 0.05),
                 seeds: tuple[int, ...] = (0, 1, 2), split: str = "random",
                 measure_edge: float = MEASURE_EDGE) -> dict:
    """Fraction of cases each rule of :data:`RULES` returns the true support (white, coloured),
    the windowed error in its band at ``measure_edge`` (:func:`nlrdm.nonlinear.states.measure_band`).

    Also ``factor_rates``: the noise-relative rule replayed at every factor of :data:`FACTORS`
    (:func:`factor_rates`), and ``fronts``, every case's front with its windowed errors.
    """
    hits = {(rule, colour): 0 for rule in RULES for colour in (False, True)}
    cases, misses, fronts = 0, [], []
    for system in SYSTEMS:
        for noise in noises:
            for seed in seeds:
                cases += 1
                for colour in (False, True):
                    result = identify(dynamic_record(system, noise, seed, colour),
                                      library="quadratic+cubic", modes=(1, 2), seed=seed,
                                      select="simulation", split=split,
                                      measure_edge=measure_edge)
                    front = [{"size": b.size, "terms": list(b.terms), "nmse_equation": b.nmse,
                              "nmse_simulation_windowed": e}
                             for b, e in zip(result.search.best_per_size,
                                             result.search.front_simulation)]
                    floor = noise_only(system, noise, seed, colour, split, measure_edge)
                    fronts.append({"system": system.name, "noise": noise, "seed": seed,
                                   "coloured": colour, "truth": sorted(system.shares),
                                   "noise_windows": floor, "front": front})
                    index = choose_on_stored_path(front, "simulation_noise", floor, RESOLUTION)
                    chosen = {"equation": set(choose_model(tuple(result.search.best_per_size)).terms),
                              "simulation": set(result.equation.terms),
                              "simulation_noise": set(front[index]["terms"])}
                    for rule, terms in chosen.items():
                        hit = terms == set(system.shares)
                        hits[rule, colour] += hit
                        if not hit:
                            misses.append({"system": system.name, "noise": noise, "seed": seed,
                                           "coloured": colour, "rule": rule,
                                           "chosen": sorted(terms)})
    return {"cases": cases, "rates": [{"select": rule, "white": hits[rule, False] / cases,
                                       "coloured": hits[rule, True] / cases}
                                      for rule in RULES],
            "misses": misses, "factor_rates": factor_rates(fronts, FACTORS), "fronts": fronts}


def factor_rates(fronts: list[dict], factors: tuple[float, ...]) -> list[dict]:
    """Recovery rate (white, coloured) of the noise-relative rule at each tolerance factor
    (x the record's noise-only windowed NMSE), replayed on the fronts of :func:`run_recovery`."""
    out = []
    for factor in factors:
        hits = {False: [], True: []}
        for case in fronts:
            index = choose_on_stored_path(case["front"], "simulation_noise",
                                          case["noise_windows"], factor)
            hits[case["coloured"]].append(set(case["front"][index]["terms"]) == set(case["truth"]))
        out.append({"factor": factor, "white": float(np.mean(hits[False])),
                    "coloured": float(np.mean(hits[True]))})
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m study.recovery [--quick] [--split S] [--measure-edge FACTOR]``: the rates as
    JSON."""
    parser = argparse.ArgumentParser(prog="python -m study.recovery")
    parser.add_argument("--quick", action="store_true", help="one noise level, one seed")
    parser.add_argument("--split", choices=("random", "blocks"), default="random")
    parser.add_argument("--measure-edge", type=float, default=MEASURE_EDGE, metavar="FACTOR",
                        help="lower edge of the windowed error's band, x the integration band's")
    args = parser.parse_args(argv)
    result = (run_recovery((0.01,), (0,), args.split, args.measure_edge) if args.quick
              else run_recovery(split=args.split, measure_edge=args.measure_edge))
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
