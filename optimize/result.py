"""The frozen result of a synthesis, :class:`PIDesign`, and its design-file document."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from motorloop.controller import PIController
from motorloop.display import RichPlot
from motorloop.forwarded import Forwarded
from motorloop.model import (
    FirstOrderPlant,
    MotorParameters,
    SecondOrderPlant,
    UnderdampedPlant,
    lab_pole_rad_s,
)
from motorloop.optimize.encode import Objective
from motorloop.optimize.loop_margins import LoopFigures
from motorloop.specs import Specs

if TYPE_CHECKING:
    from motorloop.optimize.pid_result import PIDDesign

__all__ = ["PIDesign", "design_summary"]


@dataclass(frozen=True, slots=True)
class PIDesign(RichPlot):
    """A PI controller designed for a plant against specs, with what it achieves.

    Examples
    --------
    >>> from motorloop.optimize import design_pi
    >>> d = design_pi(FirstOrderPlant(k0=2.5, a=5.0))
    >>> d.binding, d.status
    (('pm', 'hf'), 'Solve_Succeeded')
    """

    plant: FirstOrderPlant | MotorParameters | SecondOrderPlant | UnderdampedPlant
    """The (nominal) plant the design is for: first-order, or a second-order model."""
    specs: Specs
    """The specs every figure was checked against."""
    controller: PIController
    """K(s) = (k1/s)(s + z)/z."""
    objective: Objective
    """What was optimised."""
    safety: float
    """The relative slack kept on every spec (0 = exactly on a binding boundary)."""
    figures: LoopFigures
    """Achieved figures on the nominal plant, with the exact delay."""
    binding: tuple[str, ...]
    """The specs that bind at the optimum, drawn from "pm", "gm", "hf", "delay"."""
    multipliers: dict[str, float]
    """Lagrange multiplier of each binding spec (sensitivity of the objective)."""
    status: str
    """The solver's return status."""
    iterations: int
    """SQP iterations of the accepted solve."""
    worst_case: LoopFigures | None = None
    """For a confidence box: the worst figure of each kind over the whole box."""
    box: dict[str, tuple[float, float]] = field(default_factory=dict)
    """For a confidence box: the (lo, hi) range of k0 and a."""
    model_used: str = ""
    """Which of a model file's models was designed for, and why ('' if only one)."""
    method: str = "nlp"
    """How the optimum was found: "closed form" (certified, no solver ran) or "nlp"."""

    k1 = Forwarded[float]("controller", "Integral gain k1 = ki in V/rad.")
    z = Forwarded[float]("controller", "The controller zero in rad/s.")

    def summary(self) -> dict[str, Any]:
        """Return the flat figures the CLI prints (gain_margin_db None when infinite)."""
        gains = {"k1": self.k1, "z": self.z, "kp": self.controller.kp, "ki": self.controller.ki}
        data = design_summary(self, gains, self.specs.hf_factor * lab_pole_rad_s(self.plant))
        data["multipliers"] = dict(self.multipliers)
        if not isinstance(self.plant, FirstOrderPlant):
            how = "L neglected" if isinstance(self.plant, MotorParameters) else "s^2 dropped"
            data["lab_pole"] = (
                f"a = {lab_pole_rad_s(self.plant):.6g} rad/s, the first-order reduction's "
                f"pole ({how}): where the HF barrier hf_factor a is placed"
            )
        if self.model_used:
            data["model_used"] = self.model_used
        if self.worst_case is not None:
            data["box"] = {k: list(v) for k, v in self.box.items()}
        return data

    def to_document(self, *, implementation_delay: Any = None) -> dict[str, Any]:
        """Return the design-file document: kind, controller, plant, specs and figures.

        ``plant`` is the plant the design was computed on, the loop's: with an
        ``implementation_delay`` (:class:`~motorloop.loopdelay.ImplementationDelay`) its
        dead time includes that delay, which the document then states with its parts.
        """
        from motorloop.serialize import to_document

        flat = self.summary()
        doc = {
            "kind": "PIDesign",
            "plant": to_document(self.plant),
            "specs": self.specs.to_dict(),
            **flat,
        }
        if implementation_delay is not None:
            doc["implementation_delay"] = implementation_delay.to_dict()
        return doc


def design_summary(
    design: PIDesign | PIDDesign, gains: dict[str, float], barrier_rad_s: float
) -> dict[str, Any]:
    """Return the figures every design's summary prints (PI and PID), its gains after the kind.

    ``gains`` are the controller's own (the PI's k1, z, kp, ki; the PID's kp, ki, kd, tf);
    ``barrier_rad_s`` is where the HF barrier starts.
    """
    from motorloop.serialize import controller_document

    f = design.figures
    data: dict[str, Any] = {
        "controller": controller_document(design.controller),
        **gains,
        **f.spec_dict(),
        "energy_v2_s": f.energy_v2_s,
        "binding": list(design.binding),
        "semantics": design.specs.semantics.value,
        "objective": design.objective.value,
        "safety": design.safety,
        "status": design.status,
        "iterations": design.iterations,
        "method": design.method,
        "hf_barrier_rad_s": barrier_rad_s,
    }
    if design.worst_case is not None:
        data["worst_case"] = design.worst_case.spec_dict()
    return data
