"""``plyteam drape``: a ply's draped mesh and flat pattern from the tool surface (kinematic draping).

For a composites engineer who has the tool (STEP, IGES, STL, OBJ, PLY, GLB) and a ply's flat outline
(DXF) with a seed point and fibre direction, but no draping tool: writes the OBJ a plybook ``mesh``
ply takes (vertices on the tool, UV = flat pattern in mm) and reports the shear.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ...base.errors import InputError

HELP = "drape a flat pattern (DXF) on a tool surface from a seed point and fibre direction (writes an OBJ)"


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
    p.add_argument("--out", type=Path, default=Path("draped.obj"), help="OBJ to write (default draped.obj)")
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
    )
    t2 = time.perf_counter()
    tri = d.vertices[d.faces]
    draped = 0.5 * float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
    comment = (
        f"plyteam drape {args.outline.name} on {args.tool.name}: UV = flat pattern in mm; "
        f"step {args.step:g} mm; max shear {d.max_shear_deg:.2f} deg"
    )
    meshing.write_obj(args.out, d.vertices, d.faces, d.uv, comment)
    if args.plot:
        _plot(d, args.plot, f"{args.outline.name}: shear angle (deg), max {d.max_shear_deg:.1f}")
    ni, nj = d.net.xyz.shape[:2]
    print(
        f"{args.outline.name}: flat {outline.area * 1e-6:.4f} m2, draped {draped * 1e-6:.4f} m2, "
        f"max shear {d.max_shear_deg:.2f} deg; net {ni} x {nj} at {args.step:g} mm; "
        f"drape {t2 - t1:.2f} s (load {t1 - t0:.2f} s)"
    )
    print(f"draped ply written to {args.out}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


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
