"""TIFF stacks (tifffile): one multi-page file, or a folder of single-page slices, with the
spacing of ImageJ metadata (XResolution/YResolution and ``spacing=``) where present."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..volume import Volume
from ._common import check_allocation, loader, natural_key, require_file, to_native

# ImageJ unit names → millimetres per unit
_UNITS = {
    "mm": 1.0,
    "millimeter": 1.0,
    "millimetre": 1.0,
    "um": 1e-3,
    "µm": 1e-3,
    "micron": 1e-3,
    "microns": 1e-3,
    "micrometer": 1e-3,
    "nm": 1e-6,
    "nanometer": 1e-6,
    "cm": 10.0,
    "centimeter": 10.0,
    "m": 1e3,
    "meter": 1e3,
    "inch": 25.4,
    "in": 25.4,
}
_TIFF_EXT = (".tif", ".tiff")


def _resolution(page, tag):
    t = page.tags.get(tag)
    if t is None:
        return None
    v = t.value
    num, den = v if isinstance(v, tuple) else (v, 1)
    return (num / den) if den else None


def _spacing(tif, page):
    """(spacing (x, y, z) in mm, the file's own unit name)."""
    ij = tif.imagej_metadata or {}
    # ImageJ writes µ as the literal escape "\u00B5"
    unit = str(ij.get("unit", "")).strip().replace("\\u00B5", "µ").replace("\\u00b5", "µ")
    xr, yr = _resolution(page, "XResolution"), _resolution(page, "YResolution")
    sx = 1.0 / xr if xr else 1.0
    sy = 1.0 / yr if yr else sx
    sz = float(ij.get("spacing", 1.0) or 1.0)
    if not unit:
        ru = page.tags.get("ResolutionUnit")
        ru = getattr(ru, "value", 1)
        unit = {2: "inch", 3: "cm"}.get(int(ru), "pixel") if ru is not None else "pixel"
        if unit != "pixel" and "spacing" not in ij:
            sz = sx
    scale = _UNITS.get(unit.lower(), None)
    if scale is None:  # "pixel" or unknown: uncalibrated, keep the numbers as they are
        return (sx, sy, sz), unit
    return (sx * scale, sy * scale, sz * scale), unit


def _check_ifds(p: Path) -> None:
    """Walks the chain of image file directories before tifffile does: every directory and its
    tags inside the file, no cycle, no more directories than the file could hold. (A mutated
    file of a few hundred bytes claiming 65,535 tags a page, or pages without end, kept
    tifffile busy for minutes.)"""
    size = p.stat().st_size
    with open(p, "rb") as f:
        head = f.read(16)
        if len(head) < 8 or head[:2] not in (b"II", b"MM"):
            raise LoadError(p, "not a TIFF file (no II or MM byte-order mark)")
        bo = "<" if head[:2] == b"II" else ">"
        magic = struct.unpack(bo + "H", head[2:4])[0]
        if magic == 42:
            cnt, tag, off = ("H", 2), 12, ("I", 4)
            offset = struct.unpack(bo + "I", head[4:8])[0]
        elif magic == 43 and len(head) >= 16:
            cnt, tag, off = ("Q", 8), 20, ("Q", 8)
            offset = struct.unpack(bo + "Q", head[8:16])[0]
        else:
            raise LoadError(p, f"not a TIFF file (version {magic})")
        seen = set()
        while offset:
            if offset in seen:
                raise LoadError(p, f"its image directories loop back to offset {offset}")
            seen.add(offset)
            if len(seen) > size // (cnt[1] + tag + off[1]) + 1:
                raise LoadError(p, "it lists more image directories than the file can hold")
            f.seek(offset)
            raw = f.read(cnt[1])
            if len(raw) < cnt[1]:
                raise LoadError(p, f"an image directory at offset {offset} lies past the end")
            n = struct.unpack(bo + cnt[0], raw)[0]
            end = offset + cnt[1] + n * tag + off[1]
            if end > size:
                raise LoadError(
                    p,
                    f"the image directory at offset {offset} claims {n} tags, past the file's end",
                )
            f.seek(offset + cnt[1] + n * tag)
            offset = struct.unpack(bo + off[0], f.read(off[1]))[0]


@loader
def load_tiff(path, **meta) -> Volume:
    """Reads a multi-page TIFF, or a folder of single-page TIFF slices in natural order."""
    import tifffile

    p = require_file(path)
    files = [p]
    if p.is_dir():
        files = sorted(
            (f for f in p.iterdir() if f.suffix.lower() in _TIFF_EXT),
            key=lambda f: natural_key(f.name),
        )
        if not files:
            raise LoadError(p, "no .tif/.tiff files in the folder")
    _check_ifds(files[0])
    try:
        with tifffile.TiffFile(str(files[0])) as tif:
            # (the first page's claim checked before tifffile builds a series from it: a
            # mutated 409-byte file claiming 1.9e9 rows kept it busy for minutes)
            page = tif.pages[0]
            claim = check_allocation(files[0], page.shape, page.dtype)
            if page.compression == 1 and claim > files[0].stat().st_size:
                raise LoadError(
                    files[0],
                    f"the header claims {claim} bytes of uncompressed pixels, the file holds "
                    f"{files[0].stat().st_size}",
                )
            series = tif.series[0]
            spacing, unit = _spacing(tif, page)
            ij = tif.imagej_metadata or {}
            if len(files) == 1:
                shape, axes = series.shape, series.axes
                if "S" in axes or (len(shape) and shape[-1] in (3, 4) and "S" in axes):
                    raise LoadError(p, "colour (RGB) TIFF images are not scalar volumes")
                squeeze = [i for i, ax in enumerate(axes) if ax in "CTQI" and shape[i] == 1]
                keep = [ax for i, ax in enumerate(axes) if i not in squeeze]
                if any(ax in "CT" for ax in keep):
                    raise LoadError(
                        p,
                        f"the TIFF has axes {axes} {shape}: several channels or time "
                        "points; extract one channel first",
                    )
                need = check_allocation(p, shape, series.dtype)
                # (uncompressed pages: the file must hold what the header claims, else a
                # 100-byte file could ask for gigabytes)
                if all(pg.compression == 1 for pg in series.pages if pg is not None):
                    size = p.stat().st_size
                    if size < need:
                        raise LoadError(
                            p,
                            f"the header claims {need} bytes of uncompressed pixels, the file holds {size}",
                        )
                a = series.asarray()
                a = a.reshape([s for i, s in enumerate(shape) if i not in squeeze])
            else:
                check_allocation(p, (len(files), *page.shape), page.dtype)
                a = None
    except LoadError:
        raise
    except Exception as e:
        raise LoadError(files[0], f"cannot read the TIFF ({type(e).__name__}: {e})") from None
    if len(files) > 1:
        a = np.empty((len(files), *page.shape), dtype=page.dtype)
        for k, f in enumerate(files):
            try:
                img = tifffile.imread(str(f))
            except Exception as e:
                raise LoadError(f, f"cannot read the TIFF ({type(e).__name__}: {e})") from None
            if img.shape != a.shape[1:]:
                raise LoadError(f, f"slice is {img.shape}, the first slice is {a.shape[1:]}")
            a[k] = img
    if a.ndim == 2:
        a = a[np.newaxis]
    if a.ndim != 3:
        raise LoadError(p, f"expected a 3D stack, the TIFF holds shape {a.shape}")
    origin = _floats(ij.get("voxray_origin"), 3) or (0.0, 0.0, 0.0)
    direction = _floats(ij.get("voxray_direction"), 9)
    if "voxray_spacing" in ij:
        spacing = _floats(ij.get("voxray_spacing"), 3) or spacing
    return Volume(
        np.ascontiguousarray(to_native(a)),
        spacing,
        origin,
        None if direction is None else np.reshape(direction, (3, 3)),
        metadata={"format": "tiff", "path": str(p), "file_unit": unit, "pages": a.shape[0]},
        **meta,
    )


def _floats(s, n):
    if s is None:
        return None
    try:
        v = [float(x) for x in str(s).replace(";", ",").split(",")]
    except ValueError:
        return None
    return tuple(v) if len(v) == n else None


def save_tiff(volume: Volume, path) -> Path:
    """An ImageJ-compatible multi-page TIFF in mm; origin and direction ride along as extra
    ImageJ keys, so voxray reads the geometry back whole and ImageJ still shows the spacing."""
    import tifffile

    sx, sy, sz = volume.spacing
    a = np.ascontiguousarray(volume.array)
    if a.dtype.name in ("int8", "uint32", "int32", "float64"):
        raise ValueError(f"ImageJ TIFF cannot store {a.dtype}; convert it first")
    tifffile.imwrite(
        str(path),
        a,
        imagej=True,
        resolution=(1.0 / sx, 1.0 / sy),
        metadata={
            "spacing": sz,
            "unit": "mm",
            "axes": "ZYX",
            "voxray_spacing": ",".join(repr(x) for x in volume.spacing),
            "voxray_origin": ",".join(repr(x) for x in volume.origin),
            "voxray_direction": ",".join(repr(float(x)) for x in volume.direction.reshape(-1)),
        },
    )
    return Path(path)
