// The bench page: the live scope, the experiment controls, Table 1 and the closed loop.
"use strict";

navLinks();
$("save-model").href = "/model.json";
const KEEP = 60000; // samples kept for the display (60 s at 1 kHz); the server keeps the log
const data = { t: [], y: [], y_sim: [], r: [], u: [], u_sim: [] };
window.studio.data = data;  // what the scope holds (the tests compare what it draws)
let triggerS = null, paused = false, dirty = false, shown = [0, 1], cursors = [null, null], levels = [null, null];
let capture = null, plant = null, design = null;

// When the scope was painted (performance.now(), the last 4000): the bench counts painted
// frames and their gaps from these, not the frames the server sent.
window.studio.painted = [];
function scopeMarks(u) {
  const painted = window.studio.painted;
  painted.push(performance.now());
  if (painted.length > 4000) painted.splice(0, 2000);
  const g = u.ctx;
  g.save();
  const marks = [[cursors[0], "#1d2433", "A"], [cursors[1], "#1d2433", "B"]];
  if (capture) marks.push([capture.t63_s, "#067647", "63 %"]);
  for (const [t, color, label] of marks) {
    if (t === null || t < u.scales.x.min || t > u.scales.x.max) continue;
    const x = u.valToPos(t, "x", true);
    g.strokeStyle = g.fillStyle = color; g.setLineDash([4, 3]); g.lineWidth = 1.2;
    g.beginPath(); g.moveTo(x, u.bbox.top); g.lineTo(x, u.bbox.top + u.bbox.height); g.stroke();
    g.font = `${11 * devicePixelRatio}px system-ui`; g.fillText(label, x + 4, u.bbox.top + 12 * devicePixelRatio);
  }
  const hmarks = [[levels[0], "#7a5af8", "1"], [levels[1], "#7a5af8", "2"]];
  if (capture && capture.level63_rad_s !== null) hmarks.push([capture.level63_rad_s, "#067647", ""]);
  for (const [v, color, label] of hmarks) {
    if (v === null || v < u.scales.y.min || v > u.scales.y.max) continue;
    const y = u.valToPos(v, "y", true);
    g.strokeStyle = g.fillStyle = color; g.setLineDash([4, 3]); g.lineWidth = 1.2;
    g.beginPath(); g.moveTo(u.bbox.left, y); g.lineTo(u.bbox.left + u.bbox.width, y); g.stroke();
    if (label) g.fillText(label, u.bbox.left + 4 * devicePixelRatio, y - 4 * devicePixelRatio);
  }
  g.restore();
}

