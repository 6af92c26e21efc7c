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
