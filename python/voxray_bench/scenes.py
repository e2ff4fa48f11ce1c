"""The standard scenes and cases every benchmark run times: the CT phantom as uint8 and the
Visible Human ankle CT, each with its transfer function, step, iso-value and zoom."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from voxray import TransferFunction, TransferFunctionSet, Volume, datasets, load, presets
from voxray.shading import material

# the shared data beside a checkout (this package runs from one: it is not in the wheel)
_CHECKOUT = Path(__file__).resolve().parents[2]
ANKLE_NAME = "vhp-female-ankle-ct"
PHONG = material("phong")

CASES = {
    "dvr": dict(mode="dvr"),
    "dvr-shaded": dict(mode="dvr", shading="phong"),
    "mip": dict(mode="mip"),
    "iso": dict(mode="iso", shading="lambert"),
}


def ankle_candidates() -> list[Path]:
    """Where the ankle CT is looked for: ``$VOXRAY_SHARED_DATA``, then ``../shared/data`` beside the
    working directory and beside the checkout."""
    roots = [
        os.environ.get("VOXRAY_SHARED_DATA"),
        Path.cwd().parent / "shared" / "data",
        _CHECKOUT.parent / "shared" / "data",
    ]
    return [Path(r) / ANKLE_NAME for r in roots if r]


def _shift(tf: TransferFunction, a: float, b: float) -> TransferFunction:
    """The transfer function for values v' = a·v + b."""
    return TransferFunction(
        [(a * x + b, *rgb) for x, *rgb in tf.color],
        [(a * x + b, o) for x, o in tf.opacity],
        name=tf.name,
    )


def phantom_u8(size: int = 256) -> Volume:
    """The built-in CT phantom as a uint8 volume (HU / 8 + 128, clipped): CT-like, one byte per
    voxel, as the VTK comparison in the speed issue uses."""
    ct = datasets.phantom("ct", size)
    a = np.clip(ct.array.astype(np.float32) / 8 + 128, 0, 255).astype(np.uint8)
    return Volume(a, ct.spacing, ct.origin, ct.direction, description=f"CT phantom {size}³ uint8")


def scenes(which: str = "all", data: str | None = None, phantom_size: int = 256) -> list[dict]:
    """The standard scenes: ``phantom`` (256³ uint8, one sample per voxel) and ``ankle`` (the
    Visible Human ankle CT, 512×512×150 int16, 0.5 mm step) when it is present."""
    out = []
    bone_skin = presets["ct-bone-skin"]
    if which in ("all", "phantom"):
        vol = phantom_u8(phantom_size)
        tf = TransferFunctionSet([_shift(t, 1 / 8, 128) for t in bone_skin], name="bone+skin")
        iso = -400 / 8 + 128
        out.append(
            dict(name=f"phantom-{phantom_size}-u8", volume=vol, tf=tf, step=1.0, iso=iso, zoom=1.3)
        )
    if which in ("all", "ankle"):
        found = [Path(data)] if data else [p for p in ankle_candidates() if p.exists()]
        if found and found[0].exists():
            vol = load(found[0])
            out.append(
                dict(name="ankle-ct", volume=vol, tf=bone_skin, step=0.5, iso=-400.0, zoom=1.5)
            )
        elif which == "ankle":
            looked = [str(data)] if data else [str(p) for p in ankle_candidates()]
            raise FileNotFoundError(
                f"the ankle CT is not at {', '.join(looked)}; pass --data PATH or set VOXRAY_SHARED_DATA"
            )
    return out
