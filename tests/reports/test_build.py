import io
import json
import re

import numpy as np
import pytest
import typst
from numpy.testing import assert_allclose
from PIL import Image

from motorloop.errors import ReportError
from motorloop.reports import build, layout
from motorloop.reports.content import SECTIONS, ReportContent
from motorloop.reports.synthetic import synthetic_content
from motorloop.serialize import jsonable


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    content = synthetic_content(seed=0)
    out = tmp_path_factory.mktemp("report") / "out"
    return content, build.build_report(content, out)


def _headings(files) -> list[str]:
    found = typst.query(str(files.typst), "heading", field="body", root=str(files.folder))
    return [_plain(h) for h in json.loads(found)]


def _plain(body) -> str:
    if isinstance(body, dict):
        if body.get("func") == "space":
            return " "
        if "text" in body:
            return body["text"]
        return "".join(_plain(child) for child in body.get("children", []))
    return str(body)


def test_pdf_exists_and_has_at_most_eight_pages(built):
    _, files = built
    pdf = files.pdf.read_bytes()
    assert pdf.startswith(b"%PDF-")
    assert 1 <= build.pdf_page_count(pdf) == files.pages <= 8
    pages = typst.compile(
        str(files.typst), root=str(files.folder), format="png", ppi=20, ignore_system_fonts=True
    )
    assert len(pages) == files.pages  # Typst's own page count agrees with the PDF's page tree


def test_first_page_is_not_blank(built):
    _, files = built
    pages = typst.compile(
        str(files.typst), root=str(files.folder), format="png", ppi=60, ignore_system_fonts=True
    )
    gray = np.asarray(Image.open(io.BytesIO(pages[0])).convert("L"), dtype=float)
    inked = np.mean(gray < 128)
    assert 0.01 < inked < 0.5, inked  # text and math, not a white (or black) page


def test_every_section_is_in_the_pdf_and_the_html(built):
    content, files = built
    titles = [i.key for i in layout.OUTLINE if i.kind == "chapter"]
    titles += [layout.section_title(i.key) for i in layout.OUTLINE if i.kind == "section"]
    titles += [f"{d.question} {d.title}" for d in content.derivations]
    headings = _headings(files)
    page = files.html.read_text()
    for title in titles:
        assert title in headings, title
        assert title.replace("'", "&#x27;") in page, title
    assert "Not available" not in page


def test_every_figure_is_in_the_pdf_html_and_on_disk(built):
    _, files = built
    # A PI's report: every figure but the PID's step (tests/reports/test_pid_report.py).
    drawn = set(layout.FIGURES) - {"pid_step"}
    assert set(files.figures) == drawn
    figures = json.loads(typst.query(str(files.typst), "figure", root=str(files.folder)))
    labels = {f.get("label") for f in figures}
    page = files.html.read_text()
    for name in drawn:
        assert f"<fig-{name}>" in labels, name
        assert f'id="fig-{name}"' in page, name
        for ext in ("svg", "png"):
            assert (files.folder / "figures" / f"{name}.{ext}").stat().st_size > 1000


def test_html_needs_no_network(built):
    _, files = built
    page = files.html.read_text()
    external = re.findall(r"""(?:src|href)\s*=\s*["']?\s*(?!data:)([a-z]+:)?//""", page, re.I)
    assert external == []
    assert "<script" not in page and "<link" not in page and "@import" not in page
    assert "<math" in page  # math rendered as MathML, no MathJax/CDN


def test_compliance_numbers_match_the_content(built):
    content, files = built
    summary = json.loads(files.summary.read_text())
    for row, saved in zip(content.compliance, summary["compliance"], strict=True):
        assert saved["spec"] == row.spec and saved["passed"] == row.passed
        for key in ("required", "achieved", "margin"):
            value = getattr(row, key)
            assert (
                saved[key] == jsonable(value)
                if not np.isfinite(value)
                else np.isclose(saved[key], value)
            )
    # the synthetic design's reported phase margin is the one |L(j wc)| = 1 defines
    lb = content.loop_bode
    i = np.argmin(np.abs(lb.magnitude_db))
    assert_allclose(lb.w_rad_s[i], lb.crossover_rad_s, rtol=0.02)
    assert_allclose(180 + lb.phase_deg[i], lb.phase_margin_deg, atol=0.5)
    source = files.typst.read_text()
    assert f"{content.loop_bode.phase_margin_deg:.4g}" in source


def test_table1_csv_holds_the_rows(built):
    content, files = built
    lines = (files.folder / "table1.csv").read_text().splitlines()
    assert len(lines) == 1 + len(content.table1)
    last = [float(x) for x in lines[-1].split(",")]
    assert_allclose(last[-1], content.table1[-1].gain_db, rtol=1e-5)


def test_latex_has_every_derivation(built):
    content, files = built
    tex = files.latex.read_text()
    assert tex.count(r"\begin{equation*}") == sum(
        1 for d in content.derivations for s in d.steps if s.expr is not None
    )
    for d in content.derivations:
        assert rf"\section*{{{d.question} " in tex


def _minimal() -> ReportContent:
    return ReportContent(title="t", source="s", missing={"table1": "no sine logs"})


def test_missing_sections_are_shown_honestly(tmp_path):
    files = build.build_report(_minimal(), tmp_path / "out")
    page = files.html.read_text()
    assert files.figures == ()
    assert set(files.missing) == set(SECTIONS)
    assert page.count("Not available") == len(SECTIONS) + 6  # + six derivations not given
    assert "no sine logs" in page and "no sine logs" in files.typst.read_text()


