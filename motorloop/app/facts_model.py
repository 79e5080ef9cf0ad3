"""Facts of this run for the report's chapters 2 and 3, computed from the fits themselves.

The identification stage has the step, frequency and joint fits; the discussion of
questions 3.1 to 3.5 needs a few numbers that no fit reports on its own:

- the guide's two graphical step estimates beside the least-squares fit (3.3);
- the asymptotes drawn through the *measured* points, not the fitted model (3.5);
- the static map of a staircase on the simulated bench: dead zone and small-signal
  gain, which explain why a step from rest sees less gain than the sines (issue 12);
- the model-order comparison of :func:`motorloop.identify.adequacy.compare_models`.

Everything here is a pure function of the fits (and, for the static map, of one more
experiment on a ``sim://`` plant); :mod:`motorloop.reports.discussion_model` writes
the sentences.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motorloop.app.project import Project

__all__ = [
    "ASYMPTOTE_FACTOR",
    "StepMethods",
    "MeasuredAsymptotes",
    "StaticFacts",
    "IdentifyFacts",
    "step_methods",
    "measured_asymptotes",
    "staircase_map",
    "identify_facts",
]

#: Points below a/3 and above 3 a are used for the measured asymptotes: there a
#: first-order magnitude lies within 10 log10(1 + 1/9) = 0.46 dB of its asymptote.
ASYMPTOTE_FACTOR = 3.0
#: Staircase of the static map: top level, V (capped below the plant's limit), levels.
_STAIR_TOP_V = 4.0
_STAIR_STEPS = 8


@dataclass(frozen=True, slots=True)
class StepMethods:
    """The three step estimates of question 3.3: final value, 63 % time, least squares."""

    step_v: float
    """Step amplitude, V."""
    final_value_k0: float
    """Final rise over the amplitude, (rad/s)/V."""
    t63_after_step_s: float
    """Time from the step to 63.2 % of the rise, s."""
    t63_a: float
    """1 over that time, rad/s."""
    lsq_k0: float
    """Least-squares k0, (rad/s)/V."""
    lsq_a: float
    """Least-squares a, rad/s."""
    fit_percent: float
    """NRMSE fit of the least-squares model, %."""
    lsq_delay_s: float = 0.0
    """Least-squares dead time θ, s (0 without one): 63.2 % is reached θ + 1/a after the step."""


@dataclass(frozen=True, slots=True)
class MeasuredAsymptotes:
    """The magnitude asymptotes drawn through the measured points (question 3.5)."""

    low_w_rad_s: tuple[float, ...]
    """Frequencies of the points that set the low-frequency level, rad/s."""
    high_w_rad_s: tuple[float, ...]
    """Frequencies of the points that set the -20 dB/decade line, rad/s."""
    level_db: float
    """Low-frequency level: the mean gain of the low points, dB."""
    k0: float
    """10^(level/20), (rad/s)/V."""
    corner_rad_s: float
    """Where the -20 dB/decade line through the high points meets the level, rad/s."""
    model_level_db: float
    """20 log10 k0 of the model drawn in Figure 2, dB."""
    model_corner_rad_s: float
    """a of that model, rad/s."""


@dataclass(frozen=True, slots=True)
class StaticFacts:
    """A staircase's static map and what it implies for the step (issue 12)."""

    gain: float
    """Small-signal gain k, (rad/s)/V."""
    gain_ci95: tuple[float, float]
    """Its 95 % interval."""
    dead_zone_v: float
    """Voltage lost to dry friction and the driver's dead zone, V."""
    friction_torque_nm: float
    """That voltage as a Coulomb torque d Kn/R, N m (nan without motor constants)."""
    step_v: float
    """Amplitude of the identification step, V."""
    large_signal_gain: float
    """k (A - d)/A: the gain a step of ``step_v`` from rest sees, (rad/s)/V."""
    levels: int
    """Number of staircase levels."""
    top_v: float
    """Highest level, V."""
    log_csv: bytes = b""
    """The staircase's log as written on the bench (CSV), saved with the report."""
    log_meta: bytes = b""
    """Its sidecar ``.meta.json`` (the columns' roles and units)."""


