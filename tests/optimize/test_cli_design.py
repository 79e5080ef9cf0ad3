import json
import subprocess
import sys

from motorloop import PIController, serialize
from motorloop.cli import main

KEYS = {
    "k1",
    "z",
    "kp",
    "ki",
    "crossover_rad_s",
    "phase_margin_deg",
    "gain_margin_db",
    "delay_margin_s",
    "hf_gain_db",
    "binding",
    "semantics",
    "objective",
    "status",
}


def test_design_json_contract(capsys, tmp_path):
    out = tmp_path / "design.json"
    argv = ["design", "--k0", "2.5", "--a", "5", "--implementation-delay", "0"]
    assert main([*argv, "--json", "-o", str(out)]) == 0  # a continuous PI: GM is infinite
    payload = json.loads(capsys.readouterr().out)
    assert KEYS <= set(payload)
    assert payload["gain_margin_db"] == "inf" and payload["binding"] == ["pm", "hf"]
    assert payload["semantics"] == "lab" and payload["objective"] == "ki"
    doc = json.loads(out.read_text())
    # The controller names its kind, in the file and in --json (issue 23).
    assert doc["kind"] == "PIDesign" and doc["controller"] == payload["controller"]
    assert payload["controller"] == {"kind": "PIController", "k1": payload["k1"], "z": payload["z"]}
    assert doc["plant"]["k0"] == 2.5 and doc["specs"]["pm_deg"] == 80.0
    loaded = serialize.load(PIController, out)
    assert loaded.k1 == payload["k1"] and loaded.z == payload["z"]


def test_robust_semantics_with_dead_time(capsys):
    argv = ["design", "--k0", "2.5", "--a", "5", "--dead-time", "0.01", "--semantics", "robust"]
    assert main([*argv, "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["semantics"] == "robust" and payload["gain_margin_db"] >= 20 - 1e-9


def test_infeasible_specs_exit_2_with_one_line():
    cmd = [
        sys.executable,
        "-m",
        "motorloop",
        "design",
        "--k0",
        "2.5",
        "--a",
        "5",
        "--objective",
        "energy",
        "--target-crossover",
        "100",
        "--json",
    ]
    result = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert "cannot all hold" in result.stderr and "delay" in result.stderr


def test_missing_plant_is_a_clear_error(capsys):
    assert main(["design", "--k0", "2.5"]) == 2
    assert "--k0 and --a go together" in capsys.readouterr().err


def test_cold_design_path_imports_no_sympy_control_or_scipy():
    code = (
        "import sys, io, contextlib\nfrom motorloop.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['design', '--k0', '2.5', '--a', '5', '--json'])\n"
        "print([m for m in ('sympy', 'control', 'scipy', 'scipy.signal', 'matplotlib') "
        "if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_batch_csv_from_the_cli(capsys, tmp_path):
    path = tmp_path / "plants.csv"
    path.write_text("k0,a\n2.5,5\n18.52,40\n")
    assert main(["design", "--plants", str(path), "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["count"] == 2 and payload["designs"][0]["binding"] == ["pm", "hf"]


def test_implementation_delay_flag_is_dead_time_in_the_loop_and_is_written(capsys, tmp_path):
    from numpy.testing import assert_allclose

    base = ["design", "--k0", "18.5", "--a", "40", "--json"]
    assert main([*base, "--dead-time", "0.0015", "--implementation-delay", "0"]) == 0
    by_dead_time = json.loads(capsys.readouterr().out)
    out = tmp_path / "design.json"
    assert main([*base, "--implementation-delay", "0.0015", "-o", str(out)]) == 0
    by_flag = json.loads(capsys.readouterr().out)
    assert_allclose([by_flag["k1"], by_flag["z"]], [by_dead_time["k1"], by_dead_time["z"]])
    written = json.loads(out.read_text())["implementation_delay"]
    assert_allclose([written["sample_period_s"], written["total_s"]], [1e-3, 1.5e-3], rtol=1e-12)
    # A model file carrying the delay designs the same loop without the flag.
    model = tmp_path / "model.json"
    model.write_text(
        json.dumps(
            {
                "kind": "IdentifiedModel",
                "plant": {"k0": 18.5, "a": 40.0},
                **{"implementation_delay": written},
            }
        )
    )
    assert main(["design", "--model", str(model), "--json"]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert_allclose([from_file["k1"], from_file["z"]], [by_flag["k1"], by_flag["z"]], rtol=1e-12)


def test_a_plant_table_is_asked_the_same_question_as_one_plant(capsys, tmp_path):
    from numpy.testing import assert_allclose

    plants = tmp_path / "plants.csv"
    plants.write_text("k0,a\n18.5,40\n")
    for delay in ([], ["--implementation-delay", "0.004"]):
        assert main(["design", "--plants", str(plants), *delay, "--json"]) == 0
        table = json.loads(capsys.readouterr().out)
        assert main(["design", "--k0", "18.5", "--a", "40", *delay, "--json"]) == 0
        one = json.loads(capsys.readouterr().out)
        assert table["question"] == one["question"]
        row = table["designs"][0]
        assert_allclose([row["k1"], row["z"]], [one["k1"], one["z"]], rtol=1e-6)


def test_a_design_that_fails_its_own_check_exits_1(monkeypatch, capsys):
    # A solver optimum whose recomputed figures miss the PM is a failed check (exit 1),
    # not bad input (2) and never a printed design.
    import dataclasses

    from motorloop.cli import main
    from motorloop.optimize import design as design_module

    def off(real):
        return lambda *args: dataclasses.replace(real(*args), phase_margin_deg=10.0)

    # Both the closed form's figures (refused: the NLP answers) and the NLP's miss it.
    for name in ("loop_figures", "pi_loop_figures"):
        monkeypatch.setattr(design_module, name, off(getattr(design_module, name)))
    assert main(["design", "--k0", "2.5", "--a", "5", "--json"]) == 1
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "pm" in err


def test_a_spec_met_with_equality_is_said_to_be_at_its_edge(capsys):
    # The lab's design binds PM and the delay margin exactly: a delay margin of exactly
    # 20 ms is marginally stable with 20 ms. The output says so, and the safety factor
    # that keeps a margin silences it.
    from motorloop.cli import main

    assert main(["design", "--k0", "18.5", "--a", "40", "--safety", "0"]) == 0
    edge = [line for line in capsys.readouterr().out.splitlines() if "warning:" in line]
    assert len(edge) == 1 and "pm, delay met with equality" in edge[0]
    assert "marginally stable" in edge[0] and "--safety" in edge[0]
    assert main(["design", "--k0", "18.5", "--a", "40", "--safety", "0.01"]) == 0
    assert "warning:" not in capsys.readouterr().out
