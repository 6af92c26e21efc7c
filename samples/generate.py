"""Regenerate the committed samples: ``.venv/bin/python samples/generate.py`` (writes samples/semicylinder, samples/dome).

semicylinder: a fuselage-section mould (half cylinder R 1000 mm, 4000 mm long, crown at z 1800 mm) with
23 plies in developed coordinates (x along the axis, s = arc length from the crown, +s towards +Y).
dome: a spherical cap (R 1500 mm) with a flat flange, so doubly curved plies need the conformal gripper.
Each ply mesh is an OBJ whose UV is the flat pattern in mm; stacked plies are lifted by the thickness of
the plies below them, so the draped shapes carry the stacking geometrically as well as by sequence.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from plyteam.core.geometry import meshing, tool
from plyteam.core.synthetic.books import cell_document, stack_offsets
from shapely.geometry import Polygon, box

ROOT = Path(__file__).resolve().parent
R, LENGTH, AXIS_Z = 1000.0, 4000.0, 800.0
PREPREG = {"name": "UD T700/M21 prepreg", "class": "ud", "air_permeable": False, "areal_weight_gsm": 268}
FABRIC = {
    "name": "T300 5HS fabric prepreg",
    "class": "woven",
    "air_permeable": False,
    "areal_weight_gsm": 370,
}
DRY = {
    "name": "Dry carbon NCF +-45 (air-permeable)",
    "class": "ncf",
    "air_permeable": True,
    "areal_weight_gsm": 410,
}
THICK = {PREPREG["name"]: 0.26, FABRIC["name"]: 0.37, DRY["name"]: 0.45}


def rect(x0: float, x1: float, s0: float, s1: float) -> Polygon:
    return box(x0, s0, x1, s1)


def trapezoid(x0: float, x1: float, a: tuple[float, float], b: tuple[float, float]) -> Polygon:
    return Polygon([(x0, a[0]), (x1, b[0]), (x1, b[1]), (x0, a[1])])


def mirror(p: Polygon) -> Polygon:
    return Polygon([(x, -s) for x, s in p.exterior.coords][::-1])


def octagon(cx: float, cs: float, r: float) -> Polygon:
    t = np.radians(22.5 + 45 * np.arange(8))
    return Polygon(np.column_stack([cx + r * np.cos(t), cs + r * np.sin(t)]))


def semicylinder_plies() -> list[tuple[str, Polygon, dict]]:
    """(id, developed outline, material) in plybook order; comments say what each ply exercises."""
    side = trapezoid(500, 1700, (600, 1300), (650, 1250))
    aft_side = rect(2100, 3300, 650, 1300)
    doubler = rect(900, 1400, 800, 1100)
    strip = rect(1000, 2600, 900, 1150)
    fwd = trapezoid(2200, 3200, (450, 950), (500, 1000))
    corner = Polygon([(3500, 700), (3900, 700), (3900, 1100), (3650, 1100), (3500, 950)])
    l_shape = Polygon([(2300, -350), (3200, -350), (3200, 350), (2950, 350), (2950, -100), (2300, -100)])
    return [
        ("P01", rect(200, 3400, -400, 400), PREPREG),  # crown base ply, 3200 mm long: robots must team
        ("P02", side, PREPREG),
        ("P03", mirror(side), PREPREG),  # symmetric side panels (trapezoids)
        ("P04", aft_side, PREPREG),
        ("P05", mirror(aft_side), PREPREG),
        ("P06", rect(1600, 1900, -1200, 1200), FABRIC),  # hoop strip, 2400 mm round the section: team
        ("P07", rect(800, 1200, -200, 200), PREPREG),  # small square: one gripper
        ("P08", doubler, PREPREG),
        ("P09", mirror(doubler), PREPREG),  # small doublers, symmetric
        ("P10", trapezoid(2300, 3200, (-350, 350), (-200, 200)), PREPREG),  # tapered crown ply: two grippers
        ("P11", Polygon([(3300, -300), (3800, 0), (3300, 300)]), PREPREG),  # triangle
        ("P12", l_shape, FABRIC),  # L-shaped reinforcement
        ("P13", rect(1500, 2000, -200, 200), DRY),  # air-permeable: needle gripper only
        ("P14", rect(600, 2000, -500, 500), FABRIC),  # large crown ply over the hoop strip
        ("P15", strip, PREPREG),
        ("P16", mirror(strip), PREPREG),  # long side strips, one robot's span
        ("P17", octagon(2850, 0, 250), PREPREG),  # round patch
        ("P18", rect(400, 3600, -300, 300), PREPREG),  # crown cover ply: team
        ("P19", fwd, PREPREG),
        ("P20", mirror(fwd), PREPREG),
        ("P21", rect(2700, 3000, -1000, 1000), FABRIC),  # second hoop strip: team
        ("P22", corner, PREPREG),
        ("P23", mirror(corner), PREPREG),  # non-rectangular corner doublers
    ]


def write_semicylinder(out: Path) -> None:
    plies = semicylinder_plies()
    outlines = [p for _i, p, _m in plies]
    thick = [THICK[m["name"]] for _i, _p, m in plies]
    offsets = stack_offsets(outlines, thick)
    shape = {"type": "half_cylinder", "radius_mm": R, "length_mm": LENGTH, "origin_mm": [0.0, 0.0, AXIS_Z]}
    f = tool.cylinder_mapping(R, np.array(shape["origin_mm"]))
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    entries = []
    for (pid, poly, mat), th, off in zip(plies, thick, offsets, strict=True):
        x0, s0, _x1, _s1 = poly.bounds
        flat = Polygon([(x - x0, s - s0) for x, s in poly.exterior.coords])  # flat pattern from (0, 0)
        entry = {"id": pid, "sequence": len(entries) + 1, "material": mat["name"], "thickness_mm": th}
        if pid == "P07":  # written by hand: outline + parametric mapping onto the tool
            entry |= {
                "outline": [list(map(float, c)) for c in flat.exterior.coords[:-1]],
                "mapping": {"type": "cylinder", "x_mm": x0, "arc_mm": s0, "offset_mm": round(off, 3)},
            }
        else:
            uv, faces = meshing.triangulate_polygon(flat, 900)
            verts = tool.drape(uv, f, np.array([x0, s0]), 0.0, off)
            name = f"meshes/{pid}.obj"
            meshing.write_obj(
                out / name,
                verts,
                faces,
                uv,
                f"plyteam sample ply {pid}: v = draped (world mm), vt = flat pattern (mm)",
            )
            entry["mesh"] = name
        entries.append(entry)
    book = {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "name": "semicylinder",
        "description": "Fuselage-section demonstrator: half-cylinder mould R 1000 mm x 4000 mm, 23 plies.",
        "cell": "cell.json",
        "materials": {m["name"]: {k: v for k, v in m.items() if k != "name"} for m in (PREPREG, FABRIC, DRY)},
        "tool": {"shape": shape},
        "plies": entries,
    }
    (out / "plybook.json").write_text(json.dumps(book, indent=2) + "\n")
    (out / "cell.json").write_text(json.dumps(cell_document(LENGTH), indent=2) + "\n")


# --- dome: spherical cap (doubly curved) with a flat flange ------------------------------------------
SPHERE_R, CAP_ARC, FLANGE_OUT = 1500.0, 1000.0, 1400.0
DOME_CENTER = np.array([1500.0, 0.0, 0.0])  # top of the cap at z = 1500


def dome_tool() -> tuple[np.ndarray, np.ndarray]:
    rim_r = SPHERE_R * np.sin(CAP_ARC / SPHERE_R)
    rim_z = DOME_CENTER[2] + SPHERE_R * np.cos(CAP_ARC / SPHERE_R)
    rings = np.concatenate([np.linspace(0, CAP_ARC, 21)[1:], np.linspace(rim_r, FLANGE_OUT, 6)[1:]])
    phis = np.linspace(0, 2 * np.pi, 73)[:-1]
    verts = [DOME_CENTER + [0, 0, SPHERE_R]]
    for k, r in enumerate(rings):
        for phi in phis:
            if k < 20:
                a = r / SPHERE_R
                verts.append(
                    DOME_CENTER
                    + SPHERE_R * np.array([np.sin(a) * np.cos(phi), np.sin(a) * np.sin(phi), np.cos(a)])
                )
            else:
                verts.append(np.array([DOME_CENTER[0] + r * np.cos(phi), r * np.sin(phi), rim_z]))
    verts = np.array(verts)
    m = len(phis)
    faces = [[0, 1 + j, 1 + (j + 1) % m] for j in range(m)]
    for k in range(len(rings) - 1):
        for j in range(m):
            a, b = 1 + k * m + j, 1 + k * m + (j + 1) % m
            c, d = a + m, b + m
            faces += [[a, c, d], [a, d, b]]
    return verts, np.array(faces)


def flange_mapping(rim_r: float, rim_z: float) -> tool.Mapping:
    """A flange segment's flat pattern (plane coordinates about the dome's axis) laid on the tool: flat on
    the flange beyond the rim, and its inner strip turned up the cap (arc length in from the rim kept),
    as a drape of it would lie, rather than carried on in the flange's plane into the mould."""
    sph = tool.sphere_mapping(SPHERE_R, DOME_CENTER)

    def f(xy: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
        r = np.hypot(xy[:, 0], xy[:, 1])
        p = np.column_stack([DOME_CENTER[0] + xy[:, 0], xy[:, 1], np.full(len(xy), rim_z + offset)])
        n = np.tile([0.0, 0.0, 1.0], (len(xy), 1))
        cap = r < rim_r
        if cap.any():
            arc = CAP_ARC - (rim_r - r[cap])
            p[cap], n[cap] = sph(xy[cap] * (arc / r[cap])[:, None], offset)
        return p, n

    return f


def sector(r0: float, r1: float, a0: float, a1: float, n: int = 24) -> Polygon:
    t = np.radians(np.linspace(a0, a1, n))
    outer = np.column_stack([r1 * np.cos(t), r1 * np.sin(t)])
    inner = np.column_stack([r0 * np.cos(t[::-1]), r0 * np.sin(t[::-1])])
    return Polygon(np.vstack([outer, inner]))


def write_dome(out: Path) -> None:
    rim_r = SPHERE_R * np.sin(CAP_ARC / SPHERE_R)
    rim_z = DOME_CENTER[2] + SPHERE_R * np.cos(CAP_ARC / SPHERE_R)
    sph = tool.sphere_mapping(SPHERE_R, DOME_CENTER)
    flange = flange_mapping(rim_r, rim_z)
    plies: list[tuple[str, Polygon, str]] = []
    for k, a in enumerate((0, 60, 120, 180, 240, 300)):  # flange segments, touching edge to edge
        plies.append((f"F{k + 1}", sector(rim_r - 30, FLANGE_OUT - 20, a, a + 60), "flange"))
    for k, a in enumerate((45, 135, 225, 315)):  # gores on the cap, overlapping each other by 10 deg
        plies.append((f"G{k + 1}", sector(250, CAP_ARC - 10, a - 50, a + 50), "sphere"))
    t = np.radians(np.arange(0, 360, 15))
    plies.append(("C1", Polygon(np.column_stack([320 * np.cos(t), 320 * np.sin(t)])), "sphere"))  # crown cap
    outlines = [p for _i, p, _k in plies]
    offsets = stack_offsets(outlines, [0.26] * len(plies))
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    tv, tf = dome_tool()
    meshing.write_obj(out / "meshes/tool.obj", tv, tf, np.zeros((len(tv), 2)), "dome mould (no UV needed)")
    entries = []
    for (pid, poly, kind), off in zip(plies, offsets, strict=True):
        x0, y0, _x1, _y1 = poly.bounds
        flat = Polygon([(x - x0, y - y0) for x, y in poly.exterior.coords])
        uv, faces = meshing.triangulate_polygon(flat, 700)
        verts = tool.drape(uv, sph if kind == "sphere" else flange, np.array([x0, y0]), 0.0, off)
        meshing.write_obj(out / f"meshes/{pid}.obj", verts, faces, uv, f"plyteam dome sample ply {pid}")
        entries.append(
            {
                "id": pid,
                "sequence": len(entries) + 1,
                "material": PREPREG["name"],
                "thickness_mm": 0.26,
                "mesh": f"meshes/{pid}.obj",
            }
        )
    book = {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "name": "dome",
        "description": "Spherical cap R 1500 mm with a flat flange: flat plies take snakes, cap plies the "
        "conformal gripper.",
        "cell": "cell.json",
        "materials": {PREPREG["name"]: {k: v for k, v in PREPREG.items() if k != "name"}},
        "tool": {"mesh": "meshes/tool.obj"},
        "plies": entries,
    }
    cell = cell_document(LENGTH, needle=False)
    cell["name"] = "two robots with snake and conformal grippers"
    cell["comment"] = (
        "As the semicylinder cell, but each robot also carries two conformal (doubly curved) "
        "pads on its tool changer; no needle gripper."
    )
    for r in cell["robots"]:
        rid = r["id"]
        r["grippers"] = r["grippers"][:2] + [
            {"id": f"{rid}.G3", "type": "conformal", "mount": "changer left"},
            {"id": f"{rid}.G4", "type": "conformal", "mount": "changer right"},
        ]
    (out / "plybook.json").write_text(json.dumps(book, indent=2) + "\n")
    (out / "cell.json").write_text(json.dumps(cell, indent=2) + "\n")


if __name__ == "__main__":
    write_semicylinder(ROOT / "semicylinder")
    write_dome(ROOT / "dome")
    print(f"wrote {ROOT / 'semicylinder'} and {ROOT / 'dome'}")
