"""The rig's pose at every key, without bpy: the bar turned or not, the flange, the joints, the grippers
in the flange frame, the bar's length and the snakes' bend, and the boxes the rig's meshes are made of.

The Blender rig (``plyteam_addon.sim.rigs``) only writes these keys; the trajectory
(:mod:`.trajectory`), the continuous clearance check (``core.checks.clearance``) and the robot programs
read the same ones, so the motion checked is the motion shown. Every channel is keyed LINEAR (see
:mod:`.trajectory`): between two keys the joints, the carriage, the grippers' positions in the flange,
the bar's length and the bend move at constant rates, and the grippers' orientations are the normalised
linear blend of their quaternions, as Blender evaluates them.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..analysis import arm, arm_model
from ..geometry.vectors import cross3, mean_rows, norm
from ..robot import ptp, topp
from ..robot.kinematics import reachable_many
from .kinematics import ArmGeometry, fk_many, ik_model, ik_run, ik_runs
from .layout import RobotLayout, eye4
from .timeline import ROLL_LABELS, TRANSPORT_STEPS, BarTurn, Waypoint, _blend_many, bar_turn, carry_shape

STACK_M = arm.STACK_MM / 1000  # flange above the contact faces of the grippers (core.analysis.arm)
IDLE_RAISE_M = 0.15  # an unused gripper is pulled up this much so it never touches the ply
SEGMENTS = 7  # pad segments per snake gripper (odd: one centred)
PAD_M = 0.05
BEAM_MARGIN_M = 0.1  # the bar reaches this far beyond its outermost gripper
HOME = arm_model.home_pose() @ np.diag([1.0, 1.0, 1.0, 1.0])  # flange in the base frame (mm -> m below)
HOME[:3, 3] /= 1000.0


def slot_matrix(index: int, count: int, raised: bool = False) -> np.ndarray:
    """Gripper contact frame in the flange frame (flange X = approach): length along flange Z."""
    return _slot(index, count, raised).copy()


@functools.cache
def _slot(index: int, count: int, raised: bool) -> np.ndarray:
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = (0, 0, 1), (0, 1, 0), (-1, 0, 0)
    m[:3, 3] = (STACK_M - (IDLE_RAISE_M if raised else 0.0), arm.slot_offset_mm(index, count) / 1000, 0.0)
    m.flags.writeable = False
    return m


@functools.cache
def _flange_of_slot(index: int, count: int, turned: bool) -> np.ndarray:
    """``inv(slot)`` of a used gripper's slot (turned half a turn or not): the same LAPACK inverse of the
    same matrix each time, so computed once."""
    slot = _slot(index, count, False) @ _TURN if turned else _slot(index, count, False)
    m = np.linalg.inv(slot)
    m.flags.writeable = False
    return m


_TURN = np.diag([-1.0, -1.0, 1.0, 1.0])  # half a turn about the contact normal


def _about_normal(angle: float) -> np.ndarray:
    """A turn by ``angle`` (rad) about the contact normal (:data:`_TURN` at pi)."""
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    m[:2, :2] = ((c, -s), (s, c))
    return m


#: the bar's half turn in the air takes this many times the time A6 alone needs for 180 deg at its top
#: speed and acceleration (the carry moves the other joints meanwhile)
TURN_MARGIN = 1.5


def turn_seconds(robot: RobotLayout) -> float:
    """How long a real arm's bar turns half a turn in the air: A6's trapezoid for 180 deg, with margin."""
    assert robot.model is not None
    a6 = robot.model.joints[5]
    v, a = a6.speed_deg_s, a6.accel_deg_s2
    return TURN_MARGIN * (180.0 / v + v / a if v * v / a < 180.0 else 2.0 * math.sqrt(180.0 / a))


def _reachable(
    robot: RobotLayout, geom: ArmGeometry, span: list[Waypoint], gripper: str, turned: bool
) -> np.ndarray:
    """Per key of ``span`` (one gripper of the bar, ``gripper``, in use at every key) whether the model
    reaches its flange, the bar turned or not: :func:`flange_and_grippers`' flange, in one batch."""
    assert geom.model is not None
    ids = [g.id for g in robot.grippers]
    bases = robot.base_matrices(np.array([w.carriage_m for w in span]))
    contacts = np.array([w.contacts[gripper] for w in span])
    flanges = contacts @ _flange_of_slot(ids.index(gripper), len(ids), turned)
    local = np.linalg.inv(bases) @ flanges
    local[:, :3, 3] *= 1000.0
    return reachable_many(geom.model, local)


def _timed_turns(
    robot: RobotLayout, geom: ArmGeometry, span: list[Waypoint], turns: list[bool]
) -> list[float]:
    """A real arm's half turns of the bar in the air, as shares of the turn per key, each eased over
    :func:`turn_seconds` instead of made between two keys (A6 by 180 deg in one key is ten times its top
    speed): from the grip's state (:func:`turn_beam`) after ``clear``, the bar turns

    - *away* from its state where the model stops reaching the keys in it but reaches them the other
      way, the turn ending at that key (measured: the sample's P23 on the fitted KR 210 cell, turned at
      the table, unreachable turned for 3.8 s of the carry, A2 at its -140 deg, 163 mm off);
    - *into* the drop's state from the first key on which the model reaches every later key in it, the
      turn ending no later than the last key the state before still reaches, nor than the hover before
      the drop (P08: turned as soon as the ply was clear, its flange a slot's offset further out and
      beyond reach for 17 keys, 0.9 m off).

    Where no key reaches every later one in the drop's state, the instant turn after ``clear`` is kept
    (the motion check then names it). Intermediate angles are not checked here; the check sees them."""
    out = [float(t) for t in turns]
    clear = next((k for k, wp in enumerate(span) if wp.label == "clear"), None)
    used = {g for w in span for g in w.contacts}
    if clear is None or len(used) != 1 or any(len(w.contacts) != 1 for w in span):
        return out  # a turn needs one gripper of the bar in use throughout
    (g,) = used
    reach = {b: _reachable(robot, geom, span, g, b) for b in (False, True)}
    goal, state, n, tt = turns[-1], turns[clear], len(span), turn_seconds(robot)
    # turned before it goes down: by the hover, the last key before the drop (or the roll-down)
    down = next((k for k in range(clear + 1, n) if span[k].label in ("drop", "roll")), n)
    # from key j on, every key reachable in the drop's state
    onward = np.logical_and.accumulate(reach[goal][::-1])[::-1]
    ramps: list[tuple[float, float, bool]] = []
    last_end = span[clear].t
    for j in range(clear + 1, n):
        if state != goal and bool(onward[j]):
            u = min(next((m for m in range(j, n) if not reach[state][m]), n), down)
            t0 = span[j].t
            ramps.append((t0, min(t0 + tt, span[u - 1].t) if u > j else t0, goal))
            state = goal
            break
        if not reach[state][j] and reach[not state][j]:
            t1 = span[j].t
            ramps.append((max(last_end, t1 - tt), t1, not state))
            state, last_end = not state, t1
    if state != goal:
        return out
    value, r = float(turns[clear]), 0
    for j in range(clear + 1, n):
        t = span[j].t
        while r < len(ramps) and t >= ramps[r][1]:
            value, r = float(ramps[r][2]), r + 1
        if r < len(ramps) and t > ramps[r][0]:
            t0, t1, to = ramps[r]
            tau = (t - t0) / (t1 - t0)
            eased = tau * tau * (3.0 - 2.0 * tau)  # no speed step at either end
            out[j] = (1.0 - eased) * value + eased * float(to)
        else:
            out[j] = value
    return out


