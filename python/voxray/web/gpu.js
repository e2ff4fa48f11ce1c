// The GPU preview: the volume as one WebGL2 3D texture, drawn in the browser while the user
// drags (the engine's exact frame replaces it when the user stops). Two methods, as in the
// course: view-aligned slicing (proxy polygons perpendicular to the view, clipped to the box,
// blended back to front) and single-pass ray marching (front to back, early termination).
// Both classify by the same table of extinction κ (per mm) and colour, so a sample's opacity
// is 1 − exp(−κ·Δ) for the distance Δ its ray travels to the next slice or sample: the image
// does not depend on the number of slices. MIP and MinIP by max/min blending. The optics are
// the engine's (classify/mod.rs): κ = −ln(1 − α)/unit, several functions add κ and mix colour
// by κ; shading is its Blinn–Phong headlight, faded below the gradient threshold.

import { cross, dot, norm, sub } from "./vec.js";

const TF_SIZE = 4096;

const VS_QUAD = `#version 300 es
in vec2 a_pos; out vec2 v_ndc;
void main() { v_ndc = a_pos; gl_Position = vec4(a_pos, 0.0, 1.0); }`;

const VS_SLICE = `#version 300 es
in vec3 a_world; uniform mat4 u_viewProj; out vec3 v_world;
void main() { v_world = a_world; gl_Position = u_viewProj * vec4(a_world, 1.0); }`;

// what every volume shader shares: the texture, the table, clipping and shading
const COMMON = `#version 300 es
precision highp float; precision highp sampler3D;
uniform sampler3D u_vol; uniform sampler2D u_tf;
uniform mat4 u_worldToTex; uniform vec3 u_dims;
uniform float u_scale, u_offset;          // value = texel · scale + offset
uniform vec2 u_tfRange;                   // the table's value range
uniform vec4 u_clip; uniform int u_clipOn; // keep dot(p, n) ≥ d
uniform vec3 u_cropLo, u_cropHi; uniform int u_cropOn;
uniform int u_shade; uniform vec4 u_material; // ambient, diffuse, specular, shininess
uniform float u_gradThreshold; uniform mat3 u_gradToWorld;
uniform vec3 u_eye; uniform vec3 u_fwd; uniform int u_persp;
uniform vec2 u_window;                    // lo, width of the projections' grey map
uniform int u_greyMap;
uniform int u_tf2dOn; uniform sampler2D u_tf2; // value × gradient magnitude: RGB, opacity per unit
uniform vec4 u_tf2Range; uniform vec2 u_tf2Size; uniform float u_unit;
vec3 texOf(vec3 w) { return (u_worldToTex * vec4(w, 1.0)).xyz; }
bool inside(vec3 w, vec3 t) {
  vec3 lo = 0.5 / u_dims, hi = 1.0 - lo;
  if (any(lessThan(t, lo)) || any(greaterThan(t, hi))) return false;
  if (u_clipOn == 1 && dot(w, u_clip.xyz) < u_clip.w) return false;
  if (u_cropOn == 1 && (any(lessThan(w, u_cropLo)) || any(greaterThan(w, u_cropHi)))) return false;
  return true;
}
float valueAt(vec3 t) { return texture(u_vol, t).r * u_scale + u_offset; }
vec4 optics(float v) { // rgb, κ per mm
  float u = clamp((v - u_tfRange.x) / (u_tfRange.y - u_tfRange.x), 0.0, 1.0);
  return texture(u_tf, vec2((u * float(${TF_SIZE - 1}) + 0.5) / float(${TF_SIZE}), 0.5));
}
vec3 gradientAt(vec3 t) { // (value per mm, world axes: central differences)
  vec3 d = 1.0 / u_dims;
  vec3 g = vec3(valueAt(t + vec3(d.x, 0, 0)) - valueAt(t - vec3(d.x, 0, 0)),
                valueAt(t + vec3(0, d.y, 0)) - valueAt(t - vec3(0, d.y, 0)),
                valueAt(t + vec3(0, 0, d.z)) - valueAt(t - vec3(0, 0, d.z)));
  return u_gradToWorld * g;
}
// the optics of a sample at texture point t: by value, or by value and gradient magnitude
// (the 2D table's opacity interpolated, then made κ, as the engine does)
vec4 opticsAt(float v, vec3 t) {
  if (u_tf2dOn == 0) return optics(v);
  float gm = length(gradientAt(t));
  vec2 f = clamp(vec2((v - u_tf2Range.x) / (u_tf2Range.y - u_tf2Range.x), (gm - u_tf2Range.z) / (u_tf2Range.w - u_tf2Range.z)), 0.0, 1.0);
  vec4 e = texture(u_tf2, (f * (u_tf2Size - 1.0) + 0.5) / u_tf2Size);
  return vec4(e.rgb, e.a > 0.0 ? -log(1.0 - min(e.a, 1.0 - 1e-7)) / u_unit : 0.0);
}
vec3 shade(vec3 c, vec3 t, vec3 view) {
  if (u_shade == 0) return c;
  vec3 g = gradientAt(t);
  float m = length(g);
  if (!(m > 0.0)) return c;
  float w = min(m / u_gradThreshold, 1.0);
  vec3 n = -g / m;
  if (dot(n, view) < 0.0) n = -n;
  float diff = u_material.x + u_material.y * max(dot(n, view), 0.0);
  float spec = 0.0;
  if (u_shade == 2) spec = u_material.z * pow(max(dot(n, view), 0.0), u_material.w); // (h = l = v)
  return c * (1.0 + w * (diff - 1.0)) + w * spec;
}
vec3 greyOf(float v) {
  if (u_greyMap == 1) return vec3(clamp((v - u_window.x) / u_window.y, 0.0, 1.0));
  return optics(v).rgb;
}`;