const scope = chart($("scope"), {
  // In one column (a small window) the Experiment card follows the scope: Run stays in view.
  height: innerWidth > 1000 ? 330 : Math.round(Math.min(330, Math.max(180, 0.3 * innerHeight))),
  scales: { x: { time: false }, v: { auto: true } },
  axes: [{ label: "t (s)" }, { label: "rad/s" }, { scale: "v", side: 1, label: "u (V)", grid: { show: false } }],
  series: [{ label: "t" }, { label: "y", stroke: "#1f5eff", width: 1.5 },
    { label: "y_sim", stroke: "#f04438", width: 1.5, dash: [6, 3] },
    { label: "r", stroke: "#98a2b3", dash: [3, 3] },
    { label: "u", stroke: "#f79009", scale: "v", width: 1.2 },
    { label: "u_sim", stroke: "#7a5af8", scale: "v", dash: [2, 2], show: false }],
  // No drag-to-zoom: the window is the time base's, and a drag moves a cursor.
  cursor: { drag: { x: false, y: false } },
  hooks: { draw: [scopeMarks] },
}, [[0, 1], [0, 0], [0, 0], [null, null], [0, 0], [0, 0]]);
const modelPlot = chart($("model-run"), {
  height: 200, scales: { x: { time: false }, v: { auto: true } },
  axes: [{}, { label: "rad/s" }, { scale: "v", side: 1, label: "u (V)", grid: { show: false } }],
  series: [{ label: "t (s)" }, { label: "y (model)", stroke: "#f04438", width: 2 },
    { label: "r", stroke: "#98a2b3", dash: [3, 3] }, { label: "u (model)", stroke: "#7a5af8", scale: "v" }],
}, [[0, 1], [0, 0], [0, 0], [0, 0]]);
// Table 1's Bode plot (guide 3.5): the measured points, the asymptotes drawn through
// them and the fitted first order, on one log frequency axis (the server's series).
const dots = { paths: () => null, points: { show: true, size: 8, fill: "#1f5eff" } };
const tableAxes = (unit) => [{ label: "ω (rad/s)" }, { label: unit, size: 48 }];
const tableMag = chart($("table-mag"), {
  height: 170, legend: { show: false }, scales: { x: { time: false, distr: 3, log: 10 } }, axes: tableAxes("gain (dB)"),
  series: [{ label: "ω" }, { label: "measured", stroke: "#1f5eff", ...dots },
    { label: "asymptotes", stroke: "#b42318", width: 1.5, dash: [6, 3] },
    { label: "first-order fit", stroke: "#98a2b3", width: 1 }],
}, [[1, 10], [null, null], [null, null], [null, null]]);
const tablePhase = chart($("table-phase"), {
  height: 150, legend: { show: false }, scales: { x: { time: false, distr: 3, log: 10 } }, axes: tableAxes("phase (°)"),
  series: [{ label: "ω" }, { label: "measured", stroke: "#1f5eff", ...dots },
    { label: "asymptote", stroke: "#b42318", width: 1.5, dash: [6, 3] },
    { label: "first-order fit", stroke: "#98a2b3", width: 1 }],
}, [[1, 10], [null, null], [null, null], [null, null]]);
function showTableBode(rows, bode) {
  window.studio.tableBode = bode || null;
  if (bode) {
    tableMag.setData([bode.w, bode.gain_db, bode.asymptote_db, bode.model_db]);
    tablePhase.setData([bode.w, bode.phase_deg, bode.asymptote_phase_deg, bode.model_phase_deg]);
    $("table-asymptotes").textContent = `asymptotes: level ${signed(bode.level_db, 4)} dB (k0 = ${fmt(bode.k0, 4)} (rad/s)/V), `
      + `corner ${fmt(bode.corner_rad_s, 4)} rad/s (a); fit k0 = ${fmt(bode.model.k0, 4)}, a = ${fmt(bode.model.a, 4)}`;
    return;
  }
  const w = rows.map((r) => r.frequency_rad_s), order = w.map((_, i) => i).sort((i, j) => w[i] - w[j]);
  const pick = (k) => order.map((i) => rows[i][k]), none = order.map(() => null);
  const x = rows.length ? pick("frequency_rad_s") : [1, 10], blank = rows.length ? none : [null, null];
  tableMag.setData([x, rows.length ? pick("gain_db") : blank, blank, blank]);
  tablePhase.setData([x, rows.length ? pick("phase_deg") : blank, blank, blank]);
  $("table-asymptotes").textContent = rows.length ? "asymptotes: capture a second frequency" : "";
}
window.studio.plots = { scope, modelPlot, tableMag, tablePhase };

function lowerBound(arr, x) {
  let lo = 0, hi = arr.length;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (arr[mid] < x) lo = mid + 1; else hi = mid; }
  return lo;
}

function windowNow() {
  const base = Number($("timebase").value), t = data.t;
  const last = t.length ? t[t.length - 1] : base;
  // The trigger holds only a window this page received: else the scope shows live, never blank.
  const have = t.length > 0 && triggerS !== null && triggerS >= t[0] && triggerS <= last;
  if ($("trigger").checked && have) {
    const start = triggerS - 0.1 * base;
    return [start, start + base];
  }
  return [last - base, last];
}

