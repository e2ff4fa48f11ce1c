"""``voxray.render``: the one entry point to every integrator."""

from __future__ import annotations

import sys
import threading
import time
import warnings

import numpy as np

from . import _core
from .camera import Camera, _rows
from .transfer import resolve
from .volume import Volume

MODES = ("dvr", "mip", "minip", "average", "iso")
SHADINGS = ("none", "lambert", "phong")
GRADIENTS = ("central", "forward", "backward", "sobel")
# (ambient, diffuse, specular, shininess) of each shading model
MATERIALS = {
    "none": (0.0, 1.0, 0.0, 1.0),
    "lambert": (0.0, 1.0, 0.0, 1.0),
    "phong": (0.15, 0.75, 0.3, 32.0),
}
_ISO_PALETTE = [(0.93, 0.78, 0.68), (0.95, 0.93, 0.85), (0.55, 0.75, 0.95), (0.9, 0.45, 0.4)]
INTERPOLATIONS = ("nearest", "trilinear", "catmull-rom", "bspline")


def set_num_threads(n: int) -> None:
    """Render threads; 0 restores the default (RAYON_NUM_THREADS, else one per core)."""
    if int(n) < 0:
        raise ValueError(f"thread count must be ≥ 0, got {n}")
    _core.set_num_threads(int(n))


def get_num_threads() -> int:
    return _core.get_num_threads()


def _parse_size(size):
    try:
        w, h = (int(s) for s in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height), got {size!r}") from None
    if w < 1 or h < 1:
        raise ValueError(f"image size must be at least 1×1, got {w}×{h}")
    return w, h


def _window_level(volume, window, level):
    if window is None and level is None:
        return None
    lo, hi = volume.range
    if window is None:
        window = max(hi - lo, 1e-12)
    if level is None:
        level = 0.5 * (lo + hi)
    if not window > 0:
        raise ValueError(f"window must be positive, got {window}")
    return float(window), float(level)


def _light(light):
    if light is None or light == "headlight":
        return "headlight", (0.0, 0.0, 1.0)
    if isinstance(light, dict) and len(light) == 1:
        ((kind, vec),) = light.items()
    elif isinstance(light, (list, tuple)) and len(light) == 2 and isinstance(light[0], str):
        kind, vec = light
    else:
        kind, vec = "camera", light
    v = tuple(float(x) for x in vec)
    if kind not in ("camera", "world") or len(v) != 3 or not any(v):
        raise ValueError(
            f"light must be 'headlight', ('camera', (x, y, z)) or ('world', (x, y, z)), got {light!r}"
        )
    return kind, v


def _surfaces(iso, iso_colors):
    values = [float(iso)] if np.isscalar(iso) else [float(v) for v in iso]
    if not values or not all(np.isfinite(values)):
        raise ValueError(f"iso must be a finite value or a list of them, got {iso!r}")
    if iso_colors is None:
        iso_colors = [_ISO_PALETTE[i % len(_ISO_PALETTE)] for i in range(len(values))]
    elif len(iso_colors) and np.isscalar(iso_colors[0]):
        iso_colors = [iso_colors]
    if len(iso_colors) != len(values):
        raise ValueError(
            f"iso_colors needs one RGB or RGBA tuple per iso value ({len(values)}), got {len(iso_colors)}"
        )
    out = []
    for v, c in zip(values, iso_colors, strict=True):
        c = tuple(float(x) for x in c)
        if len(c) not in (3, 4) or not all(0 <= x <= 1 for x in c):
            raise ValueError(f"iso colour {c} must be RGB or RGBA in [0, 1]")
        out.append((v, c[:3], c[3] if len(c) == 4 else 1.0))
    return out


def _scene(clip_planes, crop, geometry, camera, size):
    planes = []
    for item in clip_planes or []:
        try:
            point, normal = item
            planes.append((tuple(float(x) for x in point), tuple(float(x) for x in normal)))
        except (TypeError, ValueError):
            raise ValueError(
                f"a clip plane is (point, normal), each three numbers; got {item!r}"
            ) from None
        if len(planes[-1][0]) != 3 or len(planes[-1][1]) != 3 or not any(planes[-1][1]):
            raise ValueError(
                f"a clip plane is (point, normal) with a non-zero normal; got {item!r}"
            )
    box = None
    if crop is not None:
        box = tuple(float(x) for x in crop)
        if len(box) != 6:
            raise ValueError(f"crop is (xmin, xmax, ymin, ymax, zmin, zmax), got {crop!r}")
    layer = None
    if geometry:
        from .mesh import Mesh, mesh_layer
        from .slicing import SlicePlane

        layers = []
        for g in geometry:
            if isinstance(g, SlicePlane):
                layers.append(g.layer(camera, size))
            elif isinstance(g, Mesh):
                layers.append(mesh_layer(g, camera, size))
            elif (
                isinstance(g, tuple)
                and len(g) == 2
                and isinstance(g[0], Mesh)
                and isinstance(g[1], dict)
            ):
                layers.append(mesh_layer(g[0], camera, size, **g[1]))  # (mesh, {colour, shading…})
            else:
                raise TypeError(
                    f"geometry items must be voxray.SlicePlane or voxray.Mesh objects, got {type(g).__name__}"
                )
        layer = _merge_layers(layers)
    return planes, box, layer


