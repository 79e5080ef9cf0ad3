"""Chapter 4's facts from this run: the 4.1 rationale, the 4.2 energy, the 4.6 lab sequence.

Each function reads the typed pipeline result (the design's inputs, whose loop plant
carries the implementation delay, the design, the verifier's report) and returns the
frozen facts of :mod:`motorloop.reports.discussion_facts`;
:func:`discussion` turns them, with the closed-loop and sweep records, into the paragraphs
of :mod:`motorloop.reports.discussion_design`. The closed forms use L ≈ k0 k1 e^(−sθ)/s,
the loop when z ≈ a cancels the plant pole (θ the loop plant's dead time: the
identified one plus the implementation delay).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from motorloop.app.project import Project
from motorloop.app.results import DesignInputs, PipelineResult, StageUnavailable
from motorloop.app.studies import MODEL_SATURATION_V, SIMULATION_DURATION_S
from motorloop.model import FirstOrderPlant
from motorloop.reports.content_time import DelayData, SweepCase, SweepData
from motorloop.reports.discussion_facts import (
    DelayCheck,
    DesignFacts,
    EnergyFacts,
    GainBound,
    LabSequenceFacts,
)
from motorloop.reports.prose import Paragraph

__all__ = [
    "gain_bounds",
    "design_facts",
    "energy_facts",
    "delay_check",
    "lab_sequence",
    "plant_sweep",
    "discussion",
]

#: How to reach the project's plant: open it (a context manager), then its sample step.
Bench = tuple[Callable[[Project], Any], Callable[[Any], Callable[[float], float]]]
#: Delays tried around the predicted threshold, as multiples of it (1 % steps).
_THRESHOLD_GRID = np.linspace(0.5, 1.5, 101)


def gain_bounds(
    plant: FirstOrderPlant, specs: Any, checks: Any, design_delay_s: float, z_rad_s: float
) -> tuple[GainBound, ...]:
    """Return the k1 bound of each checked spec for L ≈ k0 k1 e^(−sθ)/s.

    With that loop ωc = k0 k1 and arg L(jω) = −π/2 − ωθ, so: the PM spec gives
    k1 ≤ (π/2 − PM)/(θ k0); the delay spec k1 ≤ π/(2 k0 (τ + θ)); requisite iv
    (far above a and z, |L(jω)| ≈ kp k0 a/ω with kp = k1/z, exact for any z)
    k1 ≤ 10^(hf/20) h z/k0; the gain margin
    (ω180 = π/(2θ)) k1 ≤ π/(2 θ k0 10^(gm/20)). Without dead time (θ = 0) the PM and
    gain-margin specs set no bound (``inf``).

    Parameters
    ----------
    plant : FirstOrderPlant
        The identified plant (its ``delay_s`` is θ).
    specs : Specs
        The project's specs.
    checks : sequence of SpecCheck
        The verifier's worst cases; each gives a bound's relative slack.
    design_delay_s : float
        The delay the design must tolerate, the spec's plus the implementation's, s.
    z_rad_s : float
        The controller's zero, rad/s (requisite iv bounds kp = k1/z).
    """
    k0, theta = plant.k0, plant.delay_s
    limits = {
        "pm": (math.pi / 2 - math.radians(specs.pm_deg)) / (theta * k0) if theta else math.inf,
        "delay": math.pi / (2 * k0 * (design_delay_s + theta)),
        "hf": 10 ** (specs.hf_gain_db / 20) * specs.hf_factor * z_rad_s / k0,
        "gm": math.pi / (2 * theta * k0 * 10 ** (specs.gm_db / 20)) if theta else math.inf,
    }
    return tuple(
        GainBound(c.name, limits[c.name], c.worst_margin / max(abs(c.required), 1e-300))
        for c in checks
        if c.name in limits
    )


def design_facts(project: Project, result: PipelineResult) -> DesignFacts:
    """Return the facts of question 4.1 from the typed result: design, loop and verifier.

    The loop plant carries the implementation delay in its dead time θ, so the delay
    spec's bound uses the project's tolerated delay τ alone.
    """
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop

    done, verified = result.need_design("run"), result.verification
    if verified is None:
        raise StageUnavailable("the run stage needs the verification, which is missing")
    inputs, pi = done.inputs, done.controller
    plant, specs = inputs.loop_plant, project.specs
    loop = margins(RationalLoop.from_pi(pi, plant))
    gm = loop.gain_margin
    bounds = gain_bounds(plant, specs, verified.report.checks, specs.delay_s, pi.z)
    binding = min(bounds, key=lambda b: b.slack).spec if bounds else ""
    return DesignFacts(
        plant.k0,
        plant.a,
        pi.k1,
        pi.z,
        loop.gain_crossover_rad_s,
        loop.phase_margin_deg,
        20 * math.log10(gm) if math.isfinite(gm) else math.inf,
        implementation_delay_s=inputs.implementation.total_s,
        dead_time_s=plant.delay_s,
        required_delay_s=specs.delay_s,
        pm_required_deg=specs.pm_deg,
        hf_gain_db=specs.hf_gain_db,
        hf_factor=specs.hf_factor,
        bounds=bounds,
        binding=binding,
        nyquist_stable=bool(loop.stable),
    )


def energy_facts(
    plant: FirstOrderPlant, pi: Any, specs: Any, reference_rad_s: float
) -> EnergyFacts:
    """Return question 4.2's peak and transient energy, from the derivation's closed form."""
    from motorloop.derivation import compiled as c

    def energy(k1: float, z: float) -> float:
        unit = c.pi_step_energy(plant.k0, plant.a, k1, z, m=c.NUMPY)
        return float(reference_rad_s**2 * unit)

    kp = pi.k1 / pi.z
    return EnergyFacts(
        reference_rad_s,
        kp,
        kp * reference_rad_s,
        reference_rad_s / plant.k0,
        energy(pi.k1, pi.z),
        energy(2 * pi.k1, pi.z),
        energy(pi.k1, 2 * pi.z),
        kp_max=10 ** (specs.hf_gain_db / 20) * specs.hf_factor / plant.k0,
    )


def _options(
    duration_s: float = SIMULATION_DURATION_S, saturation_v: float = MODEL_SATURATION_V
) -> Any:
    from motorloop.verify.options import SimulationOptions

    # The run stage's model simulation: its length and limit (studies), at 1 ms steps.
    return SimulationOptions(duration_s=duration_s, sample_time_s=1e-3, saturation_v=saturation_v)


def delay_check(
    label: str,
    plant: FirstOrderPlant,
    pi: Any,
    delay_s: float,
    reference_rad_s: float,
    *,
    simulate: Callable[[Any, float], Any] | None = None,
) -> DelayCheck:
    """Return ``pi`` tried with ``delay_s`` added to the loop: margins and simulated step.

    ``plant`` is the loop plant (its dead time carries the implementation delay).
    ``simulate(pi, delay_s)`` is the run stage's model run (a ``LoopRecord``,
    :func:`~motorloop.app.studies.model_run`), so that the overshoot printed here is the
    one of the delay study's run at the same delay; without it the loop plant is
    simulated alone at 1 ms steps.
    """
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.options import Reference
    from motorloop.verify.rational import RationalLoop
    from motorloop.verify.simulation import settles, simulate_batch

    free = margins(RationalLoop.from_pi(pi, plant))
    delayed = margins(RationalLoop.from_pi(pi, plant, extra_delay_s=delay_s))
    if simulate is None:
        run = simulate_batch(
            plant.k0,
            plant.a,
            pi.k1,
            pi.z,
            _options(),
            delay_s=plant.delay_s + delay_s,
            reference=Reference.step(reference_rad_s),
        )
        settled, overshoot = bool(np.all(run.stable)), float(run.metrics.overshoot_percent)
    else:
        record = simulate(pi, delay_s)
        settled = bool(settles(record.time_s, record.output, record.reference, 0.02))
        overshoot = float(record.metrics.overshoot_percent)
    # The linear loop's verdict too: a saturated simulation of an unstable loop can
    # settle into a bounded limit cycle that the step metrics would read as stable.
    stable = settled and bool(delayed.stable)
    return DelayCheck(
        label,
        pi.k1,
        pi.z,
        free.gain_crossover_rad_s,
        free.phase_margin_deg,
        free.delay_margin_s,
        delayed.phase_margin_deg if delayed.stable else -abs(delayed.phase_margin_deg),
        overshoot if stable else math.nan,
        stable,
    )


#: The threshold search's simulation step, in units of 1/wc: its hold adds half a step
#: of delay, 1 % of a 1 rad margin (the rest of the gap is the 1 % grid).
_THRESHOLD_STEP_WC = 0.02
#: Its length, in units of 1/wc: the run is called unstable when its error's RMS over
#: the last quarter is not 5 % below the quarter before, so a loop within about 0.4 % of
#: a 1 rad margin (zeta ~ 0.002) still reads as decaying over 100/wc.
_THRESHOLD_SPAN_WC = 100.0


def _observed_threshold(plant: FirstOrderPlant, pi: Any, predicted_s: float) -> tuple[float, float]:
    """Return the smallest simulated delay that does not settle, and the grid's step, in s.

    The window spans 100/wc and the step is 0.02/wc (both from the loop's crossover,
    never a fixed 1 s), so the window's end moves the threshold by about 0.4 % of a 1 rad
    margin and the hold's half step (0.01/wc of delay) by about 1 %; the grid is 1 % of
    the prediction.
    """
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.options import SimulationOptions
    from motorloop.verify.rational import RationalLoop
    from motorloop.verify.simulation import simulate_batch

    wc = margins(RationalLoop.from_pi(pi, plant)).gain_crossover_rad_s
    if not (math.isfinite(wc) and wc > 0 and predicted_s > 0):
        return math.nan, math.nan
    step_s, duration = _THRESHOLD_STEP_WC / wc, _THRESHOLD_SPAN_WC / wc
    delays = predicted_s * _THRESHOLD_GRID
    # No saturation: past the threshold the oscillation grows instead of locking into
    # a limit cycle, so "does not settle" is unambiguous.
    options = SimulationOptions(duration_s=duration, sample_time_s=step_s, saturation_v=math.inf)
    run = simulate_batch(plant.k0, plant.a, pi.k1, pi.z, options, delay_s=plant.delay_s + delays)
    unstable = ~np.asarray(run.stable, dtype=bool)
    grid = float(delays[1] - delays[0])
    return (float(delays[np.argmax(unstable)]) if unstable.any() else math.nan), grid


def _robust(inputs: DesignInputs) -> tuple[Any, str]:
    """Return the robust-semantics design on the design stage's own inputs (or the reason)."""
    from motorloop.errors import MotorloopError
    from motorloop.optimize.box import design_box
    from motorloop.optimize.design import design_pi
    from motorloop.specs import Semantics

    robust = replace(inputs.specs, semantics=Semantics.ROBUST)
    plant_box = inputs.plant_box()
    try:
        if plant_box is not None:
            return design_box(plant_box, robust, safety=inputs.safety).controller, ""
        return design_pi(inputs.loop_plant, robust, safety=inputs.safety).controller, ""
    except MotorloopError as err:
        return None, str(err).split(";")[0]


