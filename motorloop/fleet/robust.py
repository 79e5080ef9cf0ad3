"""Designs that hold over each motor's box: design, check, tighten, design again.

The batch design (:func:`~motorloop.optimize.design_many`) meets the specs at the
nominal plant; over a confidence box the worst plant may miss them by a little (an
identified motor's 95 % box typically costs ~0.1 deg of phase margin). For the rows
that miss, each short spec is tightened by 1.1 times the worst shortfall among them
and those rows are designed again in one more batch call, up to ``box_rounds``
times. Every check is against the original specs. A row whose tightened design is
infeasible keeps its previous design (and fails).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from motorloop.fleet.check import SPEC_NAMES, BoxCheck, check_boxes
from motorloop.fleet.columns import PlantColumns
from motorloop.fleet.config import FleetConfig
from motorloop.specs import Specs

__all__ = ["RowDesigns", "design_rows", "design_over_boxes", "tightened_specs", "DESIGN_FIELDS"]

#: The design figures stored per motor (nan where there is no design).
DESIGN_FIELDS = (
    "k1", "z", "kp", "crossover_rad_s", "phase_margin_deg", "gain_margin_db",
    "delay_margin_s", "hf_gain_db",
)  # fmt: skip
_GROW = 1.1


@dataclass(frozen=True, slots=True)
class RowDesigns:
    """Designs of a partition's rows (full length; untouched rows stay nan)."""

    values: dict[str, np.ndarray]
    """One array per :data:`DESIGN_FIELDS` entry."""
    binding: list[str]
    """Binding specs per row, joined with '+'."""
    solver: list[str]
    """Solver status per row ("" where not designed)."""
    rounds: np.ndarray
    """Tightening rounds behind each row's design (0: the specs as given)."""

    @classmethod
    def empty(cls, n: int) -> RowDesigns:
        """Return ``n`` undesigned rows."""
        values = {k: np.full(n, np.nan) for k in DESIGN_FIELDS}
        return cls(values, [""] * n, [""] * n, np.zeros(n, dtype=np.int8))

    def take(self, other: RowDesigns, rows: np.ndarray, round_: int) -> None:
        """Replace ``rows`` by ``other``'s designs of them."""
        for k in DESIGN_FIELDS:
            self.values[k][rows] = other.values[k][rows]
        for i in rows:
            self.binding[i], self.solver[i] = other.binding[i], other.solver[i]
        self.rounds[rows] = round_


def design_rows(
    plants: PlantColumns, rows: np.ndarray, specs: Specs, config: FleetConfig
) -> RowDesigns:
    """Design ``rows`` of ``plants`` against ``specs`` in one batch call."""
    from motorloop.model import FirstOrderPlant
    from motorloop.optimize.batch import design_many

    out = RowDesigns.empty(plants.size)
    models = [FirstOrderPlant(plants.k0[i], plants.a[i], plants.delay_s[i]) for i in rows]
    batch = design_many(models, specs, **config.design_options())
    out.values["k1"][rows], out.values["z"][rows] = batch.k1, batch.z
    out.values["kp"][rows] = batch.k1 / batch.z
    for k in DESIGN_FIELDS[3:]:
        out.values[k][rows] = getattr(batch, k)
    for j, i in enumerate(rows):
        out.binding[i], out.solver[i] = "+".join(batch.binding[j]), batch.status[j]
    return out


def design_over_boxes(
    plants: PlantColumns, rows: np.ndarray, config: FleetConfig
) -> tuple[RowDesigns, BoxCheck]:
    """Design ``rows`` so that, where possible, every spec holds over each box."""
    designs = design_rows(plants, rows, config.specs, config)
    check = _check(plants, designs, config)
    specs = config.specs
    for round_ in range(1, config.box_rounds + 1):
        failing = _failing(rows, designs, check)
        if failing.size == 0:
            break
        specs = tightened_specs(specs, check.margin, failing)
        trial = design_rows(plants, failing, specs, config)
        designs.take(trial, failing[np.isfinite(trial.values["k1"][failing])], round_)
        check = _check(plants, designs, config)
    return designs, check


def _check(plants: PlantColumns, designs: RowDesigns, config: FleetConfig) -> BoxCheck:
    k1, z = designs.values["k1"], designs.values["z"]
    return check_boxes(plants, k1, z, config.specs, grid_points=config.grid_points)


def _failing(rows: np.ndarray, designs: RowDesigns, check: BoxCheck) -> np.ndarray:
    passed = np.all([check.passed[s][rows] for s in SPEC_NAMES], axis=0)
    return rows[~passed & np.isfinite(designs.values["k1"][rows])]


def tightened_specs(specs: Specs, margins: dict[str, np.ndarray], failing: np.ndarray) -> Specs:
    """Tighten each spec that some failing row misses by 1.1 times the worst shortfall.

    Each tightened spec stays inside its range (:attr:`Specs.BOUNDS`): a row too far off
    makes the next round infeasible for the failing rows (they keep their designs and
    fail), never an error for the whole batch.
    """
    short = {s: max(0.0, -float(np.nanmin(margins[s][failing]))) * _GROW for s in SPEC_NAMES}
    b = Specs.BOUNDS
    return replace(
        specs,
        gm_db=min(specs.gm_db + short["gm"], b["gm_db"].high),
        pm_deg=min(specs.pm_deg + short["pm"], 179.0),
        hf_gain_db=max(specs.hf_gain_db - short["hf"], b["hf_gain_db"].low),
        delay_s=min(specs.delay_s + short["delay"], b["delay_s"].high),
    )
