"""The compliance table (guide 4.1, 4.3): the verifier's worst cases and what goes beside.

:func:`compliance_rows` turns a :class:`~motorloop.verify.VerificationReport` into the
report's rows: every spec's worst case over the uncertainty set, on the loop that
carries the implementation delay; Ms and the disk margin; the exact sampled loop; and
the measured points.
"""

from __future__ import annotations

from typing import Any

from motorloop.app.results import DesignInputs
from motorloop.reports.content import SpecRow
from motorloop.specs import SPEC_TABLE

__all__ = [
    "compliance_rows",
    "check_rows",
    "measured_rows",
    "recommended_rows",
    "sampled_rows",
    "steady_state_row",
    "SPEC_ROWS",
]

#: Spec name -> (row label, relation, unit) in the compliance table: the one spec table's.
SPEC_ROWS = {name: (e.label, e.sense, e.unit) for name, e in SPEC_TABLE.items()}


def compliance_rows(
    inputs: DesignInputs,
    controller: Any,
    report: Any,
    frequency_data: Any = None,
    recommended: Any = None,
) -> tuple[SpecRow, ...]:
    """Return the compliance table's rows for ``controller`` and its verification.

    Parameters
    ----------
    inputs : DesignInputs
        What the design was computed from (the loop plant, specs, implementation delay).
    controller : PIController
        The design.
    report : VerificationReport
        The verifier's report over the uncertainty set, on ``inputs.loop_plant``.
    frequency_data : FrequencyData, optional
        The measured points, for the rows judged on them.
    recommended : tuple of (str, plant), optional
        The model comparison's recommended model (its name and plant) when the design was
        not computed on it: the specs are judged on it too, with its exact delay, and
        count in the verdict (issue 29).
    """
    from motorloop.verify.rational import RationalLoop

    plant = inputs.loop_plant
    rational = RationalLoop.from_pi(controller, plant)
    rows = [steady_state_row((rational.num, rational.den))]
    rows += check_rows(report.checks, _where(inputs))
    rows += _unbounded_rows(plant, controller, inputs.specs, report)
    rows += _sampled_rows(inputs, controller)
    if recommended is not None:
        rows += recommended_rows(inputs, controller, *recommended)
    if frequency_data is not None:
        rows += measured_rows(frequency_data, controller, inputs)
    return tuple(rows)


def steady_state_row(coefficients: tuple[Any, Any]) -> SpecRow:
    """Return the row of |1/(1 + L(0))| from the loop's (num, den), highest power first.

    It is 0 exactly when K has s = 0 as a pole (the den's constant term is then 0).
    """
    num, den = coefficients
    ess = abs(den[-1] / (den[-1] + num[-1]))
    return SpecRow("steady-state error to a step, 1/(1 + L(0))", "<=", 0.0, ess, "", -ess, ess == 0)


def check_rows(checks: Any, where: str, *, counted: bool = True) -> list[SpecRow]:
    """Return one row per verifier check (its worst value), labelled ``label (where)``.

    ``checks`` are a verification's (``name``, ``required``, ``worst``, ``worst_margin``,
    ``passed``): :func:`~motorloop.verify.verification.verify_design`'s or
    :func:`~motorloop.verify.loop_box.verify_loop`'s. ``counted`` False marks the rows of
    a design not used (shown for comparison, left out of the verdict).
    """
    rows = []
    for check in checks:
        label, relation, unit = SPEC_ROWS.get(check.name, (check.name, ">=", ""))
        rows.append(
            SpecRow(
                f"{label} ({where})",
                relation,
                check.required,
                check.worst,
                unit,
                check.worst_margin,
                check.passed,
                counted=counted,
            )
        )
    return rows


def _where(inputs: DesignInputs) -> str:
    box = "worst over the box" if inputs.box is not None else "nominal plant"
    impl = inputs.implementation.total_s
    return f"{box}; loop with the {impl * 1e3:.4g} ms implementation delay" if impl else box


def _measured_specs(inputs: DesignInputs) -> Any:
    """Return the specs of a design on the measured points (no implementation delay in them).

    The points are the plant alone, so the implementation delay joins the tolerated one.
    """
    from dataclasses import replace

    specs = inputs.specs
    return replace(specs, delay_s=specs.delay_s + inputs.implementation.total_s)


def _unbounded_rows(plant: Any, controller: Any, specs: Any, report: Any) -> list[SpecRow]:
    """Ms and the disk margin of the nominal loop, shown even when no spec bounds them."""
    import math

    from motorloop.verify.margin_report import nominal_figures

    figures = nominal_figures(plant, controller, specs, report.semantics)
    values = {"ms": figures["sensitivity_peak"], "disk": figures["disk_margin"]["alpha"]}
    checked = {c.name for c in report.checks}
    rows = []
    for name, value in values.items():
        if name in checked:
            continue
        label, relation, unit = SPEC_ROWS[name]
        rows.append(
            SpecRow(f"{label} (nominal, no bound)", relation, math.nan, value, unit, math.nan, True)
        )
    return rows


