"""``design_pi``: the lab's PI controller for a first-order plant, by constrained optimisation.

Guide question 4.1: find k1, z of K(s) = (k1/s)(s + z)/z such that the loop meets the
gain margin, phase margin and high-frequency specs, and (question 4.6) a delay does not
destabilise it. Every spec is a hard constraint of one CasADi problem
(:mod:`motorloop.optimize.problem`); see ``docs/optimize.md`` for the two semantics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, TypedDict

from motorloop.controller import PIController
from motorloop.errors import ParameterError, SolverError
from motorloop.model import FirstOrderPlant
from motorloop.optimize.encode import Encoded, Objective, encode
from motorloop.optimize.loop_margins import LoopFigures, loop_figures, violated
from motorloop.optimize.result import PIDesign
from motorloop.optimize.scalar_figures import pi_loop_figures
from motorloop.specs import Specs

if TYPE_CHECKING:
    from motorloop.optimize.solve import Solution

__all__ = [
    "design_pi", "encode_design", "checked_options", "DEFAULT_Z_MIN_FRACTION", "DesignOptions",
]  # fmt: skip

#: Without a lower bound on z the crossover objective runs off to P-only control; the
#: default keeps the zero within a decade of the plant pole: z >= a/10.
DEFAULT_Z_MIN_FRACTION = 0.1


class DesignOptions(TypedDict):
    """The options every PI designer passes on to :func:`encode_design` (as its keywords)."""

    safety: float
    z_min_rad_s: float | None
    target_crossover_rad_s: float | None


def encode_design(
    plants: Sequence[FirstOrderPlant],
    specs: Specs,
    objective: Objective | str,
    *,
    safety: float = 0.0,
    z_min_rad_s: float | None = None,
    target_crossover_rad_s: float | None = None,
) -> Encoded:
    """Validate the options and encode the problem (plant 0 is nominal)."""
    objective, z_min_rad_s = checked_options(
        plants[0], objective, z_min_rad_s=z_min_rad_s, target_crossover_rad_s=target_crossover_rad_s
    )
    return encode(
        plants,
        specs,
        objective,
        safety=safety,
        z_min_rad_s=z_min_rad_s,
        target_crossover_rad_s=target_crossover_rad_s,
    )


def checked_options(
    plant: FirstOrderPlant,
    objective: Objective | str,
    *,
    z_min_rad_s: float | None,
    target_crossover_rad_s: float | None,
) -> tuple[Objective, float | None]:
    """Return the objective and the zero's bound (its default filled in), or raise.

    Raises
    ------
    ParameterError
        If the objective is unknown, or an option is out of range or not its objective's.
    """
    try:
        objective = Objective(objective)
    except ValueError:
        choices = ", ".join(o.value for o in Objective)
        raise ParameterError(f"objective must be one of {choices}; got {objective!r}") from None
    if objective is Objective.CROSSOVER and z_min_rad_s is None:
        z_min_rad_s = DEFAULT_Z_MIN_FRACTION * plant.a
    if z_min_rad_s is not None and not (math.isfinite(z_min_rad_s) and z_min_rad_s > 0):
        raise ParameterError(f"z_min_rad_s must be a positive number; got {z_min_rad_s!r}")
    if objective is Objective.ENERGY:
        if target_crossover_rad_s is None:
            raise ParameterError(
                "the energy objective needs target_crossover_rad_s (CLI: --target-crossover)"
            )
        if not (math.isfinite(target_crossover_rad_s) and target_crossover_rad_s > 0):
            raise ParameterError(
                f"target_crossover_rad_s must be positive; got {target_crossover_rad_s!r}"
            )
    elif target_crossover_rad_s is not None:
        raise ParameterError("target_crossover_rad_s is only used by the energy objective")
    return objective, z_min_rad_s


def design_pi(
    plant: FirstOrderPlant,
    specs: Specs | None = None,
    *,
    objective: Objective | str = Objective.KI,
    safety: float = 0.0,
    z_min_rad_s: float | None = None,
    target_crossover_rad_s: float | None = None,
    warm_start: PIController | None = None,
) -> PIDesign:
    """Design the lab's PI controller for ``plant`` against ``specs``.

    Parameters
    ----------
    plant : FirstOrderPlant
        G(s) = k0 a/(s + a) e^(-s delay_s); its dead time is always in the loop.
    specs : Specs, optional
        The hard specs and their semantics (default: the guide's, lab semantics).
    objective : Objective or {"ki", "crossover", "energy"}
        Maximise k1 (default), maximise the crossover with z >= z_min, or reach
        ``target_crossover_rad_s`` with the least transient actuation energy.
    safety : float
        Relative slack kept on every spec: PM and delay margin >= (1 + safety) times
        the spec, gain margin >= and HF gain <= the spec by a factor (1 + safety).
    z_min_rad_s : float, optional
        Lower bound on the zero (default a/10 for the crossover objective, else none).
    target_crossover_rad_s : float, optional
        The crossover the energy objective must reach, in rad/s.
    warm_start : PIController, optional
        Where the NLP answers: start from this controller (e.g. the previous design of a
        sweep) instead of the multi-start; the result is the local optimum nearest to it,
        which is the global one as long as the set of binding specs does not jump. Falls
        back to the multi-start if the warm solve fails. Unused where the certified
        closed form answers (max k1 on one plant, GM not binding: ``method``).

    Returns
    -------
    PIDesign
        The controller, its figures with the exact delay, binding specs, solver status,
        and ``method``: "closed form" (:mod:`motorloop.optimize.closed_form_one`, in
        Python floats, certified by KKT and the loop's own margins) or "nlp".

    Raises
    ------
    InfeasibleSpecsError
        If no k1, z meets every spec; names the conflicting specs and a relaxation.
    SolverError
        If the solver fails on a feasible problem (a bug).

    Examples
    --------
    >>> d = design_pi(FirstOrderPlant(k0=2.5, a=5.0))
    >>> round(d.k1, 3), round(d.z, 3), round(d.figures.phase_margin_deg, 6)
    (10.533, 8.402, 80.0)
    """
    specs = specs or Specs()
    kind, z_min = checked_options(
        plant, objective, z_min_rad_s=z_min_rad_s, target_crossover_rad_s=target_crossover_rad_s
    )
    if kind is Objective.KI:  # the closed form covers max k1 on one plant, no target
        fast = _closed_form_design(plant, specs, safety, z_min)
        if fast is not None:
            return fast
    enc = encode(
        [plant],
        specs,
        kind,
        safety=safety,
        z_min_rad_s=z_min,
        target_crossover_rad_s=target_crossover_rad_s,
    )
    # The NLP's modules load only when the closed form does not answer (a cold CLI).
    from motorloop.optimize.infeasible import diagnose
    from motorloop.optimize.solve import solve
    from motorloop.optimize.warmstart import closed_form_start, grid_starts, ranked_starts

    sol = None
    if warm_start is not None:
        start = (math.log(warm_start.k1 / enc.k1_scale), math.log(warm_start.z / enc.z_scale))
        sol = solve(enc, [start])
    sol = (
        sol
        or solve(enc, ranked_starts(enc))
        or solve(enc, [*closed_form_start(enc), *grid_starts(enc, count=4)])
    )
    if sol is None:
        raise diagnose(enc, specs)
    return finish(enc, specs, sol, safety)


def _closed_form_design(
    plant: FirstOrderPlant, specs: Specs, safety: float, z_min_rad_s: float | None
) -> PIDesign | None:
    """Return the certified closed-form design (Python floats, no NumPy), else None.

    The closed form certifies KKT (:mod:`motorloop.optimize.closed_form_one`); the
    margins are this design's own figures, recomputed from the loop
    (:func:`~motorloop.optimize.scalar_figures.pi_loop_figures`) and checked here: a
    miss, or a GM that binds (the closed form has no GM bound), leaves it to the NLP.
    """
    from motorloop.optimize.closed_form_one import CLOSED_FORM, closed_form_one, one_problem

    point = closed_form_one(one_problem(plant, specs, safety=safety, z_min_rad_s=z_min_rad_s))
    if point is None:
        return None
    controller = PIController(
        k1=math.exp(point.log_kappa) * plant.a / plant.k0, z=math.exp(point.log_zeta) * plant.a
    )
    figures = pi_loop_figures(plant, controller, specs)
    room = figures.gain_margin_db >= specs.tightened(safety).gm_db + 1e-6
    if violated(figures, specs, safety, 1e-7) or not room:
        return None
    return PIDesign(
        plant=plant,
        specs=specs,
        controller=controller,
        objective=Objective.KI,
        safety=safety,
        figures=figures,
        binding=point.binding,
        multipliers=point.multipliers,
        status="Solve_Succeeded",
        iterations=0,
        method=CLOSED_FORM,
    )


def finish(enc: Encoded, specs: Specs, sol: Solution, safety: float) -> PIDesign:
    """Build the frozen design from a solution: figures, binding specs, status."""
    from motorloop.optimize.solve import controller_of

    controller = controller_of(enc, sol)
    binding, multipliers = sol.binding(enc)
    figures = loop_figures(enc.plants[0], controller, specs)
    _verify(figures, specs, safety)
    return PIDesign(
        plant=enc.plants[0],
        specs=specs,
        controller=controller,
        objective=_objective_of(enc),
        safety=safety,
        figures=figures,
        binding=binding,
        multipliers=multipliers,
        status=sol.status,
        iterations=sol.iterations,
    )


def _verify(f: LoopFigures, specs: Specs, safety: float) -> None:
    """Check the figures (first phase crossover, exact delay) against the specs."""
    failed = violated(f, specs, safety, 1e-7)
    if failed:
        raise SolverError(
            f"the optimum violates {', '.join(failed)} when checked independently "
            f"(figures {f}); this is a bug, please report it"
        )


def _objective_of(enc: Encoded) -> Objective:
    from motorloop.optimize.problem import OBJECTIVE_WEIGHTS, G  # its layout is NumPy's

    weights = [enc.p[G[name]] for name in OBJECTIVE_WEIGHTS]
    return list(Objective)[weights.index(1.0)]
