"""The ``simple`` and ``parallel`` approaches: numeric Unified Planning problems solved by ENHSP.

The model is sequential (ENHSP plans sequentially): every step is one action of one robot or a team
(pick at the table, place = transport + drop on the tool, return = drive back), and in ``parallel``
also a *combined* step of both robots (pick ∥ place, place ∥ return, pick ∥ return, return ∥ return).
A step lasts as long as its longer part; a numeric fluent ``total_time`` accumulates the step durations
and the metric minimises it, so the plan's cost *is* the makespan of the decoded schedule.

The problem is grounded here, in Python, rather than left to ENHSP: every step is an action without
parameters whose duration is a constant (computed from the :class:`~core.model.instance.Instance`), which is
what ENHSP's optimal mode (hrmax, simple numeric planning) needs, and it lets us prune combinations
that can never be applicable (picking a ply while placing one that depends on it, ...).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, replace
from fractions import Fraction
from functools import cache

from ..base.errors import PlanningError
from ..checks.conflicts import spatial_violations
from ..checks.phases import Phase
from ..checks.workspace import planned_pairs
from ..model.instance import Instance, undominated
from ..model.kinds import ActionKind
from ..model.schedule import Schedule
from . import decode, enhsp_runner, lpg_runner
from .kinds import Approach, Engine, Status
from .traditional import sequential_schedule
from .traditional import solve as solve_traditional

#: the resolution of durations inside the model (ms): ENHSP works on exact rationals
RESOLUTION = 1000


@dataclass(frozen=True)
class Part:
    """One robot's (or one team's) share of a step: what the decoder turns into a timed Action."""

    kind: ActionKind
    ply: str
    option: int
    robots: tuple[str, ...]
    duration_s: float

    @property
    def name(self) -> str:
        return f"{self.kind}_{self.ply}_o{self.option}_{'_'.join(self.robots)}"


@dataclass(frozen=True)
class Model:
    """A UP problem plus what is needed to read its plans back: action name -> the parts of the step."""

    approach: str
    problem: object  # unified_planning.model.Problem
    steps: dict[str, tuple[Part, ...]]
    total_time: object  # the FNode of the metric fluent
    combining: str = "none"  # which options the combined steps use (readable, for the plan)
    window: int | None = None  # combined steps only for plies at most this far apart in lay-up order

    @property
    def size(self) -> int:
        return len(self.steps)


def ticks(seconds: float) -> Fraction:
    return Fraction(round(seconds * RESOLUTION), RESOLUTION)


def parts(instance: Instance) -> tuple[list[Part], list[Part], list[Part]]:
    picks, places, returns = [], [], []
    for ply, opts in zip(instance.plies, instance.options, strict=True):
        for o in opts:
            picks.append(Part(ActionKind.PICK, ply, o.index, o.robots, o.pick_s))
            places.append(Part(ActionKind.PLACE, ply, o.index, o.robots, o.place_s))
            returns += [Part(ActionKind.RETURN, ply, o.index, (r,), o.return_of(r)) for r in o.robots]
            if o.is_team:  # the team drives back together, each robot at its own pace
                returns.append(Part(ActionKind.RETURN, ply, o.index, o.robots, max(o.return_s)))
    return picks, places, returns


#: above this many combined steps the parallel model combines only each ply's best option per robot
MAX_COMBINED = 4000


def undominated_options(instance: Instance) -> set[tuple[str, int]]:
    """(ply, option) pairs not dominated by another option of the same ply and robots
    (:func:`core.model.instance.undominated`): in the step model a dominated option can always be swapped
    for its better twin without lengthening any step, so dropping it from the combined steps is lossless.
    """
    return {
        (ply, o.index)
        for ply, opts in zip(instance.plies, instance.options, strict=True)
        for o in undominated(opts)
    }


@dataclass(frozen=True)
class WorkspaceRules:
    """The workspace rule (core.checks.workspace) and the verified phase pairs (``Instance.phase_conflicts``)
    in step-model terms; empty when neither applies.

    A step's part occupies phases (pick: hold; place: transport and drape; return: return). Two parts
    of a combined step must not clash; a part may not run while another robot holds a ply (its hold
    lasts until its place step) or dwells at the tool (until its return step) in a conflicting place.
    """

    conflicts: frozenset[tuple[tuple[str, int, str, Phase], tuple[str, int, str, Phase]]] = frozenset()
    robots: tuple[str, ...] = ()

    @classmethod
    def of(cls, instance: Instance) -> WorkspaceRules:
        found = planned_pairs(instance)
        if not found:
            return cls()
        pairs = set()
        for a, b in found:
            pairs.add((a[:4], b[:4]))
            pairs.add((b[:4], a[:4]))
        return cls(frozenset(pairs), instance.robots)

    @staticmethod
    def phases(part: Part) -> tuple[Phase, ...]:
        return {"pick": (Phase.HOLD,), "place": (Phase.TRANSPORT, Phase.DRAPE)}.get(
            part.kind, (Phase.RETURN,)
        )

    def clash(self, a: Part, b: Part) -> bool:
        if not self.conflicts or len(a.robots) > 1 or len(b.robots) > 1:
            return False
        return any(
            ((a.ply, a.option, a.robots[0], pa), (b.ply, b.option, b.robots[0], pb)) in self.conflicts
            for pa in self.phases(a)
            for pb in self.phases(b)
        )

    def blockers(self, part: Part) -> tuple[tuple[str, str, int, str], ...]:
        """(robot, ply, option, "holding" | "at_tool") states of other robots the part must wait out."""
        if not self.conflicts or len(part.robots) > 1:
            return ()
        mine = [(part.ply, part.option, part.robots[0], ph) for ph in self.phases(part)]
        out = set()
        for a, b in self.conflicts:
            if a in mine and b[2] not in part.robots and b[0] != part.ply:
                if b[3] is Phase.HOLD:
                    out.add((b[2], b[0], b[1], "holding"))
                elif b[3] is Phase.DRAPE:
                    out.add((b[2], b[0], b[1], "at_tool"))
        return tuple(sorted(out))


def best_per_robot(instance: Instance) -> set[tuple[str, int]]:
    """Per ply and robot set, the option with the shortest cycle (ties: lowest index)."""
    keep: set[tuple[str, int]] = set()
    for ply, opts in zip(instance.plies, instance.options, strict=True):
        best: dict[tuple[str, ...], object] = {}
        for o in opts:
            cyc = o.pick_s + o.place_s + max(o.return_s)
            if o.robots not in best or cyc < best[o.robots][0]:
                best[o.robots] = (cyc, o.index)
        keep |= {(ply, idx) for _, idx in best.values()}
    return keep


def combined_steps(
    instance: Instance, picks: list[Part], places: list[Part], returns: list[Part]
) -> tuple[list[tuple[Part, Part]], str, int | None]:
    """The pairs of parts two different robots can do at the same time, minus the never-applicable ones.

    Dominated options are left out of the pairs (lossless). If that still leaves more than
    :data:`MAX_COMBINED` pairs, only each ply's fastest option per robot is combined, and if even that is
    too many, only plies at most ``w`` apart in lay-up order are combined (the widest ``w`` that fits:
    in a good plan the two robots work on neighbouring plies anyway). Every option stays available as a
    single step. Returns the pairs, which rule applied and the window (None: not windowed).
    """
    pairs = _pairs(instance, picks, places, returns, undominated_options(instance))
    if len(pairs) <= MAX_COMBINED:
        return pairs, "undominated options", None
    best = best_per_robot(instance)
    pairs = _pairs(instance, picks, places, returns, best)
    if len(pairs) <= MAX_COMBINED:
        return pairs, "fastest option per robot", None
    pos = {p: i for i, p in enumerate(instance.layup_order())}
    for w in range(len(instance.plies) - 1, 0, -1):
        near = [(a, b) for a, b in pairs if abs(pos[a.ply] - pos[b.ply]) <= w]
        if len(near) <= MAX_COMBINED or w == 1:
            return near, f"fastest option per robot, plies at most {w} apart in lay-up order", w
    return pairs, "fastest option per robot", None  # one ply: nothing to window


def _pairs(
    instance: Instance,
    picks: list[Part],
    places: list[Part],
    returns: list[Part],
    allowed: set[tuple[str, int]],
) -> list[tuple[Part, Part]]:
    anc = instance.ancestors()
    picks, places, returns = (
        [p for p in ps if (p.ply, p.option) in allowed] for ps in (picks, places, returns)
    )
    solo = lambda ps: [p for p in ps if len(p.robots) == 1]  # noqa: E731  team parts take both robots
    returns = solo(returns)
    s_pick, s_place = solo(picks), solo(places)
    pairs: list[tuple[Part, Part]] = []
    for a in s_pick:
        # placing b while a is picked: a is not placed yet, so b must not depend on a
        pairs += [
            (a, b) for b in s_place if b.robots != a.robots and b.ply != a.ply and a.ply not in anc[b.ply]
        ]
        pairs += [(a, b) for b in returns if b.robots != a.robots and b.ply != a.ply]
    for a in s_place:
        pairs += [(a, b) for b in returns if b.robots != a.robots and b.ply != a.ply]
    pairs += [(a, b) for a in returns for b in returns if a.robots[0] < b.robots[0]]
    return pairs


def _problem_class():
    """A UP ``Problem`` that computes its kind and static fluents once (public UP API only).

    UP recomputes both on every query (the planner factory, the PDDL writer and the validator each ask
    several times), which is quadratic in the number of actions; the model never changes once built.
    """
    from unified_planning.model import Problem

    class FrozenProblem(Problem):
        def _memo(self, key: str, compute):
            cache = self.__dict__.setdefault("_plyteam_cache", {})
            if key not in cache:
                cache[key] = compute()
            return cache[key]

        @property
        def kind(self):
            return self._memo("kind", lambda: Problem.kind.fget(self))

        def get_static_fluents(self):
            return set(self._memo("static", super().get_static_fluents))

        def get_unused_fluents(self):
            return set(self._memo("unused", super().get_unused_fluents))

        def thaw(self) -> None:
            self.__dict__["_plyteam_cache"] = {}

        # UP looks action names up linearly (adding actions, mangling names for PDDL): keep a set
        def add_action(self, action) -> None:
            super().add_action(action)
            self.__dict__.setdefault("_action_names", set()).add(action.name)

        def has_action(self, name: str) -> bool:
            return name in self.__dict__.get("_action_names", ())

    return FrozenProblem


def build_model(instance: Instance, approach: str) -> Model:
    """The UP problem of ``approach`` (``simple`` or ``parallel``) for ``instance``, built with the UP API."""
    from unified_planning.shortcuts import (
        BoolType,
        Fluent,
        InstantaneousAction,
        MinimizeExpressionOnFinalState,
        Object,
        RealType,
        UserType,
    )

    robot_t, ply_t, opt_t = UserType("robot"), UserType("ply"), UserType("option")
    free = Fluent("free", BoolType(), r=robot_t)  # at the table, gripper empty
    holding = Fluent("holding", BoolType(), r=robot_t, p=ply_t, o=opt_t)
    at_tool = Fluent("at_tool", BoolType(), r=robot_t, p=ply_t, o=opt_t)  # dropped p there, must return
    picked = Fluent("picked", BoolType(), p=ply_t)
    placed = Fluent("placed", BoolType(), p=ply_t)
    total = Fluent("total_time", RealType())

    problem = _problem_class()(f"plyteam_{approach}")
    for f in (free, holding, at_tool, picked, placed):
        problem.add_fluent(f, default_initial_value=False)
    problem.add_fluent(total, default_initial_value=0)
    robots = {r: Object(r, robot_t) for r in instance.robots}
    names = [f"ply_{re.sub(r'[^A-Za-z0-9]', '_', p)}" for p in instance.plies]  # readable PDDL
    if len({n.lower() for n in names}) != len(names):
        names = [f"ply_{i:03d}" for i in range(len(names))]
    plies = {p: Object(n, ply_t) for p, n in zip(instance.plies, names, strict=True)}
    n_opts = max(o.index for opts in instance.options for o in opts) + 1
    options = [Object(f"o{i}", opt_t) for i in range(n_opts)]
    problem.add_objects([*robots.values(), *plies.values(), *options])

    rules = WorkspaceRules.of(instance)

    @cache
    def conditions(part: Part) -> list:
        p, o = plies[part.ply], options[part.option]
        rs = [robots[r] for r in part.robots]
        # the workspace rule: not while another robot holds (or dwells at the tool with) a conflicting ply
        keep_clear = [
            ~(holding if state == "holding" else at_tool)(robots[r], plies[q], options[oq])
            for r, q, oq, state in rules.blockers(part)
        ]
        if part.kind is ActionKind.PICK:
            return [*(free(r) for r in rs), ~picked(p), *keep_clear]
        if part.kind is ActionKind.PLACE:
            return [
                *(holding(r, p, o) for r in rs),
                *(placed(plies[q]) for q in instance.predecessors(part.ply)),
                *keep_clear,
            ]
        return [*(at_tool(r, p, o) for r in rs), *keep_clear]

    @cache
    def effects(part: Part) -> list:
        p, o = plies[part.ply], options[part.option]
        rs = [robots[r] for r in part.robots]
        if part.kind is ActionKind.PICK:
            return [
                *((free(r), False) for r in rs),
                *((holding(r, p, o), True) for r in rs),
                (picked(p), True),
            ]
        if part.kind is ActionKind.PLACE:
            return [
                *((holding(r, p, o), False) for r in rs),
                *((at_tool(r, p, o), True) for r in rs),
                (placed(p), True),
            ]
        return [*((at_tool(r, p, o), False) for r in rs), *((free(r), True) for r in rs)]

    picks, places, returns = parts(instance)
    step_parts: list[tuple[Part, ...]] = [(p,) for p in (*picks, *places, *returns)]
    combining, window = "none", None
    if approach == Approach.PARALLEL:
        pairs, combining, window = combined_steps(instance, picks, places, returns)
        step_parts += [(a, b) for a, b in pairs if not rules.clash(a, b)]
    elif approach != Approach.SIMPLE:
        raise ValueError(f"no ENHSP model for approach {approach!r}")

    steps: dict[str, tuple[Part, ...]] = {}
    for sp in step_parts:
        name = "__".join(p.name for p in sp)
        act = InstantaneousAction(name)
        for part in sp:
            for c in conditions(part):
                act.add_precondition(c)
            for fl, val in effects(part):
                act.add_effect(fl, val)
        act.add_increase_effect(total(), max(ticks(p.duration_s) for p in sp))
        problem.add_action(act)
        steps[name] = sp

    for r in robots.values():
        problem.set_initial_value(free(r), True)
        problem.add_goal(free(r))
    for p in plies.values():
        problem.add_goal(placed(p))
    problem.add_quality_metric(MinimizeExpressionOnFinalState(total()))
    problem.thaw()  # anything cached while building is stale
    return Model(approach, problem, steps, total(), combining, window)


def write_pddl(model: Model, out_dir) -> tuple[str, str]:
    """Domain and problem files written by UP's PDDL writer, for trying other planners on the model."""
    from pathlib import Path

    from unified_planning.io import PDDLWriter

    from ..base import atomic

    out = Path(out_dir)
    writer = PDDLWriter(model.problem)
    domain, problem = out / f"{model.approach}_domain.pddl", out / f"{model.approach}_problem.pddl"
    atomic.write_text(domain, writer.get_domain())
    atomic.write_text(problem, writer.get_problem())
    return str(domain), str(problem)


