// seaskin grip dashboard: one WebSocket of decimated updates, drawn per vehicle and finger.
// Current values are written as text into elements with data-field attributes (a test, or
// a screen reader, reads them there); plots and the heatmap are drawn from the same data.
"use strict";

const SEVERE = new Set(["overload", "slip", "saturated", "sensor_fault", "stale",
                        "depth_sensor_fault"]);
const COMPONENTS = ["fx", "fy", "fz", "tz"];
const COLOURS = { fx: "#ff6b6b", fy: "#51cf66", fz: "#4dabf7", tz: "#cc5de8" };
const VEHICLE_STALE_S = 3.0;

let display = { rate_hz: 30, stale_after_s: 1.0, window_s: 10 };
let skin = { taxels: [] };
const vehicles = new Map();  // name -> {el, fingers: Map, lastRx, health, depth}

function field(root, name) { return root.querySelector(`[data-field="${name}"]`); }
function setText(root, name, text) {
  const el = field(root, name);
  if (el && el.textContent !== text) el.textContent = text;
}
function flagsOf(d) { return d && Array.isArray(d.flags) ? d.flags.filter((f) => typeof f === "string") : []; }
function obj(x) { return x && typeof x === "object" && !Array.isArray(x) ? x : {}; }
function fmt(x, digits) { return typeof x === "number" && isFinite(x) ? x.toFixed(digits) : "–"; }
function nowS() { return performance.now() / 1000; }

// ---- vehicles and fingers -------------------------------------------------------------

function vehicle(name) {
  let v = vehicles.get(name);
  if (v) return v;
  const el = document.getElementById("vehicle-template").content.firstElementChild.cloneNode(true);
  el.dataset.vehicle = name;
  setText(el, "vehicle", name);
  const main = document.getElementById("vehicles");
  document.getElementById("waiting")?.remove();
  const after = [...main.children].find((c) => c.dataset.vehicle > name);
  main.insertBefore(el, after || null);
  v = { name, el, fingers: new Map(), lastRx: nowS(), health: null, depth: null };
  vehicles.set(name, v);
  main.dataset.count = String(vehicles.size);
  return v;
}

function finger(v, name) {
  let f = v.fingers.get(name);
  if (f) return f;
  const el = document.getElementById("finger-template").content.firstElementChild.cloneNode(true);
  el.dataset.vehicle = v.name;
  el.dataset.finger = name;
  setText(el, "finger", name);
  const box = v.el.querySelector(".fingers");
  const after = [...box.children].find((c) => c.dataset.finger > name);
  box.insertBefore(el, after || null);
  f = { name, vehicle: v.name, el, history: [], lastRx: null, wrench: null, status: null,
        grip: null, markers: [], slips: 0,
        lastAlarm: null, alarms: [], taxelScale: 0.001, heat: buildHeatmap(field(el, "heatmap")),
        dirty: true };
  el.querySelector('[data-action="tare"]').addEventListener("click", () => tare(f));
  v.fingers.set(name, f);
  return f;
}

// ---- messages -------------------------------------------------------------------------

function onItem(item) {
  const v = vehicle(item.vehicle);
  v.lastRx = nowS();
  const d = obj(item.data);
  if (typeof item.finger !== "string") {
    if (item.topic === "depth") { v.depth = d; renderVehicle(v); }
    else if (item.topic === "health") { v.health = d; renderVehicle(v); }
    else if (item.topic === "log") onLog(v, d);
    return;
  }
  const f = finger(v, item.finger);
  if (item.topic === "wrench") onWrench(f, d);
  else if (item.topic === "taxels") onTaxels(f, d);
  else if (item.topic === "status") { f.status = d; renderFinger(f); }
  else if (item.topic === "grip") onGrip(f, d);
}

// Grip events seen (slip onsets, drops, …) with the sample's bus time: the plots mark
// them with vertical lines; tests read them here. Newest last, bounded.
window.seaskinGripEvents = [];
const MARKER_COLOURS = { slip: "#ff3b30", incipient: "#ffb020", dropped: "#ff2d95",
                         restick: "#34c759", released: "#7d8b99" };