def _merge_layers(layers):
    """Front-to-back composite of several geometry layers; the depth is the nearest one."""
    rgba = np.stack([r for r, _ in layers])  # (k, h, w, 4)
    depth = np.stack([d for _, d in layers])  # (k, h, w)
    order = np.argsort(depth, axis=0)
    rgba = np.take_along_axis(rgba, order[..., None], axis=0)
    out = np.zeros(rgba.shape[1:], np.float32)
    for k in range(rgba.shape[0]):
        out += (1 - out[..., 3:4]) * rgba[k]
    return out, depth.min(axis=0).astype(np.float32)


def gradient(volume: Volume, scheme: str = "central") -> np.ndarray:
    """The world-space gradient at every voxel: float32 ``(3, nz, ny, nx)``, components in
    (x, y, z) order, in value per mm, honest about spacing and orientation. Central
    differences turn one-sided at the borders, so a linear ramp is exact everywhere.

    Note the size: 12 bytes per voxel (the renderer never needs this array; it computes
    gradients on the fly)."""
    if not isinstance(volume, Volume):
        volume = Volume(volume)
    if scheme not in GRADIENTS:
        raise ValueError(
            f"unknown gradient scheme {scheme!r}; choose one of {', '.join(GRADIENTS)}"
        )
    a = np.ascontiguousarray(volume.array)
    return _core.gradient(a, volume.spacing, volume.origin, _rows(volume.direction), scheme)


