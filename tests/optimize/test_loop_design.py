import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from motorloop.cli import main
from motorloop.controller import PIController
from motorloop.derivation.compiled import NUMPY
from motorloop.identify.freqdata import from_points
from motorloop.model import FirstOrderPlant
from motorloop.optimize.box import PlantBox
from motorloop.optimize.loop_design import design_continuous, design_measured, design_sampled
from motorloop.optimize.responses import DiscretePI, SampledPlant
from motorloop.specs import Specs
from motorloop.verify.disk import disk_margin
from motorloop.verify.margin_report import sampled_figures
from motorloop.verify.rational import RationalLoop
from motorloop.verify.sensitivity import sensitivity_peaks
from motorloop.verify.zoh import sampled_pi_loop, zoh_sample

PLANT = FirstOrderPlant(18.52, 40.0)


def test_sampled_responses_match_the_verifier():
    # The optimiser's factored response of C(z) G_zoh(z) equals the verifier's L(z).
    t, pi = 1e-3, PIController(1.2, 60.0)
    g = zoh_sample(RationalLoop(*PLANT.coefficients(), delay_s=0.0235), t)
    w = np.geomspace(0.5, 0.999 * math.pi / t, 20_000)
    lg, pg = SampledPlant.from_loop(g).terms(NUMPY, w)
    lc, pc = DiscretePI.of(t).terms(NUMPY, w, pi.k1, pi.z)
    ours = np.exp(lg + lc + 1j * (pg + pc))
    ref = sampled_pi_loop(PLANT, pi, t, computation_delay_s=0.0235).response(w)
    assert_allclose(ours, ref, rtol=1e-8)
    # The phase is continuous: it is numpy's unwrapped phase of the verifier's L.
    unwrapped = np.unwrap(np.angle(ref))
    offset = np.round((pg[0] + pc[0] - unwrapped[0]) / (2 * np.pi)) * 2 * np.pi
    assert_allclose(pg + pc, unwrapped + offset, atol=1e-7)


def test_sampled_design_meets_the_specs_on_the_exact_sampled_loop():
    specs = Specs()
    d = design_sampled(PLANT, specs, 1e-3, computation_delay_s=5e-4)
    loop = sampled_pi_loop(PLANT, d.controller, 1e-3, computation_delay_s=5e-4)
    m, extra = sampled_figures(loop)
    assert m.stable
    assert m.phase_margin_deg >= specs.pm_deg * (1 - 1e-10)
    assert m.delay_margin_s >= specs.delay_s * (1 - 1e-10)
    assert m.gain_margin_db >= specs.gm_db
    assert set(d.binding) == {"pm", "delay"}
    # The binding figure is on its bound, not merely near it.
    assert_allclose(m.phase_margin_deg, specs.pm_deg, rtol=1e-9)
    # Half a sample of delay is a good stand-in at 1 kHz: the designs agree to 0.5 %.
    assert_allclose(d.controller.k1, d.comparison["controller"]["k1"], rtol=5e-3)


def test_sampled_design_at_a_slow_rate_differs_from_the_continuous_one():
    # At 100 Hz the sampled loop costs phase that T/2 does not fully capture.
    d = design_sampled(PLANT, Specs(pm_deg=60, delay_s=0.0), 1e-2)
    assert d.figures["phase_margin_deg"] >= 60 * (1 - 1e-10)
    assert abs(d.comparison["phase_margin_deg"] - 60.0) > 1e-3


@pytest.mark.parametrize("semantics", ["lab", "robust"])
def test_ms_bound_holds_and_binds(semantics):
    specs = Specs(pm_deg=45, gm_db=6, delay_s=0.02, semantics=semantics, ms_max=1.3)
    d = design_continuous(PLANT, specs)
    tau = 0.02 if semantics == "robust" else 0.0
    ms = sensitivity_peaks(RationalLoop.from_pi(d.controller, PLANT, extra_delay_s=tau))
    assert ms.sensitivity_peak <= 1.3 * (1 + 1e-9)
    if "ms" in d.binding:
        assert ms.sensitivity_peak >= 1.3 * (1 - 1e-3)


