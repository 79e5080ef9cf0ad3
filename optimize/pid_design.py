"""``design_pid``: a PID with a filtered derivative, by constrained optimisation on any plant.

K(s) = kp + ki/s + kd s/(tf s + 1) (:class:`~motorloop.pid.PIDController`) against the
same hard specs as the PI (GM, PM, the HF barrier, the tolerated delay, optionally Ms
and the disk margin), both semantics, the safety factor and a confidence box, with the
same objectives. The PI is the PID with kd = 0, so the design starts from the PI optimum
(:func:`~motorloop.optimize.design.design_pi`, :func:`~motorloop.optimize.full.design_full`
or the frequency-grid PI) and is never worse: if the derivative buys nothing, the PI
itself is returned as the PID with kd = 0. The problem (:mod:`.pid_nlp`) is solved on a
frequency grid; every answer is then measured with the margin engine over every
crossover (:mod:`.pid_figures`), a spec the grid missed is tightened by what it missed
and the problem solved again, and an answer that still misses a spec is a
:class:`~motorloop.errors.SolverError` naming it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from motorloop.controller import PIController
from motorloop.errors import InfeasibleSpecsError, MotorloopError, ParameterError, SolverError
from motorloop.loop import PlantKind, plant_coefficients
from motorloop.model import FirstOrderPlant, lab_pole_rad_s
from motorloop.optimize.encode import Objective
from motorloop.optimize.pid_figures import (
    EDGE_SPECS,
    ExactFigures,
    at_edge,
    exact_figures,
    misses,
)
from motorloop.optimize.pid_nlp import PIDCase, PIDSolution, solve_pid
from motorloop.optimize.pid_result import PIComparison, PIDDesign
from motorloop.pid import PIDController
from motorloop.specs import Semantics, Specs, db_to_ln

__all__ = ["design_pid", "pid_objective_value"]

_ROUNDS = 4


@dataclass(frozen=True, slots=True)
class _Problem:
    """What every round shares: the plants, the specs' targets, the objective."""

    plants: tuple[PlantKind, ...]
    specs: Specs
    objective: Objective
    safety: float
    barrier_rad_s: float
    z_min_rad_s: float | None
    target_crossover_rad_s: float | None
    box: Any
    checked: tuple[PlantKind, ...]
    """The plants the gate checks besides ``plants`` (a box's grid)."""


def design_pid(
    plant: PlantKind,
    specs: Specs | None = None,
    *,
    objective: Objective | str = Objective.KI,
    safety: float = 0.0,
    z_min_rad_s: float | None = None,
    target_crossover_rad_s: float | None = None,
    box: Any = None,
) -> PIDDesign:
    """Design the PID with a filtered derivative for ``plant`` against ``specs``.

    Parameters
    ----------
    plant : FirstOrderPlant, SecondOrderPlant, UnderdampedPlant or MotorParameters
        The nominal plant, with its dead time (the loop's implementation delay added).
    specs : Specs, optional
        The hard specs and their semantics (default: the guide's, lab semantics).
    objective : {"ki", "crossover", "energy"}
        As the PI's (:func:`~motorloop.optimize.design.design_pi`): the largest ki, the
        largest crossover with ki/kp >= z_min (default a/10), or ``target_crossover_rad_s``
        with the least actuation energy of a unit step.
    safety : float
        The relative slack kept on every spec (:meth:`Specs.tightened`).
    box : PlantBox, optional
        A confidence box on a first-order plant's k0 and a: the problem holds every spec
        at its corners, and the gate checks a 5 x 5 grid over it.

    Returns
    -------
    PIDDesign
        The controller, its exact figures, the binding specs, and the PI it started from
        with what the derivative bought (``comparison``).

    Raises
    ------
    InfeasibleSpecsError
        When no PID is found that meets every spec (the specs in conflict named).
    SolverError
        When the margin engine finds a spec missed by the solver's answer.

    Examples
    --------
    >>> d = design_pid(FirstOrderPlant(k0=2.5, a=5.0, delay_s=0.02))
    >>> d.controller.ki >= d.comparison.controller.ki
    True
    """
    specs = specs or Specs()
    problem = _problem(plant, specs, objective, safety, z_min_rad_s, target_crossover_rad_s, box)
    pi, why_no_pi = _pi_start(problem)
    start = PIDController.from_pi(pi.controller) if pi is not None else _mild_start(plant)
    solution, exact = _solve_rounds(problem, start)
    design = _choose(problem, solution, exact, pi)
    return gate(replace(design, pi_note=why_no_pi if design.comparison is None else ""))