def render(
    volume: Volume,
    mode: str = "dvr",
    tf=None,
    camera: Camera | None = None,
    size=(512, 512),
    step: float | None = None,
    interpolation: str = "trilinear",
    classification: str = "post",
    optical_model: str = "emission-absorption",
    opacity_unit_distance: float | None = None,
    early_termination: float = 0.99,
    compositing: str = "front-to-back",
    jitter: bool = True,
    seed: int = 0,
    background=(0.0, 0.0, 0.0),
    window: float | None = None,
    level: float | None = None,
    progress: bool | None = None,
    empty_space_skipping: bool = True,
    iso=None,
    iso_colors=None,
    gradient: str = "central",
    shading: str | None = None,
    light=None,
    material: dict | None = None,
    gradient_threshold: float | None = None,
    gradient_cache: bool = False,
    return_depth: bool = False,
    clip_planes=None,
    crop=None,
    geometry=None,
    return_stats: bool = False,
):
    """Renders `volume`; returns float32 ``(h, w, 4)`` premultiplied linear RGBA in [0, 1].

    * ``mode``: ``"dvr"`` (the volume rendering integral), ``"mip"``, ``"minip"``, ``"average"``.
    * ``tf``: a preset name (see ``voxray.presets``), a :class:`TransferFunction`, a list of
      them (combined), a :class:`TransferFunction2D` or a JSON path. DVR defaults to
      ``ct-bone-skin`` for data in HU and ``"auto"`` otherwise (transparent up to Otsu's
      threshold of the histogram, then a grey ramp: see ``voxray.transfer.auto``); projections map through
      window/level to grey unless a `tf` supplies a colour map.
    * ``step``: world-space sample distance in mm (default half the smallest spacing).
    * ``opacity_unit_distance``: the length (mm) a TF opacity refers to (default the
      smallest spacing); opacities are corrected for the step so the image does not change.
    * ``window``/``level``: the grey map of projections,
      grey = clamp((v − (level − window/2)) / window, 0, 1); default the value range.
    * ``progress``: show a progress bar on a terminal after one second (None = auto).
    * ``empty_space_skipping``: skip macrocells that cannot contribute (never changes the
      image; off only to measure or to prove that).
    * ``mode="iso"``: shaded iso-surfaces of the trilinear interpolant at ``iso`` (a value or a
      list), found by exact cell traversal; ``iso_colors`` holds one RGB or RGBA per value.
    * ``gradient``: ``"central"``, ``"forward"``, ``"backward"`` or ``"sobel"`` (the normals).
    * ``shading``: ``"none"``, ``"lambert"`` or ``"phong"`` (default: lambert for iso, none
      otherwise); ``light``: ``"headlight"``, ``("camera", (x, y, z))`` or ``("world", (x, y,
      z))``, the direction toward the light; ``material``: ambient, diffuse, specular,
      shininess. In DVR the shading fades out below ``gradient_threshold`` (value per mm).
    * ``gradient_cache``: precompute the gradient once (6 bytes per voxel: an octahedral
      normal and a bfloat16 magnitude) instead of computing it at every sample. It pays for
      ``sobel`` (27 taps a gradient: the shaded bench phantom at 512², 128 → 100 ms); central
      and one-sided differences are faster from the voxels (63 against 83 ms, 79 against 104).
    * ``clip_planes``: ``[(point, normal), ...]`` in world mm; the side the normal points to is
      kept. ``crop``: ``(xmin, xmax, ymin, ymax, zmin, zmax)`` world mm; only its inside is drawn.
    * ``geometry``: objects drawn inside the volume at their correct depth:
      :class:`voxray.SlicePlane`, :class:`voxray.Mesh` or ``(mesh, {"color": …, "shading": …})``;
      rays stop at them and what lies in front is composited over them.
    * ``return_depth``: also return the per-pixel depth (world mm along the ray from the eye,
      or from the camera plane for orthographic views; ``inf`` where nothing was hit).
    * ``return_stats``: also return a dict of what the render did: ``samples``, the samples
      reconstructed along all rays after skipping and early termination (DVR and projections;
      ``None`` for iso), as ``voxray bench`` reports them; ``rays``, the rays cast (pixels
      whose ray met the volume and was integrated: not those outside the box or the image's
      footprint of what the transfer function or iso-value can show). The same image, from a
      counting instance of the integrators, so it is for measuring, not for timing.

    RGB is the accumulated colour plus (1 − A)·background; alpha is the accumulated opacity A
    (projections: 1 where the ray crosses the volume, 0 where it misses). NaN voxels are
    treated as empty space.
    """
    if not isinstance(volume, Volume):
        volume = Volume(volume)
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
    if interpolation not in INTERPOLATIONS:
        raise ValueError(
            f"unknown interpolation {interpolation!r}; choose one of {', '.join(INTERPOLATIONS)}"
        )
    w, h = _parse_size(size)
    if step is not None and not (np.isfinite(step) and step > 0):
        raise ValueError(f"step must be a positive number of mm, got {step}")
    if opacity_unit_distance is None:
        opacity_unit_distance = min(volume.spacing)
    if not (np.isfinite(opacity_unit_distance) and opacity_unit_distance > 0):
        raise ValueError(f"opacity_unit_distance must be positive, got {opacity_unit_distance}")
    if camera is None:
        camera = Camera.orbit(volume)
    if mode == "dvr" or (tf is not None and mode != "iso"):
        tfs, tf2d = resolve(tf, volume)
    else:
        tfs, tf2d = [], None
    surfaces = []
    if mode == "iso":
        if iso is None:
            raise ValueError("mode='iso' needs iso=VALUE (or a list of values)")
        surfaces = _surfaces(iso, iso_colors)
    if shading is None:
        shading = "lambert" if mode == "iso" else "none"
    if shading not in SHADINGS:
        raise ValueError(f"unknown shading {shading!r}; choose one of {', '.join(SHADINGS)}")
    if gradient not in GRADIENTS:
        raise ValueError(f"unknown gradient {gradient!r}; choose one of {', '.join(GRADIENTS)}")
    mat = dict(
        zip(("ambient", "diffuse", "specular", "shininess"), MATERIALS[shading], strict=True)
    )
    unknown = set(material or {}) - set(mat)
    if unknown:
        raise ValueError(
            f"unknown material keys {sorted(unknown)}; use ambient, diffuse, specular, shininess"
        )
    mat.update({k: float(v) for k, v in (material or {}).items()})
    light_kind, light_vec = _light(light)
    if gradient_threshold is not None and not gradient_threshold > 0:
        raise ValueError(f"gradient_threshold must be positive, got {gradient_threshold}")
    if volume.dtype.kind == "f" and volume.nan_count:
        warnings.warn(
            f"the volume has {volume.nan_count} NaN voxels; they are treated as empty space",
            stacklevel=2,
        )
    bg = tuple(float(x) for x in background)
    if len(bg) != 3:
        raise ValueError(f"background must be (r, g, b), got {background!r}")
    array = volume.array
    if not array.flags.c_contiguous:
        array = np.ascontiguousarray(array)
    kwargs = dict(
        mode=mode,
        size=(w, h),
        tfs=[t.arrays() for t in tfs],
        tf2d=None if tf2d is None else (tf2d.table, tf2d.value_range, tf2d.gradient_range),
        opacity_unit_distance=float(opacity_unit_distance),
        step=None if step is None else float(step),
        interpolation=interpolation,
        classification=classification,
        optical_model=optical_model,
        compositing=compositing,
        early_termination=float(early_termination),
        jitter=bool(jitter),
        seed=int(seed),
        background=bg,
        window_level=_window_level(volume, window, level),
        empty_space_skipping=bool(empty_space_skipping),
        surfaces=surfaces,
        shading=(
            shading,
            tuple(mat.values()),
            light_kind,
            light_vec,
            gradient,
            None if gradient_threshold is None else float(gradient_threshold),
            bool(gradient_cache),
        ),
    )

    kwargs["scene"] = _scene(clip_planes, crop, geometry, camera, (w, h))

    def call(p):
        return _core.render_volume(
            array,
            volume.spacing,
            volume.origin,
            _rows(volume.direction),
            camera._engine(),
            progress=p,
            prepared=volume._accel(),
            count_samples=bool(return_stats),
            **kwargs,
        )

    rgba, depth, samples, rays = run_with_progress(call, progress, label=f"render {mode} {w}×{h}")
    out = (rgba, depth) if return_depth else (rgba,)
    if return_stats:
        out += ({"samples": samples, "rays": rays},)
    return out if len(out) > 1 else rgba