def test_failed_build_leaves_previous_output_untouched(tmp_path, monkeypatch):
    out = tmp_path / "out"
    first = build.build_report(_minimal(), out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}

    def broken(source, root):
        raise ReportError("typst exploded")

    monkeypatch.setattr(build, "_compile_pdf", broken)
    with pytest.raises(ReportError, match="exploded"):
        build.build_report(synthetic_content(), out)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temp folder left
    assert first.pdf.exists()


def test_refuses_to_replace_a_folder_it_did_not_write(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ReportError, match="did not write"):
        build.build_report(_minimal(), tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_too_many_pages_fails_without_output(tmp_path):
    with pytest.raises(ReportError, match="more than the 0"):
        build.build_report(_minimal(), tmp_path / "out", max_pages=0)
    assert list(tmp_path.iterdir()) == []


def test_html_math_is_wellformed_mathml_one_block_per_formula(built):
    import xml.etree.ElementTree as ET

    content, files = built
    page = files.html.read_text()
    blocks = re.findall(r"<math\b.*?</math>", page, re.S)
    displayed = [b for b in blocks if 'display="block"' in b[:80]]
    from motorloop.reports.document import Equation, report_blocks

    formulas = sum(1 for d in content.derivations for s in d.steps if s.expr is not None)
    equations = [b for b in report_blocks(content, figures=()) if isinstance(b, Equation)]
    # Every derivation step's formula and the controller's two forms; the rest is inline math.
    assert len(equations) == formulas + (2 if content.controller is not None else 0)
    assert len(displayed) == len(equations)
    for block in blocks:
        root = ET.fromstring(block)
        assert root.tag == "{http://www.w3.org/1998/Math/MathML}math"


def test_a_large_report_still_fits_eight_pages(tmp_path):
    import dataclasses

    from motorloop.reports.content import Table1Row

    base = synthetic_content(seed=2)
    run = base.closed_loop[0]
    big = dataclasses.replace(
        base,
        closed_loop=(run, dataclasses.replace(run, label="tau = 0.02 s")),
        table1=tuple(Table1Row(f, 1.0, 18.0 / (1 + f / 6)) for f in np.geomspace(0.6, 32, 10)),
        identification=(
            *base.identification,
            dataclasses.replace(base.identification[0], method="joint"),
        ),
        sweep=dataclasses.replace(
            base.sweep, k1_cases=base.sweep.k1_cases * 2, z_cases=base.sweep.z_cases * 2
        ),
    )
    files = build.build_report(big, tmp_path / "out")
    assert files.pages <= 8
    summary = files.typst.read_text()
    assert "*Summary.*" in summary and "of 5 met" in summary


def test_appendix_files_and_an_executable_reproduce_script_are_written(tmp_path):
    import stat
    from dataclasses import replace

    from motorloop.reports.reproduce import Appendix

    content = synthetic_content(seed=0)
    commands = content.appendix.commands
    files = {"data/step.csv": b"time_s,voltage_v,speed_rad_s\n0,0,0\n", "model.json": b"{}\n"}
    content = replace(content, appendix=Appendix(commands, files, 0.0075, {"x": 1.0}))
    built = build.build_report(content, tmp_path / "out")
    for rel, body in files.items():
        assert (built.folder / rel).read_bytes() == body
    script = built.folder / "reproduce.sh"
    assert script.stat().st_mode & stat.S_IXUSR and script.read_text().startswith("#!/bin/sh\n")
    assert (built.folder / "model.json").stat().st_mode & stat.S_IXUSR == 0
    summary = json.loads(built.summary.read_text())
    assert summary["appendix"]["files"] == sorted(files)
    assert [c["command"] for c in summary["appendix"]["commands"]] == [c.line for c in commands]
    assert summary["appendix"]["loop_margins"] == {"x": 1.0}
    text = script.read_text()
    assert all(" ".join(c.argv) in text for c in commands)  # plain numbers need no quoting


@pytest.mark.parametrize("tool", ["pdfinfo", "pdftotext"])
def test_poppler_reads_the_pdf_without_a_warning(built, tool):
    import shutil
    import subprocess

    if shutil.which(tool) is None:
        pytest.skip(f"{tool} is not installed (Debian package poppler-utils)")
    _, files = built
    out = ["-"] if tool == "pdftotext" else []  # pdftotext writes the text to stdout
    done = subprocess.run([tool, str(files.pdf), *out], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == ""  # was "Suspects object is wrong type"


def test_a_false_suspects_entry_is_blanked_keeping_every_offset():
    pdf = b"1 0 obj\n<</Type/Catalog/MarkInfo<</Marked true/Suspects false>>>>\nendobj\nxref"
    out = build.without_false_suspects(pdf)
    assert len(out) == len(pdf) and out.index(b"xref") == pdf.index(b"xref")
    assert b"Suspects" not in out and b"/Marked true" in out
    kept = b"<</MarkInfo<</Marked true/Suspects true>>>>"
    assert build.without_false_suspects(kept) == kept  # a true entry says something: kept


#: Verbs a caption's sentence may be built on (a caption is a sentence, not a label).
_VERBS = re.compile(r"\b(is|are|draws|marks|hatches|has|gives|shows)\b")


@pytest.mark.parametrize(
    "caption",
    [c for _, c in layout.FIGURES.values()]
    + [c for k, c in layout.TABLE_CAPTIONS.items() if k != "table1"],  # the guide's own title
)
def test_every_caption_is_a_sentence(caption):
    assert caption[0].isupper() and caption.endswith(".")
    assert _VERBS.search(caption), caption
