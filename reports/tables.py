"""The sentences and tables of each data section, shared by the PDF and HTML writers.

Each function returns a :class:`~motorloop.reports.prose.Paragraph` (text, inline math
and references to the figures and tables), or a table as (header, rows) of cells, each
plain text or a Paragraph; the writers only escape and lay them out, so the two
formats always say the same thing.
"""

from __future__ import annotations

import math
from typing import Any, TypeAlias

import sympy as sp

from motorloop.reports.content import Identification
from motorloop.reports.layout import (
    disagreement_percent,
    fmt,
    fmt_db,
    fmt_deg,
    spec_verdict,
    value_of,
)
from motorloop.reports.mathify import mathify
from motorloop.reports.prose import Math, Paragraph, Ref, Segment, para, sym

__all__ = [
    "Table",
    "step_fit_text",
    "plant_bode_text",
    "comparison_text",
    "table1_text",
    "nyquist_text",
    "loop_bode_text",
    "closed_loop_text",
    "plant_kind",
    "delay_text",
    "compliance_text",
    "controller_text",
    "sweep_text",
    "drop_empty_columns",
    "table1_table",
    "identification_table",
    "compliance_table",
    "sweep_table",
    "sweep_flags",
    "closed_loop_table",
    "appendix_text",
    "appendix_listing_lines",
]

#: A cell: plain text, or a paragraph with inline math.
Cell: TypeAlias = str | Paragraph
#: A table: its header cells and its rows of cells.
Table: TypeAlias = tuple[list[Cell], list[list[Cell]]]


def drop_empty_columns(table: Table) -> Table:
    """Return ``table`` without the columns whose every row is empty or "–"."""
    header, body = table
    keep = [
        i
        for i in range(len(header))
        if not body or any(not (isinstance(r[i], str) and r[i] in ("", "–")) for r in body)
    ]
    return [header[i] for i in keep], [[r[i] for i in keep] for r in body]


def step_fit_text(d: Any) -> Paragraph:
    """Return the step-identification sentence (question 3.3)."""
    return para(
        f"From the {fmt(d.step_v)} V step (",
        Ref("fig-step_fit"),
        "): ",
        *value_of("k_0", d.k0, "(rad/s)/V"),
        " (least squares) and ",
        *value_of("a", d.a, "rad/s"),
        ", a time constant ",
        Math(1 / sym("a")),
        f" = {fmt(1e3 / d.a)} ms"
        + (
            f", so 63.2 % is reached θ + 1/a = {fmt(1e3 * (d.delay_s + 1 / d.a))} ms "
            "after the step."
            if d.delay_s > 0
            else " after the step."
        ),
    )


def plant_bode_text(d: Any) -> Paragraph:
    """Return what the measured points' asymptotes give (question 3.5)."""
    return para(
        "The asymptotes drawn through the measured points (",
        Ref("fig-plant_bode"),
        f") give a low-frequency level of {fmt(d.lf_gain_db)} dB, hence ",
        *value_of("k_0", 10 ** (d.lf_gain_db / 20), "(rad/s)/V"),
        ", and the corner ",
        *value_of("a", d.corner_rad_s, "rad/s"),
        ".",
    )


def table1_text(rows: Any) -> Paragraph:
    """Return the sentence that introduces the guide's Table 1 (question 3.4)."""
    low, high = min(r.frequency_hz for r in rows), max(r.frequency_hz for r in rows)
    return para(
        Ref("tab-table1"),
        f" lists the {len(rows)} measured sine responses, from {fmt(low)} Hz to "
        f"{fmt(high)} Hz: amplitudes and gain.",
    )


def nyquist_text(d: Any) -> Paragraph:
    """Return the sentence that introduces the Nyquist figure (question 4.1)."""
    return para(
        Ref("fig-nyquist"),
        " shows the Nyquist diagram of the loop; the phase margin is the angle at which "
        f"it crosses the unit circle, {fmt_deg(d.phase_margin_deg)} from the critical point.",
    )


