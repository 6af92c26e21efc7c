"""Plybook loading: the JSON manifest, the tool, and every ply's draped mesh with its flat pattern.

The format is documented in docs/plybook.md. Each ply's mesh is the draped 3D shape whose UV
coordinates are the flat pattern in mm, so the mesh itself maps a gripping point on the cut piece to
its dropping point in the tool. Everything is converted to millimetres on load.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from ..base import validation
from ..base.errors import InputError
from ..base.validation import MAX_LENGTH_MM, confined
from ..geometry import meshing, tool
from ..geometry.sides import check_sides
from .frames import IDENTITY, Frame, parse_transform
from .outline import check_outline, parse_outline

FORMAT = "plyteam.plybook/1"
UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".stl", ".off")
MAX_PLIES = 500
MAX_MESH_VERTICES = 200_000  # per mesh file (a 390k-vertex ply took 49 s and 3 GB before)
#: Mesh vertices of all plies together, kept so any plybook is analysed within ~30 s and ~1 GB on 2
#: cores (docs/performance.md, bounds): a vertex read from a mesh file costs about twice one meshed
#: from an outline (parsing, projection onto the tool for the side check), so each has its own budget.
MAX_OUTLINE_VERTICES = 400_000
MAX_FILE_VERTICES = 200_000
MESH_VERTICES = (16, 20_000)  # 'mesh_vertices' of an outline ply
MAX_THICKNESS_MM = 50.0
MAX_GSM = 10_000.0
#: the keys each object of a plybook may carry (docs/plybook.md); any other is refused with the nearest named.
#: ``generator`` records how a synthetic book was made (core/synthetic); plyteam does not read it.
PLYBOOK_KEYS = frozenset(
    {
        "format",
        "units",
        "name",
        "materials",
        "tool",
        "transform",
        "plies",
        "lift",
        "cell",
        "stacking",
        "generator",
    }
)
TOOL_KEYS = frozenset({"mesh", "shape"})
SHAPE_KEYS = frozenset({"type", "radius_mm", "length_mm", "origin_mm"})
MATERIAL_KEYS = frozenset(
    {
        "name",
        "air_permeable",
        "areal_weight_gsm",
        "class",
        "locking_angle_deg",
        "bending_length_mm",
        "flexural_rigidity_Nm",
        "shear",
    }
)
PLY_KEYS = frozenset(
    {
        "id",
        "sequence",
        "material",
        "thickness_mm",
        "mesh",
        "flip_uv",
        "outline",
        "holes",
        "mapping",
        "mesh_vertices",
        "drape",
        "table_turn_deg",
    }
)


@dataclass(frozen=True)
class Material:
    name: str
    air_permeable: bool
    areal_weight_gsm: float
    drape_class: str = "woven"  # sets the default locking angle (core.drape.net.LOCKING_ANGLE_DEG)
    locking_angle_deg: float = 40.0  # shear beyond which the fabric wrinkles
    # the cloth simulation's fields (core/inputs/materials.py): None = the class default; the simulation
    # needs the class given explicitly (class_given), planning does not
    class_given: bool = False
    bending_length_mm: float | None = None  # Peirce / ASTM D1388 (or from flexural_rigidity_Nm)
    shear: float | None = None  # relative in-plane shear stiffness 0..1


@dataclass(frozen=True, eq=False)
class Tool:
    """The mould: a triangle mesh in world mm, plus its parametric description when it has one."""

    vertices: np.ndarray
    faces: np.ndarray
    shape: dict[str, Any] | None
    source: str


@dataclass(frozen=True, eq=False)
class Ply:
    """One cut piece: draped mesh (world mm) with per-vertex flat-pattern UV (mm)."""

    id: str
    sequence: int
    material: Material
    thickness_mm: float
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    outline: Polygon
    source: str
    boundary: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # outer-ring vertex loop
    holes: tuple[np.ndarray, ...] = ()  # vertex loops of cut-outs
    shear_deg: np.ndarray | None = None  # per face, when plyteam draped the ply (core.drape.net)
    #: how the flat pattern lies on the pick table, turned 0 or 180 degrees from the table layout;
    #: None: the analysis chooses from the drop (core.analysis.table_turn)
    table_turn_deg: float | None = None

    @property
    def boundary_vertices(self) -> np.ndarray:
        return np.concatenate([self.boundary, *self.holes]) if self.holes else self.boundary


@dataclass(frozen=True, eq=False)
class Plybook:
    name: str
    path: Path
    tool: Tool
    plies: tuple[Ply, ...]
    default_cell: Path | None
    stacking: str = "sequence"  # how the analysis decides which of two overlapping plies is on top
    #: the tool's working side refined for draping (``core.geometry.surface.TriSurface``), built once by the
    #: loader
    surface: Any = field(default=None, compare=False, repr=False)

    def ply(self, ply_id: str) -> Ply:
        for p in self.plies:
            if p.id == ply_id:
                return p
        raise KeyError(ply_id)


def read_json(path: Path, what: str) -> dict[str, Any]:
    """The JSON object in ``path``; every failure names the ``what`` (plybook, cell) and the file."""
    return validation.read_json(path, what)


def load_plybook(path: str | Path) -> Plybook:
    """Load and validate a plybook manifest; raises InputError naming the file/ply on bad input."""
    path = Path(path)
    doc = read_json(path, "plybook")
    where = f"plybook {path}"
    validation.known_keys(doc, PLYBOOK_KEYS, where)
    fmt = doc.get("format", FORMAT)
    if fmt != FORMAT:
        raise InputError(f"{where}: unsupported format {validation._show(fmt)} (expected {FORMAT!r})")
    units = doc.get("units")
    if not isinstance(units, str) or units not in UNITS:
        raise InputError(f"{where}: unknown units {validation._show(units)} (use one of {', '.join(UNITS)})")
    scale = UNITS[units]
    base = path.parent
    materials = doc.get("materials", {})
    if not isinstance(materials, dict):
        raise InputError(f"{where}: 'materials' must be an object of name -> material")
    for mname, mdoc in materials.items():
        validation.ident(mname, f"{where}: materials", "a material name")
        if not isinstance(mdoc, dict):
            raise InputError(f"{where}: material {mname}: must be an object, not {validation._show(mdoc)}")
        _material(mname, materials, where)  # every entry is checked, also one no ply uses

    tool_doc = doc.get("tool")
    if not isinstance(tool_doc, dict):
        raise InputError(f"{where}: 'tool' must be an object with 'mesh' and/or 'shape'")
    validation.known_keys(tool_doc, TOOL_KEYS, f"{where}: tool")
    frame = parse_transform(doc.get("transform"), where)
    the_tool = _load_tool(tool_doc, base, scale, where, frame)

    plies_doc = validation.array(doc, "plies", where, min_len=1, max_len=MAX_PLIES)
    plies: list[Ply] = []
    ids: set[str] = set()
    seqs: dict[int, str] = {}
    asked = sum(
        pd.get("mesh_vertices", 600)
        for pd in plies_doc
        if isinstance(pd, dict)
        and "outline" in pd
        and validation.is_number(pd.get("mesh_vertices", 600))
        and MESH_VERTICES[0] <= pd.get("mesh_vertices", 600) <= MESH_VERTICES[1]
    )
    if asked > MAX_OUTLINE_VERTICES:
        raise InputError(
            f"{where}: the outline plies ask for {asked:.0f} mesh vertices in all, over the limit of "
            f"{MAX_OUTLINE_VERTICES} for one plybook (lower 'mesh_vertices')"
        )
    totals = {"outline": 0, "file": 0}
    drape_surface = _lazy_drape_surface(the_tool)
    for k, pd in enumerate(plies_doc):
        ply = _load_ply(pd, k, base, scale, materials, the_tool.shape, where, frame, drape_surface)
        kind = "file" if "mesh" in pd else "outline"
        totals[kind] += len(ply.vertices)
        limit = MAX_FILE_VERTICES if kind == "file" else MAX_OUTLINE_VERTICES
        if totals[kind] > limit:
            what = "mesh files" if kind == "file" else "outline plies"
            raise InputError(
                f"{where}: the {what} up to ply {ply.id} have {totals[kind]} vertices, over the limit "
                f"of {limit} for one plybook ({'decimate the meshes' if kind == 'file' else 'lower mesh_vertices'})"
            )
        _check_extent(ply, the_tool, f"{where}: ply {ply.id}")
        if ply.id in ids:
            raise InputError(f"{where}: ply id {ply.id} is used twice")
        if ply.sequence in seqs:
            raise InputError(
                f"{where}: plies {seqs[ply.sequence]} and {ply.id} share sequence {ply.sequence}"
            )
        ids.add(ply.id)
        seqs[ply.sequence] = ply.id
        plies.append(ply)

    check_sides(drape_surface(), plies, where)
    lift = validation.choice(doc, "lift", ("auto", "none"), where, "auto")
    if lift == "auto" and len(plies) > 1:
        from ..geometry.lift import lift_plies

        plies = list(lift_plies(plies, drape_surface()))
    cell = doc.get("cell")
    if cell is not None:
        default_cell = confined(base, cell, where, "cell")
    else:
        default_cell = base / "cell.json"
        if not default_cell.exists():
            default_cell = None
    name = (
        validation.text(doc, "name", where, None, 200) if doc.get("name") else (path.parent.name or path.stem)
    )
    stacking = validation.choice(doc, "stacking", ("sequence", "offset"), where, "sequence")
    return Plybook(str(name), path, the_tool, tuple(plies), default_cell, stacking, drape_surface())


def _load_tool(td: dict[str, Any], base: Path, scale: float, where: str, frame: Frame = IDENTITY) -> Tool:
    shape = td.get("shape")
    if shape is not None and not isinstance(shape, dict):
        raise InputError(f"{where}: tool 'shape' must be an object")
    if shape is not None:
        validation.known_keys(shape, SHAPE_KEYS, f"{where}: tool shape")
    if "mesh" in td:
        mesh_path = confined(base, td["mesh"], f"{where}: tool", "mesh")
        from .cad import BREP_SUFFIXES, read_brep

        if mesh_path.suffix.lower() in BREP_SUFFIXES:  # STEP/IGES: OpenCASCADE reads its own unit (-> mm)
            validation.check_file(mesh_path, f"{where}: tool CAD file", validation.MAX_MESH_BYTES)
            verts, faces = read_brep(mesh_path, f"{where}: tool")
            verts = frame.points(verts)
        else:
            verts, faces, _uv = _read_mesh(mesh_path, f"{where}: tool", need_uv=False)
            verts = frame.points(verts * scale)
        if np.abs(verts).max() > 10 * MAX_LENGTH_MM:
            raise InputError(
                f"{where}: tool mesh {mesh_path.name} reaches beyond {10 * MAX_LENGTH_MM:g} mm "
                "(check the plybook's 'units')"
            )
        return Tool(verts, faces, shape, str(mesh_path))
    if shape is None:
        raise InputError(f"{where}: tool needs a 'mesh' file or a parametric 'shape'")
    verts, faces = tool.tool_mesh(shape, f"{where}: tool")
    return Tool(verts, faces, shape, "shape")


def _material(md: Any, materials: dict[str, Any], where: str) -> Material:
    if isinstance(md, str):
        if md not in materials:
            raise InputError(f"{where}: material {md!r} is not in the plybook's 'materials'")
        md = {"name": md, **materials[md]}
    if isinstance(md, dict):
        validation.known_keys(
            md, MATERIAL_KEYS, f"{where}: material {validation.label(md, 'name', '(no name)')}"
        )
    if not isinstance(md, dict) or not isinstance(md.get("name"), str):
        raise InputError(f"{where}: 'material' must be a name or an object with 'name'")
    name = validation.ident(md["name"], f"{where}: material", "'name'")
    air = validation.boolean(md, "air_permeable", f"{where}: material {name}", False)
    gsm = validation.number(
        md, "areal_weight_gsm", f"{where}: material {name}", 0.0, lo=0.0, hi=MAX_GSM, unit="g/m2"
    )
    from ..drape.net import LOCKING_ANGLE_DEG

    cls = md.get("class", "woven")
    if (
        not isinstance(cls, str) or cls not in LOCKING_ANGLE_DEG
    ):  # a list or object is no class (nor hashable)
        raise InputError(
            f"{where}: material {name}: 'class' must be one of {', '.join(LOCKING_ANGLE_DEG)}, "
            f"not {validation._show(cls)}"
        )
    lock = validation.number(
        md,
        "locking_angle_deg",
        f"{where}: material {name}",
        LOCKING_ANGLE_DEG[cls],
        lo=0.0,
        hi=90.0,
        lo_open=True,
        unit="deg",
    )
    if lock >= 90.0:
        raise InputError(f"{where}: material {name}: 'locking_angle_deg' must be below 90 deg, not {lock:g}")
    return Material(
        name, air, gsm, cls, lock, "class" in md, *_drape_fields(md, gsm, f"{where}: material {name}")
    )


def _drape_fields(md: dict[str, Any], gsm: float, where: str) -> tuple[float | None, float | None]:
    """Bending length (mm) and shear of a material for the cloth, checked where they enter (docs/plybook.md)."""
    from ..drape.mechanics import bending_length_m

    def positive(key: str, unit: str) -> float | None:
        if md.get(key) is None:
            return None
        return validation.number(md, key, where, lo=0.0, hi=1e6, lo_open=True, unit=unit)

    c_mm, rigidity = positive("bending_length_mm", "mm"), positive("flexural_rigidity_Nm", "N m")
    if c_mm is not None and rigidity is not None:
        raise InputError(f"{where}: give 'bending_length_mm' or 'flexural_rigidity_Nm', not both")
    if rigidity is not None:
        if not gsm > 0:
            raise InputError(
                f"{where}: 'flexural_rigidity_Nm' needs 'areal_weight_gsm' to give a bending length"
            )
        c_mm = 1000.0 * bending_length_m(rigidity, gsm)
    shear = (
        None if md.get("shear") is None else validation.number(md, "shear", where, lo=0.0, hi=1.0, unit="")
    )
    return c_mm, shear


def _load_ply(
    pd: Any,
    k: int,
    base: Path,
    scale: float,
    materials: dict[str, Any],
    tool_shape: dict[str, Any] | None,
    book: str,
    frame: Frame = IDENTITY,
    drape_surface: Any = None,
) -> Ply:
    if not isinstance(pd, dict):
        raise InputError(f"{book}: plies[{k}] must be an object")
    validation.known_keys(pd, PLY_KEYS, f"{book}: ply {validation.label(pd, 'id', f'plies[{k}]')}")
    pid = validation.ident(pd.get("id"), f"{book}: plies[{k}]", "'id'")
    where = f"{book}: ply {pid}"
    seq = validation.integer(pd, "sequence", where, k + 1, lo=0, hi=1_000_000)
    material = _material(pd.get("material"), materials, where)
    thick = validation.number(pd, "thickness_mm", where, 0.25, lo=0.0, hi=MAX_THICKNESS_MM, unit="mm")
    turn = _table_turn(pd, where)

    if "mesh" in pd:
        mesh_path = confined(base, pd["mesh"], where, "mesh")
        verts, faces, uv = _read_mesh(mesh_path, where, need_uv=True)
        verts, uv = frame.points(verts * scale), uv * scale
        if validation.boolean(
            pd, "flip_uv", where, False
        ):  # the export is seen from the mould side: mirror it to the side the gripper touches
            uv = uv * np.array([-1.0, 1.0])
        areas = meshing.signed_uv_areas(uv, faces)
        if np.all(areas <= 0) and np.any(areas < 0):  # UV wound clockwise: flip to the project's convention
            faces = faces[:, [0, 2, 1]]
            areas = -areas
        if np.all(np.abs(areas) < 1e-12):
            raise InputError(f"{where}: flat pattern (UV) of {mesh_path.name} has zero area")
        outline, loop, holes = meshing.outline_loops(uv, faces)
        check_outline(outline, f"{where}: flat pattern of {mesh_path.name}")
        _check_flat_pattern(uv, faces, areas, verts, outline, f"{where}: flat pattern of {mesh_path.name}")
        source = str(mesh_path)
    elif "outline" in pd:
        outline = parse_outline(pd["outline"], scale, where, pd.get("holes", []))
        if "mapping" not in pd:
            raise InputError(f"{where}: a ply given by 'outline' needs a 'mapping' onto the tool")
        f, start, angle, offset = tool.ply_mapping(pd["mapping"], tool_shape, where)
        n = validation.integer(pd, "mesh_vertices", where, 600, lo=MESH_VERTICES[0], hi=MESH_VERTICES[1])
        uv, faces = meshing.triangulate_polygon(outline, n)
        verts = tool.drape(uv, f, start, angle, offset)
        outline, loop, holes = meshing.outline_loops(uv, faces)
        source = "outline+mapping"
    elif "drape" in pd:
        from ..drape.spec import drape_ply

        d = drape_ply(
            pd["drape"], drape_surface(), base, scale, frame, where, int(pd.get("mesh_vertices", 1500))
        )
        verts, faces, uv = d.vertices, d.faces, d.uv
        outline, loop, holes = meshing.outline_loops(uv, faces)
        return Ply(
            pid,
            seq,
            material,
            float(thick),
            verts,
            faces,
            uv,
            outline,
            "drape",
            loop,
            holes,
            d.shear_deg,
            turn,
        )
    else:
        raise InputError(f"{where}: needs a 'mesh' file or an 'outline' with a 'mapping' (or a 'drape')")
    if not (np.all(np.isfinite(verts)) and np.all(np.abs(verts) <= 10 * MAX_LENGTH_MM)):
        raise InputError(
            f"{where}: the draped ply lies beyond {10 * MAX_LENGTH_MM:g} mm or is not finite "
            "(check 'units' and the mapping)"
        )
    return Ply(
        pid, seq, material, float(thick), verts, faces, uv, outline, source, loop, holes, table_turn_deg=turn
    )


def _table_turn(pd: dict[str, Any], where: str) -> float | None:
    """The ply's optional ``table_turn_deg``: 0 or 180 (the flat pattern turned end for end on the table)."""
    if "table_turn_deg" not in pd:
        return None
    v = validation.number(pd, "table_turn_deg", where, lo=-360.0, hi=360.0, unit="deg")
    if v % 360.0 not in (0.0, 180.0):
        raise InputError(f"{where}: 'table_turn_deg' must be 0 or 180, not {v:g}")
    return float(v % 360.0)


