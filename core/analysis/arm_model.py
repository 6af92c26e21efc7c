"""The real arm a cell names (``core.robot``) at the poses the timeline moves through (mm, deg, s).

When a robot names a model, this is where the analysis asks it: can it grip and lay a gripper option
(some configuration within the joint ranges reaches the flange pose), and how long its pick, place and
return motions take (synchronised PTPs, E1 included). The rig builds the same flange poses from the
same pads (``plyteam_addon.sim.rigs.flange_and_grippers``) and drives the same model, so the analysis,
the planners' durations and the simulation agree on one arm.

The poses, per robot of an option (docs/robots.md, "Timing of an option"): *home* (the parked and
tucked pose: flange :data:`HOME_FLANGE_MM` in front of A1, facing down) with the carriage at the table;
*approach* (the grip lifted :data:`HOVER_MM` along its normal), *grip*, *lift* (:data:`LIFT_MM` up),
then with the carriage at the drop *over* (the drop :data:`HOVER_MM` up), *drop*, *retreat*
(:data:`RETREAT_MM` up) and home again at the table.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry.vectors import cross3, mean_rows, norm
from ..inputs.cell import Robot
from ..robot import ptp
from ..robot.kinematics import PoseRefused, Solution, continuous_run, solve
from . import arm

HOVER_MM = 250.0  # approach / hover distance above a contact along its normal
LIFT_MM = 350.0  # lift above the table after gripping
RETREAT_MM = 350.0  # straight up off a drop before tucking in
#: the home pose's flange in the robot's base frame (in front of A1, above the base top), facing down
HOME_FLANGE_MM = (1350.0, 0.0, 1450.0)
#: where the joint search starts before the first pose (KUKA's angles, deg): the rig's start
START_DEG = (0.0, -72.8, 90.0, 0.0, 68.8, 0.0)


def facing(robot: Robot) -> np.ndarray:
    """The horizontal direction the arm reaches at A1 = 0: across the rail, towards the cell's middle."""
    return np.array([0.0, -math.copysign(1.0, float(robot.axis.origin_mm[1]) or 1.0), 0.0])


def base_frame(robot: Robot, a: float) -> np.ndarray:
    """World pose (mm) of the robot's base (KUKA ROBROOT: on A1 at the base top) with the carriage at ``a``."""
    m = np.eye(4)
    x, z = facing(robot), np.array([0.0, 0.0, 1.0])
    m[:3, 0], m[:3, 1], m[:3, 2] = x, cross3(z, x), z
    m[:3, 3] = robot.shoulder(a)
    return m


def home_pose() -> np.ndarray:
    """The home flange pose in the base frame: X (the approach) down, Z forward."""
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = (0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)
    m[:3, 3] = HOME_FLANGE_MM
    return m


def pad_frame(pose: dict[str, Any], lift_mm: float = 0.0, vertical: bool = False) -> np.ndarray:
    """World frame (mm) of a gripper's contact face from a grip/drop dict (X = length, Z = normal),
    moved ``lift_mm`` along its normal (``vertical``: straight up)."""
    n = np.asarray(pose["normal"], float)
    n = n / norm(n)
    d = np.asarray(pose["direction"], float)
    d = d - n * float(d @ n)
    d = d / norm(d)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = d, cross3(n, d), n
    m[:3, 3] = np.asarray(pose["position_mm"], float) + lift_mm * (
        np.array([0.0, 0.0, 1.0]) if vertical else n
    )
    return m


def _slot(index: int, count: int, turned: bool) -> np.ndarray:
    """A gripper's contact frame in the flange frame (the rig's ``slot_matrix``, mm), turned half a turn
    about its normal with ``turned``."""
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = (0, 0, 1), (0, 1, 0), (-1, 0, 0)
    m[:3, 3] = (arm.STACK_MM, arm.slot_offset_mm(index, count), 0.0)
    return m @ np.diag([-1.0, -1.0, 1.0, 1.0]) if turned else m


@functools.cache
def _slot_inverse(index: int, count: int, turned: bool) -> np.ndarray:
    """``inv(_slot(...))``: the same LAPACK inverse of the same matrix each time, so computed once (the
    timeline asks it at every sampled pose of every carry; read-only, as it is shared)."""
    m = np.linalg.inv(_slot(index, count, turned))
    m.flags.writeable = False
    return m


