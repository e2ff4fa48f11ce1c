"""Colour maps for display: sRGB tables, as matplotlib's and every viewer's are.

A slice through window/level is a display value already (the level shows as mid-grey, 128 of
255, as in DICOM viewers), and a colour map's entries are sRGB: both are written to a PNG as
they are. Only the volume renderer works in linear light (its compositing is physics) and is
converted to sRGB once, at the end (:func:`voxray.to_srgb8`).
"""

from __future__ import annotations

import numpy as np


def srgb_to_linear(x) -> np.ndarray:
    """The inverse of the sRGB transfer curve (IEC 61966-2-1) on values in [0, 1]."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def colormap_lut(name: str, n: int = 256) -> np.ndarray:
    """`n` sRGB entries ``(n, 3)`` in [0, 1] of the colour map `name`: ``grey`` or any name the
    ``cmap`` catalogue knows (matplotlib's, ColorBrewer's, cmocean's, ...: viridis, magma,
    bone, hot, gray, ...), the same colours as matplotlib's to 1/255."""
    if name in ("grey", "gray"):
        return np.repeat(np.linspace(0.0, 1.0, n)[:, None], 3, axis=1)
    from cmap import Colormap

    try:
        cm = Colormap(name)
    except (ValueError, KeyError, TypeError):
        raise ValueError(
            f"unknown colour map {name!r}; use grey or a matplotlib/cmap name such as viridis, magma, bone, hot"
        ) from None
    return np.asarray(cm.lut(n), dtype=np.float64)[:, :3]


def to_display8(values) -> np.ndarray:
    """Display values in [0, 1] (a windowed slice, a colour-mapped image) → uint8, as they are;
    NaN (outside the volume) is black."""
    v = np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0)
    return np.rint(np.clip(v, 0.0, 1.0) * 255).astype(np.uint8)
