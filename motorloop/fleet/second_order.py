"""Fleets of second-order motors: a plant table with columns ``k0, p1, p2``.

A motor whose inductance is not negligible has two real poles (the electrical and the
mechanical, as ``identify --compare-models`` writes a ``SecondOrderPlant``). A plant
table whose header has ``p1`` and ``p2`` (instead of ``a``) is such a fleet. Each row is
designed on the path ``motorloop design --model FILE`` takes for that plant
(:func:`~motorloop.optimize.plants.design_second_order`, its answer recomputed by the
margin engine before it is returned) and checked over its own box, ``k0``, ``p1`` and
``p2`` each in its ``_lo``/``_hi`` interval where the table gives one, by the verifier
of any loop (:func:`~motorloop.verify.loop_box.verify_loop`: a grid of ``grid_points``
values per parameter, the loop engine at each plant).

There is no batch closed form for these plants: a row costs one second-order design
(tens of ms) and a grid of exact margin evaluations, so such a fleet runs at about
10 motors/s per worker. A row that misses a spec somewhere in its box is redesigned
with that spec tightened, as a first-order fleet's rows are (``box_rounds`` times at
most); one that still misses fails, naming the spec.
The output has the first-order output's columns (``a`` is the plant's first-order
reduction's pole, where the HF barrier stands; ``a_lo``/``a_hi`` are nan) and ``p1``,
``p2`` and their intervals beside them.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from motorloop.errors import MotorloopError
from motorloop.fleet.check import SPEC_NAMES
from motorloop.fleet.config import FleetConfig
from motorloop.fleet.robust import DESIGN_FIELDS, tightened_specs
from motorloop.model import SecondOrderPlant
from motorloop.specs import Specs

if TYPE_CHECKING:
    from motorloop.verify.loop_box import ParameterBox

__all__ = ["SECOND_ORDER_COLUMNS", "SecondOrderColumns", "design_second_order_rows"]

#: The numeric columns of a second-order plant table (k0, p1 and p2 are required).
SECOND_ORDER_COLUMNS = (
    "k0", "p1", "p2", "delay_s", "k0_lo", "k0_hi", "p1_lo", "p1_hi", "p2_lo", "p2_hi",
)  # fmt: skip
_VARYING = ("k0", "p1", "p2")


@dataclass(frozen=True, slots=True)
class SecondOrderColumns:
    """One entry per motor of a second-order table; a row with an error has nan values."""

    ids: tuple[str, ...]
    """Motor identifiers."""
    values: dict[str, np.ndarray]
    """One array per :data:`SECOND_ORDER_COLUMNS` entry (intervals default to the value)."""
    errors: tuple[str | None, ...]
    """Why a row cannot be designed, or None."""

    @property
    def size(self) -> int:
        """Number of motors."""
        return len(self.ids)

    def digest(self) -> str:
        """Return the SHA-256 of the content (ids, values, errors), the partition's key part."""
        h = hashlib.sha256(b"second-order\0")
        for name in SECOND_ORDER_COLUMNS:
            h.update(np.ascontiguousarray(self.values[name], dtype="<f8").tobytes())
        for text in (*self.ids, *(e or "" for e in self.errors)):
            h.update(text.encode("utf-8") + b"\0")
        return h.hexdigest()

    @classmethod
    def from_table(
        cls,
        ids: tuple[str, ...],
        values: Mapping[str, np.ndarray],
        errors: list[str | None],
        *,
        absent: Mapping[str, np.ndarray],
    ) -> SecondOrderColumns:
        """Build from a table's columns and their empty cells; each row is checked.

        A cell not given (its column missing, or empty) takes its default: no dead time,
        an interval end at the value. A row whose values leave the model's ranges, whose
        plant is not valid (p2 < p1) or whose box does not hold it gets the reason as its
        error and nan values.
        """
        n = len(ids)
        col = {k: np.asarray(values.get(k, np.full(n, np.nan)), dtype=float).copy()
               for k in SECOND_ORDER_COLUMNS}  # fmt: skip
        for k in SECOND_ORDER_COLUMNS:
            missing = np.zeros(n, dtype=bool) if k in values else np.ones(n, dtype=bool)
            if k in absent:
                missing |= np.asarray(absent[k], dtype=bool)
            default = 0.0 if k == "delay_s" else col[k.rpartition("_")[0]] if "_" in k else None
            if default is not None:
                col[k] = np.where(missing, default, col[k])
        out = list(errors)
        for i in range(n):
            if out[i] is None:
                out[i] = _row_problem(col, i)
        bad = np.array([e is not None for e in out], dtype=bool)
        return cls(ids, {k: np.where(bad, np.nan, v) for k, v in col.items()}, tuple(out))

    def plant(self, i: int) -> SecondOrderPlant:
        """Return row ``i``'s :class:`~motorloop.model.SecondOrderPlant`."""
        v = self.values
        return SecondOrderPlant(v["k0"][i], v["p1"][i], v["p2"][i], v["delay_s"][i])

    def box(self, i: int) -> ParameterBox:
        """Return row ``i``'s :class:`~motorloop.verify.loop_box.ParameterBox` (given intervals)."""
        from motorloop.verify.loop_box import ParameterBox

        v = self.values
        pairs = [(p, (float(v[f"{p}_lo"][i]), float(v[f"{p}_hi"][i]))) for p in _VARYING]
        return ParameterBox(tuple((p, span) for p, span in pairs if span[0] < span[1]))


