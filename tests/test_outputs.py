"""No lost files: every writer, in Python and on the command line, refuses an existing output
unless told to replace it, and a missing folder unless told to make it."""

from __future__ import annotations

import numpy as np
import pytest

import voxray
from voxray.cli import main

SRC = "phantom:ct:20"


@pytest.mark.parametrize(
    "cmd, name",
    [
        (["render", SRC, "--size", "8x8"], "a.png"),
        (["render", SRC, "--size", "8x8", "--mode", "mesh", "--iso", "100"], "a.png"),
        (["slice", SRC], "a.png"),
        (["slice", SRC, "--layout", "mpr", "--tile", "16"], "a.png"),
        (["mesh", SRC, "--iso", "100"], "a.stl"),
    ],
)
def test_each_cli_output_refuses_an_existing_file_without_force(cmd, name, tmp_path, capsys):
    out = tmp_path / name
    out.write_bytes(b"mine")
    assert main(cmd + ["-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: already exists; pass --force to replace it" in err
    assert out.read_bytes() == b"mine"  # untouched
    assert main(cmd + ["-o", str(out), "--force"]) == 0
    assert out.read_bytes() != b"mine"
    # a missing folder is an error unless --parents
    deep = tmp_path / "a" / "b" / name
    assert main(cmd + ["-o", str(deep)]) == 2
    assert "does not exist; pass --parents to create it" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    assert main(cmd + ["-o", str(deep), "--parents"]) == 0 and deep.exists()


def test_demo_and_bench_outputs_follow_the_same_rule(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--size", "16x16"]) == 0
    (out / "index.html").write_text("mine")
    assert main(["demo", "--out", str(out), "--size", "16x16"]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert (out / "index.html").read_text() == "mine"
    assert main(["demo", "--out", str(out), "--size", "16x16", "--force"]) == 0
    assert (out / "index.html").read_text().startswith("<!doctype")
    assert main(["demo", "--out", str(tmp_path / "x" / "y")]) == 2
    assert "pass --parents" in capsys.readouterr().err
    js = tmp_path / "b.json"
    js.write_text("mine")
    args = ["bench", "--scene", "phantom", "--phantom-size", "16", "--size", "8", "--repeat", "1"]
    assert main(args + ["--cases", "mip", "--json", str(js)]) == 2
    assert "pass --force" in capsys.readouterr().err and js.read_text() == "mine"


def test_python_writers_refuse_an_existing_file_unless_overwrite(tmp_path):
    vol = voxray.datasets.phantom("ct", 16)
    img = np.zeros((4, 4, 4), np.float32)
    mesh = voxray.marching_cubes(vol, 100.0)
    for path, write in [
        (tmp_path / "i.png", lambda p, **kw: voxray.save_image(img, p, **kw)),
        (tmp_path / "m.ply", lambda p, **kw: mesh.save(p, **kw)),
        (tmp_path / "v.nrrd", lambda p, **kw: voxray.save(vol, p, **kw)),
    ]:
        path.write_bytes(b"mine")
        with pytest.raises(FileExistsError, match="already exists; pass overwrite=True"):
            write(path)
        assert path.read_bytes() == b"mine"
        write(path, overwrite=True)
        assert path.read_bytes() != b"mine"
        deep = tmp_path / f"new{path.suffix}" / path.name
        with pytest.raises(FileNotFoundError, match="pass parents=True to create it"):
            write(deep)
        write(deep, parents=True)
        assert deep.exists()
        deep.unlink()


def test_json_writers_follow_the_rule_too(tmp_path):
    tf = voxray.presets["ct-bone"]
    s = voxray.RenderSettings(mode="mip")
    for obj in (tf, s):
        p = tmp_path / f"{type(obj).__name__}.json"
        p.write_text("mine")
        with pytest.raises(FileExistsError, match="pass overwrite=True"):
            obj.to_json(p)
        assert p.read_text() == "mine"
        obj.to_json(p, overwrite=True)
        assert p.read_text().startswith("{")
