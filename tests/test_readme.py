"""Every command and snippet in the README runs as written on the shared data (its outputs sent
to a temporary folder instead of `out/`)."""

from __future__ import annotations

import re
import shlex
import signal
import subprocess
import sys
import urllib.request

import pytest

from voxray.cli import main

from .conftest import REPO, SHARED, shared

README = (REPO / "README.md").read_text()


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def _commands():
    out = []
    for block in _blocks("sh"):
        text = block.replace("\\\n", " ")
        for line in text.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith(".venv/bin/voxray "):
                out.append(line)
    return out


def _retarget(text, tmp_path):
    return text.replace("../shared/data", str(SHARED)).replace("out/", f"{tmp_path}/out/")


def test_the_readme_has_commands_and_snippets():
    assert len(_commands()) >= 9 and len(_blocks("python")) >= 2
    assert "make demo" in README and "make test" in README


@pytest.mark.parametrize("cmd", _commands())
def test_each_readme_command_runs(cmd, tmp_path, monkeypatch):
    if " bench " in f"{cmd} ":
        pytest.skip("the VTK comparison is `make bench`'s (its dependencies are benchmark-only)")
    for name in re.findall(r"\.\./shared/data/([^/\s]+)", cmd):
        shared(name)
    monkeypatch.chdir(REPO)
    args = shlex.split(_retarget(cmd, tmp_path))[1:]
    if args[0] == "view":
        _view_serves_its_page(args)
        return
    assert main(args) == 0, cmd


def _view_serves_its_page(args):
    """`voxray view` prints its URL, serves the page there and stops on Ctrl-C."""
    p = subprocess.Popen(
        [sys.executable, "-m", "voxray", *args, "--no-browser"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = p.stdout.readline().strip().split(": ", 1)[-1]
        assert url.startswith("http://127.0.0.1:"), url
        assert b"main.js" in urllib.request.urlopen(url, timeout=60).read()
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err


def test_the_readme_python_runs(tmp_path, monkeypatch):
    shared("vhp-female-ankle-ct")
    monkeypatch.chdir(REPO)
    scope: dict = {}
    for block in _blocks("python"):
        exec(compile(_retarget(block, tmp_path), "README.md", "exec"), scope)
    assert (tmp_path / "out" / "ankle.png").exists() and (tmp_path / "out" / "view.json").exists()
