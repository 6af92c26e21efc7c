"""The refined working-side surface is built once per mesh content and cannot be changed by a reader."""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.geometry.surface import TriSurface, orient_outward, outward_surface


def _sheet(size: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat square sheet of two triangles, ``size`` mm a side, wound downwards (normal -Z)."""
    v = np.array([[0, 0, 0], [size, 0, 0], [size, size, 0], [0, size, 0]], float)
    return v, np.array([[0, 2, 1], [0, 3, 2]])


def test_the_same_mesh_gives_the_same_surface_and_another_mesh_its_own():
    v, f = _sheet(100.0)
    first = outward_surface(v, f, edge_mm=25.0)
    assert outward_surface(v.copy(), f.copy(), edge_mm=25.0) is first  # by content, not identity
    assert outward_surface(v, f, edge_mm=50.0) is not first
    assert outward_surface(*_sheet(101.0), edge_mm=25.0) is not first
    fresh = TriSurface(*orient_outward(v, f), edge_mm=25.0)  # what the plybook loader built before
    assert np.array_equal(first.tri, fresh.tri) and np.array_equal(first.normals, fresh.normals)
    # 100 mm sides refined to edges <= 25 mm: the area is kept, every normal points up (+Z)
    assert first.area.sum() == pytest.approx(100.0 * 100.0)
    assert np.allclose(first.normals, [0, 0, 1])
    assert np.linalg.norm(first.tri - np.roll(first.tri, 1, axis=1), axis=2).max() <= 25.0 + 1e-9


def test_the_shared_surface_is_read_only():
    s = outward_surface(*_sheet(120.0), edge_mm=25.0)
    with pytest.raises(ValueError, match="read-only"):
        s.vertices[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        s.normals[0] = 0.0


def test_the_refined_count_is_trimeshs_and_a_tool_too_large_to_refine_is_refined_coarser(monkeypatch):
    """A 100 mm square of two triangles refined to 25 mm: the diagonal (141 mm) needs three halvings, so
    the bound is 4**3 = 64 triangles each (worked by hand); trimesh makes no more than that. bench_fuzz
    ran out of memory refining a tool of a few 1 km triangles towards 22 M triangles, and a real 87 m
    mould needs 8 M at 25 mm: past MAX_REFINED_FACES the edge doubles until the bound fits (the long
    triangles: 5 x 4**10 at 25 mm, so 5 x 4**7 = 81 920 at 200 mm under a cap of 100 000), and closest
    points stay exact: they equal a brute-force search over every triangle of the mesh as given."""
    import trimesh
    from plyteam.core.geometry.surface import MAX_REFINED_FACES, refined_faces, refinement_edge

    v = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 100.0, 0.0], [0.0, 100.0, 0.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    assert refined_faces(v, f, 25.0) == 128
    assert 0 < len(trimesh.remesh.subdivide_to_size(v, f, max_edge=25.0, max_iter=10)[1]) <= 128
    assert refined_faces(v, f, 200.0) == 2  # nothing to split
    assert refinement_edge(v, f, 25.0) == 25.0  # within the cap: as asked
    long = np.array([[0.0, 0.0, 0.0], [1e6, 0.0, 0.0], [0.0, 1.0, 0.0]])
    assert refined_faces(long, np.array([[0, 1, 2]]), 25.0) == 4**10  # trimesh stops after 10 splits
    assert MAX_REFINED_FACES < 22_000_000
    five = np.vstack([long + [0, 0, 10.0 * k] for k in range(5)]), np.arange(15).reshape(5, 3)
    monkeypatch.setattr("plyteam.core.geometry.surface.MAX_REFINED_FACES", 100_000)
    # 1e6 mm / 2**10 = 977 mm after ten splits at any edge up to 977: the bound stays 5 x 4**10 until the
    # edge passes 977 mm, then 5 x 4**ceil(log2(1e6 / edge)): 1600 mm -> 5 x 4**10 still (1e6/1600 = 625,
    # 10 splits), 3200 mm -> 5 x 4**9, 6400 -> 4**8, 12800 -> 4**7 = 81 920 <= 100 000
    assert refinement_edge(*five, 25.0) == 25.0 * 2**9
    s = TriSurface(*five, 25.0)
    assert s.edge_mm == 12800.0 and len(s.faces) <= 100_000
    rng = np.random.default_rng(3)
    pts = rng.uniform([0, -5, -5], [1e6, 5, 50], size=(200, 3))
    q, _face, _h = s.project(pts)
    tri = five[0][five[1]]
    brute = trimesh.triangles.closest_point(np.repeat(tri, len(pts), axis=0), np.tile(pts, (5, 1)))
    d = np.linalg.norm(brute.reshape(5, len(pts), 3) - pts, axis=2)
    assert np.allclose(np.linalg.norm(q - pts, axis=1), d.min(axis=0), atol=1e-6)
