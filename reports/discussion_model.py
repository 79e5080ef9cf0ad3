"""The discussion of the introduction and chapters 2 and 3, written from this run's facts.

Every sentence is conditional on the numbers it states: the L/R check of question 2.1
says "holds" or "fails" from :func:`motorloop.derivation.validity.check_reduction`,
the step-against-frequency paragraph says "agree" or "disagree" from the two 95 %
intervals, and so on. Numbers go through :func:`motorloop.reports.layout.fmt`, the
formatter of the tables, so the text and Table 2 print the same digits. The facts of
chapter 3 come from :func:`motorloop.app.facts_model.identify_facts`.
"""

from __future__ import annotations

import math
from typing import Any

import sympy as sp

from motorloop.derivation.symbols import J, Ke, Kn, R, a, b, k0, t, w
from motorloop.derivation.symbols import L as L_H
from motorloop.reports.layout import fmt
from motorloop.reports.prose import Math, Paragraph, Ref, para, sym

__all__ = ["derive_discussion", "identify_discussion", "operating_point_paragraph", "MODEL_NAMES"]

#: adequacy candidate -> words.
MODEL_NAMES = {
    "first-order": "first order",
    "fopdt": "first order with dead time",
    "second-order": "second order (two real poles)",
}
#: Relative gap below which two estimates are said to agree in the text.
_AGREE = 0.05
#: dB within which the model's level is said to sit on the measured points.
_LEVEL_DB = 0.3
#: Relative gap between the model's and the measured corner worth a sentence.
_CORNER = 0.2

_A = sym("A")
_OMEGA = sp.Function("omega")
_UNIT_K0 = " (rad/s)/V"
_K = sym("k")
_D = sym("d")
K0, A_ = Math(k0), Math(a)


def _num(value: float, digits: int = 4) -> sp.Expr:
    """Return the number as :func:`fmt` rounds it, as SymPy (an integer prints bare)."""
    r = float(f"{value:.{digits}g}")
    return sp.Integer(int(r)) if r.is_integer() else sp.Float(r)


def _eq(lhs: Any, value: float, digits: int = 4) -> Math:
    """Inline ``lhs = value``, unevaluated (a positive symbol never equals a number)."""
    return Math(sp.Eq(lhs, _num(value, digits), evaluate=False))


def _pct(x: float) -> str:
    """Return a signed percentage, three significant digits, true minus."""
    return ("+" if x > 0 else "") + fmt(100.0 * x, 3) + " %"


def _interval(ci: tuple[float, float]) -> str:
    return f"[{fmt(ci[0])}, {fmt(ci[1])}]"


# Introduction and chapter 2 ---------------------------------------------------------


def _specs_text(specs: Any) -> list[Any]:
    items: list[Any] = [
        f"phase margin ≥ {fmt(specs.pm_deg)}°, gain margin ≥ {fmt(specs.gm_db)} dB, zero "
        "steady-state error to a step, ",
        Math(sp.Abs(sym("K") * sym("G"))),
        f" ≤ {fmt(specs.hf_gain_db)} dB for ",
        Math(sp.Gt(w, _num(specs.hf_factor) * a)),
        f" (requisite iv) and stability with a loop delay of {fmt(1e3 * specs.delay_s)} ms (4.6)",
    ]
    if specs.ms_max is not None:
        items.append(f", sensitivity peak ≤ {fmt(specs.ms_max)}")
    if specs.disk_margin_min is not None:
        items.append(f", disk margin ≥ {fmt(specs.disk_margin_min)}")
    return items


def _simulated(project: Any) -> bool:
    """Whether the project's experiments run on the simulated motor (its constants given)."""
    return project.motor is not None and project.plant_url.startswith("sim://")


def _identified_from(project: Any) -> str:
    """Return what chapter 3 identifies from, as the project holds it."""
    if _simulated(project):
        return "a step and a frequency response"
    step, sines = project.step_data is not None, len(project.sine_data) >= 2
    held = {
        (True, True): "a recorded step and a recorded frequency response",
        (True, False): "a recorded step alone (no sine data: add [[data.sine]] tables to "
        "motorloop.toml for 3.4 and 3.5)",
        (False, True): "a recorded frequency response alone (no step log: add [data.step] "
        "to motorloop.toml for 3.3)",
    }
    return held.get((step, sines), "no data")


