"""The studio's web server: two pages, their assets, two websockets, and the safety rules.

Starlette on uvicorn. Every route checks the token (403 without it); the websockets also
check the Origin. The first bench tab is the *driver*; any other bench tab is an
*observer* that sees the scope but whose requests to drive are refused, and it is told
so. When the driver's websocket closes (tab closed, connection lost: uvicorn pings every
second and drops a peer silent for four more), the plant goes to 0 V at the next sample.
When the server stops (Ctrl-C, SIGTERM), the lifespan's exit closes the bench thread,
whose adapter commands 0 V, and the run's log is finished.

Frames: a broadcaster sends every bench tab the rows recorded since its last frame, 60
times a second, so the scope's data on screen has no gap.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
from collections.abc import AsyncIterator, Callable, Sequence
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.requests import HTTPConnection, Request
from starlette.responses import FileResponse, HTMLResponse, RedirectResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from motorloop.errors import MotorloopError
from motorloop.studio.designview import PageMessage, page_values, series
from motorloop.studio.requests import Request as StudioRequest
from motorloop.studio.requests import export_window, parse_frame
from motorloop.studio.scope import REPLAY_SAMPLES, SCOPE_FIELDS, export_log, rows_to_arrays
from motorloop.studio.security import XSRF_HEADER, Access, cookie_name
from motorloop.studio.state import BENCH_REQUESTS, StudioState

__all__ = ["build_app", "Clients", "FRAME_PERIOD_S", "QUIET_S"]

#: Time between scope frames, s (60 frames/s).
FRAME_PERIOD_S = 1.0 / 60.0
_LOG = logging.getLogger("motorloop.studio")
_STATIC = Path(str(resources.files("motorloop.studio") / "static"))
_PAGES = {"bench": "bench.html", "designer": "designer.html"}
#: The frame both pages share (head, assets, navigation); each page file is its body.
_LAYOUT = (_STATIC / "layout.html").read_text(encoding="utf-8")


#: A driving tab that has sent nothing for this long may be taken over by another, s.
QUIET_S = 30.0


class Clients:
    """The open websockets, each with its page and role; one bench driver at most."""

    def __init__(self, clock: Any = time.monotonic) -> None:
        self.clock = clock
        """The clock that says how long a tab has been quiet (injected by tests)."""
        self.heard: dict[WebSocket, float] = {}
        """When each tab last sent a frame, on :attr:`clock`."""
        self.sockets: dict[WebSocket, str] = {}
        self.driver: WebSocket | None = None
        self.joining: set[WebSocket] = set()
        """Bench tabs not yet sent their replay: the broadcast skips them until then."""
        self.sent_seq = 0
        """The buffer's sequence number one past the rows of the last broadcast frame."""
        self.sending: set[asyncio.Task[None]] = set()

    def later(self, sending: Any) -> None:
        """Send from a task of its own (kept until it ends), so no one waits on it."""
        task = asyncio.create_task(sending)
        self.sending.add(task)
        task.add_done_callback(self.sending.discard)

    def quiet_s(self, ws: WebSocket) -> float:
        """Return how long ``ws`` has sent nothing, s."""
        return self.clock() - self.heard.get(ws, self.clock())

    def role(self, ws: WebSocket, page: str) -> str:
        """Register ``ws`` and return its role: ``driver`` or ``observer`` (bench)."""
        self.sockets[ws] = page
        self.heard[ws] = self.clock()
        if page == "bench":
            self.joining.add(ws)
        if page == "bench" and self.driver is None:
            self.driver = ws
            return "driver"
        return "observer" if page == "bench" else "designer"

    def audience(self, who: str, me: WebSocket | None) -> list[WebSocket]:
        """Return the sockets a message for ``who`` goes to ("me", "bench", "frames", "all")."""
        if who == "me":
            return [me] if me is not None else []
        if who == "bench":
            return [ws for ws, page in self.sockets.items() if page == "bench"]
        if who == "frames":  # the scope's rows: not to a tab still waiting for its replay
            bench = self.sockets.items()
            return [ws for ws, page in bench if page == "bench" and ws not in self.joining]
        return list(self.sockets)