def _problem(
    plant: PlantKind,
    specs: Specs,
    objective: Objective | str,
    safety: float,
    z_min_rad_s: float | None,
    target_crossover_rad_s: float | None,
    box: Any,
) -> _Problem:
    try:
        objective = Objective(objective)
    except ValueError:
        choices = ", ".join(o.value for o in Objective)
        raise ParameterError(f"objective must be one of {choices}; got {objective!r}") from None
    a = lab_pole_rad_s(plant)
    if objective is Objective.CROSSOVER and z_min_rad_s is None:
        from motorloop.optimize.design import DEFAULT_Z_MIN_FRACTION

        z_min_rad_s = DEFAULT_Z_MIN_FRACTION * a
    if objective is Objective.ENERGY and target_crossover_rad_s is None:
        raise ParameterError(
            "the energy objective needs target_crossover_rad_s (CLI: --target-crossover)"
        )
    if objective is not Objective.ENERGY and target_crossover_rad_s is not None:
        raise ParameterError("target_crossover_rad_s is only used by the energy objective")
    specs.tightened(safety)  # validates safety
    plants: tuple[PlantKind, ...] = (plant,)
    checked: tuple[PlantKind, ...] = ()
    if box is not None:
        plants = (plant, *box.corners())
        k0, pole = box.grid(5)
        theta = box.nominal.delay_s
        checked = tuple(
            FirstOrderPlant(float(k), float(q), theta) for k, q in zip(k0, pole, strict=True)
        )
    return _Problem(
        plants,
        specs,
        objective,
        safety,
        specs.hf_factor * a,
        z_min_rad_s,
        target_crossover_rad_s,
        box,
        checked,
    )


def _pi_start(problem: _Problem) -> tuple[Any, str]:
    """Return (the PI optimum on the same specs, or None; why there is none)."""
    from motorloop.model import MotorParameters, SecondOrderPlant, UnderdampedPlant

    plant, specs = problem.plants[0], problem.specs
    options: dict[str, Any] = {"objective": problem.objective, "safety": problem.safety}
    wants_grid = specs.ms_max is not None or specs.disk_margin_min is not None
    try:
        if isinstance(plant, MotorParameters | SecondOrderPlant | UnderdampedPlant):
            from motorloop.optimize.full import design_full

            if len(problem.plants) > 1 or wants_grid or problem.objective is Objective.ENERGY:
                return None, "the second-order PI designer takes no box, Ms, disk or energy"
            dead = getattr(plant, "delay_s", 0.0)
            return design_full(plant, specs, dead_time_s=dead, **options), ""
        if wants_grid:
            from motorloop.optimize.loop_design import design_continuous

            if problem.objective is not Objective.KI or problem.safety or len(problem.plants) > 1:
                return None, "the Ms/disk PI designer takes the ki objective, no safety, no box"
            return design_continuous(plant, specs), ""
        if problem.box is not None:
            from motorloop.optimize.box import design_box

            return design_box(problem.box, specs, **_pi_options(problem)), ""
        from motorloop.optimize.design import design_pi

        return design_pi(plant, specs, **_pi_options(problem)), ""
    except MotorloopError as err:
        return None, f"the PI designer: {str(err).splitlines()[0]}"


def _pi_options(problem: _Problem) -> dict[str, Any]:
    return {
        "objective": problem.objective,
        "safety": problem.safety,
        "z_min_rad_s": problem.z_min_rad_s,
        "target_crossover_rad_s": problem.target_crossover_rad_s,
    }


def _mild_start(plant: PlantKind) -> PIDController:
    """Return a slow PI (crossover near a/5, zero at a) for when no PI meets the specs."""
    first = plant if isinstance(plant, FirstOrderPlant) else plant.first_order()
    pi = PIController(k1=0.2 * first.a / first.k0, z=first.a)
    return PIDController.from_pi(pi)


def _cases(problem: _Problem) -> list[PIDCase]:
    from motorloop.loop import Loop

    cases = []
    for p in problem.plants:
        num, den = plant_coefficients(p)
        dead = Loop(p, PIController(1.0, 1.0)).dead_time_s
        a = lab_pole_rad_s(p)
        top = 1e3 * max(a, problem.barrier_rad_s)
        if dead > 0:
            top = min(top, max(50.0 / dead, 2.0 * problem.barrier_rad_s))
        cases.append(PIDCase(num, den, dead, (a / 1e3, top), problem.barrier_rad_s))
    return cases


