"""Build every output of the report into one folder, atomically.

Everything is written into a hidden temporary folder next to the target; only when
all of it succeeded is the folder swapped into place (two renames). A failure at any
step removes the temporary folder and leaves the previous output untouched, so no one
ever sees a half-written report.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motorloop.errors import ReportError
from motorloop.fileio import write_bytes_atomic, write_text_atomic
from motorloop.plain import named
from motorloop.reports import layout
from motorloop.reports.content import SECTIONS, ReportContent
from motorloop.reports.content_pid import PIDSummary
from motorloop.reports.reproduce import SCRIPT

__all__ = [
    "ReportFiles",
    "build_report",
    "check_report_folder",
    "draw_figures",
    "pdf_page_count",
    "MARKER",
]

#: Present in every folder this module writes; only such folders are ever replaced.
MARKER = ".motorloop-report"
MAX_PAGES = 8


@dataclass(frozen=True, slots=True)
class ReportFiles:
    """Where a built report's files are, and what it holds."""

    folder: Path
    """The output folder."""
    pdf: Path
    """The PDF (single column, A4)."""
    html: Path
    """The self-contained HTML page."""
    typst: Path
    """The Typst source the PDF was compiled from."""
    latex: Path
    """LaTeX source of the derivations."""
    summary: Path
    """``report.json``: the numbers of the compliance table and the controller."""
    figures: tuple[str, ...]
    """Names of the figures, each saved as ``figures/<name>.svg`` and ``.png``."""
    pages: int
    """Number of pages of the PDF."""
    missing: tuple[str, ...]
    """Sections shown as "not available"."""


def _drawers() -> dict[str, Callable[[Any], Any]]:
    from motorloop.reports import figures_freq as ff
    from motorloop.reports import figures_locus as fl
    from motorloop.reports import figures_time as ft
    from motorloop.reports.figures_pid import pid_step_figure
    from motorloop.reports.figures_sketch import sketch_figure

    return {
        "step_fit": ft.step_fit_figure,
        "plant_bode": ff.plant_bode_figure,
        "loop_bode": ff.loop_bode_figure,
        "nyquist": ff.nyquist_figure,
        "closed_loop": ft.closed_loop_figure,
        "sweep": ft.sweep_figure,
        "delay": ft.delay_figure,
        "pid_step": pid_step_figure,
        "sketch": sketch_figure,
        "locus": fl.locus_figure,
    }


def draw_figures(content: ReportContent, folder: Path) -> dict[str, bytes]:
    """Draw every figure ``content`` has data for into ``folder``; return name -> SVG bytes."""
    from motorloop.reports.style import save_figure

    drawers, svgs = _drawers(), {}
    for name in layout.figure_names(content):
        fig = drawers[name](layout.figure_data(content, name))
        svg, _ = save_figure(fig, folder, name)
        svgs[name] = svg.read_bytes()
    return svgs


def pdf_page_count(pdf: bytes) -> int:
    """Return the page count of a PDF from its page-tree root (``/Type /Pages /Count N``)."""
    counts = [int(m) for m in re.findall(rb"/Type\s*/Pages\b[^>]*?/Count\s+(\d+)", pdf)]
    counts += [int(m) for m in re.findall(rb"/Count\s+(\d+)[^>]*?/Type\s*/Pages\b", pdf)]
    if not counts:
        raise ReportError("the PDF has no page tree; the Typst compiler produced no pages")
    return max(counts)


def _compile_pdf(source: Path, root: Path) -> bytes:
    import typst

    stamp = source_date_epoch()
    try:
        pdf = typst.compile(str(source), root=str(root), ignore_system_fonts=True, timestamp=stamp)
    except Exception as err:  # typst raises its own TypstError (a RuntimeError)
        raise ReportError(
            f"Typst could not compile {source.name}: {str(err).strip()[:400]} "
            "(this is a motorloop bug; please report it with the .typ file)"
        ) from err
    return without_false_suspects(pdf)


#: Typst writes ``/MarkInfo<</Marked true/Suspects false>>``; poppler (pdfinfo, pdftotext)
#: accepts /Suspects only when true and warns "Suspects object is wrong type (boolean)"
#: on false. False is the default (ISO 32000-1, 14.7.1), so the entry says nothing.
_SUSPECTS = re.compile(rb"(/MarkInfo\s*<<[^>]*?)/Suspects\s*false")


