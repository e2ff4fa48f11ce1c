"""Images out: linear float RGBA → 8-bit sRGB PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import _core
from .paths import output_path


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """The sRGB transfer curve (IEC 61966-2-1) on values in [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def to_srgb8(image: np.ndarray, alpha: bool = False) -> np.ndarray:
    """Float linear (h, w), (h, w, 3) or premultiplied (h, w, 4) → uint8 sRGB."""
    a = np.asarray(image, dtype=np.float32)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"expected an (h, w), (h, w, 3) or (h, w, 4) image, got shape {a.shape}")
    rgb = a if a.shape[2] == 3 or not alpha else a[..., :3]
    if alpha and a.shape[2] == 4:
        al = a[..., 3:4]
        rgb = np.where(al > 0, rgb / np.maximum(al, 1e-12), 0.0)  # PNG alpha is straight
    # (the curve in f64, rounded half to even; NaN is 0; in the engine, by table)
    out = _core.to_srgb8(np.ascontiguousarray(rgb, dtype=np.float32))
    if alpha and a.shape[2] == 4:
        out = np.concatenate(
            [out, np.rint(np.clip(a[..., 3:4], 0, 1) * 255).astype(np.uint8)], axis=2
        )
    return out


def save_image(
    array, path, alpha: bool = False, *, overwrite: bool = False, parents: bool = False
) -> Path:
    """Writes an image from :func:`voxray.render` as an 8-bit sRGB PNG.

    By default the PNG holds RGB as rendered (the background is already composited); with
    ``alpha=True`` it keeps the opacity as a straight alpha channel (render on a black
    background for that). An existing file is replaced only with ``overwrite=True``, and a
    missing folder made only with ``parents=True``."""
    p = output_path(path, overwrite=overwrite, parents=parents)
    p.write_bytes(png_bytes(array, alpha))
    return p


def png_bytes(array, alpha: bool = False) -> bytes:
    """The PNG :func:`save_image` writes, as bytes (the viewer's screenshot is these)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(to_srgb8(array, alpha=alpha)).save(buf, format="PNG")
    return buf.getvalue()
