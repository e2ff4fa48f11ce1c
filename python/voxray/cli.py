"""The ``voxray`` command line: ``info``, ``render``, ``demo``."""

from __future__ import annotations

import argparse
import json
import re
import sys
import warnings
from pathlib import Path

import numpy as np

from . import datasets
from .camera import VIEWS, Camera
from .errors import VoxrayError
from .io import detect_format, human_bytes, load
from .paths import output_path
from .settings import INTERPOLATIONS, RenderSettings

_COLORS = {"black": (0, 0, 0), "white": (1, 1, 1), "grey": (0.5, 0.5, 0.5), "gray": (0.5, 0.5, 0.5)}


def _add_volume_args(p: argparse.ArgumentParser, positional=True):
    if positional:
        p.add_argument(
            "input", help="a volume file or folder, or phantom:NAME[:SIZE] for built-in data"
        )
    g = p.add_argument_group("data (hints for headerless files)")
    g.add_argument(
        "--dims", type=int, nargs=3, metavar=("NX", "NY", "NZ"), help="voxels along x, y and z"
    )
    g.add_argument(
        "--dtype",
        metavar="TYPE",
        help="the voxel type: uint8, int8, uint16, int16, uint32, int32, float32, float64",
    )
    g.add_argument(
        "--endian",
        choices=("little", "big"),
        help="byte order of multi-byte voxels (default little; guessed for raw slices)",
    )
    g.add_argument("--offset", type=int, metavar="BYTES", help="header bytes to skip (default 0)")
    g.add_argument(
        "--spacing",
        type=float,
        nargs=3,
        metavar=("SX", "SY", "SZ"),
        help="voxel spacing in mm (default 1 1 1)",
    )
    g.add_argument(
        "--allow-outside",
        action="store_true",
        help="let an NRRD or MetaImage header read a data file outside its folder",
    )
    d = p.add_argument_group("DICOM")
    d.add_argument(
        "--series",
        metavar="KEY",
        help="the series to load from a folder of several (`voxray info FOLDER` lists their keys)",
    )


def _open(args):
    src = args.input
    if src.startswith("phantom:"):
        parts = src.split(":")
        vol = datasets.phantom(
            parts[1] if len(parts) > 1 and parts[1] else "ct",
            int(parts[2]) if len(parts) > 2 else 128,
        )
        return vol, "phantom"
    hints = {
        k: getattr(args, k) for k in ("dims", "dtype", "endian", "offset", "spacing", "series")
    }
    hints = {k: v for k, v in hints.items() if v is not None}
    fmt = detect_format(src, **hints)
    if getattr(args, "allow_outside", False):
        hints["allow_outside"] = True
    return load(src, format=fmt, **hints), fmt


def _info(args) -> int:
    src = Path(args.input)
    if not args.series and src.is_dir() and not args.input.startswith("phantom:"):
        if detect_format(src) == "dicom":
            from .io import list_series

            series = list_series(src)
            if len(series) > 1:  # (a listing to pick from, not an error)
                if args.json:
                    print(json.dumps({"format": "dicom", "series": series}))
                    return 0
                print(f"{src}: {len(series)} series (pick one with --series KEY)")
                for s in series:
                    cols, rows = s["size"]
                    desc = f"  {s['description']!r}" if s["description"] else ""
                    print(
                        f"  {s['key']}  {s['orientation']:8s} {s['modality'] or '?':3s} "
                        f"{s['slices']:4d} slices of {cols}×{rows}{desc}"
                    )
                return 0
    vol, fmt = _open(args)
    d = {"format": fmt, **vol.info()}
    if args.json:
        print(json.dumps(d))
        return 0
    print(f"{args.input}")
    print(f"  format     {fmt}")
    print(f"  dims       {' × '.join(str(n) for n in vol.dims)} (x × y × z)")
    print(f"  dtype      {vol.dtype}")
    print(f"  spacing    {', '.join(f'{s:g}' for s in vol.spacing)} mm")
    print(f"  origin     {', '.join(f'{o:g}' for o in vol.origin)} mm")
    rows = vol.direction
    print(
        "  direction  "
        + "\n             ".join("[" + ", ".join(f"{x: .4f}" for x in r) + "]" for r in rows)
    )
    lo, hi = vol.range
    print(f"  range      {lo:g} … {hi:g} {vol.unit}".rstrip())
    print(f"  unit       {vol.unit or '(none)'}")
    print(
        f"  memory     {human_bytes(vol.nbytes)} ({vol.nbytes} bytes, {vol.dtype.itemsize} per voxel)"
    )
    print(f"  modality   {vol.modality or '(unknown)'}")
    if vol.description:
        print(f"  about      {vol.description}")
    return 0