def _targets(problem: _Problem, tight: dict[str, float]) -> dict[str, float]:
    s = problem.specs.tightened(problem.safety)
    out = {
        "pm": math.radians(s.pm_deg) + tight.get("pm", 0.0),
        "delay": s.delay_s * (1.0 + tight.get("delay", 0.0)),
        "tau_pm": s.delay_s if s.semantics is Semantics.ROBUST else 0.0,
        "log_gm": db_to_ln(s.gm_db) + tight.get("gm", 0.0),
        "log_eps": db_to_ln(s.hf_gain_db) - tight.get("hf", 0.0),
    }
    if s.ms_max is not None:
        out["ms"] = s.ms_max * (1.0 - tight.get("ms", 0.0))
    if s.disk_margin_min is not None:
        out["disk"] = s.disk_margin_min * (1.0 + tight.get("disk", 0.0))
    if problem.z_min_rad_s is not None:
        out["z_min"] = problem.z_min_rad_s
    return out


def _measure(problem: _Problem, controller: PIDController | PIController) -> list[ExactFigures]:
    return [
        exact_figures(p, controller, problem.specs, barrier_rad_s=problem.barrier_rad_s)
        for p in problem.plants
    ]


def _shortfalls(problem: _Problem, per: list[ExactFigures]) -> dict[str, float]:
    """Per missed spec, how far (in the units :func:`_targets` tightens by)."""
    s = problem.specs.tightened(problem.safety)
    out: dict[str, float] = {}
    for e in per:
        f = e.figures
        found = {
            "pm": math.radians(s.pm_deg - f.phase_margin_deg),
            "gm": db_to_ln(s.gm_db - f.gain_margin_db),
            "hf": db_to_ln(f.hf_gain_db - s.hf_gain_db),
            "delay": (s.delay_s - f.delay_margin_s) / max(s.delay_s, 1e-12),
        }
        if s.ms_max is not None:
            found["ms"] = (e.sensitivity_peak - s.ms_max) / s.ms_max
        if s.disk_margin_min is not None:
            found["disk"] = (s.disk_margin_min - e.disk_alpha) / s.disk_margin_min
        for name, value in found.items():
            if value > 1e-9 and math.isfinite(value):
                out[name] = max(out.get(name, 0.0), value)
    return out


def _solve_rounds(
    problem: _Problem, start: PIDController
) -> tuple[PIDSolution, list[ExactFigures] | None]:
    """Solve, measure, tighten what the grid missed; the last solution and its figures."""
    cases = _cases(problem)
    pi_figures = _measure(problem, start)[0].figures
    w0 = pi_figures.crossover_rad_s
    if not (math.isfinite(w0) and w0 > 0):
        w0 = lab_pole_rad_s(problem.plants[0])
    options: dict[str, Any] = {"target_crossover_rad_s": problem.target_crossover_rad_s}
    if problem.objective is Objective.ENERGY:
        options["energy_ref"] = max(pi_figures.energy_v2_s, 1e-12)
        if not math.isfinite(options["energy_ref"]):
            options["energy_ref"] = 1.0
    tight: dict[str, float] = {}
    solution, per = None, None
    for _ in range(_ROUNDS):
        solution = solve_pid(
            cases,
            _targets(problem, tight),
            objective=problem.objective.value,
            start=start,
            reference_crossover_rad_s=w0,
            options=options,
        )
        if not solution.succeeded:
            return solution, None
        try:
            per = _measure(problem, solution.controller)
        except ParameterError as err:  # e.g. a zero so fast that the delay's crossovers
            # below the engine's search limit are too many to search: not certifiable
            return replace(solution, status=f"not measurable ({str(err).splitlines()[0]})"), None
        missed = _shortfalls(problem, per)
        if not any(misses(e, problem.specs, problem.safety) for e in per):
            return solution, per
        for name, value in missed.items():
            tight[name] = tight.get(name, 0.0) + 2.0 * value + 1e-9
        if not missed:  # unstable with every margin met: nothing to tighten
            break
    assert solution is not None  # noqa: S101 - the loop ran
    return solution, per


def pid_objective_value(objective: Objective, controller: Any, figures: Any) -> float:
    """Return the objective's value, larger better: ki, the crossover, or -energy."""
    if objective is Objective.KI:
        return float(controller.ki)
    if objective is Objective.CROSSOVER:
        return float(figures.crossover_rad_s)
    return -float(figures.energy_v2_s)


