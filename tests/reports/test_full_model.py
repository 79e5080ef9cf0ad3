"""A motor that fails the first-order check gets a report designed on the full model (issue 23).

The fixture project ``data/inductive.toml`` is the lab motor with L = 12 mH: its
first-order check of 2.1 fails, so the design must be on the full second-order model,
by the path ``motorloop design --model FILE`` takes for the motor's constants, verified
there, with the first-order design's figures on the full model beside it. Each figure
of the content record is recomputed here with python-control on the same loop.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from motorloop.app.assemble import run_pipeline
from motorloop.app.project import load_project
from motorloop.cli import main
from motorloop.derivation.validity import check_reduction
from motorloop.reports.layout import plain_text, spec_verdict, summary_lines

PROJECT = Path(__file__).parent / "data" / "inductive.toml"


def project_run(path):
    """Return (project, pipeline run) of a fixture project's report (no PDF)."""
    project = load_project(path)
    run = run_pipeline(project)
    assert all(o.ok for o in run.outcomes), run.outcomes
    return project, run


@pytest.fixture(scope="module")
def inductive():
    """Return (project, pipeline run) of the inductive motor's report (no PDF)."""
    return project_run(PROJECT)


def _loop_tf(motor, pi):
    """Return K G of the full motor model, delay-free, as python-control builds it."""
    import control

    s = control.tf("s")
    m = motor
    g = m.kn_nm_a / (
        m.inertia_kg_m2 * m.inductance_h * s**2
        + (m.inertia_kg_m2 * m.resistance_ohm + m.inductance_h * m.friction_nm_s_rad) * s
        + (m.ke_v_s_rad * m.kn_nm_a + m.resistance_ohm * m.friction_nm_s_rad)
    )
    return pi.k1 * (s + pi.z) / (pi.z * s) * g


def _response(loop, w):
    """Return L(jw) of the python-control loop at ``w`` (rad/s)."""
    return complex(np.asarray(loop(1j * w)).ravel()[0])


def _pm_and_crossover(motor, pi, delay_s):
    """Return (PM deg, wc rad/s) of K G e^(-s delay) from python-control's L(jw) alone."""
    loop = _loop_tf(motor, pi)
    wc = brentq(lambda w: abs(_response(loop, w)) - 1.0, 1e-3, 1e5, xtol=1e-12)
    w = np.geomspace(1e-3, wc, 20001)
    phase = np.unwrap(np.angle([_response(loop, x) for x in w]))[-1] - wc * delay_s
    return 180.0 + math.degrees(phase), wc


def _gm_db(motor, pi, delay_s):
    """Return the gain margin in dB: 1/|L| where the phase (with the delay) first hits -180°."""
    loop = _loop_tf(motor, pi)
    w = np.geomspace(1e-2, 1e5, 200001)
    phase = np.unwrap(np.angle([_response(loop, x) for x in w])) - w * delay_s
    i = int(np.flatnonzero(phase <= -math.pi)[0])

    def minus_l_angle(x):  # 0 where L is negative real: continuous across -180°
        return np.angle(-_response(loop, x) * np.exp(-1j * x * delay_s))

    w180 = brentq(minus_l_angle, w[i - 1], w[i], xtol=1e-12)
    return -20.0 * math.log10(abs(_response(loop, w180)))


def _row(rows, start, *, counted=True):
    found = [r for r in rows if r.spec.startswith(start) and r.counted is counted]
    assert len(found) == 1, [r.spec for r in rows]
    return found[0]


def test_the_fixture_motor_fails_the_first_order_check(inductive):
    project, _ = inductive
    check = check_reduction(project.motor)
    assert not check.valid
    assert check.pole_error > check.pole_tolerance


def test_the_design_is_on_the_full_motor_model(inductive):
    project, run = inductive
    model = run.content.design_model
    assert model is not None and model.kind == "MotorParameters"
    assert model.parameters["L"] == project.motor.inductance_h
    poles = sorted(-p.real for p in project.motor.full_poles_rad_s())
    assert_allclose(model.poles_rad_s, poles, rtol=1e-12)
    # The pole error the report gives is the derivation's check, in the reason.
    assert f"{100 * check_reduction(project.motor).pole_error:.3g} %" in model.why
    assert run.result.design.inputs.full.plant == project.motor