@dataclass(frozen=True, slots=True)
class IdentifyFacts:
    """What the discussion of chapter 3 needs; a part is None when its data is absent."""

    step: StepMethods | None
    """The step estimates, without a step log None."""
    asymptotes: MeasuredAsymptotes | None
    """The measured asymptotes, without frequency points None."""
    static: StaticFacts | None
    """The static map, None unless the plant is a ``sim://`` bench."""
    static_reason: str
    """Why there is no static map (empty when there is one)."""
    disagreement: tuple[Any, ...]
    """:class:`motorloop.identify.joint.Disagreement` of k0 and a (empty with one fit)."""
    overlap: dict[str, bool]
    """Whether the step and frequency 95 % intervals of k0 and a overlap."""
    ci95: dict[str, dict[str, tuple[float, float]]]
    """Fit label -> parameter -> 95 % interval."""
    adequacy: Any
    """:class:`motorloop.identify.adequacy.ModelComparison` of the step record, or None."""
    adequacy_reason: str
    """Why there is no comparison (empty when there is one)."""
    model_label: str
    """The fit the design uses (``joint``, ``frequency`` or ``step``)."""
    model_k0: float
    """Its k0, (rad/s)/V."""
    model_a: float
    """Its a, rad/s."""
    model_delay_s: float = 0.0
    """Its dead time, s (non-zero when the step was refitted with the recommended one)."""
    dominant_pole_rad_s: float = math.nan
    """-Re of the full motor model's slowest pole, rad/s (nan without motor constants)."""
    reduced_a_rad_s: float = math.nan
    """a of the first-order reduction of the motor constants, rad/s (nan without them)."""
    designed_on: str = ""
    """The second-order model the design is on instead of this fit (its name), or "" when
    the design is on the first order (:func:`motorloop.app.full_model.full_model_for`)."""


def step_methods(step: Any) -> StepMethods:
    """Return the final-value, 63 %-time and least-squares estimates of a step fit."""
    two = step.two_point
    return StepMethods(
        step_v=float(step.step.amplitude_v),
        final_value_k0=float(two.k0),
        t63_after_step_s=float(two.t63_s - step.step.time_s),
        t63_a=float(two.a),
        lsq_k0=float(step.plant.k0),
        lsq_a=float(step.plant.a),
        fit_percent=float(step.fit_percent),
        lsq_delay_s=float(step.plant.delay_s),
    )


def measured_asymptotes(
    w_rad_s: np.ndarray, gain_db: np.ndarray, model_k0: float, model_a: float
) -> MeasuredAsymptotes:
    """Draw the two magnitude asymptotes through measured points.

    The points below a/3 give the low-frequency level (their mean); those above 3 a
    give the -20 dB/decade line, C - 20 log10 w with C the mean of g + 20 log10 w; the
    line meets the level at a = 10^((C - level)/20). ``model_a`` only sorts the points;
    without a point on one side the lowest (or highest) point stands for it.

    Examples
    --------
    >>> import numpy as np
    >>> w = np.array([1.0, 2.0, 40.0, 400.0, 1000.0])
    >>> g = 20 * np.log10(10 * 40 / np.abs(1j * w + 40))
    >>> m = measured_asymptotes(w, g, 10.0, 40.0)
    >>> round(m.k0, 2), round(m.corner_rad_s, 1), m.high_w_rad_s
    (9.99, 39.9, (400.0, 1000.0))
    """
    w, g = np.asarray(w_rad_s, dtype=float), np.asarray(gain_db, dtype=float)
    low = w <= model_a / ASYMPTOTE_FACTOR
    high = w >= model_a * ASYMPTOTE_FACTOR
    if not low.any():
        low = w == w.min()
    if not high.any():
        high = w == w.max()
    level = float(np.mean(g[low]))
    c = float(np.mean(g[high] + 20.0 * np.log10(w[high])))
    return MeasuredAsymptotes(
        tuple(float(x) for x in w[low]),
        tuple(float(x) for x in w[high]),
        level,
        10.0 ** (level / 20.0),
        10.0 ** ((c - level) / 20.0),
        20.0 * math.log10(model_k0),
        float(model_a),
    )


