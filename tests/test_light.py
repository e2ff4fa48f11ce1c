"""Single scattering from Python and the command line: the lights, their checks, the light
volume against exact shadows, a far point light against a directional one, the environment seen
through, determinism across thread counts (the slab's closed form is a cargo test)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import voxray
from voxray import cli
from voxray.colormaps import srgb_to_linear
from voxray.slicing import apply_window

SS = "single-scattering"


def psnr(a, b):
    d = np.mean((a.astype(float) - b.astype(float)) ** 2)
    return float("inf") if d == 0 else 10 * np.log10(255.0**2 / d)


@pytest.fixture(scope="module")
def phantom():
    return voxray.datasets.phantom("ct", 64)


def test_lights_check_their_arguments():
    with pytest.raises(ValueError, match="non-zero"):
        voxray.DirectionalLight((0, 0, 0))
    with pytest.raises(ValueError, match="intensity"):
        voxray.DirectionalLight((0, 0, 1), intensity=-1)
    with pytest.raises(ValueError, match="space"):
        voxray.DirectionalLight((0, 0, 1), space="screen")
    with pytest.raises(ValueError, match="≥ 0"):
        voxray.PointLight((0, 0, 0), color=(1, -1, 0))
    with pytest.raises(ValueError, match="top_rgb, bottom_rgb"):
        voxray.EnvironmentLight("bright")
    with pytest.raises(ValueError, match="one EnvironmentLight"):
        voxray.RenderSettings(lights=[voxray.EnvironmentLight(), voxray.EnvironmentLight(0.5)])
    with pytest.raises(ValueError, match="lights must be a list"):
        voxray.RenderSettings(lights=["sun"])
    with pytest.raises(ValueError, match="phase"):
        voxray.RenderSettings(phase=1.0)


def test_what_single_scattering_cannot_use_is_refused(phantom):
    for kw, what in (
        (dict(shading="phong"), "shading must be none"),
        (dict(classification="pre"), "classification post"),
        (dict(classification="pre-integrated"), "classification post"),
        (dict(compositing="back-to-front"), "front to back"),
    ):
        with pytest.raises(ValueError, match=what):
            voxray.render(phantom, optical_model=SS, size=(8, 8), **kw)


def test_a_view_with_lights_round_trips_through_json(phantom, tmp_path):
    lights = [
        voxray.DirectionalLight((1, 0, 1), intensity=8, color=(1, 0.9, 0.8), space="camera"),
        voxray.PointLight((32, 32, 200), intensity=5e4),
        voxray.EnvironmentLight(((0.1, 0.1, 0.2), (0.02, 0.02, 0.02))),
    ]
    s = voxray.RenderSettings(
        optical_model=SS, lights=lights, phase=0.4, shadows="light-volume", size=(48, 40)
    )
    back = voxray.RenderSettings.from_json(s.to_json())
    assert back == s
    path = tmp_path / "view.json"
    s.to_json(path)
    out = tmp_path / "out.png"
    assert cli.main(["render", "phantom:ct:64", "--view", str(path), "-o", str(out)]) == 0
    want = voxray.to_srgb8(voxray.render(phantom, settings=s))
    from PIL import Image

    assert np.array_equal(np.asarray(Image.open(out)), want)


def test_the_command_line_takes_the_model_phase_and_shadows(tmp_path):
    out = tmp_path / "ss.png"
    args = ["render", "phantom:ct:48", "--size", "32x32", "-o", str(out)]
    args += ["--optical-model", SS, "--phase", "0.6", "--shadows", "light-volume"]
    assert cli.main(args) == 0 and out.exists()


def test_the_light_volume_agrees_with_exact_shadows(phantom):
    cam = voxray.Camera.orbit(phantom, azimuth=30, elevation=20)
    kw = dict(optical_model=SS, tf="ct-bone", camera=cam, size=(96, 96))
    exact = voxray.to_srgb8(voxray.render(phantom, **kw))
    fast = voxray.to_srgb8(voxray.render(phantom, shadows="light-volume", **kw))
    assert (exact > 20).mean() > 0.05  # (a lit picture, not a black one)
    assert psnr(fast, exact) >= 30, psnr(fast, exact)


def test_a_far_point_light_is_a_directional_light(phantom):
    # (intensity I at distance r gives irradiance I / r² along its direction)
    toward = np.array([0.3, -0.5, 0.8])
    toward = toward / np.linalg.norm(toward)
    centre = phantom.index_to_world((np.array(phantom.dims) - 1) / 2)
    r = 1e5
    kw = dict(optical_model=SS, tf="ct-bone", size=(48, 48), jitter=False)
    sun = voxray.render(phantom, lights=[voxray.DirectionalLight(tuple(toward), 4.0)], **kw)
    bulb = voxray.PointLight(tuple(centre + r * toward), intensity=4.0 * r * r)
    lamp = voxray.render(phantom, lights=[bulb], **kw)
    assert sun[..., :3].max() > 0.05
    assert np.abs(sun - lamp).max() < 2e-3 * max(1.0, sun.max())


def test_rays_that_leave_see_the_environment(phantom):
    env = voxray.EnvironmentLight(((0.8, 0.6, 0.4), (0.0, 0.2, 0.4)))
    clear = voxray.TransferFunction([(0, 1, 1, 1)], [(0, 0.0)])
    cam = voxray.Camera.look_at((32, 32, 500), (32, 32, 0), up=(0, 1, 0))  # (looking down −z)
    with pytest.warns(UserWarning, match="the image is empty"):  # (nothing scatters)
        img = voxray.render(
            phantom, optical_model=SS, tf=clear, lights=[env], camera=cam, size=(8, 8)
        )
    # looking straight down: the bottom's radiance, nearly
    assert np.allclose(img[4, 4, :3], (0.0, 0.2, 0.4), atol=0.02)
    assert img[..., 3].max() == 0


@pytest.mark.parametrize(
    "kw",
    [
        dict(optical_model="single-scattering", shadows="light-volume"),
        dict(optical_model="multiple-scattering", samples_per_pixel=4),
    ],
)
def test_the_same_seed_gives_the_same_image_on_one_or_two_threads(phantom, kw):
    kw = dict(kw, tf="ct-bone", size=(48, 48), seed=7)
    try:
        voxray.set_num_threads(1)
        one = voxray.render(phantom, **kw)
        voxray.set_num_threads(2)
        two = voxray.render(phantom, **kw)
    finally:
        voxray.set_num_threads(0)
    assert np.array_equal(one, two)
    if kw["optical_model"] == "multiple-scattering":  # (and another seed, other noise)
        assert not np.array_equal(one, voxray.render(phantom, **{**kw, "seed": 8}))


def test_the_default_picture_is_lit(phantom):
    img = voxray.render(phantom, optical_model=SS, size=(64, 64))
    assert voxray.to_srgb8(img).max() > 100
    d = voxray.RenderSettings(optical_model=SS).to_dict()
    assert d["lights"] is None and json.loads(json.dumps(d)) == d


def test_a_scattering_option_without_the_scattering_model_is_said(phantom, tmp_path):
    with pytest.warns(UserWarning, match="phase does nothing .* optical_model single-scattering"):
        voxray.render(phantom, phase=0.5, size=(8, 8))
    out = tmp_path / "x.png"
    assert cli.main(["render", "phantom:ct:32", "--shadows", "light-volume", "-o", str(out)]) == 2


MS = "multiple-scattering"


def test_white_furnace_from_python(phantom):
    # albedo 1 everywhere, a uniform environment of radiance 1: every pixel is 1
    white = voxray.TransferFunction([(-1000, 1, 1, 1)], [(-1000, 0.0), (1500, 0.8)])
    img = voxray.render(
        phantom,
        optical_model=MS,
        tf=white,
        lights=[voxray.EnvironmentLight(1.0)],
        samples_per_pixel=8,
        max_bounces=1 << 20,
        size=(24, 24),
    )
    assert img[..., 3].max() > 0.5  # (the medium was met)
    assert np.abs(img[..., :3] - 1.0).max() < 1e-4


def test_multiple_scattering_from_the_command_line(tmp_path):
    out = tmp_path / "ms.png"
    args = ["render", "phantom:ct:32", "--size", "24x24", "-o", str(out), "--optical-model", MS]
    args += ["--samples-per-pixel", "4", "--max-bounces", "8", "--majorants", "global"]
    assert cli.main(args) == 0 and out.exists()
    bad = ["render", "phantom:ct:32", "-o", str(tmp_path / "b.png"), "--optical-model", MS]
    assert cli.main([*bad, "--shadows", "light-volume"]) == 2  # (single scattering's option)


def test_multiple_scattering_accumulates_in_render_progressive(phantom):
    kw = dict(optical_model="multiple-scattering", size=(24, 20), samples_per_pixel=12)
    out = list(voxray.render_progressive(phantom, return_stats=True, **kw))
    assert [lvl for lvl, _ in out] == [4, 2, 1, 1, 1, 1, 1]  # (passes of 1, 1, 2, 4, 4 paths)
    whole, stats = voxray.render(phantom, return_stats=True, **kw)
    last, last_stats = out[-1][1]
    assert np.abs(last - whole).max() < 1e-6
    # (every pass's rays counted: a pixel is cast in a pass where one of its paths meets the box)
    assert stats["rays"] < last_stats["rays"] <= 5 * stats["rays"]
    # the error against the whole falls pass by pass (more paths shown each time)
    errs = [np.abs(img[0] - whole).mean() for lvl, img in out[2:-1]]
    assert errs == sorted(errs, reverse=True) and errs[0] > 0
    # the depth too: the nearest first event of all the passes' paths, as the whole's
    _, whole_depth = voxray.render(phantom, return_depth=True, **kw)
    *_, (_, (_, depth)) = voxray.render_progressive(phantom, return_depth=True, **kw)
    seen = np.isfinite(whole_depth)
    assert seen.any() and np.array_equal(depth, whole_depth)


def test_renders_of_consecutive_path_ranges_average_to_the_whole(phantom):
    kw = dict(optical_model="multiple-scattering", size=(16, 16))
    a = voxray.render(phantom, samples_per_pixel=6, **kw)
    b = voxray.render(phantom, samples_per_pixel=6, sample_offset=6, **kw)
    whole = voxray.render(phantom, samples_per_pixel=12, **kw)
    assert np.abs(whole - (a + b) / 2).max() < 1e-6 and not np.array_equal(a, b)
    with pytest.raises(ValueError, match="sample_offset"):
        voxray.render(phantom, sample_offset=-1, **kw)


def test_a_kept_light_volume_is_the_one_its_light_and_cuts_would_build():
    # (light volumes are kept with the classification, keyed by the light, filter and cuts: a
    # view that returns to a light, a filter or a cut gets the image of a fresh build)
    vol = voxray.datasets.phantom("ct", 40)  # (its own volume: nothing kept from other tests)
    lights = [[voxray.DirectionalLight(d, intensity=8)] for d in ((1, 0, 1), (0, 1, 1))]
    kw = dict(optical_model=SS, shadows="light-volume", tf="ct-bone", size=(32, 32))
    clip = dict(clip_planes=[((20.0, 20.0, 20.0), (1.0, 0.0, 0.0))])
    fresh = {}
    for name, extra in (("a", dict(lights=lights[0])), ("b", dict(lights=lights[1]))):
        fresh[name] = voxray.render(voxray.datasets.phantom("ct", 40), **kw, **extra)
    fresh["clip"] = voxray.render(voxray.datasets.phantom("ct", 40), lights=lights[0], **clip, **kw)
    fresh["nearest"] = voxray.render(
        voxray.datasets.phantom("ct", 40), lights=lights[0], interpolation="nearest", **kw
    )
    order = ["a", "b", "a", "clip", "a", "nearest", "a", "b"]
    for name in order:
        extra = dict(lights=lights[name == "b"])
        extra.update(clip if name == "clip" else {})
        extra.update(dict(interpolation="nearest") if name == "nearest" else {})
        assert np.array_equal(voxray.render(vol, **kw, **extra), fresh[name]), name
    assert not np.array_equal(fresh["a"], fresh["clip"])
    assert not np.array_equal(fresh["a"], fresh["nearest"])


def _ramp_z(n=24):
    """Values rising along z (v = z), so that the iso-surface 10.5 is the plane z = 10.5."""
    z = np.arange(n, dtype=np.float32)
    return voxray.Volume(np.broadcast_to(z[:, None, None], (n, 16, 16)).copy())


def _above(vol):
    c = np.asarray(vol.extent) / 2
    return voxray.Camera.look_at(
        (c[0], c[1], 200), (c[0], c[1], 0), (0, 1, 0), projection="orthographic", parallel_scale=4
    )


def test_iso_surfaces_are_lit_by_the_scattering_models():
    """The plane z = 10.5 under a light 60° from its normal: single scattering reflects
    (albedo/π)·E·cos 60° (Lambert); multiple scattering, whose paths leave the plane upward,
    the same; with albedo 1 under a uniform sky of radiance 1, exactly 1."""
    vol = _ramp_z()
    sun = voxray.DirectionalLight((np.sin(np.pi / 3), 0, np.cos(np.pi / 3)), intensity=2.0)
    kw = dict(mode="iso", iso=10.5, iso_colors=[(0.9, 0.6, 0.3)], camera=_above(vol), size=(8, 8))
    want = np.array([0.9, 0.6, 0.3]) * 2.0 * 0.5 / np.pi
    ss = voxray.render(vol, optical_model=SS, lights=[sun], **kw)
    np.testing.assert_allclose(ss[..., :3], np.broadcast_to(want, (8, 8, 3)), rtol=1e-4)
    assert (ss[..., 3] == 1).all()
    ms = voxray.render(
        vol, optical_model="multiple-scattering", lights=[sun], samples_per_pixel=4, **kw
    )
    np.testing.assert_allclose(ms, ss, atol=1e-5)
    sky = voxray.EnvironmentLight(1.0)
    kw["iso_colors"] = [(1, 1, 1)]
    furnace = voxray.render(vol, optical_model="multiple-scattering", lights=[sky], **kw)
    np.testing.assert_allclose(furnace, 1.0, atol=1e-5)
    # the default lights light a surface: a picture, not black
    img = voxray.render(vol, optical_model=SS, **{**kw, "camera": None})
    assert img[..., :3].max() > 0.2


def test_iso_surfaces_cast_shadows_on_each_other():
    """A slab of low values above the plane, between it and a light from straight above:
    the plane beneath is dark in single scattering, lit where the slab does not reach."""
    a = np.broadcast_to(np.arange(24, dtype=np.float32)[:, None, None], (24, 16, 16)).copy()
    a[15:19, :, :8] = 0.0  # (x < 8: the slab's surface hangs over the plane there)
    vol = voxray.Volume(a)
    up = voxray.DirectionalLight((0, 0, 1), intensity=3.0)
    cam = voxray.Camera.look_at(
        (7.5, 7.5, 13), (7.5, 7.5, 0), (0, 1, 0), projection="orthographic", parallel_scale=8
    )
    # (seen from between the slab and the plane, looking down: the plane fills the view)
    img = voxray.render(
        vol, mode="iso", iso=10.5, optical_model=SS, lights=[up], camera=cam, size=(16, 16)
    )
    left, right = img[:, :4, :3], img[:, -4:, :3]
    assert np.allclose(left, 0.0) and right.min() > 0.5, (left.max(), right.min())


def test_iso_surfaces_in_multiple_scattering_accumulate_progressively():
    vol = _ramp_z()
    kw = dict(mode="iso", iso=10.5, optical_model="multiple-scattering", size=(8, 8))
    kw["samples_per_pixel"] = 8
    *_, (level, last) = voxray.render_progressive(vol, levels=(1,), **kw)
    np.testing.assert_allclose(last, voxray.render(vol, **kw), atol=1e-6)


def test_embedded_iso_surfaces_are_opaque_inside_the_medium(phantom):
    """With embedded_iso an iso-surface stands inside the scattering medium: opaque where it
    is seen (the medium in front of it still scatters), refused without a scattering model,
    and an iso value without it is said to do nothing."""
    kw = dict(tf="ct-skin", iso=300, size=(32, 32))
    plain = voxray.render(phantom, optical_model=SS, **kw)
    emb = voxray.render(phantom, optical_model=SS, embedded_iso=True, **kw)
    surface = voxray.render(phantom, mode="iso", iso=300, size=(32, 32))[..., 3] > 0
    assert surface.any() and (emb[..., 3][surface] == 1.0).all()
    assert not np.allclose(emb, plain)
    # (the default light for lit surfaces: a white one facing it shows 0.9, not white)
    assert 0.2 < emb[..., :3].max() <= 1.0
    with pytest.raises(ValueError, match="lit by the scattering models"):
        voxray.render(phantom, embedded_iso=True, **kw)
    with pytest.raises(ValueError, match="embedded_iso needs iso"):
        voxray.render(phantom, optical_model=SS, embedded_iso=True, tf="ct-skin", size=(8, 8))
    with pytest.warns(UserWarning, match="iso does nothing in mode 'dvr'"):
        voxray.render(phantom, optical_model=SS, **kw)


def _quad(x, y, z):
    """A rectangle [x0, x1] × [y0, y1] at height z facing +z."""
    v = [(x[0], y[0], z), (x[1], y[0], z), (x[1], y[1], z), (x[0], y[1], z)]
    return voxray.Mesh(v, [(0, 1, 2), (0, 2, 3)], [(0, 0, 1)] * 4)


def test_meshes_in_the_scattering_models_follow_lambert_and_cast_shadows():
    """In clear space under a light 45° toward +x: a ground (z = −3, colour 0.5) reflects
    (0.5/π)·E·cos 45° in the open and nothing in the shadow (x −2…2) of a white square above
    it (x 6…10, z = 5), which reflects (1/π)·E·cos 45°; multiple scattering's direct light is
    the same, its bounces add light to the shadow (the lit ground lights the square's
    underside)."""
    vol = _ramp_z()
    clear = voxray.TransferFunction([(0, 1, 1, 1)], [(0, 0.0)])
    sun = voxray.DirectionalLight((1, 0, 1), intensity=3.0)
    ground = (_quad((-30, 60), (-30, 40), -3.0), {"color": (0.5, 0.5, 0.5)})
    square = (_quad((6, 10), (-30, 40), 5.0), {"color": (1, 1, 1)})
    wide = voxray.Camera.look_at(
        (8, 7.5, 200), (8, 7.5, 0), (0, 1, 0), projection="orthographic", parallel_scale=8
    )
    kw = dict(tf=clear, lights=[sun], camera=wide, size=(64, 16), geometry=[ground, square])
    ss = voxray.render(vol, optical_model=SS, **kw)
    x = np.arange(64) + 0.5 - 24  # (pixel centres, 1 mm apart)
    e = 3 * np.sqrt(0.5) / np.pi
    want = np.full(64, np.nan)
    want[(x > 6.5) & (x < 9.5)] = e
    want[(x > -1.5) & (x < 1.5)] = 0.0
    want[((x > 12) & (x < 35)) | ((x > -20) & (x < -4))] = 0.5 * e
    ok = np.isfinite(want)
    assert ok.sum() > 40
    for row in ss[..., 0]:
        np.testing.assert_allclose(row[ok], want[ok], atol=1e-5)
    assert (ss[..., 3] == 1).all()
    ms = dict(kw, optical_model="multiple-scattering")
    direct, depth = voxray.render(vol, max_bounces=0, samples_per_pixel=2, return_depth=True, **ms)
    np.testing.assert_allclose(direct, ss, atol=1e-5)
    # the depth, in both models: where the ray meets the ground (203 mm away) or the square (195)
    _, ss_depth = voxray.render(vol, optical_model=SS, return_depth=True, **kw)
    want = np.where((x > 6) & (x < 10), 195.0, 203.0)
    square_edge = (np.abs(x - 6) < 1) | (np.abs(x - 10) < 1)
    for d in (ss_depth, depth):
        np.testing.assert_allclose(
            d[:, ~square_edge], np.tile(want[~square_edge], (16, 1)), atol=1e-3
        )
    bounced = voxray.render(vol, samples_per_pixel=16, **ms)
    assert bounced[:, (x > -1.5) & (x < 1.5), 0].mean() > 0.01


def test_a_slice_plane_reflects_its_display_grey():
    """A slice z = 9.5 through a ramp along x, lit from straight above in clear space: each
    pixel reflects (g/π)·E, g the slice's display grey made linear, as the 2D slice shows it;
    beyond the volume's edge the plane is not there."""
    a = np.broadcast_to(np.arange(16, dtype=np.float32)[None, None, :] * 10, (24, 16, 16)).copy()
    vol = voxray.Volume(a)
    clear = voxray.TransferFunction([(0, 1, 1, 1)], [(0, 0.0)])
    plane = voxray.SlicePlane(vol, (0, 0, 9.5), (0, 0, 1), window=200, level=75)
    cam = voxray.Camera.look_at(
        (9.5, 7.5, 200), (9.5, 7.5, 0), (0, 1, 0), projection="orthographic", parallel_scale=8
    )
    up = voxray.DirectionalLight((0, 0, 1), intensity=2.0)
    img = voxray.render(
        vol,
        optical_model=SS,
        tf=clear,
        lights=[up],
        camera=cam,
        size=(32, 32),
        geometry=[plane],
        background=(0, 0, 0),
    )
    x = (np.arange(32) + 0.5) / 32 * 16 + 1.5  # (x 1.75 … 17.25)
    grey = apply_window(np.clip(x, 0, 15) * 10, vol, window=200, level=75)
    want = srgb_to_linear(grey) * 2.0 / np.pi
    inside = x < 14.5
    np.testing.assert_allclose(img[16, inside, 1], want[inside], atol=2e-3)
    assert (img[:, inside, 3] == 1).all() and (img[:, x > 15.5, 3] == 0).all()


