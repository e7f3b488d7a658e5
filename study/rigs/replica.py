"""The paper replica: the identified extended modal model (Eq. 15), simulated in modal space.

Five modes with the paper's masses, damping and stiffness (Tables 1-3, Eq. 15) and the cubic
terms of Table 3; Eq. 16 is the direct-only submodel (``p1^3`` in mode 1, ``p2^3`` in mode 2).
Physical shaker forces reach the modes through mode shapes at the shakers, ``f = Phi_s.T F``, and
the 9 sensors see ``accel = Phi a``, with shapes chosen here (same sensor layout as the wing rig):
modes 1, 3, 5 symmetric and 2, 4 antisymmetric, with a slight asymmetry at the shakers so that
the MMIF patterns of the exact FRF are 1:0.94, 1:-0.89, 1:1.09, 1:-1.07, 1:1.12 (paper:
1:0.95, 1:-0.90, 1:1.10, 1:-1.08, 1:1.12) and appropriated forcing leaks into the other modes.

Validity envelope. Eq. 15 is a fit to data in which one nonlinear mode moved up to about +-4 mm
and the others far less, and its cross-coupling terms are not energy-conserving (no potential),
so the coupled model can pump energy into mode 3 and blow up. Measured with
:func:`study.rigs.burst.appropriated_burst` (default kinds, bands and record layout, the
replica's own MMIF patterns), amplitude A0 on shaker 1, peak modal displacements in mm:

=====  ======================  ==================================  ============================
mode   burst                   largest bounded A0 (peaks)          diverges (terms driving it)
=====  ======================  ==================================  ============================
1      chirp 0.98-1.09 f1      80 N (p1 5.5, p3 0.81)              85-150 N (p1*p3^2, p1^2*p3)
2      chirp 0.98-1.12 f2      15.5 N (p2 2.6, p1 0.95)            16-40 N (p2*p3^2, p1*p2*p3)
3      sine at f3              3.0 N (p3 2.0, p1 0.01)             3.1-40 N (p2*p3^2, p1*p2*p3)
=====  ======================  ==================================  ============================

Divergence raises ``IntegrationError`` (``|p|`` or ``|v|`` above 10). Mode 3 is the fragile one:
the coupled model cannot follow a mode-3 burst beyond about 2 mm although the paper's data
reached +-4 mm; just below the threshold (3.05 N) mode 2 is already pumped to 1 mm through
``p2*p3^2`` and ``p1*p2*p3``. The island of bounded responses found for mode 1 at 300 N is not
part of the envelope. Eq. 16 (direct terms only) is bounded at every level. To generate data for one
mode's equation exactly outside that envelope,
use :meth:`ReplicaRig.single_equation`: mode ``r`` keeps its Eq. 15 equation, the others are linear.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from nlrdm.errors import OptionError
from nlrdm.linear.frf import FRF
from nlrdm.model.equation import ExtendedModalModel, ModalEquation
from nlrdm.records import PhysicalRecord
from nlrdm.simulation.models import simulate_model
from nlrdm.simulation.rk4 import ModalResponse
from study.rigs.wing import (
    OVERSAMPLE,
    ModalTruth,
    RigModes,
    checked_force,
    noisy_record,
    oversampled,
)
from study.rigs.wing_fe import WingDesign

MASS = (2.00, 2.36, 1.51, 0.94, 1.03)                   # kg, Table 1 / Eq. 15
DAMPING = (1.92, 2.59, 3.06, 2.92, 5.28)                # N s/m, Eq. 15
STIFFNESS = (1.64e4, 2.84e4, 6.12e4, 2.16e5, 7.03e5)    # N/m, Eq. 15
EQ15_TERMS = (
    {"p1^3": 3.39e8, "p1^2*p2": -1.53e9, "p1^2*p3": -7.70e8, "p1*p2^2": 3.14e9, "p3^3": -9.49e7},
    {"p1^2*p2": 5.93e9, "p1*p2*p3": -1.32e10, "p2^3": 1.13e9, "p2^2*p3": 1.65e9,
     "p2*p3^2": 2.15e10},
    {"p1^3": -2.34e8, "p1^2*p3": 1.47e9, "p1*p2*p3": 6.42e10, "p1*p3^2": -2.31e9,
     "p2*p3^2": 1.34e9},
    {},
    {},
)
#: Shapes at the 9 sensors (7 vertical on the centreline at WingDesign.sensor_y, store 1 and
#: store 2 lateral), unit maximum, positive at the sensor of shaker 1 (sensor 2).
SHAPES = np.array([
    [-0.279, 0.213, -1.000, -1.000, -1.000],
    [-0.086, 0.187, -0.298, 0.014, 0.243],
    [0.059, 0.089, 0.198, 0.534, 0.350],
    [0.171, 0.000, 0.648, 0.000, -0.654],
    [0.071, -0.099, 0.205, -0.466, 0.192],
    [-0.086, -0.187, -0.298, -0.014, 0.243],
    [-0.279, -0.213, -1.000, 1.000, -1.000],
    [1.000, 1.000, -0.203, -0.026, -0.003],
    [-1.000, 1.000, 0.203, -0.026, 0.003],
])
SHAKER_SENSOR = (2, 4)
#: Appropriated-burst amplitudes (N on shaker 1, default burst of each mode) with margin inside
#: and outside the measured stability threshold of the coupled Eq. 15 (module docstring).
STABLE_LEVELS = {1: 70.0, 2: 14.0, 3: 2.5}
UNSTABLE_LEVELS = {1: 90.0, 2: 18.0, 3: 4.0}
_BOUND = 10.0  # |p| (m) or |v| (m/s) beyond which a modal response has diverged


def paper_model() -> ExtendedModalModel:
    """Eq. 15 as the paper prints it (Tables 1-3); ``.direct_only()`` is Eq. 16."""
    return ExtendedModalModel(tuple(
        ModalEquation(mode=r, mass=m, c=c, k=k, terms=dict(terms))
        for r, (m, c, k, terms) in enumerate(zip(MASS, DAMPING, STIFFNESS, EQ15_TERMS, strict=True),
                                             start=1)))


@dataclass(frozen=True)
class ReplicaRig:
    """The paper's extended modal model as a test rig (see the module docstring).

    Attributes
    ----------
    model : ExtendedModalModel
        The modal equations simulated (Eq. 15, Eq. 16 or a single-equation variant).
    shapes : numpy.ndarray, shape (9, 5)
        Mode shapes at the sensors.
    shaker_sensor : numpy.ndarray of int, shape (2,)
    fs : float
        Sampling rate (Hz).
    """

    model: ExtendedModalModel
    shapes: np.ndarray
    shaker_sensor: np.ndarray
    fs: float

    @property
    def mass(self) -> np.ndarray:
        """Modal masses (kg), shape (5,)."""
        return np.array([eq.mass for eq in self.model.equations])

    @property
    def c(self) -> np.ndarray:
        """Modal damping (N s/m), shape (5,)."""
        return np.array([eq.c for eq in self.model.equations])

    @property
    def k(self) -> np.ndarray:
        """Modal stiffness (N/m), shape (5,)."""
        return np.array([eq.k for eq in self.model.equations])

    @property
    def shapes_at_shakers(self) -> np.ndarray:
        """Shapes at the two shakers, shape (2, 5)."""
        return self.shapes[self.shaker_sensor]

    def modes(self, n: int = 5) -> RigModes:
        """The linear modes (``store_participation`` and ``full_shapes`` are ``None``)."""
        if not 1 <= n <= self.mass.size:
            raise OptionError(f"n={n} modes requested; the replica has {self.mass.size}")
        omega = np.sqrt(self.k / self.mass)[:n]
        return RigModes(freq_hz=omega / (2 * np.pi),
                        zeta=self.c[:n] / (2.0 * np.sqrt(self.k[:n] * self.mass[:n])),
                        modal_mass=self.mass[:n].copy(), shapes=self.shapes[:, :n],
                        shapes_at_shakers=self.shapes_at_shakers[:, :n],
                        symmetric=np.array([True, False, True, False, True])[:n],
                        store_participation=None, full_shapes=None)

    def modal_truth(self, modes: tuple[int, ...] = (1, 2, 3, 4, 5)) -> tuple[ModalTruth, ...]:
        """The model's own equations (Eq. 15, or Eq. 16 for :func:`replica_rig` ``("eq16")``)."""
        for mode in modes:
            if not 1 <= mode <= self.mass.size:
                raise OptionError(f"mode {mode} outside 1..{self.mass.size}")
        equations = self.model.equations
        return tuple(ModalTruth(mode=r, mass=equations[r - 1].mass, c=equations[r - 1].c,
                                k=equations[r - 1].k, terms=dict(equations[r - 1].terms))
                     for r in modes)

    def frf(self, freq_hz: np.ndarray) -> FRF:
        """Exact accelerance FRF of the underlying linear model, ``H`` (F, 9, 2)."""
        freq_hz = np.asarray(freq_hz, dtype=float)
        w = 2.0 * np.pi * freq_hz[:, None]
        modal = -(w**2) / (self.k - w**2 * self.mass + 1j * w * self.c)
        H = np.einsum("ir,fr,jr->fij", self.shapes, modal, self.shapes_at_shakers)
        return FRF(freq_hz, H, np.ones(H.shape[:2]), np.ones(freq_hz.size), 1)

    def single_equation(self, mode: int) -> ReplicaRig:
        """The same rig with only mode ``mode``'s nonlinear equation; the other modes linear.

        Data from it follow that mode's Eq. 15 equation exactly (with the other modes' linear
        responses as inputs) at levels where the whole coupled Eq. 15 diverges.
        """
        if not 1 <= mode <= self.mass.size:
            raise OptionError(f"mode {mode} outside 1..{self.mass.size}")
        linear = ExtendedModalModel(tuple(
            eq if eq.mode == mode else dataclasses.replace(eq, terms={}) for eq in self.model.equations))
        return dataclasses.replace(self, model=linear)

    def modal_response(self, force: np.ndarray, substeps: int = 4) -> ModalResponse:
        """Integrate the modal equations (RK4) under shaker forces ``force`` (N, 2).

        The force is integrated as the band-limited signal its samples stand for
        (:func:`study.rigs.wing.oversampled`), ``substeps`` RK4 steps per sample overall.

        Raises
        ------
        IntegrationError
            When the coupled model diverges (``|p|`` or ``|v|`` above 10).
        """
        force = checked_force(force, 2)
        modal_force = oversampled(force @ self.shapes_at_shakers, OVERSAMPLE)
        response = simulate_model(self.model, modal_force, 1.0 / (OVERSAMPLE * self.fs),
                                  substeps=max(1, substeps // OVERSAMPLE), bound=_BOUND)
        return ModalResponse(*(a[::OVERSAMPLE] for a in (response.p, response.v, response.a)))

    def simulate(self, force: np.ndarray, noise: float = 0.0, seed: int = 0) -> PhysicalRecord:
        """Shaker test: physical record ``accel = Phi a`` with noise (fraction of RMS).

        Parameters
        ----------
        force : numpy.ndarray, shape (N, 2)
            Shaker forces (N) sampled at ``fs``.
        noise : float
            Gaussian noise on every channel, as a fraction of the channel's RMS.
        seed : int
        """
        response = self.modal_response(force)
        return noisy_record(np.asarray(force, dtype=float), response.a @ self.shapes.T,
                            self.shaker_sensor, self.fs, noise, seed)


def replica_rig(model: str = "eq15") -> ReplicaRig:
    """The paper replica: ``"eq15"`` the full extended modal model, ``"eq16"`` direct only."""
    models = {"eq15": paper_model, "eq16": lambda: paper_model().direct_only()}
    if model not in models:
        raise OptionError(f"unknown replica model {model!r}; expected one of {sorted(models)}")
    return ReplicaRig(model=models[model](), shapes=SHAPES.copy(),
                      shaker_sensor=np.array(SHAKER_SENSOR), fs=WingDesign().fs)
