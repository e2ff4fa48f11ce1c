"""``voxray.RenderSettings``: every render option defined once.

Each option is one field below: its name (the keyword of :func:`voxray.render`), default,
help text, choices, check and, where it has one, its command-line flag. ``render``, the CLI
(``voxray render``'s flags and help are made from these fields) and the JSON of a saved view
all read this one description; the engine receives it as one mapping
(:meth:`RenderSettings.engine`), whose keys its own description (``settings.rs``) parses.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _core
from .camera import Camera
from .shading import SHADINGS, engine_shading, material
from .transfer import TransferFunction, TransferFunction2D, TransferFunctionSet

# the engine's own lists of names: one spelling of each, shared by every interface
MODES = tuple(_core.CHOICES["mode"])
INTERPOLATIONS = tuple(_core.CHOICES["interpolation"])
CLASSIFICATIONS = tuple(_core.CHOICES["classification"])
OPTICAL_MODELS = tuple(_core.CHOICES["optical_model"])
COMPOSITINGS = tuple(_core.CHOICES["compositing"])
GRADIENTS = tuple(_core.CHOICES["gradient"])
_ISO_PALETTE = [(0.93, 0.78, 0.68), (0.95, 0.93, 0.85), (0.55, 0.75, 0.95), (0.9, 0.45, 0.4)]


def option(
    default, help: str, *, choices=None, flag=None, cli=True, metavar=None, group="appearance"
):
    """A settings field: `flag` is its command-line spelling (default ``--name``); ``cli=False``
    keeps it off the command line (it has its own flags there, or no text form)."""
    meta = dict(help=help, choices=choices, flag=flag, cli=cli, metavar=metavar, group=group)
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


def _number(name, x, *, positive=False, allow_none=True, unit=""):
    if x is None and allow_none:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number{unit}, got {x!r}") from None
    if not math.isfinite(v) or (positive and not v > 0):
        raise ValueError(
            f"{name} must be a {'positive' if positive else 'finite'} number{unit}, got {x!r}"
        )
    return v


def _choice(name, x, choices):
    if x not in choices:
        raise ValueError(f"unknown {name} {x!r}; choose one of {', '.join(choices)}")
    return x


def _triple(name, x, what="(r, g, b)"):
    try:
        v = tuple(float(c) for c in x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {x!r}") from None
    if len(v) != 3 or not all(math.isfinite(c) for c in v):
        raise ValueError(f"{name} must be {what} of finite numbers, got {x!r}")
    return v


@dataclass(frozen=True)
class RenderSettings:
    """Everything about a render but the volume: ``RenderSettings(mode="mip", size=(256, 256))``.

    Frozen: :meth:`replace` makes a changed copy. :meth:`to_dict` / :meth:`from_dict` (and the
    JSON forms) round-trip it; that mapping is what a saved view holds.
    """

    mode: str = option(
        "dvr",
        "what to draw: the volume rendering integral, a projection or iso-surfaces",
        choices=MODES,
        group="mode",
    )
    tf: object = option(
        None,
        "transfer function: a preset name, a TransferFunction, a list of them, a TransferFunction2D or a JSON path; DVR defaults to ct-bone-skin for CT in HU, else 'auto'",
        cli=False,
    )
    camera: object = option(None, "a voxray.Camera (default Camera.orbit(volume))", cli=False)
    size: tuple = option(
        (512, 512), "image size in pixels, (width, height)", metavar="WxH", group="output"
    )
    step: float | None = option(
        None,
        "sample distance in mm (default half the smallest spacing)",
        metavar="MM",
        group="quality",
    )
    interpolation: str = option(
        "trilinear",
        "how the field is reconstructed between voxels",
        choices=INTERPOLATIONS,
        flag=("--interpolation", "--interp"),
        group="quality",
    )
    classification: str = option(
        "post",
        "interpolate then classify (post) or classify the voxels then interpolate (pre)",
        choices=CLASSIFICATIONS,
    )
    optical_model: str = option(
        "emission-absorption", "the optical model of the DVR integral", choices=OPTICAL_MODELS
    )
    opacity_unit_distance: float | None = option(
        None, "the length in mm a TF opacity refers to (default the smallest spacing)", metavar="MM"
    )
    early_termination: float = option(
        0.99,
        "front to back stops once the accumulated opacity reaches this, in (0, 1]",
        metavar="A",
        group="quality",
    )
    compositing: str = option(
        "front-to-back", "the compositing order", choices=COMPOSITINGS, group="quality"
    )
    jitter: bool = option(
        True,
        "offset each pixel's first sample by a hashed fraction of a step (no wood-grain artefacts)",
        group="quality",
    )
    seed: int = option(
        0, "the jitter's seed: the same seed gives the same image", metavar="N", group="quality"
    )
    background: tuple = option(
        (0.0, 0.0, 0.0), "background colour: a name, #rrggbb or r,g,b in [0, 1]", metavar="COLOR"
    )
    window: float | None = option(
        None, "window width of the projections' grey map (default the value range)", metavar="W"
    )
    level: float | None = option(
        None, "window centre of the projections' grey map (default mid-range)", metavar="L"
    )
    empty_space_skipping: bool = option(
        True, "skip macrocells that cannot contribute (never changes the image)", group="quality"
    )
    iso: object = option(
        None,
        "iso-value(s) for mode iso (repeat the flag for several surfaces)",
        metavar="V",
        group="mode",
    )
    iso_colors: object = option(
        None,
        "the colour of each iso-surface, in order",
        flag="--iso-color",
        metavar="COLOR",
        group="mode",
    )
    gradient: str = option("central", "the gradient scheme of the normals", choices=GRADIENTS)
    shading: str | None = option(
        None, "local shading (default lambert for iso, none otherwise)", choices=SHADINGS
    )
    light: object = option(
        None,
        "'headlight', ('camera', (x, y, z)) or ('world', (x, y, z)): toward the light",
        cli=False,
    )
    material: object = option(
        None, "overrides of the shading's ambient, diffuse, specular, shininess", cli=False
    )
    gradient_threshold: float | None = option(
        None, "DVR shading fades out below this gradient magnitude (value per mm)", metavar="G"
    )
    gradient_cache: bool = option(
        False,
        "precompute the gradient once (6 bytes per voxel) instead of at every sample",
        group="quality",
    )
    clip_planes: tuple = option(
        (), "[(point, normal), ...] in world mm: the side the normal points to is kept", cli=False
    )
    crop: tuple | None = option(
        None,
        "(xmin, xmax, ymin, ymax, zmin, zmax) in world mm: only its inside is drawn",
        cli=False,
    )

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen: normalise once)
        _choice("mode", self.mode, MODES)
        _choice("interpolation", self.interpolation, INTERPOLATIONS)
        _choice("classification", self.classification, CLASSIFICATIONS)
        _choice("optical_model", self.optical_model, OPTICAL_MODELS)
        _choice("compositing", self.compositing, COMPOSITINGS)
        _choice("gradient", self.gradient, GRADIENTS)
        if self.shading is not None:
            _choice("shading", self.shading, SHADINGS)
        set_("size", _size(self.size))
        set_("step", _number("step", self.step, positive=True, unit=" of mm"))
        set_(
            "opacity_unit_distance",
            _number(
                "opacity_unit_distance", self.opacity_unit_distance, positive=True, unit=" of mm"
            ),
        )
        e = _number("early_termination", self.early_termination, allow_none=False)
        if not 0 < e <= 1:
            raise ValueError(
                f"early_termination must lie in (0, 1], got {self.early_termination!r}"
            )
        set_("early_termination", e)
        if not isinstance(self.jitter, (bool, np.bool_)):
            raise ValueError(f"jitter must be True or False, got {self.jitter!r}")
        set_("jitter", bool(self.jitter))
        if not isinstance(self.empty_space_skipping, (bool, np.bool_)):
            raise ValueError(
                f"empty_space_skipping must be True or False, got {self.empty_space_skipping!r}"
            )
        set_("empty_space_skipping", bool(self.empty_space_skipping))
        if not isinstance(self.gradient_cache, (bool, np.bool_)):
            raise ValueError(f"gradient_cache must be True or False, got {self.gradient_cache!r}")
        set_("gradient_cache", bool(self.gradient_cache))
        if (
            isinstance(self.seed, (bool, np.bool_))
            or not isinstance(self.seed, (int, np.integer))
            or not 0 <= self.seed < 2**64
        ):
            raise ValueError(f"seed must be an integer in [0, 2**64), got {self.seed!r}")
        set_("seed", int(self.seed))
        set_("background", _triple("background", self.background))
        set_("window", _number("window", self.window, positive=True))
        set_("level", _number("level", self.level))
        set_(
            "gradient_threshold",
            _number("gradient_threshold", self.gradient_threshold, positive=True),
        )
        if self.camera is not None and not isinstance(self.camera, Camera):
            raise TypeError(f"camera must be a voxray.Camera, got {type(self.camera).__name__}")
        if self.iso is not None:
            set_("iso", _iso_values(self.iso))
        if self.material is not None:
            material(self.shading or "lambert", self.material)  # (checks the keys and values)
            set_("material", dict(self.material))
        set_("clip_planes", _clip_planes(self.clip_planes))
        if self.crop is not None:
            try:
                box = tuple(float(x) for x in self.crop)
            except (TypeError, ValueError):
                box = ()
            if (
                len(box) != 6
                or not all(math.isfinite(x) for x in box)
                or box[0] > box[1]
                or box[2] > box[3]
                or box[4] > box[5]
            ):
                raise ValueError(
                    f"crop is (xmin, xmax, ymin, ymax, zmin, zmax) with min ≤ max, got {self.crop!r}"
                )
            set_("crop", box)

    # ---- changing and saving ------------------------------------------------------------

    def replace(self, **changes) -> RenderSettings:
        """A copy with `changes` (keywords of :func:`voxray.render`)."""
        unknown = set(changes) - set(self.names())
        if unknown:
            raise TypeError(
                f"unknown render settings {sorted(unknown)}; the settings are {', '.join(self.names())}"
            )
        return dataclasses.replace(self, **changes)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def options(cls):
        """``(name, default, metadata)`` of every option, in order: what the CLI is made from."""
        return [
            (
                f.name,
                f.default if f.default is not dataclasses.MISSING else f.default_factory(),
                f.metadata,
            )
            for f in dataclasses.fields(cls)
        ]

    def to_dict(self) -> dict:
        """A JSON-ready mapping of every option (transfer functions and camera included)."""
        d = {}
        for name in self.names():
            v = getattr(self, name)
            if name == "tf":
                v = _tf_to_json(v)
            elif name == "camera":
                v = None if v is None else v.to_dict()
            elif isinstance(v, tuple):
                v = json.loads(json.dumps(v))  # (nested tuples → lists)
            d[name] = v
        return d

    @classmethod
    def from_dict(cls, d, source: str = "settings") -> RenderSettings:
        """The settings a :meth:`to_dict` mapping describes; unknown keys are an error."""
        if not isinstance(d, dict):
            raise ValueError(f"{source}: render settings must be a mapping, got {type(d).__name__}")
        unknown = set(d) - set(cls.names())
        if unknown:
            raise ValueError(
                f"{source}: unknown render settings {sorted(unknown)}; the settings are {', '.join(cls.names())}"
            )
        kw = dict(d)
        if "tf" in kw:
            kw["tf"] = _tf_from_json(kw["tf"], source)
        if kw.get("camera") is not None:
            c = kw["camera"]
            if not isinstance(c, dict):
                raise ValueError(f"{source}: camera must be a mapping, got {c!r}")
            try:
                kw["camera"] = Camera(**c)
            except TypeError as e:
                raise ValueError(f"{source}: camera: {e}") from None
        if isinstance(kw.get("size"), list):
            kw["size"] = tuple(kw["size"])
        return cls(**kw)

    def to_json(self, path=None, indent: int = 2) -> str:
        text = json.dumps(self.to_dict(), indent=indent)
        if path is not None:
            Path(path).write_text(text + "\n")
        return text

    @classmethod
    def from_json(cls, text_or_path) -> RenderSettings:
        s = str(text_or_path)
        source = "settings"
        if not s.lstrip().startswith("{"):
            source = s
            try:
                s = Path(s).read_text()
            except OSError as e:
                raise ValueError(f"{source}: cannot read the settings ({e.strerror})") from None
        try:
            d = json.loads(s)
        except json.JSONDecodeError as e:
            raise ValueError(f"{source}: not valid JSON ({e.msg} at line {e.lineno})") from None
        return cls.from_dict(d, source)

    # ---- what the engine receives ----------------------------------------------------

    def resolved_shading(self) -> str:
        return self.shading or ("lambert" if self.mode == "iso" else "none")

    def engine(self, volume, count_samples: bool = False) -> dict:
        """The engine's settings for `volume` (``settings.rs``'s keys): defaults that depend on
        the volume or the mode resolved, composite options in the engine's form."""
        w, h = self.size
        surfaces = []
        if self.mode == "iso":
            if self.iso is None:
                raise ValueError("mode='iso' needs iso=VALUE (or a list of values)")
            surfaces = _surfaces(self.iso, self.iso_colors)
        shading = self.resolved_shading()
        return {
            "width": w,
            "height": h,
            "mode": self.mode,
            "interpolation": self.interpolation,
            "step": self.step,
            "jitter": self.jitter,
            "seed": self.seed,
            "background": list(self.background),
            "optical_model": self.optical_model,
            "compositing": self.compositing,
            "early_termination": self.early_termination,
            "classification": self.classification,
            "window_level": _window_level(volume, self.window, self.level),
            "empty_space_skipping": self.empty_space_skipping,
            "surfaces": surfaces,
            "shading": engine_shading(shading, self.light, self.material),
            "gradient": self.gradient,
            "gradient_threshold": self.gradient_threshold,
            "gradient_cache": self.gradient_cache,
            "clip_planes": [[list(p), list(n)] for p, n in self.clip_planes],
            "crop": None if self.crop is None else list(self.crop),
            "count_samples": bool(count_samples),
        }


