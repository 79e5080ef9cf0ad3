// motorloop studio, shared by both pages: the websocket, the role banner, small helpers.
// The page computes nothing of its own: every number shown comes from the server.
"use strict";

// The token is in an HttpOnly cookie, never in a URL; what the page holds is the XSRF
// token its state-changing requests carry (the websocket's query, the export's header).
const XSRF = (document.querySelector('meta[name="motorloop-xsrf"]') || {}).content || "";
window.studio = { stats: { frames: 0, samples: 0, views: 0, messages: 0 }, last: {}, role: null };

function $(id) { return document.getElementById(id); }

function fmt(x, digits = 4) {
  if (x === null || x === undefined) return "∞";
  if (typeof x !== "number") return String(x);
  return Number(x.toPrecision(digits)).toString();
}

// A number as the page shows it, with a real minus sign (U+2212), as on a printed axis.
function signed(x, digits = 4) { return fmt(x, digits).replace(/^-/, "\u2212"); }

// Set a field from the server, unless the student is typing in it: focus wins.
function setField(el, value) {
  if (document.activeElement === el) return false;
  el.value = value;
  return true;
}

// Set an element's text only when it changes: an unchanged readout costs the page no
// style and layout pass.
function setText(el, text) {
  if (el.textContent !== text) el.textContent = text;
}

// Fill a table body with rows of cells, [text, className]: text only, never markup.
// Rows of text shaped as the ones shown are updated in place, cell by cell.
function fillRows(tbody, rows) {
  const same = rows.length === tbody.rows.length && rows.every((cells, i) =>
    cells.length === tbody.rows[i].cells.length && cells.every((c) => !(c instanceof Node)));
  if (same) {
    rows.forEach((cells, i) => cells.forEach((cell, j) => {
      const [text, cls] = Array.isArray(cell) ? cell : [cell, ""];
      const td = tbody.rows[i].cells[j];
      if (td.firstElementChild) { td.replaceChildren(); }
      setText(td, String(text));
      if (td.className !== (cls || "")) td.className = cls || "";
    }));
    return;
  }
  tbody.replaceChildren(...rows.map((cells) => {
    const tr = document.createElement("tr");
    for (const cell of cells) {
      const [text, cls] = Array.isArray(cell) ? cell : [cell, ""];
      const td = document.createElement("td");
      if (cell instanceof Node) td.append(cell); else { td.textContent = text; if (cls) td.className = cls; }
      tr.append(td);
    }
    return tr;
  }));
}

// A span of text with a class: server text stays text.
function span(text, cls = "") { const el = document.createElement("span"); el.textContent = text; el.className = cls; return el; }

// The step's characteristics (verify/metrics.py, computed by the server) as a table.
const METRICS = [["overshoot_percent", "overshoot", "%", 1], ["peak_time_s", "peak time", "ms", 1e3],
  ["rise_time_s", "rise time (10–90 %)", "ms", 1e3], ["settling_time_s", "settling time (2 %)", "ms", 1e3],
  ["u_peak", "u peak", "V", 1], ["u_energy", "u energy ∫u² dt", "V² s", 1]];
function showMetrics(table, metrics) {
  fillRows(table.tBodies[0], METRICS.map(([key, name, unit, scale]) => {
    const v = metrics ? metrics[key] : undefined;
    if (v === undefined) return [name, "–"];
    return [name, v === null ? "none (never reached)" : `${signed(v * scale, 4)} ${unit}`];
  }));
  if (table.dataset.shown !== (metrics ? "yes" : "")) table.dataset.shown = metrics ? "yes" : "";
}

function status(text, isError = false) {
  const el = $("status");
  setText(el, text);
  if (el.className !== (isError ? "error" : "")) el.className = isError ? "error" : "";
}

function connect(page, handlers) {
  const ws = new WebSocket(`ws://${location.host}/ws/${page}?xsrf=${encodeURIComponent(XSRF)}`);
  const api = {
    send(message) {
      if (ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(message));
    },
    ws,
  };
  ws.onmessage = (event) => {
    const message = JSON.parse(event.data);
    window.studio.stats.messages += 1;
    window.studio.last[message.type] = message;
    if (message.type === "hello" || message.type === "role") setRole(message);
    if (message.type === "error") status(message.request ? `${message.request}: ${message.text}` : message.text, true);
    const handler = handlers[message.type];
    if (handler) handler(message);
  };
  ws.onclose = () => {
    // Nothing on this page can act any more: every control says so.
    window.studio.connected = false;
    document.querySelectorAll("button, input, select").forEach((el) => { el.disabled = true; });
    status("disconnected from the studio server (the plant is at 0 V); reload the page to reconnect", true);
  };
  ws.onopen = () => { window.studio.connected = true; };
  window.studio.api = api;
  return api;
}

