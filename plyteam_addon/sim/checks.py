"""Physical checks sampled while the simulation steps: deviation, sag, breakaway, collisions.

- deviation: settled cloth vs the ply's draped target, vertex by vertex (RMS and max, mm; RMS split
  along the target's normals and within its surface, to say why a ply is off), taken at the
  frame the ply is frozen;
- sag while carried: drop of free cloth below the plane of its gripper footprints, per carry frame;
  ``sag_mm`` is the largest drop that lasts ``core.drape.sag.SUSTAIN_S`` of process time (moving median), the
  single-frame peak is ``sag_peak_mm``;
- breakaway: the grippers pulling the ply apart — distance between footprint centres beyond the flat
  pattern's (inextensible fibre) by more than the cell's ``breakaway_stretch``; the largest edge strain
  is reported;
- inside the tool: how deep the settled cloth lies behind the tool's working side (``inside_tool``), at
  the freeze frame; deeper than the cell's ``inside_tool_mm`` = the ply went through the mould;
- collisions: robot–robot (every part) and robot arm–table/tool (links A1..A6; the pads are meant to
  touch), as BVH overlaps of the evaluated meshes, merged into frame ranges; a robot against itself
  (forearm, wrist and gripper bar against its own turret, base and carriage) is reported apart as
  ``self_contacts``, and fails the verdict as a collision does;
- the continuous check (``core.checks.clearance``, no bpy; the report's ``continuous``): the same boxes
  and motion proven clear between evaluations, the clearance per pair, the joint ranges and speeds of the
  rig's keys and the cell's safety distance; each finding is flagged;
- two plies per trip: while a robot picks the second ply, the carried one's lowest point above the table
  top and above the ply being picked (wherever it is over it), and how far its pinned footprint is from
  where its pad holds it; while it drapes the first, the nearest approach of the ply riding along to the
  tool (touching = within the cloth's collision distance of the tool's collision shell).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import bpy
import numpy as np
from mathutils.bvhtree import BVHTree

from ...core.drape.sag import SUSTAIN_S, sustained_sag
from ...core.geometry.surface import vertex_normals
from ...core.inputs.cell import Acceptance
from ...core.model.kinds import ActionKind
from ...core.model.report import (
    ClothNumbers,
    Collision,
    PlyFrames,
    PlyMaterial,
    PlyResult,
    SelfContact,
    SimulationReport,
    Trip,
)
from ...core.motion.layout import contact_frame
from .inside_tool import ToolSide


def world_mesh(ob: bpy.types.Object, depsgraph) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    ev = ob.evaluated_get(depsgraph)
    me = ev.data
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(ev.matrix_world)
    co = co @ m[:3, :3].T + m[:3, 3]
    return co, [tuple(p.vertices) for p in me.polygons]


def cloth_coords(ob: bpy.types.Object, depsgraph) -> np.ndarray:
    me = ob.evaluated_get(depsgraph).data
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def merged_bvh(names: list[str], depsgraph, cache: dict) -> tuple[BVHTree, list[tuple[int, str]]]:
    """One BVH over several objects' world meshes, and (first polygon index, object name) per object."""
    verts, polys, off, starts = [], [], 0, []
    for n in names:
        ob = bpy.data.objects[n]
        if n not in cache:
            me = ob.data
            co = np.empty(len(me.vertices) * 3)
            me.vertices.foreach_get("co", co)
            cache[n] = (co.reshape(-1, 3), [tuple(p.vertices) for p in me.polygons])
        co, ps = cache[n]
        starts.append((len(polys), n))
        m = np.array(ob.matrix_world)
        verts.append(co @ m[:3, :3].T + m[:3, 3])
        polys += [tuple(i + off for i in p) for p in ps]
        off += len(co)
    return BVHTree.FromPolygons(np.vstack(verts).tolist(), polys), starts


def _part(starts: list[tuple[int, str]], poly: int) -> str:
    name = starts[0][1]
    for first, n in starts:
        if poly < first:
            break
        name = n
    return name


