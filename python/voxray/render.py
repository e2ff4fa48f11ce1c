"""``voxray.render``: the one entry point to every integrator."""

from __future__ import annotations

import sys
import threading
import time
import warnings

import numpy as np

from . import _core
from .camera import Camera
from .errors import Cancelled
from .settings import GRADIENTS, SCATTERING_MODELS, RenderSettings
from .transfer import resolve
from .volume import Volume


def set_num_threads(n: int) -> None:
    """Render threads; 0 restores the default (RAYON_NUM_THREADS, else one per core)."""
    if int(n) < 0:
        raise ValueError(f"thread count must be ≥ 0, got {n}")
    _core.set_num_threads(int(n))


def get_num_threads() -> int:
    return _core.get_num_threads()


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
    return _core.gradient(volume, scheme)


_CALL = ("progress", "geometry", "return_depth", "return_stats", "cancel")


class CancelToken:
    """Stops a render from another thread: pass ``cancel=token`` to :func:`render` (or
    :func:`render_progressive`) and call ``token.cancel()``; the render raises
    :class:`voxray.Cancelled` within one tile's work. A token stays cancelled: use a new one
    for the next render."""

    def __init__(self):
        self._handle = _core.Progress()
        self._cancelled = False

    def cancel(self) -> None:
        self._cancelled = True
        self._handle.cancel()

    @property
    def cancelled(self) -> bool:
        return self._cancelled


def _settings(settings, options) -> RenderSettings:
    """`settings` (a RenderSettings, a mapping of its fields, or None) with `options` over it."""
    if settings is None:
        settings = RenderSettings()
    elif isinstance(settings, dict):
        settings = RenderSettings.from_dict(settings)
    elif not isinstance(settings, RenderSettings):
        raise TypeError(f"settings must be a voxray.RenderSettings, got {type(settings).__name__}")
    unknown = set(options) - set(RenderSettings.names())
    if unknown:
        raise TypeError(f"render() got an unexpected keyword argument {sorted(unknown)[0]!r}")
    return settings.replace(**options) if options else settings


def _items(geometry, method: str):
    """The geometry's items as (object, options): an object with `method`, or a
    ``(mesh, {options})`` pair."""
    for g in geometry:
        obj, opts = (
            g if isinstance(g, tuple) and len(g) == 2 and isinstance(g[1], dict) else (g, {})
        )
        if not hasattr(obj, method) or isinstance(obj, type):
            raise TypeError(
                f"geometry items must be voxray.SlicePlane or voxray.Mesh objects, got {type(g).__name__}"
            )
        yield obj, opts


def _layers(geometry, camera, size):
    """The geometry's layers for this camera, composited into one (None without geometry)."""
    if not geometry:
        return None
    return _merge_layers(
        [obj.layer(camera, size, **opts) for obj, opts in _items(geometry, "layer")]
    )


def _scene(geometry, model):
    """The scattering models' scene items of the geometry: meshes lit as opaque Lambertian
    surfaces of their colour, slice planes as planes textured with their display grey."""
    items = []
    for obj, opts in _items(geometry, "scene_item"):
        extra = sorted(set(opts) - {"color"})
        if extra:
            raise ValueError(
                f"with optical_model={model!r} a mesh is lit by the render's lights: "
                f"{extra[0]!r} does not apply (give only 'color', its albedo)"
            )
        item = obj.scene_item(**opts)
        if item is not None:
            items.append(item)
    return items


def render(
    volume: Volume,
    mode: str | None = None,
    *,
    settings: RenderSettings | None = None,
    progress: bool | None = None,
    geometry=None,
    return_depth: bool = False,
    return_stats: bool = False,
    cancel: CancelToken | None = None,
    **options,
):
    if cancel is not None and not isinstance(cancel, CancelToken):
        raise TypeError(f"cancel must be a voxray.CancelToken, got {type(cancel).__name__}")
    if not isinstance(volume, Volume):
        volume = Volume(volume)
    if mode is not None:
        options["mode"] = mode
    if volume.dtype == np.float64:
        lo, hi = volume.range
        big = float(np.finfo(np.float32).max)
        if max(abs(lo), abs(hi)) > big:
            raise ValueError(
                f"the volume's values ({lo:g} … {hi:g}) exceed float32's range (±{big:.3g}), "
                "in which the renderer samples; rescale them first"
            )
    s = _settings(settings, options)
    # (an option given here that this mode ignores is most likely a mistake: said, not
    # refused, since scripts pass one set of options to every mode; a settings object may
    # carry other modes' options, as a viewer's does when it switches modes)
    for name, modes in s.unused(options):
        warnings.warn(
            f"{name} does nothing in mode {s.mode!r}; it applies to {', '.join(modes)}",
            stacklevel=2,
        )
    camera = s.camera if s.camera is not None else Camera.orbit(volume, view=s.view)
    if s.mode == "dvr" or (s.tf is not None and s.mode != "iso"):
        tfs, tf2d = resolve(s.tf, volume)
    else:
        tfs, tf2d = [], None
    engine = s.engine(volume, count_samples=return_stats)
    if volume.dtype.kind == "f" and volume.nan_count:
        warnings.warn(
            f"the volume has {volume.nan_count} NaN voxels; they are treated as empty space",
            stacklevel=2,
        )
    unit = s.opacity_unit_distance if s.opacity_unit_distance is not None else min(volume.spacing)
    # (the scattering models light the geometry and its shadows; the others draw it for the
    # camera and composite the volume over it)
    lit = s.optical_model in SCATTERING_MODELS
    scene = _scene(geometry, s.optical_model) if lit and geometry else None
    layer = None if lit else _layers(geometry, camera, s.size)
    w, h = s.size

    def call(p):
        return _core.render_volume(
            volume,
            camera.to_dict(),
            engine,
            tfs=[t.arrays() for t in tfs],
            tf2d=None if tf2d is None else (tf2d.table, tf2d.value_range, tf2d.gradient_range),
            opacity_unit_distance=float(unit),
            layer=layer,
            scene=scene,
            progress=p,
            prepared=volume.prepared(),
        )

    rgba, depth, samples, rays = run_with_progress(
        call, progress, label=f"render {s.mode} {w}×{h}", cancel=cancel
    )
    if s.mode in ("dvr", "iso") and not rgba[..., 3].any():
        _say_why_empty(s, volume)
    out = (rgba, depth) if return_depth else (rgba,)
    if return_stats:
        out += ({"samples": samples, "rays": rays},)
    return out if len(out) > 1 else rgba