def _size(text: str):
    try:
        w, h = (int(x) for x in text.lower().split("x"))
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 512x512, got {text!r}") from None


def _color(text: str):
    if text.lower() in _COLORS:
        return _COLORS[text.lower()]
    t = text.lstrip("#")
    if len(t) == 6 and all(c in "0123456789abcdefABCDEF" for c in t):
        return tuple(int(t[i : i + 2], 16) / 255 for i in (0, 2, 4))
    try:
        v = tuple(float(x) for x in text.split(","))
        if len(v) == 3:
            return v
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(
        f"colour must be a name, #rrggbb or r,g,b in [0, 1], got {text!r}"
    )


# how each render setting's flag reads its text (the rest: numbers)
_PARSE = {"size": _size, "background": _color, "iso_colors": _color, "seed": int}


def _flags(name, meta) -> tuple[str, ...]:
    """A render setting's command-line spellings: its field's `flag`, else ``--name``."""
    flags = meta["flag"] or "--" + name.replace("_", "-")
    return (flags,) if isinstance(flags, str) else tuple(flags)


def _add_render_args(p):
    """The render flags, one per field of :class:`voxray.RenderSettings` that has a text form,
    with its help, choices and default taken from there, grouped by purpose."""
    groups = {}
    cam = p.add_argument_group("camera")
    for name, default, meta in RenderSettings.options():
        if not meta["cli"]:
            continue
        g = groups.get(meta["group"]) or groups.setdefault(
            meta["group"], p.add_argument_group(meta["group"])
        )
        shown = "x".join(map(str, default)) if name == "size" else default
        kw = dict(dest=name, default=argparse.SUPPRESS, help=meta["help"])
        if default is not None and name != "background":
            kw["help"] += f" (default {shown})"
        if isinstance(default, bool):
            kw["action"] = argparse.BooleanOptionalAction
        elif meta["choices"]:
            kw["choices"] = meta["choices"] + (("mesh", "points") if name == "mode" else ())
            if name == "mode":
                kw["help"] += "; mesh and points draw marching or dividing cubes of --iso"
        else:
            kw["type"] = _PARSE.get(name, int if type(default) is int else float)
            if name in ("iso", "iso_colors"):
                kw["action"] = "append"
            if meta["metavar"]:
                kw["metavar"] = meta["metavar"]
        g.add_argument(*_flags(name, meta), **kw)
    tf = groups["appearance"].add_mutually_exclusive_group()
    tf.add_argument("--preset", help="a transfer function preset (see `voxray presets`)")
    tf.add_argument(
        "--tf", dest="tf_file", metavar="FILE.json", help="a transfer function saved as JSON"
    )
    cam.add_argument(
        "--azimuth", type=float, metavar="DEG", help="orbit about the vertical (default 0)"
    )
    cam.add_argument("--elevation", type=float, metavar="DEG", help="orbit up or down (default 0)")
    cam.add_argument(
        "--roll", type=float, metavar="DEG", help="turn about the view axis (default 0)"
    )
    cam.add_argument("--zoom", type=float, metavar="F", help="magnification (default 1)")
    cam.add_argument(
        "--projection", choices=("perspective", "orthographic"), help="default perspective"
    )
    cam.add_argument(
        "--view",
        metavar="NAME|FILE.json",
        help="a named view (anterior, posterior, left, right, superior, inferior, neutral; default "
        "anterior for a patient's data, neutral otherwise), or the settings saved in FILE.json "
        "(RenderSettings.to_json), whose entries the flags given beside it replace",
    )
    p.add_argument("--threads", type=int, help="render threads (default: all cores)")


