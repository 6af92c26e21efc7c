"""Synthetic plybooks of any size for benchmarks: a longer half cylinder with a realistic ply mix.

``write_synthetic_plybook(n, out_dir, seed)`` writes ``plybook.json``, ``cell.json`` and OBJ meshes:
about 40 % small plies (one gripper), 30 % two-gripper plies within one robot's span and 30 % plies
too long for one robot (axial crown strips and hoop strips) that need both robots as a team. Plies are
scattered along a mould whose length grows with n, so they overlap a few levels deep. The cell is
the sample cell (``cell_document``) with axes as long as the mould.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from ..base.atomic import write_json
from ..geometry import meshing, tool
from ..geometry.measures import rotation_2d
from ..geometry.tool_shapes import Developable, DrapedShape, ToolShape, TwistedTrough, surface_for

RADIUS_MM, AXIS_Z_MM = 1000.0, 800.0


def cell_document(tool_length_mm: float = 4000.0, needle: bool = True) -> dict:
    """The default two-robot cell (docs/cell.md) for a half cylinder of the given length."""
    snake = {
        "kind": "snake",
        "vacuum": True,
        "curvature": "single",
        "width_mm": 150,
        "length_mm": 600,
        "min_bend_radius_mm": 350,
        "single_max_mm": 700,
        "min_coverage": 0.4,
        "edge_margin_mm": 20,
    }

    def robot(rid: str, y: float, extra: list[dict]) -> dict:
        return {
            "id": rid,
            "axis": {
                "origin_mm": [-2000.0, y, 0.0],
                "direction": [1.0, 0.0, 0.0],
                "min_mm": 0.0,
                "max_mm": tool_length_mm + 2000.0,
                "speed_mm_s": 500.0,
            },
            "table_axis_mm": 500.0,
            "reach_mm": 2900.0,
            "base_height_mm": 1000.0,
            "arm_speed_mm_s": 800.0,
            "grippers": [
                {"id": f"{rid}.G1", "type": "snake", "mount": "flange left"},
                {"id": f"{rid}.G2", "type": "snake", "mount": "flange right"},
                *extra,
            ],
            "span_min_mm": 300.0,
            "span_max_mm": 1500.0,
        }

    extra = [{"id": "R2.G3", "type": "needle", "mount": "tool changer"}] if needle else []
    return {
        "format": "plyteam.cell/1",
        "name": "two upright robots on parallel linear axes",
        "units": "mm",
        "comment": "R1 runs on the -Y side, R2 on the +Y side; both pick at the table at x = -1500. "
        "Each robot carries two snake grippers on an adjustable bar (spacing 300..1500 mm); R2 "
        "also carries a needle gripper for air-permeable plies.",
        "gripper_types": {
            "snake": snake,
            "needle": {
                "kind": "needle",
                "vacuum": False,
                "curvature": "single",
                "width_mm": 200,
                "length_mm": 400,
                "min_bend_radius_mm": 600,
                "single_max_mm": 700,
                "min_coverage": 0.5,
            },
            "conformal": {
                "kind": "conformal",
                "vacuum": True,
                "curvature": "double",
                "width_mm": 300,
                "length_mm": 300,
                "min_bend_radius_mm": 250,
                "single_max_mm": 650,
                "min_coverage": 0.5,
            },
        },
        "robots": [robot("R1", -2200.0, []), robot("R2", 2200.0, extra)],
        "table": {
            "center_mm": [-1700.0, 0.0],
            "size_mm": [3400.0, 2000.0],
            "top_mm": 900.0,
            "angle_deg": 0.0,
        },
        "timing": {
            "approach_s": 2.5,
            "vacuum_s": 1.5,
            "lift_s": 1.5,
            "drape_base_s": 6.0,
            "drape_s_per_m2": 6.0,
            "retract_s": 2.5,
            "team_sync_s": 1.5,
        },
        "safety_distance_mm": 500.0,
        "axes_may_cross": True,
        "team_span_min_mm": 600.0,
    }


def stack_offsets(outlines: list[Polygon], thickness: list[float]) -> list[float]:
    """Mid-plane lift of each ply: the thickest stack of earlier plies under its footprint (STRtree)."""
    tree = shapely.STRtree(outlines)
    tops: list[float] = []
    for k, poly in enumerate(outlines):
        below = [
            tops[j]
            for j in tree.query(poly, predicate="intersects")
            if j < k and outlines[j].intersection(poly).area > 1.0
        ]
        tops.append(max(below, default=0.0) + thickness[k])
    return [t - th / 2 for t, th in zip(tops, thickness, strict=True)]


def _shape(rng: np.random.Generator, kind: str, length_mm: float) -> Polygon:
    """A developed outline (x along the axis, s arc from the crown) of the given kind."""
    if kind == "team":
        if rng.random() < 0.5:  # axial crown strip
            ln, w = rng.uniform(1800, 3200), rng.uniform(300, 700)
            x0 = rng.uniform(0, length_mm - ln)
            s0 = rng.uniform(-250, 250) - w / 2
            return box(x0, s0, x0 + ln, s0 + w)
        arc, w = rng.uniform(1800, 2300), rng.uniform(250, 400)  # hoop strip
        x0 = rng.uniform(0, length_mm - w)
        return box(x0, -arc / 2, x0 + w, arc / 2)
    if kind == "pair":
        ln, w = rng.uniform(800, 1400), rng.uniform(320, 700)
        x0 = rng.uniform(0, length_mm - ln)
        s0 = rng.uniform(-1250, 1250 - w)
        taper = rng.uniform(0, 0.3 * w) if rng.random() < 0.4 else 0.0
        return Polygon([(x0, s0), (x0 + ln, s0 + taper / 2), (x0 + ln, s0 + w - taper / 2), (x0, s0 + w)])
    ln, w = rng.uniform(320, 600), rng.uniform(250, 500)
    x0 = rng.uniform(0, length_mm - ln)
    s0 = rng.uniform(-1250, 1250 - w)
    if rng.random() < 0.25:  # cut corner
        c = 0.4 * min(ln, w)
        return Polygon([(x0, s0), (x0 + ln, s0), (x0 + ln, s0 + w), (x0 + c, s0 + w), (x0, s0 + w - c)])
    return box(x0, s0, x0 + ln, s0 + w)


def _ply_entry(pid: str, k: int, dry: bool, thickness_mm: float) -> dict:
    """A ply's plybook entry (its mesh at meshes/<id>.obj); small air-permeable plies are dry NCF."""
    return {
        "id": pid,
        "sequence": k + 1,
        "material": "dry" if dry else "prepreg",
        "thickness_mm": thickness_mm,
        "mesh": f"meshes/{pid}.obj",
    }


