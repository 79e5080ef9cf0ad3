"""The uncertainty set in the report: its definition, its corners, where the worst cases lie.

The compliance table gives each spec's worst case over the uncertainty set (the hull of
the fits' 95 % intervals). :func:`uncertainty_data` prints what a reader needs to
reproduce it: the intervals, the loop's dead time, the verifier's figures at the four
corners, and where each worst case lies. A worst case need not sit at a corner (the
delay in the loop bends the margins' dependence on k0 and a); when it does not, the
discussion says so and prints where it is. :func:`uncertainty_paragraphs` writes that
discussion under the ``"compliance"`` key, from this run's numbers only.
"""

from __future__ import annotations

from typing import Any

from motorloop.app.results import DesignInputs
from motorloop.reports.content import CornerMargins, UncertaintyData, WorstCase
from motorloop.reports.prose import Math, Paragraph, para

__all__ = ["uncertainty_data", "uncertainty_paragraphs", "at_end", "widened_sentence", "BOX_BELOW"]

#: Spec name -> (what it is, unit, digits) in the discussion.
_SPECS = {
    "pm": ("phase margin", "°", 4),
    "gm": ("gain margin", " dB", 4),
    "hf": ("high-frequency gain (requisite iv)", " dB", 4),
    "delay": ("delay margin", " ms", 4),
    "ms": ("Ms", "", 4),
    "disk": ("disk margin", "", 4),
}


def at_end(value: float, interval: tuple[float, float]) -> bool:
    """Return whether ``value`` is an end of ``interval`` (to rounding)."""
    lo, hi = interval
    scale = max(abs(lo), abs(hi), 1e-300)
    return min(abs(value - lo), abs(value - hi)) <= 1e-9 * scale


def _where(k0: float, a: float, data: Any) -> str:
    ends = at_end(k0, data.k0) + at_end(a, data.a)
    return ("interior", "edge", "corner")[ends]


def uncertainty_data(inputs: DesignInputs, controller: Any, report: Any) -> UncertaintyData | None:
    """Return the set's definition, corner figures and worst-case locations, or None.

    The figures are the verifier's own (:func:`~motorloop.verify.verification.spec_margins`
    on the loop plant's dead time, under the specs' semantics), so each corner matches
    what the compliance table would give for that single plant.
    """
    import numpy as np

    from motorloop.verify.verification import spec_margins

    box = inputs.box
    if box is None:
        return None
    k0 = np.array([c[0] for c in box.corners()])
    a = np.array([c[1] for c in box.corners()])
    dead = inputs.loop_plant.delay_s
    tables = spec_margins(
        k0, a, controller.k1, controller.z, inputs.specs, semantics=report.semantics,
        dead_time_s=dead,
    )  # fmt: skip
    corners = tuple(
        CornerMargins(float(k0[i]), float(a[i]), {n: float(v[0][i]) for n, v in tables.items()})
        for i in range(k0.size)
    )
    worst = tuple(
        WorstCase(c.name, c.worst, c.worst_k0, c.worst_a, _where(c.worst_k0, c.worst_a, box))
        for c in report.checks
    )
    impl = inputs.implementation.total_s
    return UncertaintyData(
        box.k0,
        box.a,
        box.sources,
        box.confidence,
        dead,
        corners,
        worst,
        implementation_delay_s=impl,
        widened=tuple(widened_sentence(w) for w in box.widened),
    )


#: What the widened intervals build, said after the warning.
BOX_BELOW = "The box below is built from the widened intervals."


def widened_sentence(w: Any, built: str = BOX_BELOW) -> str:
    """Return the residual warning of one fit and its intervals before and after widening.

    ``built`` says what the widened intervals are used for.
    """
    from motorloop.reports.layout import fmt

    def pair(name: str, ends: Any, unit: str) -> str:
        (lo, hi), (wlo, whi) = ends
        return f"{name} from [{fmt(lo)}, {fmt(hi)}] to [{fmt(wlo)}, {fmt(whi)}] {unit}"

    return (
        f"Identify warns that the {w.label} fit's residuals are correlated (lag-1 "
        f"autocorrelation {w.autocorrelation:.3f}), so its 95 % intervals are about "
        f"{fmt(w.factor, 3)}x too narrow; they are widened by that factor in log space "
        f"(the lower end stays positive): {pair('k0', w.k0, '(rad/s)/V')}, "
        f"{pair('a', w.a, 'rad/s')}. {built}"
    )


def _split(data: UncertaintyData) -> str:
    from motorloop.reports.layout import fmt

    impl = data.implementation_delay_s
    model = data.dead_time_s - impl
    return f"the model's {fmt(model * 1e3)} ms and the {fmt(impl * 1e3)} ms implementation delay"


def _num(spec: str, value: float) -> str:
    from motorloop.reports.layout import fmt

    _, unit, digits = _SPECS.get(spec, (spec, "", 4))
    shown = value * 1e3 if spec == "delay" else value
    return f"{fmt(shown, digits)}{unit}"


def uncertainty_paragraphs(data: UncertaintyData) -> tuple[Paragraph, ...]:
    """Return the discussion of the uncertainty set (definition, corners, worst cases)."""
    from motorloop.derivation.symbols import a, k0
    from motorloop.reports.layout import fmt

    fits = ", ".join(data.sources)
    definition = para(
        "The compliance table covers the uncertainty set ",
        Math(k0),
        f" ∈ [{fmt(data.k0[0])}, {fmt(data.k0[1])}] (rad/s)/V, ",
        Math(a),
        f" ∈ [{fmt(data.a[0])}, {fmt(data.a[1])}] rad/s: the hull of the "
        f"{fmt(100 * data.confidence, 3)} % intervals of the {fits} fits, each plant with "
        f"the loop's {fmt(data.dead_time_s * 1e3)} ms dead time ({_split(data)}).",
    )
    notes = tuple(para(sentence) for sentence in data.widened)
    rows = []
    for c in data.corners:
        figures = ", ".join(f"{_SPECS.get(n, (n,))[0]} {_num(n, v)}" for n, v in c.figures.items())
        rows.append(f"({fmt(c.k0)}, {fmt(c.a)}): {figures}")
    corners = para("Corners (", Math(k0), ", ", Math(a), "): " + "; ".join(rows) + ".")
    return (*notes, definition, corners, _worst_paragraph(data))


def _worst_paragraph(data: UncertaintyData) -> Paragraph:
    from motorloop.derivation.symbols import a, k0
    from motorloop.reports.layout import fmt

    at_corners = [_SPECS.get(w.spec, (w.spec,))[0] for w in data.worst if w.location == "corner"]
    parts: list[Any] = []
    if at_corners:
        verb = "lie at corners" if len(at_corners) > 1 else "lies at a corner"
        parts.append(
            f"The worst {', '.join(at_corners)} {verb}: the table's value is the worst of "
            "the corner figures above."
        )
    for w in (w for w in data.worst if w.location != "corner"):
        name = _SPECS.get(w.spec, (w.spec,))[0]
        where = "on an edge of the set" if w.location == "edge" else "inside the set"
        parts += [
            f" The worst {name}, {_num(w.spec, w.value)}, lies {where}, not at a corner: at ",
            Math(k0),
            f" = {fmt(w.k0)}, ",
            Math(a),
            f" = {fmt(w.a)}.",
        ]
    return para(*parts)
