"""voxray.render through Python: closed-form answers, determinism, the interface, bad input."""

import json

import numpy as np
import pytest

import voxray
from voxray import Camera, TransferFunction

from .conftest import shared


def _slab(spacing=(1, 1, 1), dims=(9, 9, 9), value=1.0):
    nx, ny, nz = dims
    return voxray.Volume(np.full((nz, ny, nx), value, np.float32), spacing=spacing)


def _axis_camera(vol, axis):
    lo = np.zeros(3)
    hi = np.asarray(vol.extent)
    c = (lo + hi) / 2
    pos = c.copy()
    pos[axis] += 500
    up = (0, 0, 1) if axis == 1 else (0, 1, 0)
    return Camera.look_at(pos, c, up, projection="orthographic", parallel_scale=0.5)


def _flat(rgb, alpha):
    return TransferFunction(color=[(0, *rgb)], opacity=[(0, alpha)])


@pytest.mark.parametrize("step_voxels", [0.1, 0.5, 1.0, 0.37, 1.7])
def test_constant_slab_closed_form(step_voxels):
    vol = _slab()
    c, alpha = (0.9, 0.4, 0.2), 0.08
    img = voxray.render(
        vol,
        tf=_flat(c, alpha),
        camera=_axis_camera(vol, 2),
        size=(4, 4),
        step=step_voxels,
        early_termination=1.0,
    )
    want = 1 - (1 - alpha) ** 8.0  # L = 8 mm, Δs₀ = 1 mm
    assert img.shape == (4, 4, 4) and img.dtype == np.float32
    assert np.allclose(img[..., 3], want, atol=1e-3)
    assert np.allclose(img[..., :3], np.multiply(c, want), atol=1e-3)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_anisotropic_slab_along_each_axis(axis):
    vol = _slab(spacing=(1, 1, 3), dims=(6, 7, 5))
    length = [5.0, 6.0, 12.0][axis]
    for step in (0.37, 1.7):
        img = voxray.render(
            vol,
            tf=_flat((1, 1, 1), 0.1),
            camera=_axis_camera(vol, axis),
            size=(3, 3),
            step=step,
            early_termination=1.0,
        )
        assert abs(img[1, 1, 3] - (1 - 0.9**length)) < 1e-3


def test_optical_models_and_background():
    vol = _slab(dims=(5, 5, 11))
    cam = _axis_camera(vol, 2)
    tf = _flat((0.2, 0.4, 0.8), 0.2)
    kappa = -np.log(0.8)
    a = voxray.render(
        vol,
        tf=tf,
        camera=cam,
        size=(2, 2),
        optical_model="absorption",
        background=(1, 1, 1),
        early_termination=1.0,
    )
    assert np.allclose(a[..., 3], 1 - np.exp(-kappa * 10), atol=1e-4)
    assert np.allclose(a[..., :3], np.exp(-kappa * 10), atol=1e-4)  # the dimmed white background
    e = voxray.render(vol, tf=tf, camera=cam, size=(2, 2), optical_model="emission")
    assert np.allclose(e[..., 3], 0)
    assert np.allclose(e[0, 0, :3], np.multiply((0.2, 0.4, 0.8), kappa * 10), rtol=1e-3)
    assert e.max() > 1  # not clamped


def test_step_size_does_not_change_the_image():
    vol = voxray.datasets.phantom("ct", 48)
    cam = Camera.orbit(vol, azimuth=20, elevation=10)
    fine = voxray.render(vol, tf="ct-bone", camera=cam, size=(48, 48), step=0.1, jitter=False)
    coarse = voxray.render(vol, tf="ct-bone", camera=cam, size=(48, 48), step=0.5)
    assert fine[..., 3].max() > 0.5
    assert np.abs(fine - coarse).mean() < 0.01


