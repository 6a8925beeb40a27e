// The live focal-plane view: reads the server's messages (see harness/src/web/frame.rs
// for the binary layout) and draws the latest frame on a canvas.
"use strict";

const LOOKS = [
  ["resting", "#8a8f98"], ["moving", "#4dabf7"], ["at datum", "#3bc9db"],
  ["on target", "#51cf66"], ["collided", "#ff3b3b"], ["locked", "#cc5de8"],
  ["UNKNOWN", "#fcc419"], ["unpowered", "#495057"],
];
const UNITS_PER_MM = 50;
const LOG_ROWS = 600;

// What a person (or the browser test) can read back: counts as last drawn.
// phase: what the run does while nothing moves (planning), or null; phases: every one
// seen. targets: FPUs with a target; maxMovingWithTargets: the most drawn moving in any
// frame once the targets were known. verdict: the run's end, as the banner shows it.
const view = window.fpsView = {
  frames: 0, drawn: 0, fpus: 0, counts: {}, maxCounts: {}, fpsLines: [], log: [],
  touching: 0, ended: false, time: 0, rate: 0, speed: null,
  phase: null, phases: [], targets: null, maxMovingWithTargets: 0, verdict: null,
};

const $ = (id) => document.getElementById(id);
const canvas = $("plane");
const ctx = canvas.getContext("2d");
let layout = null;      // {ids, cx, cy, reach, bounds}
let targets = [];       // [[driver, x, y]]
let frame = null;       // the latest parsed frame
let tracked = null;     // Int16Array ends + flags
let dirty = true;

$("legend").innerHTML = LOOKS.map(([name, c]) => `<span style="--c:${c}">${name}</span>`).join("");

function resize() {
  const r = canvas.getBoundingClientRect();
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.max(1, Math.round(r.width * dpr));
  canvas.height = Math.max(1, Math.round(r.height * dpr));
  dirty = true;
}
window.addEventListener("resize", resize);
resize();

function transform() {
  const b = layout.bounds;
  const s = Math.min(canvas.width / (b.x1 - b.x0), canvas.height / (b.y1 - b.y0));
  const ox = canvas.width / 2 - s * (b.x0 + b.x1) / 2;
  const oy = canvas.height / 2 + s * (b.y0 + b.y1) / 2;
  return { s, x: (x) => ox + s * x, y: (y) => oy - s * y, ix: (px) => (px - ox) / s, iy: (py) => (oy - py) / s };
}

