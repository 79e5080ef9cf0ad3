"""End to end through ``serial://`` to the real firmware on a simulated board (``avr://``).

The simulated board serves a pty, so these tests go through the same path as a user
with an Uno: pyserial, the frame codec, the adapter's retries. In-process (``avr://``)
it runs in lockstep with its host; for a host in another process (the faults) it runs
in real time, and the tests wait on events (a log's rows, the rig's state after a
period) with generous timeouts: what they check is counted in simulated cycles.
"""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from motorloop import PIController
from motorloop.cli import main
from motorloop.defaults import LAB_MOTOR
from motorloop.plant import discretise
from motorloop.plant import protocol as p
from motorloop.plant.adapter import open_plant
from motorloop.plant.avr_link import replay_device_loop
from motorloop.plant.dynamics import LAB_MOTOR_SIM
from motorloop.plant.log import LogWriter, read_log
from motorloop.plant.realtime import RUN_COLUMNS, run_device_loop

TICK = 16_000  # cycles
# Lockstep: the board runs only while the host waits for it, so the host's speed (and
# the machine's load) changes nothing; the timeouts count the board's time.
URL = "avr://?pace=lockstep"


@pytest.fixture
def avr_tools():
    from motorloop.plant.avr_board import APT_PACKAGES, missing_tools

    missing = missing_tools()
    if missing:
        pytest.skip(f"needs {', '.join(missing)} (apt-get install {APT_PACKAGES})")


def _until(predicate, timeout_s=60.0):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)  # polling for an event, not timing anything
    return True


def test_device_loop_u_equals_the_host_discrete_pi(avr_tools, tmp_path):
    controller = PIController(k1=30.0, z=40.0)
    seen = []
    with open_plant(URL) as plant:
        log = LogWriter(tmp_path / "dev.csv", RUN_COLUMNS, {"kind": "RunLog"})
        run_device_loop(
            plant,
            controller,
            lambda t: 40.0 if t < 0.15 else 70.0,  # 70 rad/s saturates: anti-windup runs
            duration_s=0.4,
            stream_rate_hz=1000,
            log=log,
            progress=lambda m, period: seen.append(m),
        )
        log.finish()
        limit_v = plant.info.voltage_limit_v
    index = np.array([m.sample for m in seen])
    assert np.all(np.diff(index) == 1), "the 1 kHz stream skipped a tick"
    looping = [i for i, m in enumerate(seen) if m.flags & p.FLAG_LOOP]
    first = looping[0]
    assert first > 0 and looping == list(range(first, first + len(looping)))
    assert any(m.flags & p.FLAG_SATURATED for m in seen)
    # The host's discrete PI (the package's one implementation), fed the firmware's own
    # measurements: started bumplessly from the sample before the loop, as LOOP_START.
    host, start = replay_device_loop(seen, discretise(controller, 1e-3, voltage_limit_v=limit_v))
    assert start == first
    device = np.array([m.voltage_v for m in seen[first:]])
    difference = np.max(np.abs(device - host))
    assert difference <= 1e-4, f"firmware u differs from the host PI by {difference:.3g} V"
    # What the H-bridge applied over the next tick, in the PWM's steps of 12/255 V: the
    # last output until the new one is computed, then the new one.
    pwm = np.sign(host) * np.floor(np.abs(host) * 255 / 12 + 0.5) * 12 / 255
    applied = np.array([m.applied_v for m in seen[first + 1 :]])
    low, high = np.minimum(pwm[:-1], pwm[1:]), np.maximum(pwm[:-1], pwm[1:])
    assert np.all((applied[1:] >= low[:-1] - 1e-4) & (applied[1:] <= high[:-1] + 1e-4))
    meta, cols = read_log(tmp_path / "dev.csv")
    assert meta["rows"] == len(seen) and np.all(np.isfinite(cols["speed_rad_s"]))


