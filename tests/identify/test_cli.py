import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.io
from numpy.testing import assert_allclose

from motorloop.cli import main
from motorloop.identify.freqfit import magnitude_db
from motorloop.model import FirstOrderPlant
from motorloop.serialize import load

REQUIRED = {"k0", "a", "delay_s", "offset", "ci95", "fit_percent", "method"}


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_identify_step_on_plant_log_without_flags(tmp_path, sim, capsys):
    t, u, y = sim.step(sigma=0.2, seed=1, offset=0.4)
    log = sim.plant_log(tmp_path / "step.csv", t, u, y)
    doc = _json(capsys, ["identify", "step", str(log), "--json", "-o", str(tmp_path / "m.json")])
    assert REQUIRED <= set(doc)
    assert set(doc["ci95"]) >= {"k0", "a"}
    assert doc["ci95"]["a"][0] < 40.0 < doc["ci95"]["a"][1]
    assert doc["provenance"]["step_time_s"] == pytest.approx(0.2)
    assert doc["provenance"]["columns"]["output"] == "speed_rad_s"
    plant = load(FirstOrderPlant, tmp_path / "m.json")
    assert plant.k0 == pytest.approx(doc["k0"], rel=1e-12)


def test_identify_step_toml_model_file(tmp_path, sim, capsys):
    t, u, y = sim.step(sigma=0.2, seed=2, delay_s=0.01)
    log = sim.plant_log(tmp_path / "step.csv", t, u, y)
    assert (
        main(["identify", "step", str(log), "--fit-dead-time", "-o", str(tmp_path / "m.toml")]) == 0
    )
    out = capsys.readouterr().out
    assert "95 % CI" in out and "63-percent" in out
    plant = load(FirstOrderPlant, tmp_path / "m.toml")
    assert plant.delay_s == pytest.approx(0.01, abs=1e-3)


def test_identify_step_mat_with_label_flags(tmp_path, sim, capsys):
    t, u, y = sim.step(sigma=0.1)
    path = tmp_path / "scope.mat"
    scipy.io.savemat(path, {"ScopeData": sim.scope_struct(t, [("Voltage", u), ("Tacho", -y)])})
    argv = [
        "identify",
        "step",
        str(path),
        "--input",
        "Voltage",
        "--speed",
        "2",
        "--invert",
        "--json",
    ]
    doc = _json(capsys, argv)
    assert doc["provenance"]["output_sign"] == -1
    assert doc["k0"] == pytest.approx(18.52, rel=0.01)


def test_identify_freq_table_and_joint(tmp_path, sim, capsys):
    w = np.geomspace(4, 200, 6)
    table = tmp_path / "table.csv"
    table.write_text(
        "frequency,gain_db\n"
        + "".join(
            f"{f:.8g},{g:.8g}\n"
            for f, g in zip(w / (2 * np.pi), magnitude_db(w, 18.52, 40.0), strict=True)
        )
    )
    doc = _json(capsys, ["identify", "freq", str(table), "--freq-unit", "Hz", "--json"])
    assert REQUIRED <= set(doc)
    assert doc["method"] == "frequency-lsq"
    assert_allclose([doc["k0"], doc["a"]], [18.52, 40.0], rtol=1e-6)
    assert doc["cross_check"]["method"].startswith("asymptotes")
    t, u, y = sim.step(sigma=0.2, seed=3)
    log = sim.plant_log(tmp_path / "step.csv", t, u, y)
    doc = _json(
        capsys, ["identify", "freq", str(table), "--freq-unit", "Hz", "--step", str(log), "--json"]
    )
    assert doc["method"] == "joint-lsq"
    assert {d["parameter"] for d in doc["disagreement"]} == {"k0", "a"}


