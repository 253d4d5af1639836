// The live page of `frog run --serve`: plain JavaScript, no framework, no external URLs.
// Protocol (frogcli/io/live.py): a "hello" text message, then per frame a "frame" text
// message (the detections.jsonl record) followed by the JPEG of the annotated left image
// as one binary message when the server has one.
"use strict";

const RANGE_Z_M = 25;        // the bird's-eye view shows 0-25 m ahead
const GRID_M = 5;
const FPS_WINDOW_S = 2;      // fps from the timestamps of the frames of the last 2 s
const STALL_MS = 3000;       // "stalled" when no frame arrived for this long
const TIMING_HISTORY = 50;

const el = (id) => document.getElementById(id);
const state = {
  info: null,
  record: null,
  stamps: [],
  timings: {},
  imageUrl: null,
  retryMs: 500,
  lastFrameAt: 0,
};

// ---- connection -------------------------------------------------------------------------

function setState(kind, text) {
  const pill = el("state");
  pill.className = "pill " + kind;
  pill.textContent = text;
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss://" : "ws://";
  const ws = new WebSocket(scheme + location.host + "/ws");
  ws.binaryType = "blob";
  setState("connecting", "connecting");
  ws.onopen = () => {
    state.retryMs = 500;
    setState("live", "live");
  };
  ws.onmessage = (event) => {
    if (typeof event.data === "string") {
      const msg = JSON.parse(event.data);
      if (msg.type === "hello") showInfo(msg.info);
      else if (msg.type === "frame") showFrame(msg);
    } else {
      showImage(event.data);
    }
  };
  ws.onclose = () => {
    const wait = state.retryMs;
    state.retryMs = Math.min(2 * state.retryMs, 5000);
    setState("closed", "disconnected, retry in " + (wait / 1000).toFixed(1) + " s");
    setTimeout(connect, wait);
  };
}

setInterval(() => {
  const pill = el("state");
  const quiet = performance.now() - state.lastFrameAt > STALL_MS;
  if (pill.classList.contains("live") && quiet && state.lastFrameAt > 0) {
    setState("stalled", "no frames");
  } else if (pill.classList.contains("stalled") && !quiet) {
    setState("live", "live");
  }
}, 1000);

// ---- frames -----------------------------------------------------------------------------

function fmt(x, digits) {
  return x === null || x === undefined || Number.isNaN(x) ? "\u2013" : Number(x).toFixed(digits);
}

function trackColour(id) {
  return "hsl(" + ((id * 137.508) % 360).toFixed(1) + ", 78%, 62%)";
}

// Frames per second from the records' timestamps (s) of the frames that arrived in the last
// 2 s of stream time: the rate this page receives, whatever the browser's clock does. Falls
// back on the arrival time when a record has no timestamp; restarts when time goes back.
function updateFps(record, now) {
  const t = typeof record.timestamp === "number" ? record.timestamp : now / 1000;
  const stamps = state.stamps;
  if (stamps.length > 0 && t <= stamps[stamps.length - 1]) stamps.length = 0;
  stamps.push(t);
  while (stamps.length > 2 && t - stamps[0] > FPS_WINDOW_S) stamps.shift();
  const n = stamps.length;
  const span = stamps[n - 1] - stamps[0];
  return n > 1 && span > 0 ? ((n - 1) / span).toFixed(1) : "\u2013";
}

function showFrame(record) {
  const now = performance.now();
  state.lastFrameAt = now;
  el("fps").textContent = updateFps(record, now);
  state.record = record;
  if (el("state").classList.contains("stalled")) setState("live", "live");

  const number = record.frame_number !== undefined ? record.frame_number : record.frame;
  el("frame").textContent = String(number);
  const total = record.timings_ms ? record.timings_ms.total : undefined;
  el("latency").textContent = total === undefined ? "\u2013" : total.toFixed(1) + " ms";
  const tracks = record.tracks || [];
  el("ntracks").textContent = String(tracks.length);

  const error = el("error");
  error.hidden = !record.error;
  error.textContent = record.error ? "frame " + number + ": " + record.error : "";

  showTracks(tracks);
  showTimings(record.timings_ms || {});
  drawBev();
}

function showImage(blob) {
  const url = URL.createObjectURL(blob.slice(0, blob.size, "image/jpeg"));
  const img = el("image");
  const previous = state.imageUrl;
  img.onload = () => {
    if (previous) URL.revokeObjectURL(previous);
  };
  img.src = url;
  state.imageUrl = url;
  img.hidden = false;
  el("no-image").hidden = true;
}

function cell(text, cls) {
  const td = document.createElement("td");
  td.textContent = text;
  if (cls) td.className = cls;
  return td;
}

