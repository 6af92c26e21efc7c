"""Robot rigs: a six-bone armature (A1..A6) on a carriage along its linear axis, a beam on the flange
carrying the robot's grippers, each snake gripper a chain of pad segments that bends along its length.

Joint angles come from the closed-form solver in :mod:`kinematics` and are keyframed on the bones, so
the flange is exactly at the planned pose at every waypoint; the grippers are keyframed in the flange
frame (span and tilt adjust) so each contact face lands exactly on its planned grip/drop frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix

from ...core.analysis import arm, arm_model
from ...core.motion.kinematics import AXES, ArmGeometry, ik, ik_model
from ...core.motion.layout import RobotLayout
from ...core.motion.timeline import Waypoint, _blend
from .cell_scene import box, material
from .keys import set_interpolation, set_interpolation_at

STACK_M = arm.STACK_MM / 1000  # flange above the contact faces of the grippers (core.analysis.arm)
IDLE_RAISE_M = 0.15  # an unused gripper is pulled up this much so it never touches the ply
SEGMENTS = 7  # pad segments per snake gripper (odd: one centred)
PAD_M = 0.05
BEAM_MARGIN_M = 0.1  # the bar reaches this far beyond its outermost gripper
HOME = arm_model.home_pose() @ np.diag([1.0, 1.0, 1.0, 1.0])  # flange in the base frame (mm -> m below)
HOME[:3, 3] /= 1000.0

_AXIS_VEC = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


@dataclass
class Rig:
    robot: str
    armature: str
    flange: str
    grippers: dict[str, str]  # gripper id -> contact-frame empty
    segments: dict[str, list[tuple[str, float]]]  # gripper id -> (segment object, length·sign)
    arm_parts: list[str] = field(default_factory=list)  # link meshes (for collision checks)
    gripper_parts: list[str] = field(default_factory=list)
    body_parts: list[str] = field(default_factory=list)  # base and carriage
    bone_axes: dict[str, tuple[int, float]] = field(default_factory=dict)
    max_ik_error_m: float = 0.0
    beam: str = ""
    beam_half_m: float = 1.0  # modelled half-length of the beam mesh (scaled to the grippers' spread)


def slot_matrix(index: int, count: int, raised: bool = False) -> np.ndarray:
    """Gripper contact frame in the flange frame (flange X = approach): length along flange Z."""
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = (0, 0, 1), (0, 1, 0), (-1, 0, 0)
    m[:3, 3] = (STACK_M - (IDLE_RAISE_M if raised else 0.0), arm.slot_offset_mm(index, count) / 1000, 0.0)
    return m


_TURN = np.diag([-1.0, -1.0, 1.0, 1.0])  # half a turn about the contact normal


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
    robot: RobotLayout, wp: Waypoint, base: np.ndarray, turned: bool = False
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """World flange pose and each gripper's pose in the flange frame for one waypoint.

    ``turned``: with one gripper in use, the flange is turned half a turn about the contact normal (the
    gripper turns back on its mount, so its contact frame is unchanged): the idle grippers then hang on
    this robot's side. A pad is symmetric, so its footprint is the same.
    """
    ids = [g.id for g in robot.grippers]
    n = len(ids)
    used = [g for g in ids if g in wp.contacts]
    local = {g: slot_matrix(i, n, raised=bool(used)) for i, g in enumerate(ids)}
    if not used:
        return base @ HOME, local
    if len(used) == 1:
        g = used[0]
        slot = slot_matrix(ids.index(g), n)
        if turned:
            slot = slot @ _TURN
        local[g] = slot
        return wp.contacts[g] @ np.linalg.inv(slot), local
    if wp.passive and len(used) == 2:
        return _carrying_bar(wp, used, local)
    pts = np.array([wp.contacts[g][:3, 3] for g in used])
    nrm = np.mean([wp.contacts[g][:3, 2] for g in used], axis=0)
    nrm /= np.linalg.norm(nrm)
    a = -nrm
    b = pts[-1] - pts[0]
    b -= a * float(b @ a)
    b /= np.linalg.norm(b)
    f = np.eye(4)
    f[:3, 0], f[:3, 1], f[:3, 2] = a, b, np.cross(a, b)
    f[:3, 3] = pts.mean(axis=0) + STACK_M * nrm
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
    f[:3, 0], f[:3, 1], f[:3, 2] = -n, y, np.cross(-n, y)
    f[:3, 3] = wp.contacts[act][:3, 3] + STACK_M * n + 0.5 * float(rel @ b) * b
    inv = np.linalg.inv(f)
    for g in used:
        local[g] = inv @ wp.contacts[g]
    return f, local


def _bone_parent(ob: bpy.types.Object, arm: bpy.types.Object, bone: str) -> None:
    """Parent ``ob`` (modelled in armature space) to ``bone`` so it moves with the bone's pose delta."""
    b = arm.data.bones[bone]
    ob.parent, ob.parent_type, ob.parent_bone = arm, "BONE", bone
    tail = Matrix.Translation((0.0, b.length, 0.0))
    ob.matrix_parent_inverse = (b.matrix_local @ tail).inverted()


