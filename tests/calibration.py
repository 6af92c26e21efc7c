"""Small Blender experiments that measure the cloth against mechanics (tests and the benchmark).

Each builds a fresh scene with one strip meshed like a ply (``core.geometry.meshing.triangulate_polygon``),
with its cloth set up by :mod:`cloth` exactly as the lay-up simulation does, steps it to rest and measures:
free fall (drop after ``t`` s), cantilever tip drop, and the mid-span sag of a strip held flat by two
pads closer than its length; and a strip laid on a cylinder mould (contact height and wrap, against
the analytic cylinder). The references are in ``core.drape.mechanics``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import bpy
import numpy as np
from mathutils import Matrix
from plyteam.core.geometry.meshing import triangulate_polygon
from plyteam.core.motion import cloth
from plyteam.plyteam_addon.sim import contact
from plyteam.plyteam_addon.sim.cell_scene import clear_scene, outward_faces
from plyteam.plyteam_addon.sim.keys import set_interpolation
from shapely.geometry import box as rect

PIN = "pin"
SETTLE_DRAG = 10.0  # 1/s: static experiments settle in a few seconds (statics do not depend on drag)


def strip(length: float, width: float, resolution: float, x0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A flat strip (m) from ``x0`` to ``x0 + length`` along X, meshed at ``resolution`` m."""
    poly = rect(x0 * 1000, -width * 500, (x0 + length) * 1000, width * 500)
    uv, faces = triangulate_polygon(poly, max(16, int(poly.area / (resolution * 1000) ** 2)))
    return np.column_stack([uv * 1e-3, np.zeros(len(uv))]), faces


def _object(verts: np.ndarray, faces: np.ndarray, pinned: np.ndarray):
    scene = clear_scene()
    me = bpy.data.meshes.new("strip")
    me.from_pydata(verts.tolist(), [], faces.tolist())
    ob = bpy.data.objects.new("strip", me)
    scene.collection.objects.link(ob)
    vg = ob.vertex_groups.new(name=PIN)
    vg.add(np.flatnonzero(pinned).tolist(), 1.0, "REPLACE")
    return scene, ob


def _run(scene, ob, params: cloth.ClothParams, frames: int, pin: bool = True) -> np.ndarray:
    mod = ob.modifiers.new("cloth", "CLOTH")
    cloth.apply(mod.settings, params)
    if pin:
        mod.settings.vertex_group_mass = PIN
        mod.settings.pin_stiffness = 1.0
    mod.collision_settings.use_collision = False
    return _step(scene, ob, mod, frames)


def _step(scene, ob, mod, frames: int) -> np.ndarray:
    """Step the cloth ``frames`` frames from its rest state; the evaluated vertices (m) at the end."""
    mod.point_cache.frame_start, mod.point_cache.frame_end = 1, frames + 1
    scene.frame_start, scene.frame_end = 1, frames + 1
    for f in range(1, frames + 2):
        scene.frame_set(f)
    me = ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def free_fall(
    t_s: float, frames: int = 12, gsm: float = 300.0, slack: bool = False, step_s: float = cloth.STEP_S
) -> float:
    """Drop (m) of an unpinned 0.2 m square after ``t_s`` process seconds stepped in ``frames`` frames.

    In vacuum. ``slack``: without bending and with soft springs, which isolates the time mapping from
    the lag Blender's implicit solver shows on a stiff ply at 20 ms steps (its conjugate-gradient solve
    converges last in the rigid-body mode, the one with the smallest eigenvalue; measured in the
    benchmark). ``step_s``: the solver step (a stiff ply falls right at <= 1 ms).
    """
    v, f = strip(0.2, 0.2, 0.02)
    v[:, 2] += 100.0
    scene, ob = _object(v, f, np.zeros(len(v), bool))
    p = cloth.cloth_params(v, f, gsm, 50.0, 0.1, t_s / frames, step_s=step_s, air_drag=0.0)
    if slack:
        p = replace(
            p, bending=0.0, stretch=p.stretch * 1e-3, compression=p.compression * 1e-3, shear=0.0, damping=0.0
        )
    co = _run(scene, ob, p, frames, pin=False)
    return float(100.0 - co[:, 2].mean())


