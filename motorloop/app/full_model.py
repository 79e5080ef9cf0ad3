"""The design on the second-order model, when the first order does not stand in for it.

Issue 23 ("when the first-order check fails") and issue 29 ("when the comparison
recommends a second-order model"): :func:`full_model_for` decides whether the design is
computed on a second-order model instead of the identified first order, and why:

- a project with motor constants whose first-order check fails
  (:func:`motorloop.derivation.validity.check_reduction`) is designed on the full motor
  model, the inductance kept;
- a project of data whose step log's comparison recommends the second order
  (:func:`motorloop.identify.adequacy.compare_models`) is designed on that model.

The design goes through :func:`motorloop.optimize.plants.design_second_order`, the path
of ``motorloop design --model FILE`` for a second-order model, with the same design
question. :func:`full_rows` verifies it on that model with the Loop engine
(:func:`motorloop.verify.loop_box.verify_loop`); :func:`first_order_rows` shows what
the first-order design would have done there, rows that do not count in the verdict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from motorloop.app.compliance import check_rows, steady_state_row
from motorloop.app.project import Project
from motorloop.app.results import DesignInputs, FullModel, IdentifiedModel
from motorloop.model import SecondOrderPlant
from motorloop.reports.content import DesignModel, SpecRow

__all__ = [
    "FirstOrderOnFull",
    "full_model_for",
    "design_on_full",
    "design_model",
    "full_rows",
    "loop_sampled_rows",
    "first_order_on_full",
    "first_order_rows",
    "full_design_facts",
    "step_overshoot_percent",
]

#: The full model's name in the report.
MOTOR_NAME = "full motor model"
COMPARISON_NAME = "recommended second-order model"


def full_model_for(project: Project, model: IdentifiedModel) -> FullModel | None:
    """Return the second-order model to design on, or None to design on the first order.

    The motor's constants decide when the project has them (its first-order check);
    otherwise the step log's model comparison (its recommendation). Real poles and a
    complex pair alike (:func:`motorloop.optimize.full.design_full` holds both); a motor
    whose full model has one pole (a negligible L) keeps the first order.
    """
    from motorloop.errors import MotorloopError

    if project.motor is not None:
        from motorloop.derivation.validity import check_reduction

        check = check_reduction(project.motor)
        if check.valid:
            return None
        full = FullModel(project.motor, MOTOR_NAME, reduction=check)
    else:
        comparison = getattr(model.facts, "adequacy", None)
        if comparison is None or comparison.recommended != "second-order":
            return None
        try:
            plant = comparison.recommended_plant()
        except MotorloopError:
            return None
        if not isinstance(plant, SecondOrderPlant):
            return None
        full = FullModel(plant, COMPARISON_NAME, comparison=comparison)
    if len(full.plant.full_poles_rad_s()) != 2:
        return None
    return full


def design_on_full(inputs: DesignInputs) -> Any:
    """Design on ``inputs.full`` by the path of ``design --model`` for a second-order model."""
    from motorloop.app.results import StageUnavailable
    from motorloop.optimize.plants import design_second_order

    if inputs.full is None:
        raise ValueError("design_on_full needs inputs with a full model")
    specs = inputs.specs
    if specs.ms_max is not None or specs.disk_margin_min is not None:
        raise StageUnavailable(
            f"the design must be on the {inputs.full.name} (the first-order model does not "
            "stand in for it), whose synthesis does not take Ms or disk-margin specs; remove "
            "ms_max and disk_margin_min from [specs]"
        )
    return design_second_order(
        inputs.full.plant, inputs.specs, implementation=inputs.implementation, safety=inputs.safety
    )


def _why(full: FullModel) -> str:
    """Return why the first-order model was not used, with the numbers."""
    c = full.reduction
    if c is not None:
        slow = -c.full_poles[0].real
        pole = (
            f"the real part −{slow:.4g} rad/s of the full model's complex pole pair"
            if full.is_resonant
            else f"the full model's dominant pole −{slow:.4g} rad/s"
        )
        return (
            f"the motor's constants fail the first-order check of 2.1: a = {c.a_rad_s:.4g} rad/s "
            f"lies {100 * c.pole_error:.3g} % from {pole} "
            f"(bound {100 * c.pole_tolerance:.3g} %), and the step responses "
            f"differ by {100 * c.step_error:.3g} % of k0 (bound {100 * c.step_tolerance:.3g} %)"
        )
    comparison = full.comparison
    by_name = {cand.name: cand for cand in comparison.candidates}
    chosen, first = by_name["second-order"], by_name["first-order"]
    return (
        "the step log's model comparison recommends the second order: BIC lower by "
        f"{first.bic - chosen.bic:.4g} than the first order's, fit {chosen.fit_percent:.1f} % "
        f"against {first.fit_percent:.1f} %"
    )


def _box_text(full: FullModel) -> str:
    if full.reduction is not None:
        return (
            "nominally: the motor's constants come without tolerances, and the first-order "
            "fits' (k0, a) box is no box over them"
        )
    return (
        "nominally: the comparison gives no intervals for k0, p1 and p2, and the "
        "first-order fits' (k0, a) box is no box over them"
    )


def design_model(full: FullModel) -> DesignModel:
    """Return the report's record of the model designed on."""
    plant = full.plant
    if isinstance(plant, SecondOrderPlant):
        parameters = {k: float(v) for k, v in plant.to_dict().items()}
    else:
        parameters = {symbol: float(getattr(plant, name)) for symbol, name in plant.SYMBOLS.items()}
    return DesignModel(
        type(plant).__name__,
        full.name,
        parameters,
        full.poles_rad_s,
        full.lab_pole_rad_s,
        _why(full),
        _box_text(full),
        poles_text=full.poles_text(),
        zeta=full.natural[1] if full.is_resonant else math.nan,
    )


