"""Meshes: marching cubes, dividing cubes, measurements, export, and CPU rendering.

``voxray.marching_cubes(volume, iso)`` gives a closed, consistently oriented, indexed mesh in
world mm (shared vertices, normals −∇f/|∇f| from the volume gradient). Export is binary STL,
binary PLY with normals, or OBJ. Smoothing and decimation are not done here: use a well-kept
mesh library for those (trimesh's Taubin filter, Open3D's or PyMeshLab's quadric decimation).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from . import _core
from .camera import Camera
from .paths import output_path
from .shading import engine_shading
from .volume import Volume


class Mesh:
    """An indexed triangle mesh (or a point set when it has no faces)."""

    def __init__(self, vertices, faces=None, normals=None):
        v = np.asarray(vertices, dtype=np.float64)
        big = float(np.finfo(np.float32).max)
        if v.size and not (np.isfinite(v).all() and np.abs(v).max() <= big):
            raise ValueError(
                "a mesh's vertices must be finite numbers within float32's range (world mm)"
            )
        self.vertices = np.ascontiguousarray(v, dtype=np.float32).reshape(-1, 3)
        f = np.zeros((0, 3), np.uint32) if faces is None else np.asarray(faces)
        if f.size and (f.min() < 0 or f.max() >= len(self.vertices)):
            raise ValueError("faces refer to vertices that do not exist")
        self.faces = np.ascontiguousarray(f, dtype=np.uint32).reshape(-1, 3)
        if normals is None:
            normals = _vertex_normals(self.vertices, self.faces)
        self.normals = np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)
        if self.normals.shape != self.vertices.shape:
            raise ValueError("normals must match the vertices, one (nx, ny, nz) each")

    def __repr__(self):
        return f"Mesh({len(self.vertices)} vertices, {len(self.faces)} triangles)"

    def _arrays(self):
        return self.vertices, self.faces, self.normals

    def area(self) -> float:
        """Surface area, mm²."""
        a, b, c = (self.vertices[self.faces[:, k]].astype(np.float64) for k in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())

    def volume(self) -> float:
        """Enclosed volume, mm³ (positive for the outward winding of closed meshes)."""
        a, b, c = (self.vertices[self.faces[:, k]].astype(np.float64) for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def components(self):
        """``(labels, count)``: the connected component of every face."""
        labels, n = _core.mesh_components(*self._arrays())
        return labels, n

    def select_components(self, keep) -> Mesh:
        """The mesh with only the faces whose component label passes ``keep(labels)``."""
        labels, _ = self.components()
        mask = np.asarray(keep(labels), bool)
        faces = self.faces[mask]
        used = np.unique(faces)
        remap = np.full(len(self.vertices), -1, np.int64)
        remap[used] = np.arange(len(used))
        return Mesh(self.vertices[used], remap[faces], self.normals[used])

    def largest(self) -> Mesh:
        """The connected component with the most faces."""
        if not len(self.faces):
            return self
        labels, _ = self.components()
        big = np.bincount(labels).argmax()
        return self.select_components(lambda lab: lab == big)

    def remove_small(self, min_faces: int) -> Mesh:
        """Drops the components with fewer than `min_faces` faces."""
        labels, _ = self.components()
        counts = np.bincount(labels)
        return self.select_components(lambda lab: counts[lab] >= min_faces)

    def layer(
        self,
        camera: Camera,
        size,
        color=(0.9, 0.85, 0.8),
        shading="lambert",
        light=None,
        material=None,
        points: bool | None = None,
        point_size: float | None = None,
    ):
        """Premultiplied RGBA (h, w, 4) and depth (h, w) of the mesh drawn by the CPU
        rasteriser for `camera`: what ``render(..., geometry=[mesh])`` composites the volume
        over."""
        points = (len(self.faces) == 0) if points is None else bool(points)
        if point_size is None:
            ext = np.ptp(self.vertices, axis=0).max() if len(self.vertices) else 1.0
            point_size = max(ext / 400, 1e-3)
        return _core.rasterize_mesh(
            *self._arrays(),
            points,
            camera.to_dict(),
            tuple(int(s) for s in size),
            tuple(float(c) for c in color),
            engine_shading(shading, light, material),
            float(point_size),
        )

    def scene_item(self, color=(0.9, 0.85, 0.8)) -> dict:
        """The mesh as the scattering models see it: opaque, Lambertian, of albedo `color`
        (linear RGB in [0, 1]), lit by the render's lights."""
        if not len(self.faces):
            raise ValueError(
                "a point set (a mesh without faces) has no surface for the scattering models to light"
            )
        albedo = tuple(float(c) for c in np.asarray(color, float).reshape(-1))
        if len(albedo) != 3:
            raise ValueError(f"a mesh's color must be (r, g, b), got {color!r}")
        v, f, n = self._arrays()
        return {"kind": "mesh", "vertices": v, "faces": f, "normals": n, "albedo": albedo}

    def save(self, path, overwrite: bool = False, parents: bool = False) -> Path:
        """Writes ``.stl`` (binary), ``.ply`` (binary, with normals) or ``.obj``; an existing
        file is replaced only with ``overwrite=True``, a missing folder made only with
        ``parents=True``."""
        ext = Path(path).suffix.lower()
        if ext not in (".stl", ".ply", ".obj"):
            raise ValueError(f"{path}: choose .stl, .ply or .obj")
        p = output_path(path, overwrite=overwrite, parents=parents)
        if ext == ".stl":
            _write_stl(self, p)
        elif ext == ".ply":
            _write_ply(self, p)
        else:
            _write_obj(self, p)
        return p