#: above this many plies the parallel approach plans windows of this many plies along the lay-up order
#: one after another (0: never; ``solve(window_plies=...)`` overrides it, 0 = the seed's single model)
WINDOW_PLIES = 30


@dataclass(frozen=True)
class _Steps:
    """One ENHSP run's step schedule (None actions: no plan in time) and what the planner record needs."""

    actions: tuple | None
    info: dict
    status: Status | None = None
    plan_length: int = 0
    plans_found: int = 0
    metric_s: float = 0.0


def _steps(instance: Instance, approach: str, engine: str, time_limit_s: float) -> _Steps:
    """Build, run, validate and decode one model: the step schedule, starting at 0."""
    t0 = time.perf_counter()
    model = build_model(instance, approach)
    build_s = time.perf_counter() - t0
    what = f"{instance.name} ({approach})"
    left = max(0.5, time_limit_s - build_s)
    if engine == Engine.LPG:
        run = lpg_runner.run(model.problem, time_limit_s=left, what=what)
    else:
        large = model.window is not None and engine != Engine.ENHSP_OPT
        params = enhsp_runner.LARGE_PARALLEL if large else None
        run = enhsp_runner.run(
            model.problem, engine, approach=approach, params=params, time_limit_s=left, what=what
        )
    # the keys keep their ENHSP names for every PDDL engine (plans and benchmarks read them)
    info = {
        "engine": engine,
        "model_actions": model.size,
        "combined_steps_use": model.combining,
        "model_build_s": round(build_s, 3),
        "enhsp_s": round(run.wall_s, 3),
        "enhsp_params": run.params,
        "expanded_nodes": enhsp_runner.expanded_nodes(run.stdout),
    }
    if run.plan is None:
        return _Steps(None, info)
    metric = enhsp_runner.validate(model.problem, run.plan, model.total_time, f"{instance.name} ({approach})")
    actions = tuple(decode.decode(instance, model, run.plan))
    makespan = max((x.end_s for x in actions), default=0.0)
    if abs(makespan - metric) > 1e-3 * (len(run.plan.actions) + 1):
        raise PlanningError(
            f"{instance.name} ({approach}): decoded makespan {makespan:.3f}s differs "
            f"from the plan's total_time {metric:.3f}s"
        )
    return _Steps(actions, info, run.status, len(run.plan.actions), run.plans_found, metric)


