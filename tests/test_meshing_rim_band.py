"""The mesh grid's keep-out band along the rim: exact distances instead of GEOS's inward buffer.

``meshing._farther_inside`` must answer exactly as ``contains_xy(poly.buffer(-r), ...)`` did (the reference,
computed here with the buffer itself), and a spiky rim must no longer cost the buffer's ~35 s.
"""

from __future__ import annotations

import numpy as np
import shapely
from plyteam.core.geometry import meshing
from scipy.spatial import cKDTree
from shapely.geometry import Point, Polygon, box


def _reference(poly: Polygon, pts: np.ndarray, r: float) -> np.ndarray:
    inner = poly.buffer(-r)
    if inner.is_empty:
        return np.zeros(len(pts), bool)
    return shapely.contains_xy(inner, pts[:, 0], pts[:, 1])


def _zigzag(teeth: int, length: float, height: float) -> Polygon:
    xs = np.linspace(0, length, teeth)
    top = [[float(x), 600.0 + (height if i % 2 else 0.0)] for i, x in enumerate(xs)]
    return Polygon([[0, 0], [length, 0], *top[::-1]])


def test_rectangle_by_hand() -> None:
    # 100 x 50 rectangle, band 10 mm: inside the band iff 10 < x < 90 and 10 < y < 40
    poly = box(0, 0, 100, 50)
    pts = np.array([[50, 25], [5, 25], [50, 45], [150, 25], [11, 39], [89.9, 10.1], [50, 10.0], [50, 10.2]])
    got = meshing._farther_inside(poly, pts, 10.0)
    assert got.tolist() == [True, False, False, False, True, True, False, True]


def test_agrees_with_the_buffer_on_random_holed_and_spiky_outlines() -> None:
    rng = np.random.default_rng(7)
    polys = []
    for k in range(60):
        m = int(rng.integers(5, 50))
        ang = np.sort(rng.uniform(0, 2 * np.pi, m))
        rad = rng.uniform(50, 1000, m) if k % 2 else 500 + rng.uniform(-100, 100, m)
        poly = Polygon(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)]))
        if not poly.is_valid:
            continue
        hole = Point(rng.uniform(-40, 40, 2)).buffer(rng.uniform(5, 30))
        if k % 3 == 0 and poly.contains(hole):
            poly = Polygon(poly.exterior, [hole.exterior])
        polys.append(poly)
    polys += [
        _zigzag(int(rng.integers(20, 400)), rng.uniform(200, 1500), rng.uniform(1, 60)) for _ in range(10)
    ]
    compared = in_band = 0
    for poly in polys:
        r = float(rng.uniform(2, 60))
        x0, y0, x1, y1 = poly.bounds
        pts = np.column_stack([rng.uniform(x0 - 20, x1 + 20, 3000), rng.uniform(y0 - 20, y1 + 20, 3000)])
        # and points on the band's edge itself, where only the buffer can tell
        edge = poly.exterior.offset_curve(r if poly.exterior.is_ccw else -r)
        if not edge.is_empty:
            pts = np.vstack([pts, shapely.get_coordinates(edge)[:200]])
        d = shapely.distance(shapely.points(pts), poly.boundary)
        in_band += int(np.sum(np.abs(d - r) <= 0.05 * r))
        want = _reference(poly, pts, r)
        assert np.array_equal(meshing._farther_inside(poly, pts, r), want)
        compared += len(pts)
    assert len(polys) > 40 and compared > 150_000 and in_band > 1000


def test_zigzag_of_5000_teeth_meshes_the_whole_ply() -> None:
    # benchmarks/bench_bounds.py's zig-zag (the inward buffer of its rim alone took ~35 s CPU; its time is
    # the benchmark's to measure, not this test's)
    poly = _zigzag(5000, 3000.0, 40.0)
    uv, faces = meshing.triangulate_polygon(poly, 300)
    # the mesh covers the ply: 3000 x 600 and 4999 tooth flanks of 40 mm, each half a 0.6 x 40 box
    assert np.isclose(np.abs(meshing.signed_uv_areas(uv, faces)).sum(), 3000 * 600 + 3000 * 40 / 2, rtol=1e-9)
    # every tooth tip is a mesh vertex, and the grid keeps 35 mm (0.45 h, h = 78.7 mm) clear of the valleys
    tips = np.column_stack([np.linspace(0, 3000, 5000)[1::2], np.full(2500, 640.0)])
    assert np.all(cKDTree(uv).query(tips)[0] == 0.0)
    interior = uv[(uv[:, 1] > 1) & (uv[:, 1] < 599) & (uv[:, 0] > 1) & (uv[:, 0] < 2999)]
    assert len(interior) > 200 and interior[:, 1].max() < 600 - 0.45 * np.sqrt(1_860_000 / 300)
