"""The one opened volume every client of a viewer shares, and what is derived from it once."""

from __future__ import annotations

import threading
import warnings

import numpy as np

from ..camera import Camera
from ..mesh import marching_cubes
from ..transfer import auto, default_name, presets, resolve, sample_values
from ..volume import Volume
from .protocol import VIEW_MODES

HISTOGRAM_BINS = 256


class Dataset:
    """A volume opened for viewing: its histogram, its presets resolved to its values, its home
    camera, and the iso-surface meshes made so far (one per iso-value, shared by clients)."""

    def __init__(self, volume: Volume, name: str = "volume"):
        self.volume = volume
        self.name = name
        self._meshes: dict[float, object] = {}
        self._mesh_lock = threading.Lock()
        self._presets = None
        self.presets()
        lo, hi = volume.range
        self.default_iso = float(auto(volume).opacity[1][0]) if hi > lo else float(lo)
        if volume.unit == "HU":
            self.window, self.level = 2000.0, 300.0
        else:
            self.window, self.level = max(hi - lo, 1e-12), 0.5 * (lo + hi)

    def home(self, view=None) -> Camera:
        return Camera.orbit(self.volume, view=view)

    def histogram(self) -> dict:
        """Counts of the values in `HISTOGRAM_BINS` bins over the range (every k-th voxel of a
        large volume, as `transfer.auto` reads it)."""
        a, k = sample_values(self.volume)
        lo, hi = self.volume.range
        if not hi > lo:
            hi = lo + 1.0
        counts, _ = np.histogram(a, bins=HISTOGRAM_BINS, range=(lo, hi))
        return {"range": [float(lo), float(hi)], "counts": (counts * k).tolist()}

    def presets(self) -> dict:
        """Every preset (and ``auto``) as the list of transfer functions it is for this volume,
        control points in its own values: what the editor starts from (made once)."""
        if self._presets is None:
            out = {}
            with warnings.catch_warnings():
                # (that a CT preset is mapped onto data not in HU is said when one is used)
                warnings.simplefilter("ignore")
                for name in ("auto", *presets):
                    tfs, _ = resolve(name, self.volume)
                    out[name] = [t.to_dict() for t in tfs]
            self._presets = out
        return self._presets

    def mesh(self, iso: float):
        """The marching-cubes mesh at `iso`, made once (the latest few kept)."""
        iso = float(iso)
        with self._mesh_lock:
            m = self._meshes.get(iso)
            if m is None:
                m = marching_cubes(self.volume, iso)
                if len(self._meshes) >= 4:
                    self._meshes.pop(next(iter(self._meshes)))
                self._meshes[iso] = m
            return m

    def info(self) -> dict:
        vol = self.volume
        return {
            "name": self.name,
            "dims": list(vol.dims),
            "spacing": list(vol.spacing),
            "origin": list(vol.origin),
            "direction": np.asarray(vol.direction).tolist(),
            "dtype": str(vol.dtype),
            "unit": vol.unit,
            "modality": vol.modality,
            "patient": bool(vol.patient),
            "range": list(vol.range),
            "bounds": _bounds(vol),
            "default_tf": default_name(vol),
            "default_iso": self.default_iso,
            "window": self.window,
            "level": self.level,
            "view_modes": list(VIEW_MODES),
        }


def _bounds(vol) -> list[list[float]]:
    """The world box of the voxel centres: [[xmin, xmax], [ymin, ymax], [zmin, zmax]]."""
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    w = vol.index_to_world(corners * (np.asarray(vol.dims) - 1))
    return [[float(w[:, k].min()), float(w[:, k].max())] for k in range(3)]