def lab_sequence(
    project: Project,
    result: PipelineResult,
    delay: DelayData | None,
    design: Callable[[DesignInputs], Any] | None = None,
) -> LabSequenceFacts:
    """Return question 4.6 in the lab's order, each design tried at the required delay.

    Parameters
    ----------
    project : Project
        The project (its specs' ``delay_s`` is the delay tried, its reference the step).
    result : PipelineResult
        The typed result: the design's inputs (loop plant with the implementation
        delay, box, safety) and the chosen design.
    delay : DelayData or None
        The delay study with the trade-off curve, if it ran.
    design : callable, optional
        The design stage's function (``DesignInputs`` -> design), for the design damped
        at the delay; without it there is none.
    """
    from motorloop.optimize.design import design_pi

    done = result.need_design("run")
    inputs = done.inputs
    plant, tau = inputs.loop_plant, project.specs.delay_s
    r = project.experiments.reference_rad_s
    from motorloop.app.studies import LoopSetting, model_run

    simulate: Callable[[Any, float], Any] | None = None
    if result.studies is not None:
        setting: LoopSetting = result.studies.setting

        def in_setting(pi: Any, delay_s: float) -> Any:
            return model_run(inputs.nominal, pi, setting, delay_s)

        simulate = in_setting

    def check(label: str, pi: Any) -> DelayCheck:
        return delay_check(label, plant, pi, tau, r, simulate=simulate)

    # The lab's first try: no delay in mind at all (neither the plant's nor the loop's).
    naive_pi = design_pi(
        replace(plant, delay_s=0.0), replace(project.specs, delay_s=0.0), safety=inputs.safety
    ).controller
    naive = check("design with no delay in mind", naive_pi)
    observed, step = _observed_threshold(plant, naive_pi, naive.delay_margin_s)
    retuned = check("this report's design", done.controller)
    robust_pi, reason = _robust(inputs)
    robust = None if robust_pi is None else check("robust semantics", robust_pi)
    on_curve = math.nan
    if delay is not None and delay.tradeoff_delay_s.size:
        on_curve = float(np.interp(tau, delay.tradeoff_delay_s, delay.tradeoff_crossover_rad_s))
    from motorloop.app.studies import DAMPING_PM_DEG, damped_design

    damped_pi = None if design is None else damped_design(inputs, design, tau, done.controller)
    damped = None if damped_pi is None else check("damped at the delay", damped_pi)
    return LabSequenceFacts(
        tau,
        naive,
        observed,
        step,
        retuned,
        robust,
        reason,
        on_curve,
        damping_pm_deg=DAMPING_PM_DEG,
        damped=damped,
        damped_span=_span(delay),
        pid_report=project.controller == "pid",
    )


