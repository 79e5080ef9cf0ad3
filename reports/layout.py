"""The report's outline, shared by the PDF (Typst) and HTML writers, and number formatting.

Both writers walk :data:`OUTLINE` in order, so the two formats always hold the same
sections under the same headings, and the tests can check one list against both.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import sympy as sp

from motorloop.reports.content import SECTIONS, Identification, ReportContent
from motorloop.reports.content_pid import PIDSummary
from motorloop.reports.prose import Math, Paragraph, para, sym

__all__ = [
    "Item",
    "OUTLINE",
    "FIGURES",
    "FIGURE_AFTER",
    "fmt",
    "figure_data",
    "fmt_deg",
    "fmt_db",
    "value_of",
    "spec_verdict",
    "section_title",
    "disagreement_percent",
    "figure_names",
    "section_figures",
    "summary_lines",
    "summary_paragraphs",
    "plain_text",
    "heading_level",
    "section_number",
]


@dataclass(frozen=True, slots=True)
class Item:
    """One entry of the outline: a chapter heading, a derivation, or a data section."""

    kind: str
    """``"chapter"``, ``"derivation"`` or ``"section"``."""
    key: str
    """The chapter's title, the question number, or the :data:`SECTIONS` field name."""


OUTLINE: tuple[Item, ...] = (
    Item("chapter", "2 Dynamic modelling"),
    Item("derivation", "2.1"),
    Item("chapter", "3 System identification"),
    Item("derivation", "3.1"),
    Item("derivation", "3.2"),
    Item("section", "step_fit"),
    Item("section", "table1"),
    Item("section", "plant_bode"),
    Item("section", "identification"),
    Item("chapter", "4 Loop-shaping control design"),
    Item("derivation", "4.1"),
    Item("section", "loop_bode"),
    Item("section", "nyquist"),
    Item("section", "compliance"),
    Item("derivation", "4.2"),
    Item("derivation", "4.3"),
    Item("section", "closed_loop"),
    Item("section", "sweep"),
    Item("section", "delay"),
    Item("section", "controller"),
    Item("section", "appendix"),
)

#: Figure file name -> (content field, caption).
FIGURES: dict[str, tuple[str, str]] = {
    "step_fit": (
        "step_fit",
        "The measured response to the step is drawn against the identified model's.",
    ),
    "plant_bode": (
        "plant_bode",
        "The measured points of Table 1 are drawn with their own asymptotes and the fitted "
        "model's magnitude.",
    ),
    "loop_bode": (
        "loop_bode",
        "The Bode diagram of K G marks the gain and phase margins and hatches requisite iv's "
        "forbidden region.",
    ),
    "nyquist": (
        "nyquist",
        "The Nyquist diagram of K G is drawn whole on the left and around the critical point "
        "on the right.",
    ),
    "closed_loop": (
        "closed_loop",
        "The closed-loop step of the plant (solid, markers) is drawn against the model's "
        "simulation (dashed), for the speed and the actuation.",
    ),
    "sweep": (
        "sweep",
        "The speed and the actuation are drawn for each k1 (left) and each z (right) of the "
        "sweeps.",
    ),
    "locus": (
        "sweep.locus",
        "The root locus of 1 + K G = 0 is drawn as k1 grows with z fixed, the design marked.",
    ),
    "delay": (
        "delay",
        "The step responses with a loop delay are drawn beside the speed/delay trade-off.",
    ),
    "pid_step": (
        "controller.step",
        "The sampled loop's reference step with the PID (solid) is drawn against the PI "
        "optimum's (dashed), for the speed and the actuation.",
    ),
    "sketch": (
        "plant_bode",
        "The asymptotic Bode diagram of question 3.2 draws the straight lines of the "
        "identified G against its exact curves.",
    ),
}
#: Table label -> caption, one sentence each (Table 1 keeps the guide's own title).
TABLE_CAPTIONS: dict[str, str] = {
    "table1": "Frequency response results.",
    "identification": "Each method's identified k0 and a are given with 95 % confidence "
    "intervals and the fit.",
    "compliance": "The design is checked against every spec, on the model and the box each "
    "row names (the worst over the uncertainty set, or the nominal model).",
    "closed_loop": "The closed-loop step metrics of the plant are set against the model's, "
    "run by run.",
    "sweep": "Each controller of the k1 and z sweeps has its step metrics; the flags mark the "
    "rows that fail a spec or saturate.",
    "pid_comparison": "The PID is set beside the PI optimum on the same specs: the objective, "
    "the margins of the loop with its implementation delay, and the costs.",
}
#: Outline key -> the figure drawn right after that item and its discussion (an item
#: whose own renderer draws no figure, such as a derivation).
FIGURE_AFTER: dict[str, str] = {"3.2": "sketch"}


