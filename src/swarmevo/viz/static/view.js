// swarmevo view: draws the frames of the view server (swarmevo/viz/view.py) on a canvas.
// Plain JavaScript, no build step. What is drawn follows swarmevo/viz/scene.py (docs/spec.md
// section 4): walls extruded outwards, boxes, stations in their current colour with a supply
// ring, robots with heading tick, view cone and proximity rays; migrations flash as lines.
"use strict";

const PX_PER_M = 200, MARGIN = 0.15, WALL = 0.04, CONE = 0.35, FLASH_MS = 700;
const FLOOR = "rgb(237,237,230)", SUPPLY = "rgb(255,179,0)", TRACK = "rgb(191,191,191)";

const view = {
  messages: 0, frames: 0, draws: 0, tick: null, frame: null, hello: null, status: null,
  error: null, flashes: [], perf: [], paused: false, speed: 1, connected: false,
  // scene point (m) -> canvas pixel (column, row): the same map as swarmevo.viz.scene_pixel
  toPixel(x, y) {
    const h = this.frame ? this.frame.scene.height : 2;
    return [(x + MARGIN) * PX_PER_M, (h + MARGIN - y) * PX_PER_M];
  },
  // [r, g, b] of the canvas pixel at scene point (x, y)
  pixel(x, y) {
    const [c, r] = this.toPixel(x, y);
    const d = arena.getContext("2d").getImageData(Math.floor(c), Math.floor(r), 1, 1).data;
    return [d[0], d[1], d[2]];
  },
};
window.swarmView = view;

const arena = document.getElementById("arena");
const chart = document.getElementById("chart");
const $ = (id) => document.getElementById(id);
let dirty = false, socket = null;

function rgb(c) {
  const f = (v) => Math.round(Math.min(Math.max(v, 0), 1) * 255);
  return `rgb(${f(c[0])},${f(c[1])},${f(c[2])})`;
}

function say(text) {
  const box = $("message");
  view.status = text || null;
  box.hidden = !text;
  box.textContent = text || "";
}

// -- the socket -----------------------------------------------------------------------
function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  socket = new WebSocket(`${proto}//${location.host}/ws`);
  socket.onopen = () => { view.connected = true; };
  socket.onmessage = (ev) => {
    let m;
    try { m = JSON.parse(ev.data); } catch (e) { return; }
    view.messages += 1;
    if (m.t === "hello") hello(m);
    else if (m.t === "frame") frame(m);
    else if (m.t === "history") { view.perf = m.perf.slice(); drawChart(); }
    else if (m.t === "status") say(m.message);
  };
  socket.onclose = () => {
    view.connected = false;
    view.error = "lost the connection to the view server (is `swarmevo view` still running?)";
    say(view.error);
  };
}

function send(cmd) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(cmd));
}

function hello(m) {
  view.hello = m;
  $("label").textContent = m.label;
  $("note").textContent = m.note;
  $("chart-title").textContent = m.chart;
  const sel = $("speed");
  sel.innerHTML = "";
  for (const s of m.speeds) {
    const o = document.createElement("option");
    o.value = s; o.textContent = `${s}×`;
    sel.appendChild(o);
  }
  sel.value = m.speed;
  sel.disabled = !m.controls.speed;
  sel.title = m.controls.speed ? "multiples of real time (50 ticks per second)"
    : "a watched server runs at its own speed";
  setPaused(m.paused);
}

function setPaused(p) {
  view.paused = p;
  $("play").textContent = p ? "play" : "pause";
}

function frame(m) {
  view.frames += 1;
  view.frame = m;
  view.tick = m.tick;
  if (m.paused !== undefined) setPaused(m.paused);
  if (m.speed !== undefined && m.speed !== null) {
    view.speed = m.speed;
    if (document.activeElement !== $("speed")) $("speed").value = m.speed;
  }
  const now = performance.now();
  for (const p of m.migrations || []) view.flashes.push({ pair: p, until: now + FLASH_MS });
  if (view.flashes.length > 200) view.flashes.splice(0, view.flashes.length - 200);
  if (m.perf && m.perf.length) {
    view.perf.push(...m.perf);
    if (view.perf.length > 5000) view.perf.splice(0, view.perf.length - 5000);
    drawChart();
  }
  dirty = true;
}