def without_false_suspects(pdf: bytes) -> bytes:
    """Return ``pdf`` with a ``/Suspects false`` MarkInfo entry blanked out, same length.

    The entry is replaced by spaces, byte for byte, so every cross-reference offset
    still points at its object. A PDF without the entry is returned unchanged.
    """
    return _SUSPECTS.sub(lambda m: m.group(1) + b" " * (len(m.group(0)) - len(m.group(1))), pdf)


def source_date_epoch() -> int | None:
    """Return ``SOURCE_DATE_EPOCH`` (s since 1970) if set: the PDF's dates, for reproducibility.

    Raises
    ------
    ReportError
        If it is set but not a whole number of seconds >= 0.
    """
    raw = os.environ.get("SOURCE_DATE_EPOCH")
    if raw is None or not raw.strip():
        return None
    if not raw.strip().isdigit():
        raise ReportError(
            f"SOURCE_DATE_EPOCH={raw!r} is not a whole number of seconds since 1970; "
            "set it to e.g. $(git log -1 --format=%ct) or unset it"
        )
    return int(raw)


def _summary(content: ReportContent, files: tuple[str, ...], pages: int) -> dict[str, Any]:
    from motorloop.serialize import jsonable

    controller = content.controller
    return jsonable(
        {
            "title": content.title,
            "source": content.source,
            "pages": pages,
            "figures": list(files),
            "missing": {
                k: content.missing_reason(k) for k in SECTIONS if content.missing_reason(k)
            },
            "compliance": [
                named(
                    r,
                    "spec",
                    "relation",
                    "required",
                    "achieved",
                    "unit",
                    "margin",
                    "passed",
                    "counted",
                )
                for r in content.compliance or ()
            ],
            "design_model": None
            if content.design_model is None
            else {
                **named(
                    content.design_model,
                    *("kind", "name", "lab_pole_rad_s", "why", "box", "poles_text", "zeta"),
                ),
                "parameters": dict(content.design_model.parameters),
                "poles_rad_s": list(content.design_model.poles_rad_s),
            },
            **_tables(content),
            "controller": None
            if controller is None
            else _pid_json(controller)
            if isinstance(controller, PIDSummary)
            else {
                "k1": controller.k1,
                "z": controller.z,
                "kp": controller.kp,
                "ki": controller.ki,
                "sample_period_s": controller.sample_period_s,
                "method": controller.method,
                "q0_q1": list(controller.difference_gains),
            },
        }
    )


def _pid_json(k: PIDSummary) -> dict[str, Any]:
    """Return report.json's record of a PID: its gains, its kernel, the PI beside it."""
    step = k.step
    return {
        "kind": "PIDController",
        **named(k, "kp", "ki", "kd", "tf", "sample_period_s", "method", "c0", "c1", "ad", "bd"),
        **named(k, "objective", "kept_pi", "pi_note"),
        "binding": list(k.binding),
        "pi": {"k1": k.pi_k1, "z": k.pi_z, "binding": list(k.pi_binding)},
        "comparison": {r.key: {"pi": r.pi, "pid": r.pid, "unit": r.unit} for r in k.comparison},
        "step": None
        if step is None
        else named(
            step,
            "reference_rad_s",
            "pid_overshoot_percent",
            "pid_settling_time_s",
            "pi_overshoot_percent",
            "pi_settling_time_s",
            "loop_text",
        ),
    }


#: The numbers of a sweep case (a row of the 4.5 table) in report.json.
_SWEEP = (
    "source",
    "k1",
    "z",
    "crossover_rad_s",
    "phase_margin_deg",
    "overshoot_percent",
    "peak_time_s",
    "u_max_v",
    "u_min_v",
    "u_energy_v2_s",
    "u_final_v",
    "u_transient_energy_v2_s",
)


