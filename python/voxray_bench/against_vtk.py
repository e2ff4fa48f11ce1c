"""The VTK side of ``voxray bench --against vtk``: the same scene through VTK's CPU ray caster
(``vtkFixedPointVolumeRayCastMapper``, all threads) and its GPU ray caster
(``vtkGPUVolumeRayCastMapper``) on Mesa's software OpenGL, offscreen through OSMesa.

Matched to voxray: the camera (position, focal point, up, view angle), the image size, the
sample distance in mm with ``AutoAdjustSampleDistances`` off, trilinear interpolation, the
opacity unit distance, Blinn–Phong coefficients with a headlight, and the transfer function.
VTK takes one colour and one opacity curve, so voxray's combined functions (bone + skin, added
in extinction) are handed over as their combined curve, sampled at 2048 values.
"""

from __future__ import annotations

import os
import time

import numpy as np

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")

import vtk  # noqa: E402  (benchmark-only dependency; after the window choice)
from vtk.util import numpy_support  # noqa: E402

from .scenes import CASES, PHONG  # noqa: E402

_VTK_TYPES = {
    "uint8": vtk.VTK_UNSIGNED_CHAR,
    "int16": vtk.VTK_SHORT,
    "uint16": vtk.VTK_UNSIGNED_SHORT,
    "float32": vtk.VTK_FLOAT,
}


def supports(mapper: str, case: str) -> bool:
    # the fixed-point mapper has no iso-surface blend mode
    return not (mapper == "fixed" and case == "iso")


def _image(volume):
    img = vtk.vtkImageData()
    nx, ny, nz = volume.dims
    img.SetDimensions(nx, ny, nz)
    img.SetSpacing(*volume.spacing)
    img.SetOrigin(*volume.origin)
    if not np.allclose(volume.direction, np.eye(3)):
        img.SetDirectionMatrix(*np.asarray(volume.direction).ravel())
    arr = np.ascontiguousarray(volume.array)
    scal = numpy_support.numpy_to_vtk(
        arr.ravel(), deep=False, array_type=_VTK_TYPES[str(arr.dtype)]
    )
    img.GetPointData().SetScalars(scal)
    img._keep = arr  # the VTK array borrows numpy's memory
    return img


