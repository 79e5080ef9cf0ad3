"""The run's saved files and the appendix of commands that reproduce the report from them.

After the other stages, :data:`appendix_stage` gathers what the report was computed
from and returns it as the report's :class:`~motorloop.reports.reproduce.Appendix`:

- ``data/``: the logs (the experiments of a ``sim://`` run, or copies of the project's
  data files, each sine with a sidecar stating the frequency the project gives);
- ``model.json``: the identified model in the format ``motorloop identify -o`` writes,
  with the uncertainty set and the implementation delay the design and verification
  used (:func:`motorloop.app.files.model_file_document`), its logs named by their
  saved paths;
- ``design.json``: the design in the format ``motorloop design -o`` writes;
- ``design.m``: the loop rebuilt for MATLAB or Octave with the plant's dead time and
  the implementation delay;
- the ``motorloop`` commands (:func:`~motorloop.reports.reproduce.appendix_commands`)
  that recompute every table and figure from them, written as ``reproduce.sh``.

The pipeline's results are read in one place, :func:`run_facts`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from motorloop.app.project import Project
from motorloop.app.results import DesignOutcome, IdentifiedModel, PipelineResult, StageUnavailable
from motorloop.app.stages import Stage
from motorloop.model import MotorParameters
from motorloop.reports.reproduce import Appendix, LogFile, ReproInputs, appendix_commands, number

__all__ = ["RunFacts", "run_facts", "saved_files", "appendix_stage", "MODEL_FILE", "DESIGN_FILE"]

MODEL_FILE = "model.json"
DESIGN_FILE = "design.json"
#: The margins of the loop design.m rebuilds, named as ``motorloop margins --json`` names them.
LOOP_MARGINS = (
    "phase_margin_deg",
    "gain_crossover_rad_s",
    "gain_margin_db",
    "phase_crossover_rad_s",
    "delay_margin_s",
)
#: Where the logs go in the output folder.
DATA_FOLDER = "data"


@dataclass(frozen=True, slots=True)
class RunFacts:
    """What the earlier stages computed that the saved files hold."""

    result: PipelineResult
    """The pipeline's typed result (the model and design files are written from it)."""
    model: IdentifiedModel
    """The identification: every fit, the chosen model, the uncertainty set, the logs."""
    done: DesignOutcome
    """The design and its inputs (specs, safety, implementation delay)."""
    sweep: Any = None
    """The k1/z study (:class:`~motorloop.reports.content_time.SweepData`), if it ran."""
    setting: Any = None
    """The run stage's :class:`~motorloop.app.studies.LoopSetting`, if it ran."""
    measured_design: bool = False
    """Whether the verification holds a design on the measured points alone."""
    closed_loop: tuple[Any, ...] = ()
    """4.4's closed-loop bench runs (``ClosedLoopRun``), if the run stage had a bench."""


def run_facts(result: PipelineResult) -> RunFacts:
    """Return the facts this module needs from the pipeline's result (the one reader).

    Raises
    ------
    StageUnavailable
        If the identification or the design did not run.
    """
    model, done = result.need_model("appendix"), result.need_design("appendix")
    rows = result.verification.rows if result.verification is not None else ()
    studies = result.studies
    return RunFacts(
        result=result,
        model=model,
        done=done,
        sweep=None if studies is None else studies.sweep,
        setting=None if studies is None else studies.setting,
        measured_design=any(row.spec.startswith("k1 of the data-driven design") for row in rows),
        closed_loop=() if studies is None else tuple(studies.closed_loop),
    )


def _json(doc: Any) -> bytes:
    from motorloop.serialize import jsonable

    return (json.dumps(jsonable(doc), indent=2, allow_nan=False) + "\n").encode()


