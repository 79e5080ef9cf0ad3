"""A device emulator on a pseudo-terminal: the firmware's protocol, watchdog and timing.

:class:`PtyEmulator` opens a pty pair (:class:`~motorloop.plant.ptyserver.PtyServer`) and
runs a :class:`~motorloop.plant.device.DeviceCore` in a thread on the master side, in
real time: the 1 kHz ticks follow the wall clock, so any serial client (pyserial,
``screen``, the ``serial://`` adapter) sees what a board would send.
``emulator://`` opens one in-process and connects the serial adapter to it.
"""

from __future__ import annotations

import os
import select
import threading
import time
from collections.abc import Callable
from typing import Any

from motorloop.plant.device import DeviceCore
from motorloop.plant.ptyserver import PtyServer
from motorloop.plant.serial_link import SerialPlant

__all__ = ["PtyEmulator", "EmulatedPlant", "open_emulated_plant"]


class PtyEmulator(PtyServer):
    """Serve a :class:`DeviceCore` on a pty until :meth:`stop` (or :meth:`kill`).

    Examples
    --------
    >>> with PtyEmulator() as emu:
    ...     emu.port.startswith("/dev/")
    True
    """

    def __init__(
        self, core: DeviceCore | None = None, *, clock: Callable[[], float] = time.monotonic
    ) -> None:
        super().__init__("motorloop-emulator")
        self.core = core if core is not None else DeviceCore()
        self.clock = clock
        self.lock = threading.Lock()

    def _serve(self) -> None:
        tick_s = self.core.tick_us * 1e-6
        try:
            while not self._stop.is_set():
                readable, _, _ = select.select([self._master], [], [], tick_s / 2)
                data = os.read(self._master, 4096) if readable else b""
                with self.lock:
                    now = self.clock()
                    if data:
                        self.core.receive(data, now)
                    self.core.advance_to(now)
                    out, self.core.outbox = bytes(self.core.outbox), bytearray()
                if out:
                    os.write(self._master, out)
        except OSError as err:  # the pty was closed under us (kill)
            if not self._stop.is_set():
                self.error = err

    def inject(self, action: Callable[[DeviceCore], Any]) -> None:
        """Run ``action(core)`` under the lock (fault injection from another thread)."""
        with self.lock:
            action(self.core)

    def kill(self) -> None:
        """Die abruptly, as a board unplugged: close the pty at once, send nothing."""
        self._stop.set()
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1
        self._thread.join(timeout=1.0)
        self._restore_switch_interval()

    def stop(self) -> None:
        """Stop serving and close the pty (idempotent)."""
        if self._master < 0:
            return
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self.kill()


class EmulatedPlant(SerialPlant):
    """The serial adapter on an in-process :class:`PtyEmulator`; closing stops both."""

    emulator: PtyEmulator

    def _release(self) -> None:
        try:
            super()._release()
        finally:
            emulator = getattr(self, "emulator", None)
            if emulator is not None:
                emulator.stop()


def open_emulated_plant(
    url: str, location: str, options: dict[str, Any], **kwargs: Any
) -> EmulatedPlant:
    """Start an emulator (``emulator://?watchdog_ms=100&seed=0``) and connect to it.

    ``options`` are the checked options of :func:`~motorloop.plant.urls.parse_plant_url`;
    all but ``seed`` also configure the serial adapter, so the host asks for the same
    watchdog that the emulated device starts with.
    """
    core = DeviceCore(watchdog_ms=int(options["watchdog_ms"]), seed=int(options["seed"]))
    emulator = PtyEmulator(core).start()
    serial_options = {k: v for k, v in options.items() if k != "seed"}
    serial_options.setdefault("baud", 1_000_000)  # a pty ignores the rate
    try:
        plant = EmulatedPlant.from_url(url, emulator.port, serial_options, **kwargs)
    except BaseException:
        emulator.stop()
        raise
    plant.emulator = emulator
    return plant
