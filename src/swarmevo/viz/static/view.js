// swarmevo view: draws the frames of the view server (swarmevo/viz/view.py) on a canvas.
// Plain JavaScript, no build step. What is drawn follows swarmevo/viz/scene.py (docs/spec.md
// section 4): walls extruded outwards, boxes, stations in their current colour with a supply
// ring, robots with heading tick, view cone and proximity rays; migrations flash as lines.
// A page opened with the run's token (?token=... in the URL the command prints) controls the
// run; any other page watches, and its pause freezes its own picture only.
"use strict";

const MARGIN = 0.15, WALL = 0.04, CONE = 0.35, FLASH_MS = 700;
const FLOOR = "rgb(237,237,230)", SUPPLY = "rgb(255,179,0)", TRACK = "rgb(191,191,191)";
const SELECTED = "rgb(255,0,128)";
const INPUTS = ["L R", "L G", "L B", "M R", "M G", "M B", "R R", "R G", "R B",
  "prox L", "prox F", "prox R"];  // docs/spec.md section 4 "Input order"
const OUTPUTS = ["left motor", "right motor"];
const TOKEN = new URLSearchParams(location.search).get("token");

const arena = document.getElementById("arena");
const chart = document.getElementById("chart");
const $ = (id) => document.getElementById(id);

const view = {
  messages: 0, frames: 0, draws: 0, tick: null, frame: null, hello: null, status: null,
  error: null, flashes: [], perf: [], paused: false, localPaused: false, held: null,
  speed: 1, connected: false, control: false, selected: null, detail: null, genome: null,
  details: 0,
  // the camera: the scene point at the canvas centre and the zoom over "whole arena"
  cx: null, cy: null, zoom: 1,
  scale() {  // canvas pixels per metre now
    const s = this.frame ? this.frame.scene : { width: 2, height: 2 };
    const fit = Math.min(arena.width / (s.width + 2 * MARGIN), arena.height / (s.height + 2 * MARGIN));
    return fit * this.zoom;
  },
  centre() {
    const s = this.frame ? this.frame.scene : { width: 2, height: 2 };
    return [this.cx === null ? s.width / 2 : this.cx, this.cy === null ? s.height / 2 : this.cy];
  },
  // scene point (m) -> canvas pixel (column, row), y up in the scene, down on the canvas
  toPixel(x, y) {
    const k = this.scale(), [cx, cy] = this.centre();
    return [arena.width / 2 + (x - cx) * k, arena.height / 2 - (y - cy) * k];
  },
  fromPixel(c, r) {
    const k = this.scale(), [cx, cy] = this.centre();
    return [cx + (c - arena.width / 2) / k, cy - (r - arena.height / 2) / k];
  },
  // [r, g, b] of the canvas pixel at scene point (x, y)
  pixel(x, y) {
    const [c, r] = this.toPixel(x, y);
    const d = arena.getContext("2d").getImageData(Math.floor(c), Math.floor(r), 1, 1).data;
    return [d[0], d[1], d[2]];
  },
  // zoom by f keeping the scene point under canvas pixel (c, r) where it is
  zoomBy(f, c = arena.width / 2, r = arena.height / 2) {
    const [x, y] = this.fromPixel(c, r);
    this.zoom = Math.min(Math.max(this.zoom * f, 0.5), 400);
    const k = this.scale();
    this.cx = x - (c - arena.width / 2) / k;
    this.cy = y + (r - arena.height / 2) / k;
    dirty = true;
  },
  panBy(dc, dr) {
    const k = this.scale(), [cx, cy] = this.centre();
    this.cx = cx - dc / k; this.cy = cy + dr / k;
    dirty = true;
  },
  fit() { this.zoom = 1; this.cx = null; this.cy = null; dirty = true; },
  select(i) {
    const n = this.frame ? this.frame.scene.robots.length : 0;
    this.selected = Number.isInteger(i) && i >= 0 && i < n ? i : null;
    this.detail = null; this.genome = null;
    send({ cmd: "select", robot: this.selected });
    showRobot();
    dirty = true;
  },
  // the robot under canvas pixel (c, r), or null
  robotAt(c, r) {
    if (!this.frame) return null;
    const [x, y] = this.fromPixel(c, r), k = this.scale();
    let best = null, bestD = Infinity;
    this.frame.scene.robots.forEach((o, i) => {
      const d = Math.hypot(o.x - x, o.y - y);
      if (d < bestD && d <= Math.max(o.radius * 1.5, 8 / k)) { best = i; bestD = d; }
    });
    return best;
  },
};
window.swarmView = view;
let dirty = false, socket = null;