def _render_settings(args, vol) -> RenderSettings:
    """The settings the flags (over a --view file's) describe."""
    # (--tf and --view are read below: their values are not the fields' own)
    given = {
        name: getattr(args, name)
        for name in RenderSettings.names()
        if hasattr(args, name) and name not in ("tf", "view")
    }
    named = args.view if args.view in VIEWS else None
    base, viewer = RenderSettings(), {}
    if args.view and not named:
        base, viewer = RenderSettings.read_view(args.view)
    args.view_mode = viewer.get("view_mode")
    if named:
        given["view"] = named
    tf = args.tf_file or args.preset
    if tf is not None:
        given["tf"] = tf
    orbit = [args.azimuth, args.elevation, args.roll, args.zoom, args.projection]
    if base.camera is None or any(x is not None for x in orbit) or named:
        az, el, roll, zoom, proj = (
            x if x is not None else d
            for x, d in zip(orbit, (0.0, 0.0, 0.0, 1.0, "perspective"), strict=True)
        )
        given["camera"] = Camera.orbit(vol, az, el, roll, zoom, proj, view=named or base.view)
    mesh = given.get("mode") in ("mesh", "points")
    if mesh:
        given.pop("mode")
    s = base.replace(**given)
    meta = {name: m for name, _, m in RenderSettings.options()}
    for name, modes in [] if mesh else s.unused(given):
        raise VoxrayError(
            f"{_flags(name, meta[name])[0]} does nothing with --mode {s.mode}; it applies to {', '.join(modes)}"
        )
    return s


def _output(args, path):
    """`path` checked by the one rule (its hints reach the user in flag spelling: see `main`)."""
    return output_path(path, overwrite=args.force, parents=args.parents)


def _add_output_args(p, what="-o/--out"):
    g = p.add_argument_group("output")
    g.add_argument("--force", action="store_true", help=f"replace {what} if it exists")
    g.add_argument("--parents", action="store_true", help=f"create {what}'s missing folders")


def _render(args) -> int:
    from .image import save_image
    from .render import render, set_num_threads

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise VoxrayError(f"{out}: --out must name a .png file")
    src = Path(args.input)
    if src.exists() and out.resolve() == src.resolve():
        raise VoxrayError(f"{out}: refusing to overwrite the input")
    _output(args, out)
    if args.threads is not None:
        set_num_threads(args.threads)
    vol, _ = _open(args)
    settings = _render_settings(args, vol)
    # (a view saved in the viewer's mesh mode renders as the mesh, unless --mode says else)
    mode = getattr(args, "mode", "mesh" if args.view_mode == "mesh" else settings.mode)
    size = settings.size
    if mode in ("mesh", "points"):
        from .mesh import dividing_cubes, iso_mesh_image, marching_cubes

        if not settings.iso:
            raise VoxrayError(f"--mode {mode} needs --iso V")
        iso = settings.iso if np.isscalar(settings.iso) else settings.iso[0]
        mesh = (marching_cubes if mode == "mesh" else dividing_cubes)(vol, iso)
        img = iso_mesh_image(mesh, settings.replace(mode="iso"))
        save_image(img, out, overwrite=True)
        print(f"wrote {out} ({size[0]}×{size[1]}, {mode}: {mesh})")
        return 0
    img = render(vol, settings=settings)
    save_image(img, out, overwrite=True)
    note = ""
    from .transfer import auto, default_name

    if settings.mode == "dvr" and settings.tf is None and default_name(vol) == "auto":
        # (say what the data-driven default chose, so that a user can start from it)

        o = auto(vol).opacity
        if o[0][1] > 0:  # (a dark object on a bright background)
            note = f", tf auto: a ramp from {o[0][0]:.4g} down to clear at {o[1][0]:.4g}"
        else:
            note = f", tf auto: clear up to {o[1][0]:.4g}, a ramp to {o[2][0]:.4g}"
    print(f"wrote {out} ({size[0]}×{size[1]}, {settings.mode}{note})")
    return 0


