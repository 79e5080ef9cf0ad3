"""The studio in a real headless Chromium (Debian's, driven by Playwright).

Skipped with the reason when Chromium or Playwright is missing; the server tests still
run. Every wait is on the page's state (``wait_for_function``) with a generous timeout.
"""

from __future__ import annotations

import io
import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from motorloop.studio.headless import chromium_path, launch_chromium

from .conftest import wait_until

WAIT_MS = 60_000

sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed")
if chromium_path() is None:
    pytest.skip(
        "Debian's chromium is not installed (apt-get install -y chromium chromium-driver)",
        allow_module_level=True,
    )


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = launch_chromium(p)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    # bypass_csp: Playwright waits by evaluating strings; the CSP test enforces the policy.
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, bypass_csp=True)
    p = context.new_page()
    p.set_default_timeout(WAIT_MS)
    errors: list[str] = []
    p.on("pageerror", lambda err: errors.append(str(err)))
    yield p
    context.close()
    assert not errors, errors


def _open(page, studio, name):
    page.goto(studio.url(name))
    page.wait_for_function("window.studio && window.studio.role !== null")


@pytest.mark.parametrize("name", ["bench", "designer"])
def test_pages_load_with_the_token_and_403_without(page, studio, name):
    refused = page.goto(f"http://127.0.0.1:{studio.port}/{name}")
    assert refused is not None and refused.status == 403
    loaded = page.goto(studio.url(name))
    assert loaded is not None and loaded.status == 200
    page.wait_for_function("window.studio.role !== null")
    expected = "driver" if name == "bench" else "designer"
    assert page.evaluate("window.studio.role") == expected


@pytest.mark.parametrize("name", ["bench", "designer"])
def test_after_the_first_load_the_token_is_in_a_strict_httponly_cookie_not_the_url(
    page, studio, name
):
    from motorloop.studio.security import cookie_name

    _open(page, studio, name)
    assert studio.access.token not in page.url and page.url.endswith(f"/{name}")
    (cookie,) = [c for c in page.context.cookies() if c["name"] == cookie_name(studio.port)]
    assert cookie["value"] == studio.access.token
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict"
    assert studio.access.token not in page.evaluate("document.cookie")  # no script reads it
    urls = page.evaluate(
        "[...document.querySelectorAll('[src],[href]')].map((e) => e.src || e.href)"
        ".concat(performance.getEntriesByType('resource').map((e) => e.name))"
    )
    assert urls and not any(studio.access.token in u for u in urls)
    page.reload()  # the cookie alone lets the page in again
    page.wait_for_function("window.studio && window.studio.connected === true")


def test_an_observer_takes_over_a_quiet_driver_after_confirming(browser, page, studio):
    import time

    from motorloop.studio.app import QUIET_S

    _open(page, studio, "bench")
    other = browser.new_context(bypass_csp=True).new_page()
    other.set_default_timeout(WAIT_MS)
    other.goto(studio.url("bench"))
    other.wait_for_function("window.studio && window.studio.role === 'observer'")
    asked: list[str] = []

    def answer(dialog, accept):
        asked.append(dialog.message)
        dialog.accept() if accept else dialog.dismiss()

    other.once("dialog", lambda d: answer(d, False))
    other.click("#take-over")  # declined: nothing changes
    assert asked and "Take over" in asked[0]
    other.wait_for_function("window.studio.role === 'observer'")
    studio.app.state.clients.clock = lambda: time.monotonic() + QUIET_S + 1.0
    other.once("dialog", lambda d: answer(d, True))
    other.click("#take-over")
    other.wait_for_function("window.studio.role === 'driver'")
    assert not other.is_disabled("#run")
    page.wait_for_function("window.studio.role === 'observer'")
    assert "took over" in page.inner_text("#banner") and page.is_disabled("#run")
    other.context.close()


def test_second_tab_says_it_is_read_only(browser, page, studio):
    _open(page, studio, "bench")
    other = browser.new_context(bypass_csp=True).new_page()
    other.goto(studio.url("bench"))
    other.wait_for_function("window.studio && window.studio.role === 'observer'")
    assert "read-only" in other.inner_text("#banner")
    assert other.is_disabled("#run")
    other.close()


def test_slider_moves_the_pm_readout_and_the_plots_to_the_engines_values(page, studio):
    from motorloop.controller import PIController
    from motorloop.specs import Specs
    from motorloop.studio.designview import design_view

    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    before = page.inner_text("#pm")
    views = page.evaluate("window.studio.stats.views")
    page.evaluate(
        """() => { const s = document.getElementById('z');
                   s.value = '1.2'; s.dispatchEvent(new Event('input')); }"""
    )
    page.wait_for_function(
        f"window.studio.stats.views > {views} && window.studio.view.id === window.studio.pending"
    )
    shown = page.evaluate("window.studio.view")
    k1, z = shown["controller"]["k1"], shown["controller"]["z"]
    assert_allclose(z, 10**1.2, rtol=1e-5)  # the slider is log10 z
    from motorloop.defaults import DEFAULT_QUESTION
    from motorloop.studio.state import DESIGNER_REFERENCE_RAD_S

    engine = design_view(
        DEFAULT_QUESTION.implementation.in_loop(studio.state.model),  # the view's loop
        PIController(k1, z),
        Specs(),
        reference_rad_s=DESIGNER_REFERENCE_RAD_S,
        voltage_limit_v=studio.state.runner.plant.info.voltage_limit_v,
    )
    pm = engine.margins.phase_margin_deg
    readout = page.inner_text("#pm")
    assert readout != before
    assert_allclose(float(readout), pm, rtol=1e-3)  # shown to 4 significant digits
    plotted = page.evaluate("window.studio.plots.magPlot.data[1]")
    assert_allclose(plotted, engine.magnitude_db, rtol=1e-9)
    step = page.evaluate("window.studio.plots.stepPlot.data[1]")
    assert_allclose(step, engine.step.output, rtol=1e-9, atol=1e-12)


def test_optimise_moves_the_design_to_the_optimum_and_names_the_binding_specs(page, studio):
    from motorloop.defaults import DEFAULT_QUESTION as question
    from motorloop.optimize import design_pi
    from motorloop.specs import Specs

    _open(page, studio, "designer")
    page.click("#optimise")
    page.wait_for_function("window.studio.optimised !== undefined")
    # motorloop design's question: the implementation delay in the loop, the safety slack.
    plant = question.implementation.in_loop(studio.state.model)
    optimum = design_pi(plant, Specs(), safety=question.safety)
    page.wait_for_function(
        f"window.studio.view && Math.abs(window.studio.view.controller.k1 - {optimum.k1}) < 1e-9"
    )
    assert all(name in page.inner_text("#optimised") for name in optimum.binding)
    assert "FAIL" not in page.inner_text("#checks")


def test_a_step_on_the_simulated_motor_reaches_the_scope(page, studio):
    _open(page, studio, "bench")
    page.click("#run")  # the default: a 2 V step
    page.wait_for_function("window.studio.last.step_capture !== undefined")
    received = page.evaluate("window.studio.stats.samples")
    assert received > 500
    scope = page.evaluate("window.studio.plots.scope.data")
    assert len(scope[0]) > 100 and max(scope[4]) == 2.0  # u on screen reached the step
    assert "after the step" in page.inner_text("#t63")


def test_closing_the_page_commands_zero_volt(page, studio):
    _open(page, studio, "bench")
    page.fill("#duration", "60")
    page.click("#run")
    page.wait_for_function("window.studio.lastU === 2")
    page.close()
    runner = studio.state.runner

    def newest_u() -> float:
        seq, rows = runner.buffer.since(runner.buffer.seq - 1)
        return rows[-1].u if rows else math.nan

    wait_until(lambda: runner.busy == "idle" and newest_u() == 0.0)


@pytest.mark.parametrize("name", ["bench", "designer"])
def test_screenshot_of_each_page_is_not_blank(page, studio, name):
    from PIL import Image

    _open(page, studio, name)
    ready = (
        "window.studio.stats.frames > 10" if name == "bench" else "window.studio.stats.views > 0"
    )
    page.wait_for_function(ready)
    image = np.asarray(Image.open(io.BytesIO(page.screenshot(full_page=True))).convert("RGB"))
    colours = np.unique(image.reshape(-1, 3), axis=0)
    assert image.shape[0] > 500 and len(colours) > 50
    assert image.std() > 20  # plots, text and panels, not one flat colour


