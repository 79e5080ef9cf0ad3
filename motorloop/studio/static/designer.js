// The designer page: sliders and typed values in, the engine's figures out.
"use strict";

navLinks();
$("save").href = "/design.json";
let requestId = 0;
let frozenY = null;
let view = null;

function markers(u, key) {
  // Vertical lines at the gain crossover (PM) and the phase crossover (GM); on the phase
  // plot, the PM itself: a bar from the -180° line (the one below the curve) up to it.
  if (!view) return;
  const m = view.margins, g = u.ctx, dpr = devicePixelRatio;
  const lines = [[m.gain_crossover_rad_s, `PM ${signed(m.phase_margin_deg, 3)}°`, "#067647", 16],
    [m.phase_crossover_rad_s, `GM ${signed(m.gain_margin_db, 3)} dB`, "#b42318", 32]];
  g.save();
  g.font = `${12 * dpr}px system-ui`;
  for (const [w, label, color, dy] of lines) {  // dy: the labels on two lines, never overlapping
    if (w === null || w === undefined) continue;
    const x = u.valToPos(w, "x", true);
    g.strokeStyle = g.fillStyle = color; g.lineWidth = 1.5; g.setLineDash([5, 4]);
    g.beginPath(); g.moveTo(x, u.bbox.top); g.lineTo(x, u.bbox.top + u.bbox.height); g.stroke();
    if (key === "mag") g.fillText(label, x + 6, u.bbox.top + dy * dpr);
  }
  specLabels(u, key);
  const zm = key === "mag" ? zeroMarker() : null;
  if (zm) {  // the PI's zero: a handle on the curve at w = z
    const x = u.valToPos(zm.w, "x", true), y = u.valToPos(zm.db, "y", true);
    g.setLineDash([]); g.strokeStyle = g.fillStyle = "#1d2433"; g.lineWidth = 2 * dpr;
    g.beginPath(); g.arc(x, y, 6 * dpr, 0, 2 * Math.PI); g.stroke();
    g.fillText("z", x + 8 * dpr, y - 8 * dpr);
  }
  const pm = pmMarker();
  if (key === "phase" && pm) {
    const x = u.valToPos(pm.w, "x", true), y0 = u.valToPos(pm.from, "y", true), y1 = u.valToPos(pm.to, "y", true);
    g.setLineDash([]); g.strokeStyle = g.fillStyle = "#067647"; g.lineWidth = 4 * dpr;
    g.beginPath(); g.moveTo(x, y0); g.lineTo(x, y1); g.stroke();
    g.fillText(`PM ${signed(m.phase_margin_deg, 3)}°`, x + 8 * dpr, (y0 + y1) / 2);
  }
  g.restore();
}

// The specs' regions, as sisotool draws its design requirements: on the magnitude plot
// the HF barrier (|KG| above it beyond hf_factor a is forbidden, hatched red) and the GM
// bound (at the phase crossover |KG| must lie below -GM: the band up to 0 dB is
// forbidden); on the phase plot the PM bound (at the gain crossover the phase must lie
// above the -180° line plus PM: the band between is forbidden). Their lines are series
// of the plots; their labels are drawn here.
function specLabels(u, key) {
  const s = view.specs, g = u.ctx, dpr = devicePixelRatio;
  const left = u.bbox.left + 6 * dpr;
  g.save();
  g.setLineDash([]);
  g.font = `${11 * dpr}px system-ui`;
  g.textAlign = "left"; g.textBaseline = "alphabetic";  // uPlot leaves its own behind
  if (key === "mag") {
    g.fillStyle = "#b42318";
    g.fillText(`GM ≥ ${signed(s.gm_db, 3)} dB: |KG| below ${signed(-s.gm_db, 3)} dB at the phase crossover`,
      left, u.valToPos(-s.gm_db, "y", true) + 13 * dpr);
    const x = u.valToPos(view.bode.barrier_rad_s, "x", true);
    g.fillText(`barrier: |KG| ≤ ${signed(s.hf_gain_db, 3)} dB beyond ${fmt(s.hf_factor, 3)}a`,
      x + 4 * dpr, u.valToPos(s.hf_gain_db, "y", true) - 5 * dpr);
  }
  const bound = pmBound();
  if (key === "phase" && bound !== null) {
    g.fillStyle = "#067647";
    g.fillText(`PM ≥ ${signed(s.pm_deg, 3)}°: phase above ${signed(bound, 4)}° at the gain crossover`,
      left, u.valToPos(bound, "y", true) + 13 * dpr);  // inside the band, below the curve
  }
  g.restore();
}