function onGrip(f, d) {
  f.grip = d;
  const ev = obj(d.event);
  if (typeof ev.kind === "string" && typeof d.t === "number") {
    f.markers.push({ t: d.t, kind: ev.kind, mode: typeof ev.mode === "string" ? ev.mode : "" });
    if (ev.kind === "slip") f.slips += 1;
    if (f.markers.length > 200) f.markers.splice(0, 50);
    window.seaskinGripEvents.push({ vehicle: f.vehicle, finger: f.name, kind: ev.kind,
                                    mode: ev.mode, sample_t: d.t, shown_at: Date.now() / 1000 });
    if (window.seaskinGripEvents.length > MAX_ONSETS) window.seaskinGripEvents.splice(0, 50);
    f.dirty = true;
  }
  renderFinger(f);
}

function renderGrip(f) {
  const el = f.el, g = f.grip;
  const state = g && typeof g.state === "string" ? g.state : "–";
  const grasp = field(el, "grasp");
  setText(el, "grasp", state);
  if (grasp) grasp.className = `grasp ${state}`;
  el.dataset.grasp = state;
  const m = g && typeof g.margin === "number" && isFinite(g.margin) ? Math.min(1, Math.max(0, g.margin)) : null;
  setText(el, "margin", m === null ? "–" : m.toFixed(2));
  const gauge = field(el, "margin_gauge");
  if (gauge) {
    gauge.querySelector(".fill").style.width = m === null ? "0" : `${(m * 100).toFixed(1)}%`;
    gauge.className = `gauge ${m === null ? "none" : m < 0.2 ? "critical" : m < 0.5 ? "low" : "ok"}`;
    gauge.dataset.value = m === null ? "" : m.toFixed(3);
    gauge.setAttribute("aria-valuenow", m === null ? "" : m.toFixed(3));
  }
  setText(el, "mu", fmt(g && g.mu, 2));
  setText(el, "slip", g && typeof g.slip === "string" ? g.slip : "–");
  setText(el, "slips", String(f.slips));
}

// Alarm onsets seen live (the finger's previous wrench did not have the flag), with the
// sample's bus time and when the page showed it: end-to-end alarm latency, for operators
// reviewing an incident and for tests. Newest last, bounded.
window.seaskinAlarmOnsets = [];
const MAX_ONSETS = 200;

function onWrench(f, d) {
  const before = f.wrench ? new Set(flagsOf(f.wrench)) : null;
  f.wrench = d;
  f.lastRx = nowS();
  // Plot against the sample's own time (evenly spaced even when published in bursts).
  const t = typeof d.t === "number" ? d.t : typeof d.t_pub === "number" ? d.t_pub : Date.now() / 1000;
  if (f.history.length && t < f.history[f.history.length - 1].t) f.history = [];  // clock reset
  f.history.push({ t, raw: obj(d.raw), filt: obj(d.filtered) });
  const cutoff = t - display.window_s;
  let drop = 0;
  while (drop < f.history.length && f.history[drop].t < cutoff) drop++;
  if (drop) f.history.splice(0, drop);
  f.dirty = true;
  renderFinger(f);
  if (before) {
    const shownAt = Date.now() / 1000;
    for (const flag of flagsOf(d)) {
      if (flag === "contact" || before.has(flag)) continue;
      window.seaskinAlarmOnsets.push({ vehicle: f.vehicle, finger: f.name, alarm: flag,
                                       sample_t: d.t, t_pub: d.t_pub, served_at: servedAt,
                                       shown_at: shownAt,
                                       shown_as: f.el.className,
                                       shown_text: field(f.el, "alarms").textContent });
    }
    if (window.seaskinAlarmOnsets.length > MAX_ONSETS) window.seaskinAlarmOnsets.splice(0, 50);
  }
}

function alarmsOf(f) {
  // The wrench's flags are the current ones; the 1 Hz status stands in before it.
  const set = new Set();
  const src = f.wrench || f.status;
  for (const flag of flagsOf(src)) if (flag !== "contact") set.add(flag);
  if (f.grip && f.grip.state === "slipping") set.add("slip");
  if (f.lastRx === null || nowS() - f.lastRx > display.stale_after_s) set.add("stale");
  return [...set].sort();
}

