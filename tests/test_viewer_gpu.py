"""The viewer's GPU preview (web/gpu.js) in headless Chromium's software WebGL2 (SwiftShader):
its slicing and ray marching against the engine's frame of the same view, transfer function
and step; opacity correction across slice counts; MPR slices from the texture against
voxray.slice; a drag drawn without a message per frame; the fallback without WebGL2."""

from __future__ import annotations

import base64
import io
import json
from contextlib import contextmanager

import numpy as np
import pytest
from PIL import Image

import voxray

from .conftest import SHARED, viewer_page
from .test_viewer_browser import centre_of

SIZE = (256, 256)


def phantom_u8():
    ct = voxray.datasets.phantom("ct", 128)
    a = np.clip(ct.array / 8 + 128, 0, 255).astype(np.uint8)
    return voxray.Volume(a, ct.spacing, ct.origin, ct.direction)


def ankle():
    path = SHARED / "vhp-female-ankle-ct"
    if not path.exists():
        pytest.skip(f"{path} is absent (the shared data)")
    return voxray.load(path)


@contextmanager
def open_page(browser, volume, **settings):
    """The page on a viewer of `volume`, its GPU preview chosen; no page error on leaving."""
    v = voxray.view(volume, size=SIZE, **settings)
    ready = "window.voxray && voxray.gpuReady && voxray.exactFrames >= 1"
    try:
        with viewer_page(browser, v.url, ready, viewport=(1000, 700)) as pg:
            pg.wait_for_function("voxray.gpuFrameMs !== undefined")
            # (software WebGL is slower than the engine's previews: the page chose the engine;
            # these tests choose the GPU)
            pg.select_option("#render-mode", "gpu-preview")
            # (the view at a fixed size, whatever the page's layout)
            pg.evaluate(f"voxray.state.size = {list(SIZE)}")
            yield pg
    finally:
        v.close()


def gpu_image(pg, method, slices=0) -> np.ndarray:
    pg.select_option("#gpu-method", method)
    pg.fill("#gpu-slices", str(slices) if slices else "")
    pg.evaluate("voxray.drawGPU()")
    url = pg.evaluate("document.getElementById('gpu').toDataURL()")
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",")[1]))).convert("RGB"))


def engine_image(pg, volume, **overrides) -> np.ndarray:
    """The engine's frame of the page's view (with `overrides` of its settings)."""
    d = json.loads(pg.evaluate("JSON.stringify(voxray.state)"))
    d.pop("viewer")
    d.update(overrides)
    return voxray.to_srgb8(voxray.render(volume, settings=voxray.RenderSettings.from_dict(d)))


def psnr(a, b) -> float:
    d = np.mean((a.astype(float) - b.astype(float)) ** 2)
    return float("inf") if d == 0 else 10 * np.log10(255.0**2 / d)


@pytest.fixture(scope="module")
def phantom_page(browser):
    vol = phantom_u8()
    with open_page(browser, vol) as pg:
        yield vol, pg


@pytest.mark.parametrize("method", ["slicing", "raymarch"])
@pytest.mark.parametrize("shading", [None, "phong"])
def test_the_gpu_image_matches_the_engine_on_the_phantom(phantom_page, method, shading):
    vol, pg = phantom_page
    pg.evaluate(f"voxray.state.shading = {json.dumps(shading)}")
    mine, engine = gpu_image(pg, method), engine_image(pg, vol)
    assert (engine > 10).mean() > 0.05  # (not an empty view)
    assert psnr(mine, engine) >= 30, (method, shading, psnr(mine, engine))


@pytest.mark.parametrize("method", ["slicing", "raymarch"])
def test_the_gpu_image_matches_the_engine_on_the_ankle(browser, method):
    vol = ankle()
    with open_page(browser, vol, tf="ct-bone") as pg:
        assert "512×512×150 R16F" in pg.text_content("#gpu-status")
        mine, engine = gpu_image(pg, method), engine_image(pg, vol)
        assert (engine > 10).mean() > 0.02
        assert psnr(mine, engine) >= 30, (method, psnr(mine, engine))


@pytest.mark.parametrize("method", ["slicing", "raymarch"])
def test_the_clip_plane_and_the_crop_box_apply(phantom_page, method):
    vol, pg = phantom_page
    pg.evaluate(
        "voxray.state.shading = null;"
        "voxray.state.clip_planes = [[[64, 64, 70], [0.3, 0, 1]]];"
        "voxray.state.crop = [20, 100, 0, 127, 0, 127];"
    )
    try:
        mine, engine = gpu_image(pg, method), engine_image(pg, vol)
        whole = engine_image(pg, vol, clip_planes=[], crop=None)
        assert psnr(engine, whole) < 25  # (the cuts change the picture)
        assert psnr(mine, engine) >= 30, (method, psnr(mine, engine))
    finally:
        pg.evaluate("voxray.state.clip_planes = []; voxray.state.crop = null")


