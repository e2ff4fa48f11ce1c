// The transfer-function editor: opacity points over the data's histogram (log counts) and
// colour stops on a bar beneath, in data values (HU for CT). Opacity points: drag, double-click
// to add, right-click to delete. Colour stops: click to pick a colour, drag, double-click the
// bar to add, right-click to delete. `onChange(tf, interactive)` gets the edited function.

const BAR = 22; // the colour bar's height, px
const PAD = 6;
const R = 5; // a point's radius, px

const hex = (c) => "#" + c.map((x) => Math.round(x * 255).toString(16).padStart(2, "0")).join("");
const rgb = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);

export class TFEditor {
  constructor(canvas, onChange) {
    this.c = canvas;
    this.g = canvas.getContext("2d");
    this.onChange = onChange;
    this.tf = null;
    this.hist = null;
    this.lo = 0;
    this.hi = 1;
    this.drag = null;
    this.picker = document.createElement("input");
    this.picker.type = "color";
    this.picker.style.position = "fixed";
    this.picker.style.opacity = "0";
    this.picker.style.pointerEvents = "none";
    document.body.appendChild(this.picker);
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("dblclick", (e) => this.dbl(e));
    canvas.addEventListener("contextmenu", (e) => { e.preventDefault(); this.remove(e); });
  }

  setHistogram(h) {
    this.hist = h;
    this.draw();
  }

  // `tf`: {color: [[v, r, g, b], ...], opacity: [[v, a], ...]} in data values.
  set(tf) {
    this.tf = { color: tf.color.map((p) => p.slice()), opacity: tf.opacity.map((p) => p.slice()) };
    const vals = [...this.tf.color.map((p) => p[0]), ...this.tf.opacity.map((p) => p[0])];
    const [dlo, dhi] = this.hist ? this.hist.range : [Math.min(...vals), Math.max(...vals)];
    // the data's range, widened to take in every point (a CT preset's −1024 … 3071)
    this.lo = Math.min(dlo, ...vals);
    this.hi = Math.max(dhi, ...vals);
    if (!(this.hi > this.lo)) this.hi = this.lo + 1;
    this.draw();
  }

  get plotH() { return this.c.height - BAR - 2 * PAD; }
  x(v) { return PAD + ((v - this.lo) / (this.hi - this.lo)) * (this.c.width - 2 * PAD); }
  v(x) { return this.lo + ((x - PAD) / (this.c.width - 2 * PAD)) * (this.hi - this.lo); }
  y(a) { return PAD + (1 - a) * this.plotH; }
  a(y) { return Math.min(1, Math.max(0, 1 - (y - PAD) / this.plotH)); }
  barY() { return this.c.height - BAR; }

  pos(e) {
    const r = this.c.getBoundingClientRect();
    return [((e.clientX - r.left) * this.c.width) / r.width, ((e.clientY - r.top) * this.c.height) / r.height];
  }

  hit(x, y) {
    if (!this.tf) return null;
    if (y >= this.barY() - 2) {
      let best = null;
      this.tf.color.forEach((p, i) => {
        const d = Math.abs(this.x(p[0]) - x);
        if (d <= R + 2 && (!best || d < best.d)) best = { kind: "color", i, d };
      });
      return best;
    }
    let best = null;
    this.tf.opacity.forEach((p, i) => {
      const d = Math.hypot(this.x(p[0]) - x, this.y(p[1]) - y);
      if (d <= R + 3 && (!best || d < best.d)) best = { kind: "opacity", i, d };
    });
    return best;
  }

  down(e) {
    if (e.button !== 0) return;
    const [x, y] = this.pos(e);
    const h = this.hit(x, y);
    if (!h) return;
    this.c.setPointerCapture(e.pointerId);
    this.drag = { ...h, x0: x, moved: false };
  }

  move(e) {
    if (!this.drag) return;
    const [x, y] = this.pos(e);
    if (!this.drag.moved && Math.abs(x - this.drag.x0) < 2 && this.drag.kind === "color") return;
    this.drag.moved = true;
    const pts = this.drag.kind === "color" ? this.tf.color : this.tf.opacity;
    const i = this.drag.i;
    const lo = i > 0 ? pts[i - 1][0] : this.lo;
    const hi = i < pts.length - 1 ? pts[i + 1][0] : this.hi;
    pts[i][0] = Math.min(hi, Math.max(lo, this.v(x)));
    if (this.drag.kind === "opacity") pts[i][1] = this.a(y);
    this.draw();
    this.onChange(this.value(), true);
  }

  up(e) {
    if (!this.drag) return;
    const d = this.drag;
    this.drag = null;
    if (d.moved) this.onChange(this.value(), false);
    else if (d.kind === "color") this.pick(d.i, e);
  }

  pick(i, e) {
    this.picker.value = hex(this.tf.color[i].slice(1));
    this.picker.style.left = `${e.clientX}px`;
    this.picker.style.top = `${e.clientY}px`;
    this.picker.oninput = () => {
      this.tf.color[i] = [this.tf.color[i][0], ...rgb(this.picker.value)];
      this.draw();
      this.onChange(this.value(), true);
    };
    this.picker.onchange = () => this.onChange(this.value(), false);
    this.picker.click();
  }

  dbl(e) {
    const [x, y] = this.pos(e);
    if (this.hit(x, y)) return;
    const v = this.v(x);
    if (y >= this.barY() - 2) {
      const c = this.colorAt(v);
      insert(this.tf.color, [v, ...c]);
    } else {
      insert(this.tf.opacity, [v, this.a(y)]);
    }
    this.draw();
    this.onChange(this.value(), false);
  }

