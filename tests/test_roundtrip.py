"""The same synthetic volume — non-identity direction, anisotropic spacing, offset origin — is
written in every format and loads back identical, in voxels and in world geometry."""

import numpy as np
import pytest

import voxray


def _same(a, b, check_direction=True):
    assert a.dims == b.dims
    assert a.dtype == b.dtype
    assert np.array_equal(a.array, b.array)
    assert np.allclose(a.spacing, b.spacing, atol=1e-6)
    assert np.allclose(a.origin, b.origin, atol=1e-5)
    if check_direction:
        assert np.allclose(a.direction, b.direction, atol=1e-6)
    # the same voxel lands at the same world point
    ijk = np.array([[0, 0, 0], [8, 6, 5], [3.5, 2.25, 1.0]])
    assert np.allclose(a.index_to_world(ijk), b.index_to_world(ijk), atol=1e-5)


@pytest.mark.parametrize(
    "name", ["v.nrrd", "v.mhd", "v.mha", "v.nii", "v.nii.gz", "v.tif", "v.npz"]
)
def test_file_formats_round_trip(tmp_path, rotated_volume, name):
    p = voxray.save(rotated_volume, tmp_path / name)
    _same(rotated_volume, voxray.load(p))


def test_compressed_metaimage_round_trip(tmp_path, rotated_volume):
    from voxray.io.metaimage import save_metaimage

    p = save_metaimage(rotated_volume, tmp_path / "z.mhd", compress=True)
    assert (tmp_path / "z.zraw").exists()
    _same(rotated_volume, voxray.load(p))


def test_raw_round_trip_with_hints(tmp_path, rotated_volume):
    v = rotated_volume
    p = voxray.save(v, tmp_path / "v.raw")
    back = voxray.load(
        p, dims=v.dims, dtype="int16", spacing=v.spacing, origin=v.origin, direction=v.direction
    )
    _same(v, back)
    # the Open SciVis naming carries dims and type
    named = tmp_path / "thing_9x7x6_int16.raw"
    p.rename(named)
    assert np.array_equal(voxray.load(named).array, v.array)


def test_big_endian_raw(tmp_path, rotated_volume):
    p = tmp_path / "be.raw"
    rotated_volume.array.astype(">i2").tofile(p)
    back = voxray.load(p, dims=rotated_volume.dims, dtype="int16", endian="big")
    assert back.dtype.isnative and np.array_equal(back.array, rotated_volume.array)


def test_raw_header_offset(tmp_path, rotated_volume):
    p = tmp_path / "hdr.raw"
    p.write_bytes(b"H" * 100 + rotated_volume.array.tobytes())
    back = voxray.load(p, dims=rotated_volume.dims, dtype="int16", offset=100)
    assert np.array_equal(back.array, rotated_volume.array)


def test_dicom_series_round_trip(tmp_path, rotated_volume):
    folder = voxray.save(rotated_volume, tmp_path / "series", format="dicom")
    back = voxray.load(folder)
    _same(rotated_volume, back)
    assert back.unit == "HU" and back.modality == "CT"
    # shuffled file names do not matter: slices are ordered by position, not by name
    files = sorted(folder.iterdir())
    for i, f in enumerate(files):
        f.rename(folder / f"x{(i * 7) % len(files):03d}_{i}.dcm")
    _same(rotated_volume, voxray.load(folder))


def test_dicom_rescale_to_hu(tmp_path, rotated_volume):
    """Stored values with RescaleIntercept −1024 come back in HU."""
    import pydicom

    v = voxray.Volume(
        (rotated_volume.array + 1024).astype(np.uint16),
        rotated_volume.spacing,
        rotated_volume.origin,
        rotated_volume.direction,
        unit="HU",
    )
    folder = voxray.save(v, tmp_path / "s", format="dicom")
    for f in folder.iterdir():
        ds = pydicom.dcmread(f)
        ds.RescaleIntercept = -1024
        ds.save_as(f)
    back = voxray.load(folder)
    assert np.array_equal(back.array, rotated_volume.array)
    assert back.dtype == np.int16


def test_tiff_folder_of_slices(tmp_path, rotated_volume):
    import tifffile

    d = tmp_path / "slices"
    d.mkdir()
    for k, sl in enumerate(rotated_volume.array):
        tifffile.imwrite(d / f"img{k + 1}.tif", sl)  # img1 … img6, natural order
    back = voxray.load(d)
    assert np.array_equal(back.array, rotated_volume.array)


def test_slice_series_in_natural_order(tmp_path):
    """Names that sort wrongly as text (s.1, s.10, s.2 …) load in numeric order."""
    a = np.arange(12 * 4 * 4, dtype=np.uint16).reshape(12, 4, 4)
    for k in range(12):
        a[k].astype(">u2").tofile(tmp_path / f"s.{k + 1}")
    assert sorted(p.name for p in tmp_path.iterdir())[:3] == ["s.1", "s.10", "s.11"]
    v = voxray.load(tmp_path / "s.1", endian="big")
    assert np.array_equal(v.array, a)


def test_save_never_overwrites(tmp_path, rotated_volume):
    p = voxray.save(rotated_volume, tmp_path / "v.nrrd")
    before = p.read_bytes()
    with pytest.raises(FileExistsError):
        voxray.save(rotated_volume, p)
    assert p.read_bytes() == before
    voxray.save(rotated_volume, p, overwrite=True)


def test_rle_compressed_dicom_series(tmp_path, rotated_volume):
    """A compressed transfer syntax that pydicom decodes itself (RLE Lossless)."""
    import pydicom
    from pydicom.uid import RLELossless

    folder = voxray.save(rotated_volume, tmp_path / "rle", format="dicom")
    for f in folder.iterdir():
        ds = pydicom.dcmread(f)
        ds.compress(RLELossless)
        ds.save_as(f)
    assert pydicom.dcmread(next(folder.iterdir())).file_meta.TransferSyntaxUID == RLELossless
    _same(rotated_volume, voxray.load(folder))
