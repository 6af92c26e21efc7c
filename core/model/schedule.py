"""Timed schedules: what every planner returns (checked by :mod:`core.checks.schedule_check`)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from .instance import Instance
from .kinds import ActionKind

KINDS = tuple(ActionKind)
EPS = 1e-6


@dataclass(frozen=True)
class Action:
    """One robot (or team) action. ``place`` includes the transport from the table to the tool."""

    kind: ActionKind
    ply: str | None
    robots: tuple[str, ...]
    grippers: tuple[str, ...]
    start_s: float
    end_s: float
    option: int | None = None
    #: a place that starts at this ply's drop (the second place of a two-ply trip); None: from the table
    from_ply: str | None = None

    def __post_init__(self) -> None:
        # planners and tests pass the JSON strings; the member is stored (ValueError on an unknown kind)
        object.__setattr__(self, "kind", ActionKind(self.kind))

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class Schedule:
    """A complete timed plan; ``planner`` holds engine facts (engine, status, wall_s, bounds, ...)."""

    approach: str
    actions: tuple[Action, ...]
    planner: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

    @property
    def makespan_s(self) -> float:
        return max((a.end_s for a in self.actions), default=0.0)

    def sorted(self) -> Schedule:
        order = {k: i for i, k in enumerate(KINDS)}
        key = lambda a: (a.start_s, a.end_s, order[a.kind], a.robots)  # noqa: E731
        return replace(self, actions=tuple(sorted(self.actions, key=key)))

    def lane(self, robot: str) -> list[Action]:
        return sorted((a for a in self.actions if robot in a.robots), key=lambda a: (a.start_s, a.end_s))

    def chosen_options(self) -> dict[str, int]:
        return {a.ply: a.option for a in self.actions if a.kind is ActionKind.PICK and a.ply is not None}


def cycle_actions(
    instance: Instance, ply: str, option_index: int, start_s: float, place_start_s: float | None = None
) -> tuple[Action, Action, list[Action]]:
    """Pick, place and per-robot return actions for one ply starting at ``start_s``.

    ``place_start_s`` lets a planner hold the ply (waiting for predecessors) before placing it.
    """
    opt = instance.option(ply, option_index)
    pick = Action(ActionKind.PICK, ply, opt.robots, opt.grippers, start_s, start_s + opt.pick_s, opt.index)
    p0 = pick.end_s if place_start_s is None else max(place_start_s, pick.end_s)
    place = Action(ActionKind.PLACE, ply, opt.robots, opt.grippers, p0, p0 + opt.place_s, opt.index)
    returns = [
        Action(
            ActionKind.RETURN,
            ply,
            (r,),
            opt.grippers_of(r),
            place.end_s,
            place.end_s + opt.return_of(r),
            opt.index,
        )
        for r in opt.robots
    ]
    return pick, place, returns
