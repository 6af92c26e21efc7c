"""Where a ply's target overhangs the tool: the part of the ply with no mould under it.

A flat pattern that runs past the mould's edge hangs in the air once laid: the simulated cloth falls
off there (measured: a 40-ply plate book, one ply 353 mm off target because its pattern overhung the
plate's edge), and a real ply would be trimmed or laid on a support. The analysis says so with the
unsupported area before anything is simulated.

A point of the target is supported when the tool lies under it along the normal: its nearest point on
the tool is its foot along the tool's normal (the offset from the foot is along that normal). Past an
edge the nearest point is on the edge and the offset runs sideways; the ply is unsupported there when
that sideways part exceeds :data:`SIDEWAYS_MM` and the height above the tool (near a convex edge of a
solid mould the offset of a point lying on it turns by at most its height).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from ..geometry.measures import SurfaceMap
from ..geometry.surface import TriSurface

#: a point this far (mm) sideways past the tool's edge is off it, whatever its height
SIDEWAYS_MM = 2.0
#: samples of the flat pattern for the area (at least every 5 mm, at most this many)
MAX_SAMPLES = 20_000
MIN_STEP_MM = 5.0


@dataclass(frozen=True)
class Overhang:
    """Area (mm², flat pattern) of the ply with no tool under it, of the ply's whole area."""

    area_mm2: float
    ply_area_mm2: float

    @property
    def share(self) -> float:
        return self.area_mm2 / self.ply_area_mm2 if self.ply_area_mm2 > 0 else 0.0

    def to_json(self) -> dict[str, Any]:
        return {"area_mm2": round(self.area_mm2, 1), "percent_of_ply": round(100.0 * self.share, 2)}


def unsupported(tool: TriSurface, points: np.ndarray, projection: tuple | None = None) -> np.ndarray:
    """Which ``points`` (world mm) have no tool under them (off its edge, :data:`SIDEWAYS_MM`).
    ``projection``: ``tool.project(points)`` when the caller has it already."""
    foot, _face, height = tool.project(points) if projection is None else projection
    dist2 = np.einsum("ij,ij->i", points - foot, points - foot)
    sideways = np.sqrt(np.maximum(dist2 - height * height, 0.0))
    return sideways > np.maximum(SIDEWAYS_MM, np.abs(height))


def overhang(
    tool: TriSurface,
    vertices: np.ndarray,
    smap: SurfaceMap,
    outline: Polygon,
    projection: tuple | None = None,
) -> Overhang | None:
    """The ply's overhang, or None when every vertex of its target lies on the tool.

    The mesh's vertices (boundary included) are tested first, so a ply on the tool costs one
    projection; an overhanging one is sampled on a grid over its flat pattern (cell centres, every
    :data:`MIN_STEP_MM` or coarser for large plies), mapped onto its target and tested point by point:
    the area is the ply's times the share of samples off the tool.
    """
    if not unsupported(tool, np.asarray(vertices, float), projection).any():
        return None
    area = float(outline.area)
    step = max(MIN_STEP_MM, float(np.sqrt(area / MAX_SAMPLES)))
    x0, y0, x1, y1 = outline.bounds
    xs = np.arange(x0 + step / 2, x1, step)
    ys = np.arange(y0 + step / 2, y1, step)
    gx, gy = np.meshgrid(xs, ys)
    uv = np.column_stack([gx.ravel(), gy.ravel()])
    uv = uv[shapely.contains_xy(outline, uv[:, 0], uv[:, 1])]
    if not len(uv):
        return None
    pts, _n = smap.point(uv)
    off = unsupported(tool, np.asarray(pts, float))
    if not off.any():
        return None
    return Overhang(area * float(off.mean()), area)
