"""motorloop studio: input-to-paint latency, painted scope frames, dropped samples, CPU.

The server runs as ``motorloop studio`` in a subprocess (so its CPU is its own), streaming
``sim://lab-motor`` at 1 kHz. A headless Chromium (Debian's, through Playwright) opens a
bench tab running a long step and a designer tab. Everything is measured in the page,
from the input event to the next animation frame after the engine's answer is drawn:

- ``studio.slider_p95_ms``: the z and k1 sliders, 60 moves each; the worse knob's p95
  (target <= 50 ms). Baseline: the engine's own ``design_view`` time, p95, here.
- ``studio.pid_slider_p95_ms``: the same with the PID selected (kd, tf typed): the z
  slider and the kd field, 30 changes each (target <= 50 ms). Baseline: the PI's p95.
- ``studio.release_locus_p95_ms``: the z slider let go, 20 times, to the root locus'
  curve painted (a moving knob keeps the curve it had; the settled design's follows in
  a message of its own); the note has the settled view's paint too.
- ``studio.drag_p95_ms``: a drag on the Bode magnitude plot, 60 mouse moves (target
  <= 50 ms). Baseline: the slider's p95.
- ``studio.scope_frames_per_s``: frames the bench tab *painted* (its scope's draw hook),
  at the 1 s and 10 s time bases, the lower one (target >= 50, no gap over 40 ms; the
  largest gap is in the note). Baseline: frames/s the server sent.
- dropped samples in the log exported from the screen after streaming (target 0).
- server CPU while the tabs stream, in % of one core (baseline: no tab open).

Without Chromium, only the engine and CPU figures are reported.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import urllib.request

import numpy as np
from _harness import Figure

MOVES = 60
STREAM_S = 5.0

#: One input, then wait for the answer to that very input to be drawn, then one frame.
#: A slider sends "input" as it moves; a typed field (kd) sends "change".
_MOVE_JS = """async ([id, value, event = 'input']) => {
  const before = window.studio.stats.views;
  const t0 = performance.now();
  const s = document.getElementById(id);
  s.value = String(value); s.dispatchEvent(new Event(event));
  while (!(window.studio.stats.views > before && window.studio.view.id === window.studio.pending)) {
    await new Promise(requestAnimationFrame);
  }
  await new Promise(requestAnimationFrame);
  return performance.now() - t0;
}"""

#: A slider let go (its last "input", then "change"): to the settled view painted, then to
#: its root locus' curve painted (the curve follows a settled view in its own message).
_RELEASE_JS = """async ([id, value]) => {
  const curves = window.studio.stats.curves || 0;
  const t0 = performance.now();
  const s = document.getElementById(id);
  s.value = String(value);
  s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change'));
  while (!(window.studio.view && window.studio.view.id === window.studio.pending)) {
    await new Promise(requestAnimationFrame);
  }
  await new Promise(requestAnimationFrame);
  const shown = performance.now() - t0;
  while (!((window.studio.stats.curves || 0) > curves)) await new Promise(requestAnimationFrame);
  await new Promise(requestAnimationFrame);
  return [shown, performance.now() - t0];
}"""

#: A drag on the magnitude plot: mouse down once, then moves with the button held.
_DRAG_JS = """async ([fx, fy]) => {
  const over = window.studio.plots.magPlot.over, box = over.getBoundingClientRect();
  const at = (x, y) => ({ clientX: box.left + x * box.width, clientY: box.top + y * box.height,
    buttons: 1, bubbles: true });
  if (!window.studio.dragging) { over.dispatchEvent(new MouseEvent('mousedown', at(0.4, 0.5)));
    window.studio.dragging = true; }
  const before = window.studio.stats.views;
  const t0 = performance.now();
  over.dispatchEvent(new MouseEvent('mousemove', at(fx, fy)));
  while (!(window.studio.stats.views > before && window.studio.view.id === window.studio.pending)) {
    await new Promise(requestAnimationFrame);
  }
  await new Promise(requestAnimationFrame);
  return performance.now() - t0;
}"""

#: Painted scope frames over ``seconds`` at a time base: [frames/s, largest gap ms, sent/s].
_PAINT_JS = """async ([base, seconds]) => {
  const tb = document.getElementById('timebase');
  tb.value = String(base); tb.dispatchEvent(new Event('change'));
  await new Promise((r) => setTimeout(r, 500));
  const p = window.studio.painted, from = p.length, m0 = window.studio.stats.messages;
  const t0 = performance.now();
  await new Promise((r) => setTimeout(r, 1000 * seconds));
  const t1 = performance.now(), ts = p.slice(from).filter((t) => t >= t0 && t <= t1);
  let gap = 0;
  for (let i = 1; i < ts.length; i++) gap = Math.max(gap, ts[i] - ts[i - 1]);
  const span = (t1 - t0) / 1000;
  return [ts.length / span, gap, (window.studio.stats.messages - m0) / span];
}"""


def _cpu_s(pid: int) -> float:
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _cpu_percent(pid: int, seconds: float) -> float:
    c0, t0 = _cpu_s(pid), time.perf_counter()
    time.sleep(seconds)
    return 100.0 * (_cpu_s(pid) - c0) / (time.perf_counter() - t0)


def _start_studio() -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "motorloop", "studio", "--no-browser", "--port", "0",
               "--log-dir", "out/bench-studio"]  # fmt: skip
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, env=env)
    line = ""
    while "bench:" not in line:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError("motorloop studio exited before printing its URL")
    return proc, line.split()[-1]


def _engine_p95_ms() -> float:
    from motorloop.controller import PIController
    from motorloop.specs import Specs
    from motorloop.studio.designview import design_view
    from motorloop.studio.serve import default_model

    model, times = default_model(), []
    design_view(model, PIController(3.0, 40.0), Specs())
    for z in np.geomspace(10.0, 100.0, MOVES):
        t0 = time.perf_counter()
        design_view(model, PIController(3.0, float(z)), Specs()).to_message()
        times.append(1e3 * (time.perf_counter() - t0))
    return float(np.percentile(times, 95))


def _p95(values: list[float]) -> float:
    return float(np.percentile(values, 95))


def _browser_figures(url: str, proc: subprocess.Popen) -> list[Figure]:
    from playwright.sync_api import sync_playwright

    from motorloop.studio.headless import launch_chromium

    figures = []
    with sync_playwright() as p:
        browser = launch_chromium(p)
        # The page's CSP refuses eval; Playwright's evaluate needs it (a bench, not a test of it).
        context = browser.new_context(viewport={"width": 1400, "height": 1000}, bypass_csp=True)
        bench = context.new_page()
        bench.goto(url)
        bench.wait_for_function("window.studio && window.studio.role === 'driver'")
        bench.fill("#duration", "120")
        bench.click("#run")
        bench.wait_for_function("window.studio.lastU === 2")
        designer = context.new_page()
        designer.goto(url.replace("/bench?", "/designer?"))
        _set_up_design(designer)
        sliders = {
            knob: [designer.evaluate(_MOVE_JS, [knob, float(v)]) for v in values]
            for knob, values in (("z", np.linspace(1.0, 2.0, MOVES)),
                                 ("k1", np.linspace(0.2, 0.8, MOVES)))
        }  # fmt: skip
        worst = max(sliders, key=lambda k: _p95(sliders[k]))
        slider_p95 = _p95(sliders[worst])
        note = "; ".join(
            f"{k}: median {np.median(v):.1f}, p95 {_p95(v):.1f} ms" for k, v in sliders.items()
        )
        figures.append(Figure("studio.slider_p95_ms", slider_p95, "ms", _engine_p95_ms(), 0.0,
                              f"target <= 50 ms, input to paint; {note}"))  # fmt: skip
        figures.append(_pid_sliders(designer, slider_p95))
        figures.append(_release(designer, slider_p95))
        path = [(0.4 + 0.3 * np.sin(k / 9), 0.5 + 0.2 * np.cos(k / 7)) for k in range(MOVES)]
        drags = [designer.evaluate(_DRAG_JS, [float(x), float(y)]) for x, y in path]
        figures.append(Figure("studio.drag_p95_ms", _p95(drags), "ms", slider_p95,
                              slider_p95 / _p95(drags),
                              f"target <= 50 ms; median {np.median(drags):.1f} ms; "
                              "baseline: the slider p95"))  # fmt: skip
        designer.close()
        bench.bring_to_front()
        painted = {base: bench.evaluate(_PAINT_JS, [base, 3.0]) for base in (1, 10)}
        low = min(painted, key=lambda b: painted[b][0])
        fps, gap, sent = painted[low]
        note = "; ".join(
            f"{b} s: {v[0]:.1f} painted/s, largest gap {v[1]:.0f} ms, {v[2]:.1f} sent/s"
            for b, v in painted.items()
        )
        figures.append(Figure("studio.scope_frames_per_s", fps, "1/s", sent, fps / sent,
                              f"target >= 50 painted, no gap > 40 ms; {note}"))  # fmt: skip
        bench.select_option("#timebase", "1")
        cpu = _cpu_percent(proc.pid, STREAM_S)
        figures.append(Figure("studio.server_cpu_streaming_percent", cpu, "%", 0.0, 0.0,
                              "bench tab streaming 1 kHz, one core = 100 %"))  # fmt: skip
        window = bench.evaluate(
            "(() => { const t = window.studio.plots.scope.data[0];"
            " return [t[0], t[t.length - 1]]; })()"
        )
        figures.append(_dropped(url, window))
        browser.close()
    return figures


def _set_up_design(designer: object) -> None:
    """Enter the lab motor's model and the design k1 = 3, z = 40: the studio starts with none."""
    from motorloop.studio.serve import default_model

    model = default_model()
    designer.wait_for_function("window.studio && window.studio.missing !== undefined")
    designer.fill("#model-k0", repr(model.k0))
    designer.fill("#model-a", repr(model.a))
    designer.click("#use-model")
    designer.wait_for_function("window.studio.model !== null && window.studio.model !== undefined")
    for field, value in (("#k1-num", "3"), ("#z-num", "40")):
        designer.fill(field, value)
        designer.dispatch_event(field, "change")
    designer.wait_for_function("window.studio.stats.views >= 1")


