"""A project asking for a PID (``[design] controller = "pid"``) gets the PID's report (issue 23).

The fixture is the demo's motor (``tests/reports/data/pid.toml``). Its report must show
the PID in the controller section and in the summary (HTML and PDF alike), judge it in
the compliance table, set it beside the PI optimum on the same specs (whose objective
is never above the PID's), and give numbers that reproduce: the loop's margins
recomputed here with python-control from the saved model and gains, and every number
of ``report.json`` by ``reproduce.sh --check``.
"""

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from motorloop.app.project import load_project
from motorloop.cli import main
from motorloop.errors import ProjectError
from tests.reports.repro_rig import run_reproduce

_MOTOR = """
[motor]
R = 2.0
L = 2.0e-3
Ke = 0.05
Kn = 0.05
J = 3.375e-5
b = 1.0e-4
"""


def _project(tmp_path, design):
    path = tmp_path / "motorloop.toml"
    path.write_text(_MOTOR + design)
    return path


def test_a_project_asks_for_a_pid_in_its_design_table(tmp_path):
    assert load_project(_project(tmp_path, '[design]\ncontroller = "pid"\n')).controller == "pid"
    assert load_project(_project(tmp_path, '[design]\ncontroller = "pi"\n')).controller == "pi"
    assert load_project(_project(tmp_path, "")).controller == "pi"


@pytest.mark.parametrize("value", ['"pd"', '"PID"', "1"])
def test_an_unknown_controller_is_refused_naming_the_allowed_values(tmp_path, value):
    path = _project(tmp_path, f"[design]\ncontroller = {value}\n")
    with pytest.raises(ProjectError, match=r'design\.controller .* use "pi" or "pid"'):
        load_project(path)


