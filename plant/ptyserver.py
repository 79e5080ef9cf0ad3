"""A pseudo-terminal served by a thread: what the emulator and the simulated board share.

:class:`PtyServer` opens a pty pair (``os.openpty``), puts the slave in raw mode (its
name is :attr:`~PtyServer.port`, for any serial client) and serves the master side from
a daemon thread. A subclass writes :meth:`~PtyServer._serve` and :meth:`~PtyServer.stop`.
"""

from __future__ import annotations

import os
import sys
import threading
import tty
from abc import ABC, abstractmethod
from typing import Self

__all__ = ["PtyServer"]

#: The interpreter's switch interval while a server runs, s (the default is 5 ms).
SWITCH_INTERVAL_S = 2e-4


class PtyServer(ABC):
    """A raw pty pair and the thread that serves its master side (start, stop, ``with``)."""

    def __init__(self, thread_name: str) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        """The slave's device name, for the serial client."""
        self.error: BaseException | None = None
        """What stopped the serving thread, if it failed."""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name=thread_name, daemon=True)
        self._switch: float | None = None

    @abstractmethod
    def _serve(self) -> None:
        """Serve the master side until :meth:`stop` (the thread's body)."""

    @abstractmethod
    def stop(self) -> None:
        """Stop serving and close the pty (idempotent)."""

    @property
    def alive(self) -> bool:
        """Whether the serving thread runs."""
        return self._thread.is_alive()

    def start(self) -> Self:
        """Start serving; return self.

        In-process, the serving thread and the host share the GIL; the interpreter's
        switch interval (5 ms by default) is lowered to 0.2 ms while it serves, else a
        host waiting for a reply can wait a whole interval for the lock.
        """
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch, SWITCH_INTERVAL_S))
        self._thread.start()
        return self

    def _restore_switch_interval(self) -> None:
        """Give the interpreter back its switch interval (once, after the thread ended)."""
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
            self._switch = None

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
