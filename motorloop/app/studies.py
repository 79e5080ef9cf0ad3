"""The run stage's work: closed loops, the k1/z sweeps, the delay study and the trade-off.

Every simulation of the model runs in one :class:`LoopSetting` (sample period,
saturation, duration, reference, the implementation delay's computation sample), so the
closed loop of Figure 5 and the delay study of Figure 7 at the same delay are one
computation: :func:`model_runs` simulates each delay once and both figures take it. The
trade-off curve designs with the very :class:`~motorloop.app.results.DesignInputs` of
the chosen design (box, safety, implementation delay), so the chosen design lies on it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from motorloop.app.datachecks import OperatingPoint
from motorloop.app.identification import open_bench
from motorloop.app.project import Project
from motorloop.app.results import DesignInputs
from motorloop.model import FirstOrderPlant
from motorloop.reports.content_time import (
    ClosedLoopRun,
    DelayCase,
    DelayData,
    SweepCase,
    SweepData,
)

__all__ = [
    "LoopSetting",
    "closed_loop_runs",
    "delay_data",
    "loop_delay_margin_s",
    "loop_setting",
    "model_run",
    "model_runs",
    "sampled_adapter",
    "study_delays",
    "sweep_data",
    "tradeoff_curve",
    "tradeoff_designs",
    "DAMPING_PM_DEG",
    "damped_curve",
    "damped_design",
    "damped_specs",
    "tradeoff_grid",
    "run_duration_s",
    "model_saturation_v",
]

#: Saturation of the model's simulations when no bench states its validated limit, in V.
MODEL_SATURATION_V = 5.0
#: Length of every closed-loop simulation, in s.
SIMULATION_DURATION_S = 1.0
#: Spacing of the delay study's delays, in s.
_DELAY_STEP_S = 0.01
#: Steps the delay study's grid spans at most (0 and six more).
_MAX_DELAYS = 6


@dataclass(frozen=True, slots=True)
class LoopSetting:
    """How every closed loop of the run stage is simulated (the model and the bench)."""

    sample_time_s: float
    """The loop's sample period in s (the bench's tick, else the controller's period)."""
    saturation_v: float
    """The actuator limit in V (the bench's validated limit, else :data:`MODEL_SATURATION_V`)."""
    computation_s: float
    """The implementation delay's computation part, applied as whole samples, in s."""
    reference_rad_s: float
    """The speed step in rad/s."""
    duration_s: float = SIMULATION_DURATION_S
    """Length of each run in s."""
    operating_point: OperatingPoint | None = None
    """Where an incremental model holds: the runs step from its level, not from rest."""

    @property
    def level(self) -> tuple[float, float]:
        """Return (input in V, speed in rad/s) the runs start from: the operating point or 0."""
        point = self.operating_point
        if point is None:
            return (0.0, 0.0)
        # The lower end of the step (a step down starts at its top): the runs step up.
        return min(point.input_v), min(point.speed_rad_s)

    @property
    def headroom_v(self) -> float:
        """Return the increment the actuator allows above the starting input, in V.

        The model is incremental around :attr:`level`: its runs simulate the change of
        the input, limited to ``saturation_v - |u0|`` (taken both ways).
        """
        return self.saturation_v - abs(self.level[0])

    def options(self, delay_s: float) -> Any:
        """Return the :class:`~motorloop.verify.SimulationOptions` with ``delay_s`` added."""
        from motorloop.verify.options import SimulationOptions

        return SimulationOptions(
            duration_s=self.duration_s,
            sample_time_s=self.sample_time_s,
            delay_s=delay_s + self.computation_s,
            saturation_v=self.headroom_v,
        )

    def around(self, record: Any) -> Any:
        """Return an incremental run (a ``LoopRecord``) moved to the operating point.

        Reference and speed gain the starting speed, the input the starting voltage; the
        step metrics (overshoot, times, the transient's energy) are those of the change.
        """
        u0, w0 = self.level
        if (u0, w0) == (0.0, 0.0):
            return record
        return replace(
            record,
            reference=record.reference + w0,
            output=record.output + w0,
            control_v=record.control_v + u0,
        )

    def reference(self) -> Any:
        """Return the step reference."""
        from motorloop.verify.options import Reference

        return Reference.step(self.reference_rad_s)