def _run_on(project: Any) -> str:
    """Return what chapter 4 verifies and runs the design on, as the project holds it."""
    if _simulated(project):
        return "verifies it and runs it"
    return (
        "verifies it on the identified model (chapter 4). There is no closed-loop log of "
        "the motor: chapter 4 simulates the identified model, not the motor, and 4.4 "
        "compares nothing with the bench"
    )


def _and_pid(project: Any) -> str:
    """Say that the project asks for a PID beside the lab's PI (``[design] controller``)."""
    if getattr(project, "controller", "pi") != "pid":
        return ""
    return " and, as the project asks, a PID with a filtered derivative on the same specs"


def _intro(project: Any) -> tuple[Paragraph, ...]:
    g = Math(sp.Eq(sym("G"), k0 * a / (sym("s") + a)))
    aims = para(
        "This report follows the laboratory guide Speed Control of a DC Motor: it models the "
        "motor and its load gear (chapter 2), identifies the first-order model ",
        g,
        f" from {_identified_from(project)} (chapter 3), and designs a PI speed "
        f"controller by loop shaping{_and_pid(project)}, {_run_on(project)}"
        + (" (chapter 4)." if _simulated(project) else "."),
    )
    if project.motor is not None:
        m = project.motor
        where = (
            "a simulation of this motor with its inductance, dry friction, driver dead zone "
            "and a noisy, quantised tachometer"
            if project.plant_url.startswith("sim://")
            else "the plant at the bench"
        )
        motor = para(
            "The motor has ",
            _eq(R, m.resistance_ohm),
            " Ω, ",
            _eq(L_H, 1e3 * m.inductance_h),
            " mH, ",
            _eq(Ke, m.ke_v_s_rad),
            " V s/rad, ",
            _eq(Kn, m.kn_nm_a),
            " N m/A, ",
            _eq(J, m.inertia_kg_m2),
            " kg m² and ",
            _eq(b, m.friction_nm_s_rad),
            f" N m s/rad; the experiments run on {where}.",
        )
    else:
        n = len(project.sine_data)
        logs = ("a recorded step" if project.step_data else "no step log") + (
            f" and {n} recorded sine responses" if n else ""
        )
        motor = para(
            f"No motor constants are given: the model is identified from {logs} alone, so "
            "chapter 2 stays symbolic."
        )
    specs = para("The hard specs are: ", *_specs_text(project.specs), ".")
    return (aims, motor, specs)


def _l_over_r(project: Any) -> tuple[Paragraph, ...]:
    if project.motor is None:
        return (
            para(
                "Without motor constants the full model's poles cannot be computed, so the "
                "assumption that ",
                Math(L_H / R),
                " is small against ",
                Math(1 / a),
                " cannot be checked here; the model-order comparison of chapter 3 tests it "
                "from the data instead (a second pole would make a second-order fit better).",
            ),
        )
    from motorloop.derivation.validity import check_reduction

    c = check_reduction(project.motor)
    slow, fast = (-p.real for p in c.full_poles[:2]) if len(c.full_poles) > 1 else (c.a_rad_s,) * 2
    verdict = (
        "within the 10 % and 5 % bounds: the assumption holds and the first-order model stands "
        "in for the full one"
        if c.valid
        else "beyond the 10 % and 5 % bounds: the inductance is not negligible and the "
        "second-order model should be used"
    )
    pair = len(c.full_poles) > 1 and c.full_poles[0].imag != 0.0
    if pair:  # no electrical and mechanical pole: one decay rate, an oscillation
        wd, wn = abs(c.full_poles[0].imag), abs(c.full_poles[0])
        poles: tuple[Any, ...] = (
            f"a complex pole pair −{fmt(slow)} ± j{fmt(wd)} rad/s (ωn = {fmt(wn)} rad/s, "
            f"ζ = {fmt(slow / wn, 3)}), against ",
            _eq(a, c.a_rad_s),
            " rad/s of the first-order model: no pole is the electrical one, as ",
            _eq(sp.Mul(a, L_H / R, evaluate=False), c.time_constant_ratio, 3),
            " is too large for the two time constants to separate; ",
            A_,
            f" lies {fmt(100 * c.pole_error, 3)} % from the pair's decay rate {fmt(slow)} "
            "rad/s and the step ",
        )
    else:
        poles = (
            f"real poles at −{fmt(slow)} and −{fmt(fast)} rad/s, against ",
            _eq(a, c.a_rad_s),
            " rad/s of the first-order model. The electrical pole is "
            f"{fmt(fast / slow, 3)} times faster than the mechanical one (",
            _eq(sp.Mul(a, L_H / R, evaluate=False), c.time_constant_ratio, 3),
            "); ",
            A_,
            f" lies {fmt(100 * c.pole_error, 3)} % from the dominant pole and the step ",
        )
    return (
        para(
            "Numerically, with this motor's constants the full model (inductance kept) has ",
            *poles,
            f"responses differ by at most {fmt(100 * c.step_error, 3)} % of ",
            K0,
            f", {verdict}.",
        ),
    )


