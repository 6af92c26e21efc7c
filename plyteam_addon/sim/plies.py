"""Plies as cloth held by vacuum: footprints pinned to the grippers from grip to release.

Modifier stack of a ply (mesh = flat pattern on the table, world metres):
  shape key "conform"  footprint vertices bent to the drop shape (keyed 0 → 1 while descending), so
                       the pinned pads conform to the tool like the snake grippers do;
  Hook per gripper     moves its footprint rigidly with a carrier empty that copies the gripper's
                       contact frame until release and then stays where the pad pressed the ply
                       (strength keyed on at the grip frame: before it the ply just lies on the table);
  VertexWeightMix      zeroes the pin group (animating this one releases pins mid-simulation; animating
                       a hook's strength does not — measured on bpy 5.0.1): at the release frame for
                       dry fabric; prepreg is tacky, so its pressed footprints stay stuck on the tool;
  Cloth                pin group = footprints; simulated only from the grip to the freeze frame, after
                       which the cache's last frame keeps the ply frozen in its settled shape;
  Displace/Collision   so later plies land on it (their collider collection lists it once it is down),
                       on a contact surface sunk so they rest one ply thickness above it, with the
                       touch/tack friction schedule (``contact.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix

from ...core.geometry.surface import TriSurface, bends_towards_normal
from ...core.model.kinds import ActionKind
from ...core.motion import cloth as cloth_model
from ...core.motion.layout import Layout, PlyLayout, contact_frame
from ...core.motion.timeline import PlyEvents
from . import contact
from .cell_scene import material, mesh_object
from .keys import set_interpolation

PIN = "pin"
COLOURS = [(0.08, 0.08, 0.09, 1), (0.16, 0.16, 0.2, 1), (0.22, 0.2, 0.17, 1), (0.12, 0.15, 0.13, 1)]


@dataclass
class PlyRig:
    ply: str
    object: str
    footprints: dict[str, np.ndarray]  # gripper -> vertex indices
    grip_frame: int
    release_frame: int
    contact_frame: int
    freeze_frame: int
    carry_frames: tuple[int, int]  # lift done .. over the drop (checks: sag, breakaway)
    flat_distance_m: dict[tuple[str, str], float] = field(default_factory=dict)
    edges: np.ndarray | None = None
    cloth: cloth_model.ClothParams | None = None


def footprint(flat: np.ndarray, frame: np.ndarray, length: float, width: float) -> np.ndarray:
    """Vertices under a gripper's pad (its rectangle in the contact frame), at least the three nearest."""
    local = (flat - frame[:3, 3]) @ frame[:3, :3]
    inside = np.flatnonzero(
        (np.abs(local[:, 0]) <= length / 2)
        & (np.abs(local[:, 1]) <= width / 2)
        & (np.abs(local[:, 2]) < 0.02)
    )
    if len(inside) >= 3:
        return inside
    return np.argsort(np.linalg.norm(local, axis=1))[:3]


def snake_bend(points: np.ndarray, frame: np.ndarray, kappa: float) -> np.ndarray:
    """``points`` (world, on the pad's contact face) bent as a snake pad of curvature ``kappa`` (1/m) bends.

    In the contact frame (X = pad length, Z = normal) the pad's face becomes an arc of radius 1/|κ|
    whose ends curl away from the normal for κ > 0 (a male mould, like the rig's segment chain,
    ``rigs.keyframe_rig``) and towards it for κ < 0 (a female one: curled away, the ends of a 600 mm
    snake on the twisted trough's R 1.5 m were driven 53 mm into the mould, docs/simulation.md).
    """
    if abs(kappa) < 1e-9:
        return points.copy()
    local = (points - frame[:3, 3]) @ frame[:3, :3]
    u = local[:, 0]
    bent = np.column_stack(
        [np.sin(kappa * u) / kappa, local[:, 1], local[:, 2] - (1 - np.cos(kappa * u)) / kappa]
    )
    return bent @ frame[:3, :3].T + frame[:3, 3]