def test_the_design_is_the_one_design_model_gives_for_the_motor(inductive, tmp_path, capsys):
    """The same path as ``motorloop design --model FILE`` for the motor's constants."""
    project, run = inductive
    m = project.motor
    motor_file = tmp_path / "motor.json"
    motor_file.write_text(
        json.dumps(
            {
                "R": m.resistance_ohm,
                "L": m.inductance_h,
                "Ke": m.ke_v_s_rad,
                "Kn": m.kn_nm_a,
                "J": m.inertia_kg_m2,
                "b": m.friction_nm_s_rad,
            }
        )
    )
    impl = run.result.implementation_delay.total_s
    capsys.readouterr()
    args = ["design", "--model", str(motor_file), "--implementation-delay", str(impl), "--json"]
    assert main(args) == 0
    cli = json.loads(capsys.readouterr().out)
    pi = run.result.controller
    assert_allclose([pi.k1, pi.z], [cli["k1"], cli["z"]], rtol=1e-9)


def test_the_compliance_rows_hold_on_the_full_loop_by_python_control(inductive):
    project, run = inductive
    rows, pi = run.content.compliance, run.result.controller
    delay = run.result.implementation_delay.total_s
    pm, wc = _pm_and_crossover(project.motor, pi, delay)
    assert_allclose(_row(rows, "phase margin (nominal full motor").achieved, pm, atol=1e-3)
    assert_allclose(run.content.loop_bode.crossover_rad_s, wc, rtol=1e-6)
    gm = _gm_db(project.motor, pi, delay)
    assert_allclose(_row(rows, "gain margin (nominal full motor").achieved, gm, atol=1e-3)
    # Delay margin, by its definition: PM / wc beyond the loop's own delay.
    tau = _row(rows, "delay margin (nominal full motor").achieved
    assert_allclose(tau, math.radians(pm) / wc, rtol=1e-4)
    specs = project.specs
    assert pm >= specs.pm_deg and gm >= specs.gm_db and tau >= specs.delay_s
    total, failed = spec_verdict(rows)
    assert failed == [] and total == 5


def test_the_loop_figure_is_the_full_loop(inductive):
    project, run = inductive
    b, pi = run.content.loop_bode, run.result.controller
    loop = _loop_tf(project.motor, pi)
    delay = run.result.implementation_delay.total_s
    for i in (0, 150, 300, 450, 599):
        w = b.w_rad_s[i]
        value = _response(loop, w)
        assert_allclose(b.magnitude_db[i], 20 * math.log10(abs(value)), atol=1e-9)
        wrapped = math.degrees(np.angle(value * np.exp(-1j * w * delay)))
        assert_allclose((b.phase_deg[i] - wrapped + 180.0) % 360.0 - 180.0, 0.0, atol=1e-6)
    # The barrier is placed where the second-order synthesis places it: 10 a_reduced.
    assert_allclose(b.barrier_w_rad_s, project.specs.hf_factor * project.motor.first_order().a)


def test_the_first_order_design_is_shown_on_the_full_model_and_not_counted(inductive):
    project, run = inductive
    rows = run.content.compliance
    alternative = run.result.verification.first_order
    fo = alternative.controller
    assert (fo.k1, fo.z) != (run.result.controller.k1, run.result.controller.z)
    pm, _ = _pm_and_crossover(project.motor, fo, run.result.implementation_delay.total_s)
    row = _row(rows, "phase margin (first-order design", counted=False)
    assert_allclose(row.achieved, pm, atol=1e-3)
    assert row.passed is (pm >= project.specs.pm_deg)
    shown = [r for r in rows if not r.counted]
    assert {r.spec.split(" (")[0] for r in shown} >= {"phase margin", "gain margin"}
    # A FAIL row of the design not used does not change the verdict's count.
    total, _ = spec_verdict(rows)
    assert total == len([r for r in rows if r.counted and not math.isnan(r.required)])


