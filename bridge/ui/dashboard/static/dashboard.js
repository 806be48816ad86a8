// slipper-bridge dashboard: plain JavaScript, no libraries, everything served by the bridge.
// Live data arrives over Server-Sent Events (/api/stream), one JSON snapshot per event; the
// page draws at the browser's frame rate from the latest snapshot.
"use strict";

const $ = (id) => document.getElementById(id);
const CHART_S = 10;
const TRAIL_N = 600;
const LOAD_COLOURS = ["#4fa3ff", "#3cc47c", "#f0b429", "#ef5350",
                      "#a77bf3", "#36c5d0", "#ff8a3d", "#d6d86b"];
const CELL_NAMES = ["R toe-right", "R heel-right", "R heel-left", "R toe-left",
                    "L toe-right", "L heel-right", "L heel-left", "L toe-left"];

// ---- the page's language (GET /api/i18n: the switch, else the config, else the browser) ----
let MESSAGES = {};
function t(message, args) {
  let text = MESSAGES[message] || message;
  for (const [k, v] of Object.entries(args || {})) text = text.split("{" + k + "}").join(v);
  return text;
}
let language = "";        // the page's language; the snapshots' words come in it too
function applyLanguage(data) {
  MESSAGES = data.messages || {};
  if (data.language !== language) {
    language = data.language;
    connect();              // the live channel again, in the new language
  }
  document.documentElement.lang = data.language;
  $("lang").value = data.language;
  for (const el of document.querySelectorAll("[data-i18n]")) el.textContent = t(el.dataset.i18n);
  showLink();
  if (shownNote) settingsNote(...shownNote);
  if (snap) { updateText(snap); updateCalibration(snap.calibration); }
  for (const label of document.querySelectorAll("#tuning label[data-label]")) {
    label.textContent = t(label.dataset.label);
  }
}
function loadLanguage(lang) {
  const q = lang ? "?lang=" + encodeURIComponent(lang) : "";
  return fetch("/api/i18n" + q).then((r) => r.json()).then(applyLanguage);
}

let link = "connecting...";   // the live channel's state, shown in the page's language
function showLink() {
  $("link").textContent = t(link);
  $("link").className = link === "live" ? "" : "muted";
}

let snap = null;          // the latest snapshot
let history = [];         // {t, loads, cog, heading} for the charts
let trail = [];           // [x, z] of the travel
let dirty = false;

// ---- the live channel ----------------------------------------------------------------------
let es = null;
let lastSnapAt = null;     // performance.now() of the last snapshot
const STALE_MS = 3000;     // no snapshot for this long: the bridge is not running (it sends ~60/s)
function connect() {
  if (es) es.close();
  es = new EventSource("/api/stream?lang=" + encodeURIComponent(language));
  es.onopen = () => { link = "live"; showLink(); };
  es.onerror = () => { link = "reconnecting..."; showLink(); };
  es.onmessage = (ev) => {
    const s = JSON.parse(ev.data);
    if (!s || s.t === undefined) return;
    snap = s;
    lastSnapAt = performance.now();
    record(s);
    dirty = true;
  };
}

// the bridge stopped (or hangs): say so within a few seconds and grey what is no longer live,
// rather than keep its last "running" and its last axis as if they were
function checkStale() {
  const stale = lastSnapAt === null ? false : performance.now() - lastSnapAt > STALE_MS;
  document.body.classList.toggle("stale", stale);
  if (stale) {
    const st = $("state");
    st.textContent = t("not running"); st.dataset.state = "stopped";
    $("summary").textContent = t("the bridge is not running (nothing for {seconds} s)",
                                 { seconds: Math.round((performance.now() - lastSnapAt) / 1000) });
  }
}
setInterval(checkStale, 500);

function record(s) {
  if (history.length && s.t < history[history.length - 1].t) {   // the bridge restarted
    history = []; trail = [];
  }
  const rig = s.rig;
  history.push({ t: s.t, loads: s.loads, cog: rig ? rig.cog : null,
                 heading: rig ? rig.heading : null });
  while (history.length && s.t - history[0].t > CHART_S) history.shift();
  if (rig) {
    const last = trail[trail.length - 1];
    const p = rig.travel;
    if (!last || Math.hypot(p[0] - last[0], p[1] - last[1]) > 0.005) trail.push(p);
    if (trail.length > TRAIL_N) trail.shift();
  }
}

