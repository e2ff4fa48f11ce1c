"""``voxray bench``: standard scenes, timed as medians after a warm-up, optionally side by side
with VTK (``--against vtk``) and with marching cubes from scikit-image and VTK (``--mesh``).

Everything compared is measured in the same run, on the same machine, at the same image size,
camera, transfer function and sample distance, the renderers' frames interleaved round by round
(`_interleaved`) so that a wandering clock moves them alike; results are printed as ratios, with
the core's clock before and after each case. Image quality is
reported as PSNR (dB, 8-bit linear RGB) between the renderers and against a reference that
voxray renders with a 4× finer step. VTK and scikit-image are benchmark-only dependencies
(``make bench`` installs them); nothing here is imported by the rest of voxray.
"""

from __future__ import annotations

import importlib
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from voxray import Camera, Volume, get_num_threads, render, render_progressive

from .scenes import CASES, scenes


def _interleaved(vox, rivals: dict, repeat: int):
    """Times `repeat` rounds, each one frame of voxray (`vox`) and then one of each rival (a
    ``bench_vtk.Pipeline``), after a warm-up of each that builds what later frames reuse:
    every renderer's frames spread over the same minutes, so a clock that wanders (a
    virtual machine's does) moves them all alike. Each timed frame directly follows an
    untimed one of the same renderer where a frame takes under a second, so that its caches
    are as warm as in a viewer's run of frames (after a frame of VTK's, voxray's next
    phantom frame took 1.2× the time) — in practice all but VTK's GPU mapper on llvmpipe.
    Returns the seconds per renderer, voxray's last image and the core's clock in GHz
    before and after (``_core.clock_ghz``)."""
    img = vox()  # (the first frame builds the volume's structures)

    def vox_frame() -> float:
        nonlocal img
        t = time.perf_counter()
        img = vox()
        return time.perf_counter() - t

    renderers = {"voxray": vox_frame, **{m: pipe.frame for m, pipe in rivals.items()}}
    last = {m: f() for m, f in renderers.items()}
    times = {m: [] for m in renderers}
    clock0 = _probes().clock_ghz(0.02)
    for _ in range(repeat):
        for m, f in renderers.items():
            if last[m] < 1.0:
                f()  # (untimed: warms the caches the other renderers' frames took)
            last[m] = f()
            times[m].append(last[m])
    return times, img, (clock0, _probes().clock_ghz(0.02))


def _progressive(scene, size, step, camera, repeat: int) -> dict:
    """Median ms until each level of ``render_progressive`` (levels 4, 2, 1) arrives, counted
    from when the one before it did, over `repeat` coarse-to-fine frames after a warm-up:
    what a viewer waits for its first picture and each refinement."""
    kw = dict(tf=scene["tf"], camera=camera, size=(size, size), step=step, progress=False)
    levels = {}
    for i in range(repeat + 1):
        t = time.perf_counter()
        for level, _ in render_progressive(scene["volume"], levels=(4, 2, 1), **kw):
            now = time.perf_counter()
            if i > 0:  # (the first frame builds what the others reuse)
                levels.setdefault(str(level), []).append(1000 * (now - t))
            t = now
    return {k: statistics.median(v) for k, v in levels.items()}


def case_kwargs(scene, case, size, step, camera, **extra) -> dict:
    """What ``render`` is given for `case` of `scene` (besides the volume)."""
    kw = dict(CASES[case], camera=camera, size=(size, size), progress=False, **extra)
    if kw["mode"] == "iso":
        kw["iso"] = scene["iso"]
    if kw["mode"] == "dvr":
        kw["tf"] = scene["tf"]
    if kw["mode"] != "iso":  # (iso-surfaces are found exactly: no step)
        kw["step"] = step
    return kw


def _voxray(scene, case, size, step, camera, **extra):
    kw = case_kwargs(scene, case, size, step, camera, **extra)
    return lambda: render(scene["volume"], **kw)