// What the scope draws of samples i0..i1: every sample while there are fewer than two a
// pixel column; else each column's samples as two points, their least and greatest (in
// the order they came), as a digital scope's peak detect draws them: every peak stays
// on screen and a long time base costs no more than a short one.
const CHANNELS = ["y", "y_sim", "r", "u", "u_sim"];
function columns(i0, i1) {
  const width = Math.max(1, Math.round(scope.bbox.width / devicePixelRatio)), n = i1 - i0;
  if (n <= 2 * width) return [data.t.slice(i0, i1), ...CHANNELS.map((k) => data[k].slice(i0, i1))];
  const out = [[], ...CHANNELS.map(() => [])];
  for (let b = 0; b < width; b++) {
    const lo = i0 + Math.floor((b * n) / width), hi = i0 + Math.floor(((b + 1) * n) / width);
    if (hi <= lo) continue;
    out[0].push(data.t[lo], data.t[hi - 1]);
    CHANNELS.forEach((k, c) => {
      const v = data[k];
      let min = null, max = null, iMin = lo, iMax = lo;
      for (let i = lo; i < hi; i++) {
        const x = v[i];
        if (x === null || x !== x) continue;  // a gap (no model, open loop r): skipped
        if (min === null || x < min) { min = x; iMin = i; }
        if (max === null || x > max) { max = x; iMax = i; }
      }
      if (iMin <= iMax) out[c + 1].push(min, max); else out[c + 1].push(max, min);
    });
  }
  return out;
}

let counted = 0;
function draw(now) {
  if (dirty && !paused) {
    shown = windowNow();
    const i0 = lowerBound(data.t, shown[0]), i1 = lowerBound(data.t, shown[1] + 1e-9);
    const cols = columns(i0, i1);
    scope.batch(() => { scope.setScale("x", { min: shown[0], max: shown[1] }); scope.setData(cols, false); });
    window.studio.stats.frames += 1;
    dirty = false;
  }
  if (now - counted > 250) {  // the counters' text 4 times a second: a text change costs a layout
    counted = now;
    setText($("frames"), String(window.studio.stats.frames));
    setText($("samples"), String(window.studio.stats.samples));
  }
  requestAnimationFrame(draw);
}
requestAnimationFrame(draw);

// The studio starts with no model and no design (the student finds both): say so.
function showModel(model) {
  $("model").textContent = model
    ? `G(s) = k0 a/(s + a): k0 = ${fmt(model.k0)} (rad/s)/V, a = ${fmt(model.a)} rad/s`
    : "no model yet: run a step and press Identify (y_sim follows the model once there is one)";
}

function showDesign(d) {
  design = d;
  $("design").textContent = d.k1 === null
    ? "no design yet: set k1 and z in the designer, then Run on the bench"
    : `design: k1 = ${fmt(d.k1)} V/rad, z = ${fmt(d.z)} rad/s`;
}

function showTable(rows) {
  fillRows($("table").tBodies[0], rows.map((r, i) => {
    const del = document.createElement("button");
    del.textContent = "×"; del.title = `delete row ${i + 1}`; del.className = "del"; del.dataset.drives = "";
    del.disabled = window.studio.role !== "driver";
    del.addEventListener("click", () => api.send({ type: "delete_row", row: i + 1 }));
    return [String(i + 1), fmt(r.frequency_hz), fmt(r.frequency_rad_s), signed(r.offset_v, 3),
      fmt(r.input_amplitude_v, 3), fmt(r.output_amplitude_rad_s, 4), signed(r.gain_db), signed(r.phase_deg, 3), del];
  }));
  window.studio.table = rows;
}

function delayS() {
  const choice = document.querySelector("input[name=delay]:checked").value;
  return choice === "0" ? 0 : Number($("tau").value) / 1000;
}

