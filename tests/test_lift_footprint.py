"""The lift's footprint filter against brute force (issue 23): it may only skip vertices that are not covered.

A ply curved through 90 degrees (R 300 mm, so its face normals turn far from the mean) and points around
it, many of them on the normal lines of its faces tens of millimetres off (covered, however high) or
just past its edges. The reference is the closest point over every face (trimesh, no tree), so a filter
that drops a covered point, or a candidate search that finds the wrong face, fails here.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from plyteam.core.geometry import lift
from plyteam.core.geometry.surface import TriSurface


def _curved_ply() -> TriSurface:
    a, x = np.meshgrid(np.linspace(0, np.pi / 2, 13), np.linspace(0, 200, 9))
    v = np.column_stack([x.ravel(), 300 * np.sin(a.ravel()), 300 * np.cos(a.ravel())])
    n = a.shape[1]
    faces = []
    for r in range(a.shape[0] - 1):
        for c in range(n - 1):
            k = r * n + c
            faces += [[k, k + 1, k + n], [k + 1, k + n + 1, k + n]]
    return TriSurface(v, np.array(faces))


def _points(s: TriSurface, rng: np.random.Generator) -> np.ndarray:
    f = rng.integers(0, len(s.faces), 400)
    w = rng.dirichlet([1, 1, 1], 400)
    on = np.einsum("ij,ijk->ik", w, s.tri[f])
    along_normal = on + rng.uniform(-80, 80, (400, 1)) * s.normals[f]  # covered, exactly over a face
    jitter = along_normal + rng.normal(0, 0.4, (400, 3))  # about the cover distance off those lines
    box = rng.uniform([-50, -50, -50], [250, 350, 350], (800, 3))  # anywhere, mostly off the ply
    return np.vstack([along_normal, jitter, box])


def _brute(s: TriSurface, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(surely, possibly) covered: over every face at the smallest distance (ties at a shared edge may go
    either way), the distance along the surface to the closest point below COVER_MM -/+ 0.01 mm."""
    surely, possibly = np.zeros(len(pts), bool), np.zeros(len(pts), bool)
    for r, p in enumerate(pts):
        q = trimesh.triangles.closest_point(s.tri, np.repeat(p[None], len(s.tri), axis=0))
        d = np.linalg.norm(q - p, axis=1)
        best = np.flatnonzero(d <= d.min() + 1e-9)
        along = [np.sqrt(max(d[b] ** 2 - np.dot(p - q[b], s.normals[b]) ** 2, 0.0)) for b in best]
        surely[r], possibly[r] = max(along) < lift.COVER_MM - 0.01, min(along) < lift.COVER_MM + 0.01
    return surely, possibly


def test_footprint_keeps_every_covered_point():
    s = _curved_ply()
    pts = _points(s, np.random.default_rng(3))
    fp = lift.Footprint.of(s)
    # the mean normal is at 45 degrees; the end faces' normals (at their middles) 3.75 degrees inside the ends
    assert fp.sigma == pytest.approx(np.sin(np.radians(45 - 3.75)), abs=1e-9)
    surely, possibly = _brute(s, pts)
    assert surely.sum() > 400  # the normal lines are covered, far off the ply as many of them are
    idx, q, _face, h = lift._covered(s, fp, pts)
    assert set(np.flatnonzero(surely)) <= set(idx.tolist()) <= set(np.flatnonzero(possibly))
    # the heights of the points put on the normal lines are their offsets along them, up to chord sag
    assert np.abs(np.linalg.norm(pts[idx] - q, axis=1) - np.abs(h)).max() < lift.COVER_MM
    # 100 mm past the straight edge x = 200 (on the cylinder): the nearest centroid is about 108 mm off, so
    # the bound 0.66 * 108 + 0.5 = 72 mm is below the 100 mm gap and they are skipped; 0.3 mm past it, kept
    ang = np.linspace(0.1, np.pi / 2 - 0.1, 20)
    ring = np.column_stack([np.zeros(20), 300 * np.sin(ang), 300 * np.cos(ang)])
    assert not fp.may_cover(s, ring + [300.0, 0, 0]).any()
    assert fp.may_cover(s, ring + [200.3, 0, 0]).all()


def test_a_filter_that_ignores_the_normals_turn_would_lose_covered_points():
    """The same check against a footprint that takes the ply for flat (sigma 0) fails: the test bites."""
    s = _curved_ply()
    pts = _points(s, np.random.default_rng(3))
    flat = lift.Footprint.of(s)
    flat = lift.Footprint(flat.basis, flat.lo, flat.hi, 0.0)
    idx, *_ = lift._covered(s, flat, pts)
    assert not set(np.flatnonzero(_brute(s, pts)[0])) <= set(idx.tolist())
