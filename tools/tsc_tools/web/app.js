// tsc-web page: draws the snapshots tsc-web pushes over /ws. Field in SVG, metres, y up.
"use strict";
const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
const NS = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);
// STOP ALL times, performance.now() ms: the click event, tsc-web's reply that the TSC_ESTOP is
// on the bus, and the first snapshot with every robot in ESTOP.
const view = { state: null, connected: false, stopClickedAt: null, stopSentAt: null, allEstopAt: null };
window.tscView = view;  // for tests and the console

function colorOf(node, nodes) { return PALETTE[nodes.indexOf(node) % PALETTE.length]; }
function el(tag, attrs, parent) {
  const e = document.createElementNS(NS, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}
function fmt(v, d) { return v === null || v === undefined ? "-" : Number(v).toFixed(d); }

function banner(text, error) {
  const b = $("banner");
  b.textContent = text || "";
  b.style.display = text ? "block" : "none";
  b.className = error ? "error" : "";
}

function bounds(s) {
  const xs = [], ys = [];
  for (const c of s.clients) { xs.push(c[0]); ys.push(c[1]); }
  for (const r of s.robots) {
    xs.push(r.x - r.radius_m, r.x + r.radius_m); ys.push(r.y - r.radius_m, r.y + r.radius_m);
    for (const p of r.trail) { xs.push(p[0]); ys.push(p[1]); }
    for (const w of r.waypoints) { xs.push(w[0]); ys.push(w[1]); }
  }
  if (!xs.length) return [0, 0, 10, 10];
  let x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
  const pad = 0.05 * Math.max(x1 - x0, y1 - y0, 1);
  return [x0 - pad, y0 - pad, x1 + pad, y1 + pad];
}

function drawField(s) {
  const svg = $("field");
  const [x0, y0, x1, y1] = bounds(s);
  view.extent = view.extent && !s.bus.finished ? [Math.min(view.extent[0], x0), Math.min(view.extent[1], y0),
    Math.max(view.extent[2], x1), Math.max(view.extent[3], y1)] : [x0, y0, x1, y1];
  const [ex0, ey0, ex1, ey1] = view.extent;
  svg.setAttribute("viewBox", `${ex0} ${-ey1} ${ex1 - ex0} ${ey1 - ey0}`);
  svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
  svg.replaceChildren();
  const world = el("g", { transform: "scale(1,-1)", id: "world" }, svg);  // y up
  const unit = (ex1 - ex0) / 600;  // about one screen pixel
  const nodes = s.robots.map((r) => r.node);
  const clients = el("g", { id: "clients" }, world);
  for (const c of s.clients) {
    el("circle", { cx: c[0], cy: c[1], r: 3 * unit * Math.sqrt(c[2]),
                   fill: c[3] === null ? "#999" : colorOf(c[3], nodes), "fill-opacity": 0.75 }, clients);
  }
  for (const r of s.robots) {
    const color = colorOf(r.node, nodes);
    if (r.trail.length > 1)
      el("polyline", { points: r.trail.map((p) => p.join(",")).join(" "), fill: "none", stroke: color,
                       "stroke-width": 1.5 * unit, "stroke-opacity": 0.7 }, world);
    for (const w of r.waypoints) {
      const k = (w[2] ? 6 : 4) * unit;
      el("rect", { x: w[0] - k, y: w[1] - k, width: 2 * k, height: 2 * k, fill: w[2] ? color : "none",
                   stroke: color, "stroke-width": unit, class: "waypoint" }, world);
    }
    const g = el("g", { id: `robot-${r.node}`, class: "robot", "data-x": r.x, "data-y": r.y }, world);
    el("circle", { cx: r.x, cy: r.y, r: r.radius_m, fill: color, "fill-opacity": r.lost ? 0.2 : 0.45,
                   stroke: r.state === "ESTOP" ? "#c00" : color, "stroke-width": (r.state === "ESTOP" ? 4 : 2) * unit,
                   class: "footprint" }, g);
    el("line", { x1: r.x, y1: r.y, x2: r.x + r.radius_m * Math.cos(r.theta), y2: r.y + r.radius_m * Math.sin(r.theta),
                 stroke: "#000", "stroke-width": 2 * unit, class: "heading" }, g);
    const label = el("text", { x: r.x + r.radius_m, y: -(r.y + r.radius_m), transform: "scale(1,-1)",
                               "font-size": 13 * unit, fill: "#000" }, g);
    label.textContent = `${r.node} ${r.state}`;
  }
}

function drawHistory(s) {
  const svg = $("hplot");
  svg.replaceChildren();
  const h = s.history;
  if (h.length < 2) return;
  const t0 = h[0][0], t1 = h[h.length - 1][0];
  let lo = Math.min(...h.map((p) => p[1])), hi = Math.max(...h.map((p) => p[1]));
  if (hi - lo < 1e-9) { hi += 1; lo -= 1; }
  svg.setAttribute("viewBox", "0 0 600 120");
  svg.setAttribute("preserveAspectRatio", "none");
  const pts = h.map((p) => `${(600 * (p[0] - t0)) / Math.max(t1 - t0, 1e-9)},${114 - (96 * (p[1] - lo)) / (hi - lo)}`);
  el("polyline", { points: pts.join(" "), fill: "none", stroke: "#333", "stroke-width": 1.5 }, svg);
  const label = el("text", { x: 4, y: 12, "font-size": 11 }, svg);
  label.textContent = `H(t): ${lo.toFixed(1)} .. ${hi.toFixed(1)} s over ${(t1 - t0).toFixed(1)} s`;
}

function drawTable(s) {
  const body = $("robots").tBodies[0];
  body.replaceChildren();
  const nodes = s.robots.map((r) => r.node);
  const served = {};
  for (const c of s.clients) if (c[3] !== null) served[c[3]] = (served[c[3]] || 0) + 1;
  for (const r of s.robots) {
    const tr = body.insertRow();
    tr.id = `row-${r.node}`;
    const cells = [`<span class="swatch" style="background:${colorOf(r.node, nodes)}"></span>${r.node}`,
      r.lost ? `${r.state} (lost)` : r.state, fmt(r.speed_m_s, 3), r.epoch === null ? "-" : r.epoch,
      fmt(r.age_s, 2), fmt(r.x, 3), fmt(r.y, 3), served[r.node] || 0];
    cells.forEach((c, i) => { const td = tr.insertCell(); td.innerHTML = c; if (i === 1) td.className = "state"; });
  }
}

function drawEvents(s) {
  const list = $("events");
  list.replaceChildren();
  for (const e of s.events.slice().reverse()) {
    const li = document.createElement("li");
    li.className = e.kind;
    li.textContent = `${new Date(e.t * 1000).toISOString().slice(11, 23)} ${e.kind}: ${e.text}`;
    list.appendChild(li);
  }
}

function draw(s) {
  view.state = s;
  const live = s.mode === "live";
  $("source").textContent = live ? `live: ${s.bus.name || "no bus"}` : `replay${s.bus.finished ? " (finished)" : ""}`;
  $("clock").textContent = s.t ? new Date(s.t * 1000).toISOString().slice(11, 23) : "";
  $("stop-all").disabled = !live || !!s.bus.error;
  if (s.bus.error) banner(live ? `No bus: ${s.bus.error}. Retrying every 2 s.` : s.bus.error, true);
  else if (!s.robots.length) banner(live ? "Connected; no robot heard yet." : "Replay: no robot yet.", false);
  else if (!s.clients.length) banner("No --clients file: H and the assignment are not shown.", false);
  else banner("", false);
  $("H").textContent = s.coverage ? s.coverage.H_s.toFixed(3) : "-";
  $("mean").textContent = s.coverage ? s.coverage.mean_arrival_s.toFixed(4) : "-";
  $("load").textContent = fmt(s.load.percent, 2);
  $("fps").textContent = fmt(s.load.frames_s, 0);
  drawField(s); drawHistory(s); drawTable(s); drawEvents(s);
  if (view.stopClickedAt !== null && view.allEstopAt === null && s.robots.length &&
      s.robots.every((r) => r.state === "ESTOP")) {
    view.allEstopAt = performance.now();
    stopNote();
  }
}

function stopNote() {
  const ms = (t) => `${(t - view.stopClickedAt).toFixed(0)} ms`;
  const parts = [];
  if (view.stopSentAt !== null) parts.push(`STOP ALL on the bus ${ms(view.stopSentAt)} after the click`);
  if (view.allEstopAt !== null) parts.push(`every robot ESTOP here after ${ms(view.allEstopAt)}`);
  $("stop-note").textContent = parts.join("; ");
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  view.ws = ws;
  ws.onopen = () => { view.connected = true; };
  ws.onmessage = (m) => {
    const s = JSON.parse(m.data);
    if (s.reply) {
      if (!s.ok) banner(`STOP ALL not sent: ${s.error}`, true);
      else { view.stopSentAt = performance.now(); stopNote(); }
      return;
    }
    draw(s);
  };
  ws.onclose = () => {
    view.connected = false;
    banner("Lost the connection to tsc-web; reconnecting...", true);
    setTimeout(connect, 1000);
  };
}

$("stop-all").addEventListener("click", (e) => {
  view.stopClickedAt = e.timeStamp;  // when the browser took the click, on performance.now()'s clock
  view.stopSentAt = view.allEstopAt = null;
  $("stop-note").textContent = "";
  if (view.ws && view.ws.readyState === WebSocket.OPEN) view.ws.send(JSON.stringify({ cmd: "stop_all" }));
  else banner("STOP ALL not sent: no connection to tsc-web", true);
});
connect();
