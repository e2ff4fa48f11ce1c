"""One client of the viewer: its own view (settings, crosshair), and the renders it asks for,
the newest always winning.

Frames: while the user drags (``interactive``), the coarsest level of ``render_progressive``
only, as JPEG; when the user stops, that level and then the exact frame (PNG). A newer input
cancels the render in flight (the engine's cancellation) and a frame already stale when ready is
dropped, so a flood of camera messages gets frames for the latest one. Renders run in worker
threads (the engine releases the GIL and shares one thread pool), so a client never waits for
another's render or for another's slow socket.
"""

from __future__ import annotations

import asyncio
import itertools
import json

import numpy as np
from anyio import to_thread

from ..colormaps import to_display8
from ..errors import Cancelled, VoxrayError
from ..image import png_bytes, to_srgb8
from ..mesh import iso_mesh_image
from ..mpr import box_polygon, project
from ..render import (
    CancelToken,
    accumulates,
    coarse_settings,
    path_passes,
    render,
    render_progressive,
)
from ..settings import CLASSIFICATIONS, INTERPOLATIONS, OPTICAL_MODELS, REFINEMENTS, RenderSettings
from ..shading import SHADINGS
from ..slicing import POSITION_AXIS, make_plane
from ..slicing import slice as slice_volume
from ..transfer import resolve
from . import protocol
from .dataset import Dataset
from .frames import encode, pack

# the coarse level while dragging: 1/16 of the pixels, a 4× step (the walk through the
# macrocells does not shrink with them: about 1/10 of the exact frame's time)
COARSE = 4
MPR_AXES = ("axial", "coronal", "sagittal")
PROJECTIONS = ("mip", "minip", "average")