def test_report_refuses_a_bad_controller_with_exit_2_before_any_stage(tmp_path, capsys):
    path = _project(tmp_path, '[design]\ncontroller = "pd"\n')
    assert main(["report", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '"pi" or "pid"' in err[0] and "'pd'" in err[0]
    assert not (tmp_path / "out").exists()  # refused before any stage ran or wrote


@pytest.fixture(scope="module")
def pid_report(built_report):
    out = built_report("pid")
    return out, json.loads((out / "report.json").read_text())


def _section(text, start, end):
    i = text.index(start)
    return text[i : text.index(end, i)]


def test_the_controller_section_shows_the_pid_in_html_and_pdf(pid_report):
    out, report = pid_report
    k = report["controller"]
    assert k["kind"] == "PIDController" and k["kd"] > 0 and k["tf"] > 0
    html = _section(
        (out / "report.html").read_text(), "The controller, ready to use", "A. Commands"
    )
    typst = _section(
        (out / "report.typ").read_text(), "The controller, ready to use", "A. Commands"
    )
    # The law and the kernel's updates print the gains to 6 digits, in both formats.
    for value in (k["kp"], k["ki"], k["kd"], k["tf"], k["c0"], k["bd"], k["ad"]):
        mantissa = f"{value:.6g}".split("e")[0]
        assert mantissa in html and mantissa in typst, value
    for text in (html, typst):
        assert "PI optimum" in text and "fig-pid_step" in text
    # The discrete form is the kernel's, at the report's period and rule.
    from motorloop.discrete_pi import discretise
    from motorloop.pid import PIDController

    gains = discretise(PIDController(k["kp"], k["ki"], k["kd"], k["tf"]), k["sample_period_s"],
                       method=k["method"])  # fmt: skip
    assert_allclose([k["c0"], k["c1"], k["ad"], k["bd"]],
                    [gains.pi.c0, gains.pi.c1, gains.ad, gains.bd], rtol=1e-12)  # fmt: skip
    # Its step figure is numbered in the PDF and in the HTML, and saved.
    import typst as typst_compiler

    found = typst_compiler.query(str(out / "report.typ"), "figure", root=str(out))
    assert "<fig-pid_step>" in {f.get("label") for f in json.loads(found)}
    assert 'id="fig-pid_step"' in (out / "report.html").read_text()
    assert (out / "figures" / "pid_step.svg").stat().st_size > 1000


def test_pi_objective_is_at_most_the_pids_and_the_pi_is_the_reports(pid_report):
    out, report = pid_report
    k = report["controller"]
    rows = k["comparison"]
    assert rows["objective"]["pi"] <= rows["objective"]["pid"]
    assert k["objective"] == "ki"
    assert_allclose(rows["objective"]["pid"], k["ki"], rtol=1e-12)
    # The PI compared with is the lab's PI of 4.3 to 4.6 (design.json), same specs.
    pi = json.loads((out / "design.json").read_text())
    assert_allclose([k["pi"]["k1"], k["pi"]["z"]], [pi["k1"], pi["z"]], rtol=1e-9)
    assert_allclose(rows["objective"]["pi"], pi["ki"], rtol=1e-9)


def _margins(num, den, delay_s):
    """Return (crossover, PM in deg) of num/den e^(-s delay) by python-control's evaluation."""
    import control

    loop = control.tf(num, den)

    def gain(w):
        return float(np.abs(loop(1j * w))) - 1.0

    w = np.logspace(-1, 4, 4000)
    above = np.array([gain(x) for x in w]) > 0
    (i,) = np.flatnonzero(above[:-1] & ~above[1:])  # one gain crossover
    wc = brentq(gain, w[i], w[i + 1], xtol=1e-12)
    phase = np.angle(loop(1j * wc)) - wc * delay_s
    return wc, math.degrees((phase + math.pi) % (2 * math.pi))


def test_the_pid_loops_margins_agree_with_python_control(pid_report):
    out, report = pid_report
    k = report["controller"]
    model = json.loads((out / "model.json").read_text())
    pid_file = json.loads((out / "design_pid.json").read_text())
    k0, a = model["plant"]["k0"], model["plant"]["a"]
    delay = model["plant"]["delay_s"] + pid_file["implementation_delay"]["total_s"]
    # K = kp + ki/s + kd s/(tf s + 1), G = k0 a/(s + a): the numerator and denominator.
    kn = np.polyadd(np.polymul([k["kp"], k["ki"]], [k["tf"], 1.0]), [k["kd"], 0.0, 0.0])
    kd = np.polymul([1.0, 0.0], [k["tf"], 1.0])
    wc, pm = _margins(np.polymul(kn, [k0 * a]), np.polymul(kd, [1.0, a]), delay)
    m = report["margins"]
    assert_allclose([m["crossover_rad_s"], m["phase_margin_deg"]], [wc, pm], rtol=1e-6)
    # The compliance table judges this PID: its nominal PM is above its worst over the box.
    (row,) = [r for r in report["compliance"] if r["spec"].startswith("phase margin (worst")]
    assert row["passed"] and report["margins"]["phase_margin_deg"] >= row["achieved"] >= 70.0
    comparison = k["comparison"]["phase_margin_deg"]
    assert_allclose(comparison["pid"], pm, rtol=1e-6)


def test_every_number_of_the_pid_report_reproduces(pid_report):
    out, report = pid_report
    names = [c["name"] for c in report["appendix"]["commands"]]
    assert {"design_pid", "margins", "margins_sampled", "verify"} <= set(names)
    compared, ran = run_reproduce(out)
    assert compared > 50
    gains = ("kp", "ki", "kd", "tf")
    assert_allclose(
        [ran["design_pid"][n] for n in gains], [report["controller"][n] for n in gains], rtol=1e-6
    )


def test_the_delay_study_names_the_pi_it_retunes_not_the_reports_pid(pid_report):
    # 4.6 retunes the lab's PI; in a PID report "this report's design" is the PID, which
    # that sentence's k1 and z are not.
    out, _ = pid_report
    for name in ("report.html", "report.typ"):
        text = (out / name).read_text()
        text = text.replace("&#x27;", "'").replace("&#39;", "'").replace("\\'", "'")
        assert "Retuned, the PI optimum this report's PID started from" in text, name
        assert "Retuned, this report's design" not in text, name
