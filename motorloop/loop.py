"""The loop as one value: the plant, the controller, the implementation delay and the sampling.

Every engine computes on a loop L = K G e^(-s tau); a :class:`Loop` says which one. Its
plant is any of the plant kinds (first order, first order with dead time, the identified
second order, or the full motor model built from :class:`~motorloop.model.MotorParameters`),
its controller a controller kind (the lab's PI, or the PID with a filtered derivative
of :mod:`motorloop.pid`), and tau the plant's dead time plus the
:class:`~motorloop.loopdelay.ImplementationDelay`. With a :class:`Sampling` the loop is
the sampled one that the device runs. The engines (:mod:`motorloop.verify.loop_engine`)
take a ``Loop`` and choose a fast path by its types: the lab's PI on a first-order plant
has closed forms; any other loop goes through the general rational engines.

Examples
--------
>>> loop = Loop(FirstOrderPlant(18.5, 40.0, 0.0015), PIController(0.44, 44.0))
>>> loop.delay_s, loop.is_lab_pi
(0.0015, True)
>>> loop.coefficients()[1]
(1.0, 40.0, 0.0)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop import validate as v
from motorloop.controller import PIController
from motorloop.discrete_pi import derivative_weights
from motorloop.discretisation import Discretisation
from motorloop.errors import ParameterError
from motorloop.loopdelay import ImplementationDelay
from motorloop.model import (
    FirstOrderPlant,
    MotorParameters,
    SecondOrderPlant,
    UnderdampedPlant,
    lab_pole_rad_s,
)
from motorloop.pid import PIDController

__all__ = [
    "Loop",
    "Sampling",
    "PlantKind",
    "ControllerKind",
    "plant_coefficients",
]

#: The plant kinds a loop holds.
PlantKind = FirstOrderPlant | SecondOrderPlant | UnderdampedPlant | MotorParameters
#: The controller kinds a loop holds.
ControllerKind = PIController | PIDController
#: The most samples of computation delay a sampled loop may have (the state grows with it).
MAX_COMPUTATION_SAMPLES = 1000


def plant_coefficients(plant: PlantKind) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Return (num, den) of the plant's delay-free part, highest power first.

    The full motor model and the second-order plants (real or complex poles) give their
    second-order form (the inductance kept); the first-order plant its k0 a/(s + a).
    """
    if isinstance(plant, FirstOrderPlant):
        return plant.coefficients()
    if isinstance(plant, SecondOrderPlant | UnderdampedPlant | MotorParameters):
        return plant.full_coefficients()
    raise ParameterError(f"a loop's plant must be one of {_names(PlantKind)}; got {plant!r}")


@dataclass(frozen=True, slots=True)
class Sampling:
    """How the device samples the loop: period, discretisation and computation delay."""

    sample_time_s: float
    """The loop period T in s (> 0)."""
    discretisation: Discretisation = Discretisation.TUSTIN
    """How the controller is discretised."""
    computation_samples: int = 0
    """Whole samples from sampling to the new output (0 to 1000)."""

    def __post_init__(self) -> None:
        owner = "sampling"
        object.__setattr__(
            self, "sample_time_s", v.positive(owner, "sample_time_s", self.sample_time_s, "s")
        )
        object.__setattr__(self, "discretisation", Discretisation(self.discretisation))
        n = self.computation_samples
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= MAX_COMPUTATION_SAMPLES:
            raise ParameterError(
                f"the computation delay must be a whole number of samples from 0 to "
                f"{MAX_COMPUTATION_SAMPLES}; got {n!r}"
            )

    @property
    def computation_delay_s(self) -> float:
        """The computation delay in s."""
        return self.computation_samples * self.sample_time_s


