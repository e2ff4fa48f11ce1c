"""The viewer's server, driven through HTTP and its WebSocket as a browser would (the page
itself: test_viewer_browser.py)."""

from __future__ import annotations

import http.client
import io
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

import voxray
from voxray import cli
from voxray.viewer.frames import unpack
from voxray.viewer.protocol import MAX_MESSAGE

PHANTOM = "phantom:ct:48"


@pytest.fixture(scope="module")
def viewer():
    vol = voxray.datasets.phantom("ct", 48)
    v = voxray.view(vol, size=(192, 160))
    yield v
    v.close()


def ws_url(v, token=None):
    t = v.token if token is None else token
    return f"ws://127.0.0.1:{v.port}/ws" + (f"?token={t}" if t != "" else "")


class Client:
    """A WebSocket client that keeps what arrives (text messages, frames, slices) until a test
    asks for it."""

    def __init__(self, v, **kw):
        self.ws = connect(ws_url(v), max_size=None, open_timeout=30, legacy=True, **kw)
        self.texts, self.images = [], []
        self.info = self.text()
        assert self.info["type"] == "info"

    def send(self, **msg):
        self.ws.send(json.dumps(msg))

    def _recv(self):
        m = self.ws.recv(timeout=60)
        if isinstance(m, str):
            self.texts.append(json.loads(m))
        else:
            self.images.append(unpack(m))

    def text(self, kind=None):
        while True:
            for k, d in enumerate(self.texts):
                if kind is None or d["type"] == kind:
                    return self.texts.pop(k)
            self._recv()

    def binary(self, kind, until=lambda h: True):
        while True:
            for k, (h, payload) in enumerate(self.images):
                if h["kind"] == kind and until(h):
                    del self.images[k]
                    return h, payload
            self._recv()

    def exact(self, until=lambda h: True):
        return self.binary("frame", lambda h: h["exact"] and until(h))

    def close(self):
        self.ws.close()


def http_get(v, path, token=True, cookie=None):
    c = http.client.HTTPConnection("127.0.0.1", v.port, timeout=30)
    if token is True:
        sep = "&" if "?" in path else "?"
        path = f"{path}{sep}token={v.token}"
    elif token:
        path = f"{path}?token={token}"
    headers = {"Cookie": cookie} if cookie else {}
    c.request("GET", path, headers=headers)
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, dict(r.getheaders()), body


# ---- security ---------------------------------------------------------------------------


def test_the_token_is_128_random_bits(viewer):
    assert len(viewer.token) == 32 and int(viewer.token, 16) >= 0
    assert f"?token={viewer.token}" in viewer.url and viewer.url.startswith("http://127.0.0.1:")
    other = voxray.view(voxray.datasets.phantom("ct", 16))
    try:
        assert other.token != viewer.token
    finally:
        other.close()


@pytest.mark.parametrize("path", ["/", "/main.js", "/style.css", "/ws", "/volume"])
def test_http_without_the_right_token_is_403(viewer, path):
    assert http_get(viewer, path, token=False)[0] == 403
    assert http_get(viewer, path, token="0" * 32)[0] == 403
    assert http_get(viewer, path, token=False, cookie="voxray_token=nope")[0] == 403


def test_the_page_sets_the_cookie_its_modules_load_with(viewer):
    status, headers, body = http_get(viewer, "/")
    assert status == 200 and b'src="main.js"' in body
    cookie = headers["set-cookie"]
    assert f"voxray_token={viewer.token}" in cookie and "HttpOnly" in cookie
    assert "samesite=strict" in cookie.lower()
    status, headers, body = http_get(
        viewer, "/main.js", token=False, cookie=f"voxray_token={viewer.token}"
    )
    assert status == 200 and headers["content-type"].startswith("text/javascript")


@pytest.mark.parametrize(
    "path",
    [
        "/../pyproject.toml",
        "/%2e%2e/pyproject.toml",
        "/..%2fpyproject.toml",
        "/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
        "/web/../README.md",
        "//etc/passwd",
        "/main.js/..",
        "/nothing-here.js",
    ],
)
def test_no_path_leaves_the_web_root(viewer, path):
    status, _, body = http_get(viewer, path)
    assert status == 404, (path, body[:80])


@pytest.mark.parametrize("token", ["", "0" * 32, "x"])
def test_websocket_without_the_right_token_is_403(viewer, token):
    with pytest.raises(InvalidStatus) as e:
        connect(ws_url(viewer, token), open_timeout=30)
    assert e.value.response.status_code == 403


