import numpy as np
import pytest

import voxray


def test_wraps_without_copy_and_reports_geometry():
    a = np.zeros((4, 5, 6), dtype=np.uint16)  # [z, y, x]
    v = voxray.Volume(a, spacing=(0.5, 1.0, 2.0), origin=(1, 2, 3))
    assert v.array is a
    assert np.shares_memory(v.array, a)
    assert v.dims == (6, 5, 4)
    assert v.dtype == np.uint16
    assert v.spacing == (0.5, 1.0, 2.0)
    assert v.origin == (1.0, 2.0, 3.0)
    assert v.direction.shape == (3, 3)
    assert v.nbytes == 4 * 5 * 6 * 2


def test_index_to_world_follows_the_itk_convention(rotated_volume):
    v = rotated_volume
    ijk = np.array([2.0, 3.0, 1.0])
    want = np.asarray(v.origin) + v.direction @ (ijk * np.asarray(v.spacing))
    assert np.allclose(v.index_to_world(ijk), want)
    assert np.allclose(v.world_to_index(want), ijk)
    # x is the fastest axis: array[z, y, x]
    assert v.array[1, 3, 2] == v.array.reshape(-1)[(1 * 7 + 3) * 9 + 2]


def test_range_and_nan():
    a = np.array([[[1.0, np.nan, 5.0]]], dtype=np.float32)
    v = voxray.Volume(a)
    assert v.range == (1.0, 5.0)
    assert v.nan_count == 1


def test_rejects_bad_geometry():
    a = np.zeros((2, 2, 2), np.uint8)
    with pytest.raises(ValueError, match="spacing"):
        voxray.Volume(a, spacing=(1, 0, 1))
    with pytest.raises(ValueError, match="orthonormal"):
        voxray.Volume(a, direction=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match="3D"):
        voxray.Volume(np.zeros((2, 2, 2, 2)))


def test_converts_foreign_types_once_with_a_warning():
    a = np.arange(8, dtype=">i2").reshape(2, 2, 2)
    with pytest.warns(UserWarning, match="byte order"):
        v = voxray.Volume(a)
    assert v.dtype == np.int16 and v.dtype.isnative
    assert np.array_equal(v.array, a)
    with pytest.warns(UserWarning, match="narrowed"):
        assert voxray.Volume(np.arange(8, dtype=np.int64).reshape(2, 2, 2)).dtype == np.int32


def test_phantoms():
    ct = voxray.datasets.phantom("ct", 64)
    assert ct.unit == "HU" and ct.dtype == np.int16
    lo, hi = ct.range
    assert lo <= -990 and hi >= 1400  # air and cortical bone
    a = ct.array
    hist = {k: np.count_nonzero(np.abs(a - hu) < 30) for k, hu in voxray.datasets.HU.items()}
    assert all(n > 0 for n in hist.values()), hist
    s = voxray.datasets.phantom("sphere", 33)
    assert s.array[16, 16, 16] == 0.0 and abs(s.array[16, 16, 0] - 16.0) < 1e-6
    ml = voxray.datasets.phantom("marschner-lobb", 41)
    assert 0 <= ml.range[0] and ml.range[1] <= 1
    with pytest.raises(ValueError, match="unknown phantom"):
        voxray.datasets.phantom("teapot")
