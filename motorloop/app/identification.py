"""The identify stage's work: run the experiments or read the data, fit, bound the model.

With motor constants and a ``sim://`` plant URL the open-loop experiments (a step and a
sine sweep) run on the simulated lab motor through the plant adapter; with data files
the fits read them. :func:`uncertainty_set` takes the hull of the fits' 95 % intervals.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from motorloop.app.project import Project
from motorloop.app.results import UncertaintySet, WidenedInterval
from motorloop.reports.content import Estimate, Identification

__all__ = [
    "fits_from_data",
    "fits_from_logs",
    "identification",
    "open_bench",
    "uncertainty_set",
]

#: Sweep length of the open-loop step experiment, in time constants of the prior pole.
_STEP_TIME_CONSTANTS = 12.0


def _prior_pole(project: Project) -> float:
    return project.motor.first_order().a if project.motor is not None else 40.0


def open_bench(project: Project) -> Any:
    """Open the project's plant; a ``sim://`` bench simulates the project's own motor."""
    from motorloop.defaults import LAB_MOTOR
    from motorloop.plant.adapter import open_plant

    if project.plant_url.startswith("sim://") and project.motor not in (None, LAB_MOTOR):
        from dataclasses import replace

        from motorloop.plant.dynamics import LAB_MOTOR_SIM

        # Through open_plant, so the URL's options (limit=, seed=...) still apply.
        return open_plant(project.plant_url, simulator=replace(LAB_MOTOR_SIM, motor=project.motor))
    return open_plant(project.plant_url)


def _experiment_logs(project: Project, folder: Path) -> tuple[Path, Path]:
    from motorloop.plant.experiments import (
        ExperimentKind,
        ExperimentPlan,
        experiment_columns,
        experiment_metadata,
        plan_sweep,
        run_experiment,
    )
    from motorloop.plant.log import LogWriter

    a = _prior_pole(project)
    exp = project.experiments
    step = ExperimentPlan(
        ExperimentKind.STEP,
        amplitude_v=exp.step_v,
        step_time_s=0.1,
        duration_s=0.1 + _STEP_TIME_CONSTANTS / a,
    )
    freqs = exp.sine_frequencies_rad_s
    # The sines ride on an offset of twice their amplitude, so the shaft never stops:
    # through zero speed, dry friction and the dead zone would distort every period.
    offset = 2.0 * exp.sine_amplitude_v
    if freqs:
        sweep = ExperimentPlan(
            ExperimentKind.SWEEP,
            amplitude_v=exp.sine_amplitude_v,
            offset_v=offset,
            frequencies_rad_s=freqs,
        )
    else:
        planned, cycles, planner = plan_sweep(a, 6)
        sweep = ExperimentPlan(
            ExperimentKind.SWEEP,
            amplitude_v=exp.sine_amplitude_v,
            offset_v=offset,
            frequencies_rad_s=planned,
            segment_cycles=cycles,
            planner=planner,
        )
    paths = folder / "step.csv", folder / "sweep.csv"
    for plan, path in zip((step, sweep), paths, strict=True):
        with open_bench(project) as plant:
            meta = experiment_metadata(plan, plant)
            with LogWriter(path, experiment_columns(plan.kind), meta) as log:
                run_experiment(plant, plan, log=log)
    return paths


def fits_from_logs(project: Project) -> tuple[Any, Any, dict[str, bytes]]:
    """Run the step and sweep experiments on the project's bench.

    Returns the step fit, the frequency fit and the logs (file name -> bytes, with their
    sidecars), which the report's folder keeps under ``data/``.
    """
    from motorloop.identify.freqdata import frequency_data_from_logs
    from motorloop.identify.freqfit import fit_frequency
    from motorloop.identify.importers import read_record
    from motorloop.identify.step import fit_step

    with tempfile.TemporaryDirectory(prefix="motorloop-logs-") as tmp:
        step_log, sweep_log = _experiment_logs(project, Path(tmp))
        step = fit_step(read_record(step_log), sign="auto")
        freq = fit_frequency(frequency_data_from_logs([sweep_log], sign="auto"))
        logs = {p.name: p.read_bytes() for p in sorted(Path(tmp).iterdir()) if p.is_file()}
    return step, freq, logs


def fits_from_data(project: Project) -> tuple[Any, Any]:
    """Fit the project's data files: the step fit and the frequency fit (None if absent)."""
    from motorloop.app.project_data import read_data_file
    from motorloop.identify.freqdata import from_points
    from motorloop.identify.freqfit import fit_frequency
    from motorloop.identify.sinefit import fit_sine
    from motorloop.identify.step import fit_step

    def record(data: Any) -> Any:
        # Read when the project was loaded; a hand-built project is read here.
        return data.record if data.record is not None else read_data_file(data).record

    step = fit_step(record(project.step_data), sign="auto") if project.step_data else None
    if len(project.sine_data) < 2:
        return step, None
    sines = [fit_sine(record(d), d.frequency_rad_s) for d in project.sine_data]
    w = np.array([s.frequency_rad_s for s in sines])
    gain = np.array([s.output_amplitude / s.input_amplitude for s in sines])
    phase = [s.phase_deg for s in sines]
    phase_deg = None if any(p is None for p in phase) else np.array(phase)
    sources = tuple(str(d.path) for d in project.sine_data)
    data = from_points(w, 20 * np.log10(gain), phase_deg, sources=sources, sine_fits=tuple(sines))
    return step, fit_frequency(data)