def test_pause_cursors_and_export_of_what_is_on_screen(page, studio, tmp_path, capsys):
    import json

    from motorloop.cli import main

    _open(page, studio, "bench")
    page.click("#run")
    page.wait_for_function("window.studio.last.step_capture !== undefined")
    page.select_option("#timebase", "0.5")
    page.wait_for_function("window.studio.stats.frames > 5")
    page.click("#pause")
    frames = page.evaluate("window.studio.stats.frames")
    samples = page.evaluate("window.studio.stats.samples")
    page.wait_for_function(f"window.studio.stats.samples > {samples + 200}")
    assert page.evaluate("window.studio.stats.frames") == frames  # the screen is frozen
    # Cursors: A and B on the plot; the readout is their difference.
    box = page.locator("#scope .u-over").bounding_box()
    page.mouse.click(box["x"] + 0.2 * box["width"], box["y"] + box["height"] / 2)
    page.keyboard.down("Shift")
    page.mouse.click(box["x"] + 0.7 * box["width"], box["y"] + box["height"] / 2)
    page.keyboard.up("Shift")
    dt = float(page.inner_text("#dt"))
    assert_allclose(dt, 0.5 * 0.5, rtol=0.02)  # half the 0.5 s time base
    page.click("#export")
    page.wait_for_function("window.studio.lastExport !== undefined")
    export = page.evaluate("window.studio.lastExport")
    header, *rows = export["text"].strip().splitlines()
    # Every sample of the window, both ends included, at 1 kHz: none dropped.
    window = round(1000 * (export["t1"] - export["t0"]))
    assert len(rows) in (window, window + 1)
    column = header.split(",").index("sample")
    samples = [int(float(r.split(",")[column])) for r in rows]
    assert samples == list(range(samples[0], samples[0] + len(samples)))
    log = tmp_path / "screen.csv"
    log.write_text(export["text"])
    capsys.readouterr()
    assert main(["identify", "step", str(log), "--json"]) == 0
    fit = json.loads(capsys.readouterr().out)
    capture = page.evaluate("window.studio.last.step_capture.fit")
    assert_allclose([fit["k0"], fit["a"]], [capture["k0"], capture["a"]], rtol=0.05)


def _drag(page, box, start, end):
    """Press at ``start``, move to ``end`` in steps with the button held, release (CSS px)."""
    page.mouse.move(box["x"] + start[0], box["y"] + start[1])
    page.mouse.down()
    page.mouse.move(box["x"] + end[0], box["y"] + end[1], steps=6)
    page.mouse.up()
    page.wait_for_function("window.studio.view.id === window.studio.pending")
    return page.evaluate("window.studio.view.controller")