function rgb(c) {
  const f = (v) => Math.round(Math.min(Math.max(v, 0), 1) * 255);
  return `rgb(${f(c[0])},${f(c[1])},${f(c[2])})`;
}

function fmt(v, digits = 2) {
  if (v === null || v === undefined) return "–";
  return Number.isInteger(v) ? v.toLocaleString("en") : v.toFixed(digits);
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
  const q = TOKEN ? `?token=${encodeURIComponent(TOKEN)}` : "";
  socket = new WebSocket(`${proto}//${location.host}/ws${q}`);
  socket.onopen = () => { view.connected = true; };
  socket.onmessage = (ev) => {
    let m;
    try { m = JSON.parse(ev.data); } catch (e) { return; }
    view.messages += 1;
    if (m.t === "hello") hello(m);
    else if (m.t === "frame") frame(m);
    else if (m.t === "robot") robotDetail(m);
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
  view.control = !!m.control;
  $("label").textContent = m.label;
  $("note").textContent = m.note;
  $("chart-title").textContent = m.chart.title;
  $("role").textContent = m.mode === "connect" ? "watching (pause freezes this page only)"
    : view.control ? "controlling this run" : "viewer: pause freezes this page only";
  const sel = $("speed");
  sel.innerHTML = "";
  for (const s of m.speeds) {
    const o = document.createElement("option");
    o.value = s; o.textContent = s === "max" ? "max (as fast as it runs)" : `${s}×`;
    sel.appendChild(o);
  }
  sel.value = m.speed;
  sel.disabled = !m.controls.speed;
  sel.title = m.controls.speed ? "multiples of real time (50 ticks per second)"
    : m.mode === "connect" ? "a watched server runs at its own speed"
      : "only the page that started the run (its URL has the token) sets the speed";
  setPaused(m.paused);
  drawChart();
}

function setPaused(p) {
  view.paused = p;
  $("play").textContent = p || view.localPaused ? "play" : "pause";
}

function frame(m) {
  view.frames += 1;
  if (view.localPaused) { view.held = m; return; }  // this page's own pause
  apply(m);
}

function apply(m) {
  view.frame = m;
  view.tick = m.tick;
  if (m.paused !== undefined) setPaused(m.paused);
  if (m.speed !== undefined && m.speed !== null) {
    view.speed = m.speed;
    if (document.activeElement !== $("speed")) $("speed").value = m.speed;
  }
  view.rate = m.rate;
  const now = performance.now();
  for (const p of m.migrations || []) view.flashes.push({ pair: p, until: now + FLASH_MS });
  if (view.flashes.length > 200) view.flashes.splice(0, view.flashes.length - 200);
  if (m.perf && m.perf.length) {
    view.perf.push(...m.perf);
    if (view.perf.length > 5000) view.perf.splice(0, view.perf.length - 5000);
    drawChart();
  }
  if (view.selected !== null && view.selected >= m.scene.robots.length) view.select(null);
  dirty = true;
}

$("play").onclick = () => {
  if (view.control) {
    const p = !view.paused;
    setPaused(p);
    send({ cmd: p ? "pause" : "play" });
    return;
  }
  view.localPaused = !view.localPaused;  // a viewer freezes its own picture only
  if (!view.localPaused && view.held) { apply(view.held); view.held = null; }
  setPaused(view.paused);
};
$("speed").onchange = (ev) => {
  const v = ev.target.value;
  send({ cmd: "speed", value: v === "max" ? "max" : parseFloat(v) });
};
$("zoom-in").onclick = () => view.zoomBy(1.5);
$("zoom-out").onclick = () => view.zoomBy(1 / 1.5);
$("zoom-fit").onclick = () => view.fit();
$("robot-close").onclick = () => view.select(null);
document.addEventListener("keydown", (ev) => {
  if (ev.target !== document.body) return;
  if (ev.code === "Space") { ev.preventDefault(); $("play").click(); }
  else if (ev.key === "+" || ev.key === "=") view.zoomBy(1.5);
  else if (ev.key === "-") view.zoomBy(1 / 1.5);
  else if (ev.key === "0") view.fit();
  else if (ev.key === "Escape") view.select(null);
});

// zoom with the wheel about the pointer; drag to pan; a click (no drag) selects
function canvasPoint(ev) {
  const b = arena.getBoundingClientRect();
  return [(ev.clientX - b.left) * arena.width / b.width, (ev.clientY - b.top) * arena.height / b.height];
}
arena.addEventListener("wheel", (ev) => {
  ev.preventDefault();
  const [c, r] = canvasPoint(ev);
  view.zoomBy(Math.exp(-ev.deltaY * 0.0015), c, r);
}, { passive: false });
let drag = null;
arena.addEventListener("pointerdown", (ev) => {
  drag = { at: canvasPoint(ev), moved: 0 };
  arena.setPointerCapture(ev.pointerId);
});
arena.addEventListener("pointermove", (ev) => {
  if (!drag) return;
  const p = canvasPoint(ev);
  const dc = p[0] - drag.at[0], dr = p[1] - drag.at[1];
  drag.moved += Math.abs(dc) + Math.abs(dr);
  if (drag.moved > 4) view.panBy(dc, dr);
  drag.at = p;
});
arena.addEventListener("pointerup", (ev) => {
  if (drag && drag.moved <= 4) {
    const [c, r] = canvasPoint(ev);
    view.select(view.robotAt(c, r));
  }
  drag = null;
});

// -- drawing the arena ------------------------------------------------------------------
function fitCanvas() {
  const box = $("stage");
  const W = Math.max(100, box.clientWidth), H = Math.max(100, box.clientHeight);
  if (arena.width !== W || arena.height !== H) { arena.width = W; arena.height = H; }
}

let sized = false;  // the canvas matches its box (checked again when the box resizes)
new ResizeObserver(() => { sized = false; dirty = true; }).observe($("stage"));

function draw() {
  const m = view.frame;
  if (!m) return;
  if (!sized) { fitCanvas(); sized = true; }  // reading the box's size forces a layout
  const s = m.scene, ctx = arena.getContext("2d"), W = arena.width, H = arena.height;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "white";
  ctx.fillRect(0, 0, W, H);
  const k = view.scale(), [cx, cy] = view.centre();
  // scene metres -> pixels, y up
  ctx.setTransform(k, 0, 0, -k, W / 2 - cx * k, H / 2 + cy * k);
  ctx.fillStyle = FLOOR;
  ctx.fillRect(0, 0, s.width, s.height);
  const px = 1 / k;
  const rr = (r) => Math.max(r.radius, 2.5 * px);  // tiny robots stay visible zoomed out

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
  const mx = s.width / 2, my = s.height / 2;
  for (const w of s.walls) {
    const dx = w.x1 - w.x0, dy = w.y1 - w.y0, len = Math.hypot(dx, dy);
    if (!len) continue;
    let nx = -dy / len, ny = dx / len;
    if (nx * ((w.x0 + w.x1) / 2 - mx) + ny * ((w.y0 + w.y1) / 2 - my) < 0) { nx = -nx; ny = -ny; }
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
    angles.forEach((ang, j) => {
      const a = r.heading + ang, ux = Math.cos(a), uy = Math.sin(a);
      const v = Math.min(Math.max(vals[j], 0), 1);
      const d = v > 0 ? (1 - v) * r.proximity_range : r.proximity_range;
      const sx = r.x + r.radius * ux, sy = r.y + r.radius * uy;
      ctx.beginPath(); ctx.moveTo(sx, sy); ctx.lineTo(sx + d * ux, sy + d * uy);
      ctx.strokeStyle = v > 0 ? "rgba(217,26,26,0.9)" : "rgba(77,77,77,0.6)";
      ctx.lineWidth = 1 * px; ctx.stroke();
    });
  }

  // stations in their current colour (docs/spec.md section 4.5), supply ring from 12 o'clock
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
    const rad = rr(r);
    ctx.beginPath(); ctx.arc(r.x, r.y, rad, 0, 2 * Math.PI);
    ctx.fillStyle = rgb(r.color); ctx.fill();
    const hx = Math.cos(r.heading), hy = Math.sin(r.heading);
    ctx.beginPath();
    ctx.moveTo(r.x + 0.4 * rad * hx, r.y + 0.4 * rad * hy);
    ctx.lineTo(r.x + rad * hx, r.y + rad * hy);
    ctx.strokeStyle = "white"; ctx.lineWidth = 1.5 * px; ctx.stroke();
  }
  const sel = view.selected !== null ? s.robots[view.selected] : null;
  if (sel) {
    ctx.beginPath(); ctx.arc(sel.x, sel.y, rr(sel) * 1.9 + 2 * px, 0, 2 * Math.PI);
    ctx.strokeStyle = SELECTED; ctx.lineWidth = 2 * px; ctx.stroke();
  }

  // text in pixel space; numbers only where there is room for them (zoom in for more)
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.font = "11px sans-serif"; ctx.fillStyle = "rgb(0,0,128)";
  ctx.textAlign = "right"; ctx.textBaseline = "top";
  const roomy = s.robots.length <= 16 || k * s.robots[0].radius >= 6;
  s.robots.forEach((r, i) => {
    if (!roomy && i !== view.selected) return;
    const [c, row] = view.toPixel(r.x - r.radius * 1.2, r.y - r.radius * 1.2);
    ctx.fillText(String(i), c, row);
  });
  if (s.stations.length <= 16 || k * s.stations[0].radius >= 6) {
    ctx.fillStyle = "rgb(51,51,51)"; ctx.textAlign = "left"; ctx.textBaseline = "bottom";
    for (const st of s.stations) {
      const R = st.radius * 1.45;
      const [c, row] = view.toPixel(st.x + R * 0.8, st.y + R * 0.8);
      ctx.fillText(st.occupant === null ? `${st.supply}` : `${st.supply}*`, c, row);
    }
  }
  // a scale bar (1 m or what fits) at the lower right, over the margin
  const bar = [10, 5, 2, 1, 0.5, 0.2, 0.1, 0.05].find((b) => b * k <= W / 5) || 0.05;
  const bx = W - 50 - bar * k;
  ctx.fillStyle = "rgba(255,255,255,0.8)"; ctx.fillRect(bx - 4, H - 18, bar * k + 50, 16);
  ctx.strokeStyle = "black"; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(bx, H - 8); ctx.lineTo(bx + bar * k, H - 8); ctx.stroke();
  ctx.fillStyle = "black"; ctx.textAlign = "left"; ctx.textBaseline = "middle";
  ctx.fillText(`${bar} m`, bx + bar * k + 4, H - 10);
  ctx.font = "12px sans-serif"; ctx.textBaseline = "top";
  ctx.fillText(`tick ${m.tick.toLocaleString("en")} (${(m.tick / 50).toFixed(1)} s)`, 8, 6);
  ctx.fillText(`dispensed ${m.dispensed.toLocaleString("en")}` +
    (view.zoom !== 1 ? `   zoom ${view.zoom.toFixed(1)}×` : ""), 8, 22);
  view.draws += 1;
}

