"""The studio server without a browser: protocol, token, Origin, roles, 0 V, limits."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from motorloop.controller import PIController
from motorloop.plant.log import read_log
from motorloop.specs import Specs

from .conftest import TIMEOUT_S, Client, wait_until


def _get(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=TIMEOUT_S) as reply:
            return reply.status, reply.read().decode()
    except urllib.error.HTTPError as err:
        return err.code, err.read().decode()


@pytest.mark.parametrize(
    "path", ["/bench", "/designer", "/static/common.js", "/design.json", "/export.csv?t0=0&t1=1"]
)
def test_every_route_answers_403_without_the_token(studio, path):
    base = f"http://127.0.0.1:{studio.port}{path}"
    joiner = "&" if "?" in path else "?"
    assert _get(base)[0] == 403
    assert _get(f"{base}{joiner}token=not-the-token")[0] == 403


def test_websocket_without_token_is_refused_403(studio):
    url = f"ws://127.0.0.1:{studio.port}/ws/bench?token=wrong"
    with pytest.raises(InvalidStatus) as err:
        connect(url, origin=f"http://127.0.0.1:{studio.port}", open_timeout=TIMEOUT_S)
    assert err.value.response.status_code == 403


@pytest.mark.parametrize(
    "origin", ["http://evil.example:{port}", "http://127.0.0.1:1", "https://127.0.0.1:{port}"]
)
def test_websocket_from_another_origin_is_refused(studio, origin):
    url = f"ws://127.0.0.1:{studio.port}/ws/bench?token={studio.access.token}"
    with pytest.raises(InvalidStatus) as err:
        connect(url, origin=origin.format(port=studio.port), open_timeout=TIMEOUT_S)
    assert err.value.response.status_code == 403


def test_websocket_without_origin_is_refused(studio):
    url = f"ws://127.0.0.1:{studio.port}/ws/bench?token={studio.access.token}"
    with pytest.raises(InvalidStatus):
        connect(url, open_timeout=TIMEOUT_S)


def test_hello_then_frames_with_every_sample(client_of, studio):
    c = client_of()
    assert c.hello["role"] == "driver" and c.hello["read_only_reason"] == ""
    assert c.hello["plant"]["url"] == "sim://lab-motor"
    samples: list[int] = []

    def collect(m):
        if m["type"] == "frame":
            samples.extend(m["sample"])
        return len(samples) > 300

    c.wait_for(collect)
    # Consecutive frames carry consecutive device samples: none skipped between frames.
    assert samples == list(range(samples[0], samples[0] + len(samples)))


def test_second_bench_tab_is_read_only_and_cannot_drive(client_of, studio):
    driver, observer = client_of(), client_of()
    assert driver.hello["role"] == "driver"
    assert observer.hello["role"] == "observer"
    assert "read-only" in observer.hello["read_only_reason"]
    observer.send(type="experiment", kind="step", amplitude_v=2.0)
    refusal = observer.wait_for(lambda m: m["type"] == "error")
    assert "read-only" in refusal["text"]
    assert studio.state.runner.busy == "idle"
    observer.wait_for(lambda m: m["type"] == "frame")  # it still sees the scope


def test_closing_the_driving_tab_commands_zero_volt(client_of, studio):
    driver, observer = client_of(), client_of()
    driver.send(type="experiment", kind="step", amplitude_v=3.0, step_time_s=0.0, duration_s=30.0)
    observer.wait_for(lambda m: m["type"] == "frame" and 3.0 in m["u"])
    mark = len(observer.messages)
    driver.close()
    # 0 V at the next sample; the observer is told it now drives.
    after = observer.wait_for(lambda m: m["type"] == "frame" and m["u"][-1] == 0.0)
    assert all(u == 0.0 for u in after["u"][after["u"].index(0.0) :])
    observer.wait_for(lambda m: m["type"] == "role" and m["role"] == "driver", since=mark)
    done = observer.wait_for(lambda m: m["type"] == "done", since=mark)
    assert done["complete"] is False
    meta, cols = read_log(done["log"])
    assert meta["complete"] is False and "closed" in meta["error"]
    assert meta["final_voltage_v"] == 0.0
    assert len(cols["time_s"]) == meta["rows"] > 0


def test_voltage_beyond_the_plant_limit_is_refused_on_the_server(client_of, studio):
    c = client_of()
    c.send(type="experiment", kind="step", amplitude_v=4.0, offset_v=2.0)
    error = c.wait_for(lambda m: m["type"] == "error")
    assert "6 V" in error["text"] and "5 V limit" in error["text"]
    assert studio.state.runner.busy == "idle"


def test_unknown_request_is_answered_with_an_error(client_of):
    c = client_of("designer")
    c.send(type="format_disk")
    assert "unknown request" in c.wait_for(lambda m: m["type"] == "error")["text"]


def test_design_file_download_is_the_cli_format(client_of, studio, tmp_path):
    from motorloop.serialize import load

    c = client_of("designer")
    c.send(type="view", id=1, k1=4.0, z=50.0)
    c.wait_for(lambda m: m["type"] == "view" and m["id"] == 1)
    code, text = _get(f"http://127.0.0.1:{studio.port}/design.json?token={studio.access.token}")
    assert code == 200
    path = tmp_path / "design.json"
    path.write_text(text)
    assert load(PIController, path) == PIController(4.0, 50.0)
    assert json.loads(text)["kind"] == "PIDesign"


def test_frames_stop_when_the_server_stops_and_the_plant_is_closed(tmp_path):
    from motorloop.studio.serve import Studio

    server = Studio(port=0, log_dir=tmp_path).start_in_thread()
    c = Client(server)
    c.send(type="experiment", kind="step", amplitude_v=2.0, duration_s=30.0)
    c.wait_for(lambda m: m["type"] == "frame" and 2.0 in m["u"])
    server.stop()
    wait_until(lambda: server.state.runner.plant.closed)
    logs = sorted(tmp_path.glob("studio-*-step.csv"))
    meta, _ = read_log(logs[-1])
    assert meta["complete"] is False and meta["final_voltage_v"] == 0.0


def test_load_design_and_run_on_the_bench_reach_the_bench_tab(client_of, studio):
    from motorloop.studio.designs import design_document
    from motorloop.studio.serve import default_model

    bench, designer = client_of(), client_of("designer")
    document = design_document(default_model(), PIController(5.0, 60.0), Specs(pm_deg=70))
    designer.send(type="load", document=document)
    view = designer.wait_for(lambda m: m["type"] == "view")
    assert view["controller"]["k1"] == 5.0 and view["specs"]["pm_deg"] == 70
    designer.send(type="to_bench")
    sent = bench.wait_for(lambda m: m["type"] == "design")
    assert (sent["design"]["k1"], sent["design"]["z"]) == (5.0, 60.0)
    assert studio.state.controller == PIController(5.0, 60.0)


def test_a_busy_port_is_one_clear_error(studio, tmp_path):
    from motorloop.errors import ParameterError
    from motorloop.studio.serve import Studio

    with pytest.raises(ParameterError, match=f"127.0.0.1:{studio.port}.*another --port"):
        Studio(port=studio.port, log_dir=tmp_path)


def test_a_design_saved_right_after_optimise_is_the_optimum_not_manual(client_of, studio):
    c = client_of("designer")
    c.send(type="optimise", objective="ki")
    optimised = c.wait_for(lambda m: m["type"] == "optimised")
    assert optimised["feasible"]
    code, text = _get(f"http://127.0.0.1:{studio.port}/design.json?token={studio.access.token}")
    document = json.loads(text)
    assert code == 200 and document["objective"] != "manual"
    assert document["binding"] == optimised["binding"] and document["binding"]
    c.send(type="view", id=2, k1=4.0, z=50.0)  # hand-tuned from here on
    c.wait_for(lambda m: m["type"] == "view" and m["id"] == 2)
    _, text = _get(f"http://127.0.0.1:{studio.port}/design.json?token={studio.access.token}")
    assert json.loads(text)["objective"] == "manual"


def test_the_model_file_is_what_verify_reads(client_of, studio, tmp_path, capsys):
    from motorloop.cli import main

    bench = client_of("bench")
    bench.send(type="experiment", kind="step", amplitude_v=2.0, duration_s=1.0)
    bench.wait_for(lambda m: m["type"] == "step_capture")
    bench.send(type="identify", source="step")
    identified = bench.wait_for(lambda m: m["type"] == "model")["model"]
    token = studio.access.token
    code, text = _get(f"http://127.0.0.1:{studio.port}/model.json?token={token}")
    assert code == 200
    model = tmp_path / "model.json"
    model.write_text(text)
    _, design = _get(f"http://127.0.0.1:{studio.port}/design.json?token={token}")
    (tmp_path / "design.json").write_text(design)
    capsys.readouterr()
    main(["verify", "--model", str(model), "--design", str(tmp_path / "design.json"), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert report["plant"]["k0"] == identified["k0"] and report["plant"]["a"] == identified["a"]
    assert "ci95" in json.loads(text)  # the step fit's box goes with it


def test_after_ctrl_c_the_log_gives_the_signal_as_its_reason(tmp_path):
    import signal

    from motorloop.studio.serve import Studio

    server = Studio(port=0, log_dir=tmp_path).start_in_thread()
    c = Client(server)
    c.send(type="experiment", kind="step", amplitude_v=2.0, duration_s=30.0)
    c.wait_for(lambda m: m["type"] == "frame" and 2.0 in m["u"])
    server._server.handle_exit(signal.SIGINT, None)  # what uvicorn's SIGINT handler calls
    server.stop()
    meta, _ = read_log(sorted(tmp_path.glob("studio-*-step.csv"))[-1])
    assert meta["complete"] is False and meta["final_voltage_v"] == 0.0
    assert "SIGINT" in meta["error"] and "tab" not in meta["error"]


def test_a_new_bench_tab_is_replayed_the_last_capture_with_no_sample_twice(client_of, studio):
    first = client_of()
    first.send(type="experiment", kind="step", amplitude_v=2.0, duration_s=1.0)
    first.wait_for(lambda m: m["type"] == "step_capture")
    late = client_of()
    samples: list[int] = []
    u: list[float] = []

    def collect(m):
        if m["type"] == "frame":
            samples.extend(m["sample"])
            u.extend(m["u"])
        return len(samples) > 3000

    late.wait_for(collect)
    assert 2.0 in u  # the step, from before this tab opened
    assert samples == list(range(samples[0], samples[0] + len(samples)))  # none twice, none lost


def test_a_stopped_run_s_log_ends_with_its_zero_volt_sample(client_of, studio):
    c = client_of()
    c.send(type="experiment", kind="step", amplitude_v=2.0, step_time_s=0.0, duration_s=30.0)
    c.wait_for(lambda m: m["type"] == "frame" and 2.0 in m["u"])
    c.send(type="stop")
    done = c.wait_for(lambda m: m["type"] == "done")
    meta, cols = read_log(done["log"])
    assert meta["complete"] is False and meta["final_voltage_v"] == 0.0
    assert cols["voltage_v"][-1] == 0.0 and 2.0 in cols["voltage_v"]
    # The 0 V row is the sample after the last one at 2 V: no sample skipped.
    assert np.all(np.diff(cols["sample"]) == 1)


# -- the answer is not pre-loaded (issue 25, item 8) ------------------------------------------


def test_a_fresh_studio_has_no_model_and_no_design_and_says_what_is_missing(fresh_studio, tmp_path):
    from motorloop.studio.state import NO_DESIGN, NO_MODEL

    designer, bench = Client(fresh_studio, "designer"), Client(fresh_studio)
    assert designer.hello["model"] is None and designer.hello["design"]["k1"] is None
    for request, says in (
        ({"type": "view", "k1": 3.0, "z": 40.0}, NO_MODEL),
        ({"type": "optimise"}, NO_MODEL),
        ({"type": "to_bench"}, NO_DESIGN),
    ):
        designer.send(**request)
        error = designer.wait_for(lambda m: m["type"] == "error")
        assert error["request"] == request["type"] and error["text"] == says
    bench.send(type="loop", delay_s=0.0)
    assert bench.wait_for(lambda m: m["type"] == "error")["text"] == NO_DESIGN
    bench.send(type="experiment", kind="sweep")
    assert "Identify first" in bench.wait_for(lambda m: m["type"] == "error")["text"]
    base = f"http://127.0.0.1:{fresh_studio.port}"
    for path, says in (("/model.json", NO_MODEL), ("/design.json", NO_MODEL)):
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(f"{base}{path}?token={fresh_studio.access.token}")
        assert refused.value.code == 409 and says in refused.value.read().decode()
    # A model entered in the designer: the model's, then a design's view once k1, z come.
    designer.send(type="set_model", k0=18.5, a=41.0, delay_s=0.002)
    model = designer.wait_for(lambda m: m["type"] == "model")["model"]
    assert (model["k0"], model["a"], model["delay_s"]) == (18.5, 41.0, 0.002)
    assert bench.wait_for(lambda m: m["type"] == "model")["source"] == "entered in the designer"
    designer.send(type="view", id=1)
    assert designer.wait_for(lambda m: m["type"] == "error")["text"] == NO_DESIGN
    designer.send(type="view", id=2, k1=3.0, z=40.0)
    view = designer.wait_for(lambda m: m["type"] == "view")
    assert view["id"] == 2 and view["plant"]["k0"] == 18.5
    assert fresh_studio.state.design == PIController(3.0, 40.0)
