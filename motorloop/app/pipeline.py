"""The pipeline's stages: experiment and identify, design, verify, run.

Each stage calls the package that owns the work (``plant``, ``identify``, ``optimize``,
``verify``) through this layer's helpers (:mod:`.identification`, :mod:`.compliance`,
:mod:`.studies`) and adapts their frozen results into the report's input model. Objects
later stages need travel in the typed :class:`~motorloop.app.results.PipelineResult`:
the identified model and its uncertainty set, the design with its
:class:`~motorloop.app.results.DesignInputs`, the verification.

The loop carries the sampled controller's implementation delay (ZOH T/2 plus one
sample of computation, :class:`~motorloop.loopdelay.ImplementationDelay`) beside the
plant's dead time, everywhere: design, verification, figures, the trade-off.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from motorloop.app import compliance, identification, studies, uncertainty
from motorloop.app.datachecks import data_warnings, operating_point, range_warning
from motorloop.app.pid_report import pid_summary
from motorloop.app.project import Project
from motorloop.app.results import (
    DesignInputs,
    DesignOutcome,
    IdentifiedModel,
    PipelineResult,
    StageOutput,
    StageUnavailable,
    StudyOutcome,
    VerificationOutcome,
)
from motorloop.app.stages import Stage, derive_stage
from motorloop.defaults import DEFAULT_QUESTION, design_question
from motorloop.loopdelay import ImplementationDelay
from motorloop.reports.content import ControllerSummary

if TYPE_CHECKING:
    from motorloop.optimize.pid_result import PIDDesign

__all__ = [
    "DESIGN_SAFETY",
    "design_inputs",
    "design_for",
    "implementation_delay",
    "pipeline_stages",
    "identify_stage",
    "design_stage",
    "verify_stage",
    "run_stage",
]

#: The shared default (docs/conventions.md, "The design question"), named here for callers.
DESIGN_SAFETY = DEFAULT_QUESTION.safety

#: Kept for :mod:`tests.plant.test_limits`: the bench a project's experiments run on.
_open = identification.open_bench


def implementation_delay(project: Project) -> ImplementationDelay:
    """Return the project's implementation delay: ZOH T/2 + one sample at its period."""
    return design_question(sample_period_s=project.experiments.sample_period_s).implementation


def implementation_delay_s(project: Project) -> float:
    """Return the implementation delay's total in s (1.5 T)."""
    return implementation_delay(project).total_s


def _identify(project: Project, result: PipelineResult) -> StageOutput:
    from motorloop.identify.joint import fit_joint
    from motorloop.reports.adapters import plant_bode_data, step_fit_data, table1_rows

    simulated = project.motor is not None and project.plant_url.startswith("sim://")
    if project.motor is not None and not simulated:
        raise StageUnavailable(
            f"experiments on {project.plant_url} are not run by `motorloop report`; record "
            "them with `motorloop experiment` and point [data] at the logs"
        )
    if simulated:
        step, freq, logs = identification.fits_from_logs(project)
    else:
        (step, freq), logs = identification.fits_from_data(project), {}
    original = step
    if step is not None:
        # Refit the step as its comparison recommends; with a frequency response too,
        # the joint fit then fits the dead time from both (the step's and the phase).
        step = identification.refit_recommended(step)
    refitted = step is not original
    fits = [("step", step), ("frequency", freq)]
    if step is not None and freq is not None:
        fits.append(("joint", fit_joint(step, freq)))
    fits = [(label, fit) for label, fit in fits if fit is not None]
    if not fits:
        raise StageUnavailable("the project has neither a step log nor two sine logs")
    label, chosen = fits[-1]
    model = IdentifiedModel(
        chosen.plant,
        label,
        tuple(fits),
        identification.uncertainty_set(fits),
        frequency_data=None if freq is None else freq.data,
        logs=logs,
    )
    out: dict[str, Any] = {
        "identification": tuple(
            identification.identification(lb, f, recommended=refitted and lb == "step")
            for lb, f in fits
        ),
    }
    if step is not None:
        out["step_fit"] = step_fit_data(step)
    out["warnings"] = data_warnings(project, studies.model_saturation_v(project))
    point = None if step is None or simulated else operating_point(step)
    if freq is None:
        why = (
            "No sine data: add [[data.sine]] tables to motorloop.toml for 3.4 and 3.5"
            if len(project.sine_data) == 0
            else "One sine log only: add at least one more [[data.sine]] table for 3.4 and 3.5"
        )
        out["absent"] = {"table1": why, "plant_bode": why}
    else:
        rows = table1_rows(freq)
        out["table1"] = rows
        out["plant_bode"] = plant_bode_data(chosen.plant, rows)
    from motorloop.app.facts_model import identify_facts
    from motorloop.reports.discussion_model import identify_discussion

    opener = (lambda: identification.open_bench(project)) if simulated else None
    facts = identify_facts(project, dict(fits), label, open_plant=opener)
    from motorloop.app.full_model import full_model_for

    full = full_model_for(project, replace(model, facts=facts))
    facts = replace(facts, designed_on="" if full is None else full.name)
    out["discussion"] = identify_discussion(facts)
    if point is not None:
        from motorloop.reports.discussion_model import operating_point_paragraph

        intro = out["discussion"].get("intro", ())
        out["discussion"]["intro"] = (*intro, operating_point_paragraph(point))
    model = replace(model, facts=facts, operating_point=point)
    return StageOutput(out, replace(result, model=model))


