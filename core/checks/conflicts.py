"""Spatial conflicts between the robots: shared tool regions and crossing on the linear axes.

Rules of the cell, checked for every approach's schedule and enforced by the CP-SAT model (and, for the
workspace rule, by the ENHSP models):

* **Regions** — two robots must not drop plies whose draped regions (:class:`~core.model.instance.Region`
  boxes) are closer than ``safety_distance_mm`` (or touch) at the same time. A robot works in a ply's
  region during that ply's ``place`` action (transport + drop), so the place actions of two such plies
  done by different robots must not overlap in time.
* **Axes** — when ``axes_may_cross`` is false the carriages keep the order of their table positions
  (``table_axis_mm``; ties by robot order) along X at every instant. A carriage stands still while
  picking, waiting or idle, and moves linearly during ``place`` (table → drop position ``axis_mm``) and
  ``return`` (back), exactly the ``axis`` ``from_mm``/``to_mm`` of the plan JSON.
* **Workspace** (:mod:`core.checks.workspace`, when ``Instance.workspace_model``) — the arms with what they
  carry, including the transport from the table to the drop and back and the approach to the shared
  table, keep the safety distance. Without it the plan still carries the workspace check's findings as
  ``workspace_advisory``.
* **Verified** (``Instance.phase_conflicts``, from ``plyteam plan --verify``) — phase pairs whose motion
  collided in the motion check (core.planning.verify) may not overlap in time when different robots do
  them.

:func:`spatial_violations` checks a finished schedule exactly; :func:`region_conflicts`,
:func:`axis_conflicts` and :func:`axis_blocked_options` give the planner-side pairs (conservative: axis
spans instead of exact trajectories).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from itertools import combinations

from ..model.instance import Instance, Option
from ..model.kinds import ActionKind
from ..model.schedule import EPS, Action, Schedule
from .workspace import enforced, extra_violations, modelled, workspace_violations

AXIS_TOLERANCE_MM = 1.0


def regions_conflict(instance: Instance, a: str, b: str) -> bool:
    """True if robots may not work on plies ``a`` and ``b`` at the same time (None region: unknown, no)."""
    ra, rb = instance.region_of(a), instance.region_of(b)
    if ra is None or rb is None or a == b:
        return False
    d = ra.distance(rb)
    return d <= 0.0 or d < instance.safety_distance_mm


def region_conflicts(instance: Instance) -> list[tuple[str, str]]:
    """Ply pairs (plybook order) whose regions are within the safety distance of each other."""
    if not instance.regions:
        return []
    return [(a, b) for a, b in combinations(instance.plies, 2) if regions_conflict(instance, a, b)]


def _axis_order(instance: Instance) -> list[tuple[str, str]]:
    """Robot pairs (behind, ahead) along X by their table positions; empty if crossing is allowed."""
    if instance.axes_may_cross or not instance.table_axis_mm:
        return []
    ranked = sorted(instance.robots, key=lambda r: (instance.table_axis_of(r), instance.robots.index(r)))
    return list(combinations(ranked, 2))


def _span(instance: Instance, opt: Option, robot: str) -> tuple[float, float] | None:
    home, tool = instance.table_axis_of(robot), opt.axis_of(robot)
    if home is None or tool is None:
        return None
    return min(home, tool), max(home, tool)


@dataclass(frozen=True)
class AxisConflict:
    """Ply ``a`` with option ``option_a`` (robot ``robot_a``) and ply ``b`` with ``option_b`` may not
    move (place + return) at the same time: their axis spans would let the carriages cross."""

    a: str
    option_a: int
    robot_a: str
    b: str
    option_b: int
    robot_b: str


def axis_conflicts(instance: Instance) -> list[AxisConflict]:
    """Option pairs of different plies whose axis spans overlap in the wrong order."""
    out: list[AxisConflict] = []
    for behind, ahead in _axis_order(instance):
        moves_behind = [
            (p, o)
            for p, opts in zip(instance.plies, instance.options, strict=True)
            for o in opts
            if behind in o.robots and ahead not in o.robots
        ]
        moves_ahead = [
            (p, o)
            for p, opts in zip(instance.plies, instance.options, strict=True)
            for o in opts
            if ahead in o.robots and behind not in o.robots
        ]
        for pa, oa in moves_behind:
            sa = _span(instance, oa, behind)
            if sa is None:
                continue
            for pb, ob in moves_ahead:
                sb = _span(instance, ob, ahead)
                if pa != pb and sb is not None and sa[1] > sb[0] + AXIS_TOLERANCE_MM:
                    out.append(AxisConflict(pa, oa.index, behind, pb, ob.index, ahead))
    return out


def axis_blocked_options(instance: Instance) -> set[tuple[str, int]]:
    """Options that cross a robot standing at its table position (or a team option crossing itself).

    The planner avoids them where the ply has another option; the exact check reports any that remain.
    """
    blocked: set[tuple[str, int]] = set()
    for behind, ahead in _axis_order(instance):
        home_behind, home_ahead = instance.table_axis_of(behind), instance.table_axis_of(ahead)
        for ply, opts in zip(instance.plies, instance.options, strict=True):
            for o in opts:
                if behind in o.robots and ahead in o.robots:
                    xb, xa = o.axis_of(behind), o.axis_of(ahead)
                    if xb is not None and xa is not None and xb > xa + AXIS_TOLERANCE_MM:
                        blocked.add((ply, o.index))
                elif behind in o.robots:
                    span = _span(instance, o, behind)
                    if span and span[1] > home_ahead + AXIS_TOLERANCE_MM:
                        blocked.add((ply, o.index))
                elif ahead in o.robots:
                    span = _span(instance, o, ahead)
                    if span and span[0] < home_behind - AXIS_TOLERANCE_MM:
                        blocked.add((ply, o.index))
    return blocked


def _overlap(a: Action, b: Action) -> bool:
    return a.start_s < b.end_s - EPS and b.start_s < a.end_s - EPS


def region_violations(instance: Instance, schedule: Schedule) -> list[str]:
    places = [a for a in schedule.actions if a.kind is ActionKind.PLACE and a.ply is not None]
    out = []
    for a, b in combinations(sorted(places, key=lambda x: x.start_s), 2):
        if (
            set(a.robots) & set(b.robots)
            or not _overlap(a, b)
            or not regions_conflict(instance, a.ply, b.ply)
        ):
            continue
        ra, rb = instance.region_of(a.ply), instance.region_of(b.ply)
        out.append(
            f"region: {'+'.join(a.robots)} drops {a.ply} ({a.start_s:.2f}-{a.end_s:.2f}s) while "
            f"{'+'.join(b.robots)} drops {b.ply} ({b.start_s:.2f}-{b.end_s:.2f}s), regions "
            f"{ra.distance(rb):.1f} mm apart (safety {instance.safety_distance_mm:.1f} mm)"
        )
    return out


def trajectory(instance: Instance, schedule: Schedule, robot: str) -> list[tuple[float, float]]:
    """Breakpoints (time, axis mm) of the robot's carriage; linear in between, constant after the last."""
    home = instance.table_axis_of(robot)
    if home is None:
        return []
    points = [(0.0, home)]
    for a in schedule.lane(robot):
        if a.kind is ActionKind.PICK or a.ply is None or a.option is None:
            continue
        tool = instance.option(a.ply, a.option).axis_of(robot)
        if tool is None:
            return []
        frm, to = (home, tool) if a.kind is ActionKind.PLACE else (tool, home)
        points += [(a.start_s, frm), (a.end_s, to)]
    return points


