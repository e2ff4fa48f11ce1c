"""One render description: RenderSettings in Python, the engine's keys, the CLI and the JSON of
a saved view all say the same, and the package's layers import downward only."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import voxray
from voxray import Camera, RenderSettings, TransferFunction, _core
from voxray.cli import build_parser, main

PACKAGE = Path(voxray.__file__).parent


@pytest.fixture(scope="module")
def vol():
    return voxray.datasets.phantom("ct", 40)


def _view(vol):
    tf = TransferFunction(
        color=[(-200, 1, 0.5, 0.2), (900, 1, 1, 1)], opacity=[(-100, 0), (700, 0.4)], name="t"
    )
    return RenderSettings(
        mode="dvr",
        tf=tf,
        camera=Camera.orbit(vol, 35, 15, zoom=1.2),
        size=(36, 28),
        step=0.7,
        interpolation="catmull-rom",
        shading="phong",
        light=("world", (0, -1, 1)),
        material={"specular": 0.6},
        background=(0.1, 0.1, 0.2),
        seed=5,
        clip_planes=[((0, 0, 0), (1, 0.3, 0))],
        crop=(-30, 30, -30, 30, -25, 25),
    )


def test_settings_round_trip_through_json_and_render_the_same(vol, tmp_path):
    s = _view(vol)
    back = RenderSettings.from_json(s.to_json())
    assert back.to_dict() == s.to_dict()
    assert json.loads(s.to_json())["camera"]["position"] == list(s.camera.position)
    img = voxray.render(vol, settings=s)
    assert img[..., 3].max() > 0.1
    assert np.array_equal(voxray.render(vol, settings=back), img)
    # the same as the keywords, and keywords beside settings replace its fields
    kw = {n: getattr(s, n) for n in RenderSettings.names()}
    assert np.array_equal(voxray.render(vol, **kw), img)
    mip = voxray.render(vol, settings=s, mode="mip")
    assert np.array_equal(mip, voxray.render(vol, **{**kw, "mode": "mip"}))
    assert not np.array_equal(mip, img)
    # a saved file, and a path to it
    p = tmp_path / "view.json"
    s.to_json(p)
    assert RenderSettings.from_json(p).to_dict() == s.to_dict()


def test_settings_refuse_what_they_do_not_know_naming_it(vol):
    with pytest.raises(
        ValueError,
        match=r"unknown interpolation 'cubic'; choose one of nearest, trilinear, catmull-rom, bspline",
    ):
        RenderSettings(interpolation="cubic")
    with pytest.raises(ValueError, match=r"early_termination must lie in \(0, 1\]"):
        RenderSettings(early_termination=1.5)
    with pytest.raises(ValueError, match="seed must be an integer"):
        RenderSettings(seed=-1)
    with pytest.raises(ValueError, match="background must be"):
        RenderSettings(background=(float("nan"), 0, 0))
    with pytest.raises(ValueError, match="unknown material keys"):
        RenderSettings(material={"glow": 1})
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        voxray.render(vol, colour=1)
    with pytest.raises(TypeError, match="unknown render settings"):
        RenderSettings().replace(colour=1)
    with pytest.raises(ValueError, match=r"view.json: unknown render settings \['colour'\]"):
        RenderSettings.from_dict({"colour": 1}, "view.json")
    with pytest.raises(ValueError, match="not valid JSON"):
        RenderSettings.from_json("{nope")
    s = RenderSettings()
    with pytest.raises(dataclass_frozen_error()):
        s.mode = "mip"


def dataclass_frozen_error():
    import dataclasses

    return dataclasses.FrozenInstanceError


def test_one_spelling_of_each_choice_everywhere(vol):
    """The engine's lists are the ones Python checks and the CLI offers; an alias accepted by
    one interface alone (cubic, tricubic, linear) is refused by all."""
    from voxray import settings

    assert settings.INTERPOLATIONS == tuple(_core.CHOICES["interpolation"])
    assert settings.MODES == ("dvr", "mip", "minip", "average", "iso")
    render_p = build_parser()._subparsers._group_actions[0].choices["render"]
    flags = {a.dest: a for a in render_p._actions}
    assert tuple(flags["interpolation"].choices) == settings.INTERPOLATIONS
    assert tuple(flags["optical_model"].choices) == tuple(_core.CHOICES["optical_model"])
    for alias in ("cubic", "tricubic", "linear", "b-spline"):
        with pytest.raises(ValueError):
            voxray.render(vol, interpolation=alias, size=(4, 4))
        with pytest.raises(ValueError, match="unknown interpolation"):
            voxray.slice(vol, "axial", interpolation=alias)
        with pytest.raises(SystemExit):
            main(["render", "phantom:ct:16", "--interpolation", alias, "-o", "x.png"])
    # the engine parses its own keys: a mapping Python did not check is refused there too
    eng = RenderSettings().engine(vol)
    with pytest.raises(ValueError, match='unknown interpolation "cubic"'):
        _core.render_volume(
            vol,
            Camera.orbit(vol).to_dict(),
            {**eng, "interpolation": "cubic"},
            tfs=[],
            opacity_unit_distance=1.0,
        )


def test_python_hands_the_engine_every_setting_it_has(vol):
    """Python's engine mapping names every key of the engine's description (but the geometry
    layer, which crosses as pixels, and the scene, as meshes and planes), so an option added
    in Rust alone fails here."""
    eng = RenderSettings(mode="iso", iso=[10.0, 300.0]).engine(vol, count_samples=True)
    assert set(eng) == set(_core.SETTINGS) - {"geometry", "scene"}
    assert eng["surfaces"][1]["value"] == 300.0 and eng["shading"]["model"] == "lambert"


def test_cli_flags_come_from_the_settings_with_their_help_and_defaults():
    render_p = build_parser()._subparsers._group_actions[0].choices["render"]
    text = render_p.format_help()
    by_dest = {a.dest: a for a in render_p._actions}
    for name, default, meta in RenderSettings.options():
        if not meta["cli"]:
            continue
        assert name in by_dest, name
        assert by_dest[name].help.startswith(meta["help"]), name
        if default is not None and name not in ("background",):
            assert "(default" in by_dest[name].help, name
    for group in ("mode", "appearance", "quality", "output", "camera"):
        assert f"{group}:" in text
    assert "--no-jitter" in text and "--interp" in text


def test_cli_renders_a_saved_view_bit_for_bit(vol, tmp_path):
    s = _view(vol).replace(tf="ct-bone", camera=Camera.orbit(vol, 20, 10))
    view = tmp_path / "view.json"
    s.to_json(view)
    src = tmp_path / "vol.npy"
    voxray.save(vol, src)
    loaded = voxray.load(src)
    out = tmp_path / "out.png"
    assert main(["render", str(src), "--view", str(view), "-o", str(out)]) == 0
    want = voxray.image.to_srgb8(voxray.render(loaded, settings=s))
    assert np.array_equal(np.asarray(Image.open(out).convert("RGB")), want)
    # a flag beside the view replaces that entry only
    out2 = tmp_path / "mip.png"
    assert main(["render", str(src), "--view", str(view), "--mode", "mip", "-o", str(out2)]) == 0
    want = voxray.image.to_srgb8(voxray.render(loaded, settings=s.replace(mode="mip")))
    assert np.array_equal(np.asarray(Image.open(out2).convert("RGB")), want)


def test_render_progressive_takes_what_render_takes(vol):
    s = RenderSettings(tf="ct-bone", size=(40, 32), seed=2)
    levels = list(
        voxray.render_progressive(vol.array, settings=s, return_depth=True, return_stats=True)
    )
    assert [lvl for lvl, _ in levels] == [4, 2, 1]
    full_img, full_depth, full_stats = voxray.render(
        voxray.Volume(vol.array), settings=s, return_depth=True, return_stats=True
    )
    (_, (img1, d1, st1)) = levels[-1]
    assert np.array_equal(img1, full_img) and np.array_equal(d1, full_depth) and st1 == full_stats
    for level, (img, depth, stats) in levels[:-1]:
        assert img.shape == (32, 40, 4) and depth.shape == (32, 40)
        # each level's own depth and stats: the coarse frame's, upsampled
        coarse = s.replace(
            size=(-(-40 // level), -(-32 // level)), step=level * 0.5 * min(vol.spacing)
        )
        _, cd, cs = voxray.render(
            voxray.Volume(vol.array), settings=coarse, return_depth=True, return_stats=True
        )
        assert np.array_equal(depth, np.repeat(np.repeat(cd, level, 0), level, 1)[:32, :40])
        assert stats == cs and 0 < stats["samples"] < full_stats["samples"]
        assert np.isfinite(depth).any()


def _imports():
    """(importer, imported module, names) for every import inside the package, lazy ones too."""
    out = []
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        mod = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        pkg = mod if p.name == "__init__.py" else mod.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for a in node.names:
                    full = f"{target}.{a.name}"
                    path = PACKAGE.parent / full.replace(".", "/")
                    is_mod = a.name == "_core" or path.with_suffix(".py").exists() or path.is_dir()
                    out.append((mod, full if is_mod else target, a.name))
            elif isinstance(node, ast.Import):
                out.extend((mod, a.name, a.name) for a in node.names)
    return out


def test_the_package_has_no_import_circle_and_no_private_name_crosses_a_module():
    edges: dict[str, set[str]] = {}
    for mod, target, name in _imports():
        if target.startswith("voxray"):
            edges.setdefault(mod, set()).add(target)
            # (the CLI alone reaches the benchmarks, lazily, for `voxray bench`)
            assert mod == "voxray.cli" or not target.startswith("voxray_bench"), mod
            # a private module is private to its package; a private name to its module
            private = [
                i
                for i, part in enumerate(target.split("."))
                if part.startswith("_") and part != "_core"
            ]
            for i in private:
                owner = ".".join(target.split(".")[:i])
                assert mod == owner or mod.startswith(owner + "."), f"{mod} imports {target}"
            if name.startswith("_") and not name.startswith("__") and name != "_core":
                assert target == mod, f"{mod} imports {name} from {target}"
    state: dict[str, int] = {}

    def visit(u, path):
        state[u] = 1
        for v in edges.get(u, ()):
            assert state.get(v) != 1 or v == u, "import circle: " + " → ".join(path + [v])
            if v != u and not state.get(v):
                visit(v, path + [v])
        state[u] = 2

    for m in list(edges):
        if not state.get(m):
            visit(m, [m])


def test_importing_voxray_loads_neither_the_benchmarks_nor_vtk():
    out = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import voxray"],
        capture_output=True,
        text=True,
        check=True,
    )
    loaded = {line.rsplit("|", 1)[-1].strip() for line in out.stderr.splitlines() if "|" in line}
    assert "voxray" in loaded and "voxray.render" in loaded
    assert not {m for m in loaded if m.startswith(("voxray_bench", "vtk"))}


def test_density_scale_is_the_unit_distance_divided(vol):
    """`density_scale` (one field in RenderSettings, one line in settings.rs) multiplies every
    extinction: the same picture as an opacity unit distance that many times shorter."""
    u = min(vol.spacing)
    kw = dict(tf="ct-bone-skin", size=(24, 20), seed=1)
    dense = voxray.render(vol, density_scale=2.5, **kw)
    np.testing.assert_allclose(
        dense, voxray.render(vol, opacity_unit_distance=u / 2.5, **kw), atol=1e-6
    )
    assert dense[..., 3].mean() > voxray.render(vol, **kw)[..., 3].mean()
    with pytest.raises(ValueError, match="density_scale must be a positive number"):
        voxray.render(vol, density_scale=0, **kw)
    assert (
        "--density-scale"
        in build_parser()._subparsers._group_actions[0].choices["render"].format_help()
    )


def test_a_hu_preset_on_data_without_a_unit_says_it_is_remapped():
    ct = voxray.datasets.phantom("ct", 24)
    assert ct.unit == "HU"
    bare = voxray.Volume(ct.array)  # the same voxels, no unit
    with pytest.warns(UserWarning, match=r"is in HU but the volume has no unit.*unit='HU'"):
        remapped = voxray.render(bare, tf="ct-bone", size=(12, 12))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        same = voxray.render(voxray.Volume(ct.array, unit="HU"), tf="ct-bone", size=(12, 12))
    assert np.array_equal(same, voxray.render(ct, tf="ct-bone", size=(12, 12)))
    assert not np.array_equal(remapped, same)


def test_version_and_python_m_voxray(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"voxray {voxray.__version__}"
    out = subprocess.run(
        [sys.executable, "-m", "voxray", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.strip() == f"voxray {voxray.__version__}"


def test_options_a_mode_ignores_are_said_and_empty_images_explained(vol, tmp_path, capsys):
    with pytest.warns(
        UserWarning, match=r"shading does nothing in mode 'mip'; it applies to dvr, iso"
    ):
        voxray.render(vol, mode="mip", shading="phong", size=(8, 8))
    with pytest.warns(UserWarning, match=r"window does nothing in mode 'dvr'"):
        voxray.render(vol, window=100, size=(8, 8))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (a settings object may carry other modes' options)
        voxray.render(vol, settings=RenderSettings(mode="mip", shading="phong", size=(8, 8)))
    lo, hi = vol.range
    with pytest.warns(
        UserWarning, match=r"image is empty: the iso-value 1e\+09 lies outside the data range"
    ):
        voxray.render(vol, mode="iso", iso=1e9, size=(8, 8))
    clear = TransferFunction(color=[(0, 1, 1, 1)], opacity=[(0, 0.0)])
    with pytest.warns(
        UserWarning, match="image is empty: the transfer function makes every sample"
    ):
        voxray.render(vol, tf=clear, size=(8, 8))
    # on the command line a flag the mode ignores is an error naming the flag and the mode
    out = tmp_path / "x.png"
    assert main(["render", "phantom:ct:16", "--iso", "100", "-o", str(out)]) == 2
    assert "--iso does nothing with --mode dvr; it applies to iso" in capsys.readouterr().err
    assert (
        main(["render", "phantom:ct:16", "--mode", "mip", "--shading", "phong", "-o", str(out)])
        == 2
    )
    assert "--shading does nothing with --mode mip" in capsys.readouterr().err
    assert not out.exists()
    assert (
        main(
            [
                "render",
                "phantom:ct:16",
                "--mode",
                "iso",
                "--iso",
                "1e9",
                "--size",
                "8x8",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    assert (
        "voxray: warning: the image is empty: the iso-value 1e+09 lies outside"
        in capsys.readouterr().err
    )


def test_every_command_line_option_has_a_help_line():
    import argparse

    sub = build_parser()._subparsers._group_actions[0]
    for name, p in sub.choices.items():
        for a in p._actions:
            if isinstance(a, argparse._HelpAction) or not a.option_strings:
                continue
            assert a.help, f"voxray {name} {a.option_strings[0]} has no help"
            shown = a.default not in (None, False, argparse.SUPPRESS)
            if shown and a.dest not in ("out",):
                assert "default" in a.help, f"voxray {name} {a.option_strings[0]} hides its default"
