"""The plybook-level ``transform``: from the frame of the CAD/drape export to plyteam's world frame.

Exports come in the frame of the tool designer (mould along +Y, Y up, origin at a datum hole); the
world frame is mm, tool axis +X, Z up (docs/plybook.md). The transform is a proper rigid motion,
world = R · file + t, applied to every geometry read from a file (tool mesh or STEP, ply meshes,
drape seeds and directions) after the unit scaling.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base import validation
from ..base.errors import InputError

AXES = {
    "+X": (1, 0, 0),
    "-X": (-1, 0, 0),
    "+Y": (0, 1, 0),
    "-Y": (0, -1, 0),
    "+Z": (0, 0, 1),
    "-Z": (0, 0, -1),
}


@dataclass(frozen=True, eq=False)
class Frame:
    rotation: np.ndarray  # (3, 3), proper orthogonal
    translation: np.ndarray  # (3,), mm

    def points(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(p, float) @ self.rotation.T + self.translation

    def vectors(self, v: np.ndarray) -> np.ndarray:
        return np.asarray(v, float) @ self.rotation.T


TRANSFORM_KEYS = frozenset({"tool_axis", "up", "rotation", "euler_xyz_deg", "translation_mm"})
IDENTITY = Frame(np.eye(3), np.zeros(3))


def _axis(doc: dict[str, Any], key: str, where: str) -> np.ndarray:
    name = doc.get(key)
    if name not in AXES:
        raise InputError(f"{where}: transform '{key}' must be one of {', '.join(AXES)}, not {name!r}")
    return np.asarray(AXES[name], float)


def parse_transform(doc: Any, where: str) -> Frame:
    """``{"tool_axis": "+Y", "up": "+Z"}`` (the file's axes that become world +X and +Z), or
    ``{"rotation": 3x3 rows}``, or ``{"euler_xyz_deg": [a, b, c]}`` (extrinsic X, then Y, then Z); each
    with an optional ``translation_mm`` applied after the rotation."""
    if doc is None:
        return IDENTITY
    if not isinstance(doc, dict):
        raise InputError(f"{where}: 'transform' must be an object")
    forms = [k for k in ("tool_axis", "rotation", "euler_xyz_deg") if k in doc]
    if len(forms) > 1:
        raise InputError(
            f"{where}: transform takes one of 'tool_axis'+'up', 'rotation', 'euler_xyz_deg', "
            f"not {' and '.join(forms)}"
        )
    validation.known_keys(doc, TRANSFORM_KEYS, f"{where}: transform")
    rot = np.eye(3)
    if "tool_axis" in doc or "up" in doc:
        ex, ez = _axis(doc, "tool_axis", where), _axis(doc, "up", where)
        if abs(float(ex @ ez)) > 0.5:
            raise InputError(f"{where}: transform 'tool_axis' and 'up' must be different axes")
        rot = np.vstack([ex, np.cross(ez, ex), ez])  # rows: the file's directions of world X, Y, Z
    elif "rotation" in doc:
        try:
            rot = np.asarray(doc["rotation"], float)
        except (TypeError, ValueError):
            rot = np.zeros(0)
        if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
            raise InputError(f"{where}: transform 'rotation' must be 3 rows of 3 numbers")
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise InputError(
                f"{where}: transform 'rotation' must be a proper rotation (orthonormal rows, "
                "determinant +1; mirroring would turn the plies inside out)"
            )
    elif "euler_xyz_deg" in doc:
        ang = (
            np.asarray(doc["euler_xyz_deg"], float) if isinstance(doc["euler_xyz_deg"], list) else np.zeros(0)
        )
        if ang.shape != (3,) or not np.all(np.isfinite(ang)):
            raise InputError(f"{where}: transform 'euler_xyz_deg' must be three angles in degrees")
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_euler("xyz", ang, degrees=True).as_matrix()
    t = doc.get("translation_mm", [0.0, 0.0, 0.0])
    try:
        tv = np.asarray(t, float)
    except (TypeError, ValueError):
        tv = np.zeros(0)
    if tv.shape != (3,) or not np.all(np.isfinite(tv)):
        raise InputError(f"{where}: transform 'translation_mm' must be three numbers")
    return Frame(rot, tv)
