"""Exact distances between oriented boxes and triangles, vectorised over pairs (numpy, metres).

Every mesh of the rig is a box (``core.motion.rig``), the table's top is a box and the tool is a
triangle mesh, so two primitives cover every pair. For two disjoint convex polytopes a closest pair of
points can always be taken with one point a vertex of one polytope, or both points on edges; so the
distance is the least of vertex-to-solid distances both ways and edge-to-edge distances, which are exact
in closed form (clamping in the box's frame, Ericson's segment-segment and point-triangle). Overlap is
decided by the separating axis test (15 axes for two boxes, 13 for a box and a triangle) and gives 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: corners of the unit cube (±1) and its 12 edges as corner index pairs
_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if np.sum(_SIGNS[i] != _SIGNS[j]) == 1])
_EPS = 1e-12


@dataclass(frozen=True, eq=False)
class Boxes:
    """N oriented boxes: centres (N, 3), axes (N, 3, 3) with unit columns, half extents (N, 3)."""

    centre: np.ndarray
    axes: np.ndarray
    half: np.ndarray

    def __len__(self) -> int:
        return len(self.centre)

    @classmethod
    def of(cls, lo: np.ndarray, hi: np.ndarray, frames: np.ndarray) -> Boxes:
        """Boxes ``lo``..``hi`` (N, 3) modelled in ``frames`` (N, 4, 4; a frame may scale its axes)."""
        lo, hi, frames = np.asarray(lo, float), np.asarray(hi, float), np.asarray(frames, float)
        centre = np.einsum("nij,nj->ni", frames[:, :3, :3], (lo + hi) / 2) + frames[:, :3, 3]
        cols = frames[:, :3, :3]
        scale = np.linalg.norm(cols, axis=1)  # (N, 3): the length of each column
        return cls(centre, cols / scale[:, None, :], (hi - lo) / 2 * scale)

    def take(self, idx) -> Boxes:
        return Boxes(self.centre[idx], self.axes[idx], self.half[idx])

    @property
    def radius(self) -> np.ndarray:
        """Radius of each box's circumscribed sphere about its centre."""
        return np.linalg.norm(self.half, axis=1)

    def corners(self) -> np.ndarray:
        """(N, 8, 3) the corners."""
        return self.centre[:, None, :] + np.einsum(
            "nij,nkj->nki", self.axes, _SIGNS[None] * self.half[:, None, :]
        )


def point_box(p: np.ndarray, boxes: Boxes) -> np.ndarray:
    """Distance of points ``p`` (N, K, 3) to the solid boxes (N): 0 inside."""
    local = np.einsum("nij,nki->nkj", boxes.axes, p - boxes.centre[:, None, :])
    out = np.maximum(np.abs(local) - boxes.half[:, None, :], 0.0)
    return np.linalg.norm(out, axis=-1)