const api = connect("bench", {
  hello(m) {
    plant = m.plant;
    $("plant").textContent = `${m.plant.url} · ${m.plant.name} · ±${m.plant.voltage_limit_v} V · ${1 / m.plant.tick_s} Hz`;
    showModel(m.model); showDesign(m.design); showTable(m.table); showTableBode(m.table, m.table_bode);
    status(m.role === "driver" ? "streaming; this tab drives the plant" : "streaming; read-only");
  },
  frame(m) {
    // The arrival replay and the broadcast may overlap: a sample is kept once, in order.
    const after = data.t.length ? data.t[data.t.length - 1] : -Infinity;
    const from = lowerBound(m.t, after + 1e-12);
    for (const k of Object.keys(data)) for (let i = from; i < m[k].length; i++) data[k].push(m[k][i]);
    if (data.t.length > KEEP * 1.5) for (const k of Object.keys(data)) data[k].splice(0, data[k].length - KEEP);
    if (m.trigger_s !== null) triggerS = m.trigger_s;
    window.studio.stats.samples += m.t.length;
    window.studio.lastSample = m.sample[m.sample.length - 1];
    window.studio.lastU = m.u[m.u.length - 1];
    dirty = true;
  },
  started(m) {
    // A new run: the cursors and the readouts of the last one go.
    capture = null; cursors = [null, null]; levels = [null, null];
    window.studio.cursors = cursors.slice(); window.studio.levels = levels.slice();
    for (const id of ["cur-a", "cur-b", "dt", "dy", "t63", "lvl-1", "lvl-2", "dlvl"]) $(id).textContent = "–";
    status(`${m.kind} running (${fmt(m.duration_s, 3)} s)…`);
  },
  stopped() { status("stopped: 0 V"); },
  done(m) { status(`${m.kind} ${m.complete ? "finished" : "cut short"}; log ${m.log}`); },
  step_capture(m) {
    capture = m;
    $("t63").textContent = `t = ${fmt(m.t63_s - m.step_s, 4)} s after the step (1/a), y = ${fmt(m.level63_rad_s, 4)} rad/s; fit k0 = ${fmt(m.fit.k0)}, a = ${fmt(m.fit.a)} (${fmt(m.fit.fit_percent, 3)} %)`;
    dirty = true;
  },
  table(m) { showTable(m.rows); showTableBode(m.rows, m.bode); },
  model(m) {
    showModel(m.model); $("gate").textContent = ""; // the gate's verdict was on the old model
    status(`model identified from the ${m.source}; y_sim follows it`);
  },
  y_sim(m) {
    // The new model's y_sim over what the scope holds: the capture against its own fit.
    let j = lowerBound(data.t, m.t[0]);
    for (let k = 0; k < m.t.length && j < data.t.length; k++) {
      if (data.t[j] !== m.t[k]) j = lowerBound(data.t, m.t[k]);
      if (data.t[j] === m.t[k]) data.y_sim[j++] = m.y_sim[k];
    }
    window.studio.ySimRedrawn = (window.studio.ySimRedrawn || 0) + 1;
    dirty = true;
  },
  design(m) { showDesign(m.design); $("gate").textContent = ""; status("design received from the designer"); },
  model_run(m) {
    modelPlot.setData([m.t, m.y, m.r, m.u]);
    showMetrics($("run-metrics"), m.metrics);
    $("gate").replaceChildren(`model with ${fmt(1000 * m.delay_s)} ms delay: `, span(m.stable
      ? "stable — the delay may go into the real loop" : "UNSTABLE — the delay stays out of the real loop",
    m.stable ? "pass" : "fail"));
  },
  error(m) { if (m.request === "loop") $("gate").replaceChildren(span(m.text, "fail")); },
});
window.studio.api = api;

