"""PNG figures of an analysis: flat patterns with rectangles and grippers, draped plies, dependency DAG.

matplotlib runs headless (Agg); each figure is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.analyze import Analysis
from ..analysis.grippers import Placement, footprint
from ..base.atomic import atomic_path
from ..inputs.plybook import Plybook

MAX_FLAT = 60  # flat patterns shown (one page)


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["text.parse_math"] = False  # ids and names are text, never math ("$\\frac{$")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def flat_patterns(analysis: Analysis, plybook: Plybook, path: Path) -> None:
    plt = _mpl()
    shown = analysis.plies[:MAX_FLAT]
    n = len(shown)
    cols = min(6, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 2.6 * rows), squeeze=False)
    types = analysis.cell.gripper_types
    for ax, pa in zip(axes.ravel(), shown, strict=False):
        ply = plybook.ply(pa.id)
        x, y = ply.outline.exterior.xy
        ax.fill(x, y, color="#9ecae1", alpha=0.7, lw=1, ec="#08519c")
        r = pa.rect
        c, a, b = np.asarray(r.center_uv), r.axis, r.cross
        corners = np.array(
            [
                c + sa * r.length_mm / 2 * a + sb * r.width_mm / 2 * b
                for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))
            ]
        )
        ax.plot(corners[:, 0], corners[:, 1], "--", color="#636363", lw=0.8)
        opt = pa.gripper_options[0]
        gt = types[opt.gripper_type]
        for g in opt.grips:
            d = np.radians(g["angle_deg"])
            fp = footprint(Placement(np.asarray(g["uv_mm"]), np.array([np.cos(d), np.sin(d)]), 0.0), gt)
            fx, fy = fp.exterior.xy
            ax.fill(fx, fy, color="#e6550d", alpha=0.45, lw=0.8, ec="#a63603")
        ax.set_title(
            f"{pa.id}  {r.length_mm:.0f}x{r.width_mm:.0f}  {pa.curvature.kind}\n"
            f"{opt.kind} {'+'.join(opt.robots)} {opt.gripper_type} ({len(pa.gripper_options)} opt.)",
            fontsize=7,
        )
        ax.set_aspect("equal")
        ax.tick_params(labelsize=5)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    more = f" (first {n} of {len(analysis.plies)})" if n < len(analysis.plies) else ""
    fig.suptitle(
        f"{analysis.name}: flat patterns (mm), enclosing rectangles, grippers of option 0{more}", fontsize=9
    )
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def draped(analysis: Analysis, plybook: Plybook, path: Path) -> None:
    plt = _mpl()
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(10, 6))
    ax = fig.add_subplot(projection="3d")
    tv, tf = plybook.tool.vertices, plybook.tool.faces
    step = max(1, len(tf) // 1500)
    ax.add_collection3d(Poly3DCollection(tv[tf[::step]], facecolor="#d9d9d9", edgecolor="none", alpha=0.25))
    levels = analysis.graph.levels()
    top = max(levels.values(), default=0) or 1
    cmap = plt.get_cmap("viridis")
    for pa in analysis.plies:
        ply = plybook.ply(pa.id)
        ring = ply.vertices[ply.boundary] if len(ply.boundary) else ply.vertices
        col = cmap(levels[pa.id] / top)
        ax.add_collection3d(
            Poly3DCollection([ring], facecolor=col, edgecolor="k", linewidths=0.4, alpha=0.55)
        )
        if len(analysis.plies) <= MAX_FLAT:
            c = ring.mean(axis=0)
            ax.text(c[0], c[1], c[2] + 20, pa.id, fontsize=6)
    lo, hi = tv.min(axis=0), tv.max(axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(np.maximum(hi - lo, 1.0))
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_title(f"{analysis.name}: draped plies on the tool (colour = stacking level)", fontsize=9)
    _save(fig, path)
    plt.close(fig)


def dag(analysis: Analysis, path: Path) -> None:
    plt = _mpl()
    import networkx as nx

    g = nx.DiGraph(analysis.graph.reduction)
    g.add_nodes_from(p.id for p in analysis.plies)
    levels = analysis.graph.levels()
    nx.set_node_attributes(g, levels, "level")
    pos = nx.multipartite_layout(g, subset_key="level", align="horizontal")
    pos = {k: (x, -y) for k, (x, y) in pos.items()}
    pos = {k: (x, -levels[k]) for k, (x, _y) in pos.items()}
    teams = {p.id for p in analysis.plies if all(o.kind == "team" for o in p.gripper_options)}
    depth = max(levels.values(), default=0) + 1
    widest = max(list(levels.values()).count(v) for v in set(levels.values())) if levels else 1
    fig, ax = plt.subplots(figsize=(min(40, max(6, 0.45 * widest)), min(30, 1.2 + 0.9 * depth)))
    colors = ["#fdae6b" if n in teams else "#9ecae1" for n in g.nodes]
    big = len(g) > 80
    nx.draw_networkx(
        g,
        pos,
        ax=ax,
        node_color=colors,
        node_size=60 if big else 420,
        font_size=3 if big else 7,
        arrowsize=4 if big else 10,
        width=0.3 if big else 0.8,
    )
    ax.set_title(
        f"{analysis.name}: dependency DAG (transitive reduction; orange = team only), "
        f"{len(analysis.dependencies)} dependencies",
        fontsize=9,
    )
    ax.axis("off")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def shear_map(analysis: Analysis, plybook: Plybook, path: Path) -> None:
    """Flat patterns of the plies plyteam draped, each face coloured by its shear angle."""
    plt = _mpl()
    shown = [pa for pa in analysis.plies if pa.max_shear_deg is not None][:MAX_FLAT]
    n = len(shown)
    cols = min(4, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False)
    top = max(max(pa.material.locking_angle_deg for pa in shown), max(pa.max_shear_deg or 0 for pa in shown))
    for ax, pa in zip(axes.ravel(), shown, strict=False):
        ply = plybook.ply(pa.id)
        art = ax.tripcolor(
            ply.uv[:, 0],
            ply.uv[:, 1],
            ply.faces,
            facecolors=np.abs(ply.shear_deg),
            cmap="magma_r",
            vmin=0.0,
            vmax=top,
        )
        ax.set_title(
            f"{pa.id}: max shear {pa.max_shear_deg:.1f} deg (locks at {pa.material.locking_angle_deg:.0f})"
            + ("  LOCKED" if pa.shear_locked else ""),
            fontsize=7,
            color="#a50f15" if pa.shear_locked else "k",
        )
        ax.set_aspect("equal")
        ax.tick_params(labelsize=5)
        fig.colorbar(art, ax=ax, shrink=0.7).ax.tick_params(labelsize=5)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(
        f"{analysis.name}: shear angle of the draped plies (deg) on their flat patterns (mm)", fontsize=9
    )
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def write_all(analysis: Analysis, plybook: Plybook, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    paths = [out_dir / "flat_patterns.png", out_dir / "draped.png", out_dir / "dag.png"]
    flat_patterns(analysis, plybook, paths[0])
    draped(analysis, plybook, paths[1])
    dag(analysis, paths[2])
    if any(pa.max_shear_deg is not None for pa in analysis.plies):
        paths.append(out_dir / "shear.png")
        shear_map(analysis, plybook, paths[-1])
    return paths
