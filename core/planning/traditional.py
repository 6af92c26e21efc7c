"""The baseline every other approach is measured against: how the cell is run today.

Plies go one after another in plybook order, each with its first gripper option, and the next ply is
only picked when every robot of the previous one is back at the table: no parallelism at all.
"""

from __future__ import annotations

import time

from ..model.instance import Instance
from ..model.schedule import Action, Schedule, cycle_actions
from .kinds import Approach, Engine, Status


def sequential_schedule(
    instance: Instance, choice: dict[str, int] | None = None, order: list[str] | None = None
) -> list[Action]:
    """Strictly sequential cycles (pick, place, returns) in ``order`` with the given options."""
    t = 0.0
    actions: list[Action] = []
    for ply in order or instance.layup_order():
        opt = choice[ply] if choice else instance.options_of(ply)[0].index
        pick, place, returns = cycle_actions(instance, ply, opt, t)
        actions += [pick, place, *returns]
        t = max(r.end_s for r in returns)
    return actions


def solve(
    instance: Instance,
    *,
    approach: str = Approach.TRADITIONAL,
    engine: str = Engine.NONE,
    time_limit_s: float = 60.0,
    seed: Schedule | None = None,
    **_: object,
) -> Schedule:
    t0 = time.perf_counter()
    actions = sequential_schedule(instance)
    return Schedule(
        Approach.TRADITIONAL,
        tuple(actions),
        planner={
            "engine": Engine.NONE,
            "status": Status.BASELINE,
            "wall_s": round(time.perf_counter() - t0, 6),
            "options": "first feasible option per ply",
            "order": "plybook order",
        },
    )
