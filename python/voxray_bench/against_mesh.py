"""``voxray bench --mesh``: marching cubes on the ankle CT and a 256³ phantom, voxray against
scikit-image's Lewiner MC33 and VTK's ``vtkFlyingEdges3D``, timed in the same run (median after
a warm-up), reported as triangles per second and ratios."""

from __future__ import annotations

import statistics
import time

import numpy as np

from voxray import datasets, marching_cubes

from .scenes import scenes


def _median(fn, repeat):
    out = fn()
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def _inputs(scene, data):
    out = [("phantom-ct-256", datasets.phantom("ct", 256), -400.5)]
    for s in scenes("ankle" if scene in ("all", "ankle") else "none", data):
        out.append((s["name"], s["volume"], s["iso"] - 0.5))  # non-integer: no vertex on a voxel
    return out


def run_mesh(scene, data, repeat, against) -> list[dict]:
    rows = []
    repeat = max(1, min(repeat, 3))
    print("\nmarching cubes (open surfaces, as the others make them)")
    for name, vol, iso in _inputs(scene, data):
        arr = np.ascontiguousarray(vol.array)
        t, m = _median(lambda v=vol, i=iso: marching_cubes(v, i, closed=False), repeat)
        row = dict(input=name, iso=iso, voxray_s=t, voxray_triangles=len(m.faces))
        line = f"  {name:15s} voxray {t * 1e3:7.0f} ms {len(m.faces) / t / 1e6:6.2f} M tri/s"
        try:
            from skimage import measure

            ts, (_, f, _, _) = _median(lambda a=arr, i=iso: measure.marching_cubes(a, i), repeat)
            row.update(skimage_s=ts, skimage_triangles=len(f), speedup_vs_skimage=ts / t)
            line += f" | scikit-image {ts * 1e3:7.0f} ms {len(f) / ts / 1e6:6.2f} M tri/s ×{ts / t:4.1f}"
        except ImportError:
            line += " | scikit-image not installed"
        try:
            import vtk
            from vtk.util import numpy_support

            img = vtk.vtkImageData()
            img.SetDimensions(*vol.dims)
            img.SetSpacing(*vol.spacing)
            img.SetOrigin(*vol.origin)
            img.GetPointData().SetScalars(numpy_support.numpy_to_vtk(arr.ravel(), deep=True))
            fe = vtk.vtkFlyingEdges3D()
            fe.SetInputData(img)
            fe.SetValue(0, iso)
            fe.ComputeNormalsOn()

            def flying(fe=fe):
                fe.Modified()
                fe.Update()
                return fe.GetOutput().GetNumberOfPolys()

            tv, nv = _median(flying, repeat)
            row.update(vtk_s=tv, vtk_triangles=nv, speedup_vs_vtk=tv / t)
            line += f" | vtkFlyingEdges3D {tv * 1e3:7.0f} ms {nv / tv / 1e6:6.2f} M tri/s ×{tv / t:4.1f}"
        except ImportError:
            line += " | VTK not installed"
        print(line, flush=True)
        rows.append(row)
    return rows