def comparison_text(ids: tuple[Identification, ...]) -> Paragraph:
    """Return where the estimates are, and how far the last is from the first."""
    levels = ", ".join(sorted({f"{100 * i.confidence:g} %" for i in ids}))
    lead: tuple[Segment, ...] = (
        Ref("tab-identification"),
        f" lists the {'estimates' if len(ids) > 1 else 'estimate'} with "
        f"{levels} confidence intervals.",
    )
    diff = disagreement_percent(ids)
    if not diff:
        return para(*lead)
    return para(
        *lead,
        f" The {ids[-1].method} estimate differs from the {ids[0].method} estimate by "
        f"{_signed(diff['k0'])} % in ",
        Math(sym("k_0")),
        f" and {_signed(diff['a'])} % in ",
        Math(sym("a")),
        ".",
    )


def _signed(value: float) -> str:
    return ("+" if value > 0 else "") + fmt(value, 3)


def loop_bode_text(d: Any) -> Paragraph:
    """Return the loop's crossover and margins (question 4.1), with and without its delay."""
    margins = (
        *value_of("omega_c", d.crossover_rad_s, "rad/s", 4),
        f", phase margin {fmt_deg(d.phase_margin_deg)}, gain margin {fmt_db(d.gain_margin_db)}",
    )
    if not d.implementation_delay_s:
        return para(Ref("fig-loop_bode"), ": crossover ", *margins, ".")
    dead = d.plant_dead_time_s
    plant = f" besides the model's {fmt(dead * 1e3)} ms dead time" if dead else ""
    return para(
        f"The loop carries a {d.implementation_text} implementation delay{plant}. With it (",
        Ref("fig-loop_bode"),
        "): crossover ",
        *margins,
        f". Without it: phase margin {fmt_deg(d.delay_free_phase_margin_deg)}, gain margin "
        f"{fmt_db(d.delay_free_gain_margin_db)}.",
    )


#: What a plant URL's scheme is, in words: the report names the plant, not its address.
_PLANT_KINDS = {
    "sim": "the simulated lab motor",
    "serial": "the motor on the serial link",
    "emulator": "the firmware emulator",
    "avr": "the firmware running in the AVR simulator",
    "daqmx": "the motor on the DAQ card",
}


def plant_kind(url: str) -> str:
    """Return what the plant at ``url`` is, in words ("the simulated lab motor").

    Examples
    --------
    >>> plant_kind("sim://lab-motor"), plant_kind("serial:///dev/ttyACM0")
    ('the simulated lab motor', 'the motor on the serial link')
    """
    scheme = url.split("://", 1)[0].lower() if "://" in url else ""
    return _PLANT_KINDS.get(scheme, "the real plant")


def closed_loop_text(runs: Any) -> Paragraph:
    """Return what the closed-loop figure compares (question 4.4)."""
    kinds = sorted({plant_kind(r.source) for r in runs if r.source})
    plant = f" ({', '.join(kinds)})" if kinds else ""
    return para(
        Ref("fig-closed_loop"),
        f" compares the measured response{plant} with the simulation of the identified "
        "model, for the speed and the actuation.",
    )


def delay_text(d: Any) -> Paragraph:
    """Return the delay margin against the required delay (questions 4.3, 4.6)."""
    verdict = "meets" if d.delay_margin_s >= d.required_delay_s else "does not meet"
    impl = d.implementation_delay_s
    beyond = f" beyond the loop's {fmt(impl * 1e3)} ms implementation delay" if impl else ""
    return para(
        "Delay margin ",
        Math(sym("PM") / sym("omega_c")),
        f" = {fmt(d.delay_margin_s * 1e3)} ms{beyond}; the design {verdict} the required "
        f"{fmt(d.required_delay_s * 1e3)} ms (",
        Ref("fig-delay"),
        ").",
    )


def controller_text(k: Any) -> Paragraph:
    """Return the sentence before the controller's continuous and discrete forms."""
    method = "Tustin" if k.method == "tustin" else "backward Euler"
    e, r, y = sym("e"), sym("r"), sym("y")
    return para(
        f"Continuous form, and the discrete form by {method} at ",
        Math(sym("T")),
        f" = {fmt(k.sample_period_s * 1e3)} ms (",
        Math(sp.Eq(e, r - y, evaluate=False)),
        " in rad/s, ",
        Math(sym("u")),
        " in V):",
    )


