"""Multiple scattering against Mitsuba 3 in a heterogeneous medium (the 128³ CT phantom through a
transfer function of affine extinction and albedo): the same camera, light, environment and
phase function in both (the scene: ``voxray_bench.against_mitsuba``). Region means agree within
their statistical error, and voxray's error against a many-sample Mitsuba image falls as
1/√spp (no bias floor). Mitsuba is a test and benchmark dependency (`make test` installs it,
with Debian's libLLVM for its LLVM variant)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from voxray_bench import against_mitsuba as am


@pytest.fixture(scope="module")
def setup():
    try:
        mi, variant = am.mitsuba()
    except ImportError as e:
        if os.environ.get("CI"):
            pytest.fail(f"Mitsuba 3 is missing ({e}): `make test` installs requirements/dev.txt")
        pytest.skip(f"Mitsuba 3 is missing ({e}): `pip install -r requirements/dev.txt`")
    sc = am.scene(128, image=32)
    return mi, sc, am.mitsuba_scene(mi, sc)


def regions(img, r):
    n = img.shape[0] // r
    return img.reshape(n, r, n, r, 3).mean(axis=(1, 3))


def test_region_means_agree_with_mitsuba(setup):
    mi, sc, ms = setup
    k, spp = 8, 32
    m = [am.render_mitsuba(mi, ms, spp, seed=i) for i in range(k)]
    v = [am.render_voxray(sc, spp, seed=i) for i in range(k)]
    for r in (8, 4):
        rm = np.array([regions(a, r) for a in m])
        rv = np.array([regions(a, r) for a in v])
        # (the standard error of the difference, from the replicates; floored where a region
        # shows the environment only and both are exact to float rounding)
        se = np.sqrt(rm.var(0, ddof=1) / k + rv.var(0, ddof=1) / k).clip(min=1e-6)
        z = (rm.mean(0) - rv.mean(0)) / se
        assert np.abs(z).max() < 4.5, f"{r}×{r} regions: |z| up to {np.abs(z).max():.2f}"
    # (the medium shows: lit, shadowed and coloured regions differ from the bare environment)
    lit = regions(np.mean(v, axis=0), 8)
    assert np.abs(lit - sc["environment"]).max() > 0.03
    assert np.abs(lit[..., 0] - lit[..., 2]).max() > 0.02


def test_error_against_mitsuba_falls_as_one_over_root_spp(setup):
    mi, sc, ms = setup
    ref = am.render_mitsuba(mi, ms, 2048, seed=1234)
    errors = [am.rmse(am.render_voxray(sc, n, seed=7), ref) for n in (4, 16, 64)]
    # ×4 samples: the error halves (1.96 with the reference's own noise at 2048)
    for a, b in zip(errors, errors[1:], strict=False):
        assert 1.75 < a / b < 2.25, errors
