"""The MPR layout: axial, coronal and sagittal views with orientation letters, and a 3D render
with the three slice planes drawn in it."""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .colormaps import to_display8
from .image import to_srgb8
from .slicing import AXES, apply_window, make_plane
from .slicing import slice as slice_volume

PLANE_COLOURS = {"axial": (255, 80, 80), "coronal": (80, 220, 80), "sagittal": (90, 140, 255)}


def box_polygon(volume, plane):
    """The polygon where the plane cuts the volume's box (world points, in order)."""
    n, c = plane.normal, plane.centre
    dims = np.asarray(volume.dims) - 1
    corners = volume.index_to_world(
        np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)]) * dims
    )
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    pts = []
    for a, b in edges:
        da, db = (corners[a] - c) @ n, (corners[b] - c) @ n
        if (da <= 0 <= db or db <= 0 <= da) and da != db:
            pts.append(corners[a] + (corners[b] - corners[a]) * (da / (da - db)))
    if len(pts) < 3:
        return []
    pts = np.array(pts)
    m = pts.mean(axis=0)
    ang = np.arctan2((pts - m) @ plane.v, (pts - m) @ plane.u)
    return pts[np.argsort(ang)]


def project(camera: Camera, points, size):
    """World points (N, 3) → pixel coordinates (N, 2) (x right, y down) for `camera`."""
    w, h = size
    fwd = np.asarray(camera.direction)
    right = np.cross(fwd, camera.view_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    p = np.asarray(points, float) - np.asarray(camera.position)
    z = p @ fwd
    if camera.perspective:
        half_h = np.tan(np.radians(camera.view_angle) / 2)
        sx, sy = (p @ right) / (z * half_h * w / h), (p @ up) / (z * half_h)
    else:
        half_h = camera.parallel_scale
        sx, sy = (p @ right) / (half_h * w / h), (p @ up) / half_h
    return np.stack([(sx + 1) / 2 * w, (1 - sy) / 2 * h], axis=1)


def mpr_image(volume, index=None, window=None, level=None, size=256, render_kwargs=None):
    """A 2×2 RGB uint8 image: axial, coronal / sagittal, 3D. Each slice view carries its
    orientation letters; the 3D view shows where the slices lie."""
    from PIL import Image, ImageDraw, ImageFont

    from .render import render

    font = ImageFont.load_default(size=max(12, size // 16))
    tiles = []
    planes = {}
    for axis in ("axial", "coronal", "sagittal"):
        plane = make_plane(volume, axis, index=index.get(axis) if isinstance(index, dict) else None)
        planes[axis] = plane
        vals = slice_volume(
            volume, axis, index=index.get(axis) if isinstance(index, dict) else None
        )
        grey = np.nan_to_num(apply_window(vals, volume, window, level))
        # square pixels on screen: scale by the physical size of the slice
        wmm, hmm = plane.size[0] * plane.pixel[0], plane.size[1] * plane.pixel[1]
        s = size / max(wmm, hmm)
        img = Image.fromarray(to_display8(grey)).resize(
            (max(1, round(wmm * s)), max(1, round(hmm * s)))
        )
        tile = Image.new("RGB", (size, size))
        tile.paste(img, ((size - img.width) // 2, (size - img.height) // 2))
        d = ImageDraw.Draw(tile)
        let = plane.letters()
        col = PLANE_COLOURS[axis]
        d.text((4, size // 2), let["left"], fill=(255, 255, 0), font=font, anchor="lm")
        d.text((size - 4, size // 2), let["right"], fill=(255, 255, 0), font=font, anchor="rm")
        d.text((size // 2, 4), let["top"], fill=(255, 255, 0), font=font, anchor="mt")
        d.text((size // 2, size - 4), let["bottom"], fill=(255, 255, 0), font=font, anchor="mb")
        d.text((6, 6), axis, fill=col, font=font, anchor="lt")
        d.rectangle([0, 0, size - 1, size - 1], outline=col)
        tiles.append(tile)
    cam = Camera.orbit(volume, azimuth=30, elevation=20, zoom=1.2)
    kw = {"tf": None, "size": (size, size), "shading": "phong"} | (render_kwargs or {})
    rgba = render(volume, camera=cam, **kw)
    view = Image.fromarray(to_srgb8(rgba))
    d = ImageDraw.Draw(view)
    for axis, plane in planes.items():
        poly = box_polygon(volume, plane)
        if len(poly):
            px = project(cam, poly, (size, size))
            d.line([tuple(p) for p in px] + [tuple(px[0])], fill=PLANE_COLOURS[axis], width=2)
    d.text((6, 6), "3D", fill=(255, 255, 255), font=font, anchor="lt")
    tiles.append(view)
    out = Image.new("RGB", (2 * size, 2 * size))
    for k, t in enumerate(tiles):
        out.paste(t, ((k % 2) * size, (k // 2) * size))
    return np.asarray(out), {a: planes[a].letters() for a in planes}


__all__ = ["mpr_image", "project", "AXES"]
