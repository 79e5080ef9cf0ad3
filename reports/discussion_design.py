"""Chapter 4's design discussion (questions 4.1, 4.2, 4.6), written from this run's facts.

Every sentence is conditional on the numbers: which spec binds, whether z cancels a,
whether the plant needs more voltage than the model, whether the delay-free design
survives the delay. Numbers go through :func:`~motorloop.reports.layout.fmt` with the
digits of the table or figure they repeat, so text and tables print the same value.
Symbols are written ``$k1$`` in the templates below and become inline math
(:data:`SYMBOLS`); they are never plain text. The runs' paragraphs (4.4, 4.5) are in
:mod:`.discussion_runs`.
"""

from __future__ import annotations

import math
import re
from typing import Any

import sympy as sp

from motorloop.derivation.symbols import a, k0, k1, s, tau, z
from motorloop.reports.discussion_facts import (
    BindingSpec,
    DelayCheck,
    DesignChoice,
    DesignFacts,
    EnergyFacts,
    LabSequenceFacts,
    OvershootFacts,
)
from motorloop.reports.layout import fmt
from motorloop.reports.prose import Math, Paragraph, Ref, Segment, para, sym

__all__ = [
    "SYMBOLS",
    "SPEC_NAMES",
    "prose",
    "rationale",
    "overshoot_origin",
    "stability",
    "energy",
    "lab_sequence",
    "conclusion",
]

# θ_L is the loop's dead time (the plant's θ plus the implementation delay), τ the spec's delay:
# one symbol, one meaning (θ alone is the identified dead time of chapter 3).
_WC, _THETA, _U_INF, _KP, _L = (sym(n) for n in ("omega_c", "theta_L", "u_∞", "k_p", "L"))
_W, _U, _R, _H = sym("omega"), sym("u"), sym("r"), sym("h")
#: ``$name$`` in a template -> the inline math it stands for.
SYMBOLS: dict[str, Any] = {
    "k0": k0,
    "k1": k1,
    "k": sym("k"),
    "z": z,
    "a": a,
    "s": s,
    "L": _L,
    "tau": tau,
    "theta": _THETA,
    "wc": _WC,
    "kp": _KP,
    "u": _U,
    "uinf": _U_INF,
    "r": _R,
    "tp": sym("t_p"),
    "zeta": sym("zeta"),
    "z/a": z / a,
    "k0k1": k0 * k1,
    "-z": -z,
    "-wc": -_WC,
    "-a": -a,
    "ha": _H * a,
    "|L|": sp.Abs(_L),
    "L(jw)": sp.Function("L")(sp.I * _W),
    "u-uinf": _U - _U_INF,
    "u^2": _U**2,
    "1/wc": 1 / _WC,
    "tp*wc": sym("t_p") * _WC,
    "kpr": _KP * _R,
    "L=k0k1/s": sp.Eq(_L, k0 * k1 / s),
    "L=delay": sp.Eq(_L, k0 * k1 * sp.exp(-s * _THETA) / s),
    "|G|~": sp.Eq(sp.Abs(sym("G")), k0 * a / _W),
    "|K|~": sp.Eq(sp.Abs(sym("K")), _KP),
    "uinf=r/k0": sp.Eq(_U_INF, _R / k0),
    "energy": sp.Integral((_U - _U_INF) ** 2, sym("t")),
    "kp<=": sp.Le(_KP, sp.Pow(10, sym("hf") / 20) * _H / k0),
    "tau_max": sp.Eq(sym("tau_max"), sym("PM") / _WC),
    "wc<=": sp.Le(_WC, sp.pi / (2 * (tau + _THETA))),
}
#: The verifier's check names, as the text names them.
SPEC_NAMES = {
    "pm": "the phase-margin spec (iii)",
    "gm": "the gain-margin spec (ii)",
    "hf": "requisite iv",
    "delay": "the delay spec",
}
#: |z/a − 1| below this is called a near cancellation.
_NEAR_CANCELLATION = 0.25
_TOKEN = re.compile(r"\$([^$]+)\$")


