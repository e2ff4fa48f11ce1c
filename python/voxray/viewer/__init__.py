"""``voxray view`` and :func:`voxray.view`: a volume explored in the browser, rendered by the
engine where the data lives (see ``app`` for the server, ``session`` for a client's renders,
``protocol`` for the messages, ``web/`` for the page)."""

from __future__ import annotations

import socket
import sys
import threading
import warnings
import webbrowser

from ..settings import RenderSettings
from ..volume import Volume
from .app import create_app, new_token
from .dataset import Dataset
from .session import Session

__all__ = ["Viewer", "view"]


class Viewer:
    """A running viewer: ``.url`` (with its token), ``.close()``; a context manager."""

    def __init__(
        self,
        volume,
        settings=None,
        *,
        host="127.0.0.1",
        port=0,
        name="volume",
        viewer=None,
        source="the saved view",
    ):
        """`settings` and `viewer` (a saved view's ``viewer`` entry: its mode and slices) are
        where every client starts; `source` names them in errors."""
        import uvicorn

        if not isinstance(volume, Volume):
            volume = Volume(volume)
        if host not in ("127.0.0.1", "localhost", "::1"):
            warnings.warn(
                f"the viewer listens on {host}: anyone who can reach it and has the URL's "
                "token can see the data",
                stacklevel=3,
            )
        self.token = new_token()
        self.dataset = Dataset(volume, name)
        if viewer:
            # (checked once here, so that a bad entry is refused at start, not per client)
            try:
                Session(self.dataset, None, None, settings or RenderSettings(), viewer)
            except ValueError as e:
                raise ValueError(f"{source}: {e}") from None
        self.app = create_app(self.dataset, self.token, settings, viewer)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.socket(family, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._sock.bind((host, int(port)))
        except OSError as e:
            self._sock.close()
            raise OSError(f"the viewer cannot listen on {host}:{port} ({e.strerror})") from None
        self._sock.listen(128)
        self.host, self.port = host, self._sock.getsockname()[1]
        shown = f"[{host}]" if ":" in host else host
        self.url = f"http://{shown}:{self.port}/?token={self.token}"
        config = uvicorn.Config(
            self.app,
            log_level="warning",
            ws="websockets-sansio",
            lifespan="off",
            timeout_graceful_shutdown=2,
            ws_per_message_deflate=False,  # (the frames are PNG and JPEG already)
        )
        self._server = uvicorn.Server(config)
        self._thread = None

    def serve_forever(self) -> None:
        """Serves in this thread until Ctrl-C (or :meth:`close` from another thread)."""
        self._server.run(sockets=[self._sock])

    def start(self) -> Viewer:
        """Serves in a background thread; returns once the server accepts connections."""
        self._thread = threading.Thread(target=self.serve_forever, daemon=True, name="voxray-view")
        self._thread.start()
        while not self._server.started and self._thread.is_alive():
            self._thread.join(0.01)
        if not self._server.started:
            raise RuntimeError("the viewer's server did not start")
        return self

    def close(self) -> None:
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(10)
            self._thread = None
        self._sock.close()

    def open_browser(self) -> bool:
        """Opens the URL in a browser, where this machine has one."""
        try:
            webbrowser.get()
        except webbrowser.Error:
            return False
        return webbrowser.open(self.url)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        return f"voxray.Viewer({self.url})"


def view(
    volume,
    settings: RenderSettings | None = None,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    browser: bool = False,
    name: str | None = None,
    viewer: dict | None = None,
    **options,
) -> Viewer:
    """Opens `volume` in the browser viewer, served from a background thread: returns the
    running :class:`Viewer` (``.url``, ``.close()``). Every client starts from `settings` with
    `options` (fields of :class:`voxray.RenderSettings`) over them; ``browser=True`` opens the
    URL in this machine's browser; `name` is what the page calls the data; `viewer` a saved
    view's viewer entry (``RenderSettings.read_view`` gives both)."""
    s = settings if settings is not None else RenderSettings()
    if options:
        s = s.replace(**options)
    v = Viewer(volume, s, host=host, port=port, name=name or "volume", viewer=viewer).start()
    if browser:
        v.open_browser()
    print(f"voxray view: {v.url}", file=sys.stderr)
    return v
