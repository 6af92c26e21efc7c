"""Robot rigs: a six-bone armature (A1..A6) on a carriage along its linear axis, a beam on the flange
carrying the robot's grippers, each snake gripper a chain of pad segments that bends along its length.

The keys are computed without bpy (``core.motion.rig.rig_keys``: the closed-form joints of
:mod:`kinematics`, the grippers in the flange frame, the bar's length, the bend) and so are the boxes the
meshes are made of (``core.motion.rig``); this module only builds the objects and writes the keys, every
channel LINEAR, so the continuous clearance check (``core.checks.clearance``) evaluates the motion shown.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix

from ...core.motion import rig as pure
from ...core.motion.kinematics import AXES, ArmGeometry
from ...core.motion.layout import RobotLayout
from ...core.motion.rig import STACK_M, rig_keys, slot_matrix  # noqa: F401  (STACK_M: the pipeline's)
from ...core.motion.timeline import Waypoint
from .cell_scene import box, material
from .keys import set_interpolation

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
    beam_half_m: float = pure.BEAM_HALF_M  # modelled half-length of the beam mesh (scaled to the spread)


def _bone_parent(ob: bpy.types.Object, arm: bpy.types.Object, bone: str) -> None:
    """Parent ``ob`` (modelled in armature space) to ``bone`` so it moves with the bone's pose delta."""
    b = arm.data.bones[bone]
    ob.parent, ob.parent_type, ob.parent_bone = arm, "BONE", bone
    tail = Matrix.Translation((0.0, b.length, 0.0))
    ob.matrix_parent_inverse = (b.matrix_local @ tail).inverted()


def _box(spec: pure.Box, coll: bpy.types.Collection, mat: bpy.types.Material) -> bpy.types.Object:
    return box(spec.name, spec.lo, spec.hi, coll, mat)


def build_rig(robot: RobotLayout, coll: bpy.types.Collection, geom: ArmGeometry, colour: tuple) -> Rig:
    fl = geom.joints_zero()["flange"]
    arm_data = bpy.data.armatures.new(f"{robot.id}_rig")
    arm = bpy.data.objects.new(f"{robot.id}_rig", arm_data)
    coll.objects.link(arm)
    bones = pure.bones(geom)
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
    for spec in pure.base_boxes(robot):
        ob = _box(spec, coll, dark)
        ob.parent = arm
        rig.body_parts.append(ob.name)
    for bone, spec in pure.link_boxes(robot, geom):
        ob = _box(spec, coll, body)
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
    beam = _box(pure.beam_box(robot), coll, dark)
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
        mast = _box(pure.mast_box(g.id), coll, dark)
        mast.parent = ge
        rig.gripper_parts.append(mast.name)
        chain: list[tuple[str, float]] = []
        made: dict[str, bpy.types.Object] = {}
        for s in pure.pad_segments(g.id, g.length_m, g.width_m):
            ob = _box(s.box, coll, pad)
            ob.parent = ge if s.parent is None else made[s.parent]
            if s.parent is not None:
                ob.location = (s.offset, 0.0, 0.0)
                chain.append((ob.name, s.length))
            made[s.box.name] = ob
            rig.gripper_parts.append(ob.name)
        rig.segments[g.id] = chain
    return rig


def keyframe_rig(
    rig: Rig,
    robot: RobotLayout,
    geom: ArmGeometry,
    waypoints: list[Waypoint],
    frame_of: Callable[[float], int],
) -> None:
    """Keyframe carriage, joints, gripper poses, the bar's length and snake bending at every key
    (``core.motion.rig.rig_keys``), every channel LINEAR.

    Linear keys move each joint, the carriage and each gripper at a constant rate between two keys: the
    motion is piecewise linear in joint space, its speeds bounded by the keys themselves, which the
    continuous clearance check relies on (core.checks.clearance; docs/safety.md). Eased keys also moved
    the pads off their line (21 mm on a 0.25 m descent onto the crown, 0.6 mm linear) and overshot after
    the fast clear move (the sample's P01: a team's pads 11 mm, +0.37 %, apart one frame after it).
    """
    write_keys(rig, rig_keys(robot, geom, waypoints, frame_of))


def write_keys(rig: Rig, keys: list[pure.RigKey]) -> None:
    """Write ``keys`` (the plan's, :func:`keyframe_rig`, or a replayed program's,
    ``core.execution.replay_keys``) on the rig's channels, every channel LINEAR."""
    arm = bpy.data.objects[rig.armature]
    beam = bpy.data.objects[rig.beam]
    for key in keys:
        frame = key.frame
        beam.scale = (1.0, key.spread_m / rig.beam_half_m, 1.0)
        beam.keyframe_insert("scale", index=1, frame=frame)
        rig.max_ik_error_m = max(rig.max_ik_error_m, key.error_m)
        arm.matrix_world = Matrix(key.base.tolist())
        arm.keyframe_insert("location", frame=frame)
        arm.keyframe_insert("rotation_euler", frame=frame)
        for name, qi in zip(("A1", "A2", "A3", "A4", "A5", "A6"), key.q, strict=True):
            k, sign = rig.bone_axes[name]
            pb = arm.pose.bones[name]
            rot = [0.0, 0.0, 0.0]
            rot[k] = sign * float(qi)
            pb.rotation_euler = rot
            pb.keyframe_insert("rotation_euler", frame=frame)
        for gid, ename in rig.grippers.items():
            ge = bpy.data.objects[ename]
            loc, qv = key.grippers[gid]
            ge.location = tuple(map(float, loc))
            ge.rotation_quaternion = tuple(map(float, qv))
            ge.keyframe_insert("location", frame=frame)
            ge.keyframe_insert("rotation_quaternion", frame=frame)
            kappa = key.bend[gid]
            for sname, seg in rig.segments[gid]:
                so = bpy.data.objects[sname]
                so.rotation_euler = (0.0, kappa * seg, 0.0)
                so.keyframe_insert("rotation_euler", index=1, frame=frame)
    for owner in (arm, beam, *(bpy.data.objects[e] for e in rig.grippers.values())):
        set_interpolation(owner, "LINEAR")
    for chain in rig.segments.values():
        for sname, _ in chain:
            set_interpolation(bpy.data.objects[sname], "LINEAR")
