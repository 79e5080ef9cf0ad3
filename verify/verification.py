"""Property-based verification: check a PI design's specs over the plant's uncertainty box.

Each spec becomes a margin that is >= 0 when met, evaluated by the vectorised lab-loop
evaluator (:mod:`motorloop.verify.fast`), which shares no code with the optimiser:

- ``gm``: gain margin in dB minus ``specs.gm_db``;
- ``pm``: phase margin minus ``specs.pm_deg``;
- ``hf``: ``specs.hf_gain_db`` minus max |L| in dB over w >= hf_factor a;
- ``delay``: the extra delay the loop still tolerates with tau = plant dead time +
  ``specs.delay_s`` in it, in s (> 0 means that delay does not destabilise; question 4.6);
- ``ms`` (only when ``specs.ms_max`` is set): ``specs.ms_max`` minus Ms;
- ``disk`` (only when ``specs.disk_margin_min`` is set): the balanced disk margin minus
  ``specs.disk_margin_min``. Both are measured on the loop of the chosen semantics, and
  an unstable loop fails them.

Semantics ``lab`` measures gm and pm on the delay-free loop (so gm is infinite for this
plant and controller); ``robust`` measures them with tau in the loop. The search is a
dense grid over the box (its corners included) plus a Hypothesis search, seeded and
targeted at the worst margin, that reports the first counterexample it finds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop.controller import PIController
from motorloop.display import RichDisplay, Row, format_value, unit_of
from motorloop.model import FirstOrderPlant
from motorloop.specs import SPEC_TABLE, Semantics, Specs, spec_bound
from motorloop.uncertainty_box import UncertaintyBox

from .fast import pi_loop_margins
from .fast_sensitivity import pi_loop_disk_margin, pi_loop_sensitivity

__all__ = [
    "UncertaintyBox",
    "SpecCheck",
    "Counterexample",
    "VerificationReport",
    "verify_design",
    "spec_margins",
    "spec_met",
    "spec_required",
]


#: How a spec's sense is printed.
_SENSE = {">=": "≥", "<=": "≤"}
#: Relative slack for rounding when a spec is judged met (see :attr:`SpecCheck.passed`).
TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True)
class SpecCheck:
    """The worst case of one spec over the box."""

    name: str
    """``gm``, ``pm``, ``hf``, ``delay``, and ``ms``/``disk`` when the specs bound them."""
    required: float
    """The spec's bound (dB, deg, dB or s)."""
    worst: float
    """The worst value found (gain margin dB, phase margin deg, HF gain dB, tolerated delay s)."""
    worst_margin: float
    """worst versus required, signed so that >= 0 means met."""
    worst_k0: float
    """k0 of the worst plant."""
    worst_a: float
    """a of the worst plant."""

    @property
    def passed(self) -> bool:
        """Whether the spec holds everywhere that was evaluated.

        A design that an optimiser left exactly on a bound is met: the margin may fall
        short by :data:`TOLERANCE` times the bound's size, the rounding of two
        independent numerical engines, and no more.
        """
        return bool(self.worst_margin >= -TOLERANCE * max(1.0, abs(self.required)))


@dataclass(frozen=True, slots=True)
class Counterexample:
    """A plant in the box for which the design violates a spec."""

    k0: float
    """Plant gain in (rad/s)/V."""
    a: float
    """Plant pole in rad/s."""
    violated: tuple[str, ...]
    """The specs violated there."""
    found_by: str
    """``grid`` or ``hypothesis``."""


@dataclass(frozen=True, slots=True)
class VerificationReport(RichDisplay):
    """The outcome of :func:`verify_design`."""

    plant: FirstOrderPlant
    """The nominal plant (its dead time is in the loop)."""
    controller: PIController
    """The design checked."""
    specs: Specs
    """The specs checked."""
    semantics: Semantics
    """Where the margins were measured."""
    box: UncertaintyBox
    """The uncertainty region."""
    checks: tuple[SpecCheck, ...]
    """One worst case per spec."""
    counterexample: Counterexample | None
    """A violating plant, if one was found."""
    evaluated: int
    """How many plants were evaluated (grid and Hypothesis)."""

    @property
    def passed(self) -> bool:
        """Whether every spec holds over the box."""
        return all(c.passed for c in self.checks) and self.counterexample is None

    def display_rows(self) -> tuple[Row, ...]:
        """Return one row per spec (its worst case over the box, bound, pass/fail), then k1, z."""
        checks = tuple(
            Row(
                f"{c.name}: worst over the box",
                c.worst,
                SPEC_TABLE[c.name].unit,
                required=f"{_SENSE[SPEC_TABLE[c.name].sense]} {format_value(c.required)}",
                passed=c.passed,
            )
            for c in self.checks
        )
        found = "none" if self.counterexample is None else str(self.counterexample)
        return (
            Row("passed", self.passed, passed=self.passed),
            *checks,
            Row("k1", self.controller.k1, unit_of("k1")),
            Row("z", self.controller.z, unit_of("z")),
            Row("semantics", self.semantics),
            Row("plants evaluated", self.evaluated),
            Row("counterexample", found),
        )

    def to_dict(self) -> dict[str, Any]:
        """Return the CLI's JSON payload."""
        return {
            "passed": self.passed,
            "semantics": self.semantics.value,
            "controller": self.controller.to_dict(),
            "plant": self.plant.to_dict(),
            "specs": self.specs.to_dict(),
            "uncertainty": {"k0": list(self.box.k0), "a": list(self.box.a)},
            "checks": {
                c.name: {
                    "required": c.required,
                    "worst": c.worst,
                    "worst_margin": c.worst_margin,
                    "passed": c.passed,
                    "worst_plant": {"k0": c.worst_k0, "a": c.worst_a},
                }
                for c in self.checks
            },
            "counterexample": None
            if self.counterexample is None
            else {
                "k0": self.counterexample.k0,
                "a": self.counterexample.a,
                "violated": list(self.counterexample.violated),
                "found_by": self.counterexample.found_by,
            },
            "evaluated": self.evaluated,
        }