def _about_normal(share: float) -> np.ndarray:
    """``share`` of half a turn about the contact normal (the rig's ``_about_normal``)."""
    c, s = math.cos(math.pi * share), math.sin(math.pi * share)
    m = np.eye(4)
    m[:2, :2] = ((c, -s), (s, c))
    return m


def flange_of(robot: Robot, pads: dict[str, np.ndarray], turned: bool | float = False) -> np.ndarray:
    """World flange pose (mm) holding the contact frames ``pads`` (gripper id -> 4×4), as the rig does:
    one pad hangs from its slot on the bar (a share of ``turned`` between 0 and 1: the bar's half turn
    under way, ``core.motion.timeline.BarTurn``); two pads put the bar through both, the flange
    midway, its X against their mean normal."""
    ids = [g.id for g in robot.grippers]
    used = sorted(pads, key=ids.index)
    if len(used) == 1:
        g = used[0]
        if 0.0 < float(turned) < 1.0:
            slot = _slot(ids.index(g), len(ids), False) @ _about_normal(float(turned))
            return pads[g] @ np.linalg.inv(slot)
        return pads[g] @ _slot_inverse(ids.index(g), len(ids), bool(turned))
    pts = [pads[g][:3, 3] for g in used]
    nrm = mean_rows([pads[g][:3, 2] for g in used])
    nrm /= norm(nrm)
    b = pts[-1] - pts[0]
    b -= -nrm * float(b @ -nrm)
    b /= norm(b)
    f = np.eye(4)
    f[:3, 0], f[:3, 1], f[:3, 2] = -nrm, b, cross3(-nrm, b)
    f[:3, 3] = mean_rows(pts) + arm.STACK_MM * nrm
    return f


