"""The report as one document tree: what every page says, once, for both serialisers.

:func:`report_blocks` walks :data:`motorloop.reports.layout.OUTLINE` and returns the
report as a flat sequence of blocks: headings, paragraphs, display equations, figures,
tables, listings and "not available" boxes. The Typst writer
(:mod:`motorloop.reports.typst_doc`) and the HTML writer (:mod:`motorloop.reports.html_doc`)
only serialise these blocks, so the PDF and the web page say the same things in the
same order; what differs between them is presentation alone (widths, fonts, keeping a
lead sentence with its figure).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass
from typing import Any, Protocol, TypeAlias

from motorloop.reports import layout, tables
from motorloop.reports.content import DerivationSection, ReportContent
from motorloop.reports.mathify import mathify
from motorloop.reports.prose import Paragraph

__all__ = [
    "Block",
    "Equation",
    "Figure",
    "Heading",
    "Listing",
    "Missing",
    "TableBlock",
    "Text",
    "TitleBlock",
    "Writer",
    "report_blocks",
    "serialise",
]


@dataclass(frozen=True, slots=True)
class TitleBlock:
    """The title, the authors and their group, the model line and the summary."""

    title: str
    authors: tuple[str, ...]
    group: str
    model_summary: Paragraph | None
    """The one-line model statement under the title (None: none)."""
    summary: tuple[Paragraph, ...]
    """One sentence per headline result."""


@dataclass(frozen=True, slots=True)
class Heading:
    """A chapter (``label`` None, ``level`` 1) or a numbered section."""

    text: str
    label: str | None
    level: int
    """1 for a chapter, 2 for "3.3 ...", 3 for "4.1.1 ..."."""


@dataclass(frozen=True, slots=True)
class Text:
    """A paragraph of prose with inline math and references."""

    paragraph: Paragraph
    lead: bool = False
    """The sentence that introduces a section's figure or table (kept on its page)."""
    discussion: str | None = None
    """The outline key whose run-specific discussion this is (None: section text)."""


@dataclass(frozen=True, slots=True)
class Equation:
    """A display equation (a SymPy expression)."""

    expr: object


@dataclass(frozen=True, slots=True)
class Figure:
    """A figure by its name in :data:`motorloop.reports.layout.FIGURES`."""

    name: str


@dataclass(frozen=True, slots=True)
class TableBlock:
    """A numbered table; the columns in ``text_columns`` are text (left), the rest numbers."""

    table: tables.Table
    caption: str
    label: str
    text_columns: tuple[int, ...] = ()


@dataclass(frozen=True, slots=True)
class Listing:
    """Verbatim text (the appendix's commands)."""

    text: str


@dataclass(frozen=True, slots=True)
class Missing:
    """A shaded "not available" box giving the reason."""

    reason: str


Block: TypeAlias = TitleBlock | Heading | Text | Equation | Figure | TableBlock | Listing | Missing


class Writer(Protocol):
    """A serialiser: one method per block kind, each returning the block's markup."""

    def title(self, block: TitleBlock) -> str: ...  # noqa: D102
    def heading(self, block: Heading) -> str: ...  # noqa: D102
    def text(self, block: Text) -> str: ...  # noqa: D102
    def equation(self, block: Equation) -> str: ...  # noqa: D102
    def figure(self, block: Figure) -> str: ...  # noqa: D102
    def table(self, block: TableBlock) -> str: ...  # noqa: D102
    def listing(self, block: Listing) -> str: ...  # noqa: D102
    def missing(self, block: Missing) -> str: ...  # noqa: D102


def serialise(blocks: Iterable[Block], writer: Writer) -> list[str]:
    """Return each block's markup as ``writer`` writes it, in order (the one dispatch)."""
    out = []
    for b in blocks:
        if isinstance(b, TitleBlock):
            out.append(writer.title(b))
        elif isinstance(b, Heading):
            out.append(writer.heading(b))
        elif isinstance(b, Text):
            out.append(writer.text(b))
        elif isinstance(b, Equation):
            out.append(writer.equation(b))
        elif isinstance(b, Figure):
            out.append(writer.figure(b))
        elif isinstance(b, TableBlock):
            out.append(writer.table(b))
        elif isinstance(b, Listing):
            out.append(writer.listing(b))
        else:
            out.append(writer.missing(b))
    return out


