"""The competing structure-selection methods behind one interface.

Every method is a pure function ``select_<name>(problem, **options) -> Selection`` on the same
:class:`nlrdm.nonlinear.regression.RegressionProblem` (same columns, same half split), with ``c`` and ``k``
always in the model. By default each method generates its path of candidate models on the
training half and the model is chosen along that path by the exhaustive search's tolerance rule
on the validation half (:func:`baselines._path.choose_on_path`); each also offers its classical
stopping rule (``rule=...``, see its docstring).
"""

from __future__ import annotations

from collections.abc import Callable

from nlrdm.errors import OptionError
from nlrdm.nonlinear.regression import RegressionProblem, Selection
from nlrdm.nonlinear.selection.exhaustive import select_exhaustive

from .backward import select_backward
from .forward import select_forward
from .orthogonal import frols, select_orthogonal
from .sindy import fit_pysindy_model, select_sindy, select_sindy_sr3, select_sindy_ssr

METHODS: dict[str, Callable[..., Selection]] = {
    "exhaustive": select_exhaustive,
    "sindy": select_sindy,
    "sindy_sr3": select_sindy_sr3,
    "sindy_ssr": select_sindy_ssr,
    "forward": select_forward,
    "backward": select_backward,
    "orthogonal": select_orthogonal,
}
"""Method name -> selection function; ``"exhaustive"`` is the core's
:func:`~nlrdm.nonlinear.selection.exhaustive.select_exhaustive`."""


def select(method: str, problem: RegressionProblem, **options) -> Selection:
    """Run the named method of :data:`METHODS` on ``problem``.

    Raises
    ------
    OptionError
        If ``method`` is not a key of :data:`METHODS`.
    """
    if method not in METHODS:
        raise OptionError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    return METHODS[method](problem, **options)


__all__ = ["METHODS", "fit_pysindy_model", "frols", "select", "select_backward",
           "select_forward", "select_orthogonal", "select_sindy", "select_sindy_sr3", "select_sindy_ssr"]