def derive_discussion(project: Any) -> dict[str, tuple[Paragraph, ...]]:
    """Return the introduction and the numeric check of question 2.1 for ``project``."""
    return {"intro": _intro(project), "2.1": _l_over_r(project)}


# Chapter 3 ---------------------------------------------------------------------------


def _identified_pole(f: Any) -> tuple[Paragraph, ...]:
    to_pole = abs(f.model_a / f.dominant_pole_rad_s - 1)
    to_reduced = abs(f.model_a / f.reduced_a_rad_s - 1)
    nearer = (
        "the experiment sees the full model's dominant pole"
        if to_pole < to_reduced
        else "the experiment sees the reduced model's pole"
    )
    return (
        para(
            f"The identified {f.model_label} model's ",
            _eq(a, f.model_a),
            f" rad/s lies {fmt(100 * to_pole, 3)} % from the full model's dominant decay rate "
            f"{fmt(f.dominant_pole_rad_s)} rad/s (its slowest pole's real part) and "
            f"{fmt(100 * to_reduced, 3)} % from the reduced formula: {nearer}.",
        ),
    )


def _rise_time(s: Any) -> tuple[Any, ...]:
    """1/a after the step, or 1/a after the dead time θ when the model has one."""
    theta = getattr(s, "lsq_delay_s", 0.0)
    if not theta:
        return (_eq(1 / a, 1e3 / s.lsq_a),)
    return (
        _eq(1 / a, 1e3 / s.lsq_a),
        " ms after the step's ",
        _eq(sym("theta"), 1e3 * theta),
        " ms dead time",
    )


def _step_response(s: Any) -> tuple[Paragraph, ...]:
    from motorloop.derivation import compiled as c

    rise = s.lsq_k0 * s.step_v
    at_tau = s.step_v * float(c.step_response(s.lsq_k0, s.lsq_a, 1 / s.lsq_a, m=math))
    return (
        para(
            "For this run's step of ",
            _eq(_A, s.step_v),
            " V, the least-squares fit gives ",
            Math(sp.Eq(_OMEGA(sp.oo), k0 * _A)),
            f" = {fmt(rise)} rad/s above the speed before the step, and ",
            Math(sp.Eq(_OMEGA(1 / a), sp.Float(0.632) * k0 * _A)),
            f" = {fmt(at_tau)} rad/s, reached ",
            *_rise_time(s),
            " (" if getattr(s, "lsq_delay_s", 0.0) else " ms after the step (",
            Ref("fig-step_fit"),
            ").",
        ),
    )


def _bode_asymptotes(f: Any) -> tuple[Paragraph, ...]:
    from motorloop.derivation import compiled as c

    a_, k = f.model_a, f.model_k0
    level = 20 * math.log10(k)
    # The derivation's exact curves: the worst magnitude error (at a) and phase error (a/10).
    corner_gap_db = level - 20 * math.log10(float(c.plant_magnitude(k, a_, a_, m=math)))
    phase_gap_deg = -math.degrees(float(c.lag_phase(a_, a_ / 10, m=math)))
    sketch: list[Any] = [" (", Ref("fig-sketch"), ")"] if f.asymptotes is not None else []
    return (
        para(
            "For the identified model (",
            _eq(a, a_),
            " rad/s): magnitude asymptotes ",
            _eq(20 * sp.log(k0, 10), level, 3),
            " dB below ",
            A_,
            f" and −20 dB/decade above, the exact curve {fmt(corner_gap_db, 3)} dB below their "
            "corner; phase asymptotes 0° below ",
            _eq(a / 10, a_ / 10),
            " rad/s, −90° above ",
            _eq(10 * a, 10 * a_),
            f" rad/s and −45°/decade between (the exact phase within {fmt(phase_gap_deg, 3)}°)",
            *sketch,
            ". Hence ",
            K0,
            " from the level of points well below ",
            A_,
            ", and ",
            A_,
            " where the −20 dB/decade line through points well above it meets that level (3.5).",
        ),
    )


