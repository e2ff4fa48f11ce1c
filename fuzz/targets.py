"""What each fuzz target does with one input: write it as a file of the target's format (or
read it as argument values) and call voxray. Accepted outcomes are a result or voxray's own
errors; anything else (another exception type, a NaN image) raises `Finding`."""

from __future__ import annotations

import math
import struct
import tempfile
from pathlib import Path

import numpy as np

import voxray

from .seeds import SUFFIXES

EXPECTED = (voxray.VoxrayError, voxray.LoadError, voxray.TransferFunctionError)


class Finding(Exception):
    """Something the campaign counts against voxray."""


def load_bytes(target: str, data: bytes, folder: Path) -> str:
    """Writes `data` as the target's file (a detached NRRD or MetaImage header keeps its
    seed's data file beside it) and loads it; returns the outcome's name."""
    p = folder / f"input{SUFFIXES[target]}"
    p.write_bytes(data)
    try:
        v = voxray.load(p)
    except EXPECTED:
        return "refused"
    arr = np.asarray(v.array)
    if arr.ndim != 3:
        raise Finding(f"{target}: a volume of {arr.ndim} dimensions")
    return "loaded"


def _floats(data: bytes, n: int) -> list[float]:
    """`n` doubles from `data` (zero-padded): edge values (NaN, ±inf, huge, tiny) come easily."""
    data = (data + bytes(8 * n))[: 8 * n]
    return list(struct.unpack(f"<{n}d", data))


_VOL = None


def _vol():
    global _VOL
    if _VOL is None:
        _VOL = voxray.datasets.phantom("ct", 16)
    return _VOL


def api_case(data: bytes) -> str:
    """One hostile argument set for render, slice, marching cubes, gradient, Camera.orbit, a
    transfer function or a lit mesh and slice, drawn from `data`."""
    pick = data[0] % 9 if data else 0
    f = _floats(data[1:], 8)
    vol = _vol()
    try:
        if pick == 0:
            out = voxray.render(
                vol,
                size=(1 + int(abs(f[0])) % 24 if math.isfinite(f[0]) else 8, 8),
                step=f[1] if abs(f[1]) < 1e6 or not math.isfinite(f[1]) else 1.0,
                early_termination=f[2],
                opacity_unit_distance=f[3],
                progress=False,
            )
        elif pick == 1:
            out = voxray.render(
                vol,
                mode="mip",
                window=f[0],
                level=f[1],
                background=(f[2], 0, 0),
                size=(8, 8),
                progress=False,
            )
        elif pick == 2:
            out = voxray.slice(vol, "axial", thickness=f[0], window=f[1], level=f[2])
        elif pick == 3:
            m = voxray.marching_cubes(vol, f[0])
            out = m.vertices
        elif pick == 4:
            cam = voxray.Camera.orbit(vol, azimuth=f[0], elevation=f[1], roll=f[2], zoom=f[3])
            out = voxray.render(vol, camera=cam, size=(6, 6), progress=False)
        elif pick == 5:
            tf = voxray.TransferFunction(
                [(f[0], 1, 0.5, 0), (f[1], 1, 1, 1)], [(f[2], 0), (f[3], f[4])]
            )
            out = voxray.render(vol, tf=tf, size=(6, 6), progress=False)
        elif pick == 7:
            schemes = ["central", "sobel", "forward", "", "x" * 1000, None, 3, "Central"]
            out = voxray.gradient(
                vol, schemes[int(abs(f[0])) % len(schemes)] if math.isfinite(f[0]) else None
            )
        elif pick == 8:
            # (a scattering render's scene: a triangle and a slice at hostile places)
            tri = voxray.Mesh([(f[0], f[1], f[2]), (f[3], 0, 0), (0, f[4], 0)], [(0, 1, 2)])
            plane = voxray.SlicePlane(vol, (f[5], 0, 0), (f[6], 1, f[7]), window=2000, level=0)
            model = "single-scattering" if data[0] % 2 else "multiple-scattering"
            out = voxray.render(
                vol,
                optical_model=model,
                geometry=[
                    (tri, {"color": (f[6] % 1 if math.isfinite(f[6]) else 0.5, 1, 0)}),
                    plane,
                ],
                samples_per_pixel=2,
                size=(6, 6),
                progress=False,
            )
        else:
            out = voxray.render(
                vol,
                shading="phong",
                material={"ambient": f[0], "specular": f[1], "shininess": f[2]},
                light=("world", (f[3], f[4], f[5])),
                size=(6, 6),
                progress=False,
            )
    except (*EXPECTED, ValueError, TypeError) as e:
        if not str(e):
            raise Finding(f"case {pick}: a {type(e).__name__} with no message") from None
        return "refused"
    a = np.asarray(out, dtype=np.float64)
    if a.size and not np.all(np.isfinite(a[~np.isnan(a)] if pick == 2 else a)):
        raise Finding(f"case {pick}: non-finite output from {f}")
    return "ok"


def temp_folder() -> Path:
    return Path(tempfile.mkdtemp(prefix="voxray-fuzz-"))
