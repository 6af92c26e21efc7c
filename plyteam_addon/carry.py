"""Where a robot's second gripper holds a carried ply while the first one picks or drapes another.

Two plies per trip (docs/optimal.md): the robot holds ply A on one gripper, picks ply B at the table
with another, drapes A, then B. The grippers sit on one bar, a slot distance apart, so the gripper that
only carries (the *passive* one) is placed by turning and tilting the bar about the working gripper's
contact: it is ``L·(cos θ·h + sin θ·z)`` from it, ``L`` the slot distance, ``h`` a horizontal direction
(yaw), ``θ`` the bar's tilt. The tilt lifts the carried ply so its lowest point clears what is under the
working gripper by ``CARRY_CLEAR_M``: a ply hangs from its pad at most as far as its flat pattern
reaches beyond the pad (carbon fibre does not stretch), :func:`hang_m`. At the table the bar points to
the robot's own side (the planner's rule ``TripModel.can_share`` has the carried ply hang beside the
table's ply); at a drop the first yaw (own side first, then along the rail) whose carried ply clears the
tool mesh is taken, the tilt raised step by step if none does. Pure numpy, metres.
"""

from __future__ import annotations

import math

import numpy as np

SLOT_SPACING_M = 0.45  # lateral spacing of the gripper slots on the bar at rest (the rig's, rigs.py)
SPAN_STEP_M = 0.15  # an adjustable bar is lengthened in these steps where the slot distance does not clear
CARRY_CLEAR_M = 0.05  # a carried ply's lowest point stays this far above the table, the other ply, the tool
TILT_MIN_DEG = 10.0  # the bar is tilted at least this much while one gripper only carries
TILT_MAX_DEG = 60.0  # and at most this much (the arm's wrist, the carried pad turning on its mount)
TILT_STEP_DEG = 5.0


def slot_distance(gripper_ids: list[str], a: str, b: str) -> float:
    """Distance of two grippers' slots on the bar (m)."""
    return abs(gripper_ids.index(a) - gripper_ids.index(b)) * SLOT_SPACING_M


def hang_m(flat: np.ndarray, grip: np.ndarray, length_m: float, width_m: float) -> float:
    """How far below its pad a ply held by one gripper can hang: the farthest vertex of the flat pattern
    from the pad's rectangle (``grip``: the pad's contact frame on the flat pattern, X = pad length)."""
    local = (flat - grip[:3, 3]) @ grip[:3, :3]
    dx = np.maximum(np.abs(local[:, 0]) - length_m / 2, 0.0)
    dy = np.maximum(np.abs(local[:, 1]) - width_m / 2, 0.0)
    return float(np.max(np.hypot(dx, dy))) if len(flat) else 0.0


def tilt_for(hang: float, length: float) -> float:
    """The bar's tilt (rad) that lifts a ply hanging ``hang`` below its pad clear of the working pad's level."""
    need = (hang + CARRY_CLEAR_M) / length if length > 0 else 1.0
    lo, hi = math.radians(TILT_MIN_DEG), math.radians(TILT_MAX_DEG)
    return float(np.clip(math.asin(min(1.0, need)), lo, hi))


def beam_offset(length: float, yaw: float, tilt: float) -> np.ndarray:
    """The passive gripper's position relative to the working one (world, m)."""
    c = math.cos(tilt)
    return length * np.array([c * math.cos(yaw), c * math.sin(yaw), math.sin(tilt)])


def offset_angles(offset: np.ndarray) -> tuple[float, float, float]:
    """(length, yaw, tilt) of a relative position: the inverse of :func:`beam_offset`."""
    length = float(np.linalg.norm(offset))
    yaw = math.atan2(offset[1], offset[0])
    tilt = math.asin(float(np.clip(offset[2] / length, -1, 1))) if length > 0 else 0.0
    return length, yaw, tilt