def _row_problem(col: dict[str, np.ndarray], i: int) -> str | None:
    bounds = SecondOrderPlant.BOUNDS  # a table's values are a user's: the model's ranges
    for key in SECOND_ORDER_COLUMNS:
        bound = bounds[key.partition("_")[0] if key != "delay_s" else key]
        value = float(col[key][i])
        if not (math.isfinite(value) and bound.contains(value)):
            return f"{key} = {value:g} must be {bound.text()}"
    k0, p1, p2, delay = (float(col[k][i]) for k in ("k0", "p1", "p2", "delay_s"))
    try:
        SecondOrderPlant(k0, p1, p2, delay)
    except MotorloopError as err:
        return f"plant: {err}"
    for p in _VARYING:
        lo, hi, value = col[f"{p}_lo"][i], col[f"{p}_hi"][i], col[p][i]
        if not lo <= value <= hi:
            return f"confidence interval must hold the plant: {p} {value:g} in [{lo:g}, {hi:g}]"
    if col["p1_hi"][i] > col["p2_lo"][i]:  # every plant of the box a SecondOrderPlant
        return (
            f"the box must keep p1 <= p2: p1_hi = {col['p1_hi'][i]:g} exceeds "
            f"p2_lo = {col['p2_lo'][i]:g}"
        )
    return None


@dataclass(frozen=True, slots=True)
class _Row:
    """One row's design and check (internal)."""

    status: str
    error: str | None
    design: dict[str, float]
    binding: str
    solver: str
    worst: dict[str, float]
    margin: dict[str, float]
    passed: dict[str, bool | None]
    rounds: int

    @classmethod
    def undesigned(cls, status: str, error: str | None, solver: str = "") -> _Row:
        """Return a row with no design: nan figures, no pass flags."""
        nan = dict.fromkeys(SPEC_NAMES, np.nan)
        empty = dict.fromkeys(DESIGN_FIELDS, np.nan)
        return cls(status, error, empty, "", solver, nan, nan, dict.fromkeys(SPEC_NAMES), 0)


def design_second_order_rows(plants: SecondOrderColumns, config: FleetConfig) -> Any:
    """Return the result rows (a ``pyarrow.Table``) of designing and checking ``plants``."""
    rows = [_design_row(plants, i, config) for i in range(plants.size)]
    return _table(plants, rows)


def _design_row(plants: SecondOrderColumns, i: int, config: FleetConfig) -> _Row:
    """Design row ``i`` and check it over its box; tighten and redesign while it misses.

    The rule of first-order fleets (:func:`~motorloop.fleet.robust.tightened_specs`):
    each short spec is tightened by 1.1 times its shortfall, up to ``box_rounds``
    times; a tightened design that is infeasible leaves the last one (which fails).
    """
    from motorloop.errors import InfeasibleSpecsError

    if plants.errors[i] is not None:
        return _Row.undesigned("error", plants.errors[i])
    try:
        found = _designed(plants, i, config, config.specs)
    except InfeasibleSpecsError as err:
        return _Row.undesigned("infeasible", None, f"infeasible: {err}")
    except (MotorloopError, RuntimeError, ArithmeticError) as err:
        return _Row.undesigned("error", f"design: {err}")
    specs = config.specs
    for round_ in range(1, config.box_rounds + 1):
        if found.status == "pass":
            break
        margins = {s: np.array([found.margin[s]]) for s in SPEC_NAMES}
        specs = tightened_specs(specs, margins, np.array([0]))
        try:
            found = replace(_designed(plants, i, config, specs), rounds=round_)
        except MotorloopError:
            break  # no design meets the tightened specs: the last one stands, and fails
    return found


