"""The smallest cell change that fixes a reach or fit refusal, as keys of cell.json.

A refusal that names no distance and no fix makes a user iterate on the cell by hand ("R1 cannot reach
the grip points on the table": by how much, and what to move?). Each reach/fit check here says how far
it misses and which one key of the cell (or the fewest keys) would make it pass: the carriage's pick
position ``table_axis_mm``, the rail's range ``axis.min_mm`` / ``axis.max_mm``, the robot's
``reach_mm``, the table's ``size_mm``. ``plyteam analyze --suggest-cell`` merges them into one cell
diff (:func:`merge`, :func:`apply`).

The geometry is that of :class:`core.inputs.cell.Robot`: the shoulder at ``origin + a·direction +
base_height·z`` reaches a point within ``reach_mm``; the carriage position ``a`` stays in the range.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from ..inputs.cell import Cell, Robot, Table

#: suggested lengths are rounded up to whole millimetres plus this margin, so a point exactly on the
#: limit is not lost to rounding when the cell is read back
MARGIN_MM = 1.0


class Way(Enum):
    """How a suggestion for one key combines with another for the same key."""

    RAISE = "raise"  # the larger value fixes both (reach, axis max, table size)
    LOWER = "lower"  # the smaller value fixes both (axis min)
    SET = "set"  # one value (table_axis_mm): the first one wins, the rest are reported


@dataclass(frozen=True)
class CellChange:
    """One key of cell.json (``path`` into the document) from ``old`` to ``new``."""

    path: tuple[str | int, ...]
    label: str  # "robots[R1].axis.max_mm"
    old: Any
    new: Any
    way: Way

    def text(self) -> str:
        return f"{self.label} {show(self.old)} → {show(self.new)}"

    @property
    def size_mm(self) -> float:
        """How much it changes (mm): to choose the smallest of alternative fixes."""
        if isinstance(self.new, list):
            return float(sum(abs(a - b) for a, b in zip(self.new, self.old, strict=True)))
        return abs(float(self.new) - float(self.old))

    def to_json(self) -> dict[str, Any]:
        return {"key": self.label, "old": self.old, "new": self.new}


def show(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(show(x) for x in v) + "]"
    return f"{float(v):g}"


@dataclass(frozen=True)
class Fix:
    """The changes that together fix one refusal (usually one)."""

    changes: tuple[CellChange, ...]

    def text(self) -> str:
        return " and ".join(c.text() for c in self.changes) + " fixes it"

    @property
    def size_mm(self) -> float:
        return sum(c.size_mm for c in self.changes)


def _up(x: float) -> float:
    return float(math.ceil(x + MARGIN_MM))


def _down(x: float) -> float:
    return float(math.floor(x - MARGIN_MM))


def _robot_key(cell: Cell, robot: Robot, *keys: str) -> tuple[tuple[str | int, ...], str]:
    k = next(i for i, r in enumerate(cell.robots) if r.id == robot.id)
    return ("robots", k, *keys), f"robots[{robot.id}]." + ".".join(keys)


def change(cell: Cell, robot: Robot, keys: tuple[str, ...], old: float, new: float, way: Way) -> CellChange:
    path, label = _robot_key(cell, robot, *keys)
    return CellChange(path, label, round(float(old), 3), round(float(new), 3), way)


def carriage_interval(robot: Robot, points: np.ndarray) -> tuple[float, float] | None:
    """Carriage positions (along the rail, unbounded) from which the shoulder reaches every point, or
    None. Each point is reached from an interval ``along ± sqrt(reach² - across²)``; all of them from
    the intersection."""
    d = np.asarray(robot.axis.direction, float)
    q = np.atleast_2d(points) - robot.shoulder(0.0)
    along = q @ d
    across2 = np.einsum("ij,ij->i", q, q) - along**2
    room = robot.reach_mm**2 - across2
    if np.any(room < 0):
        return None
    w = np.sqrt(room)
    lo, hi = float((along - w).max()), float((along + w).min())
    return (lo, hi) if lo <= hi else None


def farthest(robot: Robot, a: float, points: np.ndarray) -> float:
    """Distance (mm) from the shoulder at ``a`` to the farthest point."""
    return float(np.linalg.norm(np.atleast_2d(points) - robot.shoulder(a), axis=1).max())


def best_carriage(robot: Robot, points: np.ndarray) -> float:
    """The carriage position in the axis range nearest to all points at once (least farthest
    distance: a convex function of the position, so a golden-section search finds it)."""
    lo, hi = robot.axis.min_mm, robot.axis.max_mm
    g = (math.sqrt(5) - 1) / 2
    for _ in range(80):
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if farthest(robot, m1, points) <= farthest(robot, m2, points):
            hi = m2
        else:
            lo = m1
    return (lo + hi) / 2


def reach_raise(cell: Cell, robot: Robot, a: float, points: np.ndarray) -> Fix:
    """A longer reach (the farthest point from the shoulder at ``a``)."""
    need = farthest(robot, a, points)
    return Fix((change(cell, robot, ("reach_mm",), robot.reach_mm, _up(need), Way.RAISE),))


def table_pick_fix(cell: Cell, robot: Robot, grips: np.ndarray) -> Fix:
    """The fewest changes that let ``robot`` reach ``grips`` (on the table) from its pick position:
    move ``table_axis_mm`` within the rail's range; else lengthen the rail and move it there; else a
    longer reach (from the best carriage position in the range, with the pick moved there)."""
    ax = robot.axis
    span = carriage_interval(robot, grips)
    if span is not None:
        lo, hi = span
        if hi >= ax.min_mm and lo <= ax.max_mm:  # within the range: move the pick position only
            lo_r, hi_r = max(lo, ax.min_mm), min(hi, ax.max_mm)
            new = robot.table_axis_mm  # nearest the old position, whole mm a margin inside the interval
            if new < lo_r:
                new = _up(lo_r)
            elif new > hi_r:
                new = _down(hi_r)
            if not lo_r <= new <= hi_r:
                new = (lo_r + hi_r) / 2
            return Fix((change(cell, robot, ("table_axis_mm",), robot.table_axis_mm, new, Way.SET),))
        if lo > ax.max_mm:
            new = _up(lo)
            return Fix(
                (
                    change(cell, robot, ("axis", "max_mm"), ax.max_mm, new, Way.RAISE),
                    change(cell, robot, ("table_axis_mm",), robot.table_axis_mm, new, Way.SET),
                )
            )
        new = _down(hi)
        return Fix(
            (
                change(cell, robot, ("axis", "min_mm"), ax.min_mm, new, Way.LOWER),
                change(cell, robot, ("table_axis_mm",), robot.table_axis_mm, new, Way.SET),
            )
        )
    a = best_carriage(robot, grips)
    if abs(a - robot.table_axis_mm) < 1.0:
        return reach_raise(cell, robot, robot.table_axis_mm, grips)
    return Fix(
        (
            change(cell, robot, ("table_axis_mm",), robot.table_axis_mm, round(a), Way.SET),
            *reach_raise(cell, robot, round(a), grips).changes,
        )
    )


def drop_fix(cell: Cell, robot: Robot, wanted: float, drops: np.ndarray) -> Fix:
    """The fewest changes that let ``robot`` reach ``drops`` with its carriage where the analysis puts
    it (``wanted``: abreast of the drops, clamped to the range): lengthen the rail towards the drops
    just far enough, else a longer reach from there."""
    ax = robot.axis
    span = carriage_interval(robot, drops)
    if span is not None and wanted > ax.max_mm and span[0] > ax.max_mm:
        new = min(_up(span[0]), span[1]) if span[1] - span[0] > 2 * MARGIN_MM else span[0]
        return Fix((change(cell, robot, ("axis", "max_mm"), ax.max_mm, new, Way.RAISE),))
    if span is not None and wanted < ax.min_mm and span[1] < ax.min_mm:
        new = max(_down(span[1]), span[0]) if span[1] - span[0] > 2 * MARGIN_MM else span[1]
        return Fix((change(cell, robot, ("axis", "min_mm"), ax.min_mm, new, Way.LOWER),))
    return reach_raise(cell, robot, ax.clamp(wanted), drops)


def anywhere_fix(cell: Cell, robot: Robot, points: np.ndarray) -> Fix:
    """Changes that let ``robot`` reach each point from some carriage position (one at a time, as
    the ply-level reach check asks): lengthen the rail, or where no position would do, a longer reach
    from the nearest end of the range."""
    ax = robot.axis
    new_max, new_min, reach = ax.max_mm, ax.min_mm, robot.reach_mm
    for p in np.atleast_2d(points):
        span = carriage_interval(robot, p[None, :])
        if span is None:
            reach = max(reach, farthest(robot, ax.clamp(_along(robot, p)), p[None, :]))
        elif span[0] > ax.max_mm:
            new_max = max(new_max, span[0])
        elif span[1] < ax.min_mm:
            new_min = min(new_min, span[1])
    out = []
    if new_max > ax.max_mm:
        out.append(change(cell, robot, ("axis", "max_mm"), ax.max_mm, _up(new_max), Way.RAISE))
    if new_min < ax.min_mm:
        out.append(change(cell, robot, ("axis", "min_mm"), ax.min_mm, _down(new_min), Way.LOWER))
    if reach > robot.reach_mm:
        out.append(change(cell, robot, ("reach_mm",), robot.reach_mm, _up(reach), Way.RAISE))
    return Fix(tuple(out))


def _along(robot: Robot, p: np.ndarray) -> float:
    return float((np.asarray(p) - robot.shoulder(0.0)) @ np.asarray(robot.axis.direction, float))


def span_fix(cell: Cell, robot: Robot, span_mm: float) -> Fix:
    """A gripper bar that spans ``span_mm`` (the rims' distance)."""
    if span_mm > robot.span_max_mm:
        return Fix((change(cell, robot, ("span_max_mm",), robot.span_max_mm, _up(span_mm), Way.RAISE),))
    return Fix((change(cell, robot, ("span_min_mm",), robot.span_min_mm, _down(span_mm), Way.LOWER),))


def team_span_fix(cell: Cell, span_mm: float) -> Fix:
    """A team allowed to hold a ply ``span_mm`` apart."""
    new = max(0.0, _down(span_mm))
    return Fix(
        (CellChange(("team_span_min_mm",), "team_span_min_mm", cell.team_span_min_mm, new, Way.LOWER),)
    )


def table_size_fix(length_mm: float, width_mm: float, table: Table, tool_xy: np.ndarray | None = None) -> Fix:
    """A table at least as large as the flat pattern's enclosing rectangle. Grown about its centre it
    would reach under a mould beside it, so it grows away from the tool (``tool_xy``, the tool's
    points in plan view): along each of its axes whose edge faces the tool, the centre moves back by
    half the growth and that edge stays where it is."""
    old = [float(x) for x in table.size_mm]
    new = [max(old[0], _up(length_mm)), max(old[1], _up(width_mm))]
    out = [CellChange(("table", "size_mm"), "table.size_mm", old, new, Way.RAISE)]
    if tool_xy is not None and len(tool_xy):
        a = math.radians(table.angle_deg)
        axes = (np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)]))
        c = np.asarray(table.center_mm, float)
        shift = np.zeros(2)
        for k, ax in enumerate(axes):
            grow = new[k] - old[k]
            rel = (np.asarray(tool_xy, float)[:, :2] - c) @ ax
            if grow > 0 and (rel.min() >= old[k] / 2 or rel.max() <= -old[k] / 2):  # the tool on one side
                shift -= np.sign(rel.mean()) * grow / 2 * ax
        if np.any(shift != 0):
            moved = [round(float(x), 3) for x in c + shift]
            out.append(
                CellChange(("table", "center_mm"), "table.center_mm", [float(x) for x in c], moved, Way.SET)
            )
    return Fix(tuple(out))