def figure_data(content: ReportContent, name: str) -> object:
    """Return the data figure ``name`` draws: its field, or a dotted path into one."""
    value: object = content
    for part in FIGURES[name][0].split("."):
        value = getattr(value, part, None)
    return value


def section_figures(key: str) -> tuple[str, ...]:
    """Return the names of the figures drawn from section ``key``'s data, in order.

    A figure placed after another outline item (:data:`FIGURE_AFTER`) is not among them.
    """
    placed = set(FIGURE_AFTER.values())
    return tuple(
        name for name, (field, _) in FIGURES.items() if field == key and name not in placed
    )


def figure_names(content: ReportContent) -> tuple[str, ...]:
    """Return the names of the figures that ``content`` has data for."""
    return tuple(name for name in FIGURES if figure_data(content, name))


#: Headings that differ from :data:`SECTIONS`': numbered so that no number repeats,
#: the parts of one guide question as its subsections (4.1 -> 4.1.1, 4.1.2...).
#: Headings name things in words (the symbols are in the text, typeset).
_HEADINGS: dict[str, str] = {
    "plant_bode": "3.5 Bode magnitude of the plant and its asymptotes",
    "identification": "3.5.1 The identified models compared",
    "loop_bode": "4.1.1 Bode diagram of the loop",
    "nyquist": "4.1.2 Nyquist diagram of the loop",
    "compliance": "4.1.3 Spec compliance",
    "sweep": "4.5 Effect of the controller's gain and zero",
}


def section_title(key: str) -> str:
    """Return the heading of a data section (unique in the report)."""
    return _HEADINGS.get(key, SECTIONS[key])


def section_number(key: str) -> str:
    """Return the number a reference to section ``key`` shows: "4.6" for ``"delay"``."""
    if key in SECTIONS:
        number = section_title(key).split(" ", 1)[0]
        return number if heading_level(section_title(key)) != 2 or number[0].isdigit() else key
    return key


def heading_level(title: str) -> int:
    """Return a heading's level from its number: "3.3 ..." is 2, "4.1.1 ..." is 3.

    An unnumbered heading (the controller) is a level-2 section.
    """
    number = title.split(" ", 1)[0]
    parts = number.split(".")
    if not all(p.isdigit() for p in parts):
        return 2
    return min(len(parts), 3)


def fmt(value: float, digits: int = 4) -> str:
    """Format a number for a table: ``inf`` as ∞, ``nan`` as an en dash."""
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    return _signed(f"{value:.{digits}g}")


def _signed(text: str) -> str:
    """Return ``text`` with a true minus sign, and none on a number that rounded to zero.

    ``f"{-0.0004:.1f}"`` is ``"-0.0"``: the sign of a value too small to print says
    nothing but reads as a wrong sign, so "−0" and "−0.0" are printed as "0" and "0.0".
    """
    mantissa = re.split(r"[eE]", text, maxsplit=1)[0]
    if text.startswith("-") and not any(c in "123456789" for c in mantissa):
        text = text[1:]
    return text.replace("-", "−")