def _where(inputs: DesignInputs, what: str) -> str:
    impl = inputs.implementation.total_s
    return f"{what}; {impl * 1e3:.4g} ms implementation delay" if impl else what


def loop_sampled_rows(inputs: DesignInputs, controller: Any, name: str) -> list[SpecRow]:
    """PM and delay margin of the exact sampled loop on the design's plant (``name``).

    The plant is :meth:`DesignInputs.loop`'s (the full model, or the first order), any
    controller kind; the continuous loop with the implementation delay beside.
    """
    from motorloop.app.compliance import sampled_rows
    from motorloop.loop import Loop, Sampling
    from motorloop.verify.loop_engine import loop_margins, sampled_loop
    from motorloop.verify.sampled import discrete_margins

    impl = inputs.implementation
    t = impl.sample_period_s
    sampling = Sampling(t, computation_samples=round(impl.computation_s / t))
    continuous_loop = inputs.loop(controller)
    sampled = discrete_margins(
        sampled_loop(Loop(continuous_loop.plant, controller, sampling=sampling))
    )
    continuous = loop_margins(continuous_loop)
    period = f"{name}, T = {t * 1e3:g} ms, Tustin, one sample late"
    return sampled_rows(sampled, continuous, period, "continuous")


def full_rows(inputs: DesignInputs, controller: Any) -> tuple[tuple[SpecRow, ...], Any]:
    """Return the compliance rows of a design on the full model, and its verification.

    Every spec is judged by :func:`~motorloop.verify.loop_box.verify_loop` on the loop
    of the full model with the implementation delay (nominal: see :func:`design_model`'s
    box), then the exact sampled loop, for information.
    """
    from motorloop.verify.loop_box import verify_loop

    full = inputs.full
    if full is None:
        raise ValueError("full_rows needs inputs with a full model")
    loop = inputs.loop(controller)
    verification = verify_loop(loop, inputs.specs)
    rows = [
        steady_state_row(loop.coefficients()),
        *check_rows(verification.checks, _where(inputs, f"nominal {full.name}")),
        *loop_sampled_rows(inputs, controller, full.name),
    ]
    return tuple(rows), verification


@dataclass(frozen=True, slots=True)
class FirstOrderOnFull:
    """The first-order design (the one not used) judged on the full model."""

    controller: Any
    """Its PI (:class:`~motorloop.controller.PIController`)."""
    verification: Any
    """Its :class:`~motorloop.verify.loop_box.LoopVerification` on the full model."""
    overshoot_percent: float
    """Its unit step's overshoot on the full model (continuous, linear), %."""