def spec_margins(
    k0: Any,
    a: Any,
    k1: Any,
    z: Any,
    specs: Specs,
    *,
    semantics: Semantics,
    dead_time_s: Any = 0.0,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Return {spec: (value, margin)} for plants (k0, a) and PI gains (k1, z), >= 0 where met.

    The arguments broadcast: one PI over a grid of plants, or a row of gains each over
    its own plants (the fleet).

    The plant's own dead time is part of the plant, so it is in every loop. ``lab``
    measures GM and PM without the spec's extra delay, ``robust`` with it. The delay
    spec's value is the extra delay the loop tolerates beyond the dead time (the delay
    margin), required to be at least ``specs.delay_s`` with the loop stable there.
    """
    h = specs.hf_factor
    own = pi_loop_margins(k0, a, k1, z, dead_time_s, hf_factor=h)
    delayed = pi_loop_margins(k0, a, k1, z, dead_time_s + specs.delay_s, hf_factor=h)
    chosen = own if semantics is Semantics.LAB else delayed
    gm, pm = chosen.gain_margin_db, chosen.phase_margin_deg
    # Raising the delay from 0, a stable loop first loses stability at its delay margin,
    # so delays in [0, delay_s] are safe exactly when the margin reaches delay_s.
    tolerated = np.where(own.stable, own.delay_margin_s, 0.0)
    delay_ok = np.where(own.stable, tolerated - specs.delay_s, -np.inf)
    with np.errstate(invalid="ignore"):
        tables = {
            "gm": (gm, gm - specs.gm_db),
            "pm": (pm, pm - specs.pm_deg),
            "hf": (delayed.hf_gain_db, specs.hf_gain_db - delayed.hf_gain_db),
            "delay": (tolerated, delay_ok),
        }
    tau = dead_time_s if semantics is Semantics.LAB else dead_time_s + specs.delay_s
    if specs.ms_max is not None:
        ms = np.where(
            chosen.stable, pi_loop_sensitivity(k0, a, k1, z, tau).sensitivity_peak, np.inf
        )
        tables["ms"] = (ms, specs.ms_max - ms)
    if specs.disk_margin_min is not None:
        disk = pi_loop_disk_margin(k0, a, k1, z, tau).sensitivity_peak
        disk = np.where(chosen.stable, disk, 0.0)
        tables["disk"] = (disk, disk - specs.disk_margin_min)
    return tables


def verify_design(
    plant: FirstOrderPlant,
    controller: PIController,
    specs: Specs,
    *,
    box: UncertaintyBox | None = None,
    semantics: Semantics | str | None = None,
    grid_points: int = 101,
    examples: int = 200,
    seed: int = 0,
) -> VerificationReport:
    """Check every spec of ``specs`` for ``controller`` over the plants in ``box``.

    Parameters
    ----------
    plant : FirstOrderPlant
        The nominal plant; its dead time stays in the loop for every plant in the box.
    box : UncertaintyBox, optional
        The uncertainty region (default: the nominal plant only).
    semantics : Semantics, optional
        Overrides ``specs.semantics``.
    grid_points : int
        Grid points per parameter (the grid has grid_points^2 plants).
    examples : int
        Hypothesis examples for the counterexample search (0 turns it off).

    Examples
    --------
    >>> report = verify_design(FirstOrderPlant(18.52, 40.0), PIController(3.0, 40.0), Specs())
    >>> report.passed
    True
    """
    box = box or UncertaintyBox.nominal(plant)
    mode = Semantics(semantics or specs.semantics)
    k0, a = _grid(box, grid_points)
    tables = spec_margins(
        k0, a, controller.k1, controller.z, specs, semantics=mode, dead_time_s=plant.delay_s
    )
    names = list(tables)
    checks = [_worst(name, tables[name], k0, a, specs) for name in names]
    counter = _grid_counterexample(tables, k0, a, specs)
    found, seen = _hypothesis_search(box, controller, specs, mode, plant.delay_s, examples, seed)
    if counter is None:
        counter = found
    for point in seen:
        pk0, pa = np.array([point[0]]), np.array([point[1]])
        extra = spec_margins(
            pk0, pa, controller.k1, controller.z, specs, semantics=mode, dead_time_s=plant.delay_s
        )
        for i, name in enumerate(names):
            candidate = _worst(name, extra[name], pk0, pa, specs)
            if candidate.worst_margin < checks[i].worst_margin:
                checks[i] = candidate
    return VerificationReport(
        plant, controller, specs, mode, box, tuple(checks), counter, k0.size + len(seen)
    )


def _grid(box: UncertaintyBox, n: int) -> tuple[np.ndarray, np.ndarray]:
    axes = [np.unique(np.linspace(lo, hi, max(n, 2))) for lo, hi in (box.k0, box.a)]
    k0, a = np.meshgrid(*axes, indexing="ij")
    return k0.ravel(), a.ravel()


def spec_required(name: str, specs: Specs) -> float:
    """Return spec ``name``'s bound in ``specs`` (nan for an optional bound not set)."""
    return spec_bound(name, specs)