def _slice(args) -> int:
    from PIL import Image

    from .colormaps import to_display8
    from .slicing import apply_window

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise VoxrayError(f"{out}: --out must name a .png file")
    _output(args, out)
    vol, _ = _open(args)
    if args.layout == "mpr":
        from .mpr import mpr_image

        img, letters = mpr_image(vol, window=args.window, level=args.level, size=args.tile)
        Image.fromarray(img).save(out)
        print(
            f"wrote {out} (MPR layout; "
            + ", ".join(
                f"{a}: {v['left']}-{v['right']}/{v['top']}-{v['bottom']}"
                for a, v in letters.items()
            )
            + ")"
        )
        return 0
    from .slicing import colorize

    vals = _slice_values(vol, args)
    rgb = colorize(apply_window(vals, vol, args.window, args.level), args.colormap)
    Image.fromarray(to_display8(rgb)).save(out)
    print(f"wrote {out} ({vals.shape[1]}×{vals.shape[0]})")
    return 0


def _slice_values(volume, args):
    """`voxray slice`'s plane and slab from its flags."""
    from .slicing import slice

    kw = dict(thickness=args.thickness, mode=args.slab_mode, interpolation=args.interp)
    if args.plane:
        try:
            v = [float(x) for x in args.plane.split(",")]
        except ValueError:
            v = []
        if len(v) != 6:
            raise ValueError(f"--plane needs PX,PY,PZ,NX,NY,NZ (six numbers), got {args.plane!r}")
        return slice(volume, position=v[:3], normal=v[3:], **kw)
    return slice(volume, args.axis, index=args.index, position=args.position, **kw)


def _mesh(args) -> int:
    from .mesh import marching_cubes

    out = Path(args.out)
    if out.suffix.lower() not in (".stl", ".ply", ".obj"):
        raise VoxrayError(f"{out}: --out must name a .stl, .ply or .obj file")
    src = Path(args.input)
    if src.exists() and out.resolve() == src.resolve():
        raise VoxrayError(f"{out}: refusing to overwrite the input")
    _output(args, out)
    vol, _ = _open(args)
    m = marching_cubes(vol, args.iso, largest=args.largest)
    m.save(out, overwrite=True)
    print(
        f"wrote {out}: {len(m.vertices)} vertices, {len(m.faces)} triangles, "
        f"area {m.area():.1f} mm², volume {m.volume():.1f} mm³"
    )
    return 0


def _view(args) -> int:
    from .viewer import Viewer

    if args.threads is not None:
        from .render import set_num_threads

        set_num_threads(args.threads)
    vol, _ = _open(args)
    settings, viewer = None, None
    if args.view:
        # (the viewer's own entry too: its mode and slices, as Save view wrote them)
        settings, viewer = RenderSettings.read_view(args.view)
    name = Path(args.input).name if not args.input.startswith("phantom:") else args.input
    v = Viewer(
        vol, settings, host=args.host, port=args.port, name=name, viewer=viewer, source=args.view
    )
    print(f"voxray view: {v.url}", flush=True)
    if not args.no_browser and not v.open_browser():
        print("voxray view: no browser here; open the URL above in one", file=sys.stderr)
    try:
        v.serve_forever()  # (until Ctrl-C: the server closes its connections, then this)
    except KeyboardInterrupt:
        pass
    print("voxray view: stopped", file=sys.stderr)
    return 0


def _presets(args) -> int:
    from .transfer import TransferFunctionSet, presets

    for name, tf in presets.items():
        kind = f"{len(tf)} combined" if isinstance(tf, TransferFunctionSet) else tf.domain
        print(f"{name:16s} {kind}")
    print(f"{'auto':16s} from the volume's histogram (the default for data not in HU)")
    return 0


def _demo(args) -> int:
    from .demo import run_demo

    hints = {
        k: getattr(args, k) for k in ("dims", "dtype", "endian", "offset", "spacing", "series")
    }
    run_demo(
        args.out,
        data=args.data,
        size=args.size,
        overwrite=args.force,
        parents=args.parents,
        hints=hints,
    )
    return 0


