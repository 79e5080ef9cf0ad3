"""The firmware in the loop: the simulated board wired to the motor model, in lockstep.

:class:`AvrRig` runs the :class:`~motorloop.plant.avr_board.AvrBoard` one model period
(0.1 ms, 1,600 CPU cycles) at a time. Each period the H-bridge's mean signed duty times
the supply (12 V, the firmware's ``SUPPLY_V``) is the voltage the motor model
(:class:`~motorloop.plant.dynamics.MotorSimulator`, the one model of the package) holds
over the period; then the model's tachometer voltage goes through the bench's
+/-10 V -> 0..5 V divider into ADC0, or its speed turns the quadrature encoder on pins
2 and 3. Time is the CPU's cycle count: nothing depends on the host's speed.

:class:`AvrPtyServer` serves the rig on a pseudo-terminal, paced to real time (never
ahead of the wall clock, so the firmware's watchdog sees the host's real gaps), and
``avr://`` (:func:`open_avr_plant`) connects the ``serial://`` adapter to it, exactly
as to a board.
"""

from __future__ import annotations

import dataclasses
import math
import os
import select
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from motorloop.errors import ParameterError, PlantIOError
from motorloop.plant import protocol as p
from motorloop.plant.avr_board import CPU_HZ, AvrBoard, Variant, build_firmware
from motorloop.plant.dynamics import LAB_MOTOR_SIM, MotorSimulator
from motorloop.plant.emulator import EmulatedPlant
from motorloop.plant.ptyserver import PtyServer
from motorloop.plant.scalar import ScalarMotor

__all__ = [
    "AvrRig",
    "AvrPtyServer",
    "AvrPlant",
    "SUPPLY_V",
    "adc0_millivolts",
    "open_avr_plant",
]

#: The H-bridge supply the firmware assumes (``SUPPLY_V``), V.
SUPPLY_V = 12.0
#: The tachometer divider's input range, +/- V (``TACH_FULL_SCALE``).
TACH_FULL_SCALE_V = 10.0
#: Wall time without the simulation advancing after which its link counts as lost, s.
STALL_S = 30.0
#: Simulated time between two exchanges with the pty, s.
_SERVE_S = 1e-3
#: Quadrature states per revolution of the firmware's 1024-line encoder.
ENCODER_STATES_PER_REV = 4 * 1024


def adc0_millivolts(tach_v: float, *, vref_mv: int = 5000) -> int:
    """Return the ADC0 input, in mV, that gives the AVR's code for ``tach_v``.

    The divider maps +/-10 V onto 0..5 V; the ATmega328P converts to
    floor(Vin 1024 / Vref) (datasheet section 24.7). simavr computes mV 1023 // Vref from
    whole millivolts, so the value returned is the smallest one that gives that code.
    """
    pin_v = (tach_v + TACH_FULL_SCALE_V) / (2 * TACH_FULL_SCALE_V) * vref_mv * 1e-3
    code = min(max(math.floor(pin_v * 1e3 / vref_mv * 1024), 0), 1023)
    return math.ceil(code * vref_mv / 1023)


