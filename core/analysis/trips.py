"""Two plies per trip: when a robot may carry two plies, and how long the move between their drops takes.

A robot has two grippers. Holding ply A on one, it may pick ply B with the other before placing A
(the table still holds one ply at a time), then place both and return once: pick A, pick B, place A,
place B, return. Only what the instance already knows is used (no new cell data):

* **Who may share a trip** — two plies handled by one robot with single-gripper options on *distinct*
  grippers of that robot, and the carried ply clears the table while the other is picked: the robot
  spreads its grippers as far as it can (``span``: the cell's ``span_max_mm``, ``Rail.gripper_span_mm``;
  for a hand-made instance without it the largest distance of the two grip points of its two-gripper
  options), and the two plies' reach from their grippers (``Option.payload_mm``, half the narrower
  horizontal extent, an over-estimate) must fit in it, so the carried ply hangs beside the table's ply,
  not on it. A robot without a known span carries one ply at a time. Off with the workspace model, with
  verified phase conflicts (``plyteam plan --verify``) or when carriages may not cross (their rules assume one ply per trip).
* **The carried ply during the second pick** — it stays on its gripper, lifted (its own pick ended
  with the lift); the second pick lasts the option's ``pick_s`` as usual.
* **The second place** starts at the first ply's drop instead of the table: retract from the first drop,
  move to the second drop, drape it — the formulas of core/analysis/durations.py applied to the drop-to-drop move.
  Its duration is ``min(return_A + place_B, retract + max(axis_AB / v_axis, arm_AB / v_arm) + drape_B)``:
  the first term is the path via the table (always possible); in the second the drape is
  ``place_s − transport_s``, ``axis_AB`` the carriage travel between the two drop positions and
  ``arm_AB`` the change of the gripper point relative to the shoulder (the mean of the robot's gripper
  points, as for a transport). The speeds and the retract are the cell's (``Rail``, filled by
  core/analysis/durations.py). A hand-made instance without them gets safe estimates from its options: a
  transport lasts at least its carriage travel and its arm move, so ``v ≥ distance / transport_s`` for
  every option (lower bounds of the speeds), and the retract is at most the robot's shortest return
  (a return is carriage travel + retract). Every estimate over-states the move, never under-states it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.instance import Instance, Option


def _mean(points: list[list[float]]) -> tuple[float, float, float]:
    n = len(points)
    return (sum(p[0] for p in points) / n, sum(p[1] for p in points) / n, sum(p[2] for p in points) / n)


def _sub(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(x - y for x, y in zip(a, b, strict=True))


def _norm(v: tuple[float, ...]) -> float:
    return math.sqrt(sum(x * x for x in v))


@dataclass(frozen=True)
class RobotMotion:
    """What the instance reveals of one robot's motion: lower bounds of its speeds, an upper bound of
    its retract, and how far apart it can hold two grippers (None: unknown)."""

    axis_speed: float | None
    arm_speed: float | None
    retract_s: float
    span_mm: float | None


@dataclass(frozen=True)
class TripModel:
    """The two-per-trip rules of one instance (build once with :func:`trip_model`, then query)."""

    instance: Instance
    robots: dict[str, RobotMotion]

    @property
    def enabled(self) -> bool:
        inst = self.instance
        return (
            inst.two_per_trip
            and not inst.workspace_model
            and inst.axes_may_cross
            and not inst.phase_conflicts
        )

    def can_share(self, a: str, oa: Option, b: str, ob: Option) -> bool:
        """May one robot hold ply ``a`` (option ``oa``) and ply ``b`` (``ob``) at once?"""
        if not self.enabled or a == b or oa.robots != ob.robots or len(oa.robots) != 1:
            return False
        if len(oa.grippers) != 1 or len(ob.grippers) != 1 or oa.grippers == ob.grippers:
            return False
        span = self.robots[oa.robots[0]].span_mm
        return span is not None and oa.payload_mm + ob.payload_mm <= span

    def second_place_s(self, first: str, of: Option, second: str, os_: Option) -> float:
        """The place of ``second`` when the robot comes from the drop of ``first`` (see the module doc)."""
        robot = of.robots[0]
        via_table = of.return_of(robot) + os_.place_s
        direct = self._direct_s(robot, of, os_)
        return round(via_table if direct is None else min(via_table, direct), 6)

    def _direct_s(self, robot: str, of: Option, os_: Option) -> float | None:
        m = self.robots[robot]
        if (
            os_.transport_s is None
            or not of.drops
            or not os_.drops
            or m.axis_speed is None
            or m.arm_speed is None
        ):
            return None
        rail = self.instance.rail_of(robot)
        a_f, a_s = of.axis_of(robot), os_.axis_of(robot)
        if rail is None or a_f is None or a_s is None:
            return None
        arm_f = _sub(_mean([d["position_mm"] for d in of.drops]), rail.shoulder(a_f))
        arm_s = _sub(_mean([d["position_mm"] for d in os_.drops]), rail.shoulder(a_s))
        move = max(abs(a_s - a_f) / m.axis_speed, _norm(_sub(arm_s, arm_f)) / m.arm_speed)
        return m.retract_s + move + max(0.0, os_.place_s - os_.transport_s)


def _motion(instance: Instance, robot: str) -> RobotMotion:
    rail, table = instance.rail_of(robot), instance.table_axis_of(robot)
    axis_v = arm_v = 0.0
    retract = math.inf
    span: float | None = None
    for opts in instance.options:
        for o in opts:
            if robot not in o.robots:
                continue
            retract = min(retract, o.return_of(robot))
            mine_g, mine_d = o.poses_of(robot, o.grips), o.poses_of(robot, o.drops)
            if len(o.robots) == 1 and len(mine_g) == 2:
                gap = _norm(_sub(tuple(mine_g[0]["position_mm"]), tuple(mine_g[1]["position_mm"])))
                span = gap if span is None else max(span, gap)
            a = o.axis_of(robot)
            if not o.transport_s or o.transport_s <= 0 or a is None or table is None:
                continue
            axis_v = max(axis_v, abs(a - table) / o.transport_s)
            if rail is not None and mine_g and mine_d:
                grip = _sub(_mean([g["position_mm"] for g in mine_g]), rail.shoulder(table))
                drop = _sub(_mean([d["position_mm"] for d in mine_d]), rail.shoulder(a))
                arm_v = max(arm_v, _norm(_sub(drop, grip)) / o.transport_s)
    if rail is not None and rail.gripper_span_mm is not None:
        span = rail.gripper_span_mm
    if rail is not None and rail.axis_speed_mm_s and rail.arm_speed_mm_s and rail.retract_s is not None:
        return RobotMotion(rail.axis_speed_mm_s, rail.arm_speed_mm_s, rail.retract_s, span)
    return RobotMotion(axis_v or None, arm_v or None, 0.0 if retract == math.inf else retract, span)


def trip_model(instance: Instance) -> TripModel:
    return TripModel(instance, {r: _motion(instance, r) for r in instance.robots})


def trip_pairs(instance: Instance, model: TripModel | None = None) -> list[tuple[str, int, str, int]]:
    """Every (ply a, option of a, ply b, option of b), a before b in plybook order, that may share a trip."""
    model = model or trip_model(instance)
    if not model.enabled:
        return []
    out = []
    for i, a in enumerate(instance.plies):
        for b in instance.plies[i + 1 :]:
            for oa in instance.options_of(a):
                for ob in instance.options_of(b):
                    if model.can_share(a, oa, b, ob):
                        out.append((a, oa.index, b, ob.index))
    return out