def _combined_curves(tfs, lo, hi, unit):
    """(values, rgb, alpha) of several transfer functions added in extinction."""
    v = np.linspace(lo, hi, 2048)
    kappa = np.zeros_like(v)
    src = np.zeros((len(v), 3))
    for t in tfs:
        rgb, a = t(v)
        k = -np.log1p(-np.minimum(a, 1 - 1e-7)) / unit
        kappa += k
        src += rgb * k[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        rgb = np.where(kappa[:, None] > 0, src / kappa[:, None], 0.0)
    return v, rgb, 1 - np.exp(-kappa * unit)


_cache: dict = {}


def _pipeline(scene, mapper_kind):
    key = (scene["name"], mapper_kind)
    if key in _cache:
        return _cache[key]
    rw = vtk.vtkRenderWindow()
    rw.SetOffScreenRendering(1)
    ren = vtk.vtkRenderer()
    ren.SetBackground(0, 0, 0)
    rw.AddRenderer(ren)
    img = _image(scene["volume"])
    if mapper_kind == "fixed":
        m = vtk.vtkFixedPointVolumeRayCastMapper()
        m.SetNumberOfThreads(os.cpu_count() or 1)
        m.SetImageSampleDistance(1.0)
        m.SetMinimumImageSampleDistance(1.0)
        m.SetMaximumImageSampleDistance(1.0)
        m.SetLockSampleDistanceToInputSpacing(0)
    else:
        m = vtk.vtkGPUVolumeRayCastMapper()
        m.SetLockSampleDistanceToInputSpacing(0)
    m.SetAutoAdjustSampleDistances(0)
    m.SetInputData(img)
    prop = vtk.vtkVolumeProperty()
    prop.SetInterpolationTypeToLinear()
    actor = vtk.vtkVolume()
    actor.SetMapper(m)
    actor.SetProperty(prop)
    ren.AddVolume(actor)
    _cache[key] = (rw, ren, m, prop)
    return _cache[key]


class Pipeline:
    """One VTK mapper set up for a scene and case, warmed up: ``frame()`` renders once and
    returns the seconds it took, ``image()`` reads the last frame back as uint8 (h, w, 3).
    ``voxray bench`` interleaves its frames with voxray's, so that both see the same clock."""

    def __init__(self, scene, case, camera, size, step, mapper_kind):
        rw, ren, m, prop = _pipeline(scene, mapper_kind)
        self._rw, self._cam = rw, ren.GetActiveCamera()
        vol = scene["volume"]
        lo, hi = vol.range
        kw = CASES[case]
        m.SetSampleDistance(step)
        if hasattr(m, "SetInteractiveSampleDistance"):
            m.SetInteractiveSampleDistance(step)
        prop.SetScalarOpacityUnitDistance(min(vol.spacing))
        color = vtk.vtkColorTransferFunction()
        opacity = vtk.vtkPiecewiseFunction()
        if kw["mode"] == "dvr":
            m.SetBlendModeToComposite()
            tfs = [t.for_volume(vol) for t in scene["tf"]]
            v, rgb, a = _combined_curves(tfs, lo, hi, min(vol.spacing))
            for x, c, al in zip(v, rgb, a, strict=True):
                color.AddRGBPoint(x, *c)
                opacity.AddPoint(x, al)
        elif kw["mode"] == "mip":
            m.SetBlendModeToMaximumIntensity()
            color.AddRGBPoint(lo, 0, 0, 0)
            color.AddRGBPoint(hi, 1, 1, 1)
            opacity.AddPoint(lo, 1.0)
            opacity.AddPoint(hi, 1.0)
        else:  # iso
            m.SetBlendModeToIsoSurface()
            prop.GetIsoSurfaceValues().SetValue(0, scene["iso"])
            color.AddRGBPoint(lo, 1, 1, 1)
            color.AddRGBPoint(hi, 1, 1, 1)
            opacity.AddPoint(lo, 1.0)
            opacity.AddPoint(hi, 1.0)
        prop.SetColor(color)
        prop.SetScalarOpacity(opacity)
        if kw.get("shading"):
            prop.ShadeOn()
            if kw["shading"] == "phong":
                prop.SetAmbient(PHONG["ambient"])
                prop.SetDiffuse(PHONG["diffuse"])
                prop.SetSpecular(PHONG["specular"])
                prop.SetSpecularPower(PHONG["shininess"])
            else:
                prop.SetAmbient(0.0)
                prop.SetDiffuse(1.0)
                prop.SetSpecular(0.0)
        else:
            prop.ShadeOff()
        rw.SetSize(size, size)
        cam = self._cam
        cam.SetPosition(*camera.position)
        cam.SetFocalPoint(*camera.focal_point)
        cam.SetViewUp(*camera.view_up)
        if camera.perspective:
            cam.ParallelProjectionOff()
            cam.SetViewAngle(camera.view_angle)
        else:
            cam.ParallelProjectionOn()
            cam.SetParallelScale(camera.parallel_scale)
        ren.ResetCameraClippingRange()
        rw.Render()  # warm-up: VTK builds its gradient tables, textures and shaders here

    def frame(self) -> float:
        self._cam.Modified()
        t = time.perf_counter()
        self._rw.Render()
        return time.perf_counter() - t

    def image(self) -> np.ndarray:
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(self._rw)
        grab.ReadFrontBufferOff()
        grab.Update()
        out = grab.GetOutput()
        w, h, _ = out.GetDimensions()
        a = numpy_support.vtk_to_numpy(out.GetPointData().GetScalars())
        return np.ascontiguousarray(a.reshape(h, w, -1)[::-1, :, :3])
