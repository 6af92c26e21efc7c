"""Gantt chart of a plan: one lane per robot plus the pick table, bars coloured by ply.

Below each robot's bars a thin strip per gripper shows what it carries (from the end of the pick to
the end of the place): in a two-ply trip the two strips overlap — the first ply is carried during the
second pick — the second place is labelled ``A→B`` however short it is (it starts at A's drop), and a
dashed frame around the robot's lane spans the whole trip, from the first pick to the second place,
titled with both plies (``A+B``).

Drawn from the typed plan (:class:`~core.model.plan.Plan`, not the Schedule: it keeps each action's
``from_ply``), or from a schema-valid plan JSON, typed here once, so anything holding a plan can draw
it. Uses matplotlib's Agg backend (no display) and writes atomically.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from ..base import atomic
from ..model.kinds import ActionKind
from ..model.plan import Plan, PlanAction

HATCH = {ActionKind.PICK: "", ActionKind.PLACE: "", ActionKind.RETURN: "//"}
ALPHA = {ActionKind.PICK: 0.55, ActionKind.PLACE: 1.0, ActionKind.RETURN: 0.35}


def _typed(doc: Plan | Mapping[str, Any]) -> Plan:
    """The typed plan of ``doc`` (a schema-valid JSON is typed once; a :class:`Plan` is used as it is)."""
    return doc if isinstance(doc, Plan) else Plan.from_json(doc)


def write_gantt(
    doc: Plan | Mapping[str, Any], path: str | os.PathLike[str], title: str | None = None
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["text.parse_math"] = False  # ids and names are text, never math ("$\\frac{$")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    plan = _typed(doc)
    lanes = [*plan.robots, "table"]
    palette = [*plt.get_cmap("tab20").colors, *plt.get_cmap("tab20b").colors]  # 40 distinct colours
    colour = {p: palette[i % len(palette)] for i, p in enumerate(plan.plies)}
    fig, ax = plt.subplots(figsize=(max(8.0, min(30.0, plan.makespan_s / 12)), 1.1 * len(lanes) + 1.4))
    _carry(ax, plan, lanes, colour)
    for robot, first, second, t0, t1 in trips(plan):
        if robot not in lanes:
            continue
        y = lanes.index(robot)
        ax.add_patch(
            Rectangle(
                (t0, y - 0.36), t1 - t0, 0.9, fill=False, linestyle="--", linewidth=0.8, edgecolor="black"
            )
        )
        ax.text((t0 + t1) / 2, y - 0.38, f"{first}+{second}", ha="center", va="bottom", fontsize=6)
    for a in plan.actions:
        rows = [*a.robots, "table"] if a.kind is ActionKind.PICK else a.robots
        for lane in rows:
            y = lanes.index(lane)
            ax.barh(
                y,
                a.end_s - a.start_s,
                left=a.start_s,
                height=0.6,
                color=colour.get(a.ply, "grey"),
                alpha=ALPHA[a.kind],
                hatch=HATCH[a.kind],
                edgecolor="black",
                linewidth=0.4,
            )
            wide = a.end_s - a.start_s > plan.makespan_s / 60
            if a.kind is ActionKind.PLACE and (wide or a.from_ply):
                label = f"{a.from_ply}→{a.ply}" if a.from_ply else a.ply
                ax.text((a.start_s + a.end_s) / 2, y, label, ha="center", va="center", fontsize=6)
    ax.set_yticks(range(len(lanes)), lanes)
    ax.invert_yaxis()
    ax.set_xlabel("time [s]")
    ax.set_xlim(0, plan.makespan_s * 1.01 or 1)
    ax.grid(axis="x", linewidth=0.3)
    base = plan.baseline
    ratio = f", {base.ratio:.2f} × traditional" if base else ""
    ax.set_title(
        title
        or f"{plan.name or ''} — {plan.approach} ({plan.planner.engine}): "
        f"makespan {plan.makespan_s:.1f} s{ratio}",
        fontsize=9,
    )
    ax.legend(
        handles=[
            *(
                Patch(facecolor="grey", alpha=ALPHA[k], hatch=HATCH[k], edgecolor="black", label=k)
                for k in ActionKind
            ),
            Patch(facecolor="grey", edgecolor="none", label="carried (per gripper)"),
            *(
                [Patch(fill=False, linestyle="--", edgecolor="black", label="two-ply trip")]
                if any(a.from_ply for a in plan.actions)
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


def _gripper_robots(a: PlanAction) -> list[tuple[str, str]]:
    """(gripper, robot) of a plan action: a team lists its grippers robot by robot, as many each, in the
    order of its robots (core.analysis.grippers), so no robot is parsed out of a gripper id."""
    robots, grippers = list(a.robots), list(a.grippers)
    each = max(1, len(grippers) // len(robots))
    return [(g, robots[min(k // each, len(robots) - 1)]) for k, g in enumerate(grippers)]


def carried(doc: Plan | Mapping[str, Any]) -> list[tuple[str, str, str, float, float]]:
    """(robot, gripper, ply, from, to): each gripper holding a ply from its pick's end to its place's end."""
    plan = _typed(doc)
    picks = {a.ply: a for a in plan.of_kind(ActionKind.PICK)}
    out = []
    for a in plan.of_kind(ActionKind.PLACE):
        p = picks.get(a.ply)
        if p is None:
            continue
        for g, robot in _gripper_robots(a):
            out.append((robot, g, a.ply, p.end_s, a.end_s))
    return out


def trips(doc: Plan | Mapping[str, Any]) -> list[tuple[str, str, str, float, float]]:
    """(robot, first ply, second ply, from, to) of each two-ply trip: from the earlier of the two picks
    to the end of the place that starts at the first ply's drop."""
    out = [
        (a.robots[0], a.from_ply, a.ply, min(first.start_s, second.start_s), a.end_s)
        for first, second, a in _typed(doc).trips()
    ]
    return sorted(out, key=lambda t: t[3])


def _carry(ax: Any, plan: Plan, lanes: list[str], colour: dict[str, Any]) -> None:
    """Thin strips under each robot lane, one row per gripper in use, coloured by the ply held."""
    held = carried(plan)
    rows: dict[str, list[str]] = {}
    for robot, g, *_ in held:
        rows.setdefault(robot, [])
        if g not in rows[robot]:
            rows[robot].append(g)
    for robot, g, ply, t0, t1 in held:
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
