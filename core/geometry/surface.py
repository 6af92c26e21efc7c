"""A triangulated surface with a working side: closest points, signed heights, outward normals.

Used to tell which side of a ply the gripper touches (its normals must point away from the mould),
to catch plies in another frame than the tool, and by the kinematic draping that walks on the tool.
Closest points are exact (point-triangle) among the faces whose centroids are nearest, on a copy of
the mesh refined so that no edge is longer than ``edge_mm`` (coarser where that would pass
MAX_REFINED_FACES: see ``refinement_edge``).
"""

from __future__ import annotations

import hashlib

import numpy as np
from scipy.spatial import cKDTree


def orient_outward(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Consistently wound copy whose normals point to the working side of the mould.

    A closed mesh (a solid from STEP) gets outward normals; an open one (a sheet) is wound
    consistently and turned so that its area-weighted mean normal points up (+Z): a mould is laid up
    from above. Returns ``(vertices, faces)``.
    """
    import trimesh

    m = trimesh.Trimesh(vertices, faces, process=True, validate=True)
    trimesh.repair.fix_winding(m)
    if m.is_watertight:
        trimesh.repair.fix_inversion(m)
    elif float((m.face_normals * m.area_faces[:, None]).sum(axis=0)[2]) < 0:
        m.invert()
    return np.asarray(m.vertices, float), np.asarray(m.faces, int)


#: the most triangles the refinement may make (about 0.5 GB of arrays and proximity structures): a mesh
#: of a few very long triangles would otherwise split 4**10 times each and exhaust the memory
MAX_REFINED_FACES = 4_000_000


def _longest_edges(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = np.asarray(vertices, float)[np.asarray(faces, int)]
    return np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)


def _split_bound(longest: np.ndarray, edge_mm: float) -> int:
    with np.errstate(divide="ignore", invalid="ignore"):
        splits = np.ceil(np.log2(np.maximum(longest, 1e-300) / edge_mm))
    splits = np.clip(np.nan_to_num(splits, nan=10.0, posinf=10.0), 0, 10).astype(int)
    return int(np.sum(4.0**splits))


def refined_faces(vertices: np.ndarray, faces: np.ndarray, edge_mm: float) -> int:
    """An upper bound of the triangles ``trimesh.remesh.subdivide_to_size(..., max_edge=edge_mm,
    max_iter=10)`` makes: a split halves every edge of a face into four, so a face whose longest edge is L
    needs at most ceil(log2(L / edge_mm)) splits (at most 10) and becomes at most 4 ** that many."""
    return _split_bound(_longest_edges(vertices, faces), edge_mm)


def refinement_edge(vertices: np.ndarray, faces: np.ndarray, edge_mm: float) -> float:
    """``edge_mm``, doubled until the refined mesh stays within MAX_REFINED_FACES triangles.

    Closest points are exact at any refinement (``TriSurface.project``); the refinement only keeps the
    candidate search narrow. So a tool too large to refine to ``edge_mm`` within the memory budget (an
    80 m blade mould) is refined more coarsely rather than refused, and a few very long triangles
    cannot split 4**10 times each.
    """
    longest = _longest_edges(vertices, faces)
    top = float(longest.max(initial=0.0))
    while edge_mm < top and _split_bound(longest, edge_mm) > MAX_REFINED_FACES:
        edge_mm *= 2.0
    return edge_mm


class TriSurface:
    def __init__(self, vertices: np.ndarray, faces: np.ndarray, edge_mm: float | None = None) -> None:
        self._given = (np.asarray(vertices, float), np.asarray(faces, int))  # before refining: its open
        self._open_edges: np.ndarray | None = None  # edges are the tool's (refining adds T-junctions)
        if edge_mm is not None:
            import trimesh

            edge_mm = refinement_edge(self._given[0], self._given[1], edge_mm)
            vertices, faces = trimesh.remesh.subdivide_to_size(vertices, faces, max_edge=edge_mm, max_iter=10)
        self.edge_mm = edge_mm
        self.vertices = np.asarray(vertices, float)
        self.faces = np.asarray(faces, int)
        self.tri = self.vertices[self.faces]
        n = np.cross(self.tri[:, 1] - self.tri[:, 0], self.tri[:, 2] - self.tri[:, 0])
        self.area = 0.5 * np.linalg.norm(n, axis=1)
        keep = self.area > 1e-12
        self.tri, self.faces, self.area, n = self.tri[keep], self.faces[keep], self.area[keep], n[keep]
        self.normals = n / (2 * self.area[:, None])
        self.centroids = self.tri.mean(axis=1)
        self.tree = cKDTree(self.centroids)
        self.face_radius = np.linalg.norm(self.tri - self.centroids[:, None], axis=2).max(axis=1, initial=0.0)
        self.radius = float(self.face_radius.max()) if len(self.tri) else 0.0

    def open_edges(self) -> np.ndarray:
        """The surface's open boundary segments (K, 2, 3), once: edges of one face of the mesh as given,
        its vertices merged by position (a triangle soup from STL shares no indices along its seams)."""
        if self._open_edges is None:
            import trimesh

            v, f = self._given
            tri = v[f]
            tri = tri[np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) > 1e-12]
            _u, vid = trimesh.grouping.unique_rows(tri.reshape(-1, 3), digits=6)
            fid = np.asarray(vid, np.int64).reshape(-1, 3)
            e = np.sort(np.vstack([fid[:, [0, 1]], fid[:, [1, 2]], fid[:, [2, 0]]]), axis=1)
            key = e[:, 0] * (int(fid.max(initial=0)) + 1) + e[:, 1]
            _k, inv, count = np.unique(key, return_inverse=True, return_counts=True)
            ends = np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
            self._open_edges = ends[count[inv] == 1]
        return self._open_edges

    def project(self, pts: np.ndarray, k: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest points on the surface, their face index and the signed height of ``pts`` over it.

        Exact: the nearest centroid's face gives an upper bound ``ub`` of the distance, and a face that
        is as close lies within ``ub`` plus its own centroid-vertex distance of the point; only those
        faces (a handful a point, where a fixed ``k`` nearest needed dozens) are measured exactly. Of
        equally close faces the one with the nearest centroid is taken, as a nearest-centroid query
        orders them. ``k`` is kept for callers; the pruning needs no neighbour count.
        """
        del k
        pts = np.atleast_2d(np.asarray(pts, float))
        n = len(pts)
        if n == 0:
            return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0)
        _d0, near = self.tree.query(pts, k=1)
        near = np.asarray(near, np.int64).reshape(n)
        _q0, d_ub = self._closest(near, np.arange(n), pts)
        reach = d_ub * (1.0 + 1e-9) + 1e-9  # rounding: never prune a face that ties the bound
        pi, fi = self._faces_within(pts, (reach + self.radius) * (1.0 + 1e-12))
        cdist = np.linalg.norm(self.centroids[fi] - pts[pi], axis=1)
        keep = cdist - self.face_radius[fi] <= reach[pi]
        pi, fi, cdist = pi[keep], fi[keep], cdist[keep]
        q, dist = self._closest(fi, pi, pts)
        first = _least_per_row(pi, dist, cdist, fi)  # per point: least distance, then nearest centroid
        closest, face = q[first], fi[first]
        height = np.einsum("ij,ij->i", pts - closest, self.normals[face])
        return closest, face, height

    def _faces_within(self, pts: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point, face) pairs of the faces whose centroid lies within ``r`` of each point: fixed-width
        nearest-centroid queries bounded by ``r``, widened for the points whose ball they do not cover."""
        nf = len(self.centroids)
        rows, found = [], []
        todo, k = np.arange(len(pts)), min(16, nf)
        while len(todo):
            d, idx = self.tree.query(pts[todo], k=k, distance_upper_bound=float(r[todo].max()))
            d, idx = d.reshape(len(todo), k), np.asarray(idx, np.int64).reshape(len(todo), k)
            full = d[:, -1] <= r[todo] if k < nf else np.zeros(len(todo), bool)
            hit = d[~full] <= r[todo[~full], None]
            rows.append(np.repeat(todo[~full], hit.sum(axis=1)))
            found.append(idx[~full][hit])
            todo, k = todo[full], min(4 * k, nf)
        return np.concatenate(rows), np.concatenate(found)

    def _closest(self, faces: np.ndarray, rows: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest points on ``faces`` of ``pts[rows]`` (point-triangle pairs) and their distances."""
        import trimesh

        step = 200_000  # bounded memory: ~200k point-triangle pairs at once
        q = np.empty((len(faces), 3))
        for i in range(0, len(faces), step):
            p = pts[rows[i : i + step]]
            q[i : i + step] = trimesh.triangles.closest_point(self.tri[faces[i : i + step]], p)
        dist = np.linalg.norm(q - pts[rows], axis=1)
        return q, dist


