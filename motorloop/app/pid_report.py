"""The PID a project asks for (``[design] controller = "pid"``): its design, checks and record.

The PID (:func:`motorloop.optimize.pid_design.design_pid`) is designed on the very
inputs of the PI (:class:`~motorloop.app.results.DesignInputs`): the same model (the
full one when the first order does not stand in for it), specs, uncertainty box,
implementation delay and safety, by the path of ``motorloop design --model FILE
--controller pid``. It starts from the PI optimum on those specs and is never worse;
that PI stays the lab's controller of 4.3 to 4.6 (the guide's k1/z studies), and the
PID is the design the report recommends: its Bode and Nyquist diagrams (4.1), its
compliance table (:func:`pid_rows`, by the Loop engine over the box) and its
controller section (:func:`pid_summary`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from motorloop.app.compliance import check_rows, steady_state_row
from motorloop.app.results import DesignInputs
from motorloop.reports.content import SpecRow
from motorloop.reports.content_pid import ComparisonRow, PIDStep, PIDSummary

if TYPE_CHECKING:
    from motorloop.optimize.pid_result import PIDDesign

__all__ = ["design_pid_for", "pid_box", "pid_rows", "pid_summary", "step_duration_s"]


def design_pid_for(inputs: DesignInputs) -> PIDDesign:
    """Return the :class:`~motorloop.optimize.pid_result.PIDDesign` on ``inputs``.

    As ``design --model FILE --controller pid``: the loop's plant (the implementation
    delay in its dead time), the first-order model's box when there is one (the full
    model is designed on nominally, as its PI is), the specs and the safety.
    """
    from motorloop.optimize.pid_design import design_pid

    if inputs.full is not None:
        full = inputs.full.plant
        total = inputs.implementation.total_s
        plant = full.delayed(total) if hasattr(full, "delayed") else _add_delay(full, total)
        return design_pid(plant, inputs.specs, safety=inputs.safety)
    box = None
    if inputs.box is not None:
        from motorloop.optimize.box import PlantBox

        box = PlantBox(inputs.loop_plant, inputs.box.k0, inputs.box.a)
    return design_pid(inputs.loop_plant, inputs.specs, safety=inputs.safety, box=box)


def _add_delay(plant: Any, delay_s: float) -> Any:
    from dataclasses import replace

    return replace(plant, delay_s=plant.delay_s + delay_s)


def pid_box(inputs: DesignInputs) -> Any:
    """Return the :class:`~motorloop.verify.loop_box.ParameterBox` the PID is verified over.

    The first-order model's (k0, a) set when the design is over it (``verify
    --uncertainty model.json`` reads the same intervals), else the nominal plant alone.
    """
    from motorloop.verify.loop_box import ParameterBox

    if inputs.box is None or inputs.full is not None:
        return ParameterBox()
    (k_lo, k_hi), (a_lo, a_hi) = inputs.box.k0, inputs.box.a
    return ParameterBox((("k0", (float(k_lo), float(k_hi))), ("a", (float(a_lo), float(a_hi)))))


def _judged_on(inputs: DesignInputs) -> str:
    """Say where :func:`pid_rows` judges the PID: over the box, or on the nominal model."""
    if pid_box(inputs).names:
        return "over the box"
    name = inputs.full.name if inputs.full is not None else "first-order model"
    return f"on the nominal {name}"


def pid_rows(inputs: DesignInputs, controller: Any) -> tuple[tuple[SpecRow, ...], Any]:
    """Return the compliance rows of the PID and its verification.

    Every spec is judged by :func:`~motorloop.verify.loop_box.verify_loop` on the loop
    with the implementation delay, worst over :func:`pid_box`; then the exact sampled
    loop's phase and delay margins, for information.
    """
    from motorloop.app.full_model import loop_sampled_rows
    from motorloop.verify.loop_box import verify_loop

    box = pid_box(inputs)
    loop = inputs.loop(controller)
    verification = verify_loop(loop, inputs.specs, box=box)
    name = inputs.full.name if inputs.full is not None else "first-order model"
    over = "worst over the box" if box.names else f"nominal {name}"
    impl = inputs.implementation.total_s
    where = f"{over}; {impl * 1e3:.4g} ms implementation delay" if impl else over
    rows = [
        steady_state_row(loop.coefficients()),
        *check_rows(verification.checks, where),
        *loop_sampled_rows(inputs, controller, name),
    ]
    return tuple(rows), verification


#: A discretisation's name in the text.
_METHODS = {"tustin": "Tustin", "backward_euler": "backward Euler"}


def _method(tf: float, kd: float, t: float) -> tuple[str, str]:
    """Return the discretisation and why it is not Tustin ('' when it is)."""
    if kd == 0.0 or tf >= 0.5 * t:
        return "tustin", ""
    return "backward_euler", (
        f"Tustin needs tf ≥ T/2 = {0.5 * t * 1e3:.4g} ms (below it the filter's pole is "
        f"negative and the output rings); tf = {tf * 1e3:.4g} ms, so backward Euler"
    )


def step_duration_s(controller: Any) -> float:
    """Return how long the step runs: ten integral times, at least 0.2 s, at most 2 s."""
    return float(min(2.0, max(0.2, 10.0 * controller.kp / controller.ki)))


def _step(inputs: DesignInputs, pid: Any, pi: Any, method: str, reference: float) -> PIDStep:
    """Return the sampled loop's step of amplitude ``reference``, PID and PI."""
    from motorloop.discretisation import Discretisation
    from motorloop.loop import Loop, Sampling
    from motorloop.verify.loop_engine import simulate_loop
    from motorloop.verify.options import Reference, SimulationOptions

    impl = inputs.implementation
    t = impl.sample_period_s
    sampling = Sampling(t, Discretisation(method), round(impl.computation_s / t))
    plant = inputs.loop(pid).plant
    options = SimulationOptions(duration_s=step_duration_s(pi or pid), sample_time_s=t)
    runs = [
        simulate_loop(
            Loop(plant, k, sampling=sampling), options, reference=Reference.step(reference)
        )
        for k in ((pid,) if pi is None else (pid, pi))
    ]
    ours = runs[0]
    theirs = runs[1] if pi is not None else None
    empty = np.zeros(0)
    late = "one sample late" if sampling.computation_samples == 1 else "no sample late"
    return PIDStep(
        time_s=ours.time_s,
        reference_rad_s=reference,
        pid_y_rad_s=ours.output,
        pid_u_v=ours.control_v,
        pi_y_rad_s=empty if theirs is None else theirs.output,
        pi_u_v=empty if theirs is None else theirs.control_v,
        pid_overshoot_percent=float(ours.metrics.overshoot_percent),
        pid_settling_time_s=float(ours.metrics.settling_time_s),
        pi_overshoot_percent=math.nan
        if theirs is None
        else float(theirs.metrics.overshoot_percent),
        pi_settling_time_s=math.nan if theirs is None else float(theirs.metrics.settling_time_s),
        loop_text=f"T = {t * 1e3:g} ms, {_METHODS[method]}, {late}",
    )