// The PM bound: the -180° line the PM is measured from (pmMarker's) plus the spec's PM.
function pmBound() {
  if (!view) return null;
  const pm = pmMarker();
  return (pm ? pm.line : -180) + view.specs.pm_deg;
}

// The PM on the phase plot: at the gain crossover, from the curve down to the nearest
// -180° - k 360° line below it (the phase is unwrapped, so it may be far below -180°).
function pmMarker() {
  const m = view && view.margins, b = view && view.bode;
  if (!m || m.gain_crossover_rad_s === null || m.phase_margin_deg === null) return null;
  const i = b.w.findIndex((w) => w >= m.gain_crossover_rad_s);
  if (i < 0 || b.phase_deg[i] === null) return null;
  const at = b.phase_deg[i];
  const line = -180 - 360 * Math.ceil((-180 - at) / 360 - 1e-9);
  return { w: m.gain_crossover_rad_s, from: Math.min(line, at), to: Math.max(line, at), line };
}

// The phase axis shows the crossover region: from a decade below the gain crossover to a
// octave above it, and always the -180° line of the PM; the far tail of a delay is off-axis.
function phaseRange(u, lo, hi) {
  if (!view) return [lo, hi];
  const b = view.bode, m = view.margins, wc = m.gain_crossover_rad_s;
  const pm = pmMarker();
  let a = pm ? pm.line : -180, z = pm ? pm.to : -90;
  for (let i = 0; i < b.w.length; i++) {
    const p = b.phase_deg[i];
    if (p === null) continue;
    if (wc === null || (b.w[i] >= wc / 10 && b.w[i] <= wc * 2)) { a = Math.min(a, p); z = Math.max(z, p); }
  }
  const bound = pmBound();  // the PM bound stays in view, met or not
  if (bound !== null) { a = Math.min(a, bound); z = Math.max(z, bound); }
  return [45 * Math.floor((a - 10) / 45), 45 * Math.ceil((z + 10) / 45)];
}

// The x axes: whole decades, or the wheel's zoom while there is one (zoomable).
const logX = { x: { time: false, distr: 3, log: 10,
  range: (u, lo, hi) => u._zoom || uPlot.rangeLog(lo, hi, 10, true) } };
