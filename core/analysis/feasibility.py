"""The feasibility report: every ply without a gripper option and every cell/tool clash, all at once.

A real plybook fails for many reasons together (small plies, dry fabric, reach, a mould standing on
a rail); stopping at the first one makes the user iterate. The analysis collects them here and the
CLI prints one table (``report_table``) before its one-line error.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from ..inputs.cell import Cell, Robot, Table
from . import arm
from .cellfit import Fix

#: the tool mesh is refined to this edge length before the clash tests, so coarse CAD meshes count
SAMPLE_EDGE_MM = 50.0


@dataclass(frozen=True)
class PlyProblem:
    """Why one ply cannot be handled: ``(gripper type | "table" | "reach" | "cell", reason)`` pairs.

    ``needed``: cell changes that must all be made (the table's size, the ply-level reach);
    ``alternatives``: changes of which any one gives the ply an option (a robot's reach refusals).
    """

    ply_id: str
    summary: str  # "500 x 400 mm, double-curved, prepreg"
    reasons: tuple[tuple[str, str], ...]
    needed: tuple[Fix, ...] = ()
    alternatives: tuple[Fix, ...] = ()

    def suggestion(self) -> tuple[Fix, ...]:
        """The smallest cell change that fixes this ply's refusals: every needed one and the smallest
        alternative (none when no refusal is a matter of the cell's dimensions)."""
        best = min((f for f in self.alternatives if f.changes), key=lambda f: f.size_mm, default=None)
        return self.needed + ((best,) if best is not None else ())

    def line(self) -> str:
        by_type: dict[str, list[str]] = {}
        for kind, why in self.reasons:
            by_type.setdefault(kind, [])
            if why not in by_type[kind]:
                by_type[kind].append(why)
        text = "; ".join(f"{k}: {', '.join(v)}" for k, v in by_type.items())
        return f"ply {self.ply_id} ({self.summary}): no gripper of the cell can handle it: {text}"

    def to_json(self) -> dict[str, object]:
        return {
            "id": self.ply_id,
            "summary": self.summary,
            "reasons": [{"gripper_type": k, "reason": r} for k, r in dict.fromkeys(self.reasons)],
            "cell_changes": [c.to_json() for f in self.suggestion() for c in f.changes],
        }


@dataclass(frozen=True)
class Feasibility:
    plies: tuple[PlyProblem, ...] = ()
    cell: tuple[str, ...] = ()  # clashes of tool/table/rails, each one sentence

    @property
    def ok(self) -> bool:
        return not self.plies and not self.cell

    def one_line(self, total: int) -> str:
        parts = []
        if self.cell:
            parts.append("cell/tool: " + "; ".join(self.cell))
        if len(self.plies) == 1 and not self.cell:
            return self.plies[0].line()
        if self.plies:
            parts.append(
                f"{len(self.plies)} of {total} plies have no gripper option ("
                + ", ".join(p.ply_id for p in self.plies)
                + ")"
            )
        return "; ".join(parts)

    def table(self) -> str:
        """One row per (ply, gripper type) with the reasons, then the cell/tool clashes."""
        lines = []
        if self.plies:
            wid = max(8, *(len(p.ply_id) for p in self.plies))
            ws = max(len(p.summary) for p in self.plies)
            head = f"{'ply':<{wid}} {'size, curvature, material':<{ws}} {'gripper':<10} why not"
            lines += ["plies without a gripper option:", head, "-" * len(head)]
            for p in self.plies:
                by_type: dict[str, list[str]] = {}
                for kind, why in p.reasons:
                    by_type.setdefault(kind, [])
                    if why not in by_type[kind]:
                        by_type[kind].append(why)
                first = True
                for kind, whys in by_type.items():
                    lines.append(
                        f"{p.ply_id if first else '':<{wid}} {p.summary if first else '':<{ws}} {kind:<10} "
                        + "; ".join(whys)
                    )
                    first = False
        if self.cell:
            lines += ["cell/tool clashes:", *(f"  {c}" for c in self.cell)]
        return "\n".join(lines)


#: refined tool points by mesh content and edge: a process analyses the same tool again and again (the
#: benchmark's repeats, the add-on's re-analyses, a plan after its analysis), about 0.3 s each
_REFINED: dict[tuple[bytes, float], np.ndarray] = {}
_REFINED_MAX = 4


def refine(vertices: np.ndarray, faces: np.ndarray, edge_mm: float = SAMPLE_EDGE_MM) -> np.ndarray:
    """Points on the mesh no farther apart than ``edge_mm`` (vertices of a subdivided copy), built
    once per mesh content and shared read-only (no caller can change what another one reads)."""
    import trimesh

    v, f = np.asarray(vertices), np.asarray(faces)
    digest = hashlib.sha256()
    for a in (v, f):
        digest.update(f"{a.dtype.str}{a.shape}".encode())
        digest.update(np.ascontiguousarray(a).tobytes())
    key = (digest.digest(), float(edge_mm))
    points = _REFINED.get(key)
    if points is None:
        got, _f = trimesh.remesh.subdivide_to_size(vertices, faces, max_edge=edge_mm, max_iter=8)
        points = np.asarray(got)
        points.setflags(write=False)
        if len(_REFINED) >= _REFINED_MAX:
            _REFINED.pop(next(iter(_REFINED)))
        _REFINED[key] = points
    return points


def _rail_path(robot: Robot, radius: float) -> Polygon:
    axis = robot.axis
    a, b = axis.point(axis.min_mm)[:2], axis.point(axis.max_mm)[:2]
    return _swept(float(a[0]), float(a[1]), float(b[0]), float(b[1]), float(radius))


@lru_cache(maxsize=64)
def _swept(ax: float, ay: float, bx: float, by: float, radius: float) -> Polygon:
    """The rail from (ax, ay) to (bx, by) swept by a base of ``radius``: once per rail, not per ply."""
    a, b = np.array([ax, ay]), np.array([bx, by])
    line = LineString([a, b]) if np.linalg.norm(b - a) > 1e-6 else shapely.Point(a)
    return line.buffer(radius)


def _table_polygon(table: Table) -> Polygon:
    a = np.radians(table.angle_deg)
    d, n = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    c, (lx, ly) = np.asarray(table.center_mm), table.size_mm
    return Polygon([c + sx * lx / 2 * d + sy * ly / 2 * n for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def _x_range(points: np.ndarray) -> str:
    return f"x {points[:, 0].min():.0f}..{points[:, 0].max():.0f} mm"


def _zones(cell: Cell) -> list[tuple[Polygon, float]]:
    """Where ``clashes`` looks: each robot's base path below its shoulder, the table block below its top
    (footprint in x-y, the height a point must be below)."""
    out = []
    for r in cell.robots:
        z0 = float(min(r.axis.point(r.axis.min_mm)[2], r.axis.point(r.axis.max_mm)[2]))
        out.append((_rail_path(r, r.base_radius_mm), z0 + r.base_height_mm))
    return out + [(_table_polygon(cell.table), cell.table.top_mm)]


def tool_clashes(what: str, vertices: np.ndarray, faces: np.ndarray, cell: Cell) -> list[str]:
    """``clashes(what, refine(vertices, faces), cell)``, refining only the faces that can clash.

    A refined point lies in its face (midpoints of midpoints), so its height is no lower than the face's
    lowest vertex and its x-y no farther out than the face's x-y box; a face whose box misses every
    zone's box, or stands wholly above the zone's height, adds no hit. The hits, and so the lines, are
    those of the whole refined tool (every vertex is kept); an 80 m mould refines a few faces, not all.
    """
    v, f = np.asarray(vertices, float), np.asarray(faces, np.int64)
    tri = v[f]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    near = np.zeros(len(f), bool)
    for poly, z_top in _zones(cell):
        x0, y0, x1, y1 = poly.bounds
        near |= (lo[:, 2] < z_top) & (lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1) & (hi[:, 1] >= y0)
    points = refine(v, f[near]) if near.any() else v
    return clashes(what, points, cell)


def clashes(what: str, points: np.ndarray, cell: Cell) -> list[str]:
    """Where ``points`` (world mm) stand in a robot's base path (rail, swept by the base up to the
    shoulder) or inside the table block (floor to top)."""
    out = []
    *paths, (table, _top) = _zones(cell)
    for r, (path, z_top) in zip(cell.robots, paths, strict=True):
        low = points[points[:, 2] < z_top]
        hit = low[shapely.contains_xy(path, low[:, 0], low[:, 1])] if len(low) else low
        if len(hit):
            out.append(
                f"{what} stands in {r.id}'s base path (rail {r.axis.origin_mm[1]:+.0f} mm in y, base radius "
                f"{r.base_radius_mm:.0f} mm, up to z {z_top:.0f} mm) at {_x_range(hit)}"
            )
    low = points[points[:, 2] < cell.table.top_mm]
    hit = low[shapely.contains_xy(table, low[:, 0], low[:, 1])] if len(low) else low
    if len(hit):
        out.append(f"{what} intersects the table (top {cell.table.top_mm:.0f} mm) at {_x_range(hit)}")
    return out


def cell_layout(cell: Cell) -> list[str]:
    """Clashes within the cell itself: the table standing in a robot's base path."""
    table = _table_polygon(cell.table)
    return [
        f"the table stands in {r.id}'s base path (base radius {r.base_radius_mm:.0f} mm)"
        for r in cell.robots
        if table.intersects(_rail_path(r, r.base_radius_mm))
    ]


def beyond_reach(points: np.ndarray, cell: Cell) -> tuple[float, np.ndarray] | None:
    """How far the worst point lies beyond every robot's reach (carriage anywhere), or None."""
    gap = reach_gaps(points, cell)
    k = int(np.argmax(gap))
    return (float(gap[k]), points[k]) if gap[k] > 0 else None


def reach_gaps(points: np.ndarray, cell: Cell) -> np.ndarray:
    """Per point, how far (mm) it lies beyond the nearest robot's reach, carriage anywhere (< 0: within)."""
    gap = np.full(len(points), np.inf)
    for r in cell.robots:
        a, b = r.shoulder(r.axis.min_mm), r.shoulder(r.axis.max_mm)
        ab = b - a
        t = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        d = np.linalg.norm(points - (a + t[:, None] * ab), axis=1) - sphere_mm(r)
        gap = np.minimum(gap, d)
    return gap


def sphere_mm(robot: Robot) -> float:
    """The radius (mm) about the base top outside which ``robot`` touches nothing: ``reach_mm`` for a
    robot sized from it; for a model, the bound of its links (A2's offset from the base top, the wrist
    centre's reach from A2, the flange, the gripper stack and the farthest slot along the bar), so this
    quick check never refuses what the model's IK would reach."""
    m = robot.model
    if m is None:
        return robot.reach_mm
    g, n = m.geometry, len(robot.grippers)
    slot = arm.slot_offset_mm(n - 1, n) if n else 0.0
    return float(math.hypot(g.a1, g.d1) + g.wrist_reach + g.d6 + math.hypot(arm.STACK_MM, slot))
