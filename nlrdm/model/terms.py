"""Terms of a modal restoring force: factors, generated names, parsing, and compiled evaluation.

A term is a product of factors of the modal displacements ``p`` and velocities ``v``; its name is
generated from its factors (DESIGN.md): displacement factors before velocity factors, kinds in a
fixed order, mode index ascending — ``p1^3``, ``p1^2*p2``, ``v1*|v1|``, ``sign(v1)``,
``tanh(v1/0.001)``, ``gap(p1,0.002)``, ``max(p1-0.002,0)``, ``min(p1+0.002,0)``,
``slip(p1,0.001)``, and ``1`` for the constant.

``slip(p1,d)`` is the stop operator (Prandtl-Ishlinskii) of slip displacement ``d``: the
stretch ``s`` of a spring in series with a Coulomb slider that slips once ``|s|`` reaches ``d``,
``s(t) = clip(s(t-) + dp, -d, d)``. Its value depends on the history of ``p``, so it is carried
as the slider position ``z`` (``s = clip(p - z, -d, d)``; ``z`` starts at 0): :func:`evaluate`
runs it over a whole record, and the compiled :func:`term_values` reads ``z`` from the caller,
who commits it with :func:`commit_slip` at the end of each integration step.

The named physical effects built from these terms, and the libraries, are
:mod:`nlrdm.nonlinear.library`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from nlrdm.errors import OptionError
from nlrdm.scale import check_scale

#: Factor kinds; the index is the kind's code in compiled evaluation.
KINDS = ("p", "v", "absp", "absv", "sign", "tanh", "gap", "above", "below", "slip")
#: Canonical order of factors in a name: displacement kinds before velocity kinds.
_NAME_ORDER = ("p", "absp", "gap", "above", "below", "slip", "v", "absv", "sign", "tanh")
#: Kinds that read the displacement only (a term of these alone is a stiffness, not a damping).
DISPLACEMENT_KINDS = _NAME_ORDER[:6]
_POWERED_KINDS = ("p", "absp", "v", "absv")
_PARAMETER_KINDS = ("tanh", "gap", "above", "below", "slip")
#: Code of the history-dependent ``slip`` kind in compiled evaluation.
SLIP_CODE = KINDS.index("slip")


@dataclass(frozen=True)
class Factor:
    """One factor of a term.

    Parameters
    ----------
    kind : str
        ``"p"`` p^power, ``"v"`` v^power, ``"absp"`` |p|^power, ``"absv"`` |v|^power,
        ``"sign"`` sign(v), ``"tanh"`` tanh(v / param), ``"gap"`` p - param*clip(p/param, -1, 1)
        (a symmetric clearance), ``"above"`` max(p - param, 0) and ``"below"`` min(p + param, 0)
        (one-sided clearances), ``"slip"`` the stop operator of slip displacement param (a
        Jenkins element's spring stretch; see the module docstring).
    mode : int
        Mode number, from 1.
    power : int
        Exponent of the powered kinds (1 for the others).
    param : float
        Smoothing velocity of ``tanh`` (m/s), clearance of ``gap``, ``above`` and ``below`` (m),
        or slip displacement of ``slip`` (m); rounded to six significant digits so that a name
        and its term map one to one.
    """

    kind: str
    mode: int
    power: int = 1
    param: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise OptionError(f"unknown factor kind {self.kind!r}; known: {', '.join(KINDS)}")
        if self.mode < 1:
            raise OptionError(f"mode numbers start at 1, got {self.mode}")
        if self.power < 1 or (self.power != 1 and self.kind not in _POWERED_KINDS):
            raise OptionError(f"bad power {self.power} for a {self.kind!r} factor")
        needs_param = self.kind in _PARAMETER_KINDS
        if needs_param and not self.param > 0.0:
            raise OptionError(
                f"a {self.kind!r} factor needs a positive parameter, got {self.param}")
        if needs_param:
            check_scale(self.param, "parameter", f"a {self.kind!r} factor", error=OptionError)
        object.__setattr__(self, "param", float(f"{self.param:.6g}") if needs_param else 0.0)

    @property
    def name(self) -> str:
        """The factor as written in a term name."""
        base = {
            "p": f"p{self.mode}", "v": f"v{self.mode}",
            "absp": f"|p{self.mode}|", "absv": f"|v{self.mode}|",
            "sign": f"sign(v{self.mode})",
            "tanh": f"tanh(v{self.mode}/{self.param:.6g})",
            "gap": f"gap(p{self.mode},{self.param:.6g})",
            "above": f"max(p{self.mode}-{self.param:.6g},0)",
            "below": f"min(p{self.mode}+{self.param:.6g},0)",
            "slip": f"slip(p{self.mode},{self.param:.6g})",
        }[self.kind]
        return base if self.power == 1 else f"{base}^{self.power}"

    def _order(self) -> tuple:
        return (_NAME_ORDER.index(self.kind), self.mode, self.param)


@dataclass(frozen=True)
class Term:
    """A product of factors; the empty product is the constant ``1``."""

    factors: tuple[Factor, ...] = ()

    def __post_init__(self) -> None:
        merged: dict[tuple, Factor] = {}
        for factor in self.factors:
            key = factor._order()
            if key in merged and factor.kind in _POWERED_KINDS:
                old = merged[key]
                merged[key] = Factor(old.kind, old.mode, old.power + factor.power, old.param)
            elif key in merged:
                raise OptionError(f"factor {factor.name} repeats in a term")
            else:
                merged[key] = factor
        object.__setattr__(self, "factors", tuple(merged[k] for k in sorted(merged)))

    @property
    def name(self) -> str:
        """Canonical name (DESIGN.md grammar)."""
        return "*".join(f.name for f in self.factors) or "1"

    @property
    def modes(self) -> tuple[int, ...]:
        """Modes the term depends on, ascending."""
        return tuple(sorted({f.mode for f in self.factors}))

    @property
    def degree(self) -> int:
        """Total polynomial degree (non-polynomial factors count one)."""
        return sum(f.power for f in self.factors)

    @property
    def is_displacement_monomial(self) -> bool:
        """True for a pure monomial of modal displacements (a stiffness term)."""
        return bool(self.factors) and all(f.kind == "p" for f in self.factors)

    def __str__(self) -> str:
        return self.name


_FACTOR_PATTERNS = (
    (re.compile(r"^p(\d+)(?:\^(\d+))?$"), "p"),
    (re.compile(r"^v(\d+)(?:\^(\d+))?$"), "v"),
    (re.compile(r"^\|p(\d+)\|(?:\^(\d+))?$"), "absp"),
    (re.compile(r"^\|v(\d+)\|(?:\^(\d+))?$"), "absv"),
    (re.compile(r"^sign\(v(\d+)\)$"), "sign"),
    (re.compile(r"^tanh\(v(\d+)/([0-9.eE+-]+)\)$"), "tanh"),
    (re.compile(r"^gap\(p(\d+),([0-9.eE+-]+)\)$"), "gap"),
    (re.compile(r"^max\(p(\d+)-([0-9.eE+-]+),0\)$"), "above"),
    (re.compile(r"^min\(p(\d+)\+([0-9.eE+-]+),0\)$"), "below"),
    (re.compile(r"^slip\(p(\d+),([0-9.eE+-]+)\)$"), "slip"),
)


def parse_term(name: str) -> Term:
    """Term from its name; the inverse of :attr:`Term.name`.

    Raises
    ------
    OptionError
        If ``name`` does not follow the term grammar.
    """
    text = name.replace(" ", "")
    if text == "1":
        return Term()
    return Term(tuple(_parse_factor(part, name) for part in text.split("*")))


def _parse_factor(text: str, name: str) -> Factor:
    for pattern, kind in _FACTOR_PATTERNS:
        match = pattern.match(text)
        if not match:
            continue
        mode, extra = int(match.group(1)), match.group(2) if pattern.groups > 1 else None
        if kind in _PARAMETER_KINDS:
            return Factor(kind, mode, param=_parse_number(extra, name))
        return Factor(kind, mode, power=int(extra) if extra else 1)
    raise OptionError(f"cannot read term {name!r}: unknown factor {text!r}")


def _parse_number(text: str, name: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise OptionError(f"cannot read the parameter of term {name!r}") from None


def evaluate(terms: Sequence[Term], p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Evaluate terms on modal responses.

    Parameters
    ----------
    terms : sequence of Term
    p, v : ndarray, shape (N, R)
        Modal displacements (m) and velocities (m/s); column ``r - 1`` is mode r.

    Returns
    -------
    ndarray, shape (N, len(terms))
    """
    p, v = np.atleast_2d(p), np.atleast_2d(v)
    n_modes = p.shape[1]
    theta = np.ones((p.shape[0], len(terms)))
    for j, term in enumerate(terms):
        for factor in term.factors:
            if factor.mode > n_modes:
                raise OptionError(
                    f"term {term.name} needs mode {factor.mode}; the record has {n_modes}")
            theta[:, j] *= _factor_values(factor, p[:, factor.mode - 1], v[:, factor.mode - 1])
    return theta


def _factor_values(factor: Factor, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    kind, k, a = factor.kind, factor.power, factor.param
    if kind == "p":
        return p**k
    if kind == "v":
        return v**k
    if kind == "absp":
        return np.abs(p) ** k
    if kind == "absv":
        return np.abs(v) ** k
    if kind == "sign":
        return np.sign(v)
    if kind == "tanh":
        return np.tanh(v / a)
    if kind == "above":
        return np.maximum(p - a, 0.0)
    if kind == "below":
        return np.minimum(p + a, 0.0)
    if kind == "slip":
        return stop_operator(np.ascontiguousarray(p, dtype=float), a)
    return p - a * np.clip(p / a, -1.0, 1.0)


@njit(cache=True)
def stop_operator(p, d):  # pragma: no cover - compiled
    """The stop operator of slip displacement ``d`` (m) over a displacement history.

    Parameters
    ----------
    p : ndarray, shape (N,)
        Displacement (m), the slider starting at 0.
    d : float
        Slip displacement (m): the spring stretch at which the slider slips.

    Returns
    -------
    ndarray, shape (N,)
        Spring stretch ``s`` (m), ``|s| <= d``; a Jenkins element's force is ``k s``.
    """
    s = np.empty(p.size)
    z = 0.0
    for n in range(p.size):
        s[n] = min(max(p[n] - z, -d), d)
        z = p[n] - s[n]
    return s


@dataclass(frozen=True)
class TermCode:
    """Terms flattened into arrays for compiled evaluation (see :func:`term_values`).

    Factors of term ``j`` are rows ``start[j]:start[j + 1]``; ``kind`` indexes :data:`KINDS`,
    ``state`` is the 0-based mode index.
    """

    kind: np.ndarray
    state: np.ndarray
    power: np.ndarray
    param: np.ndarray
    start: np.ndarray

    @property
    def n_terms(self) -> int:
        """Number of encoded terms."""
        return len(self.start) - 1


def encode(terms: Sequence[Term]) -> TermCode:
    """Flatten terms for :func:`term_values`."""
    factors = [f for term in terms for f in term.factors]
    lengths = [len(term.factors) for term in terms]
    return TermCode(
        kind=np.array([KINDS.index(f.kind) for f in factors], dtype=np.int64),
        state=np.array([f.mode - 1 for f in factors], dtype=np.int64),
        power=np.array([f.power for f in factors], dtype=np.int64),
        param=np.array([f.param for f in factors], dtype=np.float64),
        start=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
    )


@njit(cache=True)
def term_values(kind, state, power, param, start, p, v, out,
                anchor=None):  # pragma: no cover - compiled
    """Fill ``out[j]`` with term j at one instant (compiled; arrays from :func:`encode`).

    ``p`` and ``v`` have shape (R,); ``out`` has shape (n_terms,). ``anchor`` (n_factors,)
    holds the slider position (m) of each ``slip`` factor, as left by :func:`commit_slip` at the
    end of the last step; without it every slider is at 0.
    """
    for j in range(len(start) - 1):
        value = 1.0
        for i in range(start[j], start[j + 1]):
            code = kind[i]
            x = v[state[i]] if code in (1, 3, 4, 5) else p[state[i]]
            if code <= 3:
                # a multiplication loop: numba's float ** int costs ~90 times more
                y = x if code <= 1 else abs(x)
                for _ in range(power[i]):
                    value *= y
            elif code == 4:
                value *= (x > 0.0) - (x < 0.0)
            elif code == 5:
                value *= np.tanh(x / param[i])
            elif code == 6:
                value *= x - param[i] * min(max(x / param[i], -1.0), 1.0)
            elif code == 7:
                value *= max(x - param[i], 0.0)
            elif code == 8:
                value *= min(x + param[i], 0.0)
            else:
                z = 0.0 if anchor is None else anchor[i]
                value *= min(max(x - z, -param[i]), param[i])
        out[j] = value


def slider_positions(kind: np.ndarray, state: np.ndarray, param: np.ndarray, p: np.ndarray,
                     rows: np.ndarray) -> np.ndarray:
    """Slider position of each ``slip`` factor at ``rows`` of a displacement history.

    Parameters
    ----------
    kind, state, param : ndarray, shape (n_factors,)
        Encoded factors (:func:`encode`).
    p : ndarray, shape (N, R)
        Modal displacements (m), every slider at 0 at the first sample.
    rows : ndarray of int, shape (n_rows,)
        Samples where the positions are wanted (e.g. where an integration starts).

    Returns
    -------
    ndarray, shape (n_rows, n_factors)
        ``z = p - s`` (m) for ``slip`` factors, the ``anchor`` that :func:`term_values` reads; 0
        for the other factors.
    """
    out = np.zeros((len(rows), kind.size))
    for i in np.flatnonzero(kind == SLIP_CODE):
        column = np.ascontiguousarray(p[:, state[i]], dtype=float)
        out[:, i] = (column - stop_operator(column, float(param[i])))[rows]
    return out


@njit(cache=True)
def commit_slip(kind, state, param, p, anchor):  # pragma: no cover - compiled
    """Move each ``slip`` factor's slider (``anchor``, m) to the end of a step at displacement ``p``.

    ``p`` has shape (R,), ``anchor`` (n_factors,); other factors' entries are left alone.
    """
    for i in range(kind.size):
        if kind[i] == SLIP_CODE:
            x = p[state[i]]
            anchor[i] = x - min(max(x - anchor[i], -param[i]), param[i])
