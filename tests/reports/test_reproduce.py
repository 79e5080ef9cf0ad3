"""The appendix's commands, run by out/reproduce.sh, give back every number of the report.

Two reports are built once per module: the demo (``sim://lab-motor``: its experiment logs
are saved into ``data/``) and the fixture project of real-looking logs
(``tests/reports/data``: a step and six sines in rpm, offset, noise, ADC quantisation).
``reproduce.sh`` is run from the output folder with this interpreter's ``motorloop``,
and the JSON it writes is compared with ``report.json``: the CLI recomputes with the very
same inputs (the saved logs, ``model.json``, ``design.json``, full-precision numbers), so
every comparison is at rtol 1e-9.
"""

import json
import math
import re
import shlex
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from motorloop.cli import main
from motorloop.reports.content import SECTIONS
from motorloop.reports.reproduce import (
    Appendix,
    Command,
    LogFile,
    ReproInputs,
    appendix_commands,
    reproduce_script,
)
from tests.reports.repro_rig import run_reproduce

RTOL = 1e-9


def _run_script(folder: Path) -> dict[str, dict]:
    return run_reproduce(folder)[1]


@pytest.fixture(scope="module", params=["demo", "fixture"])
def reproduced(request, built_report):
    out = built_report(request.param)
    report = json.loads((out / "report.json").read_text())
    return request.param, out, report, _run_script(out)


def test_the_script_is_executable_posix_sh_with_set_eu(reproduced):
    _, out, report, ran = reproduced
    script = out / "reproduce.sh"
    assert script.stat().st_mode & stat.S_IXUSR
    lines = script.read_text().splitlines()
    assert lines[0] == "#!/bin/sh" and "set -eu" in lines
    names = [c["name"] for c in report["appendix"]["commands"]]
    assert sorted(ran) == sorted(names)  # every command wrote its JSON, nothing else


def test_saved_files_are_in_the_folder_and_named_in_report_json(reproduced):
    kind, out, report, _ = reproduced
    files = report["appendix"]["files"]
    assert {"model.json", "design.json", "design.m"} <= set(files)
    assert all((out / f).is_file() for f in files)
    logs = [f for f in files if f.startswith("data/") and f.endswith(".csv")]
    # The demo: step, sweep, the staircase, 2 bench runs (4.4) and 6 plant runs (4.5);
    # the fixture: step + 6 sines.
    assert len(logs) == (11 if kind == "demo" else 7)


def _row(report, method):
    (row,) = [r for r in report["identification"] if r["method"] == method]
    return row


@pytest.mark.parametrize(
    ("method", "command"),
    [("step", "identify_step"), ("frequency", "identify_freq"), ("joint", "identify_joint")],
)
def test_identification_table_is_reproduced_from_the_logs(reproduced, method, command):
    _, _, report, ran = reproduced
    row, doc = _row(report, method), ran[command]
    assert_allclose([row["k0"], row["a"]], [doc["k0"], doc["a"]], rtol=RTOL)
    assert_allclose(row["k0_ci95"], doc["ci95"]["k0"], rtol=RTOL)
    assert_allclose(row["a_ci95"], doc["ci95"]["a"], rtol=RTOL)
    assert_allclose(row["fit_percent"], doc["fit_percent"], rtol=RTOL)


def test_table1_is_reproduced_from_the_sine_logs(reproduced):
    _, _, report, ran = reproduced
    points = ran["identify_freq"]["points"]
    rows = report["table1"]
    assert len(rows) == len(points["frequency_rad_s"]) >= 5
    assert_allclose([r["frequency_rad_s"] for r in rows], points["frequency_rad_s"], rtol=RTOL)
    assert_allclose([r["gain_db"] for r in rows], points["gain_db"], rtol=RTOL)


