// voxray view: the page. The server renders; this draws its frames, and turns gestures and the
// panel's controls into messages (see python/voxray/viewer/protocol.py). `window.voxray` holds
// the page's state, for scripts and tests.

import { connect, decode, download } from "./socket.js";
import { attach } from "./camera.js";
import { TFEditor, WindowLevel } from "./tf-editor.js";
import { COLOURS, MPR } from "./mpr.js";
import { GPUView } from "./gpu.js";

const $ = (id) => document.getElementById(id);
const MODES = { dvr: "DVR", mip: "MIP", minip: "MinIP", average: "Average", iso: "Iso", mesh: "Mesh" };
const KEYS = { d: "dvr", m: "mip", n: "minip", a: "average", i: "iso", s: "mesh" };

const app = (window.voxray = {
  info: null, state: null, camera: null, frames: 0, exactFrames: 0, lastFrame: null,
  slices: {}, errors: [], screenshots: 0, sent: () => sock.sent, ready: false,
  gpu: null, gpuReady: false, gpuFrames: 0, dragging: false,
});
const GPU_MODES = ["dvr", "mip", "minip"];
const SLOW_GPU_MS = 60; // (a GPU frame slower than this: the engine previews the drags)
let sock, tfEditor, wl, mpr, tfs = [], component = 0, shown = -1, requested = 0;

// ---- sending --------------------------------------------------------------------------

let cameraTimer = null;
function sendCamera(cam, interactive) {
  app.camera = cam;
  app.dragging = interactive;
  requested = performance.now();
  if (previewed(interactive)) return;
  // (while dragging, one message an animation frame; the last one at once)
  if (interactive) {
    if (cameraTimer) return;
    cameraTimer = requestAnimationFrame(() => {
      cameraTimer = null;
      sock.send({ type: "camera", camera: app.camera, interactive: true });
    });
    return;
  }
  if (cameraTimer) cancelAnimationFrame(cameraTimer);
  cameraTimer = null;
  sock.send({ type: "camera", camera: cam, interactive: false });
}

function sendSettings(changes, interactive = false) {
  Object.assign(app.state, changes);
  app.dragging = interactive;
  requested = performance.now();
  if (previewed(interactive)) return;
  sock.send({ type: "settings", settings: changes, interactive });
}

// The GPU's part in an input: it draws a drag itself (true: no message until the user stops),
// and keeps showing a still view until the engine's frame of it comes.
function previewed(interactive) {
  if (gpuDraws()) {
    drawGPU();
    return interactive;
  }
  if (!$("gpu").hidden) drawGPU(true);
  return false;
}

// ---- the GPU preview ------------------------------------------------------------------

function renderMode() { return $("render-mode").value; }

// whether the browser draws the view now: a mode it can draw, and a drag (or GPU only)
function gpuDraws() {
  const mode = app.state && app.state.viewer.view_mode;
  if (app.state && app.state.optical_model !== "emission-absorption") return false; // (the engine's light)
  return app.gpuReady && GPU_MODES.includes(mode) && renderMode() !== "engine" && (app.dragging || renderMode() === "gpu");
}

function gpuView(cam) {
  const s = app.state, vol = app.info.volume, [lo, hi] = vol.range;
  const ds = Math.min(...vol.spacing), mode = s.viewer.view_mode;
  return {
    camera: cam, width: s.size[0], height: s.size[1], method: $("gpu-method").value, mode,
    step: s.step ?? 0.5 * ds, slices: +$("gpu-slices").value || 0,
    shading: s.shading ?? "none", gradThreshold: s.gradient_threshold ?? (0.02 * (hi - lo)) / ds,
    clip: s.clip_planes.length ? s.clip_planes[0] : null, crop: s.crop,
    window: [s.window ?? Math.max(hi - lo, 1e-12), s.level ?? (lo + hi) / 2],
    greyMap: mode !== "dvr", background: s.background,
  };
}

let gpuTimer = null;
function drawGPU(now = false) {
  const go = () => {
    if (gpuTimer) cancelAnimationFrame(gpuTimer);
    gpuTimer = null;
    app.gpu.render(gpuView(app.camera));
    app.gpuFrames += 1;
    $("gpu").hidden = false;
    $("overlay").hidden = true;
    status(`GPU preview (${$("gpu-method").value})`);
  };
  if (now) return go();
  if (!gpuTimer) gpuTimer = requestAnimationFrame(go);
}

