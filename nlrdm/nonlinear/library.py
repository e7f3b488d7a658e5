"""Named physical effects and the candidate libraries built from them.

A library is built from effects (``cubic_stiffness``, ``quadratic_damping``, ...), so that a
diagnosis can speak of physics, not of columns. The default library ``cubic`` is the paper's
Eq. 14: the ten cubic monomials of three retained nonlinear modes. The terms themselves and their
names are :mod:`nlrdm.model.terms`.

The joints of aircraft structures: a clearance changes the stiffness beyond it, both ways (the
sign of the coefficient says which: :meth:`Effect.reading`), symmetric (``freeplay``) or on one
side (``clearance_positive``, ``clearance_negative``); a bolted or sliding joint sticks, then slips,
and its force depends on the history of the motion: a Jenkins element (``jenkins_joint``), or a
few in parallel with log-spaced slip displacements, an Iwan model (``iwan_joint``).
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
    readings : (str, str) or None
        What a positive and a negative coefficient mean, for effects whose sign is physics.
    """

    name: str
    meaning: str
    build: Callable[[tuple[int, ...], int, float], list[Term]]
    parameter: str | None = None
    identifiable: bool = True
    readings: tuple[str, str] | None = None

    def reading(self, coefficients: Sequence[float]) -> str | None:
        """What the fitted coefficients of the effect's terms mean (by the sign of their sum)."""
        if self.readings is None:
            return None
        return self.readings[0] if float(np.sum(coefficients)) >= 0.0 else self.readings[1]


def monomials(factors: Sequence[Factor], degree: int) -> list[Term]:
    """Every product of ``degree`` of the factors, repeats allowed, in combination order.

    ``monomials([Factor("p", 1), Factor("p", 2)], 2)`` is ``p1^2, p1*p2, p2^2``; the names are
    the terms' generated names.
    """
    return [Term(combo) for combo in combinations_with_replacement(factors, degree)]


def _monomials(modes: Sequence[int], degree: int) -> list[Term]:
    return monomials([Factor("p", m) for m in sorted(modes)], degree)


#: Slip displacements of an Iwan model's Jenkins elements, as fractions of the largest one.
IWAN_FRACTIONS = (1.0, 1.0 / 3.0, 1.0 / 9.0, 1.0 / 27.0)

_CLEARANCE_READINGS = (
    "stiffness added beyond the clearance: freeplay taken up, a contact or stop closing "
    "(bilinear hardening)",
    "stiffness lost beyond the clearance: a preloaded joint opening (bilinear softening)")


def _one(kind: str) -> Callable[[tuple[int, ...], int, float], list[Term]]:
    """The build of an effect with one parametrised factor of the appropriated mode."""
    return lambda modes, r, param: [Term((Factor(kind, r, param=param),))]


def _iwan(modes: tuple[int, ...], mode: int, largest: float) -> list[Term]:
    return [Term((Factor("slip", mode, param=largest * share),)) for share in IWAN_FRACTIONS]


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
               _one("tanh"), parameter="smoothing velocity (m/s)"),
        Effect("freeplay",
               "a symmetric clearance of half-width g: the stiffness changes once |p| exceeds g; "
               "a positive coefficient adds stiffness beyond it (freeplay, contact: hardening), "
               "a negative one removes it (a preloaded joint opening: softening)",
               _one("gap"), parameter="gap half-width (m)", readings=_CLEARANCE_READINGS),
        Effect("clearance_positive",
               "a one-sided clearance g on the positive side: the stiffness changes once p "
               "exceeds +g only (a stop or contact on one side, a joint opening one way); the "
               "sign reads as for freeplay",
               _one("above"), parameter="clearance (m)", readings=_CLEARANCE_READINGS),
        Effect("clearance_negative",
               "a one-sided clearance g on the negative side: the stiffness changes once p falls "
               "below -g only; the sign reads as for freeplay",
               _one("below"), parameter="clearance (m)", readings=_CLEARANCE_READINGS),
        Effect("jenkins_joint",
               "a bolted or sliding joint that sticks, then slips: its tangential stiffness k in "
               "series with a Coulomb slider (a Jenkins element), stiff below the slip "
               "displacement d and a friction force k d beyond it; a hysteresis loop of area "
               "4 k d (X - d) per cycle of amplitude X, stiffness falling with amplitude",
               _one("slip"), parameter="slip displacement (m)",
               readings=("a joint that sticks, then slips",
                         "negative joint stiffness: no physical Jenkins element")),
        Effect("iwan_joint",
               "a joint that slips progressively, microslip before macroslip: parallel Jenkins "
               "elements (an Iwan model) with slip displacements log-spaced up to the largest; "
               "the coefficients are the joint stiffness spread over the slip displacements",
               _iwan, parameter="largest slip displacement (m)"),
        Effect("static_offset",
               "a constant force (preload or weight): a static deflection, which accelerometers "
               "do not see",
               lambda modes, r, _: [Term()],
               identifiable=False),
    )
}