def merge(fixes: list[Fix]) -> tuple[list[CellChange], list[str]]:
    """One change per key: the largest raise, the smallest lower, the first set (later different sets
    reported as conflicts, one line each)."""
    out: dict[str, CellChange] = {}
    conflicts: list[str] = []
    for f in fixes:
        for c in f.changes:
            have = out.get(c.label)
            if have is None:
                out[c.label] = c
            elif c.way is Way.RAISE:
                if isinstance(c.new, list):
                    out[c.label] = CellChange(
                        c.path,
                        c.label,
                        have.old,
                        [max(a, b) for a, b in zip(have.new, c.new, strict=True)],
                        c.way,
                    )
                elif c.new > have.new:
                    out[c.label] = CellChange(c.path, c.label, have.old, c.new, c.way)
            elif c.way is Way.LOWER:
                if c.new < have.new:
                    out[c.label] = CellChange(c.path, c.label, have.old, c.new, c.way)
            elif c.new != have.new:
                conflicts.append(f"{c.label}: another ply needs {show(c.new)} (kept {show(have.new)})")
    return list(out.values()), conflicts


def apply(doc: dict[str, Any], changes: list[CellChange]) -> dict[str, Any]:
    """A copy of the cell document with the changes made."""
    new = copy.deepcopy(doc)
    for c in changes:
        node: Any = new
        for k in c.path[:-1]:
            node = node[k]
        node[c.path[-1]] = c.new
    return new
