"""Forming press: a conforming diaphragm that forms a just-laid ply onto a doubly curved mould (bpy).

A UD ply cannot take a doubly curved shape by its weight: it must shear, and with nothing pressing it
bridges and stands off the mould (docs/simulation.md, *Forming press*). A real cell forms it with a
conforming press — a membrane shaped as the tool, offset outward, coming down along the tool's normal
onto the region where the ply was just laid, touching at the centre of the drops first and sweeping
outward so the excess cloth is driven to the free edges (where it can shear away) instead of being
trapped between two contact fronts.

Here the press is a collider for the one ply it forms: the patch of the tool within the ply's reach of
its drops (the flat pattern's farthest point from the centre of its grips, fibre does not stretch),
without the faces under the pads (their masts pass through), wound towards the tool and offset along
the tool's vertex normals by a profile ``final(v) + max(0, SLOPE · (|v − centre| − ρ))`` whose front ρ
runs from ``−START_M / SLOPE`` (the press ``START_M`` above the centre) to the reach (everything
pressed). ``final(v)`` leaves the ply's contact distance + ``GAP_M`` above the stack that may lie
under ``v`` (every earlier ply whose reach covers ``v``: an upper bound, so the press never pinches
the ply into the plies below). Time: it comes down from where it is parked while the snakes descend, sweeps from
the pads' contact until the vacuum lets go (the drape's hold, inside the place action's duration) and
lifts off two frames after it holds, then parks. It holds a tacky ply (prepreg) until the ply is
frozen: tack is what keeps a formed prepreg on the mould, and Blender's cloth has no adhesion (its
friction acts only along the contact), so a formed ply the press let go springs back off a sphere
(measured with a 0.5 mm gap: 0.7 → 7 mm RMS, as if never pressed) — the pressed footprints of tacky
plies stay pinned for the same reason (``plies.py``). A dry ply is let go one frame after its release, and may spring back.

Only where the mould needs it: the tool's total Gaussian curvature over the region (angle defect of
its interior vertices) against the perimeter strain the fibres can take without shear
(:data:`DEFECT_MIN`); a developable region (a cylinder, a plate) is never pressed. Nothing here knows a
ply's draped target: the tool's geometry, the plan's grips and drops and the flat pattern only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import bpy
import numpy as np

from ...core.geometry.surface import vertex_normals
from . import contact, plies
from .cell_scene import material
from .keys import set_interpolation

MARGIN_M = 0.05  # the press patch reaches this far beyond the ply's reach
PAD_CLEAR_M = 0.01  # faces under a pad (plus this) are cut out of the press: its mast passes through
SLOPE = 0.25  # the press rises this much per metre beyond its contact front (a wide diaphragm's cone)
START_M = 0.1  # the press's lowest point above the drops' centre when the sweep starts
PARK_M = 3.0  # parked this far above its place until the snakes descend
PRESS_OUTER_M = 0.001  # thickness_outer of the press
# the pressed ply is pushed to within this of resting on what is under it (G1 of the dome, press friction 0:
# a 0.5 mm gap left 59 vertices > 2 mm inside the mould, 2 mm 29; the normal error it leaves is within it)
GAP_M = 0.005
SWEEP_KEYS = 8  # profile keys of the sweep (the collider moves linearly between them)
# collision passes per solver step of a ply while pressed (contact.COLLISION_ITERATIONS otherwise). The
# dome's first 4 plies with 4: 1-8 vertices on each of 4 plies ended 2.0-3.5 mm behind the mould, at the
# junction of dome and flange and 11 mm under the pressed press (pulled in by the cloth's own tension,
# not pushed); with 8 (and the conformal pads' spherical bend, plies.dome_bend) none past 1.75 mm
COLLISION_QUALITY = 8
# the membrane holds what it pressed as the tack does (G1 of the dome, 2 mm gap: friction 0 → 23 vertices
# ending > 2 mm inside the mould, 5 → 10, 20 → 17: sensitive to any setting, so not a fit; a repeat is identical)
PRESS_FRICTION = contact.TACK_FRICTION
# a region whose angle defect needs the fibres' perimeter to shorten by more than this without shear is
# doubly curved (the cloth's fibre strain under load is ≈ 0.35 %, docs/simulation.md: below that the
# ply can follow it by stretching; above it must shear, and bridges when nothing presses it)
DEFECT_MIN = 2 * math.pi * 0.005


@dataclass(frozen=True)
class PressRegion:
    """Where a ply is pressed: the tool patch (vertices, faces wound towards the tool), normals, reach."""

    vertices: np.ndarray  # (N,3) m, on the tool
    normals: np.ndarray  # (N,3) unit, the tool's outward vertex normals
    faces: np.ndarray  # (M,3) int into vertices, wound so their normals point to the tool
    centre: np.ndarray  # (3,) m, mean of the drops
    reach_m: float
    defect_rad: float  # the tool's total Gaussian curvature over the region (angle defect)


def angle_defect(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Discrete Gaussian curvature × area per vertex (2π − the angles around it); NaN on the boundary."""
    angles = np.zeros(len(verts))
    for k in range(3):
        a, b, c = verts[faces[:, k]], verts[faces[:, (k + 1) % 3]], verts[faces[:, (k + 2) % 3]]
        u, w = b - a, c - a
        cos = np.einsum("ij,ij->i", u, w) / np.maximum(
            np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-18
        )
        np.add.at(angles, faces[:, k], np.arccos(np.clip(cos, -1.0, 1.0)))
    defect = 2 * math.pi - angles
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    defect[np.unique(uniq[count == 1])] = np.nan
    return defect