def _comparison(design: Any) -> tuple[ComparisonRow, ...]:
    """Return the PI optimum beside the PID: the objective, the margins, the costs."""
    pi = design.comparison
    if pi is None:
        return ()
    over = design.gain_over_pi()
    ours, theirs = design.figures, pi.figures
    rows = [
        ComparisonRow(f"objective {design.objective.value}", "", over["pi_objective"],
                      over["pid_objective"], "objective"),
        ComparisonRow("crossover", "rad/s", theirs.crossover_rad_s, ours.crossover_rad_s,
                      "crossover_rad_s"),
        ComparisonRow("PM", "deg", theirs.phase_margin_deg, ours.phase_margin_deg,
                      "phase_margin_deg"),
        ComparisonRow("GM", "dB", theirs.gain_margin_db, ours.gain_margin_db, "gain_margin_db"),
        ComparisonRow("delay margin", "ms", 1e3 * theirs.delay_margin_s,
                      1e3 * ours.delay_margin_s, "delay_margin_ms"),
        ComparisonRow(f"|KG| beyond {design.barrier_rad_s:.4g} rad/s", "dB",
                      over["pi_hf_gain_db"], over["pid_hf_gain_db"], "hf_gain_db"),
        ComparisonRow("u peak, unit step", "V", over["pi_control_peak_v"],
                      over["pid_control_peak_v"], "control_peak_v"),
    ]  # fmt: skip
    return tuple(rows)


def pid_summary(inputs: DesignInputs, design: PIDDesign, reference_rad_s: float) -> PIDSummary:
    """Return the controller section's record of the PID ``design`` on ``inputs``."""
    from motorloop.discrete_pi import DiscretePIDGains, discretise

    k = design.controller
    t = inputs.implementation.sample_period_s
    method, note = _method(k.tf, k.kd, t)
    gains = discretise(k, t, method=method)
    if not isinstance(gains, DiscretePIDGains):  # the kernel gives a PID its PID gains
        raise TypeError(f"discretise gave {type(gains).__name__} for a PIDController")
    pi = design.comparison
    return PIDSummary(
        kp=k.kp,
        ki=k.ki,
        kd=k.kd,
        tf=k.tf,
        sample_period_s=t,
        method=method,
        c0=gains.pi.c0,
        c1=gains.pi.c1,
        ad=gains.ad,
        bd=gains.bd,
        objective=design.objective.value,
        binding=tuple(design.binding),
        pi_binding=() if pi is None else tuple(pi.binding),
        comparison=_comparison(design),
        kept_pi=design.method == "pi",
        pi_k1=math.nan if pi is None else pi.controller.k1,
        pi_z=math.nan if pi is None else pi.controller.z,
        method_note=note,
        pi_note=design.pi_note,
        status=design.status,
        judged_on=_judged_on(inputs),
        step=_step(inputs, k, None if pi is None else pi.controller, method, reference_rad_s),
    )
