"""The pictures of ``voxray bench --images DIR``: each case's images side by side (voxray, VTK's
mappers, the 4×-finer reference) with their times and PSNR, and a chart of the times.

A table of ratios says how fast; whether the pictures are the same is better seen. Drawn with
Pillow only (a runtime dependency), so the figures need nothing the bench does not.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

INK = (235, 235, 235)
DIM = (150, 150, 150)
PAPER = (24, 24, 28)
# one colour per renderer, in the chart and its legend
COLOURS = {"voxray": (236, 160, 60), "VTK fixed-point": (90, 150, 220), "VTK GPU": (140, 200, 120)}


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # (Pillow built without FreeType: the fixed bitmap font)
        return ImageFont.load_default()


def contact_sheet(title: str, panels: list[tuple[str, str, np.ndarray]], path: Path) -> Path:
    """`panels` as (name, caption, uint8 (h, w, 3) image) in a row under `title`, to `path`."""
    if not panels:
        raise ValueError("no panels to draw")
    h, w = panels[0][2].shape[:2]
    pad, head, foot = 12, 34, 44
    sheet = Image.new("RGB", (pad + len(panels) * (w + pad), head + h + foot), PAPER)
    draw = ImageDraw.Draw(sheet)
    big, small = _font(18), _font(14)
    draw.text((pad, 8), title, fill=INK, font=big)
    for i, (name, caption, img) in enumerate(panels):
        x = pad + i * (w + pad)
        if img.shape[:2] != (h, w):
            raise ValueError(f"panel {name!r} is {img.shape[1]}×{img.shape[0]}, not {w}×{h}")
        sheet.paste(Image.fromarray(np.ascontiguousarray(img[..., :3])), (x, head))
        draw.text((x, head + h + 6), name, fill=INK, font=small)
        draw.text((x, head + h + 24), caption, fill=DIM, font=small)
    path = Path(path)
    sheet.save(path)
    return path


def times_chart(rows: list[dict], path: Path) -> Path:
    """A bar per renderer for each scene and case of the bench's `rows`: ms per frame on a log
    scale, VTK's bars labelled with how many times voxray's time they are."""
    if not rows:
        raise ValueError("no rows to chart")
    keys = [("voxray", "voxray_ms"), ("VTK fixed-point", "vtk_fixed_ms"), ("VTK GPU", "vtk_gpu_ms")]
    keys = [(n, k) for n, k in keys if any(k in r for r in rows)]
    label_w, bar_h, gap, left, width = 220, 16, 10, 12, 560
    height = 84 + len(rows) * (len(keys) * bar_h + gap) + 40
    img = Image.new("RGB", (left + label_w + width + 80, height), PAPER)
    draw = ImageDraw.Draw(img)
    big, small = _font(18), _font(13)
    draw.text((left, 10), "ms per frame (log scale; shorter is faster)", fill=INK, font=big)
    values = [r[k] for r in rows for _, k in keys if k in r and r[k] > 0]
    lo = 10 ** math.floor(math.log10(min(values)))
    hi = 10 ** math.ceil(math.log10(max(values)))
    span = math.log10(hi) - math.log10(lo) or 1.0
    x0 = left + label_w

    def x_of(ms: float) -> int:
        return x0 + int(width * (math.log10(ms) - math.log10(lo)) / span)

    # decades
    top, bottom = 70, height - 36
    d = lo
    while d <= hi * 1.0001:
        x = x_of(d)
        draw.line([(x, top), (x, bottom)], fill=(60, 60, 66))
        draw.text((x - 10, bottom + 4), f"{d:g}", fill=DIM, font=small)
        d *= 10
    y = 80
    for r in rows:
        draw.text((left, y), f"{r['scene']}", fill=INK, font=small)
        draw.text((left, y + 15), f"  {r['case']}", fill=DIM, font=small)
        for name, k in keys:
            if k in r:
                ms = r[k]
                draw.rectangle([x0, y, max(x_of(ms), x0 + 1), y + bar_h - 3], fill=COLOURS[name])
                text = f"{ms:.1f} ms"
                if k != "voxray_ms":
                    # (an x, not a multiplication sign: the fallback font has none)
                    text += f"  ({ms / r['voxray_ms']:.1f}x voxray's)"
                draw.text((x_of(ms) + 6, y), text, fill=INK, font=small)
            y += bar_h
        y += gap
    # legend, under the title
    for i, (name, _) in enumerate(keys):
        lx = left + 160 * i
        draw.rectangle([lx, 42, lx + 12, 54], fill=COLOURS[name])
        draw.text((lx + 18, 40), name, fill=INK, font=small)
    path = Path(path)
    img.save(path)
    return path