// The data tip: hovering either Bode plot reads ω, |L| and arg L at the pointer's
// frequency (the two cursors move together), in a box beside the pointer of the plot
// hovered (fixed: it never moves the page).
function dataTip(u) {
  const i = u.cursor.idx, b = view && view.bode, el = $("datatip");
  const on = b && i !== null && i !== undefined && u.cursor.left >= 0;
  const tip = on ? { w: b.w[i], mag_db: b.mag_db[i], phase_deg: b.phase_deg[i] } : null;
  if (u.over.matches(":hover") || !tip) {  // the plot under the pointer places it
    window.studio.tip = tip;
    if (el.hidden !== !tip) el.hidden = !tip;
    if (!tip) return;
    setText(el, `ω = ${fmt(tip.w, 4)} rad/s\n|L| = ${signed(tip.mag_db, 4)} dB\narg L = ${signed(tip.phase_deg, 4)}°`);
    const box = u.over.getBoundingClientRect(), right = u.cursor.left > box.width - 170;
    el.style.left = `${box.left + u.cursor.left + (right ? -160 : 14)}px`;
    el.style.top = `${box.top + u.cursor.top + 14}px`;
  }
}
const bodeCursor = { sync: { key: "bode" } };
const magPlot = chart($("bode-mag"), {
  height: 230, cursor: { ...bodeCursor, drag: { x: false, y: false } },
  // While a drag is on, the dB axis holds still, so the pointer means the same dB throughout.
  scales: { ...logX, y: { range: (u, lo, hi) => frozenY || uPlot.rangeNum(lo, hi, 0.1, true) } },
  series: [{ label: "ω (rad/s)" }, { label: "|KG| dB", stroke: "#1f5eff", width: 2 },
    { label: "barrier", stroke: "#b42318", width: 3, fill: "rgba(180,35,24,0.12)", fillTo: 1e9 },
    { label: "0 dB", stroke: "#98a2b3", dash: [4, 4] },
    { label: "pinned |KG| dB", stroke: "#7a5af8", width: 1.5, dash: [8, 4] },
    { label: "GM bound", stroke: "#b42318", width: 1, dash: [2, 3], fill: "rgba(180,35,24,0.06)", fillTo: 0 }],
  hooks: { draw: [(u) => markers(u, "mag")], setCursor: [dataTip] },
}, [[1, 10], [0, 0], [null, null], [0, 0], [null, null], [null, null]]);
const phasePlot = chart($("bode-phase"), {
  height: 190, scales: { ...logX, y: { range: phaseRange } }, cursor: { ...bodeCursor, drag: { x: false, y: false } },
  axes: [{}, { values: (u, splits) => splits.map((v) => `${signed(v, 4)}°`), size: 56 }],
  series: [{ label: "ω (rad/s)" }, { label: "arg KG (deg)", stroke: "#1f5eff", width: 2 },
    { label: "−180°", stroke: "#98a2b3", dash: [4, 4] },
    { label: "PM bound", stroke: "#067647", width: 1, dash: [2, 3], fill: "rgba(6,118,71,0.08)",
      fillTo: () => { const pm = pmMarker(); return pm ? pm.line : -180; } }],
  hooks: { draw: [(u) => markers(u, "phase")], setCursor: [dataTip] },
}, [[1, 10], [0, 0], [-180, -180], [null, null]]);
// The step's characteristics, as sisotool marks them (the server's step.marks): on
// r -> y the peak (overshoot), the 10 % and 90 % crossings (rise time) and the settling
// time with its band; on r -> u the peak of u.
function stepMarks(u, key) {
  const mk = view && view.step.marks, mt = view && view.step.metrics;
  if (!mk) return;
  const g = u.ctx, dpr = devicePixelRatio, top = u.bbox.top, bottom = top + u.bbox.height;
  // A label's row: from the top (row > 0) while the curve is low, from the bottom (row < 0)
  // once it has risen, so no label sits on the curve or the band.
  const vline = (t, color, label, row) => {
    if (t === null || t < u.scales.x.min || t > u.scales.x.max) return;
    const x = u.valToPos(t, "x", true);
    g.strokeStyle = g.fillStyle = color; g.setLineDash([4, 3]); g.lineWidth = 1.2 * dpr;
    g.beginPath(); g.moveTo(x, top); g.lineTo(x, bottom); g.stroke();
    g.fillText(label, x + 4 * dpr, row > 0 ? top + (row + 1) * 13 * dpr : bottom + (row + 0.5) * 13 * dpr);
  };
  const dot = (t, v, color, label) => {
    if (t === null || v === null || t < u.scales.x.min || t > u.scales.x.max) return;
    const x = u.valToPos(t, "x", true), y = u.valToPos(v, "y", true);
    g.setLineDash([]); g.fillStyle = color;
    g.beginPath(); g.arc(x, y, 4 * dpr, 0, 2 * Math.PI); g.fill();
    g.fillText(label, x + 6 * dpr, y - 6 * dpr);
  };
  g.save();
  g.font = `${11 * dpr}px system-ui`; g.textAlign = "left"; g.textBaseline = "alphabetic";
  if (key === "y") {
    vline(mk.t10_s, "#667085", "10 %", 1);
    vline(mk.t90_s, "#667085", `90 % (rise ${signed(1e3 * mt.rise_time_s, 3)} ms)`, -2);
    vline(mk.settling_time_s, "#067647", `settled (2 %) ${signed(1e3 * mk.settling_time_s, 3)} ms`, -1);
    dot(mk.peak_time_s, mk.peak_y, "#b42318", `peak: overshoot ${signed(mt.overshoot_percent, 3)} %`);
  } else {
    dot(mk.u_peak_time_s, mk.u_peak_v, "#b42318", `u peak ${signed(mk.u_peak_v, 4)} V`);
  }
  g.restore();
}
// r -> y and r -> u: one time axis (the cursor and the wheel's zoom move both).
const stepX = () => ({ x: { time: false, range: (u, lo, hi) => u._zoom || [lo, hi] } });  // one each: uPlot keeps state in it
const stepCursor = { sync: { key: "step" } };
// A drag's zoom on either moves the other's time axis too (the wheel's zooms both: zoomable).
let linking = false;
function linkX(u, key) {
  if (key !== "x" || linking || !window.studio.plots) return;
  const { stepPlot: a, stepUPlot: b } = window.studio.plots, other = u === a ? b : a;
  if (other.scales.x.min === u.scales.x.min && other.scales.x.max === u.scales.x.max) return;
  linking = true;
  other.setScale("x", { min: u.scales.x.min, max: u.scales.x.max });
  linking = false;
}
const stepPlot = chart($("step"), {
  height: 190, scales: stepX(), cursor: { ...stepCursor }, axes: [{}, { label: "y (rad/s)", size: 56 }],
  series: [{ label: "t (s)" }, { label: "y", stroke: "#1f5eff", width: 2 },
    { label: "r", stroke: "#98a2b3", dash: [4, 4] },
    { label: "band −2 %", stroke: "#067647", width: 1, dash: [2, 3] },
    { label: "band +2 %", stroke: "#067647", width: 1, dash: [2, 3] }],
  hooks: { draw: [(u) => stepMarks(u, "y")], setScale: [linkX] },
}, [[0, 1], [0, 0], [0, 0], [null, null], [null, null]]);
const stepUPlot = chart($("step-u"), {
  height: 150, legend: { show: false }, scales: stepX(), cursor: { ...stepCursor },
  axes: [{ label: "t (s)" }, { label: "u (V)", size: 56 }],
  series: [{ label: "t (s)" }, { label: "u", stroke: "#f79009", width: 2 }],
  hooks: { draw: [(u) => stepMarks(u, "u")], setScale: [linkX] },
}, [[0, 1], [0, 0]]);
window.studio.plots = { magPlot, phasePlot, stepPlot, stepUPlot };
zoomable([magPlot, phasePlot]);
zoomable([stepPlot, stepUPlot]);

