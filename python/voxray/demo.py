"""``voxray demo``: the course exercise, rendered and shown on one HTML page."""

from __future__ import annotations

import html
import json
import time
from pathlib import Path

from . import datasets
from .camera import Camera
from .image import save_image
from .io import load
from .render import render

ATTRIBUTION = {
    "phantom": "Built-in procedural CT phantom (voxray).",
}


def _volume(args):
    if not args.data:
        return datasets.phantom("ct", 160), "built-in CT phantom (160³, 1 mm, HU)"
    hints = {
        k: getattr(args, k, None)
        for k in ("dims", "dtype", "endian", "offset", "spacing", "series")
    }
    vol = load(args.data, **{k: v for k, v in hints.items() if v is not None})
    return vol, str(args.data)


def run_demo(args) -> list[Path]:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    vol, label = _volume(args)
    print(vol)
    for k, v in vol.info().items():
        print(f"  {k:10s} {v}")
    size = args.size
    cam = Camera.orbit(vol, azimuth=30, elevation=-60, zoom=1.3)
    views = [
        (
            "dvr_bone_skin.png",
            "DVR with two transfer functions: bone and skin",
            dict(mode="dvr", tf="ct-bone-skin", camera=cam, size=size),
        ),
        ("mip.png", "Maximum intensity projection", dict(mode="mip", camera=cam, size=size)),
    ]
    written = []
    rows = []
    for name, title, kw in views:
        t0 = time.perf_counter()
        img = render(vol, **kw)
        dt = time.perf_counter() - t0
        save_image(img, out / name)
        written.append(out / name)
        params = {k: (v if not isinstance(v, Camera) else v.to_dict()) for k, v in kw.items()}
        rows.append((name, title, params, dt))
        print(f"wrote {out / name} in {dt * 1000:.0f} ms")
    page = out / "index.html"
    page.write_text(_page(label, vol, rows))
    print(f"wrote {page}")
    return written + [page]


def _page(label, vol, rows) -> str:
    cards = "\n".join(
        f"<figure><img src='{html.escape(n)}' alt='{html.escape(t)}'><figcaption><b>{html.escape(t)}</b>"
        f" ({dt * 1000:.0f} ms)<pre>{html.escape(json.dumps(p, indent=1))}</pre></figcaption></figure>"
        for n, t, p, dt in rows
    )
    info = html.escape(json.dumps(vol.info(), indent=1))
    return f"""<!doctype html><meta charset="utf-8"><title>voxray demo</title>
<style>body{{font-family:system-ui,sans-serif;margin:2em;background:#111;color:#ddd}}
figure{{display:inline-block;margin:1em;vertical-align:top;max-width:540px}} img{{max-width:512px}}
pre{{font-size:11px;white-space:pre-wrap;color:#aaa}}</style>
<h1>voxray demo</h1><p>Data: {html.escape(label)}</p><details><summary>volume</summary><pre>{info}</pre></details>
{cards}
"""