def fmt_deg(value: float) -> str:
    """Format an angle in degrees as the figures and the text both print it: ``83.1°``."""
    if not math.isfinite(value):
        return fmt(value)
    return _signed(f"{value:.1f}") + "°"


def fmt_db(value: float) -> str:
    """Format a gain margin in dB (one decimal), ``∞`` when there is no phase crossover."""
    if not math.isfinite(value):
        return fmt(value)
    return _signed(f"{value:.1f}") + " dB"


def disagreement_percent(ids: tuple[Identification, ...]) -> dict[str, float]:
    """Return how far the last estimate of k0 and a lies from the first, in percent.

    With one estimate there is nothing to compare and the result is empty.
    """
    if len(ids) < 2:
        return {}
    first, last = ids[0], ids[-1]
    return {
        "k0": 100.0 * (last.k0.value - first.k0.value) / first.k0.value,
        "a": 100.0 * (last.a.value - first.a.value) / first.a.value,
    }


def value_of(name: str, value: float, unit: str = "", digits: int = 4) -> tuple[Math, str]:
    """Return the segments of "name = value unit": the name as math, the rest as text.

    Examples
    --------
    >>> value_of("k_0", 16.2345, "(rad/s)/V")
    (Math(expr=k_0), ' = 16.23 (rad/s)/V')
    """
    tail = f" = {fmt(value, digits)}" + (f" {unit}" if unit else "")
    return Math(sym(name)), tail


def spec_verdict(rows: Any) -> tuple[int, list[str]]:
    """Return how many compliance rows are specs, and the names of those that fail.

    Rows without a bound (``nan`` required: Ms and the disk margin, shown for
    information) are not specs, nor are the rows of a design not used (``counted``
    False: the first-order design beside a design on the full model).
    """
    specs = [r for r in rows if not math.isnan(r.required) and r.counted]
    return len(specs), [r.spec for r in specs if not r.passed]


def _pid_summary(k: PIDSummary) -> Paragraph:
    """Return the summary's controller sentence for a PID."""
    s = sym("s")
    law = sp.Add(sym("k_p"), sym("k_i") / s, sym("k_d") * s / (sym("t_f") * s + 1), evaluate=False)
    kept = " (no PID beats the PI optimum here: kd = 0)" if k.kept_pi else ""
    return para(
        "Controller (a PID, as the project asks): ",
        Math(sp.Eq(sp.Function("K")(s), law, evaluate=False)),
        " with ",
        *value_of("k_p", k.kp, "V s/rad,"),
        " ",
        *value_of("k_i", k.ki, "V/rad,"),
        " ",
        *value_of("k_d", k.kd, "V s²/rad"),
        " and ",
        *value_of("t_f", 1e3 * k.tf, "ms"),
        f"{kept}.",
    )