def reference_scene(scene: dict) -> dict:
    """The scene on a volume of its own (the same voxels, geometry and unit, so a CT preset
    means the same HU), whose kept structures are not the timed frames'. A reference is
    ``case_kwargs`` of this scene at a quarter of the step: the timed frame but for the step."""
    v = scene["volume"]
    return dict(scene, volume=Volume(v.array, v.spacing, v.origin, v.direction, unit=v.unit))


class _Frames:
    """A render timed as a rival of ``_interleaved``'s: ``frame()`` renders and returns its
    seconds, ``image`` is the last one's."""

    def __init__(self, fn):
        self.fn, self.image = fn, None

    def frame(self) -> float:
        t = time.perf_counter()
        self.image = self.fn()
        return time.perf_counter() - t


def floor_ns(volume: Volume, min_seconds: float = 0.25) -> tuple[float, dict]:
    """The sampling floor: ns per trilinear sample of the faster of the probe's two layouts
    (eight along a ray, and packets of eight rays), measured now, and each layout's."""
    probes = _probes()
    each = {x: 1e9 / probes.raw_sampling_rate(volume, min_seconds, x) for x in ("ray", "packet")}
    return min(each.values()), each


def _preintegrated(scene, case, size, step, cam, target: float, ref, repeat: int) -> dict:
    """The longest step (of 1, 1.25, … 3× the scene's) at which pre-integrated classification
    still reaches `target` dB against `ref`, its samples and its time (median of `repeat`)."""
    best = None
    for f in (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0):
        kw = case_kwargs(scene, case, size, step * f, cam, classification="pre-integrated")
        img, stats = render(scene["volume"], return_stats=True, **kw)
        db = psnr(to_u8(img), ref)
        if db < target:
            break
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            render(scene["volume"], **kw)
            times.append(time.perf_counter() - t)
        best = dict(
            step_factor=f, psnr=db, samples=stats["samples"], ms=1000 * statistics.median(times)
        )
    return best or dict(step_factor=None, psnr=db)


def to_u8(rgba) -> np.ndarray:
    """Linear RGB over black as 8-bit, the way an OpenGL framebuffer holds it."""
    return np.clip(np.round(np.asarray(rgba)[..., :3] * 255), 0, 255).astype(np.uint8)


def psnr(a, b) -> float:
    d = np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2)
    return float("inf") if d == 0 else float(10 * np.log10(255.0**2 / d))


def ray_samples(volume: Volume, camera: Camera, size: int, step: float) -> float:
    """Samples per frame without any skipping: the rays' path length in the box / step."""
    o, d = camera.rays((size, size))
    o = o.reshape(-1, 3) - np.asarray(volume.origin)
    d = d.reshape(-1, 3)
    rot = np.asarray(volume.direction)
    o, d = o @ rot, d @ rot  # into the volume's local frame
    hi = (np.asarray(volume.dims) - 1) * np.asarray(volume.spacing)
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (0 - o) / d, (hi - o) / d
    t0 = np.nanmax(np.minimum(a, b), axis=1).clip(0)
    t1 = np.nanmin(np.maximum(a, b), axis=1)
    return float(np.clip(t1 - t0, 0, None).sum() / step)


def _probes():
    """The engine's benchmark probes: in ``_core.bench`` where the extension was built with the
    ``bench`` feature (``make build`` does), not in a plain wheel."""
    probes = getattr(importlib.import_module("voxray._core"), "bench", None)
    if probes is None:
        raise ImportError(
            "this voxray extension was built without the benchmark probes (`make build` builds them)"
        )
    return probes