def reach(flat: np.ndarray, grip_points: np.ndarray) -> float:
    """How far from the centre of its grips the ply can lie on the mould: its flat pattern's farthest
    vertex from that centre (the fibres do not stretch, so no chord or geodesic on the mould is longer)."""
    return float(np.max(np.linalg.norm(flat - grip_points.mean(axis=0), axis=1)))


def region(
    tool_verts: np.ndarray,
    tool_faces: np.ndarray,
    drops: list[np.ndarray],
    pads: list[tuple[float, float]],
    reach_m: float,
) -> PressRegion | None:
    """The tool patch a ply laid at ``drops`` (4×4 contact frames, pad ``(length, width)`` each) can
    cover, without the faces under the pads; None if no face is within reach. ``tool_faces`` wound to
    the working side (``cell_scene.outward_faces``)."""
    centre = np.mean([d[:3, 3] for d in drops], axis=0)
    near = np.linalg.norm(tool_verts - centre, axis=1) <= reach_m + MARGIN_M
    keep = near[tool_faces].all(axis=1)
    cent = tool_verts[tool_faces].mean(axis=1)
    for d, (length, width) in zip(drops, pads, strict=True):
        local = (cent - d[:3, 3]) @ d[:3, :3]
        under = (np.abs(local[:, 0]) <= length / 2 + PAD_CLEAR_M) & (
            np.abs(local[:, 1]) <= width / 2 + PAD_CLEAR_M
        )
        keep &= ~under
    if not keep.any():
        return None
    defect = angle_defect(tool_verts, tool_faces)
    total = float(np.nansum(defect[near]))
    normals = vertex_normals(tool_verts, tool_faces)
    faces = tool_faces[keep]
    used, inverse = np.unique(faces, return_inverse=True)
    return PressRegion(
        tool_verts[used],
        normals[used],
        inverse.reshape(-1, 3)[:, ::-1],
        centre,
        reach_m,
        total,
    )


def needs_press(r: PressRegion) -> bool:
    """The region is doubly curved beyond what the fibres follow by stretching (see :data:`DEFECT_MIN`)."""
    return abs(r.defect_rad) >= DEFECT_MIN


