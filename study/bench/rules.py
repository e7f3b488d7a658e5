"""The search's selection rule against known sparse models: how often it returns the true support.

``python -m study bench --rules`` runs :func:`run_rule_check` over the systems of
:mod:`study.bench.systems` (white and coloured noise) and prints :func:`print_rules`.
"""

from __future__ import annotations

from nlrdm.nonlinear.selection.exhaustive import exhaustive_search
from nlrdm.nonlinear.selection.rules import DEFAULT_TOLERANCE, choose_model
from study.bench.systems import SYSTEMS, sparse_problem


def run_rule_check(noises: tuple[float, ...] = (0.1, 0.5, 1.0, 2.0, 5.0),
                   seeds: tuple[int, ...] = (0, 1, 2, 3, 4),
                   tolerances: tuple[tuple[float, float], ...] = (
                       (0.0, 0.0), (1e-3, 0.0), (0.01, 0.0), (0.02, 1e-4), (0.05, 0.0),
                       (0.05, 1e-4), (0.1, 1e-4), (0.2, 0.0), (0.5, 0.0), (1.0, 0.0)),
                   n_samples: int = 10_000) -> dict:
    """How often each rule returns the true support of :data:`SYSTEMS`, white and coloured noise.

    Returns
    -------
    dict
        ``{"cases": int, "rates": [{"tolerance": [rel, abs], "white": rate, "coloured": rate}]}``
        where a rate is the fraction of (system, noise, seed) cases whose chosen subset is exactly
        the true support; ``(0, 0)`` is the bare minimum.
    """
    hits = {(tol, colour): 0 for tol in tolerances for colour in (False, True)}
    cases = 0
    for system in SYSTEMS.values():
        for noise in noises:
            for seed in seeds:
                cases += 1
                for colour in (False, True):
                    problem = sparse_problem(system, noise, seed, n_samples, colour)
                    result = exhaustive_search(problem)
                    truth = set(system.terms)
                    for tol in tolerances:
                        chosen = choose_model(result.best_per_size, "tolerance", tol)
                        hits[tol, colour] += set(chosen.terms) == truth
    return {"cases": cases, "default": list(DEFAULT_TOLERANCE),
            "rates": [{"tolerance": list(tol), "white": hits[tol, False] / cases,
                       "coloured": hits[tol, True] / cases} for tol in tolerances]}



def print_rules(result: dict) -> str:
    """The text ``python -m study bench --rules`` prints: one line per tolerance."""
    lines = [f"Selection rule against the true support ({result['cases']} cases per noise colour; "
             f"default tolerance {result['default']})",
             f"{'relative':>9} {'absolute':>9} {'white':>6} {'coloured':>8}"]
    for rate in result["rates"]:
        relative, absolute = rate["tolerance"]
        lines.append(f"{relative:>9g} {absolute:>9g} {rate['white']:>6.2f} {rate['coloured']:>8.2f}")
    return "\n".join(lines)