def _bench(project: Project) -> bool:
    return project.motor is not None and project.plant_url.startswith("sim://")


def model_saturation_v(project: Project) -> float:
    """Return the model runs' actuator limit: 5 V, or the step log's largest input if higher.

    A data project's log shows a voltage the motor was driven at, so a limit below it
    contradicts the data; on the simulated bench :func:`loop_setting` takes its validated
    limit instead.
    """
    from motorloop.app.datachecks import log_input_limit_v

    top = None if _bench(project) else log_input_limit_v(project)
    return MODEL_SATURATION_V if top is None else max(MODEL_SATURATION_V, top)


def loop_setting(
    project: Project, inputs: DesignInputs, point: OperatingPoint | None = None
) -> LoopSetting:
    """Return the one setting of every closed loop: the bench's tick and limit if any.

    ``point``: the operating point of an incremental model; the runs step from it.
    """
    from motorloop.errors import DataError

    impl = inputs.implementation
    period, limit = impl.sample_period_s, model_saturation_v(project)
    if _bench(project):
        with open_bench(project) as adapter:
            period, limit = adapter.info.tick_s, adapter.info.voltage_limit_v
    r = project.experiments.reference_rad_s
    setting = LoopSetting(period, limit, impl.computation_s, r, operating_point=point)
    if setting.headroom_v <= 0:
        raise DataError(
            f"the step log starts at {setting.level[0]:g} V, at or above the {limit:g} V "
            "limit of the closed loops: no run can step up from the operating point"
        )
    return setting


#: Crossover periods every closed-loop simulation spans at least (10/wc: a PI loop with
#: PM near 80 deg settles to 2 % within about 4/wc, the rest shows the tail).
_CROSSOVER_SPANS = 10.0


def run_duration_s(inputs: DesignInputs, controller: Any) -> float:
    """Return the length of the run stage's simulations for ``controller``, in s.

    :data:`SIMULATION_DURATION_S`, or 10/wc of the loop when that is longer, so that a
    slow loop (a plant with a long dead time) is seen to settle and no peak time is
    the end of the window.
    """
    import math

    from motorloop.loop import Loop
    from motorloop.verify.loop_engine import loop_margins

    wc = loop_margins(Loop(inputs.nominal, controller, implementation=inputs.implementation))
    w = wc.gain_crossover_rad_s
    span = _CROSSOVER_SPANS / w if math.isfinite(w) and w > 0 else 0.0
    return max(SIMULATION_DURATION_S, span)


def model_run(plant: FirstOrderPlant, controller: Any, setting: LoopSetting, delay_s: float) -> Any:
    """Simulate ``plant`` in the one loop of the run stage with ``delay_s`` added: a LoopRecord.

    The loop is the sampled one at the setting's period: the controller's hold, one
    sample of computation, the plant's own dead time and ``delay_s``. Every model run
    of chapter 4 (the delay study, 4.6's designs) is this computation, so a case printed
    twice is one number. An incremental model's run is moved to its operating point.
    """
    from motorloop.verify.compare import first_order_plant, run_loop

    model = first_order_plant(plant, setting.sample_time_s)
    options = setting.options(delay_s + plant.delay_s)
    return setting.around(run_loop(model, controller, options, reference=setting.reference()))


def model_runs(
    inputs: DesignInputs, controller: Any, setting: LoopSetting, delays_s: Iterable[float]
) -> dict[float, Any]:
    """Simulate the identified model in the loop once per delay: {delay: LoopRecord}."""
    delays = sorted({float(d) for d in delays_s})
    return {d: model_run(inputs.nominal, controller, setting, d) for d in delays}


