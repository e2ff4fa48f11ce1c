"""Slices: axial, coronal and sagittal cuts in the patient frame, oblique planes, thick slabs.

Image axes (radiological convention, LPS world):

=========  ===========  =============  ==============  =====================
view       normal       image right    image down      letters (L R T B)
=========  ===========  =============  ==============  =====================
axial      +S (z)       +L (+x)        +P (+y)         R, L, A, P
coronal    +P (y)       +L (+x)        +I (−z)         R, L, S, I
sagittal   +R (−x)      +P (+y)        +I (−z)         A, P, S, I
oblique    given        (down × n)     −S projected    from the axes
=========  ===========  =============  ==============  =====================

The planes are defined in the patient frame, so "axial" is axial whatever the volume's direction
matrix. The position given (index, position or point) lands at the image's centre.
"""

from __future__ import annotations

import numpy as np

from . import _core
from .colormaps import colormap_lut, srgb_to_linear
from .volume import Volume

AXES = {
    # normal, image-right u, image-down v
    "axial": ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "coronal": ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
    "sagittal": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),
}
# the world axis whose coordinate `position` gives, per view
POSITION_AXIS = {"axial": 2, "coronal": 1, "sagittal": 0}
_LETTERS = {(0, 1): "L", (0, -1): "R", (1, 1): "P", (1, -1): "A", (2, 1): "S", (2, -1): "I"}


def letter(direction) -> str:
    """The LPS letter of the patient axis closest to `direction` (L, R, P, A, S or I)."""
    d = np.asarray(direction, dtype=float)
    k = int(np.argmax(np.abs(d)))
    return _LETTERS[(k, 1 if d[k] > 0 else -1)]


def orientation_letters(u, v) -> dict:
    """The letters at the left, right, top and bottom edges of an image with axes u (right),
    v (down)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    return {"left": letter(-u), "right": letter(u), "top": letter(-v), "bottom": letter(v)}


class Plane:
    """A slice plane: centre (world mm), image axes u (right) and v (down), pixel size, size."""

    def __init__(self, centre, u, v, size, pixel):
        self.centre = np.asarray(centre, dtype=float)
        self.u = np.asarray(u, dtype=float)
        self.v = np.asarray(v, dtype=float)
        self.size = (int(size[0]), int(size[1]))
        self.pixel = (float(pixel[0]), float(pixel[1]))

    @property
    def normal(self) -> np.ndarray:
        n = np.cross(self.u, self.v)
        return n / np.linalg.norm(n)

    def coords(self) -> np.ndarray:
        """World coordinates (h, w, 3) of every pixel centre."""
        w, h = self.size
        i = (np.arange(w) - (w - 1) / 2) * self.pixel[0]
        j = (np.arange(h) - (h - 1) / 2) * self.pixel[1]
        return self.centre + i[None, :, None] * self.u + j[:, None, None] * self.v

    def letters(self) -> dict:
        return orientation_letters(self.u, self.v)


def _unit(name, x):
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all() or not np.abs(a).max() > 0:
        raise ValueError(f"{name} must be a non-zero 3-vector, got {x!r}")
    a = a / np.abs(a).max()  # (scaled first: the norm of a huge vector would overflow)
    return a / np.linalg.norm(a)


def _oblique_axes(normal):
    n = _unit("normal", normal)
    down = np.array([0.0, 0.0, -1.0])  # inferior
    v = down - (down @ n) * n
    if np.linalg.norm(v) < 1e-6:  # an axial-like plane: posterior is down
        v = np.array([0.0, 1.0, 0.0]) - n[1] * n
    v /= np.linalg.norm(v)
    u = np.cross(v, n)
    return u, v


def _corners(volume: Volume) -> np.ndarray:
    """The world positions (8, 3) of the corners of the voxel centres' box."""
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    return volume.index_to_world(corners * (np.asarray(volume.dims) - 1))


def _extent(volume: Volume, centre, u, v):
    d = _corners(volume) - centre
    return np.abs(d @ u).max(), np.abs(d @ v).max()


def _aligned_spacing(volume, axis_vec):
    """The spacing of the volume's index axis most parallel to `axis_vec`."""
    k = int(np.argmax(np.abs(volume.direction.T @ axis_vec)))
    return volume.spacing[k]


