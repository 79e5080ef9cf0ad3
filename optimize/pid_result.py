"""The frozen result of a PID synthesis, :class:`PIDDesign`, and its design-file document."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from motorloop.controller import PIController
from motorloop.display import RichDisplay
from motorloop.forwarded import Forwarded
from motorloop.loop import PlantKind
from motorloop.optimize.encode import Objective
from motorloop.optimize.loop_margins import LoopFigures
from motorloop.optimize.result import design_summary
from motorloop.pid import PIDController
from motorloop.specs import Specs

__all__ = ["PIDDesign", "PIComparison"]


@dataclass(frozen=True, slots=True)
class PIComparison:
    """The PI optimum on the same specs: where the PID started, and what it is measured against."""

    controller: PIController
    """The PI optimum."""
    figures: LoopFigures
    """Its figures, measured as the PID's are (the margin engine, every crossover)."""
    binding: tuple[str, ...]
    """The specs binding at the PI optimum."""
    status: str
    """Its solver's status."""
    objective_value: float
    """Its objective (ki, the crossover, or minus the energy): larger is better."""
    control_peak_v: float
    """max |u| of a unit reference step, unsaturated, delay-free loop (as the energy), V."""


@dataclass(frozen=True, slots=True)
class PIDDesign(RichDisplay):
    """A PID with a filtered derivative designed against specs, with what it achieves."""

    plant: PlantKind
    """The nominal plant (the loop's: its implementation delay in its dead time)."""
    specs: Specs
    """The specs every figure was checked against."""
    controller: PIDController
    """K(s) = kp + ki/s + kd s/(tf s + 1); kd = 0 when the derivative buys nothing."""
    objective: Objective
    """What was optimised."""
    safety: float
    """The relative slack kept on every spec."""
    figures: LoopFigures
    """The nominal loop's figures from the margin engine (every crossover taken)."""
    sensitivity_peak: float
    """Ms of the loop the semantics measures (nan when no Ms spec)."""
    disk_alpha: float
    """Its balanced disk margin alpha (nan when no disk spec)."""
    binding: tuple[str, ...]
    """The specs binding at the optimum."""
    status: str
    """IPOPT's return status."""
    iterations: int
    """IPOPT iterations of the accepted solve."""
    objective_value: float
    """The objective (ki, the crossover, or minus the energy): larger is better."""
    control_peak_v: float
    """max |u| of a unit reference step, unsaturated, delay-free loop (as the energy), V."""
    comparison: PIComparison | None
    """The PI optimum on the same specs (None when no PI meets them)."""
    worst_case: LoopFigures | None
    """Over a box: the worst figure of each kind over its plants."""
    box_plants: tuple[PlantKind, ...]
    """The plants besides the nominal every spec was checked on (a box's)."""
    barrier_rad_s: float
    """Where the HF barrier starts: hf_factor times the nominal plant's a, rad/s."""
    method: str = "nlp"
    """"nlp", or "pi" when the PI optimum was kept (kd = 0: no PID beat it)."""
    pi_note: str = ""
    """Why there is no PI to compare with (``comparison`` None), else ''."""

    kp = Forwarded[float]("controller", "Proportional gain in V s/rad.")
    ki = Forwarded[float]("controller", "Integral gain in V/rad.")
    kd = Forwarded[float]("controller", "Derivative gain in V s^2/rad.")
    tf = Forwarded[float]("controller", "The derivative filter's time constant in s.")

    def gain_over_pi(self) -> dict[str, Any] | None:
        """Return what the derivative bought over the PI and what it cost (None without a PI).

        ``objective_ratio`` is the PID's objective over the PI's (ki, crossover; the PI's
        energy over the PID's for energy, so > 1 is better in every case); the costs are
        |KG| beyond the barrier (the HF figure, the largest |L| beyond 10a) and the peak
        of u on a unit step.
        """
        from motorloop.serialize import controller_document

        pi = self.comparison
        if pi is None:
            return None
        ratio = (
            self.objective_value / pi.objective_value
            if self.objective is not Objective.ENERGY
            else pi.objective_value / self.objective_value
        )
        return {
            "pi": controller_document(pi.controller),
            "pi_objective": abs(pi.objective_value),
            "pid_objective": abs(self.objective_value),
            "objective_ratio": ratio,
            "pi_hf_gain_db": pi.figures.hf_gain_db,
            "pid_hf_gain_db": self.figures.hf_gain_db,
            "hf_gain_cost_db": self.figures.hf_gain_db - pi.figures.hf_gain_db,
            "pi_control_peak_v": pi.control_peak_v,
            "pid_control_peak_v": self.control_peak_v,
            "control_peak_ratio": self.control_peak_v / pi.control_peak_v,
            "pi_binding": list(pi.binding),
        }

    def summary(self) -> dict[str, Any]:
        """Return the flat figures the CLI prints (gain_margin_db None when infinite)."""
        gains = {"kp": self.kp, "ki": self.ki, "kd": self.kd, "tf": self.tf}
        data = design_summary(self, gains, self.barrier_rad_s)
        data["control_peak_v"] = self.control_peak_v
        if math.isfinite(self.sensitivity_peak):
            data["sensitivity_peak"] = self.sensitivity_peak
        if math.isfinite(self.disk_alpha):
            data["disk_margin_alpha"] = self.disk_alpha
        over = self.gain_over_pi()
        if over is not None:
            data["over_pi"] = over
        else:
            data["no_pi"] = self.pi_note or "no PI meets these specs"
        return data

    def to_document(self, *, implementation_delay: Any = None) -> dict[str, Any]:
        """Return the design-file document: kind, controller, plant, specs and figures."""
        from motorloop.serialize import to_document

        doc = {
            "kind": "PIDDesign",
            "plant": to_document(self.plant),
            "specs": self.specs.to_dict(),
            **self.summary(),
        }
        if implementation_delay is not None:
            doc["implementation_delay"] = implementation_delay.to_dict()
        return doc