def test_model_file_is_the_joint_model_with_the_uncertainty_box_of_all_fits(reproduced):
    _, out, report, ran = reproduced
    model = json.loads((out / "model.json").read_text())
    joint = ran["identify_joint"]
    for key in ("k0", "a", "delay_s"):
        assert_allclose(model[key], joint[key], rtol=RTOL)
    for key in ("k0", "a"):
        # ci95 is the joint fit's own; the uncertainty set is the hull of every fit's.
        assert_allclose(model["ci95"][key], joint["ci95"][key], rtol=RTOL)
        fits = [ran[c]["ci95"][key] for c in ("identify_step", "identify_freq", "identify_joint")]
        hull = [min(lo for lo, _ in fits), max(hi for _, hi in fits)]
        assert_allclose(model["uncertainty"][key], hull, rtol=RTOL)
        assert_allclose(ran["verify"]["uncertainty"][key], hull, rtol=RTOL)
    # The model file carries the loop's implementation delay, which design reads from it.
    t = report["controller"]["sample_period_s"]
    assert_allclose(model["implementation_delay"]["total_s"], 1.5 * t, rtol=RTOL)


def test_controller_is_reproduced_by_design_from_model_json(reproduced):
    _, out, report, ran = reproduced
    k = report["controller"]
    # The same CasADi problem with the same inputs: IPOPT takes the same iterations.
    assert_allclose([k["k1"], k["z"]], [ran["design"]["k1"], ran["design"]["z"]], rtol=RTOL)
    saved = json.loads((out / "design.json").read_text())
    assert_allclose([saved["k1"], saved["z"]], [k["k1"], k["z"]], rtol=RTOL)


def test_loop_margins_of_the_figures_and_the_delay_study_are_reproduced(reproduced):
    _, _, report, ran = reproduced
    m, cli = report["margins"], ran["margins"]
    assert_allclose(m["phase_margin_deg"], cli["phase_margin_deg"], rtol=RTOL)
    assert_allclose(m["crossover_rad_s"], cli["gain_crossover_rad_s"], rtol=RTOL)
    assert_allclose(m["gain_margin_db"], cli["gain_margin_db"], rtol=RTOL)
    assert_allclose(m["phase_crossover_rad_s"], cli["phase_crossover_rad_s"], rtol=RTOL)
    assert_allclose(report["delay"]["delay_margin_s"], cli["delay_margin_s"], rtol=RTOL)
    free = ran["margins_plant"]  # without the implementation delay
    assert_allclose(m["delay_free_phase_margin_deg"], free["phase_margin_deg"], rtol=RTOL)
    assert_allclose(m["delay_free_gain_margin_db"], free["gain_margin_db"], rtol=RTOL)


def test_the_uncertainty_set_corners_are_reproduced_by_margins(reproduced):
    _, _, report, ran = reproduced
    u = report["uncertainty"]
    t = report["controller"]["sample_period_s"]
    assert_allclose(u["dead_time_s"], ran["identify_joint"]["delay_s"] + 1.5 * t, rtol=RTOL)
    assert_allclose(u["k0"], ran["verify"]["uncertainty"]["k0"], rtol=RTOL)
    assert len(u["corners"]) == 4
    for i, corner in enumerate(u["corners"]):
        # The verifier's vectorised figures, recomputed one plant at a time by margins.
        cli = ran[f"margins_corner_{i}"]
        assert_allclose(corner["pm"], cli["phase_margin_deg"], rtol=RTOL)
        assert_allclose(corner["gm"], cli["gain_margin_db"], rtol=RTOL)
        assert_allclose(corner["delay"], cli["delay_margin_s"], rtol=RTOL)


def test_design_m_margins_in_the_appendix_are_the_loop_with_the_implementation_delay(reproduced):
    _, _, report, ran = reproduced
    ap, cli = report["appendix"], ran["margins"]
    model_delay = ran["identify_joint"]["delay_s"]
    assert_allclose(ap["loop_delay_s"], model_delay + 1.5 * report["controller"]["sample_period_s"])
    lm = ap["loop_margins"]
    assert_allclose(lm["phase_margin_deg"], cli["phase_margin_deg"], rtol=RTOL)
    assert_allclose(lm["gain_margin_db"], cli["gain_margin_db"], rtol=RTOL)
    assert_allclose(lm["delay_margin_s"], cli["delay_margin_s"], rtol=RTOL)


