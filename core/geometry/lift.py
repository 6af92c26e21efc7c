"""Plies draped on the bare mould are lifted by the stack below them.

Draping tools export every ply on the mould surface itself; laid up, a ply rests on the plies below.
The analysis (stacking by offset, dependencies) and the simulation need the stacked shape, so a
plybook whose overlapping plies all coincide with each other is lifted here (``"lift": "auto"``,
the default; ``"none"`` keeps the meshes as given). A plybook whose plies already stand off each
other (by at least a quarter ply thickness where they overlap) is left as it is.

Rule, per vertex, in plybook sequence: the ply's underside is the highest top of the plies below that
cover the vertex (0 on the bare mould), and its mid-plane is lifted by underside + half its
thickness along the tool normal. A ply running off the edge of a ply below therefore steps down
over one edge of its mesh (a ramp as long as its mesh spacing), and where plies below overlap each
other the thickest stack counts.

Speed (issue 23): only the vertices that a lower ply may cover are projected onto it (see
:class:`Footprint`); the others could only be found uncovered by the exact projection, so the result is
the same, and a 500-ply plybook no longer spends minutes projecting vertices far off each ply below.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .surface import TriSurface

#: a vertex is covered by a lower ply when its closest point there is this near along the surface (mm)
COVER_MM = 0.5
#: vertices per pair used to tell whether the plybook is on the bare mould
PROBES = 200
#: bounding boxes closer than this are taken to overlap (mm)
PAD_MM = 5.0
#: slack on the footprint bound for rounding (mm), far above float error and far below a mesh spacing
_SLACK_MM = 1e-3


@dataclasses.dataclass(frozen=True)
class Footprint:
    """A ply's surface seen along its mean normal ``m``: the 2D box of its vertices in a plane normal to
    ``m`` and ``sigma``, the largest sine between a face normal and ``m``.

    Why it is a safe filter: a point ``p`` covered by the ply has its closest point ``q`` on a face with
    unit normal ``n``, ``p - q = h n + t`` with ``|t| < COVER_MM`` and ``|h| <= |p - q|``. Projected onto
    the plane, ``|P(p) - P(q)| <= |h| sigma + |t|``, and ``P(q)`` lies in the box. The exact projection's
    ``|p - q|`` is at most the distance to the nearest face centroid (that face is always a candidate), so
    a point whose box distance exceeds ``that * sigma + COVER_MM`` cannot be covered.
    """

    basis: np.ndarray  # (2, 3): two unit vectors normal to m
    lo: np.ndarray  # (2,)
    hi: np.ndarray  # (2,)
    sigma: float

    @staticmethod
    def of(surf: TriSurface) -> Footprint:
        m = (surf.normals * surf.area[:, None]).sum(axis=0)
        m = m / np.linalg.norm(m) if np.linalg.norm(m) > 1e-12 else np.array([0.0, 0.0, 1.0])
        u = np.cross(m, [1.0, 0.0, 0.0] if abs(m[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        basis = np.vstack([u, np.cross(m, u)])
        uv = surf.tri.reshape(-1, 3) @ basis.T
        sigma = float(np.sqrt(np.maximum(1.0 - (surf.normals @ m) ** 2, 0.0)).max(initial=0.0))
        return Footprint(
            basis, uv.min(axis=0, initial=np.inf), uv.max(axis=0, initial=-np.inf), min(sigma, 1.0)
        )

    def may_cover(self, surf: TriSurface, pts: np.ndarray) -> np.ndarray:
        """Which ``pts`` the exact projection onto ``surf`` (this footprint's) might find covered."""
        if not len(surf.centroids):
            return np.zeros(len(pts), bool)
        d_ub, _ = surf.tree.query(pts, k=1)
        uv = pts @ self.basis.T
        gap = np.linalg.norm(np.maximum(np.maximum(self.lo - uv, uv - self.hi), 0.0), axis=1)
        return gap <= d_ub * self.sigma + COVER_MM + _SLACK_MM


def _covered(
    surf: TriSurface, fp: Footprint, pts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The indices of ``pts`` that ``surf`` covers, with their closest points, faces and heights there.

    Only the points the footprint lets through are projected; the projection of a point does not depend
    on the others projected with it, so these are the exact projection's answers.
    """
    near = np.flatnonzero(fp.may_cover(surf, pts))
    if not len(near):
        return near, np.zeros((0, 3)), np.zeros(0, int), np.zeros(0)
    sub = pts[near]
    q, face, h = surf.project(sub)
    along = np.sqrt(np.maximum(np.einsum("ij,ij->i", sub - q, sub - q) - h * h, 0.0))
    cov = along < COVER_MM
    return near[cov], q[cov], face[cov], h[cov]


def _bboxes(plies: Sequence) -> tuple[np.ndarray, np.ndarray]:
    return np.array([p.vertices.min(0) for p in plies]), np.array([p.vertices.max(0) for p in plies])


def _below(a: int, order: list[int], lo: np.ndarray, hi: np.ndarray) -> list[int]:
    """The plies before ``order[a]`` in sequence whose boxes (padded) overlap its box, in sequence."""
    i, earlier = order[a], np.asarray(order[:a], int)
    if not len(earlier):
        return []
    hit = np.all(lo[i] - PAD_MM <= hi[earlier], axis=1) & np.all(lo[earlier] - PAD_MM <= hi[i], axis=1)
    return [int(j) for j in earlier[hit]]


def _probes(n: int) -> np.ndarray:
    """Indices of the ``PROBES`` (or fewer) vertices of an ``n``-vertex ply the bare-mould test uses."""
    return np.unique(np.linspace(0, n - 1, min(n, PROBES)).astype(int))


def _pair_verdict(p, q, s_p: TriSurface, fp_p: Footprint, h: np.ndarray) -> bool | None:
    """The bare-mould test of one pair, upper ply ``p`` over lower ``q``: None when they do not overlap on
    the surface, else whether they coincide (within a quarter thickness). ``h``: the heights of ``p``'s
    probe vertices covered by ``q`` (the probes' answers of :func:`_covered`, in probe order).

    The offset is measured both ways (upper over lower, lower over upper) and halved, so that the chord
    sag of each mesh's faces under a convex surface cancels.
    """
    if len(h) < 3 or np.median(np.abs(h)) > 2.0 * (p.thickness_mm + q.thickness_mm) + 1.0:
        return None  # not overlapping on the surface
    _c2, _q2, _f2, h_q = _covered(s_p, fp_p, q.vertices[_probes(len(q.vertices))])
    if len(h_q) < 3:
        return None
    offset = (float(np.median(h)) - float(np.median(h_q))) / 2
    return abs(offset) < 0.25 * min(p.thickness_mm, q.thickness_mm)


def _probe_heights(cov: np.ndarray, h: np.ndarray, probes: np.ndarray) -> np.ndarray:
    """The heights of the covered ``probes`` out of a projection of every vertex (``cov`` ascending): a
    point's projection does not depend on the others projected with it, so these equal the probes' own."""
    return h[np.isin(cov, probes, assume_unique=True)]


def is_on_bare_mould(
    plies: Sequence, surfaces: list[TriSurface], footprints: list[Footprint] | None = None
) -> bool:
    """True when some plies overlap and every overlapping pair coincides (within a quarter thickness)."""
    fps = footprints if footprints is not None else [Footprint.of(s) for s in surfaces]
    lo, hi = _bboxes(plies)
    seen = False
    order = sorted(range(len(plies)), key=lambda k: plies[k].sequence)
    for a, i in enumerate(order):
        for j in _below(a, order, lo, hi):
            p = plies[i]
            _c, _q, _f, h = _covered(surfaces[j], fps[j], p.vertices[_probes(len(p.vertices))])
            verdict = _pair_verdict(p, plies[j], surfaces[i], fps[i], h)
            if verdict is False:
                return False
            seen = seen or verdict is True
    return seen


def lift_plies(plies: Sequence, tool: TriSurface) -> tuple:
    """The plies lifted by the stack below (see the module rule), as new Ply objects.

    The bare-mould test (:func:`is_on_bare_mould`) runs inside the lift's own pass: each pair's upper
    probes are read from the lift's projection of every vertex instead of being projected again, and the
    plies come back unchanged at the first pair that does not coincide, or when none overlaps.
    """
    surfaces = [TriSurface(p.vertices, p.faces) for p in plies]
    fps = [Footprint.of(s) for s in surfaces]
    lo, hi = _bboxes(plies)
    order = sorted(range(len(plies)), key=lambda k: plies[k].sequence)
    tops: dict[int, np.ndarray] = {}
    unders: dict[int, np.ndarray] = {}
    seen = False
    for a, i in enumerate(order):
        p = plies[i]
        probes = _probes(len(p.vertices))
        under = np.zeros(len(p.vertices))
        for j in _below(a, order, lo, hi):
            cov, q, face, h = _covered(surfaces[j], fps[j], p.vertices)
            verdict = _pair_verdict(p, plies[j], surfaces[i], fps[i], _probe_heights(cov, h, probes))
            if verdict is False:
                return tuple(plies)
            seen = seen or verdict is True
            if not len(cov):
                continue
            tri = surfaces[j].vertices[surfaces[j].faces[face]]
            w = _barycentric(tri, q)
            top_j = np.einsum("ij,ij->i", w, tops[j][surfaces[j].faces[face]])
            under[cov] = np.maximum(under[cov], top_j)
        tops[i] = under + p.thickness_mm
        unders[i] = under
    if not seen:
        return tuple(plies)
    out = list(plies)
    for i, under in unders.items():
        p = plies[i]
        _q, f, _h = tool.project(p.vertices)
        out[i] = dataclasses.replace(
            p, vertices=p.vertices + (under + p.thickness_mm / 2)[:, None] * tool.normals[f]
        )
    return tuple(out)


def _barycentric(tri: np.ndarray, p: np.ndarray) -> np.ndarray:
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
    den = np.where(np.abs(d00 * d11 - d01 * d01) > 1e-18, d00 * d11 - d01 * d01, 1e-18)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.clip(np.column_stack([1 - v - w, v, w]), 0.0, 1.0)
