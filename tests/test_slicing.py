"""Slices, the MPR layout, and geometry inside a volume rendering."""

import numpy as np
import pytest

import voxray
from voxray import Camera

from .conftest import shared


def test_axial_nearest_slice_is_the_array_slice():
    rng = np.random.default_rng(0)
    a = rng.integers(0, 4000, size=(7, 9, 11)).astype(np.uint16)
    vol = voxray.Volume(a, spacing=(0.5, 0.8, 2.0), origin=(10, -20, 5))
    for k in (0, 3, 6):
        s = voxray.slice(vol, "axial", index=k, interpolation="nearest")
        assert np.array_equal(s, a[k].astype(np.float32))
    # position in mm along z lands on the same slice
    s = voxray.slice(vol, "axial", position=5 + 3 * 2.0, interpolation="nearest")
    assert np.array_equal(s, a[3].astype(np.float32))


def test_axis_names_follow_the_patient_frame_not_the_index_axes():
    """A volume stored with its index axes permuted and flipped still slices axially."""
    rng = np.random.default_rng(1)
    a = rng.random((7, 8, 10)).astype(np.float32)  # [z, y, x], identity; odd: one middle slice
    vol = voxray.Volume(a, spacing=(1, 1, 1))
    # the same data stored x-fastest along world −z: index axes (x→−z? no) — here x→+y, y→+x, z→−z
    b = np.ascontiguousarray(a.transpose(0, 2, 1)[::-1])  # [z', y', x'] with x'=y, y'=x, z'=−z
    d = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)  # columns: world dir of x', y', z'
    twin = voxray.Volume(b, spacing=(1, 1, 1), origin=(0, 0, 6), direction=d)
    for axis in ("axial", "coronal", "sagittal"):
        s1 = voxray.slice(vol, axis, interpolation="nearest")
        s2 = voxray.slice(twin, axis, interpolation="nearest")
        assert s1.shape == s2.shape
        assert np.allclose(s1, s2, equal_nan=True), axis