$("play").onclick = () => {
  const p = !view.paused;
  setPaused(p);
  send({ cmd: p ? "pause" : "play" });
};
$("speed").onchange = (ev) => send({ cmd: "speed", value: parseFloat(ev.target.value) });
document.addEventListener("keydown", (ev) => {
  if (ev.code === "Space" && ev.target === document.body) { ev.preventDefault(); $("play").click(); }
});

// -- drawing --------------------------------------------------------------------------
function draw() {
  const m = view.frame;
  if (!m) return;
  const s = m.scene, ctx = arena.getContext("2d");
  const W = Math.round((s.width + 2 * MARGIN) * PX_PER_M);
  const H = Math.round((s.height + 2 * MARGIN) * PX_PER_M);
  if (arena.width !== W || arena.height !== H) { arena.width = W; arena.height = H; }
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "white";
  ctx.fillRect(0, 0, W, H);
  // scene metres -> pixels, y up
  ctx.setTransform(PX_PER_M, 0, 0, -PX_PER_M, MARGIN * PX_PER_M, (s.height + MARGIN) * PX_PER_M);
  ctx.fillStyle = FLOOR;
  ctx.fillRect(0, 0, s.width, s.height);
  const px = 1 / PX_PER_M;

  // view cones, clipped to the floor: a robot sees nothing beyond the walls
  ctx.save();
  ctx.beginPath(); ctx.rect(0, 0, s.width, s.height); ctx.clip();
  for (const r of s.robots) {
    ctx.beginPath();
    ctx.moveTo(r.x, r.y);
    ctx.arc(r.x, r.y, CONE, r.heading - r.fov / 2, r.heading + r.fov / 2);
    ctx.closePath();
    ctx.fillStyle = "rgba(255,217,51,0.22)";
    ctx.fill();
    ctx.strokeStyle = "rgba(204,153,0,0.6)"; ctx.lineWidth = 0.5 * px; ctx.stroke();
  }
  ctx.restore();

  // walls: each stripe segment as a band outside the arena
  const cx = s.width / 2, cy = s.height / 2;
  for (const w of s.walls) {
    const dx = w.x1 - w.x0, dy = w.y1 - w.y0, len = Math.hypot(dx, dy);
    if (!len) continue;
    let nx = -dy / len, ny = dx / len;
    if (nx * ((w.x0 + w.x1) / 2 - cx) + ny * ((w.y0 + w.y1) / 2 - cy) < 0) { nx = -nx; ny = -ny; }
    ctx.beginPath();
    ctx.moveTo(w.x0, w.y0); ctx.lineTo(w.x1, w.y1);
    ctx.lineTo(w.x1 + nx * WALL, w.y1 + ny * WALL); ctx.lineTo(w.x0 + nx * WALL, w.y0 + ny * WALL);
    ctx.closePath();
    ctx.fillStyle = rgb(w.color); ctx.fill();
  }
  for (const b of s.boxes) {
    ctx.fillStyle = rgb(b.color);
    ctx.fillRect(b.x0, b.y0, b.x1 - b.x0, b.y1 - b.y0);
  }

  // migrations: a fading line between the two robots of each encounter
  const now = performance.now();
  view.flashes = view.flashes.filter((f) => f.until > now);
  for (const f of view.flashes) {
    const a = s.robots[f.pair[0]], b = s.robots[f.pair[1]];
    if (!a || !b) continue;
    ctx.beginPath(); ctx.moveTo(a.x, a.y); ctx.lineTo(b.x, b.y);
    ctx.strokeStyle = `rgba(200,0,200,${Math.max(0, (f.until - now) / FLASH_MS).toFixed(3)})`;
    ctx.lineWidth = 4 * px; ctx.stroke();
  }

  // proximity rays from the rim, to the hit point when something is in range
  for (const r of s.robots) {
    const angles = r.proximity_angles.length ? r.proximity_angles : [0.4189, 0, -0.4189];
    const vals = r.sensors.length >= angles.length ? r.sensors.slice(-angles.length)
      : angles.map(() => 0);
    angles.forEach((ang, k) => {
      const a = r.heading + ang, ux = Math.cos(a), uy = Math.sin(a);
      const v = Math.min(Math.max(vals[k], 0), 1);
      const d = v > 0 ? (1 - v) * r.proximity_range : r.proximity_range;
      const sx = r.x + r.radius * ux, sy = r.y + r.radius * uy;
      ctx.beginPath(); ctx.moveTo(sx, sy); ctx.lineTo(sx + d * ux, sy + d * uy);
      ctx.strokeStyle = v > 0 ? "rgba(217,26,26,0.9)" : "rgba(77,77,77,0.6)";
      ctx.lineWidth = 1 * px; ctx.stroke();
    });
  }

  // stations in their current colour (docs/spec.md §4.5), supply ring from 12 o'clock
  for (const st of s.stations) {
    const frac = Math.min(Math.max(st.supply / (st.max_supply || 1), 0), 1);
    const R = st.radius * 1.45, w = st.radius * 0.3;
    ctx.lineWidth = w;
    ctx.beginPath(); ctx.arc(st.x, st.y, R - w / 2, 0, 2 * Math.PI);
    ctx.strokeStyle = TRACK; ctx.stroke();
    if (frac > 0) {
      ctx.beginPath(); ctx.arc(st.x, st.y, R - w / 2, Math.PI / 2, Math.PI / 2 - 2 * Math.PI * frac, true);
      ctx.strokeStyle = SUPPLY; ctx.stroke();
    }
    ctx.beginPath(); ctx.arc(st.x, st.y, st.radius, 0, 2 * Math.PI);
    ctx.fillStyle = rgb(st.color); ctx.fill();
    ctx.strokeStyle = "rgb(77,77,77)"; ctx.lineWidth = 0.6 * px; ctx.stroke();
  }

  // robots: a disc, a white heading tick from 40 % of the radius (the centre keeps its colour)
  for (const r of s.robots) {
    ctx.beginPath(); ctx.arc(r.x, r.y, r.radius, 0, 2 * Math.PI);
    ctx.fillStyle = rgb(r.color); ctx.fill();
    const hx = Math.cos(r.heading), hy = Math.sin(r.heading);
    ctx.beginPath();
    ctx.moveTo(r.x + 0.4 * r.radius * hx, r.y + 0.4 * r.radius * hy);
    ctx.lineTo(r.x + r.radius * hx, r.y + r.radius * hy);
    ctx.strokeStyle = "white"; ctx.lineWidth = 1.5 * px; ctx.stroke();
  }

  // text in pixel space
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.font = "11px sans-serif"; ctx.fillStyle = "rgb(0,0,128)";
  ctx.textAlign = "right"; ctx.textBaseline = "top";
  s.robots.forEach((r, i) => {
    const [c, row] = view.toPixel(r.x - r.radius * 1.2, r.y - r.radius * 1.2);
    ctx.fillText(String(i), c, row);
  });
  ctx.fillStyle = "rgb(51,51,51)"; ctx.textAlign = "left"; ctx.textBaseline = "bottom";
  for (const st of s.stations) {
    const R = st.radius * 1.45;
    const [c, row] = view.toPixel(st.x + R * 0.8, st.y + R * 0.8);
    ctx.fillText(st.occupant === null ? `${st.supply}` : `${st.supply}*`, c, row);
  }
  ctx.fillStyle = "black"; ctx.textBaseline = "middle"; ctx.font = "12px sans-serif";
  ctx.fillText(`tick ${m.tick.toLocaleString("en")} (${(m.tick / 50).toFixed(1)} s)`,
    MARGIN * PX_PER_M, MARGIN * PX_PER_M * 0.45);
  ctx.textAlign = "right";
  ctx.fillText(`dispensed ${m.dispensed}`, (s.width + MARGIN) * PX_PER_M, MARGIN * PX_PER_M * 0.45);
  view.draws += 1;
}

