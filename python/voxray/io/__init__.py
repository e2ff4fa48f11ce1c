"""Loaders and writers. ``load(path, **hints)`` detects the format; each format also has its
own function. The field's standard libraries do the parsing (pydicom, nibabel, tifffile,
pynrrd); voxray adds the geometry checks and the error messages."""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import FormatError, LoadError
from ..paths import output_path
from ..volume import Volume
from ._common import human_bytes, loader
from .dicom import list_series, load_dicom
from .dicom_write import save_dicom_series
from .metaimage import load_metaimage, save_metaimage
from .nifti import load_nifti, save_nifti
from .nrrd import load_nrrd, save_nrrd
from .numpy_io import load_numpy, save_numpy
from .raw import load_raw, load_slices, parse_scivis_name
from .tiff import load_tiff, save_tiff

__all__ = [
    "human_bytes",
    "load",
    "detect_format",
    "resolve_path",
    "save",
    "list_series",
    "load_raw",
    "load_slices",
    "load_dicom",
    "load_tiff",
    "load_nrrd",
    "load_metaimage",
    "load_nifti",
    "load_numpy",
]

FORMATS = ("raw", "raw-slices", "dicom", "tiff", "nrrd", "metaimage", "nifti", "numpy")


def _looks_dicom(p: Path) -> bool:
    try:
        with open(p, "rb") as f:
            head = f.read(132)
    except OSError:
        return False
    if head[128:132] == b"DICM":
        return True
    # Old files without the preamble start with a (0008,xxxx) group tag, little-endian.
    return len(head) >= 8 and head[0:2] == b"\x08\x00" and head[3] == 0


_HEADERS = (".mhd", ".nhdr")
_SINGLE = (".nii", ".nii.gz", ".nrrd", ".mha", ".npy", ".npz", ".raw", ".tif", ".tiff")


def resolve_path(path) -> Path:
    """A folder that holds exactly one volume file (besides notes and checksums) stands for
    that file; a MetaImage or detached-NRRD header stands for its data file beside it."""
    p = Path(path)
    if not p.is_dir():
        return p
    files = [f for f in p.iterdir() if f.is_file()]
    headers = [f for f in files if f.name.lower().endswith(_HEADERS)]
    if len(headers) == 1:
        return headers[0]
    single = [f for f in files if f.name.lower().endswith(_SINGLE)]
    if len(single) == 1 and not headers:
        return single[0]
    return p


_VOLUME_SUFFIXES = (".nii", ".nii.gz", ".nrrd", ".nhdr", ".mhd", ".mha", ".npy", ".npz")


def _is_volume_file(f: Path) -> bool:
    return f.name.lower().endswith(_VOLUME_SUFFIXES)


def detect_format(path, **hints) -> str:
    """The format name of `path` from its name, its contents and the hints given."""
    p = resolve_path(path)
    name = p.name.lower()
    if not p.exists():
        # a slice-series prefix such as .../CThead for CThead.1 … CThead.113
        pattern = re.compile(re.escape(p.name) + r"\.?\d+")
        if p.parent.is_dir() and any(pattern.fullmatch(f.name) for f in p.parent.iterdir()):
            return "raw-slices"
        raise LoadError(p, "no such file or directory")
    if p.is_dir():
        files = [f for f in p.iterdir() if f.is_file()]
        if not files:
            raise LoadError(p, "the folder is empty")
        if any(f.suffix.lower() in (".tif", ".tiff") for f in files):
            return "tiff"
        if any(f.suffix.lower() == ".dcm" or _looks_dicom(f) for f in files[:50]):
            return "dicom"
        if all(
            re.search(r"\.\d+$", f.name)
            for f in files
            if not f.name.startswith(".")
            and f.suffix.lower() not in (".md", ".txt", ".info")
            and f.name != "SHA256SUMS"
        ):
            return "raw-slices"
        volumes = sorted(f.name for f in files if _is_volume_file(f))
        if volumes:
            raise FormatError(
                p,
                f"holds {len(volumes)} volume file{'s' if len(volumes) > 1 else ''}, not one series; "
                "load one of them: " + ", ".join(volumes),
            )
        raise FormatError(
            p,
            "cannot tell the format of this folder (expected DICOM files, TIFF "
            "slices or numbered raw slices)",
        )
    if name.endswith((".nii", ".nii.gz")):
        return "nifti"
    if name.endswith((".nrrd", ".nhdr")):
        return "nrrd"
    if name.endswith((".mhd", ".mha")):
        return "metaimage"
    if name.endswith((".npy", ".npz")):
        return "numpy"
    if name.endswith((".tif", ".tiff")):
        return "tiff"
    if name.endswith((".dcm", ".dicom", ".ima")) or _looks_dicom(p):
        return "dicom"
    if re.search(r"\.\d+$", name) and hints.get("dims") is None:
        return "raw-slices"
    if (
        name.endswith((".raw", ".bin", ".dat", ".img"))
        or parse_scivis_name(p.name)
        or hints.get("dims")
    ):
        return "raw"
    raise FormatError(
        p,
        "unknown format; voxray reads DICOM, NIfTI (.nii/.nii.gz), NRRD (.nrrd/.nhdr), "
        "MetaImage (.mhd/.mha), TIFF, NumPy (.npy/.npz), raw (.raw with dims=... and dtype=... "
        "or name_XxYxZ_type.raw) and numbered raw slices (name.1, name.2, …)",
    )


