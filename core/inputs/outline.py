"""Flat-pattern outlines given as point lists (a plybook ply, a ``"drape"`` ply), read and validated.

One place for the rules both the plybook loader and the drape specification apply: bounded rings of
finite points, at most :data:`MAX_HOLES` cut-outs, one simple polygon of non-zero area that survives
the triangulation's 0.01 mm edge clean-up.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from ..base import validation
from ..base.errors import InputError
from ..base.validation import MAX_LENGTH_MM

MAX_OUTLINE_POINTS = 10_000  # per outline ring (after that, simplify the outline before export)
MAX_HOLES = 200


def _ring(coords: Any, scale: float, where: str, key: str) -> np.ndarray:
    ok = (
        isinstance(coords, list)
        and 3 <= len(coords) <= MAX_OUTLINE_POINTS
        and all(
            isinstance(p, list) and len(p) == 2 and all(validation.is_number(c) for c in p) for p in coords
        )
    )
    if not ok:
        raise InputError(
            f"{where}: '{key}' must be a list of 3..{MAX_OUTLINE_POINTS} [u, v] points (numbers)"
        )
    pts = np.asarray(coords, float) * scale
    if not np.all(np.abs(pts) <= MAX_LENGTH_MM):
        raise InputError(
            f"{where}: '{key}' has points beyond {MAX_LENGTH_MM:g} mm from the origin "
            "(check the plybook's 'units')"
        )
    return pts


def parse_outline(coords: Any, scale: float, where: str, holes: Any = ()) -> Polygon:
    """Outer ring plus optional holes (cut-outs), validated as one simple polygon."""
    if not isinstance(holes, list | tuple) or len(holes) > MAX_HOLES:
        raise InputError(f"{where}: 'holes' must be a list of at most {MAX_HOLES} point lists")
    poly = Polygon(_ring(coords, scale, where, "outline"), [_ring(h, scale, where, "holes") for h in holes])
    check_outline(poly, f"{where}: outline")
    # the triangulation drops sub-0.01 mm edges; the outline must survive that as one simple polygon
    try:
        clean = shapely.remove_repeated_points(poly, 0.01)
    except shapely.errors.GEOSException:  # a ring collapsing to two points
        clean = Polygon()
    if clean.is_empty or not clean.is_valid or clean.area < 1.0:
        raise InputError(
            f"{where}: outline is degenerate (under 1 mm2 or collapsing edges shorter than 0.01 mm)"
        )
    return poly


def check_outline(poly: Polygon, where: str) -> None:
    if poly.is_empty or poly.convex_hull.area < 1e-6:
        raise InputError(f"{where} has zero area")
    if not poly.is_valid:
        raise InputError(f"{where} is not a simple polygon ({shapely.is_valid_reason(poly)})")
    if poly.area < 1e-6:
        raise InputError(f"{where} has zero area")
