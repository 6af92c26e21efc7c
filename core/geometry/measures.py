"""Geometry of one ply: flat-pattern measures, discrete curvature of the draped mesh, uv → 3D map.

The flat pattern (UV, mm) and the draped mesh share vertices, so any gripping point on the cut piece
maps to its dropping point in the tool through the triangle that contains it (:class:`SurfaceMap`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from scipy import sparse
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

from .vectors import cross3, cross_rows, norm, row_norms

#: a ply whose largest principal curvature stays below 1/FLAT_RADIUS is flat
FLAT_RADIUS_MM = 20000.0
#: a curved ply whose smaller principal curvature exceeds 1/DOUBLE_RADIUS is doubly curved
DOUBLE_RADIUS_MM = 8000.0


@dataclass(frozen=True)
class Rect:
    """Smallest enclosing rectangle of a flat pattern; ``angle_deg`` is the long side's direction."""

    length_mm: float
    width_mm: float
    angle_deg: float  # in (-90, 90], from +u
    center_uv: tuple[float, float]

    @property
    def axis(self) -> np.ndarray:
        a = np.radians(self.angle_deg)
        return np.array([np.cos(a), np.sin(a)])

    @property
    def cross(self) -> np.ndarray:
        a = np.radians(self.angle_deg)
        return np.array([-np.sin(a), np.cos(a)])


