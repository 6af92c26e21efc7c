"""Contact of a landing ply (bpy): where it rests on the mould, how it wraps, when it may slide.

Reference: the analytic cylinder. A strip let go just above the crown of a cylinder mould of radius R
settles onto it; an inextensible strip wrapped from its middle puts the point at arc length s from its
centre at angle s / R' on the cylinder of radius R' = R + t/2 (its mid-surface half its thickness t
above the mould). Before the contact surfaces were sunk (``plyteam_addon/sim/contact.py``), the cloth's
solver margin put every ply 5 mm above the mould and a stack 4 mm per ply above the one below.
"""

from __future__ import annotations

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import calibration  # noqa: E402
from plyteam.plyteam_addon.sim import contact  # noqa: E402
from plyteam.plyteam_addon.sim.cell_scene import clear_scene  # noqa: E402

pytestmark = pytest.mark.bpy


def test_a_strip_laid_on_a_cylinder_rests_at_half_its_thickness_and_wraps_like_the_analytic_one():
    radius, t = 0.4, 0.25e-3
    flat, co = calibration.laid_on_cylinder(radius, length=0.6, c_mm=55.0, thickness=t)
    rest = np.hypot(co[:, 1], co[:, 2]) - radius
    # mid-surface at t/2 = 0.125 mm: within 0.5 mm on average (the faceted mould's sagitta is 0.01 mm,
    # the rest is the solver's contact jitter); the old 5 mm margin fails this by a factor 10
    assert abs(rest.mean() - t / 2) < 0.5e-3 and rest.min() > -1e-3
    r = radius + t / 2
    s = flat[:, 1]  # arc length from the strip's middle (it lies centred across the crown)
    want = np.column_stack([flat[:, 0], r * np.sin(s / r), r * np.cos(s / r)])
    err = np.linalg.norm(co - want, axis=1)
    # ±43° of wrap: within 2 mm RMS (fibre strain ≤ 0.35 % over 0.3 m ≈ 1 mm); the ends of a strip of
    # bending length 55 mm lift off the last few centimetres a few mm (measured 3.5 mm): max 6 mm
    assert np.sqrt(np.mean(err**2)) < 2e-3 and err.max() < 6e-3


def test_colliders_are_slippery_only_while_a_ply_lands():
    assert contact.merge([(30, 40), (10, 20), (18, 25), (40, 50)]) == [(10, 25), (30, 50)]
    scene = clear_scene()
    me = bpy.data.meshes.new("m")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    ob = bpy.data.objects.new("m", me)
    scene.collection.objects.link(ob)
    contact.add_contact_surface(ob, contact.TOOL_OUTER_M, 0.0)
    contact.schedule_touch([ob], [(10, 20), (15, 30)])
    seen = {}
    for f in (1, 9, 10, 19, 25, 29, 30, 40):
        scene.frame_set(f)
        seen[f] = ob.collision.cloth_friction
    assert seen == {
        1: contact.TACK_FRICTION,
        9: contact.TACK_FRICTION,
        10: contact.TOUCH_FRICTION,
        19: contact.TOUCH_FRICTION,
        25: contact.TOUCH_FRICTION,
        29: contact.TOUCH_FRICTION,
        30: contact.TACK_FRICTION,
        40: contact.TACK_FRICTION,
    }
    assert contact.TOUCH_FRICTION < contact.TACK_FRICTION


def _depth_inside_mm(co: np.ndarray, radius: float) -> np.ndarray:
    """Analytic: how far each point (m) lies inside the cylinder of ``radius`` about the X axis (mm)."""
    return np.maximum(0.0, radius - np.hypot(co[:, 1], co[:, 2])) * 1000


def test_a_wrap_held_over_a_laid_ply_is_pulled_taut_over_it_not_through_it():
    """A ply wrapped ±60° round an R 0.5 m mould over a ply laid on its crown, held by a pad at each end
    at the planned stack height (the wrap of the sample's P06 over P01, scaled down). The laid ply rests
    a little higher and less even than its nominal thickness (the cloth's contact, as in the lay-up), so
    the wrap is pulled taut over it. With 3 contact passes per step from the landing on (before
    ``contact.LANDING_COLLISION_ITERATIONS``) its free long edges went through the laid ply into the
    mould, 2.0 mm deep (28 vertices more than 0.5 mm), measured against the analytic cylinder; laid
    without the ply under it the same wrap stays out (0.1 mm)."""
    w = calibration.wrapped_over_stack(lower_arc=0.7)
    depth = _depth_inside_mm(w.upper, w.radius)
    # the mould's 256 facets lie within 0.01 mm of the cylinder; the cloth rests t/2 above it
    assert depth.max() < 1.0 and np.sum(depth > 0.5) == 0
    assert _depth_inside_mm(w.lower, w.radius).max() < 0.5  # the laid ply itself stays on the mould
    # it lies on the laid ply where that is under it (not pressed into it): mid-surface above the laid
    # ply's wherever the wrap crosses the crown, on average by at least half the two thicknesses
    r_up = np.hypot(w.upper[:, 1], w.upper[:, 2])
    r_lo = np.hypot(w.lower[:, 1], w.lower[:, 2])
    on = np.abs(np.arctan2(w.upper[:, 1], w.upper[:, 2])) < 0.25  # within the laid ply's ±0.35 rad
    assert np.median(r_up[on]) - np.median(r_lo) > 0.5 * (0.37e-3 + 0.26e-3) - 0.1e-3
    # and the pads' pull does not lift it off the mould elsewhere: it lies on it within 3 mm
    assert np.median(r_up[~w.upper_pinned] - w.radius) < 3e-3
