"""Built-in procedural volumes: the demo's default data and the test suite's known answers.

* ``phantom("ct", size)``: a CT-like limb in Hounsfield units (air, skin, fat, muscle, cortical
  and trabecular bone), int16, 1 mm voxels, so that the CT presets show skin and bone.
* ``phantom("sphere", size)``: the distance (mm) from the centre; the iso-surface at
  ``radius`` is a sphere of that radius.
* ``phantom("marschner-lobb", size)``: the Marschner–Lobb test signal on [−1, 1]³.
* ``phantom("torus", size)``: the distance (mm) from a ring in the z = centre plane.
"""

from __future__ import annotations

import numpy as np

from .volume import Volume

PHANTOMS = ("ct", "sphere", "marschner-lobb", "torus")

# HU of the CT phantom's tissues (typical values)
HU = {"air": -1000, "skin": 40, "fat": -100, "muscle": 50, "cortical": 1500, "trabecular": 350}


def _grid(size: int):
    c = (size - 1) / 2.0
    z, y, x = np.meshgrid(*(np.arange(size, dtype=np.float32) - c for _ in range(3)), indexing="ij")
    return x, y, z


def _smooth_step(d, width=0.75):
    """0 outside (d > 0) to 1 inside (d < 0), over about one voxel: partial-volume edges."""
    return np.clip(0.5 - d / (2 * width), 0.0, 1.0)


def marschner_lobb(x, y, z, fm: float = 6.0, alpha: float = 0.25):
    """The Marschner–Lobb (1994) test function on [−1, 1]³, with values in [0, 1]."""
    r = np.sqrt(x * x + y * y)
    rho = np.cos(2 * np.pi * fm * np.cos(np.pi * r / 2))
    return (1 - np.sin(np.pi * z / 2) + alpha * (1 + rho)) / (2 * (1 + alpha))


def phantom(name: str = "ct", size: int = 128, radius: float | None = None) -> Volume:
    """A built-in procedural volume of ``size``³ voxels (see the module docs)."""
    key = str(name).lower().replace("_", "-")
    if key in ("marschner-lobb", "ml", "marschnerlobb"):
        key = "marschner-lobb"
    if key not in PHANTOMS:
        raise ValueError(f"unknown phantom {name!r}; choose one of {', '.join(PHANTOMS)}")
    size = int(size)
    if not 4 <= size <= 1024:
        raise ValueError(f"phantom size must lie in 4 … 1024 voxels, got {size}")
    if key == "marschner-lobb":
        h = 2.0 / (size - 1)
        c = np.arange(size, dtype=np.float64) * h - 1.0
        z, y, x = np.meshgrid(c, c, c, indexing="ij")
        a = marschner_lobb(x, y, z).astype(np.float32)
        return Volume(
            a,
            (1.0, 1.0, 1.0),
            description="Marschner–Lobb test signal on [−1, 1]³",
            metadata={"phantom": key, "grid_step": h},
        )
    if key == "sphere":
        x, y, z = _grid(size)
        r = radius if radius is not None else 0.35 * (size - 1)
        d = np.sqrt(x * x + y * y + z * z).astype(np.float32)
        return Volume(
            d,
            description=f"distance from the centre; iso {r:g} is a sphere",
            metadata={"phantom": key, "radius": float(r)},
        )
    if key == "torus":
        x, y, z = _grid(size)
        big = radius if radius is not None else 0.28 * (size - 1)
        ring = np.sqrt(x * x + y * y) - big
        d = np.sqrt(ring * ring + z * z).astype(np.float32)
        return Volume(
            d,
            description=f"distance from a ring of radius {big:g}",
            metadata={"phantom": key, "radius": float(big), "tube": 0.12 * (size - 1)},
        )
    return _ct_phantom(size)


def _ct_phantom(size: int) -> Volume:
    """A lower leg in HU: an elliptic limb of skin, fat and muscle around two bones (tibia and
    fibula: cortical shells with trabecular cores), tapering towards a foot-like bulge."""
    x, y, z = _grid(size)
    s = (size - 1) / 2.0
    u, v, w = x / s, y / s, z / s  # [-1, 1]
    voxel = 1.0 / s  # one voxel in normalised units
    # Limb cross-section: an ellipse that widens towards +z.
    a = 0.62 + 0.12 * w
    b = 0.50 + 0.08 * w
    limb = (np.sqrt((u / a) ** 2 + (v / b) ** 2) - 1.0) * np.minimum(a, b)
    limb = np.maximum(limb, np.abs(w) - 0.92)  # cut the ends
    tib = (np.sqrt(((u + 0.12) / 0.24) ** 2 + ((v + 0.05) / 0.2) ** 2) - 1.0) * 0.2
    tib = np.maximum(tib, np.abs(w) - 0.86)
    fib = (np.sqrt(((u - 0.33) / 0.09) ** 2 + ((v - 0.12) / 0.08) ** 2) - 1.0) * 0.08
    fib = np.maximum(fib, np.abs(w) - 0.8)
    inside = _smooth_step(limb / voxel)
    fat_in = _smooth_step((limb + 2.5 * voxel) / voxel)
    muscle_in = _smooth_step((limb + 7 * voxel) / voxel)
    hu = np.full(x.shape, HU["air"], dtype=np.float32)
    hu += inside * (HU["skin"] - HU["air"])
    hu += fat_in * (HU["fat"] - HU["skin"])
    hu += muscle_in * (HU["muscle"] - HU["fat"])
    for bone, wall in ((tib, 3.0), (fib, 2.0)):
        outer = _smooth_step(bone / voxel)
        inner = _smooth_step((bone + wall * voxel) / voxel)
        hu += outer * (HU["cortical"] - HU["muscle"])
        hu += inner * (HU["trabecular"] - HU["cortical"])
    # Gentle deterministic texture (trabecular pattern, tissue noise) so shading has detail.
    rng = np.random.default_rng(1234)
    hu += rng.normal(0.0, 8.0, size=hu.shape).astype(np.float32) * inside
    a16 = np.clip(np.rint(hu), -1024, 3071).astype(np.int16)
    return Volume(
        a16,
        (1.0, 1.0, 1.0),
        unit="HU",
        modality="CT",
        description="voxray CT phantom: a lower leg with tibia and fibula",
        metadata={"phantom": "ct", "hu": dict(HU)},
    )
