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
from .paths import output_path
from .render import render

ATTRIBUTION = {
    "phantom": "Built-in procedural CT phantom (voxray).",
}


def _volume(data, hints):
    if not data:
        return datasets.phantom("ct", 160), "built-in CT phantom (160³, 1 mm, HU)"
    vol = load(data, **{k: v for k, v in hints.items() if v is not None})
    return vol, str(data)


def run_demo(
    out, data=None, size=(512, 512), *, overwrite=False, parents=False, hints=None
) -> list[Path]:
    """Renders the course exercise into the folder `out` with an ``index.html`` showing it:
    on the built-in phantom, or on `data` (a path, loaded with the loader `hints`). Files
    already there are replaced only with `overwrite`; a missing parent folder is made only
    with `parents`."""
    out = Path(out)
    hints = hints or {}
    page = (
        output_path(out / "index.html", overwrite=overwrite, parents=True) if out.is_dir() else None
    )
    if page is None:
        output_path(out, parents=parents)
        out.mkdir()
        page = out / "index.html"
    vol, label = _volume(data, hints)
    print(vol)
    for k, v in vol.info().items():
        print(f"  {k:10s} {v}")
    # (a patient's data from the front, turned a little and seen from slightly above; the
    # phantom, which has no patient frame, from below and the side)
    if vol.patient:
        cam = Camera.orbit(vol, azimuth=30, elevation=15, zoom=1.6)
    else:
        cam = Camera.orbit(vol, azimuth=20, elevation=-60, zoom=1.3 if not data else 2.0)
    views = exercise_views(vol, cam, size)
    written = []
    rows = []
    for name, title, kw in views:
        t0 = time.perf_counter()
        img = render(vol, **kw)
        dt = time.perf_counter() - t0
        save_image(img, out / name, overwrite=overwrite)
        written.append(out / name)
        params = {k: (v if not isinstance(v, Camera) else v.to_dict()) for k, v in kw.items()}
        rows.append((name, title, params, dt))
        print(f"wrote {out / name} in {dt * 1000:.0f} ms")
    page.write_text(_page(label, vol, rows))
    print(f"wrote {page}")
    return written + [page]


SKIN_HU = -400.0


def exercise_views(vol, cam, size):
    """The course exercise: (a) a Lambert-shaded skin iso-surface, (b) a DVR whose two
    transfer functions classify bone and skin, (c) a MIP."""
    if vol.unit == "HU":
        iso, tf, what = SKIN_HU, "ct-bone-skin", f"skin at {SKIN_HU:g} HU"
    else:
        # (Otsu's threshold between background and object, which `auto` also starts at: 30 %
        # of the range, as before, lies in the background of data whose background is not
        # the minimum, and the surface was the volume's box)
        from .transfer import auto

        iso = auto(vol).opacity[1][0]
        tf = "mr-default" if vol.modality == "MR" else "auto"
        what = f"iso-value {iso:g} (Otsu's threshold)"
    return [
        (
            "a_skin_iso.png",
            f"(a) Lambert-shaded iso-surface, {what}",
            dict(
                mode="iso",
                iso=iso,
                iso_colors=[(0.93, 0.78, 0.68)],
                shading="lambert",
                camera=cam,
                size=size,
            ),
        ),
        (
            "b_dvr_bone_skin.png",
            f"(b) DVR with two transfer functions ({tf}), Blinn–Phong shaded",
            dict(mode="dvr", tf=tf, shading="phong", camera=cam, size=size),
        ),
        ("c_mip.png", "(c) Maximum intensity projection", dict(mode="mip", camera=cam, size=size)),
    ]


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
