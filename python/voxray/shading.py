"""Local shading shared by volumes and meshes: the models, their materials and the light."""

from __future__ import annotations

import math

SHADINGS = ("none", "lambert", "phong")
MATERIAL_KEYS = ("ambient", "diffuse", "specular", "shininess")
# (ambient, diffuse, specular, shininess) of each shading model
MATERIALS = {
    "none": (0.0, 1.0, 0.0, 1.0),
    "lambert": (0.0, 1.0, 0.0, 1.0),
    "phong": (0.15, 0.75, 0.3, 32.0),
}


def material(shading: str, overrides=None) -> dict:
    """The material of `shading` with the entries of `overrides` replacing its defaults."""
    if shading not in MATERIALS:
        raise ValueError(f"unknown shading {shading!r}; choose one of {', '.join(SHADINGS)}")
    mat = dict(zip(MATERIAL_KEYS, MATERIALS[shading], strict=True))
    unknown = set(overrides or {}) - set(mat)
    if unknown:
        raise ValueError(f"unknown material keys {sorted(unknown)}; use {', '.join(MATERIAL_KEYS)}")
    for k, v in (overrides or {}).items():
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"material {k} must be a number, got {v!r}") from None
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"material {k} must be finite and ≥ 0, got {v}")
        mat[k] = v
    return mat


def parse_light(light):
    """``"headlight"`` (or None), ``("camera", (x, y, z))``, ``("world", (x, y, z))``,
    ``{"world": (x, y, z)}`` or a bare vector (camera space) → ``(kind, vector)``."""
    if light is None or light == "headlight":
        return "headlight", (0.0, 0.0, 1.0)
    if isinstance(light, dict) and len(light) == 1:
        ((kind, vec),) = light.items()
    elif isinstance(light, (list, tuple)) and len(light) == 2 and isinstance(light[0], str):
        kind, vec = light
    else:
        kind, vec = "camera", light
    bad = ValueError(
        f"light must be 'headlight', ('camera', (x, y, z)) or ('world', (x, y, z)), got {light!r}"
    )
    try:
        v = tuple(float(x) for x in vec)
    except (TypeError, ValueError):
        raise bad from None
    if kind not in ("camera", "world") or len(v) != 3 or not any(v):
        raise bad
    if not all(math.isfinite(x) for x in v):
        raise bad
    return kind, v


def engine_shading(shading: str, light=None, overrides=None) -> dict:
    """The engine's ``shading`` setting: the model, its material and the light."""
    kind, vec = parse_light(light)
    return {
        "model": shading,
        **material(shading, overrides),
        "light": "headlight" if kind == "headlight" else [kind, list(vec)],
    }
