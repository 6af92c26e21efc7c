"""From the planner's sequential plan to a timed :class:`~core.schedule.Schedule`.

Step *k* starts when step *k-1* ends (the time the model's ``total_time`` had accumulated); each part
of a combined step starts with the step and lasts its own duration, so the shorter part leaves its
robot idle until the next step. That is exactly the semantics the metric priced, so the makespan of
the schedule equals the plan's final ``total_time`` (checked by the caller).
"""

from __future__ import annotations

from ..errors import PlanningError
from ..instance import Instance
from ..schedule import Action


def _grippers(instance: Instance, ply: str, option: int, robot: str) -> tuple[str, ...]:
    return tuple(g for g in instance.option(ply, option).grippers if g.startswith(f"{robot}."))


def decode(instance: Instance, model, plan) -> list[Action]:
    t = 0.0
    actions: list[Action] = []
    for ai in plan.actions:
        name = ai.action.name
        parts = model.steps.get(name)
        if parts is None:
            raise PlanningError(f"{instance.name}: the plan uses an action {name!r} that is not in the model")
        longest = 0.0
        for part in parts:
            opt = instance.option(part.ply, part.option)
            if part.kind == "return":  # every robot returns on its own, even when the team drives back
                for r in part.robots:
                    dur = opt.return_of(r)
                    actions.append(Action("return", part.ply, (r,), _grippers(instance, part.ply, part.option, r),
                                          t, t + dur, part.option))
                    longest = max(longest, dur)
                continue
            dur = opt.pick_s if part.kind == "pick" else opt.place_s
            actions.append(Action(part.kind, part.ply, part.robots, opt.grippers, t, t + dur, part.option))
            longest = max(longest, dur)
        t += longest  # exact durations: the model's ms-rounded ones differ by < 0.5 ms per step
    return actions
