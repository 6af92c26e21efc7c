"""Closed sets of the planning layer as enums: approaches, engines and plan statuses.

They are ``StrEnum``: a member *is* its JSON string, so plan documents read and write exactly the
strings they always had, and comparisons are by identity of the member, never by substring.
"""

from __future__ import annotations

from enum import StrEnum


class Approach(StrEnum):
    TRADITIONAL = "traditional"
    SIMPLE = "simple"
    PARALLEL = "parallel"
    OPTIMAL = "optimal"


class Engine(StrEnum):
    NONE = "none"
    ENHSP = "enhsp"
    ENHSP_OPT = "enhsp-opt"
    ENHSP_ANY = "enhsp-any"
    LPG = "lpg"  # LPG-td from up-lpg (Linux, Python <= 3.12): core/planning/lpg_runner.py
    CP_SAT = "cp-sat"


class Status(StrEnum):
    """``planner.status`` of a plan (docs/plan.md)."""

    BASELINE = "baseline"  # the traditional plan
    TRIVIAL = "trivial"  # nothing to plan
    SOLVED = "solved"  # a planner that reports no finer status
    OPTIMAL = "optimal"  # proven optimal (ENHSP optimal mode; CP-SAT up to its 10 ms rounding)
    SATISFICING = "satisficing"  # ENHSP found a plan, no optimality claim
    ANYTIME_COMPLETE = "anytime-complete"  # ENHSP's anytime search ended by itself
    TIMEOUT = "timeout"  # the time limit ended the search; the best plan found so far
    TIMEOUT_FALLBACK_TRADITIONAL = "timeout-fallback-traditional"  # no plan in time: the baseline
    FEASIBLE = "feasible"  # CP-SAT: the time limit ended the search; the gap says how good
    TARGET_GAP = "target-gap"  # CP-SAT: the certified gap reached --target-gap
    FALLBACK_LIST_SCHEDULE = "fallback-list-schedule"  # CP-SAT found nothing better than the warm start
    SEED_KEPT = "seed-kept"  # the seed schedule was better and valid: kept as is


#: engines an approach accepts; the first is the default
ENGINES: dict[Approach, tuple[Engine, ...]] = {
    Approach.TRADITIONAL: (Engine.NONE,),
    Approach.SIMPLE: (Engine.ENHSP, Engine.ENHSP_OPT, Engine.ENHSP_ANY, Engine.LPG),
    Approach.PARALLEL: (Engine.ENHSP, Engine.ENHSP_OPT, Engine.ENHSP_ANY, Engine.LPG),
    Approach.OPTIMAL: (Engine.CP_SAT,),
}

ENHSP_APPROACHES = (Approach.SIMPLE, Approach.PARALLEL)