function showTracks(tracks) {
  const body = el("tracks");
  body.replaceChildren();
  if (tracks.length === 0) {
    const tr = document.createElement("tr");
    tr.className = "empty";
    const td = cell("no tracks");
    td.colSpan = 7;
    tr.append(td);
    body.append(tr);
    return;
  }
  for (const t of [...tracks].sort((a, b) => a.id - b.id)) {
    const tr = document.createElement("tr");
    tr.dataset.track = String(t.id);
    const id = cell("");
    const dot = document.createElement("span");
    dot.className = "swatch";
    dot.style.background = trackColour(t.id);
    id.append(dot, document.createTextNode(String(t.id)));
    tr.append(id);
    if (t.ground) {
      tr.append(cell(fmt(t.ground[0], 2)), cell(fmt(t.ground[1], 2)));
    } else {
      const none = cell("no ground", "none");
      none.colSpan = 2;
      tr.append(none);
    }
    const speed = t.velocity ? Math.hypot(t.velocity[0], t.velocity[1]) : null;
    tr.append(cell(fmt(t.orientation_deg, 0) + "\u00b0"), cell(fmt(t.probability, 2)),
              cell(String(t.age !== undefined ? t.age : "\u2013")),
              cell(speed === null ? "\u2013" : speed.toFixed(2) + " m/s"));
    body.append(tr);
  }
}

function showTimings(timings) {
  const body = el("timings");
  body.replaceChildren();
  const stages = Object.keys(timings).filter((k) => k !== "total");
  const total = timings.total !== undefined
    ? timings.total : stages.reduce((s, k) => s + timings[k], 0);
  for (const k of Object.keys(timings)) {
    const history = state.timings[k] || (state.timings[k] = []);
    history.push(timings[k]);
    if (history.length > TIMING_HISTORY) history.shift();
  }
  for (const k of [...stages, "total"]) {
    if (timings[k] === undefined && k !== "total") continue;
    const ms = k === "total" ? total : timings[k];
    const history = state.timings[k] || [ms];
    const mean = history.reduce((s, x) => s + x, 0) / history.length;
    const tr = document.createElement("tr");
    if (k === "total") tr.className = "total";
    const bar = cell("", "bar");
    if (k !== "total" && total > 0) {
      const span = document.createElement("span");
      span.style.width = Math.min(100, (100 * ms) / total).toFixed(1) + "%";
      bar.append(span);
    }
    tr.append(cell(k), cell(fmt(ms, 1)), cell(fmt(mean, 1)), bar);
    body.append(tr);
  }
}

function showInfo(info) {
  state.info = info;
  const dl = el("info");
  dl.replaceChildren();
  const rows = [];
  const walk = (prefix, value, depth) => {
    if (value === null || typeof value !== "object") {
      rows.push([prefix, typeof value === "number" && !Number.isInteger(value)
        ? value.toFixed(3) : String(value)]);
    } else if (!Array.isArray(value) && depth < 2) {
      for (const [k, v] of Object.entries(value)) walk(prefix ? prefix + "." + k : k, v, depth + 1);
    }
  };
  if (info) walk("", info, 0);
  if (rows.length === 0) rows.push(["\u2013", "not given"]);
  for (const [k, v] of rows.slice(0, 16)) {
    const dt = document.createElement("dt");
    dt.textContent = k;
    const dd = document.createElement("dd");
    dd.textContent = v;
    dl.append(dt, dd);
  }
  drawBev();
}

// ---- bird's-eye view --------------------------------------------------------------------

// The camera of the hello's info, if it names one: {focal_px, cx, width} at info.camera,
// info.ground.camera or info.rig.camera. Used for the field of view only.
function infoCamera() {
  const info = state.info || {};
  for (const c of [info.camera, info.ground && info.ground.camera, info.rig && info.rig.camera]) {
    if (c && c.focal_px > 0 && c.width > 0 && c.cx !== undefined) return c;
  }
  return null;
}

// Orientation (deg, 0 = facing the camera, 90 = facing the image's right edge) is relative
// to the line of sight; on the ground a person at bearing b = atan2(X, Z) facing `deg`
// looks along (sin(deg - b), -cos(deg - b)) in (X, Z): straight ahead, 90 is +X.
function heading(deg, X, Z) {
  const a = (deg * Math.PI) / 180 - Math.atan2(X, Z);
  return [Math.sin(a), -Math.cos(a)];
}