def _table(key: str, table: tables.Table, *, text_columns: tuple[int, ...] = ()) -> TableBlock:
    return TableBlock(table, layout.TABLE_CAPTIONS[key], key, text_columns)


def _lead(paragraph: Paragraph) -> Text:
    return Text(paragraph, lead=True)


def _derivation(section: DerivationSection) -> list[Block]:
    title = f"{section.question} {section.title}"
    out: list[Block] = [Heading(title, f"sec-{section.question}", layout.heading_level(title))]
    for step in section.steps:
        out.append(Text(mathify(step.text)))
        if step.expr is not None:
            out.append(Equation(step.expr))
    if section.conclusion:
        out.append(Text(mathify(section.conclusion)))
    return out


def _step_fit(d: Any) -> list[Block]:
    return [_lead(tables.step_fit_text(d)), Figure("step_fit")]


def _table1(rows: Any) -> list[Block]:
    return [_lead(tables.table1_text(rows)), _table("table1", tables.table1_table(rows))]


def _plant_bode(d: Any) -> list[Block]:
    return [_lead(tables.plant_bode_text(d)), Figure("plant_bode")]


def _identification(ids: Any) -> list[Block]:
    table = _table("identification", tables.identification_table(ids))
    return [_lead(tables.comparison_text(ids)), table]


def _loop_bode(d: Any) -> list[Block]:
    return [_lead(tables.loop_bode_text(d)), Figure("loop_bode")]


def _nyquist(d: Any) -> list[Block]:
    return [_lead(tables.nyquist_text(d)), Figure("nyquist")]


def _compliance(rows: Any) -> list[Block]:
    table = _table("compliance", tables.compliance_table(rows), text_columns=(0,))
    return [_lead(tables.compliance_text(rows)), table]


def _closed_loop(runs: Any) -> list[Block]:
    metrics = tables.closed_loop_table(runs)
    out: list[Block] = [_lead(tables.closed_loop_text(runs)), Figure("closed_loop")]
    return out + ([_table("closed_loop", metrics)] if metrics else [])


def _discussion_tail(record: Any) -> list[Block]:
    return [Text(mathify(record.discussion))] if record.discussion else []


def _sweep(study: Any) -> list[Block]:
    out: list[Block] = [_lead(tables.sweep_text(study)), _table("sweep", tables.sweep_table(study))]
    out += [Figure("sweep"), Figure("locus")]  # the locus only where it was drawn
    return out + _discussion_tail(study)


def _delay(d: Any) -> list[Block]:
    return [_lead(tables.delay_text(d)), Figure("delay"), *_discussion_tail(d)]


def _controller(k: Any) -> list[Block]:
    """Return the controller: its law with its gains, and the difference equation it runs."""
    import sympy as sp

    from motorloop.reports.content_pid import PIDSummary

    if isinstance(k, PIDSummary):
        return _pid_controller(k)

    from motorloop.reports.prose import sym

    q0, q1 = k.difference_gains
    s = sym("s")
    k1, z = sym("k_1"), sym("z")
    law = sp.Mul(k1 / s, (s + z) / z, evaluate=False)
    gains = sp.Add(sp.Float(k.kp), sp.Mul(sp.Float(k.ki), 1 / s, evaluate=False), evaluate=False)
    continuous = sp.Eq(sp.Function("K")(s), sp.Eq(law, gains, evaluate=False), evaluate=False)
    e, u, n = sp.Function("e"), sp.Function("u"), sym("n")
    terms = (sp.Mul(sp.Float(q), e(n - lag), evaluate=False) for lag, q in enumerate((q0, q1)))
    step = sp.Eq(u(n), sp.Add(u(n - 1), *terms, evaluate=False), evaluate=False)
    return [_lead(tables.controller_text(k)), Equation(continuous), Equation(step)]


