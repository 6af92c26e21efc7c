"""``plyteam drape``: a ply's draped mesh and flat pattern from the tool surface (kinematic draping).

For a composites engineer who has the tool (STEP, IGES, STL, OBJ, PLY, GLB) and a ply's flat outline
(DXF) with a seed point and fibre direction, but no draping tool: writes the OBJ a plybook ``mesh``
ply takes (vertices on the tool, UV = flat pattern in mm) and reports the shear. ``--trim`` cuts an
outline that reaches past the tool's edge (or over a hole) at the tool's boundary and reports what
was cut; ``--method energy`` lays the net of least shear energy instead of the geodesic one
(core.drape.energy); ``--pattern`` writes the flat pattern the drape implies (the cut shape) as a DXF,
``--nodes`` the net node by node (position, shear, locking).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ...base.errors import InputError
from ...drape.net import LOCKING_ANGLE_DEG, METHODS
from . import COMMANDS

HELP = COMMANDS["drape"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "tool", type=Path, help="tool surface: .step/.stp/.iges/.igs (own units) or a mesh in --units"
    )
    p.add_argument("outline", type=Path, help="flat pattern: DXF (closed outline, units from its header)")
    p.add_argument(
        "--seed",
        type=float,
        nargs=3,
        required=True,
        metavar=("X", "Y", "Z"),
        help="seed point on the tool, mm (in the tool file's frame)",
    )
    p.add_argument(
        "--direction",
        type=float,
        nargs=3,
        required=True,
        metavar=("DX", "DY", "DZ"),
        help="warp (fibre) direction at the seed, projected onto the tool",
    )
    p.add_argument(
        "--seed-uv",
        type=float,
        nargs=2,
        default=None,
        metavar=("U", "V"),
        help="flat-pattern point at the seed, mm (default: the outline's centroid)",
    )
    p.add_argument(
        "--warp-angle",
        type=float,
        default=0.0,
        metavar="DEG",
        help="warp direction in the flat pattern, degrees from +u (default 0)",
    )
    p.add_argument("--step", type=float, default=10.0, metavar="MM", help="net step, mm (default 10)")
    p.add_argument("--units", choices=("mm", "cm", "m", "in"), default="mm", help="units of a mesh tool file")
    p.add_argument("--layer", default=None, help="DXF layer holding the outline (default: all)")
    p.add_argument(
        "--vertices", type=int, default=1500, help="target vertex count of the ply mesh (default 1500)"
    )
    p.add_argument(
        "--trim",
        action="store_true",
        help="cut the outline at the tool's boundary where it leaves the tool (past an edge, over a hole) "
        "instead of refusing it; the seed may then lie on the boundary (a corner)",
    )
    p.add_argument(
        "--seed-curve",
        type=Path,
        default=None,
        metavar="CSV",
        help="fibre path on the tool that the warp follows from the seed: a text file of 'x, y, z' lines "
        "(mm, the tool file's frame), through the seed",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        default="geodesic",
        help="geodesic (default): generators laid as geodesics from the seed; energy: the net of least "
        "shear energy over the ply (started from the geodesic one; no --trim or --seed-curve)",
    )
    p.add_argument(
        "--locking-angle",
        type=float,
        default=LOCKING_ANGLE_DEG["woven"],
        metavar="DEG",
        help=f"shear beyond which the fabric locks, deg (default {LOCKING_ANGLE_DEG['woven']:g}, woven)",
    )
    p.add_argument("--out", type=Path, default=Path("draped.obj"), help="OBJ to write (default draped.obj)")
    p.add_argument(
        "--pattern", type=Path, default=None, metavar="DXF", help="also write the flat pattern (mm) as a DXF"
    )
    p.add_argument(
        "--nodes",
        type=Path,
        default=None,
        metavar="CSV",
        help="also write the net's nodes: i, j, flat u, v, x, y, z (mm), on the tool, shear (deg), locked",
    )
    p.add_argument("--plot", type=Path, default=None, metavar="PNG", help="also draw the shear map")


def run(args: argparse.Namespace) -> int:
    from ...base import validation
    from ...drape.net import drape_outline
    from ...geometry import meshing
    from ...geometry.surface import TriSurface, orient_outward
    from ...inputs.cad import BREP_SUFFIXES, read_brep, read_dxf_outline
    from ...inputs.plybook import MESH_SUFFIXES, UNITS, _read_mesh

    t0 = time.perf_counter()
    where = f"drape {args.outline}"
    if not 0.5 <= args.step <= 1000 or not np.isfinite(args.step):
        raise InputError(f"{where}: --step must be 0.5..1000 mm, not {args.step:g}")
    if not 16 <= args.vertices <= 200_000:
        raise InputError(f"{where}: --vertices must be 16..200000, not {args.vertices}")
    if not 0 < args.locking_angle <= 90:
        raise InputError(f"{where}: --locking-angle must be in (0, 90] deg, not {args.locking_angle:g}")
    suffix = args.tool.suffix.lower()
    if suffix in BREP_SUFFIXES:
        validation.check_file(args.tool, f"tool {args.tool}", validation.MAX_MESH_BYTES)
        verts, faces = read_brep(args.tool, f"tool {args.tool}")
    elif suffix in MESH_SUFFIXES:
        verts, faces, _uv = _read_mesh(args.tool, f"tool {args.tool}", need_uv=False)
        verts = verts * UNITS[args.units]
    else:
        raise InputError(
            f"tool {args.tool}: unsupported type (use .step, .stp, .iges, .igs, {', '.join(MESH_SUFFIXES)})"
        )
    validation.check_file(args.outline, f"{where}: DXF file", validation.MAX_MESH_BYTES)
    outline = read_dxf_outline(args.outline, where, args.layer)
    surface = TriSurface(*orient_outward(verts, faces), edge_mm=25.0)
    t1 = time.perf_counter()
    d = drape_outline(
        surface,
        outline,
        np.asarray(args.seed),
        np.asarray(args.direction),
        args.step,
        None if args.seed_uv is None else np.asarray(args.seed_uv),
        args.warp_angle,
        args.vertices,
        where,
        trim=args.trim,
        seed_curve=None if args.seed_curve is None else _read_curve(args.seed_curve),
        method=args.method,
    )
    t2 = time.perf_counter()
    tri = d.vertices[d.faces]
    draped = 0.5 * float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
    comment = (
        f"plyteam drape {args.outline.name} on {args.tool.name}: UV = flat pattern in mm; "
        f"step {args.step:g} mm; max shear {d.max_shear_deg:.2f} deg"
    )
    meshing.write_obj(args.out, d.vertices, d.faces, d.uv, comment)
    if args.pattern:
        _write_pattern(args.pattern, d.flat)
    locked = d.node_locked(args.locking_angle)
    if args.nodes:
        _write_nodes(args.nodes, d, locked)
    if args.plot:
        _plot(d, args.plot, f"{args.outline.name}: shear angle (deg), max {d.max_shear_deg:.1f}")
    ni, nj = d.net.xyz.shape[:2]
    print(
        f"{args.outline.name}: flat {outline.area * 1e-6:.4f} m2"
        + ("" if d.trim is None else f" (trimmed {d.flat.area * 1e-6:.4f} m2)")
        + f", draped {draped * 1e-6:.4f} m2, "
        f"max shear {d.max_shear_deg:.2f} deg; net {ni} x {nj} at {args.step:g} mm; "
        f"drape {t2 - t1:.2f} s (load {t1 - t0:.2f} s)"
    )
    if d.relaxation is not None:
        r = d.relaxation
        print(
            f"energy drape: shear energy {r.energy:.4g} rad2 (geodesic net {r.energy_start:.4g}) over "
            f"{r.cells} cells, {r.nodes} nodes moved in {r.iterations} iterations; segments within "
            f"{r.max_length_error_mm:.1e} mm of the step, nodes within {r.max_off_tool_mm:.1e} mm of the tool"
        )
    if d.trim is not None:
        t = d.trim
        share = 100 * t.area_mm2 / outline.area
        where_cut = "; ".join(
            f"{r.area_mm2:.0f} mm2 at flat ({r.flat_uv[0]:.0f}, {r.flat_uv[1]:.0f}) mm, tool "
            f"({r.world_mm[0]:.0f}, {r.world_mm[1]:.0f}, {r.world_mm[2]:.0f}) mm"
            for r in t.regions[:3]
        )
        print(
            f"trimmed at the tool's boundary: {t.cells} cells, {t.area_mm2:.0f} mm2 ({share:.2f} % of the "
            f"outline)" + (f"; {where_cut}" if where_cut else "")
        )
    on = d.net.on_tool
    print(
        f"nodes on the tool {int(on.sum())}, locked (shear > {args.locking_angle:g} deg) {int((locked & on).sum())}"
    )
    print(f"draped ply written to {args.out}")
    if args.pattern:
        print(f"flat pattern written to {args.pattern}")
    if args.nodes:
        print(f"net nodes written to {args.nodes}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


def _read_curve(path: Path) -> np.ndarray:
    """A polyline of 'x, y, z' lines (commas or spaces; '#' starts a comment)."""
    from ...base import validation

    where = f"seed curve {path}"
    text = validation.read_bytes(path, where, validation.MAX_MESH_BYTES).decode("utf-8", "replace")
    pts = []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].replace(",", " ").split()
        if not line:
            continue
        try:
            p = [float(v) for v in line]
        except ValueError:
            p = []
        if len(p) != 3 or not np.all(np.isfinite(p)):
            raise InputError(f"{where}: line {n} is not three numbers x, y, z")
        pts.append(p)
    if len(pts) < 2:
        raise InputError(f"{where}: needs at least two points")
    return np.asarray(pts, float)


def _write_pattern(path: Path, flat) -> None:
    """The flat pattern as closed polylines (outline, then its cut-outs), in mm ($INSUNITS 4)."""
    import ezdxf

    from ...base.atomic import atomic_path

    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    for ring in [flat.exterior, *flat.interiors]:
        msp.add_lwpolyline([(float(u), float(v)) for u, v in np.asarray(ring.coords)[:-1]], close=True)
    with atomic_path(path) as tmp:
        doc.saveas(tmp)


def _write_nodes(path: Path, d, locked: np.ndarray) -> None:
    """Every finite node of the net: index from the seed, flat point, position, on the tool, shear."""
    from ...base.atomic import write_text

    net = d.net
    shear = net.node_shear_deg()
    on = net.on_tool
    ii, jj = np.nonzero(np.all(np.isfinite(net.xyz), axis=2))
    uv = net.uv_of(np.column_stack([ii, jj]).astype(float))
    rows = ["i,j,u_mm,v_mm,x_mm,y_mm,z_mm,on_tool,shear_deg,locked"]
    for k, (i, j) in enumerate(zip(ii, jj, strict=True)):
        x = net.xyz[i, j]
        s = "" if not np.isfinite(shear[i, j]) else f"{shear[i, j]:.3f}"
        rows.append(
            f"{i - net.i0},{j - net.j0},{uv[k, 0]:.3f},{uv[k, 1]:.3f},{x[0]:.3f},{x[1]:.3f},{x[2]:.3f},"
            f"{int(on[i, j])},{s},{int(locked[i, j] and on[i, j])}"
        )
    write_text(path, "\n".join(rows) + "\n")


def _plot(d, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ...base.atomic import atomic_path

    fig, ax = plt.subplots(figsize=(6, 5))
    art = ax.tripcolor(
        d.uv[:, 0], d.uv[:, 1], d.faces, facecolors=np.abs(d.shear_deg), cmap="magma_r", vmin=0.0
    )
    fig.colorbar(art, ax=ax)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
