"""Transfer functions: data value (and gradient magnitude) → colour and opacity.

Opacity is "per `opacity_unit_distance`" of world length (by default the smallest spacing,
i.e. per voxel); the renderer corrects it for its step, so the image does not depend on the
step size. Control points sit at data values, in data units (HU for CT). A function with
``domain="relative"`` has its values in [0, 1] of the volume's range instead, and is scaled to
each volume it renders; one with ``domain="HU"`` (the CT presets) applies as it is to volumes in
HU and is mapped from the window −1024 … 3071 onto the range of other data.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from .paths import write_json

# The HU window onto which CT presets map for data that is not in HU (stored CT values).
CT_REFERENCE_RANGE = (-1024.0, 3071.0)


class TransferFunctionError(ValueError):
    """A transfer function is malformed; the message says which point and why."""


def _points(kind: str, pts, width: int) -> list[tuple[float, ...]]:
    if isinstance(pts, np.ndarray):
        pts = pts.tolist()
    try:
        out = [tuple(float(x) for x in p) for p in pts]
    except (TypeError, ValueError):
        raise TransferFunctionError(
            f"{kind} control points must be sequences of numbers, got {pts!r}"
        ) from None
    if not out:
        raise TransferFunctionError(f"a transfer function needs at least one {kind} control point")
    prev = -math.inf
    for i, p in enumerate(out):
        if len(p) != width:
            names = "(value, r, g, b)" if width == 4 else "(value, alpha)"
            raise TransferFunctionError(f"{kind} control point {i} must be {names}, got {p}")
        if not all(math.isfinite(x) for x in p):
            raise TransferFunctionError(f"{kind} control point {i} has a non-finite number: {p}")
        if p[0] < prev:
            raise TransferFunctionError(
                f"{kind} control points must be in increasing order of value: point {i} "
                f"({p[0]:g}) comes after {prev:g}"
            )
        prev = p[0]
        if any(not 0.0 <= x <= 1.0 for x in p[1:]):
            raise TransferFunctionError(
                f"{kind} control point {i} has a component outside [0, 1]: {p}"
            )
    return out


class TransferFunction:
    """Piecewise-linear colour and opacity over data values.

    ``TransferFunction(color=[(value, r, g, b), ...], opacity=[(value, a), ...])``. Between
    control points colour and opacity are linear; beyond the ends they are constant. Two points
    at the same value make a step.
    """

    def __init__(self, color, opacity, *, domain: str = "absolute", name: str = ""):
        if domain not in ("absolute", "relative", "HU"):
            raise TransferFunctionError(
                f"domain must be 'absolute', 'relative' or 'HU', got {domain!r}"
            )
        self.color = _points("colour", color, 4)
        self.opacity = _points("opacity", opacity, 2)
        self.domain = domain
        self.name = name

    # --- evaluation (the same rules as the engine) ----------------------------------------
    def __call__(self, values):
        """``(rgb (..., 3), alpha (...))`` at the given values."""
        v = np.asarray(values, dtype=np.float64)
        c = np.array(self.color)
        o = np.array(self.opacity)
        rgb = np.stack([np.interp(v, c[:, 0], c[:, k]) for k in (1, 2, 3)], axis=-1)
        return rgb, np.interp(v, o[:, 0], o[:, 1])

    def scaled(self, lo: float, hi: float) -> TransferFunction:
        """The function with its values mapped linearly from [0, 1] onto [lo, hi]."""
        f = lambda v: lo + v * (hi - lo)  # noqa: E731
        return TransferFunction(
            [(f(v), *c) for v, *c in self.color],
            [(f(v), a) for v, a in self.opacity],
            name=self.name,
        )

    def for_volume(self, volume) -> TransferFunction:
        """The absolute function to render `volume` with: relative domains are scaled to its
        range, and functions in HU (``domain='HU'``, the CT presets) are mapped from the HU
        reference window −1024 … 3071 onto the range of data whose unit is not HU."""
        lo, hi = volume.range
        if not (math.isfinite(lo) and math.isfinite(hi)):
            lo, hi = 0.0, 1.0
        if hi <= lo:
            hi = lo + 1.0
        if self.domain == "relative":
            return self.scaled(lo, hi)
        if self.domain == "HU" and getattr(volume, "unit", "") != "HU":
            warnings.warn(
                f"the transfer function {self.name or ''} is in HU but the volume has no unit: it "
                f"is mapped onto the volume's value range {lo:g} … {hi:g} instead; if the values "
                "are HU, say so with Volume(..., unit='HU')".replace("function  is", "function is"),
                stacklevel=4,  # (the caller of render)
            )
            r0, r1 = CT_REFERENCE_RANGE
            g = lambda v: lo + (v - r0) / (r1 - r0) * (hi - lo)  # noqa: E731
            return TransferFunction(
                [(g(v), *c) for v, *c in self.color],
                [(g(v), a) for v, a in self.opacity],
                name=self.name,
            )
        return self

    @classmethod
    def from_colormap(cls, name: str, opacity, n: int = 32, name_as: str = "") -> TransferFunction:
        """A relative transfer function (over the volume's value range, 0 … 1) whose colours
        are the colour map `name` (any matplotlib or ``cmap`` name), made linear so that an
        opaque sample shows the map's own colour, with `opacity` points ``[(x, alpha), ...]``
        over 0 … 1."""
        from .colormaps import colormap_lut, srgb_to_linear

        if not 2 <= int(n) <= 4096:
            raise TransferFunctionError(f"n must be between 2 and 4096 colour points, got {n}")
        lut = srgb_to_linear(colormap_lut(name, int(n)))
        x = np.linspace(0.0, 1.0, len(lut))
        color = [(float(v), *map(float, c)) for v, c in zip(x, lut, strict=True)]
        return cls(color, opacity, domain="relative", name=name_as or name)

    def arrays(self):
        """``(color (N, 4), opacity (M, 2))`` float64 arrays, as the engine takes them."""
        return np.array(self.color, dtype=np.float64), np.array(self.opacity, dtype=np.float64)

    # --- JSON -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {"color": [list(p) for p in self.color], "opacity": [list(p) for p in self.opacity]}
        if self.domain != "absolute":
            d["domain"] = self.domain
        if self.name:
            d["name"] = self.name
        return d

    def to_json(self, path=None, indent: int = 2, *, overwrite=False, parents=False) -> str:
        """The function as JSON; also written to `path` when given (an existing file only with
        ``overwrite=True``)."""
        return write_json(self.to_dict(), path, indent, overwrite=overwrite, parents=parents)

    @classmethod
    def from_dict(cls, d: Mapping, source: str = "transfer function") -> TransferFunction:
        if not isinstance(d, Mapping):
            raise TransferFunctionError(
                f"{source}: expected a JSON object with 'color' and 'opacity'"
            )
        missing = [k for k in ("color", "opacity") if k not in d]
        if missing:
            raise TransferFunctionError(f"{source}: missing key(s) {', '.join(missing)}")
        try:
            return cls(
                d["color"], d["opacity"], domain=d.get("domain", "absolute"), name=d.get("name", "")
            )
        except TransferFunctionError as e:
            raise TransferFunctionError(f"{source}: {e}") from None

    @classmethod
    def from_json(cls, text_or_path) -> TransferFunction | TransferFunctionSet:
        """Parses JSON text or reads a ``.json`` file. A ``{"transfer_functions": [...]}``
        document gives a :class:`TransferFunctionSet`."""
        source = "transfer function JSON"
        text = str(text_or_path)
        if not text.lstrip().startswith(("{", "[")):
            p = Path(text)
            if not p.exists():
                raise TransferFunctionError(f"{p}: no such file")
            source, text = str(p), p.read_text()
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise TransferFunctionError(f"{source}: malformed JSON ({e})") from None
        if isinstance(d, Mapping) and "transfer_functions" in d:
            return TransferFunctionSet(
                [cls.from_dict(t, source) for t in d["transfer_functions"]], name=d.get("name", "")
            )
        return cls.from_dict(d, source)

    def __eq__(self, other):
        return isinstance(other, TransferFunction) and self.to_dict() == other.to_dict()

    def __repr__(self):
        return f"TransferFunction({self.name or 'unnamed'}: {len(self.color)} colour, {len(self.opacity)} opacity points)"


class TransferFunctionSet(list):
    """Several transfer functions rendered together: their extinctions and emissions add, so
    bone and skin classified separately mix as the two materials would."""

    def __init__(self, tfs: Iterable[TransferFunction], name: str = ""):
        tfs = list(tfs)
        if not tfs or not all(isinstance(t, TransferFunction) for t in tfs):
            raise TransferFunctionError(
                "a transfer function set needs one or more TransferFunctions"
            )
        super().__init__(tfs)
        self.name = name

    def for_volume(self, volume) -> TransferFunctionSet:
        return TransferFunctionSet([t.for_volume(volume) for t in self], name=self.name)

    def to_json(self, path=None, indent: int = 2, *, overwrite=False, parents=False) -> str:
        d = {"transfer_functions": [t.to_dict() for t in self]}
        if self.name:
            d["name"] = self.name
        return write_json(d, path, indent, overwrite=overwrite, parents=parents)

    from_json = staticmethod(TransferFunction.from_json)


class TransferFunction2D:
    """A 2D transfer function over value × gradient magnitude (Kniss et al. 2002).

    ``table`` is an ``(n_gradient, n_value, 4)`` RGBA array over ``value_range`` ×
    ``gradient_range`` (gradient magnitude in data units per mm), looked up bilinearly.
    """

    def __init__(self, table, value_range, gradient_range):
        t = np.asarray(table, dtype=np.float64)
        if t.ndim != 3 or t.shape[2] != 4 or t.shape[0] < 1 or t.shape[1] < 1:
            raise TransferFunctionError(
                f"a 2D transfer function table must be (n_gradient, n_value, 4), got {t.shape}"
            )
        if np.any(~np.isfinite(t)) or t.min() < 0 or t.max() > 1:
            raise TransferFunctionError("2D transfer function entries must lie in [0, 1]")
        self.table = t
        self.value_range = tuple(float(x) for x in value_range)
        self.gradient_range = tuple(float(x) for x in gradient_range)
        for name, (lo, hi) in (
            ("value_range", self.value_range),
            ("gradient_range", self.gradient_range),
        ):
            if not hi > lo:
                raise TransferFunctionError(f"{name} must be increasing, got {(lo, hi)}")

    @classmethod
    def boundary(
        cls,
        value,
        width,
        min_gradient,
        max_gradient,
        color=(1.0, 1.0, 1.0),
        opacity=0.8,
        value_range=None,
        n=64,
    ):
        """A tent over `value` (±`width`) that is opaque only where the gradient magnitude is
        at least `min_gradient`: it shows the boundaries of a material, not its inside."""
        vr = value_range or (value - 4 * width, value + 4 * width)
        v = np.linspace(vr[0], vr[1], n)
        g = np.linspace(0.0, max_gradient, n)
        tent = np.clip(1 - np.abs(v - value) / width, 0, 1)
        ramp = np.clip((g - min_gradient) / max(max_gradient - min_gradient, 1e-12) * 4, 0, 1)
        t = np.zeros((n, n, 4))
        t[..., :3] = color
        t[..., 3] = opacity * ramp[:, None] * tent[None, :]
        return cls(t, vr, (0.0, max_gradient))

    def for_volume(self, volume):
        return self


def _ct(name, color, opacity):
    return TransferFunction(color, opacity, domain="HU", name=name)


_BONE = _ct(
    "ct-bone",
    [
        (-1024, 0.0, 0.0, 0.0),
        (150, 0.55, 0.25, 0.15),
        (300, 0.88, 0.78, 0.6),
        (1200, 1.0, 0.98, 0.92),
    ],
    [(-1024, 0.0), (150, 0.0), (350, 0.35), (800, 0.75), (3071, 0.9)],
)
_SKIN = _ct(
    "ct-skin",
    [(-1024, 0.0, 0.0, 0.0), (-500, 0.93, 0.72, 0.6), (0, 0.96, 0.8, 0.7)],
    [(-1024, 0.0), (-700, 0.0), (-400, 0.12), (-150, 0.0)],
)

_PRESETS = {
    "ct-bone": _BONE,
    "ct-skin": _SKIN,
    "ct-bone-skin": TransferFunctionSet(
        [
            _ct("ct-skin", _SKIN.color, [(-1024, 0.0), (-650, 0.0), (-400, 0.06), (-200, 0.0)]),
            _BONE,
        ],
        name="ct-bone-skin",
    ),
    "ct-soft-tissue": _ct(
        "ct-soft-tissue",
        [
            (-1024, 0.0, 0.0, 0.0),
            (-100, 0.85, 0.55, 0.4),
            (60, 0.8, 0.3, 0.25),
            (300, 1.0, 0.95, 0.85),
        ],
        [(-1024, 0.0), (-200, 0.0), (-50, 0.02), (80, 0.08), (200, 0.0), (400, 0.6)],
    ),
    "ct-lung": _ct(
        "ct-lung",
        [(-1024, 0.0, 0.0, 0.0), (-900, 0.9, 0.55, 0.5), (-500, 1.0, 0.75, 0.7)],
        [(-1024, 0.0), (-950, 0.0), (-800, 0.08), (-600, 0.03), (-450, 0.0)],
    ),
    "mr-default": TransferFunction(
        [(0, 0.0, 0.0, 0.0), (0.3, 0.6, 0.45, 0.4), (1, 1.0, 0.95, 0.9)],
        [(0, 0.0), (0.12, 0.0), (0.4, 0.08), (1, 0.5)],
        domain="relative",
        name="mr-default",
    ),
    "grey-ramp": TransferFunction(
        [(0, 0.0, 0.0, 0.0), (1, 1.0, 1.0, 1.0)],
        [(0, 0.0), (1, 0.5)],
        domain="relative",
        name="grey-ramp",
    ),
}


def _normalise(name: str) -> str:
    return (
        str(name)
        .strip()
        .lower()
        .replace("_", "-")
        .replace(" ", "-")
        .replace("+", "-")
        .replace("gray", "grey")
    )


class _Presets(Mapping):
    """``voxray.presets``: preset name → transfer function. Names are forgiving about case,
    ``_``/`` ``/``+`` for ``-``, and grey/gray."""

    def __getitem__(self, name):
        key = _normalise(name)
        if key not in _PRESETS:
            raise KeyError(f"unknown preset {name!r}; choose one of {', '.join(_PRESETS)}")
        return _PRESETS[key]

    def __iter__(self):
        return iter(_PRESETS)

    def __len__(self):
        return len(_PRESETS)

    def __repr__(self):
        return f"voxray.presets({', '.join(_PRESETS)})"


presets = _Presets()


# The most voxels a histogram of the volume reads (every k-th one beyond this).
HISTOGRAM_SAMPLE = 2_000_000


def sample_values(volume) -> tuple[np.ndarray, int]:
    """Every k-th voxel's value (finite ones), at most about `HISTOGRAM_SAMPLE` of them, and
    k: what `auto` and the viewer's histogram read instead of the whole volume (through
    ``flat`` where the array is not contiguous, which ``ravel`` would copy whole)."""
    v = np.asarray(volume.array)
    k = max(1, v.size // HISTOGRAM_SAMPLE)
    a = v.ravel()[::k] if v.flags.c_contiguous else v.flat[::k]
    if a.dtype.kind == "f":
        a = a[np.isfinite(a)]
    return a, k


def is_preset(name: str) -> bool:
    """Whether `name` names a preset or ``auto`` (in any of the spellings presets accept)."""
    return _normalise(name) == "auto" or _normalise(name) in _PRESETS


def _otsu(values: np.ndarray, lo: float, hi: float, bins: int = 256) -> float:
    """Otsu's threshold: the value that splits the histogram into two classes of the most
    between-class variance (Otsu 1979)."""
    h, edges = np.histogram(values, bins=bins, range=(lo, hi))
    p = h / max(h.sum(), 1)
    c = 0.5 * (edges[:-1] + edges[1:])
    w = np.cumsum(p)
    mu = np.cumsum(p * c)
    with np.errstate(divide="ignore", invalid="ignore"):
        between = (mu[-1] * w - mu) ** 2 / (w * (1.0 - w))
    between[~np.isfinite(between)] = -1.0
    # (the upper edge of the chosen bin: every value of the lower class lies below it)
    return float(edges[int(np.argmax(between)) + 1])


def auto(volume) -> TransferFunction:
    """A transfer function made from `volume`'s histogram: transparent up to Otsu's threshold
    between background and object, then a grey ramp to the 99th percentile of the values
    above it (opacity 0.6 per unit distance there). Where three quarters of the box's faces
    lie above the threshold (a bright background) it is the other way round: opaque below it,
    down to the 1st percentile of the values there.

    The default for data not in HU. A ramp over the whole value range (``grey-ramp``) gives
    the background some opacity wherever it is not the minimum (a tooth CT's background of
    77 in 0 … 255) or carries noise, and the volume's box shows as fog; the threshold keeps
    the background clear whatever its level. Kept on the volume until
    ``volume.modified()``."""
    cached = getattr(volume, "_auto_tf", None)
    if cached is not None:
        return cached
    lo, hi = volume.range
    v = np.asarray(volume.array)
    a, _ = sample_values(volume)
    # (a range wider than float64 holds, ±1.7e308: work on halved values, points doubled back)
    scale = 1.0 if math.isfinite(hi - lo) else 0.5
    lo, hi = lo * scale, hi * scale
    if scale != 1.0:
        a = a.astype(np.float64) * scale  # (the subsample only: never a copy of the volume)
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo or a.size == 0:
        tf = presets["grey-ramp"].for_volume(volume)
        scale = 1.0
    else:
        th = min(max(_otsu(a, lo, hi), lo), hi)
        # which class is the background: the one the box's faces mostly lie in (a bright
        # background, as in brightfield microscopy, makes the darker class the object)
        faces = np.concatenate(
            [f.ravel() for f in (v[0], v[-1], v[:, 0], v[:, -1], v[..., 0], v[..., -1])]
        )
        faces = faces[np.isfinite(faces)] if faces.dtype.kind == "f" else faces
        faces = faces * scale if scale != 1.0 else faces
        dark_object = faces.size > 0 and float(np.mean(faces > th)) > 0.75
        side = a[a < th] if dark_object else a[a > th]
        top = (
            float(np.percentile(side, 1 if dark_object else 99))
            if side.size
            else (lo if dark_object else hi)
        )
        if dark_object and top < th:
            tf = TransferFunction(
                [(top, 1.0, 1.0, 1.0), (th, 0.35, 0.35, 0.35)],
                [(top, 0.6), (th, 0.0), (hi, 0.0)],
                name="auto",
            )
        else:
            if not top > th:
                th, top = lo, hi
            tf = TransferFunction(
                [(th, 0.35, 0.35, 0.35), (top, 1.0, 1.0, 1.0)],
                [(lo, 0.0), (th, 0.0), (top, 0.6)],
                name="auto",
            )
    if scale != 1.0:
        tf = TransferFunction(
            [(x / scale, *c) for x, *c in tf.color],
            [(x / scale, o) for x, o in tf.opacity],
            name=tf.name,
        )
    try:
        volume._auto_tf = tf
    except AttributeError:
        pass  # (not a voxray.Volume: nothing to keep it on)
    return tf


def default_name(volume) -> str:
    """The transfer function a DVR of `volume` gets when none is given: ``ct-bone-skin`` for
    CT in HU, else ``auto``."""
    return "ct-bone-skin" if getattr(volume, "unit", "") == "HU" else "auto"


def resolve(tf, volume):
    """Whatever the user passed as `tf` (None, a preset name, ``"auto"``, a path to JSON, a
    TF, a set of TFs or a 2D TF) → the engine's inputs: ``(list of 1D TFs, 2D TF or None)``."""
    if tf is None:
        tf = default_name(volume)
    if isinstance(tf, str) and not tf.strip():
        raise ValueError("tf must name a preset or a JSON file, got ''")
    if isinstance(tf, str) and _normalise(tf) == "auto":
        return [auto(volume)], None
    if isinstance(tf, str):
        if tf.lower().endswith(".json") or Path(tf).exists():
            tf = TransferFunction.from_json(tf)
        else:
            try:
                tf = presets[tf]
            except KeyError as e:
                raise ValueError(e.args[0]) from None
    if isinstance(tf, TransferFunction2D):
        return [], tf
    if isinstance(tf, TransferFunction):
        return [tf.for_volume(volume)], None
    if isinstance(tf, (list, tuple)) and tf and all(isinstance(t, TransferFunction) for t in tf):
        return [t.for_volume(volume) for t in tf], None
    raise TypeError(
        f"tf must be a preset name, a TransferFunction, a list of them or a TransferFunction2D, got {type(tf).__name__}"
    )
