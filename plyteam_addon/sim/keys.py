"""Keyframe interpolation per channel (Blender 5.0: F-curves live in the action's channelbag per slot).

``keyframe_insert`` ignores the user preference for new keys when called from Python, so switches
(vacuum on, release) and the linear carriage are set explicitly after inserting.
"""

from __future__ import annotations

import bpy
from bpy_extras import anim_utils


def fcurves(owner: bpy.types.ID) -> list:
    ad = owner.animation_data
    if ad is None or ad.action is None:
        return []
    bag = anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
    return list(bag.fcurves) if bag is not None else []


def set_interpolation(owner: bpy.types.ID, kind: str, prefix: str = "") -> int:
    """Set ``kind`` ('CONSTANT', 'LINEAR', 'BEZIER') on every key of the channels starting with ``prefix``."""
    n = 0
    for fc in fcurves(owner):
        if fc.data_path.startswith(prefix):
            for kp in fc.keyframe_points:
                kp.interpolation = kind
            fc.update()
            n += 1
    return n


def set_interpolation_at(owner: bpy.types.ID, kind: str, frames: set[int], prefix: str = "") -> int:
    """Set ``kind`` on the keys at ``frames`` (each key's mode shapes the segment that follows it)."""
    n = 0
    for fc in fcurves(owner):
        if fc.data_path.startswith(prefix):
            for kp in fc.keyframe_points:
                if round(kp.co[0]) in frames:
                    kp.interpolation = kind
                    n += 1
            fc.update()
    return n
