"""CAD inputs: tool surfaces from STEP/IGES (OpenCASCADE through cascadio) and flat patterns from DXF.

A composites engineer has the tool as a STEP or IGES surface and each ply's flat pattern as a DXF from
the draping tool (Fibersim, CATIA CPD). Both are read into plain arrays and polygons in millimetres;
every failure is one InputError naming the file.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.ops import polygonize, unary_union

from ..base.errors import InputError

BREP_SUFFIXES = {".step": "step", ".stp": "step", ".iges": "iges", ".igs": "iges"}
#: chord tolerance of the STEP tessellation and of DXF arcs/splines (mm)
CHORD_MM = 0.05
#: DXF $INSUNITS codes -> mm (0 = unitless: taken as mm)
DXF_UNITS_MM = {
    0: 1.0,
    1: 25.4,
    2: 304.8,
    4: 1.0,
    5: 10.0,
    6: 1000.0,
    8: 25.4e-6,
    9: 25.4e-3,
    10: 914.4,
    14: 100.0,
}


@contextlib.contextmanager
def _silent_fds() -> Iterator[None]:
    """OpenCASCADE prints its messages from C++ straight to fd 1/2; the user gets our one line instead."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def read_brep(path: Path, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated faces of a STEP/IGES file in mm (OpenCASCADE reads the file's own length unit)."""
    import cascadio
    import trimesh

    if not path.exists():
        raise InputError(f"{where}: CAD file {path} not found")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{where}: cannot read {path.name} ({exc.strerror})") from None
    kind = BREP_SUFFIXES[path.suffix.lower()]
    with _silent_fds():
        glb = cascadio.load(data, file_type=kind, tol_linear=CHORD_MM, tol_angular=0.1, use_parallel=False)
    if not glb:
        raise InputError(f"{where}: {path.name} is not a readable {kind.upper()} file")
    try:
        scene = trimesh.load(io.BytesIO(glb), file_type="glb", force="scene")
        meshes = [g for g in scene.dump() if len(getattr(g, "faces", ())) > 0]
    except Exception as exc:  # trimesh raises many types on broken input
        raise InputError(f"{where}: cannot tessellate {path.name}: {exc}") from None
    if not meshes:
        raise InputError(
            f"{where}: {path.name} has no faces (a {kind.upper()} tool must contain its surface, "
            "not only curves or points)"
        )
    mesh = trimesh.util.concatenate(meshes)
    mesh.merge_vertices()
    # glTF is in metres: cascadio writes OpenCASCADE's millimetres as metres / 1000
    return np.asarray(mesh.vertices, float) * 1000.0, np.asarray(mesh.faces, int)


def _rings(entities, scale: float) -> tuple[list[Polygon], list[LineString]]:
    from ezdxf import path as dxf_path

    closed, open_ = [], []
    for e in entities:
        if e.dxftype() not in {"LWPOLYLINE", "POLYLINE", "LINE", "ARC", "CIRCLE", "ELLIPSE", "SPLINE"}:
            continue
        try:
            p = dxf_path.make_path(e)
        except (TypeError, ValueError):
            continue
        pts = np.array([(v.x, v.y) for v in p.flattening(CHORD_MM / scale)]) * scale
        if len(pts) < 2:
            continue
        is_closed = (
            bool(getattr(e, "closed", False))
            or e.dxftype() == "CIRCLE"
            or (len(pts) > 3 and np.linalg.norm(pts[0] - pts[-1]) < 1e-6 * max(1.0, float(np.ptp(pts))))
        )
        if e.dxftype() == "SPLINE":
            is_closed = is_closed or bool(e.closed)
        if is_closed and len(pts) >= 3:
            closed.append(Polygon(pts))
        else:
            open_.append(LineString(pts))
    return closed, open_


def _snap_ends(lines: list[LineString], tol: float = 0.01) -> list[LineString]:
    """Lines and arcs that meet in the drawing rarely meet to the last bit: join ends within ``tol`` mm."""
    ends = np.array([c for ln in lines for c in (ln.coords[0], ln.coords[-1])])
    rep = ends.copy()
    for k in range(len(ends)):
        near = np.flatnonzero(np.linalg.norm(ends[:k] - ends[k], axis=1) < tol)
        if len(near):
            rep[k] = rep[near[0]]
    out = []
    for k, ln in enumerate(lines):
        c = np.asarray(ln.coords)
        c[0], c[-1] = rep[2 * k], rep[2 * k + 1]
        out.append(LineString(c))
    return out


def read_dxf_outline(path: Path, where: str, layer: str | None = None) -> Polygon:
    """The flat pattern in a DXF: its largest closed outline, with the closed outlines inside it as holes.

    Closed polylines (with arc bulges), circles, ellipses, closed splines, and chains of lines/arcs
    meeting end to end are outlines; units come from the header's $INSUNITS.
    """
    import ezdxf

    if not path.exists():
        raise InputError(f"{where}: DXF file {path} not found")
    try:
        doc = ezdxf.readfile(str(path))
    except (OSError, ezdxf.DXFStructureError, ezdxf.DXFError) as exc:
        raise InputError(f"{where}: cannot read DXF {path.name}: {exc}") from None
    code = int(doc.header.get("$INSUNITS", 0))
    if code not in DXF_UNITS_MM:
        raise InputError(f"{where}: DXF {path.name} has unsupported units ($INSUNITS {code})")
    scale = DXF_UNITS_MM[code]
    msp = doc.modelspace()
    ents = [e for e in msp if layer is None or e.dxf.layer == layer]
    if layer is not None and not ents:
        raise InputError(f"{where}: DXF {path.name} has nothing on layer {layer!r}")
    closed, open_ = _rings(ents, scale)
    if open_:
        closed += [g for g in polygonize(unary_union(_snap_ends(open_))) if g.area > 0]
    closed = [shapely.make_valid(c) if not c.is_valid else c for c in closed]
    closed = [g for c in closed for g in getattr(c, "geoms", [c]) if isinstance(g, Polygon) and g.area > 1e-6]
    if not closed:
        raise InputError(
            f"{where}: DXF {path.name} has no closed outline (closed polylines, circles, closed "
            "splines or lines/arcs joined end to end)"
        )
    closed.sort(key=lambda g: -g.area)
    outer = closed[0]
    holes = [g for g in closed[1:] if outer.contains(g)]
    strays = [g for g in closed[1:] if not outer.contains(g) and not any(h.contains(g) for h in holes)]
    if strays:
        raise InputError(
            f"{where}: DXF {path.name} holds {len(strays) + 1} separate outlines; put one ply per "
            "file or name its 'dxf_layer'"
        )
    top = [h for h in holes if not any(o is not h and o.contains(h) for o in holes)]
    return Polygon(outer.exterior.coords, [h.exterior.coords for h in top])