def test_plan_prints_table_one_and_template_round_trips(tmp_path, capsys):
    out = tmp_path / "table.csv"
    assert main(["plan", "--a", "40", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 1: Frequency response results" in text and "gain (dB)" in text
    rows = out.read_text().splitlines()
    assert rows[0] == "frequency_hz,output_amplitude,gain_db"
    # fill in the template as a student would, then identify from it
    w = np.array([float(r.split(",")[0]) for r in rows[1:]]) * 2 * np.pi
    amps = 10 ** (magnitude_db(w, 18.52, 40.0) / 20)
    out.write_text(
        rows[0]
        + "\n"
        + "".join(f"{r.split(',')[0]},{a:.8g},\n" for r, a in zip(rows[1:], amps, strict=True))
    )
    doc = _json(capsys, ["identify", "freq", str(out), "--amplitude", "1", "--json"])
    assert_allclose([doc["k0"], doc["a"]], [18.52, 40.0], rtol=1e-5)


def _bad_files(tmp_path, sim):
    t, u, y = sim.step(sigma=0.1)
    header = "time_s,voltage_v,speed_rad_s\n"

    def csv(name, tt, uu, yy):
        p = tmp_path / name
        p.write_text(
            header
            + "".join(
                f"{float(a)!r},{float(b)!r},{float(c)!r}\n"
                for a, b, c in zip(tt, uu, yy, strict=True)
            )
        )
        return p

    ynan = y.copy()
    ynan[100] = np.nan
    tdup = t.copy()
    tdup[50] = tdup[49]
    tuns = t.copy()
    tuns[50], tuns[51] = tuns[51], tuns[50]
    npz = tmp_path / "mismatch.npz"
    np.savez(npz, time_s=t, voltage_v=u[:-5], speed_rad_s=y)
    corrupt = tmp_path / "corrupt.mat"
    corrupt.write_bytes(b"MATLAB 5.0 MAT-file" + b"\x00" * 100 + b"\xff" * 50)
    novars = tmp_path / "novars.mat"
    scipy.io.savemat(novars, {"gain": np.array([[3.0]])})
    truncated = tmp_path / "truncated.csv"
    truncated.write_text(header + "0.0,0.0,0.0\n0.001,0.0\n")
    table = tmp_path / "table.csv"
    table.write_text("frequency,gain_db\n1,25\n2,24\n5,20\n")
    return {
        "nan": (["step", csv("nan.csv", t, u, ynan)], "NaN"),
        "duplicate": (["step", csv("dup.csv", tdup, u, y)], "duplicate"),
        "unsorted": (["step", csv("uns.csv", tuns, u, y)], "not sorted"),
        "few": (["step", csv("few.csv", t[:210], u[:210], y[:210])], "need at least"),
        "nostep": (["step", csv("nostep.csv", t, np.zeros_like(u), y)], "no step"),
        "constant": (["step", csv("const.csv", t, u, np.full_like(y, 2.0))], "constant"),
        "saturated": (["step", csv("sat.csv", t, u, np.where(t >= 0.2, 10.0, 0.0))], "saturated"),
        "mismatch": (["step", npz], "mismatched"),
        "nounit": (["freq", table], "--freq-unit"),
        "corrupt": (["step", corrupt], "corrupt"),
        "novars": (["step", novars], "no Scope data"),
        "truncated": (["step", truncated], "truncated"),
        "missing": (["step", tmp_path / "nope.csv"], "no such file"),
    }


CASES = [
    "nan",
    "duplicate",
    "unsorted",
    "few",
    "nostep",
    "constant",
    "saturated",
    "mismatch",
    "nounit",
    "corrupt",
    "novars",
    "truncated",
    "missing",
]


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_one_line_exit_2(tmp_path, sim, capsys, case):
    (kind, path), match = _bad_files(tmp_path, sim)[case]
    assert main(["identify", kind, str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert match in err[0] and "Traceback" not in err[0]


def test_bad_input_through_a_real_process(tmp_path):
    bad = tmp_path / "x.csv"
    bad.write_text("time_s,voltage_v,speed_rad_s\n0,0,nan\n0.1,1,1\n")
    result = subprocess.run(
        [sys.executable, "-m", "motorloop", "identify", "step", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1


def test_identify_without_kind_fails_cleanly(capsys):
    assert main(["identify"]) == 2


def test_json_flag_before_the_kind_is_kept(tmp_path, sim, capsys):
    t, u, y = sim.step(sigma=0.2, seed=4)
    log = sim.plant_log(tmp_path / "step.csv", t, u, y)
    doc = _json(capsys, ["identify", "--json", "step", str(log)])
    assert doc["method"] == "step-lsq"


def test_plan_from_a_model_file(tmp_path, sim, capsys):
    t, u, y = sim.step(sigma=0.2, seed=6)
    log = sim.plant_log(tmp_path / "step.csv", t, u, y)
    assert main(["identify", "step", str(log), "-o", str(tmp_path / "m.json")]) == 0
    capsys.readouterr()
    plan = _json(capsys, ["plan", "--model", str(tmp_path / "m.json"), "--json"])
    a = json.loads((tmp_path / "m.json").read_text())["a"]
    assert plan["frequency_rad_s"][0] == pytest.approx(a / 10, rel=1e-12)
    assert plan["frequency_rad_s"][-1] == pytest.approx(5 * a, rel=1e-12)


def test_plan_needs_a_prior(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan"])
    assert exc.value.code == 2


def test_plan_takes_any_model_file_by_the_one_rule(tmp_path, capsys):
    # A motor-parameter file plans around the guide's a of its full model (L neglected),
    # as design and verify read the same file; it used to be refused as no FirstOrderPlant.
    from motorloop.defaults import LAB_MOTOR

    motor = tmp_path / "motor.json"
    motor.write_text(json.dumps(LAB_MOTOR.symbol_values()))
    assert main(["plan", "--model", str(motor), "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["a_prior_rad_s"] == pytest.approx(LAB_MOTOR.first_order().a, rel=1e-12)
