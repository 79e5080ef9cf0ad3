"""A report from a user's own step log (issue 29): synthetic rig of tests/reports/userdata_rig.py.

The rig's log favours a first order with a 0.1 s dead time; the report must design on
(or at least judge the design on) that model, widen the intervals its residuals call too
narrow, and say what the project holds.
"""

import json
import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from motorloop.cli import main
from tests.reports.userdata_rig import write_rig


@pytest.fixture(scope="module")
def rig_report(tmp_path_factory):
    """Return (project path, output folder, report text) of the rig's report."""
    folder = tmp_path_factory.mktemp("rig")
    project = write_rig(folder)
    out = folder / "out"
    assert main(["report", str(project), "--out", str(out), "--json"]) == 0

    text = (out / "report.html").read_text()
    return project, out, text


def _recommended(project):
    """The comparison's recommended plant for the rig's log, computed here independently."""
    from motorloop.app.project import load_project
    from motorloop.identify.adequacy import compare_models

    record = load_project(project).step_data.record
    comparison = compare_models(record)
    return comparison.recommended, comparison.recommended_plant()


def test_the_rig_log_recommends_a_dead_time(rig_report):
    project, _, _ = rig_report
    name, plant = _recommended(project)
    assert name == "fopdt"
    assert 0.08 < plant.delay_s < 0.13


def test_all_met_only_when_the_pi_holds_the_guide_delay_on_the_recommended_model(rig_report):
    from motorloop.controller import PIController
    from motorloop.loop import Loop
    from motorloop.loopdelay import ImplementationDelay
    from motorloop.verify.loop_engine import loop_margins

    project, out, text = rig_report
    _, plant = _recommended(project)
    design = json.loads((out / "design.json").read_text())
    pi = PIController(design["controller"]["k1"], design["controller"]["z"])
    specs = design["specs"]
    impl = ImplementationDelay(design["implementation_delay"]["sample_period_s"])
    loop = Loop(plant, pi, implementation=impl)
    at_delay = loop_margins(loop, extra_delay_s=specs["delay_s"])
    nominal = loop_margins(loop)
    holds = (
        math.isfinite(at_delay.phase_margin_deg)
        and at_delay.phase_margin_deg > 0
        and nominal.phase_margin_deg >= specs["pm_deg"] * 0.99
    )
    says_all = "(all pass)" in text or "all specs met" in text.lower()
    assert holds or not says_all
    assert holds, "the report's design is not stable with the guide's delay on the model"


def test_the_box_is_widened_and_the_report_says_so(rig_report):
    _, out, text = rig_report
    model = json.loads((out / "model.json").read_text())
    box, ci = model["uncertainty"], model["ci95"]
    correlated = [c for c in model["caveats"] if c["kind"] == "correlated-residuals"]
    assert correlated
    for k in ("k0", "a"):
        assert 0 < box[k][0] < ci[k][0] and box[k][1] > ci[k][1]
    assert "too narrow" in text and "widened" in text


def test_claims_come_from_what_the_project_holds(rig_report):
    _, out, text = rig_report
    missing = json.loads((out / "report.json").read_text())["missing"]
    assert missing["table1"].startswith("No sine data: add [[data.sine]] tables")
    assert missing["closed_loop"].startswith("No closed-loop log of the motor")
    assert "did not produce it" not in " ".join(missing.values())
    assert "from a step and a frequency response" not in text
    assert "simulates the identified model, not the motor" in text


@given(
    x=st.floats(0.1, 1e3),
    rel=st.floats(1e-4, 0.5),
)
def test_widening_in_log_space_keeps_the_lower_end_positive(x, rel):
    from motorloop.app.identification import widened_interval

    class Fit:  # a time-domain fit with strongly correlated residuals
        measured = np.linspace(0.0, 1.0, 200)
        residuals = np.cumsum(np.random.default_rng(1).normal(size=200))
        plant = type("P", (), {"k0": x, "a": x})()
        ci95 = {"k0": (x * (1 - rel), x * (1 + rel)), "a": (x * (1 - rel), x * (1 + rel))}

    w = widened_interval("step", Fit())
    assert w is not None and w.factor > 3
    for k in ("k0", "a"):
        (lo, hi), (wlo, whi) = getattr(w, k)
        assert 0 < wlo <= lo and whi >= hi
        assert math.isclose(math.log(x / wlo), w.factor * math.log(x / lo), rel_tol=1e-9)