function renderFinger(f) {
  const el = f.el;
  const w = f.wrench;
  for (const c of COMPONENTS) {
    const digits = c === "tz" ? 4 : 2;
    setText(el, c, fmt(w && w.filtered && w.filtered[c], digits));
    setText(el, c + "_raw", fmt(w && w.raw && w.raw[c], digits));
  }
  const contact = !!(w && w.contact);
  setText(el, "contact", w ? (contact ? "contact" : "free") : "–");
  el.classList.toggle("in-contact", contact);
  const alarms = alarmsOf(f);
  const live = alarms.filter((a) => a !== "stale");
  if (live.length) f.lastAlarm = { text: live.join(", "), at: Date.now() };
  setText(el, "alarms", alarms.length ? alarms.join(", ") : "none");
  el.dataset.alarms = alarms.join(",");
  el.classList.toggle("alarm", alarms.some((a) => SEVERE.has(a)));
  el.classList.toggle("warn", alarms.length > 0);
  el.classList.toggle("stale", alarms.includes("stale"));
  renderGrip(f);
  if (f.status) setText(el, "baseline", String(f.status.baseline ?? "–"));
  // sample on the bus -> on this screen (both clocks are wall clocks; across machines
  // the difference includes their offset)
  if (w && typeof w.t === "number") setText(el, "delay", `${Math.round(Date.now() - w.t * 1000)} ms`);
  if (f.lastAlarm) {
    const ago = (Date.now() - f.lastAlarm.at) / 1000;
    setText(el, "last_alarm", ago < 0.5 ? `${f.lastAlarm.text} now` : `${f.lastAlarm.text} ${ago.toFixed(0)} s ago`);
  }
}

function kv(obj, unit, digits) {
  if (!obj || typeof obj !== "object") return "–";
  const parts = Object.entries(obj).filter(([, x]) => typeof x === "number")
    .map(([k, x]) => `${k} ${x.toFixed(digits)}${unit}`);
  return parts.length ? parts.join(" · ") : "–";
}

function uptime(s) {
  if (typeof s !== "number") return "–";
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), sec = Math.floor(s % 60);
  return `${h}:${String(m).padStart(2, "0")}:${String(sec).padStart(2, "0")}`;
}

function renderVehicle(v) {
  const el = v.el;
  const d = v.depth, h = v.health;
  if (d) {
    setText(el, "depth_m", fmt(d.depth_m, 2));
    setText(el, "pressure_kpa", fmt(typeof d.pressure_pa === "number" ? d.pressure_pa / 1000 : null, 1));
    setText(el, "temperature_c", fmt(d.temperature_c, 1));
  }
  if (h) {
    setText(el, "rates", kv(h.rates_hz, " Hz", 0));
    const c = obj(h.counters);
    setText(el, "dropped", `${c.dropped ?? "–"} dropped · ${c.bad_frames ?? 0} bad · ${c.duplicates ?? 0} dup`);
    const lat = obj(h.latency_ms);
    const quantiles = Object.fromEntries(["p50", "p99", "max"].filter((k) => k in lat).map((k) => [k, lat[k]]));
    setText(el, "latency", kv(Object.keys(quantiles).length ? quantiles : lat, " ms", 2));
    const m = obj(h.model);
    const str = (x) => (typeof x === "string" ? x : "");
    setText(el, "model", [str(m.name), (str(m.sha256) || str(m.hash)).slice(0, 12)].filter(Boolean).join(" ") || "–");
    setText(el, "uptime", uptime(h.uptime_s));
  }
  const alarms = new Set(h && Array.isArray(h.alarms) ? h.alarms.filter((a) => typeof a === "string") : []);
  if (d && d.sensor_fault) alarms.add("depth_sensor_fault");
  const stale = nowS() - v.lastRx > VEHICLE_STALE_S;
  if (stale) alarms.add("stale");
  el.classList.toggle("stale", stale);
  setText(el, "valarms", [...alarms].sort().join(", "));
}

// Foxglove Log levels: 1 debug, 2 info, 3 warning, 4 error, 5 fatal; show warnings up.
const LEVELS = { 3: "warning", 4: "error", 5: "fatal" };
function onLog(v, d) {
  const level = typeof d.level === "number" ? d.level : 0;
  if (level < 3) return;
  const when = new Date().toLocaleTimeString();
  setText(v.el, "log", `${when} ${LEVELS[level] || level}: ${d.message ?? ""}`);
}

// ---- heatmap --------------------------------------------------------------------------

const SVG = "http://www.w3.org/2000/svg";
function svgEl(tag, attrs) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, val] of Object.entries(attrs)) e.setAttribute(k, String(val));
  return e;
}

