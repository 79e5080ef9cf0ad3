"""Stop always works, and no frame or handler error silences a tab (issue 27, safety 2).

Stop is handled in the websocket's receive loop, never behind the tab's request worker;
a run asked for before a Stop is refused rather than started after it; anything a handler
raises is the tab's error message. The fuzz test sends random frames between a start
and a Stop and checks that the plant is at 0 V after every Stop and that the tab still
answers. Every wait is on a message or on the server's state.
"""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motorloop.studio.requests import REQUEST_FIELDS
from motorloop.studio.serve import Studio

from .conftest import TIMEOUT_S, Client

STEP = {"type": "experiment", "kind": "step", "amplitude_v": 2.0, "step_time_s": 0.0,
        "duration_s": 30.0}  # fmt: skip


def _start(c: Client) -> None:
    mark = len(c.messages)
    c.send(**STEP)
    started = c.wait_for(lambda m: m["type"] in ("started", "error"), since=mark)
    assert started["type"] == "started", started
    c.wait_for(lambda m: m["type"] == "frame" and m["u"][-1] == 2.0, since=mark)


def _answered(c: Client) -> None:
    """Send a request through the tab's worker and wait for its answer.

    The worker answers in order, so every request sent before this one has been handled.
    """
    mark = len(c.messages)
    c.send(type="clear_table")
    c.wait_for(lambda m: m["type"] == "table", since=mark)


def _at_zero_volt(c: Client) -> None:
    """Wait for a frame built with no run in progress; every frame after it is at 0 V."""
    mark = len(c.messages)
    c.wait_for(lambda m: m["type"] == "frame" and m["busy"] == "idle", since=mark)
    later = c.wait_for(lambda m: m["type"] == "frame", since=len(c.messages))
    assert later["busy"] == "idle" and set(later["u"]) == {0.0}, later["u"]


def _stop(c: Client) -> None:
    mark = len(c.messages)
    c.send(type="stop")
    stopped = c.wait_for(lambda m: m["type"] == "stopped", since=mark)
    assert stopped["busy"] == "idle"  # no run in progress after Stop


@pytest.mark.parametrize(
    "frame",
    [
        {"type": "experiment", "kind": "banana"},
        {"type": "experiment", "kind": "sweep", "points": "abc"},
        {"type": "model_run", "delay_s": 1e9},
        {"type": "experiment", "kind": "step", "duration_s": 1e6},
    ],
)
def test_stop_after_a_malformed_request_leaves_the_plant_at_zero_volt(client_of, studio, frame):
    c = client_of()
    _start(c)
    mark = len(c.messages)
    c.send(**frame)
    assert c.wait_for(lambda m: m["type"] == "error", since=mark)["request"] == frame["type"]
    _stop(c)
    _at_zero_volt(c)
    _answered(c)


@pytest.mark.parametrize("error", [MemoryError, TypeError, AttributeError, ValueError, KeyError])
def test_any_handler_error_is_the_tabs_error_and_the_tab_stays_usable(client_of, studio, error):
    c = client_of()

    def broken(request):
        raise error("boom")

    studio.state._on_identify = broken  # type: ignore[attr-defined]
    c.send(type="identify", source="step")
    answer = c.wait_for(lambda m: m["type"] == "error")
    assert answer["request"] == "identify" and "\n" not in answer["text"]
    _start(c)  # the same tab still drives: its worker lives
    _stop(c)
    _at_zero_volt(c)


def test_stop_overtakes_a_busy_worker_and_the_run_queued_before_it_never_starts(client_of, studio):
    c = client_of()
    _start(c)
    busy, release = threading.Event(), threading.Event()

    def slow(request):
        busy.set()
        release.wait(TIMEOUT_S)
        return []

    studio.state._on_identify = slow  # type: ignore[attr-defined]
    c.send(type="identify", source="step")
    assert busy.wait(TIMEOUT_S)
    mark = len(c.messages)
    c.send(type="stop")
    c.send(type="experiment", kind="sine", offset_v=2.5, amplitude_v=1.5)
    c.send(type="stop")  # asked for after the sine: the sine is refused, not started
    # Each Stop answers "stopped" once: wait for the second one (the first alone let the
    # worker go before the server had read the second Stop, and the sine then started).
    stopped = lambda m: m["type"] == "stopped"  # noqa: E731
    c.wait_for(stopped, since=mark)
    c.wait_for(stopped)  # while the worker is held
    assert studio.state.runner.busy == "idle"
    release.set()
    refused = c.wait_for(lambda m: m["type"] in ("error", "started"), since=mark)
    assert refused["type"] == "error" and "Stop was pressed" in refused["text"], refused
    _answered(c)
    _at_zero_volt(c)


