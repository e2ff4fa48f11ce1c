"""Every dataset in ../shared/data loads with the facts its SOURCE.md states."""

import numpy as np
import pytest

import voxray

from .conftest import shared

LPS_FROM_RAS = np.diag([-1.0, -1.0, 1.0])

# name, path inside the folder (None: the folder), hints, dims, dtype, spacing, range
CASES = [
    ("open-scivis-tooth", None, {}, (103, 94, 161), "uint8", (1, 1, 1), (0, 255)),
    (
        "open-scivis-frog",
        None,
        {"spacing": (0.5, 0.5, 1)},
        (256, 256, 44),
        "uint8",
        (0.5, 0.5, 1),
        (0, 255),
    ),
    ("open-scivis-hydrogen-atom", None, {}, (128, 128, 128), "uint8", (1, 1, 1), (0, 250)),
    ("open-scivis-fuel", None, {}, (64, 64, 64), "uint8", (1, 1, 1), (0, 255)),
    ("open-scivis-neghip", None, {}, (64, 64, 64), "uint8", (1, 1, 1), (0, 255)),
    ("open-scivis-silicium", None, {}, (98, 34, 34), "uint8", (1, 1, 1), (0, 255)),
    ("open-scivis-nucleon", None, {}, (41, 41, 41), "uint8", (1, 1, 1), (0, 249)),
    ("open-scivis-marschner-lobb", None, {}, (41, 41, 41), "uint8", (1, 1, 1), (0, 255)),
    (
        "stanford-cthead",
        None,
        {"endian": "big", "spacing": (1, 1, 2)},
        (256, 256, 113),
        "uint16",
        (1, 1, 2),
        (0, 3272),
    ),
    (
        "vtk-headsq-quarter",
        None,
        {"endian": "little", "spacing": (3.2, 3.2, 1.5)},
        (64, 64, 93),
        "uint16",
        (3.2, 3.2, 1.5),
        (0, 3926),
    ),
    ("vtk-headmrvolume-mhd", "HeadMRVolume.mhd", {}, (48, 62, 42), "uint8", (4, 4, 4), (0, 255)),
    ("mni152-t1-template-nifti", None, {}, (197, 233, 189), "uint8", (1, 1, 1), (0, 255)),
    (
        "dipy-aniso-vox-mri-nifti",
        "aniso_vox.nii.gz",
        {},
        (58, 58, 24),
        "int16",
        (4, 4, 5),
        (0, 2149),
    ),
    ("imageio-stent-ct-npz", "stent.npz", {}, (128, 128, 256), "int16", (1, 1, 1), (0, 2000)),
    ("imagej-mri-stack-tiff", "mri-stack.tif", {}, (186, 226, 27), "uint8", (1, 1, 7), (0, 255)),
    (
        "confocal-organ-of-corti-tiff",
        None,
        {},
        (548, 249, 15),
        "uint16",
        (0.315e-3,) * 3,
        (0, 4095),
    ),
    ("vhp-female-ankle-ct", None, {}, (512, 512, 150), "int16", (1, 1, 1), (-1024, 1744)),
]


@pytest.mark.parametrize("name,sub,hints,dims,dtype,spacing,rng", CASES, ids=[c[0] for c in CASES])
def test_dataset_loads_with_its_documented_geometry(name, sub, hints, dims, dtype, spacing, rng):
    folder = shared(name)
    v = voxray.load(folder / sub if sub else folder, **hints)
    assert v.dims == dims
    assert v.dtype == np.dtype(dtype)
    assert np.allclose(v.spacing, spacing, rtol=1e-5)
    assert v.range == rng
    assert v.array.flags.c_contiguous
    # orientation: identity for every format without one, LPS from RAS for the MNI template
    want = {"mni152-t1-template-nifti": np.diag([-1.0, -1.0, 1.0])}.get(name, np.eye(3))
    if name != "dipy-aniso-vox-mri-nifti":  # oblique: checked against nibabel below
        assert np.allclose(v.direction, want)


