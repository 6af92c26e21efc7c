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


def test_the_refined_count_is_trimeshs_and_a_mesh_of_long_triangles_is_refused(tmp_path, monkeypatch):
    """A 100 mm square of two triangles refined to 25 mm: the diagonal (141 mm) needs three halvings, so
    the bound is 4**3 = 64 triangles each (worked by hand); trimesh makes no more than that. bench_fuzz
    ran out of memory refining a tool towards 22 M triangles: a tool that would refine past the cap is
    refused in one line naming the plybook (here the sample's half cylinder against a cap lowered to 1000
    triangles: it refines to about 160 000)."""
    import trimesh
    from plyteam.core.base.errors import InputError
    from plyteam.core.geometry.surface import MAX_REFINED_FACES, refined_faces

    v = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 100.0, 0.0], [0.0, 100.0, 0.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    assert refined_faces(v, f, 25.0) == 128
    assert 0 < len(trimesh.remesh.subdivide_to_size(v, f, max_edge=25.0, max_iter=10)[1]) <= 128
    assert refined_faces(v, f, 200.0) == 2  # nothing to split
    long = np.array([[0.0, 0.0, 0.0], [1e6, 0.0, 0.0], [0.0, 1.0, 0.0]])
    assert refined_faces(long, np.array([[0, 1, 2]]), 25.0) == 4**10  # trimesh stops after 10 splits
    assert MAX_REFINED_FACES < 22_000_000
    with pytest.raises(InputError, match=r"would refine to about 5,242,880 triangles"):
        TriSurface(np.vstack([long + [0, 0, 10.0 * k] for k in range(5)]), np.arange(15).reshape(5, 3), 25.0)

    from analysis_helpers import rect_ply, write_book
    from plyteam.core.inputs.plybook import load_plybook

    path = write_book(tmp_path / "b", [rect_ply("A", 1, 500, -200, 700, 300)])
    monkeypatch.setattr("plyteam.core.geometry.surface.MAX_REFINED_FACES", 1000)
    monkeypatch.setattr("plyteam.core.geometry.surface._OUTWARD", {})  # no mould refined before this test
    with pytest.raises(
        InputError, match=r"plybook\.json: the tool's mesh would refine to about .* triangles"
    ):
        load_plybook(path)
