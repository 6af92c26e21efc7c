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


def _grippers(instance: Instance, part) -> tuple[str, ...]:
    opt = instance.option(part.ply, part.option)
    if part.kind != "return":
        return opt.grippers
    return tuple(g for g in opt.grippers if g.startswith(f"{part.robots[0]}."))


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
            dur = (opt.pick_s if part.kind == "pick" else opt.place_s if part.kind == "place"
                   else opt.return_of(part.robots[0]))
            actions.append(Action(part.kind, part.ply, part.robots, _grippers(instance, part),
                                  t, t + dur, part.option))
            longest = max(longest, dur)
        t += longest  # exact durations: the model's ms-rounded ones differ by < 0.5 ms per step
    return actions