def test_the_k1_z_table_is_reproduced_by_simulate(reproduced):
    _, out, report, ran = reproduced
    names = [c["name"] for c in report["appendix"]["commands"] if c["name"].startswith("sweep_")]
    covered = set()
    for name in names:
        sim = ran[name]
        t, y, u = np.loadtxt(
            out / "repro" / f"{name}.csv", delimiter=",", skiprows=1, usecols=(0, 2, 3)
        ).T
        (command,) = [c for c in report["appendix"]["commands"] if c["name"] == name]
        args = shlex.split(command["command"])
        k1, z = float(args[args.index("--k1") + 1]), float(args[args.index("--z") + 1])
        # The model's rows (the plant's, run on the bench, are measurements, not simulate's).
        model = [r for r in report["sweep"] if r["source"] == "model"]
        rows = [r for r in model if (r["k1"], r["z"]) == (k1, z)]
        assert rows, (k1, z)
        for row in rows:
            # The study simulates its cases together, simulate one at a time: the same
            # recursion, summed in another order (1e-12 rad/s on 40). The overshoot is
            # 100 (y_peak - r)/r, so its error is absolute (1e-9 %), not relative.
            assert_allclose(row["overshoot_percent"], sim["overshoot_percent"], atol=1e-9)
            if row["peak_time_s"] is None:  # a monotone response has no peak (JSON null)
                assert sim["peak_time_s"] is None
            elif row["overshoot_percent"] > 1e-6:
                assert_allclose(row["peak_time_s"], sim["peak_time_s"], rtol=1e-9)
            else:
                # No overshoot: the output creeps up to the reference and the peak is a
                # plateau flat to 1e-12 rad/s, whose argmax the summation order picks. The
                # output at the report's peak time is the run's maximum, to 9 digits.
                at = np.argmin(np.abs(t - row["peak_time_s"]))
                assert_allclose(y[at], y.max(), rtol=5e-9)
            assert_allclose(row["u_energy_v2_s"], sim["u_energy"], rtol=RTOL)
            # simulate's CSV holds 9 significant digits (to_csv's %.9g): half a unit of the 9th.
            assert_allclose([row["u_max_v"], row["u_min_v"]], [u.max(), u.min()], rtol=5e-9)
            covered.add((k1, z))
    # Every model row, once.
    assert covered == {(r["k1"], r["z"]) for r in report["sweep"] if r["source"] == "model"}


def _compliance(report, needle):
    (row,) = [r for r in report["compliance"] if needle in r["spec"]]
    return row


#: Compliance-row label -> the verify check it comes from.
CHECKS = {
    "gain margin (worst": "gm",
    "phase margin (worst": "pm",
    "|KG|": "hf",
    "delay margin (w": "delay",
}


def test_every_compliance_row_is_reproduced_by_a_command(reproduced):
    _, _, report, ran = reproduced
    verify, sampled = ran["verify"], ran["margins_sampled"]
    seen = set()
    for needle, name in CHECKS.items():
        row, check = _compliance(report, needle), verify["checks"][name]
        assert_allclose(row["achieved"], check["worst"], rtol=RTOL)
        assert row["passed"] == check["passed"]
        # The delay required is the one tolerated beyond the loop's own (the design file's
        # implementation delay is in the verified loop), in the table and in verify alike.
        assert_allclose(row["required"], check["required"], rtol=RTOL)
        seen.add(row["spec"])
    pairs = [
        ("sensitivity peak", verify["sensitivity_peak"]),
        ("disk margin", verify["disk_margin"]["alpha"]),
        ("phase margin of the sampled loop", sampled["phase_margin_deg"]),
        ("delay margin of the sampled loop", sampled["delay_margin_s"]),
    ]
    for needle, value in pairs:
        row = _compliance(report, needle)
        assert_allclose(row["achieved"], value, rtol=RTOL)
        seen.add(row["spec"])
    row = _compliance(report, "on the measured points, this design")
    assert_allclose(row["achieved"], ran["margins_measured"]["phase_margin_deg"], rtol=RTOL)
    seen.add(row["spec"])
    row = _compliance(report, "k1 of the data-driven design")
    assert_allclose(row["achieved"], ran["design_measured"]["k1"], rtol=RTOL)
    seen.add(row["spec"])
    assert _compliance(report, "steady-state error")["achieved"] == 0.0  # K has s = 0 as a pole
    seen.add(_compliance(report, "steady-state error")["spec"])
    assert [r["spec"] for r in report["compliance"] if r["spec"] not in seen] == []


def test_every_section_is_present(reproduced):
    kind, _, report, _ = reproduced
    # Recorded data has no bench behind it: only the closed-loop comparison is left out.
    expected = set() if kind == "demo" else {"closed_loop"}
    assert set(report["missing"]) == expected
    assert "appendix" in SECTIONS and report["pages"] <= 8