@dataclass
class PlySamples:
    sag_m: float = 0.0  # the single-frame peak
    sag_frames: list[float] = field(default_factory=list)  # drop per carry frame (m), for the sustained sag
    stretch: float = 0.0
    edge_strain: float = 0.0
    deviation: tuple[float, float] | None = None  # rms, max (m)
    deviation_frame: int | None = None
    deviation_split: tuple[float, float] | None = None  # normal, in-plane RMS (m): why it is off
    final: np.ndarray | None = None  # (N,3) m, the settled cloth at the freeze frame (for the heat-map)
    inside: np.ndarray | None = None  # (N,) m, depth of each settled vertex behind the tool's working side


@dataclass
class TripSamples:
    """The carried ply of a two-ply trip while the robot picks the other one (m)."""

    carried: str
    picked: str
    gripper: str
    frames: tuple[int, int]
    riding: str = ""  # the ply that rides along while the other one is draped (the second placed)
    ride_frames: tuple[int, int] = (0, -1)
    above_table_m: float = math.inf
    above_picked_m: float = math.inf
    pin_m: float = 0.0
    riding_to_tool_m: float = math.inf
    samples: int = 0


def trips_of(info) -> list[TripSamples]:
    """The two-ply trips of the simulated plan: the ply picked first is carried during the second pick."""
    plan = info.layout.document
    out = []
    for first, second, a in plan.trips():
        carried, picked = sorted((first, second), key=lambda p: p.start_s)
        window = (
            info.frame_of_plan(picked.start_s, picked.robots),
            info.frame_of_plan(picked.end_s, picked.robots),
        )
        place = plan.action(ActionKind.PLACE, a.from_ply)
        ride = (
            info.frame_of_plan(place.start_s, place.robots),
            info.frame_of_plan(place.end_s, place.robots),
        )
        out.append(TripSamples(carried.ply, picked.ply, carried.grippers[0], window, a.ply, ride))
    return out


#: two names that collided: robot ids, or a robot id and "table" / "tool" / "self"
Pair = tuple[str, str]


