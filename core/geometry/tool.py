"""Parametric tool surfaces and the mappings that drape a flat pattern onto them.

A mapping takes developed surface coordinates (mm along the surface) to world points and outward
normals. The half cylinder is developable, so its mapping is an isometry: the flat pattern is exactly
the draped ply unrolled. The sphere uses the azimuthal equidistant map (exact along meridians), good
enough for hand-written test cases of doubly curved plies.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..base import validation
from ..base.errors import InputError
from .measures import rotation_2d

#: the keys of a ply's ``mapping`` per type (docs/plybook.md); any other is refused with the nearest named
MAPPING_KEYS = {
    "cylinder": frozenset({"type", "angle_deg", "offset_mm", "radius_mm", "origin_mm", "x_mm", "arc_mm"}),
    "sphere": frozenset({"type", "angle_deg", "offset_mm", "radius_mm", "center_mm", "p_mm", "q_mm"}),
    "plane": frozenset({"type", "angle_deg", "offset_mm", "origin_mm", "x_mm", "y_mm"}),
}

Mapping = Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray]]


def _vec(d: dict[str, Any], key: str, default: list[float], where: str) -> np.ndarray:
    return np.asarray(validation.vector(d, key, 3, where, default))


def _positive(d: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    v = d.get(key, default)
    return validation.check_number(v, f"{where}: '{key}'", lo=1.0, hi=validation.MAX_LENGTH_MM, unit="mm")


def _num(
    d: dict[str, Any],
    key: str,
    where: str,
    lo: float = -validation.MAX_LENGTH_MM,
    hi: float = validation.MAX_LENGTH_MM,
    unit: str = "mm",
) -> float:
    return validation.number(d, key, where, 0.0, lo=lo, hi=hi, unit=unit)


def cylinder_mapping(radius: float, origin: np.ndarray) -> Mapping:
    """(x along +X, s arc length from the crown towards +Y) -> world point and outward normal."""

    def f(xs: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
        theta = xs[:, 1] / radius
        r = radius + offset
        n = np.column_stack([np.zeros_like(theta), np.sin(theta), np.cos(theta)])
        p = origin + np.column_stack([xs[:, 0], r * n[:, 1], r * n[:, 2]])
        return p, n

    return f


def sphere_mapping(radius: float, center: np.ndarray) -> Mapping:
    """(p, q) around the pole (top of the sphere) -> world point and outward normal."""

    def f(pq: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
        rho = np.hypot(pq[:, 0], pq[:, 1]) / radius
        phi = np.arctan2(pq[:, 1], pq[:, 0])
        n = np.column_stack([np.sin(rho) * np.cos(phi), np.sin(rho) * np.sin(phi), np.cos(rho)])
        return center + (radius + offset) * n, n

    return f


def plane_mapping(origin: np.ndarray) -> Mapping:
    def f(xy: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
        n = np.tile([0.0, 0.0, 1.0], (len(xy), 1))
        return origin + np.column_stack([xy, np.full(len(xy), offset)]), n

    return f


def half_cylinder_params(shape: dict[str, Any], where: str) -> tuple[float, float, np.ndarray]:
    radius = _positive(shape, "radius_mm", where)
    length = _positive(shape, "length_mm", where)
    origin = _vec(shape, "origin_mm", [0.0, 0.0, 0.0], where)
    return radius, length, origin


def tool_mesh(shape: dict[str, Any], where: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces (outward) of a parametric tool; only ``half_cylinder`` so far."""
    kind = shape.get("type")
    if not isinstance(kind, str) or kind != "half_cylinder":
        raise InputError(f"{where}: unknown tool shape type {kind!r} (known: half_cylinder)")
    radius, length, origin = half_cylinder_params(shape, where)
    nx, nt = max(2, int(length // 100) + 1), 73
    xs, ss = np.meshgrid(
        np.linspace(0, length, nx), np.linspace(-np.pi / 2, np.pi / 2, nt) * radius, indexing="ij"
    )
    pts, _n = cylinder_mapping(radius, origin)(np.column_stack([xs.ravel(), ss.ravel()]), 0.0)
    idx = np.arange(nx * nt).reshape(nx, nt)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return pts, faces


def ply_mapping(
    mapping: dict[str, Any], tool_shape: dict[str, Any] | None, where: str
) -> tuple[Mapping, np.ndarray, float, float]:
    """``(f, start, angle_deg, offset_mm)``: developed = start + R(angle)·uv, draped = f(developed, offset).

    ``offset_mm`` lifts the ply off the tool surface (stacking thickness).
    """
    if not isinstance(mapping, dict):
        raise InputError(f"{where}: 'mapping' must be an object")
    kind = mapping.get("type")
    where = f"{where}: mapping"
    known = MAPPING_KEYS.get(kind) if isinstance(kind, str) else None
    validation.known_keys(mapping, known or frozenset().union(*MAPPING_KEYS.values()), where)
    angle = _num(mapping, "angle_deg", where, -360.0, 360.0, "deg")
    radial = _num(mapping, "offset_mm", where, -1000.0, 1000.0)
    if kind == "cylinder":
        base = tool_shape if (tool_shape and tool_shape.get("type") == "half_cylinder") else {}
        radius = _positive(mapping, "radius_mm", where, base.get("radius_mm"))
        origin = _vec(mapping, "origin_mm", base.get("origin_mm", [0.0, 0.0, 0.0]), where)
        f = cylinder_mapping(radius, origin)
        start = np.array([_num(mapping, "x_mm", where), _num(mapping, "arc_mm", where)])
    elif kind == "sphere":
        radius = _positive(mapping, "radius_mm", where)
        f = sphere_mapping(radius, _vec(mapping, "center_mm", [0.0, 0.0, 0.0], where))
        start = np.array([_num(mapping, "p_mm", where), _num(mapping, "q_mm", where)])
    elif kind == "plane":
        f = plane_mapping(_vec(mapping, "origin_mm", [0.0, 0.0, 0.0], where))
        start = np.array([_num(mapping, "x_mm", where), _num(mapping, "y_mm", where)])
    else:
        raise InputError(
            f"{where}: unknown mapping type {validation._show(kind)} (known: cylinder, sphere, plane)"
        )
    return f, start, angle, radial


def drape(uv: np.ndarray, f: Mapping, start: np.ndarray, angle_deg: float, offset_mm: float) -> np.ndarray:
    """World vertices of a flat pattern placed at ``start`` (rotated by ``angle_deg``) on a surface."""
    a = np.radians(angle_deg)
    rot = rotation_2d(a)
    pts, _n = f(start + uv @ rot.T, offset_mm)
    return pts