def test_device_reset_mid_run_is_reported_and_leaves_zero_volts(avr_tools):
    from motorloop.plant.serial_link import DeviceResetError

    with open_plant(URL) as plant:
        plant.apply(3.0)
        plant.start_stream(200)
        plant.next_sample()
        rig = plant.emulator.rig
        assert rig.board.duty > 0
        plant.emulator.inject(lambda r: r.reset())  # the RESET pin, mid-run
        with pytest.raises(DeviceResetError, match="rebooted"):
            for _ in range(100):
                plant.next_sample()
        assert rig.board.duty == 0.0 and rig.zero_since_cycle is not None
    assert plant.stats.counts["device_resets"] == 1


def _identify(argv, capsys):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def _experiment_and_fit(plant_url, experiment, fit, path, capsys):
    assert main(["experiment", *experiment, "--plant", plant_url, "-o", str(path)]) == 0
    return _identify(["identify", *fit, str(path)], capsys)


def _within_ci(doc, reference, names=("k0", "a")):
    for name in names:
        lo, hi = doc["ci95"][name]
        assert lo <= reference[name] <= hi, (name, doc["ci95"][name], reference[name])


# The reference is the same experiment on the same motor model without the firmware
# (sim://lab-motor: the Python simulation, sampled exactly): the firmware's sensor, PWM,
# timing and protocol must add nothing its confidence interval does not cover. Around
# the sweep's 2.5 V the shaft never stops, so the first-order model holds; a step from
# rest crosses the friction breakaway, where it does not (identify warns that its
# intervals are then optimistic), so the step is checked against the physics instead.


def test_step_through_the_firmware_identifies_the_motor(avr_tools, tmp_path, capsys):
    experiment, fit = ["step"], ["step", "--fit-dead-time"]
    doc = _experiment_and_fit(URL, experiment, fit, tmp_path / "avr.csv", capsys)
    meta, cols = read_log(tmp_path / "avr.csv")
    assert meta["complete"] is True and meta["calibration"]["tach_gain_v_per_rad_s"] < 0
    assert np.mean(cols["speed_rad_s"][-50:]) > 30.0  # the inverted tachometer undone
    m, nl = LAB_MOTOR_SIM.motor, LAB_MOTOR_SIM.nonlinear
    volts = math.floor(2.0 / 12 * 255 + 0.5) / 255 * 12  # the PWM's step, as logged
    assert cols["voltage_v"][-1] == pytest.approx(volts, rel=1e-6)
    kn_r = m.kn_nm_a / m.resistance_ohm  # steady state, guide eq. (1) and (3) at rest
    w_ss = (kn_r * (volts - nl.dead_zone_v) - nl.coulomb_friction_nm) / (
        m.friction_nm_s_rad + m.ke_v_s_rad * kn_r
    )
    assert doc["k0"] == pytest.approx(w_ss / volts, rel=0.01)
    reference = _experiment_and_fit(
        "sim://lab-motor", experiment, fit, tmp_path / "sim.csv", capsys
    )
    assert doc["a"] == pytest.approx(reference["a"], rel=0.05)


def test_sweep_through_the_firmware_identifies_the_motor(avr_tools, tmp_path, capsys):
    experiment = ["sweep", "--a-prior", "60", "--points", "3"]  # 6, 42 and 300 rad/s
    doc = _experiment_and_fit(URL, experiment, ["freq"], tmp_path / "avr.csv", capsys)
    reference = _experiment_and_fit(
        "sim://lab-motor", experiment, ["freq"], tmp_path / "sim.csv", capsys
    )
    # Around 2.5 V the shaft never stops: the linear model's k0 is recovered too.
    _within_ci(doc, {"k0": reference["k0"]}, names=("k0",))
    _within_ci(doc, {"k0": LAB_MOTOR.first_order().k0}, names=("k0",))
    # The pole's interval (0.3 %) is narrower than what sampling the armature's lag a
    # tenth of a tick apart, and the ADC converting ahead of the tick, shift: 2 %.
    assert doc["a"] == pytest.approx(reference["a"], rel=0.02)
    # The physics bound is on the reference, which the firmware must match to 2 %: the
    # armature's lag puts the sampled motor's a 4.3 % above the reduction's 40 rad/s, so
    # 5 % on the firmware's own a (42.06 in one run) mixed the two allowances.
    assert reference["a"] == pytest.approx(LAB_MOTOR.first_order().a, rel=0.05)


