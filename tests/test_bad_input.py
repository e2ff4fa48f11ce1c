"""Bad input gets a clear error that names the file and the problem."""

import json

import numpy as np
import pytest

import voxray
from voxray.cli import main


def _err(capsys):
    return capsys.readouterr().err


def test_missing_path(tmp_path):
    with pytest.raises(voxray.LoadError) as e:
        voxray.load(tmp_path / "nope.nii")
    assert "nope.nii" in str(e.value) and "no such file" in str(e.value)


def test_raw_size_mismatch_says_expected_and_found(tmp_path):
    p = tmp_path / "vol_4x4x4_uint16.raw"
    p.write_bytes(b"\0" * 100)
    with pytest.raises(voxray.LoadError) as e:
        voxray.load(p)
    msg = str(e.value)
    assert str(p) in msg and "expected 128 bytes" in msg and "found 100" in msg


def test_raw_without_dims(tmp_path):
    p = tmp_path / "data.raw"
    p.write_bytes(b"\0" * 8)
    with pytest.raises(voxray.LoadError, match="dims"):
        voxray.load(p)


def test_unknown_format(tmp_path):
    p = tmp_path / "notes.xyz"
    p.write_text("hello")
    with pytest.raises(voxray.FormatError) as e:
        voxray.load(p)
    assert "notes.xyz" in str(e.value) and "unknown format" in str(e.value)


@pytest.mark.parametrize("cut", [30, 300, 0.5])
def test_truncated_dicom(tmp_path, rotated_volume, cut):
    """Cut into the pixel data, into the image header, or into the patient geometry."""
    folder = voxray.save(rotated_volume, tmp_path / "s", format="dicom")
    f = sorted(folder.iterdir())[2]
    data = f.read_bytes()
    f.write_bytes(data[: -int(cut * len(data)) if cut < 1 else -cut])
    with pytest.raises(voxray.LoadError) as e:
        voxray.load(folder)
    assert f.name in str(e.value)


def test_corrupt_dicom_file(tmp_path):
    p = tmp_path / "bad.dcm"
    p.write_bytes(b"\0" * 128 + b"DICM" + b"\xff" * 50)
    with pytest.raises(voxray.LoadError) as e:
        voxray.load(p)
    assert "bad.dcm" in str(e.value)


def test_two_series_in_one_folder(tmp_path, rotated_volume):
    voxray.save(rotated_volume, tmp_path / "a", format="dicom")
    voxray.save(rotated_volume.with_geometry(origin=(0, 0, 100)), tmp_path / "b", format="dicom")
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for sub in ("a", "b"):
        for f in (tmp_path / sub).iterdir():
            f.rename(mixed / f"{sub}_{f.name}")
    with pytest.raises(voxray.LoadError) as e:
        voxray.load(mixed)
    msg = str(e.value)
    assert "2 series" in msg and msg.count("6 slices") == 2
    uid = msg.splitlines()[1].split()[0]
    assert voxray.load(mixed, series=uid).dims == rotated_volume.dims


def test_slice_series_with_gap(tmp_path):
    for k in (1, 2, 4):
        np.zeros((4, 4), np.uint16).tofile(tmp_path / f"s.{k}")
    with pytest.raises(voxray.LoadError, match=r"1 numbers are missing \(3\)"):
        voxray.load(tmp_path / "s.1", endian="little")


def test_impossible_header_size(tmp_path):
    p = tmp_path / "huge.mhd"
    p.write_text(
        "NDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_SHORT\nElementDataFile = huge.raw\n"
    )
    (tmp_path / "huge.raw").write_bytes(b"\0" * 16)
    with pytest.raises(voxray.LoadError) as e:
        voxray.load(p)
    assert "huge.mhd" in str(e.value) and "more than this machine" in str(e.value)
    with pytest.raises(voxray.LoadError, match="more than this machine"):
        voxray.load(tmp_path / "huge.raw", dims=(100000, 100000, 100000), dtype="int16")


def test_nrrd_impossible_size(tmp_path):
    p = tmp_path / "huge.nhdr"
    p.write_text(
        "NRRD0004\ntype: short\ndimension: 3\nsizes: 90000 90000 90000\nencoding: raw\n"
        "data file: huge.raw\n\n"
    )
    with pytest.raises(voxray.LoadError, match="more than this machine"):
        voxray.load(p)