function updateGPUTF() {
  if (!app.gpuReady) return;
  const vol = app.info.volume, [lo, hi] = vol.range;
  const unit = app.state.opacity_unit_distance ?? Math.min(...vol.spacing);
  app.gpu.setTF(tfs.length ? tfs : [{ color: [[lo, 1, 1, 1]], opacity: [[lo, 0]] }], lo, hi > lo ? hi : lo + 1, unit);
  const tf = app.state.tf;
  app.gpu.setTF2D(tf && tf.table ? tf : null, unit);
}

async function initGPU() {
  const st = $("gpu-status");
  try {
    app.gpu = new GPUView($("gpu"));
  } catch (e) {
    st.textContent = `No GPU preview (${e.message}): the engine's frames only.`;
    $("render-mode").value = "engine";
    $("render-mode").disabled = true;
    return;
  }
  const budget = 256 * 2 ** 20, token = new URLSearchParams(location.search).get("token") || "";
  const r = await fetch(`volume?token=${encodeURIComponent(token)}&max=${app.gpu.maxTexture}&budget=${budget}`);
  if (!r.ok) { st.textContent = `No GPU preview: the server refused the texture (${r.status}).`; return; }
  const buf = await r.arrayBuffer();
  const n = new DataView(buf).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  app.gpu.upload(header, new Uint8Array(buf.slice(4 + n))); // (a copy: aligned for half floats)
  const mib = (b) => (b / 2 ** 20).toFixed(b < 2 ** 20 ? 2 : 0);
  st.textContent = `GPU: WebGL2, a ${header.dims.join("×")} ${header.format.toUpperCase()} texture` +
    `${header.factor > 1 ? `, downsampled ${header.factor}× to fit` : ""} (${mib(header.bytes)} of ${mib(budget)} MiB).`;
  app.gpuReady = true;
  app.texture = header;
  updateGPUTF();
  // (a preview slower than the engine's coarse frames is no preview: time one frame of this
  // view, and where the GPU is slow — a software WebGL — start with the engine's frames)
  const t0 = performance.now();
  app.gpu.render(gpuView(app.camera));
  app.gpu.gl.readPixels(0, 0, 1, 1, app.gpu.gl.RGBA, app.gpu.gl.UNSIGNED_BYTE, new Uint8Array(4));
  app.gpuFrameMs = performance.now() - t0;
  if (app.gpuFrameMs > SLOW_GPU_MS && renderMode() === "gpu-preview") {
    $("render-mode").value = "engine";
    st.textContent += ` It drew this view in ${Math.round(app.gpuFrameMs)} ms, slower than the engine's previews: the engine draws the drags (choose the GPU above to use it anyway).`;
  }
}

// the texture's slice through `point` on a pane's plane (its last slice header)
function gpuSlice(axis, filter = "linear") {
  const h = app.slices[axis], k = { axial: 2, coronal: 1, sagittal: 0 }[axis];
  const centre = h.centre.slice();
  centre[k] = mpr.point[k];
  const plane = { ...h, centre, point: mpr.point.slice() };
  return { plane, pixels: app.gpu.slicePixels(plane, mpr.window, mpr.level, filter) };
}
app.gpuSlice = (axis, filter) => Array.from(gpuSlice(axis, filter).pixels.filter((_, i) => i % 4 === 0));
app.drawGPU = () => drawGPU(true);

async function previewSlices() {
  if (!app.gpuReady || renderMode() === "engine") return;
  for (const axis of Object.keys(app.slices)) {
    const { plane, pixels } = gpuSlice(axis, $("interpolation").value === "nearest" ? "nearest" : "linear");
    const bitmap = await createImageBitmap(new ImageData(pixels, plane.width, plane.height));
    mpr.showBitmap(plane, bitmap);
  }
}

function status(text, error = false) {
  const el = $("status");
  el.textContent = text;
  el.classList.toggle("error", error);
}

// ---- receiving ------------------------------------------------------------------------

function onText(msg) {
  if (msg.type === "info") {
    app.info = msg;
    start(msg);
  } else if (msg.type === "state") {
    applyState(msg.state, msg.editor_tf);
    if (app.wantSave) {
      app.wantSave = false;
      download(JSON.stringify(msg.state, null, 2), "voxray-view.json", "application/json");
    }
  } else if (msg.type === "error") {
    app.errors.push(msg.message);
    status(msg.message, true);
  }
}

