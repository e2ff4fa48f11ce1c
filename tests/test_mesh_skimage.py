"""Marching cubes against scikit-image's Marching Cubes 33 (Lewiner et al. 2003), a test-only
dependency: the same grid-edge vertices, and where the counts differ, why."""

import numpy as np
import pytest

import voxray

measure = pytest.importorskip("skimage.measure")


def _on_grid_edges(verts):
    """Vertices on a grid edge (two integer index coordinates), not inside a cell."""
    return int(((np.abs(verts - np.round(verts)) < 1e-4).sum(axis=1) >= 2).sum())


def _topology(verts, faces):
    """(Euler characteristic, connected components) of a triangle mesh."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(faces, np.int64)
    used = np.unique(faces)
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    n = len(verts)
    key = np.unique(e[:, 0] * n + e[:, 1])
    edges = np.stack([key // n, key % n], axis=1)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    return len(used) - len(edges) + len(faces), len(np.unique(label[used]))


def _trilinear_upsample(a, r):
    """The trilinear interpolant of `a` sampled r times finer (linear interpolation is
    separable, so one axis at a time is exact)."""
    for ax in range(3):
        n = a.shape[ax]
        x = np.arange((n - 1) * r + 1) / r
        i = np.minimum(x.astype(int), n - 2)
        w = (x - i).reshape([-1 if k == ax else 1 for k in range(3)])
        a = np.take(a, i, axis=ax) * (1 - w) + np.take(a, i + 1, axis=ax) * w
    return a.astype(np.float32)


def test_counts_match_scikit_image_on_a_smooth_surface():
    # no ambiguous cell: every vertex is an edge crossing and every loop a fan, in both
    z, y, x = np.mgrid[:64, :64, :64].astype(np.float32)
    arr = 24 - np.sqrt((x - 31.3) ** 2 + (y - 31.7) ** 2 + (z - 30.9) ** 2)
    m = voxray.marching_cubes(voxray.Volume(arr), 0.37, closed=False)
    v, f, _, _ = measure.marching_cubes(arr, 0.37)
    assert (len(m.vertices), len(m.faces)) == (len(v), len(f))
    # the same points: voxray's are (x, y, z) world = index here, scikit-image's (z, y, x)
    a = m.vertices[:, ::-1]
    a = a[np.lexsort(a.T[::-1])]
    b = v[np.lexsort(v.T[::-1])]
    assert np.allclose(a, b, atol=1e-4)


def test_ambiguous_cells_same_edge_vertices_and_the_interpolants_topology():
    rng = np.random.default_rng(1)
    arr = rng.random((40, 40, 40)).astype(np.float32)  # ambiguous cells everywhere
    m = voxray.marching_cubes(voxray.Volume(arr), 0.5, closed=False)
    v, f, _, _ = measure.marching_cubes(arr, 0.5)
    # Every grid edge that crosses the iso-value has exactly one vertex in both meshes. The
    # totals differ only by vertices inside cells: scikit-image puts one at the centre of the
    # cells whose MC33 subcase tiling needs it; voxray adds one where a fan would lay a chord
    # along a face, and a ring of them at the waist of each tunnel.
    assert _on_grid_edges(m.vertices) == _on_grid_edges(v) == 93720
    extra_vx, extra_sk = len(m.vertices) - 93720, len(v) - 93720
    assert 0 < extra_vx < 0.05 * len(m.vertices) and 0 < extra_sk < 0.05 * len(v)

    # Which topology is right? On small random grids, compare both with the trilinear
    # interpolant itself, resolved 16 times finer (grids whose reference changes under a
    # 0.002 shift of the iso-value sit on a degenerate saddle and are left out).
    rng = np.random.default_rng(7)
    stable = agree_vx = agree_sk = 0
    for _ in range(100):
        a = rng.random((3, 3, 3)).astype(np.float32)
        fine = _trilinear_upsample(a, 16)
        refs = set()
        for d in (0.0, 2e-3, -2e-3):
            mf = voxray.marching_cubes(voxray.Volume(fine), 0.5 + d, closed=False)
            refs.add(_topology(mf.vertices, mf.faces))
        if len(refs) > 1:
            continue
        (ref,) = refs
        stable += 1
        mv = voxray.marching_cubes(voxray.Volume(a), 0.5, closed=False)
        agree_vx += _topology(mv.vertices, mv.faces) == ref
        vs, fs, _, _ = measure.marching_cubes(a, 0.5)
        agree_sk += _topology(vs, fs) == ref
    print(
        f"{stable} grids: voxray matches the interpolant in {agree_vx}, scikit-image in {agree_sk}"
    )
    assert stable > 70
    assert agree_vx == stable