def _check_extent(ply: Ply, the_tool: Tool, where: str) -> None:
    """A ply larger than its tool cannot be laid on it (this also bounds all later work on the ply)."""
    lo, hi = the_tool.vertices.min(axis=0), the_tool.vertices.max(axis=0)
    extent = float(np.linalg.norm(hi - lo))
    x0, y0, x1, y1 = ply.outline.bounds
    span = float(np.hypot(x1 - x0, y1 - y0))
    if span > 2.0 * extent + 100.0:
        raise InputError(
            f"{where}: the flat pattern spans {span:.0f} mm, more than twice the tool's extent "
            f"({extent:.0f} mm); check the plybook's 'units'"
        )


def _lazy_drape_surface(the_tool: Tool) -> Any:
    """The tool surface with its working side, refined for draping and side checks, built once."""
    cache: list[Any] = []

    def get() -> Any:
        if not cache:
            from ..geometry.surface import outward_surface

            cache.append(outward_surface(the_tool.vertices, the_tool.faces, edge_mm=25.0))
        return cache[0]

    return get


def _check_flat_pattern(
    uv: np.ndarray, faces: np.ndarray, areas: np.ndarray, verts: np.ndarray, outline: Polygon, where: str
) -> None:
    """The UV must be an unfolded, non-overlapping flat pattern in mm, about as large as the draped ply."""
    flat = float(np.abs(areas).sum())
    if np.any(areas < -1e-9 * flat) and np.any(areas > 1e-9 * flat):
        raise InputError(
            f"{where}: UV triangles are folded over (mixed winding); the UV must be the flat pattern"
        )
    if abs(outline.area - flat) > 1e-3 * flat + 1.0:
        raise InputError(
            f"{where}: UV triangles overlap or its boundary is not one simple outline "
            f"(outline {outline.area:.0f} mm2, triangles {flat:.0f} mm2)"
        )
    e1, e2 = verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]]
    draped = float(np.linalg.norm(np.cross(e1, e2), axis=1).sum() / 2)
    if not 0.5 <= draped / flat <= 2.0:
        raise InputError(
            f"{where}: UV area {flat:.4g} mm2 against {draped:.4g} mm2 draped; UVs must be the flat "
            "pattern in the plybook's units, not normalised texture coordinates"
        )