const FS_SLICE = COMMON + `
in vec3 v_world; uniform float u_spacing; uniform int u_mode; out vec4 o;
void main() {
  vec3 t = texOf(v_world);
  if (!inside(v_world, t)) discard;
  float v = valueAt(t);
  vec3 dir = u_persp == 1 ? normalize(v_world - u_eye) : u_fwd;
  // (MIP, MinIP: the value, by max/min blending; alpha ±1 marks a hit either way)
  if (u_mode != 0) { o = vec4(v, 0, 0, u_mode == 1 ? 1.0 : -1.0); return; }
  vec4 k = opticsAt(v, t);
  float a = 1.0 - exp(-k.a * u_spacing / max(dot(dir, u_fwd), 1e-3));
  if (a <= 0.0) discard;
  o = vec4(shade(k.rgb, t, -dir) * a, a);
}`;

const FS_MARCH = COMMON + `
in vec2 v_ndc; uniform vec3 u_right, u_up; uniform float u_step; uniform int u_mode;
uniform vec3 u_boxLo, u_boxHi; // the box in texture coordinates
uniform mat4 u_texToWorld; out vec4 o;
float hash(vec2 p) { return fract(sin(dot(p, vec2(12.9898, 78.233))) * 43758.5453); }
void main() {
  vec3 org = u_eye, dir = u_fwd + v_ndc.x * u_right + v_ndc.y * u_up;
  if (u_persp == 1) dir = normalize(dir); else { org = u_eye + v_ndc.x * u_right + v_ndc.y * u_up; dir = u_fwd; }
  // the box's entry and exit in world time, by the slab test in texture space
  vec3 to = texOf(org), td = (u_worldToTex * vec4(dir, 0.0)).xyz;
  vec3 inv = 1.0 / td;
  vec3 a = (u_boxLo - to) * inv, b = (u_boxHi - to) * inv;
  float t0 = max(max(max(min(a.x, b.x), min(a.y, b.y)), min(a.z, b.z)), 0.0);
  float t1 = min(min(max(a.x, b.x), max(a.y, b.y)), max(a.z, b.z));
  if (t1 <= t0) { o = vec4(0); return; }
  float ext = u_mode == 1 ? -1e30 : 1e30; bool hit = false;
  vec4 acc = vec4(0);
  for (float t = t0 + hash(gl_FragCoord.xy) * u_step; t < t1; t += u_step) {
    vec3 w = org + t * dir, tc = texOf(w);
    if (!inside(w, tc)) continue;
    float v = valueAt(tc);
    if (u_mode == 1) { ext = max(ext, v); hit = true; continue; }
    if (u_mode == 2) { ext = min(ext, v); hit = true; continue; }
    vec4 k = opticsAt(v, tc);
    float al = 1.0 - exp(-k.a * u_step);
    if (al <= 0.0) continue;
    acc.rgb += (1.0 - acc.a) * shade(k.rgb, tc, -dir) * al;
    acc.a += (1.0 - acc.a) * al;
    if (acc.a >= 0.99) break;
  }
  if (u_mode != 0) { o = hit ? vec4(greyOf(ext), 1.0) : vec4(0); return; }
  o = acc;
}`;