def _vertex_normals(v, f):
    n = np.zeros_like(v, dtype=np.float64)
    if len(f):
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        for k in range(3):
            np.add.at(n, f[:, k], fn)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.where(ln > 0, ln, 1)).astype(np.float32)


def _write_stl(m: Mesh, p: Path):
    a, b, c = (m.vertices[m.faces[:, k]] for k in range(3))
    fn = np.cross(b - a, c - a)
    fn /= np.where((ln := np.linalg.norm(fn, axis=1, keepdims=True)) > 0, ln, 1)
    rec = np.zeros(len(m.faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["n"], rec["v"] = fn, np.stack([a, b, c], axis=1)
    with open(p, "wb") as f:
        f.write(b"voxray marching cubes".ljust(80, b" "))
        f.write(struct.pack("<I", len(m.faces)))
        f.write(rec.tobytes())


def _write_ply(m: Mesh, p: Path):
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment voxray\n"
        f"element vertex {len(m.vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        f"element face {len(m.faces)}\nproperty list uchar uint vertex_indices\nend_header\n"
    )
    verts = np.hstack([m.vertices, m.normals]).astype("<f4")
    faces = np.zeros(len(m.faces), dtype=[("n", "u1"), ("i", "<u4", 3)])
    faces["n"], faces["i"] = 3, m.faces
    with open(p, "wb") as f:
        f.write(header.encode())
        f.write(verts.tobytes())
        f.write(faces.tobytes())


def _write_obj(m: Mesh, p: Path):
    with open(p, "w") as f:
        f.write("# voxray\n")
        np.savetxt(f, m.vertices, fmt="v %.6g %.6g %.6g")
        np.savetxt(f, m.normals, fmt="vn %.6g %.6g %.6g")
        idx = m.faces.astype(np.int64) + 1
        np.savetxt(f, np.repeat(idx, 2, axis=1), fmt="f %d//%d %d//%d %d//%d")


def _iso(iso) -> float:
    try:
        v = float(iso)
    except (TypeError, ValueError):
        raise TypeError(f"iso must be a number, got {iso!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"iso must be a finite number, got {iso!r}")
    return v


def marching_cubes(volume: Volume, iso: float, largest: bool = False, closed: bool = True) -> Mesh:
    """The iso-surface `iso` of the trilinear interpolant as an oriented mesh in world mm.

    ``closed=True`` (the default) caps surfaces where they leave the volume, on its boundary,
    so the mesh is watertight for any input (what 3D printing and simulation need);
    ``closed=False`` leaves them open there, as classic marching cubes does. ``largest=True``
    keeps only the biggest connected component."""
    if not isinstance(volume, Volume):
        volume = Volume(volume)
    v, f, n = _core.marching_cubes_volume(volume, _iso(iso), bool(closed))
    m = Mesh(v, f, n)
    return m.largest() if largest else m


def dividing_cubes(volume: Volume, iso: float, spacing: float | None = None) -> Mesh:
    """Dividing cubes: shaded surface points (a :class:`Mesh` without faces) about `spacing` mm
    apart (default: half the smallest voxel spacing)."""
    if not isinstance(volume, Volume):
        volume = Volume(volume)
    spacing = 0.5 * min(volume.spacing) if spacing is None else float(spacing)
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a positive number of mm, got {spacing}")
    v, f, n = _core.dividing_cubes_volume(volume, _iso(iso), spacing)
    return Mesh(v, f, n)


def render_mesh(
    mesh: Mesh,
    camera: Camera,
    size=(512, 512),
    color=(0.9, 0.85, 0.8),
    shading="lambert",
    light=None,
    material=None,
    background=(0.0, 0.0, 0.0),
    points=None,
    point_size=None,
    return_depth=False,
):
    """Renders a mesh (or point splats) with a z-buffer: float32 (h, w, 4) like
    :func:`voxray.render`, with the same camera conventions and depth."""
    rgba, depth = mesh.layer(camera, size, color, shading, light, material, points, point_size)
    bg = np.asarray(background, np.float32)
    rgba = rgba.copy()
    rgba[..., :3] += (1 - rgba[..., 3:4]) * bg
    return (rgba, depth) if return_depth else rgba


def iso_mesh_image(mesh: Mesh, settings) -> np.ndarray:
    """The iso-surface `mesh` drawn as `settings` (a :class:`voxray.RenderSettings` of mode
    iso) would draw it: its camera, size, first iso colour, shading, light, material and
    background. ``voxray render --mode mesh`` and the viewer's mesh mode both draw so."""
    colour = settings.iso_colors[0] if settings.iso_colors else (0.93, 0.78, 0.68)
    return render_mesh(
        mesh,
        settings.camera,
        size=settings.size,
        color=tuple(colour[:3]),
        shading=settings.shading or "lambert",
        light=settings.light,
        material=settings.material,
        background=settings.background,
    )
