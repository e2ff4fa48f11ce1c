"""Helpers shared by the loaders: hints, the memory guard, natural sorting."""

from __future__ import annotations

import functools
import os
import re
import zlib
from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..volume import Volume

_DTYPES = {
    "uint8": "u1",
    "u8": "u1",
    "uchar": "u1",
    "int8": "i1",
    "i8": "i1",
    "char": "i1",
    "uint16": "u2",
    "u16": "u2",
    "ushort": "u2",
    "int16": "i2",
    "i16": "i2",
    "short": "i2",
    "uint32": "u4",
    "u32": "u4",
    "uint": "u4",
    "int32": "i4",
    "i32": "i4",
    "int": "i4",
    "float32": "f4",
    "f32": "f4",
    "float": "f4",
    "float64": "f8",
    "f64": "f8",
    "double": "f8",
}


def parse_dtype(name, endian: str = "little", *, path="") -> np.dtype:
    """A voxel type name (``uint16``, ``int16``, ``float32``…) and a byte order → numpy dtype."""
    key = str(name).lower()
    if key not in _DTYPES:
        try:
            dt = np.dtype(name)
        except TypeError:
            raise LoadError(
                path,
                f"unknown voxel type {name!r}; use one of "
                "uint8, int8, uint16, int16, uint32, int32, float32, float64",
            ) from None
        key = dt.name
        if key not in _DTYPES:
            raise LoadError(path, f"unsupported voxel type {name!r}")
    if endian not in ("little", "big"):
        raise LoadError(path, f"byte order must be 'little' or 'big', got {endian!r}")
    return np.dtype(("<" if endian == "little" else ">") + _DTYPES[key])


def physical_memory() -> int:
    """Bytes of RAM in this machine (a large number where the OS does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 1 << 46


def check_allocation(path, shape, dtype) -> int:
    """Fails before allocating when a header claims more voxels than the machine can hold."""
    try:
        n = 1
        for s in shape:
            s = int(s)
            if s <= 0:
                raise LoadError(
                    path, f"the header claims dims {tuple(shape)}: every size must be positive"
                )
            n *= s
    except (TypeError, ValueError) as e:
        if isinstance(e, LoadError):
            raise
        raise LoadError(path, f"the header claims invalid dims {shape!r}") from None
    nbytes = n * np.dtype(dtype).itemsize
    mem = physical_memory()
    cap = os.environ.get("VOXRAY_MAX_BYTES")  # (a lower ceiling, for servers and fuzzing)
    limit = min(mem, int(cap)) if cap and cap.isdigit() else mem
    if nbytes > limit:
        dims = " × ".join(str(int(s)) for s in reversed(list(shape)))
        what = "this machine's" if limit == mem else "the VOXRAY_MAX_BYTES limit of"
        raise LoadError(
            path,
            f"the header claims {dims} {np.dtype(dtype).name} voxels = {human_bytes(nbytes)}, "
            f"more than {what} {human_bytes(limit)}",
        )
    return nbytes


def human_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def natural_key(name: str):
    """Sort key that orders ``a.2`` before ``a.10`` (numbers compare as numbers)."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


def to_native(a: np.ndarray) -> np.ndarray:
    """Native byte order in place where possible (no second copy)."""
    if a.dtype.isnative:
        return a
    if a.flags.writeable:
        a.byteswap(inplace=True)
        return a.view(a.dtype.newbyteorder("="))
    return a.astype(a.dtype.newbyteorder("="))


def apply_hints(vol: Volume, spacing=None, origin=None, direction=None) -> Volume:
    """Geometry given by the caller overrides what the file says."""
    if spacing is None and origin is None and direction is None:
        return vol
    return vol.with_geometry(spacing=spacing, origin=origin, direction=direction)


def require_file(path) -> Path:
    p = Path(path)
    if not p.exists():
        raise LoadError(p, "no such file or directory")
    if p.is_dir():
        return p  # (a series: its loader reads the files in it)
    if not p.is_file():
        raise LoadError(p, "is not a regular file (a device, a pipe or a socket)")
    if p.stat().st_size == 0:
        raise LoadError(p, "the file is empty")
    return p