def _span(delay: DelayData | None) -> tuple[float, float, float, float]:
    """Return the damped curve's ends: (delay, crossover) first and last, or nans."""
    if delay is None or delay.damped_delay_s.size < 2:
        return (math.nan,) * 4
    d, w = delay.damped_delay_s, delay.damped_crossover_rad_s
    return float(d[0]), float(w[0]), float(d[-1]), float(w[-1])


def _plant_case(project: Project, model: SweepCase, bench: Bench) -> SweepCase:
    """Run the controller of one model row on the project's plant (delay-free step)."""
    from motorloop.controller import PIController
    from motorloop.verify.compare import run_loop
    from motorloop.verify.metrics import step_metrics
    from motorloop.verify.options import Reference, SimulationOptions

    pi = PIController(model.k1, model.z)
    open_plant, sampled = bench
    with open_plant(project) as adapter:
        options = SimulationOptions(
            duration_s=float(model.t_s[-1]) if model.t_s.size else 1.0,
            sample_time_s=adapter.info.tick_s,
            saturation_v=adapter.info.voltage_limit_v,
        )
        reference = Reference.step(project.experiments.reference_rad_s)
        run = run_loop(sampled(adapter), pi, options, reference=reference)
        limit = adapter.info.voltage_limit_v
    m = step_metrics(run.time_s, run.output, control=run.control_v)
    u = np.asarray(run.control_v, dtype=float)
    return replace(
        model,
        overshoot_percent=float(m.overshoot_percent),
        peak_time_s=float(m.peak_time_s),
        u_max_v=float(np.max(u)),
        u_min_v=float(np.min(u)),
        u_energy_v2_s=float(m.u_energy),
        source="plant",
        t_s=run.time_s,
        y_rad_s=run.output,
        u_v=u,
        u_final_v=float(m.u_final),
        u_transient_energy_v2_s=float(m.u_transient_energy),
        saturated=bool(np.max(np.abs(u)) >= (1 - 1e-9) * limit),
        settling_time_s=float(m.settling_time_s),
    )


