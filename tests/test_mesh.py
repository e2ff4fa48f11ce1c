"""Marching cubes, dividing cubes, mesh export and the CPU rasteriser."""

import numpy as np
import pytest

import voxray
from voxray import Camera

from .conftest import shared


def _sdf_sphere(n=64, r=24.0):
    c = (n - 1) / 2
    z, y, x = np.meshgrid(*(np.arange(n, dtype=np.float32) - c,) * 3, indexing="ij")
    return voxray.Volume(r - np.sqrt(x * x + y * y + z * z)), r


def _edges_ok(m):
    """Every directed edge once, its reverse once: closed, manifold, consistently oriented."""
    e = np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]]).astype(
        np.int64
    )
    keys = e[:, 0] * (len(m.vertices) + 1) + e[:, 1]
    rev = e[:, 1] * (len(m.vertices) + 1) + e[:, 0]
    return len(np.unique(keys)) == len(keys) and np.isin(rev, keys).all()


def test_sphere_mesh_area_volume_and_topology():
    vol, r = _sdf_sphere()
    m = voxray.marching_cubes(vol, 0.0)
    assert (
        m.vertices.dtype == np.float32
        and m.faces.shape[1] == 3
        and m.normals.shape == m.vertices.shape
    )
    assert _edges_ok(m)
    v, e, f = len(m.vertices), len(m.faces) * 3 // 2, len(m.faces)
    assert v - e + f == 2
    assert abs(m.area() / (4 * np.pi * r * r) - 1) < 0.01
    assert abs(m.volume() / (4 / 3 * np.pi * r**3) - 1) < 0.01
    assert m.components()[1] == 1


def test_torus_phantom_mesh_has_genus_1():
    vol = voxray.datasets.phantom("torus", 64)
    tube = vol.metadata["tube"]
    # the phantom is a distance from the ring (dark inside): negate it so the tube is bright
    m = voxray.marching_cubes(voxray.Volume(-vol.array), -tube)
    assert _edges_ok(m)
    assert len(m.vertices) - len(m.faces) * 3 // 2 + len(m.faces) == 0
    big, small = vol.metadata["radius"], tube
    assert abs(m.area() / (4 * np.pi**2 * big * small) - 1) < 0.01
    assert abs(m.volume() / (2 * np.pi**2 * big * small**2) - 1) < 0.01
    # the distance field itself, left open at the box: the same surface, inward winding
    raw = voxray.marching_cubes(vol, tube, closed=False)
    assert len(raw.faces) == len(m.faces) and raw.volume() == pytest.approx(-m.volume(), rel=1e-5)


def test_world_coordinates_follow_the_geometry(rotated_volume):
    vol, r = _sdf_sphere(40, 12.0)
    moved = vol.with_geometry(
        spacing=(0.5, 1.0, 1.5), origin=(10, -5, 3), direction=rotated_volume.direction
    )
    m = voxray.marching_cubes(moved, 0.0)
    idx = moved.world_to_index(m.vertices)
    assert idx.min() >= -1e-3 and (idx.max(axis=0) <= np.array(moved.dims) - 1 + 1e-3).all()


def test_largest_component_and_small_pieces():
    a = np.full((20, 20, 40), -1.0, np.float32)
    a[8:12, 8:12, 5:9] = 1.0  # small cube
    a[4:16, 4:16, 20:34] = 1.0  # big box
    m = voxray.marching_cubes(voxray.Volume(a), 0.0)
    assert m.components()[1] == 2
    big = m.largest()
    assert big.components()[1] == 1 and big.volume() > 0.8 * m.volume()
    assert m.remove_small(len(big.faces)).components()[1] == 1