function setRole(message) {
  window.studio.role = message.role;
  const banner = $("banner");
  const readOnly = message.role === "observer";
  banner.replaceChildren(span(message.read_only_reason || ""));
  if (readOnly && window.studio.api) {  // a driver gone quiet can be taken over, once confirmed
    const take = document.createElement("button");
    take.id = "take-over";
    take.textContent = "Take over";
    take.addEventListener("click", () => {
      const sure = confirm("Take over the plant from the other tab? Its run, if any, ends at 0 V.");
      if (sure) window.studio.api.send({ type: "take_over" });
    });
    banner.append(" ", take);
  }
  banner.className = readOnly ? "on" : "";
  document.querySelectorAll("[data-drives]").forEach((el) => { el.disabled = readOnly; });
}

function navLinks() {
  document.querySelectorAll("a[data-page]").forEach((a) => {
    a.href = `/${a.dataset.page}`;
    if (location.pathname === `/${a.dataset.page}`) a.classList.add("here");
  });
}

// A minimal x-y plot on a canvas (Nyquist, root locus): it draws, it does not compute.
// It remembers what it drew and draws it again when the canvas is resized (or the
// pixel ratio changes), so the bitmap always matches the CSS size times devicePixelRatio.
// The CSS size is kept from the observer, so a redraw never forces a layout to read it.
const xyResize = new ResizeObserver((entries) => {
  for (const e of entries) {
    e.target._size = [e.target.clientWidth, e.target.clientHeight];  // laid out already
    if (e.target._xy) xyPlot(e.target, ...e.target._xy);
  }
});
window.addEventListener("resize", () => {  // a zoom changes devicePixelRatio, not the CSS size
  document.querySelectorAll("canvas").forEach((c) => { if (c._xy) xyPlot(c, ...c._xy); });
});
function xyPlot(canvas, series, opts = {}) {
  if (!canvas._xy) xyResize.observe(canvas);
  canvas._xy = [series, opts];
  const dpr = window.devicePixelRatio || 1;
  const [w, h] = canvas._size || [canvas.clientWidth, canvas.clientHeight];
  // A new bitmap only when its size changes (assigning the size reallocates it).
  if (canvas.width !== Math.round(w * dpr)) canvas.width = Math.round(w * dpr);
  if (canvas.height !== Math.round(h * dpr)) canvas.height = Math.round(h * dpr);
  const g = canvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  const limits = canvas._zoom || opts.limits;  // a wheel zoom holds until a double click
  let [x0, x1, y0, y1] = limits || [Infinity, -Infinity, Infinity, -Infinity];
  if (!limits) {
    for (const s of series) for (let i = 0; i < s.x.length; i++) {
      if (s.x[i] === null || s.y[i] === null) continue;
      x0 = Math.min(x0, s.x[i]); x1 = Math.max(x1, s.x[i]);
      y0 = Math.min(y0, s.y[i]); y1 = Math.max(y1, s.y[i]);
    }
    const padX = 0.08 * (x1 - x0 || 1), padY = 0.08 * (y1 - y0 || 1);
    x0 -= padX; x1 += padX; y0 -= padY; y1 += padY;
  }
  if (opts.equal && !canvas._zoom) { // same units per pixel on both axes: a circle stays a circle
    const per = Math.max((x1 - x0) / w, (y1 - y0) / h);
    const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    x0 = cx - (per * w) / 2; x1 = cx + (per * w) / 2; y0 = cy - (per * h) / 2; y1 = cy + (per * h) / 2;
  }
  const m = 34;
  const sx = (x) => m + ((x - x0) / (x1 - x0)) * (w - 2 * m);
  const sy = (y) => h - m - ((y - y0) / (y1 - y0)) * (h - 2 * m);
  // Where a value is drawn and what a pixel is (a handle's hit test, the wheel's zoom).
  canvas._view = { limits: [x0, x1, y0, y1], sx, sy,
    x: (px) => x0 + ((px - m) / (w - 2 * m)) * (x1 - x0), y: (py) => y0 + ((h - m - py) / (h - 2 * m)) * (y1 - y0) };
  if (!canvas._zoomable) {  // the wheel zooms around the pointer; a double click resets
    canvas._zoomable = true;
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      const v = canvas._view, f = e.deltaY < 0 ? 0.8 : 1.25, cx = v.x(e.offsetX), cy = v.y(e.offsetY);
      const [a, b, c, d] = v.limits;
      canvas._zoom = [cx - (cx - a) * f, cx + (b - cx) * f, cy - (cy - c) * f, cy + (d - cy) * f];
      xyPlot(canvas, ...canvas._xy);
    }, { passive: false });
    canvas.addEventListener("dblclick", () => { canvas._zoom = null; xyPlot(canvas, ...canvas._xy); });
  }
  g.strokeStyle = "#d0d5dd"; g.lineWidth = 1;
  g.beginPath(); g.moveTo(sx(x0), sy(0)); g.lineTo(sx(x1), sy(0));
  g.moveTo(sx(0), sy(y0)); g.lineTo(sx(0), sy(y1)); g.stroke();
  g.fillStyle = "#667085"; g.font = "11px system-ui";
  g.fillText(fmt(x0, 3), m, h - 8); g.fillText(fmt(x1, 3), w - m - 30, h - 8);
  g.fillText(fmt(y1, 3), 2, m); g.fillText(fmt(y0, 3), 2, h - m);
  if (opts.xlabel) g.fillText(opts.xlabel, w / 2 - 20, h - 8);
  for (const s of series) {
    g.strokeStyle = g.fillStyle = s.color || "#1f5eff";
    g.lineWidth = s.width || 1.5;
    if (s.points) {
      for (let i = 0; i < s.x.length; i++) {
        if (s.x[i] === null || s.y[i] === null) continue;
        if (s.points === "x") {
          const X = sx(s.x[i]), Y = sy(s.y[i]);
          g.beginPath(); g.moveTo(X - 5, Y - 5); g.lineTo(X + 5, Y + 5);
          g.moveTo(X - 5, Y + 5); g.lineTo(X + 5, Y - 5); g.stroke();
        } else {
          g.beginPath(); g.arc(sx(s.x[i]), sy(s.y[i]), s.radius || 2, 0, 2 * Math.PI);
          s.hollow ? g.stroke() : g.fill();
        }
      }
      continue;
    }
    g.beginPath();
    let pen = false;
    for (let i = 0; i < s.x.length; i++) {
      if (s.x[i] === null || s.y[i] === null) { pen = false; continue; }
      if (pen) g.lineTo(sx(s.x[i]), sy(s.y[i])); else g.moveTo(sx(s.x[i]), sy(s.y[i]));
      pen = true;
    }
    g.stroke();
    if (s.label) { g.fillText(s.label, sx(s.x[s.x.length - 1]) + 4, sy(s.y[s.y.length - 1])); }
  }
  canvas.dataset.drawn = String(Number(canvas.dataset.drawn || 0) + 1);
}