def test_disk_margin_bound_over_a_box():
    box = PlantBox(PLANT, (16.0, 21.0), (35.0, 45.0))
    specs = Specs(pm_deg=45, gm_db=6, semantics="robust", disk_margin_min=0.9)
    d = design_continuous(PLANT, specs, box=box)
    for p in [PLANT, *box.corners()]:
        alpha = disk_margin(RationalLoop.from_pi(d.controller, p, extra_delay_s=0.02)).alpha
        assert alpha >= 0.9 * (1 - 1e-9)


def _points(delay_s=0.0, n=10):
    w = np.geomspace(4, 200, n)
    g = PLANT.k0 * PLANT.a / (1j * w + PLANT.a) * np.exp(-1j * w * delay_s)
    return from_points(w, 20 * np.log10(np.abs(g)), np.degrees(np.angle(g)))


def test_data_driven_design_round_trip():
    # Noiseless points of the model itself: the data-driven design is the model's design
    # up to the interpolation between the points.
    d = design_measured(_points(n=25), Specs())
    assert_allclose(d.figures["phase_margin_deg"], 80.0, rtol=1e-9)
    assert_allclose(d.controller.k1, d.comparison["controller"]["k1"], rtol=0.02)


def test_data_driven_design_sees_what_the_model_misses():
    # The points hold a 3 ms delay that the first-order model leaves out: the model's
    # design misses PM 80 on the measured loop, the data-driven one meets it.
    d = design_measured(_points(delay_s=0.003), Specs())
    assert d.figures["phase_margin_deg"] >= 80 * (1 - 1e-10)
    assert d.comparison["phase_margin_deg"] < 79.0
    assert math.isnan(d.figures["hf_gain_db"])  # no point beyond 10 a = 400 rad/s


def _json(capsys, argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_design_cli_sampled_and_verify(capsys, tmp_path):
    out = _json(capsys, ["design", "--k0", "18.52", "--a", "40", "--sample-time", "1e-3"])
    assert out["design_kind"] == "sampled" and out["model_based"]["controller"]["k1"] > 0
    assert "delay_margin_samples" in out
    design = tmp_path / "d.json"
    argv = ["design", "--k0", "18.52", "--a", "40", "--ms-max", "1.4", "--pm", "45"]
    assert main([*argv, "--gm", "6", "--semantics", "robust", "-o", str(design)]) == 0
    capsys.readouterr()
    model = tmp_path / "m.json"
    model.write_text(json.dumps({"k0": 18.52, "a": 40.0}))
    assert main(["verify", "--model", str(model), "--design", str(design), "--examples", "0"]) == 0


def test_design_cli_refuses_mixed_options(capsys):
    for argv in (
        ["design", "--k0", "18.52", "--a", "40", "--ms-max", "1.4", "--objective", "crossover"],
        ["design", "--k0", "18.52", "--a", "40", "--ms-max", "1.0"],
    ):
        try:
            code = main(argv)
        except SystemExit as stop:  # --ms-max 1.0 is out of the flag's range (1, 100]
            code = stop.code
        assert code == 2
        assert capsys.readouterr().err.count("\n") == 1


def test_focus_band_limits_where_ms_is_enforced(capsys):
    # Ms is peaked near 48 rad/s; a focus band below it leaves the peak unconstrained.
    base = ["design", "--k0", "18.52", "--a", "40", "--ms-max", "1.3", "--pm", "45", "--gm", "6"]
    base += ["--semantics", "robust"]
    full = _json(capsys, base)
    band = _json(capsys, [*base, "--focus", "1:30"])
    assert full["sensitivity_peak"] <= 1.3 * (1 + 1e-9) and "ms" in full["binding"]
    assert band["sensitivity_peak_rad_s"] <= 30.0 and band["k1"] > full["k1"]


@pytest.mark.parametrize(
    "flag", [["--ms-max", "1.6"], ["--disk-margin", "0.5"], ["--sample-time", "0.005"]]
)
def test_the_grid_synthesis_on_a_motor_file_names_the_model_and_the_way_on(tmp_path, capsys, flag):
    # The file's model is the full motor model (design designs on it without these flags);
    # the grid synthesis is first order only, and said "FirstOrderPlant is missing k0, a".
    from motorloop.defaults import LAB_MOTOR

    motor = tmp_path / "motor.json"
    motor.write_text(json.dumps(LAB_MOTOR.symbol_values()))
    assert main(["design", "--model", str(motor), *flag]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "full model" in err and "first-order plant only" in err
    assert main(["design", "--model", str(motor)]) == 0  # the way on the message names
