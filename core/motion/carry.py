"""Where a robot's second gripper holds a carried ply while the first one picks or drapes another.

Two plies per trip (docs/optimal.md): the robot holds ply A on one gripper, picks ply B at the table
with another, drapes A, then B. The grippers sit on one bar, so the gripper that only carries (the
*passive* one) is placed relative to the working one, whose pad is exactly on its grip or drop frame:
``length`` along the bar, which runs square to the working pad's normal ``n`` in the direction of a
horizontal ``yaw`` (the bar turns about the working gripper), and ``rise`` along ``n``: the passive pad
is pulled up its mast by that much (a stroke of at most ``STROKE_MAX_M``; idle grippers are pulled up
the same way, ``rigs.IDLE_RAISE_M``). The flange's axis stays the working pad's normal, so nothing leans
over the other robot's side. The rise lifts the carried ply so its lowest point clears what is under
the working gripper by ``CARRY_CLEAR_M``: a ply hangs from its pad at most as far as its flat pattern
reaches beyond the pad (carbon fibre does not stretch), :func:`hang_m`. At the table the bar points to
the robot's own side (the planner's rule ``TripModel.can_share`` has the carried ply hang beside the
table's ply); at a drop the first yaw (own side first, then 45° off it, along the rail, then towards
the other side) whose passive gripper and ply clear the tool's mesh is taken, the rise raised and an
adjustable bar lengthened (up to the cell's ``span_max_mm``) step by step if none does. Pure numpy, m.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis import arm

SLOT_SPACING_M = arm.SLOT_SPACING_MM / 1000  # gripper slots' spacing on the bar at rest (core.analysis.arm)
CARRY_CLEAR_M = 0.05  # a carried ply's lowest point stays this far above the table, the other ply, the tool
STROKE_MAX_M = 0.3  # how far a gripper's pad can be pulled up its mast towards the bar (0.45 m above it)
RISE_STEP_M = 0.05
SPAN_STEP_M = 0.15  # an adjustable bar is lengthened in these steps where the slot distance does not clear

State = tuple[float, float, float]  # (length along the bar, yaw of the bar, rise of the passive pad), m/rad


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


def rise_for(hang: float) -> float:
    """How far the carrying pad is pulled up so a ply hanging ``hang`` below it clears the working pad's
    level by ``CARRY_CLEAR_M`` (at most the stroke: beyond it the report's trip check flags the touch)."""
    return min(STROKE_MAX_M, hang + CARRY_CLEAR_M)


def offset(state: State, normal: np.ndarray) -> np.ndarray | None:
    """The passive pad's position relative to the working one whose pad normal is ``normal`` (None: the
    yaw is along the normal, no bar direction square to it)."""
    length, yaw, rise = state
    n = normal / np.linalg.norm(normal)
    h = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b = h - n * float(h @ n)
    if np.linalg.norm(b) < 1e-6:
        return None
    return length * b / np.linalg.norm(b) + rise * n


def state_of(rel: np.ndarray, normal: np.ndarray) -> State:
    """The state of a passive pad at ``rel`` from a working pad of ``normal`` (inverse of :func:`offset`
    where the bar's direction is horizontal, e.g. a level working pad)."""
    n = normal / np.linalg.norm(normal)
    rise = float(rel @ n)
    b = rel - rise * n
    return float(np.linalg.norm(b)), math.atan2(b[1], b[0]), rise


def lerp(a: State, b: State, u: float) -> State:
    """The state a fraction ``u`` of the way from ``a`` to ``b``: the bar turns the short way round."""
    dyaw = (b[1] - a[1] + math.pi) % (2 * math.pi) - math.pi
    return a[0] + u * (b[0] - a[0]), a[1] + u * dyaw, a[2] + u * (b[2] - a[2])


def clearance(point: np.ndarray, hang: float, pad: float, obstacles: np.ndarray) -> float:
    """Least height of a ply hanging from a pad at ``point`` above the obstacle vertices (inf: none near).

    The ply reaches at most ``hang`` beyond the pad (taken as a disc of radius ``pad``): at a horizontal
    distance ``δ`` beyond the disc it is at most ``sqrt(hang² − δ²)`` below the pad (fibre does not
    stretch), so every vertex within ``pad + hang`` is compared with that lowest reach.
    """
    rho = np.hypot(obstacles[:, 0] - point[0], obstacles[:, 1] - point[1])
    near = rho <= pad + hang
    if not near.any():
        return math.inf
    delta = np.maximum(rho[near] - pad, 0.0)
    reach = np.sqrt(np.maximum(hang * hang - delta * delta, 0.0))
    return float(np.min(point[2] - reach - obstacles[near, 2]))


def own_side_yaw(facing: np.ndarray) -> float:
    """Yaw of the horizontal direction back towards the robot (its own side of the cell)."""
    return math.atan2(-facing[1], -facing[0])


def drop_state(
    anchor: np.ndarray,
    normal: np.ndarray,
    hang: float,
    pad: float,
    length: float,
    facing: np.ndarray,
    rail: np.ndarray,
    obstacles: np.ndarray,
    span_max: float | None = None,
) -> State:
    """Where the passive gripper rides while the working one is at ``anchor`` (a drop of ``normal``).

    Yaws own side first, then 45° either way of it, along the rail either way, and last towards the
    other robot's side (135° either way, then straight across); rises from :func:`rise_for` up to the
    stroke; then an adjustable bar ``SPAN_STEP_M`` longer, up to ``span_max``. The first whose passive
    pad and ply clear ``obstacles`` by ``CARRY_CLEAR_M`` is taken, else the one clearing most.
    """
    own = own_side_yaw(facing)
    along = math.atan2(rail[1], rail[0])
    q = math.pi / 4
    yaws = [own, own + q, own - q, along, along + math.pi, own + 3 * q, own - 3 * q, own + math.pi]
    lengths = [length]
    while span_max is not None and lengths[-1] + SPAN_STEP_M <= span_max + 1e-9:
        lengths.append(lengths[-1] + SPAN_STEP_M)
    best: tuple[float, State] | None = None
    for n in lengths:
        rise = rise_for(hang)
        while rise <= STROKE_MAX_M + 1e-9:
            for yaw in yaws:
                off = offset((n, yaw, rise), normal)
                if off is None:
                    continue
                c = clearance(anchor + off, hang, pad, obstacles)
                if c >= CARRY_CLEAR_M:
                    return n, yaw, rise
                if best is None or c > best[0]:
                    best = (c, (n, yaw, rise))
            rise += RISE_STEP_M
    return best[1] if best is not None else (length, own, rise_for(hang))