def _designed(plants: SecondOrderColumns, i: int, config: FleetConfig, specs: Specs) -> _Row:
    """Design row ``i`` against ``specs``; check it against the fleet's own specs."""
    from motorloop.loop import Loop
    from motorloop.optimize.plants import design_second_order
    from motorloop.verify.loop_box import verify_loop

    plant = plants.plant(i)
    design = design_second_order(
        plant, specs, implementation=config.implementation,
        objective=config.objective, safety=config.safety,
    )  # fmt: skip
    f = design.figures
    values = {
        "k1": design.k1, "z": design.z, "kp": design.controller.kp,
        "crossover_rad_s": f.crossover_rad_s, "phase_margin_deg": f.phase_margin_deg,
        "gain_margin_db": f.gain_margin_db, "delay_margin_s": f.delay_margin_s,
        "hf_gain_db": f.hf_gain_db,
    }  # fmt: skip
    # The check's loop: the plant with the implementation delay in its dead time.
    loop_plant = replace(plant, delay_s=plant.delay_s + config.implementation.total_s)
    report = verify_loop(
        Loop(loop_plant, design.controller), config.specs, box=plants.box(i),
        grid_points=config.grid_points,
    )  # fmt: skip
    checks = {c.name: c for c in report.checks}
    passed = {s: checks[s].passed for s in SPEC_NAMES}
    return _Row(
        "pass" if all(passed.values()) else "fail",
        None,
        values,
        "+".join(design.binding),
        design.status,
        {s: checks[s].worst for s in SPEC_NAMES},
        {s: checks[s].worst_margin for s in SPEC_NAMES},
        dict(passed),
        0,
    )


def _table(plants: SecondOrderColumns, rows: list[_Row]) -> Any:
    import pyarrow as pa

    from motorloop.model import lab_pole_rad_s

    v = plants.values
    pole = [
        lab_pole_rad_s(plants.plant(i)) if plants.errors[i] is None else np.nan
        for i in range(plants.size)
    ]
    floats = {
        "k0": v["k0"], "a": np.asarray(pole, dtype=float), "delay_s": v["delay_s"],
        "k0_lo": v["k0_lo"], "k0_hi": v["k0_hi"], "a_lo": np.full(plants.size, np.nan),
        "a_hi": np.full(plants.size, np.nan), "fit_percent": np.full(plants.size, np.nan),
    }  # fmt: skip
    columns: dict[str, Any] = {
        "id": pa.array(plants.ids, pa.string()),
        "status": pa.array([r.status for r in rows], pa.string()),
        "error": pa.array([r.error for r in rows], pa.string()),
        **{k: pa.array(x, pa.float64()) for k, x in floats.items()},
    }
    for k in DESIGN_FIELDS:
        columns[k] = pa.array([r.design[k] for r in rows], pa.float64())
    columns["binding"] = pa.array([r.binding for r in rows], pa.string())
    columns["design_status"] = pa.array([r.solver for r in rows], pa.string())
    columns["design_rounds"] = pa.array([r.rounds for r in rows], pa.int8())
    for s in SPEC_NAMES:
        columns[f"worst_{s}"] = pa.array([r.worst[s] for r in rows], pa.float64())
        columns[f"margin_{s}"] = pa.array([r.margin[s] for r in rows], pa.float64())
        columns[f"pass_{s}"] = pa.array([r.passed[s] for r in rows], pa.bool_())
    columns["passed"] = pa.array(
        [{"pass": True, "fail": False}.get(r.status) for r in rows], pa.bool_()
    )
    for k in ("p1", "p2", "p1_lo", "p1_hi", "p2_lo", "p2_hi"):
        columns[k] = pa.array(v[k], pa.float64())
    return pa.table(columns)