function buildHeatmap(svg) {
  // Skin frame: x across the finger, y towards the distal end; drawn with y up.
  svg.appendChild(svgEl("rect", { class: "pad", x: -13, y: -13, width: 26, height: 26, rx: 6 }));
  const cells = new Map();
  for (const t of skin.taxels) {
    const [x, y] = t.position_mm;
    const g = svgEl("g", { transform: `translate(${x} ${-y})`, "data-taxel": t.name });
    let shape;
    if (t.kind === "normal") {
      shape = svgEl("circle", { class: "taxel", r: 2.8 });
    } else {
      const angle = -Math.atan2(t.axis[1], t.axis[0]) * 180 / Math.PI;
      shape = svgEl("rect", { class: "taxel", x: -3.2, y: -1.4, width: 6.4, height: 2.8, rx: 0.8,
                              transform: `rotate(${angle})` });
    }
    const title = svgEl("title", {});
    title.textContent = t.name;
    shape.appendChild(title);
    const label = svgEl("text", {});
    label.textContent = t.name;
    g.append(shape, label);
    svg.appendChild(g);
    cells.set(t.name, { g, shape, title });
  }
  return cells;
}

function colour(x) {
  // Diverging: blue (negative) - dark (zero) - red (positive); x in [-1, 1].
  const a = Math.min(1, Math.abs(x));
  const base = [30, 40, 52];
  const hot = x >= 0 ? [255, 80, 50] : [60, 150, 255];
  const c = base.map((b, i) => Math.round(b + (hot[i] - b) * a));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

function onTaxels(f, d) {
  const arr = (x) => (Array.isArray(x) ? x : []);
  const names = arr(d.names), vals = arr(d.taxel_v), sat = arr(d.saturated);
  let peak = 0;
  for (const x of vals) if (typeof x === "number" && isFinite(x)) peak = Math.max(peak, Math.abs(x));
  f.taxelScale = Math.max(0.001, peak, f.taxelScale * 0.98);
  names.forEach((name, i) => {
    const cell = f.heat.get(name);
    if (!cell || typeof vals[i] !== "number" || !isFinite(vals[i])) return;
    cell.shape.style.fill = colour(vals[i] / f.taxelScale);
    cell.shape.classList.toggle("saturated", !!sat[i]);
    cell.g.dataset.value = vals[i].toFixed(5);
    cell.title.textContent = `${name}: ${(vals[i] * 1000).toFixed(2)} mV${sat[i] ? " SATURATED" : ""}`;
  });
}

// ---- plots ----------------------------------------------------------------------------

function drawPlot(canvas, history, comps, minSpan, unit, markers) {
  // Draw in CSS pixels at the screen's resolution (the canvas is as wide as its panel).
  const dpr = window.devicePixelRatio || 1;
  const W = canvas.clientWidth, H = canvas.clientHeight, L = 44, R = 6, T = 6, B = 14;
  if (canvas.width !== Math.round(W * dpr) || canvas.height !== Math.round(H * dpr)) {
    canvas.width = Math.round(W * dpr); canvas.height = Math.round(H * dpr);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, W, H);
  if (!history.length) return;
  const tEnd = history[history.length - 1].t, tStart = tEnd - display.window_s;
  let lo = Infinity, hi = -Infinity;
  for (const p of history) for (const c of comps) for (const src of [p.raw, p.filt]) {
    const x = src[c];
    if (typeof x === "number") { lo = Math.min(lo, x); hi = Math.max(hi, x); }
  }
  if (!isFinite(lo)) return;
  if (hi - lo < minSpan) { const m = (hi + lo) / 2; lo = m - minSpan / 2; hi = m + minSpan / 2; }
  const pad = (hi - lo) * 0.08; lo -= pad; hi += pad;
  const X = (t) => L + (W - L - R) * (t - tStart) / display.window_s;
  const Y = (x) => T + (H - T - B) * (hi - x) / (hi - lo);
  ctx.strokeStyle = "#2a3a4a"; ctx.lineWidth = 1;
  ctx.beginPath();
  if (lo < 0 && hi > 0) { ctx.moveTo(L, Y(0)); ctx.lineTo(W - R, Y(0)); }
  for (let s = 0; s <= display.window_s; s += 2) { ctx.moveTo(X(tStart + s), T); ctx.lineTo(X(tStart + s), H - B); }
  ctx.stroke();
  ctx.fillStyle = "#7d8b99"; ctx.font = "10px sans-serif";
  ctx.fillText(`${hi.toPrecision(3)}`, 2, T + 8);
  ctx.fillText(`${lo.toPrecision(3)}`, 2, H - B);
  ctx.fillText(unit, 2, (H - B + T) / 2 + 3);
  ctx.fillText(`-${display.window_s} s`, L, H - 2);
  ctx.fillText("now", W - R - 20, H - 2);
  // grip events (slip onsets, drops, …) as vertical lines at their sample time
  canvas.dataset.markers = "0";
  let shown = 0;
  for (const mk of markers || []) {
    if (mk.t < tStart || mk.t > tEnd) continue;
    ctx.strokeStyle = MARKER_COLOURS[mk.kind] || "#ffffff"; ctx.lineWidth = mk.kind === "slip" ? 2 : 1;
    ctx.setLineDash(mk.kind === "incipient" || mk.kind === "restick" ? [3, 3] : []);
    ctx.beginPath(); ctx.moveTo(X(mk.t), T); ctx.lineTo(X(mk.t), H - B); ctx.stroke();
    ctx.fillStyle = ctx.strokeStyle; ctx.fillText(mk.kind, X(mk.t) + 2, H - B - 2);
    shown++;
  }
  ctx.setLineDash([]);
  canvas.dataset.markers = String(shown);
  for (const [key, width, alpha] of [["raw", 1, 0.45], ["filt", 2, 1]]) {
    for (const c of comps) {
      ctx.strokeStyle = COLOURS[c]; ctx.globalAlpha = alpha; ctx.lineWidth = width;
      ctx.beginPath();
      let started = false;
      for (const p of history) {
        const x = p[key][c];
        if (typeof x !== "number") continue;
        if (started) ctx.lineTo(X(p.t), Y(x)); else { ctx.moveTo(X(p.t), Y(x)); started = true; }
      }
      ctx.stroke();
    }
  }
  ctx.globalAlpha = 1;
  let lx = W - R - 4;
  ctx.textAlign = "right";
  ctx.fillStyle = "#7d8b99";
  ctx.fillText("thick filtered · thin raw", lx, T + 9);
  lx -= ctx.measureText("thick filtered · thin raw ").width + 6;
  for (const c of [...comps].reverse()) {
    ctx.fillStyle = COLOURS[c]; ctx.fillText(c, lx, T + 9);
    lx -= ctx.measureText(c).width + 6;
  }
  ctx.textAlign = "left";
}

function drawDirty() {
  for (const v of vehicles.values()) for (const f of v.fingers.values()) {
    if (!f.dirty) continue;
    f.dirty = false;
    try {
      drawPlot(f.el.querySelector('[data-plot="force"]'), f.history, ["fx", "fy", "fz"], 0.5, "N", f.markers);
      drawPlot(f.el.querySelector('[data-plot="torque"]'), f.history, ["tz"], 0.005, "N·m", f.markers);
    } catch (e) {
      pageError(e);
    }
  }
  requestAnimationFrame(drawDirty);
}

// ---- tare -----------------------------------------------------------------------------

async function postJSON(url, body) {
  const r = await fetch(url, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  });
  return { status: r.status, answer: await r.json() };
}