def test_a_recommended_model_the_design_is_not_on_is_judged_and_counted():
    """A PI designed on the first order, judged on a second order it destabilises."""
    from motorloop.app.compliance import recommended_rows
    from motorloop.app.results import DesignInputs
    from motorloop.controller import PIController
    from motorloop.loopdelay import ImplementationDelay
    from motorloop.model import FirstOrderPlant, SecondOrderPlant
    from motorloop.reports.layout import spec_verdict
    from motorloop.specs import Specs

    specs = Specs()
    inputs = DesignInputs(FirstOrderPlant(20.0, 40.0), specs, ImplementationDelay(0.001), 0.01)
    pi = PIController(2.0, 40.0)
    calm = recommended_rows(inputs, pi, "second order", SecondOrderPlant(20.0, 40.0, 4000.0))
    wild = recommended_rows(inputs, pi, "second order", SecondOrderPlant(20.0, 40.0, 45.0))
    assert all(r.passed for r in calm)
    total, failed = spec_verdict(wild)
    assert total == 3 and failed
    assert all("recommended second order" in name for name in failed)


def test_the_runs_span_ten_crossover_periods_of_a_slow_loop():
    """The rig's loop crosses over at about 1.4 rad/s: a 1 s window ends before its peak."""
    from motorloop.app.results import DesignInputs
    from motorloop.app.studies import SIMULATION_DURATION_S, run_duration_s
    from motorloop.controller import PIController
    from motorloop.loopdelay import ImplementationDelay
    from motorloop.model import FirstOrderPlant
    from motorloop.specs import Specs

    impl = ImplementationDelay(0.005)
    slow = DesignInputs(FirstOrderPlant(25.8, 5.95, 0.104), Specs(), impl, 0.01)
    fast = DesignInputs(FirstOrderPlant(16.6, 41.6), Specs(), impl, 0.01)
    assert run_duration_s(slow, PIController(0.0541, 6.03)) > 7.0
    assert run_duration_s(fast, PIController(2.7, 41.1)) == SIMULATION_DURATION_S


def test_template_values_the_data_contradict_are_warned(rig_report):
    _, out, text = rig_report
    assert "sample_period_s = 5 ms, but the step log is sampled every 10 ms" in text
    assert "sim://lab-motor" in text and "would drive the simulator" in text
    design = json.loads((out / "design.json").read_text())
    assert design["implementation_delay"]["sample_period_s"] == 0.005  # used, but warned


def test_the_saturation_comes_from_the_log(rig_report):
    from motorloop.app.project import load_project
    from motorloop.app.studies import model_saturation_v

    project, _, _ = rig_report
    assert model_saturation_v(load_project(project)) == 15.0


def test_the_operating_point_is_stated(rig_report):
    _, _, text = rig_report
    assert "incremental" in text
    found = re.search(r"valid from about (\d+) to (\d+) rad/s", text)
    assert found, "no operating range"
    lo, hi = (float(v) for v in found.groups())
    assert abs(lo - 111) < 3 and abs(hi - 369) < 5
    assert "static offset of 0.69 V" in text or "static offset of 0.7 V" in text


