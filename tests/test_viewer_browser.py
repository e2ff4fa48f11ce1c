"""The viewer's page in Debian's Chromium (headless, driven by Playwright), against the real
server on 127.0.0.1: the first frame, gestures, the transfer-function editor, modes, the MPR
crosshair, and the screenshot against `voxray render --view` of the saved view."""

from __future__ import annotations

import hashlib

import pytest

import voxray
from voxray import cli

from .conftest import viewer_page

PHANTOM = "phantom:ct:64"


@pytest.fixture(scope="module")
def viewer():
    v = voxray.view(voxray.datasets.phantom("ct", 64))
    yield v
    v.close()


@pytest.fixture()
def page(browser, viewer):
    ready = "window.voxray && voxray.ready && voxray.exactFrames >= 1"
    with viewer_page(browser, viewer.url, ready) as pg:
        settle(pg)
        yield pg


def settle(pg):
    """Waits until the frame on screen is the exact one of the page's latest input."""
    pg.wait_for_function(
        "voxray.lastFrame && voxray.lastFrame.exact && voxray.lastFrame.width === voxray.state.size[0]"
        " && JSON.stringify(voxray.lastFrame.camera.position) === JSON.stringify(voxray.camera.position)"
    )


def wait_exact_after(pg, frames):
    pg.wait_for_function(f"voxray.exactFrames > {frames} && voxray.lastFrame.exact")


def canvas_hash(pg) -> tuple[str, float]:
    """A hash of the 3D view's pixels and the fraction of them that are not black."""
    data = pg.evaluate(
        """() => { const c = document.getElementById('frame');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let lit = 0; for (let i = 0; i < d.length; i += 4) if (d[i] + d[i+1] + d[i+2] > 30) lit++;
        return [Array.from(d.filter((_, i) => i % 16 === 0)).join(','), lit / (d.length / 4)]; }"""
    )
    return hashlib.sha256(data[0].encode()).hexdigest(), data[1]


def centre_of(pg, selector):
    box = pg.locator(selector).bounding_box()
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2, box


def test_the_first_frame_appears_and_is_not_empty(page):
    _, lit = canvas_hash(page)
    assert lit > 0.02
    assert page.evaluate("voxray.lastFrame.exact") and page.evaluate("voxray.errors.length") == 0
    # the three MPR panes have their slices
    assert page.evaluate("Object.keys(voxray.slices).sort().join()") == "axial,coronal,sagittal"


def drag(page, points):
    """Presses at the first of `points`, moves through the rest, lets go, and waits for the
    exact frame of where it ended."""
    n = page.evaluate("voxray.exactFrames")
    page.mouse.move(*points[0])
    page.mouse.down()
    for p in points[1:]:
        page.mouse.move(*p)
    page.mouse.up()
    wait_exact_after(page, n)
    settle(page)


def test_a_drag_orbits_the_camera_and_changes_the_image(page):
    before, cam = canvas_hash(page)[0], page.evaluate("voxray.camera.position")
    x, y, _ = centre_of(page, "#view3d")
    drag(page, [(x + 12 * k, y + 4 * k) for k in range(11)])
    assert page.evaluate("voxray.camera.position") != cam
    assert canvas_hash(page)[0] != before


def test_dragging_a_tf_point_changes_the_image(page):
    before = canvas_hash(page)[0]
    # the highest opacity point of the part being edited, in page coordinates
    px, py = page.evaluate(
        """() => { const e = voxray.tfEditor, r = e.c.getBoundingClientRect();
        const o = e.tf.opacity; let k = 0; o.forEach((p, i) => { if (p[1] > o[k][1]) k = i; });
        const s = r.width / e.c.width;
        return [r.left + e.x(o[k][0]) * s, r.top + e.y(o[k][1]) * s]; }"""
    )
    tf_before = page.evaluate("JSON.stringify(voxray.state.tf)")
    drag(page, [(px, py - 6 * k) for k in range(6)])
    assert page.evaluate("JSON.stringify(voxray.state.tf)") != tf_before
    assert canvas_hash(page)[0] != before


def test_a_mode_switch_changes_the_image(page):
    before = canvas_hash(page)[0]
    n = page.evaluate("voxray.exactFrames")
    page.click("#modes button[data-mode=mip]")
    page.wait_for_function(f"voxray.exactFrames > {n} && voxray.lastFrame.mode === 'mip'")
    assert canvas_hash(page)[0] != before
    assert page.locator("#wl-section").is_visible() and not page.locator("#tf-section").is_visible()
    page.keyboard.press("i")  # (keys switch modes too)
    page.wait_for_function("voxray.lastFrame.exact && voxray.lastFrame.mode === 'iso'")


def test_an_mpr_click_moves_the_crosshair_and_the_other_panes(page):
    p0 = page.evaluate("voxray.crosshair()")
    slices0 = page.evaluate("JSON.stringify(voxray.slices)")
    x, y, box = centre_of(page, ".pane[data-axis=axial] canvas")
    page.mouse.click(x + box["width"] * 0.15, y - box["height"] * 0.2)
    p1 = page.evaluate("voxray.crosshair()")
    assert p1[2] == p0[2]  # (a click in the axial pane keeps the axial position)
    assert p1[0] > p0[0] and p1[1] < p0[1]  # (right of centre is L = +x; up is A = −y)
    page.wait_for_function(
        "['coronal', 'sagittal'].every(a => voxray.slices[a] && "
        "JSON.stringify(voxray.slices[a].point) === JSON.stringify(voxray.crosshair()))"
    )
    slices = page.evaluate("voxray.slices")
    assert slices["coronal"]["centre"][1] == pytest.approx(p1[1])
    assert slices["sagittal"]["centre"][0] == pytest.approx(p1[0])
    assert page.evaluate("JSON.stringify(voxray.slices)") != slices0
    # the wheel steps the axial pane by one slice
    page.mouse.move(x, y)
    page.mouse.wheel(0, -100)
    assert page.evaluate("voxray.crosshair()")[2] == pytest.approx(p1[2] + 1.0)


def test_the_screenshot_is_render_view_of_the_saved_json_bit_for_bit(page, tmp_path):
    # a view of its own: orbit, a preset, phong, pre-integrated and adaptively refined
    x, y, _ = centre_of(page, "#view3d")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x - 60, y + 30, steps=4)
    page.mouse.up()
    page.select_option("#preset", "ct-bone")
    page.select_option("#shading", "phong")
    page.select_option("#classification", "pre-integrated")
    page.select_option("#refinement", "adaptive")
    settle(page)
    page.wait_for_function(
        "voxray.lastFrame.exact && voxray.state.shading === 'phong'"
        " && voxray.state.classification === 'pre-integrated' && voxray.state.refinement === 'adaptive'"
    )
    with page.expect_download() as d:
        page.click("#save")
    state = tmp_path / "state.json"
    d.value.save_as(state)
    with page.expect_download() as d:
        page.click("#screenshot")
    shot = tmp_path / "shot.png"
    d.value.save_as(shot)
    out = tmp_path / "offline.png"
    assert cli.main(["render", PHANTOM, "--view", str(state), "-o", str(out)]) == 0
    assert out.read_bytes() == shot.read_bytes()


def test_double_click_resets_the_view(page):
    home = page.evaluate("voxray.info.home.position")
    x, y, _ = centre_of(page, "#view3d")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 50, y, steps=3)
    page.mouse.up()
    assert page.evaluate("voxray.camera.position") != home
    page.mouse.dblclick(x, y)
    assert page.evaluate("voxray.camera.position") == home
    settle(page)