def run(
    *,
    scene: str = "all",
    data: str | None = None,
    cases=("dvr", "dvr-shaded", "mip", "iso"),
    against=(),
    mesh: bool = False,
    viewer: bool = False,
    light: bool = False,
    size: int = 512,
    phantom_size: int = 256,
    repeat: int = 5,
    json_path: str | None = None,
    images: str | None = None,
) -> dict:
    """Times the standard scenes (see the module's docstring) and returns the results; `against`
    names the rivals (``"vtk"``, ``"mitsuba"``: multiple scattering beside Mitsuba 3), `light`
    adds single scattering's light volume beside the shaded DVR, `images` a folder for
    side-by-side pictures."""
    cases = [c for c in cases if c]
    unknown = set(cases) - set(CASES)
    if unknown:
        raise ValueError(f"unknown bench cases {sorted(unknown)}; choose from {', '.join(CASES)}")
    against = set(against)
    results = {"machine": machine(), "size": size, "repeat": repeat, "rows": [], "memory": []}
    images_dir = Path(images) if images else None
    if images_dir is not None:
        images_dir.mkdir(parents=True, exist_ok=True)
    vtk = None
    if "vtk" in against:
        from . import against_vtk as vtk
    which = scene  # (the loop below names each scene dict `scene`)
    for scene in scenes(which, data, phantom_size):
        vol = scene["volume"]
        cam = Camera.orbit(vol, azimuth=20, elevation=-60, zoom=scene["zoom"])
        step = scene["step"]
        nsamp = ray_samples(vol, cam, size, step)
        ref_scene = reference_scene(scene)
        # (the along-a-ray probe is the raw rate; the faster layout, the floor)
        floor0, layouts0 = floor_ns(vol, 0.5)
        raw = 1e9 / layouts0["ray"]
        results.setdefault("raw_trilinear_samples_per_s", {})[scene["name"]] = raw
        print(f"\n{scene['name']}: {vol.dims} {vol.dtype}, {size}², step {step} mm")
        print(
            f"  raw trilinear sampling ({_probes().sampling_kernel()}, no classification): "
            f"{raw / 1e9:.2f} G samples/s = {1e9 / raw:.2f} ns/sample"
        )
        for case in cases:
            vox = _voxray(scene, case, size, step, cam)
            rivals = {}
            if vtk is not None:
                rivals = {
                    m: vtk.Pipeline(scene, case, cam, size, step, m)
                    for m in ("fixed", "gpu")
                    if vtk.supports(mapper=m, case=case)
                }
            # (adaptive refinement, timed round by round beside the full frame)
            adaptive = _Frames(_voxray(scene, case, size, step, cam, refinement="adaptive"))
            times, img, clock = _interleaved(vox, {**rivals, "adaptive": adaptive}, repeat)
            # (the raw rate again, right after the frames: at the clock they ran at; and the
            # floor, the faster of the probe's layouts)
            floor, layouts = floor_ns(vol)
            raw_now = 1e9 / layouts["ray"]
            # (a probe only reads slower for what else the machine did: the scene's best)
            floor = min(floor, floor0)
            ms = 1000 * statistics.median(times["voxray"])
            row = dict(
                scene=scene["name"], case=case, voxray_ms=ms, samples_per_s=nsamp / (ms / 1e3)
            )
            row["clock_ghz"] = clock
            row["raw_trilinear_samples_per_s"] = raw_now
            row["ray_samples_per_s_over_raw"] = row["samples_per_s"] / raw_now
            row["floor_ns_per_sample"] = floor
            row["floor_ns_by_layout"] = layouts
            # the samples actually reconstructed, counted in one more frame (a counting
            # instance of the integrators: the timed ones carry no counter)
            stats = _voxray(scene, case, size, step, cam, return_stats=True)()[1]
            taken = stats["samples"]
            # (the rays cast: those the image's footprint of the visible cells keeps)
            row["rays_cast"] = stats["rays"]
            line = (
                f"  {case:11s} voxray {ms:8.1f} ms  ({stats['rays'] / size**2:.0%} of pixels "
                f"cast; {row['samples_per_s'] / 1e9:.2f} G ray "
                f"samples/s, {row['ray_samples_per_s_over_raw']:.2f}× raw"
            )
            if taken is not None:
                row["samples_taken"] = taken
                row["taken_samples_per_s"] = taken / (ms / 1e3)
                row["taken_samples_per_s_over_raw"] = row["taken_samples_per_s"] / raw_now
                # how far the frame is from its samples at the floor: 1 would be nothing but
                # sampling at the best layout's rate
                row["frame_over_floor"] = ms * 1e6 / (taken * floor)
                line += (
                    f"; {taken / 1e6:.2f} M taken, {row['taken_samples_per_s'] / 1e9:.2f} G/s, "
                    f"{row['taken_samples_per_s_over_raw']:.2f}× raw"
                )
            line += f"; raw {1e9 / raw_now:.2f} ns/sample; clock {clock[0]:.2f}→{clock[1]:.2f} GHz)"
            # (on a volume of its own: the scene's keeps only what its timed frames use,
            # which its memory line reports)
            ref = to_u8(_voxray(ref_scene, case, size, step / 4, cam)())
            mine = to_u8(img)
            row["psnr_voxray_vs_ref"] = psnr(mine, ref)
            images = {"voxray": mine, "ref": ref}
            if vtk is not None:
                for mapper, pipe in rivals.items():
                    vimg = pipe.image()
                    vms = 1000 * statistics.median(times[mapper])
                    images[mapper] = vimg
                    row[f"vtk_{mapper}_ms"] = vms
                    # (the median of each round's ratio: both frames a moment apart, on
                    # the same clock)
                    row[f"speedup_vs_vtk_{mapper}"] = statistics.median(
                        v / x for v, x in zip(times[mapper], times["voxray"], strict=True)
                    )
                    row[f"psnr_vtk_{mapper}_vs_ref"] = psnr(vimg, ref)
                    row[f"psnr_voxray_vs_vtk_{mapper}"] = psnr(mine, vimg)
                    line += f" | VTK {mapper} {vms:7.1f} ms ×{row[f'speedup_vs_vtk_{mapper}']:5.1f}"
                line += f" | PSNR vs 4×-finer ref: voxray {row['psnr_voxray_vs_ref']:.1f}"
                for mapper in ("fixed", "gpu"):
                    if f"psnr_vtk_{mapper}_vs_ref" in row:
                        line += f", VTK {mapper} {row[f'psnr_vtk_{mapper}_vs_ref']:.1f}"
                line += " dB"
            print(line, flush=True)
            extra = []
            if taken is not None:
                extra.append(
                    f"floor {floor:.2f} ns/sample (the scene's fastest probe; now: along a ray "
                    f"{layouts['ray']:.2f}, packets {layouts['packet']:.2f}): frame = "
                    f"{row['frame_over_floor']:.2f} × (samples taken × floor)"
                )
            row["adaptive_ms"] = 1000 * statistics.median(times["adaptive"])
            row["speedup_adaptive"] = statistics.median(
                a / x for a, x in zip(times["voxray"], times["adaptive"], strict=True)
            )
            row["psnr_adaptive_vs_ref"] = psnr(to_u8(adaptive.image), ref)
            extra.append(
                f"adaptive refinement {row['adaptive_ms']:.1f} ms (×{row['speedup_adaptive']:.2f}), "
                f"PSNR {row['psnr_adaptive_vs_ref']:.1f} dB (full frame "
                f"{row['psnr_voxray_vs_ref']:.1f})"
            )
            if CASES[case]["mode"] == "dvr":
                # (on the references' volume too: its tables are not the timed frames')
                pre = _preintegrated(
                    ref_scene, case, size, step, cam, row["psnr_voxray_vs_ref"], ref, repeat
                )
                row["preintegrated"] = pre
                if pre["step_factor"] is None:
                    extra.append(
                        f"pre-integrated at the same step: PSNR {pre['psnr']:.1f} dB, below "
                        "the full frame's"
                    )
                else:
                    extra.append(
                        f"pre-integrated to the same PSNR up to {pre['step_factor']:g}× the step: "
                        f"{pre['samples'] / 1e6:.2f} M samples ({taken / pre['samples']:.2f}× "
                        f"fewer), {pre['ms']:.1f} ms ({pre['ms'] / ms:.2f}× the full frame's "
                        f"time), {pre['psnr']:.1f} dB"
                    )
            print("".join(f"      {x}\n" for x in extra), end="", flush=True)
            results["rows"].append(row)
            if images_dir is not None:
                row["image"] = str(_sheet(images_dir, scene, case, step, row, images))
        if "dvr" in cases:
            # (on the references' volume: its three levels' classifications are not the
            # timed frames', whose memory is reported below)
            clock0 = _probes().clock_ghz(0.02)
            prog = _progressive(ref_scene, size, step, cam, repeat)
            clock = (clock0, _probes().clock_ghz(0.02))
            results.setdefault("progressive_ms", {})[scene["name"]] = prog
            results.setdefault("progressive_clock_ghz", {})[scene["name"]] = clock
            full = prog["1"]
            print(
                "  progressive dvr (render_progressive, each level timed as it comes): "
                + ", ".join(
                    f"1/{k} {v:.1f} ms ({v / full:.0%})" if k != "1" else f"full {v:.1f} ms"
                    for k, v in prog.items()
                )
                + f"; clock {clock[0]:.2f}→{clock[1]:.2f} GHz"
            )
        acc, grad = vol.accel_nbytes
        table = vol.table_nbytes
        nvox = int(np.prod(vol.dims))
        mem = dict(
            scene=scene["name"],
            volume_bytes_per_voxel=vol.array.itemsize,
            accel_bytes_per_voxel=acc / nvox,
            gradient_cache_bytes_per_voxel=6.0,
            total_over_raw=(vol.nbytes + acc) / vol.nbytes,
            tf_table_bytes=table,
        )
        results["memory"].append(mem)
        print(
            f"  memory: volume {mem['volume_bytes_per_voxel']} B/voxel (native), macrocell grids "
            "and leap ladders "
            f"{mem['accel_bytes_per_voxel']:.4f} B/voxel → {mem['total_over_raw']:.4f}× raw; "
            f"transfer-function table {table / 1024:.0f} KiB (fixed); "
            "optional gradient cache 6 B/voxel (not built by these scenes)"
        )
    if light:
        from .light import run_light

        results["light"] = run_light(which, data, size, repeat, phantom_size)
    if viewer:
        from .against_viewer import run_viewer

        results["viewer"] = run_viewer(which, data, size, repeat, phantom_size)
    if "mitsuba" in against:
        from .against_mitsuba import run_mitsuba

        results["mitsuba"] = run_mitsuba(min(size, 128), repeat)
    if mesh:
        from .against_mesh import run_mesh

        results["mesh"] = run_mesh(which, data, repeat, against)
    if images_dir is not None and results["rows"]:
        from .figures import times_chart

        chart = times_chart(results["rows"], images_dir / "times.png")
        results["chart"] = str(chart)
        print(f"wrote {len(results['rows'])} side-by-side images and {chart}")
    if json_path:
        Path(json_path).write_text(json.dumps(results, indent=1))
        print(f"wrote {json_path}")
    return results


