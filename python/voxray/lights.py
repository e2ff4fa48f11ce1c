"""The lights of the scattering optical models (``optical_model="single-scattering"``).

Radiometric units, as a physically based renderer's: a directional light's `intensity` is the
irradiance it gives a surface facing it, a point light's its radiant intensity (the irradiance
at 1 mm falls off as 1/r²), an environment's its radiance. `color` multiplies `intensity`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_SPACES = ("world", "camera")


def _vec(name, x, nonzero=False):
    try:
        v = tuple(float(c) for c in x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three numbers, got {x!r}") from None
    if len(v) != 3 or not all(math.isfinite(c) for c in v) or (nonzero and not any(v)):
        kind = "a non-zero" if nonzero else "a finite"
        raise ValueError(f"{name} must be {kind} 3-vector, got {x!r}")
    return v


def _rgb(name, x):
    v = _vec(name, x)
    if any(c < 0 for c in v):
        raise ValueError(f"{name} must be ≥ 0 in every channel, got {x!r}")
    return v


def _intensity(x):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x >= 0):
        raise ValueError(f"intensity must be a finite number ≥ 0, got {x!r}")
    return float(x)


@dataclass(frozen=True)
class DirectionalLight:
    """Parallel light from `direction` (it points toward the light), in world axes or, with
    ``space="camera"``, in the camera's (x right, y up, z toward the viewer)."""

    direction: tuple
    intensity: float = 1.0
    color: tuple = (1.0, 1.0, 1.0)
    space: str = "world"

    def __post_init__(self):
        object.__setattr__(self, "direction", _vec("direction", self.direction, nonzero=True))
        object.__setattr__(self, "intensity", _intensity(self.intensity))
        object.__setattr__(self, "color", _rgb("color", self.color))
        if self.space not in _SPACES:
            raise ValueError(f"space must be world or camera, got {self.space!r}")

    def to_dict(self) -> dict:
        return {
            "kind": "directional",
            "direction": list(self.direction),
            "intensity": self.intensity,
            "color": list(self.color),
            "space": self.space,
        }

    def engine(self) -> dict:
        return {
            "kind": "directional",
            "direction": list(self.direction),
            "radiance": [self.intensity * c for c in self.color],
            "space": self.space,
        }


@dataclass(frozen=True)
class PointLight:
    """An isotropic point light at `position` (world mm)."""

    position: tuple
    intensity: float = 1.0
    color: tuple = (1.0, 1.0, 1.0)

    def __post_init__(self):
        object.__setattr__(self, "position", _vec("position", self.position))
        object.__setattr__(self, "intensity", _intensity(self.intensity))
        object.__setattr__(self, "color", _rgb("color", self.color))

    def to_dict(self) -> dict:
        return {
            "kind": "point",
            "position": list(self.position),
            "intensity": self.intensity,
            "color": list(self.color),
        }

    def engine(self) -> dict:
        return {
            "kind": "point",
            "position": list(self.position),
            "radiance": [self.intensity * c for c in self.color],
        }


@dataclass(frozen=True)
class EnvironmentLight:
    """Light from every direction: `radiance` a number (grey), or ``(top_rgb, bottom_rgb)``
    blended by the direction's world z (superior is the top). Rays that leave the volume see
    it instead of the background."""

    radiance: object = 1.0

    def __post_init__(self):
        r = self.radiance
        if isinstance(r, (int, float)) and not isinstance(r, bool):
            x = _intensity(r)
            top = bottom = (x, x, x)
        else:
            try:
                top, bottom = r
            except (TypeError, ValueError):
                raise ValueError(
                    f"radiance is a number or (top_rgb, bottom_rgb), got {r!r}"
                ) from None
            top, bottom = _rgb("top radiance", top), _rgb("bottom radiance", bottom)
        object.__setattr__(self, "radiance", (top, bottom))

    def to_dict(self) -> dict:
        return {"kind": "environment", "radiance": [list(self.radiance[0]), list(self.radiance[1])]}

    def engine(self) -> dict:
        return {
            "kind": "environment",
            "top": list(self.radiance[0]),
            "bottom": list(self.radiance[1]),
        }


LIGHTS = (DirectionalLight, PointLight, EnvironmentLight)


def light_from_dict(d: dict, source: str = "settings"):
    """The light a ``to_dict`` mapping describes."""
    if not isinstance(d, dict) or d.get("kind") not in ("directional", "point", "environment"):
        raise ValueError(
            f"{source}: a light is a mapping with kind directional, point or environment, got {d!r}"
        )
    kw = {k: v for k, v in d.items() if k != "kind"}
    cls = {"directional": DirectionalLight, "point": PointLight, "environment": EnvironmentLight}[
        d["kind"]
    ]
    try:
        return cls(**kw)
    except TypeError as e:
        raise ValueError(f"{source}: {d['kind']} light: {e}") from None