function onHello(m) {
  const n = m.fpus.length;
  const ids = new Uint32Array(n), cx = new Float64Array(n), cy = new Float64Array(n);
  m.fpus.forEach(([id, x, y], i) => { ids[i] = id; cx[i] = x; cy[i] = y; });
  const reach = m.alpha_mm + m.beta_mm;
  let b = { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
  for (let i = 0; i < n; i++) {
    b.x0 = Math.min(b.x0, cx[i] - reach); b.x1 = Math.max(b.x1, cx[i] + reach);
    b.y0 = Math.min(b.y0, cy[i] - reach); b.y1 = Math.max(b.y1, cy[i] + reach);
  }
  layout = { ids, cx, cy, reach, bounds: b, gateways: m.gateways, virtual: m.virtual };
  targets = []; frame = null; tracked = null; view.targets = null;
  view.fpus = n; view.maxCounts = {};
  $("title").textContent = m.title;
  $("speed").disabled = !m.virtual;
  $("buses").innerHTML = Array.from({ length: m.gateways }, (_, g) =>
    `<div>gateway ${g} <span id="load${g}">0 %</span><div class="bar"><div id="bar${g}"></div></div></div>`).join("");
  dirty = true;
}

function parseFrame(buf) {
  const d = new DataView(buf);
  const gateways = d.getUint8(1), n = d.getUint16(2, true);
  const contacts = d.getUint32(4, true), time = d.getFloat64(8, true);
  let o = 16;
  const load = [];
  for (let g = 0; g < gateways; g++, o += 2) load.push(d.getUint16(o, true) / 1000);
  const pairs = d.getUint16(o, true); o += 2;
  const touching = [];
  for (let k = 0; k < pairs; k++, o += 4) touching.push([d.getUint16(o, true), d.getUint16(o + 2, true)]);
  const pos = new Int16Array(4 * n), look = new Uint8Array(n);
  for (let i = 0; i < n; i++, o += 9) {
    for (let k = 0; k < 4; k++) pos[4 * i + k] = d.getInt16(o + 2 * k, true);
    look[i] = d.getUint8(o + 8);
  }
  return { n, contacts, time, load, touching, pos, look };
}

function parseTracked(buf) {
  const d = new DataView(buf);
  const n = d.getUint16(2, true);
  const flags = new Uint8Array(n), ends = new Int16Array(8 * n);
  let o = 4;
  for (let i = 0; i < n; i++) {
    flags[i] = d.getUint8(o); o += 1;
    for (let k = 0; k < 8; k++, o += 2) ends[8 * i + k] = d.getInt16(o, true);
  }
  return { n, flags, ends };
}

function onFrame(f) {
  frame = f;
  view.frames++;
  view.time = f.time;
  view.touching = f.touching.length;
  const counts = {};
  for (let i = 0; i < f.n; i++) counts[LOOKS[f.look[i]][0]] = (counts[LOOKS[f.look[i]][0]] || 0) + 1;
  view.counts = counts;
  for (const [k, v] of Object.entries(counts)) view.maxCounts[k] = Math.max(view.maxCounts[k] || 0, v);
  if (view.targets !== null) view.maxMovingWithTargets = Math.max(view.maxMovingWithTargets, counts.moving || 0);
  $("time").textContent = f.time.toFixed(2);
  $("counts").textContent = `${f.n} FPUs: ` + LOOKS.filter(([k]) => counts[k]).map(([k]) => `${counts[k]} ${k}`).join(" · ")
    + ` — ${f.contacts} contacts so far`;
  f.load.forEach((l, g) => {
    const pct = (100 * l).toFixed(1);
    const t = $("load" + g), b = $("bar" + g);
    if (t) { t.textContent = pct + " %"; b.style.width = Math.min(100, 100 * l) + "%"; }
  });
  dirty = true;
}

// The log follows its end while it is scrolled to the end: scrolling up to read stops
// it, scrolling back down starts it again. Decided by the reader's scrolling, not by
// where the box happens to be when lines arrive: the box shrinks when the panel above it
// grows (its scroll position unchanged, no longer at the end), and that must not stop
// the following. A scroll event at the position the log itself last scrolled to is its
// own (or the box resized under it): it can start the following, never stop it.
const logBox = $("log");
let follow = true;
let pinnedTop = -1;
const atEnd = (b) => b.scrollTop + b.clientHeight >= b.scrollHeight - 4;
function pin() {
  logBox.scrollTop = logBox.scrollHeight;
  pinnedTop = logBox.scrollTop;
}
logBox.addEventListener("scroll", () => {
  if (logBox.scrollTop === pinnedTop) follow = follow || atEnd(logBox);
  else follow = atEnd(logBox);
});
new ResizeObserver(() => { if (follow) pin(); }).observe(logBox);

function logEntries(entries) {
  const box = logBox;
  for (const [t, kind, text, count] of entries) {
    view.log.push({ t, kind, text, count });
    const last = box.lastElementChild;
    // Consecutive identical lines (a command sent to many FPUs over several frames) are one row.
    if (last && last.dataset.kind === kind && last.dataset.text === text) {
      last.dataset.count = Number(last.dataset.count) + count;
      fillRow(last, last.dataset.t, text, last.dataset.count);
      continue;
    }
    const div = document.createElement("div");
    div.className = "k-" + kind;
    Object.assign(div.dataset, { t, kind, text, count });
    fillRow(div, t, text, count);
    box.appendChild(div);
    while (box.childElementCount > LOG_ROWS) box.firstElementChild.remove();
  }
  if (follow) pin();
}

// A row: the time in its own column, the text beside it (wrapping under itself).
function fillRow(div, t, text, count) {
  const time = document.createElement("span"), what = document.createElement("span");
  time.className = "t";
  time.textContent = Number(t).toFixed(3);
  what.className = "x";
  what.textContent = `${text}${Number(count) > 1 ? " ×" + count : ""}`;
  div.replaceChildren(time, what);
}

// The banner over the plane: a phase in which nothing moves, ticking on the wall clock
// (the virtual clock stands still while the move is planned), then the run's verdict.
let phaseStart = 0;
function showPhase() {
  const b = $("banner");
  if (view.ended || !view.phase) return;
  const s = ((performance.now() - phaseStart) / 1000).toFixed(1);
  b.className = "phase";
  b.textContent = `${view.phase}… ${s} s`;
  b.hidden = false;
  $("status").textContent = `${view.phase.split(" ")[0]}…`;
}
setInterval(showPhase, 100);

function onPhase(m) {
  if (m.text) {
    view.phase = m.text;
    view.phases.push(m.text);
    phaseStart = performance.now() - 1000 * (m.elapsed_s || 0);
    showPhase();
  } else {
    view.phase = null;
    if (!view.ended) { $("banner").hidden = true; $("status").textContent = ""; }
  }
}

function onEnd(m) {
  view.ended = true;
  view.phase = null;
  view.verdict = "Run over: " + m.text;
  const b = $("banner");
  b.className = /^stopped\b|FAIL|\bfailed\b/.test(m.text) ? "end bad" : "end";
  b.textContent = view.verdict;
  b.hidden = false;
  $("status").textContent = "run over";
}

function onText(m) {
  switch (m.t) {
    case "hello": onHello(m); break;
    case "targets": targets = m.p; view.targets = m.p.length; dirty = true; break;
    case "phase": onPhase(m); break;
    case "fps":
      $("fps").textContent = m.line || "— (no controller yet)";
      if (m.line && view.fpsLines[view.fpsLines.length - 1] !== m.line) view.fpsLines.push(m.line);
      break;
    case "log": logEntries(m.e); break;
    case "speed": view.speed = m.x; $("speed").value = String(m.x); break;
    case "end": onEnd(m); break;
  }
}

function draw() {
  if (!layout) return;
  const T = transform();
  ctx.fillStyle = "#10151c";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const n = layout.ids.length;
  // Patrol areas: where each FPU can reach.
  ctx.strokeStyle = "#1e2833";
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let i = 0; i < n; i++) {
    const x = T.x(layout.cx[i]), y = T.y(layout.cy[i]);
    ctx.moveTo(x + T.s * layout.reach, y);
    ctx.arc(x, y, T.s * layout.reach, 0, 2 * Math.PI);
  }
  ctx.stroke();
  // Targets.
  ctx.strokeStyle = "#dee2e6";
  ctx.lineWidth = Math.max(1, T.s * 0.3);
  ctx.beginPath();
  const r = Math.max(2, T.s * 1.2);
  for (const [, x, y] of targets) {
    const px = T.x(x), py = T.y(y);
    ctx.moveTo(px - r, py); ctx.lineTo(px + r, py); ctx.moveTo(px, py - r); ctx.lineTo(px, py + r);
  }
  ctx.stroke();
  if (!frame) return;
  const p = (v) => v / UNITS_PER_MM;
  // The controller's tracked interval: its arms at both ends, faint.
  if (tracked && $("ghost").checked && tracked.n === n) {
    ctx.strokeStyle = "#ffffff40";
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let i = 0; i < n; i++) {
      if (!(tracked.flags[i] & 1)) continue;
      const e = tracked.ends, o = 8 * i, cx = T.x(layout.cx[i]), cy = T.y(layout.cy[i]);
      for (const k of [0, 4]) {
        ctx.moveTo(cx, cy);
        ctx.lineTo(T.x(p(e[o + k])), T.y(p(e[o + k + 1])));
        ctx.lineTo(T.x(p(e[o + k + 2])), T.y(p(e[o + k + 3])));
      }
    }
    ctx.stroke();
  }
  // Collided FPUs get a red halo over their patrol area, so two among a thousand stand out.
  ctx.fillStyle = "#ff3b3b55";
  ctx.beginPath();
  for (let i = 0; i < frame.n && i < n; i++) {
    if (frame.look[i] !== 4) continue;
    const x = T.x(layout.cx[i]), y = T.y(layout.cy[i]);
    ctx.moveTo(x + T.s * layout.reach, y);
    ctx.arc(x, y, T.s * layout.reach, 0, 2 * Math.PI);
  }
  ctx.fill();
  // Arms, one path per colour.
  const w = Math.max(1.5, T.s * 2);
  let drawn = 0;
  for (let c = 0; c < LOOKS.length; c++) {
    ctx.strokeStyle = LOOKS[c][1];
    ctx.fillStyle = LOOKS[c][1];
    ctx.lineWidth = w;
    ctx.beginPath();
    for (let i = 0; i < frame.n && i < n; i++) {
      if (frame.look[i] !== c) continue;
      const o = 4 * i;
      ctx.moveTo(T.x(layout.cx[i]), T.y(layout.cy[i]));
      ctx.lineTo(T.x(p(frame.pos[o])), T.y(p(frame.pos[o + 1])));
      ctx.lineTo(T.x(p(frame.pos[o + 2])), T.y(p(frame.pos[o + 3])));
      drawn++;
    }
    ctx.stroke();
    // The fibre, a dot at the end of the beta arm.
    ctx.beginPath();
    for (let i = 0; i < frame.n && i < n; i++) {
      if (frame.look[i] !== c) continue;
      const x = T.x(p(frame.pos[4 * i + 2])), y = T.y(p(frame.pos[4 * i + 3]));
      ctx.moveTo(x + w, y);
      ctx.arc(x, y, w, 0, 2 * Math.PI);
    }
    ctx.fill();
  }
  view.drawn = drawn;
  canvas.dataset.drawn = String(drawn);
  canvas.dataset.collided = String(view.counts.collided || 0);
  // Contacts flash where they happen: between the two fibres.
  if (frame.touching.length && Math.floor(performance.now() / 250) % 2 === 0) {
    ctx.strokeStyle = "#ffe066";
    ctx.lineWidth = Math.max(2, T.s * 0.8);
    ctx.beginPath();
    for (const [a, b] of frame.touching) {
      const x = (p(frame.pos[4 * a + 2]) + p(frame.pos[4 * b + 2])) / 2;
      const y = (p(frame.pos[4 * a + 3]) + p(frame.pos[4 * b + 3])) / 2;
      const rr = Math.max(6, T.s * 6);
      ctx.moveTo(T.x(x) + rr, T.y(y));
      ctx.arc(T.x(x), T.y(y), rr, 0, 2 * Math.PI);
    }
    ctx.stroke();
  }
}

