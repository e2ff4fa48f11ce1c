"""``voxray bench --light``: single scattering with the light volume beside the shaded DVR of
the same view, the light issue's targets: a frame whose light volume is kept (the light fixed)
≤ 2× the shaded frame, and its rebuild (a new light's frame less a kept one's) ≤ one shaded
frame. Per scene (the standard scenes; `ct-bone` on CT in HU) at zoom 1 and 1.5, each light
turned 0.1 rad about z from the last, 45° above the xy plane; the three frames interleaved round
by round, medians."""

from __future__ import annotations

import math
import statistics
import time

from voxray import Camera, DirectionalLight, render

from .scenes import scenes


def _ms(vol, **kw) -> float:
    """One render's milliseconds."""
    t = time.perf_counter()
    render(vol, **kw)
    return 1000 * (time.perf_counter() - t)


def _light(i: int) -> list:
    """The i-th light: 45° above the xy plane, turned 0.1 rad about z from the last."""
    a = 0.1 * i
    return [DirectionalLight((math.cos(a), math.sin(a), 1.0), intensity=12.5)]


def run_light(which: str, data, size: int, repeat: int, phantom_size: int) -> list[dict]:
    rows = []
    for scene in scenes(which, data, phantom_size):
        vol = scene["volume"]
        tf = "ct-bone" if vol.unit == "HU" else scene["tf"]
        for zoom in (1.0, 1.5):
            cam = Camera.orbit(vol, azimuth=20, elevation=-60, zoom=zoom)
            kw = dict(tf=tf, camera=cam, size=(size, size), progress=False)
            ss = dict(optical_model="single-scattering", shadows="light-volume", **kw)
            times = {"shaded": [], "new": [], "kept": []}
            render(vol, shading="phong", **kw)
            for i in range(max(repeat, 3) * 4):
                times["shaded"].append(_ms(vol, shading="phong", **kw))
                times["new"].append(_ms(vol, lights=_light(i), **ss))
                times["kept"].append(_ms(vol, lights=_light(i), **ss))
            ms = {k: statistics.median(v) for k, v in times.items()}
            row = dict(scene=scene["name"], zoom=zoom, **{f"{k}_ms": v for k, v in ms.items()})
            row["build_ms"] = ms["new"] - ms["kept"]
            row["kept_over_shaded"] = ms["kept"] / ms["shaded"]
            row["build_over_shaded"] = row["build_ms"] / ms["shaded"]
            print(
                f"  light {scene['name']} zoom {zoom:g}: shaded DVR {ms['shaded']:.1f} ms; single "
                f"scattering, light volume kept {ms['kept']:.1f} ms ({row['kept_over_shaded']:.2f}×), "
                f"a new light {ms['new']:.1f} ms; the build ≈ {row['build_ms']:.1f} ms "
                f"({row['build_over_shaded']:.2f}× the shaded frame)",
                flush=True,
            )
            rows.append(row)
    return rows