def _pid_sliders(designer: object, pi_p95: float) -> Figure:
    """The z slider and the kd field with the PID selected (kd, tf typed), then back to the PI."""
    designer.select_option("#kind", "pid")
    designer.evaluate(_MOVE_JS, ["tf-num", 0.002, "change"])
    moves = {
        "z": [designer.evaluate(_MOVE_JS, ["z", float(v)]) for v in np.linspace(1.0, 2.0, 30)],
        "kd": [designer.evaluate(_MOVE_JS, ["kd-num", float(v), "change"])
               for v in np.linspace(0.001, 0.004, 30)],
    }  # fmt: skip
    designer.select_option("#kind", "pi")
    p95 = max(_p95(v) for v in moves.values())
    note = "; ".join(
        f"{k}: median {np.median(v):.1f}, p95 {_p95(v):.1f} ms" for k, v in moves.items()
    )
    return Figure("studio.pid_slider_p95_ms", p95, "ms", pi_p95, pi_p95 / p95,
                  f"target <= 50 ms, PID selected; {note}; baseline: the PI's p95")  # fmt: skip


def _release(designer: object, slider_p95: float) -> Figure:
    """The z slider let go, 20 times: to its view painted and to its root locus' curve."""
    times = np.array(
        [designer.evaluate(_RELEASE_JS, ["z", float(v)]) for v in np.linspace(1.0, 2.0, 20)]
    )
    view_p95, curve_p95 = (_p95(list(times[:, k])) for k in (0, 1))
    note = (
        f"a slider let go: its view painted p95 {view_p95:.1f} ms, its root locus' curve "
        f"painted p95 {curve_p95:.1f} ms; baseline: the moving slider's p95"
    )
    return Figure(
        "studio.release_locus_p95_ms", curve_p95, "ms", slider_p95, slider_p95 / curve_p95, note
    )


