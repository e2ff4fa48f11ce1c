"""MetaImage (.mhd with a detached .raw/.zraw, or .mha with LOCAL data), read and written here:
the format is a short text header, and ITK's conventions are followed (TransformMatrix lists
the direction cosines of each index axis in turn, i.e. the direction matrix column by column)."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..volume import Volume
from ._common import (
    check_allocation,
    data_file,
    header_int,
    inflate,
    loader,
    require_file,
    to_native,
)

_TYPES = {
    "MET_UCHAR": "u1",
    "MET_CHAR": "i1",
    "MET_USHORT": "u2",
    "MET_SHORT": "i2",
    "MET_UINT": "u4",
    "MET_INT": "i4",
    "MET_FLOAT": "f4",
    "MET_DOUBLE": "f8",
}
_NAMES = {np.dtype(v).name: k for k, v in _TYPES.items()}


def _parse_header(p: Path):
    fields: dict[str, str] = {}
    with open(p, "rb") as f:
        while True:
            line = f.readline()
            if not line:
                break
            text = line.decode("latin-1").strip()
            if not text:
                continue
            if "=" not in text:
                raise LoadError(p, f"malformed MetaImage header line {text[:60]!r}")
            k, v = (s.strip() for s in text.split("=", 1))
            fields[k] = v
            if k == "ElementDataFile":
                return fields, f.tell()
    raise LoadError(p, "the MetaImage header has no ElementDataFile line")


def _nums(p, fields, key, n, cast=float, default=None):
    if key not in fields:
        return default
    try:
        v = [cast(x) for x in fields[key].split()]
    except ValueError:
        raise LoadError(p, f"{key} = {fields[key]!r} is not a list of numbers") from None
    if len(v) != n:
        raise LoadError(p, f"{key} must have {n} numbers, got {fields[key]!r}")
    return v


@loader
def load_metaimage(path, allow_outside: bool = False, **meta) -> Volume:
    """A MetaImage; its ElementDataFile must lie in the header's folder unless
    ``allow_outside=True`` (then the metadata names it as ``data_file``)."""
    p = require_file(path)
    fields, data_start = _parse_header(p)
    ndims = header_int(p, fields, "NDims", "3", 1, 16)
    if ndims not in (2, 3):
        raise LoadError(p, f"only 2D and 3D MetaImages are supported, NDims = {ndims}")
    dims = _nums(p, fields, "DimSize", ndims, int)
    if dims is None:
        raise LoadError(p, "the MetaImage header has no DimSize")
    if ndims == 2:
        dims = [*dims, 1]
    if fields.get("BinaryData", "True").strip().lower() == "false":
        raise LoadError(p, "BinaryData = False: MetaImages of ASCII voxels are not supported")
    if header_int(p, fields, "ElementNumberOfChannels", "1", 1, 2**31) != 1:
        raise LoadError(p, "multi-channel MetaImages are not scalar volumes")
    et = fields.get("ElementType", "")
    if et not in _TYPES:
        raise LoadError(p, f"unknown ElementType {et!r}; expected one of {', '.join(_TYPES)}")
    msb = (
        fields.get("ElementByteOrderMSB", fields.get("BinaryDataByteOrderMSB", "False")).lower()
        == "true"
    )
    dt = np.dtype((">" if msb else "<") + _TYPES[et])
    nx, ny, nz = dims
    check_allocation(p, (nz, ny, nx), dt)
    spacing = (
        _nums(p, fields, "ElementSpacing", ndims)
        or _nums(p, fields, "ElementSize", ndims)
        or [1.0] * ndims
    )
    origin = None
    for k in ("Offset", "Origin", "Position"):
        origin = origin or _nums(p, fields, k, ndims)
    origin = origin or [0.0] * ndims
    tm = None
    for k in ("TransformMatrix", "Rotation", "Orientation"):
        tm = tm or _nums(p, fields, k, ndims * ndims)
    if ndims == 2:
        spacing, origin = [*spacing, 1.0], [*origin, 0.0]
        tm = None if tm is None else [tm[0], tm[1], 0, tm[2], tm[3], 0, 0, 0, 1]
    direction = np.eye(3) if tm is None else np.asarray(tm, dtype=float).reshape(3, 3).T

    name = fields["ElementDataFile"]
    count = nx * ny * nz
    compressed = fields.get("CompressedData", "False").lower() == "true"
    if name.upper() == "LOCAL":
        src, start = p, data_start
    elif name.upper() == "LIST" or "%" in name:
        raise LoadError(p, f"ElementDataFile = {name}: MetaImage file lists are not supported")
    else:
        src, start = data_file(p, name, allow_outside, "ElementDataFile"), 0
    header_size = header_int(p, fields, "HeaderSize", "0", -1)
    with open(src, "rb") as f:
        f.seek(0, 2)
        size = f.tell()
        need = count * dt.itemsize
        if compressed:
            f.seek(start)
            a = np.frombuffer(inflate(src, f, need), dtype=dt).copy()
        else:
            if header_size == -1:
                start = size - need
            else:
                start += header_size
            if size - start != need:
                raise LoadError(
                    src,
                    f"file size does not match: expected {need} bytes of voxel data "
                    f"after {start} header bytes, found {size - start}",
                )
            f.seek(start)
            a = np.fromfile(f, dtype=dt, count=count)
    a = to_native(a).reshape(nz, ny, nx)
    try:
        return Volume(
            a,
            spacing,
            origin,
            direction,
            metadata={
                "format": "metaimage",
                "path": str(p),
                **({"data_file": str(src)} if src != p else {}),
            },
            # (an AnatomicalOrientation says the axes are the patient's)
            patient=bool(str(fields.get("AnatomicalOrientation", "")).strip("? ")),
            **meta,
        )
    except ValueError as e:
        raise LoadError(p, str(e)) from None


def save_metaimage(volume: Volume, path, compress: bool = False) -> Path:
    """Writes ``name.mhd`` + ``name.raw`` (or ``.zraw``), or a single ``.mha``."""
    p = Path(path)
    a = np.ascontiguousarray(volume.array)
    if a.dtype.name not in _NAMES:
        raise ValueError(f"MetaImage cannot store {a.dtype}")
    local = p.suffix.lower() == ".mha"
    data_name = "LOCAL" if local else p.with_suffix(".zraw" if compress else ".raw").name
    payload = a.astype(a.dtype.newbyteorder("<")).tobytes()
    if compress:
        payload = zlib.compress(payload)
    d = volume.direction
    lines = [
        "ObjectType = Image",
        "NDims = 3",
        "BinaryData = True",
        "BinaryDataByteOrderMSB = False",
        f"CompressedData = {'True' if compress else 'False'}",
        *([f"CompressedDataSize = {len(payload)}"] if compress else []),
        "TransformMatrix = " + " ".join(repr(float(x)) for x in d.T.reshape(-1)),
        "Offset = " + " ".join(repr(x) for x in volume.origin),
        "CenterOfRotation = 0 0 0",
        "AnatomicalOrientation = RAI",
        "ElementSpacing = " + " ".join(repr(x) for x in volume.spacing),
        "DimSize = " + " ".join(str(n) for n in volume.dims),
        f"ElementType = {_NAMES[a.dtype.name]}",
        f"ElementDataFile = {data_name}",
    ]
    header = ("\n".join(lines) + "\n").encode()
    if local:
        p.write_bytes(header + payload)
    else:
        p.write_bytes(header)
        (p.parent / data_name).write_bytes(payload)
    return p
