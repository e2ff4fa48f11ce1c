"""Shared fixtures. Real data lives in ../shared/data beside the checkout; tests that need it
skip with a message where it is absent."""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("VOXRAY_SHARED_DATA", REPO.parent / "shared" / "data"))


CHROMIUM = "/usr/bin/chromium"
BROWSER_ARGS = [
    "--no-sandbox",
    "--disable-gpu",  # (WebGL2 stays, on SwiftShader)
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


@pytest.fixture(scope="session")
def browser():
    """Debian's Chromium, headless, driven by Playwright (never a downloaded browser)."""
    if not shutil.which(CHROMIUM):
        # (`make test` installs it; in CI its absence is a failure, not a skip)
        if os.environ.get("CI"):
            pytest.fail(f"{CHROMIUM} is missing: `make test` installs Debian's chromium")
        pytest.skip(f"{CHROMIUM} is missing (`apt-get install -y chromium`, as `make test` does)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        yield b
        b.close()


@contextmanager
def viewer_page(browser, url: str, ready: str, viewport=(1100, 640)):
    """A page of a viewer at `url`, once the JavaScript condition `ready` holds; on leaving,
    no page error may have happened, and its context is closed."""
    ctx = browser.new_context(
        viewport={"width": viewport[0], "height": viewport[1]}, accept_downloads=True
    )
    pg = ctx.new_page()
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    try:
        pg.goto(url)
        pg.wait_for_function(ready)
        yield pg
        assert not errors, errors
    finally:
        ctx.close()


def shared(name: str) -> Path:
    """The path of a shared dataset folder, or skip the test."""
    p = SHARED / name
    if not p.exists():
        pytest.skip(f"shared dataset {name} not found at {p} (set VOXRAY_SHARED_DATA)")
    return p


@pytest.fixture
def rotated_volume():
    """A synthetic volume with anisotropic spacing, an offset origin and a proper rotation."""
    import voxray

    rng = np.random.default_rng(7)
    a = rng.integers(-1000, 2000, size=(6, 7, 9)).astype(np.int16)  # [z, y, x]
    c, s = np.cos(0.5), np.sin(0.5)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    c2, s2 = np.cos(0.3), np.sin(0.3)
    rx = np.array([[1, 0, 0], [0, c2, -s2], [0, s2, c2]])
    return voxray.Volume(
        a,
        spacing=(0.7, 1.1, 2.5),
        origin=(-12.5, 30.0, 4.25),
        direction=rz @ rx,
        unit="HU",
        modality="CT",
    )