def design_inputs(project: Project, model: IdentifiedModel) -> DesignInputs:
    """Return what the design (and every study beside it) is computed from.

    The full model is set when the first order does not stand in for the plant (the
    motor's first-order check fails, or the step log's comparison recommends a second
    order, :func:`~motorloop.app.full_model.full_model_for`): the design is then on it.
    """
    from motorloop.app.full_model import full_model_for

    return DesignInputs(
        model.plant,
        project.specs,
        implementation_delay(project),
        DESIGN_SAFETY,
        model.box,
        full=full_model_for(project, model),
    )


def design_for(inputs: DesignInputs) -> Any:
    """Design for ``inputs``: over the box when there is one, on the loop plant.

    The loop plant carries the implementation delay as dead time, so every margin the
    design meets is a margin of the loop with it; ``specs.delay_s`` is the extra delay
    tolerated beyond. Ms and disk-margin bounds need the frequency-grid synthesis.
    With a full model (:attr:`DesignInputs.full`) the design is on it, by the path of
    ``motorloop design --model FILE`` for a second-order model, nominally.
    """
    from motorloop.optimize.box import design_box
    from motorloop.optimize.design import design_pi

    if inputs.full is not None:
        from motorloop.app.full_model import design_on_full

        return design_on_full(inputs)
    specs, plant_box = inputs.specs, inputs.plant_box()
    if specs.ms_max is not None or specs.disk_margin_min is not None:
        from motorloop.optimize.loop_design import design_continuous

        return design_continuous(inputs.loop_plant, specs, box=plant_box)
    if plant_box is not None:
        return design_box(plant_box, specs, safety=inputs.safety)
    return design_pi(inputs.loop_plant, specs, safety=inputs.safety)


def _design(project: Project, result: PipelineResult) -> StageOutput:
    from motorloop.loop import PlantKind
    from motorloop.reports.adapters import loop_bode_data, nyquist_data
    from motorloop.verify.margin_engine import HeadlineMargins, margins
    from motorloop.verify.rational import RationalLoop

    inputs = design_inputs(project, result.need_model("design"))
    design = design_for(inputs)
    pid = _pid_for(project, inputs)
    impl = inputs.implementation
    # A project asking for a PID: its figures, the design the report recommends.
    controller = design.controller if pid is None else pid.controller
    plant: PlantKind = inputs.loop_plant
    out: dict[str, Any] = {}
    delay: float | None = None
    if inputs.full is None and pid is None:
        # The plots carry the independent verifier's margins, not the optimiser's own: of
        # the loop with its implementation delay, and of K G without it, both reproducible.
        pi = design.controller
        checked: HeadlineMargins = margins(RationalLoop.from_pi(pi, inputs.loop_plant))
        free: HeadlineMargins = margins(RationalLoop.from_pi(pi, inputs.nominal))
    else:
        from motorloop.verify.loop_engine import loop_margins

        loop = inputs.loop(controller)
        checked = loop_margins(loop)
        free = loop_margins(replace(loop, implementation=None))
    if inputs.full is not None:
        from motorloop.app.full_model import design_model

        plant, delay = inputs.full.plant, loop.delay_s
        out["design_model"] = design_model(inputs.full)
        from motorloop.reports.discussion_full import full_derivation_note

        note = full_derivation_note(
            inputs.full.name,
            free.phase_margin_deg,
            _db(free.gain_margin),
            zeta=inputs.full.natural[1],
        )
        out["discussion"] = {"4.1": note}
    out |= {
        "loop_bode": loop_bode_data(
            plant,
            controller,
            project.specs,
            loop_delay_s=delay,
            crossover_rad_s=checked.gain_crossover_rad_s,
            phase_margin_deg=checked.phase_margin_deg,
            gain_margin_db=_db(checked.gain_margin),
            phase_crossover_rad_s=checked.phase_crossover_rad_s,
            implementation_delay_s=impl.total_s,
            implementation_text=impl.describe(),
            delay_free_phase_margin_deg=free.phase_margin_deg,
            delay_free_gain_margin_db=_db(free.gain_margin),
        ),
        "nyquist": nyquist_data(
            plant, controller, phase_margin_deg=checked.phase_margin_deg, loop_delay_s=delay
        ),
        "controller": ControllerSummary(
            design.controller.k1, design.controller.z, inputs.implementation.sample_period_s
        )
        if pid is None
        else pid_summary(inputs, pid, project.experiments.reference_rad_s),
    }
    if pid is not None:
        from motorloop.reports.discussion_pid import pid_discussion

        paragraphs = pid_discussion(out["controller"], project.specs)
        out["discussion"] = {**out.get("discussion", {}), "controller": paragraphs}
    return StageOutput(out, replace(result, design=DesignOutcome(inputs, design, pid)))