def prose(*parts: Segment) -> Paragraph:
    """Return a paragraph; in its strings ``$name$`` becomes the inline math of :data:`SYMBOLS`.

    Examples
    --------
    >>> prose("the gain $k1$ = 3 V/rad").segments[1]
    Math(expr=k_1)
    """
    segments: list[Segment] = []
    for part in parts:
        if not isinstance(part, str):
            segments.append(part)
            continue
        for i, piece in enumerate(_TOKEN.split(part)):
            if i % 2:
                segments.append(Math(SYMBOLS[piece]))
            elif piece:
                segments.append(piece)
    return para(*segments)


def _pct(x: float) -> str:
    return fmt(100.0 * x, 3)


def _ms(x: float) -> str:
    return fmt(1e3 * x, 3)


def _bound_expr(spec: str) -> Any:
    pm, gm, hf = sym("PM"), sym("GM"), sym("hf")
    return {
        "pm": sp.Le(k1, (sp.pi / 2 - pm) / (_THETA * k0)),
        "delay": sp.Le(k1, sp.pi / (2 * k0 * (tau + _THETA))),
        "hf": sp.Le(k1, sp.Pow(10, hf / 20) * _H * z / k0),
        "gm": sp.Le(k1, sp.pi / (2 * _THETA * k0 * sp.Pow(10, gm / 20))),
    }[spec]


def rationale(f: DesignFacts, choice: DesignChoice) -> tuple[Paragraph, ...]:
    """Return 4.1's rationale: the cancellation, what the design maximises, what binds where."""
    side = "above" if f.z >= f.a else "below"
    head = (
        f"The zero $z$ = {fmt(f.z)} rad/s lies {_pct(abs(f.zero_ratio - 1.0))} % {side} the "
        f"plant pole $a$ = {fmt(f.a)} rad/s ($z/a$ = {fmt(f.zero_ratio)}): "
    )
    if abs(f.zero_ratio - 1.0) < _NEAR_CANCELLATION:
        first = prose(
            head + "a near pole–zero cancellation, so $L=k0k1/s$ and the crossover is close to "
            f"$k0k1$ = {fmt(f.k0 * f.k1)} rad/s (exactly $wc$ = {fmt(f.crossover_rad_s)} rad/s, ",
            Ref("fig-loop_bode"),
            ").",
        )
    else:
        first = prose(
            head + "no cancellation, so $L$ keeps the plant's lag and $wc$ = "
            f"{fmt(f.crossover_rad_s)} rad/s differs from $k0k1$ = {fmt(f.k0 * f.k1)} rad/s.",
        )
    return (first, _binding(f, choice))


#: What each objective does, as the text says it.
_OBJECTIVES = {
    "ki": "maximises the integral gain $k1$ (the rejection of a load disturbance)",
    "crossover": "maximises the crossover $wc$",
    "energy": "reaches its target crossover with the least transient actuation energy",
}
#: A spec's figure with its unit, as the text prints it.
_UNITS = {"pm": ("°", 4), "gm": (" dB", 4), "hf": (" dB", 4), "delay": (" ms", 4)}


def _figure(spec: str, value: float) -> str:
    unit, digits = _UNITS[spec]
    return fmt(1e3 * value if spec == "delay" else value, digits) + unit


def _where(b: BindingSpec, c: DesignChoice) -> str:
    plant = f"({fmt(b.k0)}, {fmt(b.a)})"
    if not c.on_box:
        return f"on the nominal plant ($k0$, $a$) = {plant}"
    return ("at the corner " if b.at_corner else "inside the box at ") + f"($k0$, $a$) = {plant}"


def _choice(c: DesignChoice) -> str:
    """Say what the optimum maximises, under which specs, where each binding spec binds."""
    where = (
        f"over the box $k0$ ∈ [{fmt(c.k0_range[0])}, {fmt(c.k0_range[1])}] (rad/s)/V, "
        f"$a$ ∈ [{fmt(c.a_range[0])}, {fmt(c.a_range[1])}] rad/s"
        if c.on_box
        else "on the nominal plant"
    )
    semantics = (
        "margins with the loop's own delays" if c.semantics == "lab" else "margins with the "
        "tolerated delay in the loop"
    )  # fmt: skip
    head = (
        f"The design {_OBJECTIVES.get(c.objective, 'optimises ' + c.objective)} under every "
        f"spec ({c.semantics} semantics: {semantics}) {where}, each spec tightened by the "
        f"safety factor {fmt(1 + c.safety)}. "
    )
    if not c.binding:
        return head + "At its optimum no spec binds. "
    held = "; ".join(_held(b, c) for b in c.binding)
    return head + f"Its binding list, what stops a larger $k1$ = {fmt(c.k1)} V/rad: {held}. "


