"""The report's record of a PID design: its gains, its discrete form, its steps, its price.

A project whose ``[design]`` table asks for a PID (``controller = "pid"``) gets the
controller section of :class:`PIDSummary` instead of the PI's
:class:`~motorloop.reports.content.ControllerSummary`: K(s) = kp + ki/s + kd s/(tf s + 1)
(:class:`~motorloop.pid.PIDController`), the coefficients the one discrete kernel
(:mod:`motorloop.discrete_pi`) runs at the report's sample period, the PI optimum on
the same specs beside it (:class:`ComparisonRow`), and the sampled loop's step r → y
and r → u of both (:class:`PIDStep`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motorloop.errors import ReportError
from motorloop.reports._checks import arrays as _arrays
from motorloop.reports._checks import numbers as _numbers
from motorloop.reports._checks import one_of as _one_of

__all__ = ["ComparisonRow", "PIDStep", "PIDSummary"]


@dataclass(frozen=True, slots=True)
class ComparisonRow:
    """One quantity of the PI optimum beside the PID's (the controller section's table)."""

    quantity: str
    """What it is, e.g. ``"phase margin"``."""
    unit: str
    """Its unit as printed (``"deg"``, ``"dB"``, ``"V"``...; empty for none)."""
    pi: float
    """The PI optimum's value."""
    pid: float
    """The PID's value."""
    key: str
    """Its name in ``report.json`` (``pid.comparison.<key>``)."""


@dataclass(frozen=True, slots=True)
class PIDStep:
    """The sampled loop's reference step, PID and PI: r → y and r → u."""

    time_s: np.ndarray
    """Sample instants in s."""
    reference_rad_s: float
    """The step's amplitude in rad/s."""
    pid_y_rad_s: np.ndarray
    """The PID loop's speed in rad/s."""
    pid_u_v: np.ndarray
    """The PID's output in V."""
    pi_y_rad_s: np.ndarray
    """The PI optimum's loop's speed in rad/s (empty without a PI to compare with)."""
    pi_u_v: np.ndarray
    """The PI's output in V (empty without a PI)."""
    pid_overshoot_percent: float
    """The PID loop's overshoot, %."""
    pid_settling_time_s: float
    """Its 2 % settling time in s (nan when it does not settle)."""
    pi_overshoot_percent: float = math.nan
    """The PI loop's overshoot, % (nan without a PI)."""
    pi_settling_time_s: float = math.nan
    """Its settling time in s."""
    loop_text: str = ""
    """How the loop was sampled, e.g. ``"T = 1 ms, Tustin, one sample late"``."""

    def __post_init__(self) -> None:
        _arrays(
            self, ("time_s", "pid_y_rad_s", "pid_u_v", "pi_y_rad_s", "pi_u_v"), same_length=False
        )
        n = len(self.time_s)
        if len(self.pid_y_rad_s) != n or len(self.pid_u_v) != n:
            raise ReportError("PIDStep: the PID's y and u must have one value per instant")
        if len(self.pi_y_rad_s) not in (0, n) or len(self.pi_u_v) != len(self.pi_y_rad_s):
            raise ReportError("PIDStep: the PI's y and u must be empty or one per instant")


@dataclass(frozen=True, slots=True)
class PIDSummary:
    """The PID designed, its discrete form, and what it bought over the PI optimum."""

    kp: float
    """Proportional gain in V s/rad."""
    ki: float
    """Integral gain in V/rad."""
    kd: float
    """Derivative gain in V s²/rad (0: the PI optimum was kept)."""
    tf: float
    """The derivative filter's time constant in s."""
    sample_period_s: float
    """Sample period T of the discrete form in s."""
    method: str
    """Discretisation: ``"tustin"``, or ``"backward_euler"`` where Tustin cannot hold tf."""
    c0: float
    """The integrator's weight on e[n] (the kernel's ``c0``), V/rad."""
    c1: float
    """Its weight on e[n−1] (``c1``), V/rad."""
    ad: float
    """The derivative filter's pole in z (``ad``)."""
    bd: float
    """The derivative's gain on the difference (``bd``), V s/rad."""
    objective: str
    """What both designs maximise (``"ki"``, ``"crossover"``, ``"energy"``)."""
    binding: tuple[str, ...]
    """The specs binding at the PID."""
    pi_binding: tuple[str, ...]
    """The specs binding at the PI optimum."""
    comparison: tuple[ComparisonRow, ...]
    """The PI optimum beside the PID (empty without a PI to compare with)."""
    kept_pi: bool
    """Whether no PID beat the PI optimum, which is then the PID with kd = 0."""
    pi_k1: float = math.nan
    """The PI optimum's k1 in V/rad (nan without one)."""
    pi_z: float = math.nan
    """Its zero in rad/s."""
    why_pid: str = 'the project file asks for it ([design] controller = "pid")'
    """Why a PID was designed."""
    method_note: str = ""
    """Why the discrete form is not Tustin, else ''."""
    pi_note: str = ""
    """Why there is no PI to compare with, else ''."""
    status: str = ""
    """The synthesis' status (IPOPT's, and the PID solve's when the PI was kept)."""
    judged_on: str = "over the box"
    """Where the compliance table judges it: ``"over the box"`` or on a nominal model."""
    step: PIDStep | None = None
    """The sampled loop's step, PID and PI."""

    def __post_init__(self) -> None:
        _numbers(self, positive=("kp", "ki", "sample_period_s"), nonnegative=("kd", "tf"))
        _one_of(self, "method", ("tustin", "backward_euler"))

    def row(self, key: str) -> ComparisonRow | None:
        """Return the comparison row named ``key``, or None."""
        return next((r for r in self.comparison if r.key == key), None)
