"""NumPy ``.npy`` (memory-mapped, no copy) and ``.npz`` (an array under ``data`` or the only
one, with optional ``spacing``, ``origin`` and ``direction`` arrays beside it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..volume import Volume
from ._common import loader, require_file, to_native

_GEOMETRY = ("spacing", "origin", "direction")


@loader
def load_numpy(
    path, key: str | None = None, spacing=None, origin=None, direction=None, **meta
) -> Volume:
    p = require_file(path)
    geo = {}
    try:
        if p.suffix.lower() == ".npz":
            with np.load(str(p), allow_pickle=False) as z:
                names = [n for n in z.files if n not in _GEOMETRY]
                if key is None:
                    key = "data" if "data" in names else (names[0] if len(names) == 1 else None)
                if key is None or key not in z.files:
                    raise LoadError(
                        p, f"pick the array with key=...; the file holds {', '.join(z.files)}"
                    )
                a = z[key]
                geo = {n: z[n] for n in _GEOMETRY if n in z.files}
        else:
            a = np.load(str(p), mmap_mode="r", allow_pickle=False)
    except LoadError:
        raise
    except Exception as e:
        raise LoadError(p, f"not a readable NumPy file ({type(e).__name__}: {e})") from None
    if a.ndim not in (2, 3):
        raise LoadError(p, f"expected a 3D [z, y, x] array, found shape {a.shape}")
    if not a.flags.c_contiguous:
        a = np.ascontiguousarray(a)
    spacing = spacing if spacing is not None else geo.get("spacing", (1.0, 1.0, 1.0))
    origin = origin if origin is not None else geo.get("origin", (0.0, 0.0, 0.0))
    direction = direction if direction is not None else geo.get("direction")
    try:
        return Volume(
            to_native(a),
            spacing,
            origin,
            direction,
            metadata={"format": "numpy", "path": str(p), **({"key": key} if key else {})},
            **meta,
        )
    except ValueError as e:
        raise LoadError(p, str(e)) from None


def save_numpy(volume: Volume, path) -> Path:
    p = Path(path)
    if p.suffix.lower() == ".npy":
        np.save(str(p), volume.array)
    else:
        np.savez_compressed(
            str(p),
            data=volume.array,
            spacing=np.array(volume.spacing),
            origin=np.array(volume.origin),
            direction=volume.direction,
        )
    return p
