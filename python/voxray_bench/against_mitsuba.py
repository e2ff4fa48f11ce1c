"""Multiple scattering beside Mitsuba 3: one heterogeneous medium, camera, light and phase
function, rendered by voxray's path tracer and by Mitsuba's ``volpath`` integrator.

The medium is the CT phantom through a transfer function whose extinction is affine in the
value (κ = c·(v − v_air)) and whose albedo is too, so that interpolating the voxels and then
classifying (voxray) equals interpolating the classified grid (Mitsuba's ``gridvolume``):
the two renderers integrate the same field. Mitsuba's grid puts voxel centres at
``(i + ½)/n`` of its box, so its box is the voxel box grown by half a voxel; the medium's
boundary (a cube, null BSDF) is voxray's box, the voxel centres' hull.

``voxray bench --against mitsuba`` times both to the same error against a converged
reference; the test suite compares their means region by region (``tests/test_mitsuba.py``).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

import voxray

#: Debian's libLLVM, which Mitsuba's LLVM variants load (``apt-get install libllvm19``)
LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"


def mitsuba():
    """Mitsuba 3 with its LLVM variant where libLLVM is found, else its scalar one: ``(mi,
    variant)``. Raises ImportError where Mitsuba is not installed."""
    if "DRJIT_LIBLLVM_PATH" not in os.environ and Path(LIBLLVM).exists():
        os.environ["DRJIT_LIBLLVM_PATH"] = LIBLLVM  # (read when drjit is first imported)
    import mitsuba as mi

    for variant in ("llvm_ad_rgb", "scalar_rgb"):
        if variant in mi.variants():
            try:
                mi.set_variant(variant)
                return mi, variant
            except Exception:  # noqa: BLE001  (no libLLVM: the next variant)
                continue
    raise ImportError("mitsuba has neither its llvm_ad_rgb nor its scalar_rgb variant")


def scene(size: int = 128, image: int = 32, kappa_tissue: float = 0.04, phase: float = 0.3):
    """The shared scene: the phantom, a transfer function of affine extinction and albedo, an
    orthographic camera from the front, a directional light and a uniform environment."""
    vol = voxray.datasets.phantom("ct", size)
    lo, hi = -1024.0, 3071.0  # (the CT window: every voxel lies inside it)
    air = float(vol.range[0])
    c = kappa_tissue / (40.0 - air)  # κ per mm per HU above air
    unit = min(vol.spacing)
    # κ = −ln(1 − α)/Δs₀ affine in v: α = 1 − exp(−κ Δs₀) at many points (the chords' error is
    # below 1e-7 of κ here)
    vs = np.linspace(air, hi, 257)
    opacity = [(lo, 0.0), *((float(v), float(1 - math.exp(-c * (v - air) * unit))) for v in vs)]
    a0, a1 = np.array([0.95, 0.85, 0.55]), np.array([0.55, 0.8, 0.95])

    def albedo(v):
        u = (np.asarray(v, dtype=np.float64) - lo) / (hi - lo)
        return a0 + (a1 - a0) * u[..., None]

    color = [(lo, *a0), (hi, *a1)]
    tf = voxray.TransferFunction(color, opacity, name="affine medium")
    n = np.array(vol.array.shape[::-1], dtype=float)  # (x, y, z)
    centre = np.asarray(vol.origin) + 0.5 * (n - 1) * np.asarray(vol.spacing)
    cam = voxray.Camera.look_at(
        centre + np.array([0.0, -400.0, 0.0]),
        centre,
        up=(0, 0, 1),
        projection="orthographic",
        parallel_scale=0.55 * (n[2] - 1),
    )
    toward = np.array([0.45, -0.55, 0.7])
    toward /= np.linalg.norm(toward)
    lights = [
        voxray.DirectionalLight(tuple(toward), intensity=3.0),
        voxray.EnvironmentLight(0.25),
    ]
    return {
        "volume": vol,
        "tf": tf,
        "camera": cam,
        "lights": lights,
        "toward": toward,
        "irradiance": 3.0,
        "environment": 0.25,
        "phase": phase,
        "size": image,
        "kappa": lambda v: c * (np.asarray(v, dtype=np.float64) - air),
        "albedo": albedo,
    }


def render_voxray(sc, spp: int, seed: int = 0):
    """voxray's image, linear RGB ``(h, w, 3)``."""
    s = sc["size"]
    img = voxray.render(
        sc["volume"],
        camera=sc["camera"],
        tf=sc["tf"],
        optical_model="multiple-scattering",
        lights=sc["lights"],
        phase=sc["phase"],
        samples_per_pixel=spp,
        max_bounces=4096,
        seed=seed,
        size=(s, s),
        progress=False,
    )
    return np.asarray(img[..., :3], dtype=np.float64)


