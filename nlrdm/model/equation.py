"""Identified modal equations and the extended modal model (Eq. 15), its direct-only submodel (Eq. 16).

One :class:`ModalEquation` per mode::

    m p_r'' + c p_r' + k p_r + sum_j A_j term_j(p, v) = f_r(t)

Linear modes have no terms. The :class:`ExtendedModalModel` joins them, prints itself the way the
paper writes Eq. 15 and saves to JSON (DESIGN.md keys); :mod:`nlrdm.simulation` integrates them
under any modal forcing.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from nlrdm.errors import OptionError, RecordError
from nlrdm.model.settings import Settings
from nlrdm.model.terms import TermCode, encode, parse_term
from nlrdm.scale import check_scale

MAX_COEFFICIENT = 1e100
"""Largest magnitude of a term's coefficient: a cubic term of micro-metre motion has a large
coefficient, and its product with the term (a force) is what the arithmetic must hold."""


@dataclass(frozen=True)
class ModalEquation:
    """One modal equation of motion, identified or linear.

    Parameters
    ----------
    mode : int
        Mode number r (from 1).
    mass, c, k : float
        Modal mass (kg), damping (N s/m) and stiffness (N/m) of Eq. 4.
    terms : dict of str to float
        Nonlinear terms and their coefficients, left-hand-side sign (Eq. 15).
    effects : tuple of str
        Physical effects the terms stand for.
    library : tuple of str
        Candidate terms that were searched (empty for a linear mode).
    validation : dict
        ``nmse_equation``, ``nmse_simulation`` (%) and ``mse_paper`` on the held-out half.
    validity : dict
        Amplitude range of the data each state was identified from: ``{"p1": [lo, hi], ...}``.
    settings : Settings or None
        How it was identified (band, seed, retained modes, first fitted time); None for a linear
        mode that was not identified.
    """

    mode: int
    mass: float
    c: float
    k: float
    terms: dict[str, float] = field(default_factory=dict)
    effects: tuple[str, ...] = ()
    library: tuple[str, ...] = ()
    validation: dict = field(default_factory=dict)
    validity: dict = field(default_factory=dict)
    settings: Settings | None = None

    def __post_init__(self) -> None:
        if not self.mass > 0.0:
            raise OptionError(f"mode {self.mode}: modal mass must be positive, got {self.mass}")
        for name, value in {"mass": self.mass, "c": self.c, "k": self.k}.items():
            check_scale(value, name, f"mode {self.mode}")
        for name, value in self.terms.items():  # k / p^2 of micro-metre motion is large
            check_scale(value, f"coefficient of {name}", f"mode {self.mode}",
                        high=MAX_COEFFICIENT, low=0.0)
        for name in (*self.terms, *self.library):
            if not isinstance(name, str):
                raise RecordError(f"mode {self.mode}: the term {name!r} is not a term name")
            parse_term(name)

    @classmethod
    def linear(cls, mode: int, frequency_hz: float, damping_ratio: float,
               mass: float) -> ModalEquation:
        """The linear equation of a mode from its modal parameters (Table 1)."""
        omega = 2.0 * np.pi * frequency_hz
        return cls(mode=mode, mass=mass, c=2.0 * damping_ratio * omega * mass, k=omega**2 * mass)

    @cached_property
    def code(self) -> TermCode:
        """The terms compiled for simulation, in the order of :attr:`terms`."""
        return encode([parse_term(name) for name in self.terms])

    @property
    def frequency_hz(self) -> float:
        """Undamped natural frequency of the underlying linear equation (Hz)."""
        return float(np.sqrt(self.k / self.mass) / (2.0 * np.pi))

    @property
    def damping_ratio(self) -> float:
        """Viscous damping ratio of the underlying linear equation."""
        return float(self.c / (2.0 * np.sqrt(self.k * self.mass)))

    def direct_only(self) -> ModalEquation:
        """The equation with only its direct terms (those of ``p_r``, ``v_r`` alone): Eq. 16."""
        direct = {name: a for name, a in self.terms.items()
                  if parse_term(name).modes == (self.mode,)}
        return replace(self, terms=direct)

    def to_dict(self) -> dict:
        """JSON form (DESIGN.md: ``mode, mass, c, k, terms, effects, library, validation, validity``)."""
        return {"mode": self.mode, "mass": self.mass, "c": self.c, "k": self.k,
                "terms": dict(self.terms), "effects": list(self.effects),
                "library": list(self.library), "validation": dict(self.validation),
                "validity": dict(self.validity),
                **(self.settings.to_dict() if self.settings else {})}

    @classmethod
    def from_dict(cls, data: dict) -> ModalEquation:
        """Inverse of :meth:`to_dict`; RecordError names a missing key."""
        try:
            return cls(mode=int(data["mode"]), mass=float(data["mass"]), c=float(data["c"]),
                       k=float(data["k"]),
                       terms={str(n): float(a) for n, a in data.get("terms", {}).items()},
                       effects=tuple(data.get("effects", ())),
                       library=tuple(data.get("library", ())),
                       validation=dict(data.get("validation", {})),
                       validity=dict(data.get("validity", {})),
                       settings=Settings.from_dict(data))
        except KeyError as missing:
            raise RecordError(f"modal equation lacks the key {missing}") from None
        except (TypeError, ValueError, AttributeError) as bad:
            raise RecordError(f"modal equation has a malformed value: {bad}") from None

    def text(self, digits: int = 3) -> str:
        """The equation as the paper writes it, e.g. ``2.00 p1'' + 1.92 p1' + ... = f1(t)``."""
        r = self.mode
        parts = [f"{self.mass:.2f} p{r}''", f"{_num(self.c, digits)} p{r}'",
                 f"{_num(self.k, digits)} p{r}"]
        parts += [f"{_num(a, digits)} {name}" for name, a in self.terms.items()]
        body = parts[0]
        for part in parts[1:]:
            body += f" - {part[1:]}" if part.startswith("-") else f" + {part}"
        return f"{body} = f{r}(t)"


