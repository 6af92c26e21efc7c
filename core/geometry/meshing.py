"""Triangle meshes of flat patterns: triangulation, boundary loops, outline polygons, OBJ output.

Shared by the plybook loader (plies given as outline + parametric mapping), the sample generator and the
synthetic plybooks, so every ply mesh in the project is built the same way.
"""

from __future__ import annotations

import os
from collections import defaultdict

import numpy as np
import shapely
from scipy.spatial import Delaunay
from shapely.geometry import Polygon

from ..base.atomic import write_text


def triangulate_polygon(poly: Polygon, target_vertices: int = 800) -> tuple[np.ndarray, np.ndarray]:
    """Mesh a flat polygon with a near-regular grid inside and a densified boundary.

    Returns ``(uv (N,2), faces (M,3))`` with counter-clockwise faces. The grid is regular in the
    interior (so discrete curvature is clean there) and the boundary keeps the polygon's corners.
    """
    poly = shapely.remove_repeated_points(poly, 0.01)  # sub-0.01 mm edges would collapse in any file format
    area = poly.area
    # at most ~50,000 grid and ~40,000 boundary points, whatever the ply's size (bounded time and memory)
    h = float(np.clip(np.sqrt(area / max(target_vertices, 16)), 5.0, max(200.0, np.sqrt(area / 50_000))))
    h = max(h, poly.length / 40_000)
    points = len(poly.exterior.coords) + sum(len(r.coords) for r in poly.interiors)
    if points > 2 * poly.length / h + 16:  # an outline far denser than the mesh: simplify it to the mesh's
        simpler = poly.simplify(h / 50, preserve_topology=True)  # resolution (sagitta h/50) first
        if simpler.is_valid and not simpler.is_empty and isinstance(simpler, Polygon):
            poly = simpler
    rings = [poly.exterior, *poly.interiors]
    boundary = []
    for ring in rings:
        coords = np.asarray(ring.coords)[:-1]
        for a, b in zip(coords, np.roll(coords, -1, axis=0), strict=True):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / h)))
            t = np.arange(n)[:, None] / n
            boundary.append(a + t * (b - a))
    boundary_pts = np.vstack(boundary)
    x0, y0, x1, y1 = poly.bounds
    xs = np.arange(x0 + h / 2, x1, h)
    ys = np.arange(y0 + h / 2, y1, h * np.sqrt(3) / 2)
    gx, gy = np.meshgrid(xs, ys)
    gx = gx + (np.arange(len(ys))[:, None] % 2) * h / 2  # hexagonal packing: equilateral triangles
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    if len(grid):
        grid = grid[_farther_inside(poly, grid, 0.45 * h)]
    pts = np.vstack([boundary_pts, grid])
    tri = Delaunay(pts)
    faces = tri.simplices
    cent = pts[faces].mean(axis=1)
    inside = shapely.contains_xy(poly, cent[:, 0], cent[:, 1])
    faces = _ccw(pts, faces[inside])
    faces = faces[signed_uv_areas(pts, faces) > 1e-3 * h * h]  # Delaunay slivers along straight edges
    used = np.unique(faces)
    remap = -np.ones(len(pts), int)
    remap[used] = np.arange(len(used))
    return pts[used], remap[faces]


# How far GEOS's buffer may stray from the exact offset, as a share of the distance: it simplifies its input
# by 1 % of the distance and draws arcs with 16 segments a quadrant (0.12 %); measured at most 0.27 % on
# random, holed and zig-zag polygons. Grid points this close to the offset are left to the buffer itself.
_BUFFER_SLACK = 0.05


def _farther_inside(poly: Polygon, pts: np.ndarray, r: float) -> np.ndarray:
    """Which points lie inside ``poly.buffer(-r)`` (the grid's keep-out band along the rim).

    Answered from exact distances to the rings where they are clear of ``r`` by the buffer's slack, so the
    buffer is built only when a point falls in that band: on a spiky rim (a zig-zag of 5,000 teeth) the
    buffer's offset curves overlap by the hundred and GEOS takes ~35 s for it, while the distances take
    milliseconds. Where the buffer is built it decides every point, as before.
    """
    inside = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    slack = _BUFFER_SLACK * r
    dist = np.full(len(pts), np.inf)
    cand = np.flatnonzero(inside)
    if len(cand):
        segs = _ring_segments(poly)
        tree = shapely.STRtree(segs)
        (which, _seg), near = tree.query_nearest(
            shapely.points(pts[cand]), max_distance=r + slack, return_distance=True, all_matches=False
        )
        dist[cand[which]] = near
    if np.any(inside & (np.abs(dist - r) <= slack)):
        inner = poly.buffer(-r)
        if inner.is_empty:
            return np.zeros(len(pts), bool)
        return shapely.contains_xy(inner, pts[:, 0], pts[:, 1])
    return inside & (dist > r + slack)


def _ring_segments(poly: Polygon) -> np.ndarray:
    """The edges of the polygon's rings, one shapely LineString each."""
    ends = []
    for ring in (poly.exterior, *poly.interiors):
        c = np.asarray(ring.coords)
        ends.append(np.stack([c[:-1], c[1:]], axis=1))
    return shapely.linestrings(np.concatenate(ends))


def _ccw(uv: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    faces = faces.copy()
    flip = cross < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return faces


def signed_uv_areas(uv: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Closed loops of vertex indices along edges used by exactly one face."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    border = uniq[counts == 1]
    nbrs: dict[int, list[int]] = defaultdict(list)
    for a, b in border:
        nbrs[int(a)].append(int(b))
        nbrs[int(b)].append(int(a))
    loops, seen = [], set()
    for start in list(nbrs):
        if start in seen:
            continue
        loop, prev, cur = [start], None, start
        seen.add(start)
        while True:
            nxt = [n for n in nbrs[cur] if n != prev and (n not in seen or (n == start and len(loop) > 2))]
            if not nxt:
                break
            prev, cur = cur, nxt[0]
            if cur == start:
                break
            loop.append(cur)
            seen.add(cur)
        if len(loop) >= 3:
            loops.append(np.array(loop))
    return loops


def outline_loops(uv: np.ndarray, faces: np.ndarray) -> tuple[Polygon, np.ndarray, tuple[np.ndarray, ...]]:
    """Flat-pattern outline (outer ring + holes), the vertex loop of its outer ring and of each hole."""
    loops = boundary_loops(faces)
    if not loops:
        return Polygon(), np.zeros(0, int), ()
    rings = [(abs(Polygon(uv[lp]).area) if len(lp) >= 3 else 0.0, lp) for lp in loops]
    rings.sort(key=lambda r: -r[0])
    outer = rings[0][1]
    holes = tuple(lp for _a, lp in rings[1:] if len(lp) >= 3)
    return Polygon(uv[outer], [uv[h] for h in holes]), outer, holes


def outline_from_mesh(uv: np.ndarray, faces: np.ndarray) -> tuple[Polygon, np.ndarray]:
    """Flat-pattern outline (outer ring + holes) and the vertex loop of its outer ring."""
    poly, outer, _holes = outline_loops(uv, faces)
    return poly, outer


def write_obj(
    path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, comment: str = ""
) -> None:
    """OBJ with one UV per vertex (vt index = v index); UV in flat-pattern millimetres."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines += [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in vertices]
    lines += [f"vt {u:.4f} {v:.4f}" for u, v in uv]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in faces + 1]
    write_text(path, "\n".join(lines) + "\n")