def _read_mesh(path: Path, where: str, need_uv: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    import trimesh  # slow to import; only needed when a mesh file is read

    if not path.exists():
        raise InputError(f"{where}: mesh file {path} not found")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(
            f"{where}: mesh file {path.name} has an unsupported type (use {', '.join(MESH_SUFFIXES)}"
            f"{'' if need_uv else ', .step, .stp, .iges, .igs'})"
        )
    validation.check_file(path, f"{where}: mesh file", validation.MAX_MESH_BYTES)
    try:
        mesh = trimesh.load(str(path), process=False, force="mesh")
    except Exception as exc:  # trimesh raises many types for broken files
        raise InputError(f"{where}: cannot read mesh {path.name}: {exc}") from None
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), float)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), int)
    if len(verts) < 3 or len(faces) < 1:
        raise InputError(f"{where}: mesh {path.name} has no triangles")
    if len(verts) > MAX_MESH_VERTICES:
        raise InputError(
            f"{where}: mesh {path.name} has {len(verts)} vertices, over the limit of {MAX_MESH_VERTICES}"
        )
    if verts.ndim != 2 or verts.shape[1] != 3 or not np.all(np.isfinite(verts)):
        raise InputError(f"{where}: mesh {path.name} has vertices that are not finite numbers")
    if np.abs(verts).max() > MAX_LENGTH_MM / 0.001:  # beyond 100 m even in metres
        raise InputError(f"{where}: mesh {path.name} has vertices beyond {MAX_LENGTH_MM / 0.001:g} units")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= len(verts):
        raise InputError(f"{where}: mesh {path.name} has faces that are not triangles of its vertices")
    uv = None
    if need_uv:
        uv = getattr(getattr(mesh, "visual", None), "uv", None)
        if uv is None or len(uv) != len(verts):
            raise InputError(f"{where}: mesh {path.name} has no UV coordinates (the flat pattern in mm)")
        uv = np.asarray(uv, float)
        if uv.ndim != 2 or uv.shape[1] != 2 or not np.all(np.isfinite(uv)):
            raise InputError(f"{where}: mesh {path.name} has UV coordinates that are not finite numbers")
    return verts, faces, uv
