import json
import math
import subprocess
import sys

from numpy.testing import assert_allclose

from motorloop.cli import main


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_margins_json_contract_on_the_matlab_loop(capsys):
    # MATLAB allmargin documentation: GM 3.6 at 3.1623, PM 29.1104 deg at 1.7844, DM 0.2847 s.
    out = _json(capsys, ["margins", "--num", "25", "--den", "1 10 10 10", "--json"])
    assert_allclose(
        [out["gain_margin"], out["phase_margin_deg"], out["delay_margin_s"]],
        [3.6, 29.1104, 0.2847],
        rtol=2e-4,
    )
    assert_allclose(out["gain_margin_db"], 20 * 0.5563025, rtol=1e-6)
    assert out["stable"] is True
    assert_allclose(
        [out["gain_crossover_rad_s"], out["phase_crossover_rad_s"]], [1.7844, 3.1623], rtol=1e-4
    )
    assert len(out["all_gain_crossovers"]) == 1
    assert_allclose(out["all_gain_crossovers"][0]["phase_margin_deg"], 29.1104, rtol=1e-5)


def test_margins_of_a_lab_design_has_null_gain_margin(capsys):
    out = _json(
        capsys, ["margins", "--k0", "18.52", "--a", "40", "--k1", "3", "--z", "40", "--json"]
    )
    assert out["gain_margin"] == "inf" and out["gain_margin_db"] == "inf"
    assert out["phase_crossover_rad_s"] is None
    # z = a cancels the pole: L = k0 k1/s, wc = k0 k1, PM = 90, DM = pi/(2 wc).
    assert_allclose(
        [out["gain_crossover_rad_s"], out["phase_margin_deg"]], [55.56, 90.0], rtol=1e-9
    )
    with_delay = _json(
        capsys,
        [
            "margins",
            "--k0",
            "18.52",
            "--a",
            "40",
            "--k1",
            "3",
            "--z",
            "40",
            "--dead-time",
            "0.02",
            "--json",
        ],
    )
    assert_allclose(with_delay["delay_margin_s"], out["delay_margin_s"] - 0.02, rtol=1e-9)
    assert with_delay["gain_margin"] is not None


def test_simulate_json_contract_and_csv(capsys, tmp_path):
    target = tmp_path / "run.csv"
    out = _json(
        capsys,
        [
            "simulate",
            "--k0",
            "18.52",
            "--a",
            "40",
            "--k1",
            "3",
            "--z",
            "20",
            "--dead-time",
            "0.01",
            "--saturation",
            "5",
            "--duration",
            "1",
            "--reference",
            "50",
            "--sample-time",
            "0.001",
            "-o",
            str(target),
            "--json",
        ],
    )
    for key in (
        "overshoot_percent",
        "peak_time_s",
        "rise_time_s",
        "settling_time_s",
        "steady_state_error",
        "u_peak",
        "u_energy",
        "stable",
    ):
        assert key in out
    assert out["stable"] is True and out["u_peak"] <= 5.0
    assert len(target.read_text().splitlines()) == 1002


def test_bad_input_gives_one_line_and_exit_2(capsys):
    cases = [
        ["margins", "--num", "x", "--den", "1 1"],
        ["margins", "--num", "1"],
        ["margins", "--k0", "1", "--a", "2"],
        ["margins", "--num", "1", "--den", "1 1", "--dead-time", "-1"],
        ["simulate", "--k0", "-1", "--a", "40", "--k1", "3", "--z", "40"],
        ["simulate", "--k0", "1", "--a", "40", "--k1", "3", "--z", "40", "--duration", "0"],
    ]
    for argv in cases:
        try:
            code = main(argv)
        except SystemExit as stop:  # a flag out of its range stops in argparse
            code = stop.code
        assert code == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error" in err, argv


def test_cli_help_does_not_import_heavy_modules():
    code = (
        "import sys; from motorloop.cli import main\n"
        "try: main(['margins', '--help'])\nexcept SystemExit: pass\n"
        "print(sorted(m for m in ('scipy', 'control', 'hypothesis', 'matplotlib') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().endswith("[]")


def test_verifier_shares_no_code_with_the_optimiser_or_the_derivation():
    # Independence: running the margin engine, the fast evaluator, a simulation and a spec
    # check never imports the optimiser or the derivation's compiled formulas.
    code = (
        "import sys\n"
        "from motorloop.controller import PIController\n"
        "from motorloop.model import FirstOrderPlant\n"
        "from motorloop.specs import Specs\n"
        "import motorloop.verify as v\n"
        "p, c = FirstOrderPlant(18.52, 40.0), PIController(3.0, 40.0)\n"
        "v.margins(v.RationalLoop.from_pi(c, p)); v.pi_loop_margins(1, 2, 3, 4, 0.01)\n"
        "v.simulate(p, c); v.verify_design(p, c, Specs(), examples=5)\n"
        "print(sorted(m for m in sys.modules if m.startswith(('motorloop.derivation', "
        "'motorloop.optimize'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_simulate_on_the_embedded_bench(capsys):
    out = _json(
        capsys,
        [
            "simulate",
            "--bench",
            "--k1",
            "3",
            "--z",
            "40",
            "--reference",
            "50",
            "--saturation",
            "5",
            "--duration",
            "0.5",
            "--json",
        ],
    )
    assert out["stable"] is True and out["u_peak"] <= 5.0
    # Coulomb friction and the dead zone leave a small error; the integrator keeps it small.
    assert abs(out["steady_state_error"]) < 0.5


def test_simulate_says_settled_only_when_the_record_ends_at_the_reference(capsys):
    # z = a: the closed loop is first order with time constant 1/(k0 k1) = 1/(2 * 0.5) = 1 s,
    # so a 1 s record ends at 1 - e^-1 = 63 % of the step: converging, not settled.
    argv = ["simulate", "--k0", "2", "--a", "40", "--k1", "0.5", "--z", "40"]
    short = _json(capsys, [*argv, "--json"])
    assert short["converging"] is True and short["settles"] is False
    assert abs(short["final_value"] - (1 - math.exp(-1))) < 0.01
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "has NOT settled by its end (1 s)" in text
    # The largest sample of a rising record is its last: not a peak.
    assert "1 s (the end of the record, not a peak inside it)" in text
    # Five time constants later it is within the 2 % band: settled.
    long = _json(capsys, [*argv, "--duration", "6", "--json"])
    assert long["settles"] is True and long["settling_time_s"] < 6.0