  remove(e) {
    const [x, y] = this.pos(e);
    const h = this.hit(x, y);
    if (!h) return;
    const pts = h.kind === "color" ? this.tf.color : this.tf.opacity;
    if (pts.length <= 1) return; // (a function keeps at least one point of each kind)
    pts.splice(h.i, 1);
    this.draw();
    this.onChange(this.value(), false);
  }

  colorAt(v) {
    const c = this.tf.color;
    if (v <= c[0][0]) return c[0].slice(1);
    for (let i = 1; i < c.length; i++) {
      if (v <= c[i][0]) {
        const t = (v - c[i - 1][0]) / Math.max(c[i][0] - c[i - 1][0], 1e-12);
        return [1, 2, 3].map((k) => c[i - 1][k] + t * (c[i][k] - c[i - 1][k]));
      }
    }
    return c[c.length - 1].slice(1);
  }

  value() {
    return { color: this.tf.color.map((p) => p.slice()), opacity: this.tf.opacity.map((p) => p.slice()) };
  }

  draw() {
    const g = this.g, W = this.c.width, H = this.c.height;
    g.clearRect(0, 0, W, H);
    if (this.hist) {
      const [hlo, hhi] = this.hist.range, n = this.hist.counts.length;
      const logs = this.hist.counts.map((c) => Math.log1p(c));
      const top = Math.max(...logs, 1);
      g.fillStyle = "#3a4150";
      for (let i = 0; i < n; i++) {
        const x0 = this.x(hlo + (i / n) * (hhi - hlo)), x1 = this.x(hlo + ((i + 1) / n) * (hhi - hlo));
        const h = (logs[i] / top) * this.plotH;
        g.fillRect(x0, PAD + this.plotH - h, Math.max(1, x1 - x0), h);
      }
    }
    if (!this.tf) return;
    // the colour bar
    const grad = g.createLinearGradient(PAD, 0, W - PAD, 0);
    for (const p of this.tf.color) {
      const t = (p[0] - this.lo) / (this.hi - this.lo);
      if (t >= 0 && t <= 1) grad.addColorStop(t, hex(p.slice(1)));
    }
    g.fillStyle = this.tf.color.length ? grad : "#000";
    g.fillRect(PAD, this.barY() + 4, W - 2 * PAD, BAR - 8);
    for (const p of this.tf.color) {
      const x = this.x(p[0]);
      g.fillStyle = hex(p.slice(1));
      g.strokeStyle = "#fff";
      g.beginPath();
      g.moveTo(x, this.barY() + 2);
      g.lineTo(x - R, this.barY() + BAR - 2);
      g.lineTo(x + R, this.barY() + BAR - 2);
      g.closePath();
      g.fill();
      g.stroke();
    }
    // the opacity curve, filled with the colours it gives
    g.strokeStyle = "#e8ecf2";
    g.lineWidth = 1.5;
    g.beginPath();
    const o = this.tf.opacity;
    g.moveTo(this.x(this.lo), this.y(o[0][1]));
    for (const p of o) g.lineTo(this.x(p[0]), this.y(p[1]));
    g.lineTo(this.x(this.hi), this.y(o[o.length - 1][1]));
    g.stroke();
    for (const p of o) {
      g.fillStyle = hex(this.colorAt(p[0]));
      g.beginPath();
      g.arc(this.x(p[0]), this.y(p[1]), R, 0, 2 * Math.PI);
      g.fill();
      g.stroke();
    }
  }
}

function insert(pts, p) {
  let i = 0;
  while (i < pts.length && pts[i][0] <= p[0]) i++;
  pts.splice(i, 0, p);
}

// The window/level control: a grey ramp over the histogram; horizontal drag moves the level,
// vertical drag changes the window. `onChange(window, level, interactive)`.
export class WindowLevel {
  constructor(canvas, onChange) {
    this.c = canvas;
    this.g = canvas.getContext("2d");
    this.onChange = onChange;
    this.window = 1;
    this.level = 0;
    this.hist = null;
    let drag = null;
    canvas.addEventListener("pointerdown", (e) => {
      canvas.setPointerCapture(e.pointerId);
      drag = { x: e.clientX, y: e.clientY, w: this.window, l: this.level };
    });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const span = this.range()[1] - this.range()[0];
      const per = span / canvas.clientWidth;
      this.level = drag.l + (e.clientX - drag.x) * per;
      this.window = Math.max(span * 1e-4, drag.w * Math.pow(1.01, drag.y - e.clientY));
      this.draw();
      this.onChange(this.window, this.level, true);
    });
    canvas.addEventListener("pointerup", () => {
      if (drag) this.onChange(this.window, this.level, false);
      drag = null;
    });
  }

  range() { return this.hist ? this.hist.range : [this.level - this.window, this.level + this.window]; }

  set(window, level) {
    this.window = window;
    this.level = level;
    this.draw();
  }

  draw() {
    const g = this.g, W = this.c.width, H = this.c.height;
    g.clearRect(0, 0, W, H);
    const [lo, hi] = this.range();
    const x = (v) => ((v - lo) / (hi - lo)) * W;
    if (this.hist) {
      const logs = this.hist.counts.map((c) => Math.log1p(c));
      const top = Math.max(...logs, 1), n = logs.length;
      g.fillStyle = "#3a4150";
      for (let i = 0; i < n; i++) g.fillRect((i / n) * W, H - (logs[i] / top) * H, W / n + 0.5, (logs[i] / top) * H);
    }
    const a = x(this.level - this.window / 2), b = x(this.level + this.window / 2);
    g.strokeStyle = "#e8ecf2";
    g.lineWidth = 1.5;
    g.beginPath();
    g.moveTo(0, H - 2);
    g.lineTo(a, H - 2);
    g.lineTo(b, 2);
    g.lineTo(W, 2);
    g.stroke();
  }
}