def plant_sweep(project: Project, study: SweepData, bench: Bench) -> SweepData:
    """Return the sweep with each model row followed by the same controller on the plant.

    Guide question 4.5 asks for y and y_sim: on a ``sim://`` bench every controller of the
    sweep also runs through the plant adapter, as the closed-loop runs of 4.4 do.
    ``bench`` is (open the project's plant as a context manager, make its one-sample
    step function), the pipeline's own two helpers.
    """

    def both(cases: tuple[SweepCase, ...]) -> tuple[SweepCase, ...]:
        return tuple(c for model in cases for c in (model, _plant_case(project, model, bench)))

    return replace(study, k1_cases=both(study.k1_cases), z_cases=both(study.z_cases))


def _design_row(study: SweepData | None, pi: Any) -> SweepCase | None:
    """Return the sweep's model row of the design itself, or None."""
    rows = [] if study is None else [*study.k1_cases, *study.z_cases]
    return next((c for c in rows if c.source == "model" and (c.k1, c.z) == (pi.k1, pi.z)), None)


def discussion(
    project: Project,
    result: PipelineResult,
    fields: Mapping[str, Any],
    design: Callable[[DesignInputs], Any] | None = None,
) -> dict[str, tuple[Paragraph, ...]]:
    """Return chapter 4's paragraphs, keyed by outline key, from this run's facts.

    ``fields`` are the run stage's report fields (``closed_loop``, ``sweep``, ``delay``);
    ``design`` the design stage's function (see :func:`lab_sequence`).
    """
    if result.design is None or result.verification is None:
        return {}
    if result.design.pid is not None:
        return _with_pid(project, result, _pi_discussion(project, result, fields, design))
    return _pi_discussion(project, result, fields, design)