def lerp_offset(a: tuple[float, float, float], b: tuple[float, float, float], u: float) -> np.ndarray:
    """The relative position a fraction ``u`` of the way from (length, yaw, tilt) ``a`` to ``b``: the
    bar's length and tilt change linearly, it turns the short way round."""
    dyaw = (b[1] - a[1] + math.pi) % (2 * math.pi) - math.pi
    return beam_offset(a[0] + u * (b[0] - a[0]), a[1] + u * dyaw, a[2] + u * (b[2] - a[2]))


def clearance(point: np.ndarray, hang: float, radius: float, obstacles: np.ndarray) -> float:
    """Height of a hanging ply's lowest point (``hang`` below ``point``) above the highest obstacle vertex
    within ``radius`` horizontally (inf if none is below it)."""
    near = np.hypot(obstacles[:, 0] - point[0], obstacles[:, 1] - point[1]) <= radius
    if not near.any():
        return math.inf
    return float(point[2] - hang - obstacles[near, 2].max())


def own_side_yaw(facing: np.ndarray) -> float:
    """Yaw of the horizontal direction back towards the robot (its own side of the cell)."""
    return math.atan2(-facing[1], -facing[0])


def table_length(slot: float, hang: float, span_max: float | None) -> float:
    """The bar's length between the two grippers at the table: the slot distance, lengthened (up to the
    cell's ``span_max``) only where even the steepest tilt would not lift the carried ply clear."""
    need = (hang + CARRY_CLEAR_M) / math.sin(math.radians(TILT_MAX_DEG))
    return max(slot, min(need, span_max)) if span_max else slot


def drop_offset(
    anchor: np.ndarray,
    normal: np.ndarray,
    hang: float,
    radius: float,
    length: float,
    facing: np.ndarray,
    rail: np.ndarray,
    obstacles: np.ndarray,
    span_max: float | None = None,
) -> tuple[float, float, float]:
    """(length, yaw, tilt) of the passive gripper while the working one is at ``anchor`` (a drop).

    Yaws are tried own side first, then 45° either way of it, along the rail either way, and last the
    directions towards the other robot's side (135° either way, then straight across); the tilt
    from :func:`tilt_for` up to ``TILT_MAX_DEG``; a bar closer than ``90° − TILT_MAX_DEG`` to the working
    pad's ``normal`` is skipped (that pad would turn on its mount by more than the tilt limit). The first
    that clears ``obstacles`` by ``CARRY_CLEAR_M`` is taken, else the one clearing most. Where none
    does at ``length``, an adjustable bar is lengthened in ``SPAN_STEP_M`` steps up to ``span_max``.
    """
    own = own_side_yaw(facing)
    along = math.atan2(rail[1], rail[0])
    q = math.pi / 4
    yaws = [own, own + q, own - q, along, along + math.pi, own + 3 * q, own - 3 * q, own + math.pi]
    lengths = [length]
    while span_max is not None and lengths[-1] + SPAN_STEP_M <= span_max + 1e-9:
        lengths.append(lengths[-1] + SPAN_STEP_M)
    best: tuple[float, float, float, float] | None = None
    for n in lengths:
        tilt = tilt_for(hang, n)
        while tilt <= math.radians(TILT_MAX_DEG) + 1e-9:
            for yaw in yaws:
                off = beam_offset(n, yaw, tilt)
                if abs(float(off @ normal)) > n * math.sin(math.radians(TILT_MAX_DEG)) + 1e-9:
                    continue
                c = clearance(anchor + off, hang, radius, obstacles)
                if c >= CARRY_CLEAR_M:
                    return n, yaw, tilt
                if best is None or c > best[0]:
                    best = (c, n, yaw, tilt)
            tilt += math.radians(TILT_STEP_DEG)
    if best is None:  # every yaw too close to the normal: square to it, towards the robot's own side
        return length, own_side_yaw(facing), tilt_for(hang, length)
    return best[1], best[2], best[3]