def _held(b: BindingSpec, c: DesignChoice) -> str:
    """Say where a binding spec binds and at what value (its tightened value, or near it)."""
    at = _figure(b.spec, b.worst)
    tight = _figure(b.spec, b.tightened)
    value = (
        f"exactly {tight} (the spec's {_figure(b.spec, b.required)} tightened)"
        if at == tight
        else f"{at} (tightened spec {tight})"
    )
    return f"{SPEC_NAMES[b.spec]}, {value} {_where(b, c)}"


def overshoot_origin(o: OvershootFacts) -> Paragraph:
    """Return why z ≈ a makes the loop nearly first order, and where its overshoot comes from.

    The phase budget PM = 90° − (z/a lag) − ωc θ is exact at the one gain crossover; the
    overshoots are the model's runs (without and with the required delay).
    """
    lag = o.mismatch_lag_deg
    mismatch = f"the $z/a$ mismatch {'costs' if lag >= 0 else 'adds'} {fmt(abs(lag), 2)}°"
    free = (
        f" (the model's step: {fmt(o.overshoot_free_percent, 3)} % overshoot)"
        if math.isfinite(o.overshoot_free_percent)
        else ""
    )
    parts = [
        "Why $z$ ≈ $a$ matters: with $L=k0k1/s$ the closed loop is nearly first order (one "
        "pole near $-wc$), so its step does not ring"
        + free
        + ". What the cancellation leaves sets the phase at $wc$: the phase margin is 90° − "
        f"(atan($wc$/$a$) − atan($wc$/$z$)) − $wc$$theta$, where {mismatch} and the loop's "
        f"{_ms(o.loop_delay_s)} ms cost $wc$$theta$ = {fmt(o.delay_lag_deg, 3)}°: PM = "
        f"{fmt(o.phase_margin_deg, 3)}°."
    ]
    if math.isfinite(o.overshoot_at_delay_percent):
        rule = o.rule_overshoot_percent
        versus = (
            "more than"
            if o.overshoot_at_delay_percent > 1.1 * rule
            else "less than"
            if o.overshoot_at_delay_percent < 0.9 * rule
            else "close to"
        )
        source = (
            "from the delay (here the mismatch adds phase)"
            if lag < 0
            else "from the mismatch and the delay"
        )
        parts.append(
            f" The overshoot comes {source}: the required {_ms(o.delay_s)} ms leaves $|L|$ and "
            f"$wc$ unchanged and takes $wc$$tau$ = {fmt(o.extra_lag_deg, 3)}° more, down to PM "
            f"{fmt(o.pm_at_delay_deg, 3)}°; the step overshoots "
            f"{fmt(o.overshoot_at_delay_percent, 3)} %, {versus} the {fmt(rule, 3)} % of "
            "$zeta$ ≈ PM/100: a delay is no pole pair, and PM alone does not fix the overshoot."
        )
    return prose(*parts)


