"""Dependency matrix of plies: which ply lies over which in the tool, and the orders it allows.

Overlap is judged on the draped surfaces: candidate pairs come from an STRtree of the plies' 3D
bounding boxes (never all pairs of meshes), then the smaller ply's outline is carried into the larger
ply's flat-pattern chart through the larger mesh (nearest face, its linear uv map) and intersected
with the larger ply's outline shrunk by ``touch_mm``, so plies that merely touch at an edge do not
depend on each other. Which of the two lies on top comes from the plybook sequence or, with
``stacking="offset"``, from the measured surface offset between them (the sequence still decides
where the offset is too small to tell, below a quarter ply thickness).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import networkx as nx
import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

from ..base.errors import InputError
from ..geometry.measures import face_normals
from .partial_order import levels

TOUCH_MM = 3.0  # overlaps narrower than this are edge contact
MIN_OVERLAP_MM2 = 100.0
GAP_MM = 10.0  # surfaces farther apart than this (beyond the stack) do not overlap


@dataclass(frozen=True, eq=False)
class Surface:
    """What the overlap test needs of one ply."""

    id: str
    sequence: int
    thickness_mm: float
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    outline: Polygon
    boundary: np.ndarray
    holes: tuple[np.ndarray, ...] = ()


class _Chart:
    """Map world points near a ply's mesh into its flat-pattern coordinates."""

    def __init__(self, s: Surface) -> None:
        v, f, uv = s.vertices, s.faces, s.uv
        self.n, _a = face_normals(v, f, uv)
        self.c = v[f].mean(axis=1)
        self.cuv = uv[f].mean(axis=1)
        e_xyz = np.stack([v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]], axis=2)  # (M,3,2)
        e_uv = np.stack([uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]], axis=2)  # (M,2,2)
        # uv = cuv + E_uv (E_xyz^T E_xyz)^-1 E_xyz^T (p - c): the face's own affine map, extended off-plane
        gram = np.einsum("mki,mkj->mij", e_xyz, e_xyz)
        det = gram[:, 0, 0] * gram[:, 1, 1] - gram[:, 0, 1] * gram[:, 1, 0]
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        g = (
            np.stack(
                [np.stack([gram[:, 1, 1], -gram[:, 0, 1]], 1), np.stack([-gram[:, 1, 0], gram[:, 0, 0]], 1)],
                1,
            )
            / det[:, None, None]
        )
        self.m = np.einsum("mij,mjk,mlk->mil", e_uv, g, e_xyz)  # (M,2,3)
        self.tree = cKDTree(self.c)
        self.outline = s.outline
        self._cores: dict[float, Polygon] = {}

    def core(self, touch_mm: float) -> Polygon:
        """The ply's outline shrunk by ``touch_mm``, once per ply (each ply meets several others)."""
        if touch_mm not in self._cores:
            self._cores[touch_mm] = self.outline.buffer(-touch_mm)
        return self._cores[touch_mm]

    def map(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _d, k = self.tree.query(p)
        rel = p - self.c[k]
        return self.cuv[k] + np.einsum("nij,nj->ni", self.m[k], rel), np.einsum("ni,ni->n", self.n[k], rel)


@dataclass(frozen=True)
class Overlap:
    lower: str
    upper: str
    area_mm2: float
    offset_mm: float  # signed distance of the upper ply above the lower, measured in the overlap


def _boxes(surfaces: list[Surface], pad: float) -> np.ndarray:
    lo = np.array([s.vertices.min(axis=0) for s in surfaces]) - pad
    hi = np.array([s.vertices.max(axis=0) for s in surfaces]) + pad
    return np.hstack([lo, hi])


def candidate_pairs(surfaces: list[Surface], pad: float = GAP_MM) -> list[tuple[int, int]]:
    """Pairs whose padded 3D boxes meet: STRtree on the XY boxes, then the Z intervals."""
    b = _boxes(surfaces, pad)
    tree = shapely.STRtree(shapely.box(b[:, 0], b[:, 1], b[:, 3], b[:, 4]))
    src, dst = tree.query(shapely.box(b[:, 0], b[:, 1], b[:, 3], b[:, 4]), predicate="intersects")
    keep = (src < dst) & (b[src, 2] <= b[dst, 5]) & (b[dst, 2] <= b[src, 5])
    return sorted(zip(src[keep].tolist(), dst[keep].tolist(), strict=True))


def _chart(charts: dict[str, _Chart], s: Surface) -> _Chart:
    if s.id not in charts:
        charts[s.id] = _Chart(s)
    return charts[s.id]


def _offset(small: Surface, big: Surface, big_core: Polygon, charts: dict[str, _Chart]) -> float:
    """Height of ``small`` above ``big`` in their overlap, free of the meshes' chord sag.

    Each mesh's vertices lie on its surface while its faces cut below a convex surface, so measuring
    one mesh's vertices against the other's faces is biased upwards by the faces' sag. Measuring both
    ways and halving the difference cancels that bias (to the difference of the two meshes' sags).
    """
    up_uv, up = _chart(charts, big).map(small.vertices)
    on_big = shapely.contains_xy(big_core, up_uv[:, 0], up_uv[:, 1])
    down_uv, down = _chart(charts, small).map(big.vertices)
    small_core = _chart(charts, small).core(TOUCH_MM)
    on_small = (
        shapely.contains_xy(small_core, down_uv[:, 0], down_uv[:, 1]) if not small_core.is_empty else []
    )
    if not np.any(on_big) or not np.any(on_small):
        return float(np.median(up[on_big])) if np.any(on_big) else -float(np.median(down[on_small]))
    return 0.5 * (float(np.median(up[on_big])) - float(np.median(down[on_small])))


def overlap(
    a: Surface,
    b: Surface,
    charts: dict[str, _Chart],
    stacking: str = "sequence",
    touch_mm: float = TOUCH_MM,
    min_area_mm2: float = MIN_OVERLAP_MM2,
) -> Overlap | None:
    """Overlap of two plies on the tool, or None if they are apart or only touch."""
    big, small = (a, b) if a.outline.area >= b.outline.area else (b, a)
    chart = _chart(charts, big)
    ring_uv, dist = chart.map(small.vertices[small.boundary])
    holes_uv = [chart.map(small.vertices[h])[0] for h in small.holes]
    poly = shapely.make_valid(Polygon(ring_uv, holes_uv))
    core = chart.core(touch_mm)
    area = float(core.intersection(poly).area) if not core.is_empty else 0.0
    if area < min_area_mm2:
        return None
    inside = shapely.contains_xy(core, ring_uv[:, 0], ring_uv[:, 1])
    if inside.any():
        d = float(np.median(dist[inside]))
    else:  # the big ply lies within the small one: measure from the small ply instead
        other = _chart(charts, small)
        _uv, back = other.map(big.vertices[big.boundary])
        d = -float(np.median(back))
    if abs(d) > GAP_MM + a.thickness_mm + b.thickness_mm:
        return None
    if stacking == "offset":
        d = _offset(small, big, core, charts)
    resolvable = abs(d) >= max(0.05, 0.25 * min(a.thickness_mm, b.thickness_mm))
    small_on_top = d > 0 if stacking == "offset" and resolvable else small.sequence > big.sequence
    lower, upper = (big, small) if small_on_top else (small, big)
    return Overlap(lower.id, upper.id, area, d if small_on_top else -d)


@dataclass(frozen=True, eq=False)
class DependencyGraph:
    """``pairs`` = the dependency matrix (lower, upper); hull, reduction and immediate successors.

    The derived relations are kept as boolean matrices (row = before, column = after, plybook order)
    and turned into id pairs only when asked for: ``immediate`` alone has ~n²/2 pairs.
    """

    plies: tuple[str, ...]
    pairs: tuple[tuple[str, str], ...]
    overlaps: tuple[Overlap, ...]
    hull_matrix: np.ndarray
    reduction_matrix: np.ndarray

    @cached_property
    def immediate_matrix(self) -> np.ndarray:
        """b may directly follow a iff b is not below a and nothing must lie between them."""
        h, r = self.hull_matrix, self.reduction_matrix
        return ~np.eye(len(self.plies), dtype=bool) & ~h.T & (~h | r)

    def _pairs(self, m: np.ndarray) -> tuple[tuple[str, str], ...]:
        a, b = np.nonzero(m)
        ids = self.plies
        return tuple((ids[x], ids[y]) for x, y in zip(a.tolist(), b.tolist(), strict=True))

    @cached_property
    def hull(self) -> tuple[tuple[str, str], ...]:
        return self._pairs(self.hull_matrix)

    @cached_property
    def reduction(self) -> tuple[tuple[str, str], ...]:
        return self._pairs(self.reduction_matrix)

    @cached_property
    def immediate(self) -> tuple[tuple[str, str], ...]:
        return self._pairs(self.immediate_matrix)

    def matrix(self) -> np.ndarray:
        idx = {p: k for k, p in enumerate(self.plies)}
        m = np.zeros((len(self.plies),) * 2, bool)
        for a, b in self.pairs:
            m[idx[a], idx[b]] = True
        return m

    def levels(self) -> dict[str, int]:
        """Stacking level: 0 for plies on the bare tool, else 1 + the highest level below."""
        preds: dict[str, list[str]] = {p: [] for p in self.plies}
        for a, b in self.pairs:
            preds[b].append(a)
        return levels(self.plies, preds.__getitem__)


def dependencies(surfaces: list[Surface], stacking: str = "sequence") -> DependencyGraph:
    """Build the dependency matrix and its derived relations; a cycle is an InputError listing it."""
    if stacking not in ("sequence", "offset"):
        raise InputError(f"unknown stacking rule {stacking!r} (use sequence or offset)")
    charts: dict[str, _Chart] = {}
    found = []
    for i, j in candidate_pairs(surfaces):
        ov = overlap(surfaces[i], surfaces[j], charts, stacking)
        if ov is not None:
            found.append(ov)
    order = {s.id: k for k, s in enumerate(surfaces)}
    found.sort(key=lambda o: (order[o.lower], order[o.upper]))
    ids = tuple(s.id for s in surfaces)
    g = nx.DiGraph()
    g.add_nodes_from(ids)
    g.add_edges_from((o.lower, o.upper) for o in found)
    try:
        cycle = nx.find_cycle(g)
    except nx.NetworkXNoCycle:
        cycle = None
    if cycle:
        path = " -> ".join([cycle[0][0], *(e[1] for e in cycle)])
        raise InputError(f"cyclic stacking: {path} (each lies over the next)")
    n = len(ids)
    hull_g = nx.transitive_closure_dag(g)
    red_g = nx.transitive_reduction(g)
    h = np.zeros((n, n), bool)
    r = np.zeros((n, n), bool)
    for a, b in hull_g.edges:
        h[order[a], order[b]] = True
    for a, b in red_g.edges:
        r[order[a], order[b]] = True
    return DependencyGraph(ids, tuple((o.lower, o.upper) for o in found), tuple(found), h, r)