def final_offset(stack_m: np.ndarray, thickness_m: float) -> np.ndarray:
    """Offset of the pressed press from the tool: the ply resting on a stack ``stack_m`` high (its
    mid-surface ``t/2`` above it) plus the cloth's contact distance from the press and a small gap."""
    return stack_m + 0.5 * thickness_m + contact.cloth_distance(thickness_m) + PRESS_OUTER_M + GAP_M


def profile(r: PressRegion, final: np.ndarray, u: float) -> np.ndarray:
    """The press's vertices a fraction ``u`` (0..1) through its sweep: down to ``final`` inside the
    front, rising at :data:`SLOPE` beyond it; at 0 its lowest point is :data:`START_M` above the centre."""
    rho0 = -START_M / SLOPE
    front = rho0 + u * (r.reach_m + MARGIN_M - rho0)
    dist = np.linalg.norm(r.vertices - r.centre, axis=1)
    off = final + np.maximum(0.0, SLOPE * (dist - front))
    return r.vertices + r.normals * off[:, None]


def stack_under(points: np.ndarray, below: list[tuple[np.ndarray, float, float]]) -> np.ndarray:
    """Upper bound of the stack height at ``points``: the thicknesses of the plies laid before whose
    reach covers the point (``below``: (centre of drops, reach, thickness) per ply)."""
    h = np.zeros(len(points))
    for centre, reach_m, t in below:
        h += t * (np.linalg.norm(points - centre, axis=1) <= reach_m)
    return h


@dataclass(frozen=True)
class PressTimes:
    """Frames of a press: parked until ``descend``, at the sweep's start at ``contact``, fully pressed at
    ``release``, held until ``hold``, lifted off (back to the start profile) at ``lift``, parked at ``park``."""

    descend: int
    contact: int
    release: int
    hold: int
    lift: int
    park: int


def build_press(
    name: str,
    r: PressRegion,
    final: np.ndarray,
    times: PressTimes,
    coll: bpy.types.Collection,
) -> bpy.types.Object:
    """The press object: shape keys for the sweep (cross-faded key to key), parked along +Z outside it."""
    me = bpy.data.meshes.new(name)
    start = profile(r, final, 0.0)
    me.from_pydata(start.tolist(), [], r.faces.tolist())
    me.update()
    ob = bpy.data.objects.new(name, me)
    coll.objects.link(ob)
    ob.data.materials.append(material("press", (0.75, 0.78, 0.82, 1)))
    ob.display_type = "WIRE"  # the ply under it stays visible
    ob.shape_key_add(name="Basis")
    keys = []
    for k in range(1, SWEEP_KEYS + 1):
        key = ob.shape_key_add(name=f"sweep_{k}", from_mix=False)
        key.data.foreach_set("co", profile(r, final, k / SWEEP_KEYS).ravel())
        keys.append(key)
    span = max(times.release - times.contact, 1)
    at = [times.contact + span * k / SWEEP_KEYS for k in range(SWEEP_KEYS + 1)]
    for k, key in enumerate(keys, start=1):
        # tent: 0 at the previous key's frame, 1 at its own, 0 at the next one (the last holds, then lifts)
        pts = [(at[k - 1], 0.0), (at[k], 1.0)]
        pts += [(at[k + 1], 0.0)] if k < SWEEP_KEYS else [(times.hold, 1.0), (times.lift, 0.0)]
        for f, v in pts:
            key.value = v
            key.keyframe_insert("value", frame=f)
    ob.modifiers.new("Collision", "COLLISION")
    c = ob.collision
    c.thickness_outer = PRESS_OUTER_M
    c.cloth_friction = PRESS_FRICTION
    c.use_culling = True
    c.use_normal = True
    for f, z in ((1, PARK_M), (times.descend, PARK_M), (times.contact, 0.0), (times.lift, 0.0)):
        ob.location.z = z
        ob.keyframe_insert("location", index=2, frame=f)
    ob.location.z = PARK_M
    ob.keyframe_insert("location", index=2, frame=max(times.park, times.lift + 1))
    set_interpolation(ob, "LINEAR")
    set_interpolation(me.shape_keys, "LINEAR")
    ob.hide_render = True
    ob.keyframe_insert("hide_render", frame=1)
    ob.hide_render = False
    ob.keyframe_insert("hide_render", frame=times.contact)
    ob.hide_render = True
    ob.keyframe_insert("hide_render", frame=times.lift + 1)
    return ob


