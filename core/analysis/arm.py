"""The arm's fixed dimensions and where its wrist sits at a drop (pure Python, millimetres).

A six-axis arm with a spherical wrist (a KUKA KR 210-like arm): its shoulder (A2) sits
:data:`SHOULDER_FORWARD_MM` in front of the A1 axis and :data:`SHOULDER_UP_MM` above the base top; the
flange is :data:`FLANGE_TO_WRIST_MM` from the wrist centre and the gripper stack :data:`STACK_MM` from
the flange to the contact face. A pad presses along its normal, so the wrist centre sits
:data:`WRIST_ABOVE_PAD_MM` out along the drop's normal. The simulation's rig
(``core.motion.kinematics`` / ``rigs``) is built from these numbers, so the analysis and the motion
check reason about the same arm.

A drop close to the rail on a steep near flank puts that wrist under the shoulder (within
:data:`UNDER_SHOULDER_DEG` of the vertical), over the robot's own pedestal: the arm folds over its own
base and, with the carriage abreast of the drop, its plane points into the mould. Measured on the
generated 120-ply half cone: all 11 plies whose only option's motion put an arm into the tool (21
ranges) had the wrist 0.05–0.44 m from A1 and under the shoulder; every clean drop was outside that
cone. Stopping the carriage short along the rail turns the arm's plane along the rail, beside the
flank: :func:`carriage_beside` finds where.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry.vectors import cross3
from ..inputs.cell import Robot

SHOULDER_FORWARD_MM = 350.0  # A2 in front of the A1 axis
SHOULDER_UP_MM = 675.0  # A2 above the base top
FLANGE_TO_WRIST_MM = 215.0  # wrist centre to flange, along the approach
STACK_MM = 450.0  # flange to the grippers' contact faces
WRIST_ABOVE_PAD_MM = STACK_MM + FLANGE_TO_WRIST_MM

#: the gripper bar's slot spacing: one gripper in use hangs this many slots' offsets beside the flange
#: (the rig's, core.motion.carry / rigs)
SLOT_SPACING_MM = 450.0

#: a wrist centre below the shoulder within this angle of the vertical folds the arm, elbow forward
UNDER_SHOULDER_DEG = 45.0
#: how far beyond that cone :func:`carriage_beside` puts the wrist (a single pad's flange sits half a
#: slot along the bar from its pad, either way: 0.225 m of the rig's 0.45 m slots)
BESIDE_MARGIN_MM = 250.0


def wrist_centre(drops_xyz: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Wrist centre (mm) for pads at ``drops_xyz`` pressed along ``normals``: out along the mean normal
    from the pads' centre (the bar's flange sits midway between two pads)."""
    n = np.mean(np.atleast_2d(normals), axis=0)
    n = n / np.linalg.norm(n)
    return np.mean(np.atleast_2d(drops_xyz), axis=0) + WRIST_ABOVE_PAD_MM * n


def slot_offset_mm(index: int, count: int) -> float:
    """Offset (mm) along the bar of slot ``index`` of ``count`` from the bar's middle, the flange."""
    return (index - (count - 1) / 2) * SLOT_SPACING_MM


def single_wrists(
    drop_xyz: np.ndarray, normal: np.ndarray, direction: np.ndarray, offset_mm: float
) -> list[np.ndarray]:
    """Wrist centres (mm) for one gripper at its drop, its slot ``offset_mm`` along the bar: the bar
    as mounted, then turned half a turn about the pad's normal (the rig turns it where that keeps the
    wrist out of the arm's way; a team's bars are never turned). The pad's frame: X = ``direction``,
    Z = ``normal``; the bar runs along its Y, and the flange sits the slot's offset from the pad along
    it, the stack out along the normal."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    d = np.asarray(direction, float)
    d = d - n * float(d @ n)
    y = cross3(n, d / np.linalg.norm(d))
    centre = np.asarray(drop_xyz, float) + WRIST_ABOVE_PAD_MM * n
    return [centre - offset_mm * y, centre + offset_mm * y]


def _level_below(robot: Robot, a: float, wrist: np.ndarray) -> tuple[float, float, float]:
    """(horizontal distance of the wrist from A1, from the shoulder turned towards it, height of the
    shoulder above it), mm, with the carriage at ``a``."""
    top = robot.shoulder(a)
    r = float(np.hypot(*(wrist[:2] - top[:2])))
    return r, r - SHOULDER_FORWARD_MM, float(top[2] + SHOULDER_UP_MM - wrist[2])


def under_shoulder(robot: Robot, a: float, wrist: np.ndarray) -> bool:
    """True if, with the carriage at ``a``, the wrist centre is below the shoulder within
    :data:`UNDER_SHOULDER_DEG` of the vertical (the arm folded over its own pedestal)."""
    _r, level, below = _level_below(robot, a, wrist)
    return below > 0 and level < below * math.tan(math.radians(UNDER_SHOULDER_DEG))


def carriage_beside(robot: Robot, a: float, wrist: np.ndarray) -> list[float]:
    """Carriage positions along the rail that put ``wrist`` out from under the shoulder
    (:data:`BESIDE_MARGIN_MM` beyond the cone), nearest first, short of the drop (towards the table,
    where the robot comes from: the wrist stays ahead of A1 all the way) before beyond it; within the
    axis range. ``a``: the position abreast of the drop. Empty if the wrist is not under the shoulder."""
    if not under_shoulder(robot, a, wrist):
        return []
    d = np.asarray(robot.axis.direction, float)
    dh = np.hypot(d[0], d[1])
    if dh < 1e-9:  # a vertical axis: no way along the rail to move the wrist out
        return []
    u = np.array([d[0], d[1]]) / dh
    _r, _level, below = _level_below(robot, a, wrist)
    need = SHOULDER_FORWARD_MM + below * math.tan(math.radians(UNDER_SHOULDER_DEG)) + BESIDE_MARGIN_MM
    rel = wrist[:2] - robot.shoulder(a)[:2]
    along = float(rel @ u)  # wrist ahead of the base along the rail, at a
    across = float(np.linalg.norm(rel - along * u))
    if across >= need:
        return []
    run = math.sqrt(need * need - across * across)
    towards_table = 1.0 if robot.table_axis_mm > a else -1.0
    out = []
    for sign in (towards_table, -towards_table):
        shift = along + sign * run  # base moved this far along the rail: wrist ``run`` beyond it
        b = a + shift / dh
        if robot.axis.min_mm <= b <= robot.axis.max_mm:
            out.append(b)
    return out