async function onBinary(h, bytes) {
  if (h.kind === "frame") {
    if (h.seq < shown) return; // (an older view's frame)
    const bitmap = await decode(bytes, h.format);
    if (h.seq < shown) return;
    shown = h.seq;
    const c = $("frame");
    if (c.width !== h.width || c.height !== h.height) { c.width = h.width; c.height = h.height; }
    const g = c.getContext("2d");
    g.imageSmoothingEnabled = !h.exact;
    g.drawImage(bitmap, 0, 0, h.width, h.height);
    app.frames += 1;
    if (h.exact) app.exactFrames += 1;
    app.lastFrame = h;
    if (h.exact && !app.dragging && renderMode() !== "gpu") { $("gpu").hidden = true; $("overlay").hidden = false; }
    drawPlanes(h);
    const ms = requested ? ` in ${Math.round(performance.now() - requested)} ms` : "";
    const paths = h.paths ? ` — ${h.paths[0]} of ${h.paths[1]} paths a pixel` : "";
    status(h.exact ? `${h.width}×${h.height}${ms}${paths}${h.empty ? " — the image is empty" : ""}`
      : h.paths && h.level === 1 ? `refining${paths}` : `preview 1/${h.level}`);
  } else if (h.kind === "slice") {
    app.slices[h.axis] = h;
    await mpr.show(h, bytes); // (the exact slice replaces the texture's)
  } else if (h.kind === "screenshot") {
    app.screenshots += 1;
    download(bytes, "voxray.png", "image/png");
  }
}

function drawPlanes(h) {
  const o = $("overlay"), v = $("view3d");
  o.width = v.clientWidth; o.height = v.clientHeight;
  const g = o.getContext("2d");
  g.clearRect(0, 0, o.width, o.height);
  if (!$("show-planes").checked || !h) return;
  for (const [axis, pts] of Object.entries(h.planes)) {
    g.strokeStyle = COLOURS[axis];
    g.lineWidth = 1.5;
    g.beginPath();
    pts.forEach(([x, y], i) => (i ? g.lineTo : g.moveTo).call(g, x * o.width, y * o.height));
    g.closePath();
    g.stroke();
  }
}

// ---- the page -------------------------------------------------------------------------

