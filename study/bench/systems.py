"""The benchmark's truth systems: known sparse modal equations and the simulation case.

* :func:`sparse_problem`: a modal equation with known sparse nonlinear terms on smooth decaying
  three-mode responses (:func:`modal_decay`), its candidates a named library of
  :mod:`nlrdm.nonlinear.library`; :func:`bench_problem` and :func:`five_mode_problem` are the
  larger candidate sets the searches are timed on.
* :class:`SimulationCase`: the paper's mode 1 (Eq. 15) with ``p1^3`` and a cross term under a
  burst sine, the other modes prescribed; :func:`reference_response` is its fine reference and
  :func:`case_record` the same burst as a modal record.

Each system knows its true terms, so what a search or a rule returns can be checked against them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nlrdm.linear.signals import burst_sine
from nlrdm.model.terms import Factor, Term, encode, evaluate, parse_term
from nlrdm.nonlinear.library import build_library, library_effects, monomials
from nlrdm.nonlinear.regression import RegressionProblem, split_half
from nlrdm.records import ModalRecord
from nlrdm.simulation.rk4 import ModalResponse, simulate_equation
from study.rigs import NONLINEAR_MODES

FS_HZ = 1000.0
"""Sampling rate of the synthetic records (Hz)."""

FREQS_HZ = np.array([4.7, 7.3, 11.9, 17.2, 23.5])
"""Natural frequencies of the synthetic modes (Hz); unit modal masses."""

ZETA = 0.01
"""Damping ratio of the synthetic modes."""

AMPLITUDE_M = 2e-3
"""Peak modal displacement of the synthetic decays (m)."""


@dataclass(frozen=True)
class SparseSystem:
    """A known sparse modal equation: which mode, which library, which true terms.

    Parameters
    ----------
    mode : int
        Equation of mode ``mode`` (1-based).
    library : str
        Named library of :mod:`nlrdm.nonlinear.library` over the retained modes ``p1, p2, p3``
        (``"cubic"`` is Eq. 14).
    terms : dict of str to float
        True terms and the rms of their contribution as a fraction of the rms of ``k p_r``
        (the sign alternates with the order).
    """

    mode: int
    library: str
    terms: dict[str, float]


SYSTEMS = {
    "duffing": SparseSystem(1, "cubic", {"p1^3": 0.10}),
    "coupled-1": SparseSystem(1, "cubic", {"p1^3": 0.10, "p1^2*p2": 0.05, "p1*p2^2": 0.03}),
    "coupled-2": SparseSystem(2, "cubic", {"p2^3": 0.08, "p1^2*p2": 0.06, "p1*p2*p3": 0.03,
                                           "p2*p3^2": 0.03}),
    "quadratic-3": SparseSystem(3, "quadratic+cubic", {"p3^3": 0.08, "p3^2": 0.05,
                                                       "p1*p3": 0.03}),
}
"""Known sparse models of the rule check: Eq. 14's library (10 terms) or quadratic+cubic (16)."""


def modal_decay(n_samples: int, seed: int, n_modes: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Smooth decaying responses of ``n_modes`` (<= 5) modes, each mostly at its own frequency.

    Returns
    -------
    p, v : ndarray, shape (n_samples, n_modes)
        Modal displacements (m) and velocities (m/s), analytic.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) / FS_HZ
    omega = 2.0 * np.pi * FREQS_HZ[:n_modes]
    weights = np.eye(n_modes) + 0.3 * rng.random((n_modes, n_modes))
    phases = rng.uniform(0.0, 2.0 * np.pi, (n_modes, n_modes))
    decay = np.exp(-ZETA * omega * t[:, None])
    p = np.zeros((n_samples, n_modes))
    v = np.zeros((n_samples, n_modes))
    for r in range(n_modes):
        for j in range(n_modes):
            phase = omega[j] * t + phases[r, j]
            p[:, r] += weights[r, j] * decay[:, j] * np.sin(phase)
            v[:, r] += weights[r, j] * decay[:, j] * omega[j] * (
                np.cos(phase) - ZETA * np.sin(phase))
    return AMPLITUDE_M * p, AMPLITUDE_M * v