#: a wrist centre below the shoulder within this angle of the vertical folds the arm, elbow forward
UNDER_SHOULDER_DEG = arm.UNDER_SHOULDER_DEG


def _bar_offset(robot: RobotLayout, wp: Waypoint) -> np.ndarray | None:
    """World vector from the used pad to the flange's foot on the bar (one gripper in use), else None."""
    ids = [g.id for g in robot.grippers]
    used = [g for g in ids if g in wp.contacts]
    if len(used) != 1:
        return None
    g = used[0]
    contact = wp.contacts[g]
    flange = contact @ np.linalg.inv(slot_matrix(ids.index(g), len(ids)))
    return flange[:3, 3] - (contact[:3, 3] + STACK_M * contact[:3, 2])


def beam_side_faces_other(robot: RobotLayout, wp: Waypoint) -> bool:
    """True if, with one gripper in use, the rest of the beam would reach towards the other robot.

    The beam's centre sits a slot's offset beside the used gripper; over the shared table or the crown
    that offset decides whether the idle grippers hang over this robot's side or the other's.
    """
    offset = _bar_offset(robot, wp)
    return offset is not None and float(offset @ robot.facing) > 1e-6


def _wrist_and_shoulder(
    robot: RobotLayout, geom: ArmGeometry, wp: Waypoint, turned: bool
) -> tuple[np.ndarray, np.ndarray]:
    """World wrist centre and shoulder (A2) at ``wp``, the bar turned or not."""
    base = robot.base_matrix(wp.carriage_m)
    flange, _ = flange_and_grippers(robot, wp, base, turned)
    wrist = flange[:3, 3] - geom.d6 * flange[:3, 0]
    return wrist, base[:3, 3] + geom.a1 * base[:3, 0] + geom.d1 * base[:3, 2]


def _under_shoulder(robot: RobotLayout, geom: ArmGeometry, wp: Waypoint, turned: bool) -> bool:
    """True if the wrist centre at ``wp`` sits under the shoulder, within UNDER_SHOULDER_DEG of the
    vertical: a six-axis arm folded that far has its elbow swing out level with the shoulder."""
    wrist, shoulder = _wrist_and_shoulder(robot, geom, wp, turned)
    below = float(shoulder[2] - wrist[2])
    level = float(np.linalg.norm((wrist - shoulder)[:2]))
    return below > 0 and level < below * np.tan(np.radians(UNDER_SHOULDER_DEG))


def turn_beam(robot: RobotLayout, geom: ArmGeometry, span: list[Waypoint]) -> list[bool]:
    """Per waypoint of a span in which the grippers hold something: whether the flange is turned half
    a turn (see flange_and_grippers).

    At the table the rest of the bar keeps away from the other robot (:func:`beam_side_faces_other`,
    decided at the span's first waypoint). On a steep flank facing the robot, though, a bar running
    down from the pad puts the flange (and the wrist) a slot's offset lower, under the shoulder: the
    arm folds with its elbow forward, through the mould (measured: the half cone's low flank plies, the
    upper arm 17 mm into the tool; turned, 0.97 m clear). Where the drop puts the wrist under the
    shoulder one way and not the other, or folds the elbow tighter than :data:`ELBOW_FOLD_DEG` one way
    and less the other, the other is taken from the drop on: the wrist turns during the transport, once the ply is off the table (after ``clear``), in the air, not while the pad touches
    anything. A robot carrying alone only: a team's bars would meet each other turned.
    """
    if not span:
        return []
    first = beam_side_faces_other(robot, span[0])
    out = [first] * len(span)
    clear = next((k for k, wp in enumerate(span) if wp.label == "clear"), None)
    drop = next((wp for wp in span if wp.label == "drop"), None)
    if geom.model is not None:
        return _turns_of_model(robot, geom, span, first, clear, drop)
    # a team's pads are beside each other's: turned up the flank, the bars would meet over the crown
    if drop is None or clear is None or drop.team or _bar_offset(robot, drop) is None:
        return out
    under = _under_shoulder(robot, geom, drop, first) and not _under_shoulder(robot, geom, drop, not first)
    if under or _folded(robot, geom, drop, first) > _folded(robot, geom, drop, not first):
        out[clear + 1 :] = [not first] * (len(span) - clear - 1)
    return out


def _model_reaches(robot: RobotLayout, geom: ArmGeometry, wp: Waypoint, turned: bool) -> bool:
    base = robot.base_matrix(wp.carriage_m)
    flange, _ = flange_and_grippers(robot, wp, base, turned)
    return ik_model(geom, np.linalg.inv(base) @ flange, None)[2] is None


def _turns_of_model(
    robot: RobotLayout, geom: ArmGeometry, span: list[Waypoint], first: bool, clear, drop
) -> list[bool]:
    """With a real arm: turned where the model reaches the pad only turned (at the grip, then at the
    drop, turning in the air after ``clear``), as the analysis assumed (``core.analysis.arm_model.turns``)."""
    grip = next((wp for wp in span if wp.label == "grip"), span[0])
    one = _bar_offset(robot, grip) is not None and not (drop is not None and drop.team)
    at_grip = first
    if one and not _model_reaches(robot, geom, grip, first) and _model_reaches(robot, geom, grip, not first):
        at_grip = not first
    out = [at_grip] * len(span)
    if drop is None or clear is None or drop.team or _bar_offset(robot, drop) is None:
        return out
    if not _model_reaches(robot, geom, drop, at_grip) and _model_reaches(robot, geom, drop, not at_grip):
        out[clear + 1 :] = [not at_grip] * (len(span) - clear - 1)
    return out


#: an elbow folded tighter than this (angle between upper arm and forearm) lays the forearm along the
#: upper arm, with the wrist and the bar's idle grippers over the robot's own turret and carriage
#: (measured: the sample's P22 as mounted, wrist 0.33 m from the shoulder, elbow 12°: forearm, wrist and
#: an idle mast in the turret, base and carriage for 13 s; turned, the wrist 0.97 m out)
ELBOW_FOLD_DEG = 30.0