// Beyond loopback a command needs the operator token: asked for once, sent in a POST
// body (never in a URL), answered with a session cookie.
async function login() {
  const token = window.prompt("Operator token (printed by seaskin-host monitor at start):");
  if (!token) return false;
  const { status } = await postJSON("/api/login", { token });
  return status === 200;
}

async function tare(f) {
  const out = field(f.el, "tare");
  out.className = "tare pending";
  out.textContent = "sending…";
  let answer;
  try {
    const body = { vehicle: f.vehicle, finger: f.name, command: "tare" };
    let r = await postJSON("/api/command", body);
    if (r.status === 401 && await login()) r = await postJSON("/api/command", body);
    answer = obj(r.answer);
  } catch (e) {
    answer = { result: "error", reason: String(e) };
  }
  out.className = `tare ${answer.result}`;
  out.textContent = answer.reason ? `${answer.result}: ${answer.reason}` : String(answer.result);
}

// ---- connection -----------------------------------------------------------------------

function showZenoh(state) {
  const el = document.getElementById("zenoh");
  el.textContent = state === "connected" ? "zenoh connected" : `zenoh ${state}`;
  el.className = state === "connected" ? "zenoh" : "zenoh down";
}

// One bad message must never stop the page: each item is handled on its own, and what
// throws is counted (shown in the header, and in window.seaskinPageErrors for tests).
window.seaskinPageErrors = { count: 0, last: "" };
function pageError(e) {
  window.seaskinPageErrors.count += 1;
  window.seaskinPageErrors.last = String(e).slice(0, 200);
}