def _dropped(url: str, window: list[float]) -> Figure:
    base, token = url.split("/bench?")[0], url.split("token=")[1]
    t0, t1 = window
    with urllib.request.urlopen(f"{base}/export.csv?token={token}&t0={t0}&t1={t1}") as reply:
        rows = reply.read().decode().strip().splitlines()[1:]
    samples = np.array([int(r.split(",")[4]) for r in rows])
    expected = int(samples[-1] - samples[0] + 1)
    note = f"{samples.size} samples exported from the screen"
    dropped = float(expected - samples.size)
    return Figure("studio.export_dropped_samples", dropped, "samples", float(expected), 0.0, note)


def run() -> list[Figure]:
    try:
        import starlette  # noqa: F401
    except ImportError:
        return []
    proc, url = _start_studio()
    try:
        idle = _cpu_percent(proc.pid, 3.0)
        figures = [Figure("studio.server_cpu_idle_stream_percent", idle, "%", 0.0, 0.0,
                          "no tab open, the plant streaming at 1 kHz")]  # fmt: skip
        from motorloop.studio.headless import chromium_path

        if chromium_path() is not None:
            figures += _browser_figures(url, proc)
            name = "studio.server_cpu_streaming_percent"
            streaming = next(f for f in figures if f.name == name)
            figures[figures.index(streaming)] = Figure(
                streaming.name, streaming.value, "%", idle, idle / max(streaming.value, 1e-9),
                streaming.note + "; baseline: no tab open",
            )  # fmt: skip
        else:
            figures.append(Figure("studio.slider_engine_p95_ms", _engine_p95_ms(), "ms", 0.0, 0.0,
                                  "no chromium: the engine alone"))  # fmt: skip
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    for i, f in enumerate(figures):
        if f.name == "studio.slider_p95_ms":
            figures[i] = Figure(f.name, f.value, f.unit, f.baseline, f.baseline / f.value, f.note)
    print(json.dumps({f.name: round(f.value, 3) for f in figures}), file=sys.stderr)
    return figures