@loader
def load(path, format: str | None = None, **hints) -> Volume:
    """Loads a volume, detecting the format.

    Hints for headerless data: ``dims=(nx, ny, nz)``, ``dtype``, ``endian='little'|'big'``,
    ``offset`` (header bytes), ``spacing=(sx, sy, sz)``; for DICOM ``series=UID``; for ``.npz``
    ``key``. Geometry hints (``spacing``, ``origin``, ``direction``) override the file's.
    ``allow_outside=True`` lets an NRRD or MetaImage header name a data file outside its own
    folder (refused otherwise: a header must not be a way to read any file).
    """
    if isinstance(path, (list, tuple)):
        return load_dicom(list(path), series=hints.get("series"))
    hints = {k: v for k, v in hints.items() if v is not None}
    fmt = format or detect_format(path, **hints)
    if fmt != "dicom" and fmt != "raw-slices":
        path = resolve_path(path)
    if fmt not in FORMATS:
        raise FormatError(path, f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
    geo = {k: hints.pop(k) for k in ("spacing", "origin", "direction") if k in hints}
    allow_outside = bool(hints.pop("allow_outside", False))
    series = hints.pop("series", None)
    key = hints.pop("key", None)
    if fmt == "raw":
        return load_raw(path, **hints, **geo)
    if fmt == "raw-slices":
        return load_slices(path, **hints, **geo)
    raw_only = {k for k in ("dims", "dtype", "endian", "offset") if k in hints}
    if raw_only:
        raise LoadError(path, f"{', '.join(sorted(raw_only))} only apply to raw data, not to {fmt}")
    if fmt == "dicom":
        vol = load_dicom(path, series=series)
    elif fmt == "numpy":
        return load_numpy(path, key=key, **geo)
    elif fmt == "nrrd":
        vol = load_nrrd(path, allow_outside=allow_outside)
    elif fmt == "metaimage":
        vol = load_metaimage(path, allow_outside=allow_outside)
    else:
        vol = {"tiff": load_tiff, "nifti": load_nifti}[fmt](path)
    if geo:
        vol = vol.with_geometry(**geo)
    return vol


_WRITERS = {
    ".nrrd": save_nrrd,
    ".nhdr": save_nrrd,
    ".mhd": save_metaimage,
    ".mha": save_metaimage,
    ".nii": save_nifti,
    ".gz": save_nifti,
    ".tif": save_tiff,
    ".tiff": save_tiff,
    ".npy": save_numpy,
    ".npz": save_numpy,
}


def save(
    volume: Volume,
    path,
    format: str | None = None,
    overwrite: bool = False,
    *,
    parents: bool = False,
) -> Path:
    """Writes `volume`; the format follows the extension (``format='dicom'`` writes a folder,
    ``format='raw'`` headerless voxels). Existing files are never replaced unless
    ``overwrite=True``, nor missing folders made unless ``parents=True``."""
    p = output_path(path, overwrite=overwrite, parents=parents)
    if format == "dicom" or (format is None and p.suffix == ""):
        return save_dicom_series(volume, p)
    if format == "raw" or p.suffix.lower() == ".raw":
        volume.array.astype(volume.dtype.newbyteorder("<")).tofile(str(p))
        return p
    writer = _WRITERS.get(p.suffix.lower())
    if writer is None or (p.suffix.lower() == ".gz" and not p.name.lower().endswith(".nii.gz")):
        raise ValueError(f"{p}: cannot tell which format to write from the extension")
    return writer(volume, p)