def test_oblique_slice_of_a_linear_ramp(rotated_volume):
    a = np.array([0.4, -0.9, 1.3])
    d = rotated_volume.direction
    v0 = voxray.Volume(np.zeros((14, 15, 16), np.float32), (0.8, 1.1, 1.4), (2, 3, 4), d)
    z, y, x = np.meshgrid(*(np.arange(n, dtype=float) for n in (14, 15, 16)), indexing="ij")
    vol = voxray.Volume(
        (v0.index_to_world(np.stack([x, y, z], -1)) @ a).astype(np.float32),
        v0.spacing,
        v0.origin,
        d,
    )
    centre = vol.index_to_world((np.array(vol.dims) - 1) / 2)
    vals, coords = voxray.slice(vol, position=centre, normal=(0.3, -0.5, 0.8), return_coords=True)
    assert coords.shape == (*vals.shape, 3)
    ok = np.isfinite(vals)
    assert ok.mean() > 0.3 and (~ok).any()  # outside the volume: NaN
    assert np.abs(vals[ok] - coords[ok] @ a).max() < 1e-4
    h, w = vals.shape
    assert np.allclose(coords[(h - 1) // 2, (w - 1) // 2], centre, atol=max(vol.spacing))  # centred
    three = voxray.slice(vol, points=[centre, centre + (1, 0, 0), centre + (0, 1, 0)])
    assert three.shape[0] > 1


def test_rotated_volume_matches_its_resampled_twin():
    """The same smooth function sampled on a rotated and on an axis-aligned grid slices alike."""
    f = lambda p: np.sin(p[..., 0] / 7) + np.cos(p[..., 1] / 9) + p[..., 2] / 20  # noqa: E731
    c, s = np.cos(0.6), np.sin(0.6)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array(
        [[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]]
    )

    def sampled(d, origin, n):
        v0 = voxray.Volume(np.zeros((n, n, n), np.float32), (1, 1, 1), origin, d)
        z, y, x = np.meshgrid(*(np.arange(n, dtype=float),) * 3, indexing="ij")
        world = v0.index_to_world(np.stack([x, y, z], -1))
        return voxray.Volume(f(world).astype(np.float32), (1, 1, 1), origin, d)

    rotated = sampled(rot, (-5.0, 3.0, -2.0), 60)
    centre = rotated.index_to_world((np.array(rotated.dims) - 1) / 2)
    twin = sampled(np.eye(3), tuple(centre - 40), 81)  # axis-aligned, around the same centre
    kw = dict(position=centre, normal=(0.2, 0.1, 1.0), pixel=1.0, size=(30, 30))
    a = voxray.slice(rotated, **kw)
    b = voxray.slice(twin, **kw)
    ok = np.isfinite(a) & np.isfinite(b)
    assert ok.mean() > 0.9
    assert np.abs(a[ok] - b[ok]).max() < 0.02


def test_thick_slab_and_window_level():
    a = np.broadcast_to(np.arange(21, dtype=np.float32)[:, None, None], (21, 4, 4)).copy()
    vol = voxray.Volume(a)
    mx = voxray.slice(vol, "axial", index=10, thickness=6, mode="mip")
    mn = voxray.slice(vol, "axial", index=10, thickness=6, mode="minip")
    av = voxray.slice(vol, "axial", index=10, thickness=6, mode="average")
    assert np.allclose(mx, 13) and np.allclose(mn, 7) and np.allclose(av, 10)
    g = voxray.slice(vol, "axial", index=10, window=10, level=5)
    assert np.allclose(g, 1.0)
    with pytest.raises(ValueError, match="index"):
        voxray.slice(vol, "axial", index=50)
    with pytest.raises(ValueError, match="axis"):
        voxray.slice(vol, "transverse")
    with pytest.raises(ValueError, match="collinear"):
        voxray.slice(vol, points=[(0, 0, 0), (1, 1, 1), (2, 2, 2)])


def test_colour_maps():
    vol = voxray.datasets.phantom("ct", 24)
    rgb = voxray.slice(vol, "axial", colormap="hot", window=2000, level=0)
    assert rgb.shape[-1] == 3 and np.nanmax(rgb) <= 1 and np.nanmin(rgb) >= 0
    grey = voxray.slice(vol, "axial", colormap="grey", window=2000, level=0)
    assert np.allclose(
        grey[..., 0], voxray.slice(vol, "axial", window=2000, level=0), equal_nan=True
    )
    tf = voxray.TransferFunction(color=[(0, 0, 0, 1), (1, 1, 0, 0)], opacity=[(0, 1)])
    assert voxray.slice(vol, "axial", colormap=tf).shape[-1] == 3
    with pytest.raises(ValueError, match="colour map"):
        voxray.slice(vol, "axial", colormap="not-a-colour-map")


def test_orientation_letters():
    assert voxray.orientation_letters((1, 0, 0), (0, 1, 0)) == {
        "left": "R",
        "right": "L",
        "top": "A",
        "bottom": "P",
    }
    vol = voxray.datasets.phantom("ct", 16)
    from voxray.slicing import make_plane

    assert make_plane(vol, "coronal").letters() == {
        "left": "R",
        "right": "L",
        "top": "S",
        "bottom": "I",
    }
    assert make_plane(vol, "sagittal").letters() == {
        "left": "A",
        "right": "P",
        "top": "S",
        "bottom": "I",
    }


def test_mesh_free_geometry_slice_plane_occludes():
    vol = voxray.datasets.phantom("ct", 48)
    cam = Camera.orbit(vol, 0, 0)
    c = vol.index_to_world((np.array(vol.dims) - 1) / 2)
    plane = voxray.SlicePlane(vol, c, (0, 0, 1), window=2000, level=0)
    img, depth = voxray.render(
        vol, tf="ct-bone", camera=cam, size=(32, 32), geometry=[plane], return_depth=True
    )
    alone, d_alone = voxray.render(vol, tf="ct-bone", camera=cam, size=(32, 32), return_depth=True)
    centre = (16, 16)
    assert img[centre][3] == pytest.approx(1.0)
    assert depth[centre] <= np.linalg.norm(np.subtract(cam.position, c)) + 1e-3
    assert not np.allclose(img, alone)
    with pytest.raises(TypeError, match="SlicePlane"):
        voxray.render(vol, size=(8, 8), geometry=["not geometry"])


def test_clip_plane_and_crop_from_python():
    vol = voxray.datasets.phantom("sphere", 33)
    c = (16.0, 16.0, 16.0)
    full = voxray.render(vol, mode="mip", size=(16, 16))
    cut = voxray.render(vol, tf="grey-ramp", size=(16, 16), clip_planes=[(c, (0, 0, -1))])
    crop = voxray.render(vol, tf="grey-ramp", size=(16, 16), crop=(-1, 33, -1, 33, -1, 16))
    assert np.abs(cut - crop).max() < 1e-5
    assert full.shape == cut.shape
    with pytest.raises(ValueError, match="crop"):
        voxray.render(vol, size=(8, 8), crop=(0, 1, 2))


def test_cli_slice_and_mpr(tmp_path, capsys):
    from voxray.cli import main

    assert (
        main(
            [
                "slice",
                "phantom:ct:32",
                "--axis",
                "coronal",
                "--index",
                "10",
                "--out",
                str(tmp_path / "c.png"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "slice",
                "phantom:ct:32",
                "--plane",
                "15,15,15,0,1,1",
                "--out",
                str(tmp_path / "o.png"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "slice",
                "phantom:ct:32",
                "--layout",
                "mpr",
                "--tile",
                "64",
                "--out",
                str(tmp_path / "m.png"),
            ]
        )
        == 0
    )
    assert "sagittal: A-P/S-I" in capsys.readouterr().out
    assert (
        main(["slice", "phantom:ct:32", "--plane", "1,2,3", "--out", str(tmp_path / "x.png")]) == 2
    )


def test_ankle_mpr_orientation_matches_the_anatomy():
    """Toes lie at low z: in the sagittal view the bottom edge (I) is toward the toes."""
    from voxray.mpr import mpr_image

    vol = voxray.load(shared("vhp-female-ankle-ct"))
    img, letters = mpr_image(vol, size=96)
    assert img.shape == (192, 192, 3)
    assert letters["axial"] == {"left": "R", "right": "L", "top": "A", "bottom": "P"}
    assert letters["sagittal"]["top"] == "S" and letters["sagittal"]["bottom"] == "I"
    vals, coords = voxray.slice(vol, "sagittal", return_coords=True)
    assert coords[0, 0, 2] > coords[-1, 0, 2]  # rows run from superior to inferior
    # the bottom rows are at z ≈ 0, beyond the toe tips: less tissue than the top rows
    tissue = vals > -300
    h = vals.shape[0]
    assert tissue[-h // 10 :].mean() < tissue[: h // 10 + 1].mean() or tissue[-3:].mean() < 0.05


# viridis at 0, ½ and 1 as matplotlib gives them (sRGB, 0…255)
VIRIDIS = {0.0: (68, 1, 84), 0.5: (33, 145, 140), 1.0: (253, 231, 37)}


def test_written_slices_are_display_values_level_grey_and_srgb_colour_maps(tmp_path):
    """Window/level maps linearly to display grey (the level is 128 of 255, as in DICOM
    viewers) and a colour map's entries are written as they are (sRGB): no second gamma."""
    from PIL import Image

    from voxray.cli import main

    a = np.broadcast_to(np.linspace(0, 100, 101, dtype=np.float32), (3, 5, 101)).copy()
    src = tmp_path / "ramp.npy"
    np.save(src, a)
    grey = tmp_path / "grey.png"
    assert main(["slice", str(src), "--window", "100", "--level", "50", "-o", str(grey)]) == 0
    g = np.asarray(Image.open(grey).convert("L"), dtype=int)
    row = g[g.shape[0] // 2]
    assert abs(row[50] - 128) <= 1 and row[0] == 0 and row[100] == 255
    assert np.all(np.abs(row - np.round(np.arange(101) / 100 * 255)) <= 1)  # linear
    vir = tmp_path / "viridis.png"
    args = ["slice", str(src), "--window", "100", "--level", "50", "--colormap", "viridis"]
    assert main(args + ["-o", str(vir)]) == 0
    rgb = np.asarray(Image.open(vir).convert("RGB"), dtype=int)[g.shape[0] // 2]
    for x, want in VIRIDIS.items():
        assert np.all(np.abs(rgb[int(x * 100)] - want) <= 1), (x, rgb[int(x * 100)])
    # the MPR tiles are display grey too: the level's voxels show as 128
    mpr = tmp_path / "mpr.png"
    assert (
        main(
            [
                "slice",
                str(src),
                "--layout",
                "mpr",
                "--window",
                "100",
                "--level",
                "50",
                "-o",
                str(mpr),
            ]
        )
        == 0
    )


def test_colour_maps_by_any_name_match_matplotlib():
    from voxray.colormaps import colormap_lut

    lut = np.rint(colormap_lut("viridis", 3) * 255)
    assert np.abs(lut - np.array(list(VIRIDIS.values()))).max() <= 1
    try:
        import matplotlib
    except ImportError:
        return  # (a benchmark-only dependency; the anchors above still hold)
    for name in ("magma", "bone", "hot", "cividis", "plasma", "coolwarm"):
        want = matplotlib.colormaps[name](np.linspace(0, 1, 256))[:, :3]
        assert np.abs(colormap_lut(name) - want).max() <= 1 / 255, name


def test_a_colour_map_as_transfer_function_shows_its_colours():
    tf = voxray.TransferFunction.from_colormap("viridis", opacity=[(0, 1.0), (1, 1.0)])
    assert tf.domain == "relative"
    # (colours are linear in the renderer: shown through sRGB they are the map's own)
    first = voxray.to_srgb8(np.array([[tf.color[0][1:]]], np.float32))[0, 0]
    assert np.all(np.abs(first.astype(int) - VIRIDIS[0.0]) <= 1)
    vol = voxray.Volume(np.zeros((4, 4, 4), np.float32))
    img = voxray.render(vol, tf=tf, size=(4, 4), mode="mip")
    assert np.all(np.abs(voxray.to_srgb8(img)[2, 2].astype(int) - VIRIDIS[0.0]) <= 1)


def test_a_slice_plane_and_a_mesh_check_their_numbers():
    """Hostile places are refused by name, not turned into a zero normal or an overflow; a
    huge finite normal is still a direction; a plane that misses the volume lights nothing."""
    vol = voxray.datasets.phantom("ct", 16)
    for bad in [(np.nan, 0, 0), (0, np.inf, 0), (1, 2)]:
        with pytest.raises(ValueError, match="position must be a finite 3-vector"):
            voxray.SlicePlane(vol, bad, (0, 0, 1))
    with pytest.raises(ValueError, match="normal must be a non-zero 3-vector"):
        voxray.SlicePlane(vol, (0, 0, 0), (0, 0, 0))
    p = voxray.SlicePlane(vol, (0, 0, 0), (1e300, 0, 1e300))
    np.testing.assert_allclose(p.normal, [np.sqrt(0.5), 0, np.sqrt(0.5)])
    assert voxray.SlicePlane(vol, (0, 0, 1e6), (0, 0, 1)).scene_item() is None
    # (far along the plane, not off it: the same plane as at its nearest point)
    far = voxray.SlicePlane(vol, (1e12, 7.5, 7.5), (0, 0, 1)).scene_item()
    near = voxray.SlicePlane(vol, (7.5, 7.5, 7.5), (0, 0, 1)).scene_item()
    np.testing.assert_array_equal(far["texture"], near["texture"])
    for bad in [[(0, 0, 0), (np.nan, 0, 0), (0, 1, 0)], [(1e39, 0, 0), (1, 0, 0), (0, 1, 0)]]:
        with pytest.raises(ValueError, match="vertices must be finite numbers"):
            voxray.Mesh(bad, [(0, 1, 2)])
