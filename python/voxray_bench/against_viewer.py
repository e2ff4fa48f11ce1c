"""``voxray bench --viewer``: the viewer's server driven through its WebSocket as the page drives
it, beside ``voxray.render`` of the same frames in the same run. Per scene and round, a new view
twice over: as the end of a drag (an interactive camera message, answered by a coarse frame,
then the same camera still, answered by the exact frame) and as a jump (one still camera
message: a coarse frame, then the exact one). Reported: the engine's frame time; the time
from a message to the first (coarse) frame and to the exact frame; and the two ratios the
viewer is held to, exact ÷ engine (encoding and transport; ≤ 1.2) and first ÷ exact (≤ 1/5).

The server runs in a process of its own, as ``voxray view`` does, so that this client's threads
do not share its interpreter (and its lock) any more than a browser's would."""

from __future__ import annotations

import json
import multiprocessing
import statistics
import time

from websockets.sync.client import connect

from voxray import Camera, RenderSettings, render
from voxray.viewer import Viewer
from voxray.viewer.frames import unpack

from .scenes import scenes


def _frames(ws, cam: dict, interactive=False):
    """Sends `cam`; seconds until its first frame and until its exact frame arrive (its
    coarse frame only, for an interactive message)."""
    ws.send(json.dumps({"type": "camera", "camera": cam, "interactive": interactive}))
    t0 = time.perf_counter()
    first = None
    while True:
        m = ws.recv(timeout=120)
        if isinstance(m, str):
            d = json.loads(m)
            if d["type"] == "error":
                raise RuntimeError(f"the viewer refused the camera: {d['message']}")
            continue
        h, _ = unpack(m)
        if h["kind"] != "frame" or h["camera"] != cam:
            continue
        t = time.perf_counter() - t0
        first = t if first is None else first
        if h["exact"] or interactive:
            return first, t


def _serve(which, data, phantom_size, name, size, ready, stop):
    """The child: the scene's volume in a viewer, until `stop` is set."""
    scene = next(s for s in scenes(which, data, phantom_size) if s["name"] == name)
    s = RenderSettings(tf=scene["tf"], size=(size, size), step=scene["step"])
    with Viewer(scene["volume"], s).start() as v:
        ready.put((v.port, v.token))
        stop.wait()


def run_viewer(which, data, size, repeat, phantom_size) -> list[dict]:
    rows = []
    print(f"\nviewer (voxray view's server over its WebSocket, {size}², DVR; beside voxray.render)")
    for scene in scenes(which, data, phantom_size):
        vol = scene["volume"]
        s = RenderSettings(tf=scene["tf"], size=(size, size), step=scene["step"])
        cams = [
            Camera.orbit(vol, azimuth=20 + 5 * k, elevation=-60, zoom=scene["zoom"])
            for k in range(repeat + 1)
        ]
        jumps = [
            Camera.orbit(vol, azimuth=-20 - 5 * k, elevation=30, zoom=scene["zoom"])
            for k in range(repeat + 1)
        ]
        t = {k: [] for k in ("engine", "drag_first", "drag_exact", "jump_first", "jump_exact")}
        ctx = multiprocessing.get_context("spawn")
        ready, stop = ctx.Queue(), ctx.Event()
        args = (which, data, phantom_size, scene["name"], size, ready, stop)
        server = ctx.Process(target=_serve, args=args, daemon=True)
        server.start()
        try:
            port, token = ready.get(timeout=300)
            url = f"ws://127.0.0.1:{port}/ws?token={token}"
            with connect(url, max_size=None, open_timeout=60) as ws:
                for k, cam in enumerate(cams):
                    # (interleaved: the engine's frame, then the viewer's of the same view as
                    # the end of a drag, then of the next view as a jump)
                    t0 = time.perf_counter()
                    render(vol, settings=s.replace(camera=cam), progress=False)
                    te = time.perf_counter() - t0
                    d = cam.to_dict()
                    df, _ = _frames(ws, d, interactive=True)
                    _, dx = _frames(ws, d)
                    jf, jx = _frames(ws, jumps[k].to_dict())
                    if k > 0:  # (the first round builds the volume's structures)
                        for name, x in zip(t, (te, df, dx, jf, jx), strict=True):
                            t[name].append(x)
        finally:
            stop.set()
            server.join(30)
        ms = {k: 1000 * statistics.median(v) for k, v in t.items()}
        row = dict(scene=scene["name"], **{f"{k}_ms": v for k, v in ms.items()})
        for flow in ("drag", "jump"):
            row[f"{flow}_exact_over_engine"] = statistics.median(
                x / e for x, e in zip(t[f"{flow}_exact"], t["engine"], strict=True)
            )
            row[f"{flow}_first_over_exact"] = statistics.median(
                f / x for f, x in zip(t[f"{flow}_first"], t[f"{flow}_exact"], strict=True)
            )
        rows.append(row)
        print(f"  {scene['name']:16s} engine {ms['engine']:6.1f} ms", flush=True)
        for flow, what in (("drag", "end of a drag"), ("jump", "a jump     ")):
            print(
                f"    {what}: first frame {ms[flow + '_first']:5.1f} ms "
                f"({row[flow + '_first_over_exact']:.2f} of exact; target ≤ 0.20), exact "
                f"{ms[flow + '_exact']:6.1f} ms ({row[flow + '_exact_over_engine']:.2f}× engine; "
                "target ≤ 1.20)",
                flush=True,
            )
    return rows
