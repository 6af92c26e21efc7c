"""Contact of a ply with what it lands on: at which height it rests, and how it slides (bpy).

Blender's cloth keeps a *contact distance* from every collider (its ``distance_min`` plus the
collider's ``thickness_outer``, millimetres, so that a vertex moving several millimetres per solver
step does not pass through); a ply resting on the tool therefore lies that far above it, and every ply
of a stack a few millimetres above the one below, instead of its physical thickness (0.25 mm). Here
each collider's contact surface is sunk below its visible surface by the difference (a Displace along
the normals before its Collision modifier, undone after it, so what is rendered and measured is the
surface itself): a ply then rests at its physical mid-surface, half its thickness above what is under it.

A rigid mould pushes back along its own normal. Blender's default contact impulse acts along the line
between the closest points of a cloth triangle and a collider triangle, which flips as a triangle
crosses the contact surface: the first free row of cloth beside a pinned footprint (a triangle with
pinned corners the collision cannot move) was measured going through the sunk surface within one
frame, 8-14 mm behind the mould, and was then held there (docs/simulation.md, *Landing*). So the
impulses act along the collider's normals (``use_normal``) wherever those face the side the plies land
on, and the cloth resolves its contacts in ``COLLISION_ITERATIONS`` passes per solver step; from the
hover over its drop on, in ``LANDING_COLLISION_ITERATIONS`` (:func:`schedule_passes`): a wrap whose pads
hold it over plies laid before it is pulled taut over them (they lie a little higher than their
nominal thickness, its pads on the plan's drops), and Blender's contact, an impulse per pass against
the penetration of its contact zone, let the taut ply's free edges be pressed through the plies below
into the mould (the sample's P06, P21; docs/simulation.md, *Landing*).

Touch, then tack: prepreg sticks where it is *pressed* (tack needs contact pressure and dwell time),
not where a hanging corner brushes the mould while the snakes come down; and a laid ply does not creep
afterwards (static friction, tack). Blender's cloth friction is one coefficient per collider, applied
to every contact impulse, so a mould as sticky as a laid ply is holds a hanging flap where it first
touched and the descending ply folds over it (the sample's P14: 70 mm RMS off with friction 20,
0.8 mm with 1), while a mould as slippery as a touching ply needs lets a released dry ply creep (P13:
15 mm in 4 s with friction 1; the measurements are in docs/simulation.md, *Landing*). So the friction of what plies land on (the tool, laid
plies) follows the landings (:func:`schedule_touch`): ``TOUCH_FRICTION`` while a ply is landing — from
its hover over the drop until its vacuum lets go, the footprints pressed on, the free cloth coming
down and sliding into place under its weight — and ``TACK_FRICTION`` otherwise, so what has landed
stays. Nothing here knows a ply's target: the windows are the robot's motion (the plan's times).
"""

from __future__ import annotations

import bpy

from .keys import set_interpolation

CLOTH_DISTANCE_M = 0.003  # cloth contact distance (distance_min) before the ply's own half thickness
TOOL_OUTER_M = 0.002  # thickness_outer of the tool and the table
PLY_OUTER_M = 0.001  # thickness_outer of a laid ply (a collider for the plies above it)
# Blender's cloth friction ≈ a Coulomb coefficient × 100 on each contact impulse
TOUCH_FRICTION = 1.0  # a landing ply brushing the mould or the stack (light contact, no tack yet)
TACK_FRICTION = 20.0  # what has landed stays (the value every collider had before: μ ≈ 0.2)
# contact passes per cloth solver step: 2 let the row beside a pinned footprint through the mould on 4 of
# the sample's plies laid alone (8-14 mm deep); 3 with normal impulses leaves it <= 0.2 mm
COLLISION_ITERATIONS = 3
# ... and from the hover over the drop on, while the ply lands and lies held on the mould or the stack: a
# wrap held by its pads over laid plies is pulled taut over them and its free edges were pressed 3-7 mm
# through the plies below into the mould with 3 passes (each pass adds one contact impulse per step; the
# analytic stack of tests/test_sim_contact.py: 2.0 / 1.4 / 0.8 / 0.3 / 0.2 mm deep with 3 / 4 / 5 / 6 / 8)
LANDING_COLLISION_ITERATIONS = 6


