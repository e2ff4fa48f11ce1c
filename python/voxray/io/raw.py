"""Headerless raw volumes and raw slice series (``CThead.1 … CThead.113``)."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..volume import Volume
from ._common import check_allocation, loader, natural_key, parse_dtype, read_exact, require_file

# name_XxYxZ_type.raw, as in the Open SciVis collection
_SCIVIS = re.compile(r"_(\d+)x(\d+)x(\d+)_(u?int(?:8|16|32)|float(?:32|64))\.raw$", re.I)


def parse_scivis_name(name: str):
    """``(dims, dtype)`` from a ``name_XxYxZ_type.raw`` file name, or None."""
    m = _SCIVIS.search(name)
    if not m:
        return None
    return (int(m[1]), int(m[2]), int(m[3])), m[4].lower()


@loader
def load_raw(
    path,
    dims=None,
    dtype=None,
    endian: str = "little",
    offset: int = 0,
    spacing=None,
    origin=None,
    direction=None,
    **meta,
) -> Volume:
    """Reads a headerless raw volume (x fastest, then y, then z).

    ``dims`` and ``dtype`` come from the caller or from the ``name_XxYxZ_type.raw`` naming of the
    Open SciVis datasets. The file size must equal ``offset + nx·ny·nz·bytes per voxel``.
    """
    p = require_file(path)
    if dims is None or dtype is None:
        parsed = parse_scivis_name(p.name)
        if parsed is None:
            raise LoadError(
                p,
                "a raw file needs its dims and voxel type: pass dims=(nx, ny, nz) and dtype=TYPE, "
                "or name it name_XxYxZ_type.raw",
            )
        dims = dims if dims is not None else parsed[0]
        dtype = dtype if dtype is not None else parsed[1]
    dims = _dims3(p, dims)
    if offset < 0:
        raise LoadError(p, f"header offset must be ≥ 0, got {offset}")
    dt = parse_dtype(dtype, endian, path=p)
    nx, ny, nz = dims
    check_allocation(p, (nz, ny, nx), dt)
    a = read_exact(p, int(offset), nx * ny * nz, dt).reshape(nz, ny, nx)
    return Volume(
        a,
        spacing or (1.0, 1.0, 1.0),
        origin or (0.0, 0.0, 0.0),
        direction,
        metadata={"format": "raw", "path": str(p)},
        **meta,
    )


def _dims3(p, dims):
    try:
        d = tuple(int(x) for x in dims)
    except (TypeError, ValueError):
        raise LoadError(p, f"dims must be three integers (nx, ny, nz), got {dims!r}") from None
    if len(d) != 3 or min(d) < 1:
        raise LoadError(p, f"dims must be three positive integers (nx, ny, nz), got {dims!r}")
    return d


_NUMBERED = re.compile(r"^(.*?)(\d+)$")


def slice_series_files(path) -> list[Path]:
    """The files of a numbered slice series, in natural numeric order.

    `path` may be the folder, one of the files (``CThead.57``) or the common prefix
    (``.../CThead``). Files must share the prefix and differ only in their trailing number.
    """
    p = Path(path)
    if p.is_dir():
        files = [f for f in p.iterdir() if f.is_file() and _NUMBERED.match(f.name)]
        stems = {_NUMBERED.match(f.name)[1] for f in files}
        if len(stems) > 1:
            raise LoadError(
                p,
                f"the folder holds several numbered series ({', '.join(sorted(stems))}); "
                "pass one file or the prefix of the one you want",
            )
    else:
        m = _NUMBERED.match(p.name)
        stems = {m[1]} if (m and p.exists()) else {p.name, p.name + "."}
        parent = p.parent
        if not parent.is_dir():
            raise LoadError(p, "no such file or directory")
        files = [
            f
            for f in parent.iterdir()
            if f.is_file() and (g := _NUMBERED.match(f.name)) and g[1] in stems
        ]
    if not files:
        raise LoadError(p, "no numbered slice files found (expected names like name.1, name.2, …)")
    files.sort(key=lambda f: natural_key(f.name))
    numbers = [int(_NUMBERED.match(f.name)[2]) for f in files]
    if len(set(numbers)) != len(numbers):
        raise LoadError(p, "two slice files carry the same number")
    # (from the sorted numbers' steps, never a set of every number in between: sl.1 and
    # sl.1000000000000 are two files, not a trillion)
    gaps = [(a, b) for a, b in zip(numbers, numbers[1:], strict=False) if b - a > 1]
    if gaps:
        n_missing = sum(b - a - 1 for a, b in gaps)
        shown = []
        for a, b in gaps:
            shown.extend(range(a + 1, min(b, a + 1 + 10 - len(shown))))
            if len(shown) >= 10:
                break
        more = " …" if n_missing > len(shown) else ""
        raise LoadError(
            p,
            f"the slice series has gaps: {n_missing} numbers are missing "
            f"({', '.join(map(str, shown))}{more})",
        )
    return files


def _guess_endian(sample: np.ndarray) -> str:
    """For 16-bit slices of unknown byte order: the order whose image is smoother.

    Reading with the wrong order puts the noisy low byte into the high byte, so neighbouring
    pixels jump by thousands; the right order has the smaller total variation.
    """
    le = sample.astype(np.int64)
    be = sample.byteswap().astype(np.int64)
    tv = lambda a: np.abs(np.diff(a, axis=-1)).sum()  # noqa: E731
    return "little" if tv(le) <= tv(be) else "big"


@loader
def load_slices(
    path,
    dims=None,
    dtype="uint16",
    endian: str | None = None,
    offset: int = 0,
    spacing=None,
    origin=None,
    direction=None,
    **meta,
) -> Volume:
    """Reads a series of headerless raw slices, one file per slice, in natural numeric order.

    ``dims`` is ``(nx, ny)`` or ``(nx, ny, nz)``; square slices are inferred from the file size.
    Without ``endian`` the byte order of 16-bit data is guessed from the data, with a warning.
    """
    files = slice_series_files(path)
    first = files[0]
    size = first.stat().st_size
    itemsize = parse_dtype(dtype, "little", path=first).itemsize
    if dims is None:
        n = size - offset
        side = int(round((n / itemsize) ** 0.5))
        if side * side * itemsize != n:
            raise LoadError(
                first, f"cannot infer the slice size from {size} bytes: pass dims=(nx, ny)"
            )
        nx = ny = side
    else:
        d = tuple(int(x) for x in dims)
        nx, ny = d[0], d[1]
        if len(d) == 3 and d[2] != len(files):
            raise LoadError(path, f"dims say {d[2]} slices but {len(files)} files were found")
    if endian is None:
        if itemsize == 1:
            endian = "little"
        else:
            probe = read_exact(
                files[len(files) // 2], offset, nx * ny, parse_dtype(dtype, "little")
            )
            endian = _guess_endian(probe.view(np.uint16) if itemsize == 2 else probe)
            warnings.warn(
                f"{path}: byte order not given; the data look {endian}-endian "
                "(pass endian='big' or endian='little' to set it)",
                stacklevel=2,
            )
    dt = parse_dtype(dtype, endian, path=first)
    check_allocation(path, (len(files), ny, nx), dt)
    out = np.empty((len(files), ny, nx), dtype=dt.newbyteorder("="))
    for k, f in enumerate(files):
        out[k] = read_exact(f, offset, nx * ny, dt).reshape(ny, nx)
    return Volume(
        out,
        spacing or (1.0, 1.0, 1.0),
        origin or (0.0, 0.0, 0.0),
        direction,
        metadata={"format": "raw-slices", "path": str(path), "files": len(files), "endian": endian},
        **meta,
    )