def _flags(data: Any) -> tuple[str, ...]:
    """Return the CLI's column and unit flags for a project data file (1-based, as given)."""
    flags: list[str] = []
    # The project's channel -> the identify command's flag (its speed column is --speed).
    for name, flag in (("time", "time"), ("input", "input"), ("output", "speed")):
        column, unit = getattr(data.channels, name), getattr(data.units, name)
        flags += [f"--{flag}", column] if column is not None else []
        flags += [f"--{flag}-unit", unit] if unit is not None else []
    if data.units.counts_per_rev is not None:
        flags += ["--counts-per-rev", number(data.units.counts_per_rev)]
    return tuple(flags)


def _data_logs(project: Project) -> tuple[dict[str, bytes], LogFile | None, tuple[LogFile, ...]]:
    files: dict[str, bytes] = {}
    step = None
    if project.step_data is not None:
        path = f"{DATA_FOLDER}/{project.step_data.path.name}"
        files[path] = project.step_data.path.read_bytes()
        step = LogFile(path, _flags(project.step_data))
    sines = []
    for d in project.sine_data:
        path = f"{DATA_FOLDER}/{d.path.name}"
        files[path] = d.path.read_bytes()
        meta = {"kind": "ExperimentLog", "frequency_rad_s": d.frequency_rad_s}
        files[f"{path}.meta.json"] = _json(meta)
        sines.append(LogFile(path, _flags(d)))
    return files, step, tuple(sines)


def _sim_logs(facts: RunFacts) -> tuple[dict[str, bytes], LogFile | None, tuple[LogFile, ...]]:
    logs = facts.model.logs
    files = {f"{DATA_FOLDER}/{name}": body for name, body in logs.items()}
    step = LogFile(f"{DATA_FOLDER}/step.csv") if "step.csv" in logs else None
    sweep = (LogFile(f"{DATA_FOLDER}/sweep.csv"),) if "sweep.csv" in logs else ()
    return files, step, sweep


def _design_flags(facts: RunFacts) -> tuple[str, ...]:
    """Return ``motorloop design``'s spec flags of the run (the design's own inputs)."""
    inputs = facts.done.inputs
    specs = inputs.specs
    flags = [
        "--pm", number(specs.pm_deg),
        "--gm", number(specs.gm_db),
        "--hf-db", number(specs.hf_gain_db),
        "--hf-factor", number(specs.hf_factor),
        "--tolerated-delay", number(specs.delay_s),
        "--semantics", str(specs.semantics.value),
        "--safety", number(inputs.safety),
    ]  # fmt: skip
    return tuple(flags)


#: The saved file of the motor's constants, for a design on the full motor model.
MOTOR_FILE = "motor.json"


def _full_model_file(facts: RunFacts, files: dict[str, bytes]) -> tuple[str, tuple[str, ...]]:
    """Return the saved file of the model designed on ("" for the first order) and its flags.

    The full motor model is saved as ``motor.json`` (its constants, as ``design --model``
    reads them; the implementation delay then goes in a flag of the design); a
    recommended second order is in ``model.json``'s comparison
    (:func:`~motorloop.app.files.model_file_document`).
    """
    full = facts.done.inputs.full
    if full is None:
        return "", ()
    motor = full.plant
    if not isinstance(motor, MotorParameters):
        return MODEL_FILE, ()
    constants = {symbol: getattr(motor, name) for symbol, name in motor.SYMBOLS.items()}
    files[MOTOR_FILE] = _json(constants)
    impl = facts.done.inputs.implementation.total_s
    return MOTOR_FILE, ("--implementation-delay", number(impl))


def _sweep_rows(facts: RunFacts) -> tuple[tuple[str, float, float], ...]:
    """Return the distinct controllers of the k1/z study, each with the row it is."""
    if facts.sweep is None:
        return ()
    k = facts.done.controller
    rows: dict[tuple[float, float], str] = {}
    groups = (("gain", facts.sweep.k1_cases, k.k1), ("zero", facts.sweep.z_cases, k.z))
    for name, cases, ref in groups:
        for case in cases:
            factor = (case.k1 if name == "gain" else case.z) / ref
            rows.setdefault((case.k1, case.z), f"with the {name} × {factor:g}")
    return tuple((row, k1, z) for (k1, z), row in rows.items())


