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

MODES = ("dvr", "mip", "minip", "average")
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
) -> np.ndarray:
    """Renders `volume`; returns float32 ``(h, w, 4)`` premultiplied linear RGBA in [0, 1].

    * ``mode``: ``"dvr"`` (the volume rendering integral), ``"mip"``, ``"minip"``, ``"average"``.
    * ``tf``: a preset name (see ``voxray.presets``), a :class:`TransferFunction`, a list of
      them (combined), a :class:`TransferFunction2D` or a JSON path. DVR defaults to
      ``ct-bone-skin`` for data in HU and ``grey-ramp`` otherwise; projections map through
      window/level to grey unless a `tf` supplies a colour map.
    * ``step``: world-space sample distance in mm (default half the smallest spacing).
    * ``opacity_unit_distance``: the length (mm) a TF opacity refers to (default the
      smallest spacing); opacities are corrected for the step so the image does not change.
    * ``window``/``level``: the grey map of projections,
      grey = clamp((v − (level − window/2)) / window, 0, 1); default the value range.
    * ``progress``: show a progress bar on a terminal after one second (None = auto).
    * ``empty_space_skipping``: skip macrocells that cannot contribute (never changes the
      image; off only to measure or to prove that).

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
    if mode == "dvr" or tf is not None:
        tfs, tf2d = resolve(tf, volume)
    else:
        tfs, tf2d = [], None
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
    )

    def call(p):
        return _core.render_volume(
            array,
            volume.spacing,
            volume.origin,
            _rows(volume.direction),
            camera._engine(),
            progress=p,
            **kwargs,
        )

    return run_with_progress(call, progress, label=f"render {mode} {w}×{h}")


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
        done, total = handle.get()
        _bar(label, total, total, time.monotonic() - t0)
        sys.stderr.write("\n")
    if "error" in result:
        raise result["error"]
    return result["value"]


def _bar(label, done, total, elapsed):
    frac = done / total if total else 0.0
    n = int(frac * 30)
    sys.stderr.write(f"\r{label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}% {elapsed:5.1f}s")
    sys.stderr.flush()