def _columns(terms: list[Term], p: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    """The terms evaluated on ``p``, ``v`` and their generated names."""
    return evaluate(terms, p, v), tuple(term.name for term in terms)


def sparse_problem(system: SparseSystem, noise_percent: float, seed: int,
                   n_samples: int = 10_000, coloured: bool = False) -> RegressionProblem:
    """A modal equation with known sparse nonlinear terms and noise, split in random halves.

    The target is ``y = c v_r + k p_r + sum_j A_j term_j + noise``; the noise has an rms of
    ``noise_percent`` % of the clean target's, white or ``coloured`` (a 25-sample moving average,
    as smooth as the residual of a band-limited integration).
    """
    rng = np.random.default_rng(seed)
    p, v = modal_decay(n_samples, seed)
    terms = build_library(library_effects(system.library), NONLINEAR_MODES, system.mode)
    theta, names = _columns(terms, p, v)
    r = system.mode - 1
    omega = 2.0 * np.pi * FREQS_HZ[r]
    linear = 2.0 * ZETA * omega * v[:, r] + omega**2 * p[:, r]
    truth = _true_terms(theta, names, system.terms, rms(omega**2 * p[:, r]))
    y = linear + theta[:, [names.index(name) for name in truth]] @ list(truth.values())
    e = rng.standard_normal(n_samples)
    if coloured:
        e = np.convolve(e, np.ones(25) / 25.0, mode="same")
    y += noise_percent / 100.0 * rms(y) * e / rms(e)
    train, valid = split_half(n_samples, seed)
    return RegressionProblem(theta, y, np.column_stack([v[:, r], p[:, r]]), names, ("c", "k"),
                             train, valid)


def true_coefficients(system: SparseSystem, problem: RegressionProblem) -> dict[str, float]:
    """The coefficients :func:`sparse_problem` put in (recomputed from its columns)."""
    scale = rms((2.0 * np.pi * FREQS_HZ[system.mode - 1]) ** 2 * problem.forced[:, 1])
    return _true_terms(problem.theta, problem.names, system.terms, scale)


def _true_terms(theta: np.ndarray, names: tuple[str, ...], fractions: dict[str, float],
                scale: float) -> dict[str, float]:
    """Coefficients giving each term an rms contribution of ``fraction * scale``, signs alternating."""
    return {name: (-1.0) ** i * fraction * scale / rms(theta[:, names.index(name)])
            for i, (name, fraction) in enumerate(fractions.items())}


def rms(x: np.ndarray) -> float:
    """Root mean square of ``x``."""
    return float(np.sqrt(np.mean(x**2)))


def bench_problem(n_terms: int, n_samples: int, seed: int = 0) -> RegressionProblem:
    """A problem with ``n_terms`` candidates: monomials of degree 2-3 of ``p1, p2, p3, v1``."""
    system = SYSTEMS["coupled-1"]
    base = sparse_problem(system, 1.0, seed, n_samples)
    p, v = modal_decay(n_samples, seed)
    # v1 scaled by 1 / omega_1 to displacement size, as the monomials' fourth variable
    variables = [Factor("p", 1), Factor("p", 2), Factor("p", 3), Factor("v", 1)]
    theta, names = _columns(monomials(variables, 3) + monomials(variables, 2), p,
                            v / (2.0 * np.pi * FREQS_HZ[0]))
    return RegressionProblem(theta[:, :n_terms], base.y, base.forced, names[:n_terms],
                             base.forced_names, base.train, base.valid)


def five_mode_problem(n_samples: int, seed: int = 0, damping: bool = False,
                      noise_percent: float = 1.0) -> RegressionProblem:
    """Mode 1 of five: all 35 cubic monomials of ``p1 .. p5`` (+ 15 with ``damping``: v1 times
    the quadratic monomials), true terms ``p1^3, p1^2*p2, p1*p3^2`` and white noise."""
    rng = np.random.default_rng(seed)
    p, v = modal_decay(n_samples, seed, n_modes=5)
    modes = tuple(range(1, 6))
    terms = build_library(library_effects("cubic"), modes, 1)
    if damping:
        terms += [Term((*term.factors, Factor("v", 1)))
                  for term in build_library(("quadratic_stiffness",), modes, 1)]
    theta, names = _columns(terms, p, v)
    omega = 2.0 * np.pi * FREQS_HZ[0]
    truth = _true_terms(theta, names, {"p1^3": 0.1, "p1^2*p2": 0.05, "p1*p3^2": 0.03},
                        rms(omega**2 * p[:, 0]))
    y = (2.0 * ZETA * omega * v[:, 0] + omega**2 * p[:, 0]
         + theta[:, [names.index(name) for name in truth]] @ list(truth.values()))
    y += noise_percent / 100.0 * rms(y) * rng.standard_normal(n_samples)
    train, valid = split_half(n_samples, seed)
    return RegressionProblem(theta, y, np.column_stack([v[:, 0], p[:, 0]]), names, ("c", "k"),
                             train, valid)



# --- the simulation case ---------------------------------------------------------------------

SIM_FS_HZ = 1024.0
"""Sampling rate of the simulation benchmark (Hz)."""

SIM_SAMPLES = 20_000
"""Output samples of the simulation benchmark (19.5 s at 1024 Hz)."""

SIM_MASS, SIM_C, SIM_K = 2.0, 1.92, 1.64e4
"""Mode 1 of the paper (Eq. 15): modal mass (kg), damping (N s/m), stiffness (N/m)."""

SIM_CUBIC, SIM_CROSS = 3.39e8, -1.53e9
"""Coefficients of ``p1^3`` (Eq. 15) and of the cross term ``p1^2*p2`` (N/m^3)."""


@dataclass(frozen=True)
class SimulationCase:
    """The benchmark equation: mode 1 with ``p1^3`` and ``p1^2*p2``, modes 2 and 3 prescribed.

    ``m a + c v + k p + A3 p^3 + A12 p^2 p2 = f`` under a burst sine at the linear frequency.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times (s).
    force : ndarray, shape (N,)
        Modal force of mode 1 (N).
    p_in, v_in : ndarray, shape (N, 3)
        Modal displacements (m) and velocities (m/s); columns 2 and 3 are the prescribed modes,
        column 1 holds only the initial state (rest).
    names : tuple of str
        Term names of the equation.
    coeffs : ndarray, shape (2,)
        Their coefficients.
    """

    t: np.ndarray
    force: np.ndarray
    p_in: np.ndarray
    v_in: np.ndarray
    names: tuple[str, ...]
    coeffs: np.ndarray

    @property
    def dt(self) -> float:
        """Sample interval (s)."""
        return float(self.t[1] - self.t[0])


def simulation_case(n_samples: int = SIM_SAMPLES, amplitude: float = 0.4) -> SimulationCase:
    """The benchmark equation's burst: ``amplitude`` N at the linear frequency (14.4 Hz).

    Ramp-up, hold and ramp-down end at 10 %, 30 % and 35 % of the record (2.0, 5.9 and 6.8 s
    at the full 20,000 samples), then a free decay. Mode 2 (17.5 Hz, 0.5 mm) and mode 3
    (32 Hz, 0.2 mm) are decaying sines with exact velocities.
    """
    t = np.arange(n_samples) / SIM_FS_HZ
    duration = n_samples / SIM_FS_HZ
    force = burst_sine(t, math.sqrt(SIM_K / SIM_MASS) / (2.0 * math.pi), amplitude,
                       0.1 * duration, 0.3 * duration, 0.35 * duration)
    p_in, v_in = np.zeros((n_samples, 3)), np.zeros((n_samples, 3))
    for j, (freq, peak, phase) in enumerate(((17.5, 5e-4, 0.3), (32.0, 2e-4, 1.1)), start=1):
        omega, decay = 2.0 * math.pi * freq, 0.1
        envelope = peak * np.exp(-decay * t)
        p_in[:, j] = envelope * np.sin(omega * t + phase)
        v_in[:, j] = envelope * (omega * np.cos(omega * t + phase) - decay * np.sin(omega * t + phase))
    return SimulationCase(t, force, p_in, v_in, ("p1^3", "p1^2*p2"),
                          np.array([SIM_CUBIC, SIM_CROSS]))


def reference_response(case: SimulationCase) -> ModalResponse:
    """The case's fine reference: mode 1 by the compiled RK4 at 64 substeps."""
    code = encode([parse_term(name) for name in case.names])
    return simulate_equation(SIM_MASS, SIM_C, SIM_K, code, case.coeffs, 1, case.force, case.p_in,
                             case.v_in, case.dt, substeps=64)


def case_record(case: SimulationCase) -> ModalRecord:
    """The benchmark equation's burst as a three-mode modal record (states known exactly)."""
    response = reference_response(case)
    p, v = case.p_in.copy(), case.v_in.copy()
    p[:, 0], v[:, 0] = response.p, response.v
    accel = np.gradient(v, case.dt, axis=0)
    accel[:, 0] = response.a
    force = np.zeros_like(p)
    force[:, 0] = case.force
    return ModalRecord(case.t, force, accel, np.array([SIM_MASS, 2.36, 1.51]), 1, disp=p, vel=v,
                       source="bench equation")

