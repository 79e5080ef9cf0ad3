"""Fixtures of the studio tests: a live server on a free port, and a websocket client.

Nothing here sleeps for timing: every wait is on a message or a condition, with a
generous timeout for a loaded machine.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

pytest.importorskip("starlette", reason="the studio needs starlette (pip install -e .)")
pytest.importorskip("uvicorn", reason="the studio needs uvicorn (pip install -e .)")
from websockets.sync.client import connect  # noqa: E402

from motorloop.controller import PIController  # noqa: E402
from motorloop.studio.serve import Studio, default_model  # noqa: E402

TIMEOUT_S = 60.0


#: The design the tests set up (the studio starts with none): the zero on the plant pole.
TEST_DESIGN = PIController(k1=3.0, z=40.0)


def _serve(tmp_path: Any, **setup: Any) -> Iterator[Studio]:
    # A loaded test machine can hold Chromium's pong past the product's 4 s: the tests'
    # tabs are dropped by a close, never by a late pong.
    server = Studio(port=0, log_dir=tmp_path / "logs", ws_ping_timeout_s=120.0, **setup)
    server.start_in_thread()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def studio(tmp_path) -> Iterator[Studio]:
    """A studio set up with a model (the lab motor's) and a design (:data:`TEST_DESIGN`)."""
    yield from _serve(tmp_path, model=default_model(), design=TEST_DESIGN)


@pytest.fixture
def fresh_studio(tmp_path) -> Iterator[Studio]:
    """A studio as a student finds it: no model, no design."""
    yield from _serve(tmp_path)


class Client:
    """A websocket client of one studio page that keeps every message it received."""

    def __init__(self, studio: Studio, page: str = "bench", *, origin: str | None = None) -> None:
        self.origin = origin or f"http://127.0.0.1:{studio.port}"
        url = f"ws://127.0.0.1:{studio.port}/ws/{page}?token={studio.access.token}"
        # An unbounded queue: the client answers the server's pings even while a test
        # waits on another socket (a full queue stops reading, and the server drops it).
        self.ws = connect(
            url, origin=self.origin, max_size=None, max_queue=None, open_timeout=TIMEOUT_S
        ).__enter__()
        self.messages: list[dict[str, Any]] = []
        self.cursor = 0
        self.hello = self.wait_for(lambda m: m["type"] == "hello")

    def send(self, **message: Any) -> None:
        self.ws.send(json.dumps(message))

    def wait_for(
        self,
        predicate: Callable[[dict[str, Any]], bool],
        timeout_s: float = TIMEOUT_S,
        *,
        since: int | None = None,
    ) -> dict[str, Any]:
        """Return the first message after the last one matched (or ``since``) that satisfies it."""
        for i in range(self.cursor if since is None else since, len(self.messages)):
            if predicate(self.messages[i]):
                self.cursor = i + 1
                return self.messages[i]
        self.cursor = len(self.messages)
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"no matching message within {timeout_s} s")
            m = json.loads(self.ws.recv(timeout=remaining))
            self.messages.append(m)
            self.cursor = len(self.messages)
            if predicate(m):
                return m

    def close(self) -> None:
        self.ws.close()


@pytest.fixture
def client_of(studio: Studio) -> Iterator[Callable[..., Client]]:
    opened: list[Client] = []

    def make(page: str = "bench", **kwargs: Any) -> Client:
        c = Client(studio, page, **kwargs)
        opened.append(c)
        return c

    yield make
    for c in opened:
        c.close()


def wait_until(condition: Callable[[], bool], timeout_s: float = TIMEOUT_S) -> None:
    """Wait for a condition on the server's state (checked as the bench thread runs)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout_s} s")
        time.sleep(0.005)
