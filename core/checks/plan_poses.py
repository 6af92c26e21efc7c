"""Every plan field the simulation reads, in its physical range, before Blender starts.

The Blender layer (``core/motion/layout.py`` and ``timeline.py``) builds rigs and cloth from
each action's ``axis`` (carriage from/to), a pick's ``grips`` (``gripper``, ``uv_mm``, ``angle_deg``,
``position_mm``, ``normal``, ``direction``) and a place's ``drops`` (the same and ``bend_radius_mm``).
The JSON Schema only says they are numbers; here each is held against what the plybook and the cell
allow, so a plan edited by hand or by another tool is refused with one line instead of being simulated
as valid (a grip far off its ply) or crashing the child (a position of 1e12 mm).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from shapely.geometry import Point

from ..analysis import arm
from ..geometry.measures import FLAT_RADIUS_MM
from ..inputs.cell import Cell, Robot
from ..inputs.plybook import Plybook
from ..model.kinds import ActionKind
from ..model.plan import Plan, PlanAction, Pose

#: a normal or direction is a unit vector; plans round them to 6 decimals
UNIT_TOLERANCE = 1e-3
#: slack on a carriage position against its axis range (plans round to 0.001 mm)
AXIS_TOLERANCE_MM = 1.0
POSES = {ActionKind.PICK: "grips", ActionKind.PLACE: "drops"}


def _unit(v: Sequence[float]) -> bool:
    return abs(math.hypot(*v) - 1.0) <= UNIT_TOLERANCE


def _pad_reach_mm(robot: Robot, gripper: str) -> float:
    """The farthest a gripper's pad can lie from its robot's base (mm), a bound by the triangle
    inequality: the arm sized from ``reach_mm`` and a pad length; a real arm (``model``) from its base
    top through A2 (``hypot(a1, d1)``), the upper arm, the forearm to the wrist centre, the flange
    (``d6``), the bar's stack and the pad's slot along the bar, and a pad length (a pad on a slot
    of a bar spread for a long ply lies that slot's offset beside the flange: measured, the 80-ply
    plate's S071 on the KR 210 cell, 24 mm beyond the arm-and-pad figure alone)."""
    ids = [g.id for g in robot.grippers]
    gtype = robot.grippers[ids.index(gripper)].type
    if robot.model is None:
        return robot.reach_mm + gtype.length_mm
    g = robot.model.geometry
    slot = abs(arm.slot_offset_mm(ids.index(gripper), len(ids)))
    return math.hypot(g.a1, g.d1) + g.a2 + g.forearm + g.d6 + arm.STACK_MM + slot + gtype.length_mm


def _reach_gap_mm(cell: Cell, gripper: str, p: np.ndarray) -> float:
    """How far ``p`` lies beyond the reach of the gripper's robot from any carriage position (<= 0: reached)."""
    r = cell.robot_of_gripper(gripper)
    a0, a1 = r.shoulder(r.axis.min_mm), r.shoulder(r.axis.max_mm)
    seg = a1 - a0
    t = 0.0 if not seg.any() else float(np.clip(np.dot(p - a0, seg) / np.dot(seg, seg), 0.0, 1.0))
    return float(np.linalg.norm(p - (a0 + t * seg))) - _pad_reach_mm(r, gripper)


def _angle_and_bend(pose: Pose) -> tuple[float | None, float | None]:
    """(angle_deg, bend_radius_mm) of a pose: a grip's angle and a drop's bend, and the ones a plan
    edited by hand may add (a drop's angle, a grip's bend: the schema allows them, the simulation must
    not meet them out of range either)."""
    return pose.angle_deg, pose.bend_radius_mm


def _pose_problems(pose: Pose, k: int, a: PlanAction, book: Plybook, cell: Cell) -> list[str]:
    key = POSES[a.kind]
    where = f"{key}[{k}]"
    g = pose.gripper
    if g not in a.grippers:
        return [f"{where}: gripper {g} is not one of the action's grippers"]
    try:
        robot = cell.robot_of_gripper(g)
    except KeyError:
        return [f"{where}: gripper {g} is not in the cell"]
    if robot.id not in a.robots:
        return [f"{where}: gripper {g} is on robot {robot.id}, which is not one of the action's robots"]
    out = []
    for field in ("normal", "direction"):
        v = getattr(pose, field)
        if not _unit(v):
            out.append(f"{where}: '{field}' {list(v)} is not a unit vector")
    p = np.asarray(pose.position_mm, float)
    gap = _reach_gap_mm(cell, g, p)
    if gap > 0:
        out.append(
            f"{where}: 'position_mm' {[round(x, 1) for x in p.tolist()]} lies {gap:.0f} mm beyond the reach "
            f"of robot {robot.id} (its arm, its bar and a pad length from every carriage position)"
        )
    if pose.uv_mm is not None:
        gtype = next(x.type for x in robot.grippers if x.id == g)
        outline = book.ply(a.ply).outline
        gap = outline.distance(Point(pose.uv_mm[:2]))
        if gap > gtype.length_mm:
            out.append(
                f"{where}: 'uv_mm' {list(pose.uv_mm)} lies {gap:.0f} mm outside the flat pattern of ply "
                f"{a.ply} (more than a pad length, {gtype.length_mm:g} mm)"
            )
    angle, bend = _angle_and_bend(pose)
    if angle is not None and not -360.0 <= angle <= 360.0:
        out.append(f"{where}: 'angle_deg' {angle} is outside -360..360 deg")
    if bend is not None and not 0.0 < bend <= FLAT_RADIUS_MM:
        out.append(f"{where}: 'bend_radius_mm' {bend} is outside 0..{FLAT_RADIUS_MM:g} mm (null: flat)")
    return out


def _axis_problems(a: PlanAction, cell: Cell) -> list[str]:
    out = []
    for rid, ax in a.axis.items():
        if rid not in a.robots:
            out.append(f"axis: robot {rid} is not one of the action's robots")
            continue
        axis = cell.robot(rid).axis
        for end in ("from_mm", "to_mm"):
            v = getattr(ax, end)
            if not axis.min_mm - AXIS_TOLERANCE_MM <= v <= axis.max_mm + AXIS_TOLERANCE_MM:
                out.append(
                    f"axis {rid} '{end}' {v:g} is outside its linear axis {axis.min_mm:g}..{axis.max_mm:g} mm"
                )
    return out


def pose_problems(plan: Plan, book: Plybook, cell: Cell) -> list[str]:
    """What the simulation would read out of range: per action its axis, grips and drops (first per action).

    ``plan`` is schema-valid and passed :func:`core.model.plan.intrinsic_problems` (its plies are the
    plybook's and its robots the cell's): a pick has one grip and a place one drop per gripper; every
    value is read through the typed plan.
    """
    problems = []
    for k, a in enumerate(plan.actions):
        where = f"actions[{k}] ({a.kind} {a.ply})"
        found = _axis_problems(a, cell)
        key = POSES.get(a.kind)
        if key is not None:
            poses = a.poses
            named = [p.gripper for p in poses]
            if sorted(named) != sorted(a.grippers) or not poses:
                found.append(
                    f"'{key}' name gripper(s) {', '.join(named) or 'none'}, not one each of the "
                    f"action's grippers {', '.join(a.grippers) or '(none)'}"
                )
            for j, pose in enumerate(poses):
                found += _pose_problems(pose, j, a, book, cell)
        problems += [f"{where}: {f}" for f in found[:1]]
    return problems
