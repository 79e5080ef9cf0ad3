"""A motor with complex poles: its plant kind, its design and the commands that use it.

When L/R is comparable to J/b the full model's poles are a complex pair. The plant kind
(:class:`UnderdampedPlant`, the (wn, zeta) form) carries them and a dead time; the PI is
designed on the frequency response and gated by the margin engine; python-control on the
same loop (Padé for the delay) and a brute-force search are the independent checks.
"""

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from motorloop.cli import main
from motorloop.controller import PIController
from motorloop.errors import ParameterError
from motorloop.identify.loadmodel import load_model
from motorloop.loop import Loop
from motorloop.model import MotorParameters, SecondOrderPlant, UnderdampedPlant
from motorloop.optimize.full import design_full, has_complex_poles
from motorloop.optimize.pid_figures import exact_figures, misses
from motorloop.specs import Specs

#: R, L, Ke, Kn, J, b: L/R = 25 ms against J R/(Ke Kn) = 80 ms, zeta = 0.89.
RESONANT = MotorParameters(2.0, 0.05, 0.05, 0.05, 1e-4, 1e-5)
IMPLEMENTATION_S = 0.0015


def test_the_motor_has_a_complex_pair_and_its_plant_kind_holds_it():
    assert has_complex_poles(RESONANT)
    plant = RESONANT.delayed(IMPLEMENTATION_S)
    assert isinstance(plant, UnderdampedPlant) and 0.0 < plant.zeta < 1.0
    # The same G(s): the coefficients, normalised, and the roots of the motor's polynomial.
    (num_m,), den_m = RESONANT.full_coefficients()
    (num_p,), den_p = plant.full_coefficients()
    assert_allclose(np.array(den_m) / den_m[0], den_p, rtol=1e-12)
    assert_allclose(num_m / den_m[0], num_p, rtol=1e-12)
    assert_allclose(sorted(np.roots(den_p), key=lambda r: r.imag), plant.full_poles_rad_s())
    assert plant.delay_s == IMPLEMENTATION_S
    # The guide's a: the first-order reduction with s^2 dropped, d0/d1.
    assert math.isclose(plant.first_order().a, den_p[2] / den_p[1], rel_tol=1e-12)


def test_real_poles_stay_the_real_kind_and_zeta_one_is_refused_with_the_real_poles():
    real = MotorParameters(2.0, 0.005, 0.05, 0.05, 1e-4, 1e-5).delayed(0.0)
    assert isinstance(real, SecondOrderPlant)
    with pytest.raises(ParameterError, match="use SecondOrderPlant with p1") as err:
        UnderdampedPlant(k0=2.0, wn_rad_s=10.0, zeta=1.25)
    p1, p2 = (
        float(x) for x in str(err.value).split("p1 = ")[1].split(" rad/s")[0].split(", p2 = ")
    )
    # The poles the message names are the same polynomial's roots: s^2 + 25 s + 100.
    assert_allclose(SecondOrderPlant(2.0, p1, p2).full_coefficients()[1], (1.0, 25.0, 100.0))


def test_a_dead_time_on_a_resonant_motor_loop_is_held_not_refused():
    loop = Loop(RESONANT, PIController(0.5, 10.0)).with_extra_delay(0.02)
    assert isinstance(loop.plant, UnderdampedPlant) and loop.delay_s == 0.02


@pytest.fixture(scope="module")
def design():
    return design_full(RESONANT, Specs(), safety=0.01, dead_time_s=IMPLEMENTATION_S)


def test_the_design_meets_every_spec_by_python_control(design):
    import control

    (num,), den = RESONANT.full_coefficients()
    pi = design.controller
    loop = (
        control.tf([pi.kp, pi.ki], [1.0, 0.0])
        * control.tf([num], list(den))
        * control.tf(*control.pade(IMPLEMENTATION_S, 9))
    )
    gm, pm, _, wc = control.margin(loop)
    assert pm >= 80.0 * 1.01 - 1e-6 and 20 * math.log10(gm) >= 20.0
    assert_allclose(pm, design.figures.phase_margin_deg, atol=1e-4)
    assert_allclose(wc, design.figures.crossover_rad_s, rtol=1e-5)
    assert all(p.real < 0 for p in control.poles(control.feedback(loop)))
    # |KG| beyond the barrier (10 a of the reduction) stays below -10 dB.
    w = np.geomspace(10 * design.plant.first_order().a, 1e6, 4000)
    assert 20 * math.log10(np.abs(loop(1j * w)).max()) <= -10.0
    assert design.method == "exact search (complex poles)"