def test_websocket_from_another_origin_is_403(viewer):
    with pytest.raises(InvalidStatus) as e:
        connect(ws_url(viewer), origin="http://evil.example", open_timeout=30)
    assert e.value.response.status_code == 403


def test_garbage_and_oversized_messages_get_errors_and_the_server_lives_on(viewer):
    c = Client(viewer)
    bad = [
        "not json",
        "[1, 2]",
        "{}",
        '{"type": "nope"}',
        '{"type": "camera", "camera": {"position": [0, 0, NaN]}}',
        '{"type": "camera", "camera": {"position": [1, 2], "focal_point": [0, 0, 0], "view_up": [0, 1, 0]}}',
        '{"type": "camera", "camera": {"position": [0, 0, 1], "focal_point": [0, 0, 1], "view_up": [0, 1, 0]}}',
        '{"type": "settings", "settings": {"no_such_setting": 1}}',
        '{"type": "settings", "settings": {"step": -1}}',
        '{"type": "settings", "settings": {"size": [100000, 100000]}}',
        '{"type": "settings", "settings": {"tf": "/etc/passwd"}}',
        '{"type": "settings", "settings": {"view_mode": "hologram"}}',
        '{"type": "settings", "interactive": "yes", "settings": {}}',
        '{"type": "mpr", "point": ["a", 0, 0]}',
        '{"type": "mpr", "window": -5}',
        '{"type": "load", "state": 7}',
        '{"type": "load", "state": {"mode": "nope"}}',
        "[" * 100000 + "]" * 100000,
        '{"type": "settings", "settings": {"tf": "' + "x" * (MAX_MESSAGE + 10) + '"}}',
    ]
    n = 0
    for k in range(1000):
        c.ws.send(bad[k % len(bad)])
        n += 1
        if k % 97 == 0:
            c.ws.send(bytes(range(256)) * 3)  # (binary garbage)
            n += 1
    for _ in range(n):
        d = c.text()
        assert d["type"] == "error" and d["message"], d
    # every message had its error reply; the session and the server answer on
    cam = voxray.Camera.orbit(voxray.datasets.phantom("ct", 48), azimuth=33).to_dict()
    c.send(type="camera", camera=cam)
    h, png = c.exact(lambda h: h["camera"]["position"] == cam["position"])
    assert png.startswith(b"\x89PNG")
    c.close()
    assert http_get(viewer, "/")[0] == 200


def test_a_message_just_over_the_limit_is_refused_with_a_reason(viewer):
    c = Client(viewer)
    c.ws.send(" " * (MAX_MESSAGE + 1))
    d = c.text()
    assert d["type"] == "error" and "exceeds" in d["message"]
    c.close()


# ---- frames -------------------------------------------------------------------------------


def test_a_client_gets_its_first_frame_and_slices_unasked(viewer):
    c = Client(viewer)
    info = c.info
    assert info["volume"]["dims"] == [48, 48, 48]
    assert len(info["histogram"]["counts"]) == 256 and sum(info["histogram"]["counts"]) > 0
    assert "ct-bone" in info["presets"] and info["state"]["size"] == [192, 160]
    h, png = c.exact()
    assert h["width"] == 192 and h["height"] == 160 and not h["empty"]
    img = np.asarray(__import__("PIL.Image").Image.open(__import__("io").BytesIO(png)))
    assert img.shape == (160, 192, 3) and (img > 20).mean() > 0.05
    assert set(h["planes"]) == {"axial", "coronal", "sagittal"}
    axes = {h["axis"] for h, _ in c.images if h["kind"] == "slice"}
    while len(axes) < 3:
        axes.add(c.binary("slice")[0]["axis"])
    assert axes == {"axial", "coronal", "sagittal"}
    c.close()


def test_a_drag_gets_coarse_jpeg_frames_then_the_exact_png(viewer):
    c = Client(viewer)
    c.exact()
    vol = voxray.datasets.phantom("ct", 48)
    cam = voxray.Camera.orbit(vol, azimuth=10).to_dict()
    c.send(type="camera", camera=cam, interactive=True)
    h, jpeg = c.binary("frame", lambda h: h["camera"] == cam)
    assert h["level"] == 4 and not h["exact"] and jpeg.startswith(b"\xff\xd8")
    c.send(type="camera", camera=cam, interactive=False)
    h, png = c.exact(lambda h: h["camera"] == cam)
    assert h["level"] == 1 and png.startswith(b"\x89PNG")
    c.close()