def _book_document(name: str, description: str, tool_doc: dict, entries: list[dict], **extra: dict) -> dict:
    """The plybook manifest of a synthetic book: its two materials, the tool, ``extra`` keys, the plies."""
    return {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "name": name,
        "description": description,
        "cell": "cell.json",
        "materials": {
            "prepreg": {"class": "ud", "air_permeable": False, "areal_weight_gsm": 268},
            "dry": {"class": "ncf", "air_permeable": True, "areal_weight_gsm": 410},
        },
        "tool": tool_doc,
        **extra,
        "plies": entries,
    }


def write_synthetic_plybook(
    n_plies: int,
    out_dir: str | Path,
    seed: int = 0,
    vertices_per_ply: int = 300,
    shape: ToolShape | DrapedShape = ToolShape.HALF_CYLINDER,
) -> Path:
    """Write an ``n_plies`` plybook (+ cell.json, meshes/) into ``out_dir``; returns the manifest path."""
    if shape is DrapedShape.TWISTED_TROUGH:
        return _write_twisted_trough(n_plies, Path(out_dir), seed, vertices_per_ply)
    if shape is not ToolShape.HALF_CYLINDER:
        return _write_developable(n_plies, Path(out_dir), seed, vertices_per_ply, shape)
    out = Path(out_dir)
    rng = np.random.default_rng(seed)
    length = max(4000.0, 4000.0 * n_plies / 23.0)  # the 23-ply sample's density
    kinds = rng.choice(["single", "pair", "team"], size=n_plies, p=[0.4, 0.3, 0.3])
    outlines = [_shape(rng, str(k), length) for k in kinds]
    air = rng.random(n_plies) < 0.04
    thick = [0.26] * n_plies
    offsets = stack_offsets(outlines, thick)
    f = tool.cylinder_mapping(RADIUS_MM, np.array([0.0, 0.0, AXIS_Z_MM]))
    entries = []
    for k, (poly, off) in enumerate(zip(outlines, offsets, strict=True)):
        pid = f"S{k + 1:03d}"
        x0, s0, _x1, _s1 = poly.bounds
        flat = Polygon([(x - x0, s - s0) for x, s in poly.exterior.coords])
        uv, faces = meshing.triangulate_polygon(flat, vertices_per_ply)
        verts = tool.drape(uv, f, np.array([x0, s0]), 0.0, off)
        meshing.write_obj(out / f"meshes/{pid}.obj", verts, faces, uv)
        small = kinds[k] == "single" and abs((s0 + _s1) / 2) < 600
        entries.append(_ply_entry(pid, k, bool(air[k] and small), thick[k]))
    shape_doc = {"type": "half_cylinder", "radius_mm": RADIUS_MM, "length_mm": length}
    book = _book_document(
        f"synthetic-{n_plies}",
        f"synthetic plybook, {n_plies} plies, seed {seed}",
        {"shape": {**shape_doc, "origin_mm": [0.0, 0.0, AXIS_Z_MM]}},
        entries,
    )
    write_json(out / "plybook.json", book)
    write_json(out / "cell.json", cell_document(length))
    return out / "plybook.json"