def sampled_adapter(adapter: Any) -> Callable[[float], float]:
    """Return the adapter as a one-sample-per-call plant on its virtual clock."""
    tick = adapter.info.tick_s

    def step(voltage_v: float) -> float:
        adapter.apply(voltage_v)
        adapter.clock.advance(tick)
        return float(adapter.read().speed_rad_s)

    return step


def closed_loop_runs(
    project: Project, controller: Any, setting: LoopSetting, models: Mapping[float, Any]
) -> tuple[ClosedLoopRun, ...]:
    """Run the controller on the bench at each project delay, beside the model's run."""
    from motorloop.reports.adapters import run_metrics
    from motorloop.verify.compare import run_loop

    runs = []
    for delay in project.experiments.delays_s:
        with open_bench(project) as adapter:
            real = run_loop(
                sampled_adapter(adapter),
                controller,
                setting.options(delay),
                reference=setting.reference(),
            )
        model = models[float(delay)]
        runs.append(
            ClosedLoopRun(
                real.time_s,
                real.reference,
                real.output,
                model.output,
                real.control_v,
                model.control_v,
                label=f"delay {delay * 1e3:g} ms",
                source=project.plant_url,
                delay_s=delay,
                metrics=run_metrics(real.time_s, real.output, real.control_v),
                metrics_sim=run_metrics(model.time_s, model.output, model.control_v),
            )
        )
    return tuple(runs)


def _sweep_cases(study: Any, loop_plant: Any, setting: LoopSetting) -> tuple[SweepCase, ...]:
    """Return the report's rows of a sweep; crossover and PM are the loop's (its delays).

    An incremental model's rows are at the operating point: y and u from its level,
    u's peak, floor, final value and ∫u² dt of the absolute input; the overshoot, the
    times and ∫(u − u∞)² dt are the change's.
    """
    from motorloop.verify.fast import pi_loop_margins

    m = study.metrics
    k1s = study.values if study.parameter == "k1" else np.full(study.values.size, study.fixed.k1)
    zs = study.values if study.parameter == "z" else np.full(study.values.size, study.fixed.z)
    p = loop_plant
    loop = pi_loop_margins(p.k0, p.a, k1s, zs, p.delay_s)
    u0, w0 = setting.level
    cases = []
    for i, value in enumerate(study.values):
        k1 = value if study.parameter == "k1" else study.fixed.k1
        z = value if study.parameter == "z" else study.fixed.z
        du = study.control_v[i]
        u = du + u0
        energy = float(m.u_energy[i]) if u0 == 0 else float(np.trapezoid(u**2, study.time_s))
        cases.append(
            SweepCase(
                float(k1),
                float(z),
                float(m.overshoot_percent[i]),
                float(m.peak_time_s[i]),
                float(np.max(u)),
                float(np.min(u)),
                energy,
                crossover_rad_s=float(loop.crossover_rad_s[i]),
                phase_margin_deg=float(loop.phase_margin_deg[i]),
                source="model",
                t_s=study.time_s,
                y_rad_s=study.output[i] + w0,
                u_v=u,
                u_final_v=float(m.u_final[i]) + u0,
                u_transient_energy_v2_s=float(m.u_transient_energy[i]),
                saturated=bool(np.max(np.abs(du)) >= (1 - 1e-9) * setting.headroom_v),
                settling_time_s=float(m.settling_time_s[i]),
            )
        )
    return tuple(cases)


def sweep_data(
    project: Project, inputs: DesignInputs, controller: Any, setting: LoopSetting
) -> SweepData:
    """Return the k1 and z sweeps of question 4.5, simulated in ``setting``."""
    from motorloop.verify.studies import sweep

    exp, pi = project.experiments, controller
    options, reference = setting.options(0.0), setting.reference()
    k1s = [pi.k1 * f for f in exp.sweep_k1_factors]
    zs = [pi.z * f for f in exp.sweep_z_factors]
    from motorloop.reports.adapters import locus_data

    plant, loop = inputs.nominal, inputs.loop_plant
    gains = sweep(plant, pi, k1s, parameter="k1", options=options, reference=reference)
    zeros = sweep(plant, pi, zs, parameter="z", options=options, reference=reference)
    return SweepData(
        _sweep_cases(gains, loop, setting),
        _sweep_cases(zeros, loop, setting),
        required_pm_deg=project.specs.pm_deg,
        locus=locus_data(loop, pi),
    )