// -- the side panel ---------------------------------------------------------------------
function panel() {
  const m = view.frame;
  if (!m) return;
  const end = view.hello && view.hello.end ? ` of ${view.hello.end.toLocaleString("en")}` : "";
  $("tick").textContent = `tick ${m.tick.toLocaleString("en")}${end}` + (m.finished ? " (end)" : "")
    + (view.localPaused ? " (this page paused)" : "");
  $("dispensed").textContent = `points dispensed so far: ${m.dispensed.toLocaleString("en")}`;
  const body = $("robots").tBodies[0];
  const n = m.scene.robots.length;
  while (body.rows.length > n) body.deleteRow(-1);
  while (body.rows.length < n) {
    const tr = body.insertRow(), i = body.rows.length - 1;
    for (let j = 0; j < 4; j++) tr.insertCell();
    tr.onclick = () => view.select(view.selected === i ? null : i);
  }
  for (let i = 0; i < n; i++) {
    const row = body.rows[i], cells = row.cells, isl = (m.islands || [])[i] || {};
    const score = m.scores[i];
    row.className = i === view.selected ? "selected" : "";
    cells[0].textContent = isl.live === false ? `${i} (no brain)` : String(i);
    cells[1].textContent = score === undefined ? "–" : score.toFixed(score % 1 ? 2 : 0);
    cells[2].textContent = isl.best === null || isl.best === undefined ? "–" : isl.best.toFixed(2);
    cells[3].textContent = isl.size === null || isl.size === undefined ? "–" : String(isl.size);
  }
  if (view.selected !== null) showRobot();
}