def cloth_distance(thickness_m: float) -> float:
    """The cloth's contact distance: the solver's margin plus the ply's own half thickness."""
    return CLOTH_DISTANCE_M + 0.5 * thickness_m


def inset(outer_m: float, thickness_m: float) -> float:
    """How far a collider's contact surface lies below its visible one.

    A ply rests ``cloth_distance(t_ply) + outer − inset`` above the visible surface; with this inset
    that is ``t_collider / 2 + t_ply / 2``: mid-surface on mid-surface (the tool: ``t_collider = 0``).
    """
    return max(0.0, CLOTH_DISTANCE_M + outer_m - 0.5 * thickness_m)


def _displace(ob: bpy.types.Object, name: str, strength: float) -> None:
    d = ob.modifiers.new(name, "DISPLACE")
    d.direction = "NORMAL"
    d.mid_level = 0.0
    d.strength = strength


def add_contact_surface(
    ob: bpy.types.Object,
    outer_m: float,
    thickness_m: float,
    friction: float = TACK_FRICTION,
    outward: float = 1.0,
) -> None:
    """Collision at the end of ``ob``'s modifier stack, on a surface sunk by :func:`inset`.

    ``outward`` = +1 when the mesh's normals point away from the side the plies land on, −1 if not.
    """
    depth = inset(outer_m, thickness_m) * outward
    if depth:
        _displace(ob, "contact_sink", -depth)
    ob.modifiers.new("Collision", "COLLISION")
    if depth:
        _displace(ob, "contact_lift", depth)
    ob.collision.thickness_outer = outer_m
    ob.collision.cloth_friction = friction
    # impulses along the collider's normals where they face the landing side (a rigid surface pushes
    # back along its normal); a mesh wound the other way keeps Blender's closest-point direction
    ob.collision.use_normal = outward > 0


def schedule_passes(ob: bpy.types.Object, landing_frame: int) -> None:
    """``ob``'s cloth resolves contacts in ``COLLISION_ITERATIONS`` passes per step until ``landing_frame``
    (over its drop) and ``LANDING_COLLISION_ITERATIONS`` from then on: the carry is simulated as before,
    the contact a held ply lies on is stiff enough to carry the pull of its pads (docs/simulation.md)."""
    cs = ob.modifiers["cloth"].collision_settings
    path = 'modifiers["cloth"].collision_settings.collision_quality'
    for f, q in ((1, COLLISION_ITERATIONS), (max(2, landing_frame), LANDING_COLLISION_ITERATIONS)):
        cs.collision_quality = q
        ob.keyframe_insert(path, frame=f)
    set_interpolation(ob, "CONSTANT", 'modifiers["cloth"].collision_settings')


def merge(windows: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Overlapping or touching frame windows joined (sorted)."""
    out: list[tuple[int, int]] = []
    for a, b in sorted(windows):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def schedule_touch(objects: list[bpy.types.Object], windows: list[tuple[int, int]]) -> None:
    """``TOUCH_FRICTION`` on these colliders inside the landing windows (frames), ``TACK_FRICTION`` outside."""
    spans = merge(windows)
    for ob in objects:
        c = ob.collision
        keys = [(1, TACK_FRICTION)] + [k for a, b in spans for k in ((a, TOUCH_FRICTION), (b, TACK_FRICTION))]
        for f, v in keys:
            c.cloth_friction = v
            c.keyframe_insert("cloth_friction", frame=f)
        set_interpolation(ob, "CONSTANT", "collision")


__all__ = [
    "CLOTH_DISTANCE_M",
    "COLLISION_ITERATIONS",
    "LANDING_COLLISION_ITERATIONS",
    "PLY_OUTER_M",
    "TOOL_OUTER_M",
    "TACK_FRICTION",
    "TOUCH_FRICTION",
    "add_contact_surface",
    "cloth_distance",
    "inset",
    "merge",
    "schedule_passes",
    "schedule_touch",
]