def read_exact(path, offset: int, count: int, dtype) -> np.ndarray:
    """Reads `count` voxels of `dtype` after `offset` bytes, checking the file size first."""
    p = Path(path)
    size = p.stat().st_size
    need = offset + count * np.dtype(dtype).itemsize
    if size != need:
        raise LoadError(
            p,
            f"file size does not match: expected {need} bytes ({offset} header + {count} voxels "
            f"× {np.dtype(dtype).itemsize} bytes), found {size}",
        )
    with open(p, "rb") as f:
        f.seek(offset)
        a = np.fromfile(f, dtype=dtype, count=count)
    if a.size != count:
        raise LoadError(p, f"expected {count} voxels, could read only {a.size}")
    return to_native(a)


def data_file(header: Path, name: str, allow_outside: bool, field: str) -> Path:
    """The data file a header names, confined to the header's folder unless `allow_outside`
    (a header must not be a way to read any file on the machine), and a regular file."""
    src = Path(name)
    src = src if src.is_absolute() else header.parent / src
    try:
        inside = src.resolve().is_relative_to(header.parent.resolve())
    except (OSError, ValueError) as e:
        raise LoadError(header, f"{field} {name!r} cannot be resolved ({e})") from None
    if not inside and not allow_outside:
        raise LoadError(
            header,
            f"{field} {name!r} lies outside the header's folder; pass allow_outside=True to read it",
        )
    try:
        if not src.exists():
            raise LoadError(header, f"its data file {src} does not exist")
        if not src.is_file():
            raise LoadError(header, f"its data file {src} is not a regular file")
    except OSError as e:  # (a name too long, or one the system refuses)
        raise LoadError(
            header, f"{field} {name!r} is not a usable file name ({e.strerror})"
        ) from None
    return src


def inflate(src: Path, stream, need: int, wbits: int = zlib.MAX_WBITS) -> bytes:
    """Decompresses `stream` (zlib; gzip with ``wbits=31``) into exactly `need` bytes: reading
    stops as soon as the data would exceed what the header claims (a decompression bomb stops
    there), and a short or corrupt stream is an error naming `src`."""
    d = zlib.decompressobj(wbits)
    out = bytearray()
    try:
        while True:
            chunk = stream.read(1 << 20)
            if not chunk:
                break
            out += d.decompress(chunk, need + 1 - len(out))
            if len(out) > need or d.unconsumed_tail:
                raise LoadError(
                    src, f"the compressed data hold more than the {need} bytes the header claims"
                )
            if d.eof:
                break
        out += d.flush()
    except zlib.error as e:
        raise LoadError(src, f"compressed data are corrupt ({e})") from None
    if len(out) != need:
        raise LoadError(src, f"decompressed data hold {len(out)} bytes, expected {need}")
    return bytes(out)


def header_int(p: Path, fields: dict, key: str, default: str, lo: int = 0, hi: int = 2**62) -> int:
    """An integer header field, checked: a LoadError naming the file and the field otherwise."""
    text = str(fields.get(key, default)).strip()
    try:
        v = int(text)
    except ValueError:
        try:
            f = float(text)
        except ValueError:
            raise LoadError(p, f"{key} = {text!r} is not an integer") from None
        if not f.is_integer():
            raise LoadError(p, f"{key} = {text!r} is not an integer") from None
        v = int(f)
    if not lo <= v <= hi:
        raise LoadError(p, f"{key} = {v} is outside {lo} … {hi}")
    return v


def loader(fn):
    """Makes every failure of a loader a LoadError naming the file: its own checks say what is
    wrong field by field; this catches what a parser underneath raises on input nobody
    foresaw, so that no other library's exception reaches the caller."""

    @functools.wraps(fn)
    def wrapped(path, *args, **kwargs):
        try:
            return fn(path, *args, **kwargs)
        except LoadError:
            raise
        except MemoryError:
            raise LoadError(_name(path), "not enough memory to read it") from None
        except Exception as e:
            # (whatever class a parser uses: ValueError and TypeError mostly, but pydicom
            # raises NotImplementedError for an unknown VR and BytesLengthException for a
            # short value)
            msg = str(e).strip() or "(no message)"
            raise LoadError(
                _name(path), f"cannot read it ({type(e).__name__}: {msg[:300]})"
            ) from None

    return wrapped


def _name(path):
    return path[0] if isinstance(path, (list, tuple)) and path else path