def _simulation_flags(facts: RunFacts) -> tuple[str, ...]:
    """Return ``motorloop simulate``'s flags of the study's :class:`LoopSetting`."""
    s = facts.setting
    if s is None:
        return ()
    return (
        "--reference", number(s.reference_rad_s),
        "--saturation", number(s.headroom_v),  # an incremental model's: above its level
        "--duration", number(s.duration_s),
        "--sample-time", number(s.sample_time_s),
    )  # fmt: skip


def saved_files(project: Project, facts: RunFacts) -> Appendix:
    """Return the saved files and the commands that reproduce the report from them.

    Raises
    ------
    StageUnavailable
        If the design used a frequency-grid synthesis (Ms or disk-margin specs), which
        the appendix's ``motorloop design`` command does not yet reproduce.
    """
    from motorloop.app.files import design_file_document, model_file_document
    from motorloop.reports.matlab import design_script

    inputs = facts.done.inputs
    specs = inputs.specs
    if specs.ms_max is not None or specs.disk_margin_min is not None:
        raise StageUnavailable(
            "the appendix does not yet reproduce a design with Ms or disk-margin specs"
        )
    simulated = bool(facts.model.logs)
    files, step, sines = _sim_logs(facts) if simulated else _data_logs(project)
    fits = dict(facts.model.fits)
    if step is not None and getattr(fits.get("step"), "dead_time", False):
        # the step was refitted with the dead time its comparison recommends
        step = replace(step, flags=(*step.flags, "--fit-dead-time"))
    controller = facts.done.controller
    plant, impl = facts.model.plant, inputs.implementation
    computation_s = facts.setting.computation_s if facts.setting is not None else 0.0
    full_file, full_flags = _full_model_file(facts, files)
    repro = ReproInputs(
        step=step,
        sines=sines,
        k0=plant.k0,
        a=plant.a,
        delay_s=plant.delay_s,
        k1=controller.k1,
        z=controller.z,
        design_flags=_design_flags(facts),
        sample_period_s=impl.sample_period_s,
        implementation_delay_s=impl.total_s,
        computation_delay_s=impl.computation_s,
        sweep=_sweep_rows(facts),
        simulation_flags=_simulation_flags(facts),
        simulation_delay_s=plant.delay_s + computation_s,
        measured_design=facts.measured_design,
        corners=() if inputs.box is None or inputs.full is not None else inputs.box.corners(),
        full_model=full_file,
        full_design_flags=full_flags,
        pid=facts.done.pid is not None,
    )
    if repro.pid:
        repro = replace(repro, corners=())  # the corner margins are the PI's: not shown
    files.update(_run_logs(facts))
    saved = {Path(p).name: p for p in files}
    files[MODEL_FILE] = _json(model_file_document(facts.result, log_paths=saved))
    files[DESIGN_FILE] = _json(design_file_document(facts.result))
    if facts.done.pid is not None:
        from motorloop.reports.reproduce import PID_DESIGN_FILE

        files[PID_DESIGN_FILE] = _json(facts.done.pid.to_document(implementation_delay=impl))
    script = design_script(plant, controller, specs, implementation_delay_s=impl.total_s)
    files["design.m"] = script.encode()
    margins = _loop_margins(facts)
    return Appendix(
        appendix_commands(repro),
        files,
        inputs.loop_plant.delay_s,
        margins,
        static_map=_static_map(facts),
        input_level_v=facts.setting.level[0] if facts.setting is not None else 0.0,
    )


