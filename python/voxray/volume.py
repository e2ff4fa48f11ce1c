"""The volume model: a numpy array in its native type plus its world geometry.

Conventions (the same as SimpleITK's):

* the array is indexed ``[z, y, x]`` (x fastest, as on disk);
* ``dims``, ``spacing``, ``origin`` and world points are ``(x, y, z)``, in millimetres, in the
  LPS patient frame of DICOM;
* ``world = origin + direction @ (index * spacing)``, where column k of the 3×3 ``direction``
  is the world direction of index axis k.
"""

from __future__ import annotations

import warnings

import numpy as np

SUPPORTED_DTYPES = ("uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64")


def _vec3(name, v, positive=False) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be three finite numbers (x, y, z), got {v!r}")
    if positive and np.any(a <= 0):
        raise ValueError(f"{name} must be positive, got ({', '.join(f'{x:g}' for x in a)})")
    return a


def orthonormal_direction(direction, *, tolerance=1e-4, source="direction") -> np.ndarray:
    """Returns `direction` as a 3×3 float64 matrix, checking that it is orthonormal.

    Matrices within 1e-2 of orthonormal (rounding in file headers) are snapped to the nearest
    rotation by the polar decomposition; anything else is an error, since spacing and a shear
    cannot be told apart in a single matrix.
    """
    d = np.asarray(direction, dtype=np.float64)
    if d.shape == (9,):
        d = d.reshape(3, 3)
    if d.shape != (3, 3) or not np.all(np.isfinite(d)):
        raise ValueError(f"{source} must be a 3×3 matrix of finite numbers, got {direction!r}")
    err = np.abs(d.T @ d - np.eye(3)).max()
    if err > tolerance:
        if err > 1e-2:
            raise ValueError(
                f"{source} is not orthonormal (|DᵀD − I| = {err:.3g}); a sheared or scaled "
                "direction matrix is not supported"
            )
        u, _, vt = np.linalg.svd(d)
        d = u @ vt
    return d