// the final pass: over the background, linear light to sRGB (the engine's curve)
const FS_SHOW = `#version 300 es
precision highp float; uniform sampler2D u_img; uniform vec3 u_bg; uniform int u_mode;
uniform vec2 u_window; uniform int u_greyMap; uniform sampler2D u_tf; uniform vec2 u_tfRange;
in vec2 v_ndc; out vec4 o;
vec3 srgb(vec3 x) { x = clamp(x, 0.0, 1.0); return mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, x)); }
void main() {
  vec4 c = texture(u_img, v_ndc * 0.5 + 0.5);
  if (u_mode == 3) { // slicing's MIP/MinIP: the extreme value, mapped now
    if (c.a == 0.0) { o = vec4(srgb(u_bg), 1.0); return; }
    float v = c.r; vec3 g;
    if (u_greyMap == 1) g = vec3(clamp((v - u_window.x) / u_window.y, 0.0, 1.0));
    else { float u = clamp((v - u_tfRange.x) / (u_tfRange.y - u_tfRange.x), 0.0, 1.0);
           g = texture(u_tf, vec2((u * float(${TF_SIZE - 1}) + 0.5) / float(${TF_SIZE}), 0.5)).rgb; }
    o = vec4(srgb(g), 1.0); return;
  }
  o = vec4(srgb(c.rgb + (1.0 - c.a) * u_bg), 1.0);
}`;

// an axis-aligned (or any) slice of the texture: world point of each pane pixel, windowed
const FS_MPR = `#version 300 es
precision highp float; precision highp sampler3D;
uniform sampler3D u_vol; uniform mat4 u_worldToTex; uniform vec3 u_dims;
uniform float u_scale, u_offset; uniform vec3 u_centre, u_u, u_v; uniform vec2 u_pixel, u_size;
uniform vec2 u_window; in vec2 v_ndc; out vec4 o;
void main() {
  vec2 px = (v_ndc * 0.5 + 0.5) * u_size - 0.5; px.y = u_size.y - 1.0 - px.y; // (row 0 on top)
  vec3 w = u_centre + (px.x - (u_size.x - 1.0) / 2.0) * u_pixel.x * u_u + (px.y - (u_size.y - 1.0) / 2.0) * u_pixel.y * u_v;
  vec3 t = (u_worldToTex * vec4(w, 1.0)).xyz;
  vec3 lo = 0.5 / u_dims, hi = 1.0 - lo;
  if (any(lessThan(t, lo - 1e-6)) || any(greaterThan(t, hi + 1e-6))) { o = vec4(0, 0, 0, 1); return; }
  float v = texture(u_vol, clamp(t, lo, hi)).r * u_scale + u_offset;
  float g = clamp((v - (u_window.y - u_window.x / 2.0)) / u_window.x, 0.0, 1.0);
  o = vec4(vec3(floor(g * 255.0 + 0.5) / 255.0), 1.0);
}`;

function compile(gl, vs, fs) {
  const p = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    gl.attachShader(p, s);
  }
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  const u = new Proxy({}, { get: (c, name) => (c[name] ??= gl.getUniformLocation(p, name)) });
  return { p, u };
}

