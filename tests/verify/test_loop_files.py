"""margins, simulate and verify read the loop from --model FILE --design FILE, any plant kind."""

import json

import pytest
from numpy.testing import assert_allclose

from motorloop.cli import main
from motorloop.controller import PIController
from motorloop.defaults import LAB_MOTOR
from motorloop.loop import Loop
from motorloop.model import SecondOrderPlant
from motorloop.serialize import load_controller
from motorloop.verify.loop_engine import simulate_loop
from motorloop.verify.options import SimulationOptions


def _run(capsys, *argv):
    code = main([*argv, "--json"])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code in (0, 1) and out else None), err


@pytest.fixture
def motor_files(tmp_path, capsys):
    motor = tmp_path / "motor.json"
    motor.write_text(json.dumps(LAB_MOTOR.symbol_values()))
    design = tmp_path / "design.json"
    assert main(["design", "--model", str(motor), "-o", str(design)]) == 0
    capsys.readouterr()
    return motor, design


def test_margins_of_a_motor_file_are_those_the_full_model_design_claims(motor_files, capsys):
    # Two computations of one loop: the design's own figures (the second-order synthesis's
    # dense scan) and the margin engine on the loop margins --model builds.
    motor, design = motor_files
    code, payload, err = _run(capsys, "margins", "--model", str(motor), "--design", str(design))
    assert code == 0 and err == ""
    claimed = json.loads(design.read_text())
    assert_allclose(payload["phase_margin_deg"], claimed["phase_margin_deg"], rtol=1e-6)
    assert_allclose(payload["gain_crossover_rad_s"], claimed["crossover_rad_s"], rtol=1e-6)


def test_simulate_a_recommended_second_order_model(tmp_path, capsys, motor_files):
    _, design = motor_files
    num, den = LAB_MOTOR.full_coefficients()
    poles = LAB_MOTOR.full_poles_rad_s()
    plant = SecondOrderPlant(num[0] / den[2], -poles[0].real, -poles[1].real)
    model = tmp_path / "model.json"
    model.write_text(
        json.dumps(
            {
                "kind": "IdentifiedModel",
                "k0": 18.0,
                "a": 40.0,
                "models": {
                    "recommended": "second-order",
                    "reason": "test",
                    "recommended_plant": {"kind": "SecondOrderPlant", **plant.to_dict()},
                },
            }
        )
    )
    argv = ["simulate", "--model", str(model), "--design", str(design), "--duration", "0.5"]
    code, payload, err = _run(capsys, *argv)
    assert code == 0 and err == ""
    direct = simulate_loop(Loop(plant, load_controller(design)), SimulationOptions(duration_s=0.5))
    assert_allclose(payload["overshoot_percent"], direct.metrics.overshoot_percent, rtol=1e-12)
    assert payload["stable"] and payload["settles"]
    # verify takes the recommended model too, nominally (its file's box is the first
    # order fit's), through the Loop engine: its PM is the one margins gives
    code, verdict, err = _run(capsys, "verify", "--model", str(model), "--design", str(design))
    assert code in (0, 1) and err == "" and verdict["model"].startswith("second-order")
    assert verdict["box"] == {} and verdict["evaluated"] == 1
    _, figures, _ = _run(capsys, "margins", "--model", str(model), "--design", str(design))
    pm = next(c for c in verdict["checks"] if c["name"] == "pm")["worst"]
    assert_allclose(pm, figures["phase_margin_deg"], rtol=1e-9)


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (
            ["--model", "M", "--design", "D", "--k1", "1"],
            "--design gives the controller: drop --k1",
        ),
        (
            ["--model", "M", "--k0", "18", "--k1", "3", "--z", "40"],
            "--model gives the plant: drop --k0",
        ),
        (["--model", "M"], "give the controller: --design FILE"),
        (["--design", "D"], "give the plant: --model FILE, or --k0 and --a"),
        (["--design", "D", "--num", "1", "--den", "1 1"], "drop --num"),
    ],
)
@pytest.mark.parametrize("command", ["margins", "simulate"])
def test_a_loop_with_a_part_missing_or_given_twice_is_refused(
    motor_files, capsys, command, argv, fragment
):
    motor, design = motor_files
    files = {"M": str(motor), "D": str(design)}
    if command == "simulate" and "--num" in argv:
        argv = argv[:2]  # simulate has no --num; its --design alone lacks the plant
        fragment = "give the plant"
    code, _, err = _run(capsys, command, *[files.get(a, a) for a in argv])
    assert code == 2 and len(err.strip().splitlines()) == 1 and fragment in err


@pytest.mark.parametrize("controller", ["pi", "pid"])
def test_a_design_file_on_the_numbers_plant_gives_the_figures_it_claims(
    tmp_path, capsys, controller
):
    # design writes the file for k0, a (its default implementation delay in it); margins
    # on --design FILE --k0 --a rebuilds that loop and must find the PM the design claims.
    design = tmp_path / "design.json"
    plant = ["--k0", "18.52", "--a", "40"]
    assert main(["design", *plant, "--controller", controller, "-o", str(design)]) == 0
    capsys.readouterr()
    claimed = json.loads(design.read_text())
    code, payload, err = _run(capsys, "margins", "--design", str(design), *plant)
    assert code == 0 and err == ""
    assert_allclose(payload["phase_margin_deg"], claimed["phase_margin_deg"], rtol=1e-6)
    code, run, err = _run(capsys, "simulate", "--design", str(design), *plant, "--duration", "1")
    assert code == 0 and err == "" and run["stable"]


def test_a_model_file_with_gain_flags_is_the_loop_engine_on_that_plant(motor_files, capsys):
    from motorloop.identify.loadmodel import load_model
    from motorloop.verify.loop_engine import rational_loop
    from motorloop.verify.margin_engine import margins

    motor, _ = motor_files
    code, payload, err = _run(capsys, "margins", "--model", str(motor), "--k1", "2", "--z", "30")
    assert code == 0 and err == ""
    direct = margins(rational_loop(Loop(load_model(motor).plant, PIController(2.0, 30.0))))
    assert_allclose(payload["phase_margin_deg"], direct.phase_margin_deg, rtol=1e-9)