@dataclass
class Sampler:
    """Collects check values frame by frame while the scene is stepped (bake and checks in one pass)."""

    plies: dict[str, PlySamples] = field(default_factory=dict)
    #: (robot, robot | "table" | "tool") -> samples where the two overlap; a tuple, never a "a-b" string,
    #: so hyphenated robot ids (``KR-210``) stay whole
    collisions: dict[Pair, list[int]] = field(default_factory=dict)
    #: robot -> samples where its forearm, wrist or gripper bar overlaps its own turret, base or carriage
    #: (reported, not yet part of the verdict: see docs/simulation.md, Limits)
    self_contacts: dict[str, list[int]] = field(default_factory=dict)
    parts: dict[tuple[Pair, int], set[str]] = field(
        default_factory=dict
    )  # (pair, frame) -> parts overlapping
    frames_checked: int = 0
    mesh_cache: dict = field(default_factory=dict)
    static: dict = field(default_factory=dict)
    tool_side: ToolSide | None = None
    trips: list[TripSamples] | None = None
    nearest: dict = field(default_factory=dict)  # BVH trees for nearest-distance queries (not colliders)

    def _to_tool(self, info, rig, depsgraph) -> float:
        """Nearest distance of a ply's cloth to the tool's surface (m)."""
        if "tool" not in self.nearest:
            co, ps = world_mesh(bpy.data.objects[info.cell["tool"]], depsgraph)
            self.nearest["tool"] = BVHTree.FromPolygons(co.tolist(), ps)
        tree = self.nearest["tool"]
        co = cloth_coords(bpy.data.objects[rig.object], depsgraph)
        return min(hit[3] for hit in map(tree.find_nearest, co.tolist()) if hit[0] is not None)

    def sample_trips(self, info, frame: int, depsgraph) -> None:
        if self.trips is None:
            self.trips = trips_of(info)
        rigs = {r.ply: r for r in info.ply_rigs}
        pads = {g: n for r in info.rigs for g, n in r.grippers.items()}
        for t in self.trips:
            if t.ride_frames[0] <= frame <= t.ride_frames[1] and t.riding in rigs:
                t.riding_to_tool_m = min(t.riding_to_tool_m, self._to_tool(info, rigs[t.riding], depsgraph))
            if not t.frames[0] <= frame <= t.frames[1] or t.carried not in rigs or t.picked not in rigs:
                continue
            a = cloth_coords(bpy.data.objects[rigs[t.carried].object], depsgraph)
            b = cloth_coords(bpy.data.objects[rigs[t.picked].object], depsgraph)
            t.above_table_m = min(t.above_table_m, float(a[:, 2].min() - info.layout.table.top_m))
            near = np.linalg.norm(a[:, None, :2] - b[None, :, :2], axis=2) < 0.03
            over = near.any(axis=1)
            if over.any():
                top = np.where(near[over], b[None, :, 2], -np.inf).max(axis=1)
                t.above_picked_m = min(t.above_picked_m, float((a[over, 2] - top).min()))
            feet = rigs[t.carried].footprints.get(t.gripper)
            pick = info.layout.document.action(ActionKind.PICK, t.carried)
            if feet is not None and t.gripper in pads:
                grip = contact_frame(pick.grips[0])
                flat = info.layout.ply(t.carried).flat[feet]
                pad = np.array(bpy.data.objects[pads[t.gripper]].evaluated_get(depsgraph).matrix_world)
                want = (flat - grip[:3, 3]) @ grip[:3, :3] @ pad[:3, :3].T + pad[:3, 3]
                t.pin_m = max(t.pin_m, float(np.linalg.norm(a[feet] - want, axis=1).max()))
            t.samples += 1

    def sample_plies(self, info, frame: int, depsgraph) -> None:
        for rig in info.ply_rigs:
            s = self.plies.setdefault(rig.ply, PlySamples())
            if not rig.grip_frame <= frame <= rig.freeze_frame:
                continue
            ob = bpy.data.objects[rig.object]
            lo, hi = rig.carry_frames
            if lo <= frame <= hi or frame == rig.freeze_frame:
                co = cloth_coords(ob, depsgraph)
            else:
                continue
            if lo <= frame <= hi:
                pinned = np.concatenate(list(rig.footprints.values()))
                p = co[pinned]
                c = p.mean(axis=0)
                if len(rig.footprints) >= 2 or len(p) >= 3:
                    _, _, vt = np.linalg.svd(p - c)
                    n = vt[-1] if np.linalg.matrix_rank(p - c, tol=1e-4) >= 2 else np.array([0, 0, 1.0])
                else:
                    n = np.array([0, 0, 1.0])
                if n[2] < 0:
                    n = -n
                free = np.setdiff1d(np.arange(len(co)), pinned)
                if len(free):
                    s.sag_frames.append(float(np.max(-(co[free] - c) @ n)))
                    s.sag_m = max(s.sag_m, s.sag_frames[-1])
                for (a, b), d0 in rig.flat_distance_m.items():
                    d = float(np.linalg.norm(co[rig.footprints[a]].mean(0) - co[rig.footprints[b]].mean(0)))
                    s.stretch = max(s.stretch, d / d0 - 1.0 if d0 > 0 else 0.0)
                e = rig.edges
                flat = info.layout.ply(rig.ply).flat
                rest = np.linalg.norm(flat[e[:, 0]] - flat[e[:, 1]], axis=1)
                cur = np.linalg.norm(co[e[:, 0]] - co[e[:, 1]], axis=1)
                s.edge_strain = max(s.edge_strain, float(np.max(cur / np.maximum(rest, 1e-9) - 1.0)))
            if frame == rig.freeze_frame:
                target = info.layout.ply(rig.ply).target
                d = np.linalg.norm(co - target, axis=1)
                s.deviation = (float(np.sqrt(np.mean(d * d))), float(d.max()))
                s.deviation_split = split_deviation(co, target, info.layout.ply(rig.ply).faces)
                s.deviation_frame = frame
                s.final = co.copy()
                if self.tool_side is None:
                    self.tool_side = ToolSide.of(info.layout.tool_vertices, info.layout.tool_faces)
                s.inside = self.tool_side.depth_inside(co)
        self.sample_trips(info, frame, depsgraph)

    def sample_robots(self, info, frame: int, depsgraph) -> None:
        self.frames_checked += 1
        trees = {
            r.robot: merged_bvh(r.arm_parts + r.gripper_parts + r.body_parts, depsgraph, self.mesh_cache)
            for r in info.rigs
        }
        arms = {r.robot: merged_bvh(r.arm_parts, depsgraph, self.mesh_cache) for r in info.rigs}
        if not self.static:
            for key in ("table", "tool"):
                co, ps = world_mesh(bpy.data.objects[info.cell[key]], depsgraph)
                self.static[key] = BVHTree.FromPolygons(co.tolist(), ps)
        ids = sorted(trees)
        for i, a in enumerate(ids):
            for b in ids[i + 1 :]:
                hits = trees[a][0].overlap(trees[b][0])
                if hits:
                    self.collisions.setdefault((a, b), []).append(frame)
                    self.parts.setdefault(((a, b), frame), set()).update(
                        f"{_part(trees[a][1], p)}/{_part(trees[b][1], q)}" for p, q in hits[:50]
                    )
        for r in info.rigs:  # the wrist and the gripper bar against the robot's own turret, base, carriage
            near, near_starts = merged_bvh(self_proximal(r), depsgraph, self.mesh_cache)
            far, far_starts = merged_bvh(self_distal(r), depsgraph, self.mesh_cache)
            hits = far.overlap(near)
            if hits:
                self.self_contacts.setdefault(r.robot, []).append(frame)
                self.parts.setdefault(((r.robot, SELF), frame), set()).update(
                    f"{_part(far_starts, p)}/{_part(near_starts, q)}" for p, q in hits[:50]
                )
        for rid, (tree, starts) in arms.items():
            for key, st in self.static.items():
                hits = tree.overlap(st)
                if hits:
                    self.collisions.setdefault((rid, key), []).append(frame)
                    self.parts.setdefault(((rid, key), frame), set()).update(
                        _part(starts, p) for p, _ in hits[:50]
                    )