def test_a_flood_of_camera_messages_gets_frames_for_the_latest(viewer):
    c = Client(viewer)
    c.exact()
    vol = voxray.datasets.phantom("ct", 48)
    cams = [voxray.Camera.orbit(vol, azimuth=a).to_dict() for a in np.linspace(0, 180, 300)]
    for cam in cams:
        c.send(type="camera", camera=cam, interactive=True)
    c.send(type="camera", camera=cams[-1], interactive=False)
    frames = []
    while True:
        h, _ = c.binary("frame")
        frames.append(h)
        if h["exact"] and h["camera"] == cams[-1]:
            break
    assert len(frames) < 60, len(frames)  # (300 camera messages; newest wins)
    # the frames come in order of the inputs, never an older view after a newer one
    seqs = [h["seq"] for h in frames]
    assert seqs == sorted(seqs)
    c.close()


def test_twenty_concurrent_clients_each_get_their_own_view(viewer):
    vol = voxray.datasets.phantom("ct", 48)
    results, errors = {}, []

    def one(k):
        try:
            c = Client(viewer)
            cam = voxray.Camera.orbit(vol, azimuth=9 * k, elevation=k).to_dict()
            c.send(type="camera", camera=cam)
            h, png = c.exact(lambda h: h["camera"] == cam)
            results[k] = (h["camera"], len(png))
            c.close()
        except Exception as e:  # (reported below)
            errors.append(repr(e))

    threads = [threading.Thread(target=one, args=(k,)) for k in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert len(results) == 20
    positions = {tuple(cam["position"]) for cam, _ in results.values()}
    assert len(positions) == 20


def test_each_client_has_its_own_settings(viewer):
    a, b = Client(viewer), Client(viewer)
    a.exact(), b.exact()
    a.send(type="settings", settings={"view_mode": "mip"})
    ha, _ = a.exact(lambda h: h["mode"] == "mip")
    b.send(type="state")
    state = b.text("state")
    assert state["state"]["mode"] == "dvr" and state["state"]["viewer"]["view_mode"] == "dvr"
    a.close(), b.close()


def test_multiple_scattering_refines_while_the_view_is_still(viewer):
    c = Client(viewer)
    c.exact()
    c.send(
        type="settings", settings={"optical_model": "multiple-scattering", "samples_per_pixel": 8}
    )
    frames = []
    while not frames or not frames[-1][0]["exact"]:
        h, png = c.binary("frame", lambda h: "paths" in h)
        frames.append((h, png))
    c.send(type="state")
    state = c.text("state")["state"]
    c.close()
    # (passes of 1, 1, 2 and 4 paths: each frame shows all the paths so far, the last exact)
    assert [h["paths"] for h, _ in frames] == [[1, 8], [2, 8], [4, 8], [8, 8]]
    assert [h["exact"] for h, _ in frames] == [False, False, False, True]
    from PIL import Image

    s, _ = voxray.RenderSettings.read_view(json.dumps(state))
    assert (s.optical_model, s.samples_per_pixel) == ("multiple-scattering", 8)
    want = voxray.to_srgb8(voxray.render(voxray.datasets.phantom("ct", 48), settings=s))
    got = np.asarray(Image.open(io.BytesIO(frames[-1][1])))
    # (the passes' mean is render's image to float rounding: a level apart at most)
    assert np.abs(got.astype(int) - want.astype(int)).max() <= 1
    first = np.asarray(Image.open(io.BytesIO(frames[0][1])))
    assert np.abs(first.astype(int) - want.astype(int)).mean() > 0.5  # (one path: noisier)


def _view_and_screenshot(c, tmp_path):
    c.send(type="screenshot")
    h, png = c.binary("screenshot")
    c.send(type="state")
    d = c.text("state")
    path = tmp_path / "state.json"
    path.write_text(json.dumps(d["state"]))
    return png, path


@pytest.mark.parametrize(
    "changes",
    [
        {"view_mode": "dvr", "tf": "ct-bone", "shading": "phong"},
        {"view_mode": "mip", "window": 900.0, "level": 200.0},
        {"view_mode": "iso", "iso": 300.0},
        {"view_mode": "mesh", "iso": 300.0},
        {
            "view_mode": "dvr",
            "tf": {
                "color": [[-1000, 0, 0, 0], [1500, 1, 0.9, 0.8]],
                "opacity": [[0, 0], [1500, 0.7]],
            },
            "clip_planes": [[[24.0, 24.0, 20.0], [0, 0, 1]]],
            "crop": [5, 40, 0, 47, 0, 47],
        },
    ],
)
def test_the_screenshot_is_what_render_view_writes_bit_for_bit(viewer, tmp_path, changes):
    c = Client(viewer)
    c.exact()
    cam = voxray.Camera.orbit(voxray.datasets.phantom("ct", 48), azimuth=25, elevation=15)
    c.send(type="camera", camera=cam.to_dict(), interactive=False)
    c.send(type="settings", settings=changes)
    c.exact(lambda h: h["mode"] == changes["view_mode"])
    png, state = _view_and_screenshot(c, tmp_path)
    c.close()
    out = tmp_path / "offline.png"
    assert cli.main(["render", PHANTOM, "--view", str(state), "-o", str(out)]) == 0
    assert out.read_bytes() == png


def test_load_restores_a_saved_view(viewer, tmp_path):
    c = Client(viewer)
    c.exact()
    c.send(type="settings", settings={"view_mode": "minip", "size": [100, 90]})
    c.send(type="mpr", point=[10.0, 20.0, 30.0], window=500.0, level=100.0)
    c.exact(lambda h: h["mode"] == "minip" and h["width"] == 100)
    png, state = _view_and_screenshot(c, tmp_path)
    c.close()
    d = Client(viewer)
    d.exact()
    d.send(type="load", state=json.loads(state.read_text()))
    msg = d.text("state")
    assert msg["state"]["viewer"]["mpr"]["point"] == [10.0, 20.0, 30.0]
    h, _ = d.binary("slice", lambda h: h["point"] == [10.0, 20.0, 30.0])
    assert h["window_level"] == [500.0, 100.0]
    d.send(type="screenshot")
    assert d.binary("screenshot")[1] == png
    d.close()


def test_a_viewer_started_from_a_saved_view_restores_its_viewer_entry(tmp_path, capsys):
    """`voxray view --view FILE` (and ``voxray.view(..., viewer=…)``) starts every client in the
    file's viewer mode and slices, not only its render settings; a bad entry is refused at
    start, naming the file."""
    vol = voxray.datasets.phantom("ct", 32)
    view = voxray.RenderSettings(size=(64, 48)).to_dict()
    view["viewer"] = {"view_mode": "mesh", "mpr": {"point": [5.0, 6.0, 7.0], "window": 400.0}}
    f = tmp_path / "v.json"
    f.write_text(json.dumps(view))
    settings, entry = voxray.RenderSettings.read_view(f)
    v = voxray.view(vol, settings, viewer=entry)
    try:
        c = Client(v)
        state = c.info["state"]
        assert state["viewer"]["view_mode"] == "mesh" and state["mode"] == "iso"
        assert c.info["mpr"]["point"] == [5.0, 6.0, 7.0] and c.info["mpr"]["window"] == 400.0
        h, _ = c.binary("slice", lambda h: h["point"] == [5.0, 6.0, 7.0])
        assert h["window_level"][0] == 400.0
        c.close()
    finally:
        v.close()
    view["viewer"] = {"view_mode": "hologram"}
    f.write_text(json.dumps(view))
    settings, entry = voxray.RenderSettings.read_view(f)
    with pytest.raises(ValueError, match=r"v\.json: unknown view_mode 'hologram'"):
        voxray.viewer.Viewer(vol, settings, viewer=entry, source=str(f))
    assert cli.main(["view", "phantom:ct:16", "--view", str(f), "--no-browser"]) == 2
    assert "v.json: unknown view_mode 'hologram'" in capsys.readouterr().err


def test_mpr_slices_follow_the_crosshair(viewer):
    c = Client(viewer)
    p = [30.0, 12.0, 20.0]
    c.send(type="mpr", point=p)
    got = {}
    while len(got) < 3:
        h, png = c.binary("slice", lambda h: h["point"] == p)
        got[h["axis"]] = h
    vol = voxray.datasets.phantom("ct", 48)
    for axis, k in (("axial", 2), ("coronal", 1), ("sagittal", 0)):
        assert got[axis]["centre"][k] == p[k]
        expect = voxray.slice(vol, axis, position=p[k])
        assert (got[axis]["height"], got[axis]["width"]) == expect.shape
    assert got["axial"]["letters"] == {"left": "R", "right": "L", "top": "A", "bottom": "P"}
    c.close()


# ---- starting and stopping -------------------------------------------------------------------


def test_close_stops_the_server():
    v = voxray.view(voxray.datasets.phantom("ct", 16))
    assert http_get(v, "/")[0] == 200
    v.close()
    with pytest.raises(OSError):
        http_get(v, "/")


def test_a_host_other_than_loopback_is_warned_about():
    with pytest.warns(UserWarning, match="listens on 0.0.0.0"):
        v = voxray.viewer.Viewer(voxray.datasets.phantom("ct", 16), host="0.0.0.0")
    v._sock.close()


def test_voxray_view_prints_the_url_and_stops_cleanly_on_ctrl_c():
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(
        [sys.executable, "-m", "voxray", "view", "phantom:ct:24", "--no-browser"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=Path(__file__).parent,
    )
    try:
        line = p.stdout.readline().strip()
        assert line.startswith("voxray view: http://127.0.0.1:") and "?token=" in line, line
        url = line.split(": ", 1)[1]
        port = int(url.split(":")[2].split("/")[0])
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        c.request("GET", url.split(str(port), 1)[1])
        assert c.getresponse().status == 200
        c.close()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert "stopped" in err and "Traceback" not in err


def test_cancelling_a_render_raises_cancelled():
    vol = voxray.datasets.phantom("ct", 32)
    token = voxray.CancelToken()
    token.cancel()
    with pytest.raises(voxray.Cancelled):
        voxray.render(vol, size=(64, 64), cancel=token)
    with pytest.raises(voxray.Cancelled):
        list(voxray.render_progressive(vol, size=(64, 64), cancel=token))
    with pytest.raises(TypeError, match="CancelToken"):
        voxray.render(vol, size=(64, 64), cancel=True)


def test_a_camera_rebuilt_from_its_dict_is_the_same_camera():
    # (a saved view's camera renders bit for bit as the viewer's did)
    vol = voxray.datasets.phantom("ct", 24)
    for k in range(50):
        cam = voxray.Camera.orbit(vol, azimuth=7.3 * k, elevation=3.1 * k - 80, roll=k)
        d = cam.to_dict()
        assert voxray.Camera(**d).to_dict() == d
    # an up that is not orthogonal to the view is still made so
    c = voxray.Camera((0, 0, 10), (0, 0, 0), (0, 1, 1))
    assert c.view_up == pytest.approx((0, 1, 0))


def test_srgb8_is_the_curve_rounded_half_to_even():
    x = np.concatenate([np.linspace(-0.1, 1.1, 100_003), [np.nan, np.inf, -np.inf, 0.0031308]])
    x = x.astype(np.float32)
    f = np.clip(np.nan_to_num(x.astype(np.float64), nan=0.0), 0, 1)
    curve = np.where(f <= 0.0031308, 12.92 * f, 1.055 * f ** (1 / 2.4) - 0.055)
    want = np.rint(curve * 255).astype(np.uint8)
    got = voxray.to_srgb8(np.repeat(x[None, :, None], 3, axis=2))[0, :, 0]
    assert np.array_equal(got, want)


def test_the_volume_texture_is_served_whole_or_downsampled_to_fit(viewer):
    vol = voxray.datasets.phantom("ct", 48)
    status, _, body = http_get(viewer, "/volume")
    assert status == 200
    h, data = unpack(body)
    assert h["format"] == "r16f" and h["dims"] == [48, 48, 48] and h["factor"] == 1
    texels = np.frombuffer(data, np.float16).reshape(48, 48, 48)
    assert np.array_equal(texels.astype(np.float64), vol.array)  # (int16 within ±2048: exact)
    status, _, body = http_get(viewer, "/volume?max=20")
    h, data = unpack(body)
    assert h["factor"] == 3 and h["dims"] == [16, 16, 16] and len(data) == 16**3 * 2
    means = vol.array[:3, :3, :3].mean()
    assert np.frombuffer(data, np.float16)[0] == np.float16(means)
    # a block's texel sits at its centre: one voxel on from the first, for blocks of three
    assert h["origin"] == [float(o) + 1.0 for o in vol.origin]
    _, _, body = http_get(viewer, f"/volume?budget={1 << 16}")
    h, data = unpack(body)
    assert len(data) <= 1 << 16 and h["factor"] == 2
    for bad in ("max=zero", "max=1", "budget=-1"):
        assert http_get(viewer, f"/volume?{bad}")[0] == 400


def test_a_partial_texture_block_repeats_the_edge_on_every_axis():
    from voxray.viewer.dataset import Dataset

    a = np.arange(5 * 4 * 7, dtype=np.int16).reshape(5, 4, 7) * 3
    h, data = Dataset(voxray.Volume(a)).texture(max_size=3)  # (factor 3: blocks cut short)
    assert h["factor"] == 3 and h["dims"] == [3, 2, 2]
    texels = np.frombuffer(data, np.float16).reshape(2, 2, 3)
    padded = np.pad(a.astype(np.float64), ((0, 1), (0, 2), (0, 2)), mode="edge")
    want = padded.reshape(2, 3, 2, 3, 3, 3).mean(axis=(1, 3, 5))
    assert np.array_equal(texels, want.astype(np.float16))