def _bench(args) -> int:
    try:
        from voxray_bench import run
    except ImportError:
        raise VoxrayError(
            "voxray bench runs from a checkout of voxray (its benchmarks are not part of the "
            "installed package): run it there, after `make build`"
        ) from None
    against = [a for a in (args.against or "").split(",") if a]
    if args.json:
        _output(args, args.json)
    if args.images and Path(args.images).is_dir() and any(Path(args.images).iterdir()):
        if not args.force:
            raise VoxrayError(f"{args.images}: is not empty; pass --force to replace its figures")
    if set(against) - {"vtk", "mitsuba"}:
        raise ValueError(
            f"--against takes 'vtk', 'mitsuba' or both (comma-separated), got {args.against!r}"
        )
    try:
        run(
            scene=args.scene,
            data=args.data,
            cases=args.cases.split(","),
            against=against,
            mesh=args.mesh,
            viewer=args.viewer,
            light=args.light,
            size=args.size,
            phantom_size=args.phantom_size,
            repeat=args.repeat,
            json_path=args.json,
            images=args.images,
        )
    except FileNotFoundError as e:
        raise VoxrayError(str(e)) from None
    except ImportError as e:
        raise VoxrayError(
            f"{e}: the comparison needs the benchmark dependencies (`make bench` installs them)"
        ) from None
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="voxray", description="Volume visualization that is correct first and fast on a CPU."
    )
    from . import __version__

    ap.add_argument("--version", action="version", version=f"voxray {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print a volume's format, geometry and value range")
    _add_volume_args(p)
    p.add_argument("--json", action="store_true", help="one JSON object")
    p.set_defaults(func=_info)
    p = sub.add_parser("render", help="render a volume to a PNG")
    _add_volume_args(p)
    _add_render_args(p)
    p.add_argument("-o", "--out", required=True, metavar="FILE.png", help="the PNG to write")
    _add_output_args(p)
    p.set_defaults(func=_render)
    p = sub.add_parser("slice", help="cut a slice (or an MPR layout) to a PNG")
    _add_volume_args(p)
    g = p.add_argument_group("plane")
    g.add_argument(
        "--axis",
        choices=("axial", "coronal", "sagittal"),
        default="axial",
        help="the patient plane (default axial)",
    )
    pos = g.add_mutually_exclusive_group()
    pos.add_argument("--index", type=int, help="voxel index along the axis (default the middle)")
    pos.add_argument("--position", type=float, metavar="MM", help="world coordinate along the axis")
    pos.add_argument(
        "--plane", metavar="PX,PY,PZ,NX,NY,NZ", help="an oblique plane: a point and a normal"
    )
    g.add_argument(
        "--thickness",
        type=float,
        default=0.0,
        metavar="MM",
        help="slab thickness (default 0: a plane)",
    )
    g.add_argument(
        "--slab-mode",
        default="mip",
        choices=("mip", "minip", "average"),
        help="how a slab is reduced (default mip)",
    )
    g.add_argument(
        "--interpolation",
        "--interp",
        dest="interp",
        default="trilinear",
        choices=INTERPOLATIONS,
        help="how the field is reconstructed between voxels (default trilinear)",
    )
    a = p.add_argument_group("appearance")
    a.add_argument("--window", type=float, help="window width (default the value range)")
    a.add_argument(
        "--level", type=float, help="window centre, shown as mid-grey (default mid-range)"
    )
    a.add_argument(
        "--colormap",
        default="grey",
        metavar="NAME",
        help="grey or any matplotlib/cmap colour map: viridis, magma, bone, hot, ... (default grey)",
    )
    a.add_argument(
        "--layout",
        choices=("single", "mpr"),
        default="single",
        help="one slice, or axial, coronal, sagittal and 3D on one page (default single)",
    )
    a.add_argument("--tile", type=int, default=256, help="pixels per MPR tile (default 256)")
    p.add_argument("-o", "--out", required=True, metavar="FILE.png", help="the PNG to write")
    _add_output_args(p)
    p.set_defaults(func=_slice)
    p = sub.add_parser("mesh", help="marching cubes to an STL, PLY or OBJ mesh")
    _add_volume_args(p)
    p.add_argument("--iso", type=float, required=True, metavar="V", help="the iso-value")
    p.add_argument("--largest", action="store_true", help="keep only the largest connected piece")
    p.add_argument(
        "-o",
        "--out",
        required=True,
        metavar="FILE.stl",
        help="the mesh to write: .stl, .ply or .obj",
    )
    _add_output_args(p)
    p.set_defaults(func=_mesh)
    p = sub.add_parser("bench", help="time the standard scenes (optionally against VTK)")
    p.add_argument(
        "--scene",
        choices=("all", "phantom", "ankle"),
        default="all",
        help="which scenes (default all)",
    )
    p.add_argument(
        "--data",
        metavar="PATH",
        help="the ankle CT (default $VOXRAY_SHARED_DATA or ../shared/data/vhp-female-ankle-ct)",
    )
    p.add_argument(
        "--cases",
        default="dvr,dvr-shaded,mip,iso",
        help="comma-separated, of dvr, dvr-shaded, mip, iso (default all four; '' for none)",
    )
    p.add_argument(
        "--against",
        metavar="vtk,mitsuba",
        help="also render each scene with VTK; mitsuba: multiple scattering beside Mitsuba 3",
    )
    p.add_argument("--mesh", action="store_true", help="also marching cubes vs scikit-image/VTK")
    p.add_argument(
        "--viewer",
        action="store_true",
        help="also the viewer's server over its WebSocket, beside voxray.render "
        "(--cases '' for the viewer alone)",
    )
    p.add_argument(
        "--light",
        action="store_true",
        help="also single scattering with the light volume beside the shaded DVR (kept and rebuilt)",
    )
    p.add_argument("--size", type=int, default=512, help="image side in pixels (default 512)")
    p.add_argument(
        "--phantom-size", type=int, default=256, help="the phantom's voxels per side (default 256)"
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=5,
        help="timed rounds (median) after a warm-up: one frame of each renderer a round (default 5)",
    )
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.add_argument(
        "--images",
        metavar="DIR",
        help="write each case's images side by side (voxray, VTK, the 4×-finer reference) "
        "and a chart of the times, as PNGs",
    )
    _add_output_args(p, "--json and --images")
    p.set_defaults(func=_bench)
    p = sub.add_parser("view", help="explore a volume in the browser (the engine renders it)")
    _add_volume_args(p)
    g = p.add_argument_group("server")
    g.add_argument(
        "--host",
        default="127.0.0.1",
        help="the address to listen on (default 127.0.0.1: this machine only)",
    )
    g.add_argument("--port", type=int, default=0, help="the port (default 0: any free one)")
    g.add_argument("--no-browser", action="store_true", help="print the URL, open no browser")
    p.add_argument(
        "--view", metavar="FILE.json", help="start from a view saved by the viewer (Save view)"
    )
    p.add_argument("--threads", type=int, help="render threads (default: all cores)")
    p.set_defaults(func=_view)
    p = sub.add_parser("presets", help="list the transfer function presets")
    p.set_defaults(func=_presets)
    p = sub.add_parser("demo", help="render the course exercise (built-in phantom by default)")
    p.add_argument(
        "--data", metavar="PATH", help="a dataset to use instead of the built-in phantom"
    )
    _add_volume_args(p, positional=False)
    p.add_argument(
        "-o",
        "--out",
        default="demo-out",
        metavar="DIR",
        help="the folder to write (default demo-out)",
    )
    p.add_argument(
        "--size", type=_size, default=(512, 512), metavar="WxH", help="image size (default 512x512)"
    )
    _add_output_args(p, "the folder's files")
    p.set_defaults(func=_demo)
    return ap


# the library's keyword hints in the command line's spelling
_FLAGS = [
    (re.compile(r"\bdims=\(nx, ny, nz\)"), "--dims NX NY NZ"),
    (re.compile(r"\bdims=\.\.\."), "--dims NX NY NZ"),
    (re.compile(r"\bdtype=(TYPE|\.\.\.)"), "--dtype TYPE"),
    (re.compile(r"\bendian='big' or endian='little'"), "--endian big or --endian little"),
    (re.compile(r"\bseries=KEY"), "--series KEY"),
    (re.compile(r"\boverwrite=True"), "--force"),
    (re.compile(r"\bparents=True"), "--parents"),
    (re.compile(r"\boffset=(\d+)"), r"--offset \1"),
]


def _cli_spelling(msg: str) -> str:
    for pattern, flag in _FLAGS:
        msg = pattern.sub(flag, msg)
    return msg


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = lambda m, *a, **k: print(
                f"voxray: warning: {m}", file=sys.stderr
            )
            return args.func(args)
    except (VoxrayError, ValueError, FileExistsError, FileNotFoundError, KeyError, TypeError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"voxray: error: {_cli_spelling(str(msg))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("voxray: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
