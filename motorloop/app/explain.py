"""Chapter 4's mechanisms in numbers: what binds where, why z ≈ a, why the plant differs.

Issue 24's "explain, don't describe": each discussion of chapter 4 gives the mechanism
with a number of this run. This module computes those numbers from the typed pipeline
result, with the margin engine on the loop the design and the verifier use (the loop
plant: identified dead time plus the implementation delay), and returns the frozen
records of :mod:`motorloop.reports.discussion_facts`:

- :func:`design_choice`: what the optimum maximises, under which specs, with which
  safety factor, and the design's own binding list, each spec at the plant of the box
  where it binds;
- :func:`overshoot_facts`: the phase budget at ωc, PM = 90° − (z/a lag) − ωc θ, and
  what the required delay takes from it;
- :func:`plant_gain_facts`: the loop with the plant's small-signal gain (the bench's
  staircase) in place of the fitted k0: its crossover and its PM at the run's delay.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from motorloop.app.results import PipelineResult
from motorloop.reports.discussion_facts import (
    BindingSpec,
    DesignChoice,
    OvershootFacts,
    PlantGainFacts,
)

__all__ = ["design_choice", "overshoot_facts", "plant_gain_facts", "phase_budget_deg"]

#: The LoopFigures attribute of each spec name, and whether its worst is a maximum.
_FIGURE = {
    "pm": ("phase_margin_deg", False),
    "gm": ("gain_margin_db", False),
    "hf": ("hf_gain_db", True),
    "delay": ("delay_margin_s", False),
}
_REQUIRED = {"pm": "pm_deg", "gm": "gm_db", "hf": "hf_gain_db", "delay": "delay_s"}


def phase_budget_deg(
    z: float,
    a: float,
    crossover_rad_s: float,
    delay_s: float,
    *,
    second_pole_rad_s: float = math.inf,
) -> float:
    """Return PM = 90° − (atan(ωc/a) − atan(ωc/z)) − atan(ωc/p2) − ωc τ, in degrees.

    The exact phase margin of L = k0 k1 (s + z) a e^(−sτ)/(z s (s + a)) at its gain
    crossover ωc: the integrator's −90°, the zero's lead less the pole's lag, the delay's
    −ωc τ. A second-order plant (the full motor model) adds its second real pole's lag
    atan(ωc/p2), ``a`` then its dominant pole p1; without it p2 = ∞ costs nothing.
    Valid for one gain crossover (both loops have one: |L| falls monotonically).

    Examples
    --------
    >>> round(phase_budget_deg(40.0, 40.0, 45.0, 0.0), 9)
    90.0
    >>> round(phase_budget_deg(40.0, 40.0, 40.0, 0.0, second_pole_rad_s=40.0), 9)
    45.0
    """
    lag = math.degrees(math.atan(crossover_rad_s / a) - math.atan(crossover_rad_s / z))
    second = math.degrees(math.atan(crossover_rad_s / second_pole_rad_s))
    return 90.0 - lag - second - math.degrees(crossover_rad_s * delay_s)


def second_order_phase_budget_deg(
    z: float, wn_rad_s: float, zeta: float, crossover_rad_s: float, delay_s: float
) -> float:
    """Return PM = 90° + atan(ωc/z) − arg(ωn² − ωc² + j 2ζωn ωc) − ωc τ, in degrees.

    The phase budget of the PI on k0 ωn²/(s² + 2ζωn s + ωn²) e^(−sτ), real poles or a
    complex pair alike: the plant's lag is the angle of its denominator at jωc, continuous
    in ωc (its imaginary part 2ζωn ωc is positive). For real poles p1, p2 it equals
    :func:`phase_budget_deg` with ``second_pole_rad_s`` (atan(ωc/p1) + atan(ωc/p2)).

    Examples
    --------
    >>> wn, zeta = 80.0, 1.25  # the real poles 40 and 160 rad/s
    >>> a = second_order_phase_budget_deg(30.0, wn, zeta, 50.0, 0.002)
    >>> b = phase_budget_deg(30.0, 40.0, 50.0, 0.002, second_pole_rad_s=160.0)
    >>> abs(a - b) < 1e-12
    True
    """
    w = crossover_rad_s
    lag = math.atan2(2.0 * zeta * wn_rad_s * w, wn_rad_s * wn_rad_s - w * w)
    return 90.0 + math.degrees(math.atan(w / z) - lag - w * delay_s)


def _margins(pi: Any, plant: Any, extra_delay_s: float = 0.0) -> Any:
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop

    return margins(RationalLoop.from_pi(pi, plant, extra_delay_s=extra_delay_s))


def design_choice(result: PipelineResult) -> DesignChoice:
    """Return 4.1's rationale: the design's objective, safety, and its own binding list.

    Each binding spec is placed at the plant of the box where it is worst (the design's
    own check of the box, :func:`motorloop.optimize.box.box_figures`), or at the nominal
    loop plant when the design had no box.
    """
    done = result.need_design("run")
    inputs, design = done.inputs, done.design
    specs = inputs.specs
    tight = specs.tightened(inputs.safety)
    plant_box = inputs.plant_box()
    plant = inputs.loop_plant
    if plant_box is not None:
        from motorloop.optimize.box import box_figures

        worst, where = box_figures(plant_box, design.k1, design.z, specs)
        k0_range, a_range = plant_box.k0_range, plant_box.a_range
    else:
        worst, where = design.figures, {}
        k0_range, a_range = (plant.k0,) * 2, (plant.a,) * 2
    binding = []
    for name in getattr(design, "binding", ()):
        attribute, _ = _FIGURE[name]
        k0, a = where.get(name, (plant.k0, plant.a))
        binding.append(
            BindingSpec(
                name,
                k0,
                a,
                float(getattr(worst, attribute)),
                float(getattr(specs, _REQUIRED[name])),
                float(getattr(tight, _REQUIRED[name])),
                at_corner=plant_box is not None and k0 in k0_range and a in a_range,
            )
        )
    return DesignChoice(
        objective=str(getattr(design, "objective", "ki")),
        semantics=str(specs.semantics.value),
        safety=float(inputs.safety),
        on_box=plant_box is not None,
        k0_range=(float(k0_range[0]), float(k0_range[1])),
        a_range=(float(a_range[0]), float(a_range[1])),
        binding=tuple(binding),
        k1=float(design.k1),
    )


def overshoot_facts(
    result: PipelineResult, *, overshoot_free_percent: float, overshoot_at_delay_percent: float
) -> OvershootFacts:
    """Return the phase budget of the designed loop at ωc, without and with the required delay.

    The overshoots are the model runs' (the sweep's design row, the 4.6 run at the
    required delay): they are what the text explains, not computed here.
    """
    from motorloop.reports.discussion_runs import rule_of_thumb_overshoot_percent

    done = result.need_design("run")
    inputs, pi = done.inputs, done.controller
    plant, tau = inputs.loop_plant, inputs.specs.delay_s
    free, delayed = _margins(pi, plant), _margins(pi, plant, tau)
    wc = float(free.gain_crossover_rad_s)
    return OvershootFacts(
        z=pi.z,
        a=plant.a,
        crossover_rad_s=wc,
        phase_margin_deg=float(free.phase_margin_deg),
        mismatch_lag_deg=math.degrees(math.atan(wc / plant.a) - math.atan(wc / pi.z)),
        loop_delay_s=plant.delay_s,
        delay_s=tau,
        pm_at_delay_deg=float(delayed.phase_margin_deg),
        overshoot_free_percent=overshoot_free_percent,
        overshoot_at_delay_percent=overshoot_at_delay_percent,
        rule_overshoot_percent=rule_of_thumb_overshoot_percent(float(delayed.phase_margin_deg)),
    )


def plant_gain_facts(result: PipelineResult, runs: Any) -> PlantGainFacts | None:
    """Return the model's loop and the plant's (its small-signal gain) at the runs' delay.

    ``runs`` are the closed-loop runs of 4.4 (``ClosedLoopRun``); the run with the
    largest delay is explained. None without a staircase's static map
    (the plant's small-signal gain), without runs, or without the run stage's setting.
    """
    model = result.model
    static = getattr(getattr(model, "facts", None), "static", None)
    measured = [r for r in runs or () if r.metrics is not None and r.metrics_sim is not None]
    if static is None or not measured or result.studies is None:
        return None
    run = max(measured, key=lambda r: r.delay_s)
    done = result.need_design("run")
    pi, plant = done.controller, done.inputs.loop_plant
    bench = replace(plant, k0=float(static.gain))
    return PlantGainFacts(
        model_k0=plant.k0,
        plant_gain=float(static.gain),
        delay_s=float(run.delay_s),
        model_crossover_rad_s=float(_margins(pi, plant).gain_crossover_rad_s),
        plant_crossover_rad_s=float(_margins(pi, bench).gain_crossover_rad_s),
        model_pm_at_delay_deg=float(_margins(pi, plant, run.delay_s).phase_margin_deg),
        plant_pm_at_delay_deg=float(_margins(pi, bench, run.delay_s).phase_margin_deg),
        plant_overshoot_percent=float(run.metrics.overshoot_percent),
        model_overshoot_percent=float(run.metrics_sim.overshoot_percent),
        u_peak_v=float(run.metrics.u_peak_v),
        u_limit_v=float(result.studies.setting.saturation_v),
    )