def study_delays(inputs: DesignInputs, controller: Any, project: Project) -> tuple[float, ...]:
    """Return the delay study's delays: 0, 10 ms, ... to the margin, and the project's own.

    A margin beyond six steps of 10 ms is spanned in whole multiples of 10 ms, at most
    about seven delays, so that Figure 6 stays readable for a slow loop.
    """
    margin = loop_delay_margin_s(inputs, controller)
    if not math.isfinite(margin):
        return tuple(sorted({0.0, *map(float, project.experiments.delays_s)}))
    step = _DELAY_STEP_S * max(1, math.ceil(margin / (_MAX_DELAYS * _DELAY_STEP_S) - 1e-9))
    grid = np.arange(0.0, margin + 1e-12, step)
    return tuple(sorted({*map(float, grid), *map(float, project.experiments.delays_s)}))


def loop_delay_margin_s(inputs: DesignInputs, controller: Any) -> float:
    """Return the extra delay the loop tolerates beyond the implementation delay, in s."""
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop

    return float(margins(RationalLoop.from_pi(controller, inputs.loop_plant)).delay_margin_s)


def tradeoff_grid(required_delay_s: float, points: int = 9) -> tuple[float, ...]:
    """Return the trade-off's tolerated delays: 0 to twice the required one, and it exactly.

    (Beyond, where the delay spec alone binds, the box design's exchange can take
    seconds per point; the chosen design and its neighbourhood are what 4.6 discusses.)
    """
    grid = np.linspace(0.0, 2 * max(required_delay_s, 0.01), points)
    return tuple(sorted({*map(float, grid), float(required_delay_s)}))


def tradeoff_designs(
    inputs: DesignInputs, design: Callable[[DesignInputs], Any], delays_s: Iterable[float]
) -> dict[float, Any]:
    """Return {tolerated delay: the best design for it, or None if infeasible} (4.6).

    Each is ``design`` (the design stage's own function) on ``inputs`` with only the
    tolerated delay changed, so the chosen design is the one at its own delay.
    """
    from motorloop.errors import InfeasibleSpecsError

    out: dict[float, Any] = {}
    for tau in sorted({float(d) for d in delays_s}):
        specs = replace(inputs.specs, delay_s=tau)
        try:
            out[tau] = design(replace(inputs, specs=specs)).controller
        except InfeasibleSpecsError:
            out[tau] = None
    return out