def _tables(content: ReportContent) -> dict[str, Any]:
    """Return the numbers of the tables and figure titles, for report.json."""
    bode, delay, sweep = content.loop_bode, content.delay, content.sweep
    table1 = ("frequency_hz", "frequency_rad_s", "input_amplitude_v", "output_amplitude")
    margins = (
        *("phase_margin_deg", "gain_margin_db", "crossover_rad_s", "phase_crossover_rad_s"),
        *("delay_free_phase_margin_deg", "delay_free_gain_margin_db"),
    )
    cases = () if sweep is None else (*sweep.k1_cases, *sweep.z_cases)
    return {
        "identification": [
            {
                "method": i.method,
                "k0": i.k0.value,
                "k0_ci95": [i.k0.ci_low, i.k0.ci_high],
                "a": i.a.value,
                "a_ci95": [i.a.ci_low, i.a.ci_high],
                "fit_percent": i.fit_percent,
            }
            for i in content.identification or ()
        ],
        "table1": [named(r, *table1, "output_unit", "gain_db") for r in content.table1 or ()],
        "margins": None if bode is None else named(bode, *margins),
        "plant_bode": _plant_bode_summary(content),
        "delay": None if delay is None else named(delay, "delay_margin_s", "required_delay_s"),
        "sweep": [named(k, *_SWEEP) for k in cases],
        "closed_loop": _closed_loop_summary(content),
        "uncertainty": _uncertainty_summary(content),
        "appendix": _appendix_summary(content),
    }


#: The numbers of a closed-loop run's metrics (a row of the 4.4 table) in report.json.
_RUN_METRICS = (
    "rise_time_s",
    "settling_time_s",
    "overshoot_percent",
    "u_peak_v",
    "u_final_v",
    "y_final_rad_s",
)


def _closed_loop_summary(content: ReportContent) -> list[dict[str, Any]]:
    """Return 4.4's runs: the plant's metrics (from its saved log) and the model's."""
    from motorloop.reports.reproduce import closed_loop_log

    out = []
    for i, run in enumerate(content.closed_loop or ()):
        if run.metrics is None:
            continue
        model = None if run.metrics_sim is None else named(run.metrics_sim, *_RUN_METRICS)
        out.append(
            {"label": run.label, "delay_s": run.delay_s, "log": closed_loop_log(i),
             "plant": named(run.metrics, *_RUN_METRICS), "model": model}
        )  # fmt: skip
    return out


def _plant_bode_summary(content: ReportContent) -> dict[str, Any] | None:
    """Return 3.5's asymptotes through the measured points: level, its k0, corner."""
    d = content.plant_bode
    if d is None:
        return None
    return {
        "level_db": d.lf_gain_db,
        "k0": 10.0 ** (d.lf_gain_db / 20.0),
        "corner_rad_s": d.corner_rad_s,
    }


def _uncertainty_summary(content: ReportContent) -> dict[str, Any] | None:
    u = content.uncertainty
    if u is None:
        return None
    return {
        "k0": list(u.k0),
        "a": list(u.a),
        "dead_time_s": u.dead_time_s,
        "corners": [{"k0": c.k0, "a": c.a, **c.figures} for c in u.corners],
    }


def _appendix_summary(content: ReportContent) -> dict[str, Any] | None:
    ap = content.appendix
    if ap is None:
        return None
    return {
        "script": SCRIPT,
        "files": sorted(ap.files),
        "commands": [
            {"name": c.name, "command": c.line, "output": c.output, "reproduces": c.reproduces}
            for c in ap.commands
        ],
        "loop_delay_s": ap.loop_delay_s,
        "loop_margins": dict(ap.loop_margins),
        "static_map": dict(ap.static_map),
        "input_level_v": ap.input_level_v,
    }


def _write_appendix(content: ReportContent, tmp: Path) -> None:
    """Write the saved files (logs, model, design, design.m) and reproduce.sh."""
    from motorloop._version import __version__
    from motorloop.reports.reproduce import reproduce_script

    ap = content.appendix
    if ap is None:
        return
    for rel, body in ap.files.items():
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(tmp / rel, body)
    write_text_atomic(tmp / SCRIPT, reproduce_script(ap.commands, version=__version__))


def _table1_csv(content: ReportContent) -> str:
    rows = content.table1 or ()
    unit = rows[0].output_unit if rows else "rad/s"
    lines = [f"frequency_hz,frequency_rad_s,input_amplitude_v,output_amplitude_{unit},gain_db"]
    lines += [
        f"{r.frequency_hz:.6g},{r.frequency_rad_s:.6g},{r.input_amplitude_v:.6g},"
        f"{r.output_amplitude:.6g},{r.gain_db:.6g}"
        for r in rows
    ]
    return "\n".join(lines) + "\n"