#: Named libraries: the effects they are built from.
LIBRARIES: dict[str, tuple[str, ...]] = {
    "linear": (),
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
    """The catalog effect a term belongs to, for appropriated ``mode``.

    A ``slip`` term is one Jenkins element (``jenkins_joint``); several make an Iwan model, which
    only a set of terms can tell (:func:`effects_of`).
    """
    kinds = {f.kind for f in term.factors}
    if not term.factors:
        return "static_offset"
    for kind, name in (("slip", "jenkins_joint"), ("gap", "freeplay"),
                       ("above", "clearance_positive"), ("below", "clearance_negative")):
        if kind in kinds:
            return name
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


def effects_of(terms: Sequence[Term], mode: int) -> tuple[str, ...]:
    """The catalog effects of a set of terms, in order of first appearance.

    As :func:`effect_of`, except that two or more ``slip`` terms are one ``iwan_joint``.
    """
    names = [effect_of(term, mode) for term in terms]
    if names.count("jenkins_joint") > 1:
        names = ["iwan_joint" if n == "jenkins_joint" else n for n in names]
    return tuple(dict.fromkeys(names))


#: Candidate grid of each free parameter: (the response peak it scales, lowest and highest
#: fraction of that peak, number of log-spaced values). A clearance or slip displacement stays
#: below the peak: beyond it the term is the linear spring ``k p`` again.
_GRIDS = {
    "coulomb_friction": ("velocity", 1e-3, 1e-1, 9),
    "freeplay": ("displacement", 1e-2, 0.6, 13),
    "clearance_positive": ("positive", 1e-2, 0.6, 13),
    "clearance_negative": ("negative", 1e-2, 0.6, 13),
    "jenkins_joint": ("displacement", 1e-2, 0.6, 13),
    "iwan_joint": ("displacement", 0.1, 0.8, 7),
}


def candidate_parameters(name: str, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Values of an effect's free parameter to try, scaled to the measured response.

    Parameters
    ----------
    name : str
        An effect with a free parameter (``coulomb_friction``, ``freeplay``, the one-sided
        clearances, ``jenkins_joint``, ``iwan_joint``).
    p, v : ndarray, shape (N,)
        Modal displacement and velocity of the appropriated mode.

    Returns
    -------
    ndarray
        Log-spaced values: smoothing velocities (0.1 % to 10 % of the peak velocity); gap
        half-widths, slip displacements and one-sided clearances (1 % to 60 % of the peak
        displacement, on the clearance's side); the largest slip displacement of an Iwan model
        (10 % to 80 %).
    """
    if name not in _GRIDS:
        raise OptionError(f"effect {name!r} has no free parameter")
    scale, low, high, count = _GRIDS[name]
    peak = {"velocity": lambda: np.max(np.abs(v)), "displacement": lambda: np.max(np.abs(p)),
            "positive": lambda: np.max(p), "negative": lambda: -np.min(p)}[scale]()
    # a side the response never reaches gets clearances that no sample crosses (no signature)
    return np.geomspace(low, high, count) * max(float(peak), np.finfo(float).tiny)