function barRow(body, label, value, lo, hi) {
  const tr = body.insertRow();
  tr.insertCell().textContent = label;
  tr.insertCell().textContent = value === null || value === undefined ? "–" : value.toFixed(3);
  const cell = tr.insertCell(); cell.className = "bar";
  const span = document.createElement("span");
  const v = value === null || value === undefined ? 0 : Math.min(Math.max(value, lo), hi);
  span.style.width = `${Math.round(Math.abs(v) / Math.max(hi, -lo) * 70)}px`;
  if (v < 0) span.className = "neg";
  cell.appendChild(span);
}

function showRobot() {
  const box = $("robot"), i = view.selected, m = view.frame;
  box.hidden = i === null || !m;
  if (box.hidden) return;
  const r = m.scene.robots[i], d = view.detail && view.detail.robot === i ? view.detail : null;
  const isl = (m.islands || [])[i] || {};
  $("robot-title").textContent = `robot ${i}`;
  $("robot-summary").textContent = `at (${r.x.toFixed(2)}, ${r.y.toFixed(2)}) m, heading ` +
    `${((r.heading * 180 / Math.PI) % 360 + 360) % 360 | 0}°, score ${fmt(m.scores[i])}` +
    (isl.live === false ? ", no brain connected" : "");
  const sensors = $("sensors").tBodies[0], outputs = $("outputs").tBodies[0];
  sensors.innerHTML = ""; outputs.innerHTML = "";
  // docs/spec.md section 4 "Input order": camera left/middle/right R, G, B, proximity L, F, R
  const sv = d ? d.sensors : r.sensors;
  const rows = [["left", 0], ["middle", 3], ["right", 6], ["prox L F R", 9]];
  for (const [name, at] of rows) {
    const tr = sensors.insertRow();
    tr.insertCell().textContent = name;
    for (let j = 0; j < 3; j++) {
      const v = sv[at + j], cell = tr.insertCell();
      cell.textContent = v === undefined ? "–" : v.toFixed(2);
      cell.title = INPUTS[at + j];
      cell.className = "sensor";
      const a = v === undefined ? 0 : Math.min(Math.max(v, 0), 1);
      const tint = at === 9 ? [217, 26, 26] : [[220, 0, 0], [0, 170, 0], [0, 0, 230]][j];
      cell.style.background = `rgba(${tint[0]},${tint[1]},${tint[2]},${(0.6 * a).toFixed(3)})`;
    }
  }
  const ov = d && d.outputs ? d.outputs : null;
  OUTPUTS.forEach((name, j) => barRow(outputs, name, ov ? ov[j] : null, -1, 1));
  let text;
  if (d && d.island) {
    const f = d.island.fitness.filter((v) => v !== null);
    text = `island: ${d.island.mu} members, best fitness ${fmt(d.island.best)}, ` +
      `mean ${f.length ? fmt(f.reduce((a, b) => a + b, 0) / f.length) : "–"}; sizes ` +
      `${Math.min(...d.island.sizes)}–${Math.max(...d.island.sizes)} genes`;
  } else if (view.hello && view.hello.mode === "connect") {
    text = "island: in the remote robot brain (not published)";
  } else {
    text = "island: none (a fixed controller, no evolution)";
  }
  $("island").textContent = text;
  drawGenome();
}

