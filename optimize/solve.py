"""Run the built solver from several starts and keep the best feasible local optimum."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorloop.controller import PIController
from motorloop.optimize.encode import Encoded
from motorloop.optimize.problem import build_fallback, build_solver
from motorloop.specs import SPEC_NAMES

__all__ = [
    "Solution",
    "solve",
    "controller_of",
    "FEASIBILITY_TOL",
    "ACTIVE_TOL",
    "ACCEPTED_STATUSES",
]

#: Largest constraint violation accepted, in rad or natural-log units.
FEASIBILITY_TOL = 1e-9
#: A constraint within this slack of its bound counts as binding.
ACTIVE_TOL = 1e-6
_STALLED = "Search_Direction_Becomes_Too_Small"
#: Return statuses accepted from a solve (then checked for feasibility and by the margins).
ACCEPTED_STATUSES = (
    "Solve_Succeeded",
    "Search_Direction_Becomes_Too_Small",
    "Solved_To_Acceptable_Level",
)


@dataclass(frozen=True, slots=True)
class Solution:
    """One accepted local optimum in solver units."""

    log_k1: float
    """log of k1 / k1_scale (the decision variable x[0]; not a voltage)."""
    log_z: float
    """log of z / z_scale (x[1])."""
    objective: float
    """The solver's objective value."""
    g: np.ndarray
    """Constraint values at the optimum."""
    lam_g: np.ndarray
    """Their multipliers."""
    status: str
    """The solver's return status."""
    iterations: int
    """SQP iterations."""

    def binding(self, enc: Encoded) -> tuple[tuple[str, ...], dict[str, float]]:
        """Return the binding specs and their multipliers (summed over box corners)."""
        n = len(SPEC_NAMES)
        slack = (self.g[:-1] - enc.lbg[:-1]).reshape(-1, n)
        lam = np.abs(self.lam_g[:-1]).reshape(-1, n)
        names, mult = [], {}
        for j, name in enumerate(SPEC_NAMES):
            active = slack[:, j] <= ACTIVE_TOL
            if active.any():
                names.append(name)
                mult[name] = float(lam[active, j].sum())
        return tuple(names), mult


def _run(enc: Encoded, start: tuple[float, float]) -> Solution | None:
    """SQP from ``start``; if it stalls, IPOPT, then SQP again to polish the active set."""
    sol = _run_with(build_solver(len(enc.plants)), enc, start)
    if sol is not None and sol.status == _STALLED:
        # A vanishing step right at the optimum: restart just inside to confirm it.
        again = _run_with(build_solver(len(enc.plants)), enc, (sol.log_k1 - 1e-4, sol.log_z))
        if again is not None and again.objective <= sol.objective + 1e-10:
            return again
    if sol is not None:
        return sol
    rescue = _run_with(build_fallback(len(enc.plants)), enc, start)
    if rescue is None:
        return None
    polished = _run_with(build_solver(len(enc.plants)), enc, (rescue.log_k1, rescue.log_z))
    return polished or rescue


def _run_with(solver: Any, enc: Encoded, start: tuple[float, float]) -> Solution | None:
    if len(start) != 2:  # pragma: no cover - starts are (log_k1, log_z) pairs
        raise ValueError("a start is a (log_k1, log_z) pair")
    try:
        out = solver(x0=list(start), p=enc.p, lbx=enc.lbx, ubx=enc.ubx, lbg=enc.lbg, ubg=enc.ubg)
    except RuntimeError:  # a failed QP inside an SQP iteration: try the next start
        return None
    stats = solver.stats()
    # Started on the optimum (the closed form), SQP stops with a vanishing step.
    if not stats["success"] and stats["return_status"] not in ACCEPTED_STATUSES:
        return None
    x = np.asarray(out["x"], dtype=float).ravel()
    if not np.all(np.isfinite(x)) or np.any(x < enc.lbx - 1e-9) or np.any(x > enc.ubx + 1e-9):
        return None
    g = np.asarray(out["g"], dtype=float).ravel()
    worst = max(float(np.max(enc.lbg - g)), float(np.max(g - enc.ubg)))
    if not worst <= FEASIBILITY_TOL:
        return None
    lam_g = np.asarray(out["lam_g"], dtype=float).ravel()
    if not _complementary(g, lam_g, enc):
        return None  # a "converged" point with a multiplier on a slack spec: not a KKT point
    return Solution(
        log_k1=float(x[0]),
        log_z=float(x[1]),
        objective=float(out["f"]),
        g=g,
        lam_g=lam_g,
        status=str(stats["return_status"]),
        iterations=int(stats["iter_count"]),
    )


def solve(
    enc: Encoded, starts: Iterable[tuple[float, float]], *, first: bool = False
) -> Solution | None:
    """Solve from each start; return the feasible optimum with the best objective.

    A start whose solve fails or ends infeasible is skipped; ``None`` means no start
    reached a feasible point (the caller then diagnoses infeasibility). With
    ``first``, the first feasible optimum is returned (continuation in a batch).
    """
    best: Solution | None = None
    for start in starts:
        sol = _run(enc, start)
        if sol is not None and (best is None or sol.objective < best.objective - 1e-12):
            best = sol
            if first:
                break
    return best


def controller_of(enc: Encoded, sol: Solution) -> PIController:
    """Return the controller of a solution in physical units."""
    return PIController(k1=math.exp(sol.log_k1) * enc.k1_scale, z=math.exp(sol.log_z) * enc.z_scale)


#: Largest |multiplier x slack| of a constraint at an accepted optimum (KKT
#: complementarity), relative to the multipliers' size.
COMPLEMENTARITY_TOL = 1e-6


def _complementary(g: np.ndarray, lam_g: np.ndarray, enc: Encoded) -> bool:
    """Whether no constraint away from its bound carries a multiplier (KKT complementarity).

    SQP can stop with "Solve_Succeeded" where a spec is slack but its multiplier is not
    zero: seen on plant (1, 1), PM 83 deg with safety 0.28, z at its lower bound, where
    it stopped with PM 116.7 deg, below the optimum (PM binding at 106.3 deg). Such a
    point is no optimum; the start is dropped and the next one tried.
    """
    finite = np.isfinite(enc.lbg)
    slack = np.where(finite, g - np.where(finite, enc.lbg, 0.0), 0.0)
    scale = max(1.0, float(np.max(np.abs(lam_g), initial=0.0)))
    return bool(np.max(np.abs(lam_g * slack), initial=0.0) <= COMPLEMENTARITY_TOL * scale)
