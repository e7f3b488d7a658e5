"""nlrdm: the Nonlinear Resonant Decay Method, from vibration records to an extended modal model."""

from nlrdm.errors import (
    IdentificationError,
    IntegrationError,
    NlrdmError,
    OptionError,
    RecordError,
)

__all__ = ["NlrdmError", "RecordError", "OptionError", "IdentificationError", "IntegrationError"]
__version__ = "0.1.0"
