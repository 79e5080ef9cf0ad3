"""The settings of one fleet run: what each motor is designed and verified against."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from numbers import Real
from typing import Any, ClassVar

from motorloop.defaults import DEFAULT_QUESTION
from motorloop.errors import ParameterError
from motorloop.loopdelay import ImplementationDelay
from motorloop.optimize.encode import Objective
from motorloop.plain import named
from motorloop.specs import Specs
from motorloop.validate import Bound

__all__ = ["FleetConfig"]

#: The flags of the ranged settings, for messages.
_FLAGS = {"safety": "--safety", "grid_points": "--grid", "box_rounds": "--box-rounds"}


@dataclass(frozen=True, slots=True)
class FleetConfig:
    """Specs, objective and verification settings shared by every motor of a fleet.

    Everything here enters each partition's key, so changing a setting recomputes the
    partitions instead of reusing results made under other settings.

    Examples
    --------
    >>> FleetConfig().to_dict()["grid_points"]
    5
    """

    specs: Specs = field(default_factory=Specs)
    """The specs every motor is designed to and verified against."""
    objective: Objective = Objective.KI
    """What the design maximises (as ``motorloop design --objective``)."""
    safety: float = DEFAULT_QUESTION.safety
    """Relative slack on every spec during design (>= 0; the default question's)."""
    z_min_rad_s: float | None = None
    """Lower bound on z in rad/s (objective ``crossover``)."""
    target_crossover_rad_s: float | None = None
    """Crossover in rad/s (objective ``energy``)."""
    grid_points: int = 5
    """Verification grid points per parameter over each motor's confidence box (>= 2)."""
    fit_dead_time: bool = False
    """Also fit a dead time when identifying step logs."""
    box_rounds: int = 3
    """Redesigns with tightened specs for motors that miss a spec over their box (0: none)."""
    implementation: ImplementationDelay = DEFAULT_QUESTION.implementation
    """The sampled PI's delay, added to each motor's dead time in design and check."""

    #: The range of each ranged setting (the fleet command's flags parse through these).
    BOUNDS: ClassVar[dict[str, Bound]] = {
        "safety": Bound(0.0, 1.0, high_open=True),
        "grid_points": Bound(2, 101, integer=True),
        "box_rounds": Bound(0, 20, integer=True),
    }

    def __post_init__(self) -> None:
        object.__setattr__(self, "objective", Objective(self.objective))
        for name, bound in self.BOUNDS.items():
            value = getattr(self, name)
            number = (
                math.nan if isinstance(value, bool) or not isinstance(value, Real) else float(value)
            )
            if not (math.isfinite(number) and bound.contains(number)):
                raise ParameterError(f"{_FLAGS[name]} must be {bound.text()}; got {value!r}")
        object.__setattr__(self, "safety", float(self.safety))

    def design_options(self) -> dict[str, Any]:
        """Return the keyword options of :func:`~motorloop.optimize.design_many`."""
        return named(self, "objective", "safety", "z_min_rad_s", "target_crossover_rad_s")

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as plain JSON data (the partition key hashes this)."""
        return {
            "specs": self.specs.to_dict(),
            "objective": self.objective.value,
            "safety": self.safety,
            "z_min_rad_s": self.z_min_rad_s,
            "target_crossover_rad_s": self.target_crossover_rad_s,
            "grid_points": int(self.grid_points),
            "fit_dead_time": self.fit_dead_time,
            "box_rounds": int(self.box_rounds),
            "implementation_delay": self.implementation.to_dict(),
        }

    def question(self) -> Any:
        """Return the :class:`~motorloop.defaults.DesignQuestion` this fleet is asked."""
        from motorloop.defaults import design_question

        return design_question(implementation=self.implementation, safety=self.safety)
