"""Gradients, shading and iso-surfaces through the Python interface."""

import numpy as np
import pytest

import voxray
from voxray import Camera

from .conftest import shared


def _ramp(a, spacing, direction, origin=(3.0, -2.0, 5.0), dims=(9, 8, 7)):
    v0 = voxray.Volume(np.zeros(dims[::-1], np.float32), spacing, origin, direction)
    z, y, x = np.meshgrid(*(np.arange(n, dtype=float) for n in dims[::-1]), indexing="ij")
    world = v0.index_to_world(np.stack([x, y, z], axis=-1))
    return voxray.Volume((world @ np.asarray(a)).astype(np.float32), spacing, origin, direction)


@pytest.mark.parametrize("scheme", ["central", "forward", "backward", "sobel"])
def test_gradient_of_a_linear_ramp_is_exact(scheme, rotated_volume):
    a = (0.8, -1.2, 2.5)
    vol = _ramp(a, (0.6, 1.3, 2.2), rotated_volume.direction)
    g = voxray.gradient(vol, scheme)
    assert g.shape == (3, 7, 8, 9) and g.dtype == np.float32
    interior = g[:, 1:-1, 1:-1, 1:-1].reshape(3, -1)
    assert np.allclose(interior, np.asarray(a)[:, None], atol=2e-3)


def test_gradient_unknown_scheme():
    with pytest.raises(ValueError, match="gradient scheme"):
        voxray.gradient(voxray.datasets.phantom("sphere", 8), "magic")


def test_iso_sphere_depth_and_lambert_cosine():
    vol = voxray.datasets.phantom("sphere", 65)  # centre 32, 1 mm
    r = 22.0
    c = np.array([32.0, 32.0, 32.0])
    cam = Camera.look_at(c + (0, 0, 100), c, (0, 1, 0), projection="orthographic", parallel_scale=r)
    n = 64
    img, depth = voxray.render(
        vol,
        mode="iso",
        iso=r,
        iso_colors=[(1, 1, 1)],
        camera=cam,
        size=(n, n),
        shading="lambert",
        return_depth=True,
    )
    px = (np.arange(n) + 0.5) / n * 2 * r - r
    x, y = np.meshgrid(px, -px)
    r2 = x * x + y * y
    inside = r2 < (0.95 * r) ** 2
    want_depth = 100 - np.sqrt(np.maximum(r * r - r2, 0))
    assert np.abs(depth[inside] - want_depth[inside]).max() < 0.1
    assert np.abs(img[..., 0][inside] - np.sqrt(1 - r2[inside] / r**2)).max() < 0.01
    assert np.isinf(depth[r2 > (1.02 * r) ** 2]).all()


def test_iso_shading_is_two_sided():
    """The same surface from a field and its negation (inside bright or dark) looks the same."""
    vol = voxray.datasets.phantom("sphere", 33)
    neg = voxray.Volume(-vol.array)
    kw = dict(mode="iso", size=(24, 24), shading="lambert", iso_colors=[(1, 1, 1)])
    a = voxray.render(vol, iso=10.0, **kw)
    b = voxray.render(neg, iso=-10.0, **kw)
    assert np.abs(a - b).max() < 1e-3


def test_multiple_iso_surfaces_with_opacity():
    vol = voxray.datasets.phantom("sphere", 41)
    img = voxray.render(
        vol,
        mode="iso",
        iso=[16.0, 8.0],
        iso_colors=[(1, 0, 0, 0.4), (0, 0, 1, 1.0)],
        size=(32, 32),
        shading="none",
    )
    centre = img[16, 16]
    assert centre[3] == pytest.approx(1.0)
    assert centre[0] == pytest.approx(0.4, abs=1e-3) and centre[2] == pytest.approx(0.6, abs=1e-3)


def test_dvr_shading_options_change_the_image():
    vol = voxray.datasets.phantom("ct", 48)
    base = dict(tf="ct-bone", size=(32, 32))
    flat = voxray.render(vol, **base)
    lam = voxray.render(vol, shading="lambert", **base)
    phong = voxray.render(vol, shading="phong", material={"specular": 0.8}, **base)
    side = voxray.render(vol, shading="lambert", light=("camera", (1, 0, 0.2)), **base)
    world = voxray.render(vol, shading="lambert", light=("world", (0, 0, 1)), **base)
    for img in (lam, phong, side, world):
        assert np.abs(img - flat).max() > 0.05
    assert np.allclose(flat[..., 3], lam[..., 3])  # shading changes colour, not opacity
    with pytest.raises(ValueError, match="light"):
        voxray.render(vol, shading="lambert", light=("moon", (1, 0, 0)), **base)
    with pytest.raises(ValueError, match="material"):
        voxray.render(vol, shading="phong", material={"shiny": 3}, **base)


def test_iso_bad_input():
    vol = voxray.datasets.phantom("sphere", 16)
    with pytest.raises(ValueError, match="iso="):
        voxray.render(vol, mode="iso", size=(8, 8))
    with pytest.raises(ValueError, match="trilinear"):
        voxray.render(vol, mode="iso", iso=5, interpolation="catmull-rom", size=(8, 8))
    with pytest.raises(ValueError, match="iso_colors"):
        voxray.render(vol, mode="iso", iso=[5, 6], iso_colors=[(1, 1, 1)], size=(8, 8))


def test_demo_writes_the_exercise(tmp_path):
    from voxray.cli import main

    assert main(["demo", "--out", str(tmp_path), "--size", "96x96"]) == 0
    for name in ("a_skin_iso.png", "b_dvr_bone_skin.png", "c_mip.png", "index.html"):
        assert (tmp_path / name).stat().st_size > 500
    page = (tmp_path / "index.html").read_text()
    assert "Lambert" in page and "two transfer functions" in page


def test_ankle_skin_surface_and_bone_inside_skin():
    vol = voxray.load(shared("vhp-female-ankle-ct"))
    cam = Camera.orbit(vol, azimuth=20, elevation=-60, zoom=2.0)
    skin = voxray.render(vol, mode="iso", iso=-400, camera=cam, size=(96, 96))
    covered = (skin[..., 3] > 0.5).mean()
    assert 0.2 < covered < 0.8, covered  # the feet fill part of the view
    dvr = voxray.render(vol, tf="ct-bone-skin", shading="phong", camera=cam, size=(96, 96))
    bone = voxray.render(vol, tf="ct-bone", camera=cam, size=(96, 96))
    bone_px = bone[..., 3] > 0.5
    # where bone is, the bone+skin render is brighter than skin alone around it
    assert bone_px.mean() > 0.03
    assert (
        dvr[..., :3].sum(axis=2)[bone_px].mean()
        > dvr[..., :3].sum(axis=2)[~bone_px & (dvr[..., 3] > 0.05)].mean()
    )


def test_gradient_cache_gives_nearly_the_same_picture():
    vol = voxray.datasets.phantom("ct", 48)
    kw = dict(tf="ct-bone", shading="phong", size=(32, 32))
    a = voxray.render(vol, **kw)
    b = voxray.render(vol, gradient_cache=True, **kw)
    assert not np.array_equal(a, b)
    assert np.abs(a - b).mean() < 0.01