def test_an_observer_tab_can_stop_the_plant(client_of, studio):
    driver, observer = client_of(), client_of()
    _start(driver)
    _stop(observer)
    _at_zero_volt(observer)


def test_a_run_started_right_after_stop_is_accepted(client_of, studio):
    c = client_of()
    _start(c)
    c.send(type="stop")
    mark = len(c.messages)
    c.send(type="experiment", kind="step", amplitude_v=1.0, step_time_s=0.0, duration_s=30.0)
    answer = c.wait_for(lambda m: m["type"] in ("started", "error"), since=mark)
    assert answer["type"] == "started", answer  # not "a idle run is in progress"
    _stop(c)
    _at_zero_volt(c)


@pytest.mark.parametrize("frame", ["[1,2,3]", "42", "null", '"stop"', "{", "not json", b"\x00\x01"])
def test_frames_not_objects_are_answered_and_the_connection_stays(client_of, studio, frame):
    c = client_of()
    _start(c)
    mark = len(c.messages)
    c.ws.send(frame)
    error = c.wait_for(lambda m: m["type"] == "error", since=mark)
    assert "a request is" in error["text"]
    _stop(c)  # the same connection
    _at_zero_volt(c)


def _get(url: str) -> tuple[int, str, str]:
    try:
        with urllib.request.urlopen(url, timeout=TIMEOUT_S) as reply:
            name = reply.headers.get("Content-Disposition", "")
            return reply.status, reply.read().decode(), name
    except urllib.error.HTTPError as err:
        return err.code, err.read().decode(), ""


@pytest.mark.parametrize(
    "query",
    [
        "t0=-1e250&t1=1e250",
        "t0=nan&t1=1",
        "t0=0&t1=inf",
        "t0=2&t1=1",
        "t0=abc&t1=1",
        "t1=1",
        "t0=0&t1=1&t1=2",
        "t0=0&t1=1&extra=1",
    ],
)
def test_export_query_out_of_range_is_a_one_line_400(studio, query):
    code, text, _ = _get(
        f"http://127.0.0.1:{studio.port}/export.csv?token={studio.access.token}&{query}"
    )
    assert code == 400, text
    assert text.count("\n") == 1 and "Traceback" not in text


def test_export_file_name_is_built_from_formatted_values(client_of, studio):
    c = client_of()
    c.wait_for(lambda m: m["type"] == "frame" and m["t"][-1] > 0.2)
    code, _, name = _get(f"http://127.0.0.1:{studio.port}/export.csv?token={studio.access.token}"
                         "&t0=-0.5&t1=0.2")  # fmt: skip
    assert code == 200
    assert name == 'attachment; filename="scope-m0_500-to-0_200.csv"'


@pytest.mark.parametrize("path", ["/bench", "/design.json"])
def test_pages_refuse_query_parameters_they_do_not_take(studio, path):
    code, text, _ = _get(f"http://127.0.0.1:{studio.port}{path}?token={studio.access.token}&t0=1")
    assert code == 400 and "takes only token" in text


def test_a_loaded_design_the_designer_cannot_draw_is_refused(client_of, studio):
    from motorloop.controller import PIController
    from motorloop.specs import Specs
    from motorloop.studio.designs import design_document
    from motorloop.studio.serve import default_model

    c = client_of("designer")
    c.send(
        type="load", document=design_document(default_model(), PIController(1e12, 1e12), Specs())
    )
    error = c.wait_for(lambda m: m["type"] == "error")
    assert error["request"] == "load" and "the design's k1 must lie in" in error["text"]
    assert studio.state.controller != PIController(1e12, 1e12)