def add_presses(
    layout,
    ply_rigs: list,
    gripper_sizes: dict[str, tuple[float, float]],
    coll: bpy.types.Collection,
) -> dict[str, str]:
    """A press for every ply whose drop region on the tool is doubly curved (:func:`needs_press`),
    linked into that ply's collider collection (``plies.assign_colliders`` made it); ply -> press name."""
    from ...core.model.kinds import ActionKind
    from ...core.motion.layout import contact_frame
    from .cell_scene import outward_faces

    tv, tf = outward_faces(layout.tool_vertices, layout.tool_faces)
    plan = layout.document
    reg: dict[str, tuple[PressRegion | None, float]] = {}
    for rig in ply_rigs:
        ply = layout.ply(rig.ply)
        pick, place = plan.action(ActionKind.PICK, rig.ply), plan.action(ActionKind.PLACE, rig.ply)
        grips = np.array([contact_frame(g)[:3, 3] for g in pick.grips])
        drops = [contact_frame(d) for d in place.drops]
        pads = [gripper_sizes.get(d.gripper, (0.6, 0.15)) for d in place.drops]
        if not len(grips) or not drops:
            reg[rig.ply] = (None, ply.thickness_m)
            continue
        reg[rig.ply] = (region(tv, tf, drops, pads, reach(ply.flat, grips)), ply.thickness_m)
    out: dict[str, str] = {}
    for rig in ply_rigs:
        r, t = reg[rig.ply]
        if r is None or not needs_press(r):
            continue
        below = [
            (o.centre, o.reach_m, ot)
            for other in ply_rigs
            if other is not rig and other.release_frame <= rig.contact_frame
            for o, ot in [reg[other.ply]]
            if o is not None
        ]
        final = final_offset(stack_under(r.vertices, below), t)
        release = max(rig.release_frame, rig.contact_frame + 1)
        hold = max(rig.freeze_frame, release + 1) if plies.is_tacky(layout.ply(rig.ply)) else release + 1
        times = PressTimes(rig.carry_frames[1], rig.contact_frame, release, hold, hold + 2, hold + 3)
        ob = build_press(f"press_{rig.ply}", r, final, times, coll)
        bpy.data.collections[f"colliders_{rig.ply}"].objects.link(ob)
        # more collision passes once it is pressed (squeezed between two colliders), and only then: the
        # carry before it is simulated exactly as without the press
        ply_ob = bpy.data.objects[rig.object]
        cs = ply_ob.modifiers["cloth"].collision_settings
        path = 'modifiers["cloth"].collision_settings.collision_quality'
        base = contact.COLLISION_ITERATIONS  # the carry's (the landing's passes are keyed from the hover)
        pressed = max(contact.LANDING_COLLISION_ITERATIONS, COLLISION_QUALITY)
        for f, q in ((1, base), (rig.contact_frame, pressed)):
            cs.collision_quality = q
            ply_ob.keyframe_insert(path, frame=f)
        set_interpolation(ply_ob, "CONSTANT", 'modifiers["cloth"].collision_settings')
        out[rig.ply] = ob.name
    return out


__all__ = [
    "add_presses",
    "DEFECT_MIN",
    "PressRegion",
    "PressTimes",
    "angle_defect",
    "build_press",
    "final_offset",
    "needs_press",
    "profile",
    "reach",
    "region",
    "stack_under",
]