def test_cli_reports_errors_without_traceback(tmp_path, capsys):
    assert main(["info", str(tmp_path / "missing.nrrd")]) == 2
    err = _err(capsys)
    assert "voxray: error:" in err and "missing.nrrd" in err and "Traceback" not in err


def test_cli_info_json_keys(capsys):
    assert main(["info", "phantom:ct:32", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= {
        "format",
        "dims",
        "dtype",
        "spacing",
        "origin",
        "direction",
        "range",
        "unit",
        "nbytes",
        "modality",
    }
    assert len(d["direction"]) == 9 and d["dims"] == [32, 32, 32] and d["unit"] == "HU"


def test_cli_info_with_hints(tmp_path, capsys):
    p = tmp_path / "v.bin"
    np.arange(24, dtype=">u2").tofile(p)
    assert (
        main(
            [
                "info",
                str(p),
                "--dims",
                "4",
                "3",
                "2",
                "--dtype",
                "uint16",
                "--endian",
                "big",
                "--spacing",
                "1",
                "2",
                "3",
                "--json",
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert d["dims"] == [4, 3, 2] and d["range"] == [0, 23] and d["spacing"] == [1, 2, 3]


def test_empty_files_and_messages_in_the_interfaces_spelling(tmp_path, capsys):
    from voxray.cli import main

    for name in ("empty.nrrd", "empty.nii", "empty.mhd", "empty.npy"):
        p = tmp_path / name
        p.write_bytes(b"")
        with pytest.raises(voxray.LoadError, match=f"{name}: the file is empty"):
            voxray.load(p)
    raw = tmp_path / "scan.raw"
    raw.write_bytes(b"\0" * 64)
    with pytest.raises(voxray.LoadError, match=r"pass dims=\(nx, ny, nz\) and dtype=TYPE"):
        voxray.load(raw)
    assert main(["info", str(raw)]) == 2
    err = capsys.readouterr().err
    assert "pass --dims NX NY NZ and --dtype TYPE" in err and "dims=" not in err
    with pytest.raises(ValueError, match=r"spacing must be positive, got \(0, 1, 1\)"):
        voxray.Volume(np.zeros((2, 2, 2)), spacing=(0, 1, 1))


def _hostile_api_cases():
    vol = voxray.datasets.phantom("ct", 20)
    mesh = voxray.marching_cubes(vol, 100.0)
    f64 = voxray.Volume(np.array([-1.7e308, 1.7e308, 0, 1] * 16, dtype=np.float64).reshape(4, 4, 4))
    r = voxray.render
    return {
        "opacity_unit_distance": lambda: r(vol, opacity_unit_distance=1e-300, size=(8, 8)),
        "window": lambda: r(vol, mode="mip", window=1e300, size=(8, 8)),
        "level": lambda: r(vol, mode="mip", level=-1e300, size=(8, 8)),
        "background": lambda: r(vol, background=(float("nan"), 0, 0), size=(8, 8)),
        "shininess": lambda: r(vol, shading="phong", material={"shininess": -1}, size=(8, 8)),
        "material": lambda: r(
            vol, shading="phong", material={"diffuse": float("inf")}, size=(8, 8)
        ),
        "seed": lambda: r(vol, seed=-1, size=(8, 8)),
        "light": lambda: r(vol, shading="phong", light="sun", size=(8, 8)),
        "tf": lambda: r(vol, tf="", size=(8, 8)),
        "camera": lambda: r(vol, camera="front", size=(8, 8)),
        "size": lambda: r(vol, size=(100000, 100000), geometry=[mesh]),
        "iso": lambda: voxray.marching_cubes(vol, None),
        "table": lambda: voxray.TransferFunction2D(np.zeros((0, 0, 4)), (0, 1), (0, 1)),
        "volume's values": lambda: r(f64, size=(8, 8)),
        "level ": lambda: voxray.slice(vol, "axial", level=float("nan")),
        "window ": lambda: voxray.slice(vol, "axial", window=float("inf")),
        "spacing": lambda: voxray.dividing_cubes(vol, 100.0, spacing=0),
    }


@pytest.mark.parametrize("name", list(_hostile_api_cases()))
def test_hostile_arguments_are_refused_by_name(name):
    """What the fuzzing campaign found: each is a ValueError or TypeError naming the argument,
    never a NaN image, an abort, or another library's exception."""
    with pytest.raises((ValueError, TypeError)) as e:
        _hostile_api_cases()[name]()
    assert name.strip() in str(e.value), str(e.value)


def test_slabs_thicker_than_the_volume_are_the_whole_volume():
    vol = voxray.datasets.phantom("ct", 20)
    whole = voxray.slice(vol, "axial", thickness=100.0)
    for t in (1e9, 1e300):
        assert np.array_equal(voxray.slice(vol, "axial", thickness=t), whole, equal_nan=True)
    tiny = voxray.Volume(vol.array, spacing=(1e-9, 1, 1))
    with pytest.raises(ValueError, match="samples per pixel"):
        voxray.slice(tiny, "axial", thickness=1e9)


def _mhd(folder, name, data_file, extra="", dims="4 4 4", compressed=False):
    h = folder / name
    h.write_text(
        f"ObjectType = Image\nNDims = 3\nDimSize = {dims}\nElementType = MET_UCHAR\n"
        f"CompressedData = {compressed}\n{extra}ElementDataFile = {data_file}\n"
    )
    return h


def test_a_header_cannot_read_files_outside_its_folder(tmp_path):
    inner = tmp_path / "in"
    inner.mkdir()
    (tmp_path / "secret.raw").write_bytes(bytes(range(64)))
    for data in ("../secret.raw", str(tmp_path / "secret.raw")):
        h = _mhd(inner, "a.mhd", data)
        with pytest.raises(
            voxray.LoadError, match="outside the header's folder; pass allow_outside=True"
        ):
            voxray.load(h)
        v = voxray.load(h, allow_outside=True)
        assert v.array.ravel()[5] == 5 and v.metadata["data_file"].endswith("secret.raw")
    nh = inner / "b.nhdr"
    nh.write_text(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: ../secret.raw\n"
    )
    with pytest.raises(voxray.LoadError, match="data file '../secret.raw' lies outside"):
        voxray.load(nh)
    assert voxray.load(nh, allow_outside=True).array.ravel()[7] == 7
    # devices are not data files, even when allowed
    dev = _mhd(inner, "d.mhd", "/dev/zero")
    with pytest.raises(voxray.LoadError, match="is not a regular file"):
        voxray.load(dev, allow_outside=True)


def test_decompression_stops_at_the_size_the_header_claims(tmp_path):
    import gzip
    import zlib

    bomb = zlib.compress(b"\0" * (64 << 20), 9)  # 64 MiB of zeros behind a 4×4×4 header
    (tmp_path / "b.zraw").write_bytes(bomb)
    h = _mhd(tmp_path, "b.mhd", "b.zraw", compressed=True)
    with pytest.raises(voxray.LoadError, match="more than the 64 bytes the header claims"):
        voxray.load(h)
    (tmp_path / "g.raw.gz").write_bytes(gzip.compress(b"\0" * (64 << 20)))
    nh = tmp_path / "g.nhdr"
    nh.write_text(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\ndata file: g.raw.gz\n"
    )
    with pytest.raises(voxray.LoadError, match="more than the 64 bytes"):
        voxray.load(nh)


@pytest.mark.parametrize(
    "lines, match",
    [
        ("line skip: 99999999999\n", "line skip 99999999999 lies outside"),
        ("kinds: RGB-color domain domain\n", "not a scalar volume"),
        ("space: left-right-up\n", "space 'left-right-up' is not one"),
        ("space: left-posterior-superior\nspace origin: (1,2)\n", "space origin"),
    ],
)
def test_nrrd_header_fields_that_would_mislead_are_refused(tmp_path, lines, match):
    sizes = "3 4 4 4" if "kinds" in lines else "4 4 4"
    (tmp_path / "d.raw").write_bytes(bytes(64 * (3 if "kinds" in lines else 1)))
    nh = tmp_path / "x.nhdr"
    nh.write_text(
        f"NRRD0004\ntype: uint8\ndimension: {len(sizes.split())}\nsizes: {sizes}\nencoding: raw\n{lines}data file: d.raw\n"
    )
    with pytest.raises(voxray.LoadError, match=match):
        voxray.load(nh)


def test_metaimage_fields_are_checked_by_name(tmp_path):
    (tmp_path / "d.raw").write_bytes(bytes(64))
    h = _mhd(tmp_path, "a.mhd", "d.raw", extra="BinaryData = False\n")
    with pytest.raises(voxray.LoadError, match="BinaryData = False"):
        voxray.load(h)
    h = _mhd(tmp_path, "b.mhd", "d.raw", extra="ElementNumberOfChannels = two\n")
    with pytest.raises(voxray.LoadError, match="ElementNumberOfChannels = 'two' is not an integer"):
        voxray.load(h)
    h = tmp_path / "c.mhd"
    h.write_text("NDims = 3.0\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = d.raw\n")
    assert voxray.load(h).dims == (4, 4, 4)  # (3.0 is the integer 3)


def test_numbered_slices_far_apart_are_a_gap_not_a_trillion_numbers(tmp_path):
    for n in (1, 1_000_000_000_000):
        (tmp_path / f"sl.{n}").write_bytes(bytes(16))
    with pytest.raises(
        voxray.LoadError, match=r"999999999998 numbers are missing \(2, 3, 4, .*…\)"
    ):
        voxray.load(tmp_path / "sl", dims=(4, 4, 2), dtype="uint8")


def test_a_parsers_own_exceptions_become_load_errors_naming_the_file(tmp_path, rotated_volume):
    """What the campaign found: pydicom's NotImplementedError (an unknown VR) and
    BytesLengthException (a short value) from a corrupted header."""
    folder = voxray.save(rotated_volume, tmp_path / "s", format="dicom")
    f = sorted(folder.iterdir())[0]
    data = bytearray(f.read_bytes())
    i = data.find(bytes([0x20, 0x00, 0x32, 0x00]))  # (0020,0032) ImagePositionPatient
    assert i > 0
    data[i + 4 : i + 6] = bytes([0x44, 0x13])  # an unknown VR
    bad = tmp_path / "bad.dcm"
    bad.write_bytes(bytes(data))
    with pytest.raises(voxray.LoadError, match=r"bad\.dcm: cannot read it \(NotImplementedError"):
        voxray.load(bad)


def test_fuzz_finding_a_tiff_that_claims_gigabytes_is_refused_before_allocating():
    """A 598-byte TIFF the fuzzer mutated to claim 12.9 GB of uncompressed pixels (it drove the
    fuzzer past its 4 GiB ceiling): refused from the file's size, nothing allocated."""
    import resource
    from pathlib import Path

    path = Path(__file__).parent / "data" / "fuzz-tiff-oom.tif"
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    # (so that a regression fails here rather than allocating 12.9 GB: 2 GiB above what the
    # process has mapped already)
    mapped = int(Path("/proc/self/statm").read_text().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (mapped + (2 << 30), hard))
    try:
        with pytest.raises(
            voxray.LoadError,
            match="fuzz-tiff-oom.tif: an image directory at offset 808333612 lies past",
        ):
            voxray.load(path)
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def test_voxray_max_bytes_lowers_the_allocation_ceiling(tmp_path, monkeypatch):
    p = tmp_path / "v.raw"
    p.write_bytes(bytes(4 * 4 * 4 * 2))
    monkeypatch.setenv("VOXRAY_MAX_BYTES", "100")
    with pytest.raises(voxray.LoadError, match="more than the VOXRAY_MAX_BYTES limit of"):
        voxray.load(p, dims=(4, 4, 4), dtype="uint16")
    monkeypatch.setenv("VOXRAY_MAX_BYTES", "1000")
    assert voxray.load(p, dims=(4, 4, 4), dtype="uint16").dims == (4, 4, 4)


def test_fuzz_finding_a_tiff_whose_first_page_claims_billions_of_rows_is_refused_at_once():
    """TIFFs the fuzzer mutated (409 and 671 bytes) on which tifffile spent minutes: their
    image directories are walked first now, and the first page's claim checked."""
    import threading
    from pathlib import Path

    path = Path(__file__).parent / "data" / "fuzz-tiff-hang.tif"
    second = Path(__file__).parent / "data" / "fuzz-tiff-hang2.tif"
    result = {}

    def load():
        try:
            voxray.load(path)
        except voxray.LoadError as e:
            result["error"] = str(e)

    t = threading.Thread(target=load, daemon=True)
    t.start()
    t.join(60)  # (a bound, not a timing: the fixed loader answers at once)
    assert not t.is_alive(), "the loader hangs on the fuzzer's TIFF"
    assert "loop back to offset 256" in result["error"]
    # and a second one: 65,535 tags a page in a directory chain that loops
    with pytest.raises(voxray.LoadError, match="loop back to offset 8"):
        voxray.load(second)
