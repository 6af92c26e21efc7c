"""The static cell: a clean scene, floor, pick table, tool mould (collider), lights and camera.

Everything is procedural so a plan can be simulated without a hand-made .blend. The tool's faces are
turned to its working side before it becomes a collider (``core.geometry.surface.orient_outward``, the rule
the analysis uses: outward for a closed solid, up for an open sheet): the collider is single-sided, so cloth
on the wrong side of a face is pushed through it.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

from ...core.geometry.surface import orient_outward
from ...core.motion.layout import Layout
from . import contact

COLLECTION = "PlyTeam"


def material(name: str, rgba: tuple[float, float, float, float]) -> bpy.types.Material:
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = rgba
    return mat


def mesh_object(
    name: str,
    verts: np.ndarray,
    faces: np.ndarray,
    coll: bpy.types.Collection,
    mat: bpy.types.Material | None = None,
) -> bpy.types.Object:
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(map(float, v)) for v in verts], [], [tuple(map(int, f)) for f in faces])
    me.validate(clean_customdata=False)
    me.update()
    ob = bpy.data.objects.new(name, me)
    coll.objects.link(ob)
    if mat is not None:
        me.materials.append(mat)
    return ob


def box(
    name: str,
    lo: tuple[float, float, float],
    hi: tuple[float, float, float],
    coll: bpy.types.Collection,
    mat: bpy.types.Material | None = None,
) -> bpy.types.Object:
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ]
    )
    f = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
    return mesh_object(name, v, f, coll, mat)


def clear_scene() -> bpy.types.Scene:
    """An empty scene with metric units: every build starts from nothing (also for the tests).

    The factory startup file, not factory settings: preferences and enabled add-ons (this one, when an
    operator calls the pipeline) survive.
    """
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True, load_ui=False)
    scene = bpy.context.scene
    scene.unit_settings.system = "METRIC"
    scene.unit_settings.scale_length = 1.0
    return scene


def outward_faces(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tool's mesh wound to its working side, as the analysis sees it (docs/plybook.md, "Tool").

    Blender's collision is single-sided (``use_culling``): cloth behind a face is pushed out to the
    side the face's normal points to. A centroid test cannot tell the sides of a flat sheet (its sum is
    float noise, and a flipped plate let plies sink 5-30 mm into it) nor of a female mould.
    """
    return orient_outward(verts, faces)


def build_cell(layout: Layout, camera_location: tuple[float, float, float] | None = None) -> dict[str, str]:
    """Floor, table, tool, lights, camera; returns object names by role."""
    scene = bpy.context.scene
    coll = bpy.data.collections.new(COLLECTION)
    scene.collection.children.link(coll)
    names: dict[str, str] = {}

    lo = np.minimum(layout.tool_vertices.min(axis=0), layout.table.center - 2.0)
    hi = np.maximum(layout.tool_vertices.max(axis=0), layout.table.center + 2.0)
    for r in layout.robots:
        for c in (r.axis_min_m, r.axis_max_m):
            p = r.axis_origin + r.axis_dir * c
            lo, hi = np.minimum(lo, p - 1.0), np.maximum(hi, p + 1.0)
    floor = box(
        "floor",
        (lo[0] - 1, lo[1] - 1, -0.02),
        (hi[0] + 1, hi[1] + 1, 0.0),
        coll,
        material("floor", (0.55, 0.56, 0.58, 1)),
    )
    names["floor"] = floor.name

    t = layout.table
    sx, sy = t.size
    table = box(
        "table",
        (t.center[0] - sx / 2, t.center[1] - sy / 2, t.top_m - 0.05),
        (t.center[0] + sx / 2, t.center[1] + sy / 2, t.top_m),
        coll,
        material("table", (0.85, 0.85, 0.8, 1)),
    )
    legs = box(
        "table_stand",
        (t.center[0] - sx / 2 + 0.1, t.center[1] - sy / 2 + 0.1, 0.0),
        (t.center[0] + sx / 2 - 0.1, t.center[1] + sy / 2 - 0.1, t.top_m - 0.05),
        coll,
        material("stand", (0.3, 0.3, 0.32, 1)),
    )
    for ob in (table,):
        ob.modifiers.new("Collision", "COLLISION")
        ob.collision.thickness_outer = 0.002
        ob.collision.cloth_friction = 20.0
    names["table"], names["table_stand"] = table.name, legs.name

    verts, faces = outward_faces(layout.tool_vertices, layout.tool_faces)
    tool = mesh_object("tool", verts, faces, coll, material("tool", (0.62, 0.5, 0.32, 1)))
    for p in tool.data.polygons:
        p.use_smooth = True
    contact.add_contact_surface(tool, contact.TOOL_OUTER_M, 0.0)  # plies rest on it at half their thickness
    names["tool"] = tool.name
    tv = layout.tool_vertices
    stand = box(
        "tool_stand",
        (tv[:, 0].min() + 0.1, tv[:, 1].min() * 0.6, 0.0),
        (tv[:, 0].max() - 0.1, tv[:, 1].max() * 0.6, max(0.05, tv[:, 2].min())),
        coll,
        material("stand", (0.3, 0.3, 0.32, 1)),
    )
    names["tool_stand"] = stand.name

    # frame what moves: tool, table and the robots where they work (not the whole length of the rails)
    pts = [
        layout.tool_vertices.min(axis=0),
        layout.tool_vertices.max(axis=0),
        layout.table.center - [layout.table.size[0] / 2, layout.table.size[1] / 2, 0],
        layout.table.center + [layout.table.size[0] / 2, layout.table.size[1] / 2, 0],
    ]
    for r in layout.robots:
        pts += [
            r.axis_origin + r.axis_dir * r.table_axis_m + [0, 0, r.base_height_m + 1.8],
            r.axis_origin + [0, 0, r.base_height_m],
        ]
    pts = np.array(pts)
    lo_v, hi_v = pts.min(axis=0), pts.max(axis=0)
    center = Vector(((lo_v + hi_v) / 2).tolist())
    span = float(np.linalg.norm(hi_v - lo_v))
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (0.6, 0.2, 0.8)
    coll.objects.link(sun)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.lens = 24
    coll.objects.link(cam)
    view = Vector((-0.5, -0.32, 0.8)).normalized()
    fov = 2 * np.arctan(cam.data.sensor_width / (2 * cam.data.lens))
    dist = 0.5 * span / np.tan(fov / 2) * 1.5
    loc = Vector(camera_location) if camera_location else center + view * dist
    cam.location = loc
    direction = center - loc
    cam.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    cam.data.clip_end = 10 * span
    scene.camera = cam
    names["camera"], names["sun"] = cam.name, sun.name
    world = bpy.data.worlds.new("world")
    world.color = (0.05, 0.06, 0.08)
    scene.world = world
    return names
