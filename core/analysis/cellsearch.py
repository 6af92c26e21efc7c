"""The smallest layout change that lets a real arm lay an option: a search with the feasibility code.

A robot that names a model (``core.robot``) has no reach to raise: its links are the manufacturer's.
What an integrator can change is where the arm stands and where the work is: the rail's distance to the
tool (``axis.origin_mm`` across the rail), the base height (``base_height_mm``: a riser or a lower
column), the table's position (``table.center_mm``) and the carriage's pick position
(``table_axis_mm``). The IK with the joint ranges is not a sphere, so no formula gives the change: each
knob is stepped outward from the cell as it is (:data:`STEP_MM`, both ways, all knobs together, up to
:data:`LIMIT_MM`) and the first step the same feasibility predicate accepts is bisected down to
:data:`TOL_MM`; the smallest change over the knobs wins. The search runs only when a suggestion is asked
for (:class:`LazyFix`): the analysis itself never pays for it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..inputs.cell import Cell, Robot
from .cellfit import MARGIN_MM, CellChange, Fix, Way

#: the coarse step of the outward search (mm); a feasible window narrower than this may be missed
STEP_MM = 50.0
#: the largest change tried (mm): beyond it the layout is another cell, not a fix
LIMIT_MM = 1500.0
#: the bisection's resolution (mm)
TOL_MM = 1.0

#: ``ok(robot, table_shift_xy)``: whether the option is feasible with that robot and the table moved
Feasible = Callable[[Robot, np.ndarray], bool]


class LazyFix:
    """A :class:`Fix` computed on first use (``changes``, ``size_mm``, ``text``): the search is costly."""

    def __init__(self, make: Callable[[], Fix]) -> None:
        self._make = make

    @cached_property
    def fix(self) -> Fix:
        return self._make()

    @property
    def changes(self) -> tuple[CellChange, ...]:
        return self.fix.changes

    @property
    def size_mm(self) -> float:
        return self.fix.size_mm

    def text(self) -> str:
        return self.fix.text()


@dataclass(frozen=True)
class Knob:
    """One layout key an integrator can change, searched in one direction (``sign``)."""

    path: tuple[str | int, ...]
    label: str
    old: float
    sign: float
    lo: float = -math.inf  # the new value's bounds
    hi: float = math.inf
    way: Way | None = None  # None: RAISE or LOWER by the direction

    def value(self, delta: float) -> float:
        return self.old + self.sign * delta

    def allows(self, delta: float) -> bool:
        return self.lo <= self.value(delta) <= self.hi

    def change(self, delta: float) -> CellChange:
        new = round(self.value(delta), 3)
        way = self.way or (Way.RAISE if self.sign > 0 else Way.LOWER)
        return CellChange(self.path, self.label, round(self.old, 3), new, way)


def knobs(cell: Cell, robot: Robot) -> list[Knob]:
    """The layout keys of ``robot`` and the table, each way."""
    k = next(i for i, r in enumerate(cell.robots) if r.id == robot.id)
    rid, out = robot.id, []
    for s in (1.0, -1.0):
        out += [
            Knob(
                ("robots", k, "axis", "origin_mm", 1),
                f"robots[{rid}].axis.origin_mm[1]",
                robot.axis.origin_mm[1],
                s,
            ),
            Knob(
                ("robots", k, "base_height_mm"),
                f"robots[{rid}].base_height_mm",
                robot.base_height_mm,
                s,
                lo=0.0,
            ),
            Knob(("table", "center_mm", 0), "table.center_mm[0]", cell.table.center_mm[0], s),
            Knob(("table", "center_mm", 1), "table.center_mm[1]", cell.table.center_mm[1], s),
            Knob(
                ("robots", k, "table_axis_mm"),
                f"robots[{rid}].table_axis_mm",
                robot.table_axis_mm,
                s,
                robot.axis.min_mm,
                robot.axis.max_mm,
                Way.SET,
            ),
        ]
    return out


def variant(robot: Robot, knob: Knob, delta: float) -> tuple[Robot, np.ndarray]:
    """The robot and the table's shift (x, y mm) with ``knob`` changed by ``delta``."""
    v, shift = knob.value(delta), np.zeros(2)
    key = knob.path[-2:] if knob.path[0] == "robots" else knob.path
    if key == ("origin_mm", 1):
        o = robot.axis.origin_mm
        robot = replace(robot, axis=replace(robot.axis, origin_mm=(o[0], v, o[2])))
    elif key[-1] == "base_height_mm":
        robot = replace(robot, base_height_mm=v)
    elif key[-1] == "table_axis_mm":
        robot = replace(robot, table_axis_mm=v)
    else:
        shift[int(knob.path[-1])] = knob.sign * delta
    return robot, shift


def _bisect(ok: Callable[[float], bool], lo: float, hi: float) -> float:
    """The smallest feasible change in (lo, hi] to :data:`TOL_MM`, ``hi`` feasible and ``lo`` not."""
    while hi - lo > TOL_MM:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def smallest(cell: Cell, robot: Robot, feasible: Feasible) -> Fix:
    """The smallest single-key layout change (:func:`knobs`) that ``feasible`` accepts, whole mm plus
    :data:`MARGIN_MM` (checked again at that value), or no change when none within :data:`LIMIT_MM` is."""
    all_knobs = knobs(cell, robot)

    def ok(knob: Knob, delta: float) -> bool:
        return knob.allows(delta) and feasible(*variant(robot, knob, delta))

    steps = int(LIMIT_MM / STEP_MM)
    for k in range(1, steps + 1):
        hits = [kn for kn in all_knobs if ok(kn, k * STEP_MM)]
        if not hits:
            continue
        best: tuple[float, Knob] | None = None
        for kn in hits:
            d = _bisect(lambda x, kn=kn: ok(kn, x), (k - 1) * STEP_MM, k * STEP_MM)
            d = next((r for r in (math.ceil(d + MARGIN_MM), math.ceil(d)) if ok(kn, r)), d)
            if best is None or d < best[0]:
                best = (d, kn)
        assert best is not None
        return Fix((best[1].change(best[0]),))
    return Fix(())