@pytest.mark.parametrize("method", ["slicing", "raymarch"])
def test_a_2d_transfer_function_matches_the_engine(browser, method):
    vol = phantom_u8()
    tf2 = voxray.TransferFunction2D.boundary(
        160, 25, 2.0, 60.0, color=(1.0, 0.8, 0.6), opacity=0.7, value_range=(0, 255)
    )
    with open_page(browser, vol, tf=tf2) as pg:
        mine, engine = gpu_image(pg, method), engine_image(pg, vol)
        assert (engine > 10).mean() > 0.02
        assert psnr(mine, engine) >= 30, (method, psnr(mine, engine))


def test_the_opacity_correction_makes_the_slice_count_not_matter(phantom_page):
    _, pg = phantom_page
    pg.evaluate("voxray.state.shading = null")
    few, many = gpu_image(pg, "slicing", 128), gpu_image(pg, "slicing", 512)
    assert (few > 10).mean() > 0.05
    assert np.abs(few.astype(float) - many.astype(float)).mean() < 1.0  # (< 1/255 mean)


def test_mip_by_max_blending_matches_the_engine(phantom_page):
    vol, pg = phantom_page
    pg.evaluate("voxray.state.viewer.view_mode = 'mip'; voxray.state.mode = 'mip'")
    try:
        for method in ("slicing", "raymarch"):
            mine, engine = gpu_image(pg, method, 512), engine_image(pg, vol)
            assert psnr(mine, engine) >= 30, (method, psnr(mine, engine))
    finally:
        pg.evaluate("voxray.state.viewer.view_mode = 'dvr'; voxray.state.mode = 'dvr'")


@pytest.mark.parametrize("axis", ["axial", "coronal", "sagittal"])
def test_mpr_slices_from_the_texture_equal_voxray_slice(phantom_page, axis):
    vol, pg = phantom_page
    # (a window that maps each uint8 value to itself: nearest must agree to the level)
    pg.evaluate("(() => { const m = voxray.mpr; m.window = 255; m.level = 127.5; })()")
    h = pg.evaluate(f"voxray.slices['{axis}']")
    point = pg.evaluate("voxray.crosshair()")
    k = {"axial": 2, "coronal": 1, "sagittal": 0}[axis]
    for filter_, interp, tol in (("nearest", "nearest", 0), ("linear", "trilinear", 1)):
        got = np.array(pg.evaluate(f"voxray.gpuSlice('{axis}', '{filter_}')"), np.uint8)
        got = got.reshape(h["height"], h["width"])
        want = voxray.slice(
            vol, axis, position=point[k], interpolation=interp, window=255, level=127.5
        )
        want = voxray.to_display8(want)
        assert got.shape == want.shape
        assert np.abs(got.astype(int) - want.astype(int)).max() <= tol, (axis, filter_)


def test_a_drag_is_drawn_on_the_gpu_without_a_message_per_frame(phantom_page):
    _, pg = phantom_page
    pg.select_option("#render-mode", "gpu-preview")
    pg.evaluate("voxray.state.size = [256, 256]")
    sent, gpu, exact = pg.evaluate("[voxray.sent(), voxray.gpuFrames, voxray.exactFrames]")
    x, y, _ = centre_of(pg, "#view3d")
    pg.mouse.move(x, y)
    pg.mouse.down()
    for k in range(1, 13):
        pg.mouse.move(x + 8 * k, y + 3 * k)
        pg.wait_for_function(f"voxray.gpuFrames > {gpu}")  # (each move drawn)
        gpu = pg.evaluate("voxray.gpuFrames")
    assert pg.evaluate("voxray.sent()") == sent  # (no message while dragging)
    assert not pg.locator("#gpu").is_hidden()
    pg.mouse.up()
    # (the engine's exact frame of the dragged-to view; an earlier view's may come first)
    pg.wait_for_function(
        f"voxray.exactFrames > {exact} && voxray.lastFrame.exact && "
        "JSON.stringify(voxray.lastFrame.camera.position) === JSON.stringify(voxray.camera.position)"
    )
    assert pg.evaluate("voxray.sent()") == sent + 1  # (the still camera)
    assert pg.locator("#gpu").is_hidden()  # (the engine's exact frame replaced the preview)


def test_without_webgl2_the_page_says_so_and_shows_the_engines_frames(browser):
    v = voxray.view(voxray.datasets.phantom("ct", 32), size=(64, 64))
    ctx = browser.new_context()
    # (a browser whose canvases offer no WebGL2)
    ctx.add_init_script(
        "const get = HTMLCanvasElement.prototype.getContext;"
        "HTMLCanvasElement.prototype.getContext = function (kind, ...rest) {"
        "  return kind === 'webgl2' ? null : get.call(this, kind, ...rest); };"
    )
    try:
        pg = ctx.new_page()
        pg.goto(v.url)
        pg.wait_for_function("window.voxray && voxray.ready && voxray.exactFrames >= 1")
        pg.wait_for_function("document.getElementById('gpu-status').textContent.length > 0")
        assert "No GPU preview" in pg.text_content("#gpu-status")
        assert pg.evaluate("document.getElementById('render-mode').value") == "engine"
        assert not pg.evaluate("voxray.gpuReady")
    finally:
        ctx.close()
        v.close()