def _run_logs(facts: RunFacts) -> dict[str, bytes]:
    """Return the bench's logs the report's numbers come from (4.4, 4.5, the static map).

    4.4's closed-loop runs on the bench, each 4.5 controller's run on the plant and the
    staircase of the static map: ``reproduce.sh --check`` recomputes their metrics.
    """
    from motorloop.reports.reproduce import (
        STAIRCASE_LOG,
        closed_loop_log,
        run_log_csv,
        sweep_plant_log,
    )

    files = {}
    for i, run in enumerate(facts.closed_loop):
        files[closed_loop_log(i)] = run_log_csv(run.t_s, run.reference_rad_s, run.y_rad_s, run.u_v)
    plant = [] if facts.sweep is None else [
        c for c in (*facts.sweep.k1_cases, *facts.sweep.z_cases) if c.source == "plant"
    ]  # fmt: skip
    reference = getattr(facts.setting, "reference_rad_s", math.nan)
    for i, case in enumerate(plant):
        files[sweep_plant_log(i)] = run_log_csv(case.t_s, reference, case.y_rad_s, case.u_v)
    static = getattr(getattr(facts.model, "facts", None), "static", None)
    if static is not None and static.log_csv:
        files[STAIRCASE_LOG] = static.log_csv
        if static.log_meta:
            files[f"{STAIRCASE_LOG}.meta.json"] = static.log_meta
    return files


def _static_map(facts: RunFacts) -> dict[str, float]:
    """Return the static map chapter 3 prints (the staircase's fit), or {} without one."""
    static = getattr(getattr(facts.model, "facts", None), "static", None)
    if static is None or not static.log_csv:
        return {}
    return {"gain": float(static.gain), "dead_zone_v": float(static.dead_zone_v)}


def _loop_margins(facts: RunFacts) -> dict[str, float]:
    """Return the margins of the loop with its whole dead time, as design.m computes them.

    The keys are those of ``motorloop margins --json`` (:data:`LOOP_MARGINS`).
    """
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop

    loop = RationalLoop.from_pi(facts.done.controller, facts.done.inputs.loop_plant)
    figures = margins(loop).to_dict()
    return {k: figures[k] for k in LOOP_MARGINS}


def _design_m_paragraph(project: Project, facts: RunFacts, appendix: Appendix) -> Any:
    """Return what design.m rebuilds: the loop's whole dead time and the margins it prints."""
    from motorloop.reports.layout import fmt
    from motorloop.reports.prose import Math, para, sym

    m = appendix.loop_margins
    impl = facts.done.inputs.implementation
    t_ms = impl.sample_period_s * 1e3
    tau = Math(sym("tau"))
    gm_db = m["gain_margin_db"]
    gm = "infinite (no phase crossover)" if gm_db == float("inf") else f"{fmt(gm_db)} dB"
    full = facts.done.inputs.full
    on_full = (
        ()
        if full is None
        else (
            f" The design is on the {full.name}: design.m's loop is the first-order model's "
            "with this controller (4.6's loop), and margins.json holds the loop the report "
            "designs on.",
        )
    )
    return para(
        "design.m rebuilds ",
        Math(sym("G")),
        ", ",
        Math(sym("K")),
        " and the loop for MATLAB or Octave with the whole dead time ",
        tau,
        f" = {fmt(appendix.loop_delay_s * 1e3)} ms: the identified "
        f"{fmt(facts.model.plant.delay_s * 1e3)} ms plus the implementation delay 1.5 T = "
        f"{fmt(impl.total_s * 1e3)} ms of the sampled controller (T = {fmt(t_ms)} ms: hold and one "
        f"sample of computation). With it the loop has PM = {fmt(m['phase_margin_deg'])}° at ",
        Math(sym("omega_c")),
        f" = {fmt(m['gain_crossover_rad_s'])} rad/s and GM = {gm}; design.m prints the same.",
        *on_full,
    )


def _appendix(project: Project, result: PipelineResult) -> Mapping[str, Any]:
    facts = run_facts(result)
    appendix = saved_files(project, facts)
    paragraph = _design_m_paragraph(project, facts, appendix)
    return {"appendix": appendix, "discussion": {"appendix": (paragraph,)}}


#: The saved model, design, logs and design.m, and the commands that reproduce the report.
appendix_stage = Stage("appendix", ("appendix",), _appendix)