def test_dragging_the_zero_marker_along_the_frequency_axis_sets_z(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    k1 = page.evaluate("window.studio.view.controller.k1")
    zero = page.evaluate("window.studio.handles.zero()")
    box = page.locator("#bode-mag .u-over").bounding_box()
    end = (zero["x"] + 0.15 * box["width"], zero["y"] + 25)  # right, and a little down
    # The frequency under the pointer where the drag ends, on the axis the drag held still.
    w_end = page.evaluate(f"window.studio.plots.magPlot.posToVal({end[0]}, 'x')")
    got = _drag(page, box, (zero["x"], zero["y"]), end)
    drag = page.evaluate("window.studio.drag")
    assert drag["mode"] == "zero"
    assert_allclose(got["z"], drag["to"][0], rtol=1e-5)  # z is the pointer's w (6 digits)
    assert_allclose(got["z"], w_end, rtol=3e-3)  # ... where the mouse went, to a pixel
    assert got["k1"] == k1  # the gain stays
    assert_allclose(float(page.input_value("#z-num")), got["z"], rtol=1e-5)
    # The marker sits on the new curve at the new zero.
    moved = page.evaluate("window.studio.handles.zero()")
    assert_allclose(moved["x"], end[0], atol=1.0)


def test_dragging_the_magnitude_curve_up_sets_k1_and_holds_z(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    k1, z = page.evaluate("[window.studio.view.controller.k1, window.studio.view.controller.z]")
    box = page.locator("#bode-mag .u-over").bounding_box()
    start, end = (
        (0.8 * box["width"], 0.5 * box["height"]),
        (0.7 * box["width"], 0.3 * box["height"]),
    )
    got = _drag(page, box, start, end)
    drag = page.evaluate("window.studio.drag")
    (_, db0), (_, db1) = drag["from"], drag["to"]
    assert drag["mode"] == "gain" and db1 > db0
    # Up by d dB multiplies k1 by 10^(d/20); left and right move nothing.
    assert_allclose(got["k1"], k1 * 10 ** ((db1 - db0) / 20), rtol=1e-5)
    assert_allclose(float(page.input_value("#k1-num")), got["k1"], rtol=1e-5)
    assert got["z"] == z


def test_dragging_a_closed_loop_pole_along_the_root_locus_sets_k1(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1 && window.studio.stats.curves >= 1")
    view = page.evaluate("window.studio.view")
    k1, z, lc = view["controller"]["k1"], view["controller"]["z"], view["locus"]
    pole = page.evaluate("window.studio.handles.poles()")[0]
    # Every locus point on screen (CSS px), with its gain index.
    points = page.evaluate(
        """(lc) => { const m = document.getElementById('locus')._view, out = [];
           lc.re.forEach((row, j) => row.forEach((x, i) => {
             if (x !== null) out.push([m.sx(x), m.sy(lc.im[j][i]), i]); }));
           return out; }""",
        lc,
    )

    # The target: a point at a gain of the same decade (the drawn locus stays the same),
    # the one farthest from the points of other gains (no other branch passes there).
    def room(p):
        return min(math.hypot(p[0] - q[0], p[1] - q[1]) for q in points if q[2] != p[2])

    candidates = [p for p in points if 1.2 <= lc["k1"][p[2]] <= 0.8 * k1]
    *target, i = max(candidates, key=room)
    assert room((*target, i)) > 3  # a pixel or two of the pointer cannot reach another gain
    box = page.locator("#locus").bounding_box()
    got = _drag(page, box, pole, target)
    assert page.evaluate("window.studio.drag.mode") == "locus"
    # k1 is the gain of the locus point under the pointer: that point's, to a pixel
    # (the gains 1.27 apart are a segment of tens of pixels).
    assert_allclose(got["k1"], page.evaluate("window.studio.drag.k1"), rtol=1e-5)
    assert_allclose(got["k1"], lc["k1"][i], rtol=0.03)
    assert abs(got["k1"] - lc["k1"][i]) < 0.5 * abs(lc["k1"][i + 1] - lc["k1"][i])
    assert_allclose(float(page.input_value("#k1-num")), got["k1"], rtol=1e-5)
    assert got["z"] == z


def test_a_read_only_tab_can_press_stop_and_the_plant_goes_to_zero_volt(browser, page, studio):
    _open(page, studio, "bench")
    page.fill("#duration", "60")
    page.click("#run")
    page.wait_for_function("window.studio.lastU === 2")
    other = browser.new_context(bypass_csp=True).new_page()
    other.set_default_timeout(WAIT_MS)
    other.goto(studio.url("bench"))
    other.wait_for_function("window.studio && window.studio.role === 'observer'")
    assert other.is_disabled("#run") and not other.is_disabled("#stop")
    other.click("#stop")
    other.wait_for_function("window.studio.lastU === 0")
    assert studio.state.runner.busy == "idle"
    other.close()


# -- issue 25: nothing blank, nothing stale ------------------------------------------------


def _step_done(page, studio):
    _open(page, studio, "bench")
    page.click("#run")
    page.wait_for_function("window.studio.last.step_capture !== undefined")


def test_a_second_tab_after_a_step_shows_the_capture_not_a_blank_scope(browser, page, studio):
    _step_done(page, studio)
    other = browser.new_context(bypass_csp=True).new_page()
    other.set_default_timeout(WAIT_MS)
    other.goto(studio.url("bench"))
    other.wait_for_function("window.studio && window.studio.stats.frames > 3")
    shown = other.evaluate("window.studio.plots.scope.data")
    assert len(shown[0]) > 100  # samples on screen, not an empty window
    # The step itself is replayed: u reached the step's 2 V in the window shown.
    assert max(v for v in shown[4] if v is not None) == 2.0
    other.context.close()


def test_the_phase_plot_is_signed_continuous_and_shows_the_pm(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    page.select_option("#spec-sem", "robust")
    page.wait_for_function("window.studio.view.specs.semantics === 'robust'")
    phase = np.array(page.evaluate("window.studio.plots.phasePlot.data[1]"), dtype=float)
    # No zig-zag: PI, lag and delay only lose phase as w grows, so the curve only falls.
    assert np.all(np.diff(phase) < 1e-9)
    view = page.evaluate("window.studio.view")
    wc, pm = view["margins"]["gain_crossover_rad_s"], view["margins"]["phase_margin_deg"]
    w = np.array(view["bode"]["w"])
    at_wc = np.interp(np.log(wc), np.log(w), phase)
    lo, hi = page.evaluate("(({min, max}) => [min, max])(window.studio.plots.phasePlot.scales.y)")
    assert lo <= at_wc - pm + 1e-6 and at_wc <= hi  # the PM's -180° line and the curve at wc
    assert lo > -540  # not the delay's far tail (-40000°)
    labels = page.evaluate("window.studio.plots.phasePlot.axes[1]._values")
    assert any(t.startswith("\u2212") for t in labels) and not any("-" in t for t in labels)
    marker = page.evaluate("pmMarker()")
    assert_allclose(marker["to"] - marker["from"], pm, atol=1.0)  # the bar is the PM


def test_cursors_reset_on_a_new_run(page, studio):
    _step_done(page, studio)
    box = page.locator("#scope .u-over").bounding_box()
    page.mouse.click(box["x"] + 0.3 * box["width"], box["y"] + box["height"] / 2)
    assert page.inner_text("#cur-a") != "–"
    page.fill("#duration", "60")  # the new run's own capture cannot arrive before the check
    page.click("#run")
    page.wait_for_function("document.getElementById('cur-a').textContent === '–'")
    assert page.inner_text("#t63") == "–" and page.inner_text("#dt") == "–"


def test_a_disconnect_disables_every_control(page, studio):
    _open(page, studio, "bench")
    assert not page.is_disabled("#run")
    page.evaluate("window.studio.api.ws.close()")
    page.wait_for_function("window.studio.connected === false")
    for control in ("#run", "#loop", "#model-run-btn", "#identify-step", "#amplitude"):
        assert page.is_disabled(control), control
    assert "disconnected" in page.inner_text("#status")


def test_a_late_update_never_overwrites_the_field_being_typed(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    page.click("#z-num")
    page.keyboard.press("Control+A")
    page.keyboard.type("12")  # typing, not yet committed
    views = page.evaluate("window.studio.stats.views")
    # A view the page asked for arrives while z has the focus (a slider's answer).
    # The answer to a drag's request arrives with another z while z has the focus.
    page.evaluate(
        "window.studio.pending = 99; window.studio.api.send({type: 'view', id: 99,"
        " k1: Number(document.getElementById('k1-num').value), z: 30, specs: specs()})"
    )
    page.wait_for_function(f"window.studio.stats.views > {views}")
    assert page.evaluate("window.studio.view.controller.z") == 30
    assert page.input_value("#z-num") == "12"


def test_step_metrics_on_both_pages_are_the_servers(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    metrics = page.evaluate("window.studio.view.step.metrics")
    text = page.inner_text("#metrics")
    for name in ("overshoot", "peak time", "rise time", "settling time", "u peak", "u energy"):
        assert name in text
    rise = page.evaluate(f"signed({1e3 * metrics['rise_time_s']}, 4)")
    assert f"{rise} ms" in text and float(rise) > 0
    page.goto(studio.url("bench"))
    page.wait_for_function("window.studio && window.studio.role === 'driver'")
    page.click("#model-run-btn")
    page.wait_for_function("window.studio.last.model_run !== undefined")
    run = page.evaluate("window.studio.last.model_run.metrics")
    peak = page.evaluate(f"signed({run['u_peak']}, 4)")
    assert f"{peak} V" in page.inner_text("#run-metrics") and float(peak) > 0


@pytest.mark.parametrize("size", [(800, 600), (1366, 768)])
def test_both_window_sizes(browser, studio, size):
    from motorloop.studio.capture import TableRow

    # The student's Table 1 of six sines is on the page: it must not push the loop down.
    studio.state.table = [TableRow(10.0 * 2**k, 1.5, 20.0, 22.0, -45.0) for k in range(6)]
    context = browser.new_context(viewport={"width": size[0], "height": size[1]}, bypass_csp=True)
    p = context.new_page()
    p.set_default_timeout(WAIT_MS)
    p.goto(studio.url("bench"))
    p.wait_for_function("window.studio && window.studio.role === 'driver'")
    scope_w = p.evaluate("document.getElementById('scope').clientWidth")
    assert scope_w >= 0.6 * size[0]  # the scope is the page's main plot
    if size == (1366, 768):  # the closed loop's buttons are above the fold
        fold = size[1] - 110  # on a 1366x768 screen, a browser's bars take about 110 px
        for button in ("#loop", "#model-run-btn", "#run", "#stop"):
            box = p.locator(button).bounding_box()
            assert box["y"] + box["height"] <= fold, button
    bottom = "(s) => document.querySelector(s).getBoundingClientRect().bottom"
    if size == (800, 600):  # one column: the Experiment card follows the scope, Run in view
        for button in ("#run", "#stop"):
            assert p.evaluate(bottom, button) <= size[1], button
        # ... and still after a step, whose 63 % readout takes a second line of the scope card.
        p.fill("#duration", "0.3")
        p.click("#run")
        p.wait_for_function("document.getElementById('t63').textContent.includes('fit k0')")
        for button in ("#run", "#stop"):
            assert p.evaluate(bottom, button) <= size[1], button
    p.goto(studio.url("designer"))
    p.wait_for_function("window.studio && window.studio.stats.views > 0")
    assert p.evaluate("document.getElementById('bode-mag').clientWidth") >= 0.6 * size[0]
    for knob in ("#k1", "#z"):  # the knobs beside (or right under) the Bode plot
        assert p.evaluate(bottom, knob) <= size[1], knob
    context.close()


def test_nyquist_and_locus_stay_sharp_after_a_resize(browser, studio):
    context = browser.new_context(
        viewport={"width": 1366, "height": 768}, device_scale_factor=2, bypass_csp=True
    )
    p = context.new_page()
    p.set_default_timeout(WAIT_MS)
    p.goto(studio.url("designer"))
    p.wait_for_function("window.studio && window.studio.stats.views > 0")
    before = p.evaluate("document.getElementById('nyquist').width")
    p.set_viewport_size({"width": 800, "height": 600})
    sharp = (
        "['nyquist', 'locus'].every((id) => { const c = document.getElementById(id);"
        " return c.width === Math.round(c.clientWidth * devicePixelRatio); })"
    )
    p.wait_for_function(sharp)
    assert p.evaluate("document.getElementById('nyquist').width") != before  # it was redrawn
    context.close()


def test_server_text_is_shown_as_text_never_as_markup(page, studio, monkeypatch):
    from motorloop.errors import ParameterError

    class Refusing:  # the delay gate, refusing with markup in its text
        def check(self, *args, **kwargs):
            raise ParameterError('<img id="injected" src="x"> refused')

    monkeypatch.setattr(studio.state, "gate", Refusing())
    _open(page, studio, "bench")
    page.click("#loop")
    page.wait_for_function("window.studio.last.error !== undefined")
    assert page.locator("#injected").count() == 0
    assert '<img id="injected"' in page.inner_text("#gate")


def test_the_pages_run_under_their_content_security_policy(browser, studio):
    context = browser.new_context()  # the policy enforced
    p = context.new_page()
    p.set_default_timeout(WAIT_MS)
    violations: list[str] = []
    p.on("console", lambda m: violations.append(m.text) if "Content Security" in m.text else None)
    answer = p.goto(studio.url("designer"))
    policy = answer.headers["content-security-policy"]
    assert "frame-ancestors 'none'" in policy and "script-src 'self'" in policy
    p.wait_for_selector("#status:has-text('spec')")  # the websocket ran and a view was drawn
    p.goto(studio.url("bench"))
    p.wait_for_selector("#status:has-text('streaming')")
    assert not violations, violations
    context.close()


def test_identify_redraws_y_sim_over_the_captured_step(page, studio):
    _step_done(page, studio)
    page.click("#identify-step")
    page.wait_for_function("window.studio.ySimRedrawn > 0")
    frames = page.evaluate("window.studio.stats.frames")
    page.wait_for_function(f"window.studio.stats.frames > {frames}")
    sent = page.evaluate("window.studio.last.y_sim")
    capture = page.evaluate("window.studio.last.step_capture")
    shown = page.evaluate("window.studio.plots.scope.data.slice(0, 3)")
    t, y, y_sim = (np.array(v, dtype=float) for v in shown)
    # The scope, triggered on the step, shows the new model's y_sim over the captured step.
    on = (t >= capture["step_s"]) & (t <= capture["step_s"] + 0.3)
    assert on.sum() > 100
    assert_allclose(y_sim[on], np.interp(t[on], sent["t"], sent["y_sim"]), atol=1e-9)
    # ... and it follows the step it was fitted to (within 5 % of the step's height).
    rms = np.sqrt(np.mean((y_sim[on] - y[on]) ** 2))
    assert rms < 0.05 * (capture["final_rad_s"] - capture["initial_rad_s"])


def test_table_1_shows_offset_and_output_amplitude_and_deletes_one_row(page, studio):
    _open(page, studio, "bench")
    page.check("input[name=kind][value=sine]")  # the page sets 2.5 V offset, 1.5 V amplitude
    for frequency in ("40", "80"):
        page.fill("#freq-num", frequency)
        rows = page.evaluate("(window.studio.table || []).length")
        page.click("#run")
        page.wait_for_function(f"window.studio.table && window.studio.table.length > {rows}")
    table = page.evaluate("window.studio.table")
    head = page.locator("#table thead th").all_inner_texts()
    cells = page.locator("#table tbody tr").first.locator("td").all_inner_texts()
    assert cells[head.index("offset (V)")] == "2.5"
    shown = float(cells[head.index("amp out (rad/s)")])
    assert_allclose(shown, table[0]["output_amplitude_rad_s"], rtol=1e-3)
    assert shown > 10 * table[0]["input_amplitude_v"]  # the speed's amplitude, not the volts'
    page.locator("#table tbody tr").first.locator("button.del").click()
    page.wait_for_function("window.studio.table.length === 1")
    assert_allclose(page.evaluate("window.studio.table[0].frequency_rad_s"), 80.0, rtol=1e-3)
    assert len(studio.state.table) == 1


def test_the_red_infeasible_line_goes_when_the_specs_change(page, studio, monkeypatch):
    from motorloop.studio import designs

    def infeasible(plant, specs, *, objective="ki", kind="pi"):  # the answer to a conflict
        return designs.OptimiseOutcome(None, (), ("pm", "hf"), {}, "pm and hf conflict")

    monkeypatch.setattr(designs, "optimise", infeasible)
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    page.click("#optimise")
    page.wait_for_function("window.studio.optimised !== undefined")
    assert page.locator("#optimised .fail").count() == 1
    views = page.evaluate("window.studio.stats.views")
    page.fill("#spec-pm", "60")
    page.dispatch_event("#spec-pm", "change")
    page.wait_for_function(f"window.studio.stats.views > {views}")
    assert page.locator("#optimised .fail").count() == 0  # its cause, the specs, is gone


def test_table_1_has_a_bode_plot_of_the_measured_points_and_their_asymptotes(page, studio):
    from motorloop.studio.capture import TableRow

    k0, a = 18.0, 40.0
    w = [4.0, 8.0, 40.0, 200.0, 400.0]
    rows = []
    for x in w:
        g = k0 * a / complex(a, x)
        rows.append(
            TableRow(x, 1.5, 1.5 * abs(g), 20 * math.log10(abs(g)), math.degrees(-math.atan(x / a)))
        )
    studio.state.table = rows[:1]  # one point: drawn, no asymptotes yet
    _open(page, studio, "bench")
    mag = "window.studio.plots.tableMag.data"
    assert page.evaluate(f"{mag}[1].filter((v) => v !== null).length") == 1
    assert page.evaluate("window.studio.tableBode") is None
    studio.state.table = rows
    page.reload()
    page.wait_for_function("window.studio && window.studio.tableBode !== null")
    data = page.evaluate(mag)
    x, measured, asymptote = (np.array(d, dtype=float) for d in data[:3])
    at = np.isfinite(measured)
    assert_allclose(x[at], w)  # the points where they were measured, at their gains
    assert_allclose(measured[at], [r.gain_db for r in rows])
    level = 20 * math.log10(k0)
    assert_allclose(asymptote[x < a / 3], level, atol=0.3)  # the low asymptote: k0
    above = x > 3 * a  # the high one: -20 dB/decade, meeting the level at a
    assert_allclose(asymptote[above], level - 20 * np.log10(x[above] / a), atol=0.5)
    assert "corner" in page.inner_text("#table-asymptotes")


def test_the_design_history_undoes_and_a_pinned_design_is_compared(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.history && window.studio.history.length === 1")
    first = page.evaluate("window.studio.history[0]")
    assert page.is_disabled("#undo")
    page.click("#pin")
    for value in ("60", "90"):  # two typed designs
        views = page.evaluate("window.studio.stats.views")
        page.fill("#z-num", value)
        page.press("#z-num", "Enter")
        page.wait_for_function(
            f"window.studio.stats.views > {views} && window.studio.view.controller.z === {value}"
        )
    assert [h["z"] for h in page.evaluate("window.studio.history")] == [first["z"], 60, 90]
    mag = page.evaluate("window.studio.plots.magPlot.data")
    assert_allclose(
        np.array(mag[4], dtype=float),
        np.array(page.evaluate("window.studio.pinned.mag_db"), dtype=float),
    )
    assert not np.allclose(np.array(mag[4], dtype=float), np.array(mag[1], dtype=float))
    assert "pinned" in page.inner_text("#compare")
    page.click("#undo")
    page.wait_for_function("window.studio.view.controller.z === 60")
    assert page.input_value("#z-num") == "60"
    page.click("#undo")
    page.wait_for_function(f"window.studio.view.controller.z === {first['z']}")
    assert page.is_disabled("#undo")
    assert studio.state.controller.z == first["z"]  # the server's design followed the undo


def test_a_scope_cursor_reads_its_time_from_the_trigger(page, studio):
    _step_done(page, studio)
    page.wait_for_function(
        "window.studio.last.frame && window.studio.last.frame.trigger_s !== null"
    )
    box = page.locator("#scope .u-over").bounding_box()
    page.mouse.click(box["x"] + 0.5 * box["width"], box["y"] + box["height"] / 2)
    text = page.inner_text("#cur-a")
    after_ms = float(text.split("t − trigger ")[1].split(" ms")[0].replace("\u2212", "-"))
    cursor_s = page.evaluate("window.studio.cursors[0]")
    trigger_s = page.evaluate("window.studio.last.frame.trigger_s")
    assert_allclose(after_ms, 1000 * (cursor_s - trigger_s), rtol=1e-3)


def test_the_pid_switch_shows_the_loop_engines_figures_and_the_bench_runs_it(page, studio):
    # PID selected with kd and tf: the readouts, Bode, step and spec table are the Loop
    # engine's for that PID (exact delays); the bench's design is the PID; Optimise says
    # it designs the PID.
    from motorloop.pid import PIDController
    from motorloop.studio.designview import design_view
    from motorloop.studio.state import DESIGNER_REFERENCE_RAD_S

    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    assert page.is_hidden("#pid-knobs") and page.is_hidden("#optimise-note")
    pi_pm = page.evaluate("window.studio.view.margins.phase_margin_deg")
    page.select_option("#kind", "pid")
    views = page.evaluate("window.studio.stats.views")
    page.fill("#tf-num", "0.002")
    page.fill("#kd-num", "0.003")
    page.dispatch_event("#kd-num", "change")
    page.wait_for_function(
        f"window.studio.stats.views > {views} && window.studio.view.id === window.studio.pending"
        " && window.studio.view.controller.kd === 0.003"
    )
    assert page.is_visible("#pid-knobs") and "designs the PID" in page.inner_text("#optimise-note")
    shown = page.evaluate("window.studio.view")
    c = shown["controller"]
    assert c["kind"] == "PIDController" and c["tf"] == 0.002
    pid = PIDController(kp=c["kp"], ki=c["ki"], kd=0.003, tf=0.002)
    from motorloop.defaults import DEFAULT_QUESTION

    engine = design_view(
        DEFAULT_QUESTION.implementation.in_loop(studio.state.model),  # the view's loop
        pid,
        studio.state.specs,
        reference_rad_s=DESIGNER_REFERENCE_RAD_S,
        voltage_limit_v=studio.state.runner.plant.info.voltage_limit_v,
    )
    pm = engine.margins.phase_margin_deg
    assert not math.isclose(pm, pi_pm, rel_tol=1e-3)  # the derivative changed the loop
    assert_allclose(float(page.inner_text("#pm")), pm, rtol=1e-3)
    assert_allclose(
        page.evaluate("window.studio.plots.magPlot.data[1]"), engine.magnitude_db, rtol=1e-9
    )
    step = page.evaluate("window.studio.plots.stepPlot.data[1]")
    assert_allclose(step, engine.step.output, rtol=1e-9, atol=1e-12)
    assert [ch["passed"] for ch in shown["checks"]] == [ch.passed for ch in engine.checks]
    assert studio.state.design == pid  # what the bench's closed loop runs
    # The PID's root locus (k1 = ki, its ratios held, the delay exact) is drawn, as the PI's.
    design_poles = engine.locus.design_poles
    assert_allclose(shown["locus"]["poles_re"], design_poles.real, rtol=1e-9, atol=1e-9)
    assert_allclose(shown["locus"]["poles_im"], design_poles.imag, rtol=1e-9, atol=1e-9)
    assert "k1 = ki" in page.text_content("#locus-title") and page.is_visible("#locus")
    assert int(page.get_attribute("#locus", "data-drawn")) >= 2


def test_optimise_with_the_pid_selected_designs_the_cli_s_pid_and_the_page_stays_live(
    page, studio, monkeypatch, capsys
):
    import json
    import threading

    from motorloop.cli import main
    from motorloop.defaults import DEFAULT_QUESTION as question
    from motorloop.optimize.pid_design import design_pid
    from motorloop.specs import Specs
    from motorloop.studio import designs

    release, real = threading.Event(), designs.optimise

    def held(*args, **kwargs):  # the synthesis waits for the test: the page's wait is seen
        release.wait()
        return real(*args, **kwargs)

    monkeypatch.setattr(designs, "optimise", held)
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    page.select_option("#kind", "pid")
    page.wait_for_function("window.studio.view.controller.kind === 'PIDController'")
    page.click("#optimise")
    assert page.is_disabled("#optimise") and "optimising" in page.inner_text("#optimised")
    views = page.evaluate("window.studio.stats.views")
    page.evaluate(
        """() => { const s = document.getElementById('z');
                   s.value = '1.5'; s.dispatchEvent(new Event('input')); }"""
    )  # a slider moved while the synthesis runs is answered: the page is live
    page.wait_for_function(
        f"window.studio.stats.views > {views} && window.studio.view.id === window.studio.pending"
    )
    assert page.evaluate("window.studio.optimised === undefined")
    release.set()
    page.wait_for_function(
        "window.studio.optimised !== undefined && window.studio.view.id === null"
        " && window.studio.view.controller.kind === 'PIDController'"
    )
    assert not page.is_disabled("#optimise")
    # The synthesis `motorloop design --controller pid` runs, on the same loop.
    model = studio.state.model
    direct = design_pid(question.implementation.in_loop(model), Specs(), safety=question.safety)
    capsys.readouterr()
    flags = ["--k0", repr(model.k0), "--a", repr(model.a), "--dead-time", repr(model.delay_s)]
    assert main(["design", "--controller", "pid", *flags, "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    view = page.evaluate("window.studio.view")
    c = view["controller"]
    for name in ("kp", "ki", "kd", "tf"):
        assert_allclose(c[name], getattr(direct, name), rtol=1e-9)
        assert_allclose(c[name], cli[name], rtol=1e-9)
    assert page.input_value("#kind") == "pid" and page.is_visible("#pid-knobs")
    assert_allclose(float(page.input_value("#k1-num")), direct.ki, rtol=1e-5)  # k1 = ki
    assert_allclose(float(page.input_value("#kd-num")), direct.kd, rtol=1e-5)
    assert_allclose(float(page.input_value("#tf-num")), direct.tf, rtol=1e-5)
    gains = page.inner_text("#pid-gains")  # kp and ki beside the knobs, 4 digits
    for name in ("kp", "ki"):
        shown_gain = float(re.search(rf"{name} = ([0-9.e+-]+)", gains).group(1))
        assert_allclose(shown_gain, getattr(direct, name), rtol=1e-3)
    assert all(ch["passed"] for ch in view["checks"]) and "FAIL" not in page.inner_text("#checks")
    shown = page.inner_text("#optimised")
    assert all(name in shown for name in direct.binding)
    ratio = cli["over_pi"]["objective_ratio"]
    assert f"objective x{ratio:.4g}" in shown  # the gain over the PI, as the CLI prints it
    assert isinstance(studio.state.design, type(direct.controller))


# -- the PID in the designer's files and history ----------------------------------------------


def _show_pid(page, kd="0.003", tf="0.002"):
    """Select the PID, type kd and tf, and wait for the engine's view of that PID."""
    page.select_option("#kind", "pid")
    page.fill("#tf-num", tf)
    page.dispatch_event("#tf-num", "change")
    page.fill("#kd-num", kd)
    page.dispatch_event("#kd-num", "change")
    page.wait_for_function(
        "window.studio.view.id === window.studio.pending && window.studio.view.controller"
        f".kd === {kd} && window.studio.view.controller.tf === {tf}"
    )


def _save(page, tmp_path, name="design.json"):
    """Click "Save design" and return the file the browser downloaded."""
    with page.expect_download() as download:
        page.click("#save button")
    path = tmp_path / name
    download.value.save_as(path)
    return path


def test_save_writes_the_pid_shown_as_the_cli_s_pid_design_file(page, studio, tmp_path, capsys):
    import json

    from motorloop.cli import main
    from motorloop.serialize import load_controller

    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    _show_pid(page)
    path = _save(page, tmp_path)
    document = json.loads(path.read_text())
    # The format `motorloop design --controller pid -o` writes, for the PID on the page.
    assert document["kind"] == "PIDDesign" and document["objective"] == "manual"
    assert load_controller(path) == studio.state.design
    assert (document["kd"], document["tf"]) == (0.003, 0.002)
    shown = page.evaluate("window.studio.view.margins")
    # The file's figures (the PID gate's engine) are the page's (the view's engine).
    assert_allclose(document["phase_margin_deg"], shown["phase_margin_deg"], rtol=1e-6)
    assert_allclose(document["crossover_rad_s"], shown["gain_crossover_rad_s"], rtol=1e-6)
    # `motorloop margins` reads it as the PID it is, on the same loop.
    model = tmp_path / "model.json"
    model.write_text(page.evaluate("fetch('/model.json').then((r) => r.text())"))
    capsys.readouterr()
    assert main(["margins", "--model", str(model), "--design", str(path), "--json"]) == 0
    margins = json.loads(capsys.readouterr().out)
    assert_allclose(margins["phase_margin_deg"], shown["phase_margin_deg"], rtol=1e-4)


def test_load_reads_a_pid_design_file_of_the_cli_and_switches_to_the_pid(
    page, studio, tmp_path, capsys
):
    import json

    from motorloop.cli import main
    from motorloop.serialize import load_controller

    model = studio.state.model
    path = tmp_path / "pid.json"
    capsys.readouterr()
    args = ["design", "--controller", "pid", "--k0", str(model.k0), "--a", str(model.a)]
    assert main([*args, "--dead-time", str(model.delay_s), "-o", str(path)]) == 0
    pid = load_controller(path)
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1 && window.studio.history.length === 1")
    assert page.input_value("#kind") == "pi"
    page.set_input_files("#load", str(path))
    page.wait_for_function("window.studio.view.controller.kind === 'PIDController'")
    assert page.input_value("#kind") == "pid" and page.is_visible("#pid-knobs")
    shown = page.evaluate("window.studio.view.controller")
    assert_allclose([shown["kp"], shown["ki"], shown["kd"], shown["tf"]],
                    [pid.kp, pid.ki, pid.kd, pid.tf], rtol=1e-12)  # fmt: skip
    assert_allclose(float(page.input_value("#kd-num")), pid.kd, rtol=1e-5)
    assert_allclose(float(page.input_value("#tf-num")), pid.tf, rtol=1e-5)
    design = studio.state.design
    assert_allclose([design.kp, design.ki, design.kd, design.tf],
                    [pid.kp, pid.ki, pid.kd, pid.tf], rtol=1e-12)  # fmt: skip
    # The file's PM is the page's: the same loop (the file states its implementation delay).
    figures = json.loads(path.read_text())
    pm = page.evaluate("window.studio.view.margins.phase_margin_deg")
    assert_allclose(pm, figures["phase_margin_deg"], rtol=1e-4)
    page.wait_for_function("window.studio.history.length === 2")
    assert page.evaluate("window.studio.history[1].kind") == "pid"


def test_a_saved_pi_loads_back_as_the_pi_after_a_pid(page, studio, tmp_path):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    pi = page.evaluate("window.studio.view.controller")
    path = _save(page, tmp_path, "pi.json")
    _show_pid(page)
    page.set_input_files("#load", str(path))
    page.wait_for_function("window.studio.view.controller.kind === 'PIController'")
    assert page.input_value("#kind") == "pi" and page.is_hidden("#pid-knobs")
    shown = page.evaluate("window.studio.view.controller")
    assert (shown["k1"], shown["z"]) == (pi["k1"], pi["z"])
    assert studio.state.derivative is None


def test_undo_and_pin_keep_the_whole_pid(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.history && window.studio.history.length === 1")
    first = page.evaluate("window.studio.history[0]")
    assert first["kind"] == "pi"
    _show_pid(page)
    last = page.evaluate("window.studio.history.at(-1)")
    assert (last["kind"], last["kd"], last["tf"]) == ("pid", 0.003, 0.002)
    page.click("#pin")
    pinned = page.evaluate("window.studio.pinned.design")
    assert (pinned["kind"], pinned["kd"], pinned["tf"]) == ("pid", 0.003, 0.002)
    assert "kd = 0.003" in page.inner_text("#compare")
    views = page.evaluate("window.studio.stats.views")
    page.fill("#z-num", "90")
    page.press("#z-num", "Enter")
    page.wait_for_function(
        f"window.studio.stats.views > {views} && window.studio.view.controller.z === 90"
    )
    page.click("#undo")  # back to the PID with kd and tf, not to a PI at (k1, z)
    page.wait_for_function(
        "window.studio.view.id === window.studio.pending"
        f" && window.studio.view.controller.z === {first['z']}"
    )
    shown = page.evaluate("window.studio.view.controller")
    assert (shown["kind"], shown["kd"], shown["tf"]) == ("PIDController", 0.003, 0.002)
    assert studio.state.derivative == (0.003, 0.002)
    while not page.is_disabled("#undo"):  # all the way back: the PI the page opened with
        page.click("#undo")
    page.wait_for_function(
        "window.studio.view.id === window.studio.pending"
        " && window.studio.view.controller.kind === 'PIController'"
    )
    assert page.input_value("#kind") == "pi" and page.is_hidden("#pid-knobs")
    assert studio.state.derivative is None


def test_a_design_saved_right_after_optimise_in_the_page_is_the_optimum(page, studio, tmp_path):
    import json

    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    for kind, design_kind in (("pid", "PIDDesign"), ("pi", "PIDesign")):
        page.select_option("#kind", kind)
        page.click("#optimise")
        page.wait_for_function(
            f"window.studio.optimised && window.studio.optimised.kind === '{kind}'"
            " && window.studio.optimised.feasible && window.studio.view.id === null"
        )
        optimised = page.evaluate("window.studio.optimised")
        document = json.loads(_save(page, tmp_path).read_text())
        assert document["kind"] == design_kind and document["objective"] != "manual"
        assert document["binding"] == optimised["binding"] and document["binding"]
        gains = ("kp", "ki", "kd", "tf") if kind == "pid" else ("k1", "z")
        assert [document[g] for g in gains] == [optimised["controller"][g] for g in gains]
        page.evaluate("window.studio.optimised = undefined")


# -- the specs' regions on the Bode plots (issue 25: what sisotool gives) ---------------------


def _regions(page):
    """Return the spec regions' series as the plots hold them, with their labels."""
    return page.evaluate(
        """() => { const P = window.studio.plots, m = P.magPlot, p = P.phasePlot;
        const col = (u, label) => u.data[u.series.findIndex((s) => s.label === label)];
        return { w: m.data[0], barrier: col(m, 'barrier'), gm: col(m, 'GM bound'),
          pm: col(p, 'PM bound'), phase: p.data[1], y: [p.scales.y.min, p.scales.y.max],
          filled: [m.series.find((s) => s.label === 'GM bound').fill !== undefined,
                   p.series.find((s) => s.label === 'PM bound').fill !== undefined] }; }"""
    )


def _expect_regions(page, pm_deg, gm_db, hf_db, hf_factor):
    view = page.evaluate("window.studio.view")
    r = _regions(page)
    w, a = np.array(r["w"]), view["plant"]["a"]
    barrier = np.array([np.nan if v is None else v for v in r["barrier"]])
    beyond = w >= hf_factor * a
    assert_allclose(barrier[beyond], hf_db)  # forbidden above it, from hf_factor a on
    assert np.isnan(barrier[~beyond]).all() and beyond.any() and not beyond.all()
    assert_allclose(r["gm"], -gm_db)  # at the phase crossover |KG| must lie below -GM
    # The PM bound: the -180 deg line the PM is measured from (360 deg below -180 for each
    # turn of the unwrapped phase above it at the crossover) plus the spec's PM.
    bound = np.array(r["pm"], dtype=float)
    assert_allclose(bound, bound[0])
    line = bound[0] - pm_deg
    assert_allclose(line % 360.0, 180.0, atol=1e-9)  # a -180 - 360 k line
    wc, pm = view["margins"]["gain_crossover_rad_s"], view["margins"]["phase_margin_deg"]
    at = float(np.interp(np.log(wc), np.log(w), r["phase"]))  # the curve at the crossover
    assert abs((at - pm) - line) < 1.0  # the line the engine's PM is measured from
    assert r["y"][0] <= bound[0] <= r["y"][1]  # in view on the phase axis
    assert r["filled"] == [True, True]


def test_the_bode_plots_draw_the_barrier_and_the_pm_and_gm_bounds_of_the_specs(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    s = page.evaluate("window.studio.view.specs")
    _expect_regions(page, s["pm_deg"], s["gm_db"], s["hf_gain_db"], s["hf_factor"])
    for field, value in (("#spec-pm", "60"), ("#spec-gm", "12"), ("#spec-hf", "-15"),
                         ("#spec-hff", "5")):  # fmt: skip
        page.fill(field, value)
        page.dispatch_event(field, "change")
    page.wait_for_function(
        "window.studio.view.id === window.studio.pending"
        " && window.studio.view.specs.hf_factor === 5 && window.studio.view.specs.pm_deg === 60"
        " && window.studio.view.specs.gm_db === 12"
    )
    _expect_regions(page, 60.0, 12.0, -15.0, 5.0)
    # Robust semantics: the PM is measured with the tolerated delay; the bound follows it.
    page.select_option("#spec-sem", "robust")
    page.wait_for_function(
        "window.studio.view.id === window.studio.pending"
        " && window.studio.view.specs.semantics === 'robust'"
    )
    _expect_regions(page, 60.0, 12.0, -15.0, 5.0)


def test_a_fast_slider_keeps_one_view_request_in_flight_and_ends_on_the_last_position(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1 && window.studio.view.id !== null")
    page.wait_for_function("window.studio.view.id === window.studio.pending")
    views = page.evaluate("window.studio.stats.views")
    # Twenty slider positions in one task: no answer can come between them.
    sent = page.evaluate(
        """() => { const api = window.studio.api, send = api.send, s = document.getElementById('z');
        let n = 0; api.send = (m) => { if (m.type === 'view') n += 1; send(m); };
        for (let i = 1; i <= 20; i++) {
          s.value = String(1 + i / 20); s.dispatchEvent(new Event('input')); }
        window.studio.countSent = () => n; return n; }"""
    )
    assert sent == 1  # the first goes; the others wait for its answer
    page.wait_for_function(
        f"window.studio.stats.views > {views} && window.studio.view.id === window.studio.pending"
    )
    assert page.evaluate("window.studio.countSent()") == 2  # then only the latest
    assert_allclose(page.evaluate("window.studio.view.controller.z"), 10**2.0, rtol=1e-5)


# -- the answer is not pre-loaded (issue 25, item 8) ------------------------------------------


def test_a_fresh_studio_says_what_is_missing_and_shows_no_design_until_one_is_set(
    page, fresh_studio
):
    from motorloop.controller import PIController
    from motorloop.model import FirstOrderPlant

    _open(page, fresh_studio, "bench")
    assert "no model yet" in page.inner_text("#model")
    assert "no design yet" in page.inner_text("#design")
    _open(page, fresh_studio, "designer")
    page.wait_for_function("window.studio.missing !== undefined")
    said = page.inner_text("#missing")
    assert "No model yet" in said and "No design yet" in said and "Identify" in said
    # Nothing is shown as if it passed: no readouts, no spec table, no view asked for.
    assert page.inner_text("#pm") == "–" and page.locator("#checks tbody tr").count() == 0
    assert page.evaluate("window.studio.stats.views") == 0
    assert page.input_value("#k1-num") == "" and page.input_value("#z-num") == ""
    # The student enters a model: only the design is missing then.
    page.fill("#model-k0", "18.5")
    page.fill("#model-a", "41")
    page.click("#use-model")
    page.wait_for_function("window.studio.model && window.studio.model.a === 41")
    page.wait_for_function("!window.studio.missing.includes('No model')")
    assert "No design yet: set k1 and z" in page.inner_text("#missing")
    assert fresh_studio.state.model == FirstOrderPlant(18.5, 41.0)
    page.fill("#k1-num", "3")
    page.dispatch_event("#k1-num", "change")
    page.wait_for_function("window.studio.missing.includes('set z')")
    assert page.evaluate("window.studio.stats.views") == 0
    page.fill("#z-num", "40")
    page.dispatch_event("#z-num", "change")
    page.wait_for_function("window.studio.stats.views >= 1 && window.studio.missing === ''")
    assert page.is_hidden("#missing") and page.locator("#checks tbody tr").count() >= 4
    assert fresh_studio.state.design == PIController(3.0, 40.0)


# -- data tips and zoom (issue 25: what sisotool gives) --------------------------------------


def test_hovering_the_bode_plot_reads_w_gain_and_phase_there(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    box = page.locator("#bode-phase .u-over").bounding_box()
    page.mouse.move(box["x"] + 0.6 * box["width"], box["y"] + 0.5 * box["height"])
    page.wait_for_function("window.studio.tip !== null && window.studio.tip !== undefined")
    tip, bode = page.evaluate("[window.studio.tip, window.studio.view.bode]")
    i = bode["w"].index(tip["w"])  # the grid point under the pointer: the engine's numbers
    assert (tip["mag_db"], tip["phase_deg"]) == (bode["mag_db"][i], bode["phase_deg"][i])
    w_pointer = page.evaluate(f"window.studio.plots.phasePlot.posToVal({0.6 * box['width']}, 'x')")
    assert_allclose(tip["w"], w_pointer, rtol=0.05)  # the nearest of 400 points per 5 decades
    text = page.inner_text("#datatip")
    assert f"{tip['w']:.4g}" in text and "dB" in text and "°" in text
    near = page.locator("#datatip").bounding_box()  # beside the pointer, not over the page
    assert abs(near["y"] - (box["y"] + 0.5 * box["height"])) < 40
    # The magnitude plot's cursor follows (the two are linked).
    assert page.evaluate("window.studio.plots.magPlot.cursor.idx") == i


def test_the_wheel_zooms_the_bode_pair_and_a_double_click_resets_it(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1 && window.studio.stats.curves >= 1")
    scale = "[window.studio.plots.{0}.scales.x.min, window.studio.plots.{0}.scales.x.max]"
    full = page.evaluate(scale.format("magPlot"))
    box = page.locator("#bode-mag .u-over").bounding_box()
    page.mouse.move(box["x"] + 0.5 * box["width"], box["y"] + 0.5 * box["height"])
    page.mouse.wheel(0, -120)  # in
    page.wait_for_function(f"window.studio.plots.magPlot.scales.x.max < {full[1]}")
    zoomed = page.evaluate(scale.format("magPlot"))
    ratio = math.log10(zoomed[1] / zoomed[0]) / math.log10(full[1] / full[0])
    assert_allclose(ratio, 0.8, rtol=1e-6)  # a fifth of the decades, around the pointer
    assert_allclose(page.evaluate(scale.format("phasePlot")), zoomed, rtol=1e-9)
    # A new view (a slider moved) keeps the zoom.
    views = page.evaluate("window.studio.stats.views")
    page.evaluate(
        """() => { const s = document.getElementById('z');
                   s.value = '1.7'; s.dispatchEvent(new Event('input')); }"""
    )
    page.wait_for_function(f"window.studio.stats.views > {views}")
    assert_allclose(page.evaluate(scale.format("magPlot")), zoomed, rtol=1e-9)
    page.mouse.dblclick(box["x"] + 0.5 * box["width"], box["y"] + 0.5 * box["height"])
    page.wait_for_function("window.studio.plots.magPlot._zoom === null")
    for plot in ("magPlot", "phasePlot"):  # the whole curve, in whole decades, again
        assert_allclose(page.evaluate(scale.format(plot)), full, rtol=1e-12)
    # The root locus zooms around the pointer too, and resets.
    locus = page.locator("#locus").bounding_box()
    before = page.evaluate("document.getElementById('locus')._view.limits")
    page.mouse.move(locus["x"] + 0.5 * locus["width"], locus["y"] + 0.5 * locus["height"])
    page.mouse.wheel(0, -120)
    page.wait_for_function("document.getElementById('locus')._zoom")
    after = page.evaluate("document.getElementById('locus')._view.limits")
    assert_allclose(after[1] - after[0], 0.8 * (before[1] - before[0]), rtol=1e-9)
    page.mouse.dblclick(locus["x"] + 0.5 * locus["width"], locus["y"] + 0.5 * locus["height"])
    page.wait_for_function("!document.getElementById('locus')._zoom")
    assert_allclose(page.evaluate("document.getElementById('locus')._view.limits"), before)


def test_a_bench_opened_after_identify_replays_the_capture_with_the_models_y_sim(
    browser, page, fresh_studio
):
    # No model while the step runs: its y_sim is blank until Identify draws the fit.
    _step_done(page, fresh_studio)
    page.click("#identify-step")
    page.wait_for_function("window.studio.ySimRedrawn > 0")
    sent = page.evaluate("window.studio.last.y_sim")
    capture = page.evaluate("window.studio.last.step_capture")
    # The student goes to the designer and back: a new page, replayed by the server.
    page.goto(fresh_studio.url("designer"))
    page.goto(fresh_studio.url("bench"))
    page.wait_for_function("window.studio && window.studio.stats.frames > 3")
    t, y, y_sim = (
        np.array(v, dtype=float)
        for v in page.evaluate("window.studio.plots.scope.data.slice(0, 3)")
    )
    on = (t >= capture["step_s"]) & (t <= capture["step_s"] + 0.3)
    assert on.sum() > 100 and np.isfinite(y_sim[on]).all()
    assert_allclose(y_sim[on], np.interp(t[on], sent["t"], sent["y_sim"]), atol=1e-9)
    rms = np.sqrt(np.mean((y_sim[on] - y[on]) ** 2))
    assert rms < 0.05 * (capture["final_rad_s"] - capture["initial_rad_s"])


def _design(page, k1, z, kind="pi", kd=None):
    """Type a design into the designer and wait for the view of it."""
    views = page.evaluate("window.studio.stats.views")
    if kind == "pid":
        page.select_option("#kind", "pid")
        page.fill("#kd-num", str(kd))
    page.fill("#k1-num", str(k1))
    page.fill("#z-num", str(z))
    page.dispatch_event("#z-num", "change")
    page.wait_for_function(
        f"window.studio.stats.views > {views} && window.studio.view.controller.z === {z}"
        f" && window.studio.view.controller.k1 === {k1}"
        + (f" && window.studio.view.controller.kd === {kd}" if kind == "pid" else "")
    )
    return page.evaluate("window.studio.view")


def test_the_r_to_y_and_r_to_u_steps_are_linked_and_mark_their_characteristics(page, studio):
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    view = _design(page, 10.0, 100.0)  # z above a: the loop overshoots
    s = view["step"]
    t, y, u = (np.array(s[k], dtype=float) for k in ("t", "y", "u"))
    marks, metrics = s["marks"], s["metrics"]
    # Two plots, r -> y and r -> u, each the engine's step.
    assert_allclose(page.evaluate("window.studio.plots.stepPlot.data[1]"), y, rtol=1e-12)
    assert_allclose(page.evaluate("window.studio.plots.stepUPlot.data[1]"), u, rtol=1e-12)
    # The marks against their definitions: the peak is y's maximum and its overshoot,
    # the 10 % and 90 % crossings bound the rise time, u's peak is max |u|.
    assert metrics["overshoot_percent"] > 1.0, (view["controller"], view["plant"], metrics)
    assert_allclose(marks["peak_y"], y.max(), rtol=1e-9)
    y0, yf = y[0], metrics["final_value"]
    overshoot = 100 * (marks["peak_y"] - yf) / (yf - y0)
    assert_allclose(overshoot, metrics["overshoot_percent"], rtol=1e-2)
    first90 = t[np.argmax(y >= y0 + 0.9 * (yf - y0))]
    assert first90 - 1e-3 <= marks["t90_s"] <= first90
    assert_allclose(marks["t90_s"] - marks["t10_s"], metrics["rise_time_s"], rtol=1e-9)
    assert_allclose(abs(marks["u_peak_v"]), np.abs(u).max(), rtol=1e-12)
    after = t >= metrics["settling_time_s"]
    assert np.all(np.abs(y[after] - yf) <= marks["band_hi"] - yf + 1e-9)
    assert not np.all(np.abs(y - yf) <= marks["band_hi"] - yf)  # before it, y was outside
    # Linked time axes: the wheel over r -> y zooms r -> u too; a drag on r -> u moves r -> y.
    scale = "[window.studio.plots.{0}.scales.x.min, window.studio.plots.{0}.scales.x.max]"
    full = page.evaluate(scale.format("stepPlot"))
    page.locator("#step-u").scroll_into_view_if_needed()
    box = page.locator("#step .u-over").bounding_box()
    page.mouse.move(box["x"] + 0.3 * box["width"], box["y"] + 0.5 * box["height"])
    page.mouse.wheel(0, -120)
    page.wait_for_function(f"window.studio.plots.stepUPlot.scales.x.max < {full[1]}")
    linked = page.evaluate(scale.format("stepPlot"))
    assert_allclose(page.evaluate(scale.format("stepUPlot")), linked)
    low = page.locator("#step-u .u-over").bounding_box()
    page.mouse.move(low["x"] + 0.2 * low["width"], low["y"] + 0.5 * low["height"])
    page.mouse.down()
    page.mouse.move(low["x"] + 0.4 * low["width"], low["y"] + 0.5 * low["height"], steps=5)
    page.mouse.up()
    dragged = page.evaluate(scale.format("stepUPlot"))
    page.wait_for_function(f"window.studio.plots.stepPlot.scales.x.max === {dragged[1]}")
    assert_allclose(page.evaluate(scale.format("stepPlot")), dragged)


@pytest.mark.parametrize("kind", ["pi", "pid"])
def test_at_800x600_the_designers_step_runs_until_a_slow_loop_has_settled(browser, studio, kind):
    context = browser.new_context(viewport={"width": 800, "height": 600}, bypass_csp=True)
    page = context.new_page()
    page.set_default_timeout(WAIT_MS)
    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1")
    # z well below the crossover: a slow closed-loop pole near z, a long tail (10/wc ends in it).
    view = _design(page, 0.5, 5.0, kind, kd=0.001 if kind == "pid" else None)
    s = view["step"]
    t, y, r = (np.array(s[k], dtype=float) for k in ("t", "y", "r"))
    wc = view["margins"]["gain_crossover_rad_s"]
    assert t[-1] > 3 * (10.0 / wc)  # longer than the old window
    tail = t >= s["metrics"]["settling_time_s"]
    # Settled for good within the window: y holds within 2 % of r from the settling time on.
    assert tail.sum() > 0.2 * t.size
    assert np.all(np.abs(y[tail] - r[tail]) <= 0.021 * r.max())
    shown = page.evaluate("window.studio.plots.stepPlot.data[0]")
    assert shown[-1] == t[-1]
    context.close()


def test_the_scope_has_level_cursors_beside_the_time_cursors_draggable_cleared_on_a_run(
    page, studio
):
    _step_done(page, studio)
    page.click("#pause")  # the screen holds still while the cursors are set and dragged
    box = page.locator("#scope .u-over").bounding_box()
    at = lambda fx, fy: (box["x"] + fx * box["width"], box["y"] + fy * box["height"])  # noqa: E731
    # Two level cursors: their values are the y axis at the pixels clicked, Δy their difference.
    page.select_option("#cursor-kind", "level")
    page.mouse.click(*at(0.5, 0.3))
    page.keyboard.down("Shift")
    page.mouse.click(*at(0.5, 0.7))
    page.keyboard.up("Shift")
    level = "window.studio.plots.scope.posToVal({0}, 'y')"
    want = [page.evaluate(level.format(f * box["height"])) for f in (0.3, 0.7)]
    pixel = abs(page.evaluate(level.format(0)) - page.evaluate(level.format(1)))  # offsetY is whole
    assert_allclose(page.evaluate("window.studio.levels"), want, atol=pixel)
    assert want[0] > want[1]  # the upper line is the higher level
    dlvl = float(page.inner_text("#dlvl").replace("\u2212", "-"))
    levels = page.evaluate("window.studio.levels")
    assert_allclose(dlvl, levels[1] - levels[0], rtol=1e-3)
    assert page.inner_text("#cur-a") == "–"  # no time cursor was set
    # Drag level 1 down: it follows the pointer; no new cursor is placed where it ends.
    page.mouse.move(*at(0.5, 0.3))
    page.mouse.down()
    page.mouse.move(*at(0.5, 0.5), steps=5)
    page.mouse.up()
    dragged = page.evaluate("window.studio.levels")
    assert_allclose(dragged[0], page.evaluate(level.format(0.5 * box["height"])), atol=pixel)
    assert dragged[1] == levels[1]
    # A time cursor is dragged the same way, snapped to a sample.
    page.select_option("#cursor-kind", "time")
    page.mouse.click(*at(0.2, 0.9))
    first = page.evaluate("window.studio.cursors[0]")
    page.mouse.move(*at(0.2, 0.9))
    page.mouse.down()
    page.mouse.move(*at(0.6, 0.9), steps=5)
    page.mouse.up()
    moved = page.evaluate("window.studio.cursors")
    t = page.evaluate(f"window.studio.plots.scope.posToVal({0.6 * box['width']}, 'x')")
    assert moved[0] > first and abs(moved[0] - t) <= 2e-3 and moved[1] is None
    # A new run: every cursor and readout of the last one goes.
    page.click("#pause")
    page.fill("#duration", "60")
    page.click("#run")
    page.wait_for_function("document.getElementById('lvl-1').textContent === '–'")
    assert page.evaluate("window.studio.levels") == [None, None]
    assert page.evaluate("window.studio.cursors") == [None, None]
    for readout in ("#lvl-2", "#dlvl", "#cur-a", "#dt"):
        assert page.inner_text(readout) == "–"


def test_a_moving_knob_keeps_the_locus_curve_and_the_settled_design_gets_its_own(page, studio):
    from motorloop.defaults import DEFAULT_QUESTION
    from motorloop.studio.designview import view_locus

    _open(page, studio, "designer")
    page.wait_for_function("window.studio.stats.views >= 1 && window.studio.stats.curves >= 1")
    before = page.evaluate("window.studio.view.locus")
    curves = page.evaluate("window.studio.stats.curves")
    # The z slider moving: each view has the design's roots, the curve stays the last one.
    for value in ("1.3", "1.4"):
        views = page.evaluate("window.studio.stats.views")
        page.evaluate(
            f"""() => {{ const s = document.getElementById('z');
                        s.value = '{value}'; s.dispatchEvent(new Event('input')); }}"""
        )
        pending = "window.studio.view.id === window.studio.pending"
        page.wait_for_function(f"window.studio.stats.views > {views} && {pending}")
    moving = page.evaluate("window.studio.view")
    assert moving["locus"]["re"] == before["re"] and moving["locus"]["k1"] == before["k1"]
    assert moving["locus"]["poles_re"] != before["poles_re"]  # the roots follow the knob
    assert page.evaluate("window.studio.stats.curves") == curves
    # Let go: the settled design's own curve follows, the engine's locus of it.
    page.dispatch_event("#z", "change")
    page.wait_for_function(f"window.studio.stats.curves > {curves}")
    shown = page.evaluate("window.studio.view")
    c = shown["controller"]
    from motorloop.controller import PIController

    engine = view_locus(
        DEFAULT_QUESTION.implementation.in_loop(studio.state.model), PIController(c["k1"], c["z"])
    )
    re = np.array(shown["locus"]["re"], dtype=float)
    assert_allclose(re, engine.poles.real.T, rtol=1e-9, atol=1e-9, equal_nan=True)
    assert_allclose(shown["locus"]["k1"], engine.values, rtol=1e-12)


def test_a_long_time_base_draws_each_pixel_columns_extremes_so_every_peak_stays(page, studio):
    _step_done(page, studio)
    page.uncheck("#trigger")
    page.select_option("#timebase", "10")
    width = page.evaluate("window.studio.plots.scope.bbox.width / devicePixelRatio")
    # More samples in the window than two a pixel column (the stream runs on meanwhile).
    page.wait_for_function(f"window.studio.data.t.length > {2 * width + 200}")
    frames = page.evaluate("window.studio.stats.frames")
    page.wait_for_function(f"window.studio.stats.frames > {frames + 2}")
    page.click("#pause")
    drawn = page.evaluate("window.studio.plots.scope.data")
    t0, t1 = drawn[0][0], drawn[0][-1]
    held = page.evaluate(
        f"""(() => {{ const d = window.studio.data, out = {{}};
              const i0 = d.t.findIndex((t) => t >= {t0}), i1 = d.t.findIndex((t) => t > {t1});
              for (const k of ['t', 'y', 'u']) out[k] = d[k].slice(i0, i1 < 0 ? undefined : i1);
              return out; }})()"""
    )
    assert len(held["t"]) > 2 * width  # more samples than two a pixel column
    assert len(drawn[0]) <= 2 * round(width) + 2  # two points a pixel column
    # Peak detect: the least and the greatest of every channel are on screen.
    for k, i in (("y", 1), ("u", 4)):
        shown = [v for v in drawn[i] if v is not None]
        assert max(shown) == max(held[k]) and min(shown) == min(held[k]), k
    assert max(v for v in drawn[4] if v is not None) == 2.0  # the step's 2 V
