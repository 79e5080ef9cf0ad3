"""A fleet of second-order motors: a plant table with k0, p1, p2 (issue 23)."""

import json
import math

import pyarrow.parquet as pq
import pytest
from numpy.testing import assert_allclose

from motorloop.cli import main
from motorloop.defaults import DEFAULT_QUESTION
from motorloop.loop import Loop
from motorloop.model import SecondOrderPlant, lab_pole_rad_s
from motorloop.optimize.plants import design_second_order
from motorloop.specs import Specs
from motorloop.verify.loop_box import ParameterBox, verify_loop

PLANTS = "id,k0,p1,p2,delay_s,k0_lo,k0_hi,p1_lo,p1_hi\n"
PLANTS += "nominal,18.5,40,200,,,,,\n"
PLANTS += "boxed,18.5,40,300,0.002,17,20,36,44\n"
PLANTS += "swapped,18.5,50,40,,,,,\n"
PLANTS += "broken,abc,40,200,,,,,\n"
PLANTS += "outside,18.5,40,200,,,,41,44\n"


@pytest.fixture
def rows(tmp_path, capsys):
    (tmp_path / "plants.csv").write_text(PLANTS, encoding="utf-8")
    out = tmp_path / "res.parquet"
    argv = ["fleet", str(tmp_path / "plants.csv"), "-o", str(out), "--workers", "0", "--json"]
    code = main(argv)
    payload = json.loads(capsys.readouterr().out)
    return code, payload, {r["id"]: r for r in pq.read_table(out).to_pylist()}


def test_each_row_is_the_design_command_s_design_on_that_plant(rows):
    code, payload, by_id = rows
    assert code == 1 and payload["counts"] == {"pass": 2, "fail": 0, "infeasible": 0, "error": 3}
    q = DEFAULT_QUESTION
    plant = SecondOrderPlant(18.5, 40.0, 200.0)
    single = design_second_order(plant, Specs(), implementation=q.implementation, safety=q.safety)
    row = by_id["nominal"]
    assert_allclose([row["k1"], row["z"]], [single.k1, single.z], rtol=1e-12)
    assert row["binding"] == "+".join(single.binding) and row["passed"]
    assert row["design_rounds"] == 0  # a point box needs no tightening
    assert_allclose(row["a"], lab_pole_rad_s(plant), rtol=1e-12)  # where 10a stands
    assert row["p2"] == plant.p2
    # the boxed motor's nominal design misses a spec at a corner: tightened, it holds
    assert by_id["boxed"]["passed"] and by_id["boxed"]["design_rounds"] >= 1


def test_the_box_check_is_the_verifier_s_over_the_row_s_intervals(rows):
    _, _, by_id = rows
    row = by_id["boxed"]
    plant = SecondOrderPlant(18.5, 40.0, 300.0, 0.002 + DEFAULT_QUESTION.implementation.total_s)
    from motorloop.controller import PIController

    box = ParameterBox((("k0", (17.0, 20.0)), ("p1", (36.0, 44.0))))
    report = verify_loop(Loop(plant, PIController(row["k1"], row["z"])), Specs(), box=box,
                         grid_points=5)  # fmt: skip
    for check in report.checks:
        assert_allclose(row[f"worst_{check.name}"], check.worst, rtol=1e-12)
        assert row[f"pass_{check.name}"] == check.passed
    # the box holds the nominal plant: its worst PM is no better than the design's own
    assert row["worst_pm"] <= row["phase_margin_deg"] + 1e-9
    assert report.evaluated == 25


def test_a_bad_row_is_that_row_s_error(rows):
    _, _, by_id = rows
    assert "swap them" in by_id["swapped"]["error"]
    assert "is not a number" in by_id["broken"]["error"]
    assert "interval must hold the plant: p1 40" in by_id["outside"]["error"]
    assert all(math.isnan(by_id[n]["k1"]) for n in ("swapped", "broken", "outside"))


def test_the_design_s_margin_agrees_with_python_control(rows):
    import control
    import numpy as np

    _, _, by_id = rows
    row = by_id["nominal"]
    tau = DEFAULT_QUESTION.implementation.total_s
    s = control.tf("s")
    loop = (row["k1"] * (s + row["z"]) / (row["z"] * s)) * (
        18.5 * 40 * 200 / ((s + 40) * (s + 200))
    )
    pade = control.tf(*control.pade(tau, 10))
    _, pm, _, _, wgc, _ = control.stability_margins(loop * pade)
    assert_allclose(row["phase_margin_deg"], pm, atol=1e-3)
    assert_allclose(row["crossover_rad_s"], wgc, rtol=1e-6)
    assert np.isfinite(row["gain_margin_db"])


@pytest.mark.parametrize(
    ("header", "fragment"),
    [("id,k0,a,p1,p2\nm,1,2,3,4\n", "give k0 and a, or k0, p1 and p2"),
     ("id,k0,p1\nm,1,2\n", "missing p2")],
)  # fmt: skip
def test_a_mixed_or_short_header_is_refused_in_one_line(tmp_path, capsys, header, fragment):
    (tmp_path / "plants.csv").write_text(header, encoding="utf-8")
    argv = ["fleet", str(tmp_path / "plants.csv"), "-o", str(tmp_path / "r.parquet")]
    assert main([*argv, "--workers", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and fragment in err


def test_values_outside_the_model_s_ranges_are_row_errors_not_a_crash(tmp_path, capsys):
    # 1e300 passed the plant's own check, and its first-order pole overflowed: exit 2
    table = "id,k0,p1,p2,p2_lo\nhuge,18.5,1e300,2e300,\nzero,18.5,0,200,\n"
    table += "nanbox,18.5,40,200,nan\nbelow,18.5,40,200,1e-3\n"
    (tmp_path / "plants.csv").write_text(table, encoding="utf-8")
    out = tmp_path / "r.parquet"
    argv = ["fleet", str(tmp_path / "plants.csv"), "-o", str(out), "--workers", "0"]
    assert main([*argv, "--json"]) == 1
    errors = {r["id"]: r["error"] for r in pq.read_table(out).to_pylist()}
    assert errors["huge"].startswith("p1 = 1e+300 must be in")
    assert errors["zero"].startswith("p1 = 0 must be in")
    assert errors["nanbox"].startswith("p2_lo = nan must be in")
    assert "the box must keep p1 <= p2" in errors["below"]