def first_order_on_full(inputs: DesignInputs, design_for: Any) -> FirstOrderOnFull:
    """Design on the first order as if the full model were not used; judge it on the full one.

    ``design_for`` is the pipeline's design function (the first-order inputs go through
    its first-order path: over the box when there is one).
    """
    from motorloop.verify.loop_box import verify_loop

    first = inputs.first_order()
    pi = design_for(first).controller
    loop = inputs.loop(pi)
    return FirstOrderOnFull(pi, verify_loop(loop, inputs.specs), step_overshoot_percent(loop))


def first_order_rows(inputs: DesignInputs, alternative: FirstOrderOnFull) -> tuple[SpecRow, ...]:
    """Return the first-order design's rows on the full model (FAIL where it misses a spec).

    They do not count in the report's verdict (``counted`` False): that design is not used.
    """
    full = inputs.full
    if full is None:
        raise ValueError("first_order_rows needs inputs with a full model")
    pi = alternative.controller
    what = f"first-order design k1 = {pi.k1:.4g}, z = {pi.z:.4g}, not used; on the {full.name}"
    checks = alternative.verification.checks
    return tuple(check_rows(checks, _where(inputs, what), counted=False))


#: Crossover periods the overshoot's step spans (a PI loop settles within about 4/wc).
_SPANS = 20.0


def step_overshoot_percent(loop: Any) -> float:
    """Return the overshoot of the loop's unit step, %, continuous and linear.

    The loop's whole delay (dead time and implementation delay) is in it; the controller
    runs continuous (no hold, no saturation), as the margins see the loop.
    """
    from dataclasses import replace

    from motorloop.discretisation import Discretisation
    from motorloop.verify.loop_engine import loop_margins, simulate_loop
    from motorloop.verify.options import SimulationOptions

    wc = float(loop_margins(loop).gain_crossover_rad_s)
    if not (math.isfinite(wc) and wc > 0):
        return math.nan
    duration = _SPANS / wc + 5 * loop.delay_s
    options = SimulationOptions(
        duration_s=duration,
        sample_time_s=duration / 4000,
        discretisation=Discretisation.CONTINUOUS,
    )
    run = simulate_loop(replace(loop, sampling=None), options)
    return float(run.metrics.overshoot_percent)


def full_design_facts(
    inputs: DesignInputs, design: Any, verification: Any, alternative: FirstOrderOnFull
) -> Any:
    """Return 4.1's facts for a design on the full model (:class:`FullDesignFacts`).

    The margins are the Loop engine's on the full model with the implementation delay;
    the phase budget is computed from the same crossover, term by term
    (:func:`motorloop.app.explain.phase_budget_deg`), so the text's sum can be checked.
    """
    from motorloop.app.explain import second_order_phase_budget_deg
    from motorloop.reports.discussion_facts import FullDesignFacts
    from motorloop.verify.loop_engine import loop_margins

    full = inputs.full
    if full is None:
        raise ValueError("full_design_facts needs inputs with a full model")
    pi = design.controller
    loop = inputs.loop(pi)
    m = loop_margins(loop)
    p1, p2 = (math.nan, math.nan) if full.is_resonant else full.poles_rad_s
    wn, zeta = full.natural
    wc = float(m.gain_crossover_rad_s)
    record = design_model(full)
    first = alternative.verification
    return FullDesignFacts(
        name=full.name,
        why=record.why,
        box=record.box,
        p1=p1,
        p2=p2,
        wn_rad_s=wn,
        zeta=zeta,
        poles=full.poles_text(),
        lab_pole_rad_s=full.lab_pole_rad_s,
        k1=pi.k1,
        z=pi.z,
        crossover_rad_s=wc,
        phase_margin_deg=float(m.phase_margin_deg),
        gain_margin_db=float(m.gain_margin_db),
        delay_margin_s=float(m.delay_margin_s),
        loop_delay_s=loop.delay_s,
        budget_pm_deg=second_order_phase_budget_deg(pi.z, wn, zeta, wc, loop.delay_s),
        overshoot_percent=step_overshoot_percent(loop),
        binding=tuple(getattr(design, "binding", ())),
        missed=tuple(c.name for c in verification.checks if not c.passed),
        first_k1=alternative.controller.k1,
        first_z=alternative.controller.z,
        first_figures=tuple((c.name, float(c.worst)) for c in first.checks),
        first_missed=tuple(c.name for c in first.checks if not c.passed),
        first_overshoot_percent=alternative.overshoot_percent,
    )
