"""Upright anatomy by default: a patient's data, whatever its acquisition plane, renders as the
radiological anterior view (head up, the front toward the viewer, the patient's left on the
image's right); other data keep the neutral view."""

from __future__ import annotations

import numpy as np
import pytest

import voxray
from voxray import Camera

N, SP = 40, 2.5  # voxels per axis and spacing (mm): a 97.5 mm box centred on the origin


def _anatomy(p):
    """A head-and-shoulders phantom in LPS mm: a body, a head above it, a nose in front of the
    head and an ear on the patient's left. Values: body 100, head 200, nose and ear 400."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    v = np.where((x / 30) ** 2 + (y / 18) ** 2 + ((z + 15) / 25) ** 2 <= 1, 100.0, 0.0)
    v = np.where(x**2 + y**2 + (z - 22) ** 2 <= 14**2, 200.0, v)
    v = np.where(x**2 + (y + 15) ** 2 + (z - 22) ** 2 <= 5**2, 400.0, v)  # nose: anterior (−y)
    v = np.where((x - 14) ** 2 + y**2 + (z - 22) ** 2 <= 4**2, 400.0, v)  # ear: patient's left (+x)
    return v.astype(np.float32)


def _series(direction):
    """The phantom sampled on a grid whose index axes point along `direction`'s columns."""
    d = np.asarray(direction, dtype=float)
    k, j, i = np.meshgrid(np.arange(N), np.arange(N), np.arange(N), indexing="ij")
    ijk = np.stack([i, j, k], axis=-1) * SP
    origin = -d @ np.full(3, (N - 1) * SP / 2)
    world = origin + ijk @ d.T
    return voxray.Volume(_anatomy(world), (SP, SP, SP), origin, d, patient=True)


def _rot(axis, deg):
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array(
        [
            [c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
            [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s],
            [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)],
        ]
    )


SERIES = {
    "axial": np.eye(3),
    # coronal slices: rows run from superior to inferior, the stack from anterior to posterior
    "coronal": np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float),
    # sagittal: columns run anterior → posterior, rows superior → inferior, stack right → left
    "sagittal": np.array([[0, 0, 1], [1, 0, 0], [0, -1, 0]], float),
    "oblique": _rot((1, 2, 0.5), 35),
}


@pytest.mark.parametrize("plane", list(SERIES))
def test_default_render_is_the_anterior_view_head_up(plane, tmp_path):
    # written and read back as NRRD: the loader says the frame is the patient's
    path = tmp_path / f"{plane}.nrrd"
    voxray.save(_series(SERIES[plane]), path)
    vol = voxray.load(path)
    assert vol.patient
    size = (96, 96)
    img, depth = voxray.render(vol, mode="iso", iso=150.0, size=size, return_depth=True)
    hit = np.isfinite(depth)
    assert hit.sum() > 20
    cam = Camera.orbit(vol)
    o, d = cam.rays(size)
    p = o + np.where(hit, depth, 0)[..., None] * d  # the world point each pixel sees
    rows, cols = np.nonzero(hit)
    # the head (and its nose and ear) lies above the image's centre: head up
    assert rows.mean() < size[1] / 2 - 4, plane
    # the nearest point is the nose's: the front faces the viewer
    near = np.unravel_index(np.argmin(np.where(hit, depth, np.inf)), depth.shape)
    assert p[near][1] < -16, (plane, p[near])
    # the patient's left (+x, where the ear is) is on the image's right
    left, right = hit & (p[..., 0] > 5), hit & (p[..., 0] < -5)
    assert np.nonzero(left)[1].mean() > size[0] / 2 > np.nonzero(right)[1].mean(), plane
    assert p[hit][:, 0].max() > 15, plane  # (the ear is seen)


def test_named_views_and_the_neutral_default_for_other_data():
    vol = _series(np.eye(3))
    fwd = {
        "anterior": (0, 1, 0),
        "posterior": (0, -1, 0),
        "left": (-1, 0, 0),
        "right": (1, 0, 0),
        "superior": (0, 0, -1),
        "inferior": (0, 0, 1),
        "neutral": (0, 0, -1),
    }
    for name, want in fwd.items():
        c = Camera.orbit(vol, view=name)
        assert np.allclose(c.direction, want), name
    assert np.allclose(Camera.orbit(vol).direction, (0, 1, 0))
    assert np.allclose(Camera.orbit(vol).view_up, (0, 0, 1))
    plain = voxray.Volume(vol.array)  # no patient frame: VTK's view, down −z with +y up
    assert np.allclose(Camera.orbit(plain).direction, (0, 0, -1))
    assert np.allclose(Camera.orbit(plain).view_up, (0, 1, 0))
    # the orbit turns about the view's up: 90° of azimuth from the front is the patient's side
    assert np.allclose(np.abs(Camera.orbit(vol, azimuth=90).direction), (1, 0, 0), atol=1e-9)
    # render(view=...) and the CLI's --view NAME pick the same camera
    a = voxray.render(vol, mode="mip", view="left", size=(16, 16))
    b = voxray.render(vol, mode="mip", camera=Camera.orbit(vol, view="left"), size=(16, 16))
    assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="unknown view 'top'"):
        Camera.orbit(vol, view="top")


def test_cli_view_names_a_view(tmp_path):
    from PIL import Image

    from voxray.cli import main

    path = tmp_path / "axial.nrrd"
    voxray.save(_series(np.eye(3)), path)
    vol = voxray.load(path)
    for name in ("left", "anterior"):
        out = tmp_path / f"{name}.png"
        assert (
            main(
                [
                    "render",
                    str(path),
                    "--mode",
                    "mip",
                    "--size",
                    "20x16",
                    "--view",
                    name,
                    "-o",
                    str(out),
                ]
            )
            == 0
        )
        want = voxray.to_srgb8(voxray.render(vol, mode="mip", size=(20, 16), view=name))
        assert np.array_equal(np.asarray(Image.open(out).convert("RGB")), want)