def _least_per_row(rows: np.ndarray, dist: np.ndarray, cdist: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Per row (0..n-1, each present), the index of its pair least in (dist, cdist, face): what the first
    of each row in ``np.lexsort((face, cdist, dist, rows))`` is, by three segment minima on the pairs
    grouped by row (a stable sort of one integer key, not four sort passes: 2.6x less at a ply's size).
    ``face`` is unique within a row, so exactly one pair is left in each (a NaN distance loses, as there)."""
    order = np.argsort(rows, kind="stable")
    r, d, c, f = rows[order], dist[order], cdist[order], face[order]
    new = np.r_[True, r[1:] != r[:-1]]
    start, seg = np.flatnonzero(new), np.cumsum(new) - 1
    least = np.fmin.reduceat(d, start)[seg]  # lexsort orders NaN last: the least of the others, if any
    tie = (d == least) | (np.isnan(d) & np.isnan(least))
    c = np.where(tie, c, np.inf)
    tie &= c == np.minimum.reduceat(c, start)[seg]
    f = np.where(tie, f, np.iinfo(np.int64).max)
    tie &= f == np.minimum.reduceat(f, start)[seg]
    return order[tie]


def bends_towards_normal(
    surface: TriSurface, point: np.ndarray, normal: np.ndarray, direction: np.ndarray, half_length: float
) -> bool:
    """Whether ``surface`` curves towards ``normal`` along ``direction`` at ``point`` (concave there).

    A pad pressed on the mould follows it: on a female mould (a trough seen from its working side) its
    ends curl towards the normal, on a male one away from it. The plan gives the bend's radius only
    (``bend_radius_mm``, unsigned); the side is the tool's: the heights of its nearest points at the
    pad's ends over its nearest point at the centre, along ``normal`` (so a stack under the pad, a few
    millimetres over the tool, does not tip it).
    """
    point, normal, direction = (np.asarray(a, float) for a in (point, normal, direction))
    pts = np.vstack([point, point - half_length * direction, point + half_length * direction])
    foot, _face, _h = surface.project(pts)
    return float(np.dot(foot[1:] - foot[0], normal).mean()) > 0.0


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals of a mesh, on the side its winding faces."""
    t = vertices[faces]
    fn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    vn = np.zeros_like(vertices, dtype=float)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)


