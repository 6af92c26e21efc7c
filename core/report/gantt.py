"""Gantt chart of a plan: one lane per robot plus the pick table, bars coloured by ply.

Below each robot's bars a thin strip per gripper shows what it carries (from the end of the pick to
the end of the place): in a two-ply trip the two strips overlap — the first ply is carried during the
second pick — the second place is labelled ``A→B`` however short it is (it starts at A's drop), and a
dashed frame around the robot's lane spans the whole trip, from the first pick to the second place,
titled with both plies (``A+B``).

Drawn from the plan *document* (not the Schedule) so anything holding a plan JSON can draw it. Uses
matplotlib's Agg backend (no display) and writes atomically.
"""

from __future__ import annotations

import os
from typing import Any

from ..base import atomic

HATCH = {"pick": "", "place": "", "return": "//"}
ALPHA = {"pick": 0.55, "place": 1.0, "return": 0.35}


def write_gantt(doc: dict[str, Any], path: str | os.PathLike[str], title: str | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["text.parse_math"] = False  # ids and names are text, never math ("$\\frac{$")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    lanes = [*doc["robots"], "table"]
    palette = [*plt.get_cmap("tab20").colors, *plt.get_cmap("tab20b").colors]  # 40 distinct colours
    colour = {p: palette[i % len(palette)] for i, p in enumerate(doc["plies"])}
    fig, ax = plt.subplots(figsize=(max(8.0, min(30.0, doc["makespan_s"] / 12)), 1.1 * len(lanes) + 1.4))
    _carry(ax, doc, lanes, colour)
    for robot, first, second, t0, t1 in trips(doc):
        if robot not in lanes:
            continue
        y = lanes.index(robot)
        ax.add_patch(
            Rectangle(
                (t0, y - 0.36), t1 - t0, 0.9, fill=False, linestyle="--", linewidth=0.8, edgecolor="black"
            )
        )
        ax.text((t0 + t1) / 2, y - 0.38, f"{first}+{second}", ha="center", va="bottom", fontsize=6)
    for a in doc["actions"]:
        rows = [*a["robots"], "table"] if a["kind"] == "pick" else a["robots"]
        for lane in rows:
            y = lanes.index(lane)
            ax.barh(
                y,
                a["end_s"] - a["start_s"],
                left=a["start_s"],
                height=0.6,
                color=colour.get(a["ply"], "grey"),
                alpha=ALPHA[a["kind"]],
                hatch=HATCH[a["kind"]],
                edgecolor="black",
                linewidth=0.4,
            )
            wide = a["end_s"] - a["start_s"] > doc["makespan_s"] / 60
            if a["kind"] == "place" and (wide or a.get("from_ply")):
                label = f"{a['from_ply']}→{a['ply']}" if a.get("from_ply") else a["ply"]
                ax.text((a["start_s"] + a["end_s"]) / 2, y, label, ha="center", va="center", fontsize=6)
    ax.set_yticks(range(len(lanes)), lanes)
    ax.invert_yaxis()
    ax.set_xlabel("time [s]")
    ax.set_xlim(0, doc["makespan_s"] * 1.01 or 1)
    ax.grid(axis="x", linewidth=0.3)
    base = doc.get("baseline")
    ratio = f", {base['ratio']:.2f} × traditional" if base else ""
    ax.set_title(
        title
        or f"{doc.get('name', '')} — {doc['approach']} ({doc['planner']['engine']}): "
        f"makespan {doc['makespan_s']:.1f} s{ratio}",
        fontsize=9,
    )
    ax.legend(
        handles=[
            *(
                Patch(facecolor="grey", alpha=ALPHA[k], hatch=HATCH[k], edgecolor="black", label=k)
                for k in ("pick", "place", "return")
            ),
            Patch(facecolor="grey", edgecolor="none", label="carried (per gripper)"),
            *(
                [Patch(fill=False, linestyle="--", edgecolor="black", label="two-ply trip")]
                if any(a.get("from_ply") for a in doc["actions"])
                else []
            ),
        ],
        loc="upper right",
        fontsize=7,
        ncol=4,
    )
    fig.tight_layout()
    with atomic.atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def _gripper_robots(a: dict[str, Any]) -> list[tuple[str, str]]:
    """(gripper, robot) of a plan action: a team lists its grippers robot by robot, as many each, in the
    order of its robots (core.analysis.grippers), so no robot is parsed out of a gripper id."""
    robots, grippers = list(a["robots"]), list(a["grippers"])
    each = max(1, len(grippers) // len(robots))
    return [(g, robots[min(k // each, len(robots) - 1)]) for k, g in enumerate(grippers)]


def carried(doc: dict[str, Any]) -> list[tuple[str, str, str, float, float]]:
    """(robot, gripper, ply, from, to): each gripper holding a ply from its pick's end to its place's end."""
    picks = {a["ply"]: a for a in doc["actions"] if a["kind"] == "pick"}
    out = []
    for a in doc["actions"]:
        p = picks.get(a["ply"]) if a["kind"] == "place" else None
        if p is None:
            continue
        for g, robot in _gripper_robots(a):
            out.append((robot, g, a["ply"], p["end_s"], a["end_s"]))
    return out


def trips(doc: dict[str, Any]) -> list[tuple[str, str, str, float, float]]:
    """(robot, first ply, second ply, from, to) of each two-ply trip: from the earlier of the two picks
    to the end of the place that starts at the first ply's drop."""
    picks = {a["ply"]: a for a in doc["actions"] if a["kind"] == "pick"}
    out = []
    for a in doc["actions"]:
        first = a.get("from_ply") if a["kind"] == "place" else None
        if first is None or first not in picks or a["ply"] not in picks:
            continue
        t0 = min(picks[first]["start_s"], picks[a["ply"]]["start_s"])
        out.append((a["robots"][0], first, a["ply"], t0, a["end_s"]))
    return sorted(out, key=lambda t: t[3])


def _carry(ax: Any, doc: dict[str, Any], lanes: list[str], colour: dict[str, Any]) -> None:
    """Thin strips under each robot lane, one row per gripper in use, coloured by the ply held."""
    rows: dict[str, list[str]] = {}
    for robot, g, *_ in carried(doc):
        rows.setdefault(robot, [])
        if g not in rows[robot]:
            rows[robot].append(g)
    for robot, g, ply, t0, t1 in carried(doc):
        if robot not in lanes:
            continue
        k = sorted(rows[robot]).index(g)
        ax.barh(
            lanes.index(robot) + 0.34 + 0.07 * k,
            t1 - t0,
            left=t0,
            height=0.06,
            color=colour.get(ply, "grey"),
            edgecolor="none",
        )