def test_front_to_back_equals_back_to_front():
    vol = voxray.datasets.phantom("ct", 40)
    kw = dict(
        tf="ct-bone-skin", camera=Camera.orbit(vol, 40, 30), size=(40, 40), early_termination=1.0
    )
    f2b = voxray.render(vol, **kw)
    b2f = voxray.render(vol, compositing="back-to-front", **kw)
    assert np.abs(f2b - b2f).max() < 1e-4


def test_mip_equals_numpy_max():
    rng = np.random.default_rng(3)
    a = rng.integers(0, 1000, size=(9, 5, 7)).astype(np.uint16)  # nz=9, ny=5, nx=7
    vol = voxray.Volume(a)
    c = np.asarray(vol.extent) / 2
    cam = Camera.look_at(
        (c[0], c[1], 100), c, (0, 1, 0), projection="orthographic", parallel_scale=2.5
    )
    for mode, f in (("mip", np.max), ("minip", np.min)):
        img = voxray.render(
            vol, mode=mode, camera=cam, size=(7, 5), interpolation="nearest", window=1000, level=500
        )
        want = f(a, axis=0)[::-1].astype(np.float32) / np.float32(1000)  # rows go down, +y up
        assert np.array_equal(img[..., 0], want)
        assert np.all(img[..., 3] == 1)


def test_average_projection_and_window_level():
    a = np.broadcast_to(np.arange(11, dtype=np.float32)[:, None, None], (11, 3, 3)).copy()
    vol = voxray.Volume(a)
    img = voxray.render(
        vol, mode="average", camera=_axis_camera(vol, 2), size=(2, 2), window=10, level=5
    )
    assert np.allclose(img[..., 0], 0.5, atol=1e-4)
    img = voxray.render(
        vol, mode="mip", camera=_axis_camera(vol, 2), size=(2, 2), window=4, level=8
    )
    assert np.allclose(img[..., 0], 1.0)  # the maximum, 10, sits where the rays leave the box
    img = voxray.render(
        vol, mode="minip", camera=_axis_camera(vol, 2), size=(2, 2), window=4, level=2
    )
    assert np.allclose(img[..., 0], 0.0)


def test_render_stats_count_the_samples_and_change_nothing():
    vol = voxray.datasets.phantom("ct", 40)
    kw = dict(tf="ct-bone-skin", camera=Camera.orbit(vol, 10, 20), size=(33, 29))
    img = voxray.render(vol, **kw)
    again, stats = voxray.render(vol, return_stats=True, **kw)
    assert np.array_equal(img, again)
    # skipping and early termination take far fewer samples than the rays hold
    every = voxray.render(
        vol, return_stats=True, empty_space_skipping=False, early_termination=1.0, **kw
    )[1]
    assert 0 < stats["samples"] < every["samples"] / 2
    # rays: without skipping, every pixel whose ray meets the box; with it, only those in the
    # footprint of what the transfer function shows (never more)
    assert 0 < stats["rays"] <= every["rays"] <= 33 * 29
    rgba, depth, s = voxray.render(vol, mode="mip", return_depth=True, return_stats=True, **kw)
    assert rgba.shape == (29, 33, 4) and depth.shape == (29, 33) and s["samples"] > 0
    # (a projection has no footprint: every ray through the box is cast, as without skipping)
    assert s["rays"] == every["rays"]
    iso = voxray.render(vol, mode="iso", iso=-400, return_stats=True, **kw)[1]
    assert iso["samples"] is None  # found by exact cell traversal, not by samples
    assert 0 < iso["rays"] <= every["rays"]


def test_a_volume_of_one_value_projects_mid_grey():
    # (it drew NaN when the default window rounded to zero)
    img = voxray.render(np.full((6, 5, 4), 7, np.float32), mode="mip", size=(8, 8))
    assert np.all(img[img[..., 3] > 0][:, :3] == 0.5)