class Volume:
    """A regular grid of scalars with spacing, origin and orientation.

    ``Volume(array, spacing=..., origin=..., direction=...)`` wraps a numpy array without
    copying it (a 2D array becomes a single slice). ``patient=True`` says the world frame is
    a patient's (LPS mm, as the medical loaders set it), so the default 3D view is the
    anterior one; ``unit="HU"`` says the values are Hounsfield units. Arrays of a non-native byte order, of
    ``bool``, ``float16`` or 64-bit integer type are converted once, with a warning.
    """

    def __init__(
        self,
        array,
        spacing=(1.0, 1.0, 1.0),
        origin=(0.0, 0.0, 0.0),
        direction=None,
        *,
        unit: str = "",
        modality: str = "",
        description: str = "",
        metadata: dict | None = None,
        patient: bool = False,
    ):
        a = np.asarray(array)
        if a.ndim == 2:
            a = a[np.newaxis]
        if a.ndim != 3:
            raise ValueError(f"a volume array must be 3D [z, y, x], got shape {a.shape}")
        if 0 in a.shape:
            raise ValueError(f"a volume must have at least one voxel per axis, got shape {a.shape}")
        a = _native(a)
        self._array = a
        self._spacing = _vec3("spacing", spacing, positive=True)
        self._origin = _vec3("origin", origin)
        self._direction = orthonormal_direction(np.eye(3) if direction is None else direction)
        self.unit = unit
        self.modality = modality
        self.description = description
        self.metadata = dict(metadata or {})
        self.patient = bool(patient)
        self._range = None
        self._nan_count = None
        self._auto_tf = None  # (`transfer.auto`, made on first use)
        self._prepared = None

    def modified(self):
        """Call after changing the voxels in place (``vol.array[...] = ...``): forgets the cached
        value range and the acceleration structures renders keep (as VTK's ``Modified()``).
        Without it a change of shape or type is still noticed, and most edits are (renders
        compare a hash of 4096 voxels), but not every one."""
        self._range = None
        self._nan_count = None
        self._auto_tf = None
        if self._prepared is not None:
            self._prepared.clear()

    def prepared(self):
        """The engine's per-volume structures (macrocell grids, gradient caches), shared by
        every render of this volume and built on first use."""
        if self._prepared is None:
            from . import _core

            self._prepared = _core.Prepared()
        return self._prepared

    @property
    def accel_nbytes(self) -> tuple[int, int]:
        """Bytes the renders' structures hold now: ``(acceleration, gradient caches)``."""
        return (0, 0) if self._prepared is None else self._prepared.nbytes()

    @property
    def table_nbytes(self) -> int:
        """Bytes of the transfer-function table the last DVR kept (a fixed 144 KiB, whatever
        the volume; not in ``accel_nbytes``)."""
        return 0 if self._prepared is None else self._prepared.table_nbytes()

    # --- the data -------------------------------------------------------------------------
    @property
    def array(self) -> np.ndarray:
        """The voxels, indexed ``[z, y, x]``, in their native type (not a copy)."""
        return self._array

    @property
    def dtype(self) -> np.dtype:
        return self._array.dtype

    @property
    def dims(self) -> tuple[int, int, int]:
        """Number of voxels along ``(x, y, z)``."""
        nz, ny, nx = self._array.shape
        return (nx, ny, nz)

    @property
    def nbytes(self) -> int:
        return int(self._array.nbytes)

    @property
    def range(self) -> tuple[float, float]:
        """Smallest and largest finite value (NaN voxels are left out)."""
        if self._range is None:
            self._scan()
        return self._range

    @property
    def nan_count(self) -> int:
        """How many voxels are NaN (always 0 for integer volumes)."""
        if self._nan_count is None:
            self._scan()
        return self._nan_count

    def _scan(self):
        a = self._array
        if a.dtype.kind == "f":
            nan = np.isnan(a)
            self._nan_count = int(nan.sum())
            finite = a[np.isfinite(a)] if self._nan_count or not np.isfinite(a).all() else a
            if finite.size == 0:
                self._range = (float("nan"), float("nan"))
                return
            self._range = (float(finite.min()), float(finite.max()))
        else:
            self._nan_count = 0
            self._range = (float(a.min()), float(a.max()))

    # --- the geometry ---------------------------------------------------------------------
    @property
    def spacing(self) -> tuple[float, float, float]:
        return tuple(float(s) for s in self._spacing)

    @property
    def origin(self) -> tuple[float, float, float]:
        return tuple(float(o) for o in self._origin)

    @property
    def direction(self) -> np.ndarray:
        """3×3; column k is the world direction of index axis k."""
        return self._direction.copy()

    @property
    def affine(self) -> np.ndarray:
        """4×4 index → world (LPS, mm) matrix."""
        m = np.eye(4)
        m[:3, :3] = self._direction * self._spacing
        m[:3, 3] = self._origin
        return m

    def index_to_world(self, ijk) -> np.ndarray:
        """Continuous ``(x, y, z)`` indices (…, 3) → world points (…, 3)."""
        ijk = np.asarray(ijk, dtype=np.float64)
        return self._origin + (ijk * self._spacing) @ self._direction.T

    def world_to_index(self, xyz) -> np.ndarray:
        xyz = np.asarray(xyz, dtype=np.float64)
        return ((xyz - self._origin) @ self._direction) / self._spacing

    @property
    def extent(self) -> tuple[float, float, float]:
        """Size of the box spanned by the voxel centres along each index axis, in mm."""
        return tuple(float((n - 1) * s) for n, s in zip(self.dims, self._spacing, strict=True))

    def with_geometry(self, spacing=None, origin=None, direction=None) -> Volume:
        """The same voxels (shared, not copied) with other geometry."""
        return Volume(
            self._array,
            self.spacing if spacing is None else spacing,
            self.origin if origin is None else origin,
            self._direction if direction is None else direction,
            unit=self.unit,
            modality=self.modality,
            description=self.description,
            metadata=self.metadata,
            patient=self.patient,
        )

    def info(self) -> dict:
        """The facts `voxray info` prints."""
        lo, hi = self.range
        return {
            "dims": list(self.dims),
            "dtype": str(self.dtype),
            "spacing": list(self.spacing),
            "origin": list(self.origin),
            "direction": [float(x) for x in self._direction.reshape(-1)],
            "range": [lo, hi],
            "unit": self.unit,
            "nbytes": self.nbytes,
            "modality": self.modality,
            "patient": self.patient,
        }

    def __repr__(self) -> str:
        sp = ", ".join(f"{s:g}" for s in self.spacing)
        return (
            f"Volume(dims={self.dims}, dtype={self.dtype}, spacing=({sp}) mm, "
            f"unit={self.unit!r}, modality={self.modality!r})"
        )


def _native(a: np.ndarray) -> np.ndarray:
    """The array in a type the engine reads natively, converting (with a warning) if needed."""
    dt = a.dtype
    if dt.kind == "b":
        return a.view(np.uint8)
    if not dt.isnative:
        warnings.warn(
            f"converting a {dt.str} (non-native byte order) array to native order (a copy)",
            stacklevel=3,
        )
        a = a.astype(dt.newbyteorder("="))
        dt = a.dtype
    if dt.name in SUPPORTED_DTYPES:
        return a
    if dt == np.float16:
        warnings.warn("float16 voxels are widened to float32 (a copy)", stacklevel=3)
        return a.astype(np.float32)
    if dt.kind in "iu" and dt.itemsize == 8:
        lo, hi = (int(a.min()), int(a.max())) if a.size else (0, 0)
        for t in (np.int32, np.uint32):
            info = np.iinfo(t)
            if info.min <= lo and hi <= info.max:
                warnings.warn(f"{dt} voxels are narrowed to {np.dtype(t)} (a copy)", stacklevel=3)
                return a.astype(t)
        warnings.warn(f"{dt} voxels exceed 32 bits and become float64 (a copy)", stacklevel=3)
        return a.astype(np.float64)
    raise ValueError(f"unsupported voxel type {dt}; use one of {', '.join(SUPPORTED_DTYPES)}")