// The engine's camera frame for a w × h image: eye, forward, right and up scaled so that a
// pixel's ray is fwd + sx·right + sy·up (camera.rs).
export function cameraFrame(cam, w, h) {
  const fwd = norm(sub(cam.focal_point, cam.position));
  let right = norm(cross(fwd, cam.view_up));
  let up = cross(right, fwd);
  const persp = cam.projection !== "orthographic";
  const half = persp ? Math.tan((cam.view_angle * Math.PI) / 360) : cam.parallel_scale;
  right = right.map((x) => x * half * (w / h));
  up = up.map((x) => x * half);
  return { eye: cam.position, fwd, right, up, persp };
}

// The combined optics of transfer functions over [lo, hi], as the engine combines them.
export function opticsTable(tfs, lo, hi, unit) {
  const out = new Float32Array(TF_SIZE * 4);
  const interp = (pts, v, k) => {
    if (v <= pts[0][0]) return pts[0][k];
    for (let i = 1; i < pts.length; i++) {
      if (v <= pts[i][0]) {
        const span = pts[i][0] - pts[i - 1][0];
        const t = span > 0 ? (v - pts[i - 1][0]) / span : 1;
        return pts[i - 1][k] + t * (pts[i][k] - pts[i - 1][k]);
      }
    }
    return pts[pts.length - 1][k];
  };
  for (let i = 0; i < TF_SIZE; i++) {
    const v = lo + ((hi - lo) * i) / (TF_SIZE - 1);
    let kappa = 0, r = 0, g = 0, b = 0;
    for (const tf of tfs) {
      const a = Math.min(interp(tf.opacity, v, 1), 1 - 1e-7);
      if (a <= 0) continue;
      const k = -Math.log(1 - a) / unit;
      kappa += k;
      r += interp(tf.color, v, 1) * k; g += interp(tf.color, v, 2) * k; b += interp(tf.color, v, 3) * k;
    }
    if (tfs.length === 1 && kappa === 0) [r, g, b] = [1, 2, 3].map((c) => interp(tfs[0].color, v, c));
    else if (kappa > 0) [r, g, b] = [r / kappa, g / kappa, b / kappa];
    out.set([r, g, b, kappa], 4 * i);
  }
  return out;
}