@dataclass(frozen=True, slots=True)
class Loop:
    """L = K G e^(-s tau): what margins, simulation and verification compute on."""

    plant: PlantKind
    """The plant (its own dead time included)."""
    controller: ControllerKind
    """The controller."""
    implementation: ImplementationDelay | None = None
    """The delay the implementation adds (hold and computation); None for none."""
    sampling: Sampling | None = None
    """The device's sampling, for the sampled loop; None for the continuous loop."""

    def __post_init__(self) -> None:
        plant_coefficients(self.plant)  # refuses a plant of another kind
        if not isinstance(self.controller, ControllerKind):
            raise ParameterError(
                f"a loop's controller must be a {_names(ControllerKind)}; got {self.controller!r}"
            )
        if isinstance(self.controller, PIDController):
            self._check_derivative(self.controller)

    def _check_derivative(self, pid: PIDController) -> None:
        """Refuse a PID's derivative that this loop cannot hold, with the reason.

        Sampled, the rule must hold the filter (:func:`~motorloop.discrete_pi.derivative_weights`:
        Tustin needs tf >= T/2, ZOH tf > 0). Continuous, an ideal derivative (tf = 0) is an
        improper K, and L = K G is strictly proper only on a plant of relative degree >= 2.
        """
        if self.sampling is not None:
            s = self.sampling
            derivative_weights(pid.kd, pid.tf, s.sample_time_s, s.discretisation)
            return
        num, den = plant_coefficients(self.plant)
        degree = _degree(den) - _degree(num)  # a motor with L = 0 has a leading zero
        if pid.is_ideal and degree < 2:
            raise ParameterError(
                f"tf = 0 (an ideal derivative) on a plant of relative degree {degree} makes the "
                "loop gain |L(jw)| stop falling (L is not strictly proper); give tf > 0 (a "
                "filtered derivative), or a plant of relative degree >= 2 (the full motor model)"
            )

    @property
    def dead_time_s(self) -> float:
        """The plant's own dead time in s (0 for the motor's constants)."""
        return float(getattr(self.plant, "delay_s", 0.0))

    @property
    def delay_s(self) -> float:
        """The whole delay in the continuous loop: dead time plus implementation delay, s."""
        extra = 0.0 if self.implementation is None else self.implementation.total_s
        return self.dead_time_s + extra

    @property
    def is_lab_pi(self) -> bool:
        """Whether the loop is the lab's PI on a first-order plant (the closed forms hold)."""
        return isinstance(self.plant, FirstOrderPlant) and isinstance(self.controller, PIController)

    @property
    def lab_pole_rad_s(self) -> float:
        """The pole the guide calls a, rad/s (:func:`lab_pole_rad_s`)."""
        return lab_pole_rad_s(self.plant)

    def coefficients(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Return (num, den) of K G without the delay, highest power first."""
        (kn, kd), (gn, gd) = self.controller.coefficients(), plant_coefficients(self.plant)
        return tuple(np.polymul(kn, gn).tolist()), tuple(np.polymul(kd, gd).tolist())

    def with_extra_delay(self, delay_s: float) -> Loop:
        """Return the loop with ``delay_s`` more dead time on the plant (a delay study)."""
        extra = v.nonnegative("loop", "delay_s", delay_s, "s")
        if extra == 0.0:
            return self
        plant = self.plant
        if isinstance(plant, MotorParameters):
            return dataclasses.replace(self, plant=plant.delayed(extra))
        return dataclasses.replace(
            self, plant=dataclasses.replace(plant, delay_s=plant.delay_s + extra)
        )

    def to_dict(self) -> dict[str, Any]:
        """Return the loop as plain JSON data (kinds named by their type)."""
        return {
            "plant": {"kind": type(self.plant).__name__, **_plant_dict(self.plant)},
            "controller": {"kind": type(self.controller).__name__, **self.controller.to_dict()},
            "implementation_delay": None
            if self.implementation is None
            else self.implementation.to_dict(),
            "sampling": None
            if self.sampling is None
            else {
                "sample_time_s": self.sampling.sample_time_s,
                "discretisation": self.sampling.discretisation.value,
                "computation_samples": self.sampling.computation_samples,
            },
        }


def _plant_dict(plant: PlantKind) -> dict[str, Any]:
    if isinstance(plant, MotorParameters):
        return dataclasses.asdict(plant)
    return plant.to_dict()


def _degree(p: tuple[float, ...]) -> int:
    return len(np.trim_zeros(np.asarray(p, dtype=float), "f")) - 1


def _names(kind: Any) -> str:
    members = getattr(kind, "__args__", (kind,))
    return ", ".join(m.__name__ for m in members)