def check_report_folder(out: str | os.PathLike[str], *, flag: str = "--out") -> Path:
    """Check before any work that the report can be written to the folder ``out``.

    Raises
    ------
    ReportError, OutputPathError
        If ``out`` is a file, cannot be written, or holds files motorloop did not write.
    """
    from motorloop.fileio import check_output_folder

    target = check_output_folder(out, flag=flag)
    if _holds_foreign_files(target):
        raise ReportError(
            f"{flag} {target}: holds files motorloop did not write; choose another output "
            "folder or empty this one (motorloop only replaces folders it created)"
        )
    return target


def _holds_foreign_files(folder: Path) -> bool:
    return folder.is_dir() and any(folder.iterdir()) and not (folder / MARKER).exists()


def _check_target(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ReportError(f"{out} is a file; pass a folder for the report's output")
    if _holds_foreign_files(out):
        raise ReportError(
            f"{out} holds files motorloop did not write; choose another output folder "
            "or empty this one (motorloop only replaces folders it created)"
        )


def _write_all(content: ReportContent, tmp: Path, max_pages: int) -> ReportFiles:
    from motorloop.reports.html_doc import html_document
    from motorloop.reports.latex_doc import latex_derivations
    from motorloop.reports.typst_doc import typst_source

    svgs = draw_figures(content, tmp / "figures")
    names = tuple(svgs)
    source = write_text_atomic(
        tmp / "report.typ", typst_source(content, {n: f"figures/{n}.svg" for n in names})
    )
    pdf = _compile_pdf(source, tmp)
    pages = pdf_page_count(pdf)
    if pages > max_pages:
        raise ReportError(
            f"the report has {pages} pages, more than the {max_pages} the guide allows; "
            "drop sweep or delay cases, or pass a larger max_pages"
        )
    write_bytes_atomic(tmp / "report.pdf", pdf)
    write_text_atomic(tmp / "report.html", html_document(content, svgs))
    write_text_atomic(
        tmp / "derivations.tex", latex_derivations(content.derivations, title=content.title)
    )
    if content.table1:
        write_text_atomic(tmp / "table1.csv", _table1_csv(content))
    _write_appendix(content, tmp)
    summary = _summary(content, names, pages)
    write_text_atomic(tmp / "report.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
    write_text_atomic(tmp / MARKER, "written by motorloop; safe to replace\n")
    return ReportFiles(
        folder=tmp,
        pdf=tmp / "report.pdf",
        html=tmp / "report.html",
        typst=source,
        latex=tmp / "derivations.tex",
        summary=tmp / "report.json",
        figures=names,
        pages=pages,
        missing=tuple(summary["missing"]),
    )


def _publish(tmp: Path, out: Path) -> None:
    """Make the files readable like ordinary output, then swap the folder into place."""
    for path in (tmp, *tmp.rglob("*")):
        os.chmod(path, 0o755 if path.is_dir() or path == tmp / SCRIPT else 0o644)
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.replace(out, old / out.name)
        os.replace(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out)


def build_report(
    content: ReportContent, out_dir: str | os.PathLike[str], *, max_pages: int = MAX_PAGES
) -> ReportFiles:
    """Write the PDF, HTML, Typst and LaTeX sources and every figure into ``out_dir``.

    Parameters
    ----------
    content : ReportContent
        What the report shows; missing sections are shown as "not available".
    out_dir : path
        The output folder. It is created, or replaced if motorloop wrote it before.
    max_pages : int
        Fail rather than write a PDF longer than this (the guide allows 8).

    Returns
    -------
    ReportFiles
        The paths of the outputs (in ``out_dir``) and what the report holds.

    Raises
    ------
    ReportError
        If the folder holds foreign files, Typst fails, or the PDF is too long. The
        folder is then left exactly as it was.
    """
    out = Path(out_dir).resolve()
    _check_target(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.building-", dir=out.parent))
    try:
        built = _write_all(content, tmp, max_pages)
        _publish(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    moved = {f: out / Path(getattr(built, f)).name for f in ("pdf", "html", "typst", "latex")}
    return ReportFiles(
        folder=out,
        summary=out / "report.json",
        figures=built.figures,
        pages=built.pages,
        missing=built.missing,
        **moved,
    )