def _folded(robot: RobotLayout, geom: ArmGeometry, wp: Waypoint, turned: bool) -> float:
    """How far (deg) the elbow at ``wp`` folds past :data:`ELBOW_FOLD_DEG` (0: not that far)."""
    wrist, shoulder = _wrist_and_shoulder(robot, geom, wp, turned)
    d = float(np.linalg.norm(wrist - shoulder))
    cos = (geom.l2**2 + geom.forearm**2 - d * d) / (2 * geom.l2 * geom.forearm)
    return max(0.0, ELBOW_FOLD_DEG - float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))))


def flange_and_grippers(
    robot: RobotLayout, wp: Waypoint, base: np.ndarray, turned: bool | float = False
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """World flange pose and each gripper's pose in the flange frame for one waypoint.

    ``turned``: with one gripper in use, the flange is turned half a turn about the contact normal (the
    gripper turns back on its mount, so its contact frame is unchanged): the idle grippers then hang on
    this robot's side. A pad is symmetric, so its footprint is the same. A share between 0 and 1 is the
    turn under way (:func:`_timed_turns`).
    """
    ids = [g.id for g in robot.grippers]
    n = len(ids)
    used = [g for g in ids if g in wp.contacts]
    local = {g: _slot(i, n, bool(used)) for i, g in enumerate(ids)}  # read-only, only read downstream
    if not used:
        return base @ HOME, local
    if len(used) == 1:
        g = used[0]
        i = ids.index(g)
        if 0.0 < float(turned) < 1.0:
            local[g] = _slot(i, n, False) @ _about_normal(math.pi * float(turned))
            return wp.contacts[g] @ np.linalg.inv(local[g]), local
        local[g] = _slot(i, n, False) @ _TURN if turned else _slot(i, n, False)
        return wp.contacts[g] @ _flange_of_slot(i, n, bool(turned)), local
    if wp.passive and len(used) == 2:
        return _carrying_bar(wp, used, local)
    pts = [wp.contacts[g][:3, 3] for g in used]
    nrm = mean_rows([wp.contacts[g][:3, 2] for g in used])
    nrm /= norm(nrm)
    a = -nrm
    b = pts[-1] - pts[0]
    b -= a * float(b @ a)
    b /= norm(b)
    f = eye4()
    f[:3, 0], f[:3, 1], f[:3, 2] = a, b, cross3(a, b)
    f[:3, 3] = mean_rows(pts) + STACK_M * nrm
    inv = np.linalg.inv(f)
    for g in used:
        local[g] = inv @ wp.contacts[g]
    return f, local


def _carrying_bar(
    wp: Waypoint, used: list[str], local: dict[str, np.ndarray]
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Flange of a bar through two grippers of which one only rides along (two plies per trip).

    The flange's axis is the working pad's normal, the bar runs square to it towards the other pad (in
    slot order), the working pad hangs the stack's height below the bar and the riding one as much less
    as it is raised along that normal (pulled up its mast, :mod:`carry`); each pad turns on its mount to
    its own frame (the working one on its grip/drop, the riding one level).
    """
    act = next(g for g in used if g not in wp.passive)
    pas = next(g for g in used if g != act)
    n = wp.contacts[act][:3, 2] / np.linalg.norm(wp.contacts[act][:3, 2])
    rel = wp.contacts[pas][:3, 3] - wp.contacts[act][:3, 3]
    b = rel - n * float(rel @ n)
    b /= np.linalg.norm(b)
    f = np.eye(4)
    y = b if used.index(act) < used.index(pas) else -b
    f[:3, 0], f[:3, 1], f[:3, 2] = -n, y, cross3(-n, y)
    f[:3, 3] = wp.contacts[act][:3, 3] + STACK_M * n + 0.5 * float(rel @ b) * b
    inv = np.linalg.inv(f)
    for g in used:
        local[g] = inv @ wp.contacts[g]
    return f, local


CARRY_LABELS = ("transport", "clear")  # waypoints whose following segment carries a ply to its hover


def carry_keys(
    waypoints: list[Waypoint],
    frame_of: Callable[[float], int],
    timed: tuple[float, float] | None = None,
    shape_of: Callable[[list[Waypoint], int, int], tuple[topp.PathProfile, BarTurn | None] | None]
    | None = None,
) -> list[tuple[int, Waypoint]]:
    """(frame, waypoint) to key: the waypoints, plus one at every whole frame inside a carry segment.

    The cloth sees the pads at whole frames (its pins move linearly between them): keyed there on the
    straight line between the segment's two poses (by frame, as the rig keys), the IK puts them on it
    exactly, so a team's two arms hold their pads' distance; between sparser keys joints move each pad
    on its own arc (the sample's P01: 0.26 % apart mid clear move, 0.37 % with eased keys).

    ``timed`` (seconds per frame, E1's top speed in mm/s; a real arm): a run of carry segments (the
    clear move and the transport's through points) is one motion from rest to rest on the same path,
    timed by a synchronised trapezoid over the whole run (:func:`core.robot.ptp.fitted` on E1; a team's
    by :data:`core.robot.ptp.CARRY_PROFILE`, the same share for both robots at every instant), so the
    arm does not stop at every through point; the through points are then passed at other instants.
    ``shape_of(waypoints, k, end)``: a lone real arm's piece ``k..end`` on its time-optimal profile and
    its bar's turn in path space, if any (:func:`_shapes`).
    """
    out = [(frame_of(w.t), w) for w in waypoints]
    # a real arm's roll of a wrap (touch -> roll steps -> drop) is a run too (timeline.roll_times)
    labels = CARRY_LABELS + (ROLL_LABELS if timed is not None else ())
    carry = [
        a.label in labels and set(a.contacts) == set(b.contacts) and not a.passive and not b.passive
        for a, b in zip(waypoints, waypoints[1:], strict=False)
    ]
    dense: list[tuple[int, Waypoint]] = []
    k = 0
    while k < len(out) - 1:
        if not carry[k]:
            dense.append(out[k])
            k += 1
            continue
        end = k
        while end < len(carry) and carry[end]:
            end += 1  # the run covers waypoints k..end
            if timed is not None and waypoints[end].rest:
                break  # a real arm's carry rests here: the next piece is its own run
        drop = next((w for w in waypoints[end:] if w.label == "drop"), None)
        team = drop is not None and drop.team
        run = waypoints[k : end + 1]
        shaped = (
            shape_of(waypoints, k, end)
            if shape_of is not None and timed is not None and run[-1].rest and not team
            else None
        )
        shape, turn = shaped if shaped is not None else (None, None)
        dense.extend(_run_keys(run, [f for f, _ in out[k : end + 1]], timed, team, shape, turn))
        k = end
    return [*dense, out[-1]] if out else []


def _run_keys(
    wps: list[Waypoint],
    frames: list[int],
    timed: tuple[float, float] | None,
    team: bool,
    shape: topp.PathProfile | None = None,
    turn: BarTurn | None = None,
) -> list[tuple[int, Waypoint]]:
    """The keys of one carry run from its first waypoint up to (not including) its last: at every
    frame, the pose its time share reaches on the run's piecewise straight path (and the share of its
    bar's half turn there, ``turn``, on a piece keyed on its profile)."""
    f0, f1 = frames[0], frames[-1]
    piece = timed is not None and wps[-1].rest  # a real arm's timed carry piece (timeline.carry_times)
    if timed is None or f1 - f0 < 2:
        ease, through = None, True
    elif piece:
        # a lone robot's piece on its time-optimal profile (timeline.carry_shape), a team's on one shape
        ease, through = (shape if shape is not None else ptp.CARRY_PROFILE), False
    else:
        frame_s, e1_speed = timed
        ease = (
            ptp.CARRY_PROFILE
            if team
            else ptp.fitted(
                [1000.0 * (wps[-1].carriage_m - wps[0].carriage_m)], [e1_speed], (f1 - f0) * frame_s
            )
        )
        through = False
    # the run's path parameter: per segment the time E1 needs at its top speed (at least a tenth of the
    # segment's planned time, for the clear move's lift with E1 still): E1 then follows the trapezoid
    speed = timed[1] if timed is not None else 1.0
    weights = [
        (fb - fa)
        if ease is None
        else 1.0
        if piece
        else max(1000.0 * abs(b.carriage_m - a.carriage_m) / speed, 0.1 * (b.t - a.t))
        for a, b, fa, fb in zip(wps, wps[1:], frames, frames[1:], strict=False)
    ]
    turn = turn if piece and ease is shape else None
    first = wps[0] if turn is None else replace(wps[0], turn=float(turn.at(np.zeros(1))[0]))
    out: list[tuple[int, Waypoint]] = [(f0, first)]
    if through:
        out.extend((f, w) for f, w in zip(frames[1:-1], wps[1:-1], strict=True))
    fs = [f for f in range(f0 + 1, f1) if not (through and f in frames)]
    if not fs:
        return sorted(out, key=lambda fw: fw[0])
    tau, seg, u, along = _run_shares(np.array(fs), f0, f1, ease, np.array(weights, float), len(wps))
    turns = [None] * len(fs) if turn is None else turn.at(along).tolist()
    # every frame's pads blended in one pass per gripper (a run holds the same grippers throughout)
    blended = {
        gr: _blend_many(st[seg], st[seg + 1], u) for gr in wps[0].contacts for st in [_stack4(wps, gr)]
    }
    ts = (wps[0].t + tau * (wps[-1].t - wps[0].t)).tolist()
    ca = np.array([w.carriage_m for w in wps], float)
    cs = (ca[seg] + u * (ca[seg + 1] - ca[seg])).tolist()
    grs = list(wps[0].contacts)
    bends = {
        gr: ((1 - u) * bw[seg] + u * bw[seg + 1]).tolist()
        for gr in grs
        for bw in [np.array([w.bend.get(gr, 0.0) for w in wps], float)]
    }
    for j, (f, i) in enumerate(zip(fs, seg.tolist(), strict=True)):
        end = wps[i + 1].contacts  # its grippers in its order (a run's waypoints hold the same ones)
        contacts = {gr: blended[gr][j] for gr in end}
        bend = {gr: bends[gr][j] for gr in end}
        out.append((f, Waypoint(ts[j], cs[j], contacts, bend, wps[i].label, turn=turns[j])))
    out.sort(key=lambda fw: fw[0])
    return out


def _stack4(wps: list[Waypoint], gr: str) -> np.ndarray:
    return np.array([w.contacts[gr] for w in wps])


def _run_shares(
    fs: np.ndarray, f0: int, f1: int, ease: ptp.Timed | topp.PathProfile | None, weights: np.ndarray, n: int
):
    """Per frame ``fs`` of a run (:func:`_run_keys`): its time share, the segment its path share falls
    in and the share along it, every frame at once with the same operations as one at a time
    (:func:`shares` is ``Timed.s``; Python's ``min``/``max`` as the same comparisons)."""
    tau = (fs - f0) / (f1 - f0)
    marks = np.concatenate([[0.0], np.cumsum(weights)])
    along = (
        tau if ease is None else ease.shares(tau) if isinstance(ease, topp.PathProfile) else shares(ease, tau)
    )
    g = marks[-1] * along  # how far along the path
    seg = np.maximum(np.minimum(np.searchsorted(marks, g, side="right") - 1, n - 2), 0)
    w = weights[seg]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (g - marks[seg]) / w
    x = np.where(x < 0.0, 0.0, x)  # max(x, 0.0)
    x = np.where(x > 1.0, 1.0, x)  # min(x, 1.0)
    return tau, seg, np.where(w <= 0, 0.0, x), along


@dataclass(frozen=True)
class RigPose:
    """One keyed waypoint: its frame, the base and the flange's grippers, the joints (rad) and the IK's
    position error (m)."""

    frame: int
    waypoint: Waypoint
    base: np.ndarray
    local: dict[str, np.ndarray]
    q: np.ndarray
    error_m: float
    flange: np.ndarray


def rig_poses(robot: RobotLayout, geom: ArmGeometry, keyed: list[tuple[int, Waypoint]]) -> list[RigPose]:
    """The rig's pose at every keyed waypoint (no bpy): the bar turned or not, the flange, the joints
    each solved from the previous waypoint's (continuous: the same configuration, no turn of A4/A6)."""
    q_prev = np.array([0.0, 0.3, 0.0, 0.0, 1.2, 0.0])
    holding = False
    turns: dict[int, bool] = {}
    waypoints = [w for _, w in keyed]
    if not keyed:
        return []
    bases = robot.base_matrices(np.array([wp.carriage_m for wp in waypoints]))
    to_base = np.linalg.inv(bases)  # each base's inverse, as np.linalg.inv(base) one at a time
    staged = []
    runs: list[int | None] = []  # per key its run (core.motion.kinematics.ik_runs), None parked
    for i, (_frame, wp) in enumerate(keyed):
        base = bases[i]
        # decided when the grippers first reach out and kept until the arm is empty again: turning the
        # flange mid-carry would slide the pad (A6 and the gripper mount turn about different axes)
        if not holding and wp.contacts:
            end = next((k for k in range(i, len(waypoints)) if not waypoints[k].contacts), len(waypoints))
            span = turn_beam(robot, geom, waypoints[i:end])
            if geom.model is not None:
                span = _timed_turns(robot, geom, waypoints[i:end], span)
            # a lone arm's carry keyed with its bar's turn in path space (timeline.BarTurn) takes it
            span = [v if w.turn is None else w.turn for w, v in zip(waypoints[i:end], span, strict=True)]
            turns = dict(zip(range(i, end), span, strict=True))
        holding = bool(wp.contacts)
        turned = turns.get(i, False)
        flange, local = flange_and_grippers(robot, wp, base, turned if holding else False)
        # mid-carry (the same pads held since a carry waypoint, the bar not turning) the arm is moving and
        # cannot change configuration: a pose it reaches only in another one stays off, the error says so
        hold = i > 0 and _mid_carry(keyed[i - 1][1], wp) and turns.get(i - 1, False) == turned
        staged.append((local, flange, hold))
        # a run of one motion, unless the bar turns half a turn between two keys (no time to ease it)
        instant = abs(float(turns.get(i - 1, False)) - float(turned)) == 1.0
        same = bool(runs) and runs[-1] is not None and holding and not instant
        runs.append(None if not holding else runs[-1] if same else i)
    # every key's target in its base frame in one batched product (the 4×4 products, matrix by matrix),
    # and its IK from the previous key's joints, all configurations of all keys in one numpy pass
    targets = to_base @ np.array([f for _, f, _ in staged])
    qs = (
        ik_runs(geom, targets, q_prev, runs, arm_model.START_DEG)
        if geom.model is not None
        else ik_run(geom, targets, q_prev, [h for *_, h in staged])
    )
    # the IK's position errors of every key at once: |fk(q) - target| (as ik measures one)
    reached = fk_many(geom, qs)[:, :3, 3]
    errors = np.linalg.norm(reached - targets[:, :3, 3], axis=1)
    return [
        RigPose(frame, wp, bases[i], local, qs[i], float(errors[i]), flange)
        for i, ((frame, wp), (local, flange, _)) in enumerate(zip(keyed, staged, strict=True))
    ]


def _mid_carry(a: Waypoint, b: Waypoint) -> bool:
    """True if ``b`` follows ``a`` within one carry run (as :func:`carry_keys` finds them)."""
    return a.label in CARRY_LABELS and set(a.contacts) == set(b.contacts) and not a.passive and not b.passive


# --- the keys the rig writes -------------------------------------------------------------------------


def quaternion(m: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the rotation part of ``m`` (Shepperd's method: stable everywhere)."""
    r = np.asarray(m, float)[:3, :3]
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / norm(q)


def quaternions(r: np.ndarray) -> np.ndarray:
    """(K, 4) :func:`quaternion` of every rotation of ``r`` (K, 3, 3) in one numpy pass: each branch of
    Shepperd's method on the rotations it is taken for, the same operations elementwise and the norm's
    squares summed left to right as ``v.dot(v)`` of four values (so each row is bitwise
    :func:`quaternion`'s)."""
    r = np.asarray(r, float).reshape(-1, 3, 3)
    tr = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    q = np.empty((len(r), 4))
    first = tr > 0
    second = ~first & (r[:, 0, 0] > r[:, 1, 1]) & (r[:, 0, 0] > r[:, 2, 2])
    third = ~first & ~second & (r[:, 1, 1] > r[:, 2, 2])
    fourth = ~first & ~second & ~third
    # (mask, the diagonal's signs under the root, the column of 0.25 s, the other three's pairs and signs)
    for mask, diag, big, rest in (
        (first, None, 0, ((2, 1, 1, 2, -1), (0, 2, 2, 0, -1), (1, 0, 0, 1, -1))),
        (second, (0, 1, 2), 1, ((2, 1, 1, 2, -1), (0, 1, 1, 0, 1), (0, 2, 2, 0, 1))),
        (third, (1, 0, 2), 2, ((0, 2, 2, 0, -1), (0, 1, 1, 0, 1), (1, 2, 2, 1, 1))),
        (fourth, (2, 0, 1), 3, ((1, 0, 0, 1, -1), (0, 2, 2, 0, 1), (1, 2, 2, 1, 1))),
    ):
        if not mask.any():
            continue
        m = r[mask]
        if diag is None:
            s = 2.0 * np.sqrt(tr[mask] + 1.0)
        else:
            a, b, c = diag
            s = 2.0 * np.sqrt(1.0 + m[:, a, a] - m[:, b, b] - m[:, c, c])
        cols = [c for c in range(4) if c != big]
        out = np.empty((len(m), 4))
        out[:, big] = 0.25 * s
        for col, (i, j, k, h, sign) in zip(cols, rest, strict=True):
            pair = m[:, i, j] - m[:, k, h] if sign < 0 else m[:, i, j] + m[:, k, h]
            out[:, col] = pair / s
        q[mask] = out
    length = np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])
    return q / length[:, None]


def _hemisphere(q: np.ndarray) -> np.ndarray:
    """``q`` (K, 4) with each row negated where its dot with the (kept) row before is negative, so a
    blend between keys never turns the long way (the dot summed left to right, as ``v.dot(w)``).

    All rows at once: the dot with the kept row is the dot with the row as given times the kept row's
    sign (a negated product, a negated sum: exactly), so a row's sign is the product of the signs of the
    given rows' dots since the last dot that is zero or NaN (that row is kept as it is)."""
    out = q.copy()
    if len(q) < 2:
        return out
    a, b = q[1:], q[:-1]
    dot = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2] + a[:, 3] * b[:, 3]
    neg = np.concatenate([[False], dot < 0])
    kept = np.concatenate([[True], ~(dot < 0) & ~(dot > 0)])  # the first row, and a dot of 0 or NaN
    count = np.cumsum(neg)
    last = np.maximum.accumulate(np.where(kept, np.arange(len(q)), 0))
    flip = (count - count[last]) % 2 == 1
    out[flip] = -out[flip]
    return out


def rotation_of(q: np.ndarray) -> np.ndarray:
    """3×3 rotation of the quaternion (w, x, y, z), normalised first (as Blender does for an object)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True, eq=False)
class RigKey:
    """Everything the rig keys at one frame: the carriage, the joints (rig radians), each gripper's
    contact frame in the flange frame (location, quaternion w-x-y-z kept on the hemisphere of the
    previous key's, so a blend never turns the long way), the bar's half-length and each gripper's bend."""

    frame: int
    carriage_m: float
    base: np.ndarray
    q: np.ndarray
    grippers: dict[str, tuple[np.ndarray, np.ndarray]]
    spread_m: float
    bend: dict[str, float]
    error_m: float
    label: str


def _shapes(robot: RobotLayout, geom: ArmGeometry):
    """A real arm's carry pieces' time-optimal profiles (``timeline.carry_shape``) by run ``k..end`` of
    a lone robot's waypoints, as the analysis times them (``timeline.carried_motions``); with one
    gripper the bar's half turn in the air is part of the path (``timeline.bar_turn``, from the states
    :func:`turn_beam` gives the grip and the drop), returned with the profile so that the keys take
    its share at their path positions (where no turn window holds, the profile without the turn, as
    the analysis has it, and :func:`_timed_turns` turns the bar). None for another robot; a run that is
    not a piece of a carry route found whole (:func:`_route_of`) keeps the carry profile."""
    if geom.model is None or robot.track is None:
        return None
    turns: dict[tuple[int, int], BarTurn | None] = {}  # by route: its three pieces share one turn

    def shape_of(wps: list[Waypoint], k: int, end: int) -> tuple[topp.PathProfile, BarTurn | None] | None:
        run = wps[k : end + 1]
        if len(run[0].contacts) > 1:
            return carry_shape(robot, run), None
        route = _route_of(wps, k, end)
        if route is None:
            return None
        r0, r1, h0, h1 = route
        if (r0, r1) not in turns:
            states = turn_beam(robot, geom, wps[h0:h1])
            turns[r0, r1] = bar_turn(robot, wps[r0 : r1 + 1], states[0], states[-1])
        turn = turns[r0, r1]
        if turn is None:  # as the analysis times it; the bar turns as _timed_turns places it
            return carry_shape(robot, run), None
        on = turn.on(k - r0, end - r0, r1 - r0)
        return carry_shape(robot, run, on), on

    return shape_of


def _route_of(wps: list[Waypoint], k: int, end: int) -> tuple[int, int, int, int] | None:
    """(first, last) waypoint of the carry route (``timeline.carry_route``: held, clear, the transport,
    over) that holds the run ``k..end``, and (first, past the last) of the span holding the same pads,
    or None where the run lies on no whole route with one gripper throughout."""
    pads = set(wps[k].contacts)
    c = next((i for i in range(min(k + 1, len(wps) - 1), 0, -1) if wps[i].label == "clear"), None)
    if c is None:
        return None
    r0, r1 = c - 1, c + TRANSPORT_STEPS
    if r1 >= len(wps) or wps[r1].label != "over" or not (r0 <= k and end <= r1):
        return None
    if any(set(w.contacts) != pads for w in wps[r0 : r1 + 1]):
        return None
    h0 = next((i + 1 for i in range(r0, -1, -1) if not wps[i].contacts), 0)
    h1 = next((i for i in range(r1, len(wps)) if not wps[i].contacts), len(wps))
    return r0, r1, h0, h1


def _posed(
    robot: RobotLayout,
    geom: ArmGeometry,
    waypoints: list[Waypoint],
    frame_of: Callable[[float], int],
    frame_s: float | None,
) -> tuple[float | None, list[RigPose], dict[str, np.ndarray]]:
    """The seconds a frame when a real arm's PTP fills the gaps (None: no filling), the rig's pose at
    every keyed waypoint, and per gripper every pose's quaternion kept on the previous one's hemisphere."""
    model = geom.model if robot.track is not None else None
    spf = (frame_s if frame_s is not None else frame_seconds(frame_of)) if model is not None else 0.0
    timed = (spf, robot.track.speed_mm_s) if model is not None and robot.track is not None else None
    poses = rig_poses(robot, geom, carry_keys(waypoints, frame_of, timed, _shapes(robot, geom)))
    # every key's quaternions of a gripper in one pass, then kept on the previous key's hemisphere
    quats = (
        {
            g.id: _hemisphere(quaternions(np.array([p.local[g.id][:3, :3] for p in poses])))
            for g in robot.grippers
        }
        if poses
        else {}
    )
    return (spf if model is not None else None), poses, quats


def _spread(local: dict[str, np.ndarray]) -> float:
    """The bar's half-length at a pose: its outermost gripper and the margin."""
    return max(abs(float(m[1, 3])) for m in local.values()) + BEAM_MARGIN_M


def _locs_and_spreads(poses: list[RigPose], ids: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(K, G, 3) every pose's gripper locations and (K,) :func:`_spread` of each, from one array of the
    grippers' frames (a pose's ``local`` holds them in ``ids``' order; the largest |y| is numpy's but
    where a NaN is among them: Python's ``max`` then keeps what it keeps)."""
    n = len(poses)
    frames = np.array([[p.local[g] for g in ids] for p in poses], float).reshape(n, len(ids), 4, 4)
    if not ids:  # _spread refuses a bar without grippers
        return frames[:, :, :3, 3], np.array([_spread(p.local) for p in poses], float)
    y = np.abs(frames[:, :, 1, 3])
    spread = y.max(axis=1) + BEAM_MARGIN_M
    for k in np.flatnonzero(np.isnan(y).any(axis=1)).tolist():
        spread[k] = _spread(poses[k].local)
    return np.ascontiguousarray(frames[:, :, :3, 3]), spread


def _bend(robot: RobotLayout, wp: Waypoint) -> dict[str, float]:
    return {g.id: wp.bend.get(g.id, 0.0) if g.kind == "snake" else 0.0 for g in robot.grippers}


def rig_keys(
    robot: RobotLayout,
    geom: ArmGeometry,
    waypoints: list[Waypoint],
    frame_of: Callable[[float], int],
    frame_s: float | None = None,
) -> list[RigKey]:
    """The keys of one robot's rig, in the order the rig writes them (a later key at the same frame
    replaces an earlier one, as ``keyframe_insert`` does).

    A robot with a real arm (``geom.model``) moves from waypoint to waypoint on a synchronised PTP
    profile within the model's joint and E1 speeds (:func:`core.robot.ptp.fitted`): keyed at every frame
    between two waypoints, still LINEAR between those keys, so every move starts and stops at rest
    instead of with a speed jump. A carry keeps its Cartesian line, timed by
    :data:`core.robot.ptp.CARRY_PROFILE`. Where a waypoint's time budget is shorter than the profile
    needs, the keys still meet the plan's times and the robot programs' verdicts name it
    (``core.execution.program.limit_verdicts``): nothing is stretched silently.
    """
    spf, poses, quats = _posed(robot, geom, waypoints, frame_of, frame_s)
    out: list[RigKey] = []
    for k, pose in enumerate(poses):
        wp, local = pose.waypoint, pose.local
        grippers = {g.id: (local[g.id][:3, 3].copy(), quats[g.id][k]) for g in robot.grippers}
        out.append(
            RigKey(
                pose.frame,
                wp.carriage_m,
                pose.base,
                pose.q,
                grippers,
                _spread(local),
                _bend(robot, wp),
                pose.error_m,
                wp.label,
            )
        )
    if spf is None:
        return out
    return profiled(robot, out, spf)


@dataclass(frozen=True, eq=False)
class KeyTable:
    """:func:`rig_keys` as columns (the channels a trajectory reads), a row a key in the same order."""

    frames: np.ndarray  # (K,) int
    carriage: np.ndarray  # (K,) m
    q: np.ndarray  # (K, 6) rad
    loc: np.ndarray  # (K, G, 3)
    quat: np.ndarray  # (K, G, 4)
    spread: np.ndarray  # (K,)
    bend: np.ndarray  # (K, G)
    labels: tuple[str, ...]
    error_m: np.ndarray  # (K,) the flange's distance from the waypoint's pose (0 between waypoints)


def key_table(
    robot: RobotLayout,
    geom: ArmGeometry,
    waypoints: list[Waypoint],
    frame_of: Callable[[float], int],
    frame_s: float | None = None,
) -> KeyTable:
    """:func:`rig_keys`' frames, carriage, joints, grippers, spread, bend and labels, to the bit, without
    an object a key: a 120-ply export keys ~150 000 frames, and a :class:`RigKey` with its dicts a frame,
    unpacked into arrays again by the trajectory, cost more than the PTP's arithmetic itself. The gaps
    are filled by the same :func:`_gap_fill` as :func:`profiled`'s."""
    spf, poses, quats = _posed(robot, geom, waypoints, frame_of, frame_s)
    ids = [g.id for g in robot.grippers]
    n = len(poses)
    frames = np.array([p.frame for p in poses], np.int64)
    carriage = np.array([p.waypoint.carriage_m for p in poses], float)
    q = np.array([p.q for p in poses], float).reshape(n, 6)
    loc, spread = _locs_and_spreads(poses, ids)
    quat = np.stack([quats[g] for g in ids], axis=1) if n and ids else np.zeros((n, len(ids), 4))
    bend = np.array(
        [
            [p.waypoint.bend.get(g.id, 0.0) for p in poses] if g.kind == "snake" else [0.0] * n
            for g in robot.grippers
        ],
        float,
    ).T.reshape(n, len(ids))  # _bend's values, a gripper at a time
    labels = [p.waypoint.label for p in poses]
    error = np.array([p.error_m for p in poses], float)
    if spf is None or n < 2:
        return KeyTable(frames, carriage, q, loc, quat, spread, bend, tuple(labels), error)
    assert robot.model is not None and robot.track is not None
    speeds = _speeds(robot)
    # each pose's row, then its gap's rows: the order profiled() appends them in
    blocks: list[tuple] = []
    sizes = np.ones(n, np.int64)
    fr = frames.tolist()
    for k in range(n - 1):
        gap = fr[k + 1] - fr[k]
        if gap < 2:
            continue
        fill = _gap_fill(
            speeds,
            spf,
            fr[k],
            gap,
            (carriage[k], carriage[k + 1]),
            (q[k], q[k + 1]),
            (loc[k], loc[k + 1]),
            (quat[k], quat[k + 1]),
            (spread[k], spread[k + 1]),
            (bend[k], bend[k + 1]),
        )
        blocks.append((k, fill))
        sizes[k] += gap - 1
    ends = np.cumsum(sizes)
    total = int(ends[-1])
    at = ends - sizes  # each pose's row in the table
    out_f = np.empty(total, np.int64)
    out_c, out_s = np.empty(total), np.empty(total)
    out_q, out_loc = np.empty((total, 6)), np.empty((total, len(ids), 3))
    out_quat, out_bend = np.empty((total, len(ids), 4)), np.empty((total, len(ids)))
    out_f[at], out_c[at], out_q[at], out_loc[at] = frames, carriage, q, loc
    out_quat[at], out_s[at], out_bend[at] = quat, spread, bend
    out_labels = [""] * total
    out_error = np.zeros(total)
    out_error[at] = error
    for k, i in enumerate(at.tolist()):
        out_labels[i] = labels[k]
    for k, (f, c, qq, locs, qs, s, b) in blocks:
        rows = slice(int(at[k]) + 1, int(at[k]) + len(f) + 1)
        out_f[rows], out_c[rows], out_q[rows], out_loc[rows] = f, c, qq, locs
        out_quat[rows], out_s[rows], out_bend[rows] = qs, s, b
        out_labels[rows] = [labels[k]] * len(f)
    return KeyTable(out_f, out_c, out_q, out_loc, out_quat, out_s, out_bend, tuple(out_labels), out_error)


def frame_seconds(frame_of: Callable[[float], int]) -> float:
    """Process seconds per frame of a ``frame_of`` that rounds ``t / spf`` (to 1 ppm of a frame)."""
    big = 1.0e6
    return big / (frame_of(big) - frame_of(0.0))


def _speeds(robot: RobotLayout) -> np.ndarray:
    assert robot.model is not None and robot.track is not None
    return np.array([j.speed_deg_s for j in robot.model.joints] + [robot.track.speed_mm_s])


def _gap_fill(speeds: np.ndarray, frame_s: float, first: int, gap: int, c, q, loc, quat, spread, bend):
    """The frames strictly between two keys ``gap`` frames apart (``first`` the first key's frame) on
    the synchronised PTP from one to the other, and every channel there: each pair ``(a, b)`` the two
    keys' carriage (m), joints (6,), gripper locations (G, 3), quaternions (G, 4), spread and bends (G,).
    Every channel moves by the same share ``s`` of its change, the quaternions as the blend Blender
    normalises; one numpy call a channel for the whole gap."""
    (ca, cb), (qa, qb), (la, lb), (ua, ub), (sa, sb), (ba, bb) = c, q, loc, quat, spread, bend
    delta = np.append(np.degrees(qb - qa), 1000.0 * (cb - ca))
    shape = ptp.fitted(delta, speeds, gap * frame_s)
    frames = np.arange(first + 1, first + gap)
    s = shares(shape, (frames - first) / gap)
    col = s[:, None, None]
    return (
        frames,
        ca + s * (cb - ca),
        qa + s[:, None] * (qb - qa),
        la + col * (lb - la),
        (1 - col) * ua + col * ub,
        sa + s * (sb - sa),
        ba + s[:, None] * (bb - ba),
    )


def profiled(robot: RobotLayout, keys: list[RigKey], frame_s: float) -> list[RigKey]:
    """``keys`` with every gap of more than one frame filled, a key a frame, on the synchronised PTP
    from one key to the next (A1..A6 in deg and E1 in mm against the model's speeds): every channel
    moves by the same share ``s`` of its change, the quaternions as the blend Blender normalises.

    A gap's frames are computed in one numpy call per channel (:func:`_gap_fill`: the same operations,
    elementwise, as one key at a time: the same values to the bit)."""
    speeds = _speeds(robot)
    out: list[RigKey] = []
    for a, b in zip(keys, keys[1:], strict=False):
        out.append(a)
        gap = b.frame - a.frame
        if gap < 2:
            continue
        ids = list(a.grippers)
        frames, c, q, locs, quats, spread, bend = _gap_fill(
            speeds,
            frame_s,
            a.frame,
            gap,
            (a.carriage_m, b.carriage_m),
            (a.q, b.q),
            (_stack([a.grippers[g][0] for g in ids], 3), _stack([b.grippers[g][0] for g in ids], 3)),
            (_stack([a.grippers[g][1] for g in ids], 4), _stack([b.grippers[g][1] for g in ids], 4)),
            (a.spread_m, b.spread_m),
            (np.array([a.bend[g] for g in a.bend], float), np.array([b.bend[g] for g in a.bend], float)),
        )
        bases = robot.base_matrices(c)
        error = max(a.error_m, b.error_m)
        names = list(a.bend)
        for i, f in enumerate(frames.tolist()):
            out.append(
                RigKey(
                    f,
                    float(c[i]),
                    bases[i],
                    q[i],
                    {g: (locs[i, j], quats[i, j]) for j, g in enumerate(ids)},
                    float(spread[i]),
                    {g: float(bend[i, j]) for j, g in enumerate(names)},
                    error,
                    a.label,
                )
            )
    return [*out, keys[-1]] if keys else []


def _stack(rows: list[np.ndarray], width: int) -> np.ndarray:
    return np.array(rows, float).reshape(len(rows), width)


def shares(shape: ptp.Timed, tau: np.ndarray) -> np.ndarray:
    """:meth:`core.robot.ptp.Timed.s` at every ``tau`` of an array (the same expressions, elementwise,
    to the bit: the deceleration's square as Python's ``** 2`` (C ``pow``), which differs from numpy's
    ``x * x`` in the last bit now and then)."""
    t = np.clip(np.asarray(tau, float), 0.0, 1.0)
    r = shape.ramp
    v = 1.0 / (1.0 - r)
    out = np.where(t < r, 0.5 * v * t * t / r, v * (t - 0.5 * r))
    tail = t > 1.0 - r
    if tail.any():
        sq = np.array([(1.0 - x) ** 2 for x in t[tail].tolist()])
        out[tail] = 1.0 - 0.5 * v * sq / r
    return out


# --- the boxes the rig's meshes are made of ----------------------------------------------------------

BEAM_HALF_M = 1.0  # modelled half-length of the bar's mesh, scaled to the grippers' spread
#: the bar's cross-section: from the flange face 0.08 m along the approach, 0.1 m deep
BEAM_LO = (0.0, -BEAM_HALF_M, -0.05)
BEAM_HI = (0.08, BEAM_HALF_M, 0.05)
MAST_HALF_M = 0.03


@dataclass(frozen=True)
class Box:
    """An axis-aligned box ``lo``..``hi`` (m) in the frame of what carries it: every mesh of the rig."""

    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


def base_boxes(robot: RobotLayout) -> tuple[Box, Box]:
    """The base and the carriage under it, in the robot's base frame."""
    return (
        Box(f"{robot.id}_base", (-0.45, -0.45, 0.0), (0.45, 0.45, 0.25)),
        Box(f"{robot.id}_carriage", (-0.6, -0.55, -robot.base_height_m), (0.6, 0.55, 0.0)),
    )


def bones(geom: ArmGeometry) -> list[tuple[str, tuple, tuple]]:
    """The armature's bones A1..A6 (name, head, tail) in the zero pose (robot frame, m)."""
    j = geom.joints_zero()
    s, e, w, fl = j["shoulder"], j["elbow"], j["wrist"], j["flange"]
    # A4 turns about the forearm's axis, A3 (a real arm's A3 -> A4 offset) above the elbow: the A3 bone
    # then runs up to it, so every bone stays along a world axis and the A4 bone's head is on its axis
    a4 = j["a4"] if abs(geom.a3) > 1e-6 else e + [0.2, 0, 0]
    return [
        ("A1", (0, 0, 0), (0, 0, s[2])),
        ("A2", tuple(s), tuple(e)),
        ("A3", tuple(e), tuple(a4)),
        ("A4", tuple(a4), tuple(w)),
        ("A5", tuple(w), tuple(w + [0.1, 0, 0])),
        ("A6", tuple(w + [0.1, 0, 0]), tuple(fl)),
    ]


def link_boxes(robot: RobotLayout, geom: ArmGeometry) -> list[tuple[str, Box]]:
    """(bone, its link's box in the zero pose, robot frame) for A1..A6."""
    j = geom.joints_zero()
    s, e, w, fl = j["shoulder"], j["elbow"], j["wrist"], j["flange"]
    links = [
        ("A1", (-0.3, -0.32, 0.25), (0.5, 0.32, s[2] + 0.15)),
        ("A2", (s[0] - 0.16, -0.2, s[2] - 0.15), (s[0] + 0.16, 0.2, e[2] + 0.12)),
        ("A3", (e[0] - 0.22, -0.18, e[2] - 0.16), (e[0] + 0.25, 0.18, e[2] + 0.16)),
        ("A4", (e[0] + 0.25, -0.12, w[2] - 0.12), (w[0] - 0.1, 0.12, w[2] + 0.12)),
        ("A5", (w[0] - 0.1, -0.1, w[2] - 0.1), (w[0] + 0.1, 0.1, w[2] + 0.1)),
        ("A6", (w[0] + 0.1, -0.08, w[2] - 0.08), (fl[0], 0.08, fl[2] + 0.08)),
    ]
    return [
        (bone, Box(f"{robot.id}_{bone}", tuple(map(float, lo)), tuple(map(float, hi))))
        for bone, lo, hi in links
    ]


def beam_box(robot: RobotLayout) -> Box:
    """The bar in the flange frame, before it is scaled along Y to the keyed half-length."""
    return Box(f"{robot.id}_beam", BEAM_LO, BEAM_HI)


def mast_box(gid: str) -> Box:
    """A gripper's mast in its contact frame: from the pad up towards the bar."""
    h = MAST_HALF_M
    return Box(f"{gid}_mast", (-h, -h, PAD_M), (h, h, STACK_M - 0.08))


@dataclass(frozen=True)
class PadSegment:
    """One pad segment of a gripper: its box in its own frame, which sits ``offset`` along the parent's X
    (the contact frame for the centre one, else the previous segment) and turns ``bend · length`` about
    Y (``length`` signed: the chain runs both ways from the centre)."""

    box: Box
    parent: str | None
    offset: float
    length: float


def pad_segments(gid: str, length_m: float, width_m: float) -> list[PadSegment]:
    """The centre segment, then the chain towards +X and the chain towards -X."""
    seg = length_m / SEGMENTS
    hw = width_m / 2
    out = [PadSegment(Box(f"{gid}_s0", (-seg / 2, -hw, 0.0), (seg / 2, hw, PAD_M)), None, 0.0, 0.0)]
    for sign in (1.0, -1.0):
        parent, offset = f"{gid}_s0", seg / 2
        for k in range(1, SEGMENTS // 2 + 1):
            lo, hi = ((0.0, -hw, 0.0), (seg, hw, PAD_M)) if sign > 0 else ((-seg, -hw, 0.0), (0.0, hw, PAD_M))
            name = f"{gid}_s{'+' if sign > 0 else '-'}{k}"
            out.append(PadSegment(Box(name, lo, hi), parent, sign * offset, sign * seg))
            parent, offset = name, seg
    return out
