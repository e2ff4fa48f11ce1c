"""The same synthetic volume — non-identity direction, anisotropic spacing, offset origin — is
written in every format and loads back identical, in voxels and in world geometry."""

import json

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


def test_dicom_slice_step_is_the_least_squares_fit_and_gaps_are_named(tmp_path):
    """Positions jittered about a 7.0005 mm grid: the step is the least-squares one (a median
    of the steps would be off, and the last slice with it); a missing slice is reported."""
    import warnings

    import pydicom

    rng = np.random.default_rng(3)
    n = 24
    a = rng.integers(-100, 100, size=(n, 6, 5)).astype(np.int16)
    folder = voxray.save(voxray.Volume(a, (1, 1, 7), unit="HU"), tmp_path / "s", format="dicom")
    # alternating short and long steps about the grid, so that the median step is 6.972 mm
    offsets = np.where(np.arange(n) % 2 == 0, 0.0, -0.0285) + rng.uniform(-0.001, 0.001, n)
    z = 7.0005 * np.arange(n) + offsets
    assert abs(np.median(np.diff(z)) - 7.0005) > 0.02
    for f in folder.iterdir():
        ds = pydicom.dcmread(f)
        k = int(round(float(ds.ImagePositionPatient[2]) / 7))
        ds.ImagePositionPatient = [0, 0, float(z[k])]
        ds.save_as(f)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = voxray.load(folder)
    assert abs(back.spacing[2] - 7.0005) < 2e-3
    last = back.index_to_world((0, 0, n - 1))[2]
    assert abs(last - z[-1]) < 0.05  # (the median would put it 0.6 mm off)
    # a slice missing from the middle: said, with where
    victim = next(
        f
        for f in folder.iterdir()
        if abs(float(pydicom.dcmread(f).ImagePositionPatient[2]) - z[10]) < 1e-3
    )
    victim.unlink()
    with pytest.warns(
        UserWarning,
        match=r"off a regular grid.*largest irregularity is 14 mm between slices 9 and 10",
    ):
        voxray.load(folder)


def test_list_series_names_keys_and_orientations_and_info_lists_them(tmp_path, capsys):
    """Two orientations of one volume in one folder: listed with keys, planes and sizes;
    `voxray info` prints the list (a choice to make, not an error) and loads the one picked."""
    import shutil

    from voxray.cli import main

    a = np.arange(4 * 5 * 6, dtype=np.int16).reshape(4, 5, 6)
    axial = voxray.save(voxray.Volume(a, (1, 1, 2), unit="HU"), tmp_path / "ax", format="dicom")
    cor = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)
    coronal = voxray.save(
        voxray.Volume(a, (1, 1, 2), direction=cor, unit="HU"), tmp_path / "co", format="dicom"
    )
    both = tmp_path / "both"
    both.mkdir()
    for f in list(axial.iterdir()) + list(coronal.iterdir()):
        shutil.copy(f, both / f"{f.parent.name}-{f.name}")
    series = voxray.list_series(both)
    assert sorted(s["orientation"] for s in series) == ["axial", "coronal"]
    assert all(s["slices"] == 4 and s["size"] == [6, 5] and s["modality"] == "CT" for s in series)
    assert main(["info", str(both)]) == 0
    out = capsys.readouterr().out
    assert "2 series (pick one with --series KEY)" in out
    for s in series:
        assert s["key"] in out
    key = next(s["key"] for s in series if s["orientation"] == "coronal")
    assert main(["info", str(both), "--series", key, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["dims"] == [6, 5, 4]
    with pytest.raises(voxray.LoadError, match="coronal"):
        voxray.load(both)  # (the error's list says which is which too)


def test_a_folder_of_several_volume_files_lists_them(tmp_path):
    v = voxray.Volume(np.zeros((3, 3, 3), np.uint8))
    voxray.save(v, tmp_path / "image.nrrd")
    voxray.save(v, tmp_path / "labels.nrrd")
    with pytest.raises(voxray.FormatError, match="holds 2 volume files.*image.nrrd, labels.nrrd"):
        voxray.load(tmp_path)