function start(info) {
  const vol = info.volume;
  $("dataset").textContent = `${vol.name} · ${vol.dims.join("×")} ${vol.dtype} · ${vol.range.map((x) => +x.toPrecision(5)).join(" … ")} ${vol.unit}`;
  for (const [mode, label] of Object.entries(MODES)) {
    const b = document.createElement("button");
    b.textContent = label;
    b.dataset.mode = mode;
    b.onclick = () => setMode(mode);
    $("modes").appendChild(b);
  }
  const preset = $("preset");
  for (const name of Object.keys(info.presets)) preset.add(new Option(name, name));
  preset.add(new Option("(edited)", "", false, false));
  preset.onchange = () => {
    if (!preset.value) return;
    setTFs(info.presets[preset.value]);
    sendSettings({ tf: preset.value });
  };
  $("component").onchange = () => { component = +$("component").value; tfEditor.set(tfs[component]); };
  tfEditor = new TFEditor($("tf"), (tf, interactive) => {
    tfs[component] = tf;
    updateGPUTF();
    preset.value = "";
    sendSettings({ tf: tfs.length > 1 ? tfs : tfs[0] }, interactive);
  });
  tfEditor.setHistogram(info.histogram);
  app.tfEditor = tfEditor;
  wl = new WindowLevel($("wl"), (w, l, interactive) => {
    $("window").value = +w.toPrecision(6);
    $("level").value = +l.toPrecision(6);
    sendSettings({ window: w, level: l }, interactive);
  });
  wl.hist = info.histogram;
  for (const id of ["window", "level"]) {
    $(id).onchange = () => {
      const w = +$("window").value, l = +$("level").value;
      wl.set(w, l);
      sendSettings({ window: w, level: l });
    };
  }
  const iso = $("iso");
  iso.min = vol.range[0]; iso.max = vol.range[1]; iso.step = (vol.range[1] - vol.range[0]) / 1000 || 1;
  iso.oninput = () => { $("iso-out").value = (+iso.value).toPrecision(5); sendSettings({ iso: +iso.value }, true); };
  iso.onchange = () => sendSettings({ iso: +iso.value });
  const selects = [["shading", ["", ...info.choices.shading]], ["interpolation", info.choices.interpolation], ["optical_model", info.choices.optical_model], ["classification", info.choices.classification], ["refinement", info.choices.refinement]];
  for (const [id, list] of selects) {
    for (const x of list) $(id).add(new Option(x || "(default)", x));
    $(id).onchange = () => sendSettings({ [id]: $(id).value || null });
  }
  $("step").onchange = () => {
    const v = parseFloat($("step").value);
    sendSettings({ step: v > 0 ? v : null });
  };
  clipControls(vol);
  cropControls(vol);
  $("show-planes").onchange = () => drawPlanes(app.lastFrame);
  $("render-mode").onchange = () => {
    const gpuOnly = renderMode() === "gpu";
    sock.send({ type: "engine", on: !gpuOnly });
    if (gpuOnly && app.gpuReady) drawGPU(true);
    else { $("gpu").hidden = true; $("overlay").hidden = false; sock.send({ type: "camera", camera: app.camera }); }
  };
  for (const id of ["gpu-method", "gpu-slices"]) $(id).onchange = () => { if (renderMode() === "gpu") drawGPU(true); };
  $("reset").onclick = reset;
  $("screenshot").onclick = () => sock.send({ type: "screenshot" });
  $("save").onclick = () => { app.wantSave = true; sock.send({ type: "state" }); };
  $("load").onchange = async () => {
    const f = $("load").files[0];
    if (!f) return;
    try {
      sock.send({ type: "load", state: JSON.parse(await f.text()) });
    } catch (e) {
      status(`${f.name}: not a saved view (${e.message})`, true);
    }
    $("load").value = "";
  };
  const view = $("view3d");
  attach(view, { get: () => app.camera, set: sendCamera, reset });
  // spacing along each world axis: that of the index axis closest to it
  const spacing = [0, 1, 2].map((k) => {
    const row = vol.direction[k].map(Math.abs);
    return vol.spacing[row.indexOf(Math.max(...row))];
  });
  mpr = new MPR($("mpr"), {
    spacing,
    onPoint: (p) => { previewSlices(); sock.send({ type: "mpr", point: p }); },
    onWindow: (w, l, interactive) => {
      if (!interactive) sock.send({ type: "mpr", window: w, level: l });
      else throttle("mprwl", () => sock.send({ type: "mpr", window: w, level: l }));
    },
  });
  mpr.window = info.mpr.window; mpr.level = info.mpr.level;
  mpr.setPoint(info.mpr.point);
  app.crosshair = () => mpr.point;
  app.mpr = mpr;
  document.addEventListener("keydown", (e) => {
    if (e.target.closest("input, select, textarea") || e.ctrlKey || e.metaKey || e.altKey) return;
    if (KEYS[e.key]) setMode(KEYS[e.key]);
    else if (e.key === "r") reset();
    else if (e.key === "p") { $("show-planes").checked = !$("show-planes").checked; drawPlanes(app.lastFrame); }
  });
  applyState(info.state, info.editor_tf);
  new ResizeObserver(() => throttle("size", sendSize, 150)).observe(view);
  sendSize();
  app.ready = true;
  initGPU();
}

const timers = {};
function throttle(name, fn, ms = 30) {
  if (timers[name]) return;
  timers[name] = setTimeout(() => { timers[name] = null; fn(); }, ms);
}

function sendSize() {
  const v = $("view3d");
  const max = app.info.limits.max_size;
  const w = Math.max(16, Math.min(max, Math.round(v.clientWidth)));
  const h = Math.max(16, Math.min(max, Math.round(v.clientHeight)));
  if (app.state.size[0] !== w || app.state.size[1] !== h) sendSettings({ size: [w, h] });
}

function reset() { sendCamera(app.info.home, false); }

function setMode(mode) {
  sendSettings({ view_mode: mode });
  app.state.viewer.view_mode = mode;
  showMode(mode);
}

function showMode(mode) {
  for (const b of $("modes").children) b.classList.toggle("active", b.dataset.mode === mode);
  $("tf-section").hidden = mode !== "dvr";
  $("wl-section").hidden = !["mip", "minip", "average"].includes(mode);
  $("iso-section").hidden = !["iso", "mesh"].includes(mode);
}