def rotation_2d(angle_rad: float) -> np.ndarray:
    """The 2x2 matrix turning plane vectors counter-clockwise by ``angle_rad`` (the one used everywhere)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Curvature:
    kind: str  # flat | single | double
    min_bend_radius_mm: float | None  # tightest radius of the draped shape, None if flat
    gaussian_median: float  # 1/mm^2, interior vertices
    mean_median: float  # 1/mm


def enclosing_rect(poly: Polygon) -> Rect:
    """Minimum-area enclosing rectangle by rotating calipers over the convex hull's edges.

    Own implementation: GEOS' oriented_envelope degenerates on hulls with nearly collinear points. Ties
    (squares, circles) go to the orientation whose long side is closest to +u.
    """
    hull = np.asarray(shapely.simplify(poly.convex_hull, 1e-6).exterior.coords)
    edges = np.diff(hull, axis=0)
    keep = np.linalg.norm(edges, axis=1) > 1e-9
    theta = np.arctan2(edges[keep, 1], edges[keep, 0])
    cs, sn = np.cos(theta), np.sin(theta)
    pts = hull[:-1]
    extent = []  # per edge direction: (umin, umax, vmin, vmax), in chunks so a dense hull stays in memory
    for lo in range(0, len(theta), 1024):
        c, s = cs[lo : lo + 1024], sn[lo : lo + 1024]
        uu, vv = pts @ np.stack([c, s]), pts @ np.stack([-s, c])  # (P, chunk)
        extent.append(np.stack([uu.min(0), uu.max(0), vv.min(0), vv.max(0)]))
    umin, umax, vmin, vmax = np.concatenate(extent, axis=1)
    du, dv = umax - umin, vmax - vmin
    area = du * dv
    best = area <= area.min() * (1 + 1e-9) + 1e-9
    cand = []
    for k in np.flatnonzero(best):
        long_u = du[k] >= dv[k]
        ang = np.degrees(theta[k] if long_u else theta[k] + np.pi / 2)
        ang = (ang + 90.0) % 180.0 - 90.0  # [-90, 90)
        ang = 90.0 if abs(ang + 90.0) < 1e-9 else ang
        cu, cv = (umax[k] + umin[k]) / 2, (vmax[k] + vmin[k]) / 2
        ctr = cu * np.array([cs[k], sn[k]]) + cv * np.array([-sn[k], cs[k]])
        cand.append((round(abs(ang), 6), max(du[k], dv[k]), min(du[k], dv[k]), ang, ctr))
    _a, length, width, ang, ctr = min(cand, key=lambda c: c[0])
    return Rect(float(length), float(width), float(ang) + 0.0, (float(ctr[0]), float(ctr[1])))


def face_normals(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals oriented by the UV winding (outward by convention) and 3D face areas."""
    p0, p1, p2 = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    n = cross_rows(p1 - p0, p2 - p0)
    area2 = row_norms(n)
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    s = np.sign((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    s[s == 0] = 1.0
    n = n * (s / np.maximum(area2, 1e-300))[:, None]
    return n, 0.5 * area2


def vertex_rings(faces: np.ndarray, n_vertices: int, boundary: np.ndarray) -> np.ndarray:
    """Graph distance (in edges) of every vertex from the mesh boundary, capped at 3."""
    ring = np.full(n_vertices, 3, int)
    ring[boundary] = 0
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    for k in (1, 2):
        hit = (ring[edges[:, 0]] == k - 1) | (ring[edges[:, 1]] == k - 1)
        touched = np.unique(edges[hit])
        ring[touched[ring[touched] > k]] = k
    return ring


def _ring_matrix(edges: np.ndarray, nv: int) -> sparse.csr_matrix:
    """The 0/1 matrix of "same vertex or joined by an edge" (CSR, sorted indices): the edges both ways
    and the diagonal as COO entries, their duplicates summed by scipy's CSR conversion (linear, no sort of
    all keys: 2.5x faster than the sorted unique (row, column) keys it replaces, the same arrays), then set
    to 1. scipy's sum of COO matrices and comparison gave the same matrix at several times the cost."""
    e = np.asarray(edges, np.int64)
    diag = np.arange(nv, dtype=np.int64)
    rows = np.concatenate([e[:, 0], e[:, 1], diag])
    cols = np.concatenate([e[:, 1], e[:, 0], diag])
    one = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(nv, nv))
    one.sum_duplicates()  # canonical: sorted indices, one entry per (row, column)
    one.data[:] = 1.0
    return one


def curvature(vertices: np.ndarray, faces: np.ndarray, boundary_vertices: np.ndarray) -> Curvature:
    """Classify the draped shape from discrete Gaussian (angle defect) and mean (cotan) curvature."""
    nv = len(vertices)
    p = [vertices[faces[:, k]] for k in range(3)]
    angles = np.empty((len(faces), 3))
    cot = np.empty((len(faces), 3))
    for k in range(3):
        u, w = p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]
        cr = row_norms(cross_rows(u, w))
        dt = np.einsum("ij,ij->i", u, w)
        angles[:, k] = np.arctan2(cr, dt)
        cot[:, k] = dt / np.maximum(cr, 1e-12)
    area = 0.5 * row_norms(cross_rows(p[1] - p[0], p[2] - p[0]))
    va = np.bincount(faces.ravel(), np.repeat(area / 3.0, 3), minlength=nv)
    angle_sum = np.bincount(faces.ravel(), angles.ravel(), minlength=nv)
    lap = np.zeros((nv, 3))
    for k in range(3):  # edge (i, j) opposite corner k gets cot(angle at k)
        i, j = faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        d = (vertices[j] - vertices[i]) * cot[:, k, None]
        for c in range(3):
            lap[:, c] += np.bincount(i, d[:, c], minlength=nv) - np.bincount(j, d[:, c], minlength=nv)
    ring = vertex_rings(faces, nv, boundary_vertices)
    inner = ring >= 2
    if inner.sum() < 5:
        inner = ring >= 1
    if inner.sum() < 3:
        return Curvature("flat", None, 0.0, 0.0)
    # integrate defect, area and mean-curvature normal over each vertex's 2-ring of interior vertices:
    # a per-vertex estimate is noisy on irregular (CAD) meshes, a small patch's total is not
    valid = (ring >= 1).astype(float)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    one = _ring_matrix(edges, nv)

    def patch(x: np.ndarray) -> np.ndarray:  # weighted sum over the 2-ring (weights: paths of length 2)
        return one @ (one @ x)

    area_s = patch(va * valid)
    with np.errstate(divide="ignore", invalid="ignore"):
        gauss = patch((2 * np.pi - angle_sum) * valid) / area_s
        mean = np.linalg.norm(patch(lap * valid[:, None]), axis=1) / (4.0 * area_s)
    k_g, k_h = gauss[inner], mean[inner]
    disc = np.sqrt(np.maximum(k_h**2 - k_g, 0.0))
    kmax = k_h + disc
    kg_med, kh_med = float(np.median(k_g)), float(np.median(k_h))
    kmax_med = kh_med + np.sqrt(max(kh_med**2 - kg_med, 0.0))
    kmin_med = abs(kg_med) / kmax_med if kmax_med > 0 else 0.0
    if kmax_med < 1.0 / FLAT_RADIUS_MM:
        return Curvature("flat", None, kg_med, kh_med)
    kind = "double" if kmin_med > 1.0 / DOUBLE_RADIUS_MM else "single"
    return Curvature(kind, float(1.0 / np.percentile(kmax, 95)), kg_med, kh_med)