export class GPUView {
  constructor(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext("webgl2", { antialias: false, preserveDrawingBuffer: true, premultipliedAlpha: false });
    if (!gl) throw new Error("this browser has no WebGL2");
    if (!gl.getExtension("EXT_color_buffer_float")) throw new Error("WebGL2 without float render targets");
    this.floatLinear = !!gl.getExtension("OES_texture_float_linear");
    this.gl = gl;
    this.maxTexture = gl.getParameter(gl.MAX_3D_TEXTURE_SIZE);
    this.progs = {
      slice: compile(gl, VS_SLICE, FS_SLICE),
      march: compile(gl, VS_QUAD, FS_MARCH),
      show: compile(gl, VS_QUAD, FS_SHOW),
      mpr: compile(gl, VS_QUAD, FS_MPR),
    };
    this.quad = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.quad);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, -1, 1, 1, 1]), gl.STATIC_DRAW);
    this.sliceBuf = gl.createBuffer();
    this.tfTex = gl.createTexture();
    this.vol = null;
    this.frames = 0;
  }

  // the texture the server made (its header: dims, format, scale, offset, spacing, origin, direction)
  upload(header, bytes) {
    const gl = this.gl, [nx, ny, nz] = header.dims;
    this.volTex = this.volTex || gl.createTexture();
    gl.bindTexture(gl.TEXTURE_3D, this.volTex);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    if (header.format === "r8") {
      gl.texImage3D(gl.TEXTURE_3D, 0, gl.R8, nx, ny, nz, 0, gl.RED, gl.UNSIGNED_BYTE, bytes);
    } else {
      const halves = new Uint16Array(bytes.buffer, bytes.byteOffset, bytes.byteLength / 2);
      gl.texImage3D(gl.TEXTURE_3D, 0, gl.R16F, nx, ny, nz, 0, gl.RED, gl.HALF_FLOAT, halves);
    }
    for (const p of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T, gl.TEXTURE_WRAP_R]) gl.texParameteri(gl.TEXTURE_3D, p, gl.CLAMP_TO_EDGE);
    this.vol = header;
    this.setFilter("linear");
    // world → texture: t = ((Dᵀ(w − o)) / s + 0.5) / n
    const D = header.direction, s = header.spacing, o = header.origin, n = header.dims;
    const M = [0, 1, 2].map((i) => [0, 1, 2].map((j) => D[j][i] / (s[i] * n[i])));
    const t = [0, 1, 2].map((i) => 0.5 / n[i] - dot(M[i], o));
    // (column-major)
    this.worldToTex = new Float32Array([M[0][0], M[1][0], M[2][0], 0, M[0][1], M[1][1], M[2][1], 0, M[0][2], M[1][2], M[2][2], 0, t[0], t[1], t[2], 1]);
    // texel differences (one texel either side) → world gradient: D · diag(1 / (2 s))
    this.gradToWorld = new Float32Array([0, 1, 2].flatMap((j) => [0, 1, 2].map((i) => D[i][j] / (2 * s[j]))));
    // the box's corners in world mm (the voxel centres', as the engine's)
    this.corners = [];
    for (const z of [0, 1]) for (const y of [0, 1]) for (const x of [0, 1]) {
      const ijk = [x * (n[0] - 1) * s[0], y * (n[1] - 1) * s[1], z * (n[2] - 1) * s[2]];
      this.corners.push([0, 1, 2].map((i) => o[i] + D[i][0] * ijk[0] + D[i][1] * ijk[1] + D[i][2] * ijk[2]));
    }
  }

  setFilter(kind) {
    const gl = this.gl, f = kind === "nearest" ? gl.NEAREST : gl.LINEAR;
    gl.bindTexture(gl.TEXTURE_3D, this.volTex);
    gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_MIN_FILTER, f);
    gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_MAG_FILTER, f);
  }

  setTF(tfs, lo, hi, unit) {
    const gl = this.gl;
    this.tfRange = [lo, hi];
    gl.bindTexture(gl.TEXTURE_2D, this.tfTex);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, TF_SIZE, 1, 0, gl.RGBA, gl.FLOAT, opticsTable(tfs, lo, hi, unit));
    const f = this.floatLinear ? gl.LINEAR : gl.NEAREST;
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, f);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, f);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
  }

  // a 2D function (TransferFunction2D's JSON: table [gradient][value][rgba], value_range,
  // gradient_range); null for the 1D table of setTF
  setTF2D(tf, unit) {
    const gl = this.gl;
    if (!tf) { this.tf2 = null; return; }
    const ng = tf.table.length, nv = tf.table[0].length;
    const data = new Float32Array(tf.table.flat(2));
    this.tf2Tex = this.tf2Tex || gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.tf2Tex);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, nv, ng, 0, gl.RGBA, gl.FLOAT, data);
    const f = this.floatLinear ? gl.LINEAR : gl.NEAREST;
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, f);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, f);
    for (const p of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T]) gl.texParameteri(gl.TEXTURE_2D, p, gl.CLAMP_TO_EDGE);
    this.tf2 = { range: [...tf.value_range, ...tf.gradient_range], size: [nv, ng], unit };
  }

  target(w, h) {
    const gl = this.gl;
    if (this.fb && this.fbSize[0] === w && this.fbSize[1] === h) return;
    this.fbTex = this.fbTex || gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.fbTex);
    // (half floats: blendable wherever float targets are, and enough for a preview)
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA16F, w, h, 0, gl.RGBA, gl.HALF_FLOAT, null);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    this.fb = this.fb || gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.fb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, this.fbTex, 0);
    this.fbSize = [w, h];
  }

  uniforms(prog, v) {
    const gl = this.gl, u = prog.u;
    gl.useProgram(prog.p);
    gl.activeTexture(gl.TEXTURE0); gl.bindTexture(gl.TEXTURE_3D, this.volTex); gl.uniform1i(u.u_vol, 0);
    gl.activeTexture(gl.TEXTURE1); gl.bindTexture(gl.TEXTURE_2D, this.tfTex); gl.uniform1i(u.u_tf, 1);
    gl.uniformMatrix4fv(u.u_worldToTex, false, this.worldToTex);
    gl.uniform3fv(u.u_dims, this.vol.dims);
    gl.uniform1f(u.u_scale, this.vol.scale); gl.uniform1f(u.u_offset, this.vol.offset);
    gl.uniform2fv(u.u_tfRange, this.tfRange);
    const clip = v.clip;
    gl.uniform1i(u.u_clipOn, clip ? 1 : 0);
    if (clip) gl.uniform4f(u.u_clip, ...clip[1], dot(clip[0], clip[1]));
    gl.uniform1i(u.u_cropOn, v.crop ? 1 : 0);
    if (v.crop) { gl.uniform3f(u.u_cropLo, v.crop[0], v.crop[2], v.crop[4]); gl.uniform3f(u.u_cropHi, v.crop[1], v.crop[3], v.crop[5]); }
    gl.uniform1i(u.u_shade, { none: 0, lambert: 1, phong: 2 }[v.shading] ?? 0);
    gl.uniform4fv(u.u_material, v.shading === "phong" ? [0.15, 0.75, 0.3, 32] : [0, 1, 0, 1]);
    gl.uniform1f(u.u_gradThreshold, v.gradThreshold);
    gl.uniformMatrix3fv(u.u_gradToWorld, false, this.gradToWorld);
    gl.uniform3fv(u.u_eye, v.frame.eye); gl.uniform3fv(u.u_fwd, v.frame.fwd);
    gl.uniform1i(u.u_persp, v.frame.persp ? 1 : 0);
    gl.uniform2f(u.u_window, v.window[1] - v.window[0] / 2, v.window[0]);
    gl.uniform1i(u.u_greyMap, v.greyMap ? 1 : 0);
    gl.uniform1i(u.u_tf2dOn, this.tf2 ? 1 : 0);
    gl.activeTexture(gl.TEXTURE2);
    gl.bindTexture(gl.TEXTURE_2D, this.tf2 ? this.tf2Tex : this.tfTex);
    gl.uniform1i(u.u_tf2, 2);
    if (this.tf2) {
      gl.uniform4fv(u.u_tf2Range, this.tf2.range);
      gl.uniform2fv(u.u_tf2Size, this.tf2.size);
      gl.uniform1f(u.u_unit, this.tf2.unit);
    }
  }

  // `v`: {camera, width, height, method: "slicing" | "raymarch", mode: "dvr" | "mip" | "minip",
  //  step (mm), slices (count, or 0: box depth / step), shading, gradThreshold, clip, crop,
  //  window: [w, l], greyMap, background}
  render(v) {
    const gl = this.gl, W = v.width, H = v.height;
    if (this.canvas.width !== W || this.canvas.height !== H) { this.canvas.width = W; this.canvas.height = H; }
    v.frame = cameraFrame(v.camera, W, H);
    this.target(W, H);
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.fb);
    gl.viewport(0, 0, W, H);
    const proj = { dvr: 0, mip: 1, minip: 2 }[v.mode];
    let showMode = 0;
    if (v.method === "slicing") {
      const min = proj === 2;
      gl.clearColor(min ? 6e4 : -6e4, 0, 0, 0);
      if (proj === 0) gl.clearColor(0, 0, 0, 0);
      gl.clear(gl.COLOR_BUFFER_BIT);
      const { spacing } = this.slices(v);
      const prog = this.progs.slice;
      this.uniforms(prog, v);
      gl.uniformMatrix4fv(prog.u.u_viewProj, false, viewProj(v.frame, v.camera, W, H, this.corners));
      gl.uniform1f(prog.u.u_spacing, spacing);
      gl.uniform1i(prog.u.u_mode, proj);
      gl.enable(gl.BLEND);
      if (proj === 0) { gl.blendEquation(gl.FUNC_ADD); gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA); }
      else { gl.blendEquation(proj === 1 ? gl.MAX : gl.MIN); gl.blendFunc(gl.ONE, gl.ONE); }
      const loc = gl.getAttribLocation(prog.p, "a_world");
      gl.bindBuffer(gl.ARRAY_BUFFER, this.sliceBuf);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
      gl.drawArrays(gl.TRIANGLES, 0, this.sliceVerts);
      gl.disable(gl.BLEND);
      if (proj !== 0) showMode = 3;
    } else {
      gl.clearColor(0, 0, 0, 0);
      gl.clear(gl.COLOR_BUFFER_BIT);
      const prog = this.progs.march;
      this.uniforms(prog, v);
      gl.uniform3fv(prog.u.u_right, v.frame.right); gl.uniform3fv(prog.u.u_up, v.frame.up);
      gl.uniform1f(prog.u.u_step, v.step);
      gl.uniform1i(prog.u.u_mode, proj);
      const lo = this.vol.dims.map((n) => 0.5 / n);
      gl.uniform3fv(prog.u.u_boxLo, lo); gl.uniform3fv(prog.u.u_boxHi, lo.map((x) => 1 - x));
      this.drawQuad(prog);
    }
    // show: over the background, to sRGB
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, W, H);
    const show = this.progs.show;
    gl.useProgram(show.p);
    gl.activeTexture(gl.TEXTURE0); gl.bindTexture(gl.TEXTURE_2D, this.fbTex); gl.uniform1i(show.u.u_img, 0);
    gl.activeTexture(gl.TEXTURE1); gl.bindTexture(gl.TEXTURE_2D, this.tfTex); gl.uniform1i(show.u.u_tf, 1);
    gl.uniform3fv(show.u.u_bg, v.background);
    gl.uniform1i(show.u.u_mode, showMode);
    gl.uniform2f(show.u.u_window, v.window[1] - v.window[0] / 2, v.window[0]);
    gl.uniform1i(show.u.u_greyMap, v.greyMap ? 1 : 0);
    gl.uniform2fv(show.u.u_tfRange, this.tfRange);
    this.drawQuad(show);
    this.frames += 1;
  }

  drawQuad(prog) {
    const gl = this.gl, loc = gl.getAttribLocation(prog.p, "a_pos");
    gl.bindBuffer(gl.ARRAY_BUFFER, this.quad);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 0, 0);
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
  }

  // The proxy polygons: planes perpendicular to the view, `step` mm apart (or `slices` of
  // them across the box's depth), each cut to the box, as triangles, far to near.
  slices(v) {
    const f = v.frame.fwd, depths = this.corners.map((c) => dot(sub(c, v.frame.eye), f));
    const near = Math.min(...depths), far = Math.max(...depths);
    const spacing = v.slices > 0 ? (far - near) / v.slices : v.step;
    const edges = [];
    for (let a = 0; a < 8; a++) for (let b = a + 1; b < 8; b++) if ([1, 2, 4].includes(a ^ b)) edges.push([a, b]);
    const right = norm(v.frame.right), up = norm(v.frame.up);
    const verts = [];
    for (let d = far - spacing / 2; d > near; d -= spacing) {
      const pts = [];
      for (const [a, b] of edges) {
        const da = depths[a] - d, db = depths[b] - d;
        if ((da <= 0 && db > 0) || (db <= 0 && da > 0)) {
          const t = da / (da - db), A = this.corners[a], B = this.corners[b];
          pts.push(A.map((x, i) => x + t * (B[i] - x)));
        }
      }
      if (pts.length < 3) continue;
      const c = [0, 1, 2].map((i) => pts.reduce((s, p) => s + p[i], 0) / pts.length);
      pts.sort((p, q) => Math.atan2(dot(sub(p, c), up), dot(sub(p, c), right)) - Math.atan2(dot(sub(q, c), up), dot(sub(q, c), right)));
      for (let i = 1; i + 1 < pts.length; i++) verts.push(...pts[0], ...pts[i], ...pts[i + 1]);
    }
    const gl = this.gl;
    gl.bindBuffer(gl.ARRAY_BUFFER, this.sliceBuf);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(verts), gl.DYNAMIC_DRAW);
    this.sliceVerts = verts.length / 3;
    return { spacing };
  }

  // A slice from the texture into an RGBA array (h × w × 4, grey): the plane of a slice header
  // (centre, u, v, pixel, width, height) with window/level, nearest or linear.
  slicePixels(h, window, level, filter) {
    const gl = this.gl, W = h.width, H = h.height;
    this.setFilter(filter);
    if (!this.mprFb) { this.mprFb = gl.createFramebuffer(); this.mprTex = gl.createTexture(); }
    gl.bindTexture(gl.TEXTURE_2D, this.mprTex);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, W, H, 0, gl.RGBA, gl.UNSIGNED_BYTE, null);
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.mprFb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, this.mprTex, 0);
    gl.viewport(0, 0, W, H);
    const p = this.progs.mpr, u = p.u;
    gl.useProgram(p.p);
    gl.activeTexture(gl.TEXTURE0); gl.bindTexture(gl.TEXTURE_3D, this.volTex); gl.uniform1i(u.u_vol, 0);
    gl.uniformMatrix4fv(u.u_worldToTex, false, this.worldToTex);
    gl.uniform3fv(u.u_dims, this.vol.dims);
    gl.uniform1f(u.u_scale, this.vol.scale); gl.uniform1f(u.u_offset, this.vol.offset);
    gl.uniform3fv(u.u_centre, h.centre); gl.uniform3fv(u.u_u, h.u); gl.uniform3fv(u.u_v, h.v);
    gl.uniform2fv(u.u_pixel, h.pixel); gl.uniform2f(u.u_size, W, H);
    gl.uniform2f(u.u_window, window, level);
    this.drawQuad(p);
    const out = new Uint8ClampedArray(W * H * 4);
    gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, out);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.setFilter("linear");
    // (GL's rows run bottom to top; the shader drew row 0 at the bottom, so flip back)
    const flipped = new Uint8ClampedArray(out.length), row = W * 4;
    for (let y = 0; y < H; y++) flipped.set(out.subarray((H - 1 - y) * row, (H - y) * row), y * row);
    return flipped;
  }
}