// sisotool's handles. On the magnitude plot, the PI's zero (the ring on the curve at
// w = z): dragged along the frequency axis, z follows the pointer; anywhere else, the
// curve: dragged up or down, k1 scales it by the dB dragged (z held). On the root locus,
// a closed-loop pole of the design (a red dot): dragged along the locus, k1 is the gain
// of the locus point nearest the pointer. The new knobs go to the engine as a slider's;
// the plots come back from it. While a drag is on, the axes hold still.
const HIT_PX = 10;
const DESIGN_K1 = [1e-4, 1e4], DESIGN_Z = [1e-3, 1e5];  // requests.py's ranges
const clamp = (v, [lo, hi]) => Math.min(hi, Math.max(lo, v));
function zeroMarker() {  // the PI's zero on the curve: w = z and |KG(jz)| in dB (log-interpolated)
  if (!view || view.controller.kind === "PIDController") return null;
  const b = view.bode, z = view.controller.z, i = b.w.findIndex((w) => w >= z);
  if (i <= 0 || b.mag_db[i] === null || b.mag_db[i - 1] === null) return null;
  const t = Math.log(z / b.w[i - 1]) / Math.log(b.w[i] / b.w[i - 1]);
  return { w: z, db: b.mag_db[i - 1] + t * (b.mag_db[i] - b.mag_db[i - 1]) };
}
window.studio.handles = {
  zero() {  // CSS px in the plot's overlay
    const zm = zeroMarker();
    return zm && { x: magPlot.valToPos(zm.w, "x"), y: magPlot.valToPos(zm.db, "y") };
  },
  poles() {  // CSS px in the locus canvas
    const map = $("locus")._view;
    return view && map ? view.locus.poles_re.map((re, i) => [map.sx(re), map.sy(view.locus.poles_im[i])]) : [];
  },
};
let grab = null;
magPlot.over.addEventListener("mousedown", (e) => {
  if (!view) return;
  const zm = window.studio.handles.zero();
  const onZero = zm && Math.hypot(e.offsetX - zm.x, e.offsetY - zm.y) <= HIT_PX;
  frozenY = [magPlot.scales.y.min, magPlot.scales.y.max];
  grab = { mode: onZero ? "zero" : "gain", w: magPlot.posToVal(e.offsetX, "x"),
    db: magPlot.posToVal(e.offsetY, "y"), k1: Number($("k1-num").value), z: Number($("z-num").value) };
});
window.addEventListener("mouseup", () => {
  const dragged = window.studio.drag && (grab || locusGrab);
  if (grab || locusGrab) remember();
  grab = null; frozenY = null;
  if (locusGrab) { locusGrab = null; if (view) showView(view); }  // the locus' own limits again
  if (dragged) requestView();  // settled: the root locus' curve follows
});
magPlot.over.addEventListener("mousemove", (e) => {
  if (!grab || !(e.buttons & 1)) return;
  const w = magPlot.posToVal(e.offsetX, "x"), db = magPlot.posToVal(e.offsetY, "y");
  window.studio.drag = { mode: grab.mode, from: [grab.w, grab.db], to: [w, db], k1: grab.k1, z: grab.z };
  if (grab.mode === "zero") setController(grab.k1, clamp(w, DESIGN_Z));
  else setController(clamp(grab.k1 * 10 ** ((db - grab.db) / 20), DESIGN_K1), grab.z);
  requestView(true);
});