def test_the_design_is_the_largest_feasible_ki_by_brute_force(design):
    # The loop's plant: the motor with the implementation delay; a from the motor (L = 0).
    plant, specs = RESONANT.delayed(IMPLEMENTATION_S), Specs()
    barrier = specs.hf_factor * RESONANT.first_order().a

    def feasible(k1, z):
        return not misses(
            exact_figures(plant, PIController(k1, z), specs, barrier_rad_s=barrier), specs, 0.01
        )

    best = 0.0
    for z in np.geomspace(2.0, 60.0, 24):
        lo, hi = 1e-3, 20.0
        if not feasible(lo, z):
            continue
        for _ in range(24):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if feasible(mid, z) else (lo, mid)
        best = max(best, lo)
    assert best > 0.0
    assert design.controller.k1 >= best * (1 - 1e-3)  # no grid point beats the design


def test_a_sharp_resonance_is_designed_at_its_optimum_not_at_a_pure_integrator():
    # zeta = 0.1: a frequency-grid NLP settled on z = 2165 rad/s with k1 = 0.043 (its GM
    # rows are conservative near the resonance); the largest feasible ki is about 0.074.
    plant, specs = UnderdampedPlant(18.5, 60.0, 0.1, IMPLEMENTATION_S), Specs()
    d = design_full(plant, specs, safety=0.01, dead_time_s=IMPLEMENTATION_S)
    barrier = specs.hf_factor * plant.first_order().a

    def misses_at(k1, z):
        exact = exact_figures(plant, PIController(k1, z), specs, barrier_rad_s=barrier)
        return misses(exact, specs, 0.01)

    assert not misses_at(d.controller.k1, d.controller.z)
    assert d.binding == ("gm",)
    assert abs(d.figures.gain_margin_db - 20 - 20 * math.log10(1.01)) < 1e-6
    for z in np.geomspace(d.controller.z / 4, d.controller.z * 4, 9):  # no nearby zero beats it
        assert misses_at(d.controller.k1 * 1.002, z)


def test_other_objectives_are_refused_with_the_reason():
    with pytest.raises(ParameterError, match="needs real poles"):
        design_full(RESONANT, Specs(), objective="crossover")


def test_design_verify_and_simulate_take_a_resonant_motor_file(tmp_path, capsys):
    motor = tmp_path / "motor.json"
    motor.write_text(json.dumps(RESONANT.symbol_values()))
    out = tmp_path / "design.json"
    assert main(["design", "--model", str(motor), "-o", str(out), "--json"]) == 0
    designed = json.loads(capsys.readouterr().out)
    assert main(["verify", "--model", str(motor), "--design", str(out), "--json"]) == 0
    verdict = json.loads(capsys.readouterr().out)
    assert verdict["passed"] is True
    assert main(["simulate", "--model", str(motor), "--design", str(out), "--json"]) == 0
    step = json.loads(capsys.readouterr().out)
    assert step["stable"] is True and step["settles"] is True
    assert_allclose(designed["phase_margin_deg"], 80.8, atol=1e-3)


def test_a_model_file_may_hold_the_underdamped_kind(tmp_path):
    path = tmp_path / "plant.json"
    plant = UnderdampedPlant(k0=20.0, wn_rad_s=30.0, zeta=0.3, delay_s=0.002)
    path.write_text(json.dumps({"kind": "UnderdampedPlant", **plant.to_dict()}))
    assert load_model(path).plant == plant


def test_a_pid_answer_the_margin_engine_cannot_measure_falls_back_to_the_pi():
    # On this resonant plant with 11.5 ms of delay IPOPT's PID has kp = 1.5e-8: a zero
    # near 5e6 rad/s puts ~9e4 phase crossovers below the engine's search limit. That
    # answer cannot be certified; the PI optimum is kept and the status says why.
    from motorloop.optimize.pid_design import design_pid

    plant = UnderdampedPlant(20.0, 30.0, 0.3, 0.0115)
    d = design_pid(plant, Specs(), safety=0.01)
    assert d.comparison is not None
    assert d.controller.ki >= d.comparison.controller.ki * (1 - 1e-12)
    barrier = Specs().hf_factor * plant.first_order().a
    assert not misses(
        exact_figures(plant, d.controller, Specs(), barrier_rad_s=barrier), Specs(), 0.01
    )
