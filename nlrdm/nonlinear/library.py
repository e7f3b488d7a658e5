"""Named physical effects and the candidate libraries built from them.

A library is built from effects (``cubic_stiffness``, ``quadratic_damping``, ...), so that a
diagnosis can speak of physics, not of columns. The default library ``cubic`` is the paper's
Eq. 14: the ten cubic monomials of three retained nonlinear modes. The terms themselves and their
names are :mod:`nlrdm.model.terms`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations_with_replacement

import numpy as np

from nlrdm.errors import OptionError
from nlrdm.model.terms import Factor, Term


@dataclass(frozen=True)
class Effect:
    """A named physical effect and the candidate terms that represent it.

    Parameters
    ----------
    name : str
        Effect name (DESIGN.md).
    meaning : str
        What it is physically, in words, for a diagnosis.
    build : callable
        ``build(modes, mode, param) -> list[Term]``: the terms for appropriated ``mode`` with
        retained nonlinear ``modes``.
    parameter : str or None
        Name and unit of the effect's free parameter, if it has one.
    identifiable : bool
        False when accelerometer data cannot reveal it (a static offset has no dynamic signature).
    """

    name: str
    meaning: str
    build: Callable[[tuple[int, ...], int, float], list[Term]]
    parameter: str | None = None
    identifiable: bool = True


def monomials(factors: Sequence[Factor], degree: int) -> list[Term]:
    """Every product of ``degree`` of the factors, repeats allowed, in combination order.

    ``monomials([Factor("p", 1), Factor("p", 2)], 2)`` is ``p1^2, p1*p2, p2^2``; the names are
    the terms' generated names.
    """
    return [Term(combo) for combo in combinations_with_replacement(factors, degree)]


def _monomials(modes: Sequence[int], degree: int) -> list[Term]:
    return monomials([Factor("p", m) for m in sorted(modes)], degree)


def _cross_cubic(modes: tuple[int, ...], mode: int, _param: float) -> list[Term]:
    direct = Term((Factor("p", mode, 3),))
    return [t for t in _monomials(modes, 3) if t != direct]


EFFECTS: dict[str, Effect] = {
    e.name: e
    for e in (
        Effect("cubic_stiffness",
               "hardening (or softening) spring of the mode itself: the cubic part of the pylon "
               "stiffness, Eq. 11-12",
               lambda modes, r, _: [Term((Factor("p", r, 3),))]),
        Effect("cross_coupling",
               "cubic coupling to the other retained modes: the same pylon springs seen through "
               "several mode shapes, or an imperfect appropriation",
               _cross_cubic),
        Effect("quadratic_stiffness",
               "asymmetric stiffness: a spring stiffer one way than the other, the quadratic part "
               "of Eq. 11-12",
               lambda modes, r, _: _monomials(modes, 2)),
        Effect("quadratic_damping",
               "velocity-squared damping: air or fluid drag on a moving part",
               lambda modes, r, _: [Term((Factor("v", r), Factor("absv", r)))]),
        Effect("cubic_damping",
               "damping that grows with the cube of velocity: viscous material or a damper "
               "stiffening with rate",
               lambda modes, r, _: [Term((Factor("v", r, 3),))]),
        Effect("coulomb_friction",
               "dry friction in a sliding joint or bolted interface: a force of constant size "
               "opposing the velocity",
               lambda modes, r, eps: [Term((Factor("tanh", r, param=eps),))],
               parameter="smoothing velocity (m/s)"),
        Effect("freeplay",
               "freeplay: a gap in a joint, no stiffness inside it and a spring outside",
               lambda modes, r, gap: [Term((Factor("gap", r, param=gap),))],
               parameter="gap half-width (m)"),
        Effect("static_offset",
               "a constant force (preload or weight): a static deflection, which accelerometers "
               "do not see",
               lambda modes, r, _: [Term()],
               identifiable=False),
    )
}

#: Named libraries: the effects they are built from.
LIBRARIES: dict[str, tuple[str, ...]] = {
    "cubic": ("cubic_stiffness", "cross_coupling"),
    "quadratic+cubic": ("quadratic_stiffness", "cubic_stiffness", "cross_coupling"),
}


def effect(name: str) -> Effect:
    """The catalog entry of an effect; OptionError names the known ones."""
    if name not in EFFECTS:
        raise OptionError(f"unknown effect {name!r}; known: {', '.join(EFFECTS)}")
    return EFFECTS[name]


def library_effects(name: str) -> tuple[str, ...]:
    """Effects of a named library; OptionError names the known libraries."""
    if name not in LIBRARIES:
        raise OptionError(f"unknown library {name!r}; known: {', '.join(LIBRARIES)}")
    return LIBRARIES[name]


def build_library(effects: Sequence[str], modes: Sequence[int], mode: int,
                  params: Mapping[str, float] | None = None) -> list[Term]:
    """Candidate terms of the given effects, without repeats, in effect order.

    Parameters
    ----------
    effects : sequence of str
        Effect names (see :data:`EFFECTS`).
    modes : sequence of int
        Retained nonlinear modes (1-based), e.g. (1, 2, 3) for Eq. 14.
    mode : int
        The appropriated mode r whose equation is fitted.
    params : mapping of str to float, optional
        Free parameter of each effect that has one (friction smoothing, gap).
    """
    modes = tuple(sorted(set(modes)))
    if mode not in modes:
        raise OptionError(f"mode {mode} is not among the retained modes {modes}")
    params = dict(params or {})
    terms: list[Term] = []
    for name in effects:
        entry = effect(name)
        if entry.parameter and name not in params:
            raise OptionError(f"effect {name!r} needs its {entry.parameter}")
        for term in entry.build(modes, mode, params.get(name, 0.0)):
            if term not in terms:
                terms.append(term)
    return terms


def effect_of(term: Term, mode: int) -> str:
    """The catalog effect a term belongs to, for appropriated ``mode``."""
    kinds = {f.kind for f in term.factors}
    if not term.factors:
        return "static_offset"
    if "gap" in kinds:
        return "freeplay"
    if kinds & {"tanh", "sign"}:
        return "coulomb_friction"
    if kinds == {"v", "absv"}:
        return "quadratic_damping"
    if kinds == {"v"} and term.degree == 3:
        return "cubic_damping"
    if term.is_displacement_monomial and term.degree == 2:
        return "quadratic_stiffness"
    if term.is_displacement_monomial and term.degree == 3:
        return "cubic_stiffness" if term.modes == (mode,) else "cross_coupling"
    return "other"


def candidate_parameters(name: str, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Values of an effect's free parameter to try, scaled to the measured response.

    Parameters
    ----------
    name : str
        ``"coulomb_friction"`` or ``"freeplay"``.
    p, v : ndarray, shape (N,)
        Modal displacement and velocity of the appropriated mode.

    Returns
    -------
    ndarray
        Smoothing velocities (0.1 % to 10 % of the peak velocity) or gap half-widths (1 % to
        60 % of the peak displacement), log-spaced.
    """
    if name == "coulomb_friction":
        return np.geomspace(1e-3, 1e-1, 9) * float(np.max(np.abs(v)))
    if name == "freeplay":
        return np.geomspace(1e-2, 0.6, 13) * float(np.max(np.abs(p)))
    raise OptionError(f"effect {name!r} has no free parameter")
