"""Hand-made plybooks for the analysis tests: plies as outline + cylinder mapping on the sample mould.

Mould: half cylinder R 1000 mm, 4000 mm long, axis at z = 800 (crown z = 1800). Cell: the default
two-robot cell (R1 rail at y = -2200, R2 at y = +2200, reach 2900, snakes 150 x 600, span 300..1500,
R2 also a needle gripper).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from plyteam.core.geometry import meshing
from plyteam.core.synthetic.books import cell_document

R, Z_AXIS = 1000.0, 800.0
TOOL = {
    "shape": {"type": "half_cylinder", "radius_mm": R, "length_mm": 4000.0, "origin_mm": [0.0, 0.0, Z_AXIS]}
}
PREPREG = {"name": "prepreg", "class": "ud", "air_permeable": False, "areal_weight_gsm": 268}
DRY = {"name": "dry fabric", "class": "ncf", "air_permeable": True, "areal_weight_gsm": 410}


def rect_ply(
    pid: str,
    seq: int,
    x: float,
    s: float,
    length: float,
    width: float,
    material: dict | None = None,
    offset: float = 0.0,
    n: int = 300,
) -> dict:
    """A length (along X) x width (round the arc) rectangle whose flat corner (0, 0) lies at (x, s)."""
    return {
        "id": pid,
        "sequence": seq,
        "material": material or PREPREG,
        "thickness_mm": 0.25,
        "outline": [[0, 0], [length, 0], [length, width], [0, width]],
        "mapping": {"type": "cylinder", "x_mm": x, "arc_mm": s, "offset_mm": offset},
        "mesh_vertices": n,
    }


def crown_strip(pid: str, seq: int, x: float, length: float, width: float, offset: float = 0.0) -> dict:
    """A length (along X) x width (round the arc) rectangle centred on a cylinder's crown, meshed at
    ~25 mm triangles so that the mesh follows the arc."""
    return {
        "id": pid,
        "sequence": seq,
        "material": PREPREG,
        "thickness_mm": 0.25,
        "outline": [[0, 0], [length, 0], [length, width], [0, width]],
        "mapping": {"type": "cylinder", "x_mm": x, "arc_mm": -width / 2, "offset_mm": offset},
        "mesh_vertices": int(length * width / 600),
    }


def write_book(folder: Path, plies: list[dict], cell: dict | None = None, **extra) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    doc = {
        "format": "plyteam.plybook/1",
        "units": "mm",
        "name": folder.name,
        "tool": TOOL,
        "plies": plies,
    } | extra
    (folder / "plybook.json").write_text(json.dumps(doc))
    (folder / "cell.json").write_text(json.dumps(cell or cell_document(4000.0)))
    return folder / "plybook.json"


def cylinder_point(x: np.ndarray, s: np.ndarray, offset: np.ndarray | float = 0.0) -> np.ndarray:
    r = R + np.asarray(offset)
    return np.column_stack([x, r * np.sin(s / R), Z_AXIS + r * np.cos(s / R)])


def write_mesh_ply(path: Path, outline: list[tuple[float, float]], offset_of_x, n: int = 600) -> None:
    """OBJ of a ply draped on the crown with a position-dependent lift ``offset_of_x(x)`` (mm)."""
    from shapely.geometry import Polygon

    uv, faces = meshing.triangulate_polygon(Polygon(outline), n)
    verts = cylinder_point(uv[:, 0], uv[:, 1], offset_of_x(uv[:, 0]))
    meshing.write_obj(path, verts, faces, uv)


def write_woven(folder: Path) -> Path:
    """Three plies woven into each other, X over Y, Y over Z, Z over X, told by their surface offsets.

    Constant offsets always stack consistently, so each ply's lift ramps along X: X rises from 1 to 3 mm
    towards Y, Y from 1 to 3 mm towards Z's far leg, Z falls from 3 to 1 mm away from X.
    """
    (folder / "meshes").mkdir(parents=True)

    def ramp(lo, hi, x0, x1):
        return lambda x: np.interp(x, [x0, x1], [lo, hi])

    write_mesh_ply(folder / "meshes/X.obj", [(0, 0), (1000, 0), (1000, 300), (0, 300)], ramp(1, 3, 200, 800))
    write_mesh_ply(
        folder / "meshes/Y.obj", [(800, 0), (1800, 0), (1800, 300), (800, 300)], ramp(1, 3, 1000, 1600)
    )
    write_mesh_ply(
        folder / "meshes/Z.obj",
        [(0, 0), (200, 0), (200, 300), (1600, 300), (1600, 0), (1800, 0), (1800, 700), (0, 700)],
        ramp(3, 1, 200, 1600),
        n=900,
    )
    plies = [
        {
            "id": k,
            "sequence": n,
            "material": {"name": "prepreg"},
            "thickness_mm": 0.25,
            "mesh": f"meshes/{k}.obj",
        }
        for n, k in enumerate("XYZ", 1)
    ]
    return write_book(folder, plies, stacking="offset")
