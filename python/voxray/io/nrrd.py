"""NRRD (pynrrd), attached or detached (.nhdr), with space directions and origin."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..volume import Volume
from ._common import check_allocation, data_file, inflate, loader, require_file, to_native

# the NRRD spaces named after the patient's axes
_ANATOMICAL = {
    "left-posterior-superior",
    "lps",
    "right-anterior-superior",
    "ras",
    "left-anterior-superior",
    "las",
}
# NRRD space → sign flips that take it to LPS
_SPACES = {
    "left-posterior-superior": (1, 1, 1),
    "lps": (1, 1, 1),
    "right-anterior-superior": (-1, -1, 1),
    "ras": (-1, -1, 1),
    "left-anterior-superior": (1, -1, 1),
    "las": (1, -1, 1),
    "scanner-xyz": (1, 1, 1),
    "3d-right-handed": (1, 1, 1),
}


def _header_end(p: Path) -> int:
    """Where an attached NRRD's data begin: after the blank line that ends the header."""
    with open(p, "rb") as f:
        for _ in range(100_000):
            line = f.readline()
            if not line or not line.strip():
                return f.tell()
    raise LoadError(p, "the NRRD header does not end within 100000 lines")


def _check_data(p: Path, header, dt, allow_outside: bool):
    """What pynrrd would read, checked first: the data file confined to the header's folder,
    the skips within the file, and compressed data no larger than the header claims."""
    name = header.get("data file") or header.get("datafile")
    if name is not None and str(name).strip().upper().startswith("LIST"):
        raise LoadError(p, "data file LIST: NRRD file lists are not supported")
    src = data_file(p, str(name), allow_outside, "data file") if name is not None else p
    start = 0 if name is not None else _header_end(p)
    size = src.stat().st_size
    for key in ("line skip", "byte skip"):
        try:
            v = int(header.get(key, 0))
        except (TypeError, ValueError):
            raise LoadError(p, f"{key} {header.get(key)!r} is not an integer") from None
        if not (-1 if key == "byte skip" else 0) <= v <= size:
            raise LoadError(p, f"{key} {v} lies outside the data file's {size} bytes")
    need = int(np.prod([int(s) for s in header.get("sizes", [])])) * dt.itemsize
    encoding = str(header.get("encoding", "raw")).lower()
    if encoding in ("gzip", "gz") and int(header.get("line skip", 0)) == 0:
        with open(src, "rb") as f:
            f.seek(start + max(int(header.get("byte skip", 0)), 0))
            inflate(src, f, need, wbits=47)  # (gzip or zlib: the header says which loosely)
    return src


@loader
def load_nrrd(path, allow_outside: bool = False, **meta) -> Volume:
    """An NRRD (attached or detached); a detached data file must lie in the header's folder
    unless ``allow_outside=True`` (then the metadata names it as ``data_file``)."""
    import nrrd

    p = require_file(path)
    try:
        header = nrrd.read_header(str(p))
    except Exception as e:
        raise LoadError(p, f"not a readable NRRD header ({type(e).__name__}: {e})") from None
    space = str(header.get("space", "left-posterior-superior")).lower()
    if "space" in header and space not in _SPACES:
        raise LoadError(
            p,
            f"space {header['space']!r} is not one voxel reads (known: {', '.join(sorted(_SPACES))})",
        )
    kinds = [str(k).lower() for k in header.get("kinds", [])]
    if any(k not in ("domain", "space", "none", "???") for k in kinds):
        raise LoadError(
            p,
            f"kinds {header.get('kinds')} say this is not a scalar volume (only spatial axes are)",
        )
    sizes = [int(s) for s in header.get("sizes", [])]
    if header.get("dimension", len(sizes)) != 3:
        raise LoadError(p, f"only 3D scalar NRRD volumes are supported, this one has sizes {sizes}")
    dt = _nrrd_dtype(p, header)
    check_allocation(p, sizes, dt)
    src = _check_data(p, header, dt, allow_outside)
    try:
        data, header = nrrd.read(str(p), index_order="C")
    except Exception as e:
        raise LoadError(p, f"cannot read the NRRD data ({type(e).__name__}: {e})") from None
    flip = np.array(_SPACES.get(str(header.get("space", "lps")).lower(), (1, 1, 1)), dtype=float)
    if "space directions" in header and header["space directions"] is not None:
        sd = np.asarray(header["space directions"], dtype=float)
        if sd.shape != (3, 3) or not np.all(np.isfinite(sd)):
            raise LoadError(
                p, f"space directions {header['space directions']!r} are not three 3-vectors"
            )
        cols = (sd * flip).T  # row k of space directions is axis k's vector
        spacing = np.linalg.norm(cols, axis=0)
        direction = cols / spacing
    else:
        spacing = np.asarray(header.get("spacings", [1.0, 1.0, 1.0]), dtype=float)
        spacing = np.where(np.isfinite(spacing), spacing, 1.0)
        direction = np.diag(flip)
    origin = np.asarray(header.get("space origin", [0.0, 0.0, 0.0]), dtype=float).reshape(-1)
    if origin.shape != (3,):
        raise LoadError(p, f"space origin {header.get('space origin')!r} is not three numbers")
    origin = origin * flip
    try:
        return Volume(
            to_native(np.ascontiguousarray(data)),
            spacing,
            origin,
            direction,
            metadata={
                "format": "nrrd",
                "path": str(p),
                **({"data_file": str(src)} if src != p else {}),
            },
            # (an anatomical space makes the world a patient's; scanner and plain 3D spaces do not)
            patient=str(header.get("space", "")).lower() in _ANATOMICAL,
            **meta,
        )
    except ValueError as e:
        raise LoadError(p, str(e)) from None


_NRRD_TYPES = {
    "i1": ("signed char", "int8", "int8_t"),
    "u1": ("uchar", "unsigned char", "uint8", "uint8_t"),
    "i2": ("short", "short int", "signed short", "signed short int", "int16", "int16_t"),
    "u2": ("ushort", "unsigned short", "unsigned short int", "uint16", "uint16_t"),
    "i4": ("int", "signed int", "int32", "int32_t"),
    "u4": ("uint", "unsigned int", "uint32", "uint32_t"),
    "i8": (
        "longlong",
        "long long",
        "long long int",
        "signed long long",
        "signed long long int",
        "int64",
        "int64_t",
    ),
    "u8": ("ulonglong", "unsigned long long", "unsigned long long int", "uint64", "uint64_t"),
    "f4": ("float",),
    "f8": ("double",),
}
_NRRD_LOOKUP = {name: code for code, names in _NRRD_TYPES.items() for name in names}


def _nrrd_dtype(p, header):
    code = _NRRD_LOOKUP.get(str(header.get("type", "")).strip().lower())
    if code is None:
        raise LoadError(p, f"unknown NRRD type {header.get('type')!r}")
    return np.dtype(code)


def save_nrrd(volume: Volume, path):
    import nrrd

    sd = (volume.direction * np.asarray(volume.spacing)).T  # row k: axis k's vector in LPS
    # (a patient's frame is named as such; other data keep plain 3D coordinates)
    space = {"space": "left-posterior-superior"} if volume.patient else {"space dimension": 3}
    header = {
        **space,
        "space directions": sd,
        "space origin": np.asarray(volume.origin),
        "kinds": ["domain", "domain", "domain"],
        "encoding": "gzip",
    }
    nrrd.write(str(path), np.ascontiguousarray(volume.array), header, index_order="C")
    return path