function drawBev() {
  const canvas = el("bev");
  const dpr = window.devicePixelRatio || 1;
  const W = canvas.clientWidth;
  const H = canvas.clientHeight;
  if (canvas.width !== Math.round(W * dpr) || canvas.height !== Math.round(H * dpr)) {
    canvas.width = Math.round(W * dpr);
    canvas.height = Math.round(H * dpr);
  }
  const g = canvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, W, H);

  const top = 14;
  const bottom = 26;
  const s = (H - top - bottom) / RANGE_Z_M;   // px per metre, the same along X and Z
  const ox = W / 2;
  const oy = H - bottom;
  const halfX = (W / 2 - 8) / s;
  const px = (X, Z) => [ox + X * s, oy - Z * s];

  // field of view of the camera, when known
  const cam = infoCamera();
  if (cam) {
    const left = Math.atan2(-cam.cx, cam.focal_px);
    const right = Math.atan2(cam.width - cam.cx, cam.focal_px);
    g.beginPath();
    g.moveTo(ox, oy);
    for (const a of [left, right]) {
      const z = Math.min(RANGE_Z_M, halfX / Math.max(1e-6, Math.abs(Math.tan(a))));
      g.lineTo(...px(Math.tan(a) * z, z));
    }
    g.closePath();
    g.fillStyle = "rgba(111, 208, 140, 0.06)";
    g.fill();
  }

  // grid every 5 m, labelled
  g.lineWidth = 1;
  g.font = "11px system-ui, sans-serif";
  g.fillStyle = "#8793a5";
  g.textBaseline = "middle";
  for (let z = 0; z <= RANGE_Z_M; z += GRID_M) {
    const [, y] = px(0, z);
    g.strokeStyle = z === 0 ? "#3b4556" : "#252d3a";
    g.beginPath();
    g.moveTo(0, y);
    g.lineTo(W, y);
    g.stroke();
    if (z > 0) {
      g.textAlign = "left";
      g.fillText(z + " m", 6, y - 7);
    }
  }
  g.textBaseline = "top";
  g.textAlign = "center";
  for (let x = -Math.floor(halfX / GRID_M) * GRID_M; x <= halfX; x += GRID_M) {
    const [cx] = px(x, 0);
    g.strokeStyle = x === 0 ? "#3b4556" : "#252d3a";
    g.beginPath();
    g.moveTo(cx, top);
    g.lineTo(cx, oy);
    g.stroke();
    g.fillText((x > 0 ? "+" : "") + x + (x === 0 ? " X m" : ""), cx, oy + 6);
  }

  // the camera
  g.fillStyle = "#dfe5ee";
  g.beginPath();
  g.moveTo(ox, oy - 9);
  g.lineTo(ox - 7, oy + 3);
  g.lineTo(ox + 7, oy + 3);
  g.closePath();
  g.fill();

  const record = state.record;
  if (!record) return;
  for (const t of record.tracks || []) {
    if (!t.ground) continue;   // listed in the table, not drawn
    const [X, Z] = t.ground;
    const [cx, cy] = px(X, Z);
    const colour = trackColour(t.id);

    // the orientation pdf as a polar curve around the position
    const pdf = t.orientation_pdf;
    if (pdf && pdf.length > 0) {
      const peak = Math.max(...pdf) || 1;
      g.beginPath();
      for (let k = 0; k <= pdf.length; k++) {
        const i = k % pdf.length;
        const [dx, dz] = heading((360 * i) / pdf.length, X, Z);
        const r = 9 + (40 * pdf[i]) / peak;
        const x = cx + dx * r;
        const y = cy - dz * r;
        if (k === 0) g.moveTo(x, y);
        else g.lineTo(x, y);
      }
      g.closePath();
      g.globalAlpha = 0.22;
      g.fillStyle = colour;
      g.fill();
      g.globalAlpha = 0.9;
      g.strokeStyle = colour;
      g.lineWidth = 1;
      g.stroke();
      g.globalAlpha = 1;
    }

    // the arrow at the orientation
    if (t.orientation_deg !== null && t.orientation_deg !== undefined) {
      const [dx, dz] = heading(t.orientation_deg, X, Z);
      const len = 34;
      const ex = cx + dx * len;
      const ey = cy - dz * len;
      g.strokeStyle = colour;
      g.fillStyle = colour;
      g.lineWidth = 2.5;
      g.beginPath();
      g.moveTo(cx, cy);
      g.lineTo(ex, ey);
      g.stroke();
      const a = Math.atan2(ey - cy, ex - cx);
      g.beginPath();
      g.moveTo(ex + 3 * Math.cos(a), ey + 3 * Math.sin(a));
      g.lineTo(ex - 9 * Math.cos(a - 0.45), ey - 9 * Math.sin(a - 0.45));
      g.lineTo(ex - 9 * Math.cos(a + 0.45), ey - 9 * Math.sin(a + 0.45));
      g.closePath();
      g.fill();
    }

    g.fillStyle = colour;
    g.strokeStyle = "#0b0e12";
    g.lineWidth = 2;
    g.beginPath();
    g.arc(cx, cy, 5, 0, 2 * Math.PI);
    g.fill();
    g.stroke();
    g.font = "600 12px system-ui, sans-serif";
    g.textAlign = "left";
    g.textBaseline = "bottom";
    g.fillText(String(t.id), cx + 8, cy - 6);
  }
}

window.addEventListener("resize", drawBev);
drawBev();
connect();
