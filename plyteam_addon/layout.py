"""What the scene is built from, in metres: plan + plybook + cell, read once and checked (no bpy).

The core speaks millimetres; Blender speaks metres. Everything is converted here so the scene modules
never mix units, and every inconsistency between the three files is reported before a scene is touched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import InputError

MM = 0.001


@dataclass(frozen=True)
class GripperLayout:
    id: str  # "R1.G1"
    kind: str  # "snake" | "needle" | ...
    width_m: float
    length_m: float


@dataclass(frozen=True, eq=False)
class RobotLayout:
    """A robot on its linear axis; ``facing`` is the unit XY direction its arm reaches at A1 = 0."""

    id: str
    axis_origin: np.ndarray  # (3,) m, carriage position 0
    axis_dir: np.ndarray  # (3,) unit
    axis_min_m: float
    axis_max_m: float
    table_axis_m: float
    base_height_m: float
    facing: np.ndarray  # (3,) unit, horizontal
    grippers: tuple[GripperLayout, ...]

    def base_matrix(self, carriage_m: float) -> np.ndarray:
        """World pose of the robot base (A1 at the origin, +X = facing) with the carriage at ``carriage_m``."""
        m = np.eye(4)
        x = self.facing / np.linalg.norm(self.facing)
        z = np.array([0.0, 0.0, 1.0])
        m[:3, 0], m[:3, 1], m[:3, 2] = x, np.cross(z, x), z
        m[:3, 3] = self.axis_origin + self.axis_dir * carriage_m + z * self.base_height_m
        return m


@dataclass(frozen=True, eq=False)
class PlyLayout:
    """A ply: its draped target mesh (world m), the same vertices flat on the table, and its material."""

    id: str
    target: np.ndarray  # (N,3) m, draped on the tool
    flat: np.ndarray  # (N,3) m, lying on the table (where the cloth starts)
    faces: np.ndarray  # (M,3) int
    material: str
    thickness_m: float
    air_permeable: bool = False


@dataclass(frozen=True, eq=False)
class TableLayout:
    center: np.ndarray  # (3,) m, centre of the top surface
    size: tuple[float, float]  # m, along X and Y
    top_m: float


@dataclass(frozen=True, eq=False)
class Layout:
    name: str
    plan: dict[str, Any]
    plan_path: Path
    tool_vertices: np.ndarray  # (N,3) m
    tool_faces: np.ndarray
    table: TableLayout
    robots: tuple[RobotLayout, ...]
    plies: tuple[PlyLayout, ...]  # in plan order of placing (only the plies of the plan)
    meta: dict[str, Any] = field(default_factory=dict)

    def robot(self, rid: str) -> RobotLayout:
        for r in self.robots:
            if r.id == rid:
                return r
        raise InputError(f"{self.plan_path}: robot {rid} is not in the cell")

    def ply(self, pid: str) -> PlyLayout:
        for p in self.plies:
            if p.id == pid:
                return p
        raise KeyError(pid)


def table_pose(vertices_uv_mm: np.ndarray, transform: dict[str, Any]) -> np.ndarray:
    """Flat pattern on the table: world_xy = R(angle)·uv + offset, z = z_mm (analysis' table_transform)."""
    a = math.radians(float(transform["angle_deg"]))
    r = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    xy = np.asarray(vertices_uv_mm, float) @ r.T + np.asarray(transform["offset_mm"], float)
    z = np.full((len(xy), 1), float(transform["z_mm"]))
    return np.hstack([xy, z]) * MM


def contact_frame(pose: dict[str, Any]) -> np.ndarray:
    """4×4 world frame (m) of a gripper's contact face from a grip/drop dict: X = length, Z = normal."""
    n = np.asarray(pose["normal"], float)
    n /= np.linalg.norm(n)
    d = np.asarray(pose["direction"], float)
    d = d - n * float(d @ n)
    if np.linalg.norm(d) < 1e-9:
        raise InputError(f"gripper {pose.get('gripper')}: direction is parallel to the normal")
    d /= np.linalg.norm(d)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = d, np.cross(n, d), n
    m[:3, 3] = np.asarray(pose["position_mm"], float) * MM
    return m
