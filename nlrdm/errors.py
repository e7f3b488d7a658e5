"""The project's own exceptions: the only thing a user of nlrdm ever sees go wrong.

Every message is one line that names the bad value, so the command line can print it as is.
"""

from __future__ import annotations


class NlrdmError(Exception):
    """Base class of every error nlrdm raises on purpose."""


class RecordError(NlrdmError):
    """A record (file or arrays) is missing, malformed or physically meaningless."""


class OptionError(NlrdmError):
    """An option has an unknown name or a value outside its range."""


class MissingDependencyError(NlrdmError):
    """A feature needs an optional package that is not installed; the message names the extra.

    ``MissingDependencyError("reading UFF files", "pyuff", "uff")`` reads
    ``reading UFF files needs pyuff: pip install 'nlrdm[uff]'``.
    """

    def __init__(self, feature: str, package: str, extra: str) -> None:
        super().__init__(f"{feature} needs {package}: pip install 'nlrdm[{extra}]'")
        self.package = package
        self.extra = extra


class IdentificationError(NlrdmError):
    """The regression cannot be solved: too few samples or collinear candidate terms."""


class IntegrationError(NlrdmError):
    """A time integration diverged.

    Parameters
    ----------
    message : str
        One-line description.
    time : float
        Time (s) at which the response left the bounded region.
    amplitude : float
        Largest absolute state at that time.
    terms : tuple of str
        Names of the terms that drive the divergence (largest contributions), if known.
    """

    def __init__(self, message: str, time: float = float("nan"), amplitude: float = float("nan"),
                 terms: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.time = time
        self.amplitude = amplitude
        self.terms = terms