function robotDetail(m) {
  if (m.robot !== view.selected) return;
  view.details += 1;
  if (m.missing) { view.detail = null; return; }
  if (m.genome !== "same") view.genome = m.genome;
  view.detail = m;
  showRobot();
}

// the genome the robot runs, laid out as in the paper's Fig. 3 (swarmevo.viz.network)
function drawGenome() {
  const c = $("genome"), ctx = c.getContext("2d"), g = view.genome;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "white"; ctx.fillRect(0, 0, c.width, c.height);
  ctx.fillStyle = "#555"; ctx.font = "11px sans-serif"; ctx.textAlign = "center";
  if (!g) {
    const why = view.hello && view.hello.mode === "connect"
      ? "the genome lives in the remote robot brain" : "no genome yet";
    ctx.fillText(why, c.width / 2, c.height / 2);
    $("genome-title").textContent = "genome";
    return;
  }
  $("genome-title").textContent = `genome: ${g.genes} genes (${g.hidden} hidden neurons, ` +
    `${g.n_links} links); blue +, red −, grey dashed: dangling`;
  const xs = g.nodes.map((n) => n.x), ys = g.nodes.map((n) => n.y);
  const x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
  const L = 44, R = 70, T = 10, B = 10;
  const k = Math.min((c.width - L - R) / Math.max(x1 - x0, 1), (c.height - T - B) / Math.max(y1 - y0, 1));
  const P = (n) => [L + (n.x - x0) * k, T + (y1 - n.y) * k];
  const at = new Map(g.nodes.map((n) => [n.id, n]));
  const wmax = Math.max(1e-9, ...g.links.map((l) => Math.abs(l[2])));
  for (const [src, dst, w, dangling] of g.links) {
    const a = at.get(src), b = at.get(dst);
    if (!a || !b) continue;
    const [ax, ay] = P(a), [bx, by] = P(b);
    ctx.beginPath();
    ctx.setLineDash(dangling ? [3, 3] : []);
    if (src === dst) ctx.arc(ax, ay - 7, 6, 0, 2 * Math.PI);
    else {
      // bend to the right of the direction of travel, so a -> b and b -> a differ
      const mx = (ax + bx) / 2 + (by - ay) * 0.15, my = (ay + by) / 2 - (bx - ax) * 0.15;
      ctx.moveTo(ax, ay); ctx.quadraticCurveTo(mx, my, bx, by);
    }
    ctx.strokeStyle = dangling ? "rgba(140,140,140,0.8)" : w >= 0 ? "rgba(31,102,204,0.75)"
      : "rgba(217,38,38,0.75)";
    ctx.lineWidth = 0.5 + 2.5 * Math.abs(w) / wmax;
    ctx.stroke();
  }
  ctx.setLineDash([]);
  const ins = [], outs = [];
  for (const n of g.nodes) {
    const [x, y] = P(n);
    ctx.beginPath(); ctx.arc(x, y, 3.5, 0, 2 * Math.PI);
    ctx.fillStyle = n.kind === "input" ? "rgb(230,230,230)" : n.kind === "output" ? "rgb(255,220,150)"
      : n.kind === "ghost" ? "white" : "rgb(200,225,255)";
    ctx.fill(); ctx.strokeStyle = "#444"; ctx.lineWidth = 1; ctx.stroke();
    if (n.kind === "input") ins.push([n, x, y]);
    if (n.kind === "output") outs.push([n, x, y]);
  }
  ctx.fillStyle = "#333"; ctx.font = "10px sans-serif"; ctx.textBaseline = "middle";
  ctx.textAlign = "right";
  ins.forEach(([n, x, y], j) => ctx.fillText(INPUTS[j] || `in ${j}`, x - 6, y));
  ctx.textAlign = "left";
  outs.forEach(([n, x, y], j) => ctx.fillText(OUTPUTS[j] || `out ${j}`, x + 6, y));
}