function setTFs(list) {
  // (a 2D function has no 1D points to edit: the editor shows the histogram only)
  $("tf").title = list.length ? "" : "a 2D transfer function (value × gradient): set it from Python or a saved view";
  if (!list.length) { tfs = []; updateGPUTF(); return; }
  tfs = list.map((t) => ({ color: t.color, opacity: t.opacity }));
  component = 0;
  const sel = $("component");
  sel.innerHTML = "";
  list.forEach((t, i) => sel.add(new Option(t.name || `part ${i + 1}`, i)));
  $("component-label").hidden = list.length < 2;
  tfEditor.set(tfs[0]);
  updateGPUTF();
}

// The controls show `state` (the server's settings and viewer entry).
function applyState(state, editorTF) {
  app.state = state;
  app.camera = state.camera;
  showMode(state.viewer.view_mode);
  if (editorTF) setTFs(editorTF);
  $("preset").value = typeof state.tf === "string" ? state.tf : state.tf === null ? app.info.volume.default_tf : "";
  const [lo, hi] = app.info.volume.range;
  const w = state.window ?? Math.max(hi - lo, 1e-12), l = state.level ?? (lo + hi) / 2;
  $("window").value = +w.toPrecision(6); $("level").value = +l.toPrecision(6);
  wl.set(w, l);
  const iso = Array.isArray(state.iso) ? state.iso[0] : state.iso;
  if (iso !== null && iso !== undefined) { $("iso").value = iso; $("iso-out").value = (+iso).toPrecision(5); }
  $("shading").value = state.shading ?? "";
  $("interpolation").value = state.interpolation;
  $("optical_model").value = state.optical_model;
  $("classification").value = state.classification;
  $("refinement").value = state.refinement;
  $("step").value = state.step ?? "";
  const m = state.viewer.mpr;
  if (m && mpr) { mpr.window = m.window; mpr.level = m.level; mpr.setPoint(m.point); }
}

function clipControls(vol) {
  const on = $("clip-on"), axis = $("clip-axis"), flip = $("clip-flip"), pos = $("clip-pos");
  const centre = vol.bounds.map(([a, b]) => (a + b) / 2);
  const range = () => {
    const [a, b] = vol.bounds[+axis.value];
    pos.min = a; pos.max = b; pos.step = (b - a) / 500 || 1;
  };
  const send = (interactive) => {
    if (!on.checked) return sendSettings({ clip_planes: [] }, interactive);
    const k = +axis.value, point = centre.slice(), normal = [0, 0, 0];
    point[k] = +pos.value;
    normal[k] = flip.checked ? -1 : 1;
    sendSettings({ clip_planes: [[point, normal]] }, interactive);
  };
  range();
  pos.value = centre[+axis.value];
  axis.onchange = () => { range(); pos.value = centre[+axis.value]; send(false); };
  on.onchange = flip.onchange = () => send(false);
  pos.oninput = () => on.checked && send(true);
  pos.onchange = () => on.checked && send(false);
}

function cropControls(vol) {
  const root = $("crop"), inputs = [];
  ["x", "y", "z"].forEach((name, k) => {
    const [a, b] = vol.bounds[k];
    for (const end of ["min", "max"]) {
      const label = document.createElement("label");
      const text = document.createElement("span");
      text.textContent = `${name} ${end}`;
      const r = document.createElement("input");
      Object.assign(r, { type: "range", min: a, max: b, step: (b - a) / 500 || 1, value: end === "min" ? a : b });
      label.append(text, r);
      root.appendChild(label);
      inputs.push(r);
    }
  });
  const send = (interactive) => {
    if (!$("crop-on").checked) return sendSettings({ crop: null }, interactive);
    const v = inputs.map((r) => +r.value);
    for (let k = 0; k < 3; k++) if (v[2 * k] > v[2 * k + 1]) [v[2 * k], v[2 * k + 1]] = [v[2 * k + 1], v[2 * k]];
    sendSettings({ crop: v }, interactive);
  };
  $("crop-on").onchange = () => send(false);
  for (const r of inputs) {
    r.oninput = () => $("crop-on").checked && send(true);
    r.onchange = () => $("crop-on").checked && send(false);
  }
}

sock = connect(onText, onBinary, (ev) => {
  status(ev.code === 1008 ? "refused: the URL's token is wrong" : "the server closed the connection", true);
  app.closed = ev.code;
});