# --- the developable tools (plate, quarter cylinder, half cone): core/geometry/tool_shapes.py ------------------
EDGE_MARGIN_MM = 40.0  # plies keep this far inside the mould's edges


def _local_shape(rng: np.random.Generator, kind: str) -> Polygon:
    """A ply outline in its own frame (l along the generator, w across), centred on the origin."""
    if kind == "axial":
        ln, w = rng.uniform(1800, 3200), rng.uniform(300, 700)
        pts = [(0, 0), (ln, 0), (ln, w), (0, w)]
    elif kind == "pair":
        ln, w = rng.uniform(800, 1400), rng.uniform(320, 700)
        taper = rng.uniform(0, 0.3 * w) if rng.random() < 0.4 else 0.0
        pts = [(0, 0), (ln, taper / 2), (ln, w - taper / 2), (0, w)]
    else:
        ln, w = rng.uniform(320, 600), rng.uniform(250, 500)
        c = 0.4 * min(ln, w)
        cut = rng.random() < 0.25
        pts = [(0, 0), (ln, 0), (ln, w), (c, w), (0, w - c)] if cut else [(0, 0), (ln, 0), (ln, w), (0, w)]
    p = np.asarray(pts, float)
    return Polygon(p - [ln / 2, w / 2])


@dataclass(frozen=True)
class _Placed:
    outline: Polygon  # developed (mould) coordinates
    direction: float  # of the generator at the ply's centre in the developed plane (rad)
    off_centre_mm: float  # |b - middle of the mould's width| at the centre


def _place(rng: np.random.Generator, kind: str, surf: Developable) -> _Placed:
    """A ply of ``kind`` placed at random on the mould, wholly inside it (redrawn until it fits)."""
    inside = surf.domain().buffer(-EDGE_MARGIN_MM)
    for _attempt in range(200):
        if kind == "hoop":
            w = rng.uniform(250, 400)
            a0 = rng.uniform(0, surf.length_mm - w)
            lo, hi = surf.across(a0 + w / 2)
            mid, usable = (lo + hi) / 2, hi - lo - 2 * EDGE_MARGIN_MM
            arc = min(rng.uniform(1800, 2300), 0.92 * usable)  # as the half cylinder's, within the mould
            poly, direction, off = surf.band(a0, a0 + w, mid - arc / 2, mid + arc / 2), 0.0, 0.0
        else:
            local = _local_shape(rng, kind)
            x0, y0, x1, y1 = local.bounds
            a = rng.uniform(-x0, surf.length_mm - x1)
            lo, hi = surf.across(a)
            mid = (lo + hi) / 2
            if kind == "axial":
                b = mid + rng.uniform(-250, 250)
            else:
                b = rng.uniform(
                    lo - y0 + EDGE_MARGIN_MM, max(lo - y0 + EDGE_MARGIN_MM, hi - y1 - EDGE_MARGIN_MM)
                )
            centre, direction = surf.chart(a, b)
            rot = rotation_2d(direction)
            poly = Polygon(np.asarray(local.exterior.coords) @ rot.T + centre)
            off = abs(b - mid)
        if poly.within(inside):
            return _Placed(poly, direction, off)
    raise ValueError(f"no room for a {kind} ply on a {surf.length_mm:.0f} mm mould")


