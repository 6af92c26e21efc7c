"""The lay-up as the simulation left it, coloured by each vertex's distance from its draped target.

Top view (X–Y) and side view (Y–Z, along the tool axis) of every settled ply from the baked scene
(the positions sampled at each ply's freeze frame), one colour scale in mm with a legend, failing plies
named; below, a bar chart of each ply's RMS deviation against the cell's placement tolerance. Written
atomically as a PNG (matplotlib, Agg).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...core.base.atomic import atomic_path
from ...core.model.kinds import Verdict
from ...core.model.report import SimulationReport


def write_heatmap(info, doc: SimulationReport, path: str | Path) -> Path:
    """PNG of the settled plies of a baked ``SceneInfo`` and its report ``doc``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    path = Path(path)
    tol = float(doc.acceptance.placement_tolerance_mm)
    settled = []
    for rig in info.ply_rigs:
        s = info.sampler.plies.get(rig.ply) if info.sampler else None
        if s is None or s.final is None:
            continue
        ply = info.layout.ply(rig.ply)
        dev = np.linalg.norm(s.final - ply.target, axis=1) * 1000
        settled.append((rig.ply, s.final, ply.faces, dev, doc.ply(rig.ply)))
    vmax = max(3 * tol, max((float(d.max()) for *_, d, _ in settled), default=tol))
    cmap, norm = plt.get_cmap("viridis"), matplotlib.colors.Normalize(0.0, vmax)
    fig = plt.figure(figsize=(13, 9))
    grid = fig.add_gridspec(2, 2, height_ratios=[2.2, 1])
    views = (
        (fig.add_subplot(grid[0, 0]), (0, 1), "top view (X, Y)"),
        (fig.add_subplot(grid[0, 1]), (1, 2), "side view along the tool axis (Y, Z)"),
    )
    for ax, (i, j), title in views:
        tv = info.layout.tool_vertices
        ax.scatter(tv[:, i], tv[:, j], s=0.2, color="0.85", rasterized=True)
        order = sorted(settled, key=lambda e: float(np.mean(e[1][:, 2 if (i, j) == (0, 1) else 0])))
        for pid, co, faces, dev, entry in order:
            tri = co[faces][:, :, [i, j]]
            pc = PolyCollection(tri, array=dev[faces].mean(axis=1), cmap=cmap, norm=norm, linewidths=0)
            ax.add_collection(pc)
            if entry.verdict is not Verdict.OK:
                c = co.mean(axis=0)
                ax.annotate(pid, (c[i], c[j]), color="red", fontsize=8, ha="center", weight="bold")
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_xlabel("XYZ"[i] + " (m)")
        ax.set_ylabel("XYZ"[j] + " (m)")
    bar = fig.colorbar(
        matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=[v[0] for v in views], fraction=0.03
    )
    bar.set_label("distance from the draped target (mm)")
    ax = fig.add_subplot(grid[1, :])
    ids = [p.ply for p in doc.plies]
    rms = [p.deviation_rms_mm or 0.0 for p in doc.plies]
    colours = ["tab:red" if p.verdict is not Verdict.OK else "tab:green" for p in doc.plies]
    ax.bar(ids, rms, color=colours)
    ax.axhline(tol, color="k", linestyle="--", linewidth=1, label=f"tolerance {tol:g} mm RMS")
    ax.set_ylabel("deviation RMS (mm)")
    ax.legend(loc="upper right")
    ax.tick_params(axis="x", labelrotation=90, labelsize=7)
    failed = [p.ply for p in doc.plies if p.verdict is not Verdict.OK]
    fig.suptitle(
        f"{info.layout.name}: {len(ids)} plies, mean {doc.summary.deviation_rms_mm_mean} mm RMS"
        + (f"; failing: {', '.join(failed)}" if failed else "; all within tolerance")
    )
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


__all__ = ["write_heatmap"]
