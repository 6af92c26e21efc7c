"""A plybook ply given as ``"drape": {...}``: seed, fibre direction and flat outline, draped by plyteam.

Kept apart from the loader so the draping inputs (plybook key or ``plyteam drape`` options) are read
and checked in one place; the geometry is in core.drape.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from ..base import validation
from ..base.errors import InputError
from ..geometry.surface import TriSurface
from ..inputs.frames import Frame
from ..inputs.outline import parse_outline
from .net import METHODS, Drape, drape_boundary, drape_outline

KEYS = {
    "seed_mm",
    "direction",
    "outline",
    "holes",
    "dxf",
    "dxf_layer",
    "boundary_mm",
    "seed_uv",
    "warp_angle_deg",
    "step_mm",
    "trim",
    "seed_curve_mm",
    "method",
}


def _three(d: dict[str, Any], key: str, where: str) -> np.ndarray:
    return np.asarray(
        validation.vector(d, key, 3, f"{where}: drape", unit="mm" if key.endswith("_mm") else "")
    )


def flat_outline(d: dict[str, Any], base: Path, scale: float, where: str) -> Polygon:
    """The flat pattern from ``outline`` (+ ``holes``, in the plybook's units) or a ``dxf`` file."""
    if ("outline" in d) == ("dxf" in d):
        raise InputError(
            f"{where}: drape needs exactly one of 'outline' (points), 'dxf' (file) or "
            "'boundary_mm' (a curve on the tool)"
        )
    if "dxf" in d:
        from ..inputs.cad import read_dxf_outline

        layer = d.get("dxf_layer")
        path = validation.confined(base, d["dxf"], f"{where}: drape", "dxf")
        validation.check_file(path, f"{where}: DXF file", validation.MAX_MESH_BYTES)
        return read_dxf_outline(
            path, where, None if layer is None else validation.text(d, "dxf_layer", where)
        )
    return parse_outline(d["outline"], scale, where, d.get("holes", []))


def drape_ply(
    d: Any,
    surface: TriSurface,
    base: Path,
    scale: float,
    frame: Frame,
    where: str,
    target_vertices: int = 1500,
) -> Drape:
    if not isinstance(d, dict):
        raise InputError(f"{where}: 'drape' must be an object")
    validation.known_keys(d, KEYS, f"{where}: drape")
    seed = frame.points(_three(d, "seed_mm", where)[None])[0]
    direction = frame.vectors(_three(d, "direction", where)[None])[0]
    if np.linalg.norm(direction) < 1e-9:
        raise InputError(f"{where}: drape 'direction' must not be zero")
    step = validation.number(d, "step_mm", f"{where}: drape", 10.0, lo=0.5, hi=1000.0, unit="mm")
    seed_uv = None
    if "seed_uv" in d:
        seed_uv = (
            np.asarray(validation.vector(d, "seed_uv", 2, f"{where}: drape", unit="(plybook units)")) * scale
        )
    angle = validation.number(d, "warp_angle_deg", f"{where}: drape", 0.0, lo=-360.0, hi=360.0, unit="deg")
    method = validation.choice(d, "method", METHODS, f"{where}: drape", "geodesic")
    if method == "energy" and ("trim" in d or "seed_curve_mm" in d):
        raise InputError(
            f"{where}: drape 'method' energy chooses the fibre paths itself; it takes no 'trim' or "
            "'seed_curve_mm' (those drape geodesically)"
        )
    # what both drapers take, of a boundary curve or of a flat outline
    common = {
        "seed": seed,
        "direction": direction,
        "step": float(step),
        "seed_uv": seed_uv,
        "warp_angle_deg": float(angle),
        "target_vertices": target_vertices,
        "where": where,
        "method": method,
    }
    if "boundary_mm" in d:
        if "trim" in d:
            raise InputError(
                f"{where}: drape 'trim' cuts a flat 'outline' or 'dxf', not a 'boundary_mm' curve"
            )
        if "outline" in d or "dxf" in d:
            raise InputError(f"{where}: drape takes one of 'outline', 'dxf' or 'boundary_mm'")
        pts = validation.array(d, "boundary_mm", f"{where}: drape", min_len=3)
        curve = np.array([validation.vector({"p": v}, "p", 3, f"{where}: drape 'boundary_mm'") for v in pts])
        return drape_boundary(surface, frame.points(curve), **common)
    trim = validation.boolean(d, "trim", f"{where}: drape", False)
    curve = None
    if "seed_curve_mm" in d:
        pts = validation.array(d, "seed_curve_mm", f"{where}: drape", min_len=2)
        curve = frame.points(
            np.array([validation.vector({"p": v}, "p", 3, f"{where}: drape 'seed_curve_mm'") for v in pts])
        )
    outline = flat_outline(d, base, scale, where)
    return drape_outline(surface, outline, trim=trim, seed_curve=curve, **common)