def _sheet(folder: Path, scene: dict, case: str, step: float, row: dict, images: dict) -> Path:
    """One case's images side by side (voxray, VTK's mappers, the reference), captioned."""
    from .figures import contact_sheet

    def caption(ms_key: str, psnr_key: str) -> str:
        return f"{row[ms_key]:.1f} ms, PSNR {row[psnr_key]:.1f} dB vs reference"

    panels = [("voxray", caption("voxray_ms", "psnr_voxray_vs_ref"), images["voxray"])]
    for mapper, name in (("fixed", "VTK fixed-point (CPU)"), ("gpu", "VTK GPU (llvmpipe)")):
        if mapper in images:
            panels.append(
                (name, caption(f"vtk_{mapper}_ms", f"psnr_vtk_{mapper}_vs_ref"), images[mapper])
            )
    panels.append(
        (
            f"reference: voxray, step {step / 4:g} mm",
            "what the others are scored against",
            images["ref"],
        )
    )
    title = f"{scene['name']} · {case} · {row.get('rays_cast', 0):,} rays · step {step:g} mm"
    return contact_sheet(title, panels, folder / f"{scene['name']}-{case}.png")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass

    return (
        f"{cpu}, {get_num_threads()} threads, {platform.system()} {platform.release()}, "
        f"sampling by {_probes().sampling_kernel()}"
    )