def _write_developable(n_plies: int, out: Path, seed: int, vertices_per_ply: int, shape: ToolShape) -> Path:
    surf = surface_for(shape, n_plies)
    rng = np.random.default_rng(seed)
    kinds = rng.choice(["single", "pair", "team"], size=n_plies, p=[0.4, 0.3, 0.3])
    kinds = [str(k) if k != "team" else ("axial" if rng.random() < 0.5 else "hoop") for k in kinds]
    placed = [_place(rng, k, surf) for k in kinds]
    air = rng.random(n_plies) < 0.04
    thick = [0.26] * n_plies
    offsets = stack_offsets([p.outline for p in placed], thick)
    tv, tf = surf.mesh()
    meshing.write_obj(out / "meshes/tool.obj", tv, tf, np.zeros((len(tv), 2)), f"{shape.value} mould")
    entries = []
    for k, (pl, off) in enumerate(zip(placed, offsets, strict=True)):
        pid = f"S{k + 1:03d}"
        centre = np.asarray(pl.outline.centroid.coords[0])
        rot = rotation_2d(pl.direction)
        local = (np.asarray(pl.outline.exterior.coords) - centre) @ rot  # into the ply's own frame
        lo = local.min(axis=0)
        uv, faces = meshing.triangulate_polygon(Polygon(local - lo), vertices_per_ply)
        verts, _n = surf.drape(centre + (uv + lo) @ rot.T, off, centre)
        meshing.write_obj(out / f"meshes/{pid}.obj", verts, faces, uv)
        small = kinds[k] == "single" and pl.off_centre_mm < 600
        entries.append(_ply_entry(pid, k, bool(air[k] and small), thick[k]))
    book = _book_document(
        f"synthetic-{shape.value}-{n_plies}",
        f"synthetic plybook on a {shape.value}, {n_plies} plies, seed {seed}",
        {"mesh": "meshes/tool.obj"},
        entries,
        generator={"tool": shape.value, "seed": seed, "surface": surf.to_json()},
    )
    write_json(out / "plybook.json", book)
    write_json(out / "cell.json", cell_for(shape, surf))
    return out / "plybook.json"


def cell_for(shape: ToolShape | DrapedShape, surf: Developable | TwistedTrough) -> dict:
    """The default cell with axes as long as the mould: its rails at y +-2200 mm and 2900 mm reach cover
    every tool here (each ply has an option, checked by the analysis in tests/test_synthetic_tools.py);
    on the twisted trough, made to fit its long courses (tests/test_twisted_trough.py)."""
    if isinstance(surf, TwistedTrough):
        return _cell_for_courses(surf)
    cell = cell_document(surf.length_mm)
    cell["name"] = f"two upright robots on parallel linear axes along a {shape.value} mould"
    return cell


# --- the twisted trough (not developable: its courses are draped by the kinematic net) -----------------
#: lanes of the courses across the trough: arc of their centre lines from the bottom line (mm)
TROUGH_LANES_MM = (-500.0, 0.0, 500.0)
COURSE_WIDTH_MM, COURSE_LENGTH_MM = 500.0, 3750.0
#: net step of the courses' drape (mm): 20 mm keeps a 3.75 m course to a few thousand nodes
COURSE_STEP_MM = 20.0
WOVEN = {"class": "woven", "air_permeable": False, "areal_weight_gsm": 600}