def staircase_map(
    project: Project, open_plant: Callable[[], Any], a_prior_rad_s: float, step_v: float
) -> StaticFacts:
    """Run a staircase on the plant that ``open_plant()`` opens and fit its static map.

    The levels are those of ``motorloop experiment staircase`` (:func:`plan_staircase`),
    up to 4 V or 80 % of the plant's voltage limit, whichever is lower; the plant ends
    at 0 V (:func:`~motorloop.plant.experiments.run_experiment`).
    """
    from motorloop.identify.importers import read_record
    from motorloop.identify.plan import plan_staircase
    from motorloop.identify.staticmap import fit_static_map
    from motorloop.plant.experiments import (
        ExperimentKind,
        ExperimentPlan,
        experiment_columns,
        experiment_metadata,
        run_experiment,
    )
    from motorloop.plant.log import LogWriter

    with tempfile.TemporaryDirectory(prefix="motorloop-stairs-") as tmp:
        path = Path(tmp) / "staircase.csv"
        with open_plant() as plant:
            top = min(_STAIR_TOP_V, 0.8 * float(plant.info.voltage_limit_v))
            stairs = plan_staircase(a_prior_rad_s, top, steps=_STAIR_STEPS)
            plan = ExperimentPlan(
                ExperimentKind.STAIRCASE,
                sample_time_s=project.experiments.sample_period_s,
                amplitude_v=top,
                levels_v=stairs.levels_v,
                hold_s=stairs.hold_s,
            )
            meta = experiment_metadata(plan, plant)
            with LogWriter(path, experiment_columns(plan.kind), meta) as log:
                run_experiment(plant, plan, log=log)
        smap = fit_static_map(read_record(path))
        log_csv = path.read_bytes()
        sidecar = path.with_name(path.name + ".meta.json")
        log_meta = sidecar.read_bytes() if sidecar.is_file() else b""
    motor = project.motor
    torque = (
        smap.dead_zone_v * motor.kn_nm_a / motor.resistance_ohm if motor is not None else math.nan
    )
    return StaticFacts(
        gain=smap.gain,
        gain_ci95=smap.ci95["gain"],
        dead_zone_v=smap.dead_zone_v,
        friction_torque_nm=torque,
        step_v=step_v,
        large_signal_gain=smap.large_signal_gain(step_v),
        levels=len(stairs.levels_v),
        top_v=top,
        log_csv=log_csv,
        log_meta=log_meta,
    )


def _overlap(step: Any, freq: Any) -> dict[str, bool]:
    out = {}
    for name in ("k0", "a"):
        (slo, shi), (flo, fhi) = step.ci95[name], freq.ci95[name]
        out[name] = slo <= fhi and flo <= shi
    return out


def _adequacy(step: Any) -> tuple[Any, str]:
    from motorloop.errors import MotorloopError
    from motorloop.identify.adequacy import compare_models

    try:
        return compare_models(step.record), ""
    except MotorloopError as err:
        return None, str(err)


def identify_facts(
    project: Project,
    fits: dict[str, Any],
    model_label: str,
    *,
    open_plant: Callable[[], Any] | None,
) -> IdentifyFacts:
    """Return the facts of chapter 3 from the stage's fits (label -> fit).

    ``open_plant`` opens the simulated bench, where the staircase of the static map is
    run; with recorded data it is None and the map needs a staircase log.
    """
    from motorloop.errors import MotorloopError
    from motorloop.identify.joint import compare_fits

    step, freq, chosen = fits.get("step"), fits.get("frequency"), fits[model_label]
    model = chosen.plant
    both = step is not None and freq is not None
    asym = None
    if freq is not None:
        data = freq.data
        asym = measured_asymptotes(data.frequency_rad_s, data.gain_db, model.k0, model.a)
    static, static_reason = None, "the data hold no staircase experiment"
    if open_plant is not None and step is not None:
        try:
            static = staircase_map(project, open_plant, model.a, float(step.step.amplitude_v))
            static_reason = ""
        except MotorloopError as err:  # the report says why, the stage goes on
            static_reason = f"the staircase gave no static map ({err})"
    adequacy, why = _adequacy(step) if step is not None else (None, "there is no step log")
    poles = (math.nan, math.nan)
    if project.motor is not None:
        from motorloop.derivation.validity import check_reduction

        check = check_reduction(project.motor)
        poles = (-check.dominant_pole_rad_s.real, check.a_rad_s)
    return IdentifyFacts(
        step=step_methods(step) if step is not None else None,
        asymptotes=asym,
        static=static,
        static_reason=static_reason,
        disagreement=compare_fits(step, freq)[0] if step is not None and freq is not None else (),
        overlap=_overlap(step, freq) if both else {},
        ci95={label: dict(fit.ci95) for label, fit in fits.items()},
        adequacy=adequacy,
        adequacy_reason=why,
        model_label=model_label,
        model_k0=float(model.k0),
        model_a=float(model.a),
        model_delay_s=float(model.delay_s),
        dominant_pole_rad_s=poles[0],
        reduced_a_rad_s=poles[1],
    )
