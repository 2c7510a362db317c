// uvu view: the clip list and a WebGL player of stick figures (plain WebGL 1, no
// library). Figures come from /api/figure in diameter units, Y up; each panel has its own
// viewport, one camera (orbit, zoom, pan) and one timeline for all of them.
// window.uvu is the page's state, read by the tests (tests/view.py).
"use strict";

const $ = (id) => document.getElementById(id);
const COLOURS = [[47, 111, 176], [217, 98, 43], [58, 154, 91], [128, 79, 168]].map((c) => c.map((x) => x / 255));
const BACKGROUND = [0.98, 0.98, 0.98];

const state = {
  info: null,
  tab: "clips",
  offset: 0,
  limit: 100,
  total: 0,
  rows: [],
  current: null, // the open clip's list entry
  panels: [], // {figure, floor, low, high}
  time: 0, // seconds on the shared timeline
  playing: false,
  speed: 1,
  camera: { azimuth: 0.6, elevation: 0.3, distance: 2.4, pan: [0, 0] },
  draws: 0,
  drawTimes: [],
  started: performance.now(),
  firstPictureMs: null,
  errors: [],
};
window.uvu = state;

async function api(path, params = {}) {
  const url = new URL(path, location.href);
  for (const [k, v] of Object.entries(params)) if (v !== "" && v !== undefined) url.searchParams.set(k, v);
  const response = await fetch(url);
  const body = await response.json();
  if (!response.ok) throw new Error(body.error || response.statusText);
  return body;
}

function status(text) {
  $("status").textContent = text;
  if (text) state.errors.push(text);
}

// ---- the list ----

function filters() {
  const f = { q: $("q").value, offset: state.offset, limit: state.limit };
  for (const k of ["source", "subset", "species", "split", "kind"]) f[k] = $("f-" + k).value;
  return f;
}

async function loadList() {
  const page = await api(state.tab === "clips" ? "/api/clips" : "/api/rejects", filters());
  state.total = page.total;
  state.rows = page.rows;
  const list = $("list");
  list.replaceChildren();
  for (const row of page.rows) {
    const div = document.createElement("div");
    div.className = "row";
    if (state.tab === "clips") {
      div.dataset.id = row.id;
      const aug = row.augmented_from ? ` · ${row.augmentation || "augmented"} from ${row.augmented_from}` : "";
      div.innerHTML = `<div class="id"></div><div class="meta"></div><div class="texts"></div>`;
      div.children[0].textContent = row.id;
      div.children[1].textContent =
        `${row.source} · ${row.species || "-"}/${row.subset || "-"} · ${row.split || "-"} · ` +
        `${row.joints} joints · ${row.frames} frames @ ${row.fps} fps${aug}`;
      div.children[2].textContent = row.texts.join(" | ");
      if (state.current && state.current.id === row.id) div.classList.add("on");
      div.onclick = () => openClip(row);
    } else {
      div.innerHTML = `<div class="id"></div><div class="meta"></div>`;
      div.children[0].textContent = row.raw_path;
      div.children[1].textContent = `${row.stage}: ${row.reason}`;
    }
    list.appendChild(div);
  }
  const last = Math.min(state.offset + state.limit, state.total);
  $("count").textContent = state.total ? `${state.offset + 1}-${last} of ${state.total}` : "none";
  const ids = $("ids");
  ids.replaceChildren();
  if (state.tab === "clips") for (const row of page.rows) ids.appendChild(new Option(row.id));
}

function setTab(tab) {
  state.tab = tab;
  state.offset = 0;
  $("tab-clips").classList.toggle("on", tab === "clips");
  $("tab-rejects").classList.toggle("on", tab === "rejects");
  loadList().catch((e) => status(e.message));
}

// ---- figures ----

function panelOf(figure) {
  const n = figure.parents.length;
  const low = [Infinity, Infinity, Infinity];
  const high = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < figure.positions.length; i += 3) {
    for (let k = 0; k < 3; k++) {
      low[k] = Math.min(low[k], figure.positions[i + k]);
      high[k] = Math.max(high[k], figure.positions[i + k]);
    }
  }
  return { figure, points: n, floor: low[1], low, high };
}

function frameOf(panel, time) {
  const f = panel.figure;
  return Math.max(0, Math.min(f.frames - 1, Math.floor(time * f.fps + 1e-6)));
}

function duration() {
  return Math.max(0, ...state.panels.map((p) => p.figure.frames / p.figure.fps));
}

async function openClip(row) {
  state.current = row;
  for (const div of $("list").children) div.classList.toggle("on", div.dataset.id === row.id);
  status("");
  const figure = await api("/api/figure", { id: row.id, show: "clip" });
  state.panels = [panelOf(figure)];
  state.time = 0;
  const first = state.panels[0].figure;
  $("scrub").max = String(first.frames - 1);
  fillShow();
  if (row.augmented_from) await addPanel("source");
  layoutLabels();
  draw();
}