def _with_pid(
    project: Project, result: PipelineResult, chapter: dict[str, tuple[Paragraph, ...]]
) -> dict[str, tuple[Paragraph, ...]]:
    """Return chapter 4 with the PID's 4.1 note and conclusion (the PI's studies kept)."""
    from motorloop.app.pid_report import pid_summary
    from motorloop.reports.discussion_pid import pid_chapter
    from motorloop.reports.layout import spec_verdict

    done, verified = result.need_design("run"), result.verification
    if done.pid is None:  # a PI report: chapter 4 as it is
        return chapter
    summary = pid_summary(done.inputs, done.pid, project.experiments.reference_rad_s)
    rows = () if verified is None else verified.rows
    return pid_chapter(chapter, summary, spec_verdict(rows))


def _pi_discussion(
    project: Project, result: PipelineResult, fields: Any, design: Any
) -> dict[str, tuple[Paragraph, ...]]:
    """Return chapter 4's paragraphs of the lab's PI (:func:`discussion`'s)."""
    assert result.design is not None and result.verification is not None  # noqa: S101 - discussion's
    from motorloop.errors import MotorloopError
    from motorloop.reports import discussion_design as text
    from motorloop.reports import discussion_runs as runs

    if result.design.inputs.full is not None:
        first = replace(result.design, inputs=result.design.inputs.first_order(), pid=None)
        chapter = discussion(project, replace(result, design=first), fields, design)
        return full_discussion(result, chapter)
    inputs, pi = result.design.inputs, result.design.controller
    from motorloop.app import explain

    facts = design_facts(project, result)
    energy = energy_facts(inputs.loop_plant, pi, project.specs, project.experiments.reference_rad_s)
    closed, study = fields.get("closed_loop"), fields.get("sweep")
    choice = explain.design_choice(result)
    row = _design_row(study, pi)
    out = {
        "loop_bode": text.rationale(facts, choice),
        "nyquist": text.stability(facts),
        "4.2": text.energy(energy, simulated=row),
        "closed_loop": runs.closed_loop(closed, explain.plant_gain_facts(result, closed)),
        "sweep": runs.sweep(study, facts.a) if study is not None else (),
    }
    try:
        sequence = lab_sequence(project, result, fields.get("delay"), design)
    except MotorloopError:
        # The delay-free redesign may be infeasible on some plant: 4.6's text is then
        # left out, never the rest of the chapter.
        return {k: v for k, v in out.items() if v}
    out["delay"] = text.lab_sequence(sequence)
    free = row.overshoot_percent if row is not None else math.nan
    r = sequence.retuned
    origin = explain.overshoot_facts(
        result, overshoot_free_percent=free, overshoot_at_delay_percent=r.overshoot_at_delay_percent
    )
    out["loop_bode"] = (*out["loop_bode"], text.overshoot_origin(origin))
    out["conclusion"] = text.conclusion(facts, sequence, closed, choice)
    return {k: v for k, v in out.items() if v}


def full_discussion(
    result: PipelineResult, out: dict[str, tuple[Paragraph, ...]]
) -> dict[str, tuple[Paragraph, ...]]:
    """Return chapter 4's paragraphs for a design on the full model (issue 23).

    4.1's rationale, Nyquist sentence and the conclusion are the second-order loop's
    (:mod:`motorloop.reports.discussion_full`); the first-order ones in ``out`` would be
    false for it. 4.2 to 4.6 stay the first-order model's, said so once.
    """
    from motorloop.app.full_model import full_design_facts
    from motorloop.reports import discussion_full as full

    done, verified = result.need_design("run"), result.verification
    if verified is None or verified.first_order is None:
        return out
    f = full_design_facts(done.inputs, done.design, verified.report, verified.first_order)
    fixed = {k: v for k, v in out.items() if k not in ("loop_bode", "nyquist", "conclusion")}
    return {
        **fixed,
        "loop_bode": full.full_rationale(f) + full.full_scope(f),
        "nyquist": full.full_stability(f),
        "delay": full.full_delay_note(f) + out.get("delay", ()),
        "conclusion": full.full_conclusion(f),
    }