// ---- text and bars -------------------------------------------------------------------------
function fmt(v, nd) { return v === null || v === undefined ? "-" : Number(v).toFixed(nd); }

function updateText(s) {
  if (document.body.classList.contains("stale")) return;   // checkStale says what is true
  const st = $("state");
  st.textContent = t(s.state); st.dataset.state = s.state;
  $("summary").textContent = s.summary;
  $("device").textContent = s.device.name + (s.device.status ? " (" + s.device.status + ")" : "");
  $("rate").textContent = fmt(s.device.rate_hz, 0);
  $("frames").textContent = s.device.frames;
  $("dropped").textContent = s.device.dropped;
  $("bad").textContent = s.device.bad;
  $("crc").textContent = s.device.crc;
  const total = s.loads ? s.loads.reduce((a, b) => a + b, 0) : null;
  $("loads-sum").textContent = fmt(total, 1);
  const rig = s.rig;
  $("contact-r").textContent = rig ? (rig.contact.r ? t("down") : t("up")) : "-";
  $("contact-l").textContent = rig ? (rig.contact.l ? t("down") : t("up")) : "-";
  $("heading").textContent = rig ? fmt(rig.heading, 1) : "-";
  $("travel").textContent = rig ? fmt(Math.hypot(rig.travel[0], rig.travel[1]), 2) : "-";
  $("phase").textContent = rig ? t(rig.phase) : "-";   // double, right, left, air
  const ax = s.axes || { vertical: 0, horizontal: 0, look_horizontal: 0, sink: "" };
  $("axes-sink").textContent = ax.sink ? t("to {sink}", { sink: ax.sink }) : t("(no locomotion output)");
  setAxis("ax-vertical", ax.vertical); setAxis("ax-horizontal", ax.horizontal);
  setAxis("ax-look", ax.look_horizontal);
  const rows = s.sinks.map((k) => {
    const cls = k.health === "ok" ? "ok" : k.health === "no receiver" ? "warn" : "bad";
    return `<tr><th>${esc(k.name)}</th><td class="${cls}">${esc(k.state)}</td></tr>`;
  });
  $("sinks").innerHTML = rows.join("");
  updateVRChats(s.vrchats);
  updateCalibration(s.calibration);
}

// ---- the VRChats found ---------------------------------------------------------------------------
let vrchatsShown = "";     // what the list was built from, so that it is rebuilt on a change only
function vrchatOptions(sel, prefer, v) {
  const found = v ? v.found : [];
  const opts = [["", t("automatic: this PC's, else the newest")]];
  for (const f of found) {
    const where = f.here ? t("this PC") : f.host;
    opts.push([f.name, f.name + " (" + where + ")" + (f.chosen ? " - " + t("sending here") : "")]);
  }
  if (prefer && !found.some((f) => f.name === prefer)) {
    opts.push([prefer, prefer + " (" + t("not seen") + ")"]);
  }
  sel.innerHTML = "";
  for (const [value, text] of opts) {
    const o = document.createElement("option"); o.value = value; o.textContent = text;
    sel.appendChild(o);
  }
  sel.value = prefer;
  sel.disabled = v === null;
}

function updateVRChats(v) {
  const sel = document.getElementsByName("oscquery.prefer")[0];
  const key = JSON.stringify(v) + language;
  $("vrchats").textContent = v === null ? t("off (OSCQuery off, or the target given)")
    : v.found.length ? v.found.map((f) => f.name + (f.chosen ? " *" : "")).join(", ")
    : t("none found yet");
  if (!sel || key === vrchatsShown || sel === document.activeElement) return;
  vrchatsShown = key;
  vrchatOptions(sel, v === null ? "" : v.prefer, v);
}