def test_a_mesh_shadows_the_medium_and_what_cannot_be_lit_is_refused(phantom):
    """A plate between the phantom and the light darkens the medium beneath it (single
    scattering, exact shadows); seen from below, behind the medium, the plate shows its unlit
    side, opaque and black. What the scattering models cannot light is refused by name."""
    lo, hi = phantom.index_to_world([(0, 0, 0), np.asarray(phantom.dims) - 1])
    c = (lo + hi) / 2
    plate = _quad((lo[0] - 50, hi[0] + 50), (lo[1] - 50, hi[1] + 50), hi[2] + 5)
    up = voxray.DirectionalLight((0, 0, 1), intensity=3.0)
    cam = voxray.Camera.look_at(
        (c[0], c[1], c[2] - 400), c, (0, 1, 0), projection="orthographic", parallel_scale=32
    )
    kw = dict(optical_model=SS, lights=[up], camera=cam, size=(24, 24), tf="ct-skin")
    bare = voxray.render(phantom, **kw)
    shaded = voxray.render(phantom, geometry=[plate], **kw)
    # (the default lights light a mesh as they light an iso-surface: a picture, not white)
    mesh = voxray.marching_cubes(phantom, 300)
    lit = voxray.render(phantom, optical_model=SS, tf="ct-skin", size=(24, 24), geometry=[mesh])
    assert 0.2 < lit[..., :3].max() <= 1.0
    seen = bare[..., 3] > 0.2
    assert seen.sum() > 50 and bare[seen, :3].max() > 0.05
    assert (shaded[..., 3] == 1).all() and np.allclose(shaded[..., :3], 0.0, atol=1e-6)
    for geometry, kw2, what in (
        ([(mesh, {"shading": "phong"})], {}, "'shading' does not apply"),
        ([voxray.Mesh(mesh.vertices[:10])], {}, "point set"),
        ([voxray.SlicePlane(phantom, c, (0, 0, 1), opacity=0.5)], {}, "opacity must be 1"),
        ([mesh], dict(shadows="light-volume"), "shadows must be exact"),
        ([(mesh, {"color": (2, 0, 0)})], {}, r"colour \(its albedo\) must lie in \[0, 1\]"),
    ):
        with pytest.raises(ValueError, match=what):
            voxray.render(phantom, geometry=geometry, **{**kw, **kw2})