class Session:
    def __init__(
        self, dataset: Dataset, send_text, send_bytes, settings: RenderSettings, viewer=None
    ):
        self.data = dataset
        self._send_text, self._send_bytes = send_text, send_bytes
        vol = dataset.volume
        if settings.camera is None:
            settings = settings.replace(camera=dataset.home(settings.view))
        if settings.iso is None:
            settings = settings.replace(iso=dataset.default_iso)
        self.settings = settings
        self.view_mode = settings.mode
        self.home = settings.camera
        centre = vol.index_to_world((np.asarray(vol.dims) - 1) / 2.0)
        self.point = tuple(float(x) for x in centre)
        self.window, self.level = dataset.window, dataset.level
        self.slice_interpolation = "trilinear"
        self.exact = None  # (settings, view_mode, image) of the last exact frame
        self.engine_on = True  # (off: the page draws every frame on its GPU)
        self._dvr_tf = None  # (the DVR's transfer function, kept while a projection shows)
        self.frames_sent = 0
        self._generation = 0
        self._interactive = False
        self._previewed = None  # (the view whose coarse frame was sent last)
        self._token: CancelToken | None = None
        self._wake = asyncio.Event()
        self._mpr_generation = 0
        self._mpr_wake = asyncio.Event()
        if viewer:
            self._restore(viewer)

    def _restore(self, viewer: dict) -> None:
        """A saved view's ``viewer`` entry: its mode (``mesh`` among them) and its slices."""
        mode = viewer.get("view_mode")
        if mode:
            self.settings, _ = protocol.settings(self.settings, {"view_mode": mode})
            self.view_mode = mode
        mpr = viewer.get("mpr")
        if mpr is not None and not isinstance(mpr, dict):
            raise protocol.ProtocolError(f"the view's mpr must be a mapping, got {mpr!r}")
        self._set_mpr(mpr or {})

    # ---- messages -------------------------------------------------------------------------

    def hello(self) -> dict:
        return {
            "type": "info",
            "volume": self.data.info(),
            "histogram": self.data.histogram(),
            "presets": self.data.presets(),
            "state": self._state(),
            "editor_tf": self._editor_tf(),
            "choices": {
                "shading": list(SHADINGS),
                "interpolation": list(INTERPOLATIONS),
                "optical_model": list(OPTICAL_MODELS),
                "classification": list(CLASSIFICATIONS),
                "refinement": list(REFINEMENTS),
            },
            "home": self.home.to_dict(),
            "mpr": self._mpr_state(),
            "limits": {"max_size": protocol.MAX_SIZE, "max_message": protocol.MAX_MESSAGE},
        }

    async def handle(self, raw) -> None:
        """Acts on one message; a bad one gets an ``error`` reply (the session lives on)."""
        try:
            msg = protocol.parse(raw)
            await getattr(self, "_on_" + msg["type"])(msg)
        except (protocol.ProtocolError, VoxrayError, ValueError, TypeError) as e:
            await self._send_text(json.dumps({"type": "error", "message": str(e)}))

    async def _on_camera(self, msg):
        cam = protocol.camera(msg.get("camera"))
        self.settings = self.settings.replace(camera=cam)
        self._request(msg.get("interactive", False))

    async def _on_settings(self, msg):
        changes = msg.get("settings")
        self.settings, mode = protocol.settings(self.settings, changes)
        if mode is not None:
            self.view_mode = mode
        elif self.view_mode != "mesh" or self.settings.mode != "iso":
            self.view_mode = self.settings.mode
        # (a projection with a transfer function is coloured by it, and its window does
        # nothing: the viewer's projections are grey, the DVR's function kept for its return)
        if self.settings.mode in PROJECTIONS and self.settings.tf is not None:
            self._dvr_tf = self.settings.tf
            self.settings = self.settings.replace(tf=None)
        elif self.settings.mode == "dvr" and self._dvr_tf is not None:
            if "tf" not in (changes or {}):
                self.settings = self.settings.replace(tf=self._dvr_tf)
            self._dvr_tf = None
        self._request(msg.get("interactive", False))

    async def _on_engine(self, msg):
        on = msg.get("on")
        if not isinstance(on, bool):
            raise protocol.ProtocolError(f"engine needs on: true or false, got {on!r}")
        self.engine_on = on
        if on:
            self._request(False)

    async def _on_load(self, msg):
        state = msg.get("state")
        if not isinstance(state, dict):
            raise protocol.ProtocolError("load needs a state: a saved view's mapping")
        try:
            s, viewer = RenderSettings.from_view(state, "state")
        except (TypeError, ValueError) as e:
            raise protocol.ProtocolError(str(e)) from None
        self.settings = s.replace(camera=s.camera or self.data.home(s.view))
        self.view_mode = s.mode
        self._restore(viewer)
        self._mpr_generation += 1
        self._mpr_wake.set()
        await self._send_text(self._state_message())
        self._request(False)

    async def _on_state(self, msg):
        await self._send_text(self._state_message())

    async def _on_screenshot(self, msg):
        """The exact frame of the current view, encoded as `voxray render --view` writes it."""
        s, mode = self.settings, self.view_mode
        if self.exact is not None and self.exact[0] == s and self.exact[1] == mode:
            image = self.exact[2]
        else:
            image = await to_thread.run_sync(self._render, s, mode, 1, None)
        png = await to_thread.run_sync(png_bytes, image)
        header = {"kind": "screenshot", "width": s.size[0], "height": s.size[1]}
        header["state"] = self._state_of(s, mode, self._mpr_state())
        await self._send_bytes(pack(header, png))

    def _set_mpr(self, msg) -> None:
        if "point" in msg:
            self.point = protocol.point(msg["point"])
        for name in ("window", "level"):
            if name in msg:
                setattr(self, name, protocol.window(name, msg[name]))
        if "interpolation" in msg:
            if msg["interpolation"] not in ("nearest", "trilinear"):
                raise protocol.ProtocolError("the slices' interpolation is nearest or trilinear")
            self.slice_interpolation = msg["interpolation"]

    async def _on_mpr(self, msg):
        self._set_mpr(msg)
        self._mpr_generation += 1
        self._mpr_wake.set()
        self._request(self._interactive)  # (the 3D view's plane outlines follow)

    def _state(self) -> dict:
        """The saved view: the render settings, and under ``viewer`` what only the viewer
        reads (its mode, the crosshair and the slices' window)."""
        return self._state_of(self.settings, self.view_mode, self._mpr_state())

    @staticmethod
    def _state_of(s: RenderSettings, view_mode: str, mpr: dict | None = None) -> dict:
        d = s.to_dict()
        d["viewer"] = {"view_mode": view_mode, **({"mpr": mpr} if mpr else {})}
        return d

    def _editor_tf(self) -> list:
        """The 1D functions the editor shows, in the volume's values ([] for a 2D one)."""
        return [t.to_dict() for t in resolve(self.settings.tf, self.data.volume)[0]]

    def _state_message(self) -> str:
        return json.dumps({"type": "state", "state": self._state(), "editor_tf": self._editor_tf()})

    def _mpr_state(self) -> dict:
        return {
            "point": list(self.point),
            "window": self.window,
            "level": self.level,
            "interpolation": self.slice_interpolation,
        }

    # ---- the 3D view ------------------------------------------------------------------------

    def _request(self, interactive: bool) -> None:
        self._generation += 1
        self._interactive = interactive
        if self._token is not None:
            self._token.cancel()
        if self.engine_on:
            self._wake.set()

    async def render_loop(self) -> None:
        while True:
            await self._wake.wait()
            self._wake.clear()
            try:
                await self._frames()
            except Exception as e:  # (reported, and the next input is served: never a dead view)
                await self._send_text(json.dumps({"type": "error", "message": f"render: {e}"}))

    async def _frames(self) -> None:
        """The frames of the latest input: a coarse level, then (when still) the exact one."""
        gen, s, mode = self._generation, self.settings, self.view_mode
        key = (mode, json.dumps(s.to_dict(), sort_keys=True))
        # (a jump to a new still view gets a coarser placeholder: it is replaced at once)
        levels = (COARSE,) if self._interactive else (2 * COARSE, 1)
        if max(s.size) <= 2 * COARSE * 16:  # (a small view: its exact frame is quick)
            levels = levels[:1] if self._interactive else (1,)
        elif not self._interactive and key == self._previewed:
            levels = (1,)  # (the end of a drag: this view's coarse frame is on screen)
        # (the plane outlines, and a coarse frame's encoding and sending, go on beside
        # the next level's render, which has the cores: off the exact frame's path)
        planes = asyncio.create_task(to_thread.run_sync(self._plane_outlines, s, self.point))
        sending = None
        for level in levels:
            if gen != self._generation:
                break
            token = self._token = CancelToken()
            try:
                if level == 1 and accumulates(s):
                    await self._accumulate(gen, s, mode, planes, sending, token)
                    return  # (its frames are sent)
                image = await to_thread.run_sync(self._render, s, mode, level, token)
            except Cancelled:
                break
            except (VoxrayError, ValueError, TypeError, RuntimeError) as e:
                await self._send_text(json.dumps({"type": "error", "message": str(e)}))
                break
            if gen != self._generation:
                break  # (stale: a newer input came while it rendered)
            if level == 1:
                self.exact = (s, mode, image)
                if sending is not None:
                    await sending  # (the coarse frame goes first)
                await self._send_frame(gen, s, mode, level, image, await planes)
            else:
                sending = asyncio.create_task(
                    self._send_frame(gen, s, mode, level, image, await planes)
                )
                self._previewed = key
        if sending is not None:
            await sending

    async def _accumulate(self, gen, s: RenderSettings, mode: str, planes, sending, token) -> None:
        """Multiple scattering while the view is still: `render_progressive`'s passes of 1, 1,
        2, 4, … paths a pixel, each frame the mean of all the paths so far, the last `render`'s
        image (to float rounding; a screenshot renders it anew, exactly)."""
        vol, total = self.data.volume, s.samples_per_pixel
        passes = render_progressive(vol, levels=(1,), settings=s, progress=False, cancel=token)
        for done in itertools.accumulate(path_passes(total)):
            _, mean = await to_thread.run_sync(next, passes)
            if gen != self._generation:
                return
            if sending is not None:
                await sending  # (the coarse frame goes first)
                sending = None
            await self._send_frame(
                gen, s, mode, 1, mean, await planes, paths=(done, total), exact=done == total
            )

    async def _send_frame(self, gen, s, mode, level, image, planes, paths=None, exact=None) -> None:
        exact = level == 1 if exact is None else exact
        fmt = "png" if level == 1 else "jpeg"
        payload = await to_thread.run_sync(lambda: encode(to_srgb8(image), fmt))
        if gen != self._generation and not exact:
            return  # (a coarse frame already stale)
        header = {
            "kind": "frame",
            "seq": gen,
            "level": level,
            "exact": exact,
            "mode": mode,
            "format": fmt,
            "width": s.size[0],
            "height": s.size[1],
            "camera": s.camera.to_dict(),
            "planes": planes,
            "empty": bool(exact and not image[..., 3].any()),
        }
        if paths is not None:
            header["paths"] = list(paths)  # (the paths a pixel so far, and in all)
        await self._send_bytes(pack(header, payload))
        self.frames_sent += 1

    def _render(self, s: RenderSettings, mode: str, level: int, token) -> np.ndarray:
        vol = self.data.volume
        coarse = s if level == 1 else coarse_settings(s, vol, level)
        if mode == "mesh":
            iso = s.iso if np.isscalar(s.iso) else s.iso[0]
            return iso_mesh_image(self.data.mesh(iso), coarse)
        return render(vol, settings=coarse, progress=False, cancel=token)

    def _plane_outlines(self, s: RenderSettings, point) -> dict:
        """Where the three slice planes through `point` cut the volume's box, in the frame's
        pixels / size."""
        w, h = s.size
        out = {}
        for axis in MPR_AXES:
            plane = make_plane(self.data.volume, axis, position=point[POSITION_AXIS[axis]])
            poly = box_polygon(self.data.volume, plane)
            if len(poly):
                px = project(s.camera, poly, (w, h))
                if np.isfinite(px).all():
                    out[axis] = [[float(x) / w, float(y) / h] for x, y in px]
        return out

    # ---- the slices ----------------------------------------------------------------------

    async def mpr_loop(self) -> None:
        self._mpr_wake.set()  # (the first slices without asking)
        while True:
            await self._mpr_wake.wait()
            self._mpr_wake.clear()
            gen = self._mpr_generation
            for axis in MPR_AXES:
                if gen != self._mpr_generation:
                    break
                try:
                    header, png = await to_thread.run_sync(self._slice, axis)
                except (VoxrayError, ValueError) as e:
                    await self._send_text(json.dumps({"type": "error", "message": str(e)}))
                    break
                await self._send_bytes(pack(header, png))

    def _slice(self, axis: str):
        vol = self.data.volume
        k = POSITION_AXIS[axis]
        pos = self.point[k]
        plane = make_plane(vol, axis, position=pos)
        vals = slice_volume(
            vol,
            axis,
            position=pos,
            interpolation=self.slice_interpolation,
            window=self.window,
            level=self.level,
        )
        grey = to_display8(vals)
        header = {
            "kind": "slice",
            "axis": axis,
            "point": list(self.point),
            "centre": plane.centre.tolist(),
            "u": plane.u.tolist(),
            "v": plane.v.tolist(),
            "pixel": list(plane.pixel),
            "width": plane.size[0],
            "height": plane.size[1],
            "letters": plane.letters(),
            "window_level": [self.window, self.level],
        }
        return header, encode(grey, "png")