def test_a_slow_loops_delay_study_keeps_a_readable_grid(rig_report):
    """A 1 s delay margin in 10 ms steps would plot about a hundred curves in Figure 6."""
    from motorloop.app.project import load_project
    from motorloop.app.results import DesignInputs
    from motorloop.app.studies import study_delays
    from motorloop.controller import PIController
    from motorloop.loopdelay import ImplementationDelay
    from motorloop.model import FirstOrderPlant
    from motorloop.specs import Specs

    project = load_project(rig_report[0])
    impl = ImplementationDelay(0.005)
    slow = DesignInputs(FirstOrderPlant(25.8, 5.95, 0.104), Specs(), impl, 0.01)
    fast = DesignInputs(FirstOrderPlant(16.6, 41.6), Specs(), impl, 0.01)
    assert len(study_delays(slow, PIController(0.0541, 6.03), project)) <= 8
    assert study_delays(fast, PIController(2.7, 41.1), project)[:3] == (0.0, 0.01, 0.02)


def test_a_loop_unstable_with_the_delay_is_never_called_stable():
    """Saturated at 15 V, an unstable loop limit-cycles; the linear verdict decides."""
    from motorloop.app.lab_sequence import delay_check
    from motorloop.controller import PIController
    from motorloop.model import FirstOrderPlant

    plant = FirstOrderPlant(25.8, 5.95, 0.111)
    check = delay_check("naive", plant, PIController(1.157, 9.612), 0.02, 10.0)
    assert not check.stable_at_delay


def test_a_step_from_rest_has_no_operating_point():
    from types import SimpleNamespace

    from motorloop.app.datachecks import operating_point

    def fit(before):
        event = SimpleNamespace(input_before_v=before, amplitude_v=3.0)
        plant = SimpleNamespace(k0=9.5)
        return SimpleNamespace(step=event, plant=plant, fit_offset=True, offset=2.0, measured=[0])

    assert operating_point(fit(0.0002)) is None
    point = operating_point(fit(1.0))
    assert point is not None and point.input_v == (1.0, 4.0)
    assert point.static_offset_v == pytest.approx(1.0 - 2.0 / 9.5)


def test_the_appendix_identifies_the_model_the_report_designed_on(rig_report, capsys):
    import shlex

    _, out, _ = rig_report
    line = next(x for x in (out / "reproduce.sh").read_text().splitlines() if "identify step" in x)
    args = shlex.split(line.split("$MOTORLOOP", 1)[1])
    args = [str(out / a) if a.startswith("data/") else a for a in args]
    capsys.readouterr()
    assert main(args) == 0
    again = json.loads(capsys.readouterr().out)
    model = json.loads((out / "model.json").read_text())
    for k in ("k0", "a", "delay_s"):
        assert again[k] == pytest.approx(model["plant"][k], rel=1e-9)
    assert model["plant"]["delay_s"] > 0.08


def test_the_runs_step_from_the_operating_point_not_from_rest(rig_report):
    """The log starts at 5 V and 111 rad/s: 4.5's runs hold u at 5 V + r/k0, not r/k0."""
    from tests.reports.userdata_rig import LOW_V

    _, out, _ = rig_report
    model = json.loads((out / "model.json").read_text())
    k0 = model["plant"]["k0"]
    rows = json.loads((out / "report.json").read_text())["sweep"]
    r = 10.0  # the template's reference_rad_s
    assert rows
    for row in rows:
        assert row["u_final_v"] == pytest.approx(LOW_V + r / k0, rel=2e-3)
        assert row["u_min_v"] >= LOW_V - 0.05


def test_reproduce_check_holds_for_runs_at_the_operating_point(rig_report):
    """reproduce.sh --check: 0 differ. The reproduced runs are incremental; the report's
    start at 5 V, and the check used to compare 5.39 V with 0.39 V (18 numbers differed)."""
    from tests.reports.test_reproduce import _run_script
    from tests.reports.userdata_rig import LOW_V

    _, out, _ = rig_report
    report = json.loads((out / "report.json").read_text())
    assert report["appendix"]["input_level_v"] == pytest.approx(LOW_V, rel=1e-3)
    ran = _run_script(out)
    row = next(r for r in report["sweep"] if r["source"] == "model")
    sweep = next(v for k, v in ran.items() if k.startswith("sweep_"))
    # the incremental run's own energy is the change's; the report's includes the level
    assert row["u_energy_v2_s"] > 100 * sweep["u_energy"]