def _pid_for(project: Project, inputs: DesignInputs) -> PIDDesign | None:
    """Return the PID design when the project asks for one (``[design] controller``), else None."""
    if project.controller != "pid":
        return None
    from motorloop.app.pid_report import design_pid_for

    return design_pid_for(inputs)


def _db(gain: float) -> float:
    return 20 * math.log10(gain) if math.isfinite(gain) else math.inf


def _verify(project: Project, result: PipelineResult) -> StageOutput:
    from motorloop.verify.verification import verify_design

    model, done = result.need_model("verify"), result.need_design("verify")
    inputs = done.inputs
    if done.pid is not None:
        return _verify_pid(model, done, result)
    if inputs.full is not None:
        return _verify_full(model, done, result)
    report = verify_design(
        inputs.loop_plant, done.controller, inputs.specs, box=inputs.verify_box()
    )
    rows = compliance.compliance_rows(
        inputs, done.controller, report, model.frequency_data, _not_designed_on(model, inputs)
    )
    out: dict[str, Any] = {"compliance": rows}
    corners = uncertainty.uncertainty_data(inputs, done.controller, report)
    if corners is not None:
        out["uncertainty"] = corners
        out["discussion"] = {"compliance": uncertainty.uncertainty_paragraphs(corners)}
    verified = VerificationOutcome(report, rows)
    return StageOutput(out, replace(result, verification=verified))


def _verify_full(
    model: IdentifiedModel, done: DesignOutcome, result: PipelineResult
) -> StageOutput:
    """Verify a design on the full model there, beside the first-order design not used."""
    from motorloop.app import full_model

    inputs = done.inputs
    rows, verification = full_model.full_rows(inputs, done.controller)
    alternative = full_model.first_order_on_full(inputs, design_for)
    rows += full_model.first_order_rows(inputs, alternative)
    if model.frequency_data is not None:
        rows += tuple(compliance.measured_rows(model.frequency_data, done.controller, inputs))
    from motorloop.reports.discussion_full import full_compliance
    from motorloop.reports.prose import para

    facts = full_model.full_design_facts(inputs, done.design, verification, alternative)
    # The first-order design beside is over the box: identify's warning still applies to it.
    built = "The first-order design shown for comparison is designed over the box built from them."
    widened = [] if inputs.box is None else inputs.box.widened
    notes = tuple(para(uncertainty.widened_sentence(w, built)) for w in widened)
    out: dict[str, Any] = {
        "compliance": rows,
        "discussion": {"compliance": (*full_compliance(facts), *notes)},
    }
    verified = VerificationOutcome(verification, rows, first_order=alternative)
    return StageOutput(out, replace(result, verification=verified))


def _verify_pid(model: IdentifiedModel, done: DesignOutcome, result: PipelineResult) -> StageOutput:
    """Verify the PID the project asked for: every spec by the Loop engine, over the box."""
    from motorloop.app.pid_report import pid_rows

    inputs, pid = done.inputs, done.recommended
    rows, verification = pid_rows(inputs, pid)
    verified = VerificationOutcome(verification, rows)
    return StageOutput({"compliance": rows}, replace(result, verification=verified))


