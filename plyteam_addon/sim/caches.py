"""A ply's baked cloth as a cache on disk, and that cache replayed in a scene instead of live cloth (bpy).

A cache is the cloth modifier's output at every frame of the ply's window (``first..last``: the frame
before its grip to its freeze), local coordinates (the ply objects sit at the identity), float32 as
Blender keeps them, in one ``.npz``: ``ply``, ``frames`` (F,), ``co`` (F, N, 3), and the job's
``timings`` (JSON text). Before its window the ply lies flat on the table as built; after it, the last
cached frame holds — what the cloth modifier gives too.

Replayed, a ply keeps everything that is not its cloth — the contact surface and Collision modifier the
plies above land on, the friction schedule, its render visibility — and its cloth, hooks and release
mix are switched off; one absolute shape key per cached frame, the key's position keyed at its frame
(constant), gives the mesh its cached shape exactly. The plies above then collide with exactly the surface they met in the
monolithic bake (the same modifiers on the same vertices), and the checks sample the same positions.
"""

from __future__ import annotations

import json
from pathlib import Path

import bpy
import numpy as np

from ...core.base import atomic
from ...core.base.errors import InputError

#: the modifiers a replayed ply no longer evaluates (its cloth and what feeds it)
LIVE = ("HOOK", "VERTEX_WEIGHT_MIX", "CLOTH")
#: the modifiers after the cloth (the contact surface of plies.add_contact_surface)
AFTER_CLOTH = ("contact_sink", "contact_lift")


def path_of(folder: str | Path, ply: str) -> Path:
    return Path(folder) / f"{ply}.npz"


def save(path: str | Path, ply: str, frames: np.ndarray, co: np.ndarray, timings: dict) -> Path:
    """Write a cache atomically (a killed job leaves no half file a retry could read)."""
    path = Path(path)
    with atomic.atomic_path(path, suffix=".npz") as tmp, tmp.open("wb") as fh:
        np.savez(
            fh,
            ply=np.array(ply),
            frames=np.asarray(frames, np.int32),
            co=np.asarray(co, np.float32),
            timings=np.array(json.dumps(timings)),
        )
    return path


def load(path: str | Path) -> tuple[str, np.ndarray, np.ndarray, dict]:
    """(ply, frames, co, timings) of a cache; a missing or unreadable file is bad input."""
    try:
        with np.load(Path(path)) as z:
            return (
                str(z["ply"]),
                z["frames"].astype(int),
                z["co"].astype(np.float32),
                json.loads(str(z["timings"])),
            )
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(f"{path}: not a ply cache ({exc})") from None


def replay(ob: bpy.types.Object, frames: np.ndarray, co: np.ndarray) -> None:
    """Switch ``ob``'s cloth off and key its cached shapes frame by frame (see the module's doc)."""
    me = ob.data
    if co.shape[1:] != (len(me.vertices), 3):
        raise InputError(f"{ob.name}: cache of {co.shape[1]} vertices for a mesh of {len(me.vertices)}")
    for md in ob.modifiers:
        if md.type in LIVE:
            md.show_viewport = md.show_render = False
    # the footprints' Shrinkwrap (plies.keep_outside) is keyed on at the hover: switching it off would
    # not hold, and the cache already holds its effect (the mesh as the checks saw it)
    for md in [m for m in ob.modifiers if m.type == "SHRINKWRAP"]:
        ob.modifiers.remove(md)
    keys = me.shape_keys
    if keys is not None:  # the pads' conform key fed the cloth; the cache already holds its effect
        for kb in list(keys.key_blocks)[1:]:
            ob.shape_key_remove(kb)
    if me.shape_keys is None:
        ob.shape_key_add(name="Basis")
    # absolute keys: at a key's own position the mesh *is* that key, to the bit (relative keys add
    # basis + (key - basis) in float32, 0.1 µm off: enough for a sliding ply above to take another path)
    keys = me.shape_keys
    keys.use_relative = False
    positions = [0.0]
    for k, f in enumerate(frames):
        kb = ob.shape_key_add(name=f"cache_{int(f):06d}", from_mix=False)
        kb.data.foreach_set("co", co[k].ravel())
        kb.interpolation = "KEY_LINEAR"
        positions.append(kb.frame)
    points = [(1, positions[0])]
    points += [(int(f), positions[k + 1]) for k, f in enumerate(frames)]
    for at, t in points:
        keys.eval_time = t
        keys.keyframe_insert("eval_time", frame=max(1, at))
    for fc in _fcurves(keys):
        for p in fc.keyframe_points:
            p.interpolation = "CONSTANT"


def _fcurves(owner) -> list:
    from .keys import fcurves

    return fcurves(owner)


def is_replayed(ob: bpy.types.Object) -> bool:
    md = ob.modifiers.get("cloth")
    return md is not None and not md.show_viewport


def cloth_output(ob: bpy.types.Object, on: bool) -> None:
    """Switch the contact surface after ``ob``'s cloth off (``on=False``) so the evaluated mesh is the
    cloth's own output (what a cache holds), or back on."""
    for name in AFTER_CLOTH:
        md = ob.modifiers.get(name)
        if md is not None:
            md.show_viewport = md.show_render = on


__all__ = ["AFTER_CLOTH", "LIVE", "cloth_output", "is_replayed", "load", "path_of", "replay", "save"]