def _sampled_rows(inputs: DesignInputs, controller: Any) -> list[SpecRow]:
    """PM and delay margin of the exact sampled loop beside the continuous approximation.

    The sampled loop holds the output for T (ZOH, exact) and computes it one sample late;
    the continuous approximation carries the implementation delay T/2 + T instead
    (:class:`~motorloop.loopdelay.ImplementationDelay`).
    """
    from motorloop.verify.margin_engine import margins
    from motorloop.verify.rational import RationalLoop
    from motorloop.verify.sampled import discrete_margins
    from motorloop.verify.zoh import sampled_pi_loop

    impl = inputs.implementation
    t = impl.sample_period_s
    loop = sampled_pi_loop(inputs.nominal, controller, t, computation_delay_s=impl.computation_s)
    sampled = discrete_margins(loop)
    continuous = margins(RationalLoop.from_pi(controller, inputs.loop_plant))
    period = f"T = {t * 1e3:g} ms, Tustin, one sample of computation"
    with_delay = f"continuous with the {impl.total_s * 1e3:.4g} ms implementation delay"
    return sampled_rows(sampled, continuous, period, with_delay)


def sampled_rows(sampled: Any, continuous: Any, period: str, with_delay: str) -> list[SpecRow]:
    """Return the sampled loop's PM and delay-margin rows, the continuous figures beside.

    ``sampled`` are :func:`~motorloop.verify.sampled.discrete_margins`, ``continuous``
    the continuous loop's margins; ``period`` and ``with_delay`` say what each loop is.
    """
    import math

    return [
        SpecRow(
            f"phase margin of the sampled loop ({period}; {with_delay}: "
            f"{continuous.phase_margin_deg:.4g} deg)",
            ">=",
            math.nan,
            sampled.phase_margin_deg,
            "deg",
            math.nan,
            bool(sampled.stable),
        ),
        SpecRow(
            f"delay margin of the sampled loop ({period}; {with_delay}: "
            f"{continuous.delay_margin_s:.4g} s)",
            ">=",
            math.nan,
            sampled.delay_margin_s,
            "s",
            math.nan,
            bool(sampled.stable),
        ),
    ]


def measured_rows(data: Any, controller: Any, inputs: DesignInputs) -> list[SpecRow]:
    """Return the data-driven design on the measured points beside the model-based one.

    Guide question 4.1 from Table 1 alone. Both are judged on the measured points
    themselves (:mod:`motorloop.verify.frd`): what the model-based controller achieves
    there, and what a design on the points alone (the same specs) gets.
    """
    import math

    import numpy as np

    from motorloop.errors import MotorloopError
    from motorloop.optimize.loop_design import design_measured
    from motorloop.verify.frd import MeasuredLoop, frd_margins

    specs, impl_s = _measured_specs(inputs), inputs.implementation.total_s

    def on_points(pi: Any) -> Any:
        def k(w: Any) -> Any:
            jw = 1j * np.asarray(w)
            # The points are the plant alone; the loop adds the implementation delay.
            return pi.k1 * (jw + pi.z) / (pi.z * jw) * np.exp(-jw * impl_s)

        return frd_margins(MeasuredLoop.from_frequency_data(data, controller=k))

    model_based = on_points(controller)
    rows = [
        SpecRow(
            f"phase margin on the measured points, this design (k1 = {controller.k1:.4g}, "
            f"z = {controller.z:.4g}; ± {model_based.uncertainty.phase_margin_deg:.2g} deg)",
            ">=",
            math.nan,
            model_based.phase_margin_deg,
            "deg",
            math.nan,
            model_based.bode_stable,
        )
    ]
    try:
        driven = design_measured(data, specs)
    except MotorloopError as err:
        reason = str(err).split(";")[0]
        rows.append(
            SpecRow(
                f"data-driven design on the points: {reason} (for information)",
                ">=",
                math.nan,
                math.nan,
                "",
                math.nan,
                True,
            )
        )
        return rows
    pi = driven.controller
    rows.append(
        SpecRow(
            f"k1 of the data-driven design on the points alone (z = {pi.z:.4g}; PM "
            f"{driven.figures['phase_margin_deg']:.4g} deg there)",
            ">=",
            math.nan,
            pi.k1,
            "V/rad",
            math.nan,
            True,
        )
    )
    return rows


def recommended_rows(inputs: DesignInputs, controller: Any, name: str, plant: Any) -> list[SpecRow]:
    """Return the specs judged on the recommended model ``plant`` (its exact delay).

    The loop is :class:`~motorloop.loop.Loop` on ``plant`` with the implementation delay,
    its margins those of :func:`~motorloop.verify.loop_engine.loop_margins` (any plant
    kind, the dead time exact). Under the lab semantics the PM and GM are without the
    tolerated delay and the delay margin must exceed it; under the robust semantics the
    PM and GM are taken with it.
    """
    from motorloop.loop import Loop
    from motorloop.specs import Semantics
    from motorloop.verify.loop_engine import loop_margins

    specs = inputs.specs
    loop = Loop(plant, controller, implementation=inputs.implementation)
    robust = specs.semantics == Semantics.ROBUST
    m = loop_margins(loop, extra_delay_s=specs.delay_s if robust else 0.0)
    where = f"on the recommended {name} model, its exact delay"
    pm, gm_db, tau = m.phase_margin_deg, m.gain_margin_db, m.delay_margin_s
    stable = tau > 0  # the engines' delay margin is 0 for an unstable loop
    pm_ok = stable and pm >= specs.pm_deg
    gm_ok = stable and gm_db >= specs.gm_db
    need = 0.0 if robust else specs.delay_s
    tau_ok = stable and tau >= need
    return [
        SpecRow(f"phase margin ({where})", ">=", specs.pm_deg, pm, "deg", pm - specs.pm_deg, pm_ok),
        SpecRow(
            f"gain margin ({where})", ">=", specs.gm_db, gm_db, "dB", gm_db - specs.gm_db, gm_ok
        ),
        SpecRow(f"delay margin ({where})", ">=", need, tau, "s", tau - need, tau_ok),
    ]