def _binding(f: DesignFacts, choice: DesignChoice) -> Paragraph:
    if not f.bounds:
        return prose(_choice(choice) + "The verifier checked no spec.")
    named = [b.spec for b in choice.binding]
    first = named[0] if named else ""
    others = ", ".join(f"{SPEC_NAMES[b.spec]} {_pct(b.slack)} %" for b in f.bounds)
    finite = sorted((b for b in f.bounds if math.isfinite(b.k1_max)), key=lambda b: b.k1_max)
    # Bounds ten times above the chosen gain do not shape the design; they are left out.
    far = [b for b in finite if b.k1_max > 10 * f.k1]
    finite = [b for b in finite if b.k1_max <= 10 * f.k1]
    parts: list[Segment] = [
        _choice(choice) + f"The verifier's relative slack: {others} (",
        Ref("tab-compliance"),
        f"). With $L=delay$ ($theta$ = {_ms(f.dead_time_s)} ms, the loop's dead time: the "
        f"identified one and the {_ms(f.implementation_delay_s)} ms implementation delay; $tau$ = "
        f"{_ms(f.required_delay_s)} ms, the spec's delay) the closed forms give ",
    ]
    last = parts[-1]
    if abs(f.zero_ratio - 1.0) >= _NEAR_CANCELLATION and isinstance(last, str):
        parts[-1] = last.replace("give ", "give, as indications only since $z$ ≠ $a$, ")
    for i, b in enumerate(finite):
        parts += [Math(_bound_expr(b.spec)), f" = {fmt(b.k1_max)} V/rad ({SPEC_NAMES[b.spec]})"]
        parts.append("; " if i < len(finite) - 1 else ". ")
    if finite:
        tight = finite[0]
        parts.append(
            f"The chosen $k1$ = {fmt(f.k1)} V/rad is {_pct(f.k1 / tight.k1_max)} % of the "
            f"tightest, that of {SPEC_NAMES[tight.spec]}"
        )
        if first and tight.spec not in named:
            lag = math.degrees(
                math.atan(f.crossover_rad_s / f.a) - math.atan(f.crossover_rad_s / f.z)
            )
            parts.append(
                f"; {SPEC_NAMES[first]} binds first in the exact loop and over the box, "
                f"where $z$ ≠ $a$ changes the phase at $wc$ by {fmt(-lag, 3)}°"
            )
        parts.append(".")
    if far:
        names = " and ".join(SPEC_NAMES[b.spec] for b in far)
        parts.append(f" The bounds of {names} lie above ten times $k1$ and do not matter here.")
    if any(not math.isfinite(b.k1_max) for b in f.bounds):
        parts.append(
            " Without dead time the closed forms of PM and GM set no bound on $k1$: with "
            "$z$ = $a$ the phase would stay at −90°."
        )
    return prose(*parts)


def stability(f: DesignFacts) -> tuple[Paragraph, ...]:
    """Return the Nyquist argument for the loop's stability, in words."""
    if not f.nyquist_stable:
        return (
            prose(
                "The closed loop is NOT stable: the Nyquist plot encircles −1 (",
                Ref("fig-nyquist"),
                ").",
            ),
        )
    if math.isinf(f.gain_margin_db):
        crossing = "its phase never reaches −180° (GM = ∞)"
    else:
        crossing = f"its phase reaches −180° only where $|L|$ is {fmt(f.gain_margin_db)} dB below 1"
    return (
        prose(
            "Stability, by the Nyquist criterion: $L$ has no pole in the open right half-plane "
            f"(the integrator sits at $s$ = 0), and {crossing}; at the crossover the phase is "
            f"{fmt(f.phase_margin_deg)}° above −180°, so $L(jw)$ passes −1 on its right and "
            "never encircles it (",
            Ref("fig-nyquist"),
            ").",
        ),
    )


def energy(e: EnergyFacts, *, simulated: Any = None) -> tuple[Paragraph, ...]:
    """Return 4.2: why requisite iv limits the actuation, with this design's numbers.

    ``simulated`` is the design's row of the sweep (:class:`.SweepCase`), whose
    simulated transient energy (with the dead time and the sampling) is quoted beside
    the delay-free closed form.
    """
    grow_k1 = "raises" if e.energy_double_k1_v2_s > e.energy_v2_s else "lowers"
    grow_z = "raises" if e.energy_double_z_v2_s > e.energy_v2_s else "lowers"
    table = (
        f" ({fmt(simulated.u_transient_energy_v2_s, 3)} V²s in the simulated loop of the sweep, "
        "with its dead time and sampling)"
        if simulated is not None
        else ""
    )
    return (
        prose(
            f"A step's $u$ does not decay: it settles at $uinf=r/k0$ = {fmt(e.u_final_v, 3)} V, "
            "so the integral of $u^2$ grows with the record, and Parseval applies to the "
            f"transient $u-uinf$, not to $u$. For $r$ = {fmt(e.reference_rad_s)} rad/s the "
            f"delay-free loop gives $energy$ = {fmt(e.energy_v2_s, 3)} V²s{table}; the peak, at "
            f"the step, is $kpr$ = {fmt(e.u_peak_v, 3)} V. Above $ha$, $|G|~$ and $|K|~$, so "
            "requisite iv bounds the gain from $r$ to $u$ where a step's energy sits: $kp<=$ = "
            f"{fmt(e.kp_max, 3)} V s/rad (this design: {fmt(e.kp, 3)}), so the peak stays below "
            f"{fmt(e.kp_max * e.reference_rad_s, 3)} V. Doubling $k1$ {grow_k1} the delay-free "
            f"energy to {fmt(e.energy_double_k1_v2_s, 3)} V²s; doubling $z$ {grow_z} it to "
            f"{fmt(e.energy_double_z_v2_s, 3)} V²s.",
        ),
    )