function setAxis(id, v) {
  v = Math.max(-1, Math.min(1, v || 0));
  const bar = $(id);
  bar.style.left = (v >= 0 ? 50 : 50 + v * 50) + "%";
  bar.style.width = Math.abs(v) * 50 + "%";
  $(id + "-v").textContent = fmt(v, 2);
}

function esc(t) {
  return String(t).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c]));
}

// ---- the slippers (or the board) from above ----------------------------------------------------
// each foot's cells as [index in the frame, column (0 left, 1 right half), row (0 toes, 1 heel),
// width in halves], by the source's sensor layout (bridge/core/layout.py)
const FOOT_CELLS = {
  // toe-right, heel-right, heel-left, toe-left under each slipper, the right one first
  slippers: { L: [[4, 1, 0, 1], [5, 1, 1, 1], [6, 0, 1, 1], [7, 0, 0, 1]],
              R: [[0, 1, 0, 1], [1, 1, 1, 1], [2, 0, 1, 1], [3, 0, 0, 1]] },
  // TL, TR, BL, BR: the toes and the heel of each foot, across its half of the board
  board: { L: [[0, 0, 0, 2], [2, 0, 1, 2]], R: [[1, 0, 0, 2], [3, 0, 1, 2]] },
};

function drawSlippers(s) {
  const c = $("slippers"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  const w = 110, h = 240, top = 30;
  const cells = FOOT_CELLS[s.layout ? s.layout.name : "slippers"] || FOOT_CELLS.slippers;
  const feet = [["L", c.width / 2 - 30 - w, cells.L, s.cop ? s.cop.l : null, s.rig ? s.rig.contact.l : null],
                ["R", c.width / 2 + 30, cells.R, s.cop ? s.cop.r : null, s.rig ? s.rig.contact.r : null]];
  const n = s.loads ? s.loads.length : 8;
  for (const [name, x0, foot, cop, down] of feet) {
    for (const [i, qx, qy, qw] of foot) {
      const load = s.loads ? s.loads[i] : 0;
      const ref = s.standing ? s.standing[i] : (s.loads ? s.loads.reduce((a, b) => a + b, 0) / n : 1);
      g.fillStyle = loadColour(ref > 0 ? load / ref : 0);
      g.fillRect(x0 + qx * w / 2 + 2, top + qy * h / 2 + 2, qw * w / 2 - 4, h / 2 - 4);
      g.fillStyle = "#0b0d10";
      g.font = "12px system-ui";
      g.fillText(fmt(load, 1), x0 + qx * w / 2 + 10, top + qy * h / 2 + 20);
    }
    g.strokeStyle = down === false ? "#60687a" : "#e6e8eb";
    g.lineWidth = down === false ? 1 : 2;
    g.strokeRect(x0, top, w, h);
    g.fillStyle = "#8b94a3";
    g.font = "13px system-ui";
    g.fillText(name + (down === null ? "" : "  " + t(down ? "down" : "up")), x0, top - 10);
    if (cop) {
      const cx = x0 + w / 2 + cop[0] * w / 2, cy = top + h / 2 - cop[1] * h / 2;
      g.fillStyle = "#ffffff";
      g.beginPath(); g.arc(cx, cy, 6, 0, 2 * Math.PI); g.fill();
      g.strokeStyle = "#000"; g.lineWidth = 2; g.stroke();
    }
  }
}

function loadColour(ratio) {
  // 0 -> blue, 1 (standing load) -> green, 2 and more -> red
  const r = Math.max(0, Math.min(2, ratio));
  const hue = r <= 1 ? 220 - 100 * r : 120 - 120 * (r - 1);
  return `hsl(${hue}, 70%, ${35 + 15 * Math.min(1, r)}%)`;
}

// ---- feet, waist, heading and travel from above ----------------------------------------------
function drawTop(s) {
  const c = $("top"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  const rig = s.rig;
  if (!rig) { g.fillStyle = "#8b94a3"; g.fillText(t("waiting for the estimate (stand still)"), 20, 30); return; }
  const scale = 120;                 // px per metre
  const [cx, cz] = rig.travel;
  const sx = (x) => c.width / 2 + (x - cx) * scale;
  const sy = (z) => c.height / 2 - (z - cz) * scale;
  // a 0.5 m grid that moves with the travel
  g.strokeStyle = "#22272f"; g.lineWidth = 1;
  const step = 0.5;
  for (let x = Math.floor((cx - 2) / step) * step; x < cx + 2; x += step) {
    g.beginPath(); g.moveTo(sx(x), 0); g.lineTo(sx(x), c.height); g.stroke();
  }
  for (let z = Math.floor((cz - 2) / step) * step; z < cz + 2; z += step) {
    g.beginPath(); g.moveTo(0, sy(z)); g.lineTo(c.width, sy(z)); g.stroke();
  }
  // the fading trail of travel
  for (let i = 1; i < trail.length; i++) {
    g.strokeStyle = `rgba(79, 163, 255, ${i / trail.length})`;
    g.lineWidth = 2;
    g.beginPath(); g.moveTo(sx(trail[i - 1][0]), sy(trail[i - 1][1]));
    g.lineTo(sx(trail[i][0]), sy(trail[i][1])); g.stroke();
  }
  for (const [foot, down] of [[rig.rfoot, rig.contact.r], [rig.lfoot, rig.contact.l]]) {
    g.save();
    g.translate(sx(foot[0]), sy(foot[2]));
    g.rotate(foot[3] * Math.PI / 180);      // yaw: + = clockwise seen from above
    g.fillStyle = down ? "#3cc47c" : "#60687a";
    g.fillRect(-0.05 * scale, -0.13 * scale, 0.1 * scale, 0.26 * scale);
    g.restore();
  }
  const wx = sx(rig.waist[0]), wz = sy(rig.waist[2]);
  const a = rig.heading * Math.PI / 180;
  g.strokeStyle = "#f0b429"; g.lineWidth = 3;
  g.beginPath(); g.moveTo(wx, wz); g.lineTo(wx + Math.sin(a) * 50, wz - Math.cos(a) * 50); g.stroke();
  g.fillStyle = "#e6e8eb";
  g.beginPath(); g.arc(wx, wz, 9, 0, 2 * Math.PI); g.fill();
}

// ---- rolling charts ------------------------------------------------------------------------
function drawChart(id, series, colours) {
  const c = $(id), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  if (history.length < 2) return;
  const t1 = history[history.length - 1].t, t0 = t1 - CHART_S;
  let lo = Infinity, hi = -Infinity;
  for (const pts of series) for (const p of pts) { if (p[1] < lo) lo = p[1]; if (p[1] > hi) hi = p[1]; }
  if (!isFinite(lo)) return;
  if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
  const pad = 14;
  const X = (t) => (t - t0) / CHART_S * c.width;
  const Y = (v) => pad + (hi - v) / (hi - lo) * (c.height - 2 * pad);
  g.fillStyle = "#8b94a3"; g.font = "11px system-ui";
  g.fillText(fmt(hi, 2), 4, 11); g.fillText(fmt(lo, 2), 4, c.height - 3);
  series.forEach((pts, k) => {
    g.strokeStyle = colours[k % colours.length]; g.lineWidth = 1.5;
    g.beginPath();
    pts.forEach((p, i) => { if (i) g.lineTo(X(p[0]), Y(p[1])); else g.moveTo(X(p[0]), Y(p[1])); });
    g.stroke();
  });
}

function drawCharts() {
  const last = history.length ? history[history.length - 1].loads : null;
  const loads = [...Array(last ? last.length : 8).keys()].map((k) =>
    history.filter((h) => h.loads).map((h) => [h.t, h.loads[k]]));
  drawChart("chart-loads", loads, LOAD_COLOURS);
  const withCog = history.filter((h) => h.cog);
  drawChart("chart-cog", [withCog.map((h) => [h.t, h.cog[0]]), withCog.map((h) => [h.t, h.cog[2]])],
            ["#4fa3ff", "#f0b429"]);
  drawChart("chart-heading", [history.filter((h) => h.heading !== null).map((h) => [h.t, h.heading])],
            ["#a77bf3"]);
}

// ---- the calibration wizard --------------------------------------------------------------------
const IDLE_INSTRUCTION = $("cal-instruction").textContent;
// what the bridge answered to the last Start, Retry or Cancel that it refused: shown until the
// next one, not overwritten by the next snapshot
let calRefusal = "";

function updateCalibration(cal) {
  const active = cal.active;
  $("cal-start").disabled = active;
  $("cal-options").hidden = active;
  $("cal-cancel").hidden = !active;
  $("cal-retry").hidden = !(active && cal.failed);
  if (!active) {
    $("cal-instruction").textContent = t(IDLE_INSTRUCTION);
    $("cal-steps").innerHTML = "";
    $("cal-status").textContent = calRefusal || cal.last || (cal.needed ? t("No calibration: start one.") : t("Not running."));
    $("cal-progress").style.width = cal.complete ? "100%" : "0";
    return;
  }
  calRefusal = "";
  $("cal-instruction").textContent = cal.instruction;
  $("cal-status").textContent = cal.line;
  $("cal-progress").style.width = (100 * cal.progress) + "%";
  $("cal-steps").innerHTML = cal.steps.map((name, i) => {
    const cls = i < cal.index ? "done" : i > cal.index ? "" : cal.failed ? "failed" : "current";
    return `<li class="${cls}">${esc(name.replace(/_/g, " "))}</li>`;
  }).join("");
}

async function post(path, body) {
  const r = await fetch(path + "?lang=" + encodeURIComponent(language),
                        { method: "POST", headers: { "Content-Type": "application/json" },
                                body: JSON.stringify(body || {}) });
  const data = await r.json();
  if (!r.ok) throw new Error(data.error || r.statusText);
  return data;
}

// the masses as calibrate --mass and --cell-mass take them; an empty field is none
const massField = (id) => { const v = $(id).value.trim(); return v === "" ? null : Number(v); };
const calError = (e) => { calRefusal = e.message; $("cal-status").textContent = e.message; };
$("cal-start").onclick = () => {
  calRefusal = "";
  post("/api/calibration/start", {
    mass_kg: massField("cal-mass"), cell_mass_kg: massField("cal-cell-mass") }).catch(calError);
};
$("cal-retry").onclick = () => post("/api/calibration/retry").catch(calError);
$("cal-cancel").onclick = () => post("/api/calibration/cancel").catch(calError);

// ---- tuning ------------------------------------------------------------------------------------
const LABELS = {
  "estimator.mode": "estimator mode",
  "estimator.cog_xz_m_per_cell": "COG x/z gain (m per cell load)",
  "estimator.cog_y_m_per_cell": "COG y gain (m per cell load)",
  "estimator.waist_gain": "waist gain WG (x, y, z)",
  "estimator.foot_step_gain": "foot gain FG (x, y, z)",
  "estimator.theta_max_deg": "largest turn theta_max (deg)",
  "estimator.ma_window_frames": "waist average (frames, paper)",
  "locomotion.walk_speed_mps": "walk speed for a full axis (m/s)",
  "locomotion.turn_speed_dps": "turn speed for a full axis (deg/s)",
  "locomotion.dead_zone": "axis dead zone (0-1)",
  "locomotion.smoothing_s": "axis smoothing (s)",
  "oscquery.prefer": "VRChat to send to",
};

async function loadSettings() {
  const r = await fetch("/api/settings");
  const data = await r.json();
  const form = $("tuning");
  form.innerHTML = "";
  for (const [section, keys] of Object.entries(data.values)) {
    for (const [key, value] of Object.entries(keys)) {
      const name = section + "." + key;
      const label = document.createElement("label");
      label.dataset.label = LABELS[name] || name;
      label.textContent = t(label.dataset.label);
      label.htmlFor = "set-" + name;
      let input;
      if (name === "oscquery.prefer") {
        // the VRChats found: the snapshots fill it (updateVRChats)
        input = document.createElement("select");
        input.dataset.value = value;
        vrchatOptions(input, value, null);
      } else if (name === "estimator.mode") {
        input = document.createElement("select");
        for (const m of ["paper", "improved"]) {
          const o = document.createElement("option"); o.value = m; o.textContent = m;
          input.appendChild(o);
        }
        input.value = value;
      } else {
        input = document.createElement("input");
        input.type = "text";
        input.value = Array.isArray(value) ? value.join(", ") : String(value);
      }
      input.id = "set-" + name;
      input.name = name;
      input.dataset.kind = Array.isArray(value) ? "list" : typeof value;
      input.addEventListener("change", () => applySetting(input, section, key));
      form.appendChild(label); form.appendChild(input);
    }
  }
  settingsNote("config: {file}", { file: data.config_path });
}

let shownNote = null;     // the settings' note, said again when the language changes
function settingsNote(message, args) {
  shownNote = [message, args];
  $("settings-msg").textContent = t(message, args);
}

function parseValue(input) {
  // what the user typed, or an Error that says why it is not a value
  const kind = input.dataset.kind, raw = input.value.trim();
  const num = (x) => {
    if (x === "" || !isFinite(Number(x))) {
      throw new Error(t("{key}: '{value}' is not a number", { key: input.name, value: x }));
    }
    return Number(x);
  };
  if (kind === "list") return raw.split(",").map((x) => num(x.trim()));
  if (kind === "number") return num(raw);
  return raw;
}

function fillSettings(values, except) {
  for (const [section, keys] of Object.entries(values)) {
    for (const [key, value] of Object.entries(keys)) {
      const input = document.getElementsByName(section + "." + key)[0];
      if (!input || input === except || input === document.activeElement) continue;
      input.value = Array.isArray(value) ? value.join(", ") : String(value);
      input.classList.remove("invalid");
    }
  }
}

async function applySetting(input, section, key) {
  try {
    const r = await post("/api/settings", { [section]: { [key]: parseValue(input) } });
    input.classList.remove("invalid");
    fillSettings(r.values, input);          // what another tab changed meanwhile
    shownNote = null;
    $("settings-msg").textContent = t("applied: {key} (not saved yet)", { key: section + "." + key });
  } catch (e) {
    input.classList.add("invalid");
    shownNote = null;
    $("settings-msg").textContent = e.message;
  }
}

$("save").onclick = async () => {
  try {
    const r = await post("/api/settings/save");
    fillSettings(r.values, null);
    shownNote = null;
    $("settings-msg").textContent = !r.saved.length ? t("nothing to save")
      : r.backup ? t("saved {keys} to {file} (old file: {backup})", { keys: r.saved.join(", "), file: r.config_path, backup: r.backup })
      : t("saved {keys} to {file}", { keys: r.saved.join(", "), file: r.config_path });
  } catch (e) { shownNote = null; $("settings-msg").textContent = e.message; }
};

// ---- the draw loop -----------------------------------------------------------------------------
function frame() {
  if (dirty && snap) {
    dirty = false;
    updateText(snap);
    drawKey(snap.layout ? snap.layout.cells : null);
    drawSlippers(snap);
    drawTop(snap);
    drawCharts();
  }
  requestAnimationFrame(frame);
}

// the loads chart's key: the source's cells by name (the slippers' L0..L7 until one says)
let keyCells = null;
function drawKey(cells) {
  const names = cells || CELL_NAMES.map((_n, i) => "L" + i);
  if (keyCells && keyCells.join() === names.join()) return;
  keyCells = names;
  $("loads-key").replaceChildren();
  names.forEach((name, i) => {      // DOM styles, not style attributes: the page's CSP
    const k = document.createElement("span");
    k.textContent = name + " "; k.style.color = LOAD_COLOURS[i];
    if (!cells || names.length === CELL_NAMES.length) k.title = CELL_NAMES[i];
    $("loads-key").appendChild(k);
  });
}
drawKey(null);
$("lang").addEventListener("change", () => {
  localStorage.setItem("slipper-bridge-language", $("lang").value);
  loadLanguage($("lang").value);
});
// the live channel opens once the page knows its language (and without it if that fails)
loadLanguage(localStorage.getItem("slipper-bridge-language") || "").catch(connect);
loadSettings();
requestAnimationFrame(frame);
