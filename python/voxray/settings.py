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
from .camera import VIEWS, Camera
from .lights import LIGHTS, EnvironmentLight, light_from_dict
from .paths import write_json
from .shading import SHADINGS, engine_shading, material, parse_light
from .transfer import TransferFunction, TransferFunction2D, TransferFunctionSet

# the engine's own lists of names: one spelling of each, shared by every interface
MODES = tuple(_core.CHOICES["mode"])
INTERPOLATIONS = tuple(_core.CHOICES["interpolation"])
CLASSIFICATIONS = tuple(_core.CHOICES["classification"])
OPTICAL_MODELS = tuple(_core.CHOICES["optical_model"])
COMPOSITINGS = tuple(_core.CHOICES["compositing"])
GRADIENTS = tuple(_core.CHOICES["gradient"])
SHADOWS = tuple(_core.CHOICES["shadows"])
MAJORANTS = tuple(_core.CHOICES["majorants"])
REFINEMENTS = tuple(_core.CHOICES["refinement"])
SCATTERING_MODELS = ("single-scattering", "multiple-scattering")
# which modes use an option (see `option`'s `modes`)
_DVR = ("dvr",)
_PROJECTIONS = ("mip", "minip", "average")
_SAMPLED = _DVR + _PROJECTIONS
_SURFACES = ("dvr", "iso")
_ISO = ("iso",)
# (iso-surfaces are lit by the scattering models too: their lights, paths and seed)
_LIT = ("dvr", "iso")
_ISO_PALETTE = [(0.93, 0.78, 0.68), (0.95, 0.93, 0.85), (0.55, 0.75, 0.95), (0.9, 0.45, 0.4)]


def option(
    default,
    help: str,
    *,
    check=None,
    choices=None,
    flag=None,
    cli=True,
    metavar=None,
    group="appearance",
    modes=None,
    models=None,
):
    """A settings field: `check(name, value)` returns the value normalised or raises naming it
    (`choices` alone checks membership); `flag` is its command-line spelling (default
    ``--name``); ``cli=False`` keeps it off the command line (it has its own flags there, or no
    text form); `modes` are the modes that use it (None: every mode), `models` the optical
    models (None: every one)."""
    if check is None and choices is not None:
        check = lambda name, x: _choice(name, x, choices)  # noqa: E731
    meta = dict(
        help=help,
        check=check,
        choices=choices,
        flag=flag,
        cli=cli,
        metavar=metavar,
        group=group,
        modes=modes,
        models=models,
    )
    return field(default=default, metadata=meta)


def _choice(name, x, choices):
    if x not in choices:
        raise ValueError(f"unknown {name} {x!r}; choose one of {', '.join(choices)}")
    return x


def _optional(check):
    return lambda name, x: None if x is None else check(name, x)


def _number(name, x, *, positive=False, unit=""):
    if isinstance(x, (bool, np.bool_)):
        raise ValueError(f"{name} must be a number{unit}, got {x!r}")
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number{unit}, got {x!r}") from None
    if not math.isfinite(v) or (positive and not v > 0):
        kind = "positive" if positive else "finite"
        raise ValueError(f"{name} must be a {kind} number{unit}, got {x!r}")
    return v


def _positive(name, x):
    return _number(name, x, positive=True)


_F32_MAX = float(np.finfo(np.float32).max)


def _window(name, x):
    """A window width or level: the engine maps it in float32."""
    v = _number(name, x, positive=name == "window")
    if abs(v) > _F32_MAX:
        raise ValueError(f"{name} must lie within ±{_F32_MAX:.3g}, got {x!r}")
    return v


def _mm(name, x):
    v = _number(name, x, positive=True, unit=" of mm")
    if not 1e-30 <= v <= 1e30:  # (lengths the engine holds in float32)
        raise ValueError(f"{name} must lie in [1e-30, 1e30] mm, got {x!r}")
    return v


def _finite(name, x):
    return _number(name, x)


def _in_unit(name, x):
    v = _number(name, x)
    if not 0 <= v <= 1:
        raise ValueError(f"{name} must lie in [0, 1], got {x!r}")
    return v


def _fraction(name, x):
    v = _number(name, x)
    if not 0 < v <= 1:
        raise ValueError(f"{name} must lie in (0, 1], got {x!r}")
    return v