def _at(points: list[tuple[float, float]], t: float) -> float:
    if t <= points[0][0]:
        return points[0][1]
    for (t0, x0), (t1, x1) in zip(points, points[1:], strict=False):
        if t0 <= t <= t1:
            return x0 if t1 - t0 < EPS else x0 + (x1 - x0) * (t - t0) / (t1 - t0)
    return points[-1][1]


def _ply_at(schedule: Schedule, robot: str, t: float) -> str:
    for a in schedule.lane(robot):
        if a.start_s - EPS <= t <= a.end_s + EPS and a.kind is not ActionKind.PICK:
            return f"{a.kind} {a.ply}"
    return "at the table"


def axis_violations(instance: Instance, schedule: Schedule) -> list[str]:
    """Exact check of the carriage order (piecewise-linear positions: extremes sit at breakpoints)."""
    out = []
    for behind, ahead in _axis_order(instance):
        pb, pa = trajectory(instance, schedule, behind), trajectory(instance, schedule, ahead)
        if not pb or not pa:
            continue
        times = sorted({t for t, _ in pb} | {t for t, _ in pa})
        worst = max(times, key=lambda t: _at(pb, t) - _at(pa, t))
        excess = _at(pb, worst) - _at(pa, worst)
        if excess > AXIS_TOLERANCE_MM:
            out.append(
                f"axes: {behind} ({_ply_at(schedule, behind, worst)}) is {excess:.0f} mm past {ahead} "
                f"({_ply_at(schedule, ahead, worst)}) at {worst:.2f}s but the cell forbids crossing"
            )
    return out


def spatial_violations(instance: Instance, schedule: Schedule) -> list[str]:
    """Every spatial rule the schedule breaks, one readable line each (empty = none)."""
    found = (
        region_violations(instance, schedule)
        + axis_violations(instance, schedule)
        + extra_violations(instance, schedule)
    )
    return found + workspace_violations(instance, schedule) if enforced(instance) else found


def summary(instance: Instance, schedule: Schedule) -> dict[str, object]:
    """The plan's ``checks.spatial_conflicts`` entry: what was checked and what was found."""
    found = spatial_violations(instance, schedule)
    by_rule: dict[str, int] = defaultdict(int)
    for line in found:
        by_rule[line.split(":", 1)[0]] += 1
    return {
        "ok": not found,
        "safety_distance_mm": instance.safety_distance_mm,
        "axes_may_cross": instance.axes_may_cross,
        "conflicting_ply_pairs": len(region_conflicts(instance)),
        "workspace_model": enforced(instance),
        "violations": found,
        "counts": dict(by_rule),
        **({"verified_pairs": len(instance.phase_conflicts)} if instance.phase_conflicts else {}),
        **(
            {}
            if enforced(instance) or not modelled(instance)
            else {"workspace_advisory": advisory(instance, schedule)}
        ),
    }


def advisory(instance: Instance, schedule: Schedule) -> dict[str, object]:
    """The workspace check of a plan made without the workspace rule: reported, not enforced, so that
    a plan whose arms would meet says so (``plyteam plan --workspace-model`` plans around them)."""
    found = workspace_violations(instance, schedule)
    return {"enforced": False, "violations": len(found), "first": found[:5]}