def build_app(state: StudioState, access: Access, *, log_dir: Path) -> Starlette:
    """Return the Starlette application serving ``state`` to token holders."""
    clients = Clients()

    def credential(conn: HTTPConnection) -> str | None:
        """Return how ``conn`` proves it holds the token: "token" (query), "cookie", or None."""
        if access.token_ok(conn.query_params.get("token")):
            return "token"
        if access.token_ok(conn.cookies.get(cookie_name(_port(conn)))):
            return "cookie"
        return None

    def denied(
        request: Request, *, takes: tuple[str, ...] = (), changes: bool = False
    ) -> Response | None:
        how = credential(request)
        if how is None:
            return Response("403 Forbidden: open the URL with the token the studio printed\n", 403)
        names = _names(request)
        for name in names:
            if name not in ("token", *takes) or names.count(name) > 1:
                return Response(f"400 Bad Request: {_query_refusal(name, names, takes)}\n", 400)
        if changes and how == "cookie" and not _from_page(request, access):
            return Response(f"403 Forbidden: {_NOT_FROM_PAGE}\n", 403)
        return None

    def with_cookie(response: Response, conn: HTTPConnection) -> Response:
        response.set_cookie(
            cookie_name(_port(conn)), access.token, httponly=True, samesite="strict", path="/"
        )
        return response

    async def page(request: Request) -> Response:
        refused = denied(request)
        if refused is not None:
            return refused
        name = request.path_params.get("page", "bench")
        if name not in _PAGES:
            return Response("404 Not Found\n", 404)
        if credential(request) == "token":  # the first load: the token leaves the URL
            return with_cookie(RedirectResponse(f"/{name}", 303), request)
        body = (_STATIC / _PAGES[name]).read_text(encoding="utf-8")
        text = _LAYOUT.replace("{{body}}", body).replace("{{page}}", name)
        return HTMLResponse(text.replace("{{xsrf}}", access.xsrf))

    async def root(request: Request) -> Response:
        refused = denied(request)
        if refused is not None:
            return refused
        return with_cookie(RedirectResponse("/bench", 303), request)

    async def static(request: Request) -> Response:
        refused = denied(request)
        if refused is not None:
            return refused
        target = (_STATIC / request.path_params["path"]).resolve()
        if _STATIC.resolve() not in target.parents or not target.is_file():
            return Response("404 Not Found\n", 404)
        return FileResponse(target)

    async def export(request: Request) -> Response:
        refused = denied(request, takes=("t0", "t1"), changes=True)  # it writes a file
        if refused is not None:
            return refused
        try:
            t0, t1 = export_window(request.query_params, _names(request))
            rows = state.runner.buffer.window(t0, t1)
            meta = {"kind": "ExperimentLog", "experiment": "scope export",
                    "plant_url": state.runner.plant.info.url,
                    "window_s": [t0, t1], "sample_time_s": state.runner.period_s}  # fmt: skip
            name = f"scope-{_stamp(t0)}-to-{_stamp(t1)}.csv"
            path = await asyncio.to_thread(export_log, rows, log_dir / name, meta)
        except MotorloopError as err:
            return Response(f"400 Bad Request: {_line(err)}\n", 400)
        except Exception as err:  # a bug: one line to the page, never a traceback
            return Response(f"500 Internal Server Error: {_failure('export', err)}\n", 500)
        return Response(
            path.read_text(encoding="utf-8"),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="{path.name}"'},
        )

    async def json_file(
        request: Request, document: Callable[[], dict[str, Any]], name: str
    ) -> Response:
        """Answer a download of ``document()`` as ``name``; 409 naming what is missing."""
        refused = denied(request)
        if refused is not None:
            return refused
        # A file keeps the files' convention (inf as "inf"), as `motorloop design -o`.
        try:
            text = json.dumps(await asyncio.to_thread(document), indent=2, allow_nan=False)
        except MotorloopError as err:  # no model or no design yet: say which
            return Response(f"409 Conflict: {_line(err)}\n", 409)
        return Response(
            text + "\n",
            media_type="application/json",
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )

    async def design_file(request: Request) -> Response:
        return await json_file(request, state.design_document, "design.json")

    async def model_file(request: Request) -> Response:
        return await json_file(request, state.model_document, "model.json")

    async def send(
        messages: Sequence[tuple[str, dict[str, Any] | str]], me: WebSocket | None
    ) -> None:
        """Send each message (or its text, encoded by a worker: :func:`_encode`) to its audience."""
        for who, message in messages:
            text = message if isinstance(message, str) else _encode(message)
            for ws in clients.audience(who, me):
                with contextlib.suppress(Exception):  # a closing tab: its own handler cleans up
                    await ws.send_text(text)

    async def socket(ws: WebSocket) -> None:
        page_name = ws.url.path.rsplit("/", 1)[-1]
        how = credential(ws)
        names = [name for name, _ in ws.query_params.multi_items()]
        query_ok = names == (["token"] if how == "token" else ["xsrf"])
        xsrf_ok = how == "token" or access.xsrf_ok(ws.query_params.get("xsrf"))
        if how is None or not (query_ok and xsrf_ok and _same_origin(ws, access)):
            await ws.close(code=1008)  # before accept: the handshake is answered 403
            return
        await ws.accept()
        role = clients.role(ws, page_name)
        await send([("me", state.hello(role, page_name))], ws)
        if page_name == "bench":  # the last seconds first: a new tab's scope is never blank
            # Every row up to the last broadcast frame, then the broadcast from there on:
            # the tab joins the broadcast in the same step, so no row is sent twice or lost.
            upto = clients.sent_seq
            newest, rows = state.runner.buffer.since(upto - REPLAY_SAMPLES)
            rows = rows[: max(len(rows) - (newest - upto), 0)]
            clients.joining.discard(ws)
            if rows:
                await send([("me", _frame(state, upto, rows))], ws)
        worker = _Coalescer(state, ws, send)
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                await _receive(message, ws, clients, state, worker, send)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            worker.cancel()
            clients.sockets.pop(ws, None)
            clients.heard.pop(ws, None)
            clients.joining.discard(ws)
            if clients.driver is ws:
                clients.driver = None
                # A server stopping closes the tab: its reason (a signal) is the log's.
                state.runner.release(
                    state.stopping or "the driving tab closed or lost its websocket"
                )
                await _promote(clients, send, state)

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        task = asyncio.create_task(_broadcast(state, clients, send))
        try:
            yield
        finally:
            task.cancel()
            reason = state.stopping or "the studio server stopped"
            await asyncio.to_thread(state.runner.close, reason)

    routes = [
        Route("/", root),
        Route("/export.csv", export, methods=["GET", "POST"]),
        Route("/design.json", design_file),
        Route("/model.json", model_file),
        Route("/static/{path:path}", static),
        Route("/{page}", page),
        WebSocketRoute("/ws/bench", socket),
        WebSocketRoute("/ws/designer", socket),
    ]
    app = Starlette(routes=routes, lifespan=lifespan)
    app.add_middleware(_Headers)
    app.state.clients = clients
    return app