def _printed_commands(listing: str) -> dict[str, str]:
    """Return name -> command of a printed listing, its $NAME numbers substituted back."""
    lines = listing.splitlines()
    numbers = dict(
        pair.split("=", 1) for line in lines if "=" in line.split(" ")[0] for pair in line.split()
    )
    out = {}
    for line in lines:
        if "=" in line.split(" ")[0]:
            continue
        name, command = line.split(None, 1)
        for var in sorted(numbers, key=len, reverse=True):
            command = command.replace(f"${var}", numbers[var])
        out[name] = command
    return out


def test_appendix_is_printed_in_the_pdf_source_and_the_html(reproduced):
    import html

    _, out, report, _ = reproduced
    typ, page = (out / "report.typ").read_text(), (out / "report.html").read_text()
    (raw,) = re.findall(r'raw\(block: true, ("(?:[^"\\]|\\.)*")\)', typ)
    (pre,) = re.findall(r"<pre><code>(.*?)</code></pre>", page, flags=re.S)
    # Every command, once, as reproduce.sh runs it (--json added), numbers at full precision.
    want = {c["name"]: c["command"] for c in report["appendix"]["commands"]}
    for printed in (_printed_commands(json.loads(raw)), _printed_commands(html.unescape(pre))):
        assert {name: f"{c} --json" for name, c in printed.items()} == want
    assert len(json.loads(raw).splitlines()) <= len(want) + 3  # one line a command


def test_script_quotes_arguments_and_tolerates_a_failed_check(tmp_path):
    commands = (
        Command("ok", ("margins", "--k0", "2.0", "--a", "5.0", "--k1", "1", "--z", "5"), "x"),
        Command("check", ("verify", "--model", "a b.json", "--design", "d.json"), "y", True),
    )
    script = reproduce_script(commands, version="test")
    assert "'a b.json'" in script
    assert "run repro/check.json 1 $MOTORLOOP verify" in script
    assert "run repro/ok.json 0 $MOTORLOOP margins" in script


def test_commands_carry_the_numbers_at_full_precision():
    k0, a, delay = 16.590710114749353, 41.587563719826946, 0.0015368715203984752
    inputs = ReproInputs(LogFile("data/s.csv"), (LogFile("data/w.csv"),), k0, a, delay,
                         3.720952998204996, 44.210861450967975, (), 1e-3, 1.5e-3)  # fmt: skip
    (margins,) = [c for c in appendix_commands(inputs) if c.name == "margins"]
    values = dict(zip(margins.args[1::2], margins.args[2::2], strict=True))
    # The loop's whole dead time: the identified one and the 1.5 T implementation delay.
    dead = float(values["--dead-time"])
    assert float(values["--k0"]) == k0 and dead == delay + 1.5e-3  # fmt: skip


@pytest.mark.parametrize("path", ["/etc/passwd", "../x", "data//x", ""])
def test_appendix_refuses_a_file_outside_the_folder(path):
    from motorloop.errors import ReportError

    with pytest.raises(ReportError, match="plain relative path"):
        Appendix((), {path: b""})


def test_numbers_refuse_nonfinite():
    from motorloop.errors import ReportError
    from motorloop.reports.reproduce import number

    assert number(0.1) == "0.1" and float(number(math.pi)) == math.pi  # fmt: skip
    with pytest.raises(ReportError, match="finite"):
        number(float(np.nan))


def test_model_file_names_the_logs_as_this_folder_holds_them(reproduced):
    _, out, _, _ = reproduced
    model = json.loads((out / "model.json").read_text())

    def strings(doc):
        if isinstance(doc, dict):
            return [s for v in doc.values() for s in strings(v)]
        if isinstance(doc, list):
            return [s for v in doc for s in strings(v)]
        return [doc] if isinstance(doc, str) else []

    paths = [s for s in strings(model) if s.endswith(".csv")]
    assert paths and all((out / p).is_file() for p in paths), paths  # no temporary folder


