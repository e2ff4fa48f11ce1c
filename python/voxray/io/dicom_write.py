"""Writes a volume as a DICOM series (one CT or MR image per slice), for round trips and for
handing voxray's output to PACS-like tools. The geometry goes into ImagePositionPatient,
ImageOrientationPatient and PixelSpacing; values are stored as integers with a rescale."""

from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np


def save_dicom_series(
    volume, folder, *, modality: str = "CT", series_description: str = "voxray"
) -> Path:
    import pydicom
    from pydicom.dataset import FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
    from pydicom.valuerep import DSfloat

    def _ds(x):  # DS values hold at most 16 characters
        return DSfloat(float(x), auto_format=True)

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    d = volume.direction
    if np.linalg.det(d) < 0:
        raise ValueError(
            "DICOM slices stack along row × column: a left-handed direction matrix "
            "cannot be written as a series"
        )
    a = volume.array
    if a.dtype.kind == "f" or a.dtype.itemsize > 2:
        raise ValueError(f"write {a.dtype} volumes as DICOM after converting to 16-bit integers")
    signed = a.dtype.kind == "i"
    sop_class = "1.2.840.10008.5.1.4.1.1.2" if modality == "CT" else "1.2.840.10008.5.1.4.1.1.4"
    study, series, frame = generate_uid(), generate_uid(), generate_uid()
    now = datetime.datetime.now()
    sx, sy, sz = volume.spacing
    for k in range(a.shape[0]):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = sop_class
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = FileDataset(
            str(out / f"slice_{k + 1:04d}.dcm"), {}, file_meta=meta, preamble=b"\0" * 128
        )
        ds.SOPClassUID = sop_class
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.StudyInstanceUID, ds.SeriesInstanceUID, ds.FrameOfReferenceUID = study, series, frame
        ds.Modality = modality
        ds.SeriesDescription = series_description
        ds.PatientName, ds.PatientID = "voxray^phantom", "voxray"
        ds.StudyDate = ds.SeriesDate = now.strftime("%Y%m%d")
        ds.InstanceNumber = k + 1
        pos = volume.index_to_world([0.0, 0.0, float(k)])
        ds.ImagePositionPatient = [_ds(x) for x in pos]
        ds.ImageOrientationPatient = [_ds(x) for x in (*d[:, 0], *d[:, 1])]
        ds.PixelSpacing = [_ds(sy), _ds(sx)]
        ds.SliceThickness = _ds(sz)
        ds.Rows, ds.Columns = a.shape[1], a.shape[2]
        ds.SamplesPerPixel = 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        ds.BitsAllocated = ds.BitsStored = 8 * max(2, a.dtype.itemsize)
        ds.HighBit = ds.BitsStored - 1
        ds.PixelRepresentation = 1 if signed else 0
        ds.RescaleSlope, ds.RescaleIntercept = 1, 0
        if modality == "CT":
            ds.RescaleType = "HU" if volume.unit == "HU" else "US"
        sl = a[k].astype(np.int16 if signed else np.uint16) if a.dtype.itemsize == 1 else a[k]
        ds.PixelData = np.ascontiguousarray(sl).astype(sl.dtype.newbyteorder("<")).tobytes()
        pydicom.dcmwrite(ds.filename, ds, enforce_file_format=True)
    return out