def summary_paragraphs(content: ReportContent) -> list[Paragraph]:
    """Return the report's opening summary, one sentence (with inline math) per result."""
    from motorloop.derivation.symbols import CONTROLLER_TF, PLANT_TF

    lines = []
    if content.identification:
        last = content.identification[-1]
        g = Math(sp.Eq(sp.Function("G")(sym("s")), PLANT_TF, evaluate=False))
        lines.append(
            para(
                f"Identified model ({last.method}): ",
                g,
                " with ",
                *value_of("k_0", last.k0.value, "(rad/s)/V"),
                " and ",
                *value_of("a", last.a.value, "rad/s."),
                *(
                    (
                        " Times the dead time ",
                        Math(sp.exp(-sym("theta") * sym("s"))),
                        ", ",
                        *value_of("theta", 1e3 * last.delay_s, "ms"),
                        ": the model the step log's comparison recommends, designed on.",
                    )
                    if last.recommended and last.delay_s > 0
                    else ()
                ),
            )
        )
    if content.design_model:
        d = content.design_model
        slow, fast = d.poles_rad_s
        poles = d.poles_text or f"−{fmt(slow)} and −{fmt(fast)} rad/s"
        lines.append(
            para(
                f"Designed on the {d.name}, poles {poles}, not on the identified first order: "
                f"{d.why}."
            )
        )
    if isinstance(content.controller, PIDSummary):
        lines.append(_pid_summary(content.controller))
    elif content.controller:
        k = content.controller
        law = Math(sp.Eq(sp.Function("K")(sym("s")), CONTROLLER_TF, evaluate=False))
        gains = (value_of("k_1", k.k1, "V/rad"), value_of("z", k.z, "rad/s"))
        parts = (value_of("k_p", k.kp, "V s/rad"), value_of("k_i", k.ki, "V/rad"))
        lines.append(
            para(
                "Controller: ",
                law,
                " with ",
                *gains[0],
                " and ",
                *gains[1],
                " (",
                *parts[0],
                ", ",
                *parts[1],
                ").",
            )  # fmt: skip
        )
    if content.loop_bode:
        b = content.loop_bode
        impl = b.implementation_delay_s
        where = f" (loop with its {fmt(impl * 1e3)} ms implementation delay)" if impl else ""
        free = (
            f"; without it PM = {fmt_deg(b.delay_free_phase_margin_deg)}, "
            f"GM = {fmt_db(b.delay_free_gain_margin_db)}"
            if impl
            else ""
        )
        lines.append(
            para(
                f"Margins{where}: PM = {fmt_deg(b.phase_margin_deg)} at ",
                *value_of("omega_c", b.crossover_rad_s, "rad/s", 4),
                f", GM = {fmt_db(b.gain_margin_db)}{free}.",
            )
        )
    if content.compliance:
        total, failed = spec_verdict(content.compliance)
        verdict = "all pass" if not failed else "FAIL: " + ", ".join(failed)
        lines.append(para(f"Specs: {total - len(failed)} of {total} met ({verdict})."))
    lines += [para(f"Warning: {w}.") for w in content.warnings]
    missing = [k for k in SECTIONS if content.missing_reason(k)]
    if missing:
        lines.append(
            para(f"{len(missing)} of {len(SECTIONS)} sections are not available (marked below).")
        )
    return lines


#: Greek names as the terminal prints them.
_GREEK_TEXT = {"omega": "ω", "tau": "τ", "theta": "θ", "infty": "∞"}


def _terminal_math(expr: Any) -> str:
    """Return ``expr`` as terminal text: SymPy's form with spaces for products, k0 for k_0.

    Examples
    --------
    >>> from motorloop.derivation.symbols import CONTROLLER_TF, PLANT_TF
    >>> _terminal_math(PLANT_TF), _terminal_math(CONTROLLER_TF), _terminal_math(sym("omega_c"))
    ('a k0/(a + s)', 'k1 (s + z)/(s z)', 'ωc')
    """
    text = sp.sstr(expr).replace("**", "^").replace("*", " ")
    for symbol in sorted(sp.sympify(expr).free_symbols, key=lambda x: -len(str(x))):
        name = str(symbol)
        head, _, tail = name.partition("_")
        text = text.replace(name, _GREEK_TEXT.get(head, head) + tail)
    return text


def plain_text(p: Paragraph) -> str:
    """Return a paragraph as one line of terminal text (math as in :func:`_terminal_math`)."""
    out = []
    for seg in p.segments:
        if isinstance(seg, Math):
            expr = seg.expr
            if isinstance(expr, sp.Equality):
                out.append(f"{_terminal_math(expr.lhs)} = {_terminal_math(expr.rhs)}")
            else:
                out.append(_terminal_math(expr))
        else:
            out.append(seg if isinstance(seg, str) else seg.label)
    return "".join(out)


def summary_lines(content: ReportContent) -> list[str]:
    """Return the report's opening summary as plain lines (the terminal's ``demo``)."""
    return [plain_text(p) for p in summary_paragraphs(content)]
