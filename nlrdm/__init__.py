"""nlrdm: the Nonlinear Resonant Decay Method, from vibration records to an extended modal model.

The pipeline in five lines (DESIGN.md)::

    import nlrdm
    modal = nlrdm.estimate_modal_model([nlrdm.read_record(f) for f in ("random1.npz", "random2.npz")])
    burst = nlrdm.to_modal(nlrdm.read_record("burst_mode1.npz"), modal.shapes,
                           modal.shapes_at_shakers, modal.modal_mass, mode=1)
    found = nlrdm.identify(burst, library="cubic")
    print(found.equation.text(), nlrdm.diagnose(burst, found.equation).verdict)

The public names are loaded on first use, so that ``import nlrdm`` (and the command line) stays
light; the stages live in :mod:`nlrdm.io`, :mod:`nlrdm.linear`, :mod:`nlrdm.model`,
:mod:`nlrdm.simulation`, :mod:`nlrdm.nonlinear`, :mod:`nlrdm.diagnosis` and :mod:`nlrdm.plotting`.
"""

from importlib import import_module

from nlrdm.errors import (
    IdentificationError,
    IntegrationError,
    NlrdmError,
    OptionError,
    RecordError,
)

_PUBLIC = {
    "read_record": "nlrdm.io.read",
    "write_record": "nlrdm.io.write",
    "estimate_modal_model": "nlrdm.linear.modal",
    "ModalModel": "nlrdm.linear.modal",
    "to_modal": "nlrdm.nonlinear.transform",
    "identify": "nlrdm.nonlinear.identify",
    "free_decay_start": "nlrdm.nonlinear.states",
    "Identification": "nlrdm.nonlinear.identify",
    "ModalEquation": "nlrdm.model.equation",
    "ExtendedModalModel": "nlrdm.model.equation",
    "Settings": "nlrdm.model.settings",
    "simulate_mode": "nlrdm.simulation.models",
    "simulate_model": "nlrdm.simulation.models",
    "diagnose": "nlrdm.diagnosis.suspects",
    "ladder": "nlrdm.diagnosis.ladder",
}

__all__ = ["NlrdmError", "RecordError", "OptionError", "IdentificationError", "IntegrationError",
           *_PUBLIC]
__version__ = "0.1.0"


def __getattr__(name: str) -> object:
    """Load a public name from its stage module on first use (PEP 562)."""
    if name not in _PUBLIC:
        raise AttributeError(f"module 'nlrdm' has no attribute {name!r}")
    value = getattr(import_module(_PUBLIC[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