def _step_methods(s: Any, label: str, recommended: str | None) -> tuple[Paragraph, ...]:
    dk, da = s.final_value_k0 / s.lsq_k0 - 1, s.t63_a / s.lsq_a - 1
    worst = max(abs(dk), abs(da))
    cause = (
        "the record is not first order, so two points and the whole record weigh it differently"
        if recommended not in (None, "first-order")
        else "one sample read at 63 % carries its noise"
    )
    compare = (
        f"within {fmt(100 * worst, 2)} % of least squares"
        if worst <= _AGREE
        else f"{_pct(dk)} and {_pct(da)} from least squares: {cause}"
    )
    return (
        para(
            f"Methods: the final value (the settled rise over {fmt(s.step_v)} V) gives ",
            _eq(k0, s.final_value_k0),
            _UNIT_K0 + " and the 63.2 % time, ",
            _eq(sym("t_63"), 1e3 * s.t63_after_step_s),
            " ms after the step, gives ",
            _eq(a, s.t63_a),
            f" rad/s ({compare}). The least-squares fit of ",
            Math(k0 * (1 - sp.exp(-a * t))),
            f" to the whole record (fit {fmt(s.fit_percent, 3)} %) gives the numbers above, ",
            _eq(k0, s.lsq_k0),
            _UNIT_K0 + " and ",
            _eq(a, s.lsq_a),
            " rad/s, with the intervals of ",
            Ref("tab-identification"),
            f"; the design uses the {label} estimate.",
        ),
    )


def _measured_asymptotes(m: Any, label: str) -> tuple[Paragraph, ...]:
    gap = m.model_level_db - m.level_db
    if abs(gap) <= _LEVEL_DB:
        where = f"sits on the measured level (within {fmt(abs(gap), 2)} dB)"
    else:
        side = "below" if gap < 0 else "above"
        where = f"lies {fmt(abs(gap), 2)} dB {side} the measured low-frequency points"
        if label == "joint":
            where += ", because the joint fit also weighs the step record"
    off = m.model_corner_rad_s / m.corner_rad_s - 1  # the model's a against the measured
    if abs(off) > _CORNER:
        where += f"; its a is {_pct(off)} off the measured corner" + (
            ": the high points fall faster than one pole allows (a second pole or a delay)"
            if off > 0
            else ""
        )
    lows = ", ".join(fmt(x) for x in m.low_w_rad_s)
    highs = ", ".join(fmt(x) for x in m.high_w_rad_s)
    return (
        para(
            "Asymptotes from the measured points of ",
            Ref("tab-table1"),
            f": the level through the points at {lows} rad/s (below ",
            Math(a / 3),
            f") is {fmt(m.level_db)} dB, so ",
            _eq(k0, m.k0),
            _UNIT_K0 + f"; the −20 dB/decade line through the points at {highs} rad/s (above ",
            Math(3 * a),
            ") meets it at ",
            _eq(a, m.corner_rad_s),
            f" rad/s. The {label} model drawn in ",
            Ref("fig-plant_bode"),
            f" ({fmt(m.model_level_db, 3)} dB, ",
            _eq(a, m.model_corner_rad_s),
            f" rad/s) {where}.",
        ),
    )


def _agreement(f: Any) -> Paragraph:
    d = {x.parameter: x for x in f.disagreement}
    symbol = {"k0": K0, "a": A_}
    if all(f.overlap.values()):
        return para(
            "The step and frequency estimates agree: their 95 % intervals overlap for ",
            K0,
            f" ({_pct(d['k0'].relative)}) and ",
            A_,
            f" ({_pct(d['a'].relative)}).",
        )
    parts: list[Any] = ["The frequency estimates differ from the step's beyond noise: "]
    for i, name in enumerate(("k0", "a")):
        x = d[name]
        state = "overlap" if f.overlap[name] else "are disjoint"
        parts += [
            "; " if i else "",
            symbol[name],
            f" by {_pct(x.relative)} ({fmt(x.step)} against {fmt(x.frequency)}, intervals "
            f"{_interval(f.ci95['step'][name])} and {_interval(f.ci95['frequency'][name])} "
            f"{state})",
        ]
    return para(*parts, ".")


