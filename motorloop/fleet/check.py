"""Verify many designs at once, each over its own motor's confidence box.

Every motor's box [k0_lo, k0_hi] x [a_lo, a_hi] is covered by a grid of
``grid_points`` x ``grid_points`` plants (corners included), with the motor's dead time
in every loop, and each spec is judged by the verifier's own rules
(:func:`motorloop.verify.verification.spec_margins`, :func:`~motorloop.verify.
properties.spec_met`), which share no code with the optimiser. The fleet skips the
per-motor Hypothesis search of ``motorloop verify``: the grid is the fleet's check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motorloop.fleet.columns import PlantColumns
from motorloop.specs import Specs

__all__ = ["BoxCheck", "check_boxes", "SPEC_NAMES"]

#: The specs checked, in the verifier's order.
SPEC_NAMES = ("gm", "pm", "hf", "delay")


@dataclass(frozen=True, slots=True)
class BoxCheck:
    """Worst case of each spec over each motor's box (nan where there is no design)."""

    worst: dict[str, np.ndarray]
    """Worst value per spec: GM dB, PM deg, HF gain dB, tolerated delay s."""
    margin: dict[str, np.ndarray]
    """Worst value versus the bound, >= 0 when met."""
    passed: dict[str, np.ndarray]
    """Whether each spec holds over the whole box."""
    evaluated: int
    """Plants evaluated per motor."""


def check_boxes(
    plants: PlantColumns, k1: np.ndarray, z: np.ndarray, specs: Specs, *, grid_points: int = 5
) -> BoxCheck:
    """Check every spec for controllers (k1, z) over the plants' boxes.

    Examples
    --------
    >>> from motorloop.fleet.columns import PlantColumns
    >>> p = PlantColumns.from_values(("m",), {"k0": np.array([18.52]), "a": np.array([40.0])},
    ...                              [None])
    >>> check = check_boxes(p, np.array([3.0]), np.array([40.0]), Specs())
    >>> bool(check.passed["pm"][0])
    True
    """
    from motorloop.verify.verification import spec_margins, spec_met

    s = np.linspace(0.0, 1.0, grid_points)
    sk, sa = (x.ravel()[None, :] for x in np.meshgrid(s, s, indexing="ij"))
    k0 = plants.k0_lo[:, None] + (plants.k0_hi - plants.k0_lo)[:, None] * sk
    a = plants.a_lo[:, None] + (plants.a_hi - plants.a_lo)[:, None] * sa
    designed = np.isfinite(k1) & np.isfinite(z) & np.isfinite(plants.k0)
    rows = np.flatnonzero(designed)
    worst = {n: np.full(plants.size, np.nan) for n in SPEC_NAMES}
    margin = {n: np.full(plants.size, np.nan) for n in SPEC_NAMES}
    passed = {n: np.zeros(plants.size, dtype=bool) for n in SPEC_NAMES}
    if rows.size:
        tables = spec_margins(
            k0[rows], a[rows], k1[rows, None], z[rows, None], specs,
            semantics=specs.semantics, dead_time_s=plants.delay_s[rows, None],
        )  # fmt: skip
        for name in SPEC_NAMES:
            value, m = tables[name]
            at = np.argmin(np.where(np.isnan(m), -np.inf, m), axis=1)
            pick = np.arange(rows.size)
            worst[name][rows], margin[name][rows] = value[pick, at], m[pick, at]
            passed[name][rows] = spec_met(name, m[pick, at], specs)
    return BoxCheck(worst, margin, passed, grid_points * grid_points)
