"""How deep a settled ply ends inside the tool: cloth that went through the mould.

A ply resting on the tool stays on its working side (Blender keeps the cloth its collision distance off
the collider's shell). A vertex *behind* the surface went through the mould: a collider wound the wrong
way (a flipped plate let plies sink 30 mm into it), a step too coarse for the speed, a face too thin.
The working side is taken from the plybook's tool mesh by the analysis' rule
(``core.geometry.surface.orient_outward``), not from the collider object, so a wrongly wound collider is
caught.

Over an open edge of the tool (a sheet mould's rim) nothing is inside: a ply hanging over it is below
the surface's plane without being in the tool, so a vertex whose nearest tool point lies on an open
boundary edge never counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mathutils.bvhtree import BVHTree

from ...core.drape.fit import on_rim, rim_edges
from ...core.geometry.surface import orient_outward


@dataclass(frozen=True)
class ToolSide:
    """The tool's surface wound to its working side, for signed distances (m)."""

    tree: BVHTree
    rim: np.ndarray  # (K, 2, 3) open boundary edges (used by one face): there nothing is inside

    @classmethod
    def of(cls, vertices: np.ndarray, faces: np.ndarray) -> ToolSide:
        v, f = orient_outward(vertices, faces)
        return cls(BVHTree.FromPolygons(v.tolist(), f.tolist()), rim_edges(v, f))

    def depth_inside(self, points: np.ndarray) -> np.ndarray:
        """How far each point lies behind the working side (m, 0 where it is outside or over a rim)."""
        depth = np.zeros(len(points))
        foot = np.zeros((len(points), 3))
        for i, p in enumerate(points.tolist()):
            loc, normal, _index, _dist = self.tree.find_nearest(p)
            if loc is None:
                continue
            foot[i] = loc
            depth[i] = max(0.0, -float(np.dot(np.subtract(p, loc), normal)))
        behind = np.flatnonzero(depth > 0)
        depth[behind[on_rim(foot[behind], self.rim, 1e-5)]] = 0.0  # 10 µm: the BVH works in float32
        return depth


__all__ = ["ToolSide"]