// The locus point nearest (px, py), CSS px: the gain there, log-interpolated along the
// segment between two successive gains of a root.
function locusGain(px, py) {
  const lc = view.locus, map = $("locus")._view;
  let best = { d: Infinity, k1: null };
  for (let j = 0; j < lc.re.length; j++) {
    for (let i = 0; i < lc.k1.length; i++) {
      if (lc.re[j][i] === null) continue;
      const ax = map.sx(lc.re[j][i]), ay = map.sy(lc.im[j][i]);
      const nx = i + 1 < lc.k1.length && lc.re[j][i + 1] !== null;
      const bx = nx ? map.sx(lc.re[j][i + 1]) : ax, by = nx ? map.sy(lc.im[j][i + 1]) : ay;
      const len2 = (bx - ax) ** 2 + (by - ay) ** 2;
      const t = len2 > 0 ? Math.min(1, Math.max(0, ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / len2)) : 0;
      const d = Math.hypot(px - ax - t * (bx - ax), py - ay - t * (by - ay));
      if (d < best.d) best = { d, k1: nx ? lc.k1[i] * (lc.k1[i + 1] / lc.k1[i]) ** t : lc.k1[i] };
    }
  }
  return best.k1;
}
let locusGrab = null;
$("locus").addEventListener("mousedown", (e) => {
  if (!view) return;
  const onPole = window.studio.handles.poles().some(([x, y]) => Math.hypot(e.offsetX - x, e.offsetY - y) <= HIT_PX);
  if (onPole) locusGrab = { limits: $("locus")._view.limits, z: Number($("z-num").value) };
});
$("locus").addEventListener("mousemove", (e) => {
  if (!locusGrab || !(e.buttons & 1)) return;
  const k1 = locusGain(e.offsetX, e.offsetY);
  if (k1 === null) return;
  window.studio.drag = { mode: "locus", k1 };
  setController(clamp(k1, DESIGN_K1), locusGrab.z);
  requestView(true);
});

// The design history: each design the student settled on (a slider let go, a number
// typed, a drag ended, a PI/PID switch, an Optimise, a file loaded); Undo goes back one.
// An entry is the whole controller (its kind, k1, z and a PID's kd, tf). The design
// shown is the last entry; a pinned design is compared with it.
const history = [];
let pinned = null;
function shownDesign() {
  const c = controllerFields();
  return { kind: c.kind, k1: Number($("k1-num").value), z: Number($("z-num").value), kd: c.kd, tf: c.tf };
}
function sameDesign(a, b) {
  return a.kind === b.kind && a.k1 === b.k1 && a.z === b.z && a.kd === b.kd && a.tf === b.tf;
}
function remember() {
  const d = shownDesign(), last = history[history.length - 1];
  if (!(d.k1 > 0 && d.z > 0 && d.kd >= 0 && d.tf >= 0) || (last && sameDesign(last, d))) return;
  history.push(d);
  showHistory();
}
function showHistory() {
  $("undo").disabled = history.length < 2;
  $("history").textContent = `history: ${history.length}`;
  window.studio.history = history.slice();
}
function undo() {
  if (history.length < 2) return;
  history.pop();
  const d = history[history.length - 1];
  setController(d.k1, d.z);
  setKind(d.kind, d.kd, d.tf);
  showHistory();
  requestView();
}
// A design in words: the PI's k1 and z, and a PID's kd and tf.
function designText(d) {
  const pi = `k1 = ${fmt(d.k1)}, z = ${fmt(d.z)}`;
  return d.kind === "pid" ? `PID ${pi}, kd = ${fmt(d.kd)}, tf = ${fmt(d.tf)}` : `PI ${pi}`;
}
function showCompare(message) {
  if (!pinned) { setText($("compare"), ""); return; }
  const m = message.margins, p = pinned.margins, os = message.step.metrics.overshoot_percent;
  setText($("compare"), `pinned ${designText(pinned.design)}: PM ${signed(p.phase_margin_deg, 3)}° → ${signed(m.phase_margin_deg, 3)}°, `
    + `GM ${signed(p.gain_margin_db, 3)} → ${signed(m.gain_margin_db, 3)} dB, ωc ${fmt(p.gain_crossover_rad_s, 3)} → ${fmt(m.gain_crossover_rad_s, 3)} rad/s, `
    + `overshoot ${fmt(pinned.overshoot, 3)} → ${fmt(os, 3)} %`);
}

function specs() {
  return {
    pm_deg: Number($("spec-pm").value), gm_db: Number($("spec-gm").value),
    hf_gain_db: Number($("spec-hf").value), hf_factor: Number($("spec-hff").value),
    delay_s: Number($("spec-delay").value), semantics: $("spec-sem").value,
  };
}

function setSpecs(s) {
  setField($("spec-pm"), s.pm_deg); setField($("spec-gm"), s.gm_db); setField($("spec-hf"), s.hf_gain_db);
  setField($("spec-hff"), s.hf_factor); setField($("spec-delay"), s.delay_s); setField($("spec-sem"), s.semantics);
}