def dome_bend(points: np.ndarray, frame: np.ndarray, kappa: float) -> np.ndarray:
    """``points`` (world, on the pad's contact face) as a doubly curved (conformal) pad of curvature
    ``kappa`` (1/m) takes them: a spherical cap of radius 1/κ touching the pad's centre, each point at its
    flat distance from the centre along the cap (the pad's membrane does not stretch), curling away
    from the normal (towards it for κ < 0, a female mould). A snake bends along its length only (:func:`snake_bend`); a conformal pad on a
    doubly curved mould bends both ways, else its footprint's sides stand off it (300 mm pad on the
    dome's R 1.5 m: 7.5 mm at the sides, the footprints 3 mm RMS off their target)."""
    if abs(kappa) < 1e-9:
        return points.copy()
    local = (points - frame[:3, 3]) @ frame[:3, :3]
    rho = np.hypot(local[:, 0], local[:, 1])
    scale = np.where(rho > 1e-12, np.sin(kappa * rho) / (kappa * np.maximum(rho, 1e-12)), 1.0)
    bent = np.column_stack(
        [local[:, 0] * scale, local[:, 1] * scale, local[:, 2] - (1 - np.cos(kappa * rho)) / kappa]
    )
    return bent @ frame[:3, :3].T + frame[:3, 3]


def pad_curvature(radius: float | None, frame: np.ndarray, length: float, tool: TriSurface) -> float:
    """Signed curvature (1/m) a pad bends to at its drop ``frame``: 1 / the plan's ``bend_radius_mm``
    (``radius``; None: flat), negative where the mould is concave along the pad (its ends curl towards
    the normal, :func:`snake_bend`)."""
    if not radius:
        return 0.0
    concave = bends_towards_normal(tool, frame[:3, 3], frame[:3, 2], frame[:3, 0], length / 2)
    return (-1.0 if concave else 1.0) * 1000.0 / float(radius)


def keep_outside(ob: bpy.types.Object, tool_object: str, offset_m: float, from_frame: int) -> None:
    """The pinned footprints stay on the mould's working side from ``from_frame`` (the hover over the
    drop) on: a pad pressed on a solid mould takes its shape (its foam gives) instead of entering it.

    A footprint is pinned, so no collision moves it: where the pad's own bend (one radius per drop,
    along its length only) does not follow the tool — a snake straight across a twisted trough, a flat
    pad coming down into a female mould — its vertices were held up to 9 mm behind the mould while it
    came down and 4.6 mm at the drop (the twisted trough's S001, docs/simulation.md). A Shrinkwrap
    (nearest surface point, *outside*: only what lies behind the tool's working-side normals
    moves, to ``offset_m`` over it) on the pinned group, before the cloth reads its pin targets.
    """
    sw = ob.modifiers.new("on_tool", "SHRINKWRAP")
    sw.target = bpy.data.objects[tool_object]
    sw.wrap_method = "NEAREST_SURFACEPOINT"
    sw.wrap_mode = "OUTSIDE"
    sw.offset = offset_m
    sw.vertex_group = PIN
    for f, on in ((1, False), (max(2, from_frame), True)):
        sw.show_viewport = sw.show_render = on
        ob.keyframe_insert(f'modifiers["{sw.name}"].show_viewport', frame=f)
        ob.keyframe_insert(f'modifiers["{sw.name}"].show_render', frame=f)


def is_tacky(ply: PlyLayout) -> bool:
    """Prepreg: what is pressed onto the tool stays there (its material's tack, else not air permeable)."""
    return ply.drape.tacky if ply.drape is not None else not ply.air_permeable


