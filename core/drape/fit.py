"""Does a ply's draped shape fit the tool? Target points behind the mould's working side.

The simulation measures each laid ply against its draped shape from the plybook, and a laid ply can
only lie on the working side of the mould. Where the drape export itself lies behind that side (a
drape made on another revision of the tool, or across a junction the tool rounds off), no lay-up can
reach it: the deviation there is the data's, not the process's. The analysis says so before anything
is simulated, with the simulation's own limit (the cell's ``inside_tool_mm``: a laid ply deeper than
that fails as "inside the tool", so a target deeper than that cannot pass).

Over an open edge of the tool (a sheet mould's rim) nothing is behind it: a ply hanging over the rim is
below the surface's plane without being in the tool (the rule of ``plyteam_addon.sim.inside_tool``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.surface import TriSurface, orient_outward

#: a nearest point within this of an open boundary edge lies on the rim (mm)
RIM_MM = 1e-3


def rim_edges(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The open boundary edges of a mesh (used by one face), (K, 2, 3): where nothing is behind it."""
    f = np.asarray(faces, np.int64)
    e = np.sort(np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    base = int(e.max(initial=-1)) + 1  # one integer per edge, ordered as its (low, high) row: a 1-D
    keys, count = np.unique(e[:, 0] * base + e[:, 1], return_counts=True)  # unique, not rows (~5x)
    uniq = np.column_stack(np.divmod(keys[count == 1], max(base, 1)))
    return np.asarray(vertices, float)[uniq].reshape(-1, 2, 3)


def on_rim(points: np.ndarray, rim: np.ndarray, tol: float) -> np.ndarray:
    """Which ``points`` (nearest points on the mesh) lie within ``tol`` of an open boundary edge."""
    out = np.zeros(len(points), bool)
    if not len(rim):
        return out
    a, ab = rim[:, 0], rim[:, 1] - rim[:, 0]
    ab2 = np.einsum("kj,kj->k", ab, ab)
    for i, q in enumerate(
        np.asarray(points, float)
    ):  # few points; a (points × rim edges) array could be large
        t = np.clip(np.einsum("kj,kj->k", q - a, ab) / ab2, 0.0, 1.0)
        out[i] = np.linalg.norm(q - (a + t[:, None] * ab), axis=1).min() < tol
    return out


@dataclass(frozen=True)
class ToolFit:
    """The working side of a tool, with its open rims, for signed depths of target points (mm)."""

    surface: TriSurface
    rim: np.ndarray  # (K, 2, 3) boundary edges of the oriented mesh (used by one face)

    @classmethod
    def of(cls, vertices: np.ndarray, faces: np.ndarray, surface: TriSurface | None = None) -> ToolFit:
        """The tool mesh as loaded; ``surface``: its working side refined already (the plybook loader's),
        else built here (orienting is cheap, refining a large tool to 25 mm edges is not)."""
        v, f = orient_outward(vertices, faces)
        return cls(TriSurface(v, f, edge_mm=25.0) if surface is None else surface, rim_edges(v, f))

    def depth_behind(self, points: np.ndarray, projection: tuple | None = None) -> np.ndarray:
        """How far each point lies behind the working side (mm; 0 outside it or over an open rim).
        ``projection``: ``surface.project(points)`` when the caller has it already."""
        foot, _face, height = self.surface.project(points) if projection is None else projection
        depth = np.maximum(0.0, -height)
        behind = np.flatnonzero(depth > 0)
        depth[behind[on_rim(foot[behind], self.rim, RIM_MM)]] = 0.0
        return depth


@dataclass(frozen=True)
class TargetFit:
    """Target vertices deeper behind the tool than the limit, of all, and the deepest (mm)."""

    behind: int
    vertices: int
    max_mm: float
    limit_mm: float

    @property
    def fits(self) -> bool:
        return self.behind == 0

    def to_json(self) -> dict:
        return {
            "vertices_behind": self.behind,
            "vertices": self.vertices,
            "max_behind_mm": round(self.max_mm, 2),
            "limit_mm": self.limit_mm,
        }


def target_fit(
    tool: ToolFit, vertices: np.ndarray, limit_mm: float, projection: tuple | None = None
) -> TargetFit:
    depth = tool.depth_behind(vertices, projection)
    return TargetFit(int(np.sum(depth > limit_mm)), len(vertices), float(depth.max(initial=0.0)), limit_mm)


__all__ = ["RIM_MM", "TargetFit", "ToolFit", "on_rim", "rim_edges", "target_fit"]
