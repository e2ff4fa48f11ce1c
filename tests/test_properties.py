"""Properties of the public API for any volume and any settings in range (hypothesis): render
returns finite values in range, the same whatever the thread count; slices and meshes of any
volume are finite and inside it."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import voxray

DTYPES = [np.uint8, np.int8, np.uint16, np.int16, np.uint32, np.int32, np.float32, np.float64]


@st.composite
def volumes(draw):
    shape = tuple(draw(st.integers(1, 9)) for _ in range(3))
    dtype = np.dtype(draw(st.sampled_from(DTYPES)))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    if dtype.kind == "f":
        a = rng.normal(0, draw(st.sampled_from([1e-3, 1.0, 1e4])), shape).astype(dtype)
    else:
        info = np.iinfo(dtype)
        lo, hi = max(info.min, -(2**20)), min(info.max, 2**20)
        a = rng.integers(lo, hi, shape, endpoint=True).astype(dtype)
    spacing = tuple(draw(st.floats(0.05, 20.0)) for _ in range(3))
    return voxray.Volume(a, spacing)


render_settings = st.fixed_dictionaries(
    {
        "mode": st.sampled_from(["dvr", "mip", "minip", "average"]),
        "interpolation": st.sampled_from(["nearest", "trilinear", "catmull-rom", "bspline"]),
        "size": st.tuples(st.integers(1, 12), st.integers(1, 12)),
        "jitter": st.booleans(),
        "seed": st.integers(0, 2**64 - 1),
        "early_termination": st.floats(0.05, 1.0),
    },
    optional={
        "step": st.floats(0.05, 5.0),
        "background": st.tuples(*(st.floats(0, 1),) * 3),
        "azimuth": st.floats(-360, 360),
        "elevation": st.floats(-90, 90),
    },
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(vol=volumes(), kw=render_settings)
def test_render_is_finite_in_range_and_the_same_on_any_thread_count(vol, kw):
    kw = dict(kw)
    cam = voxray.Camera.orbit(vol, kw.pop("azimuth", 0.0), kw.pop("elevation", 0.0))
    if kw["mode"] != "dvr":
        kw.pop("early_termination")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (empty images are said; here they are fine)
        voxray.set_num_threads(1)
        try:
            one = voxray.render(vol, camera=cam, progress=False, **kw)
        finally:
            voxray.set_num_threads(0)
        voxray.set_num_threads(2)
        try:
            two = voxray.render(vol, camera=cam, progress=False, **kw)
        finally:
            voxray.set_num_threads(0)
    assert np.array_equal(one, two)
    assert one.shape == (kw["size"][1], kw["size"][0], 4) and np.isfinite(one).all()
    assert one.min() >= 0 and one[..., 3].max() <= 1 + 1e-6
    if kw["mode"] == "dvr":  # (premultiplied: colour at most the opacity plus the background)
        bg = np.asarray(kw.get("background", (0, 0, 0)))
        assert np.all(one[..., :3] <= one[..., 3:4] + (1 - one[..., 3:4]) * bg + 1e-5)


@settings(max_examples=30, deadline=None)
@given(
    vol=volumes(),
    thickness=st.floats(0, 1e9),
    axis=st.sampled_from(["axial", "coronal", "sagittal"]),
)
def test_slices_of_any_volume_stay_within_its_values(vol, thickness, axis):
    out = voxray.slice(vol, axis, thickness=thickness, mode="mip")
    lo, hi = vol.range
    inside = out[np.isfinite(out)]
    assert inside.size == 0 or (
        inside.min() >= np.float32(lo) - 1e-3 * (1 + abs(lo))
        and inside.max() <= np.float32(hi) + 1e-3 * (1 + abs(hi))
    )


@settings(max_examples=30, deadline=None)
@given(vol=volumes(), q=st.floats(0, 1))
def test_meshes_of_any_volume_are_finite_and_inside_its_box(vol, q):
    assume(min(vol.dims) >= 2)  # (marching cubes needs two voxels along every axis)
    lo, hi = vol.range
    iso = lo + q * (hi - lo) + 0.5 * (hi - lo) / 997  # (off the voxel values)
    m = voxray.marching_cubes(vol, iso)
    assert np.isfinite(m.vertices).all()
    ext = np.asarray(vol.extent) + 1e-3
    assert (
        m.vertices.size == 0
        or (m.vertices.min(axis=0) >= -1e-3 - 0.5 * np.asarray(vol.spacing)).all()
    )
    assert (
        m.vertices.size == 0
        or (m.vertices.max(axis=0) <= ext + 0.5 * np.asarray(vol.spacing)).all()
    )
