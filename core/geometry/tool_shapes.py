"""Developable tool shapes for generated plybooks: plate, quarter cylinder and half cone.

Each surface has an exact isometric map from developed (flat) coordinates in mm to the world, so a
ply draped from its flat pattern is the fibre-true image of that pattern, not an approximation. A
ply lifted by the plies below lies on the *offset* surface at its lift ``h`` (a plane, a cylinder of
radius R + h, a cone with the same apex angle and its apex moved back along the axis), which is
developable too: the ply is unrolled onto it around its centre, so lifted plies stay unstretched.

Developed coordinates: ``u`` runs along the surface from the tool's start at x = 0, ``v`` across
(toward +Y at the crown). The half cone is developed as an annular sector about its apex.
Every surface also offers a chart ``(a, b) -> (u, v), direction`` for placing plies: ``a`` along
the axis (generator), ``b`` across as arc length from the reference line, and the direction of the
generator there in the developed plane.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from shapely.geometry import Polygon, box


class ToolShape(enum.Enum):
    """The mould shapes the generator knows (``plyteam generate --tool``)."""

    HALF_CYLINDER = "half-cylinder"
    QUARTER_CYLINDER = "quarter-cylinder"
    PLATE = "plate"
    HALF_CONE = "half-cone"


class Developable(Protocol):
    length_mm: float

    def across(self, a: np.ndarray | float) -> tuple[Any, Any]:
        """Range of ``b`` (arc across, mm) at axial station ``a``."""
        ...

    def chart(self, a: float, b: float) -> tuple[np.ndarray, float]: ...

    def domain(self) -> Polygon: ...

    def band(self, a0: float, a1: float, b0: float, b1: float) -> Polygon:
        """The developed region between stations a0..a1 and across b0..b1 (a hoop strip)."""
        ...

    def drape(self, dev: np.ndarray, h: float, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points and outward normals of developed points ``dev`` (N, 2) on the surface offset by
        ``h``, the ply unrolled there around its developed ``anchor``."""
        ...

    def mesh(self) -> tuple[np.ndarray, np.ndarray]: ...

    def to_json(self) -> dict[str, Any]: ...


def _grid_faces(nu: int, nv: int) -> np.ndarray:
    """Faces of an nu x nv vertex grid (u-major), counter-clockwise in (u, v): outward when du x dv is."""
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def _grid(surface: Developable, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0.0, surface.length_mm, nu)
    t = np.linspace(0.0, 1.0, nv)
    pts = []
    for ai in a:
        lo, hi = surface.across(ai)
        for ti in t:
            pts.append(surface.chart(float(ai), float(lo + ti * (hi - lo)))[0])
    dev = np.array(pts)
    verts, _n = surface.drape(dev, 0.0, dev[0])
    return verts, _grid_faces(nu, nv)


