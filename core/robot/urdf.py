"""Robots from a URDF file: its six named joints read into the same :class:`ArmModel` as the catalogue.

The file is parsed and its zero pose evaluated with ``yourdfpy`` (imported here only, so plyteam runs
without it until a cell names a URDF; ``pip install plyteam[urdf]``; it is not bundled into the Blender
extension, see docs/robots.md). From the joint axes in the zero pose the dimension-drawing offsets are
measured, and each URDF joint is mapped onto KUKA's A1–A6 convention by a sign and an offset
(``A = sign·q + offset``), so a URDF whose zero pose or axis directions differ still gives the arm the
closed-form kinematics expects. Shapes it cannot describe are refused with one line: a loop, a missing
joint, A1 not vertical through the base origin, A2/A3 not parallel and horizontal, a wrist whose axes do not
meet in one point, a flange off the A6 axis.

A URDF carries no accelerations: the cell gives them, or each joint is assumed to reach its top speed in
:data:`RAMP_S` (the slowest ramp of the built-in KUKA figures, so no slower than any of them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base import validation
from ..base.errors import InputError
from .catalogue import MODELS
from .model import JOINTS, ArmGeometry, ArmModel, Joint, checked

MAX_URDF_BYTES = 8 * 1024 * 1024
#: seconds to top speed when the cell gives no acceleration: the longest v/a among the built-in joints
RAMP_S = max(j.speed_deg_s / j.accel_deg_s2 for m in MODELS.values() for j in m.joints)
_TOL_MM = 0.5  # axes that should meet or be parallel may miss by this much (the files' rounding)
_TOL_DIR = 1e-4


@dataclass(frozen=True)
class UrdfArm:
    """An arm read from a URDF: the model, and how its joints map onto A1..A6 (deg)."""

    model: ArmModel
    path: Path
    urdf_joints: tuple[str, ...]
    signs: tuple[float, ...]
    offsets_deg: tuple[float, ...]
    flange_link: str

    def to_urdf(self, q_deg) -> np.ndarray:
        """The URDF joint values (rad) of the KUKA joint vector ``q_deg``."""
        q = np.asarray(q_deg, float)
        return np.radians((q - np.array(self.offsets_deg)) * np.array(self.signs))

    def from_urdf(self, q_rad) -> np.ndarray:
        return np.degrees(np.asarray(q_rad, float)) * np.array(self.signs) + np.array(self.offsets_deg)


def _library():
    try:
        import yourdfpy
    except ImportError:
        raise InputError(
            "robots from a URDF need the yourdfpy package (pip install 'plyteam[urdf]' or yourdfpy)"
        ) from None
    return yourdfpy


def _tree_problem(joints) -> str | None:
    """Why the joints do not form a tree (a link with two parents, a cycle), or None."""
    parent: dict[str, str] = {}
    for j in joints:
        if j.child in parent:
            return f"link {j.child!r} is the child of two joints (a kinematic loop)"
        parent[j.child] = j.parent
    for start in parent:
        seen, link = {start}, start
        while link in parent:
            link = parent[link]
            if link in seen:
                return f"the joints form a cycle through link {link!r} (a kinematic loop)"
            seen.add(link)
    return None


def _axis_line(tf: np.ndarray, axis) -> tuple[np.ndarray, np.ndarray]:
    """A point (mm) and the unit direction of a joint axis, in the base frame."""
    d = tf[:3, :3] @ np.asarray(axis, float)
    return tf[:3, 3] * 1000.0, d / np.linalg.norm(d)


def _closest(p1, d1, p2, d2) -> tuple[np.ndarray, float]:
    """Midpoint and distance of the closest points of two non-parallel lines."""
    n = np.cross(d1, d2)
    nn = float(n @ n)
    t1 = float(np.cross(p2 - p1, d2) @ n) / nn
    t2 = float(np.cross(p2 - p1, d1) @ n) / nn
    a, b = p1 + t1 * d1, p2 + t2 * d2
    return (a + b) / 2, float(np.linalg.norm(a - b))


def _angle_xz(v) -> float:
    """Angle (rad) of a vector in the arm plane in the convention (cos ψ, -sin ψ) = (x, z)."""
    return math.atan2(-v[2], v[0])


def load_urdf(
    path: str | Path,
    joints: list[str] | tuple[str, ...],
    where: str,
    *,
    accelerations_deg_s2: list[float] | None = None,
    flange: str | None = None,
    name: str | None = None,
) -> UrdfArm:
    """Read the arm whose A1..A6 are the URDF joints ``joints`` (in order) from ``path``."""
    path = Path(path)
    w = f"{where}: URDF {path.name}"
    data = validation.read_bytes(path, f"{where}: URDF", MAX_URDF_BYTES)
    if len(joints) != 6 or len(set(joints)) != 6 or not all(isinstance(j, str) for j in joints):
        raise InputError(f"{w}: 'joints' must name six different joints, A1 to A6 in order")
    yourdfpy = _library()
    try:
        from io import BytesIO

        parsed = yourdfpy.URDF.load(BytesIO(data), build_scene_graph=False, load_meshes=False)
    except Exception as exc:  # the library raises many kinds on a malformed file
        raise InputError(f"{w}: cannot be read as a URDF ({type(exc).__name__}: {exc})"[:300]) from None
    problem = _tree_problem(parsed.robot.joints)
    if problem:
        raise InputError(f"{w}: {problem}")
    by_name = {j.name: j for j in parsed.robot.joints}
    for k, jn in enumerate(joints):
        if jn not in by_name:
            known = ", ".join(sorted(by_name))[:200]
            raise InputError(f"{w}: has no joint {jn!r} for {JOINTS[k]} (its joints: {known})")
        if by_name[jn].type not in ("revolute", "continuous"):
            raise InputError(f"{w}: joint {jn!r} ({JOINTS[k]}) is {by_name[jn].type}, not revolute")
    urdf = yourdfpy.URDF(robot=parsed.robot, build_scene_graph=True, load_meshes=False)
    base = urdf.base_link
    urdf.update_cfg(np.zeros(urdf.num_actuated_joints))
    lines = [_axis_line(urdf.get_transform(by_name[jn].child, base), by_name[jn].axis) for jn in joints]
    flange_link = flange or ("flange" if "flange" in urdf.link_map else by_name[joints[5]].child)
    if flange_link not in urdf.link_map:
        raise InputError(f"{w}: has no link {flange_link!r} for the flange")
    flange_at = urdf.get_transform(flange_link, base)[:3, 3] * 1000.0
    geometry, signs, offsets = _measure(lines, flange_at, w)
    ranges, speeds = [], []
    for k, jn in enumerate(joints):
        j = by_name[jn]
        lo, hi = (
            (j.limit.lower, j.limit.upper)
            if j.limit is not None and j.type == "revolute"
            else (-math.pi, math.pi)
        )
        if lo is None or hi is None or not lo < hi:
            raise InputError(f"{w}: joint {jn!r} ({JOINTS[k]}) has an empty range {lo}..{hi} rad")
        a, b = sorted((signs[k] * math.degrees(lo) + offsets[k], signs[k] * math.degrees(hi) + offsets[k]))
        ranges.append((a, b))
        v = j.limit.velocity if j.limit is not None else None
        if v is None or not v > 0:
            raise InputError(f"{w}: joint {jn!r} ({JOINTS[k]}) gives no positive velocity limit")
        speeds.append(math.degrees(v))
    if accelerations_deg_s2 is None:
        accels = [v / RAMP_S for v in speeds]
        note = f"; accelerations assumed: top speed in {RAMP_S:.2f} s"
    else:
        if len(accelerations_deg_s2) != 6:
            raise InputError(f"{w}: 'accelerations_deg_s2' must give six numbers, A1 to A6")
        accels, note = [float(a) for a in accelerations_deg_s2], "; accelerations from the cell"
    model = ArmModel(
        name=name or urdf.robot.name or path.stem,
        geometry=geometry,
        joints=tuple(
            Joint(n, lo, hi, v, a) for n, (lo, hi), v, a in zip(JOINTS, ranges, speeds, accels, strict=True)
        ),
        source=f"URDF {path.name}{note}",
    )
    return UrdfArm(checked(model, w), path, tuple(joints), tuple(signs), tuple(offsets), flange_link)


def _measure(lines, flange_at: np.ndarray, w: str) -> tuple[ArmGeometry, list[float], list[float]]:
    """The six offsets, and per joint the sign and offset (deg) that map the URDF's zero onto KUKA's."""
    (p1, u1), (p2, u2), (p3, u3), (p4, u4), (p5, u5), (p6, u6) = lines
    z, y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    if abs(abs(u1 @ z) - 1) > _TOL_DIR or math.hypot(p1[0], p1[1]) > _TOL_MM:
        raise InputError(f"{w}: A1 must be vertical through the base frame's origin (a floor-mounted arm)")
    for k, u in ((2, u2), (3, u3), (5, u5)):
        if abs(abs(u @ y) - 1) > _TOL_DIR:
            raise InputError(
                f"{w}: A{k} must point along the base's Y in the zero pose (the arm facing +X), not {np.round(u, 3).tolist()}"
            )
    wc, miss = _closest(p4, u4, p5, u5)
    wc6, miss6 = _closest(p6, u6, p5, u5)
    if miss > _TOL_MM or miss6 > _TOL_MM or np.linalg.norm(wc - wc6) > _TOL_MM or abs(u4 @ u5) > _TOL_DIR:
        raise InputError(
            f"{w}: A4, A5 and A6 do not meet in one point (the closed form needs a spherical wrist)"
        )
    shoulder = np.array([p2[0], 0.0, p2[2]])  # A2..A6 lie along Y: their Y coordinate is arbitrary
    a1, d1 = float(p2[0]), float(p2[2])
    if a1 < -_TOL_MM:
        raise InputError(f"{w}: A2 lies behind A1 in the zero pose (the arm must face +X)")
    elbow = np.array([p3[0], 0.0, p3[2]])
    upper = elbow - shoulder
    a2 = float(np.hypot(upper[0], upper[2]))
    if a2 < 1.0:
        raise InputError(f"{w}: A3 coincides with A2 (no upper arm)")
    psi2 = _angle_xz(upper)
    fore = np.array([wc[0], 0.0, wc[2]]) - elbow
    along = u4 if float(fore @ u4) >= 0 else -u4  # the forearm's direction, elbow -> wrist
    theta = _angle_xz(along)
    c, s = math.cos(theta), math.sin(theta)
    d4 = float(c * fore[0] - s * fore[2])  # Ry(θ)ᵀ · fore = (d4, 0, a3)
    a3 = float(s * fore[0] + c * fore[2])
    out = flange_at - wc
    d6 = float(np.linalg.norm(out))
    if d6 > _TOL_MM and np.linalg.norm(np.cross(out / d6, u6)) > 1e-3:
        raise InputError(f"{w}: the flange does not lie on the A6 axis")
    fl = out / d6 if d6 > _TOL_MM else along
    psi5 = _angle_xz(fl) - theta
    signs = [
        1.0 if u1 @ z < 0 else -1.0,  # KUKA: A1 about -Z
        1.0 if u2 @ y > 0 else -1.0,  # A2, A3, A5 about +Y
        1.0 if u3 @ y > 0 else -1.0,
        1.0 if u4 @ along < 0 else -1.0,  # A4 about -X (against the forearm)
        1.0 if u5 @ y > 0 else -1.0,
        1.0 if u6 @ fl < 0 else -1.0,  # A6 about -X (into the flange)
    ]
    offsets = [0.0, math.degrees(psi2), math.degrees(theta - psi2), 0.0, math.degrees(psi5), 0.0]
    offsets = [round((o + 180.0) % 360.0 - 180.0, 9) for o in offsets]
    return ArmGeometry(a1=a1, d1=d1, a2=a2, a3=a3, d4=d4, d6=d6), signs, offsets
