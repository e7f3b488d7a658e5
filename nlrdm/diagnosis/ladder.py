"""The diagnosis ladder: start from the linear model, add the effect the data asks for, re-identify,
repeat; each rung scored on held-out data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from nlrdm.diagnosis.suspects import DiagnosisReport, diagnose
from nlrdm.errors import OptionError
from nlrdm.model.equation import ModalEquation
from nlrdm.model.settings import DEFAULT_SEED
from nlrdm.nonlinear.identify import identify
from nlrdm.nonlinear.selection.rules import SELECTS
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
        Its diagnosis.
    note : str or None
        Why the ladder stopped at this rung when its model simulates worse than the last one's.
    """

    effects: tuple[str, ...]
    equation: ModalEquation
    report: DiagnosisReport
    note: str | None = None

    @property
    def nmse_equation(self) -> float:
        """Validation NMSE (%) of the equation error."""
        return self.report.nmse

    @property
    def nmse_simulation(self) -> float | None:
        """Validation NMSE (%) of the whole-record simulation, None if it diverged."""
        return self.report.nmse_simulation

    @property
    def nmse_simulation_windows(self) -> float | None:
        """Windowed simulation NMSE (%) over the validation windows, None if it diverged."""
        return self.report.simulation_windows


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
        The starting model first; a rung is added while the last diagnosis accepts a suspect
        (its equation error and its windowed simulation error both fall) and the re-identified
        model simulates no worse than the last one (else that rung carries a ``note``).
    """
    if max_rungs < 1:
        raise OptionError(f"max_rungs must be at least 1, got {max_rungs}")
    added: list[str] = []
    params: dict[str, float] = {}
    rungs: list[Rung] = []
    while True:
        rung = _rung(record, library, tuple(added), params, modes, seed, start,
                     rungs[-1] if rungs else None)
        modes = rung.equation.settings.modes
        rungs.append(rung)
        accepted = rung.report.accepted
        if rung.note or accepted is None or len(rungs) >= max_rungs:
            return rungs
        added.append(accepted.effect)
        if accepted.parameter is not None:
            params[accepted.effect] = accepted.parameter


def _rung(record: ModalRecord, library: str, added: tuple[str, ...], params: dict[str, float],
          modes: Sequence[int] | None, seed: int, start: float | None,
          last: Rung | None) -> Rung:
    """The next rung: identified by the equation error's rule, or by the simulation's when that
    rule's model simulates worse than the last rung's; noted when neither does better."""
    rung = None
    for select in SELECTS:
        found = identify(record, library=library, add=added, modes=modes, seed=seed, start=start,
                         params=params, select=select)
        rung = Rung(added, found.equation, diagnose(record, found.equation, seed, start))
        if last is None or not _simulates_worse(rung, last):
            return rung
    return replace(rung, note=(
        f"with {added[-1]} the re-identified model simulates worse over the validation windows "
        f"({_pct(rung.nmse_simulation_windows)} against {_pct(last.nmse_simulation_windows)}) "
        f"under either selection rule, although the effect's full terms simulated better "
        f"({_pct(last.report.simulation_windows_after)}): the search's front holds no smaller "
        f"model that keeps that gain"))


def _simulates_worse(rung: Rung, last: Rung) -> bool:
    now, before = rung.nmse_simulation_windows, last.nmse_simulation_windows
    return now is None or (before is not None and now > before)


def _pct(value: float | None) -> str:
    return "diverged" if value is None else f"{value:.3g} %"
