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
# the most bytes of the page's 3D texture (a copy downsampled to fit; its panel says so)
TEXTURE_BUDGET = 256 << 20


class Dataset:
    """A volume opened for viewing: its histogram, its presets resolved to its values, its home
    camera, and the iso-surface meshes made so far (one per iso-value, shared by clients)."""

    def __init__(self, volume: Volume, name: str = "volume"):
        self.volume = volume
        self.name = name
        self._meshes: dict[float, object] = {}
        self._mesh_lock = threading.Lock()
        self._presets = None
        self._textures: dict = {}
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

    def texture(self, max_size: int = 2048, budget: int = TEXTURE_BUDGET) -> tuple[dict, bytes]:
        """The volume as the page's 3D texture: R8 for 8-bit data, else R16F (half floats of
        the values: integers exact to ±2048, 11 significant bits beyond), block-averaged by the
        smallest integer factor that fits `max_size` texels a side and `budget` bytes. The
        header says how texels map to the world (the voxel centres' box, as the engine's)."""
        key = (int(max_size), int(budget))
        cached = self._textures.get(key)
        if cached is not None:
            return cached
        vol = self.volume
        a = np.asarray(vol.array)
        r8 = a.dtype in (np.uint8, np.int8)
        size = 1 if r8 else 2
        f = max(1, -(-max(vol.dims) // max(1, int(max_size))))
        while np.prod([-(-n // f) for n in vol.dims]) * size > budget:
            f += 1
        if f > 1:
            a = _block_mean(a, f)
        if r8:
            # (uint8 as it is; int8 with its sign bit flipped, v + 128: the offset undoes it)
            shift = 128 if vol.dtype == np.int8 else 0
            if f > 1:
                data = np.rint(a + shift).astype(np.uint8)
            elif shift:
                data = a.view(np.uint8) ^ np.uint8(0x80)
            else:
                data = a
            data, scale, offset = np.ascontiguousarray(data), 255.0, float(-shift)
        else:
            # (NaN, empty space to the renderer, as the lowest value: a texture has no NaN)
            data = np.ascontiguousarray(np.nan_to_num(a, nan=vol.range[0]).astype(np.float16))
            scale, offset = 1.0, 0.0
        nz, ny, nx = data.shape
        header = {
            "kind": "texture",
            "format": "r8" if r8 else "r16f",
            "dims": [nx, ny, nz],
            "factor": f,
            # value = texel · scale + offset (texel normalised to [0, 1] for R8)
            "scale": scale,
            "offset": float(offset),
            "spacing": [s * f for s in vol.spacing],
            # (a texel's centre is its block's: half a block past the first voxel's)
            "origin": (
                np.asarray(vol.origin)
                + np.asarray(vol.direction) @ ((f - 1) / 2 * np.asarray(vol.spacing))
            ).tolist(),
            "direction": np.asarray(vol.direction).tolist(),
            "bytes": int(data.nbytes),
            "budget": int(budget),
        }
        out = (header, data.tobytes())
        self._textures = {key: out}  # (one kept: a viewer's clients share their GPU's size)
        return out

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


def _block_mean(a: np.ndarray, f: int) -> np.ndarray:
    """The mean of each f × f × f block (the last voxel of an axis repeated to fill a partial
    block), one slab of f slices at a time: never a float copy of the whole volume."""
    nz, ny, nx = a.shape
    out = np.empty((-(-nz // f), -(-ny // f), -(-nx // f)), np.float32)
    for k in range(out.shape[0]):
        slab = a[k * f : (k + 1) * f]
        if len(slab) < f:  # (the last slab, as the rows and columns below: its edge repeated)
            slab = np.concatenate([slab, np.repeat(slab[-1:], f - len(slab), axis=0)])
        slab = slab.astype(np.float32).mean(axis=0)
        h, w = -(-ny // f) * f, -(-nx // f) * f
        padded = np.pad(slab, ((0, h - ny), (0, w - nx)), mode="edge")
        out[k] = padded.reshape(h // f, f, w // f, f).mean(axis=(1, 3))
    return out