// world → clip space for the slicing pass: the engine's camera as a GL view and projection
function viewProj(frame, cam, W, H, corners) {
  const f = frame.fwd, r = norm(frame.right), u = norm(frame.up), e = frame.eye;
  const depths = corners.map((c) => dot(sub(c, e), f));
  const near = Math.max(Math.min(...depths) * 0.5, 1e-3), far = Math.max(...depths) * 1.5 + 1;
  // view: rows r, u, −f
  const V = [r[0], u[0], -f[0], 0, r[1], u[1], -f[1], 0, r[2], u[2], -f[2], 0, -dot(r, e), -dot(u, e), dot(f, e), 1];
  let P;
  if (frame.persp) {
    const t = 1 / Math.tan((cam.view_angle * Math.PI) / 360), a = W / H;
    P = [t / a, 0, 0, 0, 0, t, 0, 0, 0, 0, -(far + near) / (far - near), -1, 0, 0, (-2 * far * near) / (far - near), 0];
  } else {
    const s = cam.parallel_scale, a = W / H;
    P = [1 / (s * a), 0, 0, 0, 0, 1 / s, 0, 0, 0, 0, -2 / (far - near), 0, 0, 0, -(far + near) / (far - near), 1];
  }
  const out = new Float32Array(16);
  for (let c = 0; c < 4; c++) for (let row = 0; row < 4; row++) {
    let s = 0;
    for (let k = 0; k < 4; k++) s += P[k * 4 + row] * V[c * 4 + k];
    out[c * 4 + row] = s;
  }
  return out;
}