// -- the performance chart --------------------------------------------------------------
function niceStep(span, n) {
  const raw = span / Math.max(n, 1), p = Math.pow(10, Math.floor(Math.log10(raw)));
  return [1, 2, 2.5, 5, 10].map((f) => f * p).find((s) => s >= raw) || 10 * p;
}

function short(v) {
  const a = Math.abs(v);
  return a >= 1e6 ? `${+(v / 1e6).toFixed(2)}M` : a >= 1e4 ? `${+(v / 1e3).toFixed(1)}k` : `${+v.toFixed(2)}`;
}

function drawChart() {
  const ctx = chart.getContext("2d"), W = chart.width, H = chart.height;
  const L = 56, R = 12, T = 12, B = 40;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "white"; ctx.fillRect(0, 0, W, H);
  const labels = view.hello ? view.hello.chart : { x: "tick", y: "performance" };
  const pts = view.perf;
  ctx.font = "11px sans-serif"; ctx.fillStyle = "#333";
  // axis titles
  ctx.textAlign = "center"; ctx.textBaseline = "bottom";
  ctx.fillText(labels.x, (L + W - R) / 2, H - 2);
  ctx.save(); ctx.translate(12, (T + H - B) / 2); ctx.rotate(-Math.PI / 2);
  ctx.textBaseline = "middle"; ctx.fillText(labels.y, 0, 0); ctx.restore();
  const x0 = pts.length ? Math.min(0, pts[0][0]) : 0;
  const x1 = pts.length ? Math.max(pts[pts.length - 1][0], x0 + 1) : 1;
  const y1 = Math.max(1, ...pts.map((p) => p[1])), y0 = Math.min(0, ...pts.map((p) => p[1]));
  const X = (x) => L + (x - x0) / (x1 - x0) * (W - L - R);
  const Y = (y) => H - B - (y - y0) / (y1 - y0) * (H - T - B);
  // grid and tick labels
  ctx.strokeStyle = "#e4e4e4"; ctx.lineWidth = 1; ctx.fillStyle = "#555";
  const ys = niceStep(y1 - y0, 4);
  ctx.textAlign = "right"; ctx.textBaseline = "middle";
  for (let y = Math.ceil(y0 / ys) * ys; y <= y1 + 1e-9; y += ys) {
    ctx.beginPath(); ctx.moveTo(L, Y(y)); ctx.lineTo(W - R, Y(y)); ctx.stroke();
    ctx.fillText(short(y), L - 4, Y(y));
  }
  const xs = niceStep(x1 - x0, 4);
  ctx.textAlign = "center"; ctx.textBaseline = "top";
  for (let x = Math.ceil(x0 / xs) * xs; x <= x1 + 1e-9; x += xs) {
    ctx.beginPath(); ctx.moveTo(X(x), T); ctx.lineTo(X(x), H - B); ctx.stroke();
    ctx.fillText(short(x), X(x), H - B + 4);
  }
  ctx.strokeStyle = "#999";
  ctx.beginPath(); ctx.moveTo(L, T); ctx.lineTo(L, H - B); ctx.lineTo(W - R, H - B); ctx.stroke();
  if (!pts.length) {
    ctx.fillStyle = "#777"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
    ctx.fillText("no window finished yet", (L + W - R) / 2, (T + H - B) / 2);
    $("chart-note").textContent = "";
    return;
  }
  ctx.strokeStyle = "rgb(40,90,200)"; ctx.lineWidth = 1.5;
  ctx.beginPath();
  pts.forEach((p, j) => (j ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
  ctx.stroke();
  if (pts.length <= 400) {
    ctx.fillStyle = "rgb(40,90,200)";
    for (const p of pts) { ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), 2.2, 0, 2 * Math.PI); ctx.fill(); }
  }
  const last = pts[pts.length - 1], tail = pts.slice(-10);
  const mean = tail.reduce((a, p) => a + p[1], 0) / tail.length;
  $("chart-note").textContent = `${pts.length} windows; last ${fmt(last[1])} at tick ` +
    `${last[0].toLocaleString("en")}; mean of the last ${tail.length}: ${fmt(mean)}`;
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
    const fps = Math.round(rateDraws * 1000 / (now - rateFrom));
    const r = view.rate;
    $("rate").textContent = (r ? `${Math.round(r).toLocaleString("en")} ticks/s ` +
      `(${(r / 50).toFixed(r >= 500 ? 0 : 1)}× real time), ` : "") + `${fps} fps`;
    rateFrom = now; rateDraws = 0;
  }
  requestAnimationFrame(loop);
}
view.redraw = () => { draw(); panel(); };  // draw the last frame now (tests read pixels)
drawChart();
connect();
requestAnimationFrame(loop);
