"""The diagnosis ladder: start from the linear model, add the effect the data asks for, re-identify,
repeat; each rung scored on held-out data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from nlrdm.diagnosis.suspects import DiagnosisReport, diagnose
from nlrdm.errors import OptionError
from nlrdm.model.equation import ModalEquation
from nlrdm.model.settings import DEFAULT_SEED
from nlrdm.nonlinear.identify import identify
from nlrdm.records import ModalRecord

# --- the ladder --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Rung:
    """One step of the ladder: a model and its diagnosis.

    Parameters
    ----------
    effects : tuple of str
        Effects added to the starting library so far.
    equation : ModalEquation
        The model identified with them.
    report : DiagnosisReport
        Its diagnosis (figures prefixed ``rung<k>_`` when plots were asked for).
    """

    effects: tuple[str, ...]
    equation: ModalEquation
    report: DiagnosisReport

    @property
    def nmse_equation(self) -> float:
        """Validation NMSE (%) of the equation error."""
        return self.report.nmse

    @property
    def nmse_simulation(self) -> float | None:
        """Validation NMSE (%) of the simulation, None if it diverged."""
        return self.report.nmse_simulation


def ladder(record: ModalRecord, library: str = "cubic", seed: int = DEFAULT_SEED, max_rungs: int = 3,
           modes: Sequence[int] | None = None, start: float | None = None) -> list[Rung]:
    """Identify, diagnose, add the confident top suspect, identify again, each rung scored.

    Parameters
    ----------
    record : ModalRecord
    library : str
        Starting library (default Eq. 14's ``"cubic"``).
    seed : int
        Seed of the random half split, the same for every rung.
    max_rungs : int
        Most rungs returned, the starting model included.
    modes : sequence of int, optional
        Retained nonlinear modes; default those responding in the record.
    start : float, optional
        First fitted time (s), normally the burst's t1; default the pipeline's.

    Returns
    -------
    list of Rung
        The starting model first; a rung is added while the last diagnosis names a confident suspect.
    """
    if max_rungs < 1:
        raise OptionError(f"max_rungs must be at least 1, got {max_rungs}")
    added: list[str] = []
    params: dict[str, float] = {}
    rungs: list[Rung] = []
    while True:
        found = identify(record, library=library, add=added, modes=modes, seed=seed, start=start,
                         params=params)
        modes = found.equation.settings.modes
        report = diagnose(record, found.equation, seed, start)
        rungs.append(Rung(tuple(added), found.equation, report))
        accepted = report.accepted
        if accepted is None or len(rungs) >= max_rungs:
            return rungs
        added.append(accepted.effect)
        if accepted.parameter is not None:
            params[accepted.effect] = accepted.parameter