def _estimate(fit: Any, name: str, unit: str) -> Estimate:
    lo, hi = fit.ci95[name]
    return Estimate(getattr(fit.plant, name), lo, hi, unit)


def identification(label: str, fit: Any, *, recommended: bool = False) -> Identification:
    """Return the report's record of one fit: k0 and a with their 95 % intervals.

    ``recommended``: the fit was refitted as the model comparison recommended.
    """
    return Identification(
        label,
        _estimate(fit, "k0", "(rad/s)/V"),
        _estimate(fit, "a", "rad/s"),
        fit_percent=fit.fit_percent,
        delay_s=fit.plant.delay_s,
        recommended=recommended,
    )


def uncertainty_set(fits: Sequence[tuple[str, Any]]) -> UncertaintySet:
    """Return the hull of every fit's 95 % intervals of k0 and a (see :class:`UncertaintySet`).

    A fit whose residuals are correlated (identify's correlated-residuals warning) has
    intervals about ``factor`` times too narrow; they are widened by that factor in log
    space (``x (lo/x)^f`` to ``x (hi/x)^f``), so the lower end stays positive, before the hull.
    """
    widened = [w for w in (widened_interval(label, fit) for label, fit in fits) if w is not None]
    by_label = {w.label: w for w in widened}

    def interval(label: str, fit: Any, k: str) -> tuple[float, float]:
        w = by_label.get(label)
        return tuple(fit.ci95[k]) if w is None else getattr(w, k)[1]

    def hull(k: str) -> tuple[float, float]:
        ends = [interval(label, fit, k) for label, fit in fits]
        return min(lo for lo, _ in ends), max(hi for _, hi in ends)

    labels = tuple(label for label, _ in fits)
    return UncertaintySet(hull("k0"), hull("a"), labels, widened=tuple(widened))


def widened_interval(label: str, fit: Any) -> WidenedInterval | None:
    """Return ``fit``'s intervals widened for correlated residuals, or None if they are white.

    Only a time-domain fit (one with residuals) is checked, by identify's own rule
    (:func:`motorloop.identify.quality.interval_widening`).
    """
    from motorloop.identify.quality import interval_widening

    measured = getattr(fit, "measured", None)
    if measured is None or not hasattr(fit, "residuals"):
        return None
    found = interval_widening(fit.residuals, float(np.ptp(measured)))
    if found is None:
        return None
    rho, factor = found

    def widen(k: str) -> tuple[tuple[float, float], tuple[float, float]]:
        lo, hi = (float(v) for v in fit.ci95[k])
        x = float(getattr(fit.plant, k))
        if lo <= 0 or x <= 0:
            return (lo, hi), (lo, hi)
        return (lo, hi), (x * (lo / x) ** factor, x * (hi / x) ** factor)

    return WidenedInterval(label, rho, factor, widen("k0"), widen("a"))


def refit_recommended(step: Any) -> Any:
    """Return the step fit of the model the comparison of its record recommends.

    A first order with dead time recommended over the first order (BIC, issue 29) is
    refitted with the dead time, as ``motorloop identify --fit-dead-time`` does, so that
    the design, its box and every later stage use the model the data support. Any other
    recommendation leaves the fit as it is (a second order is designed on, see
    :mod:`motorloop.app.full_model`). A record the comparison cannot fit is kept.
    """
    from motorloop.errors import MotorloopError
    from motorloop.identify.adequacy import compare_models
    from motorloop.identify.step import fit_step

    if step.dead_time:
        return step
    try:
        comparison = compare_models(step.record)
    except (MotorloopError, ValueError):
        return step
    if comparison.recommended != "fopdt":
        return step
    return fit_step(step.record, dead_time=True, offset=step.fit_offset, sign="auto")