def _static_map(f: Any) -> Paragraph:
    s, step = f.static, f.step
    torque: list[Any] = (
        [", a Coulomb torque ", _eq(Kn * _D / R, 1e3 * s.friction_torque_nm, 3), " mN m"]
        if math.isfinite(s.friction_torque_nm)
        else []
    )
    gap = s.large_signal_gain / step.lsq_k0 - 1
    explain = (
        f"within {fmt(100 * abs(gap), 2)} % of the step's estimate: dry friction and the dead "
        "zone, not noise, lower the step's gain"
        if abs(gap) <= _AGREE
        else f"{_pct(gap)} from the step's estimate: the static map does not account for it"
    )
    freq = {x.parameter: x for x in f.disagreement}.get("k0")
    small = ""
    if freq is not None:
        rel = s.gain / freq.frequency - 1
        small = (
            " The sines, about an offset where the shaft never stops, see the small-signal gain"
            if abs(rel) <= _AGREE
            else " The sines see a gain away from the small-signal one"
        ) + f" ({fmt(s.gain)} against {fmt(freq.frequency)}, {_pct(rel)})."
    return para(
        f"A staircase of {s.levels} levels up to {fmt(s.top_v)} V on the same bench gives the "
        "static map ",
        Math(sp.Eq(w, _K * (_A - _D))),
        " at a level ",
        Math(sp.Gt(_A, _D)),
        ": small-signal gain ",
        _eq(_K, s.gain),
        _UNIT_K0 + f" {_interval(s.gain_ci95)}, dead zone ",
        _eq(_D, s.dead_zone_v, 3),
        " V (dry friction and the driver's dead zone together",
        *torque,
        f"). A {fmt(s.step_v)} V step from rest therefore sees ",
        _eq(sp.Mul(_K, (_A - _D) / _A, evaluate=False), s.large_signal_gain),
        _UNIT_K0 + f", {explain}.{small}",
    )


def _hull(f: Any) -> tuple[float, float]:
    """Return the hull of every fit's 95 % interval of k0 (the box the design covers)."""
    ends = [ci["k0"] for ci in f.ci95.values()]
    return min(lo for lo, _ in ends), max(hi for _, hi in ends)


def _confidence(f: Any) -> str:
    """State what confidence the hull carries (the rule the design's uncertainty set follows).

    Each fit's intervals are marginal 95 % intervals: the rectangle of two is about 90 %
    jointly (0.95²). Where the step's and the sines' intervals do not overlap the
    estimates differ beyond noise, and the hull spans that disagreement: a model-mismatch
    set, not a confidence region.
    """
    if not all(f.overlap.values()):  # the step's and the sines' intervals do not overlap
        source = "the static map below and " if f.static is not None else ""
        return (
            " (each fit's two 95 % marginal intervals are about 90 % jointly, but the step's "
            "and the sines' intervals do not overlap, so the hull is no confidence region: it "
            "is a model-mismatch set spanning the records' disagreement, whose source "
            f"{source}the model-order check name)"
        )
    return (
        " (the fits' intervals overlap; two 95 % marginal intervals are about 90 % jointly, so "
        "the hull covers the plant with at least that confidence)"
    )


def _choice(f: Any) -> Paragraph:
    lo, hi = _hull(f)
    why: list[Any] = ["the only estimate these data give"]
    # A design on the full model: the first-order fit and its box are the first-order
    # design's, shown beside it (4.1), not the design's.
    designed = "the first-order design" if f.designed_on else "design"
    if f.model_label == "joint":
        why = [
            f"the least-squares compromise of both records; {designed} and verification cover "
            f"the hull of the 95 % intervals, {_interval((lo, hi))} for ",
            K0,
            _confidence(f),
        ]
        if f.static is not None:
            inside = [lo <= g <= hi for g in (f.static.large_signal_gain, f.static.gain)]
            why.append(
                ", which holds both gains of the static map"
                if all(inside)
                else ", which leaves out the static map's "
                + ("large-signal" if not inside[0] else "small-signal")
                + " gain"
            )
    head, tail = f"The design uses the {f.model_label} model, ", "."
    if f.designed_on:
        head = f"The first-order model is the {f.model_label} model, "
        tail = (
            f". The design does not use it: it is on the {f.designed_on} (4.1), beside which "
            "the first-order design is shown for comparison."
        )
    return para(head, _eq(k0, f.model_k0), _UNIT_K0 + " and ", _eq(a, f.model_a), " rad/s: ",
                *why, tail)  # fmt: skip