def _size(size):
    if isinstance(size, str):
        try:
            size = tuple(int(x) for x in size.lower().split("x"))
        except ValueError:
            size = None
    try:
        w, h = size
        if (
            isinstance(w, float)
            and not w.is_integer()
            or isinstance(h, float)
            and not h.is_integer()
        ):
            raise ValueError
        w, h = int(w), int(h)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height), got {size!r}") from None
    if w < 1 or h < 1:
        raise ValueError(f"image size must be at least 1×1, got {w}×{h}")
    return w, h


def _iso_values(iso):
    values = [iso] if np.isscalar(iso) else list(iso)
    try:
        values = [float(v) for v in values]
    except (TypeError, ValueError):
        values = []
    if not values or not all(math.isfinite(v) for v in values):
        raise ValueError(f"iso must be a finite value or a list of them, got {iso!r}")
    return values[0] if np.isscalar(iso) else tuple(values)


def _surfaces(iso, iso_colors):
    values = [iso] if np.isscalar(iso) else list(iso)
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
        out.append({"value": float(v), "color": list(c[:3]), "alpha": c[3] if len(c) == 4 else 1.0})
    return out


def _clip_planes(planes):
    out = []
    for item in planes or ():
        try:
            point, normal = item
            p, n = tuple(float(x) for x in point), tuple(float(x) for x in normal)
        except (TypeError, ValueError):
            raise ValueError(
                f"a clip plane is (point, normal), each three numbers; got {item!r}"
            ) from None
        if len(p) != 3 or len(n) != 3 or not any(n) or not all(map(math.isfinite, p + n)):
            raise ValueError(
                f"a clip plane is (point, normal) with a non-zero normal; got {item!r}"
            )
        out.append((p, n))
    return tuple(out)