def tradeoff_curve(
    inputs: DesignInputs,
    design: Callable[[DesignInputs], Any],
    delays_s: Iterable[float],
    designs: Mapping[float, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Return (tolerated delay, crossover) of the best design per tolerated delay (4.6).

    ``designs``: :func:`tradeoff_designs` of these delays, if already computed.
    Infeasible delays give nan.
    """
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop

    designs = tradeoff_designs(inputs, design, delays_s) if designs is None else designs
    delays = np.array(sorted(designs))
    crossover = np.full(delays.size, np.nan)
    for i, tau in enumerate(delays):
        pi = designs[float(tau)]
        if pi is not None:  # the verifier's crossover, as Figure 3 shows it
            loop = margins(RationalLoop.from_pi(pi, inputs.loop_plant))
            crossover[i] = loop.gain_crossover_rad_s
    return delays, crossover


#: 4.6's damping requirement: the PM with the tolerated delay in the loop, deg. The lab
#: semantics asks only that the loop stay stable with the delay; 45 deg with it keeps
#: the loop damped there (zeta ~ 0.45 for a dominant pair: about 20 % overshoot).
DAMPING_PM_DEG = 45.0


def damped_specs(specs: Any, delay_s: float, pm_deg: float = DAMPING_PM_DEG) -> Any:
    """Return ``specs`` with the damping requirement: PM >= ``pm_deg`` with ``delay_s`` in.

    The robust semantics measures the margins with the tolerated delay in the loop; the
    lab PM (without it) is checked on the result (:func:`damped_design`).
    """
    from motorloop.specs import Semantics

    return replace(specs, delay_s=float(delay_s), pm_deg=pm_deg, semantics=Semantics.ROBUST)


def damped_design(
    inputs: DesignInputs,
    design: Callable[[DesignInputs], Any],
    delay_s: float,
    lab: Any = None,
) -> Any:
    """Return the fastest design meeting the lab specs and the damping at ``delay_s``, or None.

    The lab design at ``delay_s`` (``lab``, or ``design`` on ``inputs`` with that
    tolerated delay) when its PM with the delay in the loop meets
    :data:`DAMPING_PM_DEG`; else ``design`` with :func:`damped_specs`, if its PM without
    the delay still meets the lab spec; else None (also when infeasible).
    """
    from motorloop.errors import InfeasibleSpecsError
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop

    def pm(pi: Any, extra_s: float) -> float:
        loop = margins(RationalLoop.from_pi(pi, inputs.loop_plant, extra_delay_s=extra_s))
        return float(loop.phase_margin_deg) if loop.stable else -math.inf

    try:
        if lab is None:
            specs = replace(inputs.specs, delay_s=float(delay_s))
            lab = design(replace(inputs, specs=specs)).controller
        if pm(lab, delay_s) >= DAMPING_PM_DEG:
            return lab
        damped = design(replace(inputs, specs=damped_specs(inputs.specs, delay_s))).controller
    except InfeasibleSpecsError:
        return None
    return damped if pm(damped, 0.0) >= inputs.specs.pm_deg else None


def damped_curve(
    inputs: DesignInputs, design: Callable[[DesignInputs], Any], designs: Mapping[float, Any]
) -> np.ndarray:
    """Return the crossover of :func:`damped_design` per delay of ``designs`` (nan: none).

    ``designs`` are :func:`tradeoff_designs`, the lab design at each delay, rad/s.
    """
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop

    delays = sorted(designs)
    out = np.full(len(delays), np.nan)
    for i, tau in enumerate(delays):
        lab = designs[tau]
        pi = None if lab is None else damped_design(inputs, design, tau, lab)
        if pi is not None:
            loop = margins(RationalLoop.from_pi(pi, inputs.loop_plant))
            out[i] = loop.gain_crossover_rad_s
    return out


def delay_data(
    inputs: DesignInputs,
    controller: Any,
    models: Mapping[float, Any],
    delays_s: Iterable[float],
    tradeoff: tuple[np.ndarray, np.ndarray],
    damped: np.ndarray | None = None,
) -> DelayData:
    """Return the delay study (4.3, 4.6) from the shared model runs and the trade-off.

    ``damped``: :func:`damped_curve` on the trade-off's delays (its nan points dropped).
    """
    margin = loop_delay_margin_s(inputs, controller)
    cases = tuple(
        DelayCase(d, models[d].time_s, models[d].output, bool(d < margin))
        for d in sorted({float(x) for x in delays_s})
    )
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop

    chosen = margins(RationalLoop.from_pi(controller, inputs.loop_plant)).gain_crossover_rad_s
    kept = np.zeros(tradeoff[0].size, bool) if damped is None else np.isfinite(damped)
    return DelayData(
        margin,
        inputs.specs.delay_s,
        cases,
        tradeoff_delay_s=tradeoff[0],
        tradeoff_crossover_rad_s=tradeoff[1],
        chosen_crossover_rad_s=float(chosen),
        implementation_delay_s=inputs.implementation.total_s,
        damping_pm_deg=math.nan if damped is None else DAMPING_PM_DEG,
        damped_delay_s=tradeoff[0][kept],
        damped_crossover_rad_s=np.zeros(0) if damped is None else damped[kept],
    )