def segment_segment(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance between segments p1-q1 and p2-q2 (arrays of shape (..., 3)); Ericson, 5.1.9."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    a_ = np.maximum(a, _EPS)
    e_ = np.maximum(e, _EPS)
    denom = a * e - b * b
    s = np.where(
        denom > _EPS * np.maximum(a * e, _EPS), np.clip((b * f - c * e) / np.maximum(denom, _EPS), 0, 1), 0.0
    )
    t = (b * s + f) / e_
    low, high = t < 0, t > 1
    s = np.where(low, np.clip(-c / a_, 0, 1), np.where(high, np.clip((b - c) / a_, 0, 1), s))
    t = np.clip(t, 0, 1)
    gap = p1 + d1 * s[..., None] - (p2 + d2 * t[..., None])
    return np.linalg.norm(gap, axis=-1)


def boxes_overlap(a: Boxes, b: Boxes) -> np.ndarray:
    """(N,) True where box a[i] and b[i] intersect (separating axis test, 15 axes at once)."""
    ea, eb = np.swapaxes(a.axes, 1, 2), np.swapaxes(b.axes, 1, 2)  # (N, 3, 3): rows are the axes
    cross = np.cross(ea[:, :, None, :], eb[:, None, :, :]).reshape(len(a), 9, 3)
    axes = np.concatenate([ea, eb, cross], axis=1)  # (N, 15, 3)
    norm = np.linalg.norm(axes, axis=2)
    ok = norm > 1e-9
    u = axes / np.where(ok, norm, 1.0)[..., None]
    ra = np.einsum("nj,nkj->nk", a.half, np.abs(np.einsum("nij,nki->nkj", a.axes, u)))
    rb = np.einsum("nj,nkj->nk", b.half, np.abs(np.einsum("nij,nki->nkj", b.axes, u)))
    t = np.abs(np.einsum("ni,nki->nk", b.centre - a.centre, u))
    return ~np.any(ok & (t > ra + rb), axis=1)


def box_box(a: Boxes, b: Boxes) -> np.ndarray:
    """(N,) exact distance between solid boxes a[i] and b[i] (0 where they intersect)."""
    if len(a) == 0:
        return np.zeros(0)
    ca, cb = a.corners(), b.corners()
    d = np.minimum(point_box(ca, b).min(axis=1), point_box(cb, a).min(axis=1))
    ea = ca[:, _EDGES]  # (N, 12, 2, 3)
    eb = cb[:, _EDGES]
    ee = segment_segment(ea[:, :, None, 0], ea[:, :, None, 1], eb[:, None, :, 0], eb[:, None, :, 1]).reshape(
        len(a), -1
    )
    d = np.minimum(d, ee.min(axis=1))
    return np.where(boxes_overlap(a, b), 0.0, d)


def point_triangle(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Distance of points ``p`` (N, K, 3) to triangles ``tri`` (N, 3, 3): the foot on the plane where
    it falls inside, else the nearest of the three edges."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n, axis=1)
    n = n / np.maximum(nn, _EPS)[:, None]
    rel = p - a[:, None]
    h = np.einsum("nki,ni->nk", rel, n)
    foot = p - h[..., None] * n[:, None]
    inside = np.ones(h.shape, bool)
    for u, v in ((a, b), (b, c), (c, a)):
        side = np.einsum("ni,nki->nk", np.cross(v - u, n), foot - u[:, None])
        inside &= side <= 0
    inside &= (nn > _EPS)[:, None]
    edge = np.minimum.reduce([_point_segment(p, u[:, None], v[:, None]) for u, v in ((a, b), (b, c), (c, a))])
    return np.where(inside, np.abs(h), edge)


def _point_segment(p: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    d = v - u
    t = np.clip(np.einsum("...i,...i", p - u, d) / np.maximum(np.einsum("...i,...i", d, d), _EPS), 0, 1)
    return np.linalg.norm(p - (u + d * t[..., None]), axis=-1)


def box_triangle_overlap(b: Boxes, tri: np.ndarray) -> np.ndarray:
    """(N,) True where box b[i] and triangle tri[i] intersect (separating axis test, 13 axes)."""
    edges = [tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]]
    axes = [b.axes[:, :, k] for k in range(3)] + [np.cross(edges[0], edges[1])]
    axes += [np.cross(b.axes[:, :, k], e) for k in range(3) for e in edges]
    rel = tri - b.centre[:, None]
    separated = np.zeros(len(b), bool)
    for ax in axes:
        norm = np.linalg.norm(ax, axis=1)
        ok = norm > 1e-12
        u = ax / np.where(ok, norm, 1.0)[:, None]
        r = np.sum(b.half * np.abs(np.einsum("nij,ni->nj", b.axes, u)), axis=1)
        proj = np.einsum("nki,ni->nk", rel, u)
        separated |= ok & ((proj.min(axis=1) > r) | (proj.max(axis=1) < -r))
    return ~separated


def box_triangle_bounds(b: Boxes, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) lower and upper bounds of the distance between box b[i] and triangle tri[i], from one
    projection of the vertices into the box's frame. Lower: along each of the box's axes the box's and
    the triangle's intervals are at least a gap apart, and any two points differ by at least the gaps
    on three orthogonal axes, so the gaps' norm bounds the distance; the gap along the triangle's normal
    bounds it too. Upper: the nearest vertex's distance to the box."""
    local = np.einsum("nij,nki->nkj", b.axes, tri - b.centre[:, None, :])  # (N, 3 vertices, 3 axes)
    upper = np.linalg.norm(np.maximum(np.abs(local) - b.half[:, None, :], 0.0), axis=-1).min(axis=1)
    gaps = np.maximum(np.maximum(local.min(axis=1) - b.half, -b.half - local.max(axis=1)), 0.0)
    normal = np.cross(local[:, 1] - local[:, 0], local[:, 2] - local[:, 0])  # in the box's frame
    length = np.linalg.norm(normal, axis=1)
    unit = normal / np.maximum(length, _EPS)[:, None]
    reach = np.sum(b.half * np.abs(unit), axis=1)
    along = np.where(
        length > _EPS, np.maximum(np.abs(np.einsum("ni,ni->n", local[:, 0], unit)) - reach, 0.0), 0.0
    )
    return np.maximum(np.linalg.norm(gaps, axis=1), along), upper


_TRI_EDGES = np.array([(0, 1), (1, 2), (2, 0)])


def box_triangle(b: Boxes, tri: np.ndarray) -> np.ndarray:
    """(N,) exact distance between solid box b[i] and triangle tri[i] (0 where they intersect)."""
    if len(b) == 0:
        return np.zeros(0)
    cb = b.corners()
    d = np.minimum(point_triangle(cb, tri).min(axis=1), point_box(tri, b).min(axis=1))
    eb = cb[:, _EDGES]
    et = tri[:, _TRI_EDGES]  # (N, 3, 2, 3)
    ee = segment_segment(eb[:, :, None, 0], eb[:, :, None, 1], et[:, None, :, 0], et[:, None, :, 1])
    d = np.minimum(d, ee.reshape(len(b), -1).min(axis=1))
    return np.where(box_triangle_overlap(b, tri), 0.0, d)