function fillShow() {
  const show = $("show");
  show.replaceChildren();
  const options = [];
  if (state.info.raw) options.push(["raw", "its raw file"]);
  if (state.current && state.current.augmented_from) options.push(["source", "its source clip"]);
  for (const m of state.info.models) {
    options.push(["model:" + m, "reconstruction by " + m]);
    options.push(["transfer:" + m, "transfer by " + m + " onto the target"]);
  }
  for (const [value, text] of options) show.appendChild(new Option(text, value));
  $("add").disabled = options.length === 0;
}

async function addPanel(show) {
  if (!state.current) return;
  let what = show;
  if (show.startsWith("transfer:")) {
    const target = $("target").value.trim();
    if (!target) return status("give the transfer target's clip id");
    what = `${show}:${target}`;
  }
  try {
    status("computing " + what + " ...");
    const figure = await api("/api/figure", { id: state.current.id, show: what });
    state.panels.push(panelOf(figure));
    status("");
  } catch (e) {
    status(e.message);
  }
  layoutLabels();
  draw();
}

function layoutLabels() {
  const labels = $("labels");
  labels.replaceChildren();
  for (const p of state.panels) {
    const div = document.createElement("div");
    div.textContent = `${p.figure.label} (${p.points} points)`;
    labels.appendChild(div);
  }
}

// ---- WebGL ----

const canvas = $("canvas");
const gl = canvas.getContext("webgl", { preserveDrawingBuffer: true, antialias: true });
const program = gl && link(
  `attribute vec3 position; attribute vec3 colour; uniform mat4 view; uniform float size;
   varying vec3 v_colour;
   void main() { gl_Position = view * vec4(position, 1.0); gl_PointSize = size; v_colour = colour; }`,
  `precision mediump float; varying vec3 v_colour; uniform float disc;
   void main() {
     vec2 d = gl_PointCoord - 0.5;
     if (disc > 0.5 && dot(d, d) > 0.25) discard;
     gl_FragColor = vec4(v_colour, 1.0);
   }`,
);
const buffers = gl && { position: gl.createBuffer(), colour: gl.createBuffer() };

function link(vertex, fragment) {
  const p = gl.createProgram();
  for (const [type, text] of [[gl.VERTEX_SHADER, vertex], [gl.FRAGMENT_SHADER, fragment]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, text);
    gl.compileShader(s);
    gl.attachShader(p, s);
  }
  gl.linkProgram(p);
  return p;
}

function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2);
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / (near - far), -1, 0, 0, (2 * far * near) / (near - far), 0];
}

function multiply(a, b) {
  // Column-major 4x4: (a * b).
  const out = new Array(16).fill(0);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) for (let k = 0; k < 4; k++) out[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
  return out;
}

function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function normalize(a) { const l = Math.hypot(...a) || 1; return a.map((x) => x / l); }

// The camera of panel `panel` at `frame`: it orbits a point over the root (the root's
// ground position, at half the figure's height), so a walk stays in view.
function viewMatrix(panel, frame, aspect) {
  const f = panel.figure;
  const c = state.camera;
  const root = f.positions.slice(frame * panel.points * 3, frame * panel.points * 3 + 3);
  const height = panel.high[1] - panel.floor;
  const target = [root[0], panel.floor + height / 2, root[2]];
  const back = [Math.sin(c.azimuth) * Math.cos(c.elevation), Math.sin(c.elevation), Math.cos(c.azimuth) * Math.cos(c.elevation)];
  const right = normalize(cross([0, 1, 0], back));
  const up = cross(back, right);
  for (let k = 0; k < 3; k++) target[k] += right[k] * c.pan[0] + up[k] * c.pan[1];
  const eye = target.map((t, k) => t + back[k] * c.distance);
  const z = normalize(sub(eye, target));
  const x = normalize(cross([0, 1, 0], z));
  const y = cross(z, x);
  const look = [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
  return multiply(perspective(0.8, aspect, 0.01, 100), look);
}

function viewports() {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.width;
  const n = Math.max(1, state.panels.length);
  return state.panels.map((_, i) => {
    const x = Math.round((i * w) / n);
    return { x, y: 0, w: Math.round(((i + 1) * w) / n) - x, h: canvas.height, dpr };
  });
}

function errorColour(e) {
  const k = Math.max(0, Math.min(1, e / 0.25)); // red from a quarter diameter (render.rs)
  return [(40 + 175 * k) / 255, (160 - 120 * k) / 255, (70 - 30 * k) / 255];
}

function drawBatch(mode, positions, colours, size, disc) {
  gl.bindBuffer(gl.ARRAY_BUFFER, buffers.position);
  gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(positions), gl.DYNAMIC_DRAW);
  const pos = gl.getAttribLocation(program, "position");
  gl.enableVertexAttribArray(pos);
  gl.vertexAttribPointer(pos, 3, gl.FLOAT, false, 0, 0);
  gl.bindBuffer(gl.ARRAY_BUFFER, buffers.colour);
  gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(colours), gl.DYNAMIC_DRAW);
  const col = gl.getAttribLocation(program, "colour");
  gl.enableVertexAttribArray(col);
  gl.vertexAttribPointer(col, 3, gl.FLOAT, false, 0, 0);
  gl.uniform1f(gl.getUniformLocation(program, "size"), size);
  gl.uniform1f(gl.getUniformLocation(program, "disc"), disc ? 1 : 0);
  gl.drawArrays(mode, 0, positions.length / 3);
}

