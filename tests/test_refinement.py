"""Adaptive image refinement: every other pixel of every other row traced, the rest traced only
where those around them differ; closer to a fine reference than the full frame where the full
frame's error is its sampling noise, with about half the rays."""

import numpy as np
import pytest

import voxray
from voxray import Camera


def _psnr(a, b):
    a, b = (np.clip(np.round(x[..., :3] * 255), 0, 255) for x in (a, b))
    return 10 * np.log10(255**2 / np.mean((a - b) ** 2))


@pytest.mark.parametrize("tf", ["ct-bone-skin", "ct-bone"])
def test_adaptive_refinement_is_as_close_to_the_reference_with_half_the_rays(tf):
    """Against a 4×-finer step (the bench's reference), at one voxel's step: the mean of
    neighbours that agree averages their jitter's noise, and edges are traced."""
    vol = voxray.datasets.phantom("ct", 96)
    cam = Camera.orbit(vol, azimuth=20, elevation=-60, zoom=1.3)
    kw = dict(tf=tf, camera=cam, size=(192, 192), step=1.0)
    ref = voxray.render(vol, **{**kw, "step": 0.25})
    full, fs = voxray.render(vol, return_stats=True, **kw)
    got, gs = voxray.render(vol, refinement="adaptive", return_stats=True, **kw)
    assert _psnr(got, ref) >= _psnr(full, ref), (_psnr(got, ref), _psnr(full, ref))
    assert gs["rays"] < 0.6 * fs["rays"], (gs["rays"], fs["rays"])
    # a tolerance of 0 traces every pixel whose neighbours differ at all: the full frame
    # wherever anything is seen
    exact = voxray.render(vol, refinement="adaptive", refinement_tolerance=0, **kw)
    seen = full[..., 3] > 0
    assert np.array_equal(exact[seen], full[seen])


def test_render_progressive_refines_its_last_level_adaptively():
    vol = voxray.datasets.phantom("ct", 32)
    kw = dict(tf="ct-bone", size=(40, 40), refinement="adaptive")
    *_, (level, last) = voxray.render_progressive(vol, **kw)
    assert level == 1
    assert np.array_equal(last, voxray.render(vol, **kw))
    assert not np.array_equal(last, voxray.render(vol, **{**kw, "refinement": "none"}))


def test_bad_refinement_options_are_refused():
    vol = voxray.datasets.phantom("ct", 16)
    with pytest.raises(ValueError, match="refinement"):
        voxray.render(vol, refinement="fast", size=(8, 8))
    with pytest.raises(ValueError, match=r"refinement_tolerance must lie in \[0, 1\]"):
        voxray.render(vol, refinement_tolerance=1.5, size=(8, 8))