def run_with_progress(call, progress: bool | None, label: str):
    """Runs ``call(progress_handle)`` in a worker thread (the engine releases the GIL) and
    draws a progress bar on stderr if it takes longer than a second. Ctrl-C cancels it."""
    if progress is None:
        progress = sys.stderr.isatty()
    handle = _core.Progress()
    result: dict = {}

    def work():
        try:
            result["value"] = call(handle)
        except BaseException as e:  # re-raised in the caller's thread
            result["error"] = e

    t = threading.Thread(target=work, daemon=True)
    t0 = time.monotonic()
    t.start()
    shown = False
    try:
        while t.is_alive():
            t.join(0.05)
            if progress and time.monotonic() - t0 > 1.0 and t.is_alive():
                done, total = handle.get()
                _bar(label, done, total, time.monotonic() - t0)
                shown = True
    except KeyboardInterrupt:
        handle.cancel()
        t.join()
        raise
    if shown:
        _bar(label, 1, 1, time.monotonic() - t0)  # finished
        sys.stderr.write("\n")
    if "error" in result:
        raise result["error"]
    return result["value"]


def _bar(label, done, total, elapsed):
    frac = done / total if total else 0.0
    n = int(frac * 30)
    sys.stderr.write(f"\r{label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}% {elapsed:5.1f}s")
    sys.stderr.flush()


def render_progressive(volume: Volume, levels=(4, 2, 1), **kwargs):
    """Renders coarse-to-fine for an interactive viewer: yields ``(level, image)`` for each
    level, where level ``L`` renders ``size / L`` pixels with an ``L``× longer step (about
    ``L³`` times less work) and is upsampled to the full size; the last level (1) is exactly
    ``render(volume, **kwargs)`` — same seed, same final image. A viewer shows each image as
    it comes and drops the rest when the user moves on.
    """
    levels = [int(x) for x in levels]
    if not levels or levels[-1] != 1 or any(x < 1 for x in levels):
        raise ValueError(f"levels must be positive and end with 1, got {levels}")
    w, h = _parse_size(kwargs.get("size", (512, 512)))
    step = kwargs.get("step")
    if step is None:
        step = 0.5 * min(volume.spacing)
    for level in levels:
        if level == 1:
            yield 1, render(volume, **kwargs)
            continue
        sw, sh = max(1, -(-w // level)), max(1, -(-h // level))
        kw = dict(kwargs, size=(sw, sh), step=step * level, return_depth=False, progress=False)
        small = render(volume, **kw)
        # nearest upsampling: each coarse pixel covers level × level pixels of the full image
        big = np.repeat(np.repeat(small, level, axis=0), level, axis=1)[:h, :w]
        yield (
            level,
            (big, np.full((h, w), np.inf, np.float32)) if kwargs.get("return_depth") else big,
        )