def build_rig(robot: RobotLayout, coll: bpy.types.Collection, geom: ArmGeometry, colour: tuple) -> Rig:
    j = geom.joints_zero()
    s, e, w, fl = j["shoulder"], j["elbow"], j["wrist"], j["flange"]
    # A4 turns about the forearm's axis, A3 (a real arm's A3 -> A4 offset) above the elbow: the A3 bone
    # then runs up to it, so every bone stays along a world axis and the A4 bone's head is on its axis
    a4 = j["a4"] if abs(geom.a3) > 1e-6 else e + [0.2, 0, 0]
    arm_data = bpy.data.armatures.new(f"{robot.id}_rig")
    arm = bpy.data.objects.new(f"{robot.id}_rig", arm_data)
    coll.objects.link(arm)
    bones = [
        ("A1", (0, 0, 0), (0, 0, s[2])),
        ("A2", tuple(s), tuple(e)),
        ("A3", tuple(e), tuple(a4)),
        ("A4", tuple(a4), tuple(w)),
        ("A5", tuple(w), tuple(w + [0.1, 0, 0])),
        ("A6", tuple(w + [0.1, 0, 0]), tuple(fl)),
    ]
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    prev = None
    for name, head, tail in bones:
        eb = arm_data.edit_bones.new(name)
        eb.head, eb.tail = head, tail
        if prev is not None:
            eb.parent = prev
        prev = eb
    bpy.ops.object.mode_set(mode="OBJECT")
    rig = Rig(robot.id, arm.name, "", {}, {})
    for (name, _, _), axis in zip(bones, AXES, strict=True):
        m = np.array(arm_data.bones[name].matrix_local.to_3x3())
        loc = m.T @ np.array(_AXIS_VEC[axis])
        k = int(np.argmax(np.abs(loc)))
        rig.bone_axes[name] = (k, float(np.sign(loc[k])))
        arm.pose.bones[name].rotation_mode = "XYZ"

    body = material(f"{robot.id}_body", colour)
    dark = material("robot_dark", (0.12, 0.12, 0.13, 1))
    base = box(f"{robot.id}_base", (-0.45, -0.45, 0.0), (0.45, 0.45, 0.25), coll, dark)
    carriage = box(f"{robot.id}_carriage", (-0.6, -0.55, -robot.base_height_m), (0.6, 0.55, 0.0), coll, dark)
    for ob in (base, carriage):
        ob.parent = arm
        rig.body_parts.append(ob.name)
    links = [
        ("A1", (-0.3, -0.32, 0.25), (0.5, 0.32, s[2] + 0.15)),
        ("A2", (s[0] - 0.16, -0.2, s[2] - 0.15), (s[0] + 0.16, 0.2, e[2] + 0.12)),
        ("A3", (e[0] - 0.22, -0.18, e[2] - 0.16), (e[0] + 0.25, 0.18, e[2] + 0.16)),
        ("A4", (e[0] + 0.25, -0.12, w[2] - 0.12), (w[0] - 0.1, 0.12, w[2] + 0.12)),
        ("A5", (w[0] - 0.1, -0.1, w[2] - 0.1), (w[0] + 0.1, 0.1, w[2] + 0.1)),
        ("A6", (w[0] + 0.1, -0.08, w[2] - 0.08), (fl[0], 0.08, fl[2] + 0.08)),
    ]
    for bone, lo, hi in links:
        ob = box(f"{robot.id}_{bone}", lo, hi, coll, body)
        _bone_parent(ob, arm, bone)
        rig.arm_parts.append(ob.name)

    flange = bpy.data.objects.new(f"{robot.id}_flange", None)
    flange.empty_display_size = 0.1
    coll.objects.link(flange)
    flange.matrix_basis = Matrix.Translation(tuple(fl))
    _bone_parent(flange, arm, "A6")
    rig.flange = flange.name
    # an adjustable bar: its length is keyed to the grippers' spread (see keyframe_rig), so an idle
    # robot's bar does not reach across into the other robot's side
    half = rig.beam_half_m
    beam = box(f"{robot.id}_beam", (0.0, -half, -0.05), (0.08, half, 0.05), coll, dark)
    beam.parent = flange
    rig.gripper_parts.append(beam.name)
    rig.beam = beam.name

    pad = material("gripper_pad", (0.9, 0.45, 0.1, 1))
    for i, g in enumerate(robot.grippers):
        ge = bpy.data.objects.new(f"{g.id}_contact", None)
        ge.empty_display_size = 0.05
        coll.objects.link(ge)
        ge.parent = flange
        ge.rotation_mode = "QUATERNION"
        ge.matrix_basis = Matrix(slot_matrix(i, len(robot.grippers)).tolist())
        rig.grippers[g.id] = ge.name
        mast = box(f"{g.id}_mast", (-0.03, -0.03, PAD_M), (0.03, 0.03, STACK_M - 0.08), coll, dark)
        mast.parent = ge
        rig.gripper_parts.append(mast.name)
        seg = g.length_m / SEGMENTS
        hw = g.width_m / 2
        centre = box(f"{g.id}_s0", (-seg / 2, -hw, 0.0), (seg / 2, hw, PAD_M), coll, pad)
        centre.parent = ge
        rig.gripper_parts.append(centre.name)
        chain: list[tuple[str, float]] = []
        for sign in (1.0, -1.0):
            parent, offset = centre, seg / 2
            for k in range(1, SEGMENTS // 2 + 1):
                lo, hi = (
                    ((0.0, -hw, 0.0), (seg, hw, PAD_M)) if sign > 0 else ((-seg, -hw, 0.0), (0.0, hw, PAD_M))
                )
                ob = box(f"{g.id}_s{'+' if sign > 0 else '-'}{k}", lo, hi, coll, pad)
                ob.parent = parent
                ob.location = (sign * offset, 0.0, 0.0)
                chain.append((ob.name, sign * seg))
                rig.gripper_parts.append(ob.name)
                parent, offset = ob, seg
        rig.segments[g.id] = chain
    return rig


CARRY_LABELS = ("transport", "clear")  # waypoints whose following segment carries a ply to its hover


def carry_keys(waypoints: list[Waypoint], frame_of: Callable[[float], int]) -> list[tuple[int, Waypoint]]:
    """(frame, waypoint) to key: the waypoints, plus one at every whole frame inside a carry segment.

    The cloth sees the pads at whole frames (its pins move linearly between them): keyed there on the
    straight line between the segment's two poses (by frame, as the rig keys), the IK puts them on it
    exactly, so a team's two arms hold their pads' distance; between sparser keys joints move each pad
    on its own arc (the sample's P01: 0.26 % apart mid clear move, 0.37 % with eased keys).
    """
    out = [(frame_of(w.t), w) for w in waypoints]
    dense: list[tuple[int, Waypoint]] = []
    for (f0, a), (f1, b) in zip(out, out[1:], strict=False):
        dense.append((f0, a))
        if a.label not in CARRY_LABELS or set(a.contacts) != set(b.contacts) or a.passive or b.passive:
            continue
        for f in range(f0 + 1, f1):
            u = (f - f0) / (f1 - f0)
            contacts = {g: _blend(a.contacts[g], b.contacts[g], u) for g in b.contacts}
            bend = {g: (1 - u) * a.bend.get(g, 0.0) + u * b.bend.get(g, 0.0) for g in b.contacts}
            t = a.t + u * (b.t - a.t)
            dense.append(
                (f, Waypoint(t, a.carriage_m + u * (b.carriage_m - a.carriage_m), contacts, bend, a.label))
            )
    return [*dense, out[-1]] if out else []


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
    out = []
    for i, (frame, wp) in enumerate(keyed):
        base = robot.base_matrix(wp.carriage_m)
        # decided when the grippers first reach out and kept until the arm is empty again: turning the
        # flange mid-carry would slide the pad (A6 and the gripper mount turn about different axes)
        if not holding and wp.contacts:
            end = next((k for k in range(i, len(waypoints)) if not waypoints[k].contacts), len(waypoints))
            turns = dict(zip(range(i, end), turn_beam(robot, geom, waypoints[i:end]), strict=True))
        holding = bool(wp.contacts)
        turned = turns.get(i, False)
        flange, local = flange_and_grippers(robot, wp, base, turned and holding)
        q, err = ik(geom, np.linalg.inv(base) @ flange, q_prev)
        q_prev = q
        out.append(RigPose(frame, wp, base, local, q, err, flange))
    return out


def keyframe_rig(
    rig: Rig,
    robot: RobotLayout,
    geom: ArmGeometry,
    waypoints: list[Waypoint],
    frame_of: Callable[[float], int],
) -> None:
    """Keyframe carriage, joints, gripper poses and snake bending at every waypoint."""
    arm = bpy.data.objects[rig.armature]
    beam = bpy.data.objects[rig.beam]
    quat_prev: dict[str, np.ndarray] = {}
    keyed = carry_keys(waypoints, frame_of)
    for pose in rig_poses(robot, geom, keyed):
        frame, wp, base, local, q, err = (
            pose.frame,
            pose.waypoint,
            pose.base,
            pose.local,
            pose.q,
            pose.error_m,
        )
        spread = max(abs(float(m[1, 3])) for m in local.values()) + BEAM_MARGIN_M
        beam.scale = (1.0, spread / rig.beam_half_m, 1.0)
        beam.keyframe_insert("scale", index=1, frame=frame)
        rig.max_ik_error_m = max(rig.max_ik_error_m, err)
        arm.matrix_world = Matrix(base.tolist())
        arm.keyframe_insert("location", frame=frame)
        arm.keyframe_insert("rotation_euler", frame=frame)
        for name, qi in zip(("A1", "A2", "A3", "A4", "A5", "A6"), q, strict=True):
            k, sign = rig.bone_axes[name]
            pb = arm.pose.bones[name]
            rot = [0.0, 0.0, 0.0]
            rot[k] = sign * float(qi)
            pb.rotation_euler = rot
            pb.keyframe_insert("rotation_euler", frame=frame)
        for gid, ename in rig.grippers.items():
            ge = bpy.data.objects[ename]
            m = Matrix(local[gid].tolist())
            loc, quat, _ = m.decompose()
            qv = np.array(quat)
            if gid in quat_prev and float(qv @ quat_prev[gid]) < 0:
                qv = -qv
            quat_prev[gid] = qv
            ge.location = loc
            ge.rotation_quaternion = tuple(qv)
            ge.keyframe_insert("location", frame=frame)
            ge.keyframe_insert("rotation_quaternion", frame=frame)
            kappa = wp.bend.get(gid, 0.0) if robot_gripper_kind(robot, gid) == "snake" else 0.0
            for sname, seg in rig.segments[gid]:
                so = bpy.data.objects[sname]
                so.rotation_euler = (0.0, kappa * seg, 0.0)
                so.keyframe_insert("rotation_euler", index=1, frame=frame)
    set_interpolation(arm, "LINEAR", "location")
    # a robot carrying two plies moves joints and pads linearly from key to key: eased keys move each
    # joint on its own schedule and swing the pads off their line (21 mm on a 0.25 m descent onto the
    # crown, 0.6 mm linear; measured on the sample's first trip)
    # so does a robot carrying a ply from the table to its hover (the clear move and the dense transport
    # keys): eased keys overshoot after the fast clear move, and a team's two arms overshoot differently
    # (the sample's P01: its team pads 11 mm, +0.37 %, further apart than flat one frame after the clear;
    # the cloth snapped taut, 8 mm sag, and fell back to 163 mm the next frame)
    trip = {f for f, w in keyed if w.passive or w.label in CARRY_LABELS}
    if trip:
        set_interpolation_at(arm, "LINEAR", trip, "pose.bones")
        for ename in rig.grippers.values():
            set_interpolation_at(bpy.data.objects[ename], "LINEAR", trip)


def robot_gripper_kind(robot: RobotLayout, gid: str) -> str:
    for g in robot.grippers:
        if g.id == gid:
            return g.kind
    return "snake"