def _say_why_empty(s, volume):
    """Warns that a DVR or iso image shows nothing, with the likely reason."""
    lo, hi = volume.range
    if s.mode == "iso":
        values = [s.iso] if np.isscalar(s.iso) else list(s.iso)
        out = [v for v in values if not lo <= v <= hi]
        why = (
            f"the iso-value {', '.join(f'{v:g}' for v in out)} lies outside the data range {lo:g} … {hi:g}"
            if out
            else "no iso-surface is in view"
        )
    elif not (np.isfinite(lo) and np.isfinite(hi)):
        why = "the volume holds no finite value"
    else:
        why = f"the transfer function makes every sample of the range {lo:g} … {hi:g} transparent, or nothing is in view"
    warnings.warn(f"the image is empty: {why}", stacklevel=3)


def _options_doc() -> str:
    lines = []
    for name, default, meta in RenderSettings.options():
        choices = f" One of {', '.join(meta['choices'])}." if meta.get("choices") else ""
        lines.append(f"    * ``{name}`` (default ``{default!r}``): {meta['help']}.{choices}")
    return "\n".join(lines)


render.__doc__ = f"""Renders `volume`; returns float32 ``(h, w, 4)`` premultiplied linear RGBA in [0, 1].

    Every option below is a field of :class:`voxray.RenderSettings`; pass them as keywords, or
    as ``settings=RenderSettings(...)`` (keywords given beside it replace its fields).

{_options_doc()}

    Besides the settings:

    * ``progress``: a progress bar on a terminal after one second (None = when on a terminal).
    * ``geometry``: objects drawn inside the volume at their correct depth
      (:class:`voxray.SlicePlane`, :class:`voxray.Mesh`, or ``(mesh, {{"color": …, "shading":
      …}})``); rays stop at them and what lies in front is composited over them. With
      ``optical_model`` single- or multiple-scattering they are lit instead: opaque Lambertian
      surfaces (a mesh's ``color`` its albedo, a slice its display grey) that cast shadows on
      the medium and each other and receive the medium's.
    * ``return_depth``: also return the per-pixel depth (world mm along the ray from the eye,
      or from the camera plane for orthographic views; ``inf`` where nothing was hit): DVR's
      and single scattering's first sample that contributes or surface met, multiple
      scattering's nearest first collision or surface of the pixel's paths.
    * ``cancel``: a :class:`voxray.CancelToken`; cancelling it from another thread stops the
      render, which raises :class:`voxray.Cancelled` (a viewer drops a superseded frame so).
    * ``return_stats``: also return ``{{"samples", "rays"}}``: the samples reconstructed after
      skipping and early termination (DVR and projections; ``None`` for iso) and the rays cast.

    RGB is the accumulated colour plus (1 − A)·background; alpha is the accumulated opacity A
    (projections: 1 where the ray crosses the volume). NaN voxels are empty space. RGB lies in
    [0, A] but for light the model adds: a Phong highlight can raise it above A (and above 1
    with a specular above 1), and the emission-only model's RGB, c·κ·L, is not bounded by 1;
    ``to_srgb8`` clamps at display.
    """


def run_with_progress(
    call, progress: bool | None, label: str, delay: float = 1.0, cancel: CancelToken | None = None
):
    """Runs ``call(progress_handle)`` in a worker thread (the engine releases the GIL) and
    draws a progress bar on stderr once it has run `delay` seconds. Ctrl-C, or `cancel`,
    cancels it (raising :class:`voxray.Cancelled`)."""
    if progress is None:
        progress = sys.stderr.isatty()
    handle = cancel._handle if cancel is not None else _core.Progress()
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
            if progress and time.monotonic() - t0 >= delay and t.is_alive():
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
        e = result["error"]
        if cancel is not None and cancel.cancelled and isinstance(e, RuntimeError):
            raise Cancelled("render cancelled") from None
        raise e
    return result["value"]