# -- the host's faults: 0 V at the pins within the watchdog, a valid log ---------------


@pytest.fixture
def served(avr_tools):
    from motorloop.plant.avr_rig import AvrPtyServer, AvrRig

    server = AvrPtyServer(AvrRig(seed=0)).start()
    yield server
    server.stop()


def _host(port, log, *extra):
    argv = [sys.executable, "-m", "motorloop", "run", "--plant", f"serial://{port}?timeout=0.5"]
    argv += ["--k1", "30", "--z", "40", "--duration", "60", "--quiet", "-o", str(log), *extra]
    return subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)


def _rows(path):
    return path.read_text().count("\n") - 1 if path.exists() else 0


def _wait_logging(proc, log, rows=20):
    part = log.with_name(log.name + ".part")
    assert _until(lambda: _rows(part) >= rows or proc.poll() is not None), "host never logged"
    assert proc.poll() is None, proc.stderr.read()
    return part


def _zero_within_watchdog(server):
    rig = server.rig
    assert server.wait_for(lambda r: r.zero_since_cycle is not None, timeout_s=60)
    last_rx = rig.board.last_rx_cycle
    # Hold on: a byte still in flight would re-arm the watchdog. Wait well past it.
    assert server.wait_for(lambda r: r.board.cycle > last_rx + 150 * TICK, timeout_s=60)
    assert rig.board.last_rx_cycle == last_rx and rig.zero_since_cycle is not None
    assert rig.zero_since_cycle - last_rx <= 101 * TICK


def _valid_rows(path):
    with path.open() as handle:
        lines = list(csv.reader(handle))
    header, rows = lines[0], lines[1:]
    assert header[:3] == ["time_s", "voltage_v", "speed_rad_s"]
    complete = [r for r in rows if len(r) == len(header)]
    assert len(complete) >= len(rows) - 1  # at most the line being written when killed
    values = np.array(complete, dtype=float)
    assert np.all(np.isfinite(values[:, :3])) and np.all(np.diff(values[:, 0]) > 0)
    return len(complete)


@pytest.mark.parametrize("mode", ["--host-loop", "--device-loop"])
def test_killed_host_leaves_zero_volts_within_the_watchdog(served, tmp_path, mode):
    log = tmp_path / "run.csv"
    proc = _host(served.port, log, mode)
    try:
        part = _wait_logging(proc, log)
        assert served.rig.board.duty != 0.0  # the loop drives the motor
        proc.kill()  # SIGKILL: no cleanup at all; only the watchdog is left
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    _zero_within_watchdog(served)
    assert _valid_rows(part) >= 20


def test_sigint_host_commands_zero_volts_and_keeps_the_log(served, tmp_path):
    log = tmp_path / "run.csv"
    proc = _host(served.port, log, "--device-loop")
    _wait_logging(proc, log)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err
    # The host's own 0 V: the H-bridge is off at once, long before the watchdog.
    assert served.rig.zero_since_cycle is not None
    assert served.rig.zero_since_cycle <= served.rig.board.last_rx_cycle + 2 * TICK
    meta, cols = read_log(log)
    assert meta["complete"] is False and meta["rows"] == len(cols["time_s"]) >= 20
    assert not os.path.exists(log.with_name(log.name + ".part"))


def test_unplugged_link_fails_cleanly_and_the_watchdog_stops_the_motor(served, tmp_path):
    log = tmp_path / "run.csv"
    proc = _host(served.port, log, "--device-loop")
    _wait_logging(proc, log)
    served.unplug()  # the cable pulled: the board runs on, unheard
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "link lost" in err and err.count("\n") == 1
    _zero_within_watchdog(served)
    meta, cols = read_log(log)
    assert meta["complete"] is False and meta["rows"] == len(cols["time_s"]) >= 20
    assert math.isfinite(cols["speed_rad_s"][-1])