def _flag(name, x):
    if not isinstance(x, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {x!r}")
    return bool(x)


def _seed(name, x):
    if (
        isinstance(x, (bool, np.bool_))
        or not isinstance(x, (int, np.integer))
        or not 0 <= x < 2**64
    ):
        raise ValueError(f"{name} must be an integer in [0, 2**64), got {x!r}")
    return int(x)


def _triple(name, x, what="(r, g, b)"):
    try:
        v = tuple(float(c) for c in x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {x!r}") from None
    if len(v) != 3 or not all(math.isfinite(c) for c in v):
        raise ValueError(f"{name} must be {what} of finite numbers, got {x!r}")
    return v


def _camera(name, x):
    if x is not None and not isinstance(x, Camera):
        raise TypeError(f"{name} must be a voxray.Camera, got {type(x).__name__}")
    return x


def _light(name, x):
    parse_light(x)  # (raises naming the accepted forms)
    return x


def _material(name, x):
    if x is None:
        return None
    if not isinstance(x, dict):
        raise ValueError(
            f"{name} must be a mapping of ambient, diffuse, specular, shininess, got {x!r}"
        )
    material("lambert", x)  # (checks the keys and values)
    return dict(x)


def _crop(name, x):
    if x is None:
        return None
    try:
        box = tuple(float(v) for v in x)
    except (TypeError, ValueError):
        box = ()
    ok = len(box) == 6 and all(math.isfinite(v) for v in box)
    if not ok or box[0] > box[1] or box[2] > box[3] or box[4] > box[5]:
        raise ValueError(
            f"{name} is (xmin, xmax, ymin, ymax, zmin, zmax) with min ≤ max, got {x!r}"
        )
    return box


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
        modes=_SAMPLED,
    )
    camera: object = option(
        None, "a voxray.Camera (default Camera.orbit(volume, view=view))", check=_camera, cli=False
    )
    view: str | None = option(
        None,
        "the named view a default camera starts from: anterior (the default for a patient's "
        "data), posterior, left, right, superior, inferior, or neutral (other data's default)",
        check=_optional(lambda name, x: _choice(name, x, tuple(VIEWS))),
        cli=False,
    )
    size: tuple = option(
        (512, 512),
        "image size in pixels, (width, height)",
        check=lambda name, x: _size(x),
        metavar="WxH",
        group="output",
    )
    step: float | None = option(
        None,
        "sample distance in mm (default half the smallest spacing)",
        check=_optional(_mm),
        metavar="MM",
        group="quality",
        modes=_SAMPLED,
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
        "interpolate then classify (post), classify the voxels then interpolate (pre), or"
        " classify each segment between two samples whole (pre-integrated: the opacity right"
        " for any step)",
        choices=CLASSIFICATIONS,
        modes=_DVR,
    )
    density_scale: float = option(
        1.0,
        "multiplies every extinction the transfer function gives (a denser or thinner medium)",
        check=_positive,
        metavar="S",
        modes=_DVR,
    )
    optical_model: str = option(
        "emission-absorption",
        "the optical model of the DVR integral; for iso-surfaces, single-scattering lights them "
        "with shadows and multiple-scattering path-traces the light between them",
        choices=OPTICAL_MODELS,
        modes=_LIT,
    )
    lights: object = option(
        None,
        "the scattering models' lights: voxray.DirectionalLight, PointLight and EnvironmentLight "
        "(default one directional light from the upper left behind the viewer and a dim "
        "environment; where opaque surfaces are lit, an irradiance of 0.9π, so that a white "
        "one facing it shows 0.9, else 12.5, for a medium alone)",
        check=lambda name, x: _lights(x),
        cli=False,
        modes=_LIT,
        models=SCATTERING_MODELS,
    )
    phase: float = option(
        0.0,
        "the scattering models' Henyey–Greenstein anisotropy g in (−1, 1): 0 scatters evenly, "
        "> 0 forward",
        check=lambda name, x: _phase(name, x),
        metavar="G",
        modes=_DVR,
        models=SCATTERING_MODELS,
    )
    shadows: str = option(
        "exact",
        "how single scattering finds the light reaching a sample: marched exactly, or read from "
        "a light volume built once per light and transfer function",
        choices=SHADOWS,
        modes=_DVR,
        models=SCATTERING_MODELS,
    )
    samples_per_pixel: int = option(
        16,
        "multiple scattering: paths traced per pixel (the noise falls as 1/√n)",
        check=lambda name, x: _count(name, x, 1, 1 << 20),
        metavar="N",
        modes=_LIT,
        models=SCATTERING_MODELS,
    )
    sample_offset: int = option(
        0,
        "multiple scattering: the index of each pixel's first path (renders of consecutive "
        "ranges, 0 … n − 1 then n … 2n − 1, average to the render of all their paths)",
        check=lambda name, x: _count(name, x, 0, (1 << 32) - 1),
        metavar="N",
        modes=_LIT,
        models=SCATTERING_MODELS,
    )
    max_bounces: int = option(
        256,
        "multiple scattering: the most scattering events on one path",
        check=lambda name, x: _count(name, x, 0, 1 << 20),
        metavar="N",
        modes=_LIT,
        models=SCATTERING_MODELS,
    )
    majorants: str = option(
        "local",
        "multiple scattering's delta tracking: a bound of the extinction per macrocell, or one "
        "for the whole volume",
        choices=MAJORANTS,
        modes=_DVR,
        models=SCATTERING_MODELS,
    )
    opacity_unit_distance: float | None = option(
        None,
        "the length in mm a TF opacity refers to (default the smallest spacing)",
        check=_optional(_mm),
        metavar="MM",
        modes=_DVR,
    )
    early_termination: float = option(
        0.99,
        "front to back stops once the accumulated opacity reaches this, in (0, 1]",
        check=_fraction,
        metavar="A",
        group="quality",
        modes=_SURFACES,
    )
    compositing: str = option(
        "front-to-back",
        "the compositing order",
        choices=COMPOSITINGS,
        group="quality",
        modes=_DVR,
    )
    jitter: bool = option(
        True,
        "offset each pixel's first sample by a hashed fraction of a step (no wood-grain artefacts)",
        check=_flag,
        group="quality",
        modes=_SAMPLED,
    )
    seed: int = option(
        0,
        "the jitter's seed: the same seed gives the same image",
        check=_seed,
        metavar="N",
        group="quality",
        modes=_SAMPLED + _ISO,
    )
    background: tuple = option(
        (0.0, 0.0, 0.0),
        "background colour: a name, #rrggbb or r,g,b in [0, 1]",
        check=_triple,
        metavar="COLOR",
    )
    window: float | None = option(
        None,
        "window width of the projections' grey map (default the value range)",
        check=_optional(_window),
        metavar="W",
        modes=_PROJECTIONS,
    )
    level: float | None = option(
        None,
        "window centre of the projections' grey map (default mid-range)",
        check=_optional(_window),
        metavar="L",
        modes=_PROJECTIONS,
    )
    refinement: str = option(
        "none",
        "trace every pixel (none), or every other pixel of every other row first and the rest "
        "only where those around them differ by more than refinement_tolerance (adaptive: "
        "about half the rays on a smooth image; the others are their neighbours' mean)",
        choices=REFINEMENTS,
        group="quality",
    )
    refinement_tolerance: float = option(
        0.04,
        "adaptive refinement traces a pixel where the pixels around it differ by more than "
        "this in a channel of linear premultiplied RGBA, in [0, 1]",
        check=lambda name, x: _in_unit(name, x),
        metavar="T",
        group="quality",
    )
    empty_space_skipping: bool = option(
        True,
        "skip macrocells that cannot contribute (never changes the image)",
        check=_flag,
        group="quality",
    )
    iso: object = option(
        None,
        "iso-value(s) for mode iso, and for embedded_iso (repeat the flag for several surfaces)",
        check=_optional(lambda name, x: _iso_values(x)),
        metavar="V",
        group="mode",
        modes=_LIT,
    )
    iso_colors: object = option(
        None,
        "the colour of each iso-surface, in order",
        flag="--iso-color",
        metavar="COLOR",
        group="mode",
        modes=_LIT,
    )
    embedded_iso: bool = option(
        False,
        "draw the iso-surfaces (iso) inside the volume as opaque surfaces lit with it, casting "
        "and receiving its shadows",
        check=_flag,
        group="mode",
        modes=_DVR,
        models=SCATTERING_MODELS,
    )
    gradient: str = option(
        "central", "the gradient scheme of the normals", choices=GRADIENTS, modes=_SURFACES
    )
    shading: str | None = option(
        None,
        "local shading (default lambert for iso, none otherwise and for the scattering models)",
        check=_optional(lambda name, x: _choice(name, x, SHADINGS)),
        choices=SHADINGS,
        modes=_SURFACES,
    )
    light: object = option(
        None,
        "'headlight', ('camera', (x, y, z)) or ('world', (x, y, z)): toward the light",
        check=_light,
        cli=False,
        modes=_SURFACES,
    )
    material: object = option(
        None,
        "overrides of the shading's ambient, diffuse, specular, shininess",
        check=_material,
        cli=False,
        modes=_SURFACES,
    )
    gradient_threshold: float | None = option(
        None,
        "DVR shading fades out below this gradient magnitude (value per mm)",
        check=_optional(_positive),
        metavar="G",
        modes=_DVR,
    )
    gradient_cache: bool = option(
        False,
        "precompute the gradient once (6 bytes per voxel) instead of at every sample",
        check=_flag,
        group="quality",
        modes=_SURFACES,
    )
    clip_planes: tuple = option(
        (),
        "[(point, normal), ...] in world mm: the side the normal points to is kept",
        check=lambda name, x: _clip_planes(x),
        cli=False,
    )
    crop: tuple | None = option(
        None,
        "(xmin, xmax, ymin, ymax, zmin, zmax) in world mm: only its inside is drawn",
        check=_crop,
        cli=False,
    )

    def __post_init__(self):
        # each field's own check, which also normalises it (frozen: set once, here)
        for f in dataclasses.fields(self):
            check = f.metadata["check"]
            if check is not None:
                object.__setattr__(self, f.name, check(f.name, getattr(self, f.name)))

    # ---- changing and saving ------------------------------------------------------------

    def replace(self, **changes) -> RenderSettings:
        """A copy with `changes` (keywords of :func:`voxray.render`)."""
        unknown = set(changes) - set(self.names())
        if unknown:
            raise TypeError(
                f"unknown render settings {sorted(unknown)}; the settings are {', '.join(self.names())}"
            )
        return dataclasses.replace(self, **changes)

    def unused(self, names) -> list[tuple[str, tuple]]:
        """Those of `names` (options given explicitly) that this mode or optical model does not
        use and that are set away from their defaults, each with the modes (or models) that do."""
        out = []
        for f in dataclasses.fields(self):
            if f.name not in names or getattr(self, f.name) == f.default:
                continue
            modes, models = f.metadata["modes"], f.metadata["models"]
            if f.name in ("iso", "iso_colors") and self.mode == "dvr" and not self.embedded_iso:
                out.append((f.name, ("iso", "embedded_iso")))
            elif models and self.optical_model not in models:
                out.append((f.name, tuple(f"optical_model {m}" for m in models)))
            elif modes and self.mode not in modes:
                out.append((f.name, modes))
        return out

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def options(cls):
        """``(name, default, metadata)`` of every option, in order: what the CLI is made from."""
        return [(f.name, f.default, f.metadata) for f in dataclasses.fields(cls)]

    def to_dict(self) -> dict:
        """A JSON-ready mapping of every option (transfer functions and camera included)."""
        d = {}
        for name in self.names():
            v = getattr(self, name)
            if name == "tf":
                v = _tf_to_json(v)
            elif name == "camera":
                v = None if v is None else v.to_dict()
            elif name == "lights":
                v = None if v is None else [light.to_dict() for light in v]
            elif isinstance(v, tuple):
                v = json.loads(json.dumps(v))  # (nested tuples → lists)
            d[name] = v
        return d

    @classmethod
    def from_dict(cls, d, source: str = "settings") -> RenderSettings:
        """The settings a :meth:`to_dict` mapping describes; unknown keys are an error."""
        return cls(**cls._fields_of(d, source))

    def updated(self, d, source: str = "settings") -> RenderSettings:
        """A copy with the entries of `d`, some of a :meth:`to_dict` mapping, replaced."""
        return self.replace(**self._fields_of(d, source))

    @classmethod
    def _fields_of(cls, d, source) -> dict:
        """Fields from JSON values: transfer functions, camera, lights and size made objects."""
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
        if kw.get("lights") is not None:
            if not isinstance(kw["lights"], list):
                raise ValueError(f"{source}: lights must be a list, got {kw['lights']!r}")
            kw["lights"] = tuple(light_from_dict(d, source) for d in kw["lights"])
        if isinstance(kw.get("size"), list):
            kw["size"] = tuple(kw["size"])
        return kw

    def to_json(self, path=None, indent: int = 2, *, overwrite=False, parents=False) -> str:
        """The settings as JSON; also written to `path` when given (an existing file only with
        ``overwrite=True``)."""
        return write_json(self.to_dict(), path, indent, overwrite=overwrite, parents=parents)

    @classmethod
    def from_json(cls, text_or_path) -> RenderSettings:
        return cls.read_view(text_or_path)[0]

    @classmethod
    def read_view(cls, text_or_path) -> tuple[RenderSettings, dict]:
        """A view saved by ``voxray view`` (or :meth:`to_json`): the settings, and its
        ``viewer`` entry (the viewer's mode, ``mesh`` among them, and its slices), ``{}`` if
        none. :meth:`from_json` reads such a file too, without that entry."""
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
        return cls.from_view(d, source)

    @classmethod
    def from_view(cls, d, source: str = "settings") -> tuple[RenderSettings, dict]:
        """:meth:`read_view` of a view already parsed (a mapping, as the viewer's ``load``
        message carries)."""
        viewer = None
        if isinstance(d, dict):
            d = dict(d)
            viewer = d.pop("viewer", None)
        if viewer is not None and not isinstance(viewer, dict):
            raise ValueError(f"{source}: viewer must be a mapping, got {viewer!r}")
        return cls.from_dict(d, source), viewer or {}

    # ---- what the engine receives ----------------------------------------------------

    def resolved_shading(self) -> str:
        # (iso-surfaces in the scattering models are shaded by their lights)
        lit = self.optical_model in SCATTERING_MODELS
        return self.shading or ("lambert" if self.mode == "iso" and not lit else "none")

    def engine(self, volume, count_samples: bool = False) -> dict:
        """The engine's settings for `volume` (``settings.rs``'s keys): defaults that depend on
        the volume or the mode resolved, composite options in the engine's form."""
        w, h = self.size
        surfaces = []
        if self.mode == "iso" or (self.mode == "dvr" and self.embedded_iso):
            if self.iso is None:
                what = "mode='iso'" if self.mode == "iso" else "embedded_iso"
                raise ValueError(f"{what} needs iso=VALUE (or a list of values)")
            surfaces = _surfaces(self.iso, self.iso_colors)
        shared = {n: getattr(self, n) for n in self.names() if n in _ENGINE_KEYS}
        if self.lights is not None:  # (None: the engine's default lights)
            shared["lights"] = [light.engine() for light in self.lights]
        return {
            **shared,
            "width": w,
            "height": h,
            "window_level": _window_level(volume, self.window, self.level),
            "surfaces": surfaces,
            "shading": engine_shading(self.resolved_shading(), self.light, self.material),
            "count_samples": bool(count_samples),
        }


# the options the engine reads as they are (the others it gets in its own form: see `engine`)
_ENGINE_KEYS = set(_core.SETTINGS) - {"shading"}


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
    if w * h > 1 << 28:  # (the engine's limit, checked before any geometry layer is drawn)
        raise ValueError(f"image size {w}×{h} is too large (at most 2**28 pixels)")
    return w, h


def _lights(x):
    if x is None:
        return None
    items = [x] if isinstance(x, LIGHTS) else x
    try:
        items = tuple(items)
    except TypeError:
        items = (x,)
    for light in items:
        if not isinstance(light, LIGHTS):
            raise ValueError(
                "lights must be a list of voxray.DirectionalLight, PointLight or EnvironmentLight, "
                f"got {type(light).__name__}"
            )
    if sum(1 for light in items if isinstance(light, EnvironmentLight)) > 1:
        raise ValueError("lights may hold one EnvironmentLight")
    return items


def _count(name, x, lo, hi):
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or not lo <= x <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {x!r}")
    return int(x)


def _phase(name, x):
    v = _number(name, x)
    if not -1 < v < 1:
        raise ValueError(f"{name} (the anisotropy g) must lie in (−1, 1), got {x!r}")
    return v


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