@dataclass(frozen=True)
class Plate:
    """A flat plate on a base: top at ``z_mm``, ``width_mm`` across (centred on y = 0)."""

    length_mm: float
    width_mm: float = 2800.0
    z_mm: float = 900.0

    def across(self, a: np.ndarray | float) -> tuple[Any, Any]:
        return -self.width_mm / 2, self.width_mm / 2

    def chart(self, a: float, b: float) -> tuple[np.ndarray, float]:
        return np.array([a, b]), 0.0

    def domain(self) -> Polygon:
        return box(0.0, -self.width_mm / 2, self.length_mm, self.width_mm / 2)

    def band(self, a0: float, a1: float, b0: float, b1: float) -> Polygon:
        return box(a0, b0, a1, b1)

    def drape(self, dev: np.ndarray, h: float, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = np.tile([0.0, 0.0, 1.0], (len(dev), 1))
        return np.column_stack([dev, np.full(len(dev), self.z_mm + h)]), n

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return _grid(self, max(2, int(self.length_mm // 100) + 1), max(2, int(self.width_mm // 100) + 1))

    def to_json(self) -> dict[str, Any]:
        return {"length_mm": self.length_mm, "width_mm": self.width_mm, "z_mm": self.z_mm}


@dataclass(frozen=True)
class QuarterCylinder:
    """A 90 deg cylindrical panel (axis along +X at ``axis_mm`` = (y, z)), from the crown (normal +Z) to
    the +Y side: it faces up and sideways at 45 deg, like a quarter-fuselage panel or a root fillet."""

    length_mm: float
    radius_mm: float = 1500.0
    axis_mm: tuple[float, float] = (-750.0, 500.0)

    @property
    def arc_mm(self) -> float:
        return self.radius_mm * np.pi / 2

    def across(self, a: np.ndarray | float) -> tuple[Any, Any]:
        return 0.0, self.arc_mm

    def chart(self, a: float, b: float) -> tuple[np.ndarray, float]:
        return np.array([a, b]), 0.0

    def domain(self) -> Polygon:
        return box(0.0, 0.0, self.length_mm, self.arc_mm)

    def band(self, a0: float, a1: float, b0: float, b1: float) -> Polygon:
        return box(a0, b0, a1, b1)

    def drape(self, dev: np.ndarray, h: float, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # the offset surface is a cylinder of radius R + h; unrolled there around the anchor's angle
        r = self.radius_mm + h
        theta = anchor[1] / self.radius_mm + (dev[:, 1] - anchor[1]) / r
        n = np.column_stack([np.zeros_like(theta), np.sin(theta), np.cos(theta)])
        y0, z0 = self.axis_mm
        return np.column_stack([dev[:, 0], y0 + r * n[:, 1], z0 + r * n[:, 2]]), n

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return _grid(self, max(2, int(self.length_mm // 100) + 1), 49)

    def to_json(self) -> dict[str, Any]:
        return {"length_mm": self.length_mm, "radius_mm": self.radius_mm, "axis_mm": list(self.axis_mm)}


@dataclass(frozen=True)
class HalfCone:
    """Half of a cone frustum: radius ``r0_mm`` at x = 0 growing with half apex angle ``half_angle_deg``.

    The crown generator is level (y = 0, z = ``crown_z_mm``) and the axis tilts down by the half
    angle, so the rims descend toward the wide end as on a tail-cone mould. Developed, it is an
    annular sector about the apex: slant distance rho from the apex in [rho0, rho0 + length], angle
    phi = theta sin(alpha) in +-pi/2 sin(alpha), theta the angle round the axis from the crown.
    """

    length_mm: float  # along the crown generator (= its x extent)
    r0_mm: float = 700.0
    half_angle_deg: float = 5.0
    crown_z_mm: float = 1800.0

    @property
    def sin_a(self) -> float:
        return float(np.sin(np.radians(self.half_angle_deg)))

    @property
    def rho0(self) -> float:
        return self.r0_mm / self.sin_a

    @property
    def axis(self) -> np.ndarray:
        a = np.radians(self.half_angle_deg)
        return np.array([np.cos(a), 0.0, -np.sin(a)])

    @property
    def apex(self) -> np.ndarray:
        return np.array([-self.rho0, 0.0, self.crown_z_mm])

    def radius_at(self, a: np.ndarray | float) -> Any:
        """Radius of the cross-section a distance ``a`` along the crown from the small end."""
        return (self.rho0 + np.asarray(a)) * self.sin_a

    def across(self, a: np.ndarray | float) -> tuple[Any, Any]:
        half = np.pi / 2 * self.radius_at(a)  # half the arc length round the half cone
        return -half, half

    def chart(self, a: float, b: float) -> tuple[np.ndarray, float]:
        rho = self.rho0 + a
        phi = b / rho
        return np.array([rho * np.cos(phi) - self.rho0, rho * np.sin(phi)]), float(phi)

    def domain(self) -> Polygon:
        half = np.pi / 2 * self.sin_a
        t = np.linspace(-half, half, 181)
        r0, r1 = self.rho0, self.rho0 + self.length_mm
        outer = np.column_stack([r1 * np.cos(t), r1 * np.sin(t)])
        inner = np.column_stack([r0 * np.cos(t[::-1]), r0 * np.sin(t[::-1])])
        return Polygon(np.vstack([outer, inner]) - [self.rho0, 0.0])

    def band(self, a0: float, a1: float, b0: float, b1: float) -> Polygon:
        """Between the cross-sections at a0, a1 and the generators at arcs b0, b1 (measured mid-band):
        a hoop ply, curved in the flat as on every cone."""
        rho = self.rho0 + (a0 + a1) / 2
        t = np.linspace(b0 / rho, b1 / rho, 49)
        r0, r1 = self.rho0 + a0, self.rho0 + a1
        outer = np.column_stack([r1 * np.cos(t), r1 * np.sin(t)])
        inner = np.column_stack([r0 * np.cos(t[::-1]), r0 * np.sin(t[::-1])])
        return Polygon(np.vstack([outer, inner]) - [self.rho0, 0.0])

    def drape(self, dev: np.ndarray, h: float, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # the offset cone: same angle, apex moved back along the axis by h / sin(alpha), slant distances
        # longer by h cot(alpha); the ply is translated in the development along its anchor's generator
        sin_a = self.sin_a
        cos_a = float(np.sqrt(1 - sin_a * sin_a))
        q_anchor = anchor + [self.rho0, 0.0]
        phi_c = np.arctan2(q_anchor[1], q_anchor[0])
        q = dev + [self.rho0, 0.0] + h * cos_a / sin_a * np.array([np.cos(phi_c), np.sin(phi_c)])
        rho, theta = np.hypot(q[:, 0], q[:, 1]), np.arctan2(q[:, 1], q[:, 0]) / sin_a
        axis = self.axis
        up = np.array([sin_a, 0.0, cos_a])  # perpendicular to the axis, toward the crown
        radial = np.sin(theta)[:, None] * [0.0, 1.0, 0.0] + np.cos(theta)[:, None] * up
        apex = self.apex - h / sin_a * axis
        pts = apex + rho[:, None] * (cos_a * axis + sin_a * radial)
        normals = -sin_a * axis + cos_a * radial
        return pts, normals

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return _grid(self, max(2, int(self.length_mm // 100) + 1), 73)

    def to_json(self) -> dict[str, Any]:
        return {
            "length_mm": self.length_mm,
            "r0_mm": self.r0_mm,
            "half_angle_deg": self.half_angle_deg,
            "crown_z_mm": self.crown_z_mm,
        }


#: developed area of the generated tool per ply: the 23-ply sample's density (4000 x 2500 mm band)
AREA_PER_PLY_MM2 = 4000.0 * 2500.0 / 23.0
#: the half cone's wide end stays within this radius so its rims clear the robots' rails
CONE_MAX_RADIUS_MM = 1800.0


class DrapedShape(enum.Enum):
    """Moulds that are not developable (``plyteam generate --tool``): their plies are draped by the
    kinematic net (core.drape), not mapped exactly."""

    TWISTED_TROUGH = "twisted-trough"


@dataclass(frozen=True)
class TwistedTrough:
    """A blade-like female mould: a circular trough (radius ``radius_mm``, ``half_arc_mm`` of arc either
    side of its bottom line) along +X whose cross-section turns about the bottom line (y = 0,
    z = ``bottom_z_mm``) by ``twist_deg`` over the length, evenly, from -twist/2 at x = 0.

    Surface point at station ``a`` (x) and arc ``b`` across from the bottom line (+Y at x = L/2):
    cross-section (R sin(b/R), R (1 - cos(b/R))) turned by phi(a) = twist (a/L - 1/2). Not
    developable (a twisted cylinder has Gaussian curvature), so plies on it are draped, not unrolled.
    """

    length_mm: float = 4000.0
    radius_mm: float = 1500.0
    half_arc_mm: float = 900.0
    twist_deg: float = 60.0
    bottom_z_mm: float = 900.0

    def twist_at(self, a: np.ndarray | float) -> Any:
        return np.radians(self.twist_deg) * (np.asarray(a, float) / self.length_mm - 0.5)

    def point(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """World points (N, 3) at stations ``a`` and arcs ``b`` (mm)."""
        a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
        y, z = self.radius_mm * np.sin(b / self.radius_mm), self.radius_mm * (1 - np.cos(b / self.radius_mm))
        phi = self.twist_at(a)
        return np.stack(
            [a, np.cos(phi) * y - np.sin(phi) * z, np.sin(phi) * y + np.cos(phi) * z + self.bottom_z_mm],
            axis=-1,
        )

    def along(self, a: float, b: float) -> np.ndarray:
        """Unit tangent of the line of constant arc ``b`` at station ``a`` (the course direction)."""
        h = 1.0
        d = self.point(np.array([a + h]), np.array([b]))[0] - self.point(np.array([a - h]), np.array([b]))[0]
        return d / np.linalg.norm(d)

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """A grid of 50 mm along by 25 mm across, wound so that its normals face into the trough."""
        nu, nv = int(self.length_mm // 50) + 1, int(2 * self.half_arc_mm // 25) + 1
        a, b = np.meshgrid(
            np.linspace(0, self.length_mm, nu),
            np.linspace(-self.half_arc_mm, self.half_arc_mm, nv),
            indexing="ij",
        )
        return self.point(a.ravel(), b.ravel()), _grid_faces(nu, nv)

    def to_json(self) -> dict[str, Any]:
        return {
            "length_mm": self.length_mm,
            "radius_mm": self.radius_mm,
            "half_arc_mm": self.half_arc_mm,
            "twist_deg": self.twist_deg,
            "bottom_z_mm": self.bottom_z_mm,
        }


def surface_for(shape: ToolShape, n_plies: int) -> Developable:
    """The developable mould for ``n_plies``: as long as the sample's ply density asks (at least 4 m)."""
    area = AREA_PER_PLY_MM2 * max(n_plies, 23)
    if shape is ToolShape.PLATE:
        return Plate(length_mm=round(area / 2500.0, 1))
    if shape is ToolShape.QUARTER_CYLINDER:
        q = QuarterCylinder(length_mm=1.0)
        return QuarterCylinder(length_mm=round(area / (q.arc_mm - 200.0), 1))
    if shape is ToolShape.HALF_CONE:
        cone = HalfCone(length_mm=1.0)
        # usable band: 80 % of the arc (as on the half cylinder), arc = pi r(a); solve the quadratic
        k = 0.8 * np.pi * cone.sin_a
        c0 = k * cone.rho0
        length = (-c0 + np.sqrt(c0 * c0 + 2 * k * area)) / k
        cap = CONE_MAX_RADIUS_MM / cone.sin_a - cone.rho0
        return HalfCone(length_mm=round(float(min(length, cap)), 1))
    raise ValueError(f"{shape.value} has no developable surface model here (it is the legacy generator)")
