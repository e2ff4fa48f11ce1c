"""DICOM series (pydicom): classic one-slice-per-file series, enhanced multi-frame files,
secondary captures without geometry.

Geometry follows the standard, not the convenience tags: slices are ordered by
ImagePositionPatient projected on the slice normal (row × column direction of
ImageOrientationPatient), and the spacing between slices comes from those positions, never
from SliceThickness or SpacingBetweenSlices. A folder holding several series, or one series
with several orientations, is split; the caller picks one by its key.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..volume import Volume
from ._common import check_allocation, loader, natural_key, require_file, to_native


def _pydicom():
    import pydicom

    return pydicom


@dataclass
class _Slice:
    path: Path
    ds: object  # header only
    position: np.ndarray | None
    orientation: np.ndarray | None


@dataclass
class _Group:
    key: str
    uid: str
    slices: list = field(default_factory=list)

    def info(self) -> dict:
        """The series as `voxray.list_series` lists it."""
        ds = self.slices[0].ds
        frames = int(getattr(ds, "NumberOfFrames", 1) or 1)
        return {
            "key": self.key,
            "uid": self.uid,
            "modality": str(getattr(ds, "Modality", "")),
            "orientation": _plane(self.slices[0].orientation),
            "slices": len(self.slices) * frames,
            "size": [int(getattr(ds, "Columns", 0) or 0), int(getattr(ds, "Rows", 0) or 0)],
            "description": str(getattr(ds, "SeriesDescription", "")).strip(),
        }

    def describe(self) -> str:
        i = self.info()
        n = i["slices"]
        cols, rows = i["size"]
        return (
            f"{i['key']} ({i['orientation']} {i['modality'] or '?'}, {n} slice{'s' if n != 1 else ''} "
            f"of {cols}×{rows}" + (f", {i['description']!r})" if i["description"] else ")")
        )


def _plane(orientation) -> str:
    """axial, coronal, sagittal or oblique: the patient axis the slices' normal lies along
    (within 15°); "unknown" without ImageOrientationPatient."""
    if orientation is None:
        return "unknown"
    o = np.asarray(orientation, dtype=float)
    n = np.cross(o[:3], o[3:])
    n = n / (np.linalg.norm(n) or 1.0)
    k = int(np.argmax(np.abs(n)))
    if abs(n[k]) < np.cos(np.radians(15)):
        return "oblique"
    return ("sagittal", "coronal", "axial")[k]


def _read_header(path: Path, *, strict: bool):
    pydicom = _pydicom()
    # In a folder, files that are not DICOM at all (notes, checksums) are skipped, but a file
    # that says it is DICOM (the DICM preamble) and does not parse is an error, never a gap.
    strict = strict or _has_preamble(path)
    try:
        return pydicom.dcmread(str(path), stop_before_pixels=True, force=not strict)
    except pydicom.errors.InvalidDicomError:
        if strict:
            raise LoadError(
                path, "not a DICOM file (no DICM preamble and no recognisable header)"
            ) from None
        return None
    except Exception as e:  # truncated or corrupt headers surface as many exception types
        if strict:
            raise LoadError(
                path, f"corrupt or truncated DICOM header ({type(e).__name__}: {e})"
            ) from None
        return None


def _has_preamble(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            f.seek(128)
            return f.read(4) == b"DICM"
    except OSError:
        return False


def _is_image(ds) -> bool:
    # The header was read without the pixels, so an image is what has a frame size.
    return ds is not None and "Rows" in ds and "Columns" in ds


def _collect(path) -> list[Path]:
    if isinstance(path, (list, tuple)):
        files = [Path(p) for p in path]
        for f in files:
            require_file(f)
        return files
    p = require_file(path)
    if p.is_file():
        return [p]
    files = sorted(
        (f for f in p.rglob("*") if f.is_file() and f.name.upper() != "DICOMDIR"),
        key=lambda f: natural_key(str(f)),
    )
    if not files:
        raise LoadError(p, "the folder is empty")
    return files


def _geometry_of(ds):
    ipp = getattr(ds, "ImagePositionPatient", None)
    iop = getattr(ds, "ImageOrientationPatient", None)
    pos = np.array([float(x) for x in ipp]) if ipp is not None and len(ipp) == 3 else None
    ori = np.array([float(x) for x in iop]) if iop is not None and len(iop) == 6 else None
    return pos, ori


def _groups(files: list[Path], source) -> list[_Group]:
    strict = len(files) == 1
    groups: dict[tuple, _Group] = {}
    skipped = 0
    incomplete: dict[str, Path] = {}
    for f in files:
        ds = _read_header(f, strict=strict)
        if not _is_image(ds):
            skipped += 1
            if ds is not None and "SeriesInstanceUID" in ds:
                incomplete.setdefault(str(ds.SeriesInstanceUID), f)
            sop = getattr(getattr(ds, "SOPClassUID", None), "name", "") if ds is not None else ""
            if "Image Storage" in sop:  # says it is an image, has none: cut short
                raise LoadError(f, "corrupt or truncated DICOM: the image header ends early")
            continue
        pos, ori = _geometry_of(ds)
        uid = str(getattr(ds, "SeriesInstanceUID", "") or "no-series-uid")
        ori_key = tuple(np.round(ori, 3)) if ori is not None else None
        key = (uid, ori_key, int(ds.Rows), int(ds.Columns))
        if key not in groups:
            groups[key] = _Group(key="", uid=uid)
        groups[key].slices.append(_Slice(f, ds, pos, ori))
    if not groups:
        raise LoadError(source, f"no DICOM images found ({skipped} file(s) were not DICOM images)")
    for g in groups.values():
        if g.uid in incomplete:  # a member of an image series without an image: cut short
            raise LoadError(
                incomplete[g.uid],
                "corrupt or truncated DICOM: the image size and pixel data are missing",
            )
    out = list(groups.values())
    per_uid: dict[str, list[_Group]] = {}
    for g in out:
        per_uid.setdefault(g.uid, []).append(g)
    for uid, gs in per_uid.items():
        if len(gs) == 1:
            gs[0].key = uid
        else:
            gs.sort(key=lambda g: -len(g.slices))
            for i, g in enumerate(gs, 1):
                g.key = f"{uid}#{i}"
    return out


def list_series(path) -> list[dict]:
    """The series (one per orientation where a series holds several) in a DICOM folder, each
    ``{key, uid, modality, orientation, slices, size, description}``: ``key`` is what
    ``load(path, series=key)`` and ``--series KEY`` take; ``orientation`` is axial, coronal,
    sagittal or oblique."""
    return [g.info() for g in _groups(_collect(path), path)]


def _pixels(s: _Slice):
    pydicom = _pydicom()
    try:
        ds = pydicom.dcmread(str(s.path))
    except Exception as e:
        raise LoadError(s.path, f"corrupt or truncated DICOM ({type(e).__name__}: {e})") from None
    if not any(k in ds for k in ("PixelData", "FloatPixelData", "DoubleFloatPixelData")):
        raise LoadError(s.path, "corrupt or truncated DICOM: no pixel data")
    try:
        a = ds.pixel_array
    except Exception as e:
        ts = getattr(getattr(ds, "file_meta", None), "TransferSyntaxUID", None)
        name = getattr(ts, "name", str(ts))
        msg = str(e)
        if (
            ts is not None
            and getattr(ts, "is_compressed", False)
            and ("handler" in msg.lower() or "plugin" in msg.lower() or "decoder" in msg.lower())
        ):
            raise LoadError(
                s.path,
                f"pixel data use the compressed transfer syntax {name}, and no decoder plugin is "
                "installed (pip install pylibjpeg pylibjpeg-libjpeg pylibjpeg-openjpeg, or gdcm)",
            ) from None
        raise LoadError(
            s.path, f"cannot decode the pixel data ({type(e).__name__}: {msg})"
        ) from None
    if a.ndim == 3 and getattr(ds, "SamplesPerPixel", 1) > 1:
        raise LoadError(s.path, "colour (RGB) DICOM images are not scalar volumes")
    return ds, to_native(np.asarray(a))


def _rescale(ds, frame_ds=None):
    """(slope, intercept) of a slice or of one frame of an enhanced file."""
    for src in (frame_ds, ds):
        if src is None:
            continue
        pvt = getattr(src, "PixelValueTransformationSequence", None)
        if pvt:
            src = pvt[0]
        if "RescaleSlope" in src or "RescaleIntercept" in src:
            return float(getattr(src, "RescaleSlope", 1.0) or 1.0), float(
                getattr(src, "RescaleIntercept", 0.0) or 0.0
            )
    return 1.0, 0.0


def _unit(ds) -> str:
    rt = str(getattr(ds, "RescaleType", "") or "")
    if rt and rt.upper() != "US":
        return rt
    if getattr(ds, "Modality", "") == "CT":
        return "HU"
    return ""


def _output(stored: np.ndarray, slopes, intercepts):
    """The smallest type that holds the rescaled values exactly: integers stay integers."""
    slopes = np.asarray(slopes, dtype=np.float64)
    intercepts = np.asarray(intercepts, dtype=np.float64)
    if np.all(slopes == 1.0) and np.all(intercepts == 0.0):
        return stored
    if np.all(slopes == np.round(slopes)) and np.all(intercepts == np.round(intercepts)):
        lo = float(stored.min()) * slopes.max() + intercepts.min() if stored.size else 0
        hi = float(stored.max()) * slopes.max() + intercepts.max() if stored.size else 0
        lo = min(lo, float(stored.min()) * slopes.min() + intercepts.min())
        for t in (np.int16, np.int32):
            info = np.iinfo(t)
            if info.min <= lo and hi <= info.max:
                out = stored.astype(t)
                for k in range(out.shape[0]):
                    if slopes[k] != 1:
                        out[k] *= t(slopes[k])
                    if intercepts[k] != 0:
                        out[k] += t(intercepts[k])
                return out
    out = stored.astype(np.float32)
    for k in range(out.shape[0]):
        out[k] = out[k] * np.float32(slopes[k]) + np.float32(intercepts[k])
    return out


def _spacing_from_positions(positions, normal, source):
    p = np.asarray(positions) @ normal
    d = np.diff(p)
    if np.any(np.abs(d) < 1e-6):
        raise LoadError(
            source,
            "two slices share the same position: the series holds several "
            "acquisitions (echoes, phases or repeats); split them before loading",
        )
    # the regular grid nearest the positions: p_k ≈ p_0 + k·step by least squares (a median of
    # the steps would put the last slice off by every step's rounding added up)
    k = np.arange(len(p), dtype=np.float64)
    step, p0 = np.polyfit(k, p, 1) if len(p) > 1 else (1.0, p[0])
    step = float(step)
    residual = float(np.max(np.abs(p - (p0 + k * step)))) if len(p) > 1 else 0.0
    if residual > 0.01 * abs(step) + 1e-3:
        i = int(np.argmax(np.abs(d - step)))
        warnings.warn(
            f"{source}: the slice positions lie up to {residual:.3g} mm off a regular grid of "
            f"{step:.6g} mm (least squares); the largest irregularity is {d[i]:.4g} mm between "
            f"slices {i} and {i + 1} (a gap or uneven slices)",
            stacklevel=3,
        )
    return step


def _load_enhanced(s: _Slice, source) -> Volume:
    ds, a = _pixels(s)
    frames = a.shape[0]
    shared = getattr(ds, "SharedFunctionalGroupsSequence", [None])[0]
    per = getattr(ds, "PerFrameFunctionalGroupsSequence", None) or [None] * frames

    def item(fg, seq):
        for src in (fg, shared):
            if src is not None and seq in src and len(src[seq].value):
                return src[seq].value[0]
        return None

    positions, slopes, intercepts = [], [], []
    ori = None
    spacing_xy = (1.0, 1.0)
    for k in range(frames):
        fg = per[k]
        pp = item(fg, "PlanePositionSequence")
        po = item(fg, "PlaneOrientationSequence")
        pm = item(fg, "PixelMeasuresSequence")
        pvt = item(fg, "PixelValueTransformationSequence")
        if pp is not None:
            positions.append([float(x) for x in pp.ImagePositionPatient])
        if po is not None and ori is None:
            ori = np.array([float(x) for x in po.ImageOrientationPatient])
        if pm is not None and "PixelSpacing" in pm:
            spacing_xy = (float(pm.PixelSpacing[1]), float(pm.PixelSpacing[0]))
        sl, ic = _rescale(ds, pvt and _wrap(pvt))
        slopes.append(sl)
        intercepts.append(ic)
    if ori is None or len(positions) != frames:
        warnings.warn(
            f"{s.path}: enhanced DICOM without per-frame geometry; frames stacked at 1 mm",
            stacklevel=3,
        )
        return _volume(
            ds, source, _output(a, slopes, intercepts), (*spacing_xy, 1.0), enhanced=True
        )
    r, c = ori[:3], ori[3:]
    n = np.cross(r, c)
    order = np.argsort(np.asarray(positions) @ n, kind="stable")
    a = a[order]
    positions = np.asarray(positions)[order]
    slopes = np.asarray(slopes)[order]
    intercepts = np.asarray(intercepts)[order]
    dz = _spacing_from_positions(positions, n, s.path) if frames > 1 else 1.0
    data = np.ascontiguousarray(_output(a, slopes, intercepts))
    return _volume(
        ds, source, data, (*spacing_xy, dz), positions[0], np.column_stack([r, c, n]), enhanced=True
    )


def _volume(ds, source, data, spacing, origin=(0.0, 0.0, 0.0), direction=None, **extra) -> Volume:
    """A Volume with the unit, modality, description and provenance a DICOM header gives."""
    return Volume(
        data,
        spacing,
        origin,
        direction,
        unit=_unit(ds),
        modality=str(getattr(ds, "Modality", "")),
        description=str(getattr(ds, "SeriesDescription", "")),
        patient=True,
        metadata={
            "format": "dicom",
            "path": str(source),
            "series": str(getattr(ds, "SeriesInstanceUID", "")),
            **extra,
        },
    )


class _wrap:
    """Lets `_rescale` read a PixelValueTransformation item like a dataset."""

    def __init__(self, item):
        self._i = item

    def __contains__(self, k):
        return k in self._i

    def __getattr__(self, k):
        return getattr(self._i, k)


@loader
def load_dicom(path, series: str | None = None, **meta) -> Volume:
    """Reads a DICOM series from a folder, a list of files, or a single (multi-frame) file."""
    files = _collect(path)
    groups = _groups(files, path)
    if series is not None:
        chosen = [g for g in groups if g.key == series or g.uid == series]
        if len(chosen) > 1:
            chosen = [g for g in chosen if g.key == series]
        if not chosen:
            raise LoadError(
                path,
                f"no series {series!r} here; the choices are:\n  "
                + "\n  ".join(g.describe() for g in groups),
            )
        g = chosen[0]
    elif len(groups) > 1:
        raise LoadError(
            path,
            f"holds {len(groups)} series or orientations; pick one with series=KEY:\n  "
            + "\n  ".join(g.describe() for g in groups),
        )
    else:
        g = groups[0]
    first = g.slices[0]
    if int(getattr(first.ds, "NumberOfFrames", 1) or 1) > 1:
        if len(g.slices) > 1:
            raise LoadError(
                path, "several multi-frame files in one series are not supported; load one file"
            )
        return _load_enhanced(first, path)

    no_geometry = [s for s in g.slices if s.position is None or s.orientation is None]
    ds0 = first.ds
    ps = getattr(ds0, "PixelSpacing", None) or getattr(ds0, "ImagerPixelSpacing", None)
    spacing_xy = (float(ps[1]), float(ps[0])) if ps is not None and len(ps) == 2 else (1.0, 1.0)
    modality = str(getattr(ds0, "Modality", ""))
    description = str(getattr(ds0, "SeriesDescription", ""))
    info = {"format": "dicom", "path": str(path), "series": g.uid}
    if no_geometry:
        if len(g.slices) > 1:
            raise LoadError(
                path,
                f"{len(no_geometry)} of {len(g.slices)} images lack ImagePositionPatient/"
                "ImageOrientationPatient, so they cannot be stacked into a volume",
            )
        sop = str(getattr(ds0, "SOPClassUID", ""))
        kind = "a secondary capture" if sop.startswith("1.2.840.10008.5.1.4.1.1.7") else "an image"
        warnings.warn(
            f"{first.path}: {kind} without patient geometry; loaded as one slice at the "
            "origin with identity orientation",
            stacklevel=2,
        )
        ds, a = _pixels(first)
        sl, ic = _rescale(ds)
        data = _output(a[np.newaxis], [sl], [ic])
        info["no_geometry"] = True
        return Volume(
            data,
            (*spacing_xy, 1.0),
            unit=_unit(ds),
            modality=modality,
            description=description,
            patient=True,
            metadata=info,
            **meta,
        )

    ori = g.slices[0].orientation
    r, c = ori[:3], ori[3:]
    if (
        abs(np.dot(r, c)) > 1e-3
        or abs(np.linalg.norm(r) - 1) > 1e-3
        or abs(np.linalg.norm(c) - 1) > 1e-3
    ):
        raise LoadError(
            first.path, f"ImageOrientationPatient {list(ori)} is not two orthonormal directions"
        )
    n = np.cross(r, c)
    g.slices.sort(key=lambda s: float(s.position @ n))
    positions = np.array([s.position for s in g.slices])
    dz = (
        _spacing_from_positions(positions, n, path)
        if len(g.slices) > 1
        else float(
            getattr(ds0, "SpacingBetweenSlices", None)
            or getattr(ds0, "SliceThickness", None)
            or 1.0
        )
    )
    rows, cols = int(ds0.Rows), int(ds0.Columns)
    bits = int(getattr(ds0, "BitsAllocated", 16) or 16)
    check_allocation(path, (len(g.slices), rows, cols), np.dtype(f"u{max(1, bits // 8)}"))
    stack = None
    slopes, intercepts = [], []
    for k, s in enumerate(g.slices):
        ds, a = _pixels(s)
        if a.shape != (rows, cols):
            raise LoadError(
                s.path, f"image is {a.shape[1]}×{a.shape[0]}, the series is {cols}×{rows}"
            )
        if stack is None:
            stack = np.empty((len(g.slices), rows, cols), dtype=a.dtype)
        elif a.dtype != stack.dtype:
            a = a.astype(np.result_type(a.dtype, stack.dtype))
            stack = stack.astype(a.dtype)
        stack[k] = a
        sl, ic = _rescale(ds)
        slopes.append(sl)
        intercepts.append(ic)
    data = _output(stack, slopes, intercepts)
    info["files"] = len(g.slices)
    return Volume(
        data,
        (*spacing_xy, dz),
        positions[0],
        np.column_stack([r, c, n]),
        unit=_unit(ds0),
        modality=modality,
        description=description,
        patient=True,
        metadata=info,
        **meta,
    )
