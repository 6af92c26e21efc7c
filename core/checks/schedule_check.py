"""The project's own independent schedule check.

:func:`check_schedule` verifies a :class:`~core.model.schedule.Schedule` against the
:class:`~core.model.instance.Instance` without trusting the planner (precedence, robot and table
exclusivity, what a robot holds, location consistency, durations, start and end at the table). A robot
holds one ply at a time, or — when the instance allows two plies per trip (core.analysis.trips) — two,
on distinct grippers, picked at the table one after the other and placed one after the other (the second
place starting at the first ply's drop, ``Action.from_ply``), then one return.
"""

from __future__ import annotations

from collections import defaultdict

from ..analysis.trips import TripModel, trip_model
from ..model.instance import Instance
from ..model.kinds import ActionKind
from ..model.schedule import EPS, KINDS, Action, Schedule


def check_schedule(instance: Instance, schedule: Schedule) -> list[str]:
    """All violations found (empty list = valid). Independent of how the schedule was made."""
    problems: list[str] = []
    robots = set(instance.robots)
    trips = trip_model(instance)
    picks: dict[str, Action] = {}
    places: dict[str, Action] = {}

    for a in schedule.actions:
        where = f"{a.kind} {a.ply or '-'} by {'+'.join(a.robots)} at {a.start_s:.2f}s"
        if a.kind not in KINDS:
            problems.append(f"{where}: unknown action kind")
            continue
        if a.end_s < a.start_s - EPS or a.start_s < -EPS:
            problems.append(f"{where}: bad times {a.start_s}..{a.end_s}")
        if not set(a.robots) <= robots:
            problems.append(f"{where}: unknown robot")
            continue
        if a.ply is None:
            problems.append(f"{where}: no ply")
            continue
        if a.ply not in instance.plies:
            problems.append(f"{where}: unknown ply")
            continue
        try:
            opt = instance.option(a.ply, a.option if a.option is not None else -1)
        except KeyError:
            problems.append(f"{where}: unknown gripper option {a.option}")
            continue
        if a.kind in (ActionKind.PICK, ActionKind.PLACE):
            if tuple(a.robots) != opt.robots or tuple(a.grippers) != opt.grippers:
                problems.append(f"{where}: robots/grippers differ from option {opt.index}")
            want = opt.pick_s if a.kind is ActionKind.PICK else opt.place_s
            if a.kind is ActionKind.PLACE and a.from_ply is not None:
                first = _from_option(instance, schedule, a.from_ply)
                if first is None or not trips.can_share(a.from_ply, first, a.ply, opt):
                    problems.append(
                        f"{where}: comes from the drop of {a.from_ply}, but the two may not share a trip"
                    )
                    continue
                want = trips.second_place_s(a.from_ply, first, a.ply, opt)
            seen = picks if a.kind is ActionKind.PICK else places
            if a.ply in seen:
                problems.append(f"{where}: ply {a.kind}ed twice")
            seen[a.ply] = a
        else:
            if len(a.robots) != 1 or a.robots[0] not in opt.robots:
                problems.append(f"{where}: return must be by one robot of option {opt.index}")
                continue
            want = opt.return_of(a.robots[0])
        if abs(a.duration_s - want) > 1e-3:
            problems.append(f"{where}: lasts {a.duration_s:.3f}s, option {opt.index} needs {want:.3f}s")

    for ply in instance.plies:
        if ply not in picks:
            problems.append(f"ply {ply} is never picked")
        if ply not in places:
            problems.append(f"ply {ply} is never placed")
        if ply in picks and ply in places:
            if picks[ply].option != places[ply].option:
                problems.append(
                    f"ply {ply}: picked with option {picks[ply].option}, placed with {places[ply].option}"
                )
            if places[ply].start_s < picks[ply].end_s - EPS:
                problems.append(f"ply {ply}: placed before its pick ended")

    for before, after in instance.precedence:
        if before in places and after in places and places[after].start_s < places[before].end_s - EPS:
            problems.append(
                f"precedence: {after} placed at {places[after].start_s:.2f}s before {before} "
                f"is down at {places[before].end_s:.2f}s"
            )

    ordered = sorted(picks.values(), key=lambda a: a.start_s)
    for prev, nxt in zip(ordered, ordered[1:], strict=False):
        if nxt.start_s < prev.end_s - EPS:
            problems.append(
                f"table: {nxt.ply} picked at {nxt.start_s:.2f}s while {prev.ply} is still on the "
                f"table until {prev.end_s:.2f}s"
            )

    problems += _check_lanes(instance, schedule, trips)
    return problems