def _adequacy(f: Any) -> Paragraph:
    cmp_ = f.adequacy
    best = next(c for c in cmp_.candidates if c.name == cmp_.recommended)
    others = ", ".join(
        f"{MODEL_NAMES[c.name]} {'+' if c.bic >= best.bic else ''}{fmt(c.bic - best.bic, 3)}"
        for c in cmp_.candidates
        if c is not best
    )
    white = (
        "its residuals are white"
        if best.whiteness.white
        else f"its residuals are not white ({best.whiteness.outside} of "
        f"{best.whiteness.autocorrelation.size} lags outside the 95 % band)"
    )
    verdict: list[Any]
    if best.name == "first-order":
        verdict = [
            "the design's first-order model is adequate"
            + ("" if best.whiteness.white else ", though some correlation is left unexplained")
        ]
    elif best.name == "fopdt":
        verdict = [
            "first order misses a dead time ",
            _eq(sym("theta"), 1e3 * best.parameters["delay_s"], 3),
            (
                " ms: the step is refitted with it, and the design, its box and every loop "
                "of chapter 4 use that model"
                if f.model_delay_s > 0 and f.model_label == "step"
                else f" ms; the design is on the {f.designed_on} (4.1), without it"
                if f.designed_on
                else " ms, which the design's delay margin must absorb"
            ),
        ]
    else:
        verdict = [
            "first order misses a second pole at ",
            _eq(sym("p_2"), best.parameters["p2"], 3),
            f" rad/s: the design is on the {f.designed_on} (4.1)"
            if f.designed_on
            else " rad/s, which the design's phase margin must absorb",
        ]
    return para(
        "Model order: of first order, first order with dead time and second order fitted to "
        "the step record, BIC recommends "
        f"{MODEL_NAMES[best.name]} (fit {fmt(best.fit_percent, 3)} %; BIC of the others "
        f"{others}); {white}. So ",
        *verdict,
        ".",
    )


def identify_discussion(facts: Any) -> dict[str, tuple[Paragraph, ...]]:
    """Return the paragraphs of 3.1, 3.2, 3.3, 3.5 and the identification section.

    Parameters
    ----------
    facts : motorloop.app.facts_model.IdentifyFacts
        This run's facts; a missing part (no step log, no frequency points, no
        staircase) drops its sentences or says why they cannot be given.

    Returns
    -------
    dict
        Outline key -> paragraphs.
    """
    out: dict[str, tuple[Paragraph, ...]] = {"3.2": _bode_asymptotes(facts)}
    ident: list[Paragraph] = []
    if math.isfinite(facts.dominant_pole_rad_s):
        out["2.1"] = _identified_pole(facts)
    if facts.step is not None:
        out["3.1"] = _step_response(facts.step)
        best = facts.adequacy.recommended if facts.adequacy is not None else None
        out["step_fit"] = _step_methods(facts.step, facts.model_label, best)
    if facts.asymptotes is not None:
        out["plant_bode"] = _measured_asymptotes(facts.asymptotes, facts.model_label)
    if facts.disagreement:
        ident.append(_agreement(facts))
    if facts.static is not None:
        ident.append(_static_map(facts))
    elif facts.disagreement and not all(facts.overlap.values()):
        ident.append(
            para(
                "The static map that would explain the difference (dead zone, dry friction) "
                f"cannot be drawn: {facts.static_reason}."
            )
        )
    ident.append(_choice(facts))
    if facts.adequacy is not None:
        ident.append(_adequacy(facts))
    else:
        ident.append(para(f"Model order cannot be compared: {facts.adequacy_reason}."))
    out["identification"] = tuple(ident)
    return out


def operating_point_paragraph(point: Any) -> Paragraph:
    """Return the statement of an incremental model's operating point (issue 29)."""
    (u0, u1), (w0, w1) = point.input_v, point.speed_rad_s
    return para(
        f"Operating point: the step log steps from {fmt(u0)} V to {fmt(u1)} V, so the "
        f"identified model is incremental: it maps changes of the voltage to changes of the "
        f"speed around the operating point and is valid from about {fmt(w0, 3)} to "
        f"{fmt(w1, 3)} rad/s. At {fmt(u0)} V the speed is {fmt(w0, 3)} rad/s, a static "
        f"offset of {fmt(point.static_offset_v, 2)} V (u − ω/k0: friction and the driver's "
        "dead band). Chapter 4's runs start from this operating point and step the "
        "reference up from its speed; a run that leaves the range is warned of."
    )