def _choose(
    problem: _Problem,
    solution: PIDSolution,
    per: list[ExactFigures] | None,
    pi: Any,
) -> PIDDesign:
    """Return the PID answer, or the PI (kd = 0) when the derivative buys nothing."""
    pid_ok = per is not None and not any(misses(e, problem.specs, problem.safety) for e in per)
    comparison = _comparison(problem, pi)
    if per is not None and not pid_ok:
        failed = sorted({n for e in per for n in misses(e, problem.specs, problem.safety)})
        raise SolverError(
            f"the PID found misses {', '.join(failed)} when checked by the margin engine "
            f"over every crossover (figures {per[0].figures}); relax those specs or report it"
        )
    if per is None and comparison is None:
        conflicting = tuple(sorted(n for n, v in solution.shortfall.items() if v < -1e-6))
        raise InfeasibleSpecsError(
            f"no PID meets the specs (IPOPT: {solution.status}); the constraints "
            f"{', '.join(conflicting or ('pm',))} cannot hold together; relax them",
            conflicting=conflicting or ("pm",),
        )
    if pid_ok and per is not None:
        value = pid_objective_value(problem.objective, solution.controller, per[0].figures)
        if comparison is None or value >= comparison.objective_value:
            return _design(problem, solution.controller, per, solution, comparison)
    assert comparison is not None  # noqa: S101 - the branches above
    kept = PIDController.from_pi(comparison.controller)
    status = comparison.status if pid_ok else f"{comparison.status} (PID solve: {solution.status})"
    note = replace(solution, binding=tuple(comparison.binding), status=status)
    return _design(problem, kept, _measure(problem, kept), note, comparison, method="pi")


def _comparison(problem: _Problem, pi: Any) -> PIComparison | None:
    """Return the PI optimum as the comparison, its figures measured as the PID's are."""
    if pi is None:
        return None
    per = _measure(problem, pi.controller)
    if any(misses(e, problem.specs, problem.safety) for e in per):
        return None
    from motorloop.optimize.pid_figures import control_peak_v

    f = per[0].figures
    return PIComparison(
        controller=pi.controller,
        figures=f,
        binding=tuple(pi.binding),
        status=pi.status,
        objective_value=pid_objective_value(problem.objective, pi.controller, f),
        control_peak_v=control_peak_v(problem.plants[0], pi.controller, f.crossover_rad_s),
    )


def _design(
    problem: _Problem,
    controller: PIDController,
    per: list[ExactFigures],
    solution: PIDSolution,
    comparison: PIComparison | None,
    *,
    method: str = "nlp",
) -> PIDDesign:
    from motorloop.optimize.pid_figures import control_peak_v

    f = per[0].figures
    worst = _worst(per) if len(per) > 1 else None
    return PIDDesign(
        plant=problem.plants[0],
        specs=problem.specs,
        controller=controller,
        objective=problem.objective,
        safety=problem.safety,
        figures=f,
        sensitivity_peak=per[0].sensitivity_peak,
        disk_alpha=per[0].disk_alpha,
        binding=_at_edge(solution.binding, per, problem),
        status=solution.status,
        iterations=solution.iterations,
        objective_value=pid_objective_value(problem.objective, controller, f),
        control_peak_v=control_peak_v(problem.plants[0], controller, f.crossover_rad_s),
        comparison=comparison,
        worst_case=worst,
        box_plants=problem.plants[1:] + problem.checked,
        barrier_rad_s=problem.barrier_rad_s,
        method=method,
    )


def _at_edge(names: tuple[str, ...], per: list[ExactFigures], problem: _Problem) -> tuple[str, ...]:
    """Keep the solver's binding rows whose spec some plant's exact figure meets at its edge.

    Specs the solver has no row for (its own bounds, e.g. ``kp_bound``) are kept.
    """
    edges = {n for e in per for n in at_edge(e, problem.specs, problem.safety)}
    return tuple(n for n in names if n in edges or n not in EDGE_SPECS)


def _worst(per: list[ExactFigures]) -> Any:
    from motorloop.optimize.loop_margins import LoopFigures

    fs = [e.figures for e in per]
    return LoopFigures(
        crossover_rad_s=min(f.crossover_rad_s for f in fs),
        phase_margin_deg=min(f.phase_margin_deg for f in fs),
        gain_margin_db=min(f.gain_margin_db for f in fs),
        phase_crossover_rad_s=min(f.phase_crossover_rad_s for f in fs),
        delay_margin_s=min(f.delay_margin_s for f in fs),
        hf_gain_db=max(f.hf_gain_db for f in fs),
        energy_v2_s=max(f.energy_v2_s for f in fs),
    )


def gate(design: PIDDesign) -> PIDDesign:
    """Return ``design`` if the margin engine confirms every spec on every plant, else raise.

    Recomputes every figure on the design's loop (every crossover taken) and on each
    plant of its box; a missed spec is a :class:`SolverError` naming it.
    """
    specs = design.specs
    for p in (design.plant, *design.box_plants):
        exact = exact_figures(p, design.controller, specs, barrier_rad_s=design.barrier_rad_s)
        failed = misses(exact, specs, design.safety)
        if failed:
            raise SolverError(
                f"the PID design (kp={design.controller.kp:.6g}, ki={design.controller.ki:.6g}, "
                f"kd={design.controller.kd:.6g}, tf={design.controller.tf:.6g}) misses "
                f"{', '.join(failed)} when checked by the margin engine (figures "
                f"{exact.figures}); this is a bug, please report it"
            )
    return design
