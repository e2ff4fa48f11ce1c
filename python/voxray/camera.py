"""Cameras in world space (mm). The engine makes the rays; this is the user-facing description.

Right-handed as in OpenGL and VTK (right = forward × up). Pixel (0, 0) is the top-left one and
pixel centres sit at half-integers.
"""

from __future__ import annotations

import math

import numpy as np

from . import _core

# Named views: (the side of the volume the camera is on, the view up), world LPS directions.
VIEWS = {
    "anterior": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    "posterior": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "left": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "right": ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "superior": ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0)),
    "inferior": ((0.0, 0.0, -1.0), (0.0, -1.0, 0.0)),
    "neutral": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
}


class Camera:
    """A perspective or orthographic camera. Build one with :meth:`look_at` or :meth:`orbit`."""

    def __init__(
        self,
        position,
        focal_point,
        view_up,
        projection="perspective",
        view_angle=30.0,
        parallel_scale=None,
    ):
        if projection not in ("perspective", "orthographic"):
            raise ValueError(
                f"projection must be 'perspective' or 'orthographic', got {projection!r}"
            )
        self.position = tuple(float(x) for x in position)
        self.focal_point = tuple(float(x) for x in focal_point)
        self.projection = projection
        self.view_angle = float(view_angle)
        if parallel_scale is None:
            # the orthographic view that matches the perspective one at the focal distance
            dist = math.dist(self.position, self.focal_point)
            parallel_scale = dist * math.tan(math.radians(self.view_angle) / 2)
        self.parallel_scale = float(parallel_scale)
        given = tuple(float(x) for x in view_up)
        self.view_up = given
        up = tuple(_core.check_camera(self.to_dict()))  # (made orthonormal to the view)
        # (an up already orthonormal is kept as given, so that a camera rebuilt from its own
        # to_dict, as a saved view is, is the same camera to the last bit)
        if max(abs(a - b) for a, b in zip(up, given, strict=True)) > 1e-12:
            self.view_up = up

    @property
    def perspective(self) -> bool:
        return self.projection == "perspective"

    @property
    def direction(self) -> np.ndarray:
        """Unit view direction (from the position towards the focal point)."""
        d = np.subtract(self.focal_point, self.position)
        return d / np.linalg.norm(d)

    @classmethod
    def look_at(
        cls,
        position,
        focal_point,
        up=(0, 1, 0),
        projection="perspective",
        view_angle=30.0,
        parallel_scale=None,
    ) -> Camera:
        """A camera at `position` looking at `focal_point`. `view_angle` is the vertical angle in
        degrees (perspective); `parallel_scale` is half the view's height in mm (orthographic),
        by default the height the perspective view has at the focal point."""
        return cls(position, focal_point, up, projection, view_angle, parallel_scale)

    @classmethod
    def orbit(
        cls,
        volume,
        azimuth=0.0,
        elevation=0.0,
        roll=0.0,
        zoom=1.0,
        projection="perspective",
        view=None,
    ) -> Camera:
        """Frames `volume` from the named `view` (its bounding sphere filling the view, 30°, as
        VTK's ResetCamera), then applies Azimuth (about the view up), Elevation and Roll
        (degrees) about the volume's centre and divides the view angle or parallel scale by
        `zoom`.

        Views (see ``VIEWS``): ``anterior`` (in front of the patient looking posterior, head
        up: the radiological default), ``posterior``, ``left``, ``right`` (from the patient's
        side), ``superior``, ``inferior`` (from the head or the feet, anterior up), and
        ``neutral`` (VTK's: looking down −z with +y up). The default is ``anterior`` for a
        volume in a patient frame (``volume.patient``: DICOM, NIfTI, NRRD with an anatomical
        space) and ``neutral`` for other data (simulations, microscopy)."""
        if projection not in ("perspective", "orthographic"):
            raise ValueError(
                f"projection must be 'perspective' or 'orthographic', got {projection!r}"
            )
        if view is None:
            view = "anterior" if getattr(volume, "patient", False) else "neutral"
        if view not in VIEWS:
            raise ValueError(f"unknown view {view!r}; choose one of {', '.join(VIEWS)}")
        toward, up = VIEWS[view]
        persp = projection == "perspective"
        pos, fp, up, p = _core.orbit_camera(
            volume,
            float(azimuth),
            float(elevation),
            float(roll),
            float(zoom),
            persp,
            toward,
            up,
        )
        if persp:
            return cls(pos, fp, up, projection, view_angle=p)
        return cls(pos, fp, up, projection, parallel_scale=p)

    def rays(self, size):
        """The rays through the pixel centres of a ``(width, height)`` image: origins and unit
        directions, float64 ``(h, w, 3)`` each, in world mm."""
        w, h = (int(s) for s in size)
        return _core.camera_rays(self.to_dict(), (w, h))

    def to_dict(self) -> dict:
        """The camera as plain values: what ``Camera(**d)``, a saved view and the engine read."""
        return {
            "position": list(self.position),
            "focal_point": list(self.focal_point),
            "view_up": list(self.view_up),
            "projection": self.projection,
            "view_angle": self.view_angle,
            "parallel_scale": self.parallel_scale,
        }

    def __repr__(self):
        return (
            f"Camera({self.projection}, position={tuple(round(x, 3) for x in self.position)}, "
            f"focal_point={tuple(round(x, 3) for x in self.focal_point)})"
        )