@dataclass(frozen=True)
class _PlyFrames:
    """The frames of a ply's events: grip, lift, over the drop, contact, release, freeze, first shown."""

    grip: int
    lift: int
    over: int
    contact: int
    release: int
    freeze: int  # the cloth's last simulated frame: two after release at least, settled
    start: int  # its pick starts (hidden in the video before)

    @classmethod
    def of(cls, ev: PlyEvents, frame_of) -> _PlyFrames:
        release = frame_of(ev.release)
        return cls(
            grip=frame_of(ev.grip),
            lift=frame_of(ev.lift),
            over=frame_of(ev.over),
            contact=frame_of(ev.contact),
            release=release,
            freeze=max(release + 2, frame_of(ev.settle_until)),
            start=frame_of(ev.pick_start),
        )

    @property
    def descent(self) -> int:
        """The pads start to conform (and keep off the tool) here: the hover, before the contact."""
        return min(self.over, self.contact - 1)


@dataclass(frozen=True, eq=False)
class _Poses:
    """Each gripper's contact frame at the grip and at the drop, and its pad's signed curvature there."""

    grips: dict[str, np.ndarray]
    drops: dict[str, np.ndarray]
    bends: dict[str, float]

    @classmethod
    def of(cls, layout: Layout, ply: PlyLayout, gripper_sizes: dict, tool: TriSurface) -> _Poses:
        plan = layout.document  # ply_events made sure the ply is picked and placed
        pick, place = plan.action(ActionKind.PICK, ply.id), plan.action(ActionKind.PLACE, ply.id)
        grips = {g.gripper: contact_frame(g) for g in pick.grips}
        drops = {d.gripper: contact_frame(d) for d in place.drops}
        bends = {
            d.gripper: pad_curvature(
                d.bend_radius_mm, drops[d.gripper], gripper_sizes.get(d.gripper, (0.6, 0.15))[0], tool
            )
            for d in place.drops
        }
        return cls(grips, drops, bends)


def _ply_object(ply: PlyLayout, coll: bpy.types.Collection, index: int) -> bpy.types.Object:
    """The ply's mesh flat on the table, smooth, its flat pattern as the UV map."""
    mat = material(f"ply_{index % len(COLOURS)}", COLOURS[index % len(COLOURS)])
    ob = mesh_object(f"ply_{ply.id}", ply.flat, ply.faces, coll, mat)
    me = ob.data
    for p in me.polygons:
        p.use_smooth = True
    if ply.uv is not None:  # the flat pattern as the UV map (remeshed plies keep theirs)
        layer = me.uv_layers.new(name="flat")
        loops = np.empty(len(me.loops), int)
        me.loops.foreach_get("vertex_index", loops)
        layer.data.foreach_set("uv", ply.uv[loops].ravel())
    return ob


def _footprints(
    ob: bpy.types.Object, ply: PlyLayout, grips: dict[str, np.ndarray], gripper_sizes: dict
) -> dict[str, np.ndarray]:
    """Each grip's footprint (vertex indices) as its own vertex group and in the pin group."""
    feet: dict[str, np.ndarray] = {}
    pin = ob.vertex_groups.new(name=PIN)
    for gid, g in grips.items():
        length, width = gripper_sizes.get(gid, (0.6, 0.15))
        idx = footprint(ply.flat, g, length, width)
        feet[gid] = idx
        vg = ob.vertex_groups.new(name=f"fp_{gid}")
        vg.add(idx.tolist(), 1.0, "REPLACE")
        pin.add(idx.tolist(), 1.0, "REPLACE")
    return feet


def _conform_key(
    ob: bpy.types.Object, ply: PlyLayout, layout: Layout, feet: dict, poses: _Poses, fr: _PlyFrames
) -> None:
    """Shape key: each footprint bent as its gripper bends at the drop (the plan's bend radius; a snake
    along its length, a conformal pad both ways), expressed where it is at the grip; what the pads do,
    never where the ply should end up. Keyed 0 -> 1 while descending."""
    ob.shape_key_add(name="Basis")
    conform = ob.shape_key_add(name="conform", from_mix=False)
    co = ply.flat.copy()
    double = {g.id for r in layout.robots for g in r.grippers if g.curvature == "double"}
    for gid, idx in feet.items():
        if gid in poses.grips:
            bend = dome_bend if gid in double else snake_bend
            co[idx] = bend(ply.flat[idx], poses.grips[gid], poses.bends.get(gid, 0.0))
    conform.data.foreach_set("co", co.ravel())
    for f, v in ((fr.descent, 0.0), (fr.contact, 1.0)):
        conform.value = v
        conform.keyframe_insert("value", frame=f)


