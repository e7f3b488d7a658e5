"""Compiled time integration (RK4) of modal equations and extended modal models."""

from nlrdm.simulation.models import simulate_mode, simulate_model
from nlrdm.simulation.rk4 import BatchResponse, ModalResponse

__all__ = ["BatchResponse", "ModalResponse", "simulate_mode", "simulate_model"]