def _from_option(instance: Instance, schedule: Schedule, ply: str):
    """The option ``ply`` is placed with in ``schedule`` (None: unknown)."""
    for a in schedule.actions:
        if a.kind is ActionKind.PLACE and a.ply == ply and a.option is not None:
            try:
                return instance.option(ply, a.option)
            except KeyError:
                return None
    return None


def _own_grippers(instance: Instance, a: Action, robot: str) -> tuple[str, ...]:
    """The action's grippers on ``robot``, as its option says (a gripper's id does not name its robot)."""
    try:
        own = (
            set(instance.option(a.ply, a.option).grippers_of(robot))
            if a.ply and a.option is not None
            else None
        )
    except (KeyError, IndexError, ValueError):
        own = None
    if own is None:  # no option to ask: a one-robot action owns its grippers
        return tuple(a.grippers) if a.robots == (robot,) else ()
    return tuple(g for g in a.grippers if g in own)


def _check_lanes(instance: Instance, schedule: Schedule, trips: TripModel) -> list[str]:
    """Per robot: its actions never overlap, and the location/holding state machine: picks only at the
    table with free grippers (a second ply only where the two may share a trip), a place of a held ply
    from the table or from the drop of the ply placed just before, returns from a drop empty-handed."""
    problems: list[str] = []
    lanes: dict[str, list[Action]] = defaultdict(list)
    for a in schedule.actions:
        for r in a.robots:
            lanes[r].append(a)
    for robot in instance.robots:
        lane = sorted(lanes.get(robot, []), key=lambda a: (a.start_s, a.end_s))
        for prev, nxt in zip(lane, lane[1:], strict=False):
            if nxt.start_s < prev.end_s - EPS:
                problems.append(
                    f"{robot}: {nxt.kind} {nxt.ply} at {nxt.start_s:.2f}s overlaps "
                    f"{prev.kind} {prev.ply} ending {prev.end_s:.2f}s"
                )
        at: str | None = None  # None: at the table; else the ply at whose drop the robot is
        holding: dict[str, tuple[str, ...]] = {}  # ply -> this robot's grippers holding it
        for a in lane:
            mine = _own_grippers(instance, a, robot)
            when = f"{robot}: {a.kind} {a.ply} at {a.start_s:.2f}s"
            if a.kind is ActionKind.PICK:
                if at is not None:
                    problems.append(f"{when}: not at the table")
                busy = {g for gs in holding.values() for g in gs} & set(mine)
                if busy:
                    problems.append(f"{when}: gripper {sorted(busy)[0]} already holds a ply")
                if len(holding) >= 2:
                    problems.append(f"{when}: would hold three plies ({', '.join(holding)} already)")
                elif holding and not _may_share(instance, trips, schedule, next(iter(holding)), a):
                    problems.append(
                        f"{when}: picks while holding {next(iter(holding))}, and the two may not share a trip"
                    )
                holding[a.ply] = mine
            elif a.kind is ActionKind.PLACE:
                if a.ply not in holding:
                    problems.append(f"{when}: places {a.ply} without holding it")
                if a.from_ply != at:
                    where = "the table" if at is None else f"the drop of {at}"
                    problems.append(
                        f"{when}: starts at {'the table' if a.from_ply is None else 'the drop of ' + a.from_ply}"
                        f" but the robot is at {where}"
                    )
                holding.pop(a.ply, None)
                at = a.ply
            else:
                if at is None:
                    problems.append(f"{robot}: returns at {a.start_s:.2f}s but is already at the table")
                elif a.ply != at:
                    problems.append(f"{when}: returns from the drop of {a.ply}, but the robot is at {at}'s")
                if holding:
                    problems.append(f"{when}: returns still holding {', '.join(holding)}")
                at = None
        if at is not None or holding:
            problems.append(f"{robot}: does not end at the table empty-handed")
    return problems


def _may_share(instance: Instance, trips: TripModel, schedule: Schedule, held: str, pick: Action) -> bool:
    first = _from_option(instance, schedule, held)
    try:
        second = instance.option(pick.ply, pick.option if pick.option is not None else -1)
    except KeyError:
        return False
    return first is not None and trips.can_share(held, first, pick.ply, second)