def _hook(
    ob: bpy.types.Object, ply: PlyLayout, gid: str, gripper: str, poses: _Poses, coll, fr: _PlyFrames
) -> None:
    """The footprint's carrier follows the gripper (object ``gripper``) until release, then stays where
    it was pressed on; the footprint's hook moves it rigidly with the carrier from the grip on."""
    carrier = bpy.data.objects.new(f"carrier_{ply.id}_{gid}", None)
    carrier.empty_display_size = 0.02
    coll.objects.link(carrier)
    carrier.matrix_world = Matrix((poses.drops.get(gid, poses.grips[gid])).tolist())
    follow = carrier.constraints.new("COPY_TRANSFORMS")
    follow.target = bpy.data.objects[gripper]
    for f, v in ((1, 1.0), (fr.release, 0.0)):
        follow.influence = v
        carrier.keyframe_insert(f'constraints["{follow.name}"].influence', frame=f)
    set_interpolation(carrier, "CONSTANT")
    hook = ob.modifiers.new(f"hook_{gid}", "HOOK")
    hook.object = carrier
    hook.vertex_group = f"fp_{gid}"
    hook.matrix_inverse = Matrix(np.linalg.inv(poses.grips[gid]).tolist())
    hook.falloff_type = "NONE"
    for f, v in ((1, 0.0), (fr.grip, 1.0)):
        hook.strength = v
        ob.keyframe_insert(f'modifiers["{hook.name}"].strength', frame=f)


def _release(ob: bpy.types.Object, ply: PlyLayout, fr: _PlyFrames) -> None:
    """The pins let go: at release for dry fabric; prepreg is tacky, its pressed footprints stay stuck
    to the tool after the vacuum lets go (the carriers no longer follow the grippers)."""
    mix = ob.modifiers.new("release", "VERTEX_WEIGHT_MIX")
    mix.vertex_group_a = PIN
    mix.default_weight_b = 0.0
    mix.mix_set = "A"
    mix.mix_mode = "SET"
    for f, v in ((1, 0.0), (fr.release if not is_tacky(ply) else fr.freeze + 1, 1.0)):
        mix.mask_constant = v
        ob.keyframe_insert(f'modifiers["{mix.name}"].mask_constant', frame=f)


def _cloth(
    ob: bpy.types.Object, ply: PlyLayout, fr: _PlyFrames, process_s_per_frame: float, step_s: float
) -> cloth_model.ClothParams:
    """The cloth (its material's parameters, pinned by the pin group, simulated from the grip to the
    freeze frame) and the contact surface the next plies land on."""
    cloth = ob.modifiers.new("cloth", "CLOTH")
    s = cloth.settings
    d = ply.drape
    params = cloth_model.cloth_params(
        ply.flat, ply.faces, d.areal_weight_gsm, d.bending_length_mm, d.shear, process_s_per_frame, step_s
    )
    cloth_model.apply(s, params)
    s.vertex_group_mass = PIN
    s.pin_stiffness = 1.0
    cs = cloth.collision_settings
    cs.use_collision = True
    cs.distance_min = contact.cloth_distance(ply.thickness_m)
    cs.use_self_collision = False
    cs.collision_quality = contact.COLLISION_ITERATIONS
    contact.schedule_passes(ob, fr.over)  # stiffer contact from the hover over the drop on
    cache = cloth.point_cache
    cache.frame_start = max(1, fr.grip - 1)
    cache.frame_end = fr.freeze
    # laid, the ply is what the next plies land on: its contact surface at its physical thickness
    n = np.cross(
        ply.flat[ply.faces[:, 1]] - ply.flat[ply.faces[:, 0]],
        ply.flat[ply.faces[:, 2]] - ply.flat[ply.faces[:, 0]],
    )
    contact.add_contact_surface(
        ob, contact.PLY_OUTER_M, ply.thickness_m, outward=1.0 if n[:, 2].sum() >= 0 else -1.0
    )
    return params