def compliance_text(rows: Any) -> Paragraph:
    """Return the sentence that introduces the compliance table."""
    total, failed = spec_verdict(rows)
    verdict = "all pass" if not failed else f"{len(failed)} fail"
    return para(
        Ref("tab-compliance"),
        f" checks the design against the specs: {total - len(failed)} of {total} met ({verdict}).",
    )


def sweep_text(study: Any) -> Paragraph:
    """Return the sentence that introduces the sweep table and figure (question 4.5)."""
    return para(
        Ref("tab-sweep"),
        " gives the step metrics of each controller; ",
        Ref("fig-sweep"),
        " shows their responses (",
        Math(sym("k_1")),
        " varied on the left, ",
        Math(sym("z")),
        " on the right).",
    )


def table1_table(rows: Any) -> Table:
    """Return the guide's Table 1: frequency, amplitudes and gain (question 3.4)."""
    unit = rows[0].output_unit if rows else "rad/s"
    header: list[Cell] = [
        "#",
        "frequency (Hz)",
        "frequency (rad/s)",
        "input amplitude (V)",
        f"output amplitude ({unit})",
        "gain (dB)",
    ]
    body: list[list[Cell]] = [
        [
            str(i + 1),
            fmt(r.frequency_hz),
            fmt(r.frequency_rad_s),
            fmt(r.input_amplitude_v),
            fmt(r.output_amplitude),
            fmt(r.gain_db),
        ]
        for i, r in enumerate(rows)
    ]
    return header, body


def identification_table(ids: Any) -> Table:
    """Return the identified models with their intervals (question 3.5)."""
    level = f"{100 * ids[0].confidence:g} % CI" if ids else "CI"
    header: list[Cell] = [
        "method",
        para(Math(sym("k_0")), " ((rad/s)/V)"),
        level,
        para(Math(sym("a")), " (rad/s)"),
        level,
        "fit (%)",
        "note",
    ]
    body: list[list[Cell]] = [
        [
            i.method,
            fmt(i.k0.value),
            f"[{fmt(i.k0.ci_low)}, {fmt(i.k0.ci_high)}]",
            fmt(i.a.value),
            f"[{fmt(i.a.ci_low)}, {fmt(i.a.ci_high)}]",
            fmt(i.fit_percent, 3),
            mathify(i.note) if i.note else "",
        ]
        for i in ids
    ]
    return drop_empty_columns((header, body))


_RELATIONS = {">=": "≥", "<=": "≤"}
_UNITS = {"deg": "°"}


def _with_unit(value: str, unit: str) -> str:
    unit = _UNITS.get(unit, unit)
    if not unit or value == "–":
        return value
    return f"{value}{unit}" if unit == "°" else f"{value} {unit}"


def _result(r: Any) -> str:
    """PASS, FAIL, or – without a bound; a row that does not count says so."""
    if math.isnan(r.required):
        return "–"
    verdict = "PASS" if r.passed else "FAIL"
    return verdict if getattr(r, "counted", True) else f"{verdict} (not counted)"


def compliance_table(rows: Any) -> Table:
    """Return the spec-compliance table: spec, required, achieved, margin, result."""
    header: list[Cell] = ["spec", "required", "achieved", "margin", "result"]
    body: list[list[Cell]] = [
        [
            mathify(r.spec),
            "–"
            if math.isnan(r.required)
            else f"{_RELATIONS[r.relation]} {_with_unit(fmt(r.required), r.unit)}",
            _with_unit(fmt(r.achieved), r.unit),
            _with_unit(fmt(r.margin), r.unit),
            _result(r),
        ]
        for r in rows
    ]
    return header, body


#: Below this overshoot (in %) a response is monotone: no overshoot, no peak time.
_NO_OVERSHOOT_PERCENT = 0.05


