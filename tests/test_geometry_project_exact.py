"""TriSurface.project (the pruned exact closest point) against brute force over every face."""

import numpy as np
import pytest
import trimesh
from plyteam.core.geometry.surface import TriSurface


def _bumpy_sheet(rng: np.random.Generator, n: int = 14) -> tuple[np.ndarray, np.ndarray]:
    """An irregular open sheet: a jittered grid with random heights (faces of very different sizes)."""
    x, y = np.meshgrid(np.linspace(0, 500, n), np.linspace(0, 400, n), indexing="ij")
    x = x + rng.uniform(-12, 12, x.shape)
    y = y + rng.uniform(-12, 12, y.shape)
    z = 40 * np.sin(x / 90.0) * np.cos(y / 70.0) + rng.uniform(-5, 5, x.shape)
    v = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("edge_mm", [None, 20.0])
def test_project_equals_brute_force(seed: int, edge_mm: float | None) -> None:
    rng = np.random.default_rng(seed)
    surf = TriSurface(*_bumpy_sheet(rng), edge_mm=edge_mm)
    near = surf.vertices[rng.integers(len(surf.vertices), size=150)] + rng.normal(0, 3, (150, 3))
    far = rng.uniform([-300, -300, -400], [800, 700, 400], (150, 3))  # off the sheet, far above/below
    pts = np.vstack([near, far])
    closest, face, height = surf.project(pts)
    # brute force: every point against every face
    n, m = len(pts), len(surf.tri)
    q = trimesh.triangles.closest_point(np.tile(surf.tri, (n, 1, 1)), np.repeat(pts, m, axis=0))
    dist = np.linalg.norm(q.reshape(n, m, 3) - pts[:, None], axis=2)
    best = dist.min(axis=1)
    got = np.linalg.norm(closest - pts, axis=1)
    np.testing.assert_allclose(got, best, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dist[np.arange(n), face], best, rtol=0, atol=1e-9)  # the face holds it
    expected_h = np.einsum("ij,ij->i", pts - closest, surf.normals[face])
    np.testing.assert_array_equal(height, expected_h)
    assert np.abs(height).max() > 100.0  # the far points were really off the surface


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_least_per_row_is_lexsorts_first(seed: int) -> None:
    """The pick of project's candidates (per point the least distance, then the nearest centroid, then
    the lowest face) against np.lexsort's first of each point, the formulation it replaces: rows in any
    order, distances tied often (few distinct values), some NaN, and a row of NaNs only."""
    from plyteam.core.geometry.surface import _least_per_row

    rng = np.random.default_rng(seed)
    n, m = 300, 2400
    rows = np.concatenate([np.arange(n), rng.integers(0, n, m - n)])
    rng.shuffle(rows)
    face = rng.permutation(10 * m)[:m].astype(np.int64)  # unique per row, as the (point, face) pairs are
    dist = rng.integers(0, 4, m).astype(float)
    cdist = rng.integers(0, 3, m).astype(float)
    dist[rng.random(m) < 0.05] = np.nan
    dist[rows == 7] = np.nan
    order = np.lexsort((face, cdist, dist, rows))
    want = order[np.r_[True, rows[order][1:] != rows[order][:-1]]]
    got = _least_per_row(rows, dist, cdist, face)
    assert np.array_equal(got, want)
    assert np.array_equal(rows[got], np.arange(n))