def test_threads_do_not_change_the_image():
    vol = voxray.datasets.phantom("ct", 40)
    kw = dict(tf="ct-bone-skin", camera=Camera.orbit(vol, 10, 20), size=(33, 29), seed=5)
    voxray.set_num_threads(1)
    one = voxray.render(vol, **kw)
    voxray.set_num_threads(2)
    two = voxray.render(vol, **kw)
    voxray.set_num_threads(0)
    again = voxray.render(vol, **kw)
    assert np.array_equal(one, two) and np.array_equal(one, again)
    assert not np.array_equal(one, voxray.render(vol, **{**kw, "seed": 6}))


def test_interpolations_and_pre_classification_each_take_effect():
    """Every interpolation and classification is used (none falls back to trilinear/post), and
    each draws the same object: close to trilinear post-classification, not equal to it. With
    nearest, a sample is one voxel, so classifying before or after interpolating agrees."""
    vol = voxray.datasets.phantom("ct", 32)
    kw = dict(tf="ct-bone", size=(24, 24), jitter=False)
    ref = voxray.render(vol, **kw)
    assert ref[..., 3].max() > 0.1
    for interp in ("nearest", "trilinear", "catmull-rom", "bspline"):
        imgs = {
            c: voxray.render(vol, interpolation=interp, classification=c, **kw)
            for c in ("post", "pre", "pre-integrated")
        }
        for cls, img in imgs.items():
            assert np.isfinite(img).all()
            if (interp, cls) != ("trilinear", "post"):
                assert not np.array_equal(img, ref), (interp, cls)
                mse = np.mean((img - ref) ** 2)
                assert 10 * np.log10(1 / mse) > 15, (interp, cls)
        if interp == "nearest":
            np.testing.assert_allclose(imgs["pre"], imgs["post"], atol=2e-3)


def test_tf_json_round_trip_and_presets(tmp_path):
    tf = TransferFunction(
        color=[(-100, 1, 0, 0), (500, 0, 1, 0)], opacity=[(0, 0), (200, 0.5)], name="x"
    )
    back = TransferFunction.from_json(tf.to_json())
    assert back == tf
    p = tmp_path / "tf.json"
    tf.to_json(p)
    assert TransferFunction.from_json(str(p)) == tf
    for name in (
        "ct-bone",
        "ct-skin",
        "ct-bone-skin",
        "ct-soft-tissue",
        "ct-lung",
        "mr-default",
        "grey-ramp",
    ):
        assert name in voxray.presets
    assert voxray.presets["CT bone+skin"] is voxray.presets["ct-bone-skin"]
    assert len(voxray.presets["ct-bone-skin"]) == 2
    s = voxray.presets["ct-bone-skin"]
    assert len(TransferFunction.from_json(s.to_json())) == 2


def test_presets_scale_to_the_data_range():
    ramp = voxray.presets["grey-ramp"]
    vol = voxray.Volume(np.linspace(100, 300, 27, dtype=np.float32).reshape(3, 3, 3))
    scaled = ramp.for_volume(vol)
    assert scaled.opacity[0][0] == 100 and scaled.opacity[-1][0] == 300
    bone = voxray.presets["ct-bone"]
    hu = voxray.datasets.phantom("ct", 16)
    assert bone.for_volume(hu) is bone  # HU data: applied as is
    u8 = voxray.Volume(np.arange(27, dtype=np.uint8).reshape(3, 3, 3) * 9)
    mapped = bone.for_volume(u8)
    assert 0 <= mapped.opacity[1][0] <= 255


def test_2d_transfer_function_selects_boundaries():
    vol = voxray.datasets.phantom("sphere", 32)
    r = vol.metadata["radius"]
    # the distance field has gradient magnitude 1 everywhere: a TF that needs ≥ 2 shows nothing
    none = voxray.TransferFunction2D.boundary(r, 2.0, min_gradient=2.0, max_gradient=4.0)
    some = voxray.TransferFunction2D.boundary(r, 2.0, min_gradient=0.5, max_gradient=4.0)
    assert voxray.render(vol, tf=none, size=(16, 16))[..., 3].max() < 1e-6
    assert voxray.render(vol, tf=some, size=(16, 16))[..., 3].max() > 0.2