def test_a_design_that_cannot_be_shown_changes_nothing(client_of, studio):
    from motorloop.controller import PIController
    from motorloop.specs import Specs
    from motorloop.studio.designs import design_document
    from motorloop.studio.serve import default_model

    before = (studio.state.model, studio.state.controller)
    document = design_document(default_model(), PIController(5.0, 60.0), Specs())
    document["plant"]["delay_s"] = 3600.0  # an hour's dead time: the margins refuse it
    c = client_of("designer")
    c.send(type="load", document=document)
    assert c.wait_for(lambda m: m["type"] == "error")["request"] == "load"
    assert (studio.state.model, studio.state.controller) == before
    assert studio.state.runner._model == before[0]  # y_sim still follows the old model


@pytest.mark.parametrize("extra", ["&token=again", "&x=1"])
def test_a_websocket_with_other_query_parameters_is_refused(studio, extra):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    url = f"ws://127.0.0.1:{studio.port}/ws/bench?token={studio.access.token}{extra}"
    with pytest.raises(InvalidStatus) as err:
        connect(url, origin=f"http://127.0.0.1:{studio.port}", open_timeout=TIMEOUT_S)
    assert err.value.response.status_code == 403


# -- the fuzz test ---------------------------------------------------------------------
JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner),
    max_leaves=8,
)
VALUES = st.one_of(
    JSON,
    st.sampled_from([1e6, 1e9, 1e308, -1e308, 0, -1, 0.02, 2.0, 5.0, "abc", "sweep", "table"]),
)
# Optimising takes seconds: the fuzz test leaves it to the request tests.
FUZZED_TYPES = sorted(set(REQUEST_FIELDS) - {"optimise"}) + ["banana"]


@st.composite
def frames(draw):
    """A frame of any shape: raw text, any JSON, or a request with any fields."""
    choice = draw(st.integers(0, 3))
    if choice == 0:
        return draw(st.text(max_size=20))
    if choice == 1:
        return json.dumps(draw(JSON))
    kind = draw(st.sampled_from(FUZZED_TYPES))
    names = sorted(REQUEST_FIELDS.get(kind, {})) + ["bogus"]
    fields = draw(st.dictionaries(st.sampled_from(names), VALUES, max_size=4))
    return json.dumps({"type": kind, **fields})


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory):
    server = Studio(port=0, log_dir=tmp_path_factory.mktemp("fuzz")).start_in_thread()
    client = Client(server)
    try:
        yield server, client
    finally:
        client.close()
        server.stop()


# The server's threads (websocket pings) draw from `random` while Hypothesis draws the
# frames; Hypothesis takes that for the strategy using `random`.
@pytest.mark.filterwarnings("ignore::hypothesis.errors.HypothesisDeprecationWarning")
@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(st.lists(frames(), max_size=6))
def test_random_frames_between_a_start_and_a_stop_leave_the_plant_at_zero_volt(fuzzed, sent):
    server, c = fuzzed
    _start(c)
    for frame in sent:
        c.ws.send(frame)
    _stop(c)
    _answered(c)  # every frame was handled, and the tab still answers
    _at_zero_volt(c)
    assert server.state.runner.error is None


def test_a_flood_of_requests_is_bounded_and_stop_still_overtakes_it(client_of, studio):
    c = client_of()
    _start(c)
    held = threading.Event()

    def slow(request):
        held.wait(TIMEOUT_S)
        return [("me", {"type": "held"})]

    studio.state._on_identify = slow  # type: ignore[attr-defined]
    mark = len(c.messages)
    for _ in range(100):
        c.send(type="identify", source="step")
    c.wait_for(lambda m: m["type"] == "error" and "requests are waiting" in m["text"], since=mark)
    _stop(c)
    held.set()
    answers = {"held": 0, "error": 0}

    def every_one_answered(m):
        if m["type"] in answers:
            answers[m["type"]] += 1
        return sum(answers.values()) == 100

    c.wait_for(every_one_answered, since=mark)
    assert answers["held"] <= 1 + 32  # the one being handled, and the queue's limit
    _answered(c)
    _at_zero_volt(c)