def _not_designed_on(model: IdentifiedModel, inputs: DesignInputs) -> Any:
    """Return (name, plant) of the comparison's recommended model if the design is not on it.

    A recommended first order with dead time is designed on (the step is refitted with
    it, :func:`~motorloop.app.identification.refit_recommended`), and so is a second order
    (:mod:`motorloop.app.full_model`; this stage is then :func:`_verify_full`). A second
    order the design is not on (a project whose motor passes its first-order check), or a
    dead time the design's model lacks, is verified on instead.
    """
    from motorloop.errors import MotorloopError
    from motorloop.model import SecondOrderPlant
    from motorloop.reports.discussion_model import MODEL_NAMES

    comparison = getattr(model.facts, "adequacy", None)
    if comparison is None or comparison.recommended == "first-order":
        return None
    try:
        plant = comparison.recommended_plant()
    except MotorloopError:  # e.g. a negative gain: not a plant to judge on
        return None
    designed_on = not isinstance(plant, SecondOrderPlant) and inputs.nominal.delay_s > 0
    return None if designed_on else (MODEL_NAMES[comparison.recommended], plant)


def _run(project: Project, result: PipelineResult) -> StageOutput:
    done, model = result.need_design("run"), result.need_model("run")
    # 4.3 to 4.6 compute on the identified first-order model (its closed forms and
    # redesigns), also for a design on the full model; the text says so.
    inputs, pi = done.inputs.first_order(), done.controller
    setting = studies.loop_setting(project, inputs, model.operating_point)
    setting = replace(setting, duration_s=studies.run_duration_s(inputs, pi))
    delays = studies.study_delays(inputs, pi, project)
    models = studies.model_runs(inputs, pi, setting, delays)
    out: dict[str, Any] = {}
    if project.motor is not None and project.plant_url.startswith("sim://"):
        out["closed_loop"] = studies.closed_loop_runs(project, pi, setting, models)
    else:
        out["absent"] = {
            "closed_loop": "No closed-loop log of the motor: 4.4 compares nothing with the "
            "bench; chapter 4 simulates the identified model, not the motor"
        }
    out["sweep"] = studies.sweep_data(project, inputs, pi, setting)
    required = (*studies.tradeoff_grid(project.specs.delay_s),)
    designs = studies.tradeoff_designs(inputs, design_for, required)
    tradeoff = studies.tradeoff_curve(inputs, design_for, required, designs)
    damped = studies.damped_curve(inputs, design_for, designs)
    out["delay"] = studies.delay_data(inputs, pi, models, delays, tradeoff, damped)
    from motorloop.app.lab_sequence import discussion, plant_sweep

    if "closed_loop" in out:
        bench = (identification.open_bench, studies.sampled_adapter)
        out["sweep"] = plant_sweep(project, out["sweep"], bench)
    if model.operating_point is not None:
        leaving = range_warning(model.operating_point, _runs_of(pi, models, out["sweep"]))
        out["warnings"] = () if leaving is None else (leaving,)
    result = replace(
        result, studies=StudyOutcome(setting, out["sweep"], out.get("closed_loop", ()))
    )
    out["discussion"] = discussion(project, result, out, design_for)
    return StageOutput(out, result)


def _runs_of(pi: Any, models: Any, sweep: Any) -> list[tuple[str, Any, Any]]:
    """Return (label, speed, input) of every model run of chapter 4 (4.3, 4.5, 4.6)."""
    runs = [(f"the {d * 1e3:g} ms delay run", r.output, r.control_v) for d, r in models.items()]
    for case in (*sweep.k1_cases, *sweep.z_cases):
        if case.source != "model":
            continue
        factor = f"k1 × {case.k1 / pi.k1:.3g}" if case.z == pi.z else f"z × {case.z / pi.z:.3g}"
        runs.append((f"the 4.5 run with {factor}", case.y_rad_s, case.u_v))
    return runs


#: Experiments (on a sim:// plant) or data files, then the three fits (3.3-3.5).
identify_stage = Stage(
    "identify", ("step_fit", "table1", "plant_bode", "identification", "warnings"), _identify
)
#: CasADi synthesis of k1 and z against the project's specs (4.1).
design_stage = Stage("design", ("loop_bode", "nyquist", "controller", "design_model"), _design)
#: The independent verifier over the identified confidence box (4.1, 4.3).
verify_stage = Stage("verify", ("compliance", "uncertainty"), _verify)
#: Closed loops through the plant adapter against the model, sweeps and delays (4.4-4.6).
run_stage = Stage("run", ("closed_loop", "sweep", "delay", "warnings"), _run)


def pipeline_stages() -> tuple[Stage, ...]:
    """Return every stage of the lab, in the guide's order."""
    return (derive_stage, identify_stage, design_stage, verify_stage, run_stage)