def _write_twisted_trough(n_plies: int, out: Path, seed: int, vertices_per_ply: int) -> Path:
    """Long courses (3.75 m x 0.5 m) in three lanes along a 4 m trough twisted by 60 degrees, layer
    upon layer (course k in lane k mod 3), each started 50..200 mm from the root at random so that the
    layers' ends are staggered; draped from their middle along the lane's centre line by the net."""
    from ..drape.net import drape_outline
    from ..geometry.surface import TriSurface, orient_outward

    surf = TwistedTrough()
    rng = np.random.default_rng(seed)
    tv, tf = surf.mesh()
    meshing.write_obj(out / "meshes/tool.obj", tv, tf, np.zeros((len(tv), 2)), "twisted-trough mould")
    on_tool = TriSurface(*orient_outward(tv, tf), edge_mm=25.0)  # as the plybook loader builds it
    outline = box(0.0, 0.0, COURSE_LENGTH_MM, COURSE_WIDTH_MM)
    centre_uv = np.array([COURSE_LENGTH_MM / 2, COURSE_WIDTH_MM / 2])
    entries = []
    for k in range(n_plies):
        pid = f"S{k + 1:03d}"
        lane = TROUGH_LANES_MM[k % len(TROUGH_LANES_MM)]
        a_mid = rng.uniform(50.0, 200.0) + COURSE_LENGTH_MM / 2
        seed_xyz = surf.point(np.array([a_mid]), np.array([lane]))[0]
        d = drape_outline(
            on_tool,
            outline,
            seed_xyz,
            surf.along(a_mid, lane),
            COURSE_STEP_MM,
            centre_uv,
            0.0,
            vertices_per_ply,
            f"generated course {pid}",
            trim=True,
        )
        if d.trim is not None and d.trim.area_mm2 > 1.0:  # the lanes keep 150 mm inside the rims
            raise ValueError(f"course {pid} leaves the trough ({d.trim.area_mm2:.0f} mm2 trimmed)")
        meshing.write_obj(out / f"meshes/{pid}.obj", d.vertices, d.faces, d.uv)
        entries.append({**_ply_entry(pid, k, False, 0.3), "material": "woven prepreg"})
    book = _book_document(
        f"synthetic-twisted-trough-{n_plies}",
        f"synthetic plybook on a twisted trough, {n_plies} courses, seed {seed}",
        {"mesh": "meshes/tool.obj"},
        entries,
        generator={"tool": DrapedShape.TWISTED_TROUGH.value, "seed": seed, "surface": surf.to_json()},
    )
    book["materials"]["woven prepreg"] = WOVEN
    write_json(out / "plybook.json", book)
    write_json(out / "cell.json", cell_for(DrapedShape.TWISTED_TROUGH, surf))
    return out / "plybook.json"


#: the team grips a course this far in from each end (the analysis' rim placements: a snake's length /2)
COURSE_GRIP_INSET_MM = 300.0
#: the table is longer than a course by this much (a margin at each end)
COURSE_TABLE_MARGIN_MM = 225.0


def _cell_for_courses(surf: TwistedTrough) -> dict:
    """The default cell made to fit courses as long as the mould: a table as long as a course plus a
    margin (its near edge at x = 0, as the default table's), the rails extended back past the table's
    far end, and each robot picking abreast of one end's grip points, where the team holds a course
    (R1 at the far end, R2 at the near end): from the default carriage position the robots' 2900 mm
    reach does not cover the ends of a 3.75 m course (1575 mm along and 2200 mm across to the rail)."""
    cell = cell_document(surf.length_mm)
    cell["name"] = "two upright robots on parallel linear axes along a twisted-trough mould"
    length = COURSE_LENGTH_MM + 2 * COURSE_TABLE_MARGIN_MM
    centre = -length / 2
    cell["table"]["size_mm"] = [length, cell["table"]["size_mm"][1]]
    cell["table"]["center_mm"] = [centre, 0.0]
    back = -length - 300.0  # the rails start behind the table's far end
    grip = COURSE_LENGTH_MM / 2 - COURSE_GRIP_INSET_MM
    for robot, x in zip(cell["robots"], (centre - grip, centre + grip), strict=True):
        robot["axis"]["origin_mm"][0] = back
        robot["axis"]["max_mm"] = surf.length_mm - back
        robot["table_axis_mm"] = x - back
    return cell