def flanges_of(robot: Robot, pads: dict[str, np.ndarray], turned: bool | np.ndarray = False) -> np.ndarray:
    """(N, 4, 4) :func:`flange_of` of N poses of the same pads (gripper id -> (N, 4, 4) contact frames)
    in one numpy pass: the same operations elementwise in the same order (the dots of three summed left
    to right, as ``v.dot(w)`` of three values; one pad's product is the 4×4 one, matrix by matrix), so
    each pose's flange is :func:`flange_of`'s to the bit (a carry's sampled path asks hundreds).
    ``turned``: one pad's bar turned half a turn, or per pose the share of that turn."""
    ids = [g.id for g in robot.grippers]
    used = sorted(pads, key=ids.index)
    if len(used) == 1:
        g = used[0]
        i, n = ids.index(g), len(ids)
        if np.ndim(turned) == 0:
            return pads[g] @ _slot_inverse(i, n, bool(turned))
        shares = np.asarray(turned, float)
        inv = np.where((shares >= 1.0)[:, None, None], _slot_inverse(i, n, True), _slot_inverse(i, n, False))
        part = (shares > 0.0) & (shares < 1.0)
        if part.any():
            slot = _slot(i, n, False)
            inv[part] = np.linalg.inv(np.array([slot @ _about_normal(x) for x in shares[part].tolist()]))
        return pads[g] @ inv
    pts = [pads[g][:, :3, 3] for g in used]
    nrm = pads[used[0]][:, :3, 2]
    for g in used[1:]:
        nrm = nrm + pads[g][:, :3, 2]
    nrm = nrm / len(used)
    nrm = nrm / _lengths(nrm)[:, None]
    a = -nrm
    b = pts[-1] - pts[0]
    b = b - a * _dots(b, a)[:, None]
    b = b / _lengths(b)[:, None]
    f = np.zeros((len(nrm), 4, 4))
    f[:, 3, 3] = 1.0
    f[:, :3, 0], f[:, :3, 1] = a, b
    f[:, 0, 2] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    f[:, 1, 2] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    f[:, 2, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    mid = pts[0]
    for p in pts[1:]:
        mid = mid + p
    f[:, :3, 3] = mid / len(pts) + arm.STACK_MM * nrm
    return f


def _dots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row by row ``a[k].dot(b[k])`` of (N, 3) arrays, summed left to right as numpy's dot of three."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _lengths(v: np.ndarray) -> np.ndarray:
    """Row by row :func:`norm` of an (N, 3) array."""
    return np.sqrt(_dots(v, v))


def joints(robot: Robot, a: float, flange_world: np.ndarray, previous=None) -> Solution:
    """The model's joints reaching ``flange_world`` with the carriage at ``a`` (nearest ``previous``);
    raises :class:`PoseRefused` when no configuration within the ranges does."""
    assert robot.model is not None
    local = np.linalg.inv(base_frame(robot, a)) @ flange_world
    return solve(robot.model, local, START_DEG if previous is None else previous)


def _mine(robot: Robot, poses: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [p for p in poses if str(p["gripper"]).split(".")[0] == robot.id]


def _why(e: PoseRefused) -> str:
    if e.unit == "mm":
        return f"its wrist centre would be {e.value:.0f} mm from A2 (the arm reaches {e.limit:.0f} mm)"
    need = f"{e.value:.0f}" if round(e.value) != round(e.limit) else f"{e.value:.1f}"  # 168.4 vs 168
    return f"{e.joint} would need {need}° (limit {e.limit:g}°)"


def refusal(
    robot: Robot, a: float, grips: list[dict[str, Any]], drops: list[dict[str, Any]], team: bool
) -> str | None:
    """Why ``robot``'s model cannot grip these pads on the table or lay them with the carriage at ``a``,
    naming the joint and its limit; None when it can. One gripper alone may hang from its slot either
    way (the rig turns the bar where that suits the arm); a team's bars are never turned."""
    grips, drops = _mine(robot, grips), _mine(robot, drops)
    names = ", ".join(str(p["gripper"]) for p in drops)
    turns = (False,) if team or len(drops) != 1 else (False, True)
    for what, pads, at in (("grip", grips, robot.table_axis_mm), ("lay", drops, a)):
        frames = {str(p["gripper"]): pad_frame(p) for p in pads}
        first: PoseRefused | None = None
        for turned in turns:
            try:
                joints(robot, at, flange_of(robot, frames, turned))
                first = None
                break
            except PoseRefused as e:
                first = first or e
        if first is not None:
            it = "it on the table" if what == "grip" else "it"
            return f"{robot.id} cannot {what} {it} with {names}: {_why(first)}"
    try:
        motion(robot, a, grips, drops, team)
    except PoseRefused as e:
        return f"{robot.id} cannot move {names} through its {e.pose} pose: {_why(e)}"
    return None


#: the poses of :func:`motion`, in order
POSES = ("home", "approach", "grip", "lift", "over", "drop", "retreat", "home")


@dataclass(frozen=True)
class Motion:
    """One robot's motion times in an option (s): each a synchronised PTP between two of the poses."""

    approach_s: float  # home -> approach -> grip
    lift_s: float  # grip -> lift
    transport_s: float  # lift (carriage at the table) -> over (carriage at the drop) -> drop
    back_s: float  # drop -> retreat -> home (carriage back at the table)
    #: each PTP's time between consecutive :data:`POSES` (seven legs): the rig's timeline plays every
    #: leg in the time the planner allowed for it (``core.motion.timeline.model_phases``)
    legs: tuple[float, ...] = ()
    #: a real arm's Cartesian carry from the lift to the hover, per rest-to-rest piece (s), where the
    #: transport leg is timed as the rig plays it (``core.motion.timeline.carried_motions``)
    carry: tuple[float, ...] = ()
    #: a real arm's descent onto a wrap and its roll down the flanks (s), where the down leg (over ->
    #: drop) is timed as the rig plays it (``core.motion.timeline.roll_times``); () for another drop
    roll: tuple[float, ...] = ()
    #: (at the grip, at the drop): one gripper alone hangs turned half a turn on its slot (:func:`turns`)
    turned: tuple[bool, bool] = (False, False)


def motion(
    robot: Robot, a: float, grips: list[dict[str, Any]], drops: list[dict[str, Any]], team: bool
) -> Motion:
    """The PTP times of ``robot``'s part of an option, its carriage at ``a`` for the drop."""
    assert robot.model is not None
    model, track = robot.model, robot.track
    grips, drops = _mine(robot, grips), _mine(robot, drops)
    at_grip, at_drop = turns(robot, a, grips, drops, team)

    def frames(pads, lift, vertical=False):
        turned = at_drop if pads is drops else at_grip
        return flange_of(robot, {str(p["gripper"]): pad_frame(p, lift, vertical) for p in pads}, turned)

    t0, t1 = robot.table_axis_mm, a
    seq = [
        (t0, base_frame(robot, t0) @ home_pose()),
        (t0, frames(grips, HOVER_MM)),
        (t0, frames(grips, 0.0)),
        (t0, frames(grips, LIFT_MM, vertical=True)),
        (t1, frames(drops, HOVER_MM, vertical=True)),
        (t1, frames(drops, 0.0)),
        (t1, frames(drops, RETREAT_MM, vertical=True)),
        (t0, base_frame(robot, t0) @ home_pose()),
    ]
    q = _handled(robot, seq)
    # the time of the trapezoid the rig keys between two poses (core.motion.rig.profiled: one shape s(t)
    # for every axis), not of per-axis profiles the rig does not play: one source of time
    legs = [ptp.line_duration(model, q[k], q[k + 1], track) for k in range(len(q) - 1)]
    return Motion(
        legs[0] + legs[1],
        legs[2],
        legs[3] + legs[4],
        legs[5] + legs[6],
        tuple(legs),
        turned=(at_grip, at_drop),
    )


def _handled(robot: Robot, seq: list[tuple[float, np.ndarray]]) -> list[np.ndarray]:
    """Joints (deg) and E1 (mm) at the poses of :func:`motion` as the rig keys them: home in the
    configuration nearest :data:`START_DEG` (every park the same, ``core.motion.kinematics.ik_runs``),
    the handling from the approach to the retreat as one motion (``continuous_run``: the configuration
    chosen before the grip, never a flip mid-carry), so a reconfiguration falls in the free legs from
    and to home, which these times then include. Raises :class:`PoseRefused` naming the pose."""
    assert robot.model is not None
    locals_mm = np.array([np.linalg.inv(base_frame(robot, at)) @ f for at, f in seq[1:-1]])
    run = continuous_run(robot.model, locals_mm, START_DEG)
    if run is None:  # a pose no configuration reaches within the ranges: solved one by one, it is named
        return _one_by_one(robot, seq)
    try:  # the first and last poses are the same home, with the carriage at the table
        home = joints(robot, *seq[0]).q
    except PoseRefused as e:
        e.pose = POSES[0]
        raise
    qs = [home, *run, home]
    return [np.append(qj, at) for qj, (at, _) in zip(qs, seq, strict=True)]


def _one_by_one(robot: Robot, seq: list[tuple[float, np.ndarray]]) -> list[np.ndarray]:
    """Each pose of ``seq`` nearest the one before; raises :class:`PoseRefused` naming the pose."""
    q: list[np.ndarray] = []
    for name, (at, f) in zip(POSES, seq, strict=True):
        try:
            sol = joints(robot, at, f, q[-1][:6] if q else None)
        except PoseRefused as e:
            e.pose = name
            raise
        q.append(np.append(sol.q, at))
    return q


def _reaches(robot: Robot, at: float, pads, turned: bool) -> bool:
    try:
        joints(robot, at, flange_of(robot, {str(p["gripper"]): pad_frame(p) for p in pads}, turned))
        return True
    except PoseRefused:
        return False


def turns(robot: Robot, a: float, grips, drops, team: bool) -> tuple[bool, bool]:
    """(at the grip, at the drop): whether one gripper alone hangs turned half a turn on its slot.

    As the rig decides (``rigs.turn_beam`` with a model): at the table the rest of the bar keeps away
    from the other robot (the bar's middle not towards the cell's middle); it turns where the model
    reaches the pad only turned; for the drop likewise, turning in the air after the clear move."""
    if team or len(drops) != 1 or len(grips) != 1:
        return False, False
    frame = pad_frame(grips[0])
    ids = [g.id for g in robot.grippers]
    foot = flange_of(robot, {str(grips[0]["gripper"]): frame}, False)[:3, 3] - (
        frame[:3, 3] + arm.STACK_MM * frame[:3, 2]
    )
    first = bool(float(foot @ facing(robot)) > 1e-6) and len(ids) > 0
    at_grip = first if _reaches(robot, robot.table_axis_mm, grips, first) else not first
    if not _reaches(robot, robot.table_axis_mm, grips, at_grip):
        at_grip = first
    at_drop = at_grip if _reaches(robot, a, drops, at_grip) else not at_grip
    if not _reaches(robot, a, drops, at_drop):
        at_drop = at_grip
    return at_grip, at_drop
