"""A second user rig (issue 29): a step log with a second pole and no dead time.

The rig of :mod:`tests.reports.userdata_rig` with ``dead_time_s=0`` and a 60 ms second
lag (p2 ≈ 17 rad/s): the model comparison recommends the second order. The pipeline
designs on it, through the path of ``motorloop design --model FILE`` for a second-order
model, and verifies there: the design meets its specs on that model (recomputed here
with python-control), and the first-order design, which misses the PM spec there, is
shown in FAIL rows that do not count in the verdict. The content records are read; no
PDF is built.
"""

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from motorloop.app.assemble import run_pipeline
from motorloop.app.project import load_project
from motorloop.reports.layout import spec_verdict, summary_lines
from tests.reports.userdata_rig import write_rig

RIG = {"lag_s": 0.06, "dead_time_s": 0.0}


@pytest.fixture(scope="module")
def second_order_run(tmp_path_factory):
    """Return (project path, pipeline run) of the second-order rig's report."""
    folder = tmp_path_factory.mktemp("rig2")
    path = write_rig(folder, **RIG)
    run = run_pipeline(load_project(path))
    assert all(o.ok for o in run.outcomes), run.outcomes
    return path, run


def _recommended(project):
    from motorloop.identify.adequacy import compare_models

    comparison = compare_models(load_project(project).step_data.record)
    return comparison.recommended, comparison.recommended_plant()


def _pm_by_python_control(plant, pi, delay_s):
    """PM (deg) of K G e^(-s delay) on the second-order plant, from python-control's L(jw)."""
    import control

    s = control.tf("s")
    loop = pi.k1 * (s + pi.z) / (pi.z * s) * plant.k0 * plant.p1 * plant.p2
    loop = loop / ((s + plant.p1) * (s + plant.p2))

    def value(w):
        return complex(np.asarray(loop(1j * w)).ravel()[0])

    wc = brentq(lambda w: abs(value(w)) - 1.0, 1e-4, 1e4, xtol=1e-12)
    w = np.geomspace(1e-4, wc, 20001)
    phase = np.unwrap(np.angle([value(x) for x in w]))[-1] - wc * delay_s
    return 180.0 + math.degrees(phase)


def test_the_log_recommends_a_second_order(second_order_run):
    name, plant = _recommended(second_order_run[0])
    assert name == "second-order"
    assert 10.0 < max(plant.p1, plant.p2) < 30.0


def test_the_design_is_on_the_recommended_model_and_meets_its_specs_there(second_order_run):
    from motorloop.controller import PIController
    from motorloop.loop import Loop
    from motorloop.verify.loop_engine import loop_margins

    project, run = second_order_run
    _, plant = _recommended(project)
    model = run.content.design_model
    assert model is not None and model.kind == "SecondOrderPlant"
    assert_allclose([model.parameters[k] for k in ("k0", "p1", "p2")],
                    [plant.k0, plant.p1, plant.p2], rtol=1e-12)  # fmt: skip
    # The design file is the one written from the run: its controller on that plant.
    from motorloop.app.files import design_file_document

    doc = json.loads(json.dumps(design_file_document(run.result)))
    pi = PIController(doc["controller"]["k1"], doc["controller"]["z"])
    impl = run.result.implementation_delay
    m = loop_margins(Loop(plant, pi, implementation=impl))
    specs = run.result.specs
    assert m.phase_margin_deg >= specs.pm_deg and m.gain_margin_db >= specs.gm_db
    assert m.delay_margin_s >= specs.delay_s
    assert_allclose(m.phase_margin_deg, _pm_by_python_control(plant, pi, impl.total_s), atol=1e-3)
    rows = run.content.compliance
    pm_row = next(r for r in rows if r.spec.startswith("phase margin (nominal recommended"))
    assert pm_row.passed and math.isclose(pm_row.achieved, m.phase_margin_deg, rel_tol=1e-6)


def test_the_first_order_design_fails_on_it_in_rows_that_do_not_count(second_order_run):
    project, run = second_order_run
    _, plant = _recommended(project)
    rows = run.content.compliance
    fo = run.result.verification.first_order.controller
    pm = _pm_by_python_control(plant, fo, run.result.implementation_delay.total_s)
    row = next(r for r in rows if r.spec.startswith("phase margin (first-order design"))
    assert pm < run.result.specs.pm_deg, "the rig no longer shows the case this test is about"
    assert row.counted is False and row.passed is False
    assert_allclose(row.achieved, pm, atol=1e-3)


def test_all_pass_is_printed_only_for_the_model_designed_on(second_order_run):
    _, run = second_order_run
    rows = run.content.compliance
    total, failed = spec_verdict(rows)
    assert failed == []
    assert total == len([r for r in rows if r.counted and not math.isnan(r.required)])
    summary = "\n".join(summary_lines(run.content))
    assert f"Specs: {total} of {total} met (all pass)." in summary
    assert "Designed on the recommended second-order model" in summary
    assert "BIC lower by" in summary


def test_the_residual_warning_and_the_widened_intervals_are_still_printed(second_order_run):
    """Issue 29: identify's warning holds for the first-order design over the widened box."""
    from motorloop.reports.layout import plain_text

    _, run = second_order_run
    widened = run.result.box.widened
    assert widened, "the rig no longer has correlated residuals"
    text = " ".join(plain_text(p) for p in run.content.discussion["compliance"])
    assert "residuals are correlated" in text and "designed over the box built from them" in text
    (lo, hi) = widened[0].k0[1]
    assert f"{lo:.4g}" in text and f"{hi:.4g}" in text
