// Camera moves on voxray's camera (world mm, right = forward × up, as the engine's), and the
// pointer gestures of the 3D view: left-drag orbits about the focal point, shift- or middle-drag
// pans, the wheel zooms, double-click resets.

import { add, cross, dot, norm, scale, sub } from "./vec.js";

// `v` rotated by `deg` degrees about the unit axis `k` (Rodrigues).
function rotate(v, k, deg) {
  const t = (deg * Math.PI) / 180, c = Math.cos(t), s = Math.sin(t);
  return add(add(scale(v, c), scale(cross(k, v), s)), scale(k, dot(k, v) * (1 - c)));
}

function frame(cam) {
  const fwd = norm(sub(cam.focal_point, cam.position));
  const right = norm(cross(fwd, cam.view_up));
  const up = cross(right, fwd);
  return { fwd, right, up };
}

// Azimuth about the view up and elevation about the right axis, through the focal point.
export function orbit(cam, azimuth, elevation) {
  const { right, up } = frame(cam);
  let off = sub(cam.position, cam.focal_point);
  off = rotate(off, up, azimuth);
  const r2 = rotate(right, up, azimuth);
  off = rotate(off, r2, elevation);
  const newUp = rotate(up, r2, elevation);
  return { ...cam, position: add(cam.focal_point, off), view_up: newUp };
}

// Moves the view by (dx, dy) pixels of a view `height` pixels high.
export function pan(cam, dx, dy, height) {
  const { right, up } = frame(cam);
  const dist = Math.hypot(...sub(cam.position, cam.focal_point));
  const half = cam.projection === "orthographic"
    ? cam.parallel_scale
    : dist * Math.tan((cam.view_angle * Math.PI) / 360);
  const mm = (2 * half) / height;
  const d = add(scale(right, -dx * mm), scale(up, dy * mm));
  return { ...cam, position: add(cam.position, d), focal_point: add(cam.focal_point, d) };
}

// Zooms by `factor` (> 1 closer): a dolly in perspective, a smaller parallel scale otherwise.
export function zoom(cam, factor) {
  if (cam.projection === "orthographic") return { ...cam, parallel_scale: cam.parallel_scale / factor };
  const off = sub(cam.position, cam.focal_point);
  return { ...cam, position: add(cam.focal_point, scale(off, 1 / factor)) };
}

// The gestures on `el`: `get()` the camera, `set(cam, interactive)` a new one, `reset()`.
export function attach(el, { get, set, reset }) {
  let drag = null;
  el.addEventListener("contextmenu", (e) => e.preventDefault());
  el.addEventListener("pointerdown", (e) => {
    el.focus();
    el.setPointerCapture(e.pointerId);
    const panning = e.button === 1 || (e.button === 0 && e.shiftKey);
    drag = { x: e.clientX, y: e.clientY, cam: get(), panning, moved: false };
    e.preventDefault();
  });
  el.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    if (!drag.moved && Math.hypot(dx, dy) < 2) return;
    drag.moved = true;
    const cam = drag.panning
      ? pan(drag.cam, dx, dy, el.clientHeight)
      : orbit(drag.cam, -dx * 0.4, -dy * 0.4);
    set(cam, true);
  });
  const end = (e) => {
    if (!drag) return;
    const moved = drag.moved;
    drag = null;
    if (moved) set(get(), false);
    if (el.hasPointerCapture(e.pointerId)) el.releasePointerCapture(e.pointerId);
  };
  el.addEventListener("pointerup", end);
  el.addEventListener("pointercancel", end);
  let wheelTimer = null;
  el.addEventListener("wheel", (e) => {
    e.preventDefault();
    set(zoom(get(), Math.pow(1.0015, -e.deltaY)), true);
    clearTimeout(wheelTimer);
    wheelTimer = setTimeout(() => set(get(), false), 150);
  }, { passive: false });
  el.addEventListener("dblclick", (e) => { e.preventDefault(); reset(); });
}
