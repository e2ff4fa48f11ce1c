"""The viewer's server: a Starlette app that serves the browser client (``web/``) and one
WebSocket per client, behind a token.

Security: every HTTP and WebSocket request carries the server's random 128-bit token (the
``token`` query parameter, or the cookie the page's first request sets, so that the page's
own modules and images load); a wrong or missing one gets 403. Only the client's own files
are served, from a list made at start (no path is ever joined to the web root), and a
WebSocket from another origin is refused.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import mimetypes
import secrets
from http.cookies import SimpleCookie
from pathlib import Path
from urllib.parse import parse_qs

from anyio import to_thread
from starlette.applications import Starlette
from starlette.responses import FileResponse, PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..settings import RenderSettings
from .dataset import TEXTURE_BUDGET, Dataset
from .frames import pack
from .session import Session

COOKIE = "voxray_token"


def web_root() -> Path:
    """The browser client: ``voxray/web`` (the checkout's ``web/`` links to it)."""
    root = Path(__file__).resolve().parent.parent / "web"
    if not (root / "index.html").is_file():
        raise FileNotFoundError(f"{root}: voxray's browser client (index.html) is missing")
    return root


def _static_files(root: Path) -> dict[str, Path]:
    """URL path → file, for every regular file under `root` (made once, at start)."""
    files = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and not p.is_symlink() and not p.name.startswith("."):
            files["/" + p.relative_to(root).as_posix()] = p
    files["/"] = root / "index.html"
    return files


class TokenGuard:
    """ASGI middleware: 403 for any request without the token; sets the cookie on the page."""

    def __init__(self, app, token: str):
        self.app, self.token = app, token

    def _token_of(self, scope) -> str | None:
        q = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        if "token" in q:
            return q["token"][-1]
        for k, v in scope.get("headers", []):
            if k == b"cookie":
                c = SimpleCookie()
                try:
                    c.load(v.decode("latin-1"))
                except Exception:  # (a malformed cookie header is as good as none)
                    return None
                if COOKIE in c:
                    return c[COOKIE].value
        return None

    def _ok(self, scope) -> bool:
        t = self._token_of(scope)
        return t is not None and hmac.compare_digest(t.encode(), self.token.encode())

    async def __call__(self, scope, receive, send):
        kind = scope["type"]
        if kind == "lifespan":
            return await self.app(scope, receive, send)
        if kind == "websocket" and (not self._ok(scope) or not _same_origin(scope)):
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008})  # (before accept: HTTP 403)
            return
        if kind == "http" and not self._ok(scope):
            return await PlainTextResponse("403: a valid token is required", 403)(
                scope, receive, send
            )
        return await self.app(scope, receive, send)


def _same_origin(scope) -> bool:
    headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope.get("headers", [])}
    origin = headers.get("origin")
    if origin is None:  # (not a browser: the token alone decides)
        return True
    host = headers.get("host", "")
    return origin.split("://", 1)[-1].rstrip("/") == host


def create_app(
    dataset: Dataset, token: str, settings: RenderSettings | None = None, viewer: dict | None = None
):
    """The ASGI app for `dataset`; each WebSocket client starts from `settings` and a saved
    view's `viewer` entry (its mode and slices)."""
    files = _static_files(web_root())
    settings = settings or RenderSettings()

    async def static(request):
        path = request.url.path
        f = files.get(path)
        if f is None:
            return PlainTextResponse("404: not found", 404)
        kind = mimetypes.guess_type(f.name)[0] or "application/octet-stream"
        if f.suffix == ".js":
            kind = "text/javascript"
        r = FileResponse(f, media_type=kind, headers={"Cache-Control": "no-store"})
        if path in ("/", "/index.html") and "token" in request.query_params:
            r.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        return r

    async def texture(request):
        """The opened dataset as the page's 3D texture (see ``Dataset.texture``)."""
        try:
            max_size = int(request.query_params.get("max", 2048))
            budget = int(request.query_params.get("budget", TEXTURE_BUDGET))
        except ValueError:
            return PlainTextResponse("400: max and budget are integers", 400)
        if not (16 <= max_size <= 1 << 15 and 1 << 16 <= budget <= 4 << 30):
            return PlainTextResponse("400: max in 16 … 32768, budget in 64 KiB … 4 GiB", 400)
        header, data = await to_thread.run_sync(dataset.texture, max_size, budget)
        return Response(pack(header, data), media_type="application/octet-stream")

    async def socket(ws: WebSocket):
        await ws.accept()
        lock = asyncio.Lock()  # (one message at a time on the wire)

        async def send_text(t):
            async with lock:
                await ws.send_text(t)

        async def send_bytes(b):
            async with lock:
                await ws.send_bytes(b)

        session = Session(dataset, send_text, send_bytes, settings, viewer)
        await send_text(json.dumps(session.hello()))
        tasks = [
            asyncio.create_task(session.render_loop()),
            asyncio.create_task(session.mpr_loop()),
        ]
        session._request(False)  # (the first frame without asking)
        try:
            while True:
                m = await ws.receive()
                if m["type"] == "websocket.disconnect":
                    break
                raw = m.get("text") if m.get("text") is not None else m.get("bytes")
                await session.handle(raw)
        except WebSocketDisconnect:
            pass
        finally:
            if session._token is not None:
                session._token.cancel()
            for t in tasks:
                t.cancel()

    routes = [WebSocketRoute("/ws", socket), Route("/volume", texture)]
    routes += [Route(p, static) for p in files]
    app = Starlette(routes=routes)
    app.add_exception_handler(404, lambda request, exc: Response("404: not found", 404))
    return TokenGuard(app, token)


def new_token() -> str:
    """128 random bits, as 32 hexadecimal digits."""
    return secrets.token_hex(16)