function setController(k1, z) {
  // A field the student is typing in is never overwritten, nor its slider.
  if (setField($("k1-num"), fmt(k1, 6))) setField($("k1"), Math.log10(k1));
  if (setField($("z-num"), fmt(z, 6))) setField($("z"), Math.log10(z));
}

// PI or PID: a PID is the PI's kp = k1/z and ki = k1 with the derivative kd s/(tf s + 1).
function setKind(kind, kd, tf) {
  $("kind").value = kind;
  if (kd !== undefined && kind === "pid") { setField($("kd-num"), fmt(kd, 6)); setField($("tf-num"), fmt(tf, 6)); }
  const pid = kind === "pid";
  $("pid-knobs").hidden = !pid;
  $("optimise-note").hidden = !pid;
  $("controller-title").textContent = pid ? "Controller K(s) = k1/z + k1/s + kd·s/(tf·s+1)" : "Controller K(s) = (k1/s)(s+z)/z";
}
function controllerFields() {
  const pid = $("kind").value === "pid";
  return { kind: pid ? "pid" : "pi", kd: pid ? Number($("kd-num").value) : 0, tf: pid ? Number($("tf-num").value) : 0 };
}

// One view request in flight at a time: while the engine computes one, the latest input
// waits and goes when the answer comes (a fast drag never queues stale positions).
let inFlight = null;
// What the page lacks to show a design: the model, or k1 and z ("" when nothing).
// The studio starts with neither (the answer is not pre-loaded); the page says so
// instead of showing figures.
function missing() {
  const k1 = Number($("k1-num").value), z = Number($("z-num").value);
  const parts = [];
  if (!window.studio.model) parts.push("No model yet: run a step on the bench and press Identify, or enter k0 and a below (Use this model).");
  if (!(k1 > 0 && z > 0)) parts.push(`No design yet: set ${k1 > 0 ? "z" : z > 0 ? "k1" : "k1 and z"} (the sliders or the numbers), or press Optimise.`);
  return parts.join(" ");
}
function showMissing(text) {
  window.studio.missing = text;
  if ($("missing").hidden !== !text) $("missing").hidden = !text;
  setText($("missing"), text);
  if (!text) return;
  status(text, false);
  view = null;
  window.studio.view = null;
  for (const id of ["pm", "gm", "wc", "dm", "stable"]) setText($(id), "–");
  fillRows($("checks").tBodies[0], []);
  showMetrics($("metrics"), null);
  for (const plot of [magPlot, phasePlot, stepPlot, stepUPlot]) plot.setData(plot.data.map(() => []));
  for (const id of ["nyquist", "locus"]) xyPlot($(id), [], { limits: [-1, 1, -1, 1] });
}
function showModelEntry(model) {
  window.studio.model = model;
  if (!model) return;
  setField($("model-k0"), fmt(model.k0, 6)); setField($("model-a"), fmt(model.a, 6));
  setField($("model-delay"), fmt(model.delay_s, 6));
}

// live: a slider or a drag still moving; the server then leaves the root locus' curve
// as it was (the costliest figure), and sends it after the settled request at the end.
let liveInput = false;
function requestView(live = false) {
  const lacking = missing();
  showMissing(lacking);
  if (lacking) return;
  requestId += 1;
  window.studio.pending = requestId;
  liveInput = live;  // the latest input's, as the request that goes is the latest
  if (inFlight && performance.now() - inFlight.at < 2000) { inFlight.queued = true; return; }
  sendView();
}
function sendView() {
  inFlight = { id: requestId, at: performance.now(), queued: false, then: inFlight && inFlight.then };
  api.send({ type: "view", id: requestId, k1: Number($("k1-num").value), z: Number($("z-num").value), ...controllerFields(),
    specs: specs(), input: liveInput ? "live" : "settled" });
}
function answered(id) {  // the request in flight is answered (or refused): send the latest
  if (!inFlight || inFlight.id !== id) return;
  const again = inFlight.queued, next = inFlight.then;
  inFlight = null;
  if (next) next();
  if (again) sendView();
}
// After the view in flight, if any: an older view answered after the optimum would replace it.
function afterView(send) { if (inFlight) inFlight.then = send; else send(); }

const CIRCLE = [...Array(101).keys()].map((k) => (2 * Math.PI * k) / 100);
const UNIT_CIRCLE = { x: CIRCLE.map(Math.cos), y: CIRCLE.map(Math.sin), color: "#d0d5dd", width: 1 };