def cantilever_drop(
    length: float,
    c_mm: float,
    resolution: float = 0.02,
    gsm: float = 300.0,
    width: float = 0.05,
    settle_s: float = 6.0,
    frames: int = 30,
    step_s: float = cloth.STEP_S,
) -> float:
    """Tip drop (m) of a strip clamped flat over 40 mm and free over ``length`` beyond the clamp."""
    clamp = 0.04
    v, f = strip(length + clamp, width, resolution, -clamp)
    scene, ob = _object(v, f, v[:, 0] <= 1e-6)
    p = cloth.cloth_params(v, f, gsm, c_mm, 0.2, settle_s / frames, step_s=step_s, air_drag=SETTLE_DRAG)
    co = _run(scene, ob, p, frames)
    tip = v[:, 0] >= v[:, 0].max() - 1e-6
    return float(-co[tip, 2].mean())


@dataclass(frozen=True)
class HeldSpan:
    """A strip held by two pads after settling: mid-span sag (m) and its largest edge strain."""

    sag_m: float
    max_strain: float


def held_span(
    length: float,
    chord: float,
    c_mm: float,
    resolution: float = 0.02,
    gsm: float = 300.0,
    width: float = 0.05,
    settle_s: float = 8.0,
    frames: int = 40,
    step_s: float = cloth.STEP_S,
) -> HeldSpan:
    """A strip of free length ``length`` whose two 40 mm pads close in to ``chord``, settled.

    The strip lies flat, pinned under both pads; the pads then move towards each other (a shape key on
    the pinned vertices, as the lay-up's grippers move their footprints) over the first third of the
    run, the span buckles down under its weight and settles. At ``chord == length`` the pads stay at
    the flat distance: an inextensible strip cannot sag, so the sag measures the cloth's stretch.
    """
    pad = 0.04
    v, f = strip(length + 2 * pad, width, resolution, -pad)
    s = v[:, 0]
    span = (s > 1e-6) & (s < length - 1e-6)
    held = v.copy()
    held[:, 0] = np.where(s >= length - 1e-6, s - length + chord, np.where(span, s * chord / length, s))
    # the span buckles as the solver lets it: down under gravity here, but a stiff strip squeezed only a
    # little from flat may arch up instead (the other equilibrium; seen at c = 90 mm, 270 of 300 mm)
    scene, ob = _object(v, f, ~span)
    ob.shape_key_add(name="Basis")
    key = ob.shape_key_add(name="held", from_mix=False)
    key.data.foreach_set("co", held.ravel())
    for fr, val in ((1, 0.0), (1 + frames // 3, 1.0)):
        key.value = val
        key.keyframe_insert("value", frame=fr)
    p = cloth.cloth_params(v, f, gsm, c_mm, 0.2, settle_s / frames, step_s=step_s, air_drag=SETTLE_DRAG)
    co = _run(scene, ob, p, frames)
    return HeldSpan(float(-co[span, 2].min()), max_edge_strain(v, f, co))


def held_loop_sag(length: float, chord: float, c_mm: float, **kw) -> float:
    """Mid-span sag (m) of a strip of free length ``length`` whose two pads close in to ``chord``."""
    return held_span(length, chord, c_mm, **kw).sag_m


def max_edge_strain(rest: np.ndarray, faces: np.ndarray, co: np.ndarray) -> float:
    """Largest relative elongation of a mesh edge from ``rest`` to ``co``."""
    e = np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    r = np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
    return float(np.max(np.linalg.norm(co[e[:, 0]] - co[e[:, 1]], axis=1) / r - 1.0))


def cylinder(radius: float, half_angle: float, x: tuple[float, float], segments: int):
    """A mould: the upper part of a cylinder of ``radius`` (axis X at z = 0), faces outward (bpy object)."""
    phi = np.linspace(-half_angle, half_angle, segments + 1)
    ring = np.column_stack([radius * np.sin(phi), radius * np.cos(phi)])
    verts = np.vstack([np.column_stack([np.full(len(ring), xi), ring]) for xi in x])
    n = len(ring)
    faces = [f for i in range(segments) for f in ((i, i + 1, n + i + 1), (i, n + i + 1, n + i))]
    me = bpy.data.meshes.new("mould")
    v_out, f_out = outward_faces(verts, np.array(faces))
    me.from_pydata(v_out.tolist(), [], f_out.tolist())
    ob = bpy.data.objects.new("mould", me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def laid_on_cylinder(
    radius: float = 0.4,
    length: float = 0.6,
    width: float = 0.1,
    c_mm: float = 55.0,
    thickness: float = 0.25e-3,
    gsm: float = 300.0,
    settle_s: float = 4.0,
    frames: int = 40,
) -> tuple[np.ndarray, np.ndarray]:
    """A strip let go just above the crown of a cylinder mould, across it, settles onto it.

    The mould is a collider as the lay-up's tool is (``contact.add_contact_surface``, tack friction);
    the strip's cloth is set up as a ply's. Returns (flat vertices, settled vertices), m: the flat
    strip runs along Y centred on the crown (z = radius + 5 mm), its width along the axis (X).
    """
    v, f = strip(length, width, 0.02, -length / 2)
    v = np.column_stack([-v[:, 1], v[:, 0], np.full(len(v), radius + 0.005)])  # a turn about Z
    scene, ob = _object(v, f, np.zeros(len(v), bool))
    mould = cylinder(radius, min(np.pi / 2, length / radius), (-width, width), 256)
    contact.add_contact_surface(mould, contact.TOOL_OUTER_M, 0.0)
    p = cloth.cloth_params(v, f, gsm, c_mm, 0.5, settle_s / frames, step_s=cloth.STEP_S, air_drag=SETTLE_DRAG)
    mod = ob.modifiers.new("cloth", "CLOTH")
    cloth.apply(mod.settings, p)
    cs = mod.collision_settings
    cs.use_collision, cs.distance_min = True, contact.cloth_distance(thickness)
    cs.collision_quality = contact.LANDING_COLLISION_ITERATIONS  # a landing (contact.py)
    return v, _step(scene, ob, mod, frames)


def sphere_cap(radius: float, half_angle: float, segments: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A spherical cap mould of ``radius`` (centre at the origin, crown on +Z), wound outward (m).

    A grid in the two angles about X and Y (so it meshes like a scanned tool, not like a UV sphere with
    a pole at the crown)."""
    a = np.linspace(-half_angle, half_angle, segments + 1)
    ax, ay = np.meshgrid(a, a, indexing="ij")
    d = np.column_stack([np.tan(ax).ravel(), np.tan(ay).ravel(), np.ones(ax.size)])
    verts = radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    n = segments + 1
    faces = [
        f
        for i in range(segments)
        for j in range(segments)
        for f in (
            (i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1),
            (i * n + j, (i + 1) * n + j + 1, i * n + j + 1),
        )
    ]
    return outward_faces(verts, np.array(faces))


def laid_on_sphere(
    radius: float = 1.0,
    size: float = 0.5,
    c_mm: float = 90.0,
    shear: float = 0.2,
    thickness: float = 0.26e-3,
    gsm: float = 268.0,
    pad: float = 0.1,
    pressed: bool = False,
    tacky: bool = True,
    settle_s: float = 6.0,
    frames: int = 48,
) -> tuple[np.ndarray, np.ndarray]:
    """A square ply held at its centre by a pad on the crown of a spherical mould, let go onto it.

    The pad's footprint (``pad`` square) is pinned on the crown, the rest starts flat, tangent to the
    crown, and comes down under its weight (touch friction while the pad holds over the first half, as a landing
    ply; tack after it). With
    ``pressed`` the forming press of :mod:`press` (the mould's patch within the ply's reach of the pad)
    sweeps from the pad outward over the first half and holds it (``tacky``, as for prepreg) or lifts off
    a frame later. Returns (flat
    vertices, settled vertices), m.
    """
    from plyteam.plyteam_addon.sim import press

    v, f = strip(size, size, 0.02, -size / 2)
    top = radius + 0.5 * thickness
    v = np.column_stack([v[:, 0], v[:, 1], np.full(len(v), top)])
    held = (np.abs(v[:, 0]) <= pad / 2) & (np.abs(v[:, 1]) <= pad / 2)
    scene, ob = _object(v, f, held)
    tv, tf = sphere_cap(radius, min(1.2, size / radius + 0.2))
    me = bpy.data.meshes.new("mould")
    me.from_pydata(tv.tolist(), [], tf.tolist())
    mould = bpy.data.objects.new("mould", me)
    scene.collection.objects.link(mould)
    contact.add_contact_surface(mould, contact.TOOL_OUTER_M, 0.0)
    sweep_end = frames // 2
    contact.schedule_touch([mould], [(1, sweep_end)])  # touch while the pad holds, then tack
    colliders = bpy.data.collections.new("colliders")
    colliders.objects.link(mould)
    if pressed:
        drop = np.eye(4)
        drop[2, 3] = radius
        r = press.region(tv, tf, [drop], [(pad, pad)], press.reach(v, v[held]))
        final = press.final_offset(np.zeros(len(r.vertices)), thickness)
        hold = frames + 1 if tacky else sweep_end + 1  # tack holds a pressed prepreg (see press.py)
        times = press.PressTimes(1, 2, sweep_end, hold, hold + 2, hold + 3)
        colliders.objects.link(press.build_press("press", r, final, times, scene.collection))
    p = cloth.cloth_params(
        v, f, gsm, c_mm, shear, settle_s / frames, step_s=cloth.STEP_S, air_drag=SETTLE_DRAG
    )
    mod = ob.modifiers.new("cloth", "CLOTH")
    cloth.apply(mod.settings, p)
    mod.settings.vertex_group_mass = PIN
    mod.settings.pin_stiffness = 1.0
    cs = mod.collision_settings
    cs.use_collision, cs.distance_min = True, contact.cloth_distance(thickness)
    cs.collision_quality = contact.LANDING_COLLISION_ITERATIONS  # a landing (contact.py)
    cs.collection = colliders
    return v, _step(scene, ob, mod, frames)


@dataclass(frozen=True)
class WrapOnStack:
    """A ply wrapped over a laid ply on a cylinder mould and held by its two end pads, settled (m)."""

    radius: float
    lower: np.ndarray  # the laid ply (frozen cloth), settled
    upper: np.ndarray  # the wrapped ply, settled
    upper_pinned: np.ndarray  # (N,) bool: its footprints


def _cylinder_pose(alpha: float, r: float, s: float) -> np.ndarray:
    """Pose (4×4) of the pad whose centre is at arc length ``s`` from the middle of a flat ply tangent to
    the crown at radius ``r``, once the ply lies on the circle up to angle ``alpha`` and runs straight
    along the tangent from there (the involute the lay-up's wrap follows; ``alpha`` signed)."""
    c, si = np.cos(alpha), np.sin(alpha)
    rot = np.array([[1.0, 0, 0], [0, c, si], [0, -si, c]])  # about X, +Z towards +Y by alpha
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = rot @ np.array([0.0, s - r * alpha, r])
    return m


def wrapped_over_stack(
    radius: float = 0.5,
    wrap: float = 1.05,
    width: float = 0.2,
    pad: float = 0.1,
    lower_arc: float = 0.44,
    lower_width: float = 0.4,
    c_mm: float = 55.0,
    gsm: float = 370.0,
    thickness: float = 0.37e-3,
    lower_thickness: float = 0.26e-3,
    pad_height: float | None = None,
    frames: tuple[int, int, int, int] = (30, 8, 16, 16),
    frame_s: float = 0.1,
    with_lower: bool = True,
) -> WrapOnStack:
    """A small lay-up on an analytic cylinder: one ply laid on the crown, a second wrapped over it.

    The first ply (``lower_arc`` round the crown, ``lower_width`` along the axis) is let go just above
    the crown and settles, then is frozen and becomes a collider, as a laid ply is in the lay-up
    (``contact.add_contact_surface``). The second (``wrap`` long round the mould, ``width`` along the
    axis) starts flat over the crown, held by a pad over its last ``pad`` at each end; the pads come
    down to the stack's planned height (``pad_height`` above the mould: the lower ply's thickness + half
    this ply's, as the plan's drops lie on the real stack) and then follow the involute down the flanks
    until the ply lies round the mould, and hold it there (prepreg: tack). Frames: settle of the first,
    descent, wrap, settle; ``frame_s`` process seconds each (the lay-up's 20 ms solver steps).
    ``with_lower=False``: the same wrap with nothing under it (the laid ply is no collider), a reference.
    """
    settle, descend, wrap_f, hold = frames
    scene = clear_scene()
    mould = cylinder(radius, min(np.pi / 2, 0.5 * wrap / radius + 0.3), (-lower_width, lower_width), 256)
    contact.add_contact_surface(mould, contact.TOOL_OUTER_M, 0.0)
    end = settle + descend + wrap_f + hold + 1

    # the laid ply: let go just above the crown, settled, frozen (its cache ends), then a collider
    v, f = strip(lower_arc, lower_width, 0.02, -lower_arc / 2)
    lo = np.column_stack([-v[:, 1], v[:, 0], np.full(len(v), radius + 0.005)])
    me = bpy.data.meshes.new("lower")
    me.from_pydata(lo.tolist(), [], f.tolist())
    lower = bpy.data.objects.new("lower", me)
    scene.collection.objects.link(lower)
    p = cloth.cloth_params(lo, f, 268.0, c_mm, 0.5, frame_s, step_s=cloth.STEP_S, air_drag=SETTLE_DRAG)
    mod = lower.modifiers.new("cloth", "CLOTH")
    cloth.apply(mod.settings, p)
    cs = mod.collision_settings
    cs.use_collision, cs.distance_min = True, contact.cloth_distance(lower_thickness)
    cs.collision_quality = contact.LANDING_COLLISION_ITERATIONS  # a landing (contact.py)
    below = bpy.data.collections.new("below_lower")
    below.objects.link(mould)
    cs.collection = below
    mod.point_cache.frame_start, mod.point_cache.frame_end = 1, settle
    contact.add_contact_surface(lower, contact.PLY_OUTER_M, lower_thickness)

    # the wrapped ply: flat over the crown, its end footprints hooked to the pads' poses
    v, f = strip(wrap, width, 0.02, -wrap / 2)
    s = v[:, 0]
    up = np.column_stack([-v[:, 1], s, np.full(len(v), radius + 0.02)])
    held = np.abs(s) >= 0.5 * wrap - pad
    me = bpy.data.meshes.new("upper")
    me.from_pydata(up.tolist(), [], f.tolist())
    upper = bpy.data.objects.new("upper", me)
    scene.collection.objects.link(upper)
    vg = upper.vertex_groups.new(name=PIN)
    vg.add(np.flatnonzero(held).tolist(), 1.0, "REPLACE")
    r_pad = radius + (pad_height if pad_height is not None else lower_thickness + 0.5 * thickness)
    s_pad = 0.5 * wrap - 0.5 * pad
    a_end = s_pad / r_pad
    start = settle + 1
    for side in (1.0, -1.0):
        name = f"pad_{'p' if side > 0 else 'n'}"
        empty = bpy.data.objects.new(name, None)
        scene.collection.objects.link(empty)
        g = upper.vertex_groups.new(name=name)
        g.add(np.flatnonzero(held & (np.sign(s) == side)).tolist(), 1.0, "REPLACE")
        base = np.eye(4)
        base[:3, 3] = (0.0, side * s_pad, radius + 0.02)
        keys = [(1, base), (start, base)]
        low = base.copy()
        low[2, 3] = r_pad
        keys.append((start + descend, low))
        for k in range(1, 13):
            a = a_end * k / 12
            pose = _cylinder_pose(side * a, r_pad, side * s_pad)
            keys.append((start + descend + round(wrap_f * k / 12), pose))
        for fr, m in keys:
            empty.matrix_world = Matrix(m.tolist())
            empty.keyframe_insert("location", frame=fr)
            empty.keyframe_insert("rotation_euler", frame=fr)
        set_interpolation(empty, "LINEAR")
        empty.matrix_world = Matrix(base.tolist())
        hook = upper.modifiers.new(f"hook_{name}", "HOOK")
        hook.object = empty
        hook.vertex_group = name
        hook.matrix_inverse = Matrix(np.linalg.inv(base).tolist())
        hook.falloff_type = "NONE"
    p = cloth.cloth_params(up, f, gsm, c_mm, 0.05, frame_s, step_s=cloth.STEP_S, air_drag=SETTLE_DRAG)
    mod = upper.modifiers.new("cloth", "CLOTH")
    cloth.apply(mod.settings, p)
    mod.settings.vertex_group_mass = PIN
    mod.settings.pin_stiffness = 1.0
    cs = mod.collision_settings
    cs.use_collision, cs.distance_min = True, contact.cloth_distance(thickness)
    cs.collision_quality = contact.LANDING_COLLISION_ITERATIONS  # a landing (contact.py)
    colliders = bpy.data.collections.new("below_upper")
    colliders.objects.link(mould)
    if with_lower:
        colliders.objects.link(lower)
    cs.collection = colliders
    mod.point_cache.frame_start, mod.point_cache.frame_end = settle, end
    # touch while the pads bring it down and round, tack once they hold it
    contact.schedule_touch([mould, lower], [(start, start + descend + wrap_f)])

    scene.frame_start, scene.frame_end = 1, end
    for fr in range(1, end + 1):
        scene.frame_set(fr)
    dg = bpy.context.evaluated_depsgraph_get()

    def coords(ob):
        m = ob.evaluated_get(dg).data
        co = np.empty(len(m.vertices) * 3)
        m.vertices.foreach_get("co", co)
        return co.reshape(-1, 3)

    return WrapOnStack(radius, coords(lower), coords(upper), held)