def windows(instance: Instance, size: int) -> list[Instance]:
    """The instance cut into consecutive windows of ``size`` plies of the lay-up order; a window's plies
    only depend on plies of earlier windows or of their own (the order is topological)."""
    order = instance.layup_order()
    out = []
    for k in range(0, len(order), size):
        chunk = tuple(order[k : k + size])
        keep = set(chunk)
        out.append(
            replace(
                instance,
                name=f"{instance.name}[{k // size + 1}]",
                plies=chunk,
                options=tuple(instance.options_of(p) for p in chunk),
                precedence=tuple((a, b) for a, b in instance.precedence if a in keep and b in keep),
                regions=tuple(instance.region_of(p) for p in chunk) if instance.regions else (),
                phase_conflicts=tuple(c for c in instance.phase_conflicts if c.a in keep and c.b in keep),
            )
        )
    return out


def _windowed_steps(instance: Instance, approach: str, engine: str, time_limit_s: float, size: int) -> _Steps:
    """Each window planned on its own, in turn; the step schedules laid end to end (every robot is back
    at the table when a window ends, so nothing of one window can clash with the next). A window without
    a plan in its share of the time gets its plies one after another (the baseline's rule), labelled."""
    t0 = time.perf_counter()
    parts = windows(instance, size)
    actions: list = []
    offset, records = 0.0, []
    for k, sub in enumerate(parts):
        left = time_limit_s - (time.perf_counter() - t0)
        steps = _steps(sub, approach, engine, left / (len(parts) - k))
        if steps.actions is None:  # no plan in this window's share: its plies one after another, labelled
            seq = tuple(sequential_schedule(sub))
            steps = _Steps(
                seq,
                steps.info,
                Status.TIMEOUT_FALLBACK_TRADITIONAL,
                0,
                0,
                max((x.end_s for x in seq), default=0.0),
            )
        records.append(
            {
                "plies": len(sub.plies),
                **{key: steps.info[key] for key in ("model_actions", "enhsp_s")},
                "status": steps.status,
                "plan_length": steps.plan_length,
                "makespan_s": round(steps.metric_s, 6),
            }
        )
        actions += [replace(x, start_s=x.start_s + offset, end_s=x.end_s + offset) for x in steps.actions]
        offset += steps.metric_s
    if all(r["status"] is Status.TIMEOUT_FALLBACK_TRADITIONAL for r in records):
        return _Steps(None, {"engine": engine, "windows": records})
    statuses = {
        Status.TIMEOUT if r["status"] is Status.TIMEOUT_FALLBACK_TRADITIONAL else r["status"] for r in records
    }
    status = (
        Status.TIMEOUT
        if Status.TIMEOUT in statuses
        else statuses.pop()
        if len(statuses) == 1
        else Status.SATISFICING
    )
    info = {
        "engine": engine,
        "decomposition": f"windows of {size} plies along the lay-up order",
        "windows": records,
        "model_actions": sum(r["model_actions"] for r in records),
        "combined_steps_use": "per window",
        "enhsp_s": round(sum(r["enhsp_s"] for r in records), 3),
    }
    return _Steps(tuple(actions), info, status, sum(r["plan_length"] for r in records), 1, offset)


