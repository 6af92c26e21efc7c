"""Analysis time for the 23-ply sample and synthetic plybooks; writes the `analysis` section of
docs/performance.md.  Run: ``.venv/bin/python benchmarks/bench_analysis.py [--sizes 100 500]``.

Times are the best of ``--repeat`` runs of ``analyze(plybook, cell)`` (loading reported apart), so
interpreter start and imports are excluded; the CLI's end-to-end wall time is reported too.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import machine, update_section
from plyteam.core.analysis.analyze import analyze
from plyteam.core.analysis.dependencies import Surface, candidate_pairs
from plyteam.core.inputs.cell import load_cell
from plyteam.core.inputs.plybook import MAX_FILE_VERTICES, load_plybook
from plyteam.core.synthetic.books import write_synthetic_plybook

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "semicylinder" / "plybook.json"


def measure(path: Path, repeat: int) -> dict:
    t0 = time.perf_counter()
    book = load_plybook(path)
    cell = load_cell(book.default_cell)
    load_s = time.perf_counter() - t0
    best, cpu = math.inf, math.inf
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        result = analyze(book, cell)
        best = min(best, time.perf_counter() - w)
        cpu = min(cpu, time.process_time() - c)
    surfaces = [
        Surface(p.id, p.sequence, p.thickness_mm, p.vertices, p.faces, p.uv, p.outline, p.boundary, p.holes)
        for p in book.plies
    ]
    n = len(book.plies)
    return {
        "n": n,
        "load_s": load_s,
        "analysis_s": best,
        "cpu_s": cpu,
        "vertices": sum(len(p.vertices) for p in book.plies),
        "candidates": len(candidate_pairs(surfaces)),
        "all_pairs": n * (n - 1) // 2,
        "deps": len(result.dependencies),
        "depth": max(result.graph.levels().values()) + 1,
        "options": sum(len(p.gripper_options) for p in result.plies),
    }


def cli_wall(path: Path) -> tuple[float, float]:
    """Wall time of `plyteam analyze` and of a bare interpreter start with the same imports."""
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "plyteam.core", "analyze", str(path), "--out", f"{tmp}/a.json", "--quiet"],
            check=True,
            capture_output=True,
        )
        full = time.perf_counter() - t
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import plyteam.core.cli.commands.analyze, trimesh"], check=True)
    return full, time.perf_counter() - t


def _cylinder(radius: float = 1000.0, length: float = 1600.0, nx: int = 33, nt: int = 361):
    import numpy as np

    x, t = np.meshgrid(np.linspace(0, length, nx), np.linspace(-np.pi / 2, np.pi / 2, nt), indexing="ij")
    v = np.column_stack([x.ravel(), radius * np.sin(t.ravel()), radius * np.cos(t.ravel())])
    idx = np.arange(nx * nt).reshape(nx, nt)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def drape_section(repeat: int) -> str:
    """Fishnet draping times (core.drape.net) on analytic tools and for the CAD-only sample."""
    import numpy as np
    import trimesh
    from plyteam.core.drape.net import drape_outline
    from plyteam.core.geometry.surface import TriSurface, orient_outward
    from shapely.geometry import box

    rows = []
    t = time.perf_counter()
    cyl = TriSurface(*orient_outward(*_cylinder()), edge_mm=25.0)
    cyl_build = time.perf_counter() - t
    m = trimesh.creation.icosphere(subdivisions=6, radius=1000.0)
    t = time.perf_counter()
    sph = TriSurface(m.vertices, m.faces[m.triangles_center[:, 2] > 0])
    sph_build = time.perf_counter() - t
    cases = [
        (
            "cylinder R 1000, 1 m² (1000 x 1000), warp 45°",
            cyl,
            cyl_build,
            box(0, 0, 1000, 1000),
            np.array([800.0, 0, 1000]),
            np.array([1.0, 1.0, 0]),
            10.0,
        ),
        (
            "cylinder R 1000, 1 m², warp 45°",
            cyl,
            cyl_build,
            box(0, 0, 1000, 1000),
            np.array([800.0, 0, 1000]),
            np.array([1.0, 1.0, 0]),
            5.0,
        ),
        (
            "cylinder R 1000, 1 m², warp 45°",
            cyl,
            cyl_build,
            box(0, 0, 1000, 1000),
            np.array([800.0, 0, 1000]),
            np.array([1.0, 1.0, 0]),
            20.0,
        ),
        (
            "hemisphere R 1000, 0.64 m² (800 x 800) from the pole",
            sph,
            sph_build,
            box(-400, -400, 400, 400),
            np.array([0, 0, 1000.0]),
            np.array([1.0, 0, 0]),
            10.0,
        ),
    ]
    for name, surf, build, poly, seed, d, step in cases:
        best, res = math.inf, None
        for _ in range(repeat):
            w = time.perf_counter()
            res = drape_outline(surf, poly, seed, d, step)
            best = min(best, time.perf_counter() - w)
        ni, nj = res.net.xyz.shape[:2]
        rows.append(
            f"| {name} | {step:g} | {ni} x {nj} | {len(surf.faces)} | {build:.2f} | {best:.2f} | "
            f"{res.max_shear_deg:.2f} |"
        )
    wing = ROOT / "samples" / "wingskin" / "plybook.json"
    t = time.perf_counter()
    wbook = load_plybook(wing)
    wing_s = time.perf_counter() - t
    wing_m2 = sum(p.outline.area for p in wbook.plies) * 1e-6
    return "\n".join(
        [
            "## Draping (`benchmarks/bench_analysis.py`)",
            "",
            f"Machine: {machine()}, load average {os.getloadavg()[0]:.1f}. Best of {repeat} runs of "
            "`core.drape.drape_outline` (net, mesh of 1500 vertices, shear) on a prepared tool surface; building "
            "the surface (working side, refinement to 25 mm edges, k-d tree) is shown apart, as a plybook does it "
            "once for all its plies.",
            "",
            "| case | step mm | net nodes | tool faces | surface s | drape s | max shear ° |",
            "|---|---:|---:|---:|---:|---:|---:|",
            *rows,
            "",
            f"`load_plybook` of `samples/wingskin` (STEP tessellation, {len(wbook.plies)} DXF plies draped at 10 mm, "
            f"{wing_m2:.1f} m² of plies in all, side checks, lifting): {wing_s:.2f} s.",
            "",
            "Target (issue 10): a 1 m² ply at 10 mm step in under 2 s.",
        ]
    )


def _obj_vertices(path: Path) -> int:
    with path.open() as f:
        return sum(1 for line in f if line.startswith("v "))


def synthetic_within_limit(n: int, out: Path, vertices_per_ply: int = 300) -> Path:
    """The synthetic book of ``n`` plies, its meshes thinned until the plybook's vertex limit admits it.

    The triangulation gives each ply somewhat more vertices than asked, so 500 plies at 300 pass the
    loader's MAX_FILE_VERTICES (200 000) and would only measure its refusal.
    """
    while True:
        path = write_synthetic_plybook(n, out, seed=0, vertices_per_ply=vertices_per_ply)
        total = sum(_obj_vertices(m) for m in (out / "meshes").glob("*.obj"))
        if total <= MAX_FILE_VERTICES:
            return path
        vertices_per_ply = int(vertices_per_ply * MAX_FILE_VERTICES / total * 0.99)
        shutil.rmtree(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="*", default=[100, 250, 500])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--drape-only", action="store_true", help="only the draping section")
    args = ap.parse_args()
    md = drape_section(args.repeat)
    update_section("draping", md)
    print(md)
    if args.drape_only:
        return
    rows = [("semicylinder sample", measure(SAMPLE, max(5, args.repeat)))]
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            t = time.perf_counter()
            path = synthetic_within_limit(n, Path(tmp) / f"s{n}")
            print(f"wrote synthetic {n} in {time.perf_counter() - t:.1f} s", flush=True)
            rows.append((f"synthetic {n}", measure(path, args.repeat)))
    full, bare = cli_wall(SAMPLE)
    lines = [
        "## Analysis (`benchmarks/bench_analysis.py`)",
        "",
        f"Machine: {machine()}, load average {os.getloadavg()[0]:.1f} while measuring (other jobs share "
        f"the two cores, so wall time exceeds CPU time). Best of {args.repeat}+ runs of `analyze(plybook, cell)` after loading; "
        "loading (OBJ parsing by trimesh, outline extraction) is shown apart. Candidate pairs are those the "
        "STRtree of 3D bounding boxes hands to the exact overlap test, against all pairs.",
        "",
        "| plybook | plies | vertices | load s | analysis s | CPU s | candidate / all pairs | dependencies | depth | options |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in rows:
        lines.append(
            f"| {name} | {r['n']} | {r['vertices']} | {r['load_s']:.2f} | {r['analysis_s']:.3f} | "
            f"{r['cpu_s']:.3f} | {r['candidates']} / {r['all_pairs']} | {r['deps']} | {r['depth']} | "
            f"{r['options']} |"
        )
    syn = [r for name, r in rows if name.startswith("synthetic")]
    if len(syn) >= 2:
        a, b = syn[0], syn[-1]
        slope = math.log(b["cpu_s"] / a["cpu_s"]) / math.log(b["n"] / a["n"])
        lines += [
            "",
            f"Growth from {a['n']} to {b['n']} plies: CPU time ∝ n^{slope:.2f} (quadratic would be n^2).",
        ]
    lines += [
        "",
        f"`plyteam analyze` on the sample end to end: {full:.2f} s wall, of which {bare:.2f} s is "
        "interpreter start and imports (`python -c 'import plyteam.core.cli.commands.analyze, trimesh'`).",
        "",
        "Targets (issue 2): 23 plies well under 1 s of analysis, 500 plies under 10 s, growth clearly "
        "below quadratic.",
    ]
    md = "\n".join(lines)
    update_section("analysis", md)
    print(md)


if __name__ == "__main__":
    main()