class SurfaceMap:
    """uv (flat pattern, mm) → draped point, outward normal and surface tangent of a uv direction."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, outline: Polygon) -> None:
        self.vertices, self.faces, self.uv, self.outline = vertices, faces, uv, outline
        self.fn, self.farea = face_normals(vertices, faces, uv)
        vn = np.zeros_like(vertices)
        weighted = self.fn * self.farea[:, None]
        for c in range(3):
            vn[:, c] = np.bincount(faces.ravel(), np.repeat(weighted[:, c], 3), minlength=len(vertices))
        self.vn = vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)
        self.uv_cent = uv[faces].mean(axis=1)
        self.tree = cKDTree(self.uv_cent)
        e_uv = np.stack(
            [uv[faces[:, 1]] - uv[faces[:, 0]], uv[faces[:, 2]] - uv[faces[:, 0]]], axis=2
        )  # (M,2,2)
        e_xyz = np.stack(
            [vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]],
            axis=2,
        )  # (M,3,2)
        det = e_uv[:, 0, 0] * e_uv[:, 1, 1] - e_uv[:, 0, 1] * e_uv[:, 1, 0]
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        inv = (
            np.stack(
                [np.stack([e_uv[:, 1, 1], -e_uv[:, 0, 1]], 1), np.stack([-e_uv[:, 1, 0], e_uv[:, 0, 0]], 1)],
                1,
            )
            / det[:, None, None]
        )
        self.inv_uv = inv  # (M,2,2): uv offset -> barycentric (b1, b2)
        self.jac = e_xyz @ inv  # (M,3,2): d(xyz)/d(uv)

    def locate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Face index and barycentric coordinates (b0, b1, b2) of uv points (nearest face if outside)."""
        q = np.atleast_2d(q)
        k = min(12, len(self.faces))
        _d, cand = self.tree.query(q, k=k)
        cand = np.atleast_2d(cand).reshape(len(q), k)
        rel = q[:, None, :] - self.uv[self.faces[cand, 0]]
        b12 = np.einsum("nkij,nkj->nki", self.inv_uv[cand], rel)
        b0 = 1.0 - b12.sum(axis=2)
        worst = np.minimum(b0, b12.min(axis=2))
        best = np.argmax(worst, axis=1)
        rows = np.arange(len(q))
        face = cand[rows, best]
        b = np.column_stack([b0[rows, best], b12[rows, best]])
        return face, b

    def point(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Draped points and unit normals at uv points."""
        face, b = self.locate(q)
        idx = self.faces[face]
        pts = np.einsum("ni,nij->nj", b, self.vertices[idx])
        nrm = np.einsum("ni,nij->nj", b, self.vn[idx])
        return pts, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)

    def tangent(self, q: np.ndarray, d_uv: np.ndarray) -> np.ndarray:
        """Unit 3D tangent of the uv direction ``d_uv`` at uv point(s) ``q``."""
        face, _b = self.locate(q)
        t = np.einsum("nij,nj->ni", self.jac[face], np.broadcast_to(d_uv, (len(face), 2)))
        return t / np.linalg.norm(t, axis=1, keepdims=True)


def circle_radius(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Radius of the circle through three points (inf when they are collinear)."""
    ab, bc, ca = norm(b - a), norm(c - b), norm(a - c)
    cross = norm(cross3(b - a, c - a))
    return float("inf") if cross < 1e-9 * max(ab * ca, 1e-12) else float(ab * bc * ca / (2.0 * cross))