// uPlot turns a right-hand axis label to read top to bottom, upside down beside the left
// one: the chart draws those labels itself, reading bottom to top as on a printed plot.
function rightLabels(opts) {
  const labels = [];
  const axes = (opts.axes || []).map((a, i) => {
    if (a.side !== 1 || typeof a.label !== "string") return a;
    labels.push([i, a.label]);
    return { ...a, label: "" };  // "" keeps uPlot's room for the label, and draws nothing
  });
  const draw = (u) => {
    const g = u.ctx, dpr = devicePixelRatio;
    for (const [i, text] of labels) {
      const axis = u.axes[i];
      const x = (axis._pos + axis._size + (axis.labelSize || 30) / 2) * dpr;
      const y = u.bbox.top + u.bbox.height / 2;
      g.save();
      g.font = `bold ${12 * dpr}px system-ui`; g.fillStyle = "#1d2433";
      g.textAlign = "center"; g.textBaseline = "middle";
      g.translate(x, y); g.rotate(-Math.PI / 2); g.fillText(text, 0, 0);
      g.restore();
    }
  };
  const hooks = { ...(opts.hooks || {}) };
  hooks.draw = [...(hooks.draw || []), draw];
  return labels.length ? { ...opts, axes, hooks } : opts;
}

// A uPlot chart in a card, sized to it.
function chart(el, opts, data) {
  opts = rightLabels(opts);
  // A double click resets the zoom here (zoomable), not uPlot's own autoscale.
  const cursor = { ...(opts.cursor || {}), bind: { dblclick: () => null } };
  const plot = new uPlot({ width: el.clientWidth || 600, height: opts.height || 240, ...opts, cursor }, data, el);
  new ResizeObserver(() => plot.setSize({ width: el.clientWidth, height: opts.height || 240 })).observe(el);
  return plot;
}

// The wheel zooms the x axis of ``plots`` (linked: the Bode pair) around the pointer, in
// log10 for a log axis; a double click goes back to the whole curve. The zoom is kept
// across new data (keepZoom after setData).
function zoomable(plots) {
  for (const u of plots) {
    u.over.addEventListener("wheel", (e) => {
      e.preventDefault();
      const log = u.scales.x.distr === 3, f = e.deltaY < 0 ? 0.8 : 1.25;
      const to = (v) => (log ? Math.log10(v) : v), from = (v) => (log ? 10 ** v : v);
      const at = to(u.posToVal(e.offsetX, "x")), lo = to(u.scales.x.min), hi = to(u.scales.x.max);
      const range = [from(at - (at - lo) * f), from(at + (hi - at) * f)];
      for (const p of plots) { p._zoom = range; keepZoom(p); }
    }, { passive: false });
    u.over.addEventListener("dblclick", () => {
      for (const p of plots) { p._zoom = null; p.setData(p.data); }
    });
  }
}
function keepZoom(u) { if (u._zoom) u.setScale("x", { min: u._zoom[0], max: u._zoom[1] }); }