def sweep_table(study: Any) -> Table:
    """Return the step metrics of every controller of the k1 and z sweeps (question 4.5).

    An overshoot below 0.05 % is printed as 0 and the peak time of such a monotone
    response as "–" (it has no peak). The actuation's energy is that of its transient,
    the integral of (u − u∞)²: the integral of u² only grows with the record's length,
    because u settles at the voltage that holds the speed. The last column flags rows
    below the PM spec and rows whose actuation saturates; the source column is kept only
    when the cases come from different sources.
    """
    u, u_inf = sym("u"), sym("u_∞")
    header: list[Cell] = [
        "source",
        para(Math(sym("k_1")), " (V/rad)"),
        para(Math(sym("z")), " (rad/s)"),
        para(Math(sym("omega_c")), " (rad/s)"),
        "PM (°)",
        "overshoot (%)",
        "peak time (s)",
        para(Math(sym("u_max")), " (V)"),
        para(Math(u_inf), " (V)"),
        para(Math(sp.Integral((u - u_inf) ** 2, sym("t"))), " (V²s)"),
        "flags",
    ]
    cases = (*study.k1_cases, *study.z_cases)
    body: list[list[Cell]] = [_sweep_row(k, study.required_pm_deg) for k in cases]
    if len({k.source for k in cases}) <= 1:
        header, body = header[1:], [row[1:] for row in body]
    return header, body


def sweep_flags(case: Any, required_pm_deg: float) -> str:
    """Return the flags of one sweep row: below the PM spec, saturated; "" when neither."""
    flags = []
    if case.phase_margin_deg < required_pm_deg:
        flags.append(f"PM < {fmt(required_pm_deg)}°")
    if case.saturated:
        flags.append("saturates")
    return ", ".join(flags)


def _sweep_row(k: Any, required_pm_deg: float) -> list[Cell]:
    monotone = not k.overshoot_percent >= _NO_OVERSHOOT_PERCENT
    return [
        k.source or "–",
        fmt(k.k1),
        fmt(k.z),
        fmt(k.crossover_rad_s, 3),
        fmt(k.phase_margin_deg, 3),
        "0" if monotone else fmt(k.overshoot_percent, 3),
        "–" if monotone else fmt(k.peak_time_s, 3),
        fmt(k.u_max_v, 3),
        fmt(k.u_final_v, 3),
        fmt(k.u_transient_energy_v2_s, 3),
        sweep_flags(k, required_pm_deg),
    ]


def closed_loop_table(runs: Any) -> Table | None:
    """Return the step metrics of every closed-loop run, plant and model (question 4.4).

    None when no run carries metrics.
    """
    header: list[Cell] = [
        "run",
        "response",
        "rise time (ms)",
        "settling time (ms)",
        "overshoot (%)",
        "u peak (V)",
        "steady u (V)",
    ]
    body = []
    for run in runs:
        for who, m in (("plant", run.metrics), ("model", run.metrics_sim)):
            if m is None:
                continue
            body.append(
                [
                    run.label,
                    who,
                    fmt(1e3 * m.rise_time_s, 3),
                    fmt(1e3 * m.settling_time_s, 3),
                    fmt(m.overshoot_percent, 3),
                    fmt(m.u_peak_v, 3),
                    fmt(m.u_final_v, 3),
                ]
            )
    return (header, body) if body else None


def appendix_text(appendix: Any) -> Paragraph:
    """Return what the output folder holds and what its ``reproduce.sh`` does."""
    held = ", ".join(sorted({p.split("/")[0] + ("/" if "/" in p else "") for p in appendix.files}))
    files = f"the files it was computed from ({held}) and " if held else ""
    return para(
        f"The report's folder holds {files}reproduce.sh, which runs the "
        f"{len(appendix.commands)} commands below, each with --json into repro/ under its "
        "name, and says above each which table or figure it reproduces; a number that "
        "several commands pass is named once, at full precision. sh reproduce.sh --check "
        "then compares every number with report.json and exits 1 naming any that differs "
        "by more than half a unit of its last printed digit (solver results: relatively "
        "1e-6)."
    )


def appendix_listing_lines(appendix: Any) -> tuple[str, ...]:
    """Return the appendix's code: the named numbers, then ``name  command`` per line."""
    from motorloop.reports.reproduce import compact_listing

    listing = compact_listing(appendix.commands)
    pairs = [f"{name}={value}" for name, value in listing.variables]
    numbers = [" ".join(pairs[i : i + 4]) for i in range(0, len(pairs), 4)]
    width = max((len(name) for name, _ in listing.lines), default=0)
    return (*numbers, *(f"{name:<{width}}  {line}" for name, line in listing.lines))