def _num(value: float, digits: int) -> str:
    """A coefficient like the paper: 1.92, 1.64e+04, -9.49e+07."""
    if value != 0.0 and not 1e-2 <= abs(value) < 1e3:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits - 1}f}"


@dataclass(frozen=True)
class ExtendedModalModel:
    """Linear and identified nonlinear modal equations of a structure (Eq. 15).

    Parameters
    ----------
    equations : tuple of ModalEquation
        One per retained mode, modes 1..R in order.
    """

    equations: tuple[ModalEquation, ...]

    def __post_init__(self) -> None:
        modes = [eq.mode for eq in self.equations]
        if modes != list(range(1, len(modes) + 1)):
            raise OptionError(f"an extended modal model needs modes 1..R in order, got {modes}")

    @property
    def n_modes(self) -> int:
        """Number of retained modes R."""
        return len(self.equations)

    def direct_only(self) -> ExtendedModalModel:
        """The submodel with only direct nonlinear terms (Eq. 16)."""
        return ExtendedModalModel(tuple(eq.direct_only() for eq in self.equations))

    def term_names(self) -> list[str]:
        """Every nonlinear term used by any equation, in first-use order."""
        names: list[str] = []
        for eq in self.equations:
            names += [n for n in eq.terms if n not in names]
        return names

    def coefficient_matrix(self) -> np.ndarray:
        """Coefficients ``A`` of shape (R, n_terms) on :meth:`term_names`."""
        names = self.term_names()
        matrix = np.zeros((self.n_modes, len(names)))
        for eq in self.equations:
            for name, a in eq.terms.items():
                matrix[eq.mode - 1, names.index(name)] = a
        return matrix

    @cached_property
    def code(self) -> TermCode:
        """The terms of :meth:`term_names` compiled for simulation."""
        return encode([parse_term(name) for name in self.term_names()])

    def text(self) -> str:
        """All equations, one a line, as Eq. 15 is printed."""
        return "\n".join(eq.text() for eq in self.equations)

    def to_dict(self) -> dict:
        """JSON form: ``{"equations": [ModalEquation.to_dict(), ...]}``."""
        return {"equations": [eq.to_dict() for eq in self.equations]}

    @classmethod
    def from_dict(cls, data: dict) -> ExtendedModalModel:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(data, dict) or "equations" not in data:
            raise RecordError("an extended modal model needs the key 'equations'")
        return cls(tuple(ModalEquation.from_dict(eq) for eq in data["equations"]))

    def save(self, path: str | Path) -> None:
        """Write the model as JSON, atomically."""
        from nlrdm.io.write import write_json

        write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> ExtendedModalModel:
        """Read a model written by :meth:`save`."""
        from nlrdm.io.read import read_json

        return cls.from_dict(read_json(path))