def make_plane(
    volume: Volume,
    axis="axial",
    index=None,
    position=None,
    normal=None,
    points=None,
    pixel=None,
    size=None,
) -> Plane:
    """The :class:`Plane` that :func:`slice` samples (see its parameters)."""
    centre = np.asarray(volume.index_to_world((np.asarray(volume.dims) - 1) / 2.0))
    if points is not None:
        p = np.asarray(points, dtype=float)
        if p.shape != (3, 3):
            raise ValueError(f"points must be three world points, got {points!r}")
        normal = np.cross(p[1] - p[0], p[2] - p[0])
        if np.linalg.norm(normal) < 1e-9:
            raise ValueError("the three points are collinear: they do not define a plane")
        position = p[0]
    if normal is not None:
        u, v = _oblique_axes(normal)
        if position is not None:
            centre = np.asarray(position, dtype=float).reshape(3)
        elif index is not None:
            raise ValueError("an oblique plane takes position=(x, y, z), not index")
        pu = pv = min(volume.spacing)
    else:
        if axis not in AXES:
            raise ValueError(f"unknown axis {axis!r}; choose one of axial, coronal, sagittal")
        n, u, v = (np.array(a) for a in AXES[axis])
        k = POSITION_AXIS[axis]
        if index is not None and position is not None:
            raise ValueError("give index or position, not both")
        if index is None and position is None:
            # the middle slice itself, not the gap between two when their number is even
            index = (volume.dims[int(np.argmax(np.abs(volume.direction.T @ n)))] - 1) // 2
        if index is not None:
            ax = int(np.argmax(np.abs(volume.direction.T @ n)))  # the index axis along the normal
            if not 0 <= int(index) < volume.dims[ax]:
                raise ValueError(
                    f"index {index} is outside 0 … {volume.dims[ax] - 1} along that axis"
                )
            ijk = (np.asarray(volume.dims) - 1) / 2.0
            ijk[ax] = int(index)
            centre = centre + ((volume.index_to_world(ijk) - centre) @ n) * n
        elif position is not None:
            centre = centre.copy()
            centre[k] = float(position)
        pu, pv = _aligned_spacing(volume, u), _aligned_spacing(volume, v)
    if pixel is not None:
        pu = pv = float(pixel)
    if size is None:
        hu, hv = _extent(volume, centre, u, v)
        size = (int(round(2 * hu / pu)) + 1, int(round(2 * hv / pv)) + 1)
    return Plane(centre, u, v, size, (pu, pv))


def colorize(grey, colormap):
    """Grey display values in [0, 1] (NaN allowed) → sRGB (h, w, 3) in [0, 1] through a colour
    map: ``grey``, any matplotlib or ``cmap`` name (viridis, magma, bone, hot, ...), or a
    :class:`voxray.TransferFunction`'s colour curve over [0, 1] (its colours are linear, as
    the renderer's, and are shown as the renderer would show them). NaN stays NaN."""
    from .image import linear_to_srgb
    from .transfer import TransferFunction

    g = np.asarray(grey, dtype=np.float64)
    if isinstance(colormap, TransferFunction):
        pts = np.array(colormap.color)
        rgb = np.stack([np.interp(g, pts[:, 0], pts[:, k]) for k in (1, 2, 3)], axis=-1)
        rgb = linear_to_srgb(rgb)
    elif isinstance(colormap, str):
        lut = colormap_lut(colormap)
        x = np.linspace(0.0, 1.0, len(lut))
        rgb = np.stack([np.interp(g, x, lut[:, k]) for k in range(3)], axis=-1)
    else:
        raise ValueError(
            f"colormap must be a colour map name or a TransferFunction, got {type(colormap).__name__}"
        )
    rgb[np.isnan(g)] = np.nan
    return rgb.astype(np.float32)


def slice(
    volume: Volume,
    axis="axial",
    index=None,
    position=None,
    normal=None,
    thickness=0.0,
    mode="mip",
    interpolation="trilinear",
    window=None,
    level=None,
    return_coords=False,
    points=None,
    pixel=None,
    size=None,
    colormap=None,
):
    """A planar cut through `volume`: float32 ``(h, w)`` values (NaN outside the volume).

    * ``axis`` with ``index`` (a voxel index along the volume axis closest to the plane normal)
      or ``position`` (the world coordinate in mm along that patient axis); the default is the
      centre;
    * or an oblique plane: ``position=(x, y, z)`` and ``normal=(nx, ny, nz)``, or
      ``points=(p1, p2, p3)``;
    * ``thickness`` > 0 (mm) makes a slab reduced by ``mode`` (mip, minip, average);
    * ``pixel`` (mm) and ``size`` ((w, h)) override the resolution (default: the volume's);
    * ``window``/``level`` map the values linearly to display grey in [0, 1] (the level is
      mid-grey); ``colormap`` (grey, any matplotlib or cmap name, or a TransferFunction over
      [0, 1]) then gives sRGB ``(h, w, 3)``; both are display-ready (see ``to_display8``);
    * ``return_coords=True`` also returns the world coordinates (h, w, 3) of the pixels.
    """
    if not isinstance(volume, Volume):
        volume = Volume(volume)
    plane = make_plane(volume, axis, index, position, normal, points, pixel, size)
    vals = _core.slice_volume(
        volume,
        tuple(plane.centre),
        tuple(plane.u),
        tuple(plane.v),
        plane.size,
        plane.pixel,
        interpolation,
        float(thickness),
        mode,
    )
    if window is not None or level is not None or colormap is not None:
        vals = apply_window(vals, volume, window, level)
    if colormap is not None:
        vals = colorize(vals, colormap)
    return (vals, plane.coords()) if return_coords else vals


