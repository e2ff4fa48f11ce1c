"""The viewer's WebSocket messages: each one checked here, once, before anything acts on it.

Client → server: JSON text, at most ``MAX_MESSAGE`` bytes, ``{"type": ..., ...}``:

* ``camera``: ``{"camera": {position, focal_point, view_up, projection, view_angle,
  parallel_scale}, "interactive": bool}`` (``interactive``: the user is still dragging);
* ``settings``: ``{"settings": {field: value, ...}, "interactive": bool}``, fields of
  :class:`voxray.RenderSettings` (their own checks apply) and the viewer's ``view_mode``;
* ``mpr``: ``{"point": [x, y, z]}`` (the crosshair, world mm) and/or ``"window"``,
  ``"level"``, ``"interpolation"`` of the slices;
* ``screenshot``, ``state``: the exact PNG and the saved view; ``load``: ``{"state": {...}}``;
* ``engine``: ``{"on": bool}``: whether the server renders frames (off while the page draws
  everything itself, on its GPU).

HTTP ``GET /volume?max=N&budget=BYTES``: the volume as the page's 3D texture (``Dataset.texture``).

Server → client: JSON text (``info``, ``state``, ``error``) and binary images: a little-endian
uint32 header length, the header as JSON, the encoded image (see ``frames.pack``).
"""

from __future__ import annotations

import json
import math

from ..camera import Camera
from ..settings import RenderSettings
from ..transfer import is_preset, presets

MAX_MESSAGE = 1 << 20
# the largest 3D view the viewer renders (a DoS guard; the engine's own limit is 2**28 pixels)
MAX_SIZE = 4096
VIEW_MODES = ("dvr", "mip", "minip", "average", "iso", "mesh")
TYPES = ("camera", "settings", "mpr", "screenshot", "state", "load", "engine")
_CAMERA_NEEDS = {"position", "focal_point", "view_up"}
_CAMERA_KEYS = _CAMERA_NEEDS | {"projection", "view_angle", "parallel_scale"}


class ProtocolError(ValueError):
    """A message the viewer refuses; its text goes back to the client as an ``error``."""


def parse(text) -> dict:
    """The message `text` (str or bytes) as a mapping with a known ``type``."""
    if isinstance(text, bytes):
        if len(text) > MAX_MESSAGE:
            raise ProtocolError(f"message of {len(text)} bytes exceeds {MAX_MESSAGE}")
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError:
            raise ProtocolError("messages are UTF-8 JSON text") from None
    if not isinstance(text, str):
        raise ProtocolError("messages are UTF-8 JSON text")
    if len(text) > MAX_MESSAGE:
        raise ProtocolError(f"message of {len(text)} characters exceeds {MAX_MESSAGE}")
    try:
        msg = json.loads(text, parse_constant=_no_constant)
    except (json.JSONDecodeError, RecursionError) as e:
        raise ProtocolError(f"not valid JSON ({getattr(e, 'msg', 'too deeply nested')})") from None
    if not isinstance(msg, dict):
        raise ProtocolError("a message is a JSON object with a 'type'")
    kind = msg.get("type")
    if kind not in TYPES:
        raise ProtocolError(f"unknown message type {kind!r}; the types are {', '.join(TYPES)}")
    interactive = msg.get("interactive", False)
    if not isinstance(interactive, bool):
        raise ProtocolError(f"interactive must be true or false, got {interactive!r}")
    return msg


def _no_constant(name):
    raise ProtocolError(f"{name} is not a number JSON allows")


def camera(d) -> Camera:
    if not isinstance(d, dict) or not _CAMERA_NEEDS <= set(d) <= _CAMERA_KEYS:
        raise ProtocolError(
            f"camera must be a mapping of {', '.join(sorted(_CAMERA_KEYS))} (position, focal_point and view_up required)"
        )
    for k in sorted(_CAMERA_NEEDS):
        v = d[k]
        if not (isinstance(v, list) and len(v) == 3 and all(_finite(x) for x in v)):
            raise ProtocolError(f"camera {k} must be three finite numbers, got {v!r}")
    for k in ("view_angle", "parallel_scale"):
        if k in d and d[k] is not None and not _finite(d[k]):
            raise ProtocolError(f"camera {k} must be a finite number, got {d[k]!r}")
    try:
        return Camera(**d)
    except (TypeError, ValueError) as e:
        raise ProtocolError(f"camera: {e}") from None


def settings(current: RenderSettings, changes) -> tuple[RenderSettings, str | None]:
    """`current` with `changes` (a mapping of fields, checked by the fields' own checks), and
    the viewer mode when the changes name one (``mesh`` is iso-surface extraction shown as
    a mesh)."""
    if not isinstance(changes, dict):
        raise ProtocolError("settings must be a mapping of render settings")
    changes = dict(changes)
    view_mode = changes.pop("view_mode", None)
    if view_mode is not None:
        if view_mode not in VIEW_MODES:
            raise ProtocolError(
                f"unknown view_mode {view_mode!r}; choose one of {', '.join(VIEW_MODES)}"
            )
        changes["mode"] = "iso" if view_mode == "mesh" else view_mode
    tf = changes.get("tf")
    if isinstance(tf, str) and not is_preset(tf):
        # (a string the renderer would read as a file path: the viewer serves no file)
        raise ProtocolError(f"unknown preset {tf!r}; choose one of auto, {', '.join(presets)}")
    cam = current.camera
    if "camera" in changes:  # (checked here: a viewer's camera is a full mapping)
        c = changes.pop("camera")
        cam = None if c is None else camera(c)
    try:
        out = current.updated(changes, "settings").replace(camera=cam)
    except (TypeError, ValueError) as e:
        raise ProtocolError(str(e)) from None
    w, h = out.size
    if w > MAX_SIZE or h > MAX_SIZE:
        raise ProtocolError(f"size {w}×{h} exceeds the viewer's {MAX_SIZE}×{MAX_SIZE}")
    return out, view_mode


def point(p) -> tuple[float, float, float]:
    if not (isinstance(p, list) and len(p) == 3 and all(_finite(x) for x in p)):
        raise ProtocolError(f"point must be three finite numbers (world mm), got {p!r}")
    return tuple(float(x) for x in p)


def window(name, x) -> float:
    if not _finite(x) or (name == "window" and not x > 0):
        kind = "a positive" if name == "window" else "a finite"
        raise ProtocolError(f"{name} must be {kind} number, got {x!r}")
    return float(x)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
