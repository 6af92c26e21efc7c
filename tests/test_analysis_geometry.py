"""Ply geometry on real meshes: enclosing rectangles, curvature classes, the uv -> 3D map."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_helpers import Z_AXIS, R, cylinder_point
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from plyteam.core.geometry import measures as geometry
from plyteam.core.geometry import meshing, tool
from shapely import affinity
from shapely.geometry import Polygon, box


@settings(max_examples=40, deadline=None)
@given(
    length=st.floats(50, 3000),
    ratio=st.floats(0.05, 0.9),
    angle=st.floats(-89, 89),
    cx=st.floats(-1000, 1000),
    cy=st.floats(-1000, 1000),
)
def test_enclosing_rect_recovers_a_rotated_rectangle(length, ratio, angle, cx, cy):
    width = length * ratio
    poly = affinity.translate(
        affinity.rotate(box(-length / 2, -width / 2, length / 2, width / 2), angle, origin=(0, 0)), cx, cy
    )
    r = geometry.enclosing_rect(poly)
    assert r.length_mm == pytest.approx(length, rel=1e-6)
    assert r.width_mm == pytest.approx(width, rel=1e-6)
    assert r.angle_deg == pytest.approx(angle, abs=1e-6)
    assert r.center_uv == pytest.approx((cx, cy), abs=1e-6)


@settings(max_examples=25, deadline=None)
@given(pts=st.lists(st.tuples(st.floats(-500, 500), st.floats(-500, 500)), min_size=3, max_size=12))
def test_enclosing_rect_contains_the_shape_and_is_not_larger_than_the_axis_box(pts):
    poly = Polygon(pts).convex_hull
    assume(isinstance(poly, Polygon) and poly.area >= 1.0)
    r = geometry.enclosing_rect(poly)
    c, a, b = np.asarray(r.center_uv), r.axis, r.cross
    rect = Polygon(
        [
            c + sa * r.length_mm / 2 * a + sb * r.width_mm / 2 * b
            for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))
        ]
    )
    assert rect.buffer(1e-6).contains(poly)
    x0, y0, x1, y1 = poly.bounds
    box = (x1 - x0) * (y1 - y0)  # the rotation's float rounding: ~1e-9 of the area (a 6 x 179 sliver)
    assert r.length_mm * r.width_mm <= box * (1 + 1e-9) + 1e-6
    assert r.length_mm >= r.width_mm


def test_trapezoid_rectangle_worked_by_hand():
    # 1000 long, 400 wide at one end and 200 at the other: the axis-aligned box is minimal
    r = geometry.enclosing_rect(Polygon([(0, 0), (1000, 100), (1000, 300), (0, 400)]))
    assert (r.length_mm, r.width_mm, r.angle_deg) == pytest.approx((1000, 400, 0))
    assert r.center_uv == pytest.approx((500, 200))


def _flat_mesh(n=500):
    return meshing.triangulate_polygon(box(0, 0, 600, 400), n)


def test_curvature_classes_of_plane_cylinder_and_sphere():
    uv, faces = _flat_mesh()
    boundary = meshing.outline_from_mesh(uv, faces)[1]
    plane = np.column_stack([uv, np.zeros(len(uv))])
    assert geometry.curvature(plane, faces, boundary).kind == "flat"
    cyl = cylinder_point(uv[:, 0], uv[:, 1] - 200)
    c = geometry.curvature(cyl, faces, boundary)
    assert c.kind == "single"
    assert c.min_bend_radius_mm == pytest.approx(R, rel=0.02)
    sph_f = tool.sphere_mapping(1500.0, np.zeros(3))
    sph, _n = sph_f(uv - [300, 200], 0.0)
    c = geometry.curvature(sph, faces, boundary)
    assert c.kind == "double"
    assert c.min_bend_radius_mm == pytest.approx(1500, rel=0.03)
    assert c.gaussian_median == pytest.approx(1 / 1500**2, rel=0.05)


def test_saddle_is_doubly_curved():
    uv, faces = _flat_mesh()
    boundary = meshing.outline_from_mesh(uv, faces)[1]
    x, y = uv[:, 0] - 300, uv[:, 1] - 200
    saddle = np.column_stack([x, y, (x**2 - y**2) / (2 * 1500.0)])
    c = geometry.curvature(saddle, faces, boundary)
    assert c.kind == "double"
    assert c.gaussian_median < 0


def test_surface_map_is_the_cylinder_mapping():
    uv, faces = _flat_mesh(800)
    verts = cylinder_point(uv[:, 0], uv[:, 1] - 200)
    smap = geometry.SurfaceMap(verts, faces, uv, box(0, 0, 600, 400))
    q = np.array([[10.0, 10.0], [300.0, 200.0], [590.0, 123.0]])
    pts, nrm = smap.point(q)
    want = cylinder_point(q[:, 0], q[:, 1] - 200)
    assert np.abs(pts - want).max() < 0.5  # chord error of ~25 mm triangles on R 1000
    radial = (want - [0, 0, Z_AXIS]) * [0, 1, 1]
    assert np.allclose(nrm, radial / np.linalg.norm(radial, axis=1, keepdims=True), atol=2e-3)
    t = smap.tangent(q[1:2], np.array([0.0, 1.0]))[0]
    assert t == pytest.approx([0.0, 1.0, 0.0], abs=1e-2)  # +v runs round the arc towards +Y at the crown


def test_circle_radius():
    a = np.array([R * np.sin(-0.3), 0, R * np.cos(-0.3)])
    b = np.array([0, 0, R])
    c = np.array([R * np.sin(0.3), 0, R * np.cos(0.3)])
    assert geometry.circle_radius(a, b, c) == pytest.approx(R)
    assert geometry.circle_radius(np.zeros(3), np.ones(3), 2 * np.ones(3)) == float("inf")


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), radius=st.floats(600, 3000))
def test_curvature_class_on_irregular_cad_like_meshes(seed, radius):
    """Random interior points (no regular grid): the class and the cylinder radius still come out."""
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    border = box(0, 0, 800, 500).exterior
    edge = np.array(
        [border.interpolate(t).coords[0] for t in np.linspace(0, border.length, 100, endpoint=False)]
    )
    pts = np.unique(np.vstack([rng.uniform([5, 5], [795, 495], (600, 2)), edge]), axis=0)
    faces = meshing._ccw(pts, Delaunay(pts).simplices)
    boundary = meshing.outline_from_mesh(pts, faces)[1]
    cyl = np.column_stack(
        [pts[:, 0], radius * np.sin((pts[:, 1] - 250) / radius), radius * np.cos((pts[:, 1] - 250) / radius)]
    )
    c = geometry.curvature(cyl, faces, boundary)
    assert c.kind == "single"
    assert c.min_bend_radius_mm == pytest.approx(radius, rel=0.1)
    sph, _n = tool.sphere_mapping(radius, np.zeros(3))(pts - [400, 250], 0.0)
    assert geometry.curvature(sph, faces, boundary).kind == "double"
    assert geometry.curvature(np.column_stack([pts, np.zeros(len(pts))]), faces, boundary).kind == "flat"