def apply_window(values, volume, window=None, level=None):
    """grey = clamp((v − (level − window/2)) / window, 0, 1); NaN stays NaN."""
    lo, hi = volume.range
    for name, x in (("window", window), ("level", level)):
        if x is not None and (
            isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.number))
        ):
            raise ValueError(f"{name} must be a number, got {x!r}")
    window = float(hi - lo) if window is None else float(window)
    level = float(lo + hi) / 2 if level is None else float(level)
    if not (window > 0 and np.isfinite(window)):
        raise ValueError(f"window must be a positive finite number, got {window}")
    if not np.isfinite(level):
        raise ValueError(f"level must be a finite number, got {level}")
    with np.errstate(invalid="ignore", over="ignore"):
        return np.clip((values - (level - window / 2)) / window, 0.0, 1.0).astype(np.float32)


def sample(volume: Volume, points, interpolation="trilinear") -> np.ndarray:
    """The reconstructed field at world points ``(..., 3)`` (NaN outside the volume)."""
    p = np.asarray(points, dtype=np.float64)
    flat = np.ascontiguousarray(p.reshape(-1, 3))
    out = _core.sample(volume, flat, interpolation)
    return out.reshape(p.shape[:-1])


class SlicePlane:
    """A slice shown as opaque geometry inside a volume rendering: the plane through
    ``position`` with ``normal`` (world mm), textured with the data through window/level."""

    def __init__(
        self,
        volume,
        position,
        normal,
        window=None,
        level=None,
        opacity=1.0,
        interpolation="trilinear",
    ):
        self.volume = volume
        self.position = np.asarray(position, dtype=float).reshape(-1)
        if self.position.shape != (3,) or not np.isfinite(self.position).all():
            raise ValueError(f"position must be a finite 3-vector (world mm), got {position!r}")
        self.normal = _unit("normal", normal)
        self.window, self.level = window, level
        self.opacity = float(opacity)
        self.interpolation = interpolation

    def layer(self, camera, size):
        """Premultiplied RGBA (h, w, 4) and depth (h, w) of the plane seen by `camera`."""
        o, d = camera.rays(size)
        dn = d @ self.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((self.position - o) @ self.normal) / dn
        t = np.where((np.abs(dn) > 1e-12) & (t > 0), t, np.inf)
        hit = o + np.where(np.isfinite(t), t, 0.0)[..., None] * d
        vals = sample(self.volume, hit, self.interpolation)
        grey = self._linear_grey(np.where(np.isfinite(t), vals, np.nan))
        ok = np.isfinite(grey)
        a = np.where(ok, self.opacity, 0.0).astype(np.float32)
        rgba = np.zeros((*t.shape, 4), np.float32)
        rgba[..., :3] = np.where(ok, grey, 0.0)[..., None] * a[..., None]
        rgba[..., 3] = a
        depth = np.where(ok, t, np.inf).astype(np.float32)
        return rgba, depth

    def _linear_grey(self, vals) -> np.ndarray:
        """The display grey of `vals` made linear (NaN stays NaN): the render's one conversion
        to sRGB shows it as the 2D slice shows it."""
        grey = apply_window(vals, self.volume, self.window, self.level)
        return np.where(np.isfinite(grey), srgb_to_linear(np.nan_to_num(grey)), np.nan)

    def scene_item(self, max_texels: int = 2048) -> dict | None:
        """The plane as the scattering models' textured plane: its display grey (linear, the
        albedo) on texels of the volume's finest spacing (at most `max_texels` a side) over
        the part of the plane inside the volume, NaN beyond it; None where it misses the
        volume."""
        if self.opacity != 1.0:
            raise ValueError(
                "a slice plane lit by the scattering models is opaque: its opacity must be 1, "
                f"got {self.opacity:g}"
            )
        n = self.normal
        u, v = _oblique_axes(n)
        corners = _corners(self.volume)
        # (the plane's point nearest the volume's centre: the texture is laid out from there)
        centre = corners.mean(axis=0)
        with np.errstate(over="ignore", invalid="ignore"):
            p0 = centre + ((self.position - centre) @ n) * n
        if not np.isfinite(p0).all():
            raise ValueError(
                f"a slice plane's position is too far away to place it: {self.position}"
            )
        d = corners - p0
        side = d @ n
        if side.min() > 0 or side.max() < 0:
            return None  # (the plane misses the volume: nothing to light)
        lo, hi = np.array([(d @ u).min(), (d @ v).min()]), np.array([(d @ u).max(), (d @ v).max()])
        h = max(min(self.volume.spacing), float((hi - lo).max()) / (max_texels - 1))
        nu, nv = (np.ceil((hi - lo) / h).astype(int) + 1).tolist()
        origin = p0 + lo[0] * u + lo[1] * v
        i, j = np.arange(nu) * h, np.arange(nv) * h
        points = origin + i[None, :, None] * u + j[:, None, None] * v
        texture = self._linear_grey(sample(self.volume, points, self.interpolation))
        return {
            "kind": "plane",
            "origin": tuple(map(float, origin)),
            "u": tuple(map(float, u * h)),
            "v": tuple(map(float, v * h)),
            "texture": np.ascontiguousarray(texture, np.float32),
        }