def test_image_conventions():
    vol = voxray.datasets.phantom("ct", 24)
    img = voxray.render(vol, size=(20, 10), background=(0.2, 0.3, 0.4))
    assert img.shape == (10, 20, 4)
    assert np.allclose(img[0, 0], (0.2, 0.3, 0.4, 0.0))  # a corner ray misses


def test_nan_is_empty_and_said_so():
    a = np.full((5, 5, 5), np.nan, np.float32)
    a[2] = 1.0
    with pytest.warns(UserWarning, match="NaN"):
        img = voxray.render(voxray.Volume(a), tf=_flat((1, 1, 1), 0.5), size=(8, 8))
    assert np.isfinite(img).all()


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"tf": "no-such-preset"}, "unknown preset"),
        ({"step": -1.0}, "step"),
        ({"step": 0.0}, "step"),
        ({"size": (0, 10)}, "size"),
        ({"mode": "xray"}, "unknown mode"),
        ({"interpolation": "sinc"}, "interpolation"),
        ({"classification": "mid"}, "classification"),
        ({"optical_model": "glow"}, "optical_model"),
        ({"early_termination": 1.5}, "early_termination"),
        ({"window": -3}, "window"),
    ],
)
def test_bad_render_arguments(kwargs, match):
    vol = voxray.datasets.phantom("ct", 16)
    with pytest.raises(ValueError, match=match):
        voxray.render(vol, **{"size": (8, 8), **kwargs})


def test_malformed_tf_json(tmp_path):
    with pytest.raises(voxray.TransferFunctionError, match="malformed JSON"):
        TransferFunction.from_json("{not json")
    with pytest.raises(voxray.TransferFunctionError, match="missing"):
        TransferFunction.from_json(json.dumps({"color": [[0, 1, 1, 1]]}))
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({"color": [[0, 1, 1, 1]], "opacity": [[5, 0.1], [1, 0.2]]}))
    with pytest.raises(voxray.TransferFunctionError) as e:
        TransferFunction.from_json(str(p))
    assert "bad.json" in str(e.value) and "increasing order" in str(e.value)
    with pytest.raises(voxray.TransferFunctionError, match="outside"):
        TransferFunction(color=[(0, 2, 0, 0)], opacity=[(0, 0.1)])


def test_save_image_writes_srgb_png(tmp_path):
    from PIL import Image

    img = np.zeros((4, 6, 4), np.float32)
    img[..., :3] = 0.5
    img[..., 3] = 1
    p = voxray.save_image(img, tmp_path / "x.png")
    px = np.asarray(Image.open(p))
    assert px.shape == (4, 6, 3) and px.dtype == np.uint8
    assert px[0, 0, 0] == 188  # linear 0.5 in sRGB