#: refined working-side surfaces by mesh content (a process loads the same tool again and again: every
#: plybook load of the sample refines the same mould, about 0.4 s each); a few moulds at a time
_OUTWARD: dict[tuple[bytes, float], TriSurface] = {}
_OUTWARD_MAX = 4
_OUTWARD_MAX_FACES = 500_000  # the sample's mould refines to about 160 000


def outward_surface(vertices: np.ndarray, faces: np.ndarray, edge_mm: float) -> TriSurface:
    """``TriSurface(*orient_outward(vertices, faces), edge_mm)``, built once per mesh content and shared
    (its arrays are made read-only, so no caller can change what another one reads)."""
    v, f = np.ascontiguousarray(vertices, float), np.ascontiguousarray(faces, np.int64)
    digest = hashlib.sha256()
    for a in (v, f):
        digest.update(repr(a.shape).encode())
        digest.update(a.tobytes())
    key = (digest.digest(), float(edge_mm))
    surface = _OUTWARD.get(key)
    if surface is None:
        surface = TriSurface(*orient_outward(v, f), edge_mm=edge_mm)
        for name in ("vertices", "faces", "tri", "area", "normals", "centroids", "face_radius"):
            getattr(surface, name).setflags(write=False)
        for a in surface._given:
            a.setflags(write=False)
        if len(surface.faces) > _OUTWARD_MAX_FACES:
            return surface  # a large mould is not kept: four of them would hold gigabytes
        if len(_OUTWARD) >= _OUTWARD_MAX:
            _OUTWARD.pop(next(iter(_OUTWARD)))
        _OUTWARD[key] = surface
    return surface