class AvrRig:
    """The firmware ELF on a simulated ATmega328P driving the simulated motor.

    Parameters
    ----------
    simulator : MotorSimulator
        The motor and its tachometer. The tachometer's own quantisation is dropped:
        the AVR's ADC quantises.
    variant : Variant or str
        ``tacho`` (ADC0) or ``encoder`` (pins 2 and 3): the firmware build.
    baud : int
        The firmware's UART rate (``ML_BAUD``), baud.
    seed : int or None
        Tachometer noise seed (None: no noise).
    model_step_s : float
        The lockstep period: the model is discretised exactly (ZOH) at this step, so
        the sensor the firmware reads is at most this old (0.1 ms: a tenth of a tick).
    """

    def __init__(
        self,
        simulator: MotorSimulator = LAB_MOTOR_SIM,
        *,
        variant: Variant | str = Variant.TACHO,
        baud: int = 1_000_000,
        seed: int | None = 0,
        model_step_s: float = 1e-4,
    ) -> None:
        tach = dataclasses.replace(simulator.tachometer, quantum_v=0.0)
        self.sim = dataclasses.replace(simulator, tachometer=tach, sample_time_s=model_step_s)
        self.variant = Variant(variant)
        self.board = AvrBoard(build_firmware(self.variant, baud=baud))
        rng = np.random.default_rng(seed) if seed is not None else None
        self.motor = ScalarMotor(self.sim, rng)
        self.period_cycles = round(self.sim.sample_time_s * CPU_HZ)
        self.voltage_v = 0.0
        """The mean H-bridge voltage over the last period, V."""
        self.tach_hold_v: float | None = None
        """A voltage source on the tachometer input instead of the motor (calibration), V."""
        self._feed_sensor()

    @property
    def time_s(self) -> float:
        """Simulated time since power-on, s."""
        return self.board.cycle / CPU_HZ

    @property
    def zero_since_cycle(self) -> int | None:
        """The cycle from which the H-bridge has held 0 V (None: it drives now)."""
        return None if self.board.duty != 0.0 else self.board.last_drive_cycle

    def step(self) -> None:
        """Run one model period: the CPU, then the motor with the voltage it held."""
        start = self.board.cycle
        end = start - start % self.period_cycles + self.period_cycles
        self.voltage_v = SUPPLY_V * self.board.run_until(end)
        if self.board.crashed:
            raise PlantIOError(
                f"the simulated ATmega328P stopped at cycle {self.board.cycle} (simavr: "
                "done or crashed); the firmware ran off its code or slept with interrupts off"
            )
        self.motor.step(self.voltage_v)
        self._feed_sensor()

    def run_for(self, seconds: float) -> None:
        """Run ``seconds`` of simulated time (whole model periods)."""
        for _ in range(max(0, round(seconds / self.sim.sample_time_s))):
            self.step()

    def run_until(self, done: Callable[[AvrRig], bool], *, max_s: float) -> bool:
        """Step until ``done(self)``; False if ``max_s`` of simulated time passed first."""
        end = self.time_s + max_s
        while not done(self):
            if self.time_s >= end:
                return False
            self.step()
        return True

    def _feed_sensor(self) -> None:
        if self.variant is Variant.ENCODER:
            rate = self.motor.speed_rad_s * ENCODER_STATES_PER_REV / (2 * math.pi) / CPU_HZ
            self.board.set_encoder_rate(rate)
        else:
            held = self.tach_hold_v
            tach_v = self.motor.read_tach() if held is None else held
            self.board.set_adc0_mv(adc0_millivolts(tach_v))

    def reset(self) -> None:
        """Pulse the board's RESET mid-run (the motor keeps turning)."""
        self.board.reset()

    def close(self) -> None:
        """Free the simulated CPU."""
        self.board.close()


