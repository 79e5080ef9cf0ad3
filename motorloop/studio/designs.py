"""The designer's exchange with the synthesis: "Optimise", and design files the CLI reads.

"Optimise" is :func:`motorloop.optimize.design_pi` as it is (or, with the PID selected,
:func:`motorloop.optimize.pid_design.design_pid` as ``motorloop design --controller pid``
calls it); an infeasible spec set
comes back as its conflict set and nearest relaxation instead of an error. A design
file written here is the document of ``motorloop design -o``: an optimum is saved as the
synthesis wrote it, a hand-tuned PI as a ``PIDesign`` (its figures from
:func:`motorloop.optimize.loop_figures`) and a hand-tuned PID as the ``PIDDesign`` of
``motorloop design --controller pid -o`` (its figures from the PID gate's
:func:`motorloop.optimize.pid_figures.exact_figures`), objective and status ``manual``,
so ``motorloop run --design`` and ``motorloop verify --design`` read any of them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from motorloop.controller import PIController
from motorloop.errors import DataError, InfeasibleSpecsError
from motorloop.model import FirstOrderPlant
from motorloop.pid import PIDController
from motorloop.specs import Specs

__all__ = ["OptimiseOutcome", "optimise", "design_document", "read_design_document"]


@dataclass(frozen=True, slots=True)
class OptimiseOutcome:
    """What "Optimise" found: the optimum and its binding specs, or why there is none."""

    controller: PIController | PIDController | None
    """The optimum, the kind asked for (None when the specs are infeasible)."""
    binding: tuple[str, ...]
    """Specs active at the optimum ("pm", "gm", "hf", "delay")."""
    conflicting: tuple[str, ...]
    """A minimal set of specs that cannot hold together (empty when feasible)."""
    relaxation: dict[str, float] = field(default_factory=dict)
    """The nearest feasible relaxation the synthesis found, when infeasible."""
    message: str = ""
    """The synthesis' own words (status, or the conflict and relaxation)."""
    document: dict[str, Any] = field(default_factory=dict)
    """The optimum's design-file document (empty when infeasible)."""
    over_pi: str = ""
    """A PID's gain over the PI optimum on the same specs, in the CLI's words ('' for a PI)."""

    def to_message(self) -> dict[str, Any]:
        """Return the outcome as plain data for the websocket."""
        from motorloop.serialize import jsonable

        c = self.controller
        return jsonable(
            {
                "feasible": c is not None,
                "controller": None if c is None else _controller_table(c),
                "binding": list(self.binding),
                "conflicting": list(self.conflicting),
                "relaxation": dict(self.relaxation),
                "message": self.message,
                "over_pi": self.over_pi,
            }
        )


def _controller_table(controller: PIController | PIDController) -> dict[str, Any]:
    """Return the controller as the page reads it: its kind and gains (a PI's kp, ki too)."""
    if isinstance(controller, PIDController):
        return controller.to_dict()
    return {
        "kind": "PIController",
        **controller.to_dict(),
        "kp": controller.kp,
        "ki": controller.ki,
    }


def optimise(
    plant: FirstOrderPlant,
    specs: Specs,
    *,
    objective: str = "ki",
    kind: Literal["pi", "pid"] = "pi",
) -> OptimiseOutcome:
    """Run the CasADi synthesis; report the optimum, or the conflict and a relaxation.

    The question is ``motorloop design``'s default (:data:`~motorloop.defaults.DEFAULT_QUESTION`):
    the loop carries the implementation delay and every spec keeps the safety slack.
    ``kind="pid"`` is ``motorloop design --controller pid``
    (:func:`motorloop.optimize.pid_design.design_pid`), reported as that command reports it:
    the binding specs and what the derivative bought over the PI optimum.

    Examples
    --------
    >>> out = optimise(FirstOrderPlant(2.5, 5.0), Specs())
    >>> out.binding, round(out.controller.k1, 3)
    (('pm', 'hf'), 9.406)
    """
    from motorloop.defaults import DEFAULT_QUESTION as question

    impl = question.implementation
    loop_plant = impl.in_loop(plant)
    try:
        if kind == "pid":
            return _optimise_pid(loop_plant, specs, objective, question)
        from motorloop.optimize.design import design_pi

        design = design_pi(loop_plant, specs, objective=objective, safety=question.safety)
    except InfeasibleSpecsError as err:
        return OptimiseOutcome(None, (), err.conflicting, err.relaxation, str(err))
    return OptimiseOutcome(
        design.controller,
        design.binding,
        (),
        {},
        f"{design.status}; binding: {', '.join(design.binding) or 'none'}; {question.describe()}",
        design.to_document(implementation_delay=impl),
    )


def _optimise_pid(
    loop_plant: FirstOrderPlant, specs: Specs, objective: str, question: Any
) -> OptimiseOutcome:
    """Return ``motorloop design --controller pid``'s design of the loop's plant."""
    from motorloop.optimize.cli_design_pid import human
    from motorloop.optimize.pid_design import design_pid

    design = design_pid(loop_plant, specs, objective=objective, safety=question.safety)
    summary = {**design.summary(), "question": question.describe()}
    # The CLI's own lines on the PI: the gain over it, or why there is none.
    words = [line.strip() for line in human(summary).splitlines()[4:] if "PI" in line]
    return OptimiseOutcome(
        design.controller,
        design.binding,
        (),
        {},
        f"{design.status}; binding: {', '.join(design.binding) or 'none'}; {question.describe()}",
        design.to_document(implementation_delay=question.implementation),
        "; ".join(words),
    )