#: the second name of a robot's collision with itself (``("R1", "self")``)
SELF = "self"


def self_proximal(rig) -> list[str]:
    """The robot's parts near its base: base, carriage and the A1 turret."""
    return rig.body_parts + rig.arm_parts[:1]


def self_distal(rig) -> list[str]:
    """The parts that can fold back onto the base: forearm (A4), wrist (A5, A6) and the gripper bar
    with its masts and pads. The links between (A2, A3) join both and touch them at their joints."""
    return rig.arm_parts[3:] + rig.gripper_parts


def parts_seen(sampler: Sampler, pair: Pair, first: int, last: int) -> list[str]:
    """The parts seen overlapping for ``pair`` (``("R1", "R2")``, ``("R1", "tool")``, ``("R1", "self")``) in samples
    ``first``..``last``, sorted, at most 12."""
    return sorted(set().union(*(sampler.parts.get((pair, k), set()) for k in range(first, last + 1))))[:12]


def self_contact_ranges(sampler: Sampler, to_s, gap: int) -> list[SelfContact]:
    """The self contacts as time ranges per robot, with the parts seen (``to_s``: sample -> process s)."""
    return [
        SelfContact(robot, (to_s(a), to_s(b)), tuple(parts_seen(sampler, (robot, SELF), a, b)))
        for robot, samples in sorted(sampler.self_contacts.items())
        for a, b in frame_ranges(samples, gap)
    ]


def split_deviation(co: np.ndarray, target: np.ndarray, faces: np.ndarray) -> tuple[float, float]:
    """RMS of the deviation along the target surface's normals and within it (m).

    Normal = the ply stands off the surface it should lie on (wrinkles, bridges, folds); in-plane = it
    lies on it but shifted or turned (slid, or a grip or drop pose that is not the plan's).
    """
    n = vertex_normals(target, faces)
    dev = co - target
    normal = np.einsum("ij,ij->i", dev, n)
    in_plane = dev - normal[:, None] * n
    return float(np.sqrt(np.mean(normal**2))), float(np.sqrt(np.mean(np.sum(in_plane**2, axis=1))))