function freqFromSlider() { $("freq-num").value = fmt(10 ** Number($("freq").value), 4); }
$("freq").addEventListener("input", freqFromSlider);
$("freq-num").addEventListener("change", () => { $("freq").value = Math.log10(Number($("freq-num").value)); });
$("run").addEventListener("click", () => {
  const kind = document.querySelector("input[name=kind]:checked").value;
  capture = kind === "step" ? null : capture;
  api.send({ type: "experiment", kind, amplitude_v: Number($("amplitude").value), offset_v: Number($("offset").value),
    frequency_rad_s: Number($("freq-num").value), duration_s: Number($("duration").value) });
});
document.querySelectorAll("input[name=kind]").forEach((el) => el.addEventListener("change", () => {
  const kind = document.querySelector("input[name=kind]:checked").value;
  if (kind !== "step" && Number($("offset").value) === 0) { $("offset").value = 2.5; $("amplitude").value = 1.5; }
}));
$("stop").addEventListener("click", () => api.send({ type: "stop" }));
$("pause").addEventListener("click", () => { paused = !paused; $("pause").textContent = paused ? "Resume" : "Pause"; dirty = true; });
$("show-usim").addEventListener("change", () => scope.setSeries(5, { show: $("show-usim").checked }));
$("identify-step").addEventListener("click", () => api.send({ type: "identify", source: "step" }));
$("identify-table").addEventListener("click", () => api.send({ type: "identify", source: "table" }));
$("clear-table").addEventListener("click", () => api.send({ type: "clear_table" }));
$("model-run-btn").addEventListener("click", () => api.send({ type: "model_run", delay_s: delayS(), reference_rad_s: Number($("reference").value) }));
$("loop").addEventListener("click", () => { $("gate").textContent = ""; api.send({ type: "loop", delay_s: delayS(), reference_rad_s: Number($("reference").value) }); });
$("export").addEventListener("click", async () => {
  const [t0, t1] = shown;
  // A POST with the XSRF token: the export writes a file, so it is a state-changing request.
  const response = await fetch(`/export.csv?t0=${t0}&t1=${t1}`, { method: "POST", headers: { "X-XSRFToken": XSRF } });
  const text = await response.text();
  if (!response.ok) { status(text, true); return; }
  window.studio.lastExport = { t0, t1, text };
  const link = document.createElement("a");
  link.href = URL.createObjectURL(new Blob([text], { type: "text/csv" }));
  link.download = (response.headers.get("Content-Disposition") || "").split('"')[1] || "scope.csv";
  link.click();
  status(`exported ${text.split("\n").length - 2} samples (${fmt(t1 - t0)} s)`);
});
// The scope's measurement tools, as a Simulink scope's: two time cursors (A, B: y at
// each, Δt, Δy, the time from the trigger) and two level cursors (1, 2: Δy between
// them). A click sets one (shift: the second), a drag moves the one grabbed.
const GRAB_PX = 6;
function showCursors() {
  window.studio.cursors = cursors.slice();
  window.studio.levels = levels.slice();
  const val = (c) => data.y[Math.min(lowerBound(data.t, c), data.t.length - 1)];
  // As a scope measures: the time from the trigger (the step), when there is one on screen.
  const fromTrigger = (c) => (triggerS !== null && $("trigger").checked
    ? ` (t − trigger ${signed(1000 * (c - triggerS), 4)} ms)` : "");
  const read = (c) => (c === null ? "–" : `${fmt(c)} s${fromTrigger(c)}, ${fmt(val(c))} rad/s`);
  setText($("cur-a"), read(cursors[0]));
  setText($("cur-b"), read(cursors[1]));
  const both = cursors[0] !== null && cursors[1] !== null;
  setText($("dt"), both ? fmt(cursors[1] - cursors[0]) : "–");
  setText($("dy"), both ? signed(val(cursors[1]) - val(cursors[0])) : "–");
  setText($("lvl-1"), levels[0] === null ? "–" : signed(levels[0]));
  setText($("lvl-2"), levels[1] === null ? "–" : signed(levels[1]));
  setText($("dlvl"), levels[0] !== null && levels[1] !== null ? signed(levels[1] - levels[0]) : "–");
  dirty = true;
}
// Where the pointer is, as a cursor's value: a time snapped to a sample, or a level.
const cursorTime = (px) => data.t[Math.min(lowerBound(data.t, scope.posToVal(px, "x")), data.t.length - 1)];
const cursorLevel = (py) => scope.posToVal(py, "y");
function grabbed(e) {  // the cursor line under the pointer, if any
  for (let i = 0; i < 2; i++) {
    if (cursors[i] !== null && Math.abs(scope.valToPos(cursors[i], "x") - e.offsetX) <= GRAB_PX) return ["time", i];
    if (levels[i] !== null && Math.abs(scope.valToPos(levels[i], "y") - e.offsetY) <= GRAB_PX) return ["level", i];
  }
  return null;
}
let dragging = null;
scope.over.addEventListener("mousedown", (e) => {
  const hit = grabbed(e);
  dragging = hit && { kind: hit[0], i: hit[1], moved: false };
});
scope.over.addEventListener("mousemove", (e) => {
  if (!dragging || !(e.buttons & 1) || !data.t.length) return;
  dragging.moved = true;
  if (dragging.kind === "time") cursors[dragging.i] = cursorTime(e.offsetX);
  else levels[dragging.i] = cursorLevel(e.offsetY);
  showCursors();
});
scope.over.addEventListener("click", (e) => {
  const wasDrag = dragging && dragging.moved;
  dragging = null;
  if (wasDrag || !data.t.length) return;  // a drag ended: no new cursor
  const i = e.shiftKey ? 1 : 0;
  if ($("cursor-kind").value === "level") levels[i] = cursorLevel(e.offsetY);
  else cursors[i] = cursorTime(e.offsetX);
  showCursors();
});
