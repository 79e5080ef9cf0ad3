"""Chapter 4's text for a design on the full (second-order) model, from its facts.

When the first-order model does not stand in for the plant (issue 23's failed check, or
issue 29's comparison that recommends a second order), the design is on the full model
G = k0 p1 p2/((s + p1)(s + p2)), or k0 wn²/(s² + 2ζwn s + wn²) for a complex pair.
The first-order sentences of :mod:`.discussion_design`
(z ≈ a cancels the plant pole, L ≈ k0 k1/s, the phase budget with atan(ωc/a) alone)
do not hold for that loop; this module says what does, from
:class:`~motorloop.reports.discussion_facts.FullDesignFacts`: why the first order was
not used, the phase budget with the second pole's lag, and what the first-order design
would have done on the full model.
"""

from __future__ import annotations

import math

from motorloop.reports.discussion_design import SPEC_NAMES, prose
from motorloop.reports.discussion_facts import FullDesignFacts
from motorloop.reports.layout import fmt
from motorloop.reports.prose import Paragraph, Ref

__all__ = ["full_compliance", "full_rationale", "full_stability", "full_conclusion", "full_scope"]

_UNITS = {"pm": "°", "gm": " dB", "hf": " dB", "delay": " ms"}


def _figure(spec: str, value: float) -> str:
    if not math.isfinite(value):
        return "∞" + _UNITS[spec] if value > 0 else "−∞" + _UNITS[spec]
    return fmt(1e3 * value if spec == "delay" else value, 4) + _UNITS[spec]


def _peaked(zeta: float) -> bool:
    """Whether k wn^2/(s^2 + 2 zeta wn s + wn^2) has a resonant peak: zeta < 1/sqrt(2)."""
    return zeta < math.sqrt(0.5)


def _missed(names: tuple[str, ...]) -> str:
    return " and ".join(SPEC_NAMES[n] for n in names)


def _first_order(f: FullDesignFacts) -> str:
    """Say what the first-order design would have done on the full model."""
    figures = dict(f.first_figures)
    said = (
        f"PM {_figure('pm', figures['pm'])}, GM {_figure('gm', figures['gm'])}, delay margin "
        f"{_figure('delay', figures['delay'])}, |KG| beyond the barrier "
        f"{_figure('hf', figures['hf'])}, and its step overshoots "
        f"{fmt(f.first_overshoot_percent, 3)} %"
    )
    verdict = (
        f"it misses {_missed(f.first_missed)} there (its rows are marked “not counted”: they "
        "are left out of the verdict)"
        if f.first_missed
        else f"it would meet every spec there too, with {fmt(100 * f.first_k1 / f.k1, 3)} % of "
        "this design's k1 (the integral gain)"
    )
    return (
        f"The first-order design ($k1$ = {fmt(f.first_k1)} V/rad, $z$ = {fmt(f.first_z)} "
        f"rad/s), put on the {f.name}, has {said}: {verdict}."
    )


def full_compliance(f: FullDesignFacts) -> tuple[Paragraph, ...]:
    """Return the compliance table's discussion for a design on the full model."""
    verdict = (
        "It meets every spec there" if not f.missed else f"It misses {_missed(f.missed)} there"
    )
    return (
        prose(
            f"The design is on the {f.name}, not on the identified first order: {f.why}. ",
            f"The table judges it there ({f.box}). ",
            f"{verdict} (",
            Ref("tab-compliance"),
            "). " + _first_order(f),
        ),
    )


def _resonant_rationale(f: FullDesignFacts, binding: str) -> tuple[Paragraph, ...]:
    """4.1's rationale when the plant's poles are a complex pair."""
    peak = (
        "|G| has a resonant peak (ζ < 0.707), so |L| need not fall monotonically and the "
        "margin engine takes every crossover"
        if _peaked(f.zeta)
        else "|G| has no resonant peak (ζ ≥ 0.707)"
    )
    return (
        prose(
            f"The plant is second order with {f.poles}: no real pole stands for the guide's "
            f"$a$, so $a$ is the first-order reduction's pole {fmt(f.lab_pole_rad_s)} rad/s "
            "(L neglected), where the 10$a$ barrier of requisite iv is placed, and no zero "
            f"can cancel the pair; {peak}. The design is the largest $k1$ that the exact "
            "figures allow at each zero, maximised over $z$ (a search with the margin engine "
            f"as its constraint): $z$ = {fmt(f.z)} rad/s, $wc$ = {fmt(f.crossover_rad_s)} "
            "rad/s (",
            Ref("fig-loop_bode"),
            "). The phase margin is 90° + atan($wc$/$z$) − arg(ωn² − $wc$² + j2ζωn$wc$) − "
            f"$wc$$theta$: 90° + {fmt(f.lead_z_deg, 3)}° − {fmt(f.plant_lag_deg, 3)}° − "
            f"{fmt(f.delay_lag_deg, 3)}° = {fmt(f.budget_pm_deg, 4)}°, the engine's PM "
            f"{fmt(f.phase_margin_deg, 4)}°. The synthesis maximises $k1$ = {fmt(f.k1)} V/rad; "
            f"{binding}.",
        ),
    )


