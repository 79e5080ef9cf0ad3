"""Start and stop the studio: open the plant, bind the port, run uvicorn.

:class:`Studio` is what ``motorloop studio`` runs in the foreground (uvicorn turns
Ctrl-C and SIGTERM into a graceful stop, whose lifespan exit leaves the plant at 0 V)
and what the tests and the bench run in a background thread.
"""

from __future__ import annotations

import contextlib
import errno
import signal
import socket
import threading
from pathlib import Path
from typing import Any

from motorloop.controller import PIController
from motorloop.errors import ParameterError
from motorloop.model import FirstOrderPlant
from motorloop.studio.security import Access, new_access

__all__ = ["Studio", "default_model"]

#: uvicorn's websocket keep-alive: a ping every second, a peer silent for 4 s more is gone.
WS_PING_INTERVAL_S, WS_PING_TIMEOUT_S = 1.0, 4.0


def default_model() -> FirstOrderPlant:
    """Return the first-order model of the embedded lab motor.

    The studio starts without a model (a student identifies one); tests and the bench
    give this one explicitly (``Studio(model=default_model())``).
    """
    from motorloop.defaults import LAB_MOTOR

    return LAB_MOTOR.first_order()


class Studio:
    """One studio server: a plant, its bench thread, the app and a bound socket.

    ``ws_ping_timeout_s``: a tab silent this long after a ping is gone (its driving role
    released, the plant at 0 V); a closed tab is gone at once, by its close frame.
    """

    def __init__(
        self,
        plant_url: str = "sim://lab-motor",
        *,
        host: str = "127.0.0.1",
        port: int = 8765,
        log_dir: str | Path = "out/studio",
        model: FirstOrderPlant | None = None,
        design: PIController | None = None,
        ws_ping_timeout_s: float = WS_PING_TIMEOUT_S,
    ) -> None:
        from motorloop.plant.adapter import open_plant
        from motorloop.studio.app import build_app
        from motorloop.studio.runner import BenchRunner
        from motorloop.studio.state import StudioState

        self.host = host
        self.ws_ping_timeout_s = ws_ping_timeout_s
        self.sock = _bind(host, port)  # before the plant: a busy port opens nothing
        self.port = int(self.sock.getsockname()[1])
        self.access: Access = new_access(host)
        self.log_dir = Path(log_dir)
        plant = open_plant(plant_url)
        try:
            runner = BenchRunner(plant, model, log_dir=self.log_dir)
        except BaseException:
            plant.close()
            raise
        # No model and no design unless given: the answer is not pre-loaded (issue 25);
        # the lab guide suggests no starting gains, so the designer asks for them.
        self.state = StudioState(runner, model, design)
        self.app = build_app(self.state, self.access, log_dir=self.log_dir)
        self._server: Any = None
        self._thread: threading.Thread | None = None

    def url(self, page: str = "bench") -> str:
        """Return the page's URL with the token."""
        shown = "127.0.0.1" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{shown}:{self.port}/{page}?token={self.access.token}"

    def _config(self) -> Any:
        import uvicorn

        return uvicorn.Config(
            self.app,
            log_level="warning",
            ws="websockets-sansio",
            # On a loopback socket compression buys nothing and costs the event loop a
            # deflate of every view (55 kB: 3 to 7 ms) and of every scope frame.
            ws_per_message_deflate=False,
            ws_ping_interval=WS_PING_INTERVAL_S,
            ws_ping_timeout=self.ws_ping_timeout_s,
            lifespan="on",
        )

    def serve_forever(self, *, on_ready: Any = None) -> None:
        """Run in this thread until Ctrl-C or SIGTERM (uvicorn's handlers stop it).

        After the graceful stop (plant at 0 V, log finished), the signal that stopped it
        is raised again with this process's own handler back in place, so the command
        ends as that signal says: KeyboardInterrupt for SIGINT (exit 130), death by
        SIGTERM (143) unless a handler says otherwise. A signal this process was started
        with ignored (a background job's SIGINT) stays ignored.
        """
        import uvicorn

        self.state.runner.start()
        self._server = _server_class(uvicorn.Server, self._stopped_by)(self._config())
        if on_ready is not None:
            threading.Thread(target=self._when_started, args=(on_ready,), daemon=True).start()
        try:
            self._server.run(sockets=[self.sock])
        finally:
            self.state.runner.close(self.state.stopping or "the studio server stopped")

    def _stopped_by(self, sig: int) -> None:
        """End the run in progress at 0 V with the stopping signal as its reason.

        Set before uvicorn closes the websockets, so the log says the signal, not "the
        driving tab closed" (the tab's socket closes because the server stops).
        """
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = f"signal {sig}"
        self.state.stopping = f"the studio server was stopped by {name}"
        self.state.runner.release(self.state.stopping)

    def _when_started(self, callback: Any) -> None:
        import time

        while self._server is not None and not self._server.started:
            time.sleep(0.01)
        callback()

    def start_in_thread(self, timeout_s: float = 30.0) -> Studio:
        """Serve from a background thread (tests, benches); return when it accepts."""
        ready = threading.Event()
        self._thread = threading.Thread(
            target=self.serve_forever, kwargs={"on_ready": ready.set}, daemon=True
        )
        self._thread.start()
        if not ready.wait(timeout_s):
            raise RuntimeError("the studio server did not start")
        return self

    def stop(self) -> None:
        """Stop serving; the plant is left at 0 V and the log finished."""
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=30.0)
        self.state.runner.close(self.state.stopping or "the studio server stopped")

    def __enter__(self) -> Studio:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _server_class(base: type, on_signal: Any = None) -> type:
    """Return uvicorn's Server that leaves alone the signals this process ignores.

    ``on_signal(sig)`` is called first when a signal asks the server to stop.
    """

    class _Server(base):  # type: ignore[misc, valid-type]
        def handle_exit(self, sig: int, frame: Any) -> None:
            if on_signal is not None:
                on_signal(sig)
            super().handle_exit(sig, frame)

        @contextlib.contextmanager
        def capture_signals(self) -> Any:
            main = threading.current_thread() is threading.main_thread()
            ignored = [s for s in _HANDLED if main and signal.getsignal(s) == signal.SIG_IGN]
            with super().capture_signals():
                for sig in ignored:  # uvicorn took every one: give these back
                    signal.signal(sig, signal.SIG_IGN)
                yield

    return _Server


#: The signals uvicorn turns into a graceful stop.
_HANDLED = (signal.SIGINT, signal.SIGTERM)


def _bind(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host.strip("[]"), port))
    except OSError as err:
        sock.close()
        raise ParameterError(_bind_refusal(host, port, err)) from err
    sock.listen(64)
    return sock


def _bind_refusal(host: str, port: int, err: OSError) -> str:
    """Return the one line that says which flag to change when the socket cannot bind.

    Examples
    --------
    >>> _bind_refusal("192.0.2.1", 8765, OSError(errno.EADDRNOTAVAIL, "Cannot assign"))[:50]
    '--host 192.0.2.1 is not an address of this machine'
    """
    reason = err.strerror or str(err)
    if err.errno == errno.EADDRINUSE:
        return f"cannot listen on {host}:{port} ({reason}); pass another --port (0: any free one)"
    if err.errno == errno.EACCES and 0 < port < 1024:
        return f"port {port} needs administrator rights ({reason}); pass a --port above 1023"
    return (
        f"--host {host} is not an address of this machine ({reason}); "
        "pass 127.0.0.1 (this machine only) or 0.0.0.0 (every network)"
    )