def test_a_run_beyond_the_validated_range_is_warned_in_one_stderr_line(tmp_path, capsys):
    """A 2 V -> 3 V log validates 34-59 rad/s; a 100 rad/s step from 34 rad/s leaves it."""
    project = write_rig(tmp_path, low_v=2.0, high_v=3.0)
    text = project.read_text().replace("reference_rad_s = 10.0", "reference_rad_s = 100.0")
    assert text != project.read_text()
    project.write_text(text)
    capsys.readouterr()
    assert main(["report", str(project), "--out", str(tmp_path / "out")]) == 0
    err = [x for x in capsys.readouterr().err.splitlines() if "warning" in x]
    assert len(err) == 1 and "leave the range the step log validates" in err[0]
    page = (tmp_path / "out" / "report.html").read_text()
    found = re.search(r"the step log validates \((\d+\.?\d*) to (\d+\.?\d*) rad/s", page)
    assert found, "no range warning in the report"
    lo, hi = (float(v) for v in found.groups())
    assert lo == pytest.approx(25.8 * (2.0 - 0.7), rel=0.03)
    assert hi == pytest.approx(25.8 * (3.0 - 0.7), rel=0.03)


def test_the_range_warning_names_only_the_runs_that_leave_it():
    from motorloop.app.datachecks import OperatingPoint, range_warning

    point = OperatingPoint((5.0, 15.0), (111.0, 369.0), 0.7)
    inside = ("inside", np.linspace(111, 130, 50), np.full(50, 5.4))
    dip = ("dip", np.linspace(110, 130, 50), np.full(50, 4.95))  # within the 2 % slack
    fast = ("fast", np.linspace(111, 400, 50), np.full(50, 5.4))
    hard = ("hard", np.linspace(111, 130, 50), np.full(50, 16.0))
    assert range_warning(point, [inside, dip]) is None
    said = range_warning(point, [inside, fast, hard])
    assert said is not None and said.startswith("2 of chapter 4's 3 model runs")
    assert "fast (speed to 400 rad/s)" in said and "hard (input to 16 V)" in said
    assert "inside" not in said


def test_the_end_of_the_window_is_not_a_peak():
    """A creeping monotone response peaks at its last sample: no t_p ωc claim from it."""
    from motorloop.reports.content_time import SweepCase, SweepData
    from motorloop.reports.discussion_runs import sweep

    t = np.linspace(0.0, 7.17, 718)

    def case(k1, overshoot, peak, pm):
        return SweepCase(
            k1, 6.0, overshoot, peak, 5.4, 5.0, 1.0, crossover_rad_s=25.8 * k1,
            phase_margin_deg=pm, source="model", t_s=t, y_rad_s=t, u_v=t,
        )  # fmt: skip

    creeping = [case(0.027, 0.026, 7.17, 85.5), case(0.054, 0.02, 7.17, 80.9)]
    text = " ".join(p.plain() for p in sweep(SweepData(tuple(creeping), (), 80.0), 6.0))
    assert "All 2 model responses are monotone" in text
    assert "lies between" not in text and "does not follow" not in text
    peaked = [*creeping, case(0.5, 20.0, 1.0, 50.0), case(1.0, 30.0, 0.55, 40.0)]
    text = " ".join(p.plain() for p in sweep(SweepData(tuple(peaked), (), 80.0), 6.0))
    assert "2 of 4 model responses are monotone" in text
    assert "too few to test" in text and "lies between" not in text  # 2 peaks: no trend
    peaked.append(case(2.0, 35.0, 0.27, 35.0))
    text = " ".join(p.plain() for p in sweep(SweepData(tuple(peaked), (), 80.0), 6.0))
    assert "2 of 5 model responses are monotone" in text
    assert "lies between 12.9 and 14.2: roughly constant" in text