def full_rationale(f: FullDesignFacts) -> tuple[Paragraph, ...]:
    """Return 4.1's rationale for the second-order loop: its poles, its phase budget."""
    if f.is_resonant:
        return _resonant_rationale(f, _binding(f))
    ratio = f.z / f.p1
    side = "above" if f.z >= f.p1 else "below"
    binding = _binding(f)
    return (
        prose(
            f"The plant is second order, with real poles at −{fmt(f.p1)} and −{fmt(f.p2)} "
            f"rad/s: wherever the guide writes $a$ for it, $a$ is the dominant pole "
            f"{fmt(f.p1)} rad/s, except the 10$a$ barrier of requisite iv, placed at "
            f"{fmt(f.lab_pole_rad_s)} rad/s × the factor as the second-order synthesis "
            "places it (the first-order reduction's pole, L neglected). "
            f"The zero $z$ = {fmt(f.z)} rad/s lies {fmt(100 * abs(ratio - 1), 3)} % {side} "
            f"the dominant pole ($z$/p1 = {fmt(ratio)}); even a cancellation would leave "
            "the second pole in the loop, so $L$ is not $k0k1$/s and the crossover "
            f"$wc$ = {fmt(f.crossover_rad_s)} rad/s has no closed form (",
            Ref("fig-loop_bode"),
            "). The phase margin is 90° − (atan($wc$/p1) − atan($wc$/$z$)) − atan($wc$/p2) − "
            f"$wc$$theta$: 90° − ({fmt(f.lag_p1_deg, 3)}° − {fmt(f.lead_z_deg, 3)}°) − "
            f"{fmt(f.lag_p2_deg, 3)}° − {fmt(f.delay_lag_deg, 3)}° = "
            f"{fmt(f.budget_pm_deg, 4)}°, the engine's PM {fmt(f.phase_margin_deg, 4)}°, "
            f"the second pole costing {fmt(f.lag_p2_deg, 3)}° the first-order model does not "
            f"have. The synthesis maximises $k1$ = {fmt(f.k1)} V/rad; {binding}.",
        ),
    )


def _binding(f: FullDesignFacts) -> str:
    if not f.binding:
        return "at its optimum no spec binds"
    return "its binding list: " + ", ".join(SPEC_NAMES.get(b, b) for b in f.binding)


def full_stability(f: FullDesignFacts) -> tuple[Paragraph, ...]:
    """Return the Nyquist sentence for the second-order loop."""
    crossing = (
        "its phase never reaches −180° (GM = ∞)"
        if math.isinf(f.gain_margin_db)
        else f"its phase reaches −180° only where $|L|$ is {fmt(f.gain_margin_db)} dB below 1"
    )
    stable = f.delay_margin_s > 0
    return (
        prose(
            "On the full model the loop is "
            + ("stable" if stable else "NOT stable")
            + ": the plot of $L(jw)$ (",
            Ref("fig-nyquist"),
            f") passes −1 at PM {fmt(f.phase_margin_deg, 4)}° and {crossing}.",
        ),
    )


def full_scope(f: FullDesignFacts) -> tuple[Paragraph, ...]:
    """Say which model 4.2 to 4.6 compute on when the design is on the full model."""
    return (
        prose(
            "Sections 4.2 to 4.6 compute on the identified first-order model (closed forms, "
            "simulations, the sweeps, the delay study and its redesigns), with this "
            "controller; their z ≈ a and L ≈ k0 k1/s are that model's. The verdict is the "
            f"{f.name}'s (",
            Ref("tab-compliance"),
            ").",
        ),
    )


def full_conclusion(f: FullDesignFacts) -> tuple[Paragraph, ...]:
    """Return the conclusion of a report whose design is on the full model."""
    met = "meets every spec" if not f.missed else f"misses {_missed(f.missed)}"
    first = (
        f"; the first-order design would have missed {_missed(f.first_missed)} on it"
        if f.first_missed
        else "; the first-order design would have met them too"
    )
    return (
        prose(
            f"Conclusion. Designed on the {f.name}, the PI $k1$ = {fmt(f.k1)} V/rad, "
            f"$z$ = {fmt(f.z)} rad/s gives $wc$ = {fmt(f.crossover_rad_s)} rad/s, PM "
            f"{fmt(f.phase_margin_deg, 4)}° and a step overshoot of "
            f"{fmt(f.overshoot_percent, 3)} % there, and {met} on it{first}.",
        ),
    )


def full_derivation_note(
    name: str, free_pm_deg: float, free_gm_db: float, *, zeta: float = math.inf
) -> tuple[Paragraph, ...]:
    """Say which of 4.1's first-order closed forms carry over to the full model.

    ``free_pm_deg`` and ``free_gm_db`` are the margins of K G on the full model without
    any delay (the margin engine's); ``zeta`` the damping of its denominator (≥ 1: real
    poles, for which |G| falls monotonically; below 1/√2 |G| has a resonant peak).
    """
    gm = "∞ (no phase crossover)" if math.isinf(free_gm_db) else f"{fmt(free_gm_db, 4)} dB"
    shape = (
        "There $|L|$ still decreases with ω (|K| and |G| both do), so the crossover is unique"
        if not _peaked(zeta)
        else f"There |G| has a resonant peak (ζ = {fmt(zeta, 3)} < 0.707), so $|L|$ need not "
        "fall monotonically: the crossovers are the margin engine's, every one of them"
    )
    return (
        prose(
            "These closed forms are those of the first-order loop; the design is on the "
            f"{name}. {shape}; "
            "without any delay the loop of this design has PM "
            f"{fmt(free_pm_deg, 4)}° and GM {gm}, by the margin engine on the full model.",
        ),
    )


def full_delay_note(f: FullDesignFacts) -> tuple[Paragraph, ...]:
    """Say whose delay margin 4.6 gives when the design is on the full model."""
    return (
        prose(
            "On the identified first-order model, as the rest of 4.6: there the delay margin "
            "and the redesigns are that model's. On the "
            f"{f.name} the design tolerates {fmt(1e3 * f.delay_margin_s, 4)} ms beyond the loop's "
            f"own {fmt(1e3 * f.loop_delay_s, 4)} ms (",
            Ref("tab-compliance"),
            ").",
        ),
    )