function forget(expired) {
  for (const { vehicle: vn, finger: fn } of Array.isArray(expired) ? expired : []) {
    const v = vehicles.get(vn);
    if (!v) continue;
    if (fn === null || fn === undefined) {
      v.el.remove();
      vehicles.delete(vn);
    } else {
      const f = v.fingers.get(fn);
      if (f) { f.el.remove(); v.fingers.delete(fn); }
    }
  }
  document.getElementById("vehicles").dataset.count = String(vehicles.size);
}

function showCounters(c, m) {
  c = obj(c); m = obj(m);
  const parts = [`received ${c.received ?? 0}`, `bad ${c.bad_payloads ?? 0}`,
                 `refused ${c.refused ?? 0}`, `events dropped ${c.events_dropped ?? 0}`];
  if (c.vehicles_refused) parts.push(`vehicles refused ${c.vehicles_refused}`);
  if (typeof m.clients === "number") parts.push(`pages ${m.clients}`);
  if (typeof m.rss_mb === "number") parts.push(`${m.rss_mb.toFixed(0)} MB`);
  if (window.seaskinPageErrors.count) parts.push(`page errors ${window.seaskinPageErrors.count}`);
  document.getElementById("counters").textContent = parts.join(" · ");
}

function handleMessage(text) {
  const conn = document.getElementById("conn");
  let msg;
  try {
    msg = JSON.parse(text);
  } catch (e) {
    pageError(e);
    return;
  }
  if (!msg || typeof msg !== "object") return;
  if (typeof msg.zenoh === "string") showZenoh(msg.zenoh);
  if (msg.type === "hello") {
    if (msg.display && typeof msg.display === "object") display = msg.display;
    if (!skin.taxels.length && msg.skin && Array.isArray(msg.skin.taxels)) skin = msg.skin;
  } else if (msg.type === "batch") {
    servedAt = msg.server_time;
    for (const item of Array.isArray(msg.items) ? msg.items : []) {
      try {
        if (item && typeof item.vehicle === "string") onItem(item);
      } catch (e) {
        pageError(e);
      }
    }
    try { forget(msg.expired); } catch (e) { pageError(e); }
    showCounters(msg.counters, msg.monitor);
  } else if (msg.type === "lagged") {
    conn.textContent = `live (this page lagged: ${msg.batches} updates skipped)`;
  }
}

let backoff = 500;
let servedAt = null;  // the server's clock when it sent the batch being handled
function connect() {
  const conn = document.getElementById("conn");
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.onopen = () => { backoff = 500; conn.textContent = "live"; conn.className = "conn up"; };
  ws.onmessage = (ev) => handleMessage(ev.data);
  ws.onclose = () => {
    conn.textContent = "disconnected, reconnecting"; conn.className = "conn down";
    setTimeout(connect, backoff);
    backoff = Math.min(5000, backoff * 2);
  };
}

// Staleness needs no message to arrive: re-evaluate on a clock. The tab's title names
// the severe alarms, so an operator sees them from another window too.
setInterval(() => {
  const severe = [];
  for (const v of vehicles.values()) {
    try { renderVehicle(v); } catch (e) { pageError(e); }
    for (const f of v.fingers.values()) {
      try { renderFinger(f); } catch (e) { pageError(e); }
      const a = alarmsOf(f).filter((x) => SEVERE.has(x));
      if (a.length) severe.push(`${v.name}/${f.name} ${a.join(",")}`);
    }
  }
  const title = severe.length ? `(!) ${severe.join(" · ")} · seaskin` : "seaskin · grip";
  if (document.title !== title) document.title = title;
}, 250);

fetch("/api/config").then((r) => r.json()).then((cfg) => {
  display = cfg.display;
  skin = cfg.skin;
  connect();
  requestAnimationFrame(drawDirty);
});