function drawPanel(panel, index, vp) {
  const f = panel.figure;
  const t = frameOf(panel, state.time);
  gl.viewport(vp.x, vp.y, vp.w, vp.h);
  gl.uniformMatrix4fv(gl.getUniformLocation(program, "view"), false, viewMatrix(panel, t, vp.w / vp.h));
  const n = panel.points;
  const p = f.positions;
  const at = (frame, j) => [p[(frame * n + j) * 3], p[(frame * n + j) * 3 + 1], p[(frame * n + j) * 3 + 2]];
  // The grid on the floor, a quarter diameter apart, around the root's path.
  const grid = [];
  const step = 0.25;
  const x0 = Math.floor((panel.low[0] - 1) / step) * step;
  const x1 = Math.ceil((panel.high[0] + 1) / step) * step;
  const z0 = Math.floor((panel.low[2] - 1) / step) * step;
  const z1 = Math.ceil((panel.high[2] + 1) / step) * step;
  for (let x = x0; x <= x1 + 1e-9; x += step) grid.push(x, panel.floor, z0, x, panel.floor, z1);
  for (let z = z0; z <= z1 + 1e-9; z += step) grid.push(x0, panel.floor, z, x1, panel.floor, z);
  drawBatch(gl.LINES, grid, grid.map(() => 0.86), 1, false);
  // The root's path on the floor.
  const path = [];
  for (let k = 1; k < f.frames; k++) path.push(...at(k - 1, 0), ...at(k, 0));
  for (let i = 1; i < path.length; i += 3) path[i] = panel.floor;
  if (path.length) drawBatch(gl.LINES, path, path.map((_, i) => [0.92, 0.59, 0.24][i % 3]), 1, false);
  // Bones, then joints.
  const colour = COLOURS[index % COLOURS.length];
  const bones = [];
  f.parents.forEach((parent, j) => { if (parent !== null) bones.push(...at(t, parent), ...at(t, j)); });
  if (bones.length) drawBatch(gl.LINES, bones, bones.map((_, i) => colour[i % 3]), 1, false);
  const joints = [];
  const colours = [];
  for (let j = 0; j < n; j++) {
    joints.push(...at(t, j));
    colours.push(...(f.errors ? errorColour(f.errors[t * n + j]) : colour.map((c) => c * 0.6)));
  }
  drawBatch(gl.POINTS, joints, colours, 7 * vp.dpr, true);
}

