"""The discussion of a PID design: why it was designed, what it bought, at what cost.

Written from the :class:`~motorloop.reports.content_pid.PIDSummary` alone, it answers
the guide's chapter-4 questions for the PID (lab guide 4.1: which specs bind, the
margins, the high-frequency barrier of requisite iv, the tolerated delay of 4.6, and
the sampled loop's step), and says why a PID was chosen and what the derivative bought
over the PI optimum on the same specs. The PI is the PID with kd = 0 and the design
starts from it, so the PID's objective is never below the PI's; when the derivative
buys nothing, the text says so. :func:`pid_chapter` replaces the PI's 4.1 rationale and
conclusion, which would be false for the PID loop the 4.1 figures draw.
"""

from __future__ import annotations

import math

from motorloop.reports.content_pid import PIDSummary
from motorloop.reports.discussion_design import SPEC_NAMES
from motorloop.reports.layout import fmt
from motorloop.reports.prose import Paragraph, Ref, para
from motorloop.specs import Specs

__all__ = ["pid_chapter", "pid_discussion"]

_SHORT = {
    "pm": "PM",
    "gm": "GM",
    "hf": "requisite iv",
    "delay": "the delay spec",
    "kp_bound": "kp at its lower bound",
}


def _names(binding: tuple[str, ...]) -> str:
    named = [_SHORT.get(b, SPEC_NAMES.get(b, b.replace("_", " "))) for b in binding]
    return " and ".join(named) if named else "none"


def _bought(k: PIDSummary) -> str:
    """Say what the derivative bought over the PI optimum, and at what cost."""
    objective, hf, peak = k.row("objective"), k.row("hf_gain_db"), k.row("control_peak_v")
    if objective is None or hf is None or peak is None:
        return f"; no PI meets these specs to compare with ({k.pi_note})"
    pi = f" (k1 = {fmt(k.pi_k1)} V/rad, z = {fmt(k.pi_z)} rad/s)"
    if k.kept_pi:
        return (
            f"{pi}. The PI is the PID with kd = 0, and no PID the solver found beats it "
            f"here ({k.status}): the derivative buys nothing, and the PI optimum is kept"
        )
    ratio = objective.pid / objective.pi if objective.pi else math.nan
    shift = hf.pid - hf.pi
    cost = (
        f"for {fmt(shift, 3)} dB more |KG| beyond the barrier (the derivative lifts the "
        "high-frequency gain that requisite iv bounds)"
        if shift > 0
        else f"with |KG| beyond the barrier {fmt(-shift, 3)} dB lower (the filter rolls the "
        "derivative off before it)"
    )
    return (
        f"{pi}. The PI is the PID with kd = 0, so the objective can only rise: {k.objective} "
        f"from {fmt(objective.pi)} to {fmt(objective.pid)} (× {fmt(ratio)}), {cost}, and "
        f"× {fmt(peak.pid / peak.pi)} on the peak of u of a unit step"
    )


def _why(k: PIDSummary) -> Paragraph:
    return para(
        f"A PID was designed because {k.why_pid}, on the same model, specs, uncertainty box, "
        "implementation delay and safety as the lab's PI, from the PI optimum" + _bought(k),
        " (",
        Ref("tab-pid_comparison"),
        ").",
    )


def _answers(k: PIDSummary, specs: Specs) -> Paragraph:
    """Answer the guide's 4.1 and 4.6 questions for the PID, and its sampled step."""
    rows = [k.row(n) for n in ("phase_margin_deg", "gain_margin_db", "hf_gain_db")]
    delay = k.row("delay_margin_ms")
    text = f"Binding at the PID: {_names(k.binding)}"
    if k.comparison:
        text += f" (at the PI optimum: {_names(k.pi_binding)})"
    if "kp_bound" in k.binding:
        text += ", so that the PID is in effect an integral-derivative controller"
    pm, gm, hf = rows
    if pm and gm and hf and delay:
        text += (
            f". With the implementation delay its loop has PM {fmt(pm.pid)}° "
            f"(≥ {fmt(specs.pm_deg)}°), GM {fmt(gm.pid)} dB (≥ {fmt(specs.gm_db)} dB) and "
            f"|KG| ≤ {fmt(hf.pid)} dB beyond the barrier (< {fmt(specs.hf_gain_db)} dB), and "
            f"tolerates {fmt(delay.pid)} ms more delay (4.6 asks {fmt(1e3 * specs.delay_s)} ms)"
        )
    step = k.step
    if step is not None:
        settles = (
            f"settles (2 %) in {fmt(1e3 * step.pid_settling_time_s, 3)} ms"
            if math.isfinite(step.pid_settling_time_s)
            else "does not settle in the record"
        )
        text += (
            f". On the sampled loop ({step.loop_text}) a {fmt(step.reference_rad_s)} rad/s "
            f"step overshoots {fmt(step.pid_overshoot_percent, 3)} % and {settles}"
        )
        if math.isfinite(step.pi_overshoot_percent):
            text += f" (the PI: {fmt(step.pi_overshoot_percent, 3)} %)"
    return para(
        text + ". The compliance table (",
        Ref("tab-compliance"),
        f") judges this PID {k.judged_on}; 4.3 to 4.6 study the lab's PI (its k1 and z).",
    )


def pid_discussion(k: PIDSummary, specs: Specs) -> tuple[Paragraph, ...]:
    """Return the controller section's discussion of the PID ``k`` against ``specs``."""
    return (_why(k), _answers(k, specs))


def _loop_note(k: PIDSummary) -> Paragraph:
    return para(
        "The project asks for a PID: the Bode and Nyquist diagrams are its loop's (K G with "
        "the gains of ",
        Ref("sec-controller"),
        ", the implementation delay in the loop). The closed forms above are the PI's, the "
        "PID with kd = 0, whose optimum the PID's synthesis starts from"
        + (" and keeps here." if k.kept_pi else "."),
    )


def _conclusion(k: PIDSummary, verdict: tuple[int, list[str]]) -> Paragraph:
    total, failed = verdict
    met = "meets every spec" if not failed else f"misses {', '.join(failed)}"
    objective = k.row("objective")
    over = (
        ""
        if objective is None
        else "; the derivative buys nothing over the PI optimum, which is kept"
        if k.kept_pi
        else f"; it raises {k.objective} × {fmt(objective.pid / objective.pi)} over the PI optimum"
    )
    return para(
        f"Conclusion. The PID kp = {fmt(k.kp)} V s/rad, ki = {fmt(k.ki)} V/rad, "
        f"kd = {fmt(k.kd)} V s²/rad, tf = {fmt(1e3 * k.tf)} ms {met} ({total - len(failed)} "
        f"of {total}){over}; binding: {_names(k.binding)}."
    )


def pid_chapter(
    chapter: dict[str, tuple[Paragraph, ...]], k: PIDSummary, verdict: tuple[int, list[str]]
) -> dict[str, tuple[Paragraph, ...]]:
    """Return chapter 4's paragraphs with the PID's 4.1 note and conclusion.

    The PI's rationale (its closed forms' numbers), Nyquist sentence and conclusion
    describe the PI loop, not the PID loop the 4.1 figures draw and the compliance table
    judges; 4.2 to 4.6 stay the PI's.
    """
    kept = {k_: v for k_, v in chapter.items() if k_ not in ("loop_bode", "nyquist", "conclusion")}
    return {**kept, "loop_bode": (_loop_note(k),), "conclusion": (_conclusion(k, verdict),)}