def test_project_columns_and_units_become_the_cli_flags_as_given():
    """A project's columns are the CLI's (names or 1-based indices): passed through."""
    from motorloop.app.artifacts import _flags
    from motorloop.app.project_data import DataFile
    from motorloop.identify.importers import ChannelMap
    from motorloop.identify.units import UnitMap

    data = DataFile("data.step", Path("/x/s.csv"), ChannelMap("1", None, "speed (rpm)"),
                    UnitMap(output="rpm", counts_per_rev=500.0))  # fmt: skip
    assert _flags(data) == ("--time", "1", "--speed", "speed (rpm)", "--speed-unit", "rpm",
                            "--counts-per-rev", "500.0")  # fmt: skip


def test_a_second_demo_writes_the_same_saved_files(built_report, tmp_path):
    """Nothing saved depends on the run: no temporary path, no clock (the PDF's date aside)."""
    first = built_report("demo")
    assert main(["demo", "--out", str(tmp_path / "out"), "--json"]) == 0
    second = tmp_path / "out"

    def files(folder):
        return {
            str(p.relative_to(folder)): p.read_bytes()
            for p in folder.rglob("*")
            if p.is_file() and p.parts[len(folder.parts)] != "repro" and p.name != "report.pdf"
        }

    ours, theirs = files(first), files(second)
    assert sorted(ours) == sorted(theirs)
    assert [name for name in ours if ours[name] != theirs[name]] == []


@pytest.mark.parametrize(
    ("path", "factor"),
    [
        (("margins", "phase_margin_deg"), 1.001),  # a printed number, off in its 4th digit
        (("controller", "k1"), 1 + 1e-5),  # a solver result, off beyond the solver's 1e-6
        (("uncertainty", "corners", 2, "gm"), 0.99),
        (("sweep", 0, "overshoot_percent"), 1.01),
        # Recomputed from the saved bench logs: 4.4's runs and 4.5's plant rows.
        (("closed_loop", 1, "plant", "overshoot_percent"), 1.01),
        (("sweep", "plant", "u_max_v"), 1.01),
    ],
)
def test_check_fails_naming_the_one_number_altered_in_report_json(reproduced, tmp_path, path,
                                                                   factor):  # fmt: skip
    kind, out, report, _ = reproduced
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    doc = json.loads((copy / "report.json").read_text())
    row = doc
    if path[0] == "closed_loop" and not doc["closed_loop"]:
        pytest.skip(f"the {kind} report has no bench runs (4.4)")
    for key in path[:-1] if path[0] != "sweep" else ():
        row = row[key]
    if path[0] == "sweep":
        source = "plant" if path[1] == "plant" else "model"
        rows = [r for r in doc["sweep"] if r["source"] == source]
        if not rows:
            pytest.skip(f"the {kind} report has no {source} rows in 4.5")
        row = rows[0]
    if not row[path[-1]]:
        row[path[-1]] = 1.0  # a zero overshoot: any printed value differs
    else:
        row[path[-1]] *= factor
    (copy / "report.json").write_text(json.dumps(doc))
    # The script's last line, on the recomputed repro/ (the commands' JSON is unchanged).
    done = subprocess.run(
        [sys.executable, "-m", "motorloop", "report", "--check", str(copy)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 1, done.stdout
    differ = re.findall(r"differs: report\.json (.+?) = ", done.stdout)
    assert len(differ) == 1, done.stdout
    if path[:2] == ("sweep", "plant"):
        assert re.fullmatch(r"sweep\[plant, k1=.*\]\.u_max_v", differ[0])
    elif path[0] == "sweep":
        assert re.fullmatch(r"sweep\[k1=.*\]\.overshoot_percent", differ[0])
    elif path[0] == "closed_loop":
        assert differ[0] == "closed_loop[1].plant.overshoot_percent (delay 20 ms)"
    else:
        assert differ[0] == ".".join(str(k) for k in path).replace(".2.", "[2].")


def test_script_runs_the_check_last_and_refuses_another_argument(tmp_path):
    script = reproduce_script((Command("ok", ("margins",), "x"),), version="test")
    assert script.rstrip().splitlines()[-1] == (
        'if [ "$check" -eq 1 ]; then $MOTORLOOP report --check .; fi'
    )
    path = tmp_path / "reproduce.sh"
    path.write_text(script)
    done = subprocess.run(["sh", str(path), "--chek"], capture_output=True, text=True)
    assert done.returncode == 2 and "unknown argument '--chek'" in done.stderr
    assert not (tmp_path / "repro").exists()  # refused before anything ran