def test_chapter_4_speaks_of_the_second_order_loop(inductive):
    _, run = inductive
    text = " ".join(plain_text(p) for p in run.content.discussion["loop_bode"])
    assert "near pole–zero cancellation" not in text
    assert "L = k0 k1/s" not in text.split("Sections 4.2")[0]
    assert "dominant pole" in text and "atan(ωc/p2)" in text
    summary = " ".join(summary_lines(run.content))
    assert "Designed on the full motor model" in summary
    assert "the first-order check" in summary


def test_the_phase_budget_adds_up_to_the_engines_pm(inductive):
    from motorloop.app.explain import phase_budget_deg
    from motorloop.app.full_model import full_design_facts

    _, run = inductive
    done, v = run.result.design, run.result.verification
    f = full_design_facts(done.inputs, done.design, v.report, v.first_order)
    p1, p2 = f.p1, f.p2
    wc, theta = f.crossover_rad_s, f.loop_delay_s
    by_hand = 90 - math.degrees(math.atan(wc / p1) - math.atan(wc / f.z))
    by_hand -= math.degrees(math.atan(wc / p2)) + math.degrees(wc * theta)
    assert_allclose(f.budget_pm_deg, by_hand, rtol=1e-12)
    assert_allclose(f.budget_pm_deg, f.phase_margin_deg, atol=1e-6)
    assert_allclose(
        phase_budget_deg(f.z, p1, wc, theta), by_hand + math.degrees(math.atan(wc / p2))
    )


def test_the_lab_motor_is_still_designed_on_the_first_order():
    """The demo's motor passes the check: no full model, the design path unchanged."""
    from motorloop.app.demo import _project
    from motorloop.app.full_model import full_model_for

    project = _project(Path("out"))
    assert check_reduction(project.motor).valid
    assert full_model_for(project, None) is None


def test_the_report_files_reproduce_the_design_on_the_full_model(tmp_path):
    """The one built report of this file: report.json's record, reproduce.sh --check."""
    from tests.reports.test_reproduce import _run_script

    out = tmp_path / "out"
    assert main(["report", str(PROJECT), "--out", str(out), "--json"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["design_model"]["kind"] == "MotorParameters"
    assert any(r["counted"] is False for r in report["compliance"])
    assert json.loads((out / "motor.json").read_text())["L"] == 12.0e-3
    ran = _run_script(out)  # reproduce.sh --check: every number, 0 differ
    assert {"design", "margins", "margins_sampled", "margins_first_order", "verify"} <= set(ran)
    k = report["controller"]
    assert_allclose([ran["design"]["k1"], ran["design"]["z"]], [k["k1"], k["z"]], rtol=1e-9)


def test_chapter_3_does_not_claim_the_design_uses_the_first_order_fit(inductive):
    _, run = inductive
    text = " ".join(plain_text(p) for p in run.content.discussion["identification"])
    assert "The design uses the" not in text and "must absorb" not in text
    assert "The design does not use it: it is on the full motor model" in text
    note = " ".join(plain_text(p) for p in run.content.discussion["4.1"])
    assert "design is on the full motor model" in note
    delay = " ".join(plain_text(p) for p in run.content.discussion["delay"])
    tau = next(r for r in run.content.compliance if r.spec.startswith("delay margin (nominal"))
    assert f"tolerates {1e3 * tau.achieved:.4g} ms" in delay


def test_specs_the_second_order_synthesis_cannot_hold_are_refused_with_the_reason():
    from dataclasses import replace

    from motorloop.app.pipeline import design_stage, identify_stage

    project = load_project(PROJECT)
    project = replace(project, specs=replace(project.specs, ms_max=1.4))
    run = run_pipeline(project, (identify_stage, design_stage))
    design = run.outcomes[1]
    assert not design.ok
    assert "full motor model" in design.detail and "ms_max" in design.detail