def mitsuba_scene(mi, sc):
    """The same scene as Mitsuba 3 loads it (``mi.load_dict``)."""
    vol = sc["volume"]
    s = sc["size"]
    v = np.asarray(vol.array, dtype=np.float64)
    sigma = sc["kappa"](v).astype(np.float32)[..., None]
    albedo = sc["albedo"](v).astype(np.float32)
    sp = np.asarray(vol.spacing, dtype=float)
    n = np.array(v.shape[::-1], dtype=float)
    o = np.asarray(vol.origin, dtype=float)
    # the grid's box: voxel centres at (i + ½)/n
    grid_to_world = (
        mi.ScalarTransform4f().translate((o - 0.5 * sp).tolist()).scale((n * sp).tolist())
    )
    half = 0.5 * (n - 1) * sp
    cube_to_world = mi.ScalarTransform4f().translate((o + half).tolist()).scale(half.tolist())
    medium = {
        "type": "heterogeneous",
        "sigma_t": {
            "type": "gridvolume",
            "grid": mi.VolumeGrid(sigma),
            "to_world": grid_to_world,
            "filter_type": "trilinear",
        },
        "albedo": {
            "type": "gridvolume",
            "grid": mi.VolumeGrid(albedo),
            "to_world": grid_to_world,
            "filter_type": "trilinear",
            "raw": True,
        },
        "scale": 1.0,
        "phase": {"type": "hg", "g": sc["phase"]},
    }
    cam = sc["camera"]
    ps = cam.parallel_scale
    d = {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": -1},
        "sensor": {
            "type": "orthographic",
            "to_world": mi.ScalarTransform4f()
            .look_at(origin=list(cam.position), target=list(cam.focal_point), up=list(cam.view_up))
            .scale([ps, ps, 1.0]),
            "film": {
                "type": "hdrfilm",
                "width": s,
                "height": s,
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
            "sampler": {"type": "independent"},
        },
        "medium_box": {
            "type": "cube",
            "to_world": cube_to_world,
            "bsdf": {"type": "null"},
            "interior": medium,
        },
        "sun": {
            "type": "directional",
            "direction": (-sc["toward"]).tolist(),
            "irradiance": {"type": "rgb", "value": [sc["irradiance"]] * 3},
        },
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [sc["environment"]] * 3}},
    }
    return mi.load_dict(d)


def render_mitsuba(mi, scene_obj, spp: int, seed: int = 0):
    """Mitsuba's image, linear RGB ``(h, w, 3)``."""
    return np.asarray(mi.render(scene_obj, spp=spp, seed=seed), dtype=np.float64)[..., :3]


def rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def run_mitsuba(size: int, repeat: int, phantom_size: int = 128) -> list[dict]:
    """Time to the error of Mitsuba's LLVM variant at 64 spp, against a converged reference (the
    mean of both renderers at 512 spp each), on this machine's threads, in one run."""
    mi, variant = mitsuba()
    sc = scene(phantom_size, image=size)
    ms = mitsuba_scene(mi, sc)
    render_mitsuba(mi, ms, 1)  # (the JIT's compilation, outside the timings)
    render_voxray(sc, 1)
    print(f"\nmultiple scattering, phantom {phantom_size}³, {size}², Mitsuba 3 {variant}:")
    ref_spp = 512
    ref_v = render_voxray(sc, ref_spp, seed=99)
    ref_m = render_mitsuba(mi, ms, ref_spp, seed=99)
    ref = 0.5 * (ref_v + ref_m)

    def timed(f, seeds):
        out = []
        for r in seeds:
            t0 = time.perf_counter()
            img = f(r)
            out.append((time.perf_counter() - t0, rmse(img, ref)))
        t, e = zip(*out, strict=True)
        return float(np.median(t)), float(np.median(e))

    t_m, target = timed(lambda r: render_mitsuba(mi, ms, 64, seed=r), range(repeat))
    # voxray: the fewest paths (a power of two) whose median error reaches Mitsuba's
    spp = 1
    while spp < 4096:
        e = np.median([rmse(render_voxray(sc, spp, seed=r + 1), ref) for r in range(3)])
        if e <= target:
            break
        spp *= 2
    t_v, e_v = timed(lambda r: render_voxray(sc, spp, seed=r + 1), range(repeat))
    t_v64, e_v64 = (
        (t_v, e_v)
        if spp == 64
        else timed(lambda r: render_voxray(sc, 64, seed=r + 1), range(repeat))
    )
    row = {
        "scene": f"phantom {phantom_size}³",
        "case": "multiple scattering",
        "size": size,
        "mitsuba_variant": variant,
        "mitsuba_spp": 64,
        "mitsuba_s": t_m,
        "mitsuba_rmse": target,
        "voxray_spp": spp,
        "voxray_s": t_v,
        "voxray_rmse": e_v,
        "voxray_64spp_s": t_v64,
        "voxray_64spp_rmse": e_v64,
        "speedup": t_m / t_v,
        "reference_spp": ref_spp,
        "reference_rmse_between": rmse(ref_v, ref_m),
    }
    print(
        f"  Mitsuba 64 spp {t_m * 1e3:.0f} ms, RMSE {target:.4f} | voxray {spp} spp "
        f"{t_v * 1e3:.0f} ms, RMSE {e_v:.4f} → ×{row['speedup']:.1f} to the same error "
        f"(voxray 64 spp {t_v64 * 1e3:.0f} ms, RMSE {e_v64:.4f}); the two references differ by "
        f"RMSE {row['reference_rmse_between']:.4f}"
    )
    return [row]