def _bar(label, done, total, elapsed):
    frac = done / total if total else 0.0
    n = int(frac * 30)
    sys.stderr.write(f"\r{label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}% {elapsed:5.1f}s")
    sys.stderr.flush()


def coarse_settings(settings: RenderSettings, volume: Volume, level: int) -> RenderSettings:
    """The settings of `render_progressive`'s level `level`: ``size / level`` pixels (rounded
    up) and a `level`× longer step; multiple scattering traces one path a pixel there."""
    w, h = settings.size
    step = settings.step if settings.step is not None else 0.5 * min(volume.spacing)
    size = (max(1, -(-w // level)), max(1, -(-h // level)))
    coarse = settings.replace(size=size, step=step * level)
    if accumulates(settings):
        coarse = coarse.replace(samples_per_pixel=1)
    return coarse


def accumulates(s: RenderSettings) -> bool:
    """Whether `render_progressive` refines `s` by accumulating passes of paths (multiple
    scattering, of a volume or of iso-surfaces)."""
    return s.mode in ("dvr", "iso") and s.optical_model == "multiple-scattering"


def render_progressive(volume: Volume, levels=(4, 2, 1), **kwargs):
    """Renders coarse-to-fine for an interactive viewer: yields ``(level, result)`` for each
    level, where level ``L`` renders ``size / L`` pixels with an ``L``× longer step (about
    ``L³`` times less work), upsampled to the full size. Accepts what :func:`render` accepts;
    each result is what ``render`` returns for those arguments (with ``return_depth`` and
    ``return_stats``, that level's own depth, upsampled, and its own stats). The last level
    (1) is exactly ``render(volume, **kwargs)``. A viewer shows each image as it comes and
    drops the rest when the user moves on.

    Multiple scattering refines by accumulation: its coarse levels trace one path a pixel, and
    level 1 comes several times, after 1, 2, 4, … of its ``samples_per_pixel`` paths, each the
    mean of all the paths so far (the paths ``render`` traces, so the last is its image to
    float rounding; its stats count every pass).
    """
    levels = [int(x) for x in levels]
    if not levels or levels[-1] != 1 or any(x < 1 for x in levels):
        raise ValueError(f"levels must be positive and end with 1, got {levels}")
    if not isinstance(volume, Volume):
        volume = Volume(volume)
    call = {k: kwargs.pop(k) for k in _CALL if k in kwargs}
    if "mode" in kwargs and kwargs["mode"] is None:
        kwargs.pop("mode")
    s = _settings(kwargs.pop("settings", None), kwargs)
    w, h = s.size
    depth, stats = call.get("return_depth", False), call.get("return_stats", False)
    for level in levels:
        if level == 1:
            if accumulates(s):
                yield from _accumulated(volume, s, call)
            else:
                yield 1, render(volume, settings=s, **call)
            continue
        coarse = coarse_settings(s, volume, level)
        out = render(
            volume,
            settings=coarse,
            progress=False,
            geometry=call.get("geometry"),
            return_depth=True,
            return_stats=stats,
            cancel=call.get("cancel"),
        )

        def up(a, level=level):  # (nearest: each coarse pixel covers level × level pixels)
            return np.repeat(np.repeat(a, level, axis=0), level, axis=1)[:h, :w]

        result = (up(out[0]),) + ((up(out[1]),) if depth else ()) + ((out[2],) if stats else ())
        yield level, result if len(result) > 1 else result[0]


def path_passes(n: int) -> list[int]:
    """The paths per pixel of each pass of an accumulating render of `n`: 1, 1, 2, 4, …, the
    last cut to the total, so each pass doubles the paths shown."""
    out, done = [], 0
    while done < n:
        k = min(max(done, 1), n - done)
        out.append(k)
        done += k
    return out


def _accumulated(volume, s: RenderSettings, call: dict):
    """Level 1 of a multiple-scattering `render_progressive`: ``(1, result)`` after each pass."""
    depth, stats = call.get("return_depth", False), call.get("return_stats", False)
    acc, zmin, done, total = None, None, 0, {"samples": 0, "rays": 0}
    for i, k in enumerate(path_passes(s.samples_per_pixel)):
        p = s.replace(samples_per_pixel=k, sample_offset=s.sample_offset + done)
        kw = dict(call, return_depth=True, return_stats=True)
        if i:
            kw["progress"] = False
        rgba, z, st = render(volume, settings=p, **kw)
        # (a pixel's depth is its paths' nearest first event: the nearest over the passes)
        zmin = z if zmin is None else np.minimum(zmin, z)
        acc = rgba.astype(np.float64) * k if acc is None else acc + rgba * k
        done += k
        for key in total:
            total[key] += st[key] or 0
        result = ((acc / done).astype(np.float32),) + ((zmin,) if depth else ())
        result += (dict(total),) if stats else ()
        yield 1, result if len(result) > 1 else result[0]