def _hidden_until_picked(ob: bpy.types.Object, start_f: int) -> None:
    """Hidden in the video until it is laid on the table (cloth still evaluates: only render visibility)."""
    if start_f > 1:
        ob.hide_render = True
        ob.keyframe_insert("hide_render", frame=1)
    ob.hide_render = False
    ob.keyframe_insert("hide_render", frame=max(start_f, 2) if start_f > 1 else 1)


def _rig(
    ob: bpy.types.Object, ply: PlyLayout, feet: dict, fr: _PlyFrames, params: cloth_model.ClothParams
) -> PlyRig:
    """What the checks read of the ply: its frames, footprints, their flat distances, its edges."""
    rig = PlyRig(
        ply.id, ob.name, feet, fr.grip, fr.release, fr.contact, fr.freeze, (fr.lift, fr.over), cloth=params
    )
    ids = sorted(feet)
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            rig.flat_distance_m[(a, b)] = float(
                np.linalg.norm(ply.flat[feet[a]].mean(0) - ply.flat[feet[b]].mean(0))
            )
    rig.edges = np.array([tuple(e.vertices) for e in ob.data.edges], int)
    return rig


def build_ply(
    layout: Layout,
    ply: PlyLayout,
    ev: PlyEvents,
    frame_of,
    gripper_objects: dict[str, str],
    gripper_sizes: dict[str, tuple[float, float]],
    coll: bpy.types.Collection,
    index: int,
    process_s_per_frame: float,
    step_s: float = cloth_model.STEP_S,
    *,
    tool: TriSurface,
    tool_object: str,
) -> PlyRig:
    """The ply's cloth, its footprints hooked to the grippers. ``tool``: the mould (m), whose side the
    pads curl to (:func:`pad_curvature`); ``tool_object``: its collider, which the pads cannot enter
    (:func:`keep_outside`). The modifier stack is built in the order the module's docstring lists."""
    poses = _Poses.of(layout, ply, gripper_sizes, tool)
    ob = _ply_object(ply, coll, index)
    feet = _footprints(ob, ply, poses.grips, gripper_sizes)
    fr = _PlyFrames.of(ev, frame_of)
    _conform_key(ob, ply, layout, feet, poses, fr)
    for gid in feet:
        if gid in gripper_objects:
            _hook(ob, ply, gid, gripper_objects[gid], poses, coll, fr)
    keep_outside(ob, tool_object, 0.5 * ply.thickness_m, fr.descent)
    _release(ob, ply, fr)
    params = _cloth(ob, ply, fr, process_s_per_frame, step_s)
    _hidden_until_picked(ob, fr.start)
    set_interpolation(ob, "CONSTANT")
    set_interpolation(ob.data.shape_keys, "LINEAR")
    return _rig(ob, ply, feet, fr, params)


def landing_window(rig: PlyRig) -> tuple[int, int]:
    """Frames in which the ply lands: from hovering over its drop until its vacuum lets go."""
    return rig.carry_frames[1], rig.release_frame


def assign_colliders(rigs: list[PlyRig], static: list[str], landing: tuple[str, ...] = ()) -> None:
    """Each ply's cloth collides with the table, the tool and every ply released before it lands.

    ``landing`` (the tool) and every ply are what plies land on: light-contact friction while a ply
    lands, tack otherwise (``contact.schedule_touch``).
    """
    contact.schedule_touch(
        [bpy.data.objects[n] for n in landing] + [bpy.data.objects[r.object] for r in rigs],
        [landing_window(r) for r in rigs],
    )
    for r in rigs:
        coll = bpy.data.collections.new(f"colliders_{r.ply}")
        for name in static:
            coll.objects.link(bpy.data.objects[name])
        for other in rigs:
            if other is not r and other.release_frame <= r.contact_frame:
                coll.objects.link(bpy.data.objects[other.object])
        bpy.data.objects[r.object].modifiers["cloth"].collision_settings.collection = coll