def design_document(
    plant: FirstOrderPlant,
    controller: PIController | PIDController,
    specs: Specs,
    *,
    implementation: Any = None,
) -> dict[str, Any]:
    """Return a hand-tuned design as the CLI's design file: a PI's or a PID's document.

    A PI is :meth:`motorloop.optimize.PIDesign.to_document` of the design with its
    figures from :func:`motorloop.optimize.loop_figures`; a PID is
    :meth:`motorloop.optimize.pid_result.PIDDesign.to_document` (what ``motorloop design
    --controller pid -o`` writes) with the figures the PID synthesis's gate measures.
    ``objective`` and ``status`` say ``manual``, and nothing binds. With an
    ``implementation`` (:class:`~motorloop.loopdelay.ImplementationDelay`) the figures
    are the loop's, ``plant`` with that delay, which the file states as Optimise's does.

    Examples
    --------
    >>> pid = PIDController(kp=0.07, ki=3.0, kd=0.001, tf=0.002)
    >>> doc = design_document(FirstOrderPlant(18.52, 40.0), pid, Specs())
    >>> doc["kind"], doc["controller"]["kind"], doc["objective"], doc["kd"]
    ('PIDDesign', 'PIDController', 'manual', 0.001)
    """
    from motorloop.serialize import jsonable

    loop_plant = plant if implementation is None else implementation.in_loop(plant)
    if isinstance(controller, PIDController):
        design: Any = _manual_pid(loop_plant, controller, specs)
    else:
        from motorloop.optimize.encode import Objective
        from motorloop.optimize.loop_margins import loop_figures
        from motorloop.optimize.result import PIDesign

        figures = loop_figures(loop_plant, controller, specs)
        design = PIDesign(
            loop_plant, specs, controller, Objective.KI, 0.0, figures, (), {}, "manual", 0
        )
    document = design.to_document(implementation_delay=implementation)
    return jsonable({**document, "objective": "manual"})  # inf as "inf"


def _manual_pid(plant: FirstOrderPlant, pid: PIDController, specs: Specs) -> Any:
    """Return the :class:`~motorloop.optimize.pid_result.PIDDesign` of a hand-tuned PID."""
    from motorloop.optimize.encode import Objective
    from motorloop.optimize.pid_figures import control_peak_v, exact_figures
    from motorloop.optimize.pid_result import PIDDesign

    barrier = specs.hf_factor * plant.a
    exact = exact_figures(plant, pid, specs, barrier_rad_s=barrier)
    f = exact.figures
    return PIDDesign(
        plant=plant, specs=specs, controller=pid, objective=Objective.KI, safety=0.0,
        figures=f, sensitivity_peak=exact.sensitivity_peak, disk_alpha=exact.disk_alpha,
        binding=(), status="manual", iterations=0, objective_value=pid.ki,
        control_peak_v=control_peak_v(plant, pid, f.crossover_rad_s), comparison=None,
        worst_case=None, box_plants=(), barrier_rad_s=barrier, method="manual",
        pi_note="a hand-tuned PID: no PI optimum was computed to compare with",
    )  # fmt: skip


def read_design_document(
    document: Mapping[str, Any], *, source: str = "design file"
) -> tuple[FirstOrderPlant | None, PIController | PIDController, Specs | None]:
    """Return (plant, controller, specs) of a design file; absent parts are None.

    The controller is the kind the file names: a ``PIDesign``'s PI (a controller table
    without ``kind`` is the PI, as in files written before the PID) or a ``PIDDesign``'s
    PID. The plant is the model's: a file's plant is the loop's (its dead time includes
    the ``implementation_delay`` it states), and Optimise adds that delay again itself.

    Accepts what ``motorloop design -o`` (either controller) and :func:`design_document`
    write.

    Raises
    ------
    DataError
        If the document is no design, or holds no controller table.
    """
    from motorloop.serialize import DESIGN_KINDS, controller_from_document, from_document

    kind = document.get("kind", "PIDesign")
    if kind not in DESIGN_KINDS:
        raise DataError(f"{source} holds a {kind}, not a design ({' or '.join(DESIGN_KINDS)})")
    section = document.get("controller")
    if not isinstance(section, Mapping):
        raise DataError(f"{source} has no controller table; save one from a design")
    controller = controller_from_document(section, source=f"{source}: controller")
    plant = specs = None
    body = document.get("plant")
    if isinstance(body, Mapping) and body.get("kind", "FirstOrderPlant") == "FirstOrderPlant":
        plant = from_document(FirstOrderPlant, body, source=source)
        plant = _model_plant(plant, document.get("implementation_delay"), source)
    if isinstance(document.get("specs"), Mapping):
        specs = from_document(Specs, document["specs"], source=source)
    return plant, controller, specs


def _model_plant(loop_plant: FirstOrderPlant, table: Any, source: str) -> FirstOrderPlant:
    """Return the loop's plant without the implementation delay the file states."""
    from dataclasses import replace

    from motorloop.errors import ParameterError
    from motorloop.loopdelay import ImplementationDelay

    if not isinstance(table, Mapping):
        return loop_plant
    try:
        total = ImplementationDelay.from_dict(dict(table)).total_s
    except ParameterError as err:
        raise DataError(f"{source}: {err}") from err
    return replace(loop_plant, delay_s=max(loop_plant.delay_s - total, 0.0))