// The view's text first, then its plots: the canvases are drawn once the page's text
// has changed, so the browser lays the page out once per view.
function showView(message) {
  showMissing("");
  view = message;
  const c = message.controller;
  setText($("pid-gains"), c.kind === "PIDController"
    ? `kp = ${fmt(c.kp, 4)} V s/rad, ki = ${fmt(c.ki, 4)} V/rad (k1 = ki, z = ki/kp)` : "");
  window.studio.view = message;
  const m = message.margins;
  setText($("pm"), signed(m.phase_margin_deg, 4));
  setText($("gm"), signed(m.gain_margin_db, 4));
  setText($("wc"), fmt(m.gain_crossover_rad_s, 4));
  setText($("dm"), m.delay_margin_s === null ? "∞" : fmt(1e3 * m.delay_margin_s, 4));
  setText($("stable"), m.stable ? "yes" : "NO");
  showCompare(message);
  const s = message.step, lc = message.locus;
  const delayText = lc.delay_s > 0 ? `, the loop's ${fmt(1e3 * lc.delay_s, 3)} ms delay exact` : "";
  setText($("locus-title"), message.controller.kind === "PIDController"
    ? `Root locus in k1 = ki, kp : ki : kd and tf held (× open-loop poles, ○ zeros, ● design${delayText})`
    : `Root locus in k1, z held (× open-loop poles, ○ zero, ● design${delayText})`);
  fillRows($("checks").tBodies[0], message.checks.map((c) => [c.name, signed(c.required), signed(c.value),
    [c.passed ? "pass" : "FAIL", c.passed ? "pass" : "fail"]]));
  showMetrics($("metrics"), s.metrics);
  setText($("model"), `loop: k0 = ${fmt(message.plant.k0)} (rad/s)/V, a = ${fmt(message.plant.a)} rad/s, delay ${fmt(message.plant.delay_s)} s (the model's dead time + the implementation delay ${message.implementation}, as design and verify take it)`);
  status(message.passed ? "every spec holds" : "some specs fail (see the table)", false);
  const b = message.bode;
  const barrier = b.w.map((w) => (w >= b.barrier_rad_s ? b.barrier_db : null));
  // A pinned design is drawn beside this one while the model (so the frequencies) is the same.
  const same = pinned && pinned.w.length === b.w.length && pinned.w.every((w, i) => w === b.w[i]);
  const gmBound = -message.specs.gm_db, pmAt = pmBound();
  magPlot.setData([b.w, b.mag_db, barrier, b.w.map(() => 0), same ? pinned.mag_db : b.w.map(() => null),
    b.w.map(() => gmBound)]);
  phasePlot.setData([b.w, b.phase_deg, b.w.map(() => -180), b.w.map(() => pmAt)]);
  const mk = s.marks;
  stepPlot.setData([s.t, s.y, s.r, s.t.map(() => mk.band_lo), s.t.map(() => mk.band_hi)]);
  stepUPlot.setData([s.t, s.u]);
  for (const plot of [magPlot, phasePlot, stepPlot, stepUPlot]) keepZoom(plot);
  xyPlot($("nyquist"), [
    UNIT_CIRCLE,
    { x: message.nyquist.re, y: message.nyquist.im, color: "#1f5eff", width: 2 },
    { x: message.nyquist.re, y: message.nyquist.im.map((v) => (v === null ? null : -v)), color: "#84adff", width: 1 },
    { x: [-1], y: [0], color: "#b42318", points: "x" },
  ], { limits: [-2.5, 1.5, -2.2, 2.2], equal: true, xlabel: "Re L" });
  drawLocus(lc);
  window.studio.stats.views += 1;
}

// The root locus: its curve (the dots of every gain) from the last message that had one
// (a live view has none: the knob is still moving), the design's roots from this view.
let curve = null;
function drawLocus(lc) {
  if (lc.k1 !== null) curve = { k1: lc.k1, re: lc.re, im: lc.im };
  else Object.assign(lc, curve || { k1: [], re: [], im: [] });
  xyPlot($("locus"), [
    ...lc.re.map((re, i) => ({ x: re, y: lc.im[i], color: "#84adff", points: "dot", radius: 1.5 })),
    { x: lc.open_loop_poles, y: lc.open_loop_poles_im, color: "#1d2433", points: "x" },
    { x: lc.open_loop_zeros, y: lc.open_loop_zeros_im, color: "#1d2433", points: "dot", radius: 5, hollow: true },
    { x: lc.poles_re, y: lc.poles_im, color: "#b42318", points: "dot", radius: 5 },
  ], { xlabel: "Re s", limits: locusGrab ? locusGrab.limits : undefined });
}