def _why_off(s: PlySamples) -> str:
    if s.deviation_split is None:
        return ""
    normal, in_plane = (1000 * v for v in s.deviation_split)
    if normal >= in_plane:
        return f" (mostly off the surface: {normal:.0f} mm normal, {in_plane:.0f} mm in-plane: wrinkled, bridging or folded)"
    return f" (mostly in-plane: {in_plane:.0f} mm, {normal:.0f} mm normal: slid, or grip/drop pose off)"


def _reasons(p: PlyResult, s: PlySamples, acc: Acceptance) -> tuple[str, ...]:
    """Why a ply is not laid as the plybook wants (empty = within the cell's acceptance limits)."""
    out = []
    rms = p.deviation_rms_mm
    if rms is None:
        out.append("never settled on the tool (no deviation measured)")
    elif rms > acc.placement_tolerance_mm:
        out.append(f"off target: {rms:.1f} mm RMS > tolerance {acc.placement_tolerance_mm:g} mm{_why_off(s)}")
    if p.sag_mm > acc.max_sag_mm:
        out.append(
            f"sags {p.sag_mm:.0f} mm while carried > limit {acc.max_sag_mm:g} mm (grippers too close?)"
        )
    if p.inside_tool_mm is not None and p.inside_tool_mm > acc.inside_tool_mm:
        out.append(
            f"ends inside the tool: {p.inside_tool_vertices} vertices up to {p.inside_tool_mm:.1f} mm "
            f"behind its surface > {acc.inside_tool_mm:g} mm (went through the mould)"
        )
    if p.breakaway:
        out.append(
            f"breakaway: pads pulled {100 * s.stretch:.1f}% apart > {100 * acc.breakaway_stretch:g}% "
            "(grippers too far apart?)"
        )
    return tuple(out)


def _material(ply, rig) -> PlyMaterial | None:
    """The material numbers the ply's cloth was built from, and which came from the class default."""
    d = ply.drape
    if d is None:
        return None
    cloth = None
    if rig.cloth is not None:
        c = rig.cloth
        cloth = ClothNumbers(
            vertices=int(round(ply.flat.shape[0])),
            mean_edge_mm=round(c.mean_edge_mm, 1),
            mass_per_vertex_g=round(c.mass_per_vertex_kg * 1000, 4),
            bending=round(c.bending, 3),
            steps_per_frame=c.quality,
            cloth_time_scale=round(c.time_scale, 3),
        )
    return PlyMaterial(
        material=d.material,
        material_class=d.material_class.value,
        areal_weight_gsm=d.areal_weight_gsm,
        bending_length_mm=d.bending_length_mm,
        shear=d.shear,
        tacky=d.tacky,
        class_defaults_used=tuple(d.defaulted),
        cloth=cloth,
    )


def _mm(v: float) -> float | None:
    return round(v * 1000, 1) if math.isfinite(v) else None  # None: never over it


def frame_ranges(frames: list[int], gap: int) -> list[list[int]]:
    out: list[list[int]] = []
    for f in sorted(frames):
        if out and f - out[-1][1] <= gap:
            out[-1][1] = f
        else:
            out.append([f, f])
    return out


def _ply_result(info, rig, s: PlySamples, acc: Acceptance) -> PlyResult:
    fps, ts = info.options.fps, info.options.time_scale
    dev = s.deviation
    p = PlyResult(
        ply=rig.ply,
        deviation_rms_mm=round(dev[0] * 1000, 2) if dev else None,
        deviation_max_mm=round(dev[1] * 1000, 2) if dev else None,
        deviation_normal_rms_mm=round(s.deviation_split[0] * 1000, 2) if s.deviation_split else None,
        deviation_in_plane_rms_mm=round(s.deviation_split[1] * 1000, 2) if s.deviation_split else None,
        settled_frame=s.deviation_frame,
        sag_mm=round(sustained_sag(s.sag_frames, math.ceil(SUSTAIN_S * fps / ts - 1e-9)) * 1000, 1),
        sag_peak_mm=round(s.sag_m * 1000, 1),
        gripper_stretch=round(s.stretch, 4),
        max_edge_strain=round(s.edge_strain, 4),
        breakaway=bool(s.stretch > acc.breakaway_stretch),
        inside_tool_mm=round(float(s.inside.max()) * 1000, 2) if s.inside is not None else None,
        inside_tool_vertices=int(np.sum(s.inside > acc.inside_tool_mm / 1000)) if s.inside is not None else 0,
        frames=PlyFrames(grip=rig.grip_frame, release=rig.release_frame, frozen=rig.freeze_frame),
        # formed by the conforming press (a doubly curved drop region, plyteam_addon/sim/press.py)
        pressed=rig.ply in getattr(info, "presses", {}),
        drape=_material(info.layout.ply(rig.ply), rig),
    )
    return replace(p, reasons=_reasons(p, s, acc))


