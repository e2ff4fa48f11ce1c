"""NIfTI-1/2 (.nii, .nii.gz) through nibabel. NIfTI's world is RAS+; voxray's is LPS, so the
affine's first two rows change sign: LPS = diag(−1, −1, 1) · RAS."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..volume import Volume
from ._common import check_allocation, loader, require_file, to_native

RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0])
_UNIT_MM = {"mm": 1.0, "micron": 1e-3, "meter": 1e3, "unknown": 1.0}


@loader
def load_nifti(path, **meta) -> Volume:
    import nibabel as nib

    p = require_file(path)
    try:
        img = nib.load(str(p))
    except Exception as e:
        raise LoadError(p, f"not a readable NIfTI file ({type(e).__name__}: {e})") from None
    shape = img.shape
    if len(shape) == 4 and shape[3] == 1:
        shape = shape[:3]
    if len(shape) == 2:
        shape = (*shape, 1)
    if len(shape) != 3:
        raise LoadError(
            p, f"only 3D scalar NIfTI volumes are supported, this one has shape {img.shape}"
        )
    hdr = img.header
    check_allocation(p, shape[::-1], hdr.get_data_dtype())
    try:
        a = np.asanyarray(img.dataobj)  # scaled by scl_slope/inter only where they are set
    except Exception as e:
        raise LoadError(p, f"cannot read the voxel data ({type(e).__name__}: {e})") from None
    a = a.reshape(shape, order="F")
    # nibabel indexes [i, j, k] with i fastest on disk: the transpose is the [z, y, x] view.
    a = to_native(np.ascontiguousarray(a.T))
    try:
        unit = hdr.get_xyzt_units()[0]
    except Exception:
        unit = "unknown"
    scale = _UNIT_MM.get(unit, 1.0)
    aff = RAS_TO_LPS @ np.asarray(img.affine, dtype=float)[:3]
    m = aff[:, :3] * scale
    spacing = np.linalg.norm(m, axis=0)
    if np.any(spacing <= 0):
        raise LoadError(p, f"the affine has a zero-length axis: {img.affine.tolist()}")
    try:
        return Volume(
            a,
            spacing,
            aff[:, 3] * scale,
            m / spacing,
            metadata={"format": "nifti", "path": str(p)},
            patient=True,  # (NIfTI's world is the subject's RAS, made LPS here)
            **meta,
        )
    except ValueError as e:
        raise LoadError(p, str(e)) from None


def save_nifti(volume: Volume, path) -> Path:
    import nibabel as nib

    aff = np.eye(4)
    aff[:3] = RAS_TO_LPS @ volume.affine[:3]
    img = nib.Nifti1Image(np.asarray(volume.array).T, aff)
    img.header.set_xyzt_units("mm")
    img.set_qform(aff, code=1)
    img.set_sform(aff, code=1)
    nib.save(img, str(path))
    return Path(path)