def _window_level(volume, window, level):
    if window is None and level is None:
        return None
    lo, hi = volume.range
    if window is None:
        window = max(hi - lo, 1e-12)
    if level is None:
        level = 0.5 * (lo + hi)
    return [float(window), float(level)]


def _tf_to_json(tf):
    if tf is None or isinstance(tf, str):
        return tf
    if isinstance(tf, TransferFunction):
        return tf.to_dict()
    if isinstance(tf, TransferFunction2D):
        return {
            "table": tf.table.tolist(),
            "value_range": list(tf.value_range),
            "gradient_range": list(tf.gradient_range),
        }
    if isinstance(tf, (list, tuple)) and all(isinstance(t, TransferFunction) for t in tf):
        return [t.to_dict() for t in tf]
    raise TypeError(
        f"tf must be a preset name, a TransferFunction, a list of them or a TransferFunction2D, got {type(tf).__name__}"
    )


def _tf_from_json(d, source):
    if d is None or isinstance(d, str):
        return d
    if isinstance(d, dict) and "table" in d:
        return TransferFunction2D(d["table"], d["value_range"], d["gradient_range"])
    if isinstance(d, dict):
        return TransferFunction.from_dict(d, source)
    if isinstance(d, list):
        return TransferFunctionSet([TransferFunction.from_dict(t, source) for t in d])
    raise ValueError(
        f"{source}: tf must be a preset name, a transfer function or a list of them, got {d!r}"
    )
