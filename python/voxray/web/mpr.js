// The three MPR panes (axial, coronal, sagittal), linked by one crosshair in world mm: a click
// or drag in one pane moves it (and so the other two panes' slices), the wheel steps through
// the pane's slices, right-drag sets the window and level. Orientation letters on each edge.

import { decode } from "./socket.js";

export const COLOURS = { axial: "#ff5050", coronal: "#50dc50", sagittal: "#5a8cff" };
const AXIS_OF = { axial: 2, coronal: 1, sagittal: 0 };

export class MPR {
  // `onPoint(point, interactive)`, `onWindow(window, level, interactive)`
  constructor(root, { onPoint, onWindow, spacing }) {
    this.panes = {};
    this.point = [0, 0, 0];
    this.spacing = spacing;
    this.onPoint = onPoint;
    this.onWindow = onWindow;
    this.window = 1;
    this.level = 0;
    for (const el of root.querySelectorAll(".pane")) {
      const axis = el.dataset.axis;
      const canvas = el.querySelector("canvas");
      const pane = { axis, el, canvas, header: null, bitmap: null };
      this.panes[axis] = pane;
      this.attach(pane);
    }
    new ResizeObserver(() => this.drawAll()).observe(root);
  }

  async show(header, bytes) {
    const pane = this.panes[header.axis];
    const bitmap = await decode(bytes, "png");
    pane.header = header;
    pane.bitmap = bitmap;
    this.draw(pane);
  }

  // an image already decoded (the GPU's slice while scrolling), for the plane `header`
  showBitmap(header, bitmap) {
    const pane = this.panes[header.axis];
    pane.header = header;
    pane.bitmap = bitmap;
    this.draw(pane);
  }

  setPoint(p) {
    this.point = p.slice();
    this.drawAll();
  }

  drawAll() { for (const p of Object.values(this.panes)) this.draw(p); }

  // where the slice image lies in the pane: square millimetres, centred
  layout(pane) {
    const h = pane.header, W = pane.canvas.clientWidth, H = pane.canvas.clientHeight;
    const wmm = h.width * h.pixel[0], hmm = h.height * h.pixel[1];
    const s = Math.min(W / wmm, H / hmm);
    const dw = wmm * s, dh = hmm * s;
    return { x0: (W - dw) / 2, y0: (H - dh) / 2, sx: dw / h.width, sy: dh / h.height };
  }

  // image pixel (fractional) ↔ world point on the pane's plane
  toWorld(pane, px, py) {
    const h = pane.header;
    const du = (px - (h.width - 1) / 2) * h.pixel[0], dv = (py - (h.height - 1) / 2) * h.pixel[1];
    return [0, 1, 2].map((k) => h.centre[k] + du * h.u[k] + dv * h.v[k]);
  }

  toPixel(pane, p) {
    const h = pane.header;
    const d = [0, 1, 2].map((k) => p[k] - h.centre[k]);
    const du = d[0] * h.u[0] + d[1] * h.u[1] + d[2] * h.u[2];
    const dv = d[0] * h.v[0] + d[1] * h.v[1] + d[2] * h.v[2];
    return [du / h.pixel[0] + (h.width - 1) / 2, dv / h.pixel[1] + (h.height - 1) / 2];
  }

  draw(pane) {
    const c = pane.canvas, g = c.getContext("2d");
    const W = (c.width = c.clientWidth), H = (c.height = c.clientHeight);
    g.fillStyle = "#000";
    g.fillRect(0, 0, W, H);
    if (!pane.header) return;
    const L = this.layout(pane);
    g.imageSmoothingEnabled = false;
    g.drawImage(pane.bitmap, L.x0, L.y0, pane.header.width * L.sx, pane.header.height * L.sy);
    // the crosshair: the other two planes through the point, in their colours
    const [px, py] = this.toPixel(pane, this.point);
    const sx = L.x0 + (px + 0.5) * L.sx, sy = L.y0 + (py + 0.5) * L.sy;
    const others = Object.keys(COLOURS).filter((a) => a !== pane.axis);
    const vertical = others.find((a) => Math.abs(pane.header.u[AXIS_OF[a]]) > 0.5);
    const horizontal = others.find((a) => a !== vertical);
    g.lineWidth = 1;
    g.strokeStyle = COLOURS[vertical];
    g.beginPath(); g.moveTo(sx, 0); g.lineTo(sx, H); g.stroke();
    g.strokeStyle = COLOURS[horizontal];
    g.beginPath(); g.moveTo(0, sy); g.lineTo(W, sy); g.stroke();
    const let_ = pane.header.letters;
    g.fillStyle = "#ffd84a";
    g.font = "bold 14px system-ui, sans-serif";
    g.textBaseline = "middle";
    g.textAlign = "left"; g.fillText(let_.left, 4, H / 2);
    g.textAlign = "right"; g.fillText(let_.right, W - 4, H / 2);
    g.textAlign = "center"; g.textBaseline = "top"; g.fillText(let_.top, W / 2, 4);
    g.textBaseline = "bottom"; g.fillText(let_.bottom, W / 2, H - 4);
    g.fillStyle = COLOURS[pane.axis];
    g.textAlign = "left"; g.textBaseline = "bottom";
    g.font = "12px system-ui, sans-serif";
    const pos = this.point[AXIS_OF[pane.axis]];
    g.fillText(`${pane.axis} ${pos.toFixed(1)} mm`, 6, H - 6);
    g.strokeStyle = COLOURS[pane.axis];
    g.strokeRect(0.5, 0.5, W - 1, H - 1);
  }

  attach(pane) {
    const c = pane.canvas;
    let drag = null;
    const world = (e) => {
      const r = c.getBoundingClientRect(), L = this.layout(pane);
      const px = (e.clientX - r.left - L.x0) / L.sx - 0.5, py = (e.clientY - r.top - L.y0) / L.sy - 0.5;
      return this.toWorld(pane, px, py);
    };
    c.addEventListener("contextmenu", (e) => e.preventDefault());
    c.addEventListener("pointerdown", (e) => {
      if (!pane.header) return;
      c.setPointerCapture(e.pointerId);
      if (e.button === 2) {
        drag = { wl: true, x: e.clientX, y: e.clientY, w: this.window, l: this.level };
        return;
      }
      drag = { wl: false };
      this.move(world(e), true);
    });
    c.addEventListener("pointermove", (e) => {
      if (!drag) return;
      if (drag.wl) {
        // (radiology's convention: horizontal widens the window, vertical moves the level)
        this.window = Math.max(1e-6, drag.w * Math.pow(1.01, e.clientX - drag.x));
        this.level = drag.l - (e.clientY - drag.y) * (drag.w / 200);
        this.onWindow(this.window, this.level, true);
      } else {
        this.move(world(e), true);
      }
    });
    c.addEventListener("pointerup", (e) => {
      if (!drag) return;
      if (drag.wl) this.onWindow(this.window, this.level, false);
      else this.move(world(e), false);
      drag = null;
    });
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      if (!pane.header) return;
      const k = AXIS_OF[pane.axis];
      const p = this.point.slice();
      p[k] += (e.deltaY > 0 ? -1 : 1) * this.spacing[k];
      this.move(p, false);
    }, { passive: false });
  }

  move(p, interactive) {
    this.setPoint(p);
    this.onPoint(this.point, interactive);
  }
}
