"""Pre-integrated classification: a segment between two samples classified whole, so that the
opacity is right for any step (closed forms), and a coarse step sees what post-classification
needs a fine one for."""

import numpy as np
import pytest

import voxray
from voxray import Camera, TransferFunction


def _ramp_volume(n=64, per_mm=10.0):
    """Values rising linearly along z, 10 per mm (1 mm voxels)."""
    z = np.arange(n, dtype=np.float32) * per_mm
    return voxray.Volume(np.broadcast_to(z[:, None, None], (n, 4, 4)).copy(), spacing=(1, 1, 1))


def _down_z(vol):
    c = np.asarray(vol.extent) / 2
    return Camera.look_at(
        (c[0], c[1], 500), c, (0, 1, 0), projection="orthographic", parallel_scale=0.5
    )


@pytest.mark.parametrize("step", [0.5, 1.3, 2.9, 6.1])
def test_a_ramp_through_a_step_of_the_tf_has_its_closed_form_opacity(step):
    """Opacity α₁ per mm above v = 237, clear below: seen down the ramp, the ray's opacity is
    1 − (1 − α₁)^L with L = 63 − 23.7 mm past the step, whatever the step and jitter; post-
    classification misses by up to a step's worth of L."""
    vol = _ramp_volume()
    a1 = 0.01
    tf = TransferFunction(color=[(0, 1, 1, 1)], opacity=[(0, 0), (237, 0), (237, a1), (700, a1)])
    want = 1 - (1 - a1) ** (63 - 23.7)
    kw = dict(tf=tf, camera=_down_z(vol), size=(6, 6), step=step, early_termination=1.0)
    errors = {}
    for cls in ("pre-integrated", "post"):
        alphas = [
            voxray.render(vol, classification=cls, seed=s, **kw)[..., 3].ravel() for s in range(4)
        ]
        errors[cls] = float(np.abs(np.concatenate(alphas) - want).max())
    assert errors["pre-integrated"] < 1e-3, errors
    if step > 1:
        assert errors["post"] > 2e-3, errors


def test_a_coarse_step_pre_integrated_is_closer_to_a_fine_reference():
    """A thin shell of the TF (a narrow opacity peak) at twice the voxel step: pre-integration
    integrates what the samples step over."""
    vol = voxray.datasets.phantom("ct", 64)
    tf = TransferFunction(
        color=[(-1000, 1, 0.8, 0.6)], opacity=[(-450, 0), (-400, 0.5), (-350, 0)], domain="HU"
    )
    cam = Camera.orbit(vol, azimuth=30, elevation=20)
    kw = dict(tf=tf, camera=cam, size=(64, 64))
    ref = voxray.render(vol, step=0.1, **kw)
    err = {
        c: float(
            np.sqrt(np.mean((voxray.render(vol, step=2.0, classification=c, **kw) - ref) ** 2))
        )
        for c in ("post", "pre-integrated")
    }
    assert err["pre-integrated"] < 0.5 * err["post"], err


def test_what_pre_integration_cannot_take_is_refused():
    vol = voxray.datasets.phantom("ct", 16)
    tf2d = voxray.TransferFunction2D(np.ones((4, 4, 4)) * 0.1, (-1000, 1000), (0, 100))
    with pytest.raises(ValueError, match="pre-integrated classification works with 1D"):
        voxray.render(vol, tf=tf2d, classification="pre-integrated", size=(8, 8))
    with pytest.raises(ValueError, match="classification post"):
        voxray.render(
            vol, optical_model="single-scattering", classification="pre-integrated", size=(8, 8)
        )
