"""voxray's benchmarks: ``voxray bench`` (:func:`run`), its scenes, its comparisons with VTK
and scikit-image, and its figures. Runs from a checkout (it is not part of the wheel); the rest
of voxray never imports it."""

from .driver import run

__all__ = ["run"]
