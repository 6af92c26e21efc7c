"""The baseline every other approach is measured against: how the cell is run today.

Plies go one after another in plybook order, each with its first gripper option, and the next ply is
only picked when every robot of the previous one is back at the table: no parallelism at all.
"""

from __future__ import annotations

import time

from ..errors import PlanningError
from ..instance import Instance
from ..schedule import Action, Schedule, cycle_actions


def layup_order(instance: Instance) -> list[str]:
    """Plybook order, except that a ply never comes before one it depends on (stable topological sort).

    A plybook normally lists plies in lay-up order already; if its dependency matrix disagrees, the
    baseline still has to be executable, so a dependent ply waits for its predecessors.
    """
    pending = {p: set(instance.predecessors(p)) for p in instance.plies}
    order: list[str] = []
    done: set[str] = set()
    while pending:
        ready = next((p for p in instance.plies if p in pending and pending[p] <= done), None)
        if ready is None:
            cycle = sorted(pending)
            raise PlanningError(f"{instance.name}: the dependency matrix has a cycle among plies "
                                f"{', '.join(cycle[:6])}{' ...' if len(cycle) > 6 else ''}")
        order.append(ready)
        done.add(ready)
        del pending[ready]
    return order


def sequential_schedule(instance: Instance, choice: dict[str, int] | None = None,
                        order: list[str] | None = None) -> list[Action]:
    """Strictly sequential cycles (pick, place, returns) in ``order`` with the given options."""
    t = 0.0
    actions: list[Action] = []
    for ply in order or layup_order(instance):
        opt = choice[ply] if choice else instance.options_of(ply)[0].index
        pick, place, returns = cycle_actions(instance, ply, opt, t)
        actions += [pick, place, *returns]
        t = max(r.end_s for r in returns)
    return actions


def solve(instance: Instance, *, approach: str = "traditional", engine: str = "none",
          time_limit_s: float = 60.0, seed: Schedule | None = None) -> Schedule:
    t0 = time.perf_counter()
    actions = sequential_schedule(instance)
    return Schedule("traditional", tuple(actions), planner={
        "engine": "none", "status": "baseline", "wall_s": round(time.perf_counter() - t0, 6),
        "options": "first feasible option per ply", "order": "plybook order",
    })
