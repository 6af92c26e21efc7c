"""Approach ``optimal``: the search that turns the warm start into a schedule with a certified gap.

1. Cheap bounds (:mod:`core.planning.bounds`), or the instance's shared bound the caller passes.
2. Warm start (:mod:`.warm_start`): the best list schedule, improved by an iterated greedy.
3. For >= :data:`LNS_FROM_PLIES` plies a phase of LNS, then the complete search that proves the bound.

The search ends as soon as the certified gap reaches ``target_gap`` (a proven optimum ends it at
once); ``time_limit_s`` is the upper bound. The result is never worse than the warm start.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ...base.errors import PlanningError
from ...checks.conflicts import spatial_violations
from ...checks.schedule_check import check_schedule
from ...model.instance import Instance
from ...model.schedule import Schedule
from ..bounds import balanced_assignment, compute_bounds, gap, trip_cover
from ..kinds import Engine, Status
from .certify import certified_s
from .jobs import TICKS_PER_S, ModelData, Timing, Timings, makespan, model_data, to_schedule
from .phase import NUM_WORKERS, PhaseResult, Search, run
from .warm_start import best_list_schedule, greedy_budget

#: below this many plies one complete search usually proves optimality; above it, a first phase of
#: large-neighbourhood search improves the warm start quickly and a complete phase closes the bound.
LNS_FROM_PLIES = 12
#: (share of the remaining time, search)
PHASES: tuple[tuple[float, Search], ...] = ((0.6, Search.LNS), (1.0, Search.COMPLETE))
DEFAULT_TARGET_GAP = 0.02


def _target_ticks(bound_s: float, target_gap: float | None) -> int:
    """Largest rounded makespan (ticks) whose real schedule is certainly within ``target_gap`` of the bound
    (a rounded makespan is never shorter than the real one)."""
    if not target_gap or bound_s <= 0:
        return 0
    return math.floor((1 + target_gap) * bound_s * TICKS_PER_S + 1e-9)


def solve(
    instance: Instance,
    *,
    approach: str = "optimal",
    engine: str = Engine.CP_SAT,
    time_limit_s: float = 60.0,
    seed: Schedule | None = None,
    target_gap: float | None = None,
    lower_bound_s: float | None = None,
) -> Schedule:
    """Best schedule CP-SAT finds within ``time_limit_s`` (never worse than the list schedule), with its gap.

    ``lower_bound_s``: the instance's certified bound (shared by every approach); default: the cheap
    relaxations. The search stops once ``makespan <= (1 + target_gap) * bound`` (None or 0: only a
    proven optimum or the time limit stops it).
    """
    if engine != Engine.CP_SAT:
        raise PlanningError(f"approach optimal runs with engine cp-sat, not {engine!r}")
    t0 = time.perf_counter()
    if not instance.plies:
        record = {"engine": Engine.CP_SAT, "status": Status.OPTIMAL, "wall_s": 0.0, "lower_bound_s": 0.0}
        return Schedule(approach, (), {**record, "gap": 0.0})
    bounds = compute_bounds(instance)
    bound_s = max(bounds.best_s, lower_bound_s or 0.0)
    target = _target_ticks(bound_s, target_gap)
    data = model_data(instance, spatial=True)
    start_timing, start_label = _warm_start(instance, data, seed, target, time_limit_s)
    searched = _search(data, len(instance.plies), start_timing, bound_s, target, time_limit_s, t0)
    schedule, seed_kept, spatial = _checked(instance, data, searched.timing, approach, seed)
    planner_status = Status.SEED_KEPT if seed_kept else searched.status
    if gap(schedule.makespan_s, bound_s) == 0.0 and planner_status is not Status.SEED_KEPT:
        planner_status = Status.OPTIMAL  # the bound is reached: nothing can be shorter
    g = gap(schedule.makespan_s, bound_s)
    planner = {
        "engine": Engine.CP_SAT,
        "status": planner_status,
        "wall_s": round(time.perf_counter() - t0, 4),
        "lower_bound_s": round(bound_s, 6),
        "gap": None if g is None else round(g, 6),
        "target_gap": target_gap,
        "bounds": _bounds_record(bounds.as_dict(), lower_bound_s, searched.cp_bound_s),
        "time_limit_s": time_limit_s,
        "num_workers": NUM_WORKERS,
        "time_resolution_s": 1 / TICKS_PER_S,
        "warm_start": start_label,
        "warm_start_makespan_s": round(makespan(start_timing) / TICKS_PER_S, 6),
        "spatial": _spatial_record(data, len(spatial)),
        "options_dominated": [f"{p}#{o}" for p, o in data.dominated_options],
        "validated_by": ["plyteam-spatial-check"],  # check_schedule too; the pipeline lists that one
    }
    if planner_status is Status.SEED_KEPT:
        planner["search_status"] = searched.status
    if searched.phases:
        planner["solver"] = [p.record() for p in searched.phases]
    if seed is not None:
        planner["seed"] = {"approach": seed.approach, "makespan_s": round(seed.makespan_s, 6)}
    return Schedule(approach, schedule.actions, planner)


def _warm_start(
    instance: Instance, data: ModelData, seed: Schedule | None, target: int, time_limit_s: float
) -> tuple[Timings, str]:
    """The list schedules' best and its label: the balanced assignment, the trip cover and the seed among
    the candidates, improved by the iterated greedy within its try budget (:func:`greedy_budget`), half
    the time limit of wall at most."""
    _, chosen = balanced_assignment(instance)
    tries, cpu_s = greedy_budget(time_limit_s)
    return best_list_schedule(
        data,
        seed,
        tries,
        balanced=chosen,
        good_enough=target,
        cover=trip_cover(instance),
        cpu_s=cpu_s,
        wall_s=0.5 * time_limit_s,
    )


@dataclass(frozen=True)
class _Searched:
    timing: Timing
    status: Status
    cp_bound_s: float | None
    phases: tuple[PhaseResult, ...]


def _search(
    data: ModelData,
    n_plies: int,
    start_timing: Timing,
    bound_s: float,
    target: int,
    time_limit_s: float,
    t0: float,
) -> _Searched:
    """The phases (LNS, then the complete search) from the warm start, until the target or the limit."""
    status, timing, cp_bound_s = Status.FALLBACK_LIST_SCHEDULE, start_timing, None
    phases: list[PhaseResult] = []
    plan = PHASES if n_plies >= LNS_FROM_PLIES else ((1.0, Search.COMPLETE),)
    if makespan(timing) <= target:
        status = Status.TARGET_GAP
        plan = ()
    built = None
    for share, search in plan:
        remaining = time_limit_s - (time.perf_counter() - t0)
        if remaining <= 0.05:
            break
        res = run(
            data, timing, bound_s, remaining * share, search=search, stop_at=target or None, built=built
        )
        built = res.built
        phases.append(res)
        if search is Search.COMPLETE:  # the only phase whose bound holds for the whole model
            cp_bound_s = max(cp_bound_s or 0.0, certified_s(res.bound_ticks, data))
        if res.timing is not None and makespan(res.timing) <= makespan(timing):
            timing = res.timing
            status = Status.OPTIMAL if res.status == "OPTIMAL" else Status.FEASIBLE
        if res.stopped_at_target:
            status = Status.TARGET_GAP
        if res.status == "OPTIMAL" or res.stopped_at_target:
            break
    return _Searched(timing, status, cp_bound_s, tuple(phases))


def _checked(
    instance: Instance, data: ModelData, timing: Timing, approach: str, seed: Schedule | None
) -> tuple[Schedule, bool, list]:
    """The schedule of ``timing`` (or the seed, where shorter and valid: True), checked independently;
    with its spatial violations (allowed only where an option crosses unavoidably)."""
    schedule = to_schedule(instance, timing, approach)
    seed_kept = False
    if (
        seed is not None
        and seed.makespan_s < schedule.makespan_s - 1e-6
        and not check_schedule(instance, seed)
        and not spatial_violations(instance, seed)
    ):
        schedule, seed_kept = Schedule(approach, seed.actions).sorted(), True
    problems = check_schedule(instance, schedule)
    spatial = spatial_violations(instance, schedule)
    if not data.unavoidable_options:
        problems += spatial
    if problems:  # a bug, never bad input: the model and the checks disagree
        raise PlanningError(f"optimal schedule of {instance.name} failed the check: {problems[0]}")
    return schedule, seed_kept, spatial


def _rounded(x: float | None) -> float | None:
    return None if x is None else round(x, 6)


def _bounds_record(bounds: dict, shared_s: float | None, cp_bound_s: float | None) -> dict:
    return {
        **{k: _rounded(x) for k, x in bounds.items()},
        "shared_s": _rounded(shared_s),
        # CP-SAT's certified bound of *this* model (spatial rules, conservative axis model):
        # valid for schedules obeying that rule set only, hence not the plan's lower_bound_s
        "cpsat_model_s": _rounded(cp_bound_s),
    }


def _spatial_record(data: ModelData, violations: int) -> dict:
    return {
        "region_pairs": len(data.region_pairs),
        "axis_pairs": len(data.axis_pairs),
        "place_cliques": len(data.place_cliques),
        "workspace_phase_pairs": len(data.phase_pairs),
        "workspace_groups": len(data.phase_groups),
        "options_avoided": [f"{p}#{o}" for p, o in data.dropped_options],
        "options_crossing_unavoidably": [f"{p}#{o}" for p, o in data.unavoidable_options],
        "violations": violations,
    }