def _pid_controller(k: Any) -> list[Block]:
    """Return the PID: its law, the kernel's updates, the PI-versus-PID table, its step."""
    from motorloop.reports import tables_pid

    out: list[Block] = [_lead(tables_pid.pid_lead(k)), Equation(tables_pid.pid_law(k))]
    out += [Equation(e) for e in tables_pid.pid_difference_equations(k)]
    if k.comparison:
        table = tables_pid.pid_comparison_table(k)
        out.append(_table("pid_comparison", table, text_columns=(0,)))
    return [*out, Figure("pid_step")]


def _appendix(value: Any) -> list[Block]:
    listing = Listing("\n".join(tables.appendix_listing_lines(value)))
    return [_lead(tables.appendix_text(value)), listing]


_SECTIONS: dict[str, Callable[[Any], list[Block]]] = {
    "step_fit": _step_fit,
    "table1": _table1,
    "plant_bode": _plant_bode,
    "identification": _identification,
    "loop_bode": _loop_bode,
    "nyquist": _nyquist,
    "compliance": _compliance,
    "closed_loop": _closed_loop,
    "sweep": _sweep,
    "delay": _delay,
    "controller": _controller,
    "appendix": _appendix,
}


def _title(content: ReportContent) -> TitleBlock:
    summary = content.model_summary
    return TitleBlock(
        title=content.title,
        authors=tuple(content.authors),
        group=content.group,
        model_summary=mathify(summary) if summary else None,
        summary=tuple(layout.summary_paragraphs(content)),
    )


def report_blocks(content: ReportContent, figures: Collection[str]) -> tuple[Block, ...]:
    """Return the report as blocks, in page order.

    Parameters
    ----------
    content : ReportContent
        What to show.
    figures : collection of str
        The names of the figures that were drawn; a figure block is emitted only for
        these (a section whose figure was not drawn keeps its text and tables).

    Examples
    --------
    >>> from motorloop.reports.content import ReportContent
    >>> blocks = report_blocks(ReportContent(title="A lab", source="none"), figures=())
    >>> type(blocks[0]).__name__, blocks[1]
    ('TitleBlock', Heading(text='2 Dynamic modelling', label=None, level=1))
    """
    out: list[Block] = [_title(content)]
    derivations = {d.question: d for d in content.derivations}

    def discuss(key: str) -> None:
        out.extend(Text(p, discussion=key) for p in content.discussion.get(key, ()))

    discuss("intro")
    for item in layout.OUTLINE:
        if item.key == "appendix":  # the conclusion closes the report; the appendix follows
            discuss("conclusion")
        if item.kind == "chapter":
            out.append(Heading(item.key, None, 1))
        elif item.kind == "derivation":
            section = derivations.get(item.key)
            if section is not None:
                out.extend(_derivation(section))
            else:
                level = layout.heading_level(item.key)
                out += [Heading(item.key, f"sec-{item.key}", level)]
                out += [Missing("derivation not provided")]
        else:
            title = layout.section_title(item.key)
            out.append(Heading(title, f"sec-{item.key}", layout.heading_level(title)))
            reason = content.missing_reason(item.key)
            if reason:
                out.append(Missing(reason))
            else:
                out.extend(_SECTIONS[item.key](getattr(content, item.key)))
                extra = layout.section_figures(item.key)
                out.extend(Figure(n) for n in extra if n != item.key)
        discuss(item.key)
        if item.key in layout.FIGURE_AFTER:
            out.append(Figure(layout.FIGURE_AFTER[item.key]))
    if not any(item.key == "appendix" for item in layout.OUTLINE):
        discuss("conclusion")
    drawn = set(figures)
    return tuple(b for b in out if not isinstance(b, Figure) or b.name in drawn)