def test_ankle_ct_geometry_and_units():
    v = voxray.load(shared("vhp-female-ankle-ct"))
    assert v.unit == "HU" and v.modality == "CT"
    assert v.origin == (0.0, 0.0, 0.0)
    assert np.allclose(v.direction, np.eye(3))
    # slices stacked by position: z = InstanceNumber − 1; z = 0 lies beyond the toes (empty)
    assert v.array[0].max() < v.array[140].max()
    assert v.metadata["files"] == 150


def test_cthead_byte_order_is_detected():
    folder = shared("stanford-cthead")
    with pytest.warns(UserWarning, match="big-endian"):
        guessed = voxray.load(folder)
    assert guessed.range == (0, 3272)
    wrong = voxray.load(folder, endian="little")
    assert wrong.range[1] > 60000  # the documented sign of the wrong byte order


def test_cthead_slices_are_in_numeric_order():
    folder = shared("stanford-cthead")
    v = voxray.load(folder, endian="big")
    one = np.fromfile(folder / "CThead.10", dtype=">u2").reshape(256, 256)
    assert np.array_equal(v.array[9], one)  # file 10 is the 10th slice, not the 2nd
    prefix = voxray.load(folder / "CThead", endian="big")
    assert np.array_equal(prefix.array, v.array)


def test_nifti_orientation_is_converted_to_lps():
    nib = pytest.importorskip("nibabel")
    mni = shared("mni152-t1-template-nifti")
    f = next(mni.glob("*.nii.gz"))
    v = voxray.load(f)
    img = nib.load(str(f))
    assert nib.aff2axcodes(img.affine) == ("R", "A", "S")
    assert np.allclose(v.affine[:3], LPS_FROM_RAS @ img.affine[:3])
    # voxel (i, j, k) of the file is array[k, j, i]
    data = np.asanyarray(img.dataobj)
    assert v.array[100, 50, 20] == data[20, 50, 100]
    dipy = voxray.load(shared("dipy-aniso-vox-mri-nifti") / "aniso_vox.nii.gz")
    # LPS axis codes: each index axis points mostly along +L, +P, +S of the LPS frame
    d = dipy.direction
    assert [int(np.argmax(np.abs(d[:, k]))) for k in range(3)] == [0, 1, 2]
    assert all(d[k, k] > 0 for k in range(3))


def test_tiff_imagej_units():
    v = voxray.load(shared("confocal-organ-of-corti-tiff"))
    assert v.metadata["file_unit"] in ("micron", "µm", "\u00b5m", "um")
    m = voxray.load(shared("imagej-mri-stack-tiff"))
    assert m.metadata["file_unit"] in ("pixel", "")


def test_dicom_single_files():
    folder = shared("dicom-single-file-samples")
    ct = voxray.load(folder / "CT_small.dcm")
    assert ct.dims == (128, 128, 1) and ct.unit == "HU"
    assert np.allclose(ct.spacing[:2], (0.661468, 0.661468))
    assert ct.range == (128 - 1024, 2191 - 1024)  # stored 128 … 2191, intercept −1024
    mr = voxray.load(folder / "MR_small.dcm")
    be = voxray.load(folder / "MR_small_bigendian.dcm")
    assert be.dtype.isnative and np.array_equal(mr.array, be.array)
    assert mr.range == (127, 2145) and np.allclose(mr.spacing[:2], 0.3125)
    ect = voxray.load(folder / "eCT_Supplemental.dcm")
    assert ect.dims == (512, 512, 2) and ect.metadata.get("enhanced")
    assert ect.range == (0 - 1024, 1196 - 1024)
    with pytest.warns(UserWarning, match="secondary capture"):
        sc = voxray.load(folder / "CT-MONO2-16-ankle.dcm")
    assert sc.dims == (512, 512, 1) and sc.range == (32 - 1024, 4080 - 1024)


def test_a_folder_of_several_dicom_series_lists_them():
    folder = shared("dicom-single-file-samples")
    with pytest.raises(voxray.LoadError, match="series") as e:
        voxray.load(folder)
    assert "1.3.6.1.4.1.5962.1.3.1.1.20040119072730.12322" in str(e.value)
    v = voxray.load(folder, series="1.3.6.1.4.1.5962.1.3.1.1.20040119072730.12322")
    assert v.dims == (128, 128, 1)