#: Sent with every HTTP answer: scripts, styles and connections from this server only,
#: no framing by another site (the page is driven by clicks: clickjacking is a hazard).
SECURITY_HEADERS = {
    "Content-Security-Policy": (
        "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
        "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
    ),
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


class _Headers:
    """ASGI middleware adding :data:`SECURITY_HEADERS` to every HTTP response."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def with_headers(message: Any) -> None:
            if message["type"] == "http.response.start":
                extra = [(k.lower().encode(), v.encode()) for k, v in SECURITY_HEADERS.items()]
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        await self.app(scope, receive, with_headers)


async def _receive(
    message: Any, ws: WebSocket, clients: Clients, state: StudioState, worker: Any, send: Any
) -> None:
    """Check one frame and act on it: Stop at once, anything else through the tab's worker.

    Stop never queues: it releases the plant here, in the receive loop, so no request
    before it (a long optimisation, one that fails) can delay or lose it. A run asked
    for before the Stop is refused when its turn comes (:attr:`BenchRunner.stops`).
    """
    runner = state.runner
    clients.heard[ws] = clients.clock()
    try:
        text = message.get("text")
        request = parse_frame(text, voltage_limit_v=runner.plant.info.voltage_limit_v)
    except Exception as err:  # any frame at all: the answer is an error, the tab stays
        await send([("me", _error(getattr(err, "request", None), err))], ws)
        return
    if request.type == "stop":
        runner.release("stopped from the page")
        # Told to every bench tab from its own task: a stalled tab cannot hold this loop.
        clients.later(send([("bench", {"type": "stopped", "busy": runner.busy})], ws))
        return
    if request.type == "take_over":
        await _take_over(clients, ws, state, send)
        return
    if request.type in BENCH_REQUESTS and clients.driver is not ws:
        await send([("me", _error(request.type, _READ_ONLY))], ws)
        return
    if not worker.submit(replace(request, stops_seen=runner.stops)):
        busy = f"{worker.LIMIT} requests are waiting; wait for their answers and send it again"
        if request.type == "optimise":
            busy = "an Optimise is running; wait for its answer"
        await send([("me", _error(request.type, busy))], ws)


class _Coalescer:
    """Run one tab's requests in order in a worker thread, newest view first.

    A newer ``view`` replaces an older one still waiting, so dragging a slider never
    builds a queue. Whatever a handler raises is the tab's error message: the worker
    keeps serving the tab.
    """

    def __init__(self, state: StudioState, ws: WebSocket, send: Any) -> None:
        self.state, self.ws, self.send = state, ws, send
        self.queue: list[StudioRequest] = []
        self.wake = asyncio.Event()
        self.task = asyncio.create_task(self._work())
        self.optimising: asyncio.Task[None] | None = None
        self.following: asyncio.Task[None] | None = None
        """The task sending a settled view's root locus curve (:meth:`_follow_up`)."""
        self.follow_again = False

    #: Requests one tab may have waiting: beyond, a request is refused (Stop never waits).
    LIMIT = 32

    def submit(self, request: StudioRequest) -> bool:
        """Queue ``request``; return False when the tab already has LIMIT waiting.

        An Optimise (seconds long) runs beside the queue, one at a time, so the tab's
        views are answered while it runs; a second one while it runs is refused.
        """
        if request.type == "optimise":
            if self.optimising is not None and not self.optimising.done():
                return False
            self.optimising = asyncio.create_task(self._run(request))
            return True
        if request.type == "view":
            self.queue = [r for r in self.queue if r.type != "view"]
        if len(self.queue) >= self.LIMIT:
            return False
        self.queue.append(request)
        if self.task.done():  # never expected: a worker that ended is replaced
            self.task = asyncio.create_task(self._work())
        self.wake.set()
        return True

    def cancel(self) -> None:
        self.task.cancel()
        if self.following is not None:
            self.following.cancel()
        if self.optimising is not None:
            self.optimising.cancel()  # its thread ends on its own; nothing is sent

    async def _work(self) -> None:
        while True:
            await self.wake.wait()
            self.wake.clear()
            while self.queue:
                await self._run(self.queue.pop(0))

    async def _run(self, request: StudioRequest) -> None:
        try:  # the answer's JSON too is written in the worker, not in the event loop
            out: Sequence[tuple[str, dict[str, Any] | str]]
            out = await asyncio.to_thread(self._answer, request)
        except Exception as err:
            out = [("me", _error(request.type, err))]
        await self.send(out, self.ws)
        if not any(r.type == "view" for r in self.queue):  # no newer view: the locus' curve
            self._follow_up()

    def _follow_up(self) -> None:
        """Send the settled view's locus curve from a task of its own, one at a time.

        Beside the queue, so a view asked for meanwhile is not kept waiting behind it;
        one asked for while a curve is computed gets its own once that one is sent.
        """
        if self.following is not None and not self.following.done():
            self.follow_again = True
            return
        self.follow_again = False
        self.following = asyncio.create_task(self._curve())

    async def _curve(self) -> None:
        out: Sequence[tuple[str, dict[str, Any] | str]]
        try:
            out = await asyncio.to_thread(self._encoded, self.state.locus_curve)
        except Exception as err:
            out = [("me", _error("locus", err))]
        await self.send(out, self.ws)
        if self.follow_again:
            self.follow_again = False
            await self._curve()

    def _answer(self, request: StudioRequest) -> list[tuple[str, str]]:
        return self._encoded(lambda: self.state.handle(request))

    @staticmethod
    def _encoded(answer: Any) -> list[tuple[str, str]]:
        return [(who, _encode(message)) for who, message in answer()]


#: Why a state-changing request with the cookie but not from this server's page is refused.
_NOT_FROM_PAGE = (
    "this request changes the studio's state and must come from one of its pages "
    "(its Origin and XSRF token); a script passes ?token= instead"
)


def _port(conn: HTTPConnection) -> int:
    """Return the port this server accepted ``conn`` on."""
    return int((conn.scope.get("server") or ("", 0))[1])


def _same_origin(conn: HTTPConnection, access: Access) -> bool:
    """Whether ``conn``'s Origin is a page of this server (host and port)."""
    host = conn.headers.get("host", "").rsplit(":", 1)[0].strip("[]")
    return access.origin_ok(conn.headers.get("origin"), _port(conn), host)


def _from_page(request: Request, access: Access) -> bool:
    """Whether a request that came with the cookie is a POST from this server's page."""
    return (
        request.method == "POST"
        and _same_origin(request, access)
        and access.xsrf_ok(request.headers.get(XSRF_HEADER))
    )


#: Why an observer's request to drive is refused.
_READ_ONLY = "read-only: another tab drives this plant; close it to take over"


def _error(request: str | None, err: BaseException | str) -> dict[str, Any]:
    """Return the error message for the tab: the refusal's text, one line."""
    if isinstance(err, str | MotorloopError):
        text = _line(err)
    else:
        text = _failure(request or "request", err)
    return {"type": "error", "request": request, "text": text}


def _failure(what: str, err: BaseException) -> str:
    """Return one line for an error motorloop did not raise on purpose (a bug)."""
    if isinstance(err, MemoryError):
        return f"{what} needs more memory than this machine has; ask for less"
    detail = _line(err) or "no detail"
    _LOG.warning("studio: %s failed: %s: %s", what, type(err).__name__, detail)
    return f"{what} failed ({type(err).__name__}: {detail}); the studio is still running"


def _line(err: BaseException | str) -> str:
    """Return the message's first line, cut to a readable length."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return text if len(text) <= 300 else text[:297] + "..."


def _names(request: Request) -> list[str]:
    """Return the query's parameter names, each as often as it is given."""
    return [name for name, _ in request.query_params.multi_items()]


def _query_refusal(name: str, names: list[str], takes: tuple[str, ...]) -> str:
    if names.count(name) > 1:
        return f"{name} is given {names.count(name)} times; give it once"
    allowed = ", ".join(("token", *takes))
    return f"this page takes only {allowed} in its query; got {name[:40]!r}"


def _stamp(t_s: float) -> str:
    """Return a time for a file name: digits, '_' for the point, 'm' for minus."""
    return f"{t_s:.3f}".replace("-", "m").replace(".", "_")


async def _take_over(clients: Clients, ws: WebSocket, state: StudioState, send: Any) -> None:
    """Make bench tab ``ws`` the driver if the driver has been quiet :data:`QUIET_S`.

    The plant goes to 0 V first (the old driver's run, if any, ends with that reason);
    the old driver is told it is an observer now.
    """
    old = clients.driver
    if clients.sockets.get(ws) != "bench" or old is ws:
        await send([("me", _error("take_over", "only an observing bench tab can take over"))], ws)
        return
    if old is not None and clients.quiet_s(old) < QUIET_S:
        quiet = clients.quiet_s(old)
        text = (
            f"the driving tab was active {quiet:.0f} s ago; a tab quiet for "
            f"{QUIET_S:.0f} s can be taken over (or close the driving tab)"
        )
        await send([("me", _error("take_over", text))], ws)
        return
    state.runner.release("another tab took over the plant")
    clients.driver = ws
    await send([("me", {"type": "role", "role": "driver", "read_only_reason": ""})], ws)
    if old is not None:
        reason = "read-only: another tab took over this plant (this tab had gone quiet)"
        await send([("me", {"type": "role", "role": "observer", "read_only_reason": reason})], old)


async def _promote(clients: Clients, send: Any, state: StudioState) -> None:
    """Hand the driver role to the oldest remaining bench tab, and tell it."""
    for ws, page_name in clients.sockets.items():
        if page_name == "bench":
            clients.driver = ws
            await send([("me", {"type": "role", "role": "driver", "read_only_reason": ""})], ws)
            return


async def _broadcast(state: StudioState, clients: Clients, send: Any) -> None:
    seq = clients.sent_seq = state.runner.buffer.seq
    loop = asyncio.get_running_loop()
    pending: set[asyncio.Task[None]] = set()
    due = loop.time()
    while True:
        # On a fixed clock: a frame's own time does not stretch the period (60 a second,
        # not 1/60 s plus the work); a loop fallen behind starts the clock again.
        due += FRAME_PERIOD_S
        late = loop.time() - due
        if late > FRAME_PERIOD_S:
            due = loop.time()
        await asyncio.sleep(max(due - loop.time(), 0.0))
        seq, rows = state.runner.buffer.since(seq)
        clients.sent_seq = seq
        if rows:
            await send([("frames", _frame(state, seq, rows))], None)
        while not state.runner.completed.empty():
            # Analysis (a fit) runs beside the frames, never in their way.
            task = asyncio.create_task(_analyse(state, state.runner.completed.get(), send, loop))
            pending.add(task)
            task.add_done_callback(pending.discard)


def _frame(state: StudioState, seq: int, rows: list[Any]) -> dict[str, Any]:
    cols = rows_to_arrays(rows)
    runner = state.runner
    frame = PageMessage(type="frame", seq=seq, busy=runner.busy)  # series: null for non-finite
    frame["trigger_s"] = None if math.isnan(runner.trigger_s) else runner.trigger_s
    frame.update({k: series(cols[k]) for k in SCOPE_FIELDS if k != "sample"})
    frame["sample"] = cols["sample"].tolist()
    return frame


async def _analyse(state: StudioState, done: Any, send: Any, loop: Any) -> None:
    try:
        out = await loop.run_in_executor(None, state.completed, done)
    except Exception as err:
        out = [("bench", _error("capture", err))]
    await send(out, None)


def _encode(message: dict[str, Any]) -> str:
    """Return a message's JSON text in the page's convention (:func:`page_values`)."""
    if isinstance(message, PageMessage):  # built in that convention: no pass over it
        with contextlib.suppress(TypeError, ValueError):
            return json.dumps(message, allow_nan=False)
    try:  # the engines' messages are JSON-ready already: only the page's nulls
        return json.dumps(page_values(message), allow_nan=False)
    except (TypeError, ValueError):
        from motorloop.serialize import jsonable

        return json.dumps(page_values(jsonable(message)), allow_nan=False)