function loop() {
  if (dirty || (frame && frame.touching.length)) { draw(); dirty = false; }
  requestAnimationFrame(loop);
}
requestAnimationFrame(loop);

// Frames received per second, for the person watching (and the test's report).
let lastFrames = 0;
setInterval(() => {
  view.rate = view.frames - lastFrames;
  lastFrames = view.frames;
  $("rate").textContent = `${view.rate} frames/s`;
}, 1000);

canvas.addEventListener("mousemove", (ev) => {
  const tip = $("tip");
  if (!layout) return;
  const T = transform(), dpr = window.devicePixelRatio || 1;
  const x = T.ix(ev.offsetX * dpr), y = T.iy(ev.offsetY * dpr);
  let best = -1, bd = Infinity;
  for (let i = 0; i < layout.ids.length; i++) {
    const d = (layout.cx[i] - x) ** 2 + (layout.cy[i] - y) ** 2;
    if (d < bd) { bd = d; best = i; }
  }
  if (best < 0 || bd > layout.reach ** 2) { tip.style.display = "none"; return; }
  const look = frame ? LOOKS[frame.look[best]][0] : "";
  const unknown = tracked && (tracked.flags[best] & 2) ? ", UNKNOWN to the controller" : "";
  tip.textContent = `FPU ${layout.ids[best]} (driver ${best}): ${look}${unknown}`;
  tip.style.left = ev.offsetX + 12 + "px";
  tip.style.top = ev.offsetY + 12 + "px";
  tip.style.display = "block";
});

function connect() {
  const params = new URLSearchParams(location.search);
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => {
    $("status").textContent = "";
    // ?speed=X in the address picks the speed before the run starts.
    if (params.has("speed")) ws.send(JSON.stringify({ speed: Number(params.get("speed")) }));
  };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") { onText(JSON.parse(ev.data)); return; }
    const kind = new Uint8Array(ev.data, 0, 1)[0];
    if (kind === 1) onFrame(parseFrame(ev.data));
    else if (kind === 2) { tracked = parseTracked(ev.data); dirty = true; }
  };
  ws.onclose = () => { if (!view.ended) $("status").textContent = "disconnected (the run is over or the process stopped)"; };
  $("speed").onchange = () => ws.send(JSON.stringify({ speed: Number($("speed").value) }));
}
connect();
