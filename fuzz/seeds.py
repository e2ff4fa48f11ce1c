"""The seed corpus: small valid files of every format, made by voxray itself (no data copied),
with variants that reach the loaders' less common paths (detached and compressed data,
anisotropic spacing, rotated directions, several types)."""

from __future__ import annotations

import gzip
import zlib
from pathlib import Path

import numpy as np

import voxray

# target name → file suffix the loader is reached through
SUFFIXES = {
    "nrrd": ".nrrd",
    "nhdr": ".nhdr",
    "metaimage": ".mhd",
    "mha": ".mha",
    "nifti": ".nii",
    "numpy": ".npy",
    "npz": ".npz",
    "tiff": ".tif",
    "dicom": ".dcm",
}


def _volumes():
    rng = np.random.default_rng(0)
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    yield voxray.Volume(rng.integers(0, 255, (3, 4, 5)).astype(np.uint8), (1, 1, 2), patient=True)
    yield voxray.Volume(
        rng.integers(-1000, 2000, (2, 3, 4)).astype(np.int16),
        (0.5, 0.7, 1.5),
        (1, 2, 3),
        rot,
        unit="HU",
        patient=True,
    )
    yield voxray.Volume(rng.random((2, 2, 3)).astype(np.float32), (1, 1, 1))


class _Fixed:
    """The DICOM writer's UIDs and date made fixed, so that the corpus (and with it a fuzz run
    of a set number of inputs and a fixed seed) is the same every time."""

    def __enter__(self):
        import datetime

        import pydicom.uid

        from voxray.io import dicom_write

        n = iter(range(1, 1 << 30))
        self._saved = (pydicom.uid.generate_uid, dicom_write.datetime)
        pydicom.uid.generate_uid = lambda *a, **k: f"1.2.826.0.1.3680043.10.1.{next(n)}"

        class _Clock:
            class datetime:
                @staticmethod
                def now():
                    return datetime.datetime(2026, 1, 1, 12, 0, 0)

        dicom_write.datetime = _Clock
        return self

    def __exit__(self, *exc):
        import pydicom.uid

        from voxray.io import dicom_write

        pydicom.uid.generate_uid, dicom_write.datetime = self._saved


def write_corpus(root: Path) -> dict[str, list[Path]]:
    """Writes the seeds into `root/<target>/` and returns them by target."""
    with _Fixed():
        return _write_corpus(root)


def _write_corpus(root: Path) -> dict[str, list[Path]]:
    root = Path(root)
    out: dict[str, list[Path]] = {}
    work = root / "_work"
    work.mkdir(parents=True, exist_ok=True)
    for i, v in enumerate(_volumes()):
        for target, suffix in SUFFIXES.items():
            folder = root / target
            folder.mkdir(parents=True, exist_ok=True)
            p = folder / f"seed{i}{suffix}"
            try:
                if target == "dicom":
                    if v.dtype.kind == "f":
                        continue
                    series = voxray.save(v, work / f"dcm{i}", format="dicom", overwrite=True)
                    p.write_bytes(sorted(series.iterdir())[0].read_bytes())
                elif target == "nhdr":
                    raw = p.with_suffix(".raw")
                    raw.write_bytes(np.ascontiguousarray(v.array).tobytes())
                    p.write_text(
                        f"NRRD0004\ntype: {v.dtype.name}\ndimension: 3\nsizes: {' '.join(map(str, v.dims))}\n"
                        f"space: left-posterior-superior\nspace directions: (1,0,0) (0,1,0) (0,0,2)\n"
                        f"endian: little\nencoding: raw\ndata file: {raw.name}\n"
                    )
                elif target == "mha":
                    voxray.save(v, p.with_suffix(".mhd"), overwrite=True)
                    hdr = (
                        p.with_suffix(".mhd")
                        .read_text()
                        .replace(
                            f"ElementDataFile = {p.with_suffix('.raw').name}",
                            "ElementDataFile = LOCAL",
                        )
                    )
                    p.write_bytes(hdr.encode() + np.ascontiguousarray(v.array).tobytes())
                    p.with_suffix(".mhd").unlink()
                else:
                    voxray.save(v, p, overwrite=True)
            except ValueError:
                continue
            out.setdefault(target, []).append(p)
    # compressed variants: a zlib MetaImage and a gzip NRRD
    a = np.arange(60, dtype=np.uint8).reshape(3, 4, 5)
    z = root / "metaimage" / "zseed.mhd"
    (root / "metaimage" / "zseed.zraw").write_bytes(zlib.compress(a.tobytes()))
    z.write_text(
        "ObjectType = Image\nNDims = 3\nDimSize = 5 4 3\nElementType = MET_UCHAR\n"
        "CompressedData = True\nElementSpacing = 1 1 1\nElementDataFile = zseed.zraw\n"
    )
    out["metaimage"].append(z)
    g = root / "nrrd" / "gseed.nrrd"
    g.write_bytes(
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 4 3\nencoding: gzip\n\n"
        + gzip.compress(a.tobytes())
    )
    out["nrrd"].append(g)
    return out