function panel() {
  const m = view.frame;
  if (!m) return;
  const end = view.hello && view.hello.end ? ` of ${view.hello.end.toLocaleString("en")}` : "";
  $("tick").textContent = `tick ${m.tick.toLocaleString("en")}${end}` + (m.finished ? " (end)" : "");
  $("dispensed").textContent = `points dispensed so far: ${m.dispensed}`;
  const body = $("robots").tBodies[0];
  const n = m.scene.robots.length;
  while (body.rows.length > n) body.deleteRow(-1);
  while (body.rows.length < n) { const tr = body.insertRow(); for (let k = 0; k < 4; k++) tr.insertCell(); }
  for (let i = 0; i < n; i++) {
    const cells = body.rows[i].cells, isl = (m.islands || [])[i] || {};
    const score = m.scores[i];
    cells[0].textContent = isl.live === false ? `${i} (no brain)` : String(i);
    cells[1].textContent = score === undefined ? "–" : score.toFixed(score % 1 ? 2 : 0);
    cells[2].textContent = isl.best === null || isl.best === undefined ? "–" : isl.best.toFixed(2);
    cells[3].textContent = isl.size === null || isl.size === undefined ? "–" : String(isl.size);
  }
}

function drawChart() {
  const ctx = chart.getContext("2d"), W = chart.width, H = chart.height;
  const L = 44, R = 10, T = 10, B = 28;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "white"; ctx.fillRect(0, 0, W, H);
  ctx.strokeStyle = "#999"; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.moveTo(L, T); ctx.lineTo(L, H - B); ctx.lineTo(W - R, H - B); ctx.stroke();
  const pts = view.perf;
  ctx.fillStyle = "#555"; ctx.font = "11px sans-serif";
  if (!pts.length) {
    ctx.textAlign = "center"; ctx.fillText("no window finished yet", (L + W - R) / 2, H / 2);
    return;
  }
  const x0 = Math.min(0, pts[0][0]), x1 = Math.max(pts[pts.length - 1][0], x0 + 1);
  const y1 = Math.max(1, ...pts.map((p) => p[1]));
  const X = (x) => L + (x - x0) / (x1 - x0) * (W - L - R);
  const Y = (y) => H - B - y / y1 * (H - T - B);
  ctx.textAlign = "right"; ctx.textBaseline = "middle";
  ctx.fillText(String(y1), L - 4, Y(y1)); ctx.fillText("0", L - 4, Y(0));
  ctx.textAlign = "center"; ctx.textBaseline = "top";
  ctx.fillText(`tick ${x1.toLocaleString("en")}`, W - R - 40, H - B + 6);
  ctx.strokeStyle = "rgb(40,90,200)"; ctx.lineWidth = 2;
  ctx.beginPath();
  pts.forEach((p, k) => (k ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
  ctx.stroke();
  ctx.fillStyle = "rgb(40,90,200)";
  for (const p of pts) { ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), 2.5, 0, 2 * Math.PI); ctx.fill(); }
}

// redraw on every animation frame that has news (and while migration lines fade)
let rateFrom = performance.now(), rateDraws = 0;
function loop(now) {
  if (dirty || view.flashes.length) {
    dirty = false;
    draw();
    panel();
    rateDraws += 1;
  }
  if (now - rateFrom >= 1000) {
    $("rate").textContent = `${Math.round(rateDraws * 1000 / (now - rateFrom))} fps`;
    rateFrom = now; rateDraws = 0;
  }
  requestAnimationFrame(loop);
}
view.redraw = () => { draw(); panel(); };  // draw the last frame now (tests read pixels)
drawChart();
connect();
requestAnimationFrame(loop);
