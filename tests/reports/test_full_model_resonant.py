"""A motor whose full model has a complex pole pair gets a report designed on it (issue 23).

``data/resonant.toml`` is the lab motor with L = 50 mH: L/R equals the mechanical time
constant, the poles are -21.5 ± j33.7 rad/s (ωn 40 rad/s, ζ 0.537) and the first-order
check fails. The first-order design used to be kept for such a motor (the synthesis held
real poles only). Each figure is recomputed with python-control on the same loop, and
the phase budget the text prints is summed again here.
"""

import math
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from motorloop.derivation.validity import check_reduction
from motorloop.reports.layout import plain_text, summary_lines
from tests.reports.test_full_model import _gm_db, _pm_and_crossover, _row, project_run

PROJECT = Path(__file__).parent / "data" / "resonant.toml"


@pytest.fixture(scope="module")
def resonant():
    return project_run(PROJECT)


def test_the_design_is_on_the_resonant_full_model(resonant):
    project, run = resonant
    assert not check_reduction(project.motor).valid
    poles = project.motor.full_poles_rad_s()
    assert poles[0].imag != 0.0  # a complex pair
    model = run.content.design_model
    assert model is not None and model.kind == "MotorParameters"
    wn = abs(poles[0])
    assert_allclose(model.poles_rad_s, (wn, wn), rtol=1e-12)
    assert_allclose(model.zeta, -poles[0].real / wn, rtol=1e-12)
    assert "complex pair" in model.poles_text
    assert run.result.design.inputs.full.plant == project.motor


def test_the_compliance_rows_hold_on_the_resonant_loop_by_python_control(resonant):
    project, run = resonant
    pi, rows = run.result.controller, run.content.compliance
    delay = run.result.implementation_delay.total_s
    pm, wc = _pm_and_crossover(project.motor, pi, delay)
    assert_allclose(_row(rows, "phase margin (nominal").achieved, pm, atol=1e-3)
    assert_allclose(
        _row(rows, "gain margin (nominal").achieved, _gm_db(project.motor, pi, delay), atol=1e-3
    )
    assert pm >= project.specs.pm_deg
    assert all(r.passed for r in rows if r.counted and not math.isnan(r.required))


def test_chapter_4_describes_the_pair_and_its_budget_adds_up(resonant):
    from motorloop.app.full_model import full_design_facts

    _, run = resonant
    text = " ".join(plain_text(p) for p in run.content.discussion["loop_bode"])
    assert "complex pair" in text and "real poles at" not in text
    assert "atan(ωc/p2)" not in text and "arg(ωn²" in text
    done, v = run.result.design, run.result.verification
    f = full_design_facts(done.inputs, done.design, v.report, v.first_order)
    wc, theta, wn, zeta = f.crossover_rad_s, f.loop_delay_s, f.wn_rad_s, f.zeta
    lag = math.atan2(2 * zeta * wn * wc, wn * wn - wc * wc)
    by_hand = 90 + math.degrees(math.atan(wc / f.z) - lag - wc * theta)
    assert_allclose(f.budget_pm_deg, by_hand, rtol=1e-12)
    assert_allclose(f.budget_pm_deg, f.phase_margin_deg, atol=1e-6)
    note = " ".join(plain_text(p) for p in run.content.discussion["4.1"])
    assert "resonant peak" in note and "the crossover is unique" not in note
    assert "complex pair" in " ".join(summary_lines(run.content))