def _worst(name: str, table: tuple, k0: np.ndarray, a: np.ndarray, specs: Specs) -> SpecCheck:
    value, margin = table
    i = int(np.argmin(np.where(np.isnan(margin), -np.inf, margin)))
    return SpecCheck(
        name,
        spec_required(name, specs),
        float(value[i]),
        float(margin[i]),
        float(k0[i]),
        float(a[i]),
    )


def spec_met(name: str, margin: Any, specs: Specs) -> np.ndarray:
    """Return where ``margin`` of spec ``name`` counts as met (see :attr:`SpecCheck.passed`)."""
    return np.asarray(margin) >= _floor(name, specs)


def _floor(name: str, specs: Specs) -> float:
    """Return the lowest margin that still counts as met (see :attr:`SpecCheck.passed`)."""
    return -TOLERANCE * max(1.0, abs(spec_required(name, specs)))


def _grid_counterexample(
    tables: dict, k0: np.ndarray, a: np.ndarray, specs: Specs
) -> Counterexample | None:
    bad = np.zeros(k0.shape, dtype=bool)
    for name, (_, margin) in tables.items():
        bad |= ~(margin >= _floor(name, specs))
    if not np.any(bad):
        return None
    total = np.min(
        np.stack([np.where(np.isnan(m), -np.inf, m) for _, m in tables.values()]), axis=0
    )
    i = int(np.argmin(total))
    violated = tuple(n for n, (_, m) in tables.items() if not m[i] >= _floor(n, specs))
    return Counterexample(float(k0[i]), float(a[i]), violated, "grid")


class _Violation(Exception):
    def __init__(self, k0: float, a: float, violated: tuple[str, ...]) -> None:
        super().__init__(f"spec violated at k0={k0!r}, a={a!r}: {violated}")
        self.k0, self.a, self.violated = k0, a, violated


def _hypothesis_search(
    box: UncertaintyBox,
    controller: PIController,
    specs: Specs,
    mode: Semantics,
    dead_time_s: float,
    examples: int,
    seed: int,
) -> tuple[Counterexample | None, list[tuple[float, float]]]:
    """Run a seeded, targeted Hypothesis search; return (counterexample, points seen)."""
    seen: list[tuple[float, float]] = []
    if examples <= 0:
        return None, seen
    from hypothesis import HealthCheck, Phase, given, settings, target
    from hypothesis import seed as hypothesis_seed

    from .strategies import interval

    @hypothesis_seed(seed)
    @settings(
        max_examples=examples,
        deadline=None,
        database=None,
        derandomize=False,
        phases=(Phase.generate, Phase.target),
        suppress_health_check=list(HealthCheck),
    )
    @given(interval(*box.k0), interval(*box.a))
    def search(k0: float, a: float) -> None:
        seen.append((k0, a))
        tables = spec_margins(
            np.array([k0]),
            np.array([a]),
            controller.k1,
            controller.z,
            specs,
            semantics=mode,
            dead_time_s=dead_time_s,
        )
        margins = {name: float(m[0]) for name, (_, m) in tables.items()}
        finite = [m / _scale(n, specs) for n, m in margins.items() if math.isfinite(m)]
        if finite:
            target(-min(finite), label="worst normalised margin")
        violated = tuple(n for n, m in margins.items() if not m >= _floor(n, specs))
        if violated:
            raise _Violation(k0, a, violated)

    try:
        search()
    except _Violation as hit:
        return Counterexample(hit.k0, hit.a, hit.violated, "hypothesis"), seen
    return None, seen


def _scale(name: str, specs: Specs) -> float:
    return {
        "gm": 20.0,
        "pm": 90.0,
        "hf": 10.0,
        "delay": max(specs.delay_s, 1e-3),
        "ms": 1.0,
        "disk": 1.0,
    }[name]