class AvrPtyServer(PtyServer):
    """Serve an :class:`AvrRig` on a pty, at most at ``speed`` times real time.

    ``speed=1`` is real time (slower if the machine cannot keep up); below 1 the
    board's clock runs slower than the wall clock; ``math.inf`` runs as fast as the CPU
    allows (the watchdog then counts simulated time, so a slow host trips it).

    ``lockstep=True`` runs the board only while its host waits for it
    (:meth:`host_waits`, called by :class:`AvrPlant` before each read) and pauses it
    once it has sent something: the host's own computing takes no simulated time, so
    a device-timed run (an experiment, a device loop) does not depend on the host's
    speed or the machine's load. Not for a host loop, which paces itself on the wall
    clock.
    """

    def __init__(self, rig: AvrRig, *, speed: float = 1.0, lockstep: bool = False) -> None:
        if not speed > 0:
            raise ParameterError(f"AvrPtyServer: speed={speed} must be > 0 (1 = real time)")
        self.rig, self.speed, self.lockstep = rig, speed, lockstep
        super().__init__("motorloop-avr")
        self._host_waiting = threading.Event()
        self.lock = threading.Lock()
        self.stepped = threading.Condition(self.lock)
        os.set_blocking(self._master, False)
        self.dropped_bytes = 0
        """Bytes the firmware sent while no host read the pty (a full pty buffer)."""

    def host_waits(self) -> None:
        """Let a lockstep board run: its host waits for what it sends next."""
        self._host_waiting.set()

    def _receive(self) -> None:
        if self._master < 0:
            return
        while select.select([self._master], [], [], 0)[0]:
            try:
                self.rig.board.write(os.read(self._master, 4096))
            except BlockingIOError:
                return

    def _send(self) -> None:
        out = self.rig.board.read()
        if out and self.lockstep:
            # Before the host can see it: a host that reads it at once and waits again
            # must find its wait standing.
            self._host_waiting.clear()
        if out and self._master >= 0:
            try:
                os.write(self._master, out)
            except BlockingIOError:
                self.dropped_bytes += len(out)

    def _serve(self) -> None:
        t0 = time.monotonic() - self.rig.time_s / self.speed
        try:
            while not self._stop.is_set():
                if self.lockstep and not self._host_waiting.wait(0.05):
                    continue
                with self.stepped:
                    self._receive()
                    self.rig.run_for(_SERVE_S)
                    self._send()
                    self.stepped.notify_all()
                if self.lockstep:
                    continue
                ahead = self.rig.time_s / self.speed - (time.monotonic() - t0)
                if ahead > 1e-3:
                    self._stop.wait(ahead)
        except BaseException as err:  # surfaced to whoever waits on the rig
            self.error = err
            with self.stepped:
                self.stepped.notify_all()

    def wait_for(self, done: Callable[[AvrRig], bool], *, timeout_s: float) -> bool:
        """Block until ``done(rig)`` holds after a period (checked under the lock)."""
        deadline = time.monotonic() + timeout_s
        with self.stepped:
            while not done(self.rig):
                left = deadline - time.monotonic()
                if left <= 0 or self.error is not None or not self.alive:
                    return False
                self.stepped.wait(min(left, 0.5))
        return True

    def inject(self, action: Callable[[AvrRig], Any]) -> Any:
        """Run ``action(rig)`` between two periods (fault injection from another thread)."""
        with self.lock:
            return action(self.rig)

    def unplug(self) -> None:
        """Close the pty, as a USB cable pulled out: the board runs on, unheard."""
        with self.lock:
            for fd in (self._master, self._slave):
                if fd >= 0:
                    os.close(fd)
            self._master = self._slave = -1

    def stop(self) -> None:
        """Stop the simulation, close the pty and free the CPU (idempotent)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        self.unplug()
        self.rig.close()
        self._restore_switch_interval()


class AvrPlant(EmulatedPlant):
    """The ``serial://`` adapter on a simulated board; its timeouts count the board's time.

    On a loaded machine the simulation may run slower than real time: a timeout of
    50 ms then means 50 ms of the board's clock, as it would on a real board. A
    simulation that stops advancing for :data:`STALL_S` of wall time counts as a lost
    link.
    """

    emulator: AvrPtyServer  # type: ignore[assignment]

    def __init__(self, port: str, *, server: AvrPtyServer, **kwargs: Any) -> None:
        self.emulator = server
        self._seen = (-1.0, time.monotonic())
        super().__init__(port, **kwargs)

    def _read_frames(self, timeout_s: float) -> list[p.Frame]:
        self.emulator.host_waits()
        return super()._read_frames(timeout_s)

    def _link_time(self) -> float:
        server = self.emulator
        if not server.alive:
            return math.inf
        now, wall = server.rig.time_s, time.monotonic()
        if now != self._seen[0]:
            self._seen = (now, wall)
        elif wall - self._seen[1] > STALL_S:
            return math.inf
        return now


def open_avr_plant(url: str, location: str, options: dict[str, Any], **kwargs: Any) -> AvrPlant:
    """Start the firmware on a simulated board (``avr://?variant=tacho``) and connect to it.

    ``options`` are the checked, typed options of :func:`~motorloop.plant.urls.parse_plant_url`
    (their table in :data:`~motorloop.plant.urls.SCHEMES` documents them): ``variant``
    (tacho or encoder), ``baud`` (the firmware's UART rate), ``seed`` (tachometer noise;
    ``noise=0`` for none), ``speed`` (the most simulated seconds per wall second: 1 real
    time, 0 as fast as possible), ``pace`` (realtime, or lockstep: the board runs only while
    the host waits, see :class:`AvrPtyServer`), and the ``serial://`` options ``timeout``,
    ``retries``, ``limit``, ``watchdog_ms`` and ``connect_timeout`` (in the board's time).
    """
    del location  # the board is started here; it has no address
    try:
        variant = Variant(options["variant"])
    except ValueError:
        raise ParameterError(
            f"plant URL {url!r}: variant={options['variant']!r}; use tacho or encoder"
        ) from None
    pace = options["pace"]
    if pace not in ("realtime", "lockstep"):
        raise ParameterError(f"plant URL {url!r}: pace={pace!r}; use realtime or lockstep")
    speed = float(options["speed"])
    rig = AvrRig(
        variant=variant,
        baud=int(options["baud"]),
        seed=int(options["seed"]) if options["noise"] else None,
    )
    server = AvrPtyServer(
        rig, speed=speed if speed != 0.0 else math.inf, lockstep=pace == "lockstep"
    ).start()
    keep = {"baud", "timeout", "retries", "limit", "watchdog_ms", "connect_timeout"}
    serial_options = {k: v for k, v in options.items() if k in keep}
    try:
        return AvrPlant.from_url(url, server.port, serial_options, server=server, **kwargs)
    except BaseException:
        server.stop()
        raise