def _trip(t: TripSamples) -> Trip:
    return Trip(
        carried=t.carried,
        picked=t.picked,
        frames=(t.frames[0], t.frames[1]),
        carried_above_table_mm=_mm(t.above_table_m),
        carried_above_picked_mm=_mm(t.above_picked_m),
        carried_pin_offset_mm=round(t.pin_m * 1000, 2),
        riding=t.riding,
        riding_to_tool_mm=_mm(t.riding_to_tool_m),
    )


def report(info, sampler: Sampler) -> SimulationReport:
    """The typed ``simulation.json``: the one place it is built; ``flagged`` lists why the plan should not
    be trusted as is (failing plies, sampled collisions and self contacts; the continuous check's
    findings join them in ``core.model.report.with_continuous``)."""
    fps, ts = info.options.fps, info.options.time_scale
    acc = info.layout.acceptance or Acceptance()
    to_s = lambda f: round((f - info.frame_start) * ts / fps, 3)  # noqa: E731
    plies = [_ply_result(info, rig, sampler.plies.get(rig.ply, PlySamples()), acc) for rig in info.ply_rigs]
    flags = [f"ply {p.ply}: {r}" for p in plies for r in p.reasons]
    gap = max(1, info.check_every)
    collisions = []
    for pair, frames in sorted(sampler.collisions.items()):
        for a, b in frame_ranges(frames, gap):
            collisions.append(
                Collision(pair, (to_s(a), to_s(b)), tuple(parts_seen(sampler, pair, a, b)), (a, b))
            )
            flags.append(f"collision {' / '.join(pair)} frames {a}-{b} ({to_s(a)}-{to_s(b)} s)")
    selfs = self_contact_ranges(sampler, to_s, gap)
    flags += [
        f"self contact {c.robot} at {c.time_s[0]}-{c.time_s[1]} s ({', '.join(c.parts_seen[:3])})"
        for c in selfs
    ]
    trips = []
    for t in sampler.trips or []:
        trips.append(_trip(t))
        for what, v in (("the table", t.above_table_m), (f"ply {t.picked}", t.above_picked_m)):
            if v <= 0:
                flags.append(f"ply {t.carried}: carried into {what} while ply {t.picked} is picked")
        # resting on the tool, a cloth stays its collision distance off the tool's collision shell
        rig = next((r for r in info.ply_rigs if r.ply == t.riding), None)
        touch_m = (
            bpy.data.objects[rig.object].modifiers["cloth"].collision_settings.distance_min
            + bpy.data.objects[info.cell["tool"]].collision.thickness_outer
            + 0.001
            if rig is not None
            else 0.0
        )
        if t.riding_to_tool_m <= touch_m:
            draped = t.picked if t.riding == t.carried else t.carried
            flags.append(f"ply {t.riding}: touches the tool while riding along as ply {draped} is draped")
    return SimulationReport(
        plan=str(info.layout.plan_path),
        frames=(info.frame_start, info.frame_end),
        fps=fps,
        time_scale=ts,
        frames_checked_for_collisions=sampler.frames_checked,
        max_ik_error_mm={r.robot: round(r.max_ik_error_m * 1000, 2) for r in info.rigs},
        acceptance=acc,
        plies=tuple(plies),
        collisions=tuple(collisions),
        self_contacts=tuple(selfs),
        trips=tuple(trips),
        flagged=tuple(flags),
        cloth_calibrated=info.options.cloth_calibrated,
    )