def solve(
    instance: Instance,
    *,
    approach: str,
    engine: str = Engine.ENHSP,
    time_limit_s: float = 60.0,
    seed: Schedule | None = None,
    window_plies: int | None = None,
    **_: object,
) -> Schedule:
    """Plan with ENHSP, validate with UP, decode; on a time-out fall back as the issue demands.

    ``window_plies``: the parallel approach plans windows of that many plies in turn (default
    :data:`WINDOW_PLIES` above that many plies; 0: one model of the whole instance, as the seed did).
    """
    t0 = time.perf_counter()
    if not instance.plies:  # nothing to plan: the empty schedule, without starting Java
        return Schedule(approach, (), planner={"engine": engine, "status": Status.TRIVIAL, "wall_s": 0.0})
    size = WINDOW_PLIES if window_plies is None else window_plies
    windowed = approach == Approach.PARALLEL and engine != Engine.ENHSP_OPT and 0 < size < len(instance.plies)
    steps = (
        _windowed_steps(instance, approach, engine, time_limit_s, size)
        if windowed
        else _steps(instance, approach, engine, time_limit_s)
    )
    info = steps.info
    if steps.actions is None:  # time limit without any plan: the baseline, labelled
        base = solve_traditional(instance)
        enhsp_runner.warn(
            f"{instance.name}: {engine} found no plan within {time_limit_s:g}s; "
            "returning the traditional plan instead"
        )
        return Schedule(
            base.approach,
            base.actions,
            planner={
                **info,
                "status": Status.TIMEOUT_FALLBACK_TRADITIONAL,
                "wall_s": round(time.perf_counter() - t0, 6),
                "requested_approach": approach,
            },
        )
    sched = Schedule(approach, steps.actions)
    # `simple` stays one action at a time by definition; `parallel` loses the steps' idle time
    shifted, timing = sched, "steps"
    if approach == Approach.PARALLEL:
        shifted = Schedule(approach, tuple(decode.left_shift(instance, list(sched.actions))))
        timing = "left-shifted steps"
        if spatial_violations(instance, shifted) and not spatial_violations(instance, sched):
            shifted, timing = sched, "steps (left-shifting would break a spatial rule)"
    if steps.status is Status.TIMEOUT and engine == Engine.ENHSP_ANY:
        enhsp_runner.warn(
            f"{instance.name}: time limit of {time_limit_s:g}s reached; returning the best plan found so far"
        )
    return Schedule(
        approach,
        shifted.actions,
        planner={
            **info,
            "status": steps.status,
            "wall_s": round(time.perf_counter() - t0, 6),
            "plan_length": steps.plan_length,
            "plans_found": steps.plans_found,
            "metric_total_time_s": round(steps.metric_s, 6),
            "timing": timing,
            "validated_by": ["up-sequential-plan-validator"],
        },
    )