def test_emulator_command_serves_the_firmware(avr_tools, capsys):
    assert main(["emulator", "--firmware", "tacho", "--duration", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["port"].startswith("/dev/") and out["url"].startswith("serial:///dev/")


def test_avr_url_options_are_checked(avr_tools):
    from motorloop.errors import ParameterError

    for url in ("avr://?variant=stepper", "avr://?pace=fast", "avr://?speed=-1"):
        with pytest.raises(ParameterError, match="avr://"):
            open_plant(url)


# -- the voltage limit at the pins, end to end (issue 27, safety 1) -----------------------

LIMIT_V = 0.5  # not a whole PWM step: 10.6 steps of 12/255 V


@pytest.fixture
def pins(avr_tools, monkeypatch):
    """Record the mean voltage at the simulated board's pins over every model period."""
    from motorloop.plant.avr_rig import AvrRig

    seen = []
    step = AvrRig.step

    def recording(rig):
        step(rig)
        seen.append(rig.voltage_v)

    monkeypatch.setattr(AvrRig, "step", recording)
    return seen


def _held_within(pins, cols, limit=LIMIT_V):
    top = np.max(np.abs(pins))
    assert top <= limit + 1e-12, f"the pins reached {top:.6f} V past the {limit} V limit"
    # Not vacuous: the limit bound, at its largest step (10 of 255: 0.4706 V).
    assert top == pytest.approx(10 * 12 / 255, rel=1e-9)
    assert np.max(np.abs(cols["voltage_v"])) <= limit


@pytest.mark.parametrize("amplitude", ["2", "-2", "0.5"])
def test_an_experiment_beyond_the_limit_is_refused_before_any_voltage(
    pins, tmp_path, capsys, amplitude
):
    # Issue 27: 0.5176 V for 297 of 400 samples (the PWM rounded 0.5 V up to duty 11).
    # A plan beyond the limit the pins can hold (0.5 V is 0.4706 V, duty 10) is refused
    # whole, before any voltage: one check of a plan against the plant.
    out = tmp_path / "step.csv"
    url = f"{URL}&limit={LIMIT_V}"
    argv = ["experiment", "step", "--plant", url, f"--amplitude={amplitude}", "-o", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "beyond the plant's 0.470588 V limit" in err[0], err
    assert not np.any(pins) and not out.exists()


@pytest.mark.parametrize("amplitude", ["0.47", "-0.47", "0.465"])
def test_an_experiment_through_the_firmware_holds_the_limit_at_the_pins(
    pins, tmp_path, capsys, amplitude
):
    out = tmp_path / "step.csv"
    url = f"{URL}&limit={LIMIT_V}"
    argv = ["experiment", "step", "--plant", url, f"--amplitude={amplitude}", "-o", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    _held_within(pins, read_log(out)[1])


@pytest.mark.parametrize("mode", ["--host-loop", "--device-loop"])
def test_a_loop_through_the_firmware_holds_the_limit_at_the_pins(pins, tmp_path, capsys, mode):
    out = tmp_path / "run.csv"
    pace = "pace=lockstep" if mode == "--device-loop" else "pace=realtime"
    argv = ["run", "--plant", f"avr://?{pace}&limit={LIMIT_V}", "--k1", "30", "--z", "40"]
    argv += ["--reference", "70", "--duration", "0.3", mode, "--quiet", "-o", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    _held_within(pins, read_log(out)[1])


def test_a_limit_below_one_pwm_step_is_refused_before_any_voltage(pins, tmp_path, capsys):
    out = tmp_path / "step.csv"
    url = f"{URL}&limit=0.04"
    assert main(["experiment", "step", "--plant", url, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "limit = 0.04 V is below one PWM step of the device (0.04706 V)" in err[0]
    assert "use limit >= 0.04706" in err[0] and "Error" not in err[0]
    assert not np.any(pins) and not out.exists()