function draw() {
  if (!gl) return status("this browser has no WebGL");
  const dpr = window.devicePixelRatio || 1;
  const w = Math.round(canvas.clientWidth * dpr);
  const h = Math.round(canvas.clientHeight * dpr);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  gl.viewport(0, 0, w, h);
  gl.clearColor(...BACKGROUND, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.useProgram(program);
  const vps = viewports();
  state.panels.forEach((panel, i) => drawPanel(panel, i, vps[i]));
  if (state.panels.length) {
    const first = state.panels[0];
    const t = frameOf(first, state.time);
    $("counter").textContent = `frame ${t + 1} / ${first.figure.frames}`;
    $("scrub").value = String(t);
    state.frame = t;
    state.draws += 1;
    state.drawTimes.push(performance.now());
    if (state.drawTimes.length > 600) state.drawTimes.shift();
    if (state.firstPictureMs === null) state.firstPictureMs = performance.now() - state.started;
  }
}

// Where the points of panel `index` are on the canvas now, in CSS pixels from its top left.
function project(index) {
  const panel = state.panels[index];
  const vp = viewports()[index];
  const t = frameOf(panel, state.time);
  const m = viewMatrix(panel, t, vp.w / vp.h);
  const out = [];
  const p = panel.figure.positions;
  for (let j = 0; j < panel.points; j++) {
    const v = [p[(t * panel.points + j) * 3], p[(t * panel.points + j) * 3 + 1], p[(t * panel.points + j) * 3 + 2], 1];
    const clip = [0, 1, 2, 3].map((r) => m[r] * v[0] + m[4 + r] * v[1] + m[8 + r] * v[2] + m[12 + r] * v[3]);
    const x = vp.x + ((clip[0] / clip[3]) * 0.5 + 0.5) * vp.w;
    const y = canvas.height - (vp.y + ((clip[1] / clip[3]) * 0.5 + 0.5) * vp.h);
    out.push([x / vp.dpr, y / vp.dpr]);
  }
  return out;
}
state.project = project;

// Frames drawn per second over the last `ms` milliseconds.
state.fps = (ms = 2000) => {
  const now = performance.now();
  const recent = state.drawTimes.filter((t) => t > now - ms);
  return recent.length / (ms / 1000);
};

// ---- interaction ----

let last = performance.now();
function tick(now) {
  const dt = (now - last) / 1000;
  last = now;
  if (state.playing && state.panels.length) {
    state.time += dt * state.speed;
    if (state.time >= duration()) state.time = 0;
    draw();
  }
  requestAnimationFrame(tick);
}

function hover(event) {
  const tip = $("tip");
  const rect = canvas.getBoundingClientRect();
  const mx = event.clientX - rect.left;
  const my = event.clientY - rect.top;
  let best = null;
  state.panels.forEach((panel, i) => {
    project(i).forEach(([x, y], j) => {
      const d = Math.hypot(x - mx, y - my);
      if (d < 10 && (!best || d < best.d)) best = { d, i, j, x, y };
    });
  });
  if (!best) { tip.style.display = "none"; return; }
  const f = state.panels[best.i].figure;
  const t = frameOf(state.panels[best.i], state.time);
  const error = f.errors ? ` (error ${f.errors[t * state.panels[best.i].points + best.j].toFixed(3)})` : "";
  tip.textContent = f.names[best.j] + error;
  tip.style.left = `${best.x + 10}px`;
  tip.style.top = `${best.y + 10}px`;
  tip.style.display = "block";
}

function setupControls() {
  $("play").onclick = () => {
    state.playing = !state.playing;
    $("play").textContent = state.playing ? "Pause" : "Play";
  };
  $("scrub").oninput = () => {
    if (!state.panels.length) return;
    state.time = Number($("scrub").value) / state.panels[0].figure.fps;
    draw();
  };
  $("speed").onchange = () => { state.speed = Number($("speed").value); };
  $("add").onclick = () => addPanel($("show").value);
  $("clear").onclick = () => { state.panels = state.panels.slice(0, 1); layoutLabels(); draw(); };
  $("tab-clips").onclick = () => setTab("clips");
  $("tab-rejects").onclick = () => setTab("rejects");
  $("prev").onclick = () => { state.offset = Math.max(0, state.offset - state.limit); loadList(); };
  $("next").onclick = () => {
    if (state.offset + state.limit < state.total) { state.offset += state.limit; loadList(); }
  };
  let timer = null;
  const refilter = () => { state.offset = 0; clearTimeout(timer); timer = setTimeout(() => loadList().catch((e) => status(e.message)), 150); };
  $("q").oninput = refilter;
  for (const k of ["source", "subset", "species", "split", "kind"]) $("f-" + k).onchange = refilter;
  // Orbit (drag), pan (shift-drag or right-drag), zoom (wheel).
  let drag = null;
  canvas.oncontextmenu = (e) => e.preventDefault();
  canvas.onmousedown = (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 }; };
  window.onmouseup = () => { drag = null; };
  canvas.onmousemove = (e) => {
    if (drag) {
      const dx = e.clientX - drag.x;
      const dy = e.clientY - drag.y;
      drag.x = e.clientX;
      drag.y = e.clientY;
      const c = state.camera;
      if (drag.pan) {
        c.pan[0] -= (dx / canvas.clientHeight) * c.distance;
        c.pan[1] += (dy / canvas.clientHeight) * c.distance;
      } else {
        c.azimuth -= dx * 0.01;
        c.elevation = Math.max(-1.5, Math.min(1.5, c.elevation + dy * 0.01));
      }
      draw();
    }
    hover(e);
  };
  canvas.onwheel = (e) => {
    e.preventDefault();
    state.camera.distance = Math.max(0.2, Math.min(50, state.camera.distance * Math.exp(e.deltaY * 0.001)));
    draw();
  };
  window.onresize = () => draw();
}

async function start() {
  setupControls();
  state.info = await api("/api/info");
  $("name").textContent = `${state.info.name} (${state.info.clips} clips, ${state.info.rejects} rejects)`;
  for (const [k, values] of Object.entries(state.info.facets)) {
    for (const v of values) $("f-" + k).appendChild(new Option(v));
  }
  $("tab-rejects").disabled = state.info.rejects === 0;
  await loadList();
  if (state.rows.length) await openClip(state.rows[0]);
  requestAnimationFrame(tick);
}

start().catch((e) => status(e.message));