def _check(c: DelayCheck, tau_ms: str) -> str:
    if not c.stable_at_delay:
        return f"with {tau_ms} ms in the loop it is unstable, the delay being past its margin"
    return (
        f"with {tau_ms} ms in the loop it is stable, with PM {fmt(c.pm_at_delay_deg, 3)}° and "
        f"{fmt(c.overshoot_at_delay_percent, 3)} % overshoot"
    )


def lab_sequence(q: LabSequenceFacts) -> tuple[Paragraph, ...]:
    """Return 4.6 in the lab's order, and the damping left at the delay."""
    t = _ms(q.delay_s)
    n, r = q.naive, q.retuned
    return (
        prose(
            f"The lab's sequence. Designed with no delay in mind ($tau$ = 0), $k1$ = {fmt(n.k1)} "
            f"V/rad and $z$ = {fmt(n.z)} rad/s give $wc$ = {fmt(n.crossover_rad_s)} rad/s and PM "
            f"{fmt(n.phase_margin_deg, 3)}°; {_check(n, t)}. Its delay margin $tau_max$ predicts "
            f"instability past {_ms(n.delay_margin_s)} ms; " + _observed(q) + ".",
        ),
        prose(
            f"Retuned, {_retuned_name(q)} ($k1$ = {fmt(r.k1)} V/rad, $z$ = {fmt(r.z)} rad/s) "
            f"lowers $wc$ to {fmt(r.crossover_rad_s)} rad/s and tolerates "
            f"{fmt(1e3 * r.delay_margin_s)} ms; {_check(r, t)}"
            + (
                f": it meets the delay spec, but with only {fmt(r.pm_at_delay_deg, 3)}° left it "
                "is poorly damped at the delay."
                if r.stable_at_delay and r.pm_at_delay_deg < 45.0
                else "."
            )
            + " The trade-off: tolerating a delay costs bandwidth, $wc<=$; "
            + _curve(q),
            Ref("fig-delay"),
            ").",
        ),
        _robust(q, t),
        *_damped(q, t),
    )


def _retuned_name(q: LabSequenceFacts) -> str:
    """Name the delay-aware PI: the report's design, or the PI a PID report started from."""
    if q.pid_report:
        return "the PI optimum this report's PID started from"
    return "this report's design"


def _damped(q: LabSequenceFacts, t: str) -> tuple[Paragraph, ...]:
    """Return the damping requirement at the delay: the design chosen under it, and why."""
    if not math.isfinite(q.damping_pm_deg):
        return ()
    need = f"PM ≥ {fmt(q.damping_pm_deg)}° with the {t} ms in the loop (ζ ≈ 0.45)"
    d, r = q.damped, q.retuned
    if d is None:
        return (prose(f"Damping at the delay: no design meets every spec and {need}."),)
    lab_ok = r.stable_at_delay and r.pm_at_delay_deg >= q.damping_pm_deg
    choice = (
        "the lab design meets it and stays the choice"
        if lab_ok
        else "4.6 chooses it, the fastest design still damped at the delay"
    )
    return (
        prose(
            f"Damping at the delay: asked also for {need}, the fastest design is $k1$ = "
            f"{fmt(d.k1)} V/rad, $z$ = {fmt(d.z)} rad/s, $wc$ = {fmt(d.crossover_rad_s)} rad/s "
            f"(PM {fmt(d.pm_at_delay_deg, 3)}°, {fmt(d.overshoot_at_delay_percent, 3)} % "
            f"overshoot at {t} ms): {choice}. {_damped_curve(q)} (",
            Ref("fig-delay"),
            ").",
        ),
    )


def _damped_curve(q: LabSequenceFacts) -> str:
    d0, w0, d1, w1 = q.damped_span
    if not (math.isfinite(w0) and math.isfinite(w1)):
        return "Its curve has too few points to draw"
    ends = f"from {fmt(w0)} rad/s at {_ms(d0)} ms to {fmt(w1)} rad/s at {_ms(d1)} ms"
    if w1 < 0.95 * w0:
        return f"Its best crossover falls {ends}: the price of damping at a longer delay"
    return f"Its best crossover stays flat ({ends}): another spec, not the delay, limits it"