def test_exports_open_as_watertight(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    vol, _ = _sdf_sphere(32, 10.0)
    m = voxray.marching_cubes(vol, 0.0)
    for ext in ("stl", "ply", "obj"):
        p = m.save(tmp_path / f"s.{ext}")
        t = trimesh.load(p, force="mesh", process=True)
        assert t.is_watertight, ext
        assert abs(t.volume - m.volume()) < 1e-3 * m.volume(), ext
    ply = trimesh.load(tmp_path / "s.ply", process=False)
    assert len(ply.vertices) == len(m.vertices)
    with pytest.raises(ValueError, match="stl"):
        m.save(tmp_path / "s.xyz")


def test_dividing_cubes_points_on_the_sphere():
    vol, r = _sdf_sphere(32, 10.0)
    pts = voxray.dividing_cubes(vol, 0.0, spacing=0.25)
    assert len(pts.faces) == 0 and len(pts.vertices) > 1000
    c = (32 - 1) / 2
    d = np.linalg.norm(pts.vertices - c, axis=1)
    assert np.abs(d - r).max() < 0.25


def test_mesh_render_matches_the_iso_ray_caster():
    vol, r = _sdf_sphere(48, 18.0)
    cam = Camera.orbit(vol, 30, 20)
    col = (0.9, 0.8, 0.7)
    mesh_img, mesh_depth = voxray.render_mesh(
        voxray.marching_cubes(vol, 0.0), cam, size=(96, 96), color=col, return_depth=True
    )
    ray_img, ray_depth = voxray.render(
        vol, mode="iso", iso=0.0, iso_colors=[col], camera=cam, size=(96, 96), return_depth=True
    )
    mse = ((mesh_img[..., :3] - ray_img[..., :3]) ** 2).mean()
    assert 10 * np.log10(1 / mse) > 30  # PSNR, dB
    both = np.isfinite(mesh_depth) & np.isfinite(ray_depth)
    assert np.median(np.abs(mesh_depth[both] - ray_depth[both])) < 0.05
    pts = voxray.render_mesh(voxray.dividing_cubes(vol, 0.0), cam, size=(96, 96), color=col)
    assert (pts[..., 3] > 0).mean() > 0.8 * (ray_img[..., 3] > 0).mean()


def test_a_mesh_inside_a_translucent_volume():
    """A known scene: an opaque sphere mesh inside a translucent slab, viewed along z."""
    a = np.zeros((41, 9, 9), np.float32)  # a slab 40 mm deep along z
    slab = voxray.Volume(a)
    tf = voxray.TransferFunction(color=[(0, 0.0, 0.0, 1.0)], opacity=[(0, 0.05)])
    sphere, r = _sdf_sphere(20, 3.0)
    mesh = voxray.marching_cubes(sphere.with_geometry(origin=(4 - 9.5, 4 - 9.5, 20 - 9.5)), 0.0)
    cam = Camera.look_at((4, 4, 200), (4, 4, 20), projection="orthographic", parallel_scale=4.5)
    img, depth = voxray.render(
        slab,
        tf=tf,
        camera=cam,
        size=(9, 9),
        geometry=[(mesh, {"color": (1, 0, 0), "shading": "none"})],
        return_depth=True,
        early_termination=1.0,
    )
    front = 1 - 0.95 ** (40 - 20 - r)  # translucent slab in front of the sphere's near pole
    centre = img[4, 4]
    assert centre[0] == pytest.approx(1 - front, abs=0.02)  # red seen through the blue slab
    assert centre[2] == pytest.approx(front, abs=0.02)
    assert centre[3] == pytest.approx(1.0)
    corner = img[0, 0]  # no sphere: the slab alone, all 40 mm of it
    assert corner[2] == pytest.approx(1 - 0.95**40, abs=0.01) and corner[0] == 0


def test_cli_mesh_and_render_modes(tmp_path):
    from voxray.cli import main

    out = tmp_path / "skin.stl"
    assert main(["mesh", "phantom:ct:48", "--iso", "-400", "--out", str(out), "--largest"]) == 0
    assert out.stat().st_size > 84
    assert (
        main(
            [
                "render",
                "phantom:ct:48",
                "--mode",
                "mesh",
                "--iso",
                "-400",
                "--size",
                "64x64",
                "--out",
                str(tmp_path / "m.png"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "render",
                "phantom:ct:48",
                "--mode",
                "points",
                "--iso",
                "-400",
                "--size",
                "64x64",
                "--out",
                str(tmp_path / "p.png"),
            ]
        )
        == 0
    )


def test_ankle_skin_stl_is_watertight(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    vol = voxray.load(shared("vhp-female-ankle-ct"))
    m = voxray.marching_cubes(vol, -400.5, largest=True)
    p = m.save(tmp_path / "ankle_skin.stl")
    t = trimesh.load(p, force="mesh")
    assert t.is_watertight and t.volume > 0
