"""From the planner's sequential plan to a timed :class:`~core.model.schedule.Schedule`.

Step *k* starts when step *k-1* ends (the time the model's ``total_time`` had accumulated); each part
of a combined step starts with the step and lasts its own duration, so the shorter part leaves its
robot idle until the next step. That is exactly the semantics the metric priced, so the makespan of
the schedule equals the plan's final ``total_time`` (checked by the caller).

:func:`left_shift` then removes that idle time while keeping the plan's order (what a cell
controller executing the plan event by event would do anyway).
"""

from __future__ import annotations

from dataclasses import replace

from ..base.errors import PlanningError
from ..model.instance import Instance
from ..model.kinds import ActionKind
from ..model.schedule import Action


def _grippers(instance: Instance, ply: str, option: int, robot: str) -> tuple[str, ...]:
    return instance.option(ply, option).grippers_of(robot)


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
            if (
                part.kind is ActionKind.RETURN
            ):  # every robot returns on its own, even when the team drives back
                for r in part.robots:
                    dur = opt.return_of(r)
                    actions.append(
                        Action(
                            ActionKind.RETURN,
                            part.ply,
                            (r,),
                            _grippers(instance, part.ply, part.option, r),
                            t,
                            t + dur,
                            part.option,
                        )
                    )
                    longest = max(longest, dur)
                continue
            dur = opt.pick_s if part.kind is ActionKind.PICK else opt.place_s
            actions.append(Action(part.kind, part.ply, part.robots, opt.grippers, t, t + dur, part.option))
            longest = max(longest, dur)
        t += longest  # exact durations: the model's ms-rounded ones differ by < 0.5 ms per step
    return actions


_KIND_ORDER = {"pick": 0, "place": 1, "return": 2}


def left_shift(instance: Instance, actions: list[Action]) -> list[Action]:
    """Every action as early as the plan's own order allows: the step model's idle time removed.

    Actions are taken in the order of the step plan; each starts when its robot(s) are done with their
    previous action, a pick also when the previous pick left the table, a place also when the plies it
    depends on are down and no other robot is still dropping a ply whose region conflicts with it
    (``core.checks.conflicts.regions_conflict``); an action also waits until another robot has left every
    phase an extra phase conflict (``Instance.phase_conflicts``) keeps apart from the action's own
    phases (pick: hold; place: transport and drape; return: return). A hold lasts until its place
    starts, so a hold still open when the action comes cannot be waited out: the caller's spatial check
    then keeps the step schedule. Every constraint the step schedule met still holds and no action
    starts later than before, so the makespan can only shrink.
    """
    from ..checks.conflicts import regions_conflict

    order = sorted(actions, key=lambda a: (a.start_s, _KIND_ORDER[a.kind], a.robots))
    robot_free = dict.fromkeys(instance.robots, 0.0)
    table_free = 0.0
    placed: list[Action] = []
    place_end: dict[str, float] = {}
    out: list[Action] = []
    apart = _Apart(instance)
    for a in order:
        t = max(robot_free[r] for r in a.robots)
        if a.kind is ActionKind.PICK:
            t = max(t, table_free)
        elif a.kind is ActionKind.PLACE:
            t = max([t, *(place_end[p] for p in instance.predecessors(a.ply))])
            t = max(
                [
                    t,
                    *(
                        b.end_s
                        for b in placed
                        if not set(b.robots) & set(a.robots) and regions_conflict(instance, a.ply, b.ply)
                    ),
                ]
            )
        t = max([t, *(end for end in apart.waits(a))])
        new = replace(a, start_s=t, end_s=t + a.duration_s)
        apart.done(new)
        for r in a.robots:
            robot_free[r] = new.end_s
        if a.kind is ActionKind.PICK:
            table_free = new.end_s
        elif a.kind is ActionKind.PLACE:
            placed.append(new)
            place_end[a.ply] = new.end_s
        out.append(new)
    return out


_PHASES = {"pick": ("hold",), "place": ("transport", "drape"), "return": ("return",)}


class _Apart:
    """The extra phase conflicts during a left shift: when each robot is in which phase of which ply."""

    def __init__(self, instance: Instance) -> None:
        self.instance = instance
        self.pairs: dict[tuple[str, str], set[tuple[str, str]]] = {}
        for c in instance.phase_conflicts:
            self.pairs.setdefault((c.a, str(c.phase_a)), set()).add((c.b, str(c.phase_b)))
            self.pairs.setdefault((c.b, str(c.phase_b)), set()).add((c.a, str(c.phase_a)))
        self.spans: list[
            tuple[tuple[str, ...], str, str, float, float]
        ] = []  # robots, ply, phase, start, end
        self.holds: dict[tuple[str, tuple[str, ...]], tuple[float, float]] = {}  # (ply, robots) -> pick

    def waits(self, a: Action) -> list[float]:
        """Ends of the other robots' phases the action must not overlap (an open hold: its pick's end)."""
        if not self.pairs or a.ply is None:
            return []
        mine = {(a.ply, ph) for ph in _PHASES[a.kind]}
        against = set().union(*(self.pairs.get(k, set()) for k in mine))
        if not against:
            return []
        out = [
            end
            for robots, ply, ph, _s, end in self.spans
            if (ply, ph) in against and not set(robots) & set(a.robots)
        ]
        out += [
            pick_end
            for (ply, robots), (_start, pick_end) in self.holds.items()
            if (ply, "hold") in against and not set(robots) & set(a.robots)
        ]
        return out

    def done(self, a: Action) -> None:
        if not self.pairs or a.ply is None:
            return
        if a.kind is ActionKind.PICK:
            self.holds[a.ply, a.robots] = (a.start_s, a.end_s)
        elif a.kind is ActionKind.PLACE:
            start = self.holds.pop((a.ply, a.robots), (a.start_s, a.start_s))[0]
            self.spans.append((a.robots, a.ply, "hold", start, a.start_s))
            opt = self.instance.option(a.ply, a.option) if a.option is not None else None
            mid = (
                a.end_s
                if opt is None or opt.transport_s is None
                else min(a.end_s, a.start_s + opt.transport_s)
            )
            self.spans.append((a.robots, a.ply, "transport", a.start_s, mid))
            self.spans.append((a.robots, a.ply, "drape", mid, a.end_s))
        else:
            self.spans.append((a.robots, a.ply, "return", a.start_s, a.end_s))