def test_ankle_ct_bone_preset_shows_the_bones(tmp_path):
    from PIL import Image

    from voxray.cli import main

    folder = shared("vhp-female-ankle-ct")
    out = tmp_path / "ankle.png"
    assert (
        main(
            [
                "render",
                str(folder),
                "--preset",
                "ct-bone",
                "--size",
                "128x128",
                "--zoom",
                "2.5",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    px = np.asarray(Image.open(out)).astype(float)
    bright = (px.mean(axis=2) > 120).mean()
    assert 0.05 < bright < 0.6, bright  # bones fill part of the view, not nothing and not all


def test_rayon_num_threads_is_honoured():
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", "import voxray; print(voxray.get_num_threads())"],
        env={**__import__("os").environ, "RAYON_NUM_THREADS": "1"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == "1"


def test_progress_bar_while_work_runs(capsys, monkeypatch):
    """The bar is drawn while the work runs (here from the first poll: no delay) and closed
    at 100 %; work that ends before the delay draws none."""
    import importlib
    import threading

    render_module = importlib.import_module("voxray.render")
    run_with_progress = render_module.run_with_progress

    drawn = threading.Event()
    bar = render_module._bar

    def drawing(*a):
        bar(*a)
        drawn.set()

    monkeypatch.setattr(render_module, "_bar", drawing)

    def slow(handle):
        assert drawn.wait(30), "no bar was drawn while the work ran"
        return 42

    assert run_with_progress(slow, True, label="test", delay=0.0) == 42
    err = capsys.readouterr().err
    assert "test [" in err and "100.0%" in err
    assert run_with_progress(lambda h: 7, True, label="quick", delay=3600.0) == 7
    assert "quick" not in capsys.readouterr().err  # work done before the delay draws no bar


def test_progressive_rendering_ends_with_the_full_render():
    vol = voxray.datasets.phantom("ct", 48)
    cam = voxray.Camera.orbit(vol, azimuth=30, elevation=20)
    kw = dict(tf="ct-bone-skin", camera=cam, size=(64, 48), seed=3, shading="phong")
    steps = list(voxray.render_progressive(vol, levels=(4, 2, 1), **kw))
    assert [lvl for lvl, _ in steps] == [4, 2, 1]
    assert all(img.shape == (48, 64, 4) for _, img in steps)
    full = voxray.render(vol, **kw)
    assert np.array_equal(steps[-1][1], full)  # same seed, same final image
    # the coarse previews already show the picture
    for _, img in steps[:-1]:
        mse = np.mean((img[..., :3] - full[..., :3]) ** 2)
        assert 10 * np.log10(1 / max(mse, 1e-12)) > 20
    with pytest.raises(ValueError, match="end with 1"):
        list(voxray.render_progressive(vol, levels=(4, 2), **kw))


def test_bench_interleaves_the_renderers_each_timed_frame_after_one_of_its_own(monkeypatch):
    """`voxray bench --against vtk` times the renderers round by round, so that a wandering
    clock moves them alike, and each renderer whose frames take under a second renders an
    untimed frame right before its timed one (its caches warm, as in a run of frames)."""
    from voxray_bench import driver as bench

    calls = []

    class Fake:
        def __init__(self, name, seconds):
            self.name, self.seconds = name, seconds

        def frame(self):
            calls.append(self.name)
            return self.seconds

    def vox():
        calls.append("voxray")
        return np.zeros((2, 2, 4), np.float32)

    clocks = iter([2.5, 1.25])

    class Probes:
        def clock_ghz(self, seconds):
            return next(clocks)

    monkeypatch.setattr(bench, "_probes", Probes)
    rivals = {"fixed": Fake("fixed", 0.25), "gpu": Fake("gpu", 2.0)}
    times, img, clock = bench._interleaved(vox, rivals, 3)
    # (the clock read before and after the case, in that order)
    assert img.shape == (2, 2, 4) and clock == (2.5, 1.25)
    assert times["fixed"] == [0.25] * 3 and times["gpu"] == [2.0] * 3
    assert len(times["voxray"]) == 3
    # warm-ups (voxray's first frame builds, the second is timed once), then per round:
    # voxray twice, the fast rival twice, the slow one once
    head = ["voxray", "voxray", "fixed", "gpu"]
    assert calls[:4] == head
    assert calls[4:] == ["voxray", "voxray", "fixed", "fixed", "gpu"] * 3


def test_a_bench_reference_differs_from_its_timed_frame_only_in_the_step():
    """The references every renderer is scored against: the same voxels, geometry and unit
    (a CT preset then means the same HU), camera, size and options, a quarter of the step."""
    from voxray_bench import driver as bench
    from voxray_bench.scenes import CASES, phantom_u8

    ct = voxray.datasets.phantom("ct", 24)
    for vol in (phantom_u8(24), ct):
        scene = dict(name="x", volume=vol, tf="ct-bone", step=1.0, iso=100.0, zoom=1.0)
        ref = bench.reference_scene(scene)
        v, r = vol, ref["volume"]
        assert r is not v and r.array is v.array and r.unit == v.unit
        for a, b in ((r.spacing, v.spacing), (r.origin, v.origin), (r.direction, v.direction)):
            assert np.array_equal(a, b)
        assert {k: x for k, x in ref.items() if k != "volume"} == {
            k: x for k, x in scene.items() if k != "volume"
        }
        cam = Camera.orbit(vol, azimuth=20, elevation=-60)
        for case in CASES:
            timed = bench.case_kwargs(scene, case, 16, 1.0, cam)
            refk = bench.case_kwargs(ref, case, 16, 0.25, cam)
            differ = {k for k in timed.keys() | refk.keys() if timed.get(k) != refk.get(k)}
            assert differ == (set() if case == "iso" else {"step"}), (case, differ)
    assert ct.unit == "HU"


def test_bench_cli_reports_times_samples_and_memory(tmp_path, capsys):
    from voxray.cli import main

    out = tmp_path / "bench.json"
    args = ["bench", "--scene", "phantom", "--phantom-size", "40", "--size", "32", "--repeat", "1"]
    assert main(args + ["--light", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "phantom-40-u8" in text and "G ray samples/s" in text and "B/voxel" in text
    r = json.loads(out.read_text())
    # (the machine, with the way its trilinear batches read voxels: measured at start-up)
    assert r["machine"].split("sampling by ")[1] in ("avx2 loads", "avx2 gathers", "scalar")
    assert {row["case"] for row in r["rows"]} == {"dvr", "dvr-shaded", "mip", "iso"}
    assert all(row["voxray_ms"] > 0 and row["samples_per_s"] > 0 for row in r["rows"])
    # the raw sampling floor, measured in the same run, and each case's rate against it
    assert (
        "raw trilinear sampling" in text and r["raw_trilinear_samples_per_s"]["phantom-40-u8"] > 0
    )
    assert all(row["ray_samples_per_s_over_raw"] > 0 for row in r["rows"])
    # the samples actually reconstructed, counted in a frame of their own (none for iso)
    sampled = {row["case"]: row for row in r["rows"] if row["case"] != "iso"}
    assert all(
        0 < row["samples_taken"] and row["taken_samples_per_s_over_raw"] > 0
        for row in sampled.values()
    )
    assert "samples_taken" not in next(row for row in r["rows"] if row["case"] == "iso")
    assert "M taken" in text
    # the floor measured in the same run (the faster probe layout), and each frame against it
    assert all(row["floor_ns_per_sample"] > 0 for row in r["rows"])
    assert all(row["frame_over_floor"] > 0 for row in sampled.values())
    assert "× (samples taken × floor)" in text
    # adaptive refinement beside each case, and pre-integration's step for the DVR's PSNR
    assert all(row["adaptive_ms"] > 0 and row["psnr_adaptive_vs_ref"] > 0 for row in r["rows"])
    assert "step_factor" in sampled["dvr"]["preintegrated"] and "adaptive refinement" in text
    # single scattering's light volume beside the shaded DVR, at two zooms
    assert [row["zoom"] for row in r["light"]] == [1.0, 1.5]
    assert all(row["kept_ms"] > 0 and row["kept_over_shaded"] > 0 for row in r["light"])
    assert "light volume kept" in text
    # and the rays cast, every case (iso too), as a share of the pixels
    assert all(0 < row["rays_cast"] <= 32 * 32 for row in r["rows"])
    assert "of pixels cast" in text
    mem = r["memory"][0]
    assert mem["volume_bytes_per_voxel"] == 1 and 1.0 < mem["total_over_raw"] < 1.25
    # (the DVR's transfer-function table, kept for the next frame, is reported on its own:
    # entries, counts, and the maxima of its 64 blocks that bound multiple scattering's κ)
    assert mem["tf_table_bytes"] == 4096 * 32 + 4097 * 4 + 64 * 4
    # the coarse-to-fine levels of a DVR frame, each timed as it comes
    prog = r["progressive_ms"]["phantom-40-u8"]
    assert list(prog) == ["4", "2", "1"] and all(v > 0 for v in prog.values())
    assert "progressive dvr" in text and "1/4 " in text
    assert main(["bench", "--against", "paraview"]) == 2


def test_ankle_ct_skipping_and_the_footprint_never_change_the_picture():
    """On the real CT, with the bench's bone+skin view: DVR (plain and shaded, perspective and
    orthographic) is bit-identical with empty-space skipping and the image footprint on or
    off, and iso-surfaces agree to 1e-3 (their walk restarts inside each cell it reenters);
    pixels whose rays see nothing are exactly the background either way."""
    from voxray.transfer import presets

    vol = voxray.load(shared("vhp-female-ankle-ct"))
    tf = presets["ct-bone-skin"]
    for cam in (
        Camera.orbit(vol, azimuth=20, elevation=-60, zoom=1.5),
        Camera.orbit(vol, azimuth=-110, elevation=25, zoom=1.1, projection="orthographic"),
    ):
        kw = dict(camera=cam, size=(96, 96), step=0.5, progress=False, return_depth=True)
        for extra in ({}, {"shading": "phong"}):
            on = voxray.render(vol, tf=tf, **kw, **extra)
            off = voxray.render(vol, tf=tf, empty_space_skipping=False, **kw, **extra)
            assert np.array_equal(on[0], off[0]) and np.array_equal(on[1], off[1]), extra
            seen = on[0][..., 3] > 0
            assert 0.05 < seen.mean() < 0.9, seen.mean()  # the ankle, and air around it
        on = voxray.render(vol, mode="iso", iso=-400.0, shading="lambert", **kw)
        off = voxray.render(
            vol, mode="iso", iso=-400.0, shading="lambert", empty_space_skipping=False, **kw
        )
        hit = np.isfinite(off[1])
        assert 0.05 < hit.mean() < 0.9
        assert np.array_equal(np.isfinite(on[1]), hit)
        assert np.allclose(on[1][hit], off[1][hit], atol=1e-3)
        assert np.allclose(on[0], off[0], atol=1e-3)
        assert np.array_equal(on[0][~hit], off[0][~hit])


def test_cli_takes_o_for_out(tmp_path):
    from PIL import Image

    from voxray.cli import main

    out = tmp_path / "short.png"
    assert main(["render", "phantom:ct:24", "--size", "16x12", "-o", str(out)]) == 0
    assert Image.open(out).size == (16, 12)


def test_bench_images_put_each_case_beside_its_reference(tmp_path):
    from PIL import Image

    from voxray.cli import main

    folder, out = tmp_path / "figures", tmp_path / "bench.json"
    args = ["bench", "--scene", "phantom", "--phantom-size", "24", "--size", "20", "--repeat", "1"]
    assert main(args + ["--cases", "dvr,mip", "--images", str(folder), "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    for row in r["rows"]:
        # voxray's image and the 4×-finer reference, side by side with their captions
        sheet = np.asarray(Image.open(row["image"]).convert("RGB"))
        assert sheet.shape[1] > 2 * 20 and sheet.shape[0] > 20
        assert 0 < row["psnr_voxray_vs_ref"]
        # the voxray panel holds the rendered picture itself (its brightest pixel lights up)
        assert sheet[34 : 34 + 20, 12 : 12 + 20].max() > 40
    chart = np.asarray(Image.open(r["chart"]).convert("RGB"))
    assert chart.shape[0] > 100 and {p.name for p in folder.iterdir()} == {
        "phantom-24-u8-dvr.png",
        "phantom-24-u8-mip.png",
        "times.png",
    }


def _tooth_like(bg=77, obj=200, n=40, seed=0):
    """A bright object in a background that is not the minimum (a few 0 voxels), with noise:
    what the Open SciVis tooth CT looks like to a transfer function."""
    rng = np.random.default_rng(seed)
    a = rng.normal(bg, 3.0, (n, n, n))
    z, y, x = np.mgrid[:n, :n, :n]
    a[(x - n / 2) ** 2 + (y - n / 2) ** 2 + (z - n / 2) ** 2 < (n / 5) ** 2] = obj
    a[0, 0, :5] = 0
    return voxray.Volume(np.clip(a, 0, 255).astype(np.uint8))


def test_auto_transfer_function_keeps_the_background_clear():
    vol = _tooth_like()
    tf = voxray.transfer.auto(vol)
    th = tf.opacity[1][0]
    assert 85 < th < 195, tf.opacity  # between the background (77 ± 3) and the object (200)
    _, alpha = tf([77.0, 90.0, 200.0])
    assert alpha[0] == 0 and alpha[1] == 0 and alpha[2] > 0.3
    assert voxray.transfer.auto(vol) is tf  # kept on the volume
    vol.modified()
    assert voxray.transfer.auto(vol) is not tf
    # the default render: a ray through background only is clear, the object is seen; the
    # old default (a ramp over the whole range) fogs the box
    kw = dict(size=(32, 32), camera=voxray.Camera.orbit(vol, zoom=1.0), progress=False)
    auto_img = voxray.render(vol, **kw)
    ramp_img = voxray.render(vol, tf="grey-ramp", **kw)
    assert np.array_equal(auto_img, voxray.render(vol, tf="auto", **kw))
    box = ramp_img[..., 3] > 0.05  # the box's image, fogged
    seen = auto_img[..., 3] > 0.05  # the object's
    assert auto_img[16, 16, 3] > 0.9
    assert seen.sum() < 0.6 * box.sum(), (seen.sum(), box.sum())
    # beside the object, inside the box's image, nothing
    assert auto_img[box & ~seen][..., 3].max() <= 0.05
    assert ramp_img[box & ~seen][..., 3].mean() > 0.1


def test_auto_transfer_function_of_a_bright_background_shows_the_dark_object():
    vol = _tooth_like(bg=200, obj=60)
    tf = voxray.transfer.auto(vol)
    _, alpha = tf([60.0, 200.0, 255.0])
    assert alpha[0] > 0.3 and alpha[1] == 0 and alpha[2] == 0, tf.opacity
    img = voxray.render(
        vol, size=(32, 32), camera=voxray.Camera.orbit(vol, zoom=1.0), progress=False
    )
    seen = img[..., 3] > 0.05
    assert img[16, 16, 3] > 0.9 and seen.sum() < 0.3 * seen.size


def test_cli_says_what_the_auto_transfer_function_chose(tmp_path, capsys):
    from voxray.cli import main

    raw = tmp_path / "blob_40x40x40_uint8.raw"
    _tooth_like().array.tofile(raw)
    assert main(["render", str(raw), "--size", "16x16", "-o", str(tmp_path / "a.png")]) == 0
    th = voxray.transfer.auto(_tooth_like()).opacity[1][0]
    assert f"tf auto: clear up to {th:.4g}, a ramp to" in capsys.readouterr().out


def test_auto_transfer_function_of_flat_or_empty_data_is_a_ramp():
    for a in (np.full((4, 4, 4), 7, np.uint8), np.full((3, 3, 3), np.nan, np.float32)):
        vol = voxray.Volume(a)
        tf = voxray.transfer.auto(vol)
        assert tf.name == "grey-ramp"
        voxray.render(vol, size=(8, 8), progress=False)  # and renders