def _observed(q: LabSequenceFacts) -> str:
    n = q.naive
    if not math.isfinite(q.observed_threshold_s):
        return "the simulation found no threshold within ±50 % of it"
    if n.delay_margin_s <= 0:
        return (
            "it has none: the plant's own dead time and the implementation delay already "
            "destabilise it"
        )
    gap = (q.observed_threshold_s - n.delay_margin_s) / n.delay_margin_s
    return (
        f"the simulation, raising $tau$ in steps of {_ms(q.threshold_resolution_s)} ms, first "
        f"fails to settle at {_ms(q.observed_threshold_s)} ms ({_pct(gap)} % from the prediction"
        + (
            "; the simulated PI is sampled, and its hold adds about half a sample)"
            if gap < 0
            else ")"
        )
    )


def _curve(q: LabSequenceFacts) -> str:
    if not math.isfinite(q.tradeoff_crossover_rad_s):
        return "the trade-off curve is not available ("
    below = q.retuned.crossover_rad_s < 0.99 * q.tradeoff_crossover_rad_s
    return (
        f"the curve gives $wc$ = {fmt(q.tradeoff_crossover_rad_s)} rad/s at {_ms(q.delay_s)} ms"
        + (
            ", and the chosen design sits below it: it holds every spec over the whole "
            "confidence box, not on the nominal plant alone ("
            if below
            else ", where the chosen design sits ("
        )
    )


def _robust(q: LabSequenceFacts, t: str) -> Paragraph:
    b, r = q.robust, q.retuned
    if b is None:
        return prose(
            f"No design meets the specs with the margins measured at {t} ms: {q.robust_reason}."
        )
    return prose(
        f"With the margins measured with the {t} ms in the loop (robust semantics) the design is "
        f"$k1$ = {fmt(b.k1)} V/rad, $z$ = {fmt(b.z)} rad/s, $wc$ = {fmt(b.crossover_rad_s)} rad/s; "
        f"{_check(b, t)}. The price of that damping is a crossover "
        f"{fmt(r.crossover_rad_s / b.crossover_rad_s, 3)} times lower than the lab design's.",
    )


def _bind_names(choice: DesignChoice) -> str:
    names = [SPEC_NAMES[b.spec] for b in choice.binding]
    if not names:
        return "no spec binds"
    return " and ".join(names) + (" binds" if len(names) == 1 else " bind")


def conclusion(
    f: DesignFacts, q: LabSequenceFacts, runs: Any, choice: DesignChoice
) -> tuple[Paragraph, ...]:
    """Return the report's conclusion: the design, the binding spec, what the run showed."""
    r = q.retuned
    shown = ""
    measured = [x for x in runs or () if x.metrics is not None and x.metrics_sim is not None]
    if measured:
        p, m = measured[0].metrics, measured[0].metrics_sim
        shown = (
            f" On the plant the step rises in {fmt(1e3 * p.rise_time_s, 3)} ms (model "
            f"{fmt(1e3 * m.rise_time_s, 3)} ms) and holds with $u$ = {fmt(p.u_final_v, 3)} V "
            f"(model {fmt(m.u_final_v, 3)} V)."
        )
    at_delay = (
        f" and overshoots {fmt(r.overshoot_at_delay_percent, 3)} %" if r.stable_at_delay else ""
    )
    return (
        prose(
            f"Conclusion. The PI controller $k1$ = {fmt(f.k1)} V/rad, $z$ = {fmt(f.z)} rad/s "
            f"($z/a$ = {fmt(f.zero_ratio)}) gives $wc$ = {fmt(f.crossover_rad_s)} rad/s and PM "
            f"{fmt(f.phase_margin_deg)}°; {_bind_names(choice)}.{shown} "
            f"With {_ms(q.delay_s)} ms of delay it keeps PM {fmt(r.pm_at_delay_deg, 3)}°{at_delay}"
            + (
                "; the robust-semantics design damps it at the cost of speed."
                if q.robust is not None
                else "."
            ),
        ),
    )
