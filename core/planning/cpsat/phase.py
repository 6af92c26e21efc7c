"""One CP-SAT search phase: hint the model with a schedule, solve, read back the schedule and the bound."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

from ortools.sat.python import cp_model

from ...base.errors import PlanningError
from .jobs import TICKS_PER_S, ModelData, Timing, Timings, makespan
from .model import Built, build, hint

#: experiments only: also cap each phase at this many deterministic seconds per second of its limit
DETERMINISTIC_LIMIT: float | None = None
NUM_WORKERS = 2


class Search(StrEnum):
    """``lns``: large-neighbourhood search only, on a lexicographic objective (makespan, then the sum of
    ply end times) that keeps improving on makespan plateaus; ``complete``: the full portfolio on the
    makespan alone, which proves the bound (and optimality when it can)."""

    LNS = "lns"
    COMPLETE = "complete"


@dataclass(frozen=True)
class PhaseResult:
    """What one phase found: CP-SAT's status name, the schedule (None: nothing better than the hint),
    the proven makespan bound of the rounded model in ticks, and the solver's statistics."""

    search: Search
    status: str  # CP-SAT's status name: OPTIMAL, FEASIBLE, UNKNOWN, ...
    timing: Timings | None
    bound_ticks: int
    wall_s: float
    deterministic_time: float
    branches: int
    conflicts: int
    stopped_at_target: bool
    built: Built

    def record(self) -> dict[str, object]:
        return {
            "search": str(self.search),
            "status": self.status,
            "wall_s": round(self.wall_s, 4),
            "deterministic_time": round(self.deterministic_time, 3),
            "branches": self.branches,
            "conflicts": self.conflicts,
            "stopped_at_target_gap": self.stopped_at_target,
            "objective_s": None if self.timing is None else makespan(self.timing) / TICKS_PER_S,
        }


def run(
    data: ModelData,
    start: Timings,
    lower_s: float,
    time_limit_s: float,
    *,
    search: Search = Search.COMPLETE,
    random_seed: int = 0,
    stop_at: int | None = None,
    built: Built | None = None,
) -> PhaseResult:
    """Build (or reuse ``built``), hint with ``start`` and solve; ``stop_at``: end the search as soon as a
    schedule of at most that many ticks is found (the target gap is reached)."""
    if built is None:
        built = build(data, makespan(start), math.ceil(lower_s * TICKS_PER_S - 1e-6))
    m, v, horizon = built.model, built.vars, built.horizon
    hint(built, data, start)
    m.add(v.makespan <= makespan(start))  # the hint is a solution: only better ones are of interest
    # each end is at most horizon + the longest tail (a trip's first ply has no return: its le + tail
    # may pass the horizon); the weight keeps the lexicographic objective exact
    longest = max((j.tail for js in data.jobs.values() for j in js), default=0)
    weight = len(v.ends) * (horizon + longest) + 1
    compact = search is Search.LNS
    if compact:  # lexicographic: makespan first, then every ply done early (lets LNS leave plateaus)
        m.minimize(v.makespan * weight + sum(v.ends))
    else:
        m.minimize(v.makespan)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = max(0.05, time_limit_s)
    if DETERMINISTIC_LIMIT is not None:  # experiments: the same work budget whatever the machine load
        solver.parameters.max_deterministic_time = DETERMINISTIC_LIMIT * time_limit_s
    solver.parameters.num_workers = NUM_WORKERS
    solver.parameters.random_seed = random_seed
    solver.parameters.use_lns_only = search is Search.LNS
    stopper = _StopAt(v.makespan, stop_at) if stop_at is not None else None
    status = solver.solve(m, stopper)
    timing = None
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        timing = {}
        for ply in data.instance.plies:
            jobs = data.jobs[ply]
            job = (
                jobs[0]
                if len(jobs) == 1
                else next(j for j in jobs if solver.boolean_value(v.use[ply, j.option]))
            )
            timing[ply] = Timing(job, solver.value(v.pick_start[ply]), solver.value(v.place_start[ply]))
            if v.return_start:  # the waits at the tool before each robot's return
                le = timing[ply].place_end
                wait = tuple(solver.value(v.return_start[ply, r]) - le for r in job.robots)
                timing[ply] = replace(timing[ply], wait=wait if any(wait) else ())
        for (k, a_first), (lit, _start, _size) in v.trip.items():
            if not solver.boolean_value(lit):
                continue
            t = data.trips[k]
            fst, snd = (t.a, t.b) if a_first else (t.b, t.a)
            ticks, real = (t.second_ab, t.second_ab_s) if a_first else (t.second_ba, t.second_ba_s)
            timing[fst] = replace(timing[fst], returns=False)
            timing[snd] = replace(timing[snd], place=ticks, after=fst, place_s=real)
    if status == cp_model.INFEASIBLE:  # the hint itself is a solution: only a bug gets here
        raise PlanningError(f"optimal: CP-SAT calls the model of {data.instance.name} infeasible")
    # CP-SAT's objective bound is proven whatever the status (UNKNOWN: no better solution in time)
    bound = int(solver.best_objective_bound) if status != cp_model.MODEL_INVALID else 0
    if compact:  # bound of makespan * W + sum(ends) with 0 <= sum(ends) < W
        bound //= weight
    return PhaseResult(
        search,
        solver.status_name(status),
        timing,
        bound,
        solver.wall_time,
        solver.response_proto.deterministic_time,
        solver.num_branches,
        solver.num_conflicts,
        stopper is not None and stopper.hit,
        built,
    )


class _StopAt(cp_model.CpSolverSolutionCallback):
    """Ends the search at the first schedule no longer than ``limit`` ticks."""

    def __init__(self, makespan_var: cp_model.IntVar, limit: int) -> None:
        super().__init__()
        self.var, self.limit, self.hit = makespan_var, limit, False

    def on_solution_callback(self) -> None:
        if self.value(self.var) <= self.limit:
            self.hit = True
            self.stop_search()