const api = connect("designer", {
  hello(message) {
    $("plant").textContent = `${message.plant.url} · ±${message.plant.voltage_limit_v} V`;
    showModelEntry(message.model);
    if (message.design.k1 !== null) setController(message.design.k1, message.design.z);
    setKind(message.design.kind, message.design.kd, message.design.tf);
    setSpecs(message.design.specs);
    requestView();
  },
  view(message) {
    answered(message.id);
    // An answer to an older slider position must not pull the slider back.
    if (message.id === null || message.id === undefined || message.id === window.studio.pending) {
      setController(message.controller.k1, message.controller.z);
      setKind(message.controller.kind === "PIDController" ? "pid" : "pi", message.controller.kd, message.controller.tf);
    }
    showView(message);
    if (!history.length || window.studio.settled) { window.studio.settled = false; remember(); }
  },
  design() { if (window.studio.goBench) location.href = "/bench"; },
  optimised(message) {
    window.studio.optimised = message;
    window.studio.settled = message.feasible;  // its view, which follows, enters the history
    $("optimise").disabled = false;
    const c = message.controller;
    const gains = !c ? "" : c.kind === "PIDController"
      ? `PID kp = ${fmt(c.kp)}, ki = ${fmt(c.ki)}, kd = ${fmt(c.kd)}, tf = ${fmt(c.tf)}`
      : `PI k1 = ${fmt(c.k1)}, z = ${fmt(c.z)}`;
    $("optimised").replaceChildren(...(message.feasible
      ? [`optimum: ${gains}; binding: `, span(message.binding.join(", ") || "none", "big-inline"),
        ...(message.over_pi ? [document.createElement("br"), message.over_pi] : [])]
      : [span(message.conflicting.length ? "infeasible" : "not applied", "fail"),
        message.conflicting.length ? `: conflict ${message.conflicting.join(" + ")}. ${message.message}` : `: ${message.message}`]));
  },
  locus(message) {  // the curve of a settled view, when it is still the design shown
    if (!view || !sameDesign(view.controller, message.controller)) return;
    view.locus = { ...view.locus, k1: message.locus.k1, re: message.locus.re, im: message.locus.im };
    window.studio.view = view;
    drawLocus(view.locus);
    window.studio.stats.curves = (window.studio.stats.curves || 0) + 1;
  },
  model(message) { showModelEntry(message.model); requestView(); },
  error(message) {
    if (message.request === "view" && inFlight) answered(inFlight.id);
    if (message.request === "optimise") { $("optimise").disabled = false; $("optimised").textContent = ""; }
  },
});
window.studio.api = api;

for (const name of ["k1", "z"]) {
  $(name).addEventListener("input", () => { $(`${name}-num`).value = fmt(10 ** Number($(name).value), 6); requestView(true); });
  $(name).addEventListener("change", () => { requestView(); remember(); });  // the slider let go: settled
  $(`${name}-num`).addEventListener("change", () => { $(name).value = Math.log10(Number($(`${name}-num`).value)); requestView(); remember(); });
}
$("kind").addEventListener("change", () => { setKind($("kind").value); requestView(); remember(); });
for (const name of ["kd-num", "tf-num"]) $(name).addEventListener("change", () => { requestView(); remember(); });
$("undo").addEventListener("click", undo);
$("pin").addEventListener("click", () => {
  if (!view) return;
  const c = view.controller, pid = c.kind === "PIDController";
  const design = { kind: pid ? "pid" : "pi", k1: c.k1, z: c.z, kd: pid ? c.kd : 0, tf: pid ? c.tf : 0 };
  pinned = { design, k1: c.k1, z: c.z, w: view.bode.w, mag_db: view.bode.mag_db,
    margins: view.margins, overshoot: view.step.metrics.overshoot_percent };
  window.studio.pinned = pinned;
  showView(view);
});
// A new spec is a new question: the last Optimise's answer (red when infeasible) goes.
document.querySelectorAll("[id^=spec-]").forEach((el) => el.addEventListener("change", () => {
  $("optimised").textContent = ""; requestView();
}));
// Optimise runs on the server beside the views (a PID's takes seconds): the page stays
// live, and the button waits for the answer.
$("optimise").addEventListener("click", () => {
  $("optimise").disabled = true;
  $("optimised").textContent = "optimising…";
  const request = { type: "optimise", specs: specs(), objective: $("objective").value, kind: controllerFields().kind };
  afterView(() => api.send(request));
});
$("to-bench").addEventListener("click", () => { window.studio.goBench = true; api.send({ type: "to_bench" }); });
$("load-btn").addEventListener("click", () => $("load").click());
$("use-model").addEventListener("click", () => api.send({ type: "set_model",
  k0: Number($("model-k0").value), a: Number($("model-a").value), delay_s: Number($("model-delay").value) }));
$("load").addEventListener("change", async () => {
  const file = $("load").files[0];
  if (!file) return;
  try { window.studio.settled = true; api.send({ type: "load", document: JSON.parse(await file.text()) }); } catch (err) { status(`load: ${err}`, true); }
});
